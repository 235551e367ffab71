"""Bad input, bad parameters, bad calls: fmi2Error/fmi3Error, a message through the FMI logger,
never a crash and never a NaN on an output."""
import math

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

from cosim.control import control_law
from cosim.errors import InputError
from tests.fmu.harness import variable
from cosim.kinematics import arm_vectors
from tests.fmu.conftest import pose_inputs
from tests.fmu.harness import Controller

T = 1e-3
FMI_ERROR = 3


def valid_inputs():
    return pose_inputs([0.1, 0.04, -0.93], [0.0, -0.25, -0.7])


def fails(call, *args, **kwargs):
    """call(*args, **kwargs) returns fmiError (fmpy raises it)."""
    with pytest.raises(FMICallException) as info:
        call(*args, **kwargs)
    assert info.value.status == FMI_ERROR


def assert_error_logged(ctl, *words):
    errors = ctl.errors()
    assert errors, "no logStatusError message"
    assert all(w in errors[-1] for w in words), errors[-1]


def assert_held(ctl, before):
    """status 2; every other output still the last valid one, none NaN."""
    out = ctl.outputs()
    assert out.status == 2
    assert np.all(np.isfinite(out.values()))
    assert np.array_equal(out.values(), before.values())


def corrupt(where, value):
    u, u_d, q = (np.array(x, dtype=float) for x in valid_inputs())
    name, index = where
    {"u": u, "u_d": u_d, "q": q}[name][index] = value
    return u, u_d, q


@pytest.mark.parametrize("where, value, words", [
    (("u", (0, 1)), math.nan, ("u[1,2] = nan is not finite",)),
    (("u_d", (2, 0)), math.inf, ("u_d[3,1] = inf is not finite",)),
    (("q", 2), -math.inf, ("q[3] = -inf is not finite",)),
    (("u", (1, 2)), math.nan, ("u[2,3] = nan is not finite",)),            # leg 2 is not observed
    (("u", (0, 0)), 0.9, ("u of leg 1 is not a unit vector",)),
    (("u_d", (2, 2)), -1.5, ("u_d of leg 3 is not a unit vector",)),
], ids=["nan-u", "inf-u_d", "inf-q", "nan-unobserved-u", "non-unit-u", "non-unit-u_d"])
def test_invalid_input_at_a_sample(make, where, value, words):
    ctl = make(observe=(1, 3))
    ctl.set_inputs(*valid_inputs())
    ctl.step(0.0, T)
    before = ctl.outputs()
    assert before.status == 0 and np.any(before.values())
    ctl.set_inputs(*corrupt(where, value))
    fails(ctl.step, T, T)
    assert_error_logged(ctl, *words, "t = 0.001 s", "status = 2")
    assert_held(ctl, before)
    assert ctl.time() == pytest.approx(T, abs=1e-15)   # the run stopped at the failing sample
    fails(ctl.step, T, T)                              # and the FMU stays in its error state ...
    assert_error_logged(ctl, "error state")
    ctl.fmu.reset()                                    # ... until a reset
    ctl.initialize(observe=(1, 3))
    ctl.set_inputs(*valid_inputs())
    ctl.step(0.0, T)
    assert ctl.outputs().status == 0


def test_invalid_input_found_by_a_read(make):
    """With L = 0 a read at a sample instant takes the sample; its failure is that read's error."""
    ctl = make(observe=(1, 3))
    ctl.set_inputs(*corrupt(("u", (0, 2)), math.nan))
    fails(ctl.get_real, [variable("qdot_cmd[1]").value_reference])
    assert_error_logged(ctl, "u[1,3] = nan is not finite")
    assert ctl.get_status() == 2
    assert np.all(ctl.outputs().values() == 0.0)       # no valid result yet: the zeros hold


def test_type_1_singularity_is_invalid(make):
    u, u_d, q = valid_inputs()
    v, _ = arm_vectors(q)
    u[0] = v[0]                                         # rod of leg 1 along its arm
    with pytest.raises(InputError):
        control_law(u, u_d, q, [True, True, True, True])
    ctl = make(observe=(1, 2, 3, 4))
    ctl.set_inputs(u, u_d, q)
    fails(ctl.step, 0.0, T)
    assert_error_logged(ctl, "leg 1 is at a Type 1 singularity")
    assert ctl.get_status() == 2


def test_forward_kinematics_without_solution_is_invalid(make):
    u, u_d, _ = valid_inputs()
    # arms thrown about at random: the four rod spheres have no common point (clearance -1.15 m^2)
    q = np.array([0.7488213977889044, 2.2848710422540606, 0.30566670213482183, 2.2265062374670332])
    with pytest.raises(InputError):
        control_law(u, u_d, q, [True, False, True, False])
    ctl = make(observe=(1, 3))
    ctl.set_inputs(u, u_d, q)
    fails(ctl.step, 0.0, T)
    assert_error_logged(ctl, "forward kinematics")
    assert ctl.get_status() == 2


@pytest.mark.parametrize("params, words", [
    ({"observe": (2,)}, ("1 leg(s) observed", "observe 2 to 4 legs")),
    ({"observe": ()}, ("0 leg(s) observed",)),
    ({"latency": 1e-3}, ("latency = 0.001 s must lie in [0, sample_period)",)),
    ({"latency": -1e-4}, ("latency = -0.0001 s must lie in [0, sample_period)",)),
    ({"lambda": 0.0}, ("lambda = 0 1/s must be positive",)),
    ({"lambda": math.nan}, ("lambda = nan 1/s must be positive",)),
    ({"l2": -0.825}, ("l2 = -0.825 m must be positive",)),
    ({"sample_period": 0.0}, ("sample_period = 0 s must be a positive",)),
    ({"sigma_threshold": 0.0}, ("sigma_threshold = 0 1/m must be positive",)),
], ids=["one-leg", "no-leg", "latency=T", "latency<0", "lambda=0", "lambda=nan", "l2<0", "T=0", "sigma_t=0"])
def test_invalid_parameters_fail_initialization(make, params, words):
    ctl = make(initialize=False)
    fails(ctl.initialize, **params)
    assert_error_logged(ctl, "ExitInitializationMode", *words)
    assert ctl.get_status() == 2
    fails(ctl.step, 0.0, T)


@pytest.mark.parametrize("latency, t, h, words", [
    (0.0, 0.0, 0.5e-3, ("ends off the controller's time grid of 0.001 s", "valid h are multiples of 0.001 s",
                        "the nearest is 0.001 s")),
    (0.0, 0.0, 1.5e-3, ("the nearest are 0.001 s and 0.002 s",)),
    (0.25e-3, 0.0, 0.1e-3, ("grid of 0.00025 s", "gcd of sample_period = 0.001 s and latency = 0.00025 s")),
    (0.0, 1e-3, 1e-3, ("t = 0.001 s is not the FMU's time 0 s",)),
    (0.0, 0.3e-3, 1e-3, ("t = 0.0003 s is not on the controller's time grid",)),
    (0.0, 0.0, -1e-3, ("h = -0.001 s must be positive",)),
    (0.0, 0.0, math.nan, ("h = nan s must be positive",)),
], ids=["short", "1.5T", "off-gcd", "wrong-t", "t-off-grid", "negative-h", "nan-h"])
def test_step_off_the_grid_is_refused(make, latency, t, h, words):
    ctl = make(observe=(1, 3), latency=latency)
    ctl.set_inputs(*valid_inputs())
    fails(ctl.step, t, h)
    assert_error_logged(ctl, "DoStep", *words)
    # a refused step changes nothing: the same master can go on on the grid
    assert ctl.time() == 0.0
    ctl.step(0.0, T)
    assert ctl.outputs().status == 0


def test_steps_accumulated_in_floating_point_stay_on_the_grid(make):
    ctl = make(observe=(1, 3))
    ctl.set_inputs(*valid_inputs())
    t = 0.0
    for _ in range(2000):   # 0.001 added 2000 times drifts by ~1e-16 s, far inside 1e-6 of the grid
        ctl.step(t, 0.001)
        t += 0.001
    assert ctl.time() == pytest.approx(2.0, abs=1e-12)


def test_calls_out_of_sequence_and_wrong_variables(make, version):
    ctl = make(initialize=False)
    fails(ctl.step, 0.0, T)
    assert_error_logged(ctl, "not allowed in Instantiated")
    ctl.initialize(observe=(1, 3))
    fails(ctl.set_real, [variable("sigma_threshold").value_reference], [2.0])
    assert_error_logged(ctl, "sigma_threshold is a fixed parameter")
    fails(ctl.set_real, [variable("qdot_cmd[2]").value_reference], [1.0])
    assert_error_logged(ctl, "qdot_cmd[2] is an output and cannot be set")
    fails(ctl.get_real, [variable("status").value_reference])
    assert_error_logged(ctl, "status (value reference", "is not a Real/Float64 variable")
    fails(ctl.get_real, [9999])
    assert_error_logged(ctl, "unknown value reference 9999")
    ctl.fmu.terminate()
    fails(ctl.fmu.terminate)                 # a second terminate is refused, not a crash
    assert_error_logged(ctl, "Terminate", "not allowed in Terminated")
    assert ctl.outputs().status == 0         # outputs stay readable after the run


def test_null_instance_and_null_logger_never_crash(unzipped, version):
    md = read_model_description(str(unzipped[version]))
    if version == 2:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped[2]), modelIdentifier="quattro_vs")
        fmu.instantiate(callbacks=fmi2CallbackFunctions())          # every callback NULL
    else:
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(unzipped[3]), modelIdentifier="quattro_vs")
        fmu.component = fmu.fmi3InstantiateCoSimulation(b"quiet", md.guid.encode(), b"", False, False, False, False,
                                                        None, 0, None, fmi3LogMessageCallback(),
                                                        fmi3IntermediateUpdateCallback())
        assert fmu.component
    ctl = Controller.__new__(Controller)   # drive the raw instance with the harness's helpers
    ctl.version, ctl.fmu = version, fmu
    fails(ctl.step, 0.0, T)                 # an error with nowhere to log it
    ctl.initialize(observe=(1, 3))
    ctl.set_inputs(*corrupt(("q", 0), math.nan))
    fails(ctl.step, 0.0, T)
    assert ctl.get_status() == 2
    # NULL instance pointers
    if version == 2:
        fails(fmu.fmi2DoStep, None, 0.0, T, 1)
        fmu.fmi2FreeInstance(None)
    else:
        fails(fmu.fmi3DoStep, None, 0.0, T, True, None, None, None, None)
        fmu.fmi3FreeInstance(None)
    fmu.freeInstance()


def test_wrong_instantiation_token_is_refused(unzipped, version):
    md = read_model_description(str(unzipped[version]))
    cls = FMU2Slave if version == 2 else FMU3Slave
    fmu = cls(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=str(unzipped[version]),
              modelIdentifier=md.coSimulation.modelIdentifier)
    messages = []
    if version == 2:
        with pytest.raises(Exception, match="instantiate"):
            fmu.instantiate()
    else:
        with pytest.raises(Exception, match="instantiate"):
            fmu.instantiate(logMessage=lambda env, status, cat, msg: messages.append(msg.decode()))
        assert "does not match this binary" in messages[-1]
    fmu.freeLibrary()


def test_messages_name_the_fmi_function_the_model_serves(make, version):
    """The model's messages begin with the FMI function of the call (fmucore's x->fn), not a made-up name."""
    ctl = make(initialize=False)
    fails(ctl.initialize, latency=1e-3)
    assert ctl.errors()[-1].startswith(f"fmi{version}ExitInitializationMode: "), ctl.errors()[-1]
    ctl = make(observe=(1, 3), **{"lambda": 5.0})
    fails(ctl.set_real, [variable("lambda").value_reference], [-1.0])
    assert ctl.errors()[-1].startswith("fmi2SetReal: " if version == 2 else "fmi3SetFloat64: "), ctl.errors()[-1]
    ctl.set_inputs(*valid_inputs())
    fails(ctl.step, 0.0, 0.5e-3)
    assert ctl.errors()[-1].startswith(f"fmi{version}DoStep: "), ctl.errors()[-1]
