"""Sample, hold and latency, one doStep at a time (docs/controller-fmu.md, "When outputs change").

Results are recognised by the inputs they were computed from: every input set
below comes from a different platform position, and the twin says what each
one's result is.
"""
import math

import numpy as np
import pytest

from cosim.control import control_law
from tests.fmu.conftest import pose_inputs

T = 1e-3
GOAL = np.array([0.0, -0.25, -0.7])
LEGS = (1, 3)


def inputs(k: int):
    """The k-th distinct input set: the platform a little further along a line each time."""
    return pose_inputs(np.array([0.1, 0.04, -0.93]) + k * np.array([-1e-3, 2e-3, 3e-3]), GOAL)


def result(k: int) -> np.ndarray:
    """The twin's outputs for inputs(k), flat like Outputs.values()."""
    r = control_law(*inputs(k), [i + 1 in LEGS for i in range(4)])
    return np.concatenate([r.qdot_cmd, r.e.ravel(), r.e_norm, r.tau_p, [r.sigma_min]])


def shows(ctl, k) -> bool:
    """The outputs are the result of inputs(k) (None: the zeros before any result)."""
    y = ctl.outputs().values()
    if k is None:
        return not y.any()
    ref = result(k)
    return np.linalg.norm(y - ref) <= 1e-12 * np.linalg.norm(ref)


def test_zero_latency_is_direct_feedthrough(make):
    ctl = make(observe=LEGS)
    ctl.set_inputs(*inputs(0))
    assert shows(ctl, 0)                  # read at t_0 after setting: sampled at once
    ctl.step(0.0, T)
    assert shows(ctl, 0)                  # held over [t_0, t_1)
    assert shows(ctl, 0)                  # at t_1, nothing set yet: the sample at t_1 waits
    ctl.set_inputs(*inputs(1))
    assert shows(ctl, 1)                  # ... for the inputs of t_1
    ctl.step(T, T)
    assert shows(ctl, 1)


def test_a_sample_is_taken_once(make):
    ctl = make(observe=LEGS)
    ctl.set_inputs(*inputs(0))
    assert shows(ctl, 0)
    ctl.set_inputs(*inputs(1))            # same instant: the sample of t_0 is already taken
    assert shows(ctl, 0)
    ctl.step(0.0, T)
    assert shows(ctl, 0)


def test_without_inputs_set_a_read_takes_no_sample(make):
    ctl = make(observe=LEGS)
    assert shows(ctl, None)               # zeros, status 0: no result yet
    assert ctl.outputs().status == 0


@pytest.mark.parametrize("latency", [0.0, 0.25e-3, 0.5e-3, 0.75e-3])
def test_outputs_follow_the_sampled_zero_order_hold(make, latency):
    """Master on the finest valid grid, new inputs at every point: y(t) = R_k on [t_k + L, t_{k+1} + L)."""
    grid = math.gcd(round(T * 1e9), round(latency * 1e9)) * 1e-9   # gcd(T, 0) = T
    ctl = make(observe=LEGS, latency=latency)
    steps = int(round(4 * T / grid))
    for j in range(steps):
        t = j * grid
        ctl.set_inputs(*inputs(j))
        # the visible result: the last sample t_k with t_k + L <= t, taken from the inputs set at t_k
        visible = [k for k in range(j + 1) if (k * grid) % T < 1e-12 and k * grid + latency <= t + 1e-12]
        assert shows(ctl, (visible[-1] if visible else None)), (latency, t)
        ctl.step(t, grid)


def test_latency_output_only_from_tk_plus_L(make):
    ctl = make(observe=LEGS, latency=0.75e-3)
    ctl.set_inputs(*inputs(0))
    assert shows(ctl, None)               # sampled at t_0, not yet visible
    ctl.step(0.0, 0.5e-3)
    assert shows(ctl, None)               # t = 0.5 ms < t_0 + L
    ctl.step(0.5e-3, 0.25e-3)
    assert shows(ctl, 0)                  # t = 0.75 ms = t_0 + L


def test_inputs_between_samples_are_held_for_the_next_sample(make):
    ctl = make(observe=LEGS, latency=0.25e-3)
    ctl.set_inputs(*inputs(0))
    for j in range(4):
        ctl.step(j * 0.25e-3, 0.25e-3)
        if j == 0:
            ctl.set_inputs(*inputs(1))    # at 0.25 ms: not a sample instant, nothing happens now
            assert shows(ctl, 0)
    assert shows(ctl, 0)                  # t = 1 ms, nothing set at this sample instant
    ctl.step(1e-3, 0.25e-3)               # the sample at 1 ms used the inputs held since 0.25 ms
    assert shows(ctl, 1)


def test_step_over_several_periods_zero_latency(make):
    ctl = make(observe=LEGS)
    ctl.set_inputs(*inputs(0))
    ctl.step(0.0, 5 * T)
    assert shows(ctl, 0)
    assert ctl.time() == pytest.approx(5 * T, abs=1e-15)
    ctl.set_inputs(*inputs(1))
    ctl.step(5 * T, 3 * T)                # samples at 5, 6, 7 ms all see the held inputs(1)
    assert shows(ctl, 1)


def test_step_over_several_periods_with_latency(make):
    ctl = make(observe=LEGS, latency=0.75e-3)
    ctl.set_inputs(*inputs(0))
    ctl.step(0.0, 0.75e-3)
    assert shows(ctl, 0)
    ctl.set_inputs(*inputs(1))
    ctl.step(0.75e-3, 1.75e-3)            # to 2.5 ms: samples at 1 and 2 ms; 1.75 ms is inside
    assert shows(ctl, 1)
    ctl.set_inputs(*inputs(2))            # 2.5 ms: no sample instant; the sample at 2 ms is still pending
    ctl.step(2.5e-3, 0.5e-3)              # to 3 ms: the pending result (inputs(1)) shows at 2.75 ms
    assert shows(ctl, 1)
    ctl.step(3e-3, 0.5e-3)                # sample at 3 ms with inputs(2), visible from 3.75 ms
    assert shows(ctl, 1)
    ctl.step(3.5e-3, 2.5e-3)              # to 6 ms: 3.75, 4.75, 5.75 ms all show inputs(2)
    assert shows(ctl, 2)


def test_step_whose_last_sample_shows_after_its_end(make):
    ctl = make(observe=LEGS, latency=0.75e-3)
    ctl.set_inputs(*inputs(0))
    ctl.step(0.0, 1.5e-3)                 # samples at 0 and 1 ms; 1.75 ms is past the end
    assert shows(ctl, 0)
    ctl.set_inputs(*inputs(1))            # 1.5 ms: held for the sample at 2 ms, not for the pending one
    ctl.step(1.5e-3, 0.25e-3)
    assert shows(ctl, 0)                  # the result of 1 ms, from inputs(0)


def test_start_time_off_the_sample_grid(make):
    ctl = make(observe=LEGS, latency=0.5e-3, start_time=2.5e-3)
    ctl.set_inputs(*inputs(0))
    assert shows(ctl, None)               # 2.5 ms is no sample instant
    ctl.step(2.5e-3, 0.5e-3)
    assert shows(ctl, None)               # the sample at 3 ms waits for the inputs of 3 ms
    ctl.set_inputs(*inputs(1))
    ctl.step(3e-3, 0.5e-3)
    assert shows(ctl, 1)


def test_fmu_state_restores_outputs_and_clock(make, version):
    ctl = make(observe=LEGS)
    ctl.set_inputs(*inputs(0))
    ctl.step(0.0, T)
    fmu = ctl.fmu
    state = fmu.getFMUstate() if version == 2 else fmu.getFMUState()
    ctl.set_inputs(*inputs(1))
    ctl.step(T, T)
    assert shows(ctl, 1)
    if version == 2:
        fmu.setFMUstate(fmu.deSerializeFMUstate(fmu.serializeFMUstate(state)))
    else:
        fmu.setFMUState(fmu.deserializeFMUState(fmu.serializeFMUState(state)))
    assert shows(ctl, 0) and ctl.time() == pytest.approx(T, abs=1e-15)
    ctl.set_inputs(*inputs(2))
    ctl.step(T, T)
    assert shows(ctl, 2)
    (fmu.freeFMUstate if version == 2 else fmu.freeFMUState)(state)
