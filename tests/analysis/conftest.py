"""Synthetic logs written through the real master and recorder (cosim.analysis.synthetic)."""
import numpy as np
import pytest

from cosim.analysis.synthetic import write_synthetic_log
from cosim.kinematics import hidden_forward_kinematics, leg_directions

START = (0.1, 0.04, -0.93)
GOAL = (0.0, -0.25, -0.7)


def other_mode(goal, legs):
    """The hidden robot's solution at the goal's leg directions that is not the goal (m)."""
    points = hidden_forward_kinematics(leg_directions(np.asarray(goal)), legs).points
    far = points[np.linalg.norm(points - np.asarray(goal), axis=-1) > 1e-9]
    assert len(far) == 1
    return far[0]


@pytest.fixture(scope="session")
def logs(tmp_path_factory):
    """Three 2 s runs of the paper's Simulation 1: {1,3} to the goal, {1,2} to the goal, {1,2} to the other mode."""
    root = tmp_path_factory.mktemp("logs")
    out = {}
    for name, legs, final in (("legs13_goal", (1, 3), None), ("legs12_goal", (1, 2), None),
                              ("legs12_other", (1, 2), other_mode(GOAL, (1, 2)))):
        out[name] = write_synthetic_log(root / f"{name}.mcap", start=START, goal=GOAL, legs=legs, final=final,
                                        duration_s=2.0, tau_s=0.15, flush_every_s=0.25)
    return out
