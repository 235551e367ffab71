"""Fidelity of the plant FMU's physics settings, against a finer reference, and their cost.

A setting is a mapping of plant FMU parameters (modelDescription names, vectors as
lists: ``{"rod_model": 1}``, ``{"timestep": 0.001, "eq_solref": [0.002, 0.7]}``);
``{}`` is the shipped plant, the FMU's defaults (cosim.models.quattro_mjcf.PHYSICS).
A candidate is run beside a *reference* (:func:`reference_settings`: the two-rod
model, ``rod_model = 1``, at a 4x finer timestep, no coarser than 0.125 ms, with
tight solver settings), on

* two driven motions: the platform commanded open loop along a smooth closed
  3-D path (:class:`Motion`; "slow" up to 0.15 m/s, "brisk" up to 0.58 m/s),
  the joint-rate command that moves IK(P_d) over each 1 ms, so that any
  difference between two runs is the physics', then held at rest; the plant
  FMU is driven from Python through cosim.master.fmu.FMUParticipant and read at
  every physics step;
* a velocity step: the benchmarks' constant consistent command (0.1 m/s) from
  rest, the abrupt case;
* the paper's runs: Simulations 1 and 2 (scenarios/sim1_*.toml, sim2_*.toml)
  through cosim.simulation.run, with ``plant_timestep`` and every other setting
  as a ``plant.*`` key (they start at the torque limit: the hardest case);

and the figures are (:func:`compare`): the worst loop-closure residual, the
platform position difference (largest over the run, and final), the drive
torque difference (torques averaged over each 1 ms command period, so that runs
with different steps compare the same impulse), the drives' 63 % rise time
(cosim.models.servo.step_response), the final positions of Simulations 1 and
2, and the cost: instructions per mj_step of the FMU's model (callgrind on the
C bare plant, benchmarks._bare_c, when valgrind is there) and mj_step calls per
simulated second.

``python -m benchmarks.bench_fidelity [--quick] [--json FILE] [--markdown FILE]``
runs the study of docs/plant.md ("Physics settings: how they were chosen");
``run()`` is the part for ``python -m benchmarks``: the shipped settings against
their reference, without the paper's runs. tests/models/test_fidelity.py asserts
the targets on a cheap part.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from cosim.kinematics import first_order, inverse_kinematics
from cosim.models.quattro_mjcf import PHYSICS, ROD_MODELS
from cosim.sweep.runner import PlantTrace

#: the plant outputs a trace keeps, in its columns' order
COLUMNS = ("P[1]", "P[2]", "P[3]", "tau[1]", "tau[2]", "tau[3]", "tau[4]", "residual", "tilt")
_P, _TAU, _RESIDUAL, _TILT = slice(0, 3), slice(3, 7), 7, 8

COMMAND_PERIOD_NS = 1_000_000          # the controller's rate in the paper's runs
SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
PAPER_RUNS = ("sim1_legs13", "sim1_legs12", "sim2_legs12", "sim2_legs13", "sim2_legs1234", "sim2_legs1234_noise10")

#: the shipped plant: the FMU's defaults (the centre-line model of the parallelograms)
SHIPPED: dict = {}
#: the plant before the physics study: two rods per parallelogram on ball joints, the rest as shipped
TWO_RODS: dict = {"rod_model": ROD_MODELS["two_rods"]}

#: the numerical settings of every reference: the two-rod model, Newton to the last digits,
#: converged or 100 iterations (the timestep and closures' time constant: reference_settings)
REFERENCE = {"rod_model": ROD_MODELS["two_rods"], "integrator": PHYSICS["integrator"], "solver_iterations": 100,
             "solver_tolerance": 1e-14, "eq_solimp": list(PHYSICS["eq_solimp"])}
#: the coarsest reference step (s): a candidate's reference steps 4x finer than the candidate, or this
REFERENCE_STEP_S = 0.000125


def full_settings(settings=None) -> dict:
    """Every physics setting of the plant FMU (PHYSICS), with ``settings`` in; vectors as lists."""
    out = {k: list(v) if isinstance(v, tuple) else v for k, v in PHYSICS.items()}
    for key, value in (settings or {}).items():
        if key not in out:
            raise KeyError(f"{key!r} is not a physics parameter of the plant FMU; valid: {', '.join(out)}")
        out[key] = list(value) if isinstance(value, (list, tuple)) else value
    return out


def reference_settings(settings=None) -> dict:
    """The reference of a candidate: the two-rod model at a finer step, the physical parameters the candidate's.

    The step is 4x finer than the candidate's and no coarser than
    :data:`REFERENCE_STEP_S`; the solver is Newton to the last digits and the
    loop closures' time constant is MuJoCo's floor at that step (two steps), so
    the reference is also the closest of the family to a rigid mechanism. The
    physical parameters (gravity, drive gains, torque limit, re-sync) are the
    candidate's.
    """
    s = full_settings(settings)
    step_ns = min(int(round(s["timestep"] * 1e9)) // 4, int(round(REFERENCE_STEP_S * 1e9)))
    h = step_ns * 1e-9
    return {**s, **REFERENCE, "timestep": h, "eq_solref": [2 * h, 1.0]}


def _parameters(settings, start) -> dict:
    from benchmarks._bare_c import fmu_parameters
    return fmu_parameters(full_settings(settings), start)


@dataclass(frozen=True)
class Motion:
    """A smooth open-loop closed path, then a hold: P_d(t) = start + a (1 - cos(2 pi f t)) per axis.

    The frequencies are (2, 3, 4) / ``period_s`` and the amplitudes
    ``amplitude_m`` * period_s / 2 s, so that the peak speed does not depend on
    the period (shorter periods are brisker in acceleration). The path starts at
    rest (zero velocity, finite acceleration: a jerk step, not a velocity
    step), is back at the start at rest after ``period_s``, and ``hold_s`` of
    zero command then lets it settle, so that the final position compares two
    mechanisms at rest.
    """

    start: tuple = (0.0, 0.0, -0.85)
    amplitude_m: tuple = (0.05, -0.04, 0.03)
    period_s: float = 2.0
    hold_s: float = 0.3

    @property
    def frequency_hz(self) -> np.ndarray:
        return np.array([2.0, 3.0, 4.0]) / self.period_s

    def position(self, t_s) -> np.ndarray:
        """P_d (..., 3) m at times t_s (...) s."""
        t = np.asarray(t_s, dtype=float)[..., None]
        a = np.asarray(self.amplitude_m) * self.period_s / 2.0
        return np.asarray(self.start) + a * (1 - np.cos(2 * np.pi * self.frequency_hz * t))

    def scaled(self, factor: float) -> "Motion":
        """The same path with its amplitude (and so its speed) times ``factor``."""
        return replace(self, amplitude_m=tuple(factor * a for a in self.amplitude_m))


#: the brisk motion: up to 0.58 m/s and 6 m/s^2 (the paper's runs start faster, at the torque limit)
MOTION = Motion()
#: the same at a quarter of the amplitude: up to 0.15 m/s and 1.6 m/s^2
SLOW_MOTION = MOTION.scaled(0.25)
#: the motions of the study, by name
MOTIONS = {"slow": SLOW_MOTION, "brisk": MOTION}


# ------------------------------------------------------------------ the runs
@dataclass
class Trace:
    """Outputs at every physics step of a run: ``t_ns`` (n,), ``rows`` (n, len(COLUMNS))."""

    t_ns: np.ndarray
    rows: np.ndarray

    def at_commands(self) -> np.ndarray:
        """Rows at the command instants (multiples of 1 ms), (m, len(COLUMNS))."""
        return self.rows[self.t_ns % COMMAND_PERIOD_NS == 0]

    def torque_per_period(self) -> np.ndarray:
        """Drive torques averaged over each 1 ms command period, (m - 1, 4) N m.

        ``tau`` at a step is the torque applied over the step that ended there, so
        the mean over a period's steps is its impulse over the period.
        """
        period = (self.t_ns[1:] - 1) // COMMAND_PERIOD_NS        # the period each step ends in
        tau = self.rows[1:, _TAU]
        n = int(period.max()) + 1
        sums = np.zeros((n, 4))
        np.add.at(sums, period, tau)
        counts = np.bincount(period, minlength=n)[:, None]
        return sums / counts


def _drive(settings, start, command, seconds: float) -> Trace:
    """The plant FMU at ``settings`` from ``start`` for ``seconds``: every 1 ms ``command(k) -> qdot_cmd``
    (rad/s), its outputs read at every physics step."""
    from cosim.master.fmu import FMUParticipant
    from cosim.models import ensure_fmu
    s = full_settings(settings)
    step_ns = int(round(s["timestep"] * 1e9))
    if COMMAND_PERIOD_NS % step_ns:
        raise ValueError(f"timestep {s['timestep']} s does not divide the 1 ms command period")
    plant = FMUParticipant(ensure_fmu("quattro_mujoco", 2, quiet=True), "plant", step_ns=step_ns,
                           parameters=_parameters(s, start))
    try:
        plant.initialize(0)
        columns = [plant.port_index(name) for name in COLUMNS]
        per = COMMAND_PERIOD_NS // step_ns
        n_cmd = int(round(seconds * 1e9 / COMMAND_PERIOD_NS))
        out = np.empty(len(plant.outputs))
        rows = np.empty((n_cmd * per + 1, len(COLUMNS)))
        t_ns = np.arange(n_cmd * per + 1, dtype=np.int64) * step_ns
        plant.get_outputs(out)
        rows[0] = out[columns]
        k = 1
        for c in range(n_cmd):
            plant.set_inputs(command(c))
            for _ in range(per):
                plant.do_step(int(t_ns[k - 1]), step_ns)
                plant.get_outputs(out)
                rows[k] = out[columns]
                k += 1
    finally:
        plant.terminate()
    return Trace(t_ns, rows)


def driven_motion(settings=None, motion: Motion = MOTION) -> Trace:
    """The open-loop smooth motion: one ``motion.period_s``, then ``motion.hold_s`` at rest.

    Per 1 ms period the command is the joint rates that move IK(P_d) over the
    period: a consistent command, which the drives' projection passes unchanged.
    """
    T = COMMAND_PERIOD_NS * 1e-9
    n = int(round(motion.period_s / T))
    q = inverse_kinematics(motion.position(np.arange(n + 1) * T))
    qdot = np.vstack([np.diff(q, axis=0) / T, np.zeros((int(round(motion.hold_s / T)), 4))])
    return _drive(settings, motion.start, lambda k: qdot[k], motion.period_s + motion.hold_s)


def velocity_step(settings=None, seconds: float = 0.3, start=(0.0, 0.0, -0.85), speed_mps: float = 0.1) -> Trace:
    """From rest, a constant consistent command J_inv(start) tau_p, |tau_p| = speed (benchmarks.bench_plant's)."""
    d = np.array([0.06, -0.05, 0.058])
    qdot = first_order(np.asarray(start, dtype=float))[2] @ (speed_mps * d / np.linalg.norm(d))
    return _drive(settings, start, lambda k: qdot, seconds)


def scenario_overrides(settings=None) -> list[str]:
    """``--set`` strings that run a scenario at ``settings``: ``plant_timestep`` and every other one as plant.*.

    Every setting is spelled out, so that a run does not depend on the defaults of the day.
    """
    s = full_settings(settings)
    out = [f"plant_timestep={s['timestep']!r}"]
    out += [f"plant.{key}={json.dumps(value)}" for key, value in s.items() if key != "timestep"]
    return out


def paper_run(name: str, settings=None, duration_s: float | None = None) -> tuple[Trace, dict]:
    """A shipped scenario at the physics settings ``settings``; (trace, summary as JSON)."""
    from cosim import scenario, simulation
    overrides = scenario_overrides(settings)
    if duration_s is not None:
        overrides.append(f"duration={duration_s!r}")
    s = scenario.load(SCENARIO_DIR / f"{name}.toml", overrides)
    trace = PlantTrace(columns=COLUMNS)
    summary = simulation.run(s, record=False, quiet=True, observers=[trace])
    return Trace(trace.t_ns, trace.rows), summary.as_json()


# ------------------------------------------------------------------ the figures
def compare(candidate: Trace, reference: Trace) -> dict:
    """Figures of a candidate run against its reference (SI units).

    residual_max_m: worst loop-closure residual of the candidate (every step);
    residual_max_ref_m: the reference's; P_diff_max_m, P_diff_final_m: |P - P_ref|
    at the command instants, largest and last; tau_diff_max_Nm: largest
    difference of a drive torque averaged over a command period; tau_max_Nm:
    the candidate's largest torque; tilt_max_rad.
    """
    a, b = candidate.at_commands(), reference.at_commands()
    n = min(len(a), len(b))
    dP = np.linalg.norm(a[:n, _P] - b[:n, _P], axis=1)
    ta, tb = candidate.torque_per_period(), reference.torque_per_period()
    m = min(len(ta), len(tb))
    return {"residual_max_m": float(candidate.rows[:, _RESIDUAL].max()),
            "residual_max_ref_m": float(reference.rows[:, _RESIDUAL].max()),
            "P_diff_max_m": float(dP.max()), "P_diff_final_m": float(dP[n - 1]),
            "tau_diff_max_Nm": float(np.abs(ta[:m] - tb[:m]).max()),
            "tau_max_Nm": float(np.abs(candidate.rows[:, _TAU]).max()),
            "tilt_max_rad": float(candidate.rows[:, _TILT].max())}


def rise_time_s(settings=None) -> float:
    """The drives' 63 % rise time at these settings (cosim.models.servo.step_response), s."""
    from benchmarks._bare_c import fmu_parameters
    from cosim.models.servo import step_response
    s = full_settings(settings)
    h = s.pop("timestep")        # step_response sets the physics step and its communication step alike
    return step_response(parameters=fmu_parameters(s), timestep_s=h)["t63_s"]


def cost(settings=None, steps: int = 400) -> dict:
    """Instructions per mj_step of the FMU's model (callgrind; NaN without valgrind) and steps per simulated s."""
    from benchmarks import _bare_c
    from benchmarks.bench_plant import bare_plant
    s = full_settings(settings)
    try:
        with tempfile.TemporaryDirectory() as work:
            plant, ctrl = bare_plant(Path(work), s)
            instructions = _bare_c.instructions_per_step(plant, ctrl, nstep=steps)
    except _bare_c.BareCUnavailable:
        instructions = math.nan
    steps_per_s = 1.0 / s["timestep"]
    return {"instructions_per_step": instructions, "steps_per_sim_s": steps_per_s,
            "instructions_per_sim_s": instructions * steps_per_s}


def study(candidates: dict, period_s: float = 2.0, paper: bool = True, paper_runs=PAPER_RUNS,
          with_cost: bool = True, progress=None) -> dict:
    """Every figure of every candidate (name -> settings), each against its own reference.

    The references of candidates with the same reference settings are run once.
    """
    say = progress or (lambda text: None)
    refs: dict = {}

    def reference(kind, settings, fn):
        key = (kind, json.dumps(reference_settings(settings), sort_keys=True))
        if key not in refs:
            refs[key] = fn(reference_settings(settings))
        return refs[key]

    results = {}
    for name, settings in candidates.items():
        s = full_settings(settings)
        say(f"{name}: driven motions, velocity step, rise time")
        r = {"settings": s, "reference_timestep_s": reference_settings(s)["timestep"]}
        for label, motion in MOTIONS.items():
            motion = replace(motion, period_s=period_s)
            r[f"motion_{label}"] = compare(driven_motion(s, motion),
                                           reference(f"motion_{label}", s, lambda q: driven_motion(q, motion)))
        r["step"] = compare(velocity_step(s), reference("step", s, velocity_step))
        r["rise_time_s"] = rise_time_s(s)
        if with_cost:
            r.update(cost(s))
        if paper:
            r["paper"] = {}
            for run_name in paper_runs:
                say(f"{name}: {run_name}")
                trace, summary = paper_run(run_name, s)
                ref_trace, ref_summary = reference(run_name, s, lambda q: paper_run(run_name, q))
                figures = compare(trace, ref_trace)
                final = np.array(summary["final_position"])
                figures["final_position_m"] = final.tolist()
                figures["final_diff_m"] = float(np.linalg.norm(final - np.array(ref_summary["final_position"])))
                figures["final_error_m"] = summary["final_error_m"]
                figures["stop_reason"] = summary["stop_reason"]
                r["paper"][run_name] = figures
        results[name] = r
    return results


# ------------------------------------------------------------------ report
def _um(x: float) -> str:
    return f"{x * 1e6:.3g}"


def markdown(results: dict) -> str:
    """The study as markdown tables (um, ms, k instructions where a person reads them; labelled)."""
    first = next(iter(results.values()))
    base = first.get("instructions_per_sim_s", math.nan)
    lines = ["Cost and the drives:", "",
             "| setting | instructions per mj_step | mj_steps per sim. s | instructions per sim. s (vs first) | "
             "63 % rise time (ms) |", "|---|---|---|---|---|"]
    for name, r in results.items():
        instr = r.get("instructions_per_step", math.nan)
        per_s = r.get("instructions_per_sim_s", math.nan)
        lines.append(f"| {name} | {instr / 1e3:.1f} k | {1 / r['settings']['timestep']:.0f} | "
                     f"{per_s / 1e6:.0f} M ({per_s / base:.2f}) | {r['rise_time_s'] * 1e3:.3f} |")
    runs = [k for k in first if k.startswith("motion_")] + ["step"]
    lines += ["", "Driven motions and the velocity step against the reference: worst residual (um) / "
                  "largest position difference (um) / final position difference (um) / largest difference of "
                  "a torque averaged over 1 ms (N m):", "",
              "| setting | " + " | ".join(runs) + " |", "|---|" + "---|" * len(runs)]
    for name, r in results.items():
        lines.append(f"| {name} | " + " | ".join(
            f"{_um(r[k]['residual_max_m'])} / {_um(r[k]['P_diff_max_m'])} / {_um(r[k]['P_diff_final_m'])} / "
            f"{r[k]['tau_diff_max_Nm']:.3g}" for k in runs) + " |")
    papers = [(n, r["paper"]) for n, r in results.items() if "paper" in r]
    if papers:
        names = list(papers[0][1])
        lines += ["", "The paper's runs against the reference: final position difference (um) / worst residual "
                      "(um) / largest position difference over the run (um):", "",
                  "| setting | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        for name, pr in papers:
            lines.append(f"| {name} | " + " | ".join(
                f"{_um(pr[k]['final_diff_m'])} / {_um(pr[k]['residual_max_m'])} / {_um(pr[k]['P_diff_max_m'])}"
                for k in names) + " |")
    return "\n".join(lines) + "\n"


def candidates(quick: bool = False) -> dict:
    """The settings of the study (docs/plant.md), by name; the first is the plant before the study."""
    out = {"before: two rods on balls, 0.5 ms": dict(TWO_RODS), "shipped: centre line, 0.5 ms": dict(SHIPPED)}
    if quick:
        return out
    at_1ms = {"timestep": 0.001, "eq_solref": [0.002, 0.7]}
    out.update({
        "two rods, 1 ms, solref (0.002, 1)": {**TWO_RODS, "timestep": 0.001, "eq_solref": [0.002, 1.0]},
        "two rods, 1 ms, solref (0.002, 0.7)": {**TWO_RODS, **at_1ms},
        "two rods, 1 ms, Euler, solref (0.002, 0.7)": {**TWO_RODS, **at_1ms,
                                                      "integrator": 0},
        "centre line, 1 ms, solref as shipped": {"timestep": 0.001},
        "centre line, 1 ms, solref (0.002, 0.7)": dict(at_1ms),
    })
    return out


def run(quick: bool = False) -> dict:
    """For ``python -m benchmarks``: the shipped settings against their reference (no paper runs).

    The quick mode keeps the 2 s paths, so that its figures compare with the full study's.
    """
    r = study({"shipped": SHIPPED}, paper=False, with_cost=False)["shipped"]
    out = {}
    for label in MOTIONS:
        m = r[f"motion_{label}"]
        out.update({f"fidelity_{label}_residual_max_m": m["residual_max_m"],
                    f"fidelity_{label}_P_diff_max_m": m["P_diff_max_m"],
                    f"fidelity_{label}_P_diff_final_m": m["P_diff_final_m"],
                    f"fidelity_{label}_tau_diff_max_Nm": m["tau_diff_max_Nm"]})
    out["fidelity_step_residual_max_m"] = r["step"]["residual_max_m"]
    out["fidelity_step_P_diff_final_m"] = r["step"]["P_diff_final_m"]
    out["fidelity_rise_time_s"] = r["rise_time_s"]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_fidelity", description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="two candidates, no paper runs")
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--markdown", type=Path, help="write the tables to this file")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    results = study(candidates(args.quick), paper=not args.quick,
                    progress=lambda text: print(f"  {text}", file=sys.stderr, flush=True))
    table = markdown(results)
    print(table)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    if args.markdown:
        args.markdown.write_text(table)
    print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
