"""The gain lambda is the controller FMU's tunable parameter: set between steps, it acts from the next sample."""
import numpy as np

from cosim.control import control_law
from tests.fmu.conftest import pose_inputs
from tests.fmu.harness import variable
from tests.fmu.test_errors import assert_error_logged, fails

T = 1e-3
LEGS = (1, 3)
LAMBDA_VR = variable("lambda").value_reference


def inputs(k: int):
    return pose_inputs(np.array([0.1, 0.04, -0.93]) + k * np.array([-1e-3, 2e-3, 3e-3]), [0.0, -0.25, -0.7])


def result(k: int, lam: float) -> np.ndarray:
    r = control_law(*inputs(k), [i + 1 in LEGS for i in range(4)], lam=lam)
    return np.concatenate([r.qdot_cmd, r.e.ravel(), r.e_norm, r.tau_p, [r.sigma_min]])


def close(y, ref) -> bool:
    return np.linalg.norm(y - ref) <= 1e-12 * np.linalg.norm(ref)


def test_lambda_set_in_step_mode_acts_from_the_next_sample(make):
    ctl = make(observe=LEGS, **{"lambda": 5.0})
    ctl.set_inputs(*inputs(0))
    assert close(ctl.outputs().values(), result(0, 5.0))       # the sample at t = 0 (feedthrough)
    ctl.set_real([LAMBDA_VR], [8.0])
    assert close(ctl.outputs().values(), result(0, 5.0))       # the sample taken keeps its gain
    assert ctl.get_real([LAMBDA_VR]) == [8.0]
    ctl.step(0.0, T)
    ctl.set_inputs(*inputs(1))
    assert close(ctl.outputs().values(), result(1, 8.0))       # the next sample has the new gain
    # a held input: a long step samples with the same inputs; the new gain is not hidden by the last result
    ctl.set_real([LAMBDA_VR], [2.0])
    ctl.step(T, 3 * T)
    assert close(ctl.outputs().values(), result(1, 2.0))


def test_a_gain_the_law_refuses_is_an_error_and_the_old_gain_stays(make):
    ctl = make(observe=LEGS, **{"lambda": 5.0})
    ctl.set_inputs(*inputs(0))
    ctl.outputs()
    fails(ctl.set_real, [LAMBDA_VR], [-1.0])
    assert_error_logged(ctl, "lambda = -1", "must be positive")
    assert ctl.get_real([LAMBDA_VR]) == [5.0]
    ctl.step(0.0, T)
    ctl.set_inputs(*inputs(1))
    assert close(ctl.outputs().values(), result(1, 5.0))
