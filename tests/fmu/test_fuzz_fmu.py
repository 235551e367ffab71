"""Fuzzing the controller FMU through FMI (fmpy): any parameters, inputs and steps give a status for every
call (OK, or an error fmpy raises with its status), never a crash, and never a NaN on an output."""
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from hypothesis import given
from hypothesis import strategies as st

from cosim.kinematics import inverse_kinematics, leg_directions
from tests.conftest import sample_workspace
from tests.fmu.harness import INPUT_VRS, Controller
from tests.fuzz import EXTREME_FLOATS, budget

FMI_STATUSES = {1, 2, 3, 4}          # warning, discard, error, fatal: what fmpy raises (OK raises nothing)
OUTPUT_STATUSES = {0, 1, 2}          # the status output: ok, damped near a singularity, invalid input
POSES = sample_workspace(50, seed=7, margin=0.0)

anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from(EXTREME_FLOATS))
parameters = st.fixed_dictionaries({}, optional={
    "lambda": st.one_of(st.floats(0.1, 50), anything), "sample_period": st.one_of(st.just(1e-3), anything),
    "latency": st.one_of(st.just(0.0), st.just(5e-4), anything), "sigma_threshold": st.one_of(st.just(1e-3), anything),
    "l2": st.one_of(st.just(0.825), anything)})
observe = st.one_of(st.just((1, 3)), st.sets(st.integers(1, 4), max_size=4).map(tuple))


@st.composite
def inputs(draw):
    """28 inputs (u, u_d, q): a real pose and goal, then some entries replaced by anything at all."""
    P, P_d = POSES[draw(st.integers(0, len(POSES) - 1))], POSES[draw(st.integers(0, len(POSES) - 1))]
    q = inverse_kinematics(P)
    x = np.concatenate([leg_directions(P, q).ravel(), leg_directions(P_d).ravel(), q])
    for index in draw(st.lists(st.integers(0, 27), max_size=4)):
        x[index] = draw(anything)
    if draw(st.booleans()):
        with np.errstate(over="ignore", invalid="ignore"):
            x[:12] *= draw(st.floats(0.5, 1.5))      # directions that are not unit vectors
    return x


def outputs_are_finite(ctl) -> int:
    """Read every output: finite, a known status. Returns the read's FMI status: a read may take the
    sample lazily and report an invalid one as an error; the outputs are then readable again, held."""
    status = call(ctl.outputs)
    if status:
        assert status == 3 and ctl.errors(), "a refused read without a message"
    out = ctl.outputs()
    assert np.all(np.isfinite(out.values())), out
    assert out.status in OUTPUT_STATUSES and (out.status == 2 or not status)
    return status


def call(fn, *args, **kwargs) -> int:
    """fn(*args, **kwargs) -> its FMI status (0 when fmpy returns normally)."""
    try:
        fn(*args, **kwargs)
        return 0
    except FMICallException as exc:
        assert exc.status in FMI_STATUSES
        return exc.status


def check(unzipped, version, params, legs, steps, step_size) -> None:
    ctl = Controller(version, unzipped[version], initialize=False)
    try:
        if call(ctl.initialize, **{"observe": legs, **params}):
            outputs_are_finite(ctl)        # refused parameters: error state, outputs still readable
            return
        outputs_are_finite(ctl)
        period = params.get("sample_period", 1e-3)
        t = 0.0
        for x in steps:
            status = call(ctl.set_real, INPUT_VRS, x)
            if outputs_are_finite(ctl) or status:
                return
            h = step_size if step_size is not None else period
            status = call(ctl.step, t, h)
            outputs_are_finite(ctl)
            if status:
                if ctl.outputs().status == 2:
                    assert ctl.errors(), "an invalid sample without a message"
                return
            t += h
    finally:
        ctl.close()


step_sizes = st.one_of(st.none(), st.none(), anything)
QUICK, LONG = budget(60, 2000)


@QUICK
@given(version=st.sampled_from([2, 3]), params=parameters, legs=observe, steps=st.lists(inputs(), min_size=1,
                                                                                       max_size=3),
       step_size=step_sizes)
def test_fuzz_fmu_inputs(unzipped, version, params, legs, steps, step_size):
    check(unzipped, version, params, legs, steps, step_size)


@pytest.mark.slow
@LONG
@given(version=st.sampled_from([2, 3]), params=parameters, legs=observe, steps=st.lists(inputs(), min_size=1,
                                                                                       max_size=6),
       step_size=step_sizes)
def test_fuzz_fmu_inputs_long(unzipped, version, params, legs, steps, step_size):
    check(unzipped, version, params, legs, steps, step_size)

