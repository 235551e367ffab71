"""cosim ik / modes / accuracy: JSON for scripts, one-line errors with exit status 2."""
import json
import subprocess
import sys

import numpy as np
import pytest

from cosim.kinematics import inverse_kinematics, leg_directions

COSIM = [sys.executable, "-m", "cosim.cli"]


def cosim(*args):
    return subprocess.run(COSIM + list(args), capture_output=True, text=True)


def test_ik_json_matches_the_library():
    r = cosim("ik", "0.1", "0.04", "-0.93", "--json")
    assert r.returncode == 0
    out = json.loads(r.stdout)
    np.testing.assert_allclose(out["q"], inverse_kinematics([0.1, 0.04, -0.93]), rtol=1e-15)
    np.testing.assert_allclose(out["u"], leg_directions([0.1, 0.04, -0.93]), rtol=1e-15)


@pytest.mark.parametrize("legs", ["1,2", "1,3"])
def test_modes_at_the_simulation1_goal_print_two_solutions(legs):
    r = cosim("modes", "0", "-0.25", "-0.7", "--legs", legs, "--json")
    out = json.loads(r.stdout)
    assert out["legs"] == [int(x) for x in legs.split(",")] and not out["infinite"]
    assert len(out["solutions"]) == 2
    human = cosim("modes", "0", "-0.25", "-0.7", "--legs", legs)
    assert "2 solution(s)" in human.stdout and "this pose" in human.stdout


def test_accuracy_json():
    out = json.loads(cosim("accuracy", "0", "-0.3", "-0.85", "--legs", "1,3", "--json").stdout)
    assert 2.0e-4 < out["max_error_m"] < 2.5e-4          # 0.224 mm, the paper's 0.22 mm
    assert "mm" in cosim("accuracy", "0", "-0.3", "-0.85", "--legs", "1,3").stdout


@pytest.mark.parametrize("args, message", [
    (["ik", "0", "0", "-2"], "out of reach of leg 1"),
    (["modes", "0", "-0.25", "-0.7", "--legs", "1"], "1 leg"),
    (["modes", "0", "-0.25", "-0.7", "--legs", "1,5"], "unknown leg 5"),
    (["modes", "0", "-0.25", "-0.7", "--legs", "1,1"], "repeats a leg"),
    (["ik", "x", "0", "-0.7"], "'x' is not a number"),
    (["ik", "nan", "0", "-0.7"], "not a finite number"),
    (["accuracy", "0", "-0.3", "-0.85", "--legs", "1,3", "--phi-deg", "-1"], "must be positive"),
    (["ik", "0", "0"], "required"),
    (["ik", "1e308", "0", "-0.7"], "platform position (1e+308, 0.0000, -0.7000) m is out of reach of leg 1"),
    (["ik", "0", "0", "0.5"], "(0.0000, 0.0000, 0.5000) m is not below the base"),
    (["modes", "0", "0", "0.5", "--legs", "1,2"], "is not below the base"),
    (["accuracy", "0", "-0.3", "-0.85", "--legs", "1,3", "--phi-deg", "1e6"],
     "cone half-angle phi must be from 1e-06 to 10 deg, got 1e+06 deg"),
    (["accuracy", "0", "-0.3", "-0.85", "--legs", "1,3", "--phi-deg", "90"], "to 10 deg, got 90 deg"),
])
def test_bad_input_is_one_line_and_status_2(args, message):
    r = cosim(*args)
    assert r.returncode == 2
    assert message in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "Warning" not in r.stderr and len(r.stderr) < 300      # no overflow warnings, no 309-digit number
    assert r.stdout == ""


def test_accuracy_with_the_camera_json():
    r = cosim("accuracy", "0", "-0.3", "-0.85", "--legs", "1,3", "--camera", "--resolution", "640", "480", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["max_error_m"] > out["std_m"] > 0 and len(out["direction_std_rad"]) == 2
    assert all(c >= s for c, s in zip(out["equivalent_cone_rad"], out["direction_std_rad"]))


def test_the_equivalent_cone_of_cosim_accuracy_is_the_library_s(capsys):
    """The CLI takes the cone from the accuracy's RMS angles; camera_accuracy.equivalent_cone_rad of the
    observed legs' covariances gives the same (to rounding)."""
    from cosim.cli import main
    from cosim.kinematics import camera as cm
    from cosim.kinematics.camera_accuracy import CameraSetup, equivalent_cone_rad
    from cosim.models.quattro_mjcf import BodyParams
    P = [0.0, -0.3, -0.85]
    assert main(["accuracy", *map(str, P), "--legs", "1,3", "--camera", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    plant = BodyParams()
    setup = CameraSetup(rig=cm.default_rig(cm.DEFAULT_RIG_RESOLUTION_PX, np.radians(cm.DEFAULT_RIG_FOV_DEG)),
                        edge=cm.EdgeModel(sigma_px=0.5), rod_radius_m=plant.rod_radius_m,
                        arm_radius_m=plant.arm_radius_m)
    cov, _, _ = setup.covariance(np.array(P))
    np.testing.assert_allclose(out["equivalent_cone_rad"], equivalent_cone_rad(cov[[0, 2]]), rtol=1e-12)


def test_a_leg_seen_end_on_is_bad_input():
    """A camera on the line of leg 1's axis, below its rods' lower ends, sees both rods end-on."""
    from cosim.kinematics import camera as cm
    P = np.array([0.0, -0.3, -0.85])
    rods = cm.quattro_rods(P)
    B, C = rods[0].mean(axis=0)                   # the leg's mid-line, between its two rods
    u = (C - B) / np.linalg.norm(C - B)
    X = C + 1.2 * u
    r = cosim("accuracy", "0", "-0.3", "-0.85", "--legs", "1,3", "--camera-at", *(f"{v:.6f}" for v in X),
              *(f"{v:.6f}" for v in C))
    assert r.returncode == 2
    assert "does not see leg 1" in r.stderr and "seen end-on" in r.stderr and r.stderr.count("\n") == 1
