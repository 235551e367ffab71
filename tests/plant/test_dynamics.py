"""The plant in motion: holding under gravity, velocity tracking, internal forces."""
import numpy as np
import pytest

from cosim.kinematics import first_order
from cosim.plant import QuattroPlant, static_torques
from cosim.plant.model import assembled_qpos
from tests.plant.conftest import P, PAPER_START, Q, RESIDUAL, TAU, TILT, U, run

TAU_P = 0.1 * np.array([0.06, -0.05, 0.058]) / np.linalg.norm([0.06, -0.05, 0.058])   # m/s


def internal_torque(rows):
    """The internal-force part of the drive torques: their component along null(J_inv^T), N m.

    Torques in range(J_inv) balance platform loads; the null direction (one dof) only
    squeezes the legs against each other.
    """
    out = []
    for row in rows:
        J = first_order(q=row[Q], u=row[U].reshape(4, 3))[2]
        n = np.linalg.svd(J.T)[2][-1]
        out.append(n @ row[TAU])
    return np.array(out)


def static_at(plant, P_now):
    return static_torques(plant.model, lambda X: assembled_qpos(plant.model, plant._lay, X), P_now)


def test_hold_under_gravity_for_2_s():
    plant = QuattroPlant(PAPER_START)
    rows = run(plant, 2.0, lambda out: np.zeros(4))
    drift = np.linalg.norm(rows[:, P] - PAPER_START, axis=1).max()
    tilt = np.degrees(rows[:, TILT].max())
    assert drift < 1e-4, f"platform moved {drift * 1e3:.4f} mm"
    assert tilt < 0.01, f"platform rotated {tilt:.5f} deg"
    assert rows[:, RESIDUAL].max() < 1e-6
    # the drives hold the minimum-norm gravity torques they started with: no squeeze
    np.testing.assert_allclose(rows[-1, TAU], plant.gravity_torque, atol=0.01)
    assert np.abs(internal_torque(rows[::100])).max() < 0.01


def test_driven_platform_follows_j_inv_tau_p():
    """qdot = J_inv tau_p at the measured configuration every 1 ms, tau_p = 0.1 m/s."""
    start = np.array([0.0, 0.0, -0.85])
    plant = QuattroPlant(start)

    def law(out):
        return first_order(q=out[Q], u=out[U].reshape(4, 3))[2] @ TAU_P

    rows = run(plant, 1.5, law)
    t = np.arange(len(rows)) * 1e-3
    V = np.gradient(rows[:, P], 1e-3, axis=0)
    after = t >= 0.05                                   # ten servo time constants
    err = np.linalg.norm(V[after] - TAU_P, axis=1) / np.linalg.norm(TAU_P)
    assert err.max() < 0.02, f"velocity error {err.max():.2%}"
    travelled = rows[-1, P] - rows[50, P]
    np.testing.assert_allclose(travelled / (t[-1] - t[50]), TAU_P, rtol=0, atol=0.002 * 0.1)
    assert np.degrees(rows[:, TILT].max()) < 0.05
    assert rows[after, RESIDUAL].max() < 1e-6
    # internal forces: the torques stay at the gravity load, nothing builds up in 1.5 s
    squeeze = np.abs(internal_torque(rows[::25]))
    assert squeeze.max() < 0.1, f"internal torque {squeeze.max():.3f} N m"
    gravity = static_at(plant, rows[-1, P])
    np.testing.assert_allclose(rows[-1, TAU], gravity, atol=0.05)
    assert np.abs(rows[after][:, TAU]).max() < 1.5 * np.abs(plant.gravity_torque).max() + 1.0


def test_an_inconsistent_command_builds_no_internal_force():
    """Commanding motor 1 alone asks the rigid-platform Quattro for the impossible: the drives
    follow the part of it some platform velocity explains and do not squeeze the legs."""
    plant = QuattroPlant(PAPER_START)
    rows = run(plant, 0.5, lambda out: np.array([0.2, 0.0, 0.0, 0.0]))
    assert np.abs(internal_torque(rows[::25])).max() < 0.1
    # after the step's acceleration, the torques are the gravity load where the platform is
    np.testing.assert_allclose(rows[-1, TAU], static_at(plant, rows[-1, P]), atol=0.05)
    assert rows[:, RESIDUAL].max() < 1e-5 and rows[50:, RESIDUAL].max() < 1e-6   # a step, then steady


@pytest.mark.parametrize("timestep_s", [0.001, 0.00025])
def test_other_timesteps_hold(timestep_s):
    plant = QuattroPlant(PAPER_START, params={"timestep_s": timestep_s})
    rows = run(plant, 0.5, lambda out: np.zeros(4))
    assert np.linalg.norm(rows[:, P] - PAPER_START, axis=1).max() < 1e-5
    assert rows[:, RESIDUAL].max() < 1e-6


def test_reading_outputs_does_not_change_the_trajectory():
    """get_outputs runs mj_step1 and the next do_step mj_step2: the same arithmetic as mj_step."""
    command = np.array([0.3, -0.1, 0.2, 0.05])
    a, b = QuattroPlant(PAPER_START), QuattroPlant(PAPER_START)
    out = np.empty(len(a.outputs))
    for plant in (a, b):
        plant.initialize(0)
        plant.set_inputs(command)
    for k in range(200):
        a.get_outputs(out)                     # every step
        a.do_step(k * a.step_ns, a.step_ns)
        b.do_step(k * b.step_ns, b.step_ns)    # never
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    np.testing.assert_array_equal(a.data.qvel, b.data.qvel)
