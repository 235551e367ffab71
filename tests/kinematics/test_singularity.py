import numpy as np

from cosim.kinematics import (arm_vectors, inverse_kinematics, leg_directions, measures, sigma_min,
                              type1_measure, type2_measure)


def test_sigma_min_collapses_near_the_legs12_type2_at_the_paper_goal():
    goal = [0.0, -0.25, -0.7]
    assert sigma_min(goal, (1, 2)) < 0.01 < 0.5 < sigma_min(goal, (1, 3))


def test_type2_measure_is_zero_when_all_planes_are_horizontal():
    q = np.zeros(4)
    assert type2_measure(q, (1, 2, 3, 4)) < 1e-15
    assert type2_measure(np.array([0.0, 0.0, -0.5, 0.0]), (1, 2, 3, 4)) > 0.4
    # opposite legs: parallel normals when q_1 + q_3 = 0
    assert type2_measure(np.array([0.3, 0.0, -0.3, 0.0]), (1, 3)) < 1e-15


def test_type1_measure_goes_to_zero_at_the_reach_boundary():
    # walk straight down the axis to the edge of reach
    zs = np.linspace(-0.9, -1.189, 50)   # reach ends just below z = -1.189 m on the axis
    P = np.stack([np.zeros_like(zs), np.zeros_like(zs), zs], axis=-1)
    q = inverse_kinematics(P, strict=False)
    ok = np.all(np.isfinite(q), axis=-1)
    t1 = type1_measure(leg_directions(P[ok], q[ok]), q[ok])
    assert np.all(np.diff(t1[:, 0]) < 0)        # shrinks monotonically toward the boundary
    assert t1[-1, 0] < 0.06


def test_measures_bundle_shapes():
    m = measures(np.array([[0.0, -0.3, -0.85], [0.1, 0.0, -0.9]]), (1, 2, 4))
    assert m["type1"].shape == (2, 3) and m["type2"].shape == (2,) and m["sigma_min"].shape == (2,)
    _, v_perp = arm_vectors(inverse_kinematics([0.0, -0.3, -0.85]))
    assert np.allclose(np.linalg.norm(v_perp, axis=-1), 1.0)
