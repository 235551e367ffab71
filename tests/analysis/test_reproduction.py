"""cosim paper: the comparison with the paper, end to end, and every figure of its prose computed."""
import json
import math
import re

import numpy as np
import pytest

from cosim.analysis.reproduction import PAPER, comparison_table, kinematic_facts, reproduce
from cosim.kinematics import DEFAULT_GEOMETRY, hidden_forward_kinematics, leg_directions, max_position_error
from tests.analysis.conftest import other_mode

MODE_ROW = "Sim. 1, legs {1,2}: where the other assembly mode is"


def sim2_row(legs):
    label = {"12": "{1,2}", "13": "{1,3}", "1234": "all four"}[legs]
    return f"Sim. 2, legs {label}: final error with 0.01 deg noise"


def test_reproduction_report_compares_every_paper_figure(tmp_path):
    result = reproduce(tmp_path, seeds=1, bias_duration_s=2.0, figures=False)
    rows = {row["what"]: row for row in result["table"]}
    assert len(rows) == 8
    assert rows["Sim. 1, legs {1,3}: platform reaches the goal"]["agrees"]
    assert rows["Sim. 1, legs {1,2}: observed errors go to 0 but the platform stops elsewhere"]["agrees"]
    # the known difference of the conventions: the second {1,2} mode is close below the goal, not at -0.958 m
    goal = np.array(PAPER["sim1_goal"])
    other = other_mode(goal, (1, 2))
    distance_mm = 1e3 * np.linalg.norm(other - goal)
    mode = rows[MODE_ROW]
    assert not mode["agrees"] and f"z = {other[2]:.5f} m" in mode["project"]
    assert f"{distance_mm:.2f} mm below the goal" in mode["project"] and f"{distance_mm:.2f} mm away" in mode["reason"]
    bias = result["sim2_bias"]
    for legs in ("12", "13", "1234"):
        b = bias[legs]
        assert b["max_m"] <= b["eq21_bound_m"] * 1.001
        bound = max_position_error(PAPER["sim2_goal"], tuple(map(int, legs)), math.radians(0.01))
        assert b["eq21_bound_m"] == pytest.approx(bound, rel=1e-12)
        row = rows[sim2_row(legs)]
        ratio = PAPER["sim2_final_error_m"][legs] / bound
        # the verdict and its reason follow the computed bound, whichever way it falls
        assert row["agrees"] == (ratio <= 1.02)
        if ratio > 1.05:
            assert f"{ratio:.1f} times the eq. 21 bound" in row["reason"]
        elif ratio < 0.95:
            assert f"below the bound ({100 * ratio:.0f} % of it)" in row["reason"]
        else:
            assert f"is the eq. 21 bound ({1e3 * bound:.3f} mm)" in row["reason"]
        white = result["runs"][f"sim2_legs{legs}"]["report"]["final_error_m"]
        assert f"leaving {1e3 * white:.3f} mm" in row["reason"]
    fig4 = result["figure4"]["12"]
    assert f"factor {fig4['inner_max_m'] / fig4['inner_min_m']:.1f}" in rows[next(w for w in rows if "Fig. 4" in w)][
        "reason"]
    for row in rows.values():       # a row that differs from the paper has a reason quoting the project's numbers
        assert row["agrees"] or re.search(r"\d", row["reason"]), row["what"]
    saved = json.loads((tmp_path / "reproduction.json").read_text())
    assert saved["table"] == json.loads(json.dumps(result["table"]))
    text = (tmp_path / "reproduction.md").read_text()
    assert "| quantity | paper | project |" in text and "-0.958" in text


def _result(geometry):
    """What comparison_table reads, with the kinematic figures and eq. 21 bounds of ``geometry``.

    The run figures are placeholders chosen here: the test is about the prose following the geometry.
    """
    run = {"final_error_m": 2e-6, "time_to_converge_s": 1.5, "in_desired_mode": True,
           "final_position": list(PAPER["sim1_goal"]), "final_mode_index": 1}
    runs = {name: {"report": dict(run)} for name in
            ("sim1_legs13", "sim1_legs12", "sim2_legs12", "sim2_legs13", "sim2_legs1234", "sim2_legs1234_noise10")}
    bias = {}
    for legs in ("12", "13", "1234"):
        bound = float(max_position_error(PAPER["sim2_goal"], tuple(map(int, legs)), math.radians(0.01), geometry))
        bias[legs] = {"final_error_m": [0.5 * bound], "median_m": 0.5 * bound, "max_m": 0.5 * bound,
                      "eq21_bound_m": bound}
    fig4 = {"12": {"min_m": 1e-4, "max_m": 1e-3, "inner_min_m": 1e-4, "inner_max_m": 3e-4},
            "13": {"min_m": 1e-4, "max_m": 0.3, "inner_min_m": 1e-4, "inner_max_m": 2e-4}}
    return {"runs": runs, "sim2_bias": bias, "figure4": fig4, "kinematics": kinematic_facts(geometry),
            "sim2_loop": {"lambda_per_s": 5.0, "period_s": 0.001, "noise_angle_deg": 0.01}}


def test_the_prose_follows_a_slightly_different_geometry():
    default = {row["what"]: row for row in comparison_table(_result(DEFAULT_GEOMETRY))}
    changed = DEFAULT_GEOMETRY.replace(l2=0.835, r_A=0.29)
    rows = {row["what"]: row for row in comparison_table(_result(changed))}
    goal = np.asarray(PAPER["sim1_goal"])
    sol = hidden_forward_kinematics(leg_directions(goal, geometry=changed), (1, 2), changed)
    far = sol.points[np.linalg.norm(sol.points - goal, axis=-1) > 1e-9][0]
    at_goal = np.argmin(np.linalg.norm(sol.points - goal, axis=-1))
    angle_deg = np.degrees(np.max(np.abs(sol.angles[at_goal])))
    reason = rows[MODE_ROW]["reason"]
    assert f"{1e3 * np.linalg.norm(far - goal):.2f} mm away" in reason
    assert f"the goal {angle_deg:.2f} deg from the {{1,2}} Type 2 singularity" in reason
    assert reason != default[MODE_ROW]["reason"] and "2.27 mm" in default[MODE_ROW]["reason"]
    assert f"z = {far[2]:.5f} m" in rows[MODE_ROW]["project"]
    fig4 = next(w for w in rows if "Fig. 4" in w)
    assert "z >= -0.835 m" in rows[fig4]["reason"] and "z >= -0.825 m" in default[fig4]["reason"]
    b12 = max_position_error(PAPER["sim2_goal"], (1, 2), math.radians(0.01), changed)
    assert f"{PAPER['sim2_final_error_m']['12'] / b12:.1f} times" in rows[sim2_row("12")]["reason"]
    for what in (sim2_row("12"), sim2_row("13"), sim2_row("1234")):
        assert rows[what]["reason"] != default[what]["reason"]
