"""Figures of one step response, from the plant's signals at its physics rate (pure numpy).

These are the simulated counterparts of what :mod:`cosim.sweep.model`
predicts, defined the same way:

``e(t) = |P(t) - goal|``
    the platform position error (m); ``e0 = e(0)``, the initial error (the
    platform starts at rest at ``start``).
settling time (s)
    the first plant sample time from which ``e`` stays within ``band * e0``
    (``band`` = 2 %, the model's band): :func:`cosim.analysis.metrics.time_to_converge`
    with tolerance ``band * e0``. ``inf`` when ``e`` is not within the band at
    the last sample (did not settle within the run, diverged or stopped).
overshoot (m)
    the largest excursion past the goal along the initial error direction
    ``d = (P(0) - goal) / e0``: ``max(0, -min_t (P(t) - goal) . d)``. The model's
    ``overshoot`` is the same quantity as a fraction of ``e0``.
peak joint rate (rad/s)
    ``max_t max_i |qdot_i(t)|`` over the four motors (finite samples only).

The model samples its response at the controller instants only, so its
settling time is a whole number of periods; measured at the plant's rate the
error may enter the band up to one period earlier (see docs/sweeps.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.analysis.metrics import time_to_converge

#: the settling band, a fraction of the initial error (the model's default)
BAND = 0.02


@dataclass(frozen=True)
class StepFigures:
    """Figures of one step response. SI units; see the module docstring for the definitions."""

    initial_error_m: float
    settling_time_s: float
    overshoot_m: float
    peak_qdot_rad_s: float

    def as_dict(self) -> dict:
        return {"initial_error_m": self.initial_error_m, "settling_time_s": self.settling_time_s,
                "overshoot_m": self.overshoot_m, "peak_qdot_rad_s": self.peak_qdot_rad_s}


def step_figures(t: np.ndarray, P: np.ndarray, qdot: np.ndarray, goal, band: float = BAND) -> StepFigures:
    """Settling time, overshoot and peak joint rate of a step response.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times (s), increasing, ``t[0]`` the start of the step.
    P : ndarray, shape (n, 3)
        Platform position (m), base frame.
    qdot : ndarray, shape (n, 4)
        Motor rates (rad/s).
    goal : array-like, shape (3,)
        The goal position (m).
    band : float
        Settling band as a fraction of the initial error (default 2 %).

    Returns
    -------
    StepFigures
        With ``nan`` figures when there are no samples; settling time 0 and
        overshoot 0 when the platform starts at the goal.
    """
    t = np.asarray(t, dtype=float)
    P = np.asarray(P, dtype=float).reshape(-1, 3)
    qdot = np.asarray(qdot, dtype=float)
    goal = np.asarray(goal, dtype=float).reshape(3)
    if len(t) == 0:
        return StepFigures(math.nan, math.nan, math.nan, math.nan)
    offset = P - goal
    error = np.linalg.norm(offset, axis=1)
    e0 = float(error[0])
    finite_rates = np.abs(qdot[np.isfinite(qdot)])
    peak = float(finite_rates.max()) if finite_rates.size else math.nan
    if not (math.isfinite(e0) and e0 > 0):
        return StepFigures(e0, 0.0 if e0 == 0 else math.nan, 0.0 if e0 == 0 else math.nan, peak)
    settled = time_to_converge(t, error, band * e0 * (1 + 1e-12))   # "within" the band, as the model
    along = offset @ (offset[0] / e0)
    finite = along[np.isfinite(along)]
    overshoot = float(max(0.0, -finite.min())) if finite.size else math.nan
    return StepFigures(e0, math.inf if settled is None else settled, overshoot, peak)
