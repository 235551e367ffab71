"""cosim plant export."""
import mujoco

from cosim.cli import main


def test_export_writes_a_model_mujoco_loads(tmp_path, capsys):
    path = tmp_path / "q.xml"
    assert main(["plant", "export", "-o", str(path), "--start", "0.1", "0.04", "-0.93"]) == 0
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nkey == 1 and m.nu == 8 and m.opt.timestep == 0.0005
    assert "keyframe 'start'" in capsys.readouterr().err


def test_export_with_parameters_to_stdout(capsys):
    assert main(["plant", "export", "-o", "-", "--set", "timestep_s=0.001", "--set", "integrator=euler"]) == 0
    m = mujoco.MjModel.from_xml_string(capsys.readouterr().out)
    assert m.opt.timestep == 0.001 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER


def test_bad_input_is_status_2(capsys):
    assert main(["plant", "export", "--start", "0", "0", "-2"]) == 2
    assert "out of reach" in capsys.readouterr().err
    assert main(["plant", "export", "--set", "mass=3"]) == 2
    assert "valid" in capsys.readouterr().err
