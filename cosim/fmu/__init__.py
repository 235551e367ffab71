"""Reading FMU files: find one, list its variables, validate it (cosim.fmu.archive).

Works on any FMI 2.0 / 3.0 FMU, not only the project's; the project's own FMUs
are built by cosim.models and can be named by model (``quattro_vs``,
``quattro_mujoco_fmi3``).
"""
from cosim.fmu.archive import info, resolve, validate

__all__ = ["info", "resolve", "validate"]
