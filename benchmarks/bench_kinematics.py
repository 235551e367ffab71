"""Kinematics speed: IK of 10^6 poses (target < 1 s), eq. 21 over 201 x 201 (target < 2 s)."""
from __future__ import annotations

import numpy as np

from benchmarks._timing import repeat, summary
from cosim.kinematics import ALL_LEG_SETS, inverse_kinematics, max_position_error


def run(quick: bool = False) -> dict:
    reps = 3 if quick else 7
    rng = np.random.default_rng(0)
    P = rng.uniform([-0.3, -0.3, -1.0], [0.3, 0.3, -0.6], size=(10**6, 3))
    ik_med, ik_spread = summary(repeat(lambda: inverse_kinematics(P, strict=False), reps))
    x = np.linspace(-0.6, 0.6, 201)
    X, Y = np.meshgrid(x, x)
    grid = np.stack([X, Y, np.full_like(X, -0.85)], axis=-1)
    out = {"ik_1e6_poses_s": ik_med, "ik_1e6_poses_s_spread": ik_spread}
    for legs in [(1, 2), (1, 2, 3, 4)] if quick else ALL_LEG_SETS:
        med, spread = summary(repeat(lambda legs=legs: max_position_error(grid, legs, np.radians(0.01), strict=False),
                                     max(2, reps // 2)))
        key = "accuracy_map_201_s_legs" + "".join(map(str, legs))
        out[key], out[key + "_spread"] = med, spread
    out["accuracy_map_201_s"] = out["accuracy_map_201_s_legs12"]
    return out
