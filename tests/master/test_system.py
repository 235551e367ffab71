import numpy as np
import pytest

from cosim.errors import WiringError
from cosim.master import Connection, Execution, System
from tests.master.fakes import Gain, Integrator


def loop(plant_step=1_000_000, ctrl_step=1_000_000, k=5.0):
    plant, ctrl = Integrator(step_ns=plant_step), Gain(step_ns=ctrl_step, k=k)
    system = System([plant, ctrl], ["plant.x -> controller.x", "controller.u -> plant.u"])
    return system, plant, ctrl


def test_gauss_seidel_coupling_is_the_exact_sampled_loop():
    # zero-latency sampled loop: x[k+1] = (1 - h k) x[k]; the plant applies the command of the same instant
    system, plant, _ = loop()
    result = Execution(system).run(100_000_000)
    assert result.completed and result.steps == 100
    np.testing.assert_allclose(plant.x, (1 - 1e-3 * 5.0) ** 100, rtol=1e-12)
    # the command the plant integrated over [t, t + h) was computed from x(t)
    t0, u0 = plant.seen[0]
    assert t0 == 0 and u0 == -5.0


def test_multirate_holds_the_slow_output():
    system, plant, _ = loop(plant_step=500_000, ctrl_step=1_000_000)
    assert system.master_step_ns == 500_000 and system.hyperperiod == 2
    Execution(system).run(2_000_000)
    us = [u for _, u in plant.seen]
    assert us[0] == us[1] and us[2] == us[3] and us[0] != us[2]
    # exact: two half steps with the held command per controller period
    np.testing.assert_allclose(plant.x, (1 - 1e-3 * 5.0) ** 2, rtol=1e-12)


def test_order_does_not_depend_on_listing_order():
    plant, ctrl = Integrator(), Gain()
    a = System([ctrl, plant], ["plant.x -> controller.x", "controller.u -> plant.u"])
    Execution(a).run(10_000_000)
    np.testing.assert_allclose(plant.x, (1 - 5e-3) ** 10, rtol=1e-12)


def test_unknown_names_list_the_valid_ones():
    plant, ctrl = Integrator(), Gain()
    with pytest.raises(WiringError, match=r"plant has no output 'y'; valid: x"):
        System([plant, ctrl], ["plant.y -> controller.x"])
    with pytest.raises(WiringError, match=r"no participant 'robot'; valid: controller, plant"):
        System([plant, ctrl], ["robot.x -> controller.x"])
    with pytest.raises(WiringError, match="not of the form"):
        Connection.parse("plant.x controller.x")


def test_rates_must_be_integer_multiples_of_the_master_step():
    with pytest.raises(WiringError, match="not an integer multiple"):
        System([Integrator(step_ns=1_500_000), Gain(step_ns=1_000_000)], [], master_step_ns=1_000_000)
    with pytest.raises(WiringError, match="positive integer"):
        System([Integrator(step_ns=0)])
    # the default master step is the gcd
    assert System([Integrator(step_ns=1_500_000), Gain(step_ns=1_000_000)]).master_step_ns == 500_000


def test_two_sources_for_one_input_and_duplicate_names():
    a, b = Integrator("a"), Integrator("b")
    with pytest.raises(WiringError, match="two sources"):
        System([a, b, Gain()], ["a.x -> controller.x", "b.x -> controller.x"])
    with pytest.raises(WiringError, match="unique"):
        System([Integrator(), Integrator()])


def test_algebraic_loop_is_rejected():
    g1, g2 = Gain("g1"), Gain("g2")
    with pytest.raises(WiringError, match="algebraic loop"):
        System([g1, g2], ["g1.u -> g2.x", "g2.u -> g1.x"])


def test_fault_stops_the_run_and_says_why():
    plant, ctrl = Integrator(), Gain(fail_at_ns=5_000_000)
    system = System([plant, ctrl], ["plant.x -> controller.x", "controller.u -> plant.u"])
    result = Execution(system).run(20_000_000)
    assert result.faulted and not result.completed
    assert "failed on purpose at 5000000 ns" in result.stop_reason


@pytest.mark.parametrize("duration_ns, checked", [(25_000_000, [0, 10_000_000, 20_000_000]),
                                                  (30_000_000, [0, 10_000_000, 20_000_000, 30_000_000])])
def test_the_python_engine_calls_the_monitor_only_at_its_checks(duration_ns, checked):
    """The loop's stride calls the divergence monitor every every_ns (and at the last exchange,
    checked only when due), not at every master step."""
    from cosim.master.monitor import DivergenceMonitor

    class Counting(DivergenceMonitor):
        def sample(self, t_ns, phase):
            self.called.append(t_ns)
            super().sample(t_ns, phase)

        def _check(self, t_ns, rows):
            self.checked += [int(t) for t in t_ns]
            super()._check(t_ns, rows)

    system, _, _ = loop()
    monitor = Counting(every_ns=10_000_000)
    monitor.called, monitor.checked = [], []
    result = Execution(system, [monitor], engine="python").run(duration_ns)
    assert result.completed
    assert monitor.called == [0, 10_000_000, 20_000_000, duration_ns]
    assert monitor.checked == checked
