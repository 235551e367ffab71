"""The bare plant: wall time of the Quattro's physics per simulated second, against MuJoCo in a C loop.

The physical limit is MuJoCo stepping the plant FMU's own model in a C loop
(``bare_plant_c_s_per_sim_s``: benchmarks/bare_plant/bare_plant.c, built on
first use against the wheel's libmujoco), at the shipped settings (the FMU's
parameter defaults, the centre-line model), from the state the FMU starts
from (benchmarks._bare_c.fmu_plant: the FMU's MJCF with what the FMU writes
into it, tests/models/test_bare_c.py checks the steps to the bit). Beside it,
in the same interleaved repetitions so that the machine's load hits all alike:

* the same model stepped by ``mujoco.rollout`` (MuJoCo's own C loop, one call
  from Python; ``bare_plant_rollout_s_per_sim_s``) and by ``mj_step`` called
  from Python (``bare_plant_python_s_per_sim_s``);
* the plant FMU itself, stepped from Python the way the Python engine steps it
  (per physics step: set_inputs, do_step, get_outputs;
  ``plant_participant_s_per_sim_s_<step>``) and by the compiled engine (a
  system of the plant FMU fed a constant command by a table, run by
  cosim.master.Execution on engine "compiled"; ``plant_compiled_s_per_sim_s_<step>``,
  its stepping without the run's start and stop);
* the two-rod model (``rod_model = 1``, the plant before the physics study) in
  the three MuJoCo loops (suffix ``_two_rods``).

Ratios (``..._over_c...``) are medians of per-repetition ratios against the C
loop of the same step and model. The instructions of one ``mj_step``
(callgrind, ``mj_step_instructions``, ``mj_step_instructions_two_rods``) are the
figure that does not drift with the load.

The drives are commanded with a constant consistent qdot (qdot = J_inv tau_p,
|tau_p| = 0.1 m/s) from rest, as in a driven run; both actuators of a drive get
it (in the C and Python loops the FMU's gravity feed-forward is in the model,
its re-sync of the drives every 10 ms is not: the FMU loops do that work too).
The direction reverses at every repetition so that the platform stays in the
workspace. Also measured: the cost of each FMU call in a running plant.
"""
from __future__ import annotations

import math
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from benchmarks import _bare_c
from benchmarks._timing import interleaved, median_ratio, summary
from cosim.kinematics import first_order

_START = (0.0, 0.0, -0.85)
_TAU_P = np.array([0.06, -0.05, 0.058])
_COMMAND_NS = 1_000_000          # the controller's rate in the co-simulation, 1 kHz
_STEPS = ((0.0005, "0.5ms"), (0.001, "1ms"))


def _command() -> np.ndarray:
    """The benchmark's joint-rate command (rad/s): J_inv(start) tau_p, |tau_p| = 0.1 m/s."""
    return first_order(np.asarray(_START))[2] @ (0.1 * _TAU_P / np.linalg.norm(_TAU_P))


def bare_plant(directory, settings=None) -> tuple[_bare_c.FMUPlant, np.ndarray]:
    """The plant FMU's model at the benchmark's start, and the 8 controls its drives get for the command."""
    plant = _bare_c.fmu_plant(directory, settings, start=_START)
    return plant, plant.ctrl(_command())


def _fmu(timestep_s: float, **parameters):
    from cosim.master.fmu import FMUParticipant
    from cosim.models import ensure_fmu
    params = _bare_c.fmu_parameters(parameters, _START)
    params["timestep"] = timestep_s
    return FMUParticipant(ensure_fmu("quattro_mujoco", 2, quiet=True), "plant",
                          step_ns=int(round(timestep_s * 1e9)), parameters=params)


def fmu_python(timestep_s: float, sim_s: float):
    """The plant FMU stepped from Python at its physics step, as the Python engine exchanges with it.

    prepare (untimed): a fresh FMU initialised at the start, the next direction's command.
    """
    n = int(round(sim_s / timestep_s))
    state = {"sign": -1.0}

    def prepare():
        if "plant" in state:
            state["plant"].terminate()
        plant = _fmu(timestep_s)
        plant.initialize(0)
        state["plant"] = plant
        state["sign"] = -state["sign"]
        state["out"] = np.empty(len(plant.outputs))
        state["cmd"] = state["sign"] * _command()

    def fn():
        plant, out, cmd = state["plant"], state["out"], state["cmd"]
        dt, set_inputs, do_step, get_outputs = plant.step_ns, plant.set_inputs, plant.do_step, plant.get_outputs
        t = 0
        for _ in range(n):
            set_inputs(cmd)
            do_step(t, dt)
            get_outputs(out)
            t += dt
    fn.prepare = prepare
    fn.state = state
    return fn


def fmu_compiled(timestep_s: float, sim_s: float, store: list):
    """The plant FMU and a constant command (a table at 1 kHz) on the compiled engine.

    Appends to ``store`` the run's stepping, without its start (initialising the FMU) and stop.
    """
    from cosim.master import Connection, Execution, System
    from cosim.master.sources import constant_source
    pending = {"sign": -1.0}

    def prepare():
        plant = _fmu(timestep_s)
        pending["sign"] = -pending["sign"]
        table = constant_source("command", plant.inputs, pending["sign"] * _command(), step_ns=_COMMAND_NS)
        system = System([table, plant], [Connection("command", p.name, "plant", p.name) for p in plant.inputs])
        pending["run"] = Execution(system, engine="compiled")

    def fn():
        execution = pending.pop("run")
        r = execution.run(int(round(sim_s * 1e9)), handle_sigint=False)
        if not r.completed:
            raise RuntimeError(f"the plant FMU's run stopped: {r.stop_reason}")
        store.append(r.wall_s - r.start_s - r.stop_s)
    fn.prepare = prepare
    return fn


def _loops(sim_s: float, reps: int, work: Path) -> dict:
    """Every loop of the module, interleaved in one set; their times per simulated second and the ratios."""
    fns, c_times, plants, compiled = {}, {}, {}, {}
    for suffix, settings in (("", {}), ("_two_rods", {"rod_model": 1})):
        plant, ctrl = bare_plant(work / (suffix or "shipped"), settings)
        nstep = int(round(sim_s / plant.timestep_s))
        plants[suffix] = (plant, ctrl, nstep)
        c_times[suffix] = []
        fns[f"c{suffix}"] = _bare_c.runner(plant, nstep, ctrl, c_times[suffix])
        fns[f"rollout{suffix}"] = _bare_c.rollout_runner(plant, nstep, ctrl)[0]
        fns[f"python{suffix}"] = _bare_c.python_runner(plant, nstep, ctrl)[0]
    for timestep_s, label in _STEPS:
        if timestep_s != 0.0005:   # the shipped model at another step: the C loop of that step
            plant, ctrl = bare_plant(work / label, {"timestep": timestep_s})
            nstep = int(round(sim_s / timestep_s))
            c_times[label] = []
            fns[f"c_{label}"] = _bare_c.runner(plant, nstep, ctrl, c_times[label])
        fns[f"fmu_python_{label}"] = fmu_python(timestep_s, sim_s)
        compiled[label] = []
        fns[f"fmu_compiled_{label}"] = fmu_compiled(timestep_s, sim_s, compiled[label])
    try:
        times = interleaved(fns, reps)
    finally:
        for name, fn in fns.items():
            plant = getattr(fn, "state", {}).get("plant")
            if plant is not None:
                plant.terminate()
    out = {}
    scale = 1 / sim_s
    for suffix, (plant, ctrl, nstep) in plants.items():
        c = c_times[suffix]
        out[f"bare_plant_c_s_per_sim_s{suffix}"], out[f"bare_plant_c_s_per_sim_s{suffix}_spread"] = summary(c, scale)
        out[f"bare_plant_rollout_s_per_sim_s{suffix}"] = summary(times[f"rollout{suffix}"], scale)[0]
        out[f"bare_plant_python_s_per_sim_s{suffix}"], out[f"bare_plant_python_s_per_sim_s{suffix}_spread"] = \
            summary(times[f"python{suffix}"], scale)
        out[f"bare_plant_python_over_c{suffix}"] = median_ratio(times[f"python{suffix}"], c)
        out[f"bare_plant_rollout_over_c{suffix}"] = median_ratio(times[f"rollout{suffix}"], c)
        out[f"mj_step_c_us{suffix}"] = summary(c, 1e6 / nstep)[0]
    # per simulated second at the same step, the two-rod model against the shipped one
    out["bare_plant_c_two_rods_over_shipped"] = median_ratio(c_times["_two_rods"], c_times[""])
    for timestep_s, label in _STEPS:
        c = c_times[""] if timestep_s == 0.0005 else c_times[label]
        if timestep_s != 0.0005:
            out[f"bare_plant_c_s_per_sim_s_{label}"], out[f"bare_plant_c_s_per_sim_s_{label}_spread"] = \
                summary(c, scale)
        py = times[f"fmu_python_{label}"]
        out[f"plant_participant_s_per_sim_s_{label}"], out[f"plant_participant_s_per_sim_s_{label}_spread"] = \
            summary(py, scale)
        out[f"plant_participant_over_c_{label}"] = median_ratio(py, c)
        out[f"plant_compiled_s_per_sim_s_{label}"], out[f"plant_compiled_s_per_sim_s_{label}_spread"] = \
            summary(compiled[label], scale)
        out[f"plant_compiled_over_c_{label}"] = median_ratio(compiled[label], c)
    out["_plants"] = plants
    return out


def _per_call_us(reps: int, work: Path) -> dict:
    """Median cost (us) of each FMU call in a running plant, and of mj_step from Python on its model."""
    plant = _fmu(0.0005)
    plant.initialize(0)
    bare, ctrl = bare_plant(work / "calls")
    m, d = bare.model, mujoco.MjData(bare.model)
    mujoco.mj_setState(m, d, bare.state, mujoco.mjtState.mjSTATE_INTEGRATION)
    d.ctrl[:] = ctrl
    out = np.empty(len(plant.outputs))
    cmd = _command()
    plant.set_inputs(cmd)
    t = {"t": 0}
    n = 500

    def do_steps():
        for _ in range(n):
            plant.do_step(t["t"], plant.step_ns)
            t["t"] += plant.step_ns

    def gets():
        for _ in range(n):
            plant.get_outputs(out)

    def sets():
        for _ in range(n):
            plant.set_inputs(cmd)

    def steps():
        for _ in range(n):
            mujoco.mj_step(m, d)

    try:
        times = interleaved({"mj_step": steps, "do_step": do_steps, "get_outputs": gets, "set_inputs": sets}, reps)
    finally:
        plant.terminate()
    return {name: summary(v, 1e6 / n)[0] for name, v in times.items()}


def run(quick: bool = False) -> dict:
    reps = 3 if quick else 9
    sim_s = 0.25 if quick else 1.0
    out = {}
    with tempfile.TemporaryDirectory(prefix="bench_plant_") as work:
        work = Path(work)
        try:
            loops = _loops(sim_s, reps, work)
            plants = loops.pop("_plants")
            out.update(loops)
            for suffix, (plant, ctrl, _) in plants.items():
                try:
                    out[f"mj_step_instructions{suffix}"] = _bare_c.instructions_per_step(
                        plant, ctrl, nstep=200 if quick else 1000)
                except _bare_c.BareCUnavailable as exc:
                    out[f"mj_step_instructions{suffix}"] = math.nan
                    out["mj_step_instructions_note"] = str(exc)
            out["mj_step_instructions_two_rods_over_shipped"] = (out["mj_step_instructions_two_rods"]
                                                                 / out["mj_step_instructions"])
        except _bare_c.BareCUnavailable as exc:
            out["bare_plant_c_note"] = str(exc)
        calls = _per_call_us(reps, work)
    out["mj_step_us"] = calls["mj_step"]
    out["plant_do_step_us"] = calls["do_step"]
    out["plant_get_outputs_us"] = calls["get_outputs"]
    out["plant_set_inputs_us"] = calls["set_inputs"]
    return out


if __name__ == "__main__":
    for key, value in run(quick=False).items():
        print(f"{key:45s} {value:.6g}" if isinstance(value, float) else f"{key:45s} {value}")
