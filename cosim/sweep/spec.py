"""Sweep files: a base scenario and the values to run it at, validated before anything runs.

A sweep file is TOML (paths relative to the sweep file; SI units)::

    base = "../sim1_legs13.toml"       # the base scenario (required)
    name = "period_latency"            # optional; default: the file's stem

    [set]                               # optional: fixed overrides of the base
    tolerance = 1e-4

    [grid]                              # optional: the Cartesian product of these lists
    latency_fraction = [0.0, 0.25, 0.5]
    legs = [[1, 3], [1, 2, 3, 4]]

    [[points]]                          # optional: listed points (each a table of keys)
    controller_period = 0.001
    duration = 3.0
    [[points]]
    controller_period = 0.35
    duration = 60.0

The points run are every listed point crossed with every combination of the
grid: for each ``[[points]]`` entry in file order (or one empty point when
there are none), every grid combination in ``itertools.product`` order (the
last grid key varies fastest). A point is the base, then ``[set]``, then the
listed point's keys, then the grid's; a key may not be both listed and in the
grid. Point indices count from 0 in that order; they name the runs
(``point-0007``) and order the result table.

Keys are the scenario keys (:data:`cosim.scenario.SCENARIO_KEYS`, including
``plant.<parameter>`` and ``fault.*``; ``output`` is the sweep's to choose)
plus one sweep key:

``latency_fraction``
    latency as a fraction f of the point's period, 0 <= f < 1; the latency
    run is f x period rounded to the nearest multiple of ``plant_timestep``
    (a tie to the shorter; the plant only sees a new command at its own
    steps), e.g. 25 % of 1 ms at a 0.5 ms plant step is 0, and that resolved
    latency is what the table shows and the model predicts with. Exclusive
    with ``latency``.

A key whose scenario value is a list (``legs``, ``start``, ``goal``) takes a
list of lists in the grid: ``legs = [[1, 3], [1, 2, 3, 4]]``. Every point is
validated as a scenario before anything runs; the first invalid one is a
ScenarioError naming the point and its values.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

from cosim.errors import ScenarioError
from cosim.scenario import NS, SCENARIO_KEYS, Scenario, read_toml
from cosim.scenario import load as load_scenario

#: sweep-only keys, resolved into scenario keys per point
DERIVED_KEYS = ("latency_fraction",)
#: top-level keys of a sweep file
FILE_KEYS = ("base", "name", "set", "grid", "points")
#: scenario keys whose value is itself a list
LIST_VALUED = ("legs", "start", "goal")
#: keys the sweep sets itself
RESERVED = ("output",)
#: most points a sweep may have (the shipped one has 120)
MAX_POINTS = 10_000


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep (0-based): the run's name and its table row.
    values : dict
        The swept keys of this point as written in the sweep file (the
        listed point's and the grid's), in column order.
    scenario : Scenario
        The validated scenario this point runs.
    """

    index: int
    values: dict
    scenario: Scenario

    def describe(self) -> str:
        """``controller_period=0.45, legs=[1, 3]`` for messages."""
        return ", ".join(f"{k}={_show(v)}" for k, v in self.values.items())


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the base scenario and every point.

    Attributes
    ----------
    name : str
    path : Path or None
        The sweep file.
    base : Scenario
        The base scenario with ``[set]`` applied (without it when ``[set]``
        only validates together with each point's values).
    base_path : Path or None
    keys : tuple of str
        The swept keys, in column order: the listed points' keys (first
        appearance), then the grid's (file order).
    points : tuple of SweepPoint
    source : str
        The sweep file's text (for the report).
    """

    name: str
    path: Path | None
    base: Scenario
    base_path: Path | None
    keys: tuple[str, ...]
    points: tuple[SweepPoint, ...]
    fixed: dict = field(default_factory=dict)
    source: str = ""

    def __len__(self) -> int:
        return len(self.points)


def load(path) -> Sweep:
    """Read and validate a sweep file (see the module docstring)."""
    path = Path(path)
    text, data = read_toml(path, "sweep file")
    return from_mapping(data, base_dir=path.parent, name=str(data.get("name", path.stem)), path=path, source=text)


def from_mapping(data: dict, *, base_dir=".", name: str = "sweep", path: Path | None = None, source: str = "",
                 base: Scenario | None = None) -> Sweep:
    """Validate a sweep given as a mapping (the parsed TOML).

    ``base`` may be given instead of a ``base`` path (tests, scripts).
    """
    where = f"sweep {path}" if path is not None else f"sweep {name!r}"
    unknown = sorted(set(data) - set(FILE_KEYS))
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(unknown)}; valid: {', '.join(FILE_KEYS)} "
                            "(scenario keys go in [set], [grid] or [[points]])")
    base_path = None
    if base is None:
        if "base" not in data:
            raise ScenarioError(f"{where}: needs base = \"path/to/scenario.toml\" (relative to the sweep file)")
        if not isinstance(data["base"], str):
            raise ScenarioError(f"{where}: base must be a path string, got {data['base']!r}")
        base_path = (Path(base_dir) / data["base"])
        base = load_scenario(base_path)
    if not isinstance(data.get("name", name), str) or not str(data.get("name", name)).strip():
        raise ScenarioError(f"{where}: name must be a non-empty string")
    name = str(data.get("name", name))

    fixed = _flat_table(data.get("set", {}), "[set]", where)
    grid = _flat_table(data.get("grid", {}), "[grid]", where)
    points = data.get("points", [])
    if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
        raise ScenarioError(f"{where}: points must be an array of tables ([[points]] entries)")
    listed = [_flat_table(p, f"[[points]] entry {i}", where) for i, p in enumerate(points)]

    for key in fixed:
        _check_key(key, "[set]", where)
    for key, values in grid.items():
        _check_key(key, "[grid]", where)
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where}: [grid] {key} must be a non-empty list of values, got {values!r}")
        if key in LIST_VALUED and not all(isinstance(v, (list, str)) for v in values):
            raise ScenarioError(f"{where}: [grid] {key} takes a list of {key} values, e.g. "
                                f"{key} = {_example(key)}; got {values!r}")
    for i, p in enumerate(listed):
        for key in p:
            _check_key(key, f"[[points]] entry {i}", where)
            if key in grid:
                raise ScenarioError(f"{where}: {key} is both in [[points]] entry {i} and in [grid]; "
                                    "give it in one place")
    every = list(fixed) + [k for p in listed for k in p] + list(grid)
    if "latency" in every and "latency_fraction" in every:
        raise ScenarioError(f"{where}: give latency or latency_fraction, not both")

    keys: list[str] = []
    for p in listed:
        keys += [k for k in p if k not in keys]
    keys += list(grid)

    base = _absolute_paths(base)    # workers may run in another directory
    try:    # the base with [set], for the report; [set] may only make sense with each point's values
        base_fixed = _resolve(base, dict(fixed)) if fixed else base
    except ScenarioError:
        base_fixed = base

    n_points = len(listed or [{}]) * math.prod(len(v) for v in grid.values())
    if n_points > MAX_POINTS:       # expanding and validating them alone would take minutes
        raise ScenarioError(f"{where}: {n_points} points ([[points]] x [grid]); a sweep runs at most {MAX_POINTS}")
    combos = list(itertools.product(*grid.values())) if grid else [()]
    out = []
    for listed_point in (listed or [{}]):
        for combo in combos:
            values = {**listed_point, **dict(zip(grid, combo))}
            ordered = {k: values[k] for k in keys if k in values}
            index = len(out)
            try:
                s = _resolve(base, {**fixed, **ordered}, name=f"{name}-{index:04d}")
            except ScenarioError as exc:
                desc = ", ".join(f"{k}={_show(v)}" for k, v in ordered.items())
                raise ScenarioError(f"{where}: point {index} ({desc}): {exc}") from None
            out.append(SweepPoint(index=index, values=ordered, scenario=s))
    return Sweep(name=name, path=path, base=base_fixed, base_path=base_path, keys=tuple(keys), points=tuple(out),
                 fixed=fixed, source=source)


def _flat_table(table, what, where) -> dict:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: {what} must be a table of scenario keys")
    out = {}
    for k, v in table.items():
        # nested tables ([grid.noise] seed = [...]) become dotted keys, as in a scenario file
        if isinstance(v, dict) and k in ("noise", "plant", "fault", "camera"):
            for kk, vv in _flat_table(v, what, where).items():
                out[f"{k}.{kk}"] = vv
        else:
            out[k] = v
    return out


def _check_key(key: str, what: str, where: str) -> None:
    if key in RESERVED:
        raise ScenarioError(f"{where}: {what}: {key} is set by the sweep (use `cosim sweep --logs` for logs)")
    if key in DERIVED_KEYS or key in SCENARIO_KEYS or key.startswith(("plant.", "camera.")):
        return
    valid = [k for k in SCENARIO_KEYS if k not in RESERVED] + list(DERIVED_KEYS)
    raise ScenarioError(f"{where}: {what}: unknown key {key!r}; valid: {', '.join(valid)}")


def _resolve(base: Scenario, values: dict, name: str | None = None) -> Scenario:
    """The scenario of base with ``values`` (scenario keys and latency_fraction) applied."""
    changes = {k: v for k, v in values.items() if k not in DERIVED_KEYS}
    if "latency_fraction" in values:
        changes["latency"] = 0.0     # set below from the point's own period
    if "controller_fmu" in changes and isinstance(changes["controller_fmu"], str):
        changes["controller_fmu"] = str(Path(changes["controller_fmu"]).resolve())
    s = base.with_values(**changes)
    if "latency_fraction" in values:
        f = values["latency_fraction"]
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not (0 <= f < 1) or not math.isfinite(f):
            raise ScenarioError(f"latency_fraction must be a number with 0 <= f < 1, got {f!r}")
        steps = math.ceil(f * s.period_ns / s.plant_step_ns - 0.5)    # nearest; a tie to the shorter
        latency_ns = steps * s.plant_step_ns
        if latency_ns >= s.period_ns:
            raise ScenarioError(f"latency_fraction {f:g} of controller_period {s.controller_period:g} s rounds to "
                                f"{latency_ns / NS:g} s, not below the period (plant_timestep "
                                f"{s.plant_timestep:g} s)")
        s = s.with_values(latency=latency_ns / NS)
    if name is not None:
        from dataclasses import replace
        s = replace(s, name=name)
    return s


def _absolute_paths(s: Scenario) -> Scenario:
    """controller_fmu made absolute, so that a worker in another directory finds the same file."""
    if s.controller_fmu and not Path(s.controller_fmu).is_absolute():
        return s.with_values(controller_fmu=str(Path(s.controller_fmu).resolve()))
    return s


def _example(key: str) -> str:
    return {"legs": "[[1, 3], [1, 2, 3, 4]]", "start": "[[0.1, 0.04, -0.93], [0.0, -0.25, -0.73]]",
            "goal": "[[0.0, -0.25, -0.7], [0.0, -0.3, -0.85]]"}[key]


def _show(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_show(x) for x in v) + "]"
    return repr(v) if isinstance(v, str) else str(v)


__all__ = ["Sweep", "SweepPoint", "load", "from_mapping", "DERIVED_KEYS"]
