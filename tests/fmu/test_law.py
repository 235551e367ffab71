"""The FMU's control law equals the Python twin (cosim.control.law) to 1e-12 relative.

Comparison, per output vector (qdot_cmd, e, e_norm, tau_p) and for sigma_min:
|y_fmu - y_twin| <= 1e-12 |y_twin| in the Euclidean norm of the whole vector
(e as its 12 components), and equal status.
"""
import numpy as np
import pytest

from cosim.control import STATUS_DAMPED, STATUS_OK, control_law
from cosim.errors import InputError
from tests.conftest import sample_workspace
from tests.fmu.conftest import pose_inputs

RTOL = 1e-12
N_CASES = 1000


def random_cases(n, seed):
    """n (u, u_d, q, legs, lambda, sigma_threshold): random reachable start and goal, 2 to 4 random legs.

    A quarter of the cases raise the damping threshold to sigma_min's typical
    size (0.5 to 2 1/m), so that the damped branch is compared too.
    """
    rng = np.random.default_rng(seed)
    starts, goals = sample_workspace(n, seed=seed), sample_workspace(n, seed=seed + 1)
    for k in range(n):
        u, u_d, q = pose_inputs(starts[k], goals[k])
        legs = tuple(sorted(rng.choice(4, size=rng.integers(2, 5), replace=False) + 1))
        lam = float(rng.uniform(0.5, 20.0))
        sigma_t = float(rng.uniform(0.5, 2.5)) if k % 4 == 3 else 1e-3
        yield u, u_d, q, legs, lam, sigma_t


def close(a, b) -> bool:
    return np.linalg.norm(np.ravel(a) - np.ravel(b)) <= RTOL * np.linalg.norm(np.ravel(b))


def test_fmu_equals_twin_on_random_configurations(make):
    ctl = make(initialize=False)
    first, statuses = True, []
    for u, u_d, q, legs, lam, sigma_t in random_cases(N_CASES, seed=31):
        if not first:
            ctl.fmu.reset()
        first = False
        ctl.initialize(observe=legs, **{"lambda": lam, "sigma_threshold": sigma_t})
        # the rows of unobserved legs must not matter: give them a wrong (but unit) direction
        u_in = u.copy()
        u_in[[i for i in range(4) if i + 1 not in legs]] = [0.0, 0.0, -1.0]
        ctl.set_inputs(u_in, u_d, q)
        try:
            ref = control_law(u_in, u_d, q, [i + 1 in legs for i in range(4)], lam, sigma_threshold=sigma_t)
        except InputError:
            ref = None
        out = ctl.outputs()
        if ref is None:
            assert out.status == 2
            continue
        statuses.append(out.status)
        assert out.status == ref.status, (legs, lam, sigma_t)
        for name in ("qdot_cmd", "e", "e_norm", "tau_p", "sigma_min"):
            assert close(getattr(out, name), getattr(ref, name)), (name, legs, getattr(out, name), getattr(ref, name))
    # both branches of the damped least squares were exercised
    assert statuses.count(STATUS_OK) > 100 and statuses.count(STATUS_DAMPED) > 100


def test_fmi2_and_fmi3_agree_bitwise(unzipped):
    from tests.fmu.harness import Controller
    c2, c3 = (Controller(v, unzipped[v], observe=(1, 2, 4)) for v in (2, 3))
    try:
        for u, u_d, q, *_ in random_cases(20, seed=5):
            for c in (c2, c3):
                c.set_inputs(u, u_d, q)
            assert np.array_equal(c2.outputs().values(), c3.outputs().values())
            t = c2.time()
            for c in (c2, c3):
                c.step(t, 0.001)
    finally:
        c2.close()
        c3.close()


@pytest.mark.parametrize("legs", [(1, 2), (1, 3), (2, 4), (1, 2, 3), (1, 2, 3, 4)])
def test_resting_at_the_goal_commands_nothing(make, legs):
    u, u_d, q = pose_inputs([0.05, -0.1, -0.85], [0.05, -0.1, -0.85])
    ctl = make(observe=legs)
    ctl.set_inputs(u, u_d, q)
    out = ctl.outputs()
    assert out.status == 0
    assert np.all(np.abs(out.e) < 1e-15) and np.all(np.abs(out.qdot_cmd) < 1e-13)


@pytest.mark.parametrize("path", ["along a line", "unrelated configurations"])
def test_samples_in_sequence_equal_the_twin(make, path):
    """Consecutive samples on one instance: each SVD starts from the last sample's singular vectors
    (docs/controller-fmu.md), from a nearby matrix on a path and from an unrelated one between random
    configurations; every sample still equals the twin to 1e-12."""
    period = 0.001
    for legs in ((1, 2), (1, 3), (1, 2, 3, 4)):
        ctl = make(observe=legs, sample_period=period, sigma_threshold=1.0)
        if path == "along a line":
            P = np.linspace([0.1, 0.04, -0.93], [0.0, -0.3, -0.85], 60)
            cases = [pose_inputs(p, (0.0, -0.3, -0.85)) for p in P]
        else:
            cases = [(u, u_d, q) for u, u_d, q, *_ in random_cases(60, seed=17)]
        damped = 0
        for k, (u, u_d, q) in enumerate(cases):
            ctl.set_inputs(u, u_d, q)
            out = ctl.outputs()
            ref = control_law(u, u_d, q, [i + 1 in legs for i in range(4)], 5.0, sigma_threshold=1.0)
            assert out.status == ref.status, (legs, k)
            damped += out.status == STATUS_DAMPED
            for name in ("qdot_cmd", "e", "e_norm", "tau_p", "sigma_min"):
                assert close(getattr(out, name), getattr(ref, name)), (name, legs, k)
            ctl.step(k * period, period)
        assert 0 < damped < len(cases) or path == "along a line"
