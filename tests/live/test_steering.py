"""Steering from a viewer: a goal published on /goal moves the platform there, and the log says when and where.

The whole path runs: a `cosim run --live` process on the compiled engine, a
Foxglove client publishing as Foxglove's Publish panel does, the server in the
log writer's process, the reference table rewritten between steps. The last
test takes the network out to pin the semantics on both engines: a goal taken
in at t = 0 steps the reference at the next sample, bit for bit alike.
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from cosim import scenario, simulation
from cosim.live.server import GOAL_TOPIC
from cosim.live.session import LiveSession
from cosim.recording.reader import read_log
from tests.live.conftest import SIM1, serve

GOAL = [0.05, -0.2, -0.75]          # m, reachable, away from the scenario's goal (0, -0.25, -0.7)
UNREACHABLE = [0.7, 0.7, -0.3]      # inside the workspace box, out of every leg's reach
OUTSIDE = [0.0, 0.0, -2.0]          # below the run's limits


@pytest.fixture(scope="module")
def steered(tmp_path_factory):
    log = tmp_path_factory.mktemp("steer") / "steered.mcap"

    def act(client):
        assert client.wait_for(lambda: client.topics().get("/plant", 0) > 0, 60)
        client.get_parameters()
        client.subscribe_parameters(["controller.lambda"])
        client.publish(GOAL_TOPIC, {"position_m": UNREACHABLE})
        client.publish(GOAL_TOPIC, {"position_m": OUTSIDE})
        client.publish(GOAL_TOPIC, b"not json")
        client.publish("/elsewhere", {"position_m": GOAL})
        client.set_parameter("controller.lambda", -1.0)
        client.publish(GOAL_TOPIC, {"position_m": GOAL})
        client.set_parameter("controller.lambda", 8.0)

    served = serve(["run", SIM1, "--set", "duration=4", "-o", log, "--live", "--port", "0", "--pace", "2"],
                   on_client=act)
    return served, read_log(log)


def test_the_run_goes_on_to_the_end_and_reaches_the_published_goal(steered):
    served, log = steered
    assert served.returncode == 0, served.stderr
    assert "Traceback" not in served.stderr
    assert "stop reason     completed at t = 4.000 s" in served.stdout
    assert "compiled engine" in served.stdout
    assert "from the goal set last (converged)" in served.stdout
    P = log["plant"].group("P")[-1]
    assert np.linalg.norm(P - GOAL) < 1e-4


def test_the_log_says_when_and_where_as_an_event_and_as_reference_data(steered):
    _, log = steered
    accepted = [e for e in log.events if e.message.startswith("goal (0.050000, -0.200000, -0.750000) m from client")]
    assert len(accepted) == 1 and accepted[0].level == "info"
    t_from = int(re.search(r"\((\d+) ns\)", accepted[0].message).group(1))
    assert t_from > accepted[0].t_ns                       # the next sample after the goal was taken in
    assert t_from - accepted[0].t_ns <= 1_000_000           # the controller period
    ref = log["reference"]
    P_d = ref.group("P_d")
    before, after = ref.t_ns < t_from, ref.t_ns >= t_from
    assert np.all(P_d[before] == [0.0, -0.25, -0.7])
    assert np.all(P_d[after] == GOAL)
    # the reference's leg directions are the goal's, as a scenario with that goal has them
    assert np.array_equal(ref.group("u_d")[after][0], simulation.reference_row(GOAL)[:12])


def test_bad_goals_and_parameters_are_refused_with_an_event_and_the_run_goes_on(steered):
    served, log = steered
    refused = [e.message for e in log.events if e.level == "warning"]
    assert any("(0.700000, 0.700000, -0.300000) m" in m and "out of reach" in m for m in refused), refused
    assert any("(0.000000, 0.000000, -2.000000) m" in m and "outside the run's limits" in m for m in refused)
    assert any("not JSON" in m and '{"position_m": [0.0, -0.25, -0.7]}' in m for m in refused)
    assert any("topic /elsewhere is not one this run takes" in m for m in refused)
    assert any("controller.lambda = -1.0" in m and "must be positive" in m for m in refused)
    assert all(m.endswith("the run goes on") for m in refused)
    # the viewer was told too (status messages), and shown the gain in force
    statuses = [s["message"] for s in served.client.statuses]
    assert any("out of reach" in m for m in statuses)
    assert served.client.parameters.get("controller.lambda") == 8.0


def test_a_tuned_gain_is_recorded_and_used(steered):
    _, log = steered
    tuned = [e for e in log.events if e.message.startswith("controller.lambda = 8 1/s from client")]
    assert len(tuned) == 1


def _goal_at_start(engine, tmp_path):
    """A run on ``engine`` whose session's inbox holds a goal before the first step (the server bypassed)."""
    live = LiveSession(port=0)
    live._inbox_send.send(("message", GOAL_TOPIC, 7, b'{"position_m": [0.05, -0.2, -0.75]}'))
    s = scenario.load(SIM1, ["duration=0.3", f"engine='{engine}'"])
    summary = simulation.run(s, output=tmp_path / f"{engine}.mcap", quiet=True, live=live)
    return summary, read_log(tmp_path / f"{engine}.mcap")


def test_a_goal_steps_the_reference_at_the_next_sample_alike_on_both_engines(tmp_path):
    (cs, compiled), (ps, python) = _goal_at_start("compiled", tmp_path), _goal_at_start("python", tmp_path)
    assert (cs.engine, ps.engine) == ("compiled", "python")
    for log in (compiled, python):
        ref = log["reference"]
        assert ref.t_ns[0] == 0 and np.all(ref.group("P_d")[0] == [0.0, -0.25, -0.7])
        assert np.all(ref.group("P_d")[1:] == GOAL)        # from the sample at 1 ms on
        assert any("steps to it at t = 0.001000 s" in e.message for e in log.events)
    for name in ("plant", "controller", "reference", "measurement"):
        assert np.array_equal(compiled[name].values, python[name].values), name
    assert cs.steering == ps.steering == [{"t_ns": 0, "kind": "goal", "name": GOAL_TOPIC, "value": GOAL,
                                           "from_ns": 1_000_000}]


def test_a_goal_replaces_the_rest_of_a_line_trajectory(tmp_path):
    live = LiveSession(port=0)
    s = scenario.load(SIM1, ["duration=0.4", "trajectory='line'", "trajectory_time=0.3"])
    _, rows = simulation.reference_table(s)
    live._inbox_send.send(("message", GOAL_TOPIC, 3, b'{"position_m": [0.05, -0.2, -0.75]}'))
    simulation.run(s, output=tmp_path / "line.mcap", quiet=True, live=live)
    ref = read_log(tmp_path / "line.mcap")["reference"]
    P_d = ref.group("P_d")
    assert np.array_equal(P_d[0], rows[0, 12:])                   # the line's first row at t = 0, then
    assert np.all(P_d[ref.t_ns >= 1_000_000] == GOAL)           # the goal from the next sample: no more line
