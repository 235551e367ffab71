"""The controller FMU (controllers/quattro_vs/): the leg-observation visual servo of eq. (18).

Its variable table is the only place the controller's interface is written
down (cosim.models.variables renders it). Start values are not typed here:
the geometry comes from :data:`cosim.kinematics.DEFAULT_GEOMETRY`, the gain,
the damping threshold and the tolerances from :mod:`cosim.control.law`, the
input start values from the kinematics of :data:`START_POSE`, so that an FMU
nobody connects is a valid, resting controller (zero error, zero command).

Outputs are "exact", not calculated: the first sample is taken in Step Mode
(docs/controller-fmu.md), and in Initialization Mode the outputs are the
zeros of "no result yet".
"""
from __future__ import annotations

import inspect

import numpy as np

from cosim.control import law
from cosim.kinematics import DEFAULT_GEOMETRY, N_LEGS, inverse_kinematics, leg_directions
from cosim.models.variables import Block, ModelSpec, _c_array, _c_double

#: platform position (m) whose kinematics gives the inputs' start values: the conventions'
#: worked example, also the start of the paper's Simulation 1
START_POSE = (0.1, 0.04, -0.93)
#: legs observed by default (1-based): the pair with which the paper's Simulation 1 converges
DEFAULT_OBSERVED_LEGS = (1, 3)
#: default sample period T (s) and latency L (s) of the controller
DEFAULT_SAMPLE_PERIOD = 0.001
DEFAULT_LATENCY = 0.0


def _default_gain() -> float:
    # the paper's lambda, as the twin's signature defaults it
    return float(inspect.signature(law.control_law).parameters["lam"].default)


def _own_leg(index):
    """e_i = u_i x u_di involves leg i only."""
    i = index[0] + 1
    return [f"{name}[{i},{k}]" for name in ("u", "u_d") for k in (1, 2, 3)]


def _spec() -> ModelSpec:
    g = DEFAULT_GEOMETRY
    P0 = np.asarray(START_POSE)
    q0 = inverse_kinematics(P0, g)
    u0 = leg_directions(P0, q0, g)
    every_input = ("u", "u_d", "q")   # q enters through v_perp and the forward kinematics; u through N^T
    legs4, dirs = (N_LEGS,), (N_LEGS, 3)
    observed = [leg in DEFAULT_OBSERVED_LEGS for leg in range(1, N_LEGS + 1)]
    blocks = (
        Block("time", "Float64", "independent", "continuous", "simulation time", unit="s"),
        Block("u", "Float64", "input", "continuous",
              "measured direction of leg {i}, {axis} component (unit vector, base frame)", u0, dirs),
        Block("u_d", "Float64", "input", "continuous",
              "desired direction of leg {i}, {axis} component (unit vector, base frame)", u0, dirs),
        Block("q", "Float64", "input", "continuous", "measured actuator angle of leg {i}", q0, legs4, unit="rad"),
        Block("qdot_cmd", "Float64", "output", "discrete", "commanded velocity of actuator {i} (eq. 18)",
              0.0, legs4, unit="rad/s", depends=every_input),
        Block("e", "Float64", "output", "discrete",
              "error u x u_d of leg {i}, {axis} component (eq. 15); zero for an unobserved leg",
              0.0, dirs, depends=_own_leg),
        Block("e_norm", "Float64", "output", "discrete", "norm of the error of leg {i}", 0.0, legs4,
              depends=_own_leg),
        Block("tau_p", "Float64", "output", "discrete",
              "commanded platform velocity, {axis} component (eq. 17, damped least squares)", 0.0, (3,),
              unit="m/s", depends=every_input),
        Block("sigma_min", "Float64", "output", "discrete", "smallest singular value of the stacked N^T", 0.0,
              unit="1/m", depends=every_input),
        Block("status", "Int32", "output", "discrete",
              f"{law.STATUS_OK}: ok, {law.STATUS_DAMPED}: damped near a singularity, "
              f"{law.STATUS_INVALID}: invalid input (the other outputs hold their last valid values)",
              law.STATUS_OK, depends=every_input),
        # tunable: a master may change the gain between steps (a live viewer does); it acts from the next sample
        Block("lambda", "Float64", "parameter", "tunable", "gain lambda of eq. 17; tunable, from the next sample on",
              _default_gain(), unit="1/s", c_name="lambda_"),
        Block("l1", "Float64", "parameter", "fixed", "proximal arm length |A_i B_i|", g.l1, unit="m"),
        Block("l2", "Float64", "parameter", "fixed", "parallelogram rod length |B_i C_i|", g.l2, unit="m"),
        Block("r_A", "Float64", "parameter", "fixed", "radius of the motor points A_i", g.r_A, unit="m"),
        Block("r_C", "Float64", "parameter", "fixed", "radius of the platform points C_i about P", g.r_C,
              unit="m"),
        Block("sample_period", "Float64", "parameter", "fixed", "sample period T; samples at t_k = k T",
              DEFAULT_SAMPLE_PERIOD, unit="s"),
        Block("latency", "Float64", "parameter", "fixed",
              "latency L in [0, T): a result sampled at t_k is output from t_k + L", DEFAULT_LATENCY, unit="s"),
        Block("sigma_threshold", "Float64", "parameter", "fixed",
              "damping threshold on sigma_min (damped least squares below it); > 0", law.SIGMA_THRESHOLD,
              unit="1/m"),
        Block("observe", "Boolean", "parameter", "fixed", "leg {i} is observed (2 to 4 legs)", observed, legs4),
    )
    constants = (
        ("QVS_UNIT_TOL", _c_double(law.UNIT_TOL), "cosim/control/law.py"),
        ("QVS_TYPE1_TOL", _c_double(law.TYPE1_TOL), ""),
        ("QVS_STATUS_OK", str(law.STATUS_OK), ""),
        ("QVS_STATUS_DAMPED", str(law.STATUS_DAMPED), ""),
        ("QVS_STATUS_INVALID", str(law.STATUS_INVALID), ""),
        ("QVS_LEG_COS", _c_array(g.e[:, 0]), "cos theta_i of the legs (DEFAULT_GEOMETRY.e)"),
        ("QVS_LEG_SIN", _c_array(g.e[:, 1]), "sin theta_i"),
    )
    return ModelSpec(
        identifier="quattro_vs", prefix="QVS", name="quattro_vs",
        description=("Leg-observation visual servo of the Adept Quattro with rigid platform "
                     "(Rosenzveig, Briot, Martinet; eq. 18), sampled every sample_period with zero-order hold "
                     "and a latency; a quattro-cosim controller"),
        blocks=blocks, sources=("law.c", "sampler.c", "model.c"), source_dir="controllers/quattro_vs",
        log_categories=(("logStatusError", "invalid input or parameter, call out of sequence, step off the "
                                           "controller's time grid"),),
        can_get_set_state=True, step_size=DEFAULT_SAMPLE_PERIOD, constants=constants, checks_own_steps=True)


SPEC: ModelSpec = _spec()
