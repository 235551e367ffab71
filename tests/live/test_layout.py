"""docs/foxglove/quattro_live_layout.json: the same rules as the log layout's (tests/docs), and a Publish
panel that sends what the run takes on /goal."""
import json
from pathlib import Path

from cosim.live.server import GOAL_TOPIC
from tests.docs.test_foxglove_layout import FIELDS, field_name

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "quattro_live_layout.json"
CONFIG = json.loads(LAYOUT.read_text())["configById"]


def test_plots_show_recorded_fields_with_legends_beside_the_curves():
    plots = {name: panel for name, panel in CONFIG.items() if name.startswith("Plot!")}
    assert set(plots) == {"Plot!legerrors", "Plot!position"}
    for name, panel in plots.items():
        assert panel["showLegend"] and panel["legendDisplay"] in ("left", "top"), name
        for path in panel["paths"]:
            topic, field = path["value"].split(".", 1)
            assert field in {field_name(port) for port in FIELDS[topic]}, (name, path["value"])


def test_the_publish_panel_sends_a_goal_the_run_takes():
    publish = CONFIG["Publish!goal"]
    assert publish["topicName"] == GOAL_TOPIC
    position = json.loads(publish["value"])["position_m"]
    assert len(position) == 3 and all(isinstance(v, float) for v in position)
    assert {"3D!quattro", "RosOut!events", "Parameters!gain"} <= set(CONFIG)
