"""The measurement FMU (sensors/leg_directions): its error models against their definitions, its random
numbers against SplitMix64 written independently here, and its refusals."""
import math

import numpy as np
import pytest
from scipy import stats

from cosim.errors import FMUError, FMUSetupError
from cosim.master.fmu import FMUParticipant
from cosim.models import ensure_fmu

GAMMA, M = 0x9E3779B97F4A7C15, (1 << 64) - 1


def _mix(z: int) -> int:
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M
    return z ^ (z >> 31)


def splitmix_uniform(seed: int, n: int) -> float:
    """Draw n of SplitMix64 seeded with mix(seed) (fmucore/rng.h), as a double in [0, 1)."""
    return (_mix((_mix(seed & M) + (n + 1) * GAMMA) & M) >> 11) * 2.0 ** -53


def _meas(version=2, step_ns=1_000_000, **params):
    p = FMUParticipant(ensure_fmu("leg_directions", version, quiet=True), "m", step_ns=step_ns, parameters=params)
    p.initialize(0)
    return p


def _directions(rng, n=4):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True) * rng.uniform(0.9, 1.1, size=(n, 1))


def _run(p, u_true, steps):
    """Set the same true directions at each of ``steps`` points; (steps, 4, 3) measured, (steps, 4) angles."""
    out = np.empty(len(p.outputs))
    meas, angles = [], []
    for _ in range(steps):
        p.set_inputs(u_true.ravel())
        p.get_outputs(out)
        meas.append(out[:12].reshape(4, 3).copy())
        angles.append(out[12:16].copy())
        k = getattr(p, "steps_taken", 0)
        p.do_step(k * p.step_ns, p.step_ns)
        p.steps_taken = k + 1
    return np.array(meas), np.array(angles)


def test_no_error_normalises(version):
    rng = np.random.default_rng(1)
    p = _meas(version)
    for _ in range(20):
        u = _directions(rng)
        m, a = _run(p, u, 1)
        np.testing.assert_allclose(m[0], u / np.linalg.norm(u, axis=1, keepdims=True), rtol=0, atol=1e-15)
        assert np.all(a == 0)
    p.terminate()


def test_white_errors_are_uniform_on_the_cap_and_independent():
    angle = math.radians(2.0)
    p = _meas(kind=1, angle=angle, seed=11)
    u = _directions(np.random.default_rng(2))
    m, a = _run(p, u, 4000)
    p.terminate()
    unit = u / np.linalg.norm(u, axis=1, keepdims=True)
    dev = np.arccos(np.clip(np.einsum("kij,ij->ki", m, unit), -1, 1))
    np.testing.assert_allclose(a, dev, rtol=0, atol=1e-7)       # the reported angle is the deviation
    assert a.max() <= angle * (1 + 1e-12)
    assert np.allclose(np.linalg.norm(m, axis=2), 1.0, atol=1e-15)
    # 1 - cos(deviation) uniform on [0, 1 - cos angle]: Kolmogorov-Smirnov per leg (seeded, p > 0.001)
    for i in range(4):
        x = (1 - np.cos(a[:, i])) / (1 - math.cos(angle))
        assert stats.kstest(x, "uniform").pvalue > 1e-3
    # independent from sample to sample and between legs
    assert abs(np.corrcoef(a[:-1, 0], a[1:, 0])[0, 1]) < 0.06
    assert abs(np.corrcoef(a[:, 0], a[:, 1])[0, 1]) < 0.06


def test_white_errors_are_a_function_of_seed_sample_and_leg_alone():
    """The same errors whatever the number of sets and reads at a point, the same for the same seed."""
    u = _directions(np.random.default_rng(3))
    a, b, c = _meas(kind=1, angle=0.01, seed=5), _meas(kind=1, angle=0.01, seed=5), _meas(kind=1, angle=0.01, seed=6)
    out = np.empty(len(b.outputs))
    for k in range(50):
        a.set_inputs(u.ravel())
        for _ in range(k % 3):               # b is set and read more often at some points
            b.set_inputs(u.ravel())
            b.get_outputs(out)
        b.set_inputs(u.ravel())
        ya, yb, yc = np.empty(len(out)), np.empty(len(out)), np.empty(len(out))
        a.get_outputs(ya)
        b.get_outputs(yb)
        c.set_inputs(u.ravel())
        c.get_outputs(yc)
        assert ya.tobytes() == yb.tobytes() and not np.array_equal(ya, yc)
        for p in (a, b, c):
            p.do_step(k * p.step_ns, p.step_ns)
    for p in (a, b, c):
        p.terminate()


def test_the_draws_are_splitmix64_as_documented():
    """Sample k, leg i draws (2 (4k + i), 2 (4k + i) + 1): cos of the deviation and azimuth, from SplitMix64."""
    angle, seed = 0.3, 123456789
    p = _meas(kind=1, angle=angle, seed=seed)
    u = np.tile([0.0, 0.0, -1.0], (4, 1))      # straight down: the basis is (z x x, ...), below
    m, _ = _run(p, u, 3)
    p.terminate()
    for k in range(3):
        for i in range(4):
            n = 2 * (4 * k + i)
            one_minus_c = splitmix_uniform(seed, n) * 2 * math.sin(angle / 2) ** 2
            phi = 2 * math.pi * splitmix_uniform(seed, n + 1)
            c, s = 1 - one_minus_c, math.sqrt(one_minus_c * (2 - one_minus_c))
            ref = np.array([1.0, 0.0, 0.0])              # |u_z| >= 0.9: the reference axis is x
            a_ = np.cross(u[i], ref)
            a_ /= np.linalg.norm(a_)
            b_ = np.cross(u[i], a_)
            np.testing.assert_allclose(m[k, i], c * u[i] + s * math.cos(phi) * a_ + s * math.sin(phi) * b_,
                                       rtol=0, atol=1e-15)


def test_a_constant_error_is_one_rotation_per_leg():
    angle = math.radians(0.5)
    p = _meas(kind=2, angle=angle, seed=4)
    rng = np.random.default_rng(5)
    measured, truth = [], []
    for _ in range(30):
        u = _directions(rng)
        m, a = _run(p, u, 1)
        measured.append(m[0])
        truth.append(u / np.linalg.norm(u, axis=1, keepdims=True))
        assert np.all(a <= angle * (1 + 1e-12))
    p.terminate()
    measured, truth = np.array(measured), np.array(truth)
    for i in range(4):
        # one rotation R with R u = m for every pose: the Procrustes fit leaves nothing
        H = truth[:, i].T @ measured[:, i]
        U, _, Vt = np.linalg.svd(H)
        R = (U @ Vt).T
        np.testing.assert_allclose(truth[:, i] @ R.T, measured[:, i], rtol=0, atol=1e-13)
        assert np.degrees(np.arccos((np.trace(R) - 1) / 2)) <= 0.5 + 1e-9


@pytest.mark.parametrize("params, words", [
    ({"kind": 3}, "kind = 3 must be 0 (none), 1 (white) or 2 (constant)"),
    ({"angle": 2.0}, "angle = 2 rad must lie in [0, pi/2) rad"),
    ({"angle": -0.1}, "angle = -0.1 rad must lie in [0, pi/2) rad"),
])
def test_bad_parameters_are_refused(params, words):
    p = FMUParticipant(ensure_fmu("leg_directions", 2, quiet=True), "m", step_ns=1_000_000, parameters=params)
    with pytest.raises(FMUSetupError) as info:
        p.initialize(0)
    assert words in str(info.value)
    p.terminate()


def test_a_direction_that_is_not_one_is_an_error():
    p = _meas()
    u = np.tile([0.0, 0.0, -1.0], (4, 1))
    u[2] = 0.0
    p.set_inputs(u.ravel())
    with pytest.raises(FMUError, match=r"u_true of leg 3 = \(0, 0, 0\) is not a direction"):
        p.get_outputs(np.empty(len(p.outputs)))
    p.terminate()
