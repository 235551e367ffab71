"""The plant FMU (plants/quattro_mujoco): assembly, statics, drives, timing, states, errors, checked against
cosim.kinematics (numpy) and against MuJoCo's own Python bindings on the FMU's MJCF."""
import math
import os
import subprocess
import sys
import zipfile

import mujoco
import numpy as np
import pytest
from fmpy import extract

from cosim.errors import BadFMUError, FMUError, FMUSetupError
from cosim.kinematics import DEFAULT_GEOMETRY, first_order, inverse_kinematics, leg_directions
from cosim.models import ensure_fmu
from cosim.models.plant import SPEC
from tests.models.conftest import block, outputs, start_params

SIM1_START = (0.1, 0.04, -0.93)


def _reachable_starts(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        P = rng.uniform([-0.25, -0.25, -1.05], [0.25, 0.25, -0.65])
        try:
            inverse_kinematics(P)
            out.append(P)
        except ValueError:
            pass
    return out


def _null(P) -> np.ndarray:
    """The unit vector of null(J_inv^T) at P: torques along it push the legs against each other."""
    J_inv = first_order(np.asarray(P, dtype=float))[2]
    return np.linalg.svd(J_inv.T)[2][-1]


ROD_MODELS = pytest.mark.parametrize("rod_model", [0, 1], ids=["centreline", "two-rods"])


@ROD_MODELS
def test_it_assembles_at_the_start_it_is_given(plant_factory, version, rod_model):
    g = DEFAULT_GEOMETRY
    for P in _reachable_starts(8, seed=3):
        y = outputs(plant_factory(version=version, rod_model=rod_model, **start_params(P)))
        q = inverse_kinematics(P)
        np.testing.assert_allclose(block(y, "q"), q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(block(y, "u", (4, 3)), leg_directions(P, q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(block(y, "P"), P, rtol=0, atol=1e-12)
        assert y["residual"] < 1e-12 and y["tilt"] < 1e-12
        np.testing.assert_allclose(block(y, "quat"), [1, 0, 0, 0], atol=1e-15)
        poses = block(y, "body_pose", (13, 7))
        # the platform body's frame is at P, level
        np.testing.assert_allclose(poses[-1], [*P, 1, 0, 0, 0], rtol=0, atol=1e-12)
        # each rod tube starts at B_i -/+ (w/2) y_i and points along u_i, in either model
        u = leg_directions(P, q)
        for i in range(4):
            B = g.A[i] + g.l1 * (np.cos(q[i]) * g.e[i] + np.array([0.0, 0.0, np.sin(q[i])]))
            for j, side in enumerate((-1.0, 1.0)):
                frame = poses[4 + 2 * i + j]
                np.testing.assert_allclose(frame[:3], B + side * g.rod_spacing / 2 * g.y[i], rtol=0, atol=1e-12)
                R = np.empty(9)
                mujoco.mju_quat2Mat(R, frame[3:])
                np.testing.assert_allclose(R.reshape(3, 3)[:, 2], u[i], rtol=0, atol=1e-12)


@ROD_MODELS
def test_it_holds_still_under_gravity_with_no_internal_force(plant_factory, rod_model):
    plant = plant_factory(rod_model=rod_model, **start_params(SIM1_START))
    y0 = outputs(plant)
    tau_ff = np.array([plant._fmu.getReal([v])[0] for v in SPEC.value_references("gravity_torque")])
    worst = 0.0
    for k in range(2000):                                     # 1 s
        plant.do_step(k * plant.step_ns, plant.step_ns)
        worst = max(worst, outputs(plant)["residual"])
    y = outputs(plant)
    assert np.linalg.norm(block(y, "P") - SIM1_START) < 1e-8
    assert y["tilt"] < 1e-6 and worst < 1e-8
    np.testing.assert_allclose(block(y, "tau"), tau_ff, rtol=0, atol=1e-3)
    np.testing.assert_allclose(block(y0, "tau"), tau_ff, rtol=0, atol=1e-6)   # in equilibrium from the start
    # the static torques: the load of 4.6 kg, and none of it pushing legs against each other
    assert 1.5 < np.abs(tau_ff).min() and np.abs(tau_ff).max() < 3.5
    assert abs(_null(SIM1_START) @ tau_ff) < 1e-9


def _drive(plant, P0, velocity, seconds):
    """Command qdot = J_inv(P) v at every step (a consistent command); (P, tau, residual) per step."""
    P, taus, residuals = [], [], []
    y = outputs(plant)
    for k in range(int(round(seconds / (plant.step_ns * 1e-9)))):
        cmd = first_order(block(y, "P"))[2] @ velocity
        plant.set_inputs(cmd)
        plant.do_step(k * plant.step_ns, plant.step_ns)
        y = outputs(plant)
        P.append(block(y, "P"))
        taus.append(block(y, "tau"))
        residuals.append(y["residual"])
    return np.array(P), np.array(taus), np.array(residuals)


@ROD_MODELS
def test_the_drives_follow_a_consistent_command_and_squeeze_nothing(plant_factory, rod_model):
    P0 = np.array([0.0, 0.0, -0.85])
    v = np.array([0.06, -0.05, 0.058])
    v *= 0.1 / np.linalg.norm(v)                                          # 0.1 m/s
    plant = plant_factory(rod_model=rod_model, **start_params(P0))
    P, tau, residual = _drive(plant, P0, v, 0.3)
    h = plant.step_ns * 1e-9
    speed = np.diff(P, axis=0) / h
    late = speed[100:]                                                    # after 50 ms
    assert np.abs(late - v).max() < 0.004 * np.linalg.norm(v)
    internal = [abs(_null(p) @ t) for p, t in zip(P, tau)]
    # the closures lag the abrupt start by a few um (docs/plant.md), then hold to 1e-8 m
    assert max(internal) < 0.02 and residual.max() < 1e-5 and residual[100:].max() < 2e-8
    # without the re-sync the four references drift apart and the legs load each other
    loose = plant_factory(drive_resync=0.0, rod_model=rod_model, **start_params(P0))
    P2, tau2, _ = _drive(loose, P0, v, 0.3)
    assert max(abs(_null(p) @ t) for p, t in zip(P2[-100:], tau2[-100:])) > 10 * max(internal)


def test_a_long_step_is_its_physics_steps(plant_factory):
    """One doStep of 2 ms is four 0.5 ms physics steps: the same bits as four doSteps."""
    cmd = first_order(np.array(SIM1_START))[2] @ np.array([0.05, 0.0, 0.03])
    a = plant_factory(step_s=0.002, **start_params(SIM1_START))
    b = plant_factory(step_s=0.0005, **start_params(SIM1_START))
    for k in range(10):
        a.set_inputs(cmd)
        a.do_step(k * a.step_ns, a.step_ns)
        for j in range(4):
            b.set_inputs(cmd)
            b.do_step((4 * k + j) * b.step_ns, b.step_ns)
        ya, yb = outputs(a), outputs(b)
        assert np.array(list(ya.values())).tobytes() == np.array(list(yb.values())).tobytes()


def _mujoco_state_of(plant, model):
    """MuJoCo's integration state and sensors inside the plant FMU, from its serialized FMU state (the
    state ends with them, plants/quattro_mujoco/plant.c save_state)."""
    fmu = plant._fmu
    state = fmu.getFMUstate()
    data = bytes(fmu.serializeFMUstate(state))
    fmu.freeFMUstate(state)
    n = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION)
    tail = np.frombuffer(data[len(data) - 8 * (n + model.nsensordata):], dtype=np.float64)
    return tail[:n].copy()


@pytest.mark.parametrize("rod_model, mjcf", [(0, "quattro.xml"), (1, "quattro_two_rods.xml")],
                         ids=["centreline", "two-rods"])
def test_the_fmu_and_the_python_bindings_step_the_same_mjcf_alike(plant_factory, tmp_path, rod_model, mjcf):
    """From the same state, with the same controls, the FMU and mujoco's Python bindings stepping its
    resources/ MJCF give the same trajectory, bit for bit, across drive re-syncs."""
    plant = plant_factory(rod_model=rod_model, **start_params(SIM1_START))
    unzipped = extract(str(plant.path), unzipdir=str(tmp_path / "fmu"))
    model = mujoco.MjModel.from_xml_path(os.path.join(unzipped, "resources", mjcf))
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, _mujoco_state_of(plant, model), mujoco.mjtState.mjSTATE_INTEGRATION)
    # the FMU's parameters are the MJCF's defaults; its feed-forward goes where the FMU puts it
    hinge = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"q{i}")] for i in range(1, 5)]
    act_int = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"drive{i}_int") for i in range(1, 5)]
    act_vel = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"drive{i}_vel") for i in range(1, 5)]
    tau_ff = [plant._fmu.getReal([v])[0] for v in SPEC.value_references("gravity_torque")]
    ki = model.actuator_gainprm[act_int[0], 0]
    for i in range(4):
        model.actuator_biasprm[act_int[i], 0] = ki * data.qpos[hinge[i]] + tau_ff[i]
    adr = model.actuator_actadr[act_int]
    cmd = first_order(np.array(SIM1_START))[2] @ np.array([0.04, 0.05, 0.03])
    for k in range(60):                                       # 30 ms: two re-syncs of the drives
        plant.set_inputs(cmd)
        plant.do_step(k * plant.step_ns, plant.step_ns)
        y = outputs(plant)
        data.ctrl[act_int] = data.ctrl[act_vel] = block(y, "drive_rate")
        data.act[adr] = block(y, "drive_offset")
        mujoco.mj_step(model, data)
        mine = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION))
        mujoco.mj_getState(model, data, mine, mujoco.mjtState.mjSTATE_INTEGRATION)
        # time, qpos, qvel, act, warm start, controls, ...: every number the next step starts from
        assert _mujoco_state_of(plant, model).tobytes() == mine.tobytes(), f"step {k}"


def test_the_two_rod_models_move_alike(plant_factory):
    """The centre line is the two rods of an ideal parallelogram: a driven second of motion ends within
    a micrometre of the two-rod model (docs/plant.md has the study)."""
    P0 = np.array([0.1, 0.04, -0.93])
    v = np.array([-0.05, -0.1, 0.09])
    ends = []
    for rod_model in (0, 1):
        plant = plant_factory(rod_model=rod_model, **start_params(P0))
        P, tau, _ = _drive(plant, P0, v, 1.0)
        ends.append((P[-1], tau[-1]))
    assert np.linalg.norm(ends[0][0] - ends[1][0]) < 2e-6
    np.testing.assert_allclose(ends[0][1], ends[1][1], rtol=0, atol=0.02)


def test_fmu_states_restore_the_run_exactly(plant_factory, version):
    cmd = first_order(np.array(SIM1_START))[2] @ np.array([0.05, 0.02, -0.03])
    plant = plant_factory(version=version, **start_params(SIM1_START))
    fmu = plant._fmu

    def run(k0, n):
        for k in range(k0, k0 + n):
            plant.set_inputs(cmd)
            plant.do_step(k * plant.step_ns, plant.step_ns)
        return np.array(list(outputs(plant).values()))
    run(0, 30)
    saved = fmu.getFMUState() if version == 3 else fmu.getFMUstate()
    blob = fmu.serializeFMUState(saved) if version == 3 else fmu.serializeFMUstate(saved)
    first = run(30, 50)
    (fmu.setFMUState if version == 3 else fmu.setFMUstate)(saved)
    assert run(30, 50).tobytes() == first.tobytes()
    # serialized, into another instance
    other = plant_factory(version=version, **start_params(SIM1_START))
    state = (other._fmu.deserializeFMUState if version == 3 else other._fmu.deSerializeFMUstate)(blob)
    (other._fmu.setFMUState if version == 3 else other._fmu.setFMUstate)(state)
    plant = other
    assert run(30, 50).tobytes() == first.tobytes()


def test_outputs_read_in_initialization_mode_change_nothing_of_the_run(tmp_path):
    """A read in Initialization Mode sets the robot up; leaving the mode then sets it up again only if a
    variable was set since: either way the run is the one of an importer that never read there."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave
    path = str(ensure_fmu("quattro_mujoco", 2, quiet=True))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(path, unzipdir=str(tmp_path / "fmu"))
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    cmd = [vr[f"qdot_cmd[{i}]"] for i in range(1, 5)]
    start = [vr[f"start[{k}]"] for k in range(1, 4)]
    other = [0.05, -0.03, -0.9]

    def run(reads, start_at, set_after_read=None):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="quattro_mujoco",
                        instanceName="plant")
        fmu.instantiate()
        try:
            fmu.setupExperiment(startTime=0.0)
            fmu.setReal(start, start_at)
            fmu.enterInitializationMode()
            if reads:
                fmu.getReal(outs)
            if set_after_read is not None:
                fmu.setReal(start, set_after_read)
            fmu.exitInitializationMode()
            rows = [fmu.getReal(outs)]
            for k in range(20):
                fmu.setReal(cmd, [0.1, -0.05, 0.02, 0.04])
                fmu.doStep(k * 0.0005, 0.0005)
                rows.append(fmu.getReal(outs))
            return np.array(rows)
        finally:
            fmu.terminate()
            fmu.freeInstance()

    quiet = run(False, list(SIM1_START))
    assert run(True, list(SIM1_START)).tobytes() == quiet.tobytes()
    assert run(True, list(SIM1_START), set_after_read=other).tobytes() == run(False, other).tobytes()


@pytest.mark.parametrize("params, words", [
    ({"timestep": 0.0}, "timestep = 0 s must be a positive whole number of nanoseconds"),
    ({"integrator": 1}, "RK4 cannot run split steps"),
    ({"eq_solimp[1]": 1.5}, "0 < dmin <= dmax < 1"),
    ({"servo_setpoint_weight": 2.0}, "servo_setpoint_weight = 2 must lie in [0, 1]"),
    ({"torque_limit": -1.0}, "torque_limit = -1 N.m must be positive"),
    ({"start[3]": -2.0}, "start = (0, 0, -2) m is out of reach of leg 1"),
    ({"drive_resync": 1e-10}, "drive_resync = 1e-10 s must be >= 0 (0: never) and a whole number of nanoseconds"),
], ids=["timestep", "rk4", "solimp", "weight", "limit", "reach", "resync"])
def test_bad_parameters_are_refused_when_it_is_set_up(plant_factory, params, words):
    plant = plant_factory(initialize=False, **params)
    with pytest.raises(FMUSetupError) as info:
        plant.initialize(0)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_bad_commands_and_steps_are_errors_with_reasons(plant_factory):
    plant = plant_factory(step_s=0.0005)
    with pytest.raises(FMUError) as info:
        plant.do_step(0, 300_000)
    assert "the communication step 0.0003 s is not a whole number of physics steps (timestep 0.0005 s)" \
        in str(info.value)
    plant.set_inputs(np.array([0.0, math.nan, 0.0, 0.0]))
    with pytest.raises(FMUError, match=r"qdot_cmd\[2\] = nan rad/s is not a finite rate"):
        plant.do_step(0, plant.step_ns)


def test_an_unstable_plant_is_an_error_and_the_host_goes_on(plant_factory):
    """Drives far too stiff for the step: MuJoCo's warning counters (it resets a blown-up state) stop the run
    with what MuJoCo reported, as an FMI error; this process, MuJoCo's Python bindings included, goes on."""
    plant = plant_factory(step_s=0.005, timestep=0.005, servo_kv=1e7, servo_ki=1e9, integrator=0,
                          torque_limit=1e12, **start_params(SIM1_START))
    cmd = first_order(np.array(SIM1_START))[2] @ np.array([0.5, 0.0, 0.0])
    with pytest.raises(FMUError) as info:
        for k in range(400):
            plant.set_inputs(cmd)
            plant.do_step(k * plant.step_ns, plant.step_ns)
    message = str(info.value)
    assert "MuJoCo reported a bad acceleration (NaN or > 1e10) at dof 0 (joint q1)" in message, message
    assert "the simulation is unstable" in message
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='1'/></body>"
                                           "</worldbody></mujoco>")
    mujoco.mj_step(model, mujoco.MjData(model))


def test_a_mujoco_error_is_an_fmi_error_not_an_exit(tmp_path):
    """A model (two rods) whose arena fits the implicitfast integrator but not the implicit one: the first step
    with integrator 2 makes mju_error fire inside mj_step. The FMU returns an error with MuJoCo's message, writes no
    MUJOCO_LOG.TXT, and the process lives on, its MuJoCo bindings too."""
    src = ensure_fmu("quattro_mujoco", 2, quiet=True)
    small = tmp_path / "small.fmu"
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(small, "w") as b:
        for item in a.infolist():
            data = a.read(item)
            if item.filename == "resources/quattro_two_rods.xml":
                data = data.replace(b"<worldbody>", b"<size memory=\"32K\"/>\n  <worldbody>", 1)
            b.writestr(item, data)
    code = ("from cosim.master.fmu import FMUParticipant\n"
            f"p = FMUParticipant({str(small)!r}, 'plant', step_ns=500000, parameters={{'integrator': 2, 'rod_model': 1}})\n"
            "p.initialize(0)\n"
            "try:\n    p.do_step(0, 500000)\nexcept Exception as exc:\n    print('refused:', exc)\n"
            "import mujoco\n"
            "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
            "mujoco.mj_step(m, mujoco.MjData(m)); print('alive')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "refused:" in out.stdout and "MuJoCo failed: mj_stackAlloc: out of memory" in out.stdout, out.stdout
    assert out.stdout.rstrip().endswith("alive")
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_it_runs_in_fmpy_with_no_mujoco_package_and_its_own_libmujoco(tmp_path):
    """simulate_fmu in a process where `import mujoco` is impossible: the FMU loads the libmujoco it carries."""
    fmu = ensure_fmu("quattro_mujoco", 3, quiet=True)
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "import fmpy\n"
            "seen = []\n"
            "def look(time, recorder):\n"
            "    seen.extend(l.split()[-1] for l in open('/proc/self/maps') if 'libmujoco' in l)\n"
            "    return True\n"
            f"r = fmpy.simulate_fmu({str(fmu)!r}, stop_time=0.05, step_size=0.0005, output=['P[3]', 'residual'],\n"
            "                       step_finished=look)\n"
            "print(r['P[3]'][-1], r['residual'].max(), seen[0])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    z, residual, lib = out.stdout.split()
    assert abs(float(z) + 0.85) < 1e-6 and float(residual) < 1e-8
    assert "binaries/x86_64-linux/libmujoco" in lib and "site-packages/mujoco" not in lib


def test_a_missing_model_is_refused_at_instantiation(tmp_path):
    src = ensure_fmu("quattro_mujoco", 2, quiet=True)
    stripped = tmp_path / "stripped.fmu"
    with zipfile.ZipFile(src) as a, zipfile.ZipFile(stripped, "w") as b:
        for item in a.infolist():
            if item.filename != "resources/quattro.xml":
                b.writestr(item, a.read(item))
    from cosim.master.fmu import FMUParticipant
    p = FMUParticipant(stripped, "plant", step_ns=500_000)
    with pytest.raises(BadFMUError, match="cannot load the model"):
        p.initialize(0)
    p.terminate()
