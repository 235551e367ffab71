"""Fixtures of the FMU tests: the project's two FMUs, built once per session, and their extracted trees."""
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract

from cosim.models import ensure_fmu
from cosim.kinematics import inverse_kinematics, leg_directions
from tests.fmu.harness import Controller

VERSIONS = (2, 3)


@pytest.fixture(scope="session")
def fmus() -> dict[int, Path]:
    return {v: ensure_fmu("quattro_vs", v) for v in VERSIONS}


@pytest.fixture(scope="session")
def unzipped(fmus, tmp_path_factory) -> dict[int, Path]:
    return {v: Path(extract(path, unzipdir=tmp_path_factory.mktemp(f"fmi{v}"))) for v, path in fmus.items()}


@pytest.fixture(params=VERSIONS, ids=lambda v: f"fmi{v}")
def version(request) -> int:
    return request.param


@pytest.fixture
def make(unzipped, version):
    """make(**params) -> an initialized Controller of the current FMI version; freed after the test."""
    made = []

    def factory(*, initialize=True, start_time=0.0, **params) -> Controller:
        c = Controller(version, unzipped[version], initialize=False)
        made.append(c)   # freed even when its initialization is what fails
        if initialize:
            c.initialize(start_time=start_time, **params)
        return c

    yield factory
    for c in made:
        c.close()


def pose_inputs(P, P_d):
    """(u, u_d, q) of a Quattro at P (m) asked to go to P_d (m)."""
    q = inverse_kinematics(np.asarray(P, dtype=float))
    return leg_directions(P, q), leg_directions(P_d), q
