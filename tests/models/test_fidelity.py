"""The plant FMU's shipped physics settings against a finer reference and against the plant before the study.

The targets (issue 17; docs/plant.md, "Physics settings: how they were chosen"): the worst
loop-closure residual under 1e-6 m on a driven motion; final positions within 1 um of the
reference (the two-rod model at a 4x finer step with tight solver settings); the drives' 63 %
rise time within 2 % of the 4.43 ms of the plant before the study (rod_model 1); and no figure
more than 10 % worse than that plant's. The harness is benchmarks/bench_fidelity.py; timing is
not tested here. The fast part is a 1 s motion with the peak acceleration of the study's slow
motion; the study's own motions and the paper's runs are under ``-m slow``.
"""
from dataclasses import replace

import numpy as np
import pytest

from benchmarks.bench_fidelity import (MOTION, SHIPPED, SLOW_MOTION, TWO_RODS, compare, driven_motion,
                                       full_settings, paper_run, reference_settings, rise_time_s, velocity_step)
from cosim.models.quattro_mjcf import PHYSICS

#: the 63 % rise time of the plant before the study (the two-rod model at the defaults), s
RISE_TIME_BEFORE_S = 4.43e-3
#: half the slow motion's speed over half its period: its peak acceleration (1.6 m/s^2), in 1.2 s
SHORT_MOTION = replace(SLOW_MOTION.scaled(0.5), period_s=1.0, hold_s=0.2)
FIGURES = ("residual_max_m", "P_diff_max_m", "tau_diff_max_Nm")


@pytest.fixture(scope="module")
def short_runs():
    """The short motion at the shipped settings, in the plant before the study, and their common reference."""
    assert reference_settings(SHIPPED) == reference_settings(TWO_RODS)
    return {name: driven_motion(settings, SHORT_MOTION) for name, settings in
            (("shipped", SHIPPED), ("before", TWO_RODS), ("reference", reference_settings(SHIPPED)))}


def test_the_reference_is_finer_and_the_two_rod_model():
    ref = reference_settings(SHIPPED)
    assert ref["timestep"] == PHYSICS["timestep"] / 4 and ref["rod_model"] == 1
    assert ref["solver_tolerance"] <= 1e-12 and ref["eq_solref"] == [2 * ref["timestep"], 1.0]
    for key in ("servo_kv", "servo_ki", "servo_setpoint_weight", "torque_limit", "gravity", "drive_resync"):
        assert ref[key] == PHYSICS[key]
    # a 1 ms candidate's reference is no coarser than 0.125 ms
    assert reference_settings({"timestep": 0.001})["timestep"] == pytest.approx(0.000125, abs=1e-15)
    with pytest.raises(KeyError, match="not a physics parameter"):
        full_settings({"timestep_s": 0.001})


def test_the_short_motion_is_as_brisk_as_the_slow_one():
    t = np.linspace(0.0, 1.0, 4001)

    def peak_acceleration(motion):
        P = motion.position(t * motion.period_s)
        dt = t[1] * motion.period_s
        return np.linalg.norm(np.diff(P, 2, axis=0), axis=1).max() / dt ** 2
    assert peak_acceleration(SHORT_MOTION) == pytest.approx(peak_acceleration(SLOW_MOTION), rel=1e-6)


def test_a_short_driven_motion_within_the_targets(short_runs):
    shipped = compare(short_runs["shipped"], short_runs["reference"])
    assert shipped["residual_max_m"] < 1e-6
    assert shipped["P_diff_final_m"] < 1e-6
    assert shipped["tilt_max_rad"] == 0.0              # the centre-line model's platform only translates
    before = compare(short_runs["before"], short_runs["reference"])
    for key in FIGURES:
        assert shipped[key] <= 1.1 * before[key], (key, shipped[key], before[key])
    # the figures are not vacuous: the reference is a different run, and the old model tilts
    assert shipped["P_diff_max_m"] > 1e-8 and before["tilt_max_rad"] > 0.0


def test_the_velocity_step_no_worse_than_before():
    """The abrupt case: 0.1 m/s from rest; the residual peaks during the acceleration (4.6e-6 m) in both models."""
    ref = velocity_step(reference_settings(SHIPPED))
    shipped, before = (compare(velocity_step(s), ref) for s in (SHIPPED, TWO_RODS))
    assert shipped["P_diff_final_m"] < 1e-6
    for key in FIGURES:
        assert shipped[key] <= 1.1 * before[key], (key, shipped[key], before[key])


def test_rise_time_within_2_percent_of_before():
    from cosim.models.servo import SERVO_TIME_CONSTANT_S
    shipped = rise_time_s(SHIPPED)
    assert shipped == pytest.approx(RISE_TIME_BEFORE_S, rel=0.02)
    assert rise_time_s(TWO_RODS) == pytest.approx(RISE_TIME_BEFORE_S, rel=0.002)
    # the constant the sweep's python-control model uses is the measured one, to 2 %
    assert shipped == pytest.approx(SERVO_TIME_CONSTANT_S, rel=0.02)


def test_a_paper_run_takes_the_settings_and_keeps_every_physics_step():
    """plant.* overrides reach the FMU (only the two-rod model's platform can tilt), and the trace has every
    0.5 ms step of the run, its first instant included."""
    shipped, _ = paper_run("sim1_legs13", SHIPPED, duration_s=0.02)
    before, _ = paper_run("sim1_legs13", TWO_RODS, duration_s=0.02)
    np.testing.assert_array_equal(shipped.t_ns, np.arange(41) * 500_000)
    assert shipped.rows[:, -1].max() == 0.0 < before.rows[:, -1].max()


@pytest.mark.slow
@pytest.mark.parametrize("motion", [SLOW_MOTION, MOTION], ids=["slow", "brisk"])
def test_the_studys_motions_no_worse_than_before(motion):
    """2 s along the study's paths and 0.3 s at rest. The brisk one (up to 0.58 m/s) exceeds 1e-6 m of residual
    in both models (2.1e-6 m), alike."""
    ref = driven_motion(reference_settings(SHIPPED), motion)
    shipped, before = (compare(driven_motion(s, motion), ref) for s in (SHIPPED, TWO_RODS))
    assert shipped["P_diff_final_m"] < 1e-6
    if motion is SLOW_MOTION:
        assert shipped["residual_max_m"] < 1e-6
    for key in FIGURES:
        assert shipped[key] <= 1.1 * before[key], (key, shipped[key], before[key])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sim1_legs13", "sim1_legs12", "sim2_legs12", "sim2_legs13", "sim2_legs1234"])
def test_paper_runs_end_where_the_reference_ends(name):
    _, shipped = paper_run(name, SHIPPED)
    _, ref = paper_run(name, reference_settings(SHIPPED))
    assert shipped["stop_reason"] == ref["stop_reason"] == "completed"
    assert np.linalg.norm(np.subtract(shipped["final_position"], ref["final_position"])) < 1e-6
