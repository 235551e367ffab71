"""Failures: bad commands, wrong steps, an unstable simulation."""
import numpy as np
import pytest

from cosim.errors import PlantError, WiringError
from cosim.plant import QuattroPlant


@pytest.fixture(autouse=True)
def _log_in_tmp(tmp_path, monkeypatch):
    """MuJoCo appends its warnings to MUJOCO_LOG.TXT in the working directory: keep it out of the tree."""
    monkeypatch.chdir(tmp_path)


def test_a_nan_command_stops_the_run_at_that_step():
    plant = QuattroPlant()
    plant.initialize(0)
    plant.set_inputs(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(PlantError, match=r"bad control.*step from t = 0\.000000 s: the command qdot_cmd was NaN"):
        plant.do_step(0, plant.step_ns)


def test_an_unstable_simulation_is_a_plant_error():
    # a drive 10^5 times too stiff for a 1 ms step
    plant = QuattroPlant(params={"timestep_s": 0.001, "servo_ki_Nm": 4e8, "torque_limit_Nm": 1e12})
    plant.initialize(0)
    plant.set_inputs(np.array([1.0, -1.0, 1.0, -1.0]))
    with pytest.raises(PlantError, match="unstable"):
        t = 0
        for _ in range(20000):
            plant.do_step(t, plant.step_ns)
            t += plant.step_ns


def test_the_step_must_be_the_physics_step():
    plant = QuattroPlant()
    with pytest.raises(WiringError, match="500000 ns"):
        plant.do_step(0, 1_000_000)


def test_a_command_out_of_the_workspace():
    plant = QuattroPlant()
    plant.initialize(0)
    t = 0
    with pytest.raises(PlantError, match="out of reach"):
        for _ in range(2000):                  # 2 s at 1 m/s upwards
            plant.set_inputs(np.full(4, 3.0))
            for _ in range(2):
                plant.do_step(t, plant.step_ns)
                t += plant.step_ns
