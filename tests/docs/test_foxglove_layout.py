"""docs/foxglove/quattro_layout.json: its plots show fields the logs have, with legends beside the curves."""
import json
from pathlib import Path

import pytest

from cosim.models import controller, directions, plant
from cosim.recording.schemas import field_name
from cosim.simulation import REFERENCE_PORTS

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove" / "quattro_layout.json"


def _outputs(spec):
    return [name for b in spec.blocks if b.causality == "output" for name in b.element_names()]


FIELDS = {"/plant": _outputs(plant.SPEC), "/reference": [p.name for p in REFERENCE_PORTS],
          "/controller": _outputs(controller.SPEC), "/measurement": _outputs(directions.SPEC)}


@pytest.fixture(scope="module")
def plots():
    config = json.loads(LAYOUT.read_text())["configById"]
    return {name: panel for name, panel in config.items() if name.startswith("Plot!")}


def test_plot_legends_do_not_cover_the_curves(plots):
    # a floating legend sits over the plot's left edge, where the step response is
    assert plots
    for name, panel in plots.items():
        assert panel["showLegend"] and panel["legendDisplay"] in ("left", "top"), name
        if panel["legendDisplay"] == "left":
            assert 60 <= panel["sidebarDimension"] <= 160, name      # room for "qdot_cmd_1", not half the panel


def test_every_plotted_path_is_a_recorded_field(plots):
    for name, panel in plots.items():
        for path in panel["paths"]:
            topic, field = path["value"].split(".", 1)
            assert field in {field_name(port) for port in FIELDS[topic]}, (name, path["value"])
