"""The drive's reference generator against the project's kinematics, and the static torques."""
import numpy as np

from cosim.kinematics import first_order, inverse_kinematics
from cosim.plant import QuattroPlant, ReferenceGenerator, static_torques
from cosim.plant.model import assembled_qpos
from tests.conftest import sample_workspace


def test_resync_is_the_kinematics_in_plain_floats():
    P0 = np.array([0.0, 0.0, -0.85])
    q0 = inverse_kinematics(P0)
    for P in sample_workspace(10, seed=7):
        gen = ReferenceGenerator(P0, q0)
        gen.P = tuple(P)                       # as if the reference had moved there
        act, Pi = gen.resync(list(gen._act))
        np.testing.assert_allclose(act, inverse_kinematics(P) - q0, atol=1e-12)
        J = first_order(P)[2]
        np.testing.assert_allclose(Pi, J @ np.linalg.pinv(J), atol=1e-12)
        np.testing.assert_allclose(np.array(gen._Jp), np.linalg.pinv(J), atol=1e-9)


def test_resync_follows_the_integrated_references():
    """P_ref moves by J_inv^+ times the change of the references since the last resync."""
    P0 = np.array([0.1, 0.04, -0.93])
    gen = ReferenceGenerator(P0, inverse_kinematics(P0))
    gen.resync([0.0] * 4)
    dP = np.array([1e-3, -2e-3, 1.5e-3])
    dq = first_order(P0)[2] @ dP               # what MuJoCo integrates from consistent controls
    act, _ = gen.resync(list(dq))
    np.testing.assert_allclose(gen.P, P0 + dP, atol=1e-12)
    # the reset lands on the IK exactly; what it removes is the linear integration's
    # second-order drift, |d^2 q / dP^2| |dP|^2 / 2 with |d^2 q / dP^2| of a few rad/m^2
    np.testing.assert_allclose(act, inverse_kinematics(P0 + dP) - inverse_kinematics(P0), atol=1e-12)
    assert np.abs(np.array(act) - dq).max() < 5 * (dP @ dP)


def test_static_torques_balance_gravity_without_squeezing():
    plant = QuattroPlant((0.1, 0.04, -0.93))
    tau = plant.gravity_torque
    J = first_order(plant.start)[2]
    null = np.linalg.svd(J.T)[2][-1]
    assert abs(null @ tau) < 1e-9               # minimum norm: no internal-force component
    # virtual work: lifting the platform by dz costs tau . (J dz) = dV
    h = 1e-6
    pose = lambda P: assembled_qpos(plant.model, plant._lay, P)
    again = static_torques(plant.model, pose, plant.start + [0, 0, h])
    assert np.abs(again - tau).max() < 1e-3
    weight = 9.81 * plant.model.body_subtreemass[0]
    assert 0.3 * weight < (J.T @ tau)[2] < weight     # the legs carry part of their own weight
