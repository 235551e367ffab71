"""cosim paper end to end on the real plant and FMU (one bias seed, no figures, to stay quick)."""
import json

from cosim.analysis.reproduction import reproduce


def test_reproduction_report_compares_every_paper_figure(tmp_path):
    result = reproduce(tmp_path, seeds=1, bias_duration_s=2.0, figures=False)
    rows = {row["what"]: row for row in result["table"]}
    assert len(rows) == 8
    assert rows["Sim. 1, legs {1,3}: platform reaches the goal"]["agrees"]
    assert rows["Sim. 1, legs {1,2}: observed errors go to 0 but the platform stops elsewhere"]["agrees"]
    # the known difference of the conventions: the second {1,2} mode is 2.27 mm below the goal, not at -0.958 m
    mode = rows["Sim. 1, legs {1,2}: where the other assembly mode is"]
    assert not mode["agrees"] and "-0.70227" in mode["project"] and mode["reason"]
    for row in rows.values():
        assert row["agrees"] or row["reason"], row["what"]   # every difference is explained
    bias = result["sim2_bias"]
    for legs in ("12", "13", "1234"):
        assert bias[legs]["max_m"] <= bias[legs]["eq21_bound_m"] * 1.001
    saved = json.loads((tmp_path / "reproduction.json").read_text())
    assert saved["table"][0]["what"] == result["table"][0]["what"]
    text = (tmp_path / "reproduction.md").read_text()
    assert "| quantity | paper | project |" in text and "-0.958" in text
