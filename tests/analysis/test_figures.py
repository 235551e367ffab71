"""The figures a user reads first: nothing drawn on top of anything else, no spike flattening the rest."""
import numpy as np
import pytest

from cosim.analysis import analyze_run, figures, load_run


@pytest.fixture
def drawn(monkeypatch):
    """The Figure objects the figure functions save, instead of files' pixels."""
    made = []

    def keep(fig, stem, pdf):
        fig.canvas.draw()
        made.append(fig)
        return [stem.with_suffix(".png")]
    monkeypatch.setattr(figures, "_save", keep)
    return made


def overlaps(a, b) -> bool:
    return a.width > 0 and b.width > 0 and a.overlaps(b)


def test_trajectory_labels_at_the_goal_and_the_z_label_stand_apart(logs, drawn, tmp_path):
    run = logs["legs12_other"]       # Sim. 1, {1,2}: two hidden-robot solutions 2.3 mm apart at the goal
    data = load_run(run.path)
    figures.trajectory_figure(analyze_run(data), data, tmp_path)
    fig = drawn[0]
    renderer = fig.canvas.get_renderer()
    ax3, side = fig.axes[0], fig.axes[1]
    labels = [t for t in ax3.texts if "#" in t.get_text()]
    assert [t.get_text().strip() for t in labels] == ["#1, #2"]         # one label, not two on top of each other
    zlabel = ax3.zaxis.label.get_window_extent(renderer)
    ticks = [t.get_window_extent(renderer) for t in ax3.zaxis.get_ticklabels() if t.get_text()]
    assert ticks and not any(overlaps(zlabel, t) for t in ticks)
    assert not overlaps(zlabel, side.get_window_extent(renderer))     # nor hidden under the side view


def test_actuator_legend_is_outside_every_panel(logs, drawn, tmp_path):
    data = load_run(logs["legs13_goal"].path)
    figures.actuators_figure(analyze_run(data), data, tmp_path)
    fig = drawn[0]
    renderer = fig.canvas.get_renderer()
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1
    legend = fig.legends[0].get_window_extent(renderer)
    assert not any(overlaps(legend, ax.get_window_extent(renderer)) for ax in fig.axes)
    assert len(fig.legends[0].get_texts()) == 4


def test_a_start_up_spike_is_clipped_and_the_rest_keeps_its_scale():
    t = np.linspace(0.0, 4.0, 8001)
    tau = np.stack([3.5 - 3.0 * np.exp(-t / 0.2), 2.0 + np.exp(-t / 0.1)], axis=-1)
    assert figures.clipped_limits(tau) is None            # nothing to clip: the scale holds every sample
    tau[:4, 0] = [150.0, 90.0, 40.0, 12.0]                # the drives' first milliseconds
    tau[:3, 1] = [-80.0, -30.0, -5.0]
    lo, hi = figures.clipped_limits(tau)
    assert hi < 12.0 and lo > -5.0                         # the spike is beyond the scale ...
    rest = tau[10:]
    assert lo < rest.min() and rest.max() < hi             # ... and the rest of the run within it
    assert hi - lo < 3 * (rest.max() - rest.min())
