"""Fixtures of the FMU model tests: the project's FMUs, built once, and a participant factory."""
from pathlib import Path

import numpy as np
import pytest

from cosim.master.fmu import FMUParticipant
from cosim.models import ensure_fmu

VERSIONS = (2, 3)


@pytest.fixture(params=VERSIONS, ids=lambda v: f"fmi{v}")
def version(request) -> int:
    return request.param


@pytest.fixture
def plant_factory():
    """plant(step_s=0.0005, version=2, **parameters) -> an initialised plant FMU participant; freed after."""
    made = []

    def make(step_s: float = 0.0005, version: int = 2, initialize: bool = True, **parameters):
        p = FMUParticipant(ensure_fmu("quattro_mujoco", version, quiet=True), "plant",
                           step_ns=int(round(step_s * 1e9)), parameters=parameters)
        made.append(p)
        if initialize:
            p.initialize(0)
        return p

    yield make
    for p in made:
        p.terminate()


def outputs(participant) -> dict:
    """Every output by name, now."""
    out = np.empty(len(participant.outputs))
    participant.get_outputs(out)
    return dict(zip((p.name for p in participant.outputs), out))


def block(values: dict, name: str, shape=None) -> np.ndarray:
    """The elements name[...] of an outputs() dict, in order, optionally reshaped."""
    arr = np.array([v for k, v in values.items() if k.startswith(name + "[")])
    return arr.reshape(shape) if shape is not None else arr


def start_params(P) -> dict:
    return {f"start[{j + 1}]": float(v) for j, v in enumerate(P)}


ROOT = Path(__file__).resolve().parents[2]
