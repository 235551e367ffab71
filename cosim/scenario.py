"""Scenarios: what to run, as a TOML file, validated before anything runs.

A scenario names a start and a goal, the legs to observe, the controller's
gain, sample period and latency, the plant's timestep, the duration, the
reference trajectory, the measurement noise and the output log. Keys (SI
units; ``noise.*``, ``plant.*``, ``fault.*`` may also be written as tables):

=====================  ========================================================  ===========
key                    meaning                                                   default
=====================  ========================================================  ===========
start, goal            platform positions [x, y, z] (m)                          required
legs                   observed legs, e.g. [1, 3]                                required
duration               simulated time (s)                                        required
lambda                 control gain (1/s)                                        5.0
controller_period      sample period of the controller (s)                       0.001
latency                computation delay of the controller, 0 <= L < period (s)  0.0
plant_timestep         MuJoCo timestep (s)                                       0.0005
trajectory             "step" (goal at once) or "line" (straight line)           "step"
trajectory_time        time to travel the line (s)                               duration/2
noise.kind             "none", "white" (per sample) or "constant" (per run)      "none"
noise.angle_deg        half-angle of the direction error cone (deg)              0.0
noise.seed             seed of the noise generator                               0
tolerance              final position error that counts as converged (m)         1e-4
sigma_threshold        damping threshold of the controller (1/m)                 FMU default
fmi_version            2 or 3: which build of the project's controller FMU       2
controller_fmu         path of another controller FMU with the same variables   project's
scene_rate             rate of the 3D scene in the log (Hz)                      30
output                 log path (relative to the working directory)              logs/NAME.mcap
engine                 "auto", "compiled" or "python" (cosim.master.compiled)    "auto"
plant.<name>           a plant parameter (cosim.plant.PlantParams)               —
fault.target/input/    inject a bad value into an input from a time:             —
  time/value/mode        e.g. target = "controller", input = "u[1,1]"
=====================  ========================================================  ===========

Unknown keys, missing required keys, values of the wrong type, unreachable
start or goal, a leg set of one or unknown legs, and periods that do not fit
the plant timestep are all ScenarioErrors naming the key and what is valid.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cosim.errors import InputError, ScenarioError

NS = 1_000_000_000

_REQUIRED = ("start", "goal", "legs", "duration")

#: largest TOML file read (bytes): the shipped ones are under 4 kB
MAX_TOML_BYTES = 10_000_000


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
    scene_rate: float = 30.0
    output: str | None = None
    engine: str = "auto"
    plant: dict = field(default_factory=dict)
    fault: dict = field(default_factory=dict)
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
    "sigma_threshold": "sigma_threshold", "fmi_version": "fmi_version", "controller_fmu": "controller_fmu",
    "scene_rate": "scene_rate", "output": "output", "engine": "engine",
}
_FAULT_KEYS = ("target", "input", "time", "value", "mode")
SCENARIO_KEYS = tuple(_KEYS) + tuple(f"fault.{k}" for k in _FAULT_KEYS) + ("plant.<parameter>",)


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


def load(path, overrides=()) -> Scenario:
    """Read and validate a scenario file; ``overrides`` are "key=value" strings (TOML values)."""
    path = Path(path)
    text, data = read_toml(path)
    flat = _flatten(data)
    flat.update(parse_overrides(overrides))
    return from_mapping(_nest(flat), name=path.stem, source=text)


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


def from_mapping(data: dict, *, name: str = "scenario", source: str = "") -> Scenario:
    """Validate a nested mapping of scenario keys."""
    from cosim.kinematics import inverse_kinematics, parse_legs
    from cosim.master.execution import ENGINES
    from cosim.master.measurement import NOISE_KINDS

    flat = _flatten(data)
    plant = {k[6:]: v for k, v in flat.items() if k.startswith("plant.")}
    fault = {k[6:]: v for k, v in flat.items() if k.startswith("fault.")}
    rest = {k: v for k, v in flat.items() if not (k.startswith("plant.") or k.startswith("fault."))}
    unknown = sorted(set(rest) - set(_KEYS)) + sorted(f"fault.{k}" for k in set(fault) - set(_FAULT_KEYS))
    if unknown:
        raise ScenarioError(f"unknown scenario key(s) {', '.join(unknown)}; valid: {', '.join(SCENARIO_KEYS)}")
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
    for key, attr, low, strict in (("duration", "duration", 0.0, True), ("lambda", "lam", 0.0, True),
                                   ("controller_period", "controller_period", 0.0, True),
                                   ("plant_timestep", "plant_timestep", 0.0, True),
                                   ("latency", "latency", 0.0, False), ("tolerance", "tolerance", 0.0, True),
                                   ("noise.angle_deg", "noise_angle_deg", 0.0, False),
                                   ("scene_rate", "scene_rate", 0.0, True),
                                   ("trajectory_time", "trajectory_time", 0.0, True),
                                   ("sigma_threshold", "sigma_threshold", 0.0, True)):
        if attr in v:
            v[attr] = _number(v[attr], key, low, strict)
    if "noise_seed" in v:
        v["noise_seed"] = _integer(v["noise_seed"], "noise.seed")
    if "fmi_version" in v:
        v["fmi_version"] = _integer(v["fmi_version"], "fmi_version")
        if v["fmi_version"] not in (2, 3):
            raise ScenarioError(f"fmi_version must be 2 or 3, got {v['fmi_version']}")
    for key, attr in (("output", "output"), ("controller_fmu", "controller_fmu")):
        if attr in v and not isinstance(v[attr], str):
            raise ScenarioError(f"{key} must be a path string, got {v[attr]!r}")
    if v.get("trajectory", "step") not in ("step", "line"):
        raise ScenarioError(f"trajectory must be 'step' or 'line', got {v['trajectory']!r}")
    if v.get("engine", "auto") not in ENGINES:
        raise ScenarioError(f"engine must be one of {', '.join(ENGINES)}, got {v['engine']!r}")
    if v.get("noise_kind", "none") not in NOISE_KINDS:
        raise ScenarioError(f"noise.kind must be one of {', '.join(NOISE_KINDS)}, got {v['noise_kind']!r}")
    s = Scenario(name=name, plant=plant, fault=fault, source=source, **v)

    # time base: everything on integer ns, the controller grid on the plant's
    for key, seconds in (("plant_timestep", s.plant_timestep), ("controller_period", s.controller_period),
                         ("latency", s.latency), ("duration", s.duration)):
        if seconds and abs(_ns(seconds) - seconds * NS) > 1e-3:
            raise ScenarioError(f"{key} = {seconds!r} s is not a whole number of nanoseconds")
    if s.period_ns % s.plant_step_ns:
        raise ScenarioError(f"controller_period {s.controller_period} s is not an integer multiple of "
                            f"plant_timestep {s.plant_timestep} s; valid periods: k x {s.plant_timestep} s")
    if not s.latency_ns < s.period_ns:
        raise ScenarioError(f"latency {s.latency} s must be at least 0 and below controller_period "
                            f"{s.controller_period} s")
    if s.latency_ns % s.plant_step_ns:
        raise ScenarioError(f"latency {s.latency} s is not an integer multiple of plant_timestep "
                            f"{s.plant_timestep} s (the plant only sees a new command at its own steps)")
    if s.duration_ns < s.period_ns:
        raise ScenarioError(f"duration {s.duration} s is shorter than one controller period")
    for key, P in (("start", s.start), ("goal", s.goal)):
        try:
            inverse_kinematics(P)
        except InputError as exc:
            raise ScenarioError(f"{key}: {exc}") from None
    if s.fault:
        for k in ("target", "input", "time"):
            if k not in s.fault:
                raise ScenarioError(f"fault needs fault.target, fault.input and fault.time; missing fault.{k}")
    return s


def _position(value, key):
    try:
        P = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise ScenarioError(f"{key} must be [x, y, z] in m, got {value!r}") from None
    if len(P) != 3 or not all(math.isfinite(x) for x in P):
        raise ScenarioError(f"{key} must be three finite numbers [x, y, z] in m, got {value!r}")
    return P


def _number(value, key, low, strict):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value < low or (strict and value == low):
        relation = ">" if strict else ">="
        raise ScenarioError(f"{key} must be finite and {relation} {low:g}, got {value!r}")
    return value


def _integer(value, key):
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(f"{key} must be an integer, got {value!r}")
    return value


__all__ = ["Scenario", "SCENARIO_KEYS", "from_mapping", "load", "parse_overrides"]
