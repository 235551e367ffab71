"""Scenarios: what to run, as a TOML file, validated before anything runs.

A scenario names a start and a goal, the legs to observe, the controller's
gain, sample period and latency, the plant's timestep, the duration, the
reference trajectory, the measurement noise and the output log. Keys (SI
units; ``noise.*``, ``plant.*``, ``fault.*`` may also be written as tables):

=====================  ===================================================  ======================  ===========
key                    meaning                                              valid (cosim.ranges)    default
=====================  ===================================================  ======================  ===========
start, goal            platform positions [x, y, z] (m)                     below the base (z < 0)  required
                                                                            and in reach
legs                   observed legs, e.g. [1, 3]                           2 to 4 of 1..4          required
duration               simulated time (s)                                   (0, 600]; more with     required
                                                                            ``cosim run --long``
lambda                 control gain (1/s)                                   [0.001, 1e4]            5.0
controller_period      sample period of the controller (s)                  [1e-6, 10], k x step    0.001
latency                computation delay of the controller (s)              [0, period), k x step   0.0
plant_timestep         MuJoCo timestep, the plant FMU's communication       [1e-5, 0.01]            0.0005
                         step (s)
trajectory             "step" (goal at once) or "line" (straight line)                              "step"
trajectory_time        time to travel the line (s)                          (0, duration]           duration/2
noise.kind             "none", "white" (per sample) or "constant" (per run)                         "none"
noise.angle_deg        half-angle of the direction error cone (deg)         [0, 10]                 0.0
noise.seed             seed of the noise generator                          [0, 2^63 - 1]           0
tolerance              final position error that counts as converged (m)    (0, 1]                  1e-4
sigma_threshold        damping threshold of the controller (1/m)            (0, 10]                 FMU default
fmi_version            2 or 3: which build of the project's FMUs                                    2
controller_fmu         path of another controller FMU with the same variables                       project's
plant_fmu              path of another plant FMU with the same variables                            project's
measurement_fmu        path of another measurement FMU with the same variables                      project's
scene_rate             rate of the 3D scene in the log (Hz)                 (0, 1000]               30
output                 log path (relative to the working directory)                                 logs/NAME.mcap
engine                 "auto", "compiled" or "python" (cosim.master.compiled)                       "auto"
algorithm              "gauss-seidel" or "jacobi": how values cross at a                            "gauss-seidel"
                         point (cosim.master.system; jacobi is libcosim's)
plant.<name>           a parameter of the plant FMU (docs/plant.md), e.g.   checked by the plant    —
                         plant.servo_kv = 80, plant.eq_solref = [0.001, 1]    FMU's variable table
limits.<signal>        [low, high] a signal must stay in, else the run      low <= high             the workspace box,
                         stops as diverged, e.g.                                                    residual, tilt
                         "limits.plant.residual" = [0, 1e-3]
fault.target/input/    inject a bad value into an input from a time:        time >= 0 s (past the   —
  time/value/mode        e.g. target = "controller", input = "u[1,1]"       end: never); any value
camera.<key>           a camera rig measures the directions instead of      cosim.camera.config     no camera
                         [noise] (pixel_noise_px, seed, image_rate_hz,
                         frame_rate_hz, latency_s, the rig, ...)
=====================  ===================================================  ======================  ===========

Unknown keys, missing required keys, values of the wrong type or out of their
range, unreachable start or goal, a leg set of one or unknown legs, and
periods that do not fit the plant timestep are all ScenarioErrors naming the
key and what is valid, in the file's units, with plain numbers.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from cosim import ranges
from cosim.errors import InputError, ScenarioError
from cosim.ranges import plain

NS = 1_000_000_000

_REQUIRED = ("start", "goal", "legs", "duration")

#: what the divergence monitor checks unless a scenario says otherwise: signal -> (low, high, what)
DEFAULT_LIMITS = {
    "plant.P[1]": (-0.8, 0.8, "platform left the workspace"),
    "plant.P[2]": (-0.8, 0.8, "platform left the workspace"),
    "plant.P[3]": (-1.25, -0.2, "platform left the workspace"),
    "plant.residual": (0.0, 1e-3, "loop-closure constraints blew up"),
    "plant.tilt": (0.0, math.radians(5.0), "platform rotated"),
}

#: largest TOML file read (bytes): the shipped ones are under 4 kB
MAX_TOML_BYTES = 10_000_000
#: longest duration even for a long run (s): times are int64 nanoseconds (up to 9.2e9 s)
LONGEST_S = 1e9


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (SI units). See the module docstring for the keys."""

    name: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    legs: tuple[int, ...]
    duration: float
    lam: float = 5.0
    controller_period: float = 0.001
    latency: float = 0.0
    plant_timestep: float = 0.0005
    trajectory: str = "step"
    trajectory_time: float | None = None
    noise_kind: str = "none"
    noise_angle_deg: float = 0.0
    noise_seed: int = 0
    tolerance: float = 1e-4
    sigma_threshold: float | None = None
    fmi_version: int = 2
    controller_fmu: str | None = None
    plant_fmu: str | None = None
    measurement_fmu: str | None = None
    scene_rate: float = 30.0
    output: str | None = None
    engine: str = "auto"
    algorithm: str = "gauss-seidel"
    plant: dict = field(default_factory=dict)
    fault: dict = field(default_factory=dict)
    camera: dict | None = None  # the [camera] table as given (cosim.camera.config); None: no camera
    limits: dict = field(default_factory=lambda: dict(DEFAULT_LIMITS))   # signal -> (low, high, what)
    source: str = ""            # the TOML text the scenario came from (for the log)

    # -- integer time -------------------------------------------------------------------
    @property
    def plant_step_ns(self) -> int:
        return _ns(self.plant_timestep)

    @property
    def period_ns(self) -> int:
        return _ns(self.controller_period)

    @property
    def latency_ns(self) -> int:
        return _ns(self.latency)

    @property
    def duration_ns(self) -> int:
        return _ns(self.duration)

    @property
    def controller_step_ns(self) -> int:
        """The FMU's communication step: the grid on which samples and output changes fall."""
        return math.gcd(self.period_ns, self.latency_ns) if self.latency_ns else self.period_ns

    @property
    def output_path(self) -> Path:
        return Path(self.output) if self.output else Path("logs") / f"{self.name}.mcap"

    def as_dict(self) -> dict:
        """The resolved scenario with its file keys (for logs and reports)."""
        out = {}
        for key, attr in _KEYS.items():
            out[key] = _plain(getattr(self, attr))
        out["trajectory_time"] = self.trajectory_seconds
        out["output"] = str(self.output_path)
        for k, v in self.plant.items():
            out[f"plant.{k}"] = v
        for k, v in self.fault.items():
            out[f"fault.{k}"] = v
        if self.camera is not None:
            out.update({f"camera.{k}": v for k, v in self.camera.items()} or {"camera": {}})
        for k, (low, high, _) in self.limits.items():
            if DEFAULT_LIMITS.get(k, (None, None))[:2] != (low, high):
                out[f"limits.{k}"] = [low, high]
        out["name"] = self.name
        return out

    @property
    def trajectory_seconds(self) -> float:
        return self.trajectory_time if self.trajectory_time is not None else self.duration / 2

    def with_values(self, **changes) -> "Scenario":
        """A copy with file keys changed (``noise.seed=3`` style names allowed), validated again."""
        flat = self.as_dict()
        flat.pop("name")
        if self.trajectory_time is None:
            flat.pop("trajectory_time")
        if self.output is None:
            flat.pop("output")
        flat = {k: v for k, v in flat.items() if v is not None}
        flat.update(changes)
        return from_mapping(_nest(flat), name=self.name, source=self.source)


# scenario file key -> attribute
_KEYS = {
    "start": "start", "goal": "goal", "legs": "legs", "duration": "duration", "lambda": "lam",
    "controller_period": "controller_period", "latency": "latency", "plant_timestep": "plant_timestep",
    "trajectory": "trajectory", "trajectory_time": "trajectory_time", "noise.kind": "noise_kind",
    "noise.angle_deg": "noise_angle_deg", "noise.seed": "noise_seed", "tolerance": "tolerance",
    "sigma_threshold": "sigma_threshold", "fmi_version": "fmi_version", "controller_fmu": "controller_fmu", "plant_fmu": "plant_fmu", "measurement_fmu": "measurement_fmu",
    "scene_rate": "scene_rate", "output": "output", "engine": "engine", "algorithm": "algorithm",
}
_FAULT_KEYS = ("target", "input", "time", "value", "mode")
SCENARIO_KEYS = tuple(_KEYS) + tuple(f"fault.{k}" for k in _FAULT_KEYS) + ("plant.<parameter>", "limits.<signal>",
                                                                          "camera.<key>")


def _ns(seconds: float) -> int:
    return int(round(seconds * NS))


def _plain(v):
    return list(v) if isinstance(v, tuple) else v


def _flatten(mapping: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in mapping.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _nest(flat: dict) -> dict:
    out: dict = {}
    for key, v in flat.items():
        parts = key.split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):     # "noise = 3" and "noise.kind = ..." together
                raise ScenarioError(f"scenario key {p!r} is given both as a value and as a table ({key!r})")
        if isinstance(d.get(parts[-1]), dict) and not isinstance(v, dict):
            raise ScenarioError(f"scenario key {key!r} is given both as a table and as a value")
        d[parts[-1]] = v
    return out


def read_toml(path, what: str = "scenario") -> tuple[str, dict]:
    """(text, parsed) of a TOML file; a missing, unreadable, non-UTF-8 or invalid file is a ScenarioError.

    TOML files are UTF-8 (the TOML specification); a Latin-1 file or a binary
    one is refused with the offset of the first byte that is not UTF-8. A
    UTF-8 byte-order mark, which some editors write, is accepted.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_TOML_BYTES + 1)     # not all of /dev/zero
    except FileNotFoundError:
        raise ScenarioError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise ScenarioError(f"{what} {path} is a directory, not a TOML file") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read {what} {path}: {exc.strerror}") from None
    if len(raw) > MAX_TOML_BYTES:
        raise ScenarioError(f"{what} {path} is larger than {MAX_TOML_BYTES // 1_000_000} MB; scenario, sweep and "
                            "system files are short TOML texts")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{what} {path} is not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at offset "
                            f"{exc.start}); TOML files must be UTF-8") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{what} {path} is not valid TOML: {exc}") from None


def load(path, overrides=(), *, max_duration_s: float | None = ranges.DURATION.high) -> Scenario:
    """Read and validate a scenario file; ``overrides`` are "key=value" strings (TOML values).

    ``max_duration_s``: see :func:`from_mapping` (None for a long run).
    """
    path = Path(path)
    text, data = read_toml(path)
    flat = _flatten(data)
    flat.update(parse_overrides(overrides))
    return from_mapping(_nest(flat), name=path.stem, source=text, max_duration_s=max_duration_s)


def parse_overrides(overrides) -> dict:
    """["noise.seed=3", "legs=[1,2]"] -> {"noise.seed": 3, "legs": [1, 2]}; bare words are strings."""
    out = {}
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"--set {item!r}: expected key=value, e.g. --set lambda=2")
        key, value = (s.strip() for s in item.split("=", 1))
        try:
            out[key] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = value
    return out


def from_mapping(data: dict, *, name: str = "scenario", source: str = "",
                 max_duration_s: float | None = ranges.DURATION.high) -> Scenario:
    """Validate a nested mapping of scenario keys.

    Every number must lie in its range (module docstring, cosim.ranges);
    ``duration`` and ``trajectory_time`` at most ``max_duration_s`` (default
    600 s, a limit that catches a mistyped duration; None: up to LONGEST_S,
    what the integer nanosecond time base holds).
    """
    from cosim.kinematics import check_position, parse_legs
    from cosim.master.execution import ENGINES
    from cosim.models.directions import KINDS as NOISE_KINDS

    if not isinstance(data, dict):
        raise ScenarioError(f"a scenario is a table of keys, got {type(data).__name__}")
    flat = _flatten(data)
    plant = _plant_parameters({k[6:]: v for k, v in flat.items() if k.startswith("plant.")})
    fault = {k[6:]: v for k, v in flat.items() if k.startswith("fault.")}
    limits = dict(DEFAULT_LIMITS)
    limits.update(_limits({k[7:]: v for k, v in flat.items() if k.startswith("limits.")}))
    if "camera" in data and not isinstance(data["camera"], dict):
        raise ScenarioError(f"camera must be a table ([camera] with its keys), got {data['camera']!r}")
    camera = {k[7:]: v for k, v in flat.items() if k.startswith("camera.")}
    if camera or isinstance(data.get("camera"), dict) or "camera" in flat:
        camera = camera or {}
    else:
        camera = None
    flat.pop("camera", None)
    rest = {k: v for k, v in flat.items() if not k.startswith(("plant.", "fault.", "limits.", "camera."))}
    unknown = sorted(set(rest) - set(_KEYS)) + sorted(f"fault.{k}" for k in set(fault) - set(_FAULT_KEYS))
    if unknown:     # a quoted TOML key may hold a newline: shown escaped, the message stays one line
        shown = ", ".join(k if k.isprintable() and k.strip() else repr(k) for k in unknown)
        raise ScenarioError(f"unknown scenario key(s) {shown}; valid: {', '.join(SCENARIO_KEYS)}")
    missing = [k for k in _REQUIRED if k not in rest]
    if missing:
        raise ScenarioError(f"scenario lacks required key(s) {', '.join(missing)}")

    values = {}
    for key, attr in _KEYS.items():
        if key in rest:
            values[attr] = rest[key]
    v = values
    v["start"] = _position(v["start"], "start")
    v["goal"] = _position(v["goal"], "goal")
    try:
        v["legs"] = parse_legs(v["legs"])
    except InputError as exc:
        raise ScenarioError(str(exc)) from None
    duration_range = replace(ranges.DURATION, high=LONGEST_S if max_duration_s is None
                             else min(float(max_duration_s), LONGEST_S))
    for key, attr, valid in (("lambda", "lam", ranges.GAIN),
                             ("controller_period", "controller_period", ranges.PERIOD),
                             ("plant_timestep", "plant_timestep", ranges.PLANT_TIMESTEP),
                             ("tolerance", "tolerance", ranges.TOLERANCE),
                             ("scene_rate", "scene_rate", ranges.SCENE_RATE),
                             ("trajectory_time", "trajectory_time", duration_range),
                             ("sigma_threshold", "sigma_threshold", ranges.SIGMA_THRESHOLD)):
        if attr in v:
            v[attr] = _number(v[attr], key, valid)
    if "duration" in v:
        v["duration"] = _duration(v["duration"], duration_range)
    if "latency" in v:
        v["latency"] = _number(v["latency"], "latency", ranges.Range("latency", "s", 0.0, ranges.PERIOD.high))
    if "noise_angle_deg" in v:
        angle = _number(v["noise_angle_deg"], "noise.angle_deg", ranges.Range("", "deg", -math.inf, math.inf))
        ranges.NOISE_ANGLE.check(math.radians(angle), "noise.angle_deg", error=ScenarioError)
        v["noise_angle_deg"] = angle
    if "noise_seed" in v:
        v["noise_seed"] = _integer(v["noise_seed"], "noise.seed")
        if not 0 <= v["noise_seed"] < 2 ** 63:
            raise ScenarioError(f"noise.seed must be a whole number from 0 to 2^63 - 1, got {v['noise_seed']}")
    if "fmi_version" in v:
        v["fmi_version"] = _integer(v["fmi_version"], "fmi_version")
        if v["fmi_version"] not in (2, 3):
            raise ScenarioError(f"fmi_version must be 2 or 3, got {v['fmi_version']}")
    for key, attr in (("output", "output"), ("controller_fmu", "controller_fmu"), ("plant_fmu", "plant_fmu"),
                      ("measurement_fmu", "measurement_fmu")):
        if attr in v and not (isinstance(v[attr], str) and v[attr].strip() and "\0" not in v[attr]):
            raise ScenarioError(f"{key} must be a path string, got {v[attr]!r}")
    if not _one_of(v.get("trajectory", "step"), ("step", "line")):
        raise ScenarioError(f"trajectory must be 'step' or 'line', got {v['trajectory']!r}")
    from cosim.master.system import ALGORITHMS
    for key, attr, choices, default in (("engine", "engine", ENGINES, "auto"),
                                        ("noise.kind", "noise_kind", NOISE_KINDS, "none"),
                                        ("algorithm", "algorithm", ALGORITHMS, "gauss-seidel")):
        if not _one_of(v.get(attr, default), choices):
            raise ScenarioError(f"{key} must be one of {', '.join(choices)}, got {v[attr]!r}")
    s = Scenario(name=name, plant=plant, fault=fault, limits=limits, source=source, camera=camera, **v)

    # time base: everything on integer ns, the controller grid on the plant's
    for key, seconds in (("plant_timestep", s.plant_timestep), ("controller_period", s.controller_period),
                         ("latency", s.latency), ("duration", s.duration)):
        if seconds and abs(_ns(seconds) - seconds * NS) > 1e-3:
            raise ScenarioError(f"{key} = {plain(seconds)} s is not a whole number of nanoseconds")
    if s.period_ns % s.plant_step_ns:
        raise ScenarioError(f"controller_period {plain(s.controller_period)} s is not an integer multiple of "
                            f"plant_timestep {plain(s.plant_timestep)} s; valid periods: k x "
                            f"{plain(s.plant_timestep)} s")
    if not s.latency_ns < s.period_ns:
        raise ScenarioError(f"latency {plain(s.latency)} s must be at least 0 and below controller_period "
                            f"{plain(s.controller_period)} s")
    if s.latency_ns % s.plant_step_ns:
        raise ScenarioError(f"latency {plain(s.latency)} s is not an integer multiple of plant_timestep "
                            f"{plain(s.plant_timestep)} s (the plant only sees a new command at its own steps)")
    if s.duration_ns < s.period_ns:
        raise ScenarioError(f"duration {plain(s.duration)} s is shorter than one controller period "
                            f"({plain(s.controller_period)} s)")
    if s.trajectory_time is not None and s.trajectory_time > s.duration:
        # the line's reference is tabulated at every period up to trajectory_time: beyond the run it is waste
        raise ScenarioError(f"trajectory_time {plain(s.trajectory_time)} s must be at most the duration "
                            f"{plain(s.duration)} s")
    for key, P in (("start", s.start), ("goal", s.goal)):
        try:
            check_position(P)
        except InputError as exc:
            raise ScenarioError(f"{key}: {exc}") from None
    if s.fault:
        _check_fault(s.fault, s.duration)
    if s.camera is not None:
        from cosim.camera.config import check
        check(s)
    return s


def _plant_parameters(given: dict) -> dict:
    """``plant.*`` keys checked against the plant FMU's parameters (names, and numbers of the right kind)."""
    if not given:
        return {}
    from cosim.models.quattro_mjcf import PHYSICS
    valid = [k for k in PHYSICS]
    out = {}
    for key, value in given.items():
        if key not in PHYSICS:
            hint = {"start": "use the key start"}.get(key)     # plant.timestep is a key: refused below
            raise ScenarioError(f"unknown plant parameter plant.{key}" + (f" ({hint})" if hint else "")
                                + f"; valid: {', '.join('plant.' + k for k in valid)}")
        default = PHYSICS[key]
        if key == "timestep":
            raise ScenarioError("plant.timestep: use the key plant_timestep")
        if isinstance(default, tuple):
            if (not isinstance(value, (list, tuple)) or len(value) != len(default)
                    or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in value)):
                raise ScenarioError(f"plant.{key} must be a list of {len(default)} numbers, got {value!r}")
            out[key] = [float(x) for x in value]
        elif isinstance(default, int):
            out[key] = _integer(value, f"plant.{key}")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ScenarioError(f"plant.{key} must be a finite number, got {value!r}")
            out[key] = float(value)
    return out


def _limits(given: dict) -> dict:
    """``limits."participant.output" = [low, high]`` -> {signal: (low, high, what)}."""
    out = {}
    for signal, value in given.items():
        if "." not in signal:
            raise ScenarioError(f"limits.{signal}: name a signal as participant.output, e.g. "
                                f"\"limits.plant.residual\" = [0, 1e-3]")
        try:
            low, high = (float(x) for x in value)
        except (TypeError, ValueError):
            raise ScenarioError(f"limits.{signal} must be [low, high], got {value!r}") from None
        if math.isnan(low) or math.isnan(high) or low > high:
            raise ScenarioError(f"limits.{signal} = [{low:g}, {high:g}] needs low <= high")
        what = DEFAULT_LIMITS.get(signal, (None, None, ""))[2]
        out[signal] = (low, high, what)
    return out


def _position(value, key):
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise ScenarioError(f"{key} must be [x, y, z] in m, got {value!r}")
    if len(value) != 3 or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in value):
        raise ScenarioError(f"{key} must be three finite numbers [x, y, z] in m, got {value!r}")
    P = tuple(float(x) for x in value)
    if not all(math.isfinite(x) for x in P):
        raise ScenarioError(f"{key} must be three finite numbers [x, y, z] in m, got "
                            f"[{', '.join(plain(x) for x in P)}]")
    return P


def _number(value, key, valid):
    """A TOML number (int or float, not a boolean or a string) inside ``valid`` (a cosim.ranges.Range)."""
    return valid.check(value, key, error=ScenarioError)     # its number test: the same message


def _duration(value, valid):
    """The duration (s); beyond the sane limit the message says how to ask for a long run."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"duration must be a number, got {value!r}")
    v = float(value) if abs(value) < 1e308 else math.inf
    if not math.isfinite(v):
        raise ScenarioError(f"duration must be a finite number of seconds, got {plain(v)}")
    if valid.high < LONGEST_S and v > valid.high:
        raise ScenarioError(f"duration {plain(v)} s is longer than {plain(valid.high)} s, the limit that catches a "
                            f"mistyped duration; to run it anyway: cosim run --long (scripts: "
                            f"cosim.scenario.load(..., max_duration_s=None))")
    return valid.check(v, "duration", error=ScenarioError)


def _integer(value, key):
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{key} must be an integer, got {value!r}")
    return value


def _one_of(value, choices) -> bool:
    return isinstance(value, str) and value in choices


def _check_fault(fault: dict, duration: float) -> None:
    """fault.*: who, which input, from when (s, within the run), what value (a number; NaN is a fault too)."""
    for k in ("target", "input", "time"):
        if k not in fault:
            raise ScenarioError(f"fault needs fault.target, fault.input and fault.time; missing fault.{k}")
    for k in ("target", "input"):
        if not (isinstance(fault[k], str) and fault[k].strip()):
            raise ScenarioError(f"fault.{k} must be a name (a string), got {fault[k]!r}")
    _number(fault["time"], "fault.time", ranges.Range("fault time", "s", 0.0, LONGEST_S))   # beyond the run: never fires
    if "value" in fault and (isinstance(fault["value"], bool) or not isinstance(fault["value"], (int, float))):
        raise ScenarioError(f"fault.value must be a number (nan and inf are allowed: they are faults), "
                            f"got {fault['value']!r}")
    if "value" in fault and isinstance(fault["value"], int) and abs(fault["value"]) >= 2 ** 1023:
        raise ScenarioError(f"fault.value {fault['value']} is too large for a float")
    if not _one_of(fault.get("mode", "set"), ("set", "add")):
        raise ScenarioError(f"fault.mode must be 'set' or 'add', got {fault['mode']!r}")


__all__ = ["Scenario", "SCENARIO_KEYS", "from_mapping", "load", "parse_overrides"]
