"""The [camera] scenario table (cosim.camera.config): defaults, what it resolves to, and bad input."""
import math
import subprocess
import sys

import numpy as np
import pytest

from cosim import scenario
from cosim.camera.config import setup
from cosim.errors import ScenarioError
from cosim.kinematics import camera as cm
from tests.models.conftest import ROOT

BASE = {"start": [0.1, 0.04, -0.93], "goal": [0.0, -0.3, -0.85], "legs": [1, 3], "duration": 1.0}


def make(camera=None, **keys):
    data = {**BASE, **keys}
    if camera is not None:
        data["camera"] = camera
    return scenario.from_mapping(data)


def test_an_empty_table_is_the_recommended_rig():
    s = make({})
    assert s.camera == {}
    cs = setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)
    for a, b in zip(cs.rig, cm.default_rig()):
        np.testing.assert_allclose(a.position_m, b.position_m)
        np.testing.assert_allclose(a.R_base_cam, b.R_base_cam, atol=1e-15)
        assert a.intrinsics == b.intrinsics
    assert cs.edge.sigma_px == 0.5 and cs.frame_period_s == pytest.approx(0.01) and cs.image_rate_hz == 0
    assert cs.step_ns == 10_000_000
    params = cs.fmu_parameters(s.legs)
    assert params["n_cameras"] == 2 and params["observe[1]"] and not params["observe[2]"]
    assert params["frame_period"] == pytest.approx(0.01)
    # the table survives the scenario's round trip (sweeps and --set rebuild scenarios from as_dict)
    assert s.with_values(duration=2.0).camera == {}
    assert make(None).camera is None


def test_keys_and_overrides():
    s = make({"pixel_noise_px": 0.2, "frame_rate_hz": 250, "latency_s": 0.004, "image_rate_hz": 50,
              "azimuths_deg": [90, 270], "distance_m": 2.0})
    cs = setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)
    assert cs.frame_period_ns == 4_000_000 and cs.latency_ns == 4_000_000 and cs.step_ns == 4_000_000
    assert cs.image_rate_hz == pytest.approx(50.0) and cs.image_period_ns == 20_000_000
    assert np.allclose(cs.rig[0].position_m, [0.0, 2.0, 0.0], atol=1e-12)
    s2 = s.with_values(**{"camera.pixel_noise_px": 1.0})
    assert s2.camera["pixel_noise_px"] == 1.0 and s2.camera["distance_m"] == 2.0


def test_calibration_errors_give_the_assumed_cameras():
    s = make({"position_error_m": [0.001, 0.0, -0.002], "rotation_error_rad": [[0.001, 0, 0], [0, 0.002, 0]],
              "focal_length_error_m": [1e-5, -1e-5], "principal_point_error_px": [0.5, -0.5]})
    cs = setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)
    for k, (seen, assumed) in enumerate(zip(cs.rig, cs.assumed)):
        np.testing.assert_allclose(assumed.position_m - seen.position_m, [0.001, 0.0, -0.002], atol=1e-15)
        w = [0.001, 0, 0] if k == 0 else [0, 0.002, 0]
        np.testing.assert_allclose(seen.R_base_cam.T @ assumed.R_base_cam, cm.rotation_exp(w), atol=1e-15)
        df = 1e-5 if k == 0 else -1e-5
        assert assumed.intrinsics.focal_length_m - seen.intrinsics.focal_length_m == pytest.approx(df, rel=1e-9)
    params = cs.fmu_parameters(s.legs)
    assert params["calibration_rotation_error[2,2]"] == 0.002 and params["calibration_principal_point_error[1,1]"] == 0.5


def test_fitted_lenses_and_explicit_cameras():
    s = make({"fov_deg": "fit", "distance_m": 3.0})
    cs = setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)
    assert 10 < math.degrees(cs.rig[0].intrinsics.fov_rad[0]) < 40         # a longer lens from farther away
    s = make({"cameras": [{"position_m": [1.5, 0.0, 0.0], "target_m": [0, 0, -0.6], "fov_deg": 55},
                          {"position_m": [0.0, 1.5, 0.0], "target_m": [0, 0, -0.6], "focal_length_m": 0.006,
                           "resolution_px": [1280, 960]}]})
    cs = setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)
    assert len(cs.rig) == 2 and cs.rig[1].intrinsics.resolution_px == (1280, 960)


def _end_on(leg=1, P=(0.0, -0.3, -0.85)):
    rods = cm.quattro_rods(np.asarray(P))
    B, C = rods[leg - 1].mean(axis=0)
    u = (C - B) / np.linalg.norm(C - B)
    return {"position_m": list(C + 1.2 * u), "target_m": list(C), "up_m": [1.0, 0.0, 0.0], "fov_deg": 60}


@pytest.mark.parametrize("camera, words", [
    ({"frame_rate_hz": 2000}, "camera.frame_rate_hz = 2000 Hz is above the controller's rate (1000 Hz"),
    ({"frame_rate_hz": 300}, "the frame period must be a whole number of controller periods (1 ms)"),
    ({"image_rate_hz": 1500}, "camera.image_rate_hz = 1500 Hz is above the controller's rate (1000 Hz)"),
    ({"image_rate_hz": 30}, "its period must be a whole number of frame periods (10 ms"),
    ({"fov_deg": 0}, "field of view must be in (0, 180) degrees"),
    ({"resolution_px": [0, 480]}, "resolution_px must be two whole numbers >= 2"),
    ({"pixel_size_m": -1e-6}, "camera.pixel_size_m must be > 0, got -1e-06"),
    ({"cameras": [{"position_m": [1.5, 0, 0], "target_m": [0, 0, -0.6], "focal_length_m": 0.0}]},
     "focal_length_m must be a positive length in m"),
    ({"focal_length_error_m": -1.0}, "must be positive"),
    ({"latency_s": 0.0003}, "camera.latency_s = 0.0003 s must be a multiple of plant_timestep"),
    ({"latency_s": 0.2}, "must be below 15 frame periods"),
    ({"pixel_noise_px": -1}, "camera.pixel_noise_px must be >= 0, got -1"),
    ({"mode": "laser"}, "camera.mode must be one of geometric, image"),
    ({"bogus": 1}, "unknown camera key(s) camera.bogus"),
    ({"azimuths_deg": [0, 90, 180, 270, 45]}, "must list 1 to 4 azimuths"),
    ({"cameras": [{"position_m": [1.5, 0, 0], "target_m": [0, 0, -0.6]},
                  {"position_m": [1.5, 0, 0], "target_m": [3, 0, -0.6]}]},
     "camera cam2 sees none of the observed legs 1, 3 at the start or the goal (leg 1: behind the camera"),
    ({"cameras": [_end_on(1)]}, "camera: observed leg 1 is not seen at the goal (0, -300, -850) mm: cam1: rod 11 "
                                "seen end-on, rod 12 seen end-on"),
])
def test_bad_camera_tables_are_one_line(camera, words):
    with pytest.raises(ScenarioError) as info:
        make(camera)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_camera_and_noise_or_another_measurement_are_exclusive():
    with pytest.raises(ScenarioError, match=r"takes \[noise\] .* or \[camera\]"):
        make({}, noise={"kind": "white", "angle_deg": 0.01})
    with pytest.raises(ScenarioError, match="measurement_fmu and \\[camera\\] both"):
        make({}, measurement_fmu="x.fmu")
    with pytest.raises(ScenarioError, match="which the compiled engine cannot run"):
        make({"mode": "image"}, engine="compiled")
    with pytest.raises(ScenarioError, match="camera must be a table"):
        scenario.from_mapping({**BASE, "camera": 3})


def test_a_bad_table_on_the_command_line_is_exit_2_with_one_line(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text((ROOT / "scenarios" / "sim2_legs13_camera.toml").read_text())
    out = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path), "--set", "camera.frame_rate_hz=2000"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 2, out
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "above the controller's rate" in lines[0] and "Traceback" not in out.stderr
