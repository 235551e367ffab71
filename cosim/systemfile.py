"""System files: any FMUs, the project's among them, and tables, wired by name in TOML.

A scenario (cosim.scenario) describes the study's one system. A system file
describes any system the master can run, so a controller exported from
another tool runs against the Quattro, or FMUs run alone, from the command
line (``cosim run SYSTEM.toml``). Top-level keys (SI units) must come before
the first table::

    duration = 2.0                      # s, required
    output = "logs/mine.mcap"           # default logs/<file name>.mcap (relative to the working directory)
    engine = "auto"                     # "auto", "compiled" or "python" (cosim.master.compiled)
    algorithm = "gauss-seidel"          # or "jacobi", how values cross (cosim.master.system)
    master_step = 0.001                 # s, optional: default the gcd of the steps
    connections = [
        "plant.q[1] -> controller.q[1]",    # source.output -> target.input (ports of one type)
        "plant.u -> camera.u_true",         # every element u[i,j] -> u_true[i,j]
        "camera -> controller",             # every input of controller named as an output of camera
        "counter.n -> logger.level as Float64",   # a conversion, named by the input's type
    ]

    [limits]                            # optional: [low, high] a signal must stay in
    "plant.residual" = [0.0, 1e-3]

    [participants.controller]
    fmu = "controller.fmu"              # FMI 2.0 or 3.0 co-simulation; relative to this file, or
    step = 0.001                        # a project FMU by name: quattro_vs, quattro_mujoco,
    parameters = { lambda = 5.0 }       # leg_directions (add _fmi3 for FMI 3.0); start values by name:
                                        # numbers, true/false, strings, lists for arrays, hex for Binary

    [participants.setpoint]
    constant = { "u_d[1,1]" = 0.49, "u_d[1,2]" = 0.19 }   # outputs held for the whole run
    step = 0.001

    [participants.path]
    table = { time = [0.0, 0.5], x = [0.0, 1.0] }    # zero-order hold; a column per output
    step = 0.001

Each participant has exactly one kind key (``fmu``, ``constant``, ``table``)
and a ``step``. Unknown keys, a second kind, a missing FMU, an unknown name in
a connection (the error lists the valid ones), steps that are not multiples
of the master step and a duration that is not one are all bad input. Every output of every participant is
recorded (an FMU that ships ``resources/scene.json`` is drawn in 3D, as the
plant FMU is); every signal is checked for NaN and infinity every 10 ms of
simulated time, and a non-finite one, or one outside its ``[limits]``, stops the
run as diverged.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim import ranges
from cosim.errors import InputError, ScenarioError
from cosim.simulation import RunOutcome, bounds, check_run_options, fmu_attachments, pacers, recorder_for

_TOP = ("duration", "output", "engine", "algorithm", "master_step", "connections", "limits", "participants")
_KINDS = ("fmu", "constant", "table")
_EXTRA = {"fmu": ("parameters",)}


@dataclass(frozen=True, kw_only=True)
class SystemSummary(RunOutcome):
    """A system file's run: every participant's outputs at the end."""

    system: str
    participants: list
    final_outputs: dict = field(default_factory=dict)   # participant -> {output: value} at the end


def is_system_file(data: dict) -> bool:
    """Whether parsed TOML describes a system (it has a ``participants`` table)."""
    return isinstance(data.get("participants"), dict)


def _seconds_ns(value, key: str) -> int:
    from cosim.scenario import LONGEST_S
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ScenarioError(f"{key} must be a positive number of seconds, got {value!r}")
    if value > LONGEST_S:
        raise ScenarioError(f"{key} = {value:g} s is beyond the {LONGEST_S:g} s that integer nanoseconds hold")
    ns = round(value * 1e9)
    if abs(ns - value * 1e9) > 1e-3:
        raise ScenarioError(f"{key} = {value!r} s is not a whole number of nanoseconds")
    return int(ns)


def _participant(name: str, spec, base: Path):
    """One participant from its table."""
    from cosim.master.participant import Port
    from cosim.master.sources import TableSource
    where = f"participants.{name}"
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where} must be a table")
    kinds = [k for k in _KINDS if k in spec]
    if len(kinds) != 1:
        raise ScenarioError(f"{where} needs exactly one of {', '.join(_KINDS)}; has {kinds or 'none'}")
    kind = kinds[0]
    unknown = sorted(set(spec) - {kind, "step"} - set(_EXTRA.get(kind, ())))
    if unknown:
        valid = ", ".join((kind, "step") + _EXTRA.get(kind, ()))
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(unknown)}; valid for {kind}: {valid}")
    if "step" not in spec:
        raise ScenarioError(f"{where} lacks its step (s)")
    step_ns = _seconds_ns(spec["step"], f"{where}.step")
    value = spec[kind]
    if kind == "fmu":
        from cosim.master.fmu import FMUParticipant
        if not isinstance(value, str):
            raise ScenarioError(f"{where}.fmu must be a path string, got {value!r}")
        params = spec.get("parameters", {})
        if not isinstance(params, dict):
            raise ScenarioError(f"{where}.parameters must be a table of name = value")
        path = Path(value) if Path(value).is_absolute() else base / value
        if not path.exists():
            from cosim.fmu.archive import project_fmu
            named = project_fmu(value)
            if named is not None:
                from cosim.models import ensure_fmu
                path = ensure_fmu(*named, quiet=True)
        return FMUParticipant(path, name, step_ns=step_ns, parameters=params)
    if not isinstance(value, dict) or not value:
        raise ScenarioError(f"{where}.{kind} must be a non-empty table")
    if kind == "constant":
        bad = [k for k, v in value.items() if isinstance(v, bool) or not isinstance(v, (int, float))
               or not math.isfinite(v)]
        if bad:
            raise ScenarioError(f"{where}.constant: values must be finite numbers; not {', '.join(bad)}")
        return TableSource(name, tuple(Port(k, "") for k in value), [0], [list(map(float, value.values()))],
                           step_ns=step_ns)
    if kind == "table":
        if "time" not in value:
            raise ScenarioError(f"{where}.table needs a time column (s)")
        columns = {k: v for k, v in value.items() if k != "time"}
        try:
            times = np.array([_seconds_ns(t, f"{where}.table.time") if t else 0 for t in value["time"]])
            rows = np.array([list(map(float, col)) for col in columns.values()]).T
        except (TypeError, ValueError):
            raise ScenarioError(f"{where}.table: time and every column must be lists of numbers") from None
        if not columns or rows.shape != (len(times), len(columns)):
            raise ScenarioError(f"{where}.table: every column must have as many values as time ({len(times)})")
        if not np.all(np.isfinite(rows)):
            column = next(k for j, k in enumerate(columns) if not np.all(np.isfinite(rows[:, j])))
            raise ScenarioError(f"{where}.table: column {column} holds a value that is not a finite number")
        return TableSource(name, tuple(Port(k, "") for k in columns), times, rows, step_ns=step_ns)
    raise AssertionError(kind)


def _connections(items, participants: dict) -> list:
    from cosim.errors import WiringError
    from cosim.master import Connection, connect_matching
    if not isinstance(items, list) or not all(isinstance(c, str) for c in items):
        raise ScenarioError("connections must be a list of strings like 'a.out -> b.in' or 'a -> b'")
    out = []
    for text in items:
        left, sep, right = text.partition("->")
        if sep and "." not in left and "." not in right:
            source, target = left.strip(), right.strip()
            for end in (source, target):
                if end not in participants:
                    raise WiringError(f"connection {text!r}: no participant {end!r}; valid: {sorted(participants)}")
            matched = connect_matching(participants[source], participants[target])
            if not matched:
                raise WiringError(f"connection {text!r}: {target} has no input named as an output of {source}")
            out += matched
        else:
            c = Connection.parse(text)
            out += _elementwise(c, participants) or [c]
    return out


def _elementwise(c, participants: dict) -> list | None:
    """``a.u -> b.u_true``, where u is a block (ports u[...]) rather than a port: one connection per
    element, same indices on both sides; None when ``c`` names ports."""
    from cosim.errors import WiringError
    src, dst = participants.get(c.source), participants.get(c.target)
    if src is None or dst is None or "[" in c.output or "[" in c.input:
        return None
    outs = {p.name[len(c.output):] for p in src.outputs if p.name.startswith(c.output + "[")}
    ins = {p.name[len(c.input):] for p in dst.inputs if p.name.startswith(c.input + "[")}
    if not outs and not ins:
        return None
    if outs != ins:
        raise WiringError(f"connection {c}: {c.source}.{c.output}[...] and {c.target}.{c.input}[...] do not have the "
                          f"same elements ({len(outs)} and {len(ins)})")
    from cosim.master import Connection
    order = [p.name[len(c.output):] for p in src.outputs if p.name.startswith(c.output + "[")]
    return [Connection(c.source, c.output + idx, c.target, c.input + idx, c.convert) for idx in order]


def final_values(system, participant) -> list:
    """A participant's outputs at the end of a run, each as its type's Python value (float, int,
    bool; str for a String, a hex string for a Binary, so that the summary is JSON)."""
    from cosim.master.types import slot_values
    slot = system.slots[participant.name]
    values = slot_values(system.output_view(participant.name).copy(), [q.type for q in participant.outputs])
    if system.objects is not None:
        for j, port in enumerate(participant.outputs):
            if port.type in ("String", "Binary"):
                value = system.objects[slot.out_offset + j]
                values[j] = value.hex() if isinstance(value, bytes) else value
    return values


def _flat_limits(table: dict, prefix: str = "") -> dict:
    """TOML reads "plant.residual" = [..] as a key and plant.residual = [..] as a table: both mean the signal."""
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flat_limits(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def load(path, overrides=()):
    """Read and validate a system file: (System, settings dict, text)."""
    from cosim.master import System
    from cosim.master.execution import ENGINES
    from cosim.scenario import parse_overrides, read_toml
    path = Path(path)
    text, data = read_toml(path, what="system file")
    for key, value in parse_overrides(overrides).items():
        # dotted keys reach into tables: participants.controller.parameters.lambda=3
        node = data
        *parents, last = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ScenarioError(f"--set {key}: {part} is not a table")
        node[last] = value
    if not is_system_file(data) or not data["participants"]:
        raise ScenarioError(f"{path} has no [participants.NAME] tables; a system file needs at least one")
    unknown = sorted(set(data) - set(_TOP))
    if unknown:
        raise ScenarioError(f"{path}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(_TOP)} "
                            "(top-level keys go before the first [participants.NAME] table)")
    if "duration" not in data:
        raise ScenarioError(f"{path} lacks the duration (s)")
    engine = data.get("engine", "auto")
    if engine not in ENGINES:
        raise ScenarioError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine != "python":
        from cosim.native import available
        available()       # build the kernel before the run, so its wall time is the run's
    from cosim.scenario import _limits
    limits = data.get("limits", {})
    if not isinstance(limits, dict):
        raise ScenarioError("limits must be a table of \"participant.output\" = [low, high]")
    if "output" in data and not (isinstance(data["output"], str) and data["output"].strip()
                                 and "\0" not in data["output"]):
        raise ScenarioError(f"output must be a log path (a string), got {data['output']!r}")
    if not isinstance(data.get("algorithm", "gauss-seidel"), str):
        raise ScenarioError(f"algorithm must be one of gauss-seidel, jacobi, got {data['algorithm']!r}")
    settings = {"duration_ns": _seconds_ns(data["duration"], "duration"), "engine": engine,
                "limits": _limits(_flat_limits(limits)),
                "output": Path(data["output"]) if data.get("output") else Path("logs") / f"{path.stem}.mcap",
                "name": path.stem}
    built = {}
    try:
        for name, spec in data["participants"].items():
            built[name] = _participant(name, spec, path.parent)
        connections = _connections(data.get("connections", []), built)
        master_ns = _seconds_ns(data["master_step"], "master_step") if "master_step" in data else None
        system = System(list(built.values()), connections, master_step_ns=master_ns,
                        algorithm=data.get("algorithm", "gauss-seidel"))
    except BaseException:
        for p in built.values():
            p.terminate()
        raise
    return system, settings, text


def run(path, *, overrides=(), record: bool = True, output=None, progress=None, live=None,
        pace: float | None = None, max_duration_s: float | None = ranges.DURATION.high) -> SystemSummary:
    """Run a system file; the summary says how it ended and holds every final output.

    ``live`` (a cosim.live.LiveSession) serves the log's channels live (a system file has no
    reference to steer: clients only watch); ``pace``: simulated seconds per wall-clock second.
    """
    system, settings, text = load(path, overrides)
    return execute(system, settings, source=path, files=[("system.toml", "application/toml", text.encode())],
                   record=record, output=output, progress=progress, live=live, pace=pace,
                   max_duration_s=max_duration_s)


def execute(system, settings: dict, *, source, files=(), record: bool = True, output=None,
            progress=None, live=None, pace: float | None = None,
            max_duration_s: float | None = ranges.DURATION.high) -> SystemSummary:
    """Run a built system with its monitor and recorder: the one path of system files and SSPs.

    ``settings`` as :func:`load` makes them (duration_ns, engine, limits, output, name, and
    optionally duration_key: how the file names its duration, for the message when it is off the
    master step's grid); ``files`` are (name, media type, bytes) attached to the log before each
    FMU's modelDescription.xml. Terminates every participant when the run cannot start. ``live``,
    ``pace``: as for :func:`run`.
    """
    from cosim.master import Execution
    from cosim.master.monitor import DivergenceMonitor
    try:        # anything refused here ends the run before it starts: the FMUs are freed
        log, pace = check_run_options(record=record, log_path=Path(output) if output else settings["output"],
                                      live=live, pace=pace)
        duration_ns, step_ns = settings["duration_ns"], system.master_step_ns
        if max_duration_s is not None and duration_ns > max_duration_s * 1e9:
            key = settings.get("duration_key", "duration")
            raise ScenarioError(f"{key} = {duration_ns * 1e-9:g} s is more than {max_duration_s:g} s: a longer run "
                                "needs cosim run --long (scripts: max_duration_s=None)")
        if duration_ns % step_ns:
            # the master would stop at the last whole step before it: a silent cut
            key, n = settings.get("duration_key", "duration"), duration_ns // step_ns
            raise ScenarioError(f"{key} = {duration_ns * 1e-9:.9g} s is not a whole number of master steps of "
                                f"{step_ns * 1e-9:.9g} s; use {n * step_ns * 1e-9:.9g} or "
                                f"{(n + 1) * step_ns * 1e-9:.9g}")
        limits = bounds(settings["limits"])
        for b in limits:
            system.signal(b.participant, b.output)        # a misspelt limit is bad input, before the run
        observers = [DivergenceMonitor(limits, every_ns=max(system.master_step_ns, 10_000_000))]
        if record:
            from cosim.recording.recorder import scene_of
            scene = next((sc for sc in map(scene_of, system.participants) if sc is not None), None)
            metadata = {"system": {"file": str(source), "duration_ns": settings["duration_ns"],
                                   "engine": settings["engine"]}}
            observers.append(recorder_for(log, metadata=metadata, attachments=list(files) + fmu_attachments(
                system.participants), scene=scene, live=live, pace=pace))
    except InputError:
        for p in system.participants:
            p.terminate()
        raise
    observers += pacers(pace)
    execution = Execution(system, observers, progress=progress, engine=settings["engine"])
    result = execution.run(settings["duration_ns"])
    finals = {p.name: dict(zip([port.name for port in p.outputs], final_values(system, p)))
              for p in system.participants}
    return SystemSummary(system=settings["name"], participants=[p.name for p in system.participants],
                         stop_reason=result.stop_reason, faulted=result.faulted, log=str(log) if log else None,
                         real_time_factor=result.real_time_factor, sim_time_s=result.t_end_ns * 1e-9,
                         wall_s=result.wall_s, engine=execution.engine, engine_note=execution.engine_note,
                         final_outputs=finals)
