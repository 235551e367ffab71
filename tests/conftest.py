"""Shared fixtures: seeded samples of the workspace."""
import os

# MuJoCo picks its OpenGL backend at its first import: headless EGL, for the rendering tests (nothing else renders)
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest

from cosim.kinematics import reach_margin  # noqa: E402


def sample_workspace(n, seed=0, margin=0.05):
    """n reachable platform positions (m), away from the reach boundary by `margin`."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        P = rng.uniform([-0.45, -0.45, -1.05], [0.45, 0.45, -0.55], size=(4 * n, 3))
        ok = np.all(reach_margin(P) > margin, axis=-1)
        out.extend(P[ok])
    return np.array(out[:n])


@pytest.fixture
def workspace():
    return sample_workspace(200, seed=1)
