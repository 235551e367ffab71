"""The model as built: conventions, initialisation at any pose, the exported MJCF."""
import mujoco
import numpy as np
import pytest

from cosim.errors import UnreachablePoseError
from cosim.kinematics import DEFAULT_GEOMETRY, inverse_kinematics, leg_directions, leg_points
from cosim.plant import QuattroPlant
from tests.conftest import sample_workspace
from tests.plant.conftest import INDEX, P, Q, QDOT, QUAT, RESIDUAL, TILT, U, outputs

POSES = sample_workspace(20, seed=4)


@pytest.mark.parametrize("start", POSES, ids=[f"pose{k}" for k in range(len(POSES))])
def test_initialisation_matches_the_kinematics(start):
    plant = QuattroPlant(start)
    out = outputs(plant)
    q = inverse_kinematics(start)
    np.testing.assert_allclose(out[Q], q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[U].reshape(4, 3), leg_directions(start, q), rtol=0, atol=1e-9)
    np.testing.assert_allclose(out[P], start, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(out[QDOT], 0.0)
    np.testing.assert_allclose(out[QUAT], [1, 0, 0, 0], atol=1e-12)
    assert out[TILT] < 1e-12
    assert out[RESIDUAL] < 1e-9
    # the rod ends of every parallelogram: B_i -/+ (w/2) y_i on the arm, C_i -/+ (w/2) y_i on the platform
    _, B, C = leg_points(start, q)
    d = plant.data
    hw = DEFAULT_GEOMETRY.rod_spacing / 2
    for i in range(4):
        for j, side in enumerate((-1, 1)):
            body = plant.model.body(f"rod{i + 1}{j + 1}").id
            np.testing.assert_allclose(d.xpos[body], B[i] + side * hw * DEFAULT_GEOMETRY.y[i], atol=1e-12)
            end = d.site(f"rod{i + 1}{j + 1}_end").xpos
            np.testing.assert_allclose(end, C[i] + side * hw * DEFAULT_GEOMETRY.y[i], atol=1e-12)


def test_the_hinge_angle_is_q_sign_included():
    """B_i = A_i + l1 R_z(theta_i) (cos q, 0, sin q) for any hinge value: q < 0 is the arm below horizontal."""
    plant = QuattroPlant()
    m, d = plant.model, mujoco.MjData(plant.model)
    g = DEFAULT_GEOMETRY
    for q in (-1.2, -0.3, 0.0, 0.4):
        for i in range(4):
            d.qpos[plant._lay.hinge_qpos[i]] = q
        mujoco.mj_kinematics(m, d)
        for i in range(4):
            expected = g.A[i] + g.l1 * (np.cos(q) * g.e[i] + np.array([0, 0, np.sin(q)]))
            np.testing.assert_allclose(d.site(f"B{i + 1}").xpos, expected, atol=1e-12)
            assert np.sign(d.site(f"B{i + 1}").xpos[2]) == np.sign(q) or q == 0


def test_unreachable_start():
    with pytest.raises(UnreachablePoseError, match="out of reach"):
        QuattroPlant((0.0, 0.0, -2.0))
    with pytest.raises(UnreachablePoseError):
        QuattroPlant((0.9, 0.0, -0.6))


def test_masses_and_gravity():
    plant = QuattroPlant()
    p, m = plant.params, plant.model
    total = 4 * p.arm_mass_kg + 8 * p.rod_mass_kg + p.platform_mass_kg
    assert m.body_subtreemass[0] == pytest.approx(total)
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -p.gravity_mps2])
    # 4 hinges + 8 balls (3 each) + the platform's free joint; 8 connects = 24 rows
    assert (m.nv, m.neq) == (4 + 24 + 6, 8)


def test_mjcf_reloads_assembled_at_the_start():
    start = (0.1, 0.04, -0.93)
    plant = QuattroPlant(start)
    xml = plant.mjcf()
    assert 'angle="radian"' in xml and '<key name="start"' in xml
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("start").id)
    mujoco.mj_forward(m, d)
    # MJCF keeps 6 significant digits: assembled to ~1e-6 m, not to the 1e-12 of the plant
    np.testing.assert_allclose(d.body("platform").xpos, start, atol=1e-5)
    assert np.abs(d.efc_pos).max() < 1e-5
    np.testing.assert_allclose(d.qpos[plant._lay.hinge_qpos], inverse_kinematics(start), atol=1e-5)


def test_visual_bodies_and_poses():
    plant = QuattroPlant()
    items = plant.visual_bodies()
    poses = plant.body_poses()
    assert poses.shape == (len(items), 7) and not poses.flags.writeable
    names = [item["name"] for item in items]
    assert {"platform_disc", "arm1_tube", "rod42_tube", "motor3"} <= set(names)
    assert {item["kind"] for item in items} <= {"capsule", "box", "cylinder", "sphere"}
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-12)
    # a rod is drawn centred between its ends, along its direction
    k = names.index("rod11_tube")
    u = outputs(plant)[U].reshape(4, 3)[0]
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, poses[k, 3:])
    np.testing.assert_allclose(R.reshape(3, 3)[:, 2] @ u, 1.0, atol=1e-9)
    assert items[k]["size"][2] == pytest.approx(DEFAULT_GEOMETRY.l2 + 2 * plant.params.rod_radius_m)
    np.testing.assert_allclose(poses[names.index("platform_disc"), :3], plant.start, atol=1e-12)


def test_ports():
    plant = QuattroPlant()
    names = [p.name for p in plant.outputs]
    assert names[:4] == ["q[1]", "q[2]", "q[3]", "q[4]"] and names[-1] == "residual"
    assert names.index("u[2,3]") == INDEX["u[2,3]"] and len(names) == 33
    assert [p.name for p in plant.inputs] == [f"qdot_cmd[{i}]" for i in range(1, 5)]
    assert plant.feedthrough is False and plant.port_index("tilt") == TILT
