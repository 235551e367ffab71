"""Step 4 of the leg selection: check a leg set in co-simulation.

The only module of cosim.analysis that runs the MuJoCo plant and the
controller FMU (through :func:`cosim.simulation.run`, imported when a check
runs); everything else in the package is pure arithmetic on arrays.
"""
from __future__ import annotations

import numpy as np

from cosim.analysis.selection import SimulationCheck


def cosimulation_check(start, goal, *, trajectory: str = "step", trajectory_time: float = 2.0, lam: float = 5.0,
                       duration: float = 4.0, tolerance: float = 1e-4, controller_period: float = 0.001,
                       extra: dict | None = None, quiet: bool = True):
    """A ``simulate(legs) -> SimulationCheck`` for :func:`cosim.analysis.selection.select_legs`.

    Each call co-simulates the displacement with the given legs observed,
    without recording, and says whether the platform ends within
    ``tolerance`` (m) of the goal.

    Parameters
    ----------
    start, goal : sequence of 3 floats (m)
    trajectory, trajectory_time : the reference ("step" or "line", s)
    lam : float
        Gain lambda (1/s).
    duration : float
        Simulated time (s).
    tolerance : float
        Converged when the final error is below this (m).
    controller_period : float (s)
    extra : dict, optional
        Further scenario keys (cosim.scenario), e.g. {"noise": {"kind": "white", "angle_deg": 0.01}}.
    """
    from cosim.scenario import from_mapping
    from cosim.simulation import run

    base = {"start": list(map(float, start)), "goal": list(map(float, goal)), "duration": float(duration),
            "lambda": float(lam), "trajectory": trajectory, "tolerance": float(tolerance),
            "controller_period": float(controller_period), **(extra or {})}
    if trajectory == "line":
        base["trajectory_time"] = float(trajectory_time)
    from_mapping({**base, "legs": [1, 3]})       # a bad duration or tolerance is refused now, not after steps 1-3

    def check(legs) -> SimulationCheck:
        s = from_mapping({**base, "legs": list(legs)}, name="select_legs_" + "".join(map(str, legs)))
        summary = run(s, record=False, quiet=quiet)
        return SimulationCheck(legs=tuple(legs), converged=summary.converged,
                               final_position=np.asarray(summary.final_position),
                               final_error_m=summary.final_error_m, stop_reason=summary.stop_reason)
    return check
