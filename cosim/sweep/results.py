"""The result table of a sweep: one row per point, simulation and prediction side by side.

Columns, in order (SI units):

``point``
    the point's index (rows are sorted by it, so the table is the same
    whatever the number of workers or the order runs finished in);
the swept keys
    as the point ran them (``legs`` as ``[1, 3]``); with ``latency_fraction``
    swept, the resolved ``latency`` (s) follows;
``converged``
    the run completed and its final error is within the scenario's tolerance;
``settling_time_s``, ``overshoot_m``, ``peak_qdot_rad_s``
    see :mod:`cosim.sweep.metrics` (2 % band; ``inf``: not settled by the end);
``final_error_m``
    ``|P - goal|`` when the run ended (m);
``stop_reason``
    ``completed``, ``diverged: ...``, ``fault: ...``, ``error: ...``;
``log``
    the run's MCAP log relative to the table's directory (empty without ``--logs``);
``initial_error_m``, ``sim_time_s``
    ``|P(0) - goal|`` (m) and the simulated time the run ended at (s);
``predicted_stable``, ``predicted_spectral_radius``, ``predicted_settling_time_s``, ``predicted_overshoot_m``
    :func:`cosim.sweep.model.predict` at the point's lambda, period and
    (resolved) latency with the plant's servo time constant; the overshoot is
    the model's fraction times ``|start - goal|``.

Numbers are written with Python's shortest round-trip ``repr`` (``inf`` and
``nan`` as such), booleans as ``true``/``false``, lists as JSON.
"""
from __future__ import annotations

import csv
import functools
import io
import json
import math
from pathlib import Path

import numpy as np

from cosim.sweep.runner import RUN_COLUMNS

PREDICTION_COLUMNS = ("predicted_stable", "predicted_spectral_radius", "predicted_settling_time_s",
                      "predicted_overshoot_m")
EXTRA_COLUMNS = ("initial_error_m", "sim_time_s")
TABLE_NAME = "results.csv"


@functools.lru_cache(maxsize=4096)
def prediction(lam: float, period_s: float, latency_s: float):
    """:func:`cosim.sweep.model.predict` with the plant's servo, cached (points share periods)."""
    from cosim.sweep.model import predict
    return predict(lam, period_s, latency_s)


def columns(sweep) -> list[str]:
    """The table's header for a sweep."""
    cols = ["point", *sweep.keys]
    if "latency_fraction" in sweep.keys:
        cols.append("latency")
    return cols + list(RUN_COLUMNS) + list(EXTRA_COLUMNS) + list(PREDICTION_COLUMNS)


def rows(sweep, figures, table_dir: Path | None = None) -> list[dict]:
    """One dict per point (the table's columns, SI values), in point order.

    ``figures`` are :func:`cosim.sweep.runner.run_point` results in point
    order; a log path is made relative to ``table_dir``.
    """
    out = []
    for point, fig in zip(sweep.points, figures, strict=True):
        s = point.scenario
        resolved = s.as_dict()
        row = {"point": point.index}
        for key in sweep.keys:
            row[key] = point.values[key] if key == "latency_fraction" else resolved[key]
        if "latency_fraction" in sweep.keys:
            row["latency"] = s.latency
        for key in RUN_COLUMNS:
            row[key] = fig[key]
        if row["log"] and table_dir is not None:
            row["log"] = _relative(Path(row["log"]), Path(table_dir))
        for key in EXTRA_COLUMNS:
            row[key] = fig[key]
        p = prediction(float(s.lam), float(s.controller_period), float(s.latency))
        step = float(np.linalg.norm(np.subtract(s.start, s.goal)))
        row.update({"predicted_stable": bool(p.stable), "predicted_spectral_radius": p.spectral_radius,
                    "predicted_settling_time_s": p.settling_time_s,
                    "predicted_overshoot_m": p.overshoot * step if math.isfinite(p.overshoot) else math.inf})
        out.append(row)
    return out


def cell(value) -> str:
    """One CSV cell (see the module docstring)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (list, tuple)):
        return json.dumps([_plain(v) for v in value])
    if value is None:
        return ""
    return str(value)


def to_csv(header: list[str], table: list[dict]) -> str:
    """The table as CSV text (``\\n`` line ends)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in table:
        writer.writerow([cell(row[c]) for c in header])
    return buf.getvalue()


def write_table(path: Path, header: list[str], table: list[dict]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_csv(header, table))
    return path


def read_table(path) -> list[dict]:
    """A results.csv back as dicts of Python values (numbers, bools, lists, strings)."""
    with open(path, newline="") as f:
        return [{k: _parse(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _parse(text: str):
    if text in ("true", "false"):
        return text == "true"
    if text.startswith("["):
        return json.loads(text)
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _plain(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    return v


def _relative(path: Path, base: Path) -> str:
    try:
        return str(path.resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)
