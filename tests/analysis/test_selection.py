"""`cosim select-legs`: the procedure of section IV-B on the paper's Simulation 1."""
import json

import numpy as np
import pytest

from cosim.analysis.selection import (SimulationCheck, ideal_closed_loop, select_legs, selection_summary,
                                      straight_path_check)
from cosim.cli import main
from cosim.errors import UnreachablePoseError
from cosim.kinematics import inverse_kinematics
from tests.analysis.conftest import GOAL, START, other_mode


@pytest.fixture(scope="module")
def paper():
    return select_legs(START, GOAL)


def test_legs_13_rank_above_legs_12_which_is_discarded_for_its_mode(paper):
    a12, a13 = paper.assessment((1, 2)), paper.assessment((1, 3))
    assert a13.kept and a13.rank is not None and a13.reaches_goal
    assert not a12.kept and a12.rank is None
    assert (1, 3) in paper.ranking and (1, 2) not in paper.ranking
    assert "another assembly mode" in a12.reason and "sin(q1+q2) changes sign" in a12.reason
    np.testing.assert_allclose(a12.loop.end, [0.0, -0.25, -0.70227], atol=1e-5)
    np.testing.assert_allclose(a12.goal_modes[a12.loop_mode_index], other_mode(GOAL, (1, 2)), atol=1e-12)
    assert [c["pair"] for c in a12.path.sign_changes] == [(1, 2)] and a12.path.sign_changes[0]["s"] > 0.9
    assert a13.path.sign_changes == []
    assert a12.path.min_sigma < a13.path.min_sigma


def test_every_set_is_assessed_and_the_ranking_follows_accuracy(paper):
    assert len(paper.sets) == 11 and paper.chosen == paper.ranking[0]
    kept = sorted((a for a in paper.sets if a.kept), key=lambda a: a.rank)
    acc = [a.accuracy_m for a in kept]
    assert np.all(np.diff(acc) > -1e-12) and [a.rank for a in kept] == list(range(1, len(kept) + 1))
    assert all(a.reaches_goal for a in kept)
    text = selection_summary(paper)
    assert "discarded:" in text and "{1,2}: the ideal closed loop ends at another assembly mode" in text


def test_a_sign_change_of_one_pair_does_not_discard_a_triple(paper):
    a = paper.assessment((1, 2, 3))
    assert a.kept and any(c["pair"] == (1, 2) for c in a.path.sign_changes)


def test_the_straight_path_check_samples_both_ends():
    check = straight_path_check(START, GOAL, (1, 3), n=11)
    assert check.s[0] == 0 and check.s[-1] == 1 and check.first_unreachable_s is None


def test_a_path_between_reachable_ends_that_leaves_the_workspace_is_caught():
    # near the base the workspace is not convex: a chord between two far points passes out of reach
    start, goal = np.array([0.8, 0.0, -0.2]), np.array([-0.8, 0.0, -0.2])
    leaving = straight_path_check(start, goal, (1, 3), n=201)

    def out_of_reach(s):
        try:
            inverse_kinematics(start + s * (goal - start))
            return False
        except UnreachablePoseError:
            return True
    assert not out_of_reach(0.0) and not out_of_reach(1.0) and out_of_reach(0.5)
    low, high = 0.0, 0.5           # the first exit, by bisection on the inverse kinematics
    for _ in range(50):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if out_of_reach(mid) else (mid, high)
    assert leaving.first_unreachable_s is not None
    assert high <= leaving.first_unreachable_s < high + 1 / 200      # the first sample past the exit


def test_the_ideal_loop_with_a_line_reference_ends_where_the_step_does():
    line = ideal_closed_loop(START, GOAL, (1, 3), trajectory="line", trajectory_time=1.0)
    assert line.settled and line.t[-1] > 1.0
    np.testing.assert_allclose(line.end, GOAL, atol=1e-5)


def test_step_4_goes_down_the_ranking_until_a_simulation_converges():
    calls = []

    def fake(legs):
        calls.append(legs)
        ok = len(calls) == 2
        return SimulationCheck(legs, ok, np.array(GOAL), 0.0 if ok else 0.01, "completed")
    sel = select_legs(START, GOAL, leg_sets=[(1, 2), (1, 3), (2, 4), (3, 4)], simulate=fake)
    assert calls == sel.ranking[:2] and sel.chosen == sel.ranking[1]
    assert any("discarded in simulation" in n for n in sel.assessment(sel.ranking[0]).notes)
    assert sel.as_json()["sets"][0]["simulation"] is None          # {1,2} was not simulated


def test_cli_json_and_exit_status(capsys):
    argv = ["select-legs", "--start", *map(str, START), "--goal", *map(str, GOAL), "--sets", "1,2", "1,3", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ranking"] == [[1, 3]] and out["chosen"] == [1, 3] and out["feasible"] is True
    s12 = next(s for s in out["sets"] if s["legs"] == [1, 2])
    assert s12["kept"] is False and s12["ideal_loop"]["reached_goal"] is False
    assert s12["path"]["sign_changes"][0]["pair"] == [1, 2]
    assert main(["select-legs", "--start", *map(str, START), "--goal", *map(str, GOAL), "--sets", "1,2"]) == 1
    assert "chosen: none" in capsys.readouterr().out
    assert main(["select-legs", "--start", "0", "0", "-0.1", "--goal", *map(str, GOAL)]) == 2


# -- with a camera ---------------------------------------------------------------------------------------
def _setup(rig):
    from cosim.kinematics import camera as cm
    from cosim.kinematics.camera_accuracy import CameraSetup
    from cosim.models.quattro_mjcf import BodyParams
    plant = BodyParams()
    return CameraSetup(rig=rig, edge=cm.EdgeModel(sigma_px=0.5), rod_radius_m=plant.rod_radius_m,
                       arm_radius_m=plant.arm_radius_m)


def test_with_a_camera_sets_are_ranked_by_eq21_with_the_camera():
    from cosim.kinematics import camera as cm
    setup = _setup(cm.default_rig((640, 480)))
    sel = select_legs(START, (0.0, -0.3, -0.85), leg_sets=[(1, 3), (1, 2, 3, 4), (1, 2, 3)], camera=setup)
    kept = [a for a in sel.sets if a.kept]
    assert len(kept) == 3 and all(a.camera.seen_along_loop for a in kept)
    errors = [a.camera.goal_error_m for a in sorted(kept, key=lambda a: a.rank)]
    assert errors == sorted(errors)
    for a in kept:
        assert a.camera.goal_error_m == pytest.approx(float(setup.accuracy(np.array([0.0, -0.3, -0.85]),
                                                                           a.legs).max_error_m), rel=1e-9)
        assert a.camera.worst_error_m >= a.camera.goal_error_m * (1 - 1e-9)   # the loop ends at the goal
    text = selection_summary(sel)
    assert "eq. 21 with the camera" in text and "cam. eq.21 goal (mm)" in text
    assert sel.as_json()["camera"]["sigma_px"] == 0.5


def test_a_set_whose_leg_leaves_the_view_on_the_way_is_discarded():
    from cosim.kinematics import camera as cm
    # a long lens aimed at leg 2's rods at the goal: at the start it misses leg 3
    goal = np.array([0.0, -0.3, -0.85])
    mid = cm.quattro_rods(goal)[1].mean(axis=(0, 1))
    setup = _setup((cm.Camera.look_at(mid + np.array([1.2, -0.6, 0.2]), mid, cm.Intrinsics.from_fov(np.radians(25))),))
    _, at_goal, _ = setup.covariance(goal)
    assert at_goal[[0, 2]].all()                     # legs 1 and 3 are in view at the goal
    a = select_legs(START, goal, leg_sets=[(1, 3)], camera=setup).sets[0]
    assert a.reaches_goal                            # the loop itself is fine: the camera discards it
    assert not a.kept and "the camera loses leg 3" in a.reason
    f = a.camera.first_unseen
    _, vis, _ = setup.covariance(f["position"])
    assert not vis[f["leg"] - 1]


def test_a_camera_that_sees_no_leg_at_the_start_is_bad_input(capsys):
    status = main(["select-legs", "--start", "0.1", "0.04", "-0.93", "--goal", "0", "-0.3", "-0.85", "--sets", "1,3",
                   "--camera-at", "2", "0", "-0.6", "4", "0", "-0.6"])
    err = capsys.readouterr().err
    assert status == 2 and "sees none of the four legs at the start" in err and err.count("\n") == 1
