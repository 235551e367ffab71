"""What the project's FMUs are built from, and their build.

Each FMU is a C model on the shared FMI layer (fmucore/) plus a variable table
(cosim.models.variables). The models:

``quattro_vs``       the controller (controllers/quattro_vs/, cosim.models.controller)
``quattro_mujoco``   the MuJoCo Quattro (plants/quattro_mujoco/, cosim.models.plant)
``leg_directions``   the leg-direction measurement (sensors/leg_directions/, cosim.models.directions)
``quattro_reference`` a run's desired trajectory played from a table (references/quattro_reference/,
                     cosim.models.reference; what an SSP export ships in place of the table)
``leg_camera``       the camera rig that measures them from the rods' images (sensors/camera/, cosim.models.camera)

``ensure_fmu(name, version)`` returns the built .fmu, building it when it is
missing or stale; ``build_fmus`` builds unconditionally.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Callable

from cosim.errors import InputError


@dataclass
class Model:
    """One of the project's FMUs: its table (``spec``) and what its build needs besides.

    ``module`` defines ``SPEC`` and, optionally, ``extra_inputs()`` (paths whose change makes
    the FMU stale), ``extra_sources()`` ({path in sources/: bytes}), ``resources()``
    ({path in resources/: bytes}), ``cmake_options()`` (a dict; its "libraries" entry is a list
    of linker arguments) and ``binaries()`` (shared libraries copied next to the binary).
    ``inputs`` names further modules whose source files count as inputs.
    """

    name: str
    module: str
    inputs: tuple[str, ...] = ()

    @cached_property
    def _module(self):
        return importlib.import_module(self.module)

    @property
    def spec(self):
        return self._module.SPEC

    @property
    def modules(self) -> tuple[str, ...]:
        self._module   # imported, so its file can be found
        for name in self.inputs:
            importlib.import_module(name)
        return (self.module, *self.inputs)

    def _hook(self, name: str, default):
        fn: Callable | None = getattr(self._module, name, None)
        return fn() if fn is not None else default

    def extra_inputs(self) -> list[Path]:
        return list(self._hook("extra_inputs", []))

    def extra_sources(self) -> dict:
        return dict(self._hook("extra_sources", {}))

    def resources(self) -> dict:
        return dict(self._hook("resources", {}))

    def cmake_options(self) -> dict:
        return dict(self._hook("cmake_options", {}))

    def binaries(self) -> list[Path]:
        return list(self._hook("binaries", []))


MODELS: dict[str, Model] = {
    "quattro_vs": Model("quattro_vs", "cosim.models.controller",
                        inputs=("cosim.kinematics.geometry", "cosim.control.law")),
    "quattro_mujoco": Model("quattro_mujoco", "cosim.models.plant",
                            inputs=("cosim.kinematics.geometry", "cosim.models.quattro_mjcf")),
    "leg_directions": Model("leg_directions", "cosim.models.directions"),
    "quattro_reference": Model("quattro_reference", "cosim.models.reference", inputs=("cosim.kinematics.geometry",)),
    "leg_camera": Model("leg_camera", "cosim.models.camera",
                        inputs=("cosim.kinematics.camera", "cosim.kinematics.geometry", "cosim.models.plant",
                                "cosim.models.quattro_mjcf")),
}


def model(name: str) -> Model:
    """The project's model called ``name``; an InputError lists the valid names."""
    try:
        return MODELS[name]
    except KeyError:
        raise InputError(f"no FMU model {name!r}; the project's are {', '.join(MODELS)}") from None


def ensure_fmu(name: str, fmi_version: int = 2, *, quiet: bool = False) -> Path:
    """The built .fmu of a model for an FMI version (built first if missing or stale)."""
    from cosim.models import build
    return build.ensure(model(name), fmi_version, quiet=quiet)


def build_fmus(names=None, versions=(2, 3)) -> list[Path]:
    """Build FMUs unconditionally (default: every model, both versions); returns their paths."""
    from cosim.models import build
    chosen = [model(n) for n in (names or MODELS)]
    versions = [build.check_version(v) for v in versions]
    out = []
    with build._build_lock():
        for m in chosen:
            out += [build.build(m, v) for v in versions]
    return out


def fmu_path(name: str, fmi_version: int = 2) -> Path:
    from cosim.models import build
    return build.fmu_path(model(name), fmi_version)
