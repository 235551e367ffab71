"""One run of the study: a scenario made into a system of FMUs and stepped.

The system (see docs/cosimulation.md for the picture)::

    reference --u_d--> controller FMU --qdot_cmd--> plant FMU (MuJoCo)
                           ^   ^                      |  |
                           |   +------------q---------+  |
                           +--u-- measurement FMU <-u----+

* plant: the MuJoCo Quattro FMU (cosim.models.plant), communicating at its
  physics step ``plant_timestep``, so every physics step is recorded;
* measurement: the leg-direction FMU (cosim.models.directions): normalised,
  optionally noisy directions, sampled at the controller period (direct
  feedthrough: the sample at t_k sees the plant at t_k);
* reference: desired leg directions u_d from the inverse kinematics of the
  desired position, a step or a straight line, a table computed before the run;
* controller: the controller FMU, stepping on the grid gcd(period, latency) so
  that every sample and every output change falls on a communication point.

This module knows the Quattro; the master it drives does not: the bounds the
divergence monitor checks come from the scenario's ``[limits]``, as data.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from cosim.errors import InputError
from cosim.master import Connection, Execution, System
from cosim.master.faults import InputFault
from cosim.master.monitor import Bound, DivergenceMonitor
from cosim.master.participant import ports
from cosim.master.sources import TableSource
from cosim.scenario import Scenario


@dataclass(frozen=True, kw_only=True)
class RunOutcome:
    """How a run ended, as ``cosim run`` reports it (scenarios and system files). SI units."""

    stop_reason: str
    faulted: bool
    log: str | None
    real_time_factor: float
    sim_time_s: float
    wall_s: float
    engine: str = "python"     # which loop ran (cosim.master.compiled)
    engine_note: str = ""      # why not the compiled one, when it did not run

    def as_json(self) -> dict:
        return asdict(self)

    @property
    def exit_status(self) -> int:
        return 1 if self.faulted else 0


@dataclass(frozen=True, kw_only=True)
class RunSummary(RunOutcome):
    """A scenario's run: where the platform ended against the goal."""

    scenario: str
    legs: list
    goal: list
    final_position: list
    final_error_m: float
    converged: bool
    #: what live viewers changed (cosim.live.input): {"t_ns", "kind" ("goal" or "parameter"), "name",
    #: "value", "from_ns"}; ``goal`` is then the last goal set, the one the platform was steered to
    steering: list = field(default_factory=list)


def reference_table(s: Scenario):
    """Times (ns) and rows [u_d (12), P_d (3)] of the desired trajectory, at the controller period."""
    start, goal = np.array(s.start), np.array(s.goal)
    if s.trajectory == "step":
        P = goal[None, :]
        times = np.array([0], dtype=np.int64)
    else:
        n = max(1, math.ceil(s.trajectory_seconds * 1e9 / s.period_ns))
        times = np.arange(n + 1, dtype=np.int64) * s.period_ns
        frac = np.minimum(times * 1e-9 / s.trajectory_seconds, 1.0)
        P = start + frac[:, None] * (goal - start)
    return times, _reference_rows(P)


def reference_row(P) -> np.ndarray:
    """The reference's row [u_d (12), P_d (3)] for a desired position P (3,) m, as a step's.

    UnreachablePoseError (bad input) when P is out of the robot's reach. A live viewer's
    new goal (cosim.live.input) is turned into the reference with it.
    """
    return _reference_rows(np.asarray(P, dtype=float).reshape(1, 3))[0]


def _reference_rows(P: np.ndarray) -> np.ndarray:
    from cosim.kinematics import inverse_kinematics, leg_directions
    q = inverse_kinematics(P)    # a straight line between reachable points can leave the workspace
    u_d = leg_directions(P, q)
    return np.concatenate([u_d.reshape(len(P), 12), P], axis=1)


REFERENCE_PORTS = ports("u_d", "1", (4, 3), "desired leg direction") + ports("P_d", "m", 3,
                                                                               "desired platform position")


def controller_parameters(s: Scenario) -> dict:
    params = {"lambda": s.lam, "sample_period": s.controller_period, "latency": s.latency}
    for leg in range(1, 5):
        params[f"observe[{leg}]"] = leg in s.legs
    if s.sigma_threshold is not None:
        params["sigma_threshold"] = s.sigma_threshold
    return params


def plant_parameters(s: Scenario) -> dict:
    """The plant FMU's parameters of a scenario: start, physics step, and the ``plant.*`` keys."""
    params = {f"start[{j + 1}]": float(v) for j, v in enumerate(s.start)}
    params["timestep"] = s.plant_timestep
    for key, value in s.plant.items():
        if isinstance(value, (list, tuple)):
            params.update({f"{key}[{k + 1}]": item for k, item in enumerate(value)})
        else:
            params[key] = value
    return params


def measurement_parameters(s: Scenario) -> dict:
    from cosim.models.directions import KINDS
    return {"kind": KINDS[s.noise_kind], "angle": math.radians(s.noise_angle_deg), "seed": s.noise_seed}


def bounds(limits: dict) -> list[Bound]:
    """A ``[limits]`` table (``"participant.output": (low, high, what)``, as scenarios and system files
    hold it) as bounds of the divergence monitor."""
    return [Bound(*name.split(".", 1), low, high, what) for name, (low, high, what) in limits.items()]


def fmu_attachments(participants) -> list[tuple[str, str, bytes]]:
    """The modelDescription.xml of every FMU participant, as log attachments."""
    return [(f"{p.name}/modelDescription.xml", "application/xml", p.model_description_xml())
            for p in participants if hasattr(p, "model_description_xml")]


def recorder_for(log_path, *, metadata: dict, attachments, scene, live, pace, scene_rate_hz: float = 30.0):
    """The run's recorder: batches as long as the pace allows, and a live session's channels fed from it."""
    from cosim.live.pacing import batch_s
    from cosim.recording.recorder import Recorder
    return Recorder(log_path, metadata=metadata, attachments=attachments, scene=scene, scene_rate_hz=scene_rate_hz,
                    tee=live, batch_s=batch_s(pace, 0.05))


def pacers(pace) -> list:
    """The observer that holds the run to ``pace`` times wall-clock speed; last, after the recorder: a batch
    goes out, then the pacer waits (none when unpaced)."""
    if pace is None:
        return []
    from cosim.live.pacing import Pacer
    return [Pacer(pace)]


def check_run_options(*, record: bool, log_path, live=None, pace: float | None = None):
    """The checks of a run's options before anything is built (scenarios, system files, SSPs).

    A live run must record (it serves what the log records); the log path must be
    writable (cosim.outputs.output_file); ``pace`` must be a valid factor
    (cosim.live.pacing.check_factor). Returns (the log's Path, or None without
    recording; pace as checked). InputError otherwise.
    """
    if live is not None and not record:
        raise InputError("--live serves what the run's log records: drop --no-record")
    if record:
        from cosim.outputs import output_file
        log_path = output_file(log_path, "log")
    else:
        log_path = None
    if pace is not None:
        from cosim.live.pacing import check_factor
        pace = check_factor(pace)
    return log_path, pace


def build(s: Scenario, *, record: bool = True, output: str | Path | None = None, quiet: bool = False,
          live=None, pace: float | None = None):
    """The system, observers and manipulators of a scenario.

    ``live``: a cosim.live.LiveSession: the log's channels are served live, and its
    ``inputs`` (for the Execution) take a viewer's goals and parameters in. ``pace``:
    simulated seconds per wall-clock second (cosim.live.pacing), None for as fast as possible.

    Returns (system, observers, manipulators, log_path or None).
    """
    log_path, pace = check_run_options(record=record, log_path=Path(output) if output else s.output_path,
                                       live=live, pace=pace)
    from cosim.master.fmu import FMUParticipant
    from cosim.models import ensure_fmu

    def fmu(given, model):
        return Path(given) if given else ensure_fmu(model, s.fmi_version, quiet=quiet)

    camera = None
    if s.camera is not None:
        from cosim.camera import system as camera_system
        camera = camera_system.camera_setup(s)
        if camera.image_rate_hz or camera.mode == "image":
            from cosim.camera.images import require_headless
            require_headless()          # before anything imports mujoco with another backend
    plant = FMUParticipant(fmu(s.plant_fmu, "quattro_mujoco"), "plant", step_ns=s.plant_step_ns,
                           parameters=plant_parameters(s))
    if camera is not None:
        measurement = camera_system.measurement(s, camera, quiet=quiet)
    else:
        measurement = FMUParticipant(fmu(s.measurement_fmu, "leg_directions"), "measurement", step_ns=s.period_ns,
                                     parameters=measurement_parameters(s))
    times, rows = reference_table(s)
    if live is not None:
        from cosim.live.input import SteerableTable
        reference = SteerableTable("reference", REFERENCE_PORTS, times, rows, step_ns=s.period_ns)
    else:
        reference = TableSource("reference", REFERENCE_PORTS, times, rows, step_ns=s.period_ns)
    fmu_path = fmu(s.controller_fmu, "quattro_vs")
    if s.engine != "python":
        # build the kernel now if it is not there, so a first run's wall time (and RTF) is the run's;
        # a failure is remembered and reported by the engine choice
        from cosim.native import available
        available()
    controller = FMUParticipant(fmu_path, "controller", step_ns=s.controller_step_ns,
                                parameters=controller_parameters(s))
    connections = []
    for i in range(1, 5):
        for j in range(1, 4):
            if camera is None:
                connections.append(Connection("plant", f"u[{i},{j}]", "measurement", f"u_true[{i},{j}]"))
            connections.append(Connection("measurement", f"u[{i},{j}]", "controller", f"u[{i},{j}]"))
            connections.append(Connection("reference", f"u_d[{i},{j}]", "controller", f"u_d[{i},{j}]"))
        connections.append(Connection("plant", f"q[{i}]", "controller", f"q[{i}]"))
        connections.append(Connection("controller", f"qdot_cmd[{i}]", "plant", f"qdot_cmd[{i}]"))
    if camera is not None:
        connections += camera_system.pose_connections()
    system = System([plant, measurement, reference, controller], connections, algorithm=s.algorithm)

    # every 10 ms: a divergence is caught within a few periods, at a tenth of the cost of every
    # sample; a NaN reaching an FMU is an error there at once anyway
    observers = [DivergenceMonitor(bounds(s.limits), every_ns=max(s.period_ns, 10_000_000))]
    manipulators = []
    if s.fault:
        f = s.fault
        manipulators.append(InputFault(str(f["target"]), str(f["input"]), int(round(float(f["time"]) * 1e9)),
                                       float(f.get("value", math.nan)), str(f.get("mode", "set"))))
    if record:
        from cosim.recording.recorder import scene_of
        attachments = fmu_attachments((plant, measurement, controller))
        if s.source:
            attachments.insert(0, ("scenario.toml", "application/toml", s.source.encode()))
        metadata = {"scenario": s.as_dict()}
        if camera is not None:
            metadata["camera"] = camera.describe()
        if manipulators:
            metadata["faults"] = {f"fault{i}": m.describe() for i, m in enumerate(manipulators)}
        recorder = recorder_for(log_path, metadata=metadata, attachments=attachments, scene=scene_of(plant),
                                live=live, pace=pace, scene_rate_hz=s.scene_rate)
        if camera is not None and camera.image_rate_hz:
            observers.append(camera_system.image_observer(s, camera, recorder))   # it writes through the recorder
        observers.append(recorder)
        if live is not None:
            _take_client_input(s, live, recorder, reference, (plant, measurement, controller), pace)
    observers += pacers(pace)
    return system, observers, manipulators, log_path


def _take_client_input(s: Scenario, live, recorder, reference, fmus, pace) -> None:
    """Set up what a live viewer may change: the goal, and the FMUs' tunable Float64 parameters."""
    from cosim.live.input import ClientInput, Tunable
    tunables = {}
    for p in fmus:
        for v in p.model_description.modelVariables:
            if v.causality == "parameter" and v.variability == "tunable" and v.type in ("Real", "Float64"):
                name = f"{p.name}.{v.name}"
                initial = p.parameters.get(v.name, v.start)
                check = _positive if name == "controller.lambda" else None   # what the control law accepts
                tunables[name] = Tunable(p, v.name, float(initial), v.unit or "", check)
    bounds = []
    for j in range(3):
        limit = s.limits.get(f"plant.P[{j + 1}]")
        if limit is not None:
            bounds.append((j, limit[0], limit[1], limit[2]))
    # take input in every 100 ms of simulated time (where the compiled engine returns anyway, so an
    # unpaced run is cut no more often), or every tick of a paced run; on the reference's samples
    from cosim.live.pacing import TICK_S
    every = int(round((0.1 if pace is None else min(0.1, pace * TICK_S)) * 1e9))
    every = max(1, -(-every // s.period_ns)) * s.period_ns
    live.parameters = {name: t.initial for name, t in tunables.items()}
    live.inputs = [ClientInput(live, recorder, every_ns=every, reference=reference, period_ns=s.period_ns,
                               goal_row=reference_row, bounds=bounds, tunables=tunables)]


def _positive(value: float) -> str | None:
    return None if value > 0 else f"{value:g} must be positive (1/s)"


def run(s: Scenario, *, record: bool = True, output=None, progress=None, quiet: bool = False,
        observers=(), live=None, pace: float | None = None) -> RunSummary:
    """Build and run a scenario; the summary says how it ended.

    ``observers``: extra read-only observers (cosim.master.Observer), run before
    the recorder; e.g. the sweep's per-run metrics. ``live``, ``pace``: see :func:`build`.
    """
    system, built, manipulators, log_path = build(s, record=record, output=output, quiet=quiet, live=live,
                                                  pace=pace)
    observers = built[:1] + list(observers) + built[1:]      # monitor, the caller's, recorder (, pacer)
    execution = Execution(system, observers, manipulators, progress=progress, engine=s.engine,
                          inputs=live.inputs if live is not None else ())
    result = execution.run(s.duration_ns)
    P = np.array([system.outputs[system.signal("plant", f"P[{j}]")] for j in (1, 2, 3)])
    goal, steering = list(s.goal), []
    for inp in (live.inputs if live is not None else ()):
        for t_ns, kind, name, value, from_ns in getattr(inp, "applied", ()):
            steering.append({"t_ns": t_ns, "kind": kind, "name": name, "value": value, "from_ns": from_ns})
            if kind == "goal":
                goal = list(value)
    error = float(np.linalg.norm(P - np.array(goal)))
    converged = (not result.faulted) and bool(np.isfinite(error)) and error <= s.tolerance
    return RunSummary(scenario=s.name, legs=list(s.legs), goal=goal, steering=steering, final_position=P.tolist(),
                      final_error_m=error, converged=converged, stop_reason=result.stop_reason,
                      faulted=result.faulted, log=str(log_path) if log_path else None,
                      real_time_factor=result.real_time_factor, sim_time_s=result.t_end_ns * 1e-9,
                      wall_s=result.wall_s, engine=execution.engine, engine_note=execution.engine_note)
