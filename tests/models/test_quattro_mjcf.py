"""The MuJoCo model the plant FMU carries: written exactly, with the conventions' angle and frames."""
import mujoco
import numpy as np
import pytest

from cosim.kinematics import DEFAULT_GEOMETRY, inverse_kinematics
from cosim.models import quattro_mjcf as Q


@pytest.mark.parametrize("rod_model", list(Q.ROD_MODELS))
def test_the_mjcf_is_the_model_to_the_last_bit(rod_model):
    xml = Q.mjcf(rod_model=rod_model)
    built = Q.build_spec(rod_model=rod_model).compile()
    back = mujoco.MjModel.from_xml_string(xml)
    for name in Q._EXACT + ("body_mass", "dof_damping"):
        assert np.array_equal(getattr(built, name), getattr(back, name)), name
    assert back.nkey == 1 and np.array_equal(back.key_qpos[0], back.qpos0)
    assert (back.nv, back.neq) == ((15, 4) if rod_model == "centreline" else (34, 8))


@pytest.mark.parametrize("rod_model", list(Q.ROD_MODELS))
def test_the_hinge_angle_is_q_sign_included(rod_model):
    """B_i = A_i + l1 R_z(theta_i) (cos q, 0, sin q) for hinge values above and below the horizontal."""
    g = DEFAULT_GEOMETRY
    model = mujoco.MjModel.from_xml_string(Q.mjcf(rod_model=rod_model))
    data = mujoco.MjData(model)
    for q in (-1.0, -0.3, 0.0, 0.4):
        data.qpos[:] = model.qpos0
        for i in range(4):
            data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"q{i + 1}")]] = q
        mujoco.mj_kinematics(model, data)
        for i in range(4):
            B = data.site(f"B{i + 1}").xpos
            expected = g.A[i] + g.l1 * (np.cos(q) * g.e[i] + np.array([0.0, 0.0, np.sin(q)]))
            np.testing.assert_allclose(B, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rod_model", list(Q.ROD_MODELS))
def test_the_model_is_assembled_where_it_is_built(rod_model):
    model = mujoco.MjModel.from_xml_string(Q.mjcf(rod_model=rod_model))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    q = [data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"q{i}")]]
         for i in range(1, 5)]
    np.testing.assert_allclose(q, inverse_kinematics(Q.BUILD_START), rtol=0, atol=1e-12)
    for i in range(1, 5):
        for j in (1, 2):
            gap = data.site(f"rod{i}{j}_end").xpos - data.site(f"platform_C{i}{j}").xpos
            assert np.linalg.norm(gap) < 1e-12


def test_the_scene_names_every_moving_body_and_its_shapes():
    """The scene is the two-rod model's bodies, the frames the FMU reports for either model."""
    import json
    model = mujoco.MjModel.from_xml_string(Q.mjcf(rod_model="two_rods"))
    scene = Q.scene(model)
    assert json.loads(Q.scene_json()) == json.loads(json.dumps(scene))
    assert scene["frames"] == Q.MOVING_BODIES and scene["pose_outputs"] == "body_pose"
    frames = {s["frame"] for s in scene["shapes"]}
    assert frames == set(Q.MOVING_BODIES) | {"world"}
    assert len(scene["shapes"]) == model.ngeom
