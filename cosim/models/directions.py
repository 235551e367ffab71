"""The leg-direction measurement FMU (sensors/leg_directions/): normalised, optionally noisy directions.

Stands between the plant's true leg directions (eq. 10) and the controller, as
the camera of the paper does; docs/measurement.md describes the error models and
the random numbers. Its outputs have direct feedthrough: at a communication point
they are the measurement of the inputs set at that point.
"""
from __future__ import annotations

from cosim.kinematics import N_LEGS, inverse_kinematics, leg_directions
from cosim.models.controller import START_POSE
from cosim.models.variables import Block, ModelSpec

#: noise kinds, as the ``kind`` parameter numbers them
KINDS = {"none": 0, "white": 1, "constant": 2}


def _own_leg(index):
    return [f"u_true[{index[0] + 1},{k}]" for k in (1, 2, 3)]


def _spec() -> ModelSpec:
    u0 = leg_directions(START_POSE, inverse_kinematics(START_POSE))
    dirs = (N_LEGS, 3)
    blocks = (
        Block("time", "Float64", "independent", "continuous", "simulation time", unit="s"),
        Block("u_true", "Float64", "input", "continuous",
              "true direction of leg {i}, {axis} component (the plant's (C_i - B_i) / l2, base frame)", u0, dirs),
        Block("u", "Float64", "output", "discrete",
              "measured direction of leg {i}, {axis} component (unit vector, base frame)", u0, dirs,
              depends=_own_leg, initial="calculated"),
        Block("angle_error", "Float64", "output", "discrete",
              "angle between the measured and the true direction of leg {i}", 0.0, (N_LEGS,), unit="rad",
              depends=_own_leg, initial="calculated"),
        Block("kind", "Int32", "parameter", "fixed",
              "error model: 0 none, 1 white (a new error at every communication point), 2 constant (one "
              "rotation per leg for the run)", 0),
        Block("angle", "Float64", "parameter", "fixed",
              "half-angle of the cone of direction errors, in [0, pi/2)", 0.0, unit="rad"),
        Block("seed", "Int32", "parameter", "fixed", "seed of the random numbers", 0),
    )
    return ModelSpec(
        identifier="leg_directions", prefix="LGD", name="leg_directions",
        description=("Measured leg directions of the Adept Quattro: the true directions normalised and turned "
                     "by an angular error (none, white or constant), seeded; a quattro-cosim measurement"),
        blocks=blocks, sources=("directions.c",), source_dir="sensors/leg_directions",
        can_get_set_state=True, step_size=0.001)


SPEC: ModelSpec = _spec()
