"""The bare plant: wall time of mj_step of the Quattro per simulated second.

This is the physical limit the co-simulation is measured against (target: a
full co-simulation within 2x, aim 1.3x, of ``bare_plant_s_per_sim_s_0.5ms``).
The servo runs inside mj_step, commanded with a constant consistent qdot
(qdot = J_inv tau_p, |tau_p| = 0.1 m/s), as in a driven run; the direction
reverses at every repetition so that the platform stays in the workspace.

Also measured, side by side with the bare loop so that machine drift hits
both alike: the plant *participant* driven the way a master drives it (per
1 ms command: get_outputs, set_inputs, then one do_step per physics step),
and the cost of each call.
"""
from __future__ import annotations

import mujoco
import numpy as np

from benchmarks._timing import interleaved, summary
from cosim.kinematics import first_order
from cosim.plant import QuattroPlant

_START = (0.0, 0.0, -0.85)
_TAU_P = np.array([0.06, -0.05, 0.058])
_COMMAND_NS = 1_000_000          # the controller's rate in the co-simulation, 1 kHz


def _command() -> np.ndarray:
    return first_order(np.asarray(_START))[2] @ (0.1 * _TAU_P / np.linalg.norm(_TAU_P))


def _bare(timestep_s: float, sim_s: float):
    """A callable stepping the bare model for sim_s seconds (servo commanded, no Python around)."""
    plant = QuattroPlant(_START, params={"timestep_s": timestep_s})
    m, d = plant.model, plant.data
    n = int(round(sim_s / timestep_s))
    step = mujoco.mj_step
    cmd = {"qdot": _command()}

    def fn():
        plant.set_inputs(cmd["qdot"])
        cmd["qdot"] = -cmd["qdot"]
        for _ in range(n):
            step(m, d)
    return fn


def _participant(timestep_s: float, sim_s: float):
    """A callable running the participant protocol for sim_s seconds at a 1 kHz command rate."""
    plant = QuattroPlant(_START, params={"timestep_s": timestep_s})
    plant.initialize(0)
    out = np.empty(len(plant.outputs))
    per_cmd = _COMMAND_NS // plant.step_ns
    n_cmd = int(round(sim_s * 1e9 / _COMMAND_NS))
    state = {"t": 0, "qdot": _command()}

    def fn():
        t, dt, cmd = state["t"], plant.step_ns, state["qdot"]
        state["qdot"] = -cmd
        for _ in range(n_cmd):
            plant.get_outputs(out)
            plant.set_inputs(cmd)
            for _ in range(per_cmd):
                plant.do_step(t, dt)
                t += dt
        state["t"] = t
    return fn


def _per_call_us(reps: int) -> dict:
    """Median cost (us) of each participant call, and of mj_step, in a running plant."""
    plant = QuattroPlant(_START)
    plant.initialize(0)
    out = np.empty(len(plant.outputs))
    cmd = _command()
    m, d = plant.model, plant.data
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

    times = interleaved({"mj_step": steps, "do_step": do_steps, "get_outputs": gets,
                         "set_inputs": sets}, reps)
    return {name: summary(v, 1e6 / n)[0] for name, v in times.items()}


def run(quick: bool = False) -> dict:
    reps = 3 if quick else 9
    sim_s = 0.25 if quick else 1.0
    out = {}
    for timestep_s, label in ((0.0005, "0.5ms"), (0.001, "1ms")):
        times = interleaved({"bare": _bare(timestep_s, sim_s),
                             "participant": _participant(timestep_s, sim_s)}, reps)
        bare, bare_spread = summary(times["bare"], 1 / sim_s)
        part, part_spread = summary(times["participant"], 1 / sim_s)
        out[f"bare_plant_s_per_sim_s_{label}"] = bare
        out[f"bare_plant_s_per_sim_s_{label}_spread"] = bare_spread
        out[f"plant_participant_s_per_sim_s_{label}"] = part
        out[f"plant_participant_s_per_sim_s_{label}_spread"] = part_spread
        ratios = sorted(p / b for p, b in zip(times["participant"], times["bare"]))
        out[f"plant_participant_over_bare_{label}"] = ratios[len(ratios) // 2]
    calls = _per_call_us(reps)
    out["mj_step_us"] = calls["mj_step"]
    out["plant_do_step_us"] = calls["do_step"]
    out["plant_get_outputs_us"] = calls["get_outputs"]
    out["plant_set_inputs_us"] = calls["set_inputs"]
    return out


if __name__ == "__main__":
    for key, value in run(quick=False).items():
        print(f"{key:45s} {value:.6g}")
