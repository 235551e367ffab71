"""The bare plant in C: build, run and count benchmarks/bare_plant/bare_plant.c.

The program is MuJoCo's ``mj_step`` in a C loop over a model file, the floor
under any co-simulation of that model. What it steps is the plant FMU's own
model (:func:`fmu_plant`): the MJCF of the built FMU's ``resources/`` for the
chosen ``rod_model``, with the parameters the FMU writes into it when it
initialises, from the MuJoCo state the FMU's first step starts from. It is
built on first use with cmake against the libmujoco of the installed mujoco
wheel (the library the FMU carries), into a cache directory keyed by the
source, the mujoco version and the platform (nothing built is committed).

Besides it, :func:`rollout_runner` times ``mujoco.rollout`` (MuJoCo's own C
loop over mj_step, one Python call per rollout) as a second witness of the
same floor, and :func:`instructions_per_step` counts the instructions of one
``mj_step`` with ``valgrind --tool=callgrind``: the figure that does not
drift with the machine's load.
"""
from __future__ import annotations

import hashlib
import json
import platform
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

SOURCE_DIR = Path(__file__).resolve().parent / "bare_plant"
SOURCES = ("bare_plant.c", "CMakeLists.txt")
LEGS = 4
_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


class BareCUnavailable(RuntimeError):
    """The C bare plant cannot be built or run here (no cmake, no compiler, no valgrind)."""


def _library() -> Path:
    from cosim.models.quattro_mjcf import mujoco_library
    return mujoco_library()


def _cache_dir() -> Path:
    from cosim.native import cache_dir
    return cache_dir().parent / "bench"


def executable_path() -> Path:
    h = hashlib.sha256()
    for name in SOURCES:
        h.update((SOURCE_DIR / name).read_bytes())
    h.update(f"{mujoco.__version__}-{_library()}-{sys.platform}-{platform.machine()}".encode())
    return _cache_dir() / f"bare_plant-{h.hexdigest()[:16]}"


def build(quiet: bool = True) -> Path:
    """The built program's path (built now if it is not in the cache)."""
    from cosim.models.build import cmake_project
    target = executable_path()
    if target.is_file():
        return target
    if not quiet:
        print(f"building the C bare plant into {target.parent} ...", file=sys.stderr)
    library = _library()
    return cmake_project(SOURCE_DIR, target, "bare_plant", "the C bare plant", BareCUnavailable,
                         (f"-DMUJOCO_LIBRARY={library}", f"-DMUJOCO_INCLUDE={library.parent / 'include'}"))


# ------------------------------------------------------------------ the plant FMU's model and state
def fmu_parameters(settings=None, start=None) -> dict:
    """Plant FMU parameters by modelDescription name from settings such as ``{"eq_solref": [0.002, 0.7]}``.

    A vector setting becomes its elements (``eq_solref[1]``, ...), as a scenario's ``plant.*`` keys do
    (cosim.simulation.plant_parameters); ``start`` (m) becomes ``start[1..3]``.
    """
    out = {}
    if start is not None:
        out.update({f"start[{j + 1}]": float(v) for j, v in enumerate(start)})
    for key, value in (settings or {}).items():
        if isinstance(value, (list, tuple, np.ndarray)):
            out.update({f"{key}[{k + 1}]": float(v) for k, v in enumerate(value)})
        else:
            out[key] = value
    return out


def fmu_mujoco_state(participant, model: mujoco.MjModel) -> np.ndarray:
    """MuJoCo's integration state inside a plant FMU (mjSTATE_INTEGRATION), from its serialized FMU state.

    The plant's FMU state ends with that state and the sensors (plants/quattro_mujoco/plant.c,
    save_state); the participant has no public way to the FMU's states, hence ``_fmu``.
    """
    fmu = participant._fmu
    handle = fmu.getFMUstate() if participant.fmi_version == "2.0" else fmu.getFMUState()
    try:
        data = bytes(fmu.serializeFMUstate(handle) if participant.fmi_version == "2.0"
                     else fmu.serializeFMUState(handle))
    finally:
        fmu.freeFMUstate(handle) if participant.fmi_version == "2.0" else fmu.freeFMUState(handle)
    n = mujoco.mj_stateSize(model, _INTEGRATION)
    tail = np.frombuffer(data[len(data) - 8 * (n + model.nsensordata):], dtype=np.float64)
    return tail[:n].copy()


def _read(participant, names) -> dict:
    """Parameter values of an initialised plant FMU, read back from it (the defaults included)."""
    from cosim.models.plant import SPEC
    fmu = participant._fmu
    v2 = participant.fmi_version == "2.0"
    out = {}
    for name in names:
        vrs = SPEC.value_references(name)
        if SPEC.block(name).type == "Int32":
            values = fmu.getInteger(vrs) if v2 else fmu.getInt32(vrs)
        else:
            values = fmu.getReal(vrs) if v2 else fmu.getFloat64(vrs)
        out[name] = np.array(values)
    return out


@dataclass
class FMUPlant:
    """The plant FMU's MuJoCo model and start state, as files the C program loads.

    model: the FMU's resources/ MJCF compiled, with what the FMU writes into it at
    initialisation (its parameters: options, closures, drive gains and torque limit,
    and the feed-forward gravity_torque in the integrator actuators' biasprm[0]);
    model_path: that model as .mjb (mj_saveModel: every number as it is in memory);
    state, state_path: the integration state the FMU's first step starts from.
    act_int, act_vel: the two actuator groups of the drives, by leg.
    """

    model: mujoco.MjModel
    model_path: Path
    state: np.ndarray
    state_path: Path
    timestep_s: float
    act_int: list
    act_vel: list
    gravity_torque: np.ndarray
    mjcf_path: Path

    def ctrl(self, rates) -> np.ndarray:
        """The controls of the model for the drives' rates (rad/s, per leg): both actuator groups get them.

        In the FMU a drive's two actuators get the same projected command (plant.c, do_step).
        """
        ctrl = np.zeros(self.model.nu)
        ctrl[self.act_int] = rates
        ctrl[self.act_vel] = rates
        return ctrl


def fmu_plant(directory, settings=None, start=(0.0, 0.0, -0.85), fmi_version: int = 2,
              participant=None) -> FMUPlant:
    """The plant FMU's model and initial state, at FMU parameters ``settings``, for the C loop.

    Initialises a plant FMU (or takes the initialised ``participant``), reads its parameters back and its
    MuJoCo state, loads the MJCF its ``rod_model`` names from its resources/, and writes into that
    model what plants/quattro_mujoco/plant.c apply_parameters writes (tests/models/test_bare_c.py checks,
    to the bit, that the result steps as the FMU steps). The files go to ``directory``.
    """
    from cosim.master.fmu import FMUParticipant
    from cosim.models import ensure_fmu
    from cosim.models.quattro_mjcf import MJCF_FILES, ROD_MODELS
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    own = participant is None
    if own:
        params = fmu_parameters(settings, start)
        step_ns = int(round(float(params.get("timestep", _default("timestep"))) * 1e9))
        participant = FMUParticipant(ensure_fmu("quattro_mujoco", fmi_version, quiet=True), "plant",
                                     step_ns=step_ns, parameters=params)
        participant.initialize(0)
    try:
        p = _read(participant, ("rod_model", "timestep", "integrator", "solver_iterations", "solver_tolerance",
                                "gravity", "servo_kv", "servo_ki", "servo_setpoint_weight", "torque_limit",
                                "eq_solref", "eq_solimp", "gravity_torque"))
        name = {v: k for k, v in ROD_MODELS.items()}[int(p["rod_model"][0])]
        mjcf_path = directory / MJCF_FILES[name]
        mjcf_path.write_bytes(participant.resource(MJCF_FILES[name]))
        m = mujoco.MjModel.from_xml_path(str(mjcf_path))
        state = fmu_mujoco_state(participant, m)
    finally:
        if own:
            participant.terminate()

    def ids(kind, fmt):
        return [mujoco.mj_name2id(m, kind, fmt.format(i + 1)) for i in range(LEGS)]
    act_int = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, "drive{}_int")
    act_vel = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, "drive{}_vel")
    hinge = ids(mujoco.mjtObj.mjOBJ_JOINT, "q{}")
    # plant.c apply_parameters, number for number (the start state's hinge angles are its q0)
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, _INTEGRATION)
    scalar = {k: v[0] for k, v in p.items()}
    m.opt.timestep = scalar["timestep"]
    m.opt.integrator = int(scalar["integrator"])
    m.opt.iterations = int(scalar["solver_iterations"])
    m.opt.tolerance = scalar["solver_tolerance"]
    m.opt.gravity[:] = (0.0, 0.0, -scalar["gravity"])
    m.eq_solref[:] = p["eq_solref"]
    m.eq_solimp[:] = p["eq_solimp"]
    ki, kv, b, limit = scalar["servo_ki"], scalar["servo_kv"], scalar["servo_setpoint_weight"], scalar["torque_limit"]
    for i in range(LEGS):
        a, v, j = act_int[i], act_vel[i], hinge[i]
        q0 = d.qpos[m.jnt_qposadr[j]]
        m.actuator_gainprm[a, 0] = ki
        m.actuator_biasprm[a, 0] = ki * q0 + p["gravity_torque"][i]
        m.actuator_biasprm[a, 1] = -ki
        m.actuator_gainprm[v, 0] = b * kv
        m.actuator_biasprm[v, 1] = 0.0
        m.actuator_biasprm[v, 2] = -kv
        m.jnt_actfrclimited[j] = 1
        m.jnt_actfrcrange[j] = (-limit, limit)
    model_path = directory / (mjcf_path.stem + ".mjb")
    mujoco.mj_saveModel(m, str(model_path), None)
    state_path = directory / (mjcf_path.stem + ".state")
    state.astype(np.float64).tofile(state_path)
    return FMUPlant(m, model_path, state, state_path, float(scalar["timestep"]), act_int, act_vel,
                    p["gravity_torque"].copy(), mjcf_path)


def _default(name: str):
    from cosim.models.quattro_mjcf import PHYSICS
    return PHYSICS[name]


# ------------------------------------------------------------------ running it
def run(plant: FMUPlant, nstep: int, reps: int, ctrl) -> dict:
    """Run the program: ``wall_s`` (reps,) s of nstep steps each, ``state`` after the last repetition."""
    exe = build()
    args = [str(exe), str(plant.model_path), str(plant.state_path), str(int(nstep)), str(int(reps))]
    args += [repr(float(c)) for c in ctrl]
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        raise BareCUnavailable(f"the C bare plant failed: {r.stderr.strip()}")
    out = json.loads(r.stdout)
    out["state"] = np.array(out["state"])
    return out


def runner(plant: FMUPlant, nstep: int, ctrl, store: list):
    """A callable for benchmarks._timing.interleaved: one C repetition per call.

    The process start is outside the figure: the program times its own loop and
    the callable appends that time to ``store`` (the caller's wall time of the
    call also includes loading the model, which a run pays once). The direction
    reverses at every call, so that the platform goes back and forth.
    """
    build()
    sign = {"s": -1.0}

    def fn():
        sign["s"] = -sign["s"]
        store.append(run(plant, nstep, 1, sign["s"] * np.asarray(ctrl))["wall_s"][0])
    return fn


def python_runner(plant: FMUPlant, nstep: int, ctrl):
    """``mj_step`` called from Python on the same model and state, doing what the C program does.

    Returns (fn, data): fn.prepare (untimed) resets to the start state with the next direction's controls.
    """
    m = plant.model
    d = mujoco.MjData(m)
    step = mujoco.mj_step
    ctrl = np.asarray(ctrl, dtype=float)
    sign = {"s": -1.0}

    def prepare():
        mujoco.mj_resetData(m, d)
        mujoco.mj_setState(m, d, plant.state, _INTEGRATION)
        sign["s"] = -sign["s"]
        d.ctrl[:] = sign["s"] * ctrl

    def fn():
        for _ in range(nstep):
            step(m, d)
    fn.prepare = prepare
    return fn, d


def rollout_runner(plant: FMUPlant, nstep: int, ctrl):
    """A callable timing ``mujoco.rollout`` of nstep steps from the start state at constant ctrl.

    One Python call, then MuJoCo's C loop over mj_step; the outputs (state and
    sensors of every step) are preallocated, so the call is the loop.
    Returns (fn, last) where ``last["state"]`` holds the full-physics states of the last call.
    """
    from mujoco import rollout
    model = plant.model
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, plant.state, _INTEGRATION)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty((1, mujoco.mj_stateSize(model, spec)))
    mujoco.mj_getState(model, data, x0[0], spec)
    controls = np.tile(np.asarray(ctrl, dtype=float), (1, nstep, 1))
    state = np.empty((1, nstep, x0.shape[1]))
    sensors = np.empty((1, nstep, model.nsensordata))
    # the full-physics state leaves out the warm start: hand over the FMU's
    warmstart = plant_warmstart(plant)[None, :]
    pool = rollout.Rollout(nthread=0)
    last = {"state": state}

    def fn():
        # the direction reverses at every call, as in the C program
        np.negative(controls, out=controls)
        pool.rollout([model], [data], nstep=nstep, control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
                     initial_state=x0, control=controls, state=state, sensordata=sensors,
                     initial_warmstart=warmstart, chunk_size=1, skip_checks=True)
    controls *= -1.0        # so that the first call runs with +ctrl
    fn.pool = pool          # the pool lives as long as the callable
    return fn, last


def plant_warmstart(plant: FMUPlant) -> np.ndarray:
    """qacc_warmstart of the start state."""
    d = mujoco.MjData(plant.model)
    mujoco.mj_setState(plant.model, d, plant.state, _INTEGRATION)
    return d.qacc_warmstart.copy()


def instructions_per_step(plant: FMUPlant, ctrl, nstep: int = 400, warmup: int = 100) -> float:
    """Instructions executed inside ``mj_step``, per step (callgrind, Ir).

    Counts only inside mj_step (``--toggle-collect``), so loading the model is
    excluded; ``warmup`` steps run first and the count is the difference between
    nstep + warmup and warmup steps, so the first steps' transient (the
    velocity step of the command from rest) is excluded too.
    """
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        raise BareCUnavailable("valgrind not found")
    exe = build()

    def count(n):
        with tempfile.TemporaryDirectory() as work:
            out = Path(work) / "callgrind.out"
            args = [valgrind, "--tool=callgrind", f"--callgrind-out-file={out}", "--toggle-collect=mj_step",
                    str(exe), str(plant.model_path), str(plant.state_path), str(n), "1"]
            args += [repr(float(c)) for c in ctrl]
            r = subprocess.run(args, capture_output=True, text=True)
            if r.returncode != 0:
                raise BareCUnavailable(f"callgrind failed: {r.stderr.strip()[-500:]}")
            text = out.read_text()
        m = re.search(r"^summary:\s+(\d+)", text, re.M) or re.search(r"^totals:\s+(\d+)", text, re.M)
        if m is None:
            raise BareCUnavailable("callgrind wrote no instruction total")
        return int(m.group(1))
    return (count(nstep + warmup) - count(warmup)) / nstep
