"""The bare plant in C (benchmarks/bare_plant/bare_plant.c), the limit the benchmarks measure against: it steps
what the plant FMU steps, to the bit.

The C loop is MuJoCo alone under constant controls; the FMU also projects the command and re-syncs the drives'
references every ``drive_resync`` (plants/quattro_mujoco/drive.c), which changes the controls and the
integrators' state. With ``drive_resync = 0`` the FMU projects once, at the first step, and its controls stay
constant under a constant command: then the two must compute the same numbers.
"""
import shutil

import mujoco
import numpy as np
import pytest

from benchmarks import _bare_c
from cosim.kinematics import first_order
from tests.models.conftest import block, outputs, start_params

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")

START = np.array([0.1, 0.04, -0.93])
#: every parameter the FMU writes into its model, away from its default
ODD = {"rod_model": 1, "timestep": 0.001, "integrator": 0, "solver_iterations": 20, "solver_tolerance": 1e-8,
       "gravity": 9.7, "servo_kv": 60.0, "servo_ki": 3000.0, "servo_setpoint_weight": 0.7, "torque_limit": 100.0,
       "eq_solref": [0.002, 0.7], "eq_solimp": [0.999, 0.9999, 0.002, 0.4, 2.5]}
SETTINGS = pytest.mark.parametrize("settings", [{"rod_model": 0}, {"rod_model": 1}, ODD],
                                   ids=["centreline", "two-rods", "odd-parameters"])
_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


def _stepped(plant_factory, tmp_path, settings, steps):
    """A plant FMU driven ``steps`` physics steps at a constant command, the C loop's set-up of it, and the
    FMU's MuJoCo state and drive rates after those steps."""
    h = settings.get("timestep", 0.0005)
    fmu = plant_factory(step_s=h, drive_resync=0.0, **_bare_c.fmu_parameters(settings), **start_params(START))
    plant = _bare_c.fmu_plant(tmp_path, participant=fmu)
    y0 = outputs(fmu)
    # the helper reads the FMU's own state: its hinge angles are the q the FMU reports
    d = mujoco.MjData(plant.model)
    mujoco.mj_setState(plant.model, d, plant.state, _INTEGRATION)
    hinge = [plant.model.jnt_qposadr[mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_JOINT, f"q{i}")]
             for i in range(1, 5)]
    np.testing.assert_array_equal(d.qpos[hinge], block(y0, "q"))
    fmu.set_inputs(first_order(START)[2] @ np.array([0.04, 0.05, 0.03]))
    for k in range(steps):
        fmu.do_step(k * fmu.step_ns, fmu.step_ns)
    y = outputs(fmu)
    assert np.linalg.norm(block(y, "P") - START) > 5e-3          # it moved
    return plant, _bare_c.fmu_mujoco_state(fmu, plant.model), block(y, "drive_rate")


@SETTINGS
def test_the_c_loop_steps_what_the_plant_fmu_steps(plant_factory, tmp_path, settings):
    plant, fmu_state, rates = _stepped(plant_factory, tmp_path, settings, 300)
    out = _bare_c.run(plant, 300, 1, plant.ctrl(rates))
    assert out["warnings"] == 0 and len(out["wall_s"]) == 1
    # time, qpos, qvel, act, warm start, controls: every number the next step would start from
    assert out["state"].tobytes() == fmu_state.tobytes()


def test_mj_step_from_python_and_rollout_step_alike(plant_factory, tmp_path):
    """The two other loops the benchmarks time beside the C loop compute the same steps."""
    plant, fmu_state, rates = _stepped(plant_factory, tmp_path, {}, 200)
    ctrl = plant.ctrl(rates)
    fn, data = _bare_c.python_runner(plant, 200, ctrl)
    fn.prepare()
    fn()
    mine = np.empty(mujoco.mj_stateSize(plant.model, _INTEGRATION))
    mujoco.mj_getState(plant.model, data, mine, _INTEGRATION)
    assert mine.tobytes() == fmu_state.tobytes()
    roll, last = _bare_c.rollout_runner(plant, 200, ctrl)
    roll()
    full = np.empty(mujoco.mj_stateSize(plant.model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(plant.model, data, full, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    assert last["state"][0, -1].tobytes() == full.tobytes()


def test_repetitions_go_back_and_forth_from_the_start(tmp_path):
    """Every other repetition runs the negated controls from the same start: the third ends where the first does."""
    plant = _bare_c.fmu_plant(tmp_path)
    ctrl = plant.ctrl(first_order(np.array([0.0, 0.0, -0.85]))[2] @ np.array([0.06, -0.05, 0.058]))
    once, thrice, twice = (_bare_c.run(plant, 100, n, ctrl)["state"] for n in (1, 3, 2))
    assert once.tobytes() == thrice.tobytes()
    assert np.abs(twice - once).max() > 1e-3


def test_a_wrong_model_or_state_is_refused(tmp_path):
    plant = _bare_c.fmu_plant(tmp_path)
    with pytest.raises(_bare_c.BareCUnavailable, match="8 controls, 3 given"):
        _bare_c.run(plant, 10, 1, [0.0, 0.0, 0.0])
    plant.state_path.write_bytes(plant.state[:-1].tobytes())
    with pytest.raises(_bare_c.BareCUnavailable, match="integration state"):
        _bare_c.run(plant, 10, 1, np.zeros(8))


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="no valgrind")
def test_the_centre_line_takes_under_half_the_instructions_of_two_rods(tmp_path):
    counts = {}
    cmd = first_order(np.array([0.0, 0.0, -0.85]))[2] @ np.array([0.06, -0.05, 0.058])
    for rod_model in (0, 1):
        plant = _bare_c.fmu_plant(tmp_path / str(rod_model), {"rod_model": rod_model})
        counts[rod_model] = _bare_c.instructions_per_step(plant, plant.ctrl(cmd), nstep=100, warmup=20)
    assert 0 < counts[0] < 0.5 * counts[1]
