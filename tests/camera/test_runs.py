"""Runs with a camera: the leg_camera FMU in the measurement's place, both engines, both FMI versions, a leg lost
from view mid-run, and the cameras' images in the log (rendered headless, read back, drawn where the rods are)."""
import io
import math
import subprocess
import sys

import numpy as np
import pytest

from cosim import scenario, simulation
from cosim.kinematics import camera as cm
from cosim.recording.reader import read_log
from tests.models.conftest import ROOT

SIM2_CAMERA = ROOT / "scenarios" / "sim2_legs13_camera.toml"


def _same_signals(a, b, rel=0.0):
    """Same channels and times; values equal (rel = 0) or to rounding (the engines sum the plant's outputs in
    different orders)."""
    assert sorted(a.signals) == sorted(b.signals)
    for name, sa in a.signals.items():
        sb = b.signals[name]
        assert np.array_equal(sa.t_ns, sb.t_ns), name
        scale = 1.0 + np.abs(sa.values).max(axis=0)
        assert float((np.abs(sa.values - sb.values) / scale).max()) <= rel, name


def test_both_engines_and_both_fmi_versions_run_the_same_camera(tmp_path):
    runs = {}
    for key, extra in (("python", ["engine='python'"]), ("compiled", ["engine='compiled'"]),
                       ("fmi3", ["fmi_version=3", "engine='compiled'"])):
        s = scenario.load(SIM2_CAMERA, ["duration=0.3", "camera.latency_s=0.002"] + extra)
        out = simulation.run(s, output=tmp_path / f"{key}.mcap", quiet=True)
        assert out.stop_reason == "completed", out.stop_reason
        runs[key] = (out, read_log(out.log))
    assert runs["python"][0].engine == "python" and runs["compiled"][0].engine == "compiled"
    assert np.allclose(runs["compiled"][0].final_position, runs["python"][0].final_position, rtol=0, atol=1e-12)
    _same_signals(runs["python"][1], runs["compiled"][1], rel=1e-9)
    assert np.allclose(runs["fmi3"][0].final_position, runs["compiled"][0].final_position, rtol=0, atol=1e-12)
    _same_signals(runs["compiled"][1], runs["fmi3"][1], rel=1e-9)
    log = runs["compiled"][1]
    m = log["measurement"]
    assert np.all(m.group("visible")[:, [0, 2]] == 1) and np.all(m.group("visible")[:, [1, 3]] == 0)
    # a new frame every 10 ms, output 2 ms after its exposure
    frame = m.column("frame_time")
    t = m.t_s
    later = t >= 0.002
    assert np.allclose(frame[later], np.floor((t[later] - 0.002) / 0.01 + 1e-9) * 0.01, atol=1e-12)
    assert 0 < m.group("angle_error")[:, 0].max() < math.radians(0.05)
    # the camera and its parameters are in the log
    assert log.json_metadata("camera")["cameras"][0]["name"] == "cam1"


def test_sim2_with_a_camera_converges(tmp_path):
    """Simulation 2 with the recommended rig at 0.5 px: {1,3} and all legs reach the goal within 0.1 mm (the
    camera's direction errors, 0.004 deg here, are below the paper's 0.01 deg)."""
    for legs in ("13", "1234"):
        s = scenario.load(ROOT / "scenarios" / f"sim2_legs{legs}_camera.toml", ["duration=2.5"])
        out = simulation.run(s, output=tmp_path / f"{legs}.mcap", quiet=True)
        assert out.converged and out.final_error_m < 1e-4, (legs, out.final_error_m)


def _losing_camera():
    """One camera below the robot looking up along leg 1 where the platform is halfway along the straight line
    from the start to the goal: legs 1 and 3 are seen at both ends, leg 1 is seen end-on halfway."""
    start, goal = np.array([0.1, 0.04, -0.93]), np.array([0.0, -0.3, -0.85])
    rods = cm.quattro_rods(start + 0.5 * (goal - start))
    B, C = rods[0].mean(axis=0)
    u = (C - B) / np.linalg.norm(C - B)
    return {"position_m": list(C + 1.0 * u), "target_m": list(C - 0.3 * u), "up_m": [1.0, 0.0, 0.0],
            "fov_deg": 60, "resolution_px": [1280, 960]}


def test_a_leg_lost_from_view_mid_run_is_a_recorded_fault_and_nothing_is_lost(tmp_path):
    s = scenario.from_mapping({"start": [0.1, 0.04, -0.93], "goal": [0.0, -0.3, -0.85], "legs": [1, 3],
                               "duration": 3.0, "trajectory": "line", "trajectory_time": 2.0,
                               "camera": {"cameras": [_losing_camera()], "pixel_noise_px": 0.0}})
    out = simulation.run(s, output=tmp_path / "lost.mcap", quiet=True)
    assert out.faulted and out.exit_status == 1
    assert "observed leg 1 is out of view at t = " in out.stop_reason and "seen end-on" in out.stop_reason
    t_fault = float(out.stop_reason.split("at t = ")[1].split(" s")[0])
    assert 0.3 < t_fault < 1.8
    log = read_log(out.log)
    assert not log.truncated
    assert any("observed leg 1 is out of view" in e.message for e in log.events)
    # every exchange up to the fault is there: the plant at its step, the camera at every frame before it
    assert log["plant"].t_s[-1] == pytest.approx(out.sim_time_s, abs=1e-3)
    assert log["measurement"].t_s[-1] >= t_fault - 0.0105
    assert log.metadata["result"]["stop_reason"] == out.stop_reason


def test_a_run_without_images_never_loads_the_renderer(tmp_path):
    code = ("import sys; from cosim import scenario, simulation; "
            f"s = scenario.load({str(SIM2_CAMERA)!r}, ['duration=0.05']); "
            f"simulation.run(s, output={str(tmp_path / 'n.mcap')!r}, quiet=True); "
            "print('cosim.camera.render' in sys.modules, 'cosim.camera.images' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "False"]


@pytest.fixture(scope="module")
def image_log(tmp_path_factory, headless_render):
    path = tmp_path_factory.mktemp("images") / "img.mcap"
    s = scenario.load(SIM2_CAMERA, ["duration=0.25", "camera.image_rate_hz=20", "camera.latency_s=0.003",
                                    "camera.image_scale=0.25"])
    out = simulation.run(s, output=path, quiet=True)
    assert out.stop_reason == "completed"
    return path


def test_images_with_their_lines_and_calibrations_are_in_the_log(image_log):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
    from PIL import Image
    with open(image_log, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        for cam in ("cam1", "cam2"):
            for kind in ("image", "annotations", "calibration"):
                assert counts[f"/camera/{cam}/{kind}"] == 5          # 0, 50, ..., 200 ms
        assert counts["/camera/tf"] == 5
        msgs = {}
        log_times = []
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=["/camera/cam1/image",
                                                                               "/camera/cam1/annotations",
                                                                               "/camera/cam1/calibration"]):
            msgs.setdefault(channel.topic, []).append((message.log_time, decoded))
            log_times.append(message.log_time)
    img_t, img = msgs["/camera/cam1/image"][2]
    # logged when the frame's result is out (3 ms after its exposure), stamped with the exposure
    assert img_t == 103_000_000 and img.timestamp.seconds == 0 and img.timestamp.nanos == 100_000_000
    picture = np.asarray(Image.open(io.BytesIO(img.data)).convert("L"), dtype=float)
    assert picture.shape == (384, 512)
    _, cal = msgs["/camera/cam1/calibration"][2]
    rig = cm.default_rig()
    assert cal.width == 512 and cal.height == 384
    assert cal.K[0] == pytest.approx(rig[0].intrinsics.f_px / 4, rel=1e-12)
    _, ann = msgs["/camera/cam1/annotations"][2]
    pts = np.array([[p.x, p.y] for p in ann.points[0].points])
    assert len(pts) >= 8 and len(pts) % 2 == 0
    # the lines lie on the rods' edges: dark on one side within 2 px, the light backdrop on the other
    dark = []
    for a, b in zip(pts[::2], pts[1::2]):
        for s in (0.3, 0.5, 0.7):
            x, y = a + s * (b - a) - 0.5                    # Foxglove's corner origin -> pixel centres
            patch = picture[int(round(y)) - 2:int(round(y)) + 3, int(round(x)) - 2:int(round(x)) + 3]
            dark.append(patch.min() < 100 and patch.max() > 150)
    assert np.mean(dark) > 0.9, np.mean(dark)
    # the signals still read as before
    log = read_log(image_log)
    assert len(log["measurement"].t_s) > 0 and not log.problems
