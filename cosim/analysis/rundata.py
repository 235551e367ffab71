"""A run's recorded signals as plain arrays, taken from a log once.

:func:`run_data` turns a :class:`cosim.recording.reader.RunLog` into a
:class:`RunData` of numpy arrays with the shapes the analyses use; every
analysis after it is a pure function of those arrays. Participants and ports
are those of :func:`cosim.simulation.build` (see the log format in
docs/analysis.md). Only the plant and the "scenario" metadata are required;
the measurement, reference and controller topics are used when present.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.errors import LogError
from cosim.kinematics import leg_directions, parse_legs


@dataclass
class Series:
    """Samples of one topic: times (s), shape (n,), and named arrays with n rows."""

    t: np.ndarray
    arrays: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def __len__(self) -> int:
        return len(self.t)


@dataclass
class RunData:
    """Everything the analyses need from one log (SI units).

    Attributes
    ----------
    path : Path
    scenario : dict
        The resolved scenario (``Scenario.as_dict`` keys: start, goal, legs,
        lambda, tolerance, noise.kind, noise.angle_deg, ...).
    plant : Series
        ``q`` (n, 4) rad, ``qdot`` (n, 4) rad/s, ``tau`` (n, 4) N m, ``P`` (n, 3) m,
        ``u`` (n, 4, 3), ``residual`` (n,) m, ``tilt`` (n,) rad.
    measurement : Series or None
        ``u`` (m, 4, 3) measured unit directions.
    reference : Series or None
        ``u_d`` (m, 4, 3), ``P_d`` (m, 3) m.
    controller : Series or None
        ``qdot_cmd`` (m, 4) rad/s, ``e`` (m, 4, 3), ``e_norm`` (m, 4),
        ``tau_p`` (m, 3) m/s, ``sigma_min`` (m,) 1/m, ``status`` (m,).
    events : list of (t_s, level, message)
    stop_reason : str or None
        From the "result" metadata; None when the log has none (truncated).
    truncated : bool
    problems : list of str
    damaged_at : int or None
        Byte offset where the file's damage begins (no footer, a cut record);
        None when the file is whole, even if the run was cut short.
    """

    path: Path
    scenario: dict
    plant: Series
    measurement: Series | None
    reference: Series | None
    controller: Series | None
    events: list[tuple[float, str, str]]
    stop_reason: str | None
    truncated: bool
    problems: list[str]
    damaged_at: int | None = None

    @property
    def legs(self) -> tuple[int, ...]:
        return parse_legs(self.scenario["legs"])

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.scenario["goal"], dtype=float)

    @property
    def start(self) -> np.ndarray:
        return np.asarray(self.scenario.get("start", self.plant["P"][0]), dtype=float)

    @property
    def tolerance(self) -> float:
        return float(self.scenario.get("tolerance", 1e-4))

    def final_reference(self) -> tuple[np.ndarray, np.ndarray]:
        """Position P_d (3,) m and leg directions u_d (4, 3) of the final reference.

        The last recorded reference row when it is the goal (the reference has
        ended); otherwise (no reference, or a log cut before a line reference
        ended) the goal and its leg directions, which is where every
        reference ends.
        """
        ref = self.reference
        if ref is not None and len(ref) and np.allclose(ref["P_d"][-1], self.goal, rtol=0, atol=1e-12):
            return ref["P_d"][-1], ref["u_d"][-1]
        return self.goal, leg_directions(self.goal)


def _series(log, name: str, groups: dict[str, tuple | None], scalars=()) -> Series | None:
    sig = log.signals.get(name)
    if sig is None:
        return None
    arrays = {key: sig.group(key, shape) for key, shape in groups.items()}
    for key in scalars:
        arrays[key] = sig.column(key)
    return Series(sig.t_ns * 1e-9, arrays)


def run_data(log) -> RunData:
    """Extract the arrays of a :class:`~cosim.recording.reader.RunLog`.

    Raises LogError when the log has no plant samples or no scenario with a
    goal and legs (it was not written by a run of this project).
    """
    scenario = log.json_metadata("scenario")
    missing = [k for k in ("goal", "legs") if k not in scenario]
    if missing:
        raise LogError(f"{log.path} has no scenario metadata with {' and '.join(missing)}; the analyses "
                       "need the log of a scenario (cosim run SCENARIO.toml), a system file's log has no goal")
    plant = _series(log, "plant", {"q": None, "qdot": None, "tau": None, "P": None, "u": (4, 3)},
                    scalars=("residual", "tilt"))
    if plant is None or len(plant) == 0:
        raise LogError(f"{log.path} has no plant samples"
                       + (" (the log is truncated before the first chunk)" if log.truncated else ""))
    measurement = _series(log, "measurement", {"u": (4, 3)})
    reference = _series(log, "reference", {"u_d": (4, 3), "P_d": None})
    controller = _series(log, "controller", {"qdot_cmd": None, "e": (4, 3), "e_norm": None, "tau_p": None},
                         scalars=("sigma_min", "status"))
    result = log.metadata.get("result", {})
    events = [(e.t_ns * 1e-9, e.level, e.message) for e in log.events]
    return RunData(path=Path(log.path), scenario=scenario, plant=plant, measurement=measurement,
                   reference=reference, controller=controller, events=events,
                   stop_reason=result.get("stop_reason"), truncated=bool(log.truncated),
                   problems=list(log.problems), damaged_at=log.damaged_at)


def load_run(path) -> RunData:
    """Read a log (:func:`cosim.recording.reader.read_log`) and extract its arrays."""
    from cosim.recording.reader import read_log
    return run_data(read_log(path))


def hold(t_source: np.ndarray, values: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Zero-order hold: the last sample of ``values`` at or before each query time.

    Parameters
    ----------
    t_source : ndarray, shape (n,), increasing
    values : ndarray, shape (n, ...)
    t_query : ndarray, shape (m,)

    Returns
    -------
    ndarray, shape (m, ...); queries before the first sample take the first.
    """
    i = np.searchsorted(t_source, t_query, side="right") - 1
    return values[np.clip(i, 0, len(t_source) - 1)]
