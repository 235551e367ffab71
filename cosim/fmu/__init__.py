"""The controller FMU: its variable table, its build, and reading FMU files.

    from cosim.fmu import ensure_fmu
    path = ensure_fmu(3)          # fmus/quattro_vs_fmi3.fmu, rebuilt if its sources changed

The C sources are in controllers/quattro_vs/; docs/controller-fmu.md describes
the variables and the discrete-time semantics.
"""
from cosim.fmu.build import build_fmu, build_fmus, ensure_fmu, fmu_path
from cosim.fmu.description import INSTANTIATION_TOKEN, MODEL_IDENTIFIER, VARIABLES, Variable

__all__ = ["INSTANTIATION_TOKEN", "MODEL_IDENTIFIER", "VARIABLES", "Variable", "build_fmu", "build_fmus",
           "ensure_fmu", "fmu_path"]
