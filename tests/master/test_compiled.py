"""The compiled engine against the Python loop: the same exchange, signal by signal, on the real system."""
from pathlib import Path

import numpy as np
import pytest

from cosim import scenario, simulation
from cosim.errors import InputError
from cosim.master import Execution, System
from cosim.master.execution import Observer, StopRun
from cosim.master.compiled import unsupported
from cosim.recording.reader import read_log
from tests.master.fakes import Gain, Integrator

ROOT = Path(__file__).resolve().parents[2]
SIM1 = ROOT / "scenarios" / "sim1_legs13.toml"


def _pair(tmp_path, overrides):
    """The same scenario on both engines: (summaries, logs) keyed by engine."""
    summaries, logs = {}, {}
    for engine in ("python", "compiled"):
        s = scenario.load(SIM1, list(overrides) + [f"engine='{engine}'"])
        path = tmp_path / f"{engine}.mcap"
        summaries[engine] = simulation.run(s, output=path, quiet=True)
        logs[engine] = read_log(path)
    assert summaries["python"].engine == "python" and summaries["compiled"].engine == "compiled"
    return summaries, logs


def _assert_same_signals(a, b):
    """Same channels, same sample times, values equal to rounding (the two engines sum in different orders)."""
    assert sorted(a.signals) == sorted(b.signals)
    for name, sa in a.signals.items():
        sb = b.signals[name]
        assert np.array_equal(sa.t_ns, sb.t_ns), name
        scale = 1.0 + np.abs(sa.values).max(axis=0)
        worst = float((np.abs(sa.values - sb.values) / scale).max())
        assert worst < 1e-9, f"/{name} differs by {worst:.3g} (relative)"


@pytest.mark.parametrize("overrides", [
    [],
    ["noise.kind='white'", "noise.angle_deg=0.5", "noise.seed=4"],
    ["noise.kind='constant'", "noise.angle_deg=0.5", "noise.seed=4"],
    ["latency=0.0005", "trajectory='line'", "trajectory_time=0.2"],   # two phases per period
    ["fmi_version=3"],
], ids=["plain", "white-noise", "constant-noise", "latency-line", "fmi3"])
def test_both_engines_record_the_same_run(tmp_path, overrides):
    summaries, logs = _pair(tmp_path, ["duration=0.3"] + overrides)
    py, c = summaries["python"], summaries["compiled"]
    assert py.stop_reason == c.stop_reason == "completed"
    assert np.allclose(py.final_position, c.final_position, rtol=0, atol=1e-12)
    _assert_same_signals(logs["python"], logs["compiled"])
    # the white errors are the same draws: the measured directions differ from the true ones alike
    events = [[e.message for e in log.events if not e.message.startswith("engine:")] for log in logs.values()]
    assert events[0] == events[1]


@pytest.mark.parametrize("overrides, reason", [
    # soft loop closures: the divergence monitor (every 10 ms, on blocks of rows) stops the run
    (["plant.eq_solref=[0.05, 1.0]"], "diverged: loop-closure"),
    # lambda = 3000 1/s on a 0.4 m step: the plant FMU's drive reference leaves the workspace at a re-sync
    (["lambda=3000"], "fault: plant: doStep failed"),
], ids=["monitor", "plant-resync"])
def test_a_failing_run_stops_both_engines_at_the_same_instant_with_the_same_log(tmp_path, overrides, reason):
    summaries, logs = _pair(tmp_path, ["duration=0.5"] + overrides)
    py, c = summaries["python"], summaries["compiled"]
    assert py.faulted and c.faulted and c.stop_reason.startswith(reason)
    assert py.stop_reason == c.stop_reason and py.sim_time_s == c.sim_time_s > 0
    if "doStep" in reason:
        assert "the drive reference left the workspace" in c.stop_reason
    _assert_same_signals(logs["python"], logs["compiled"])


def test_an_fmu_error_mid_run_on_the_compiled_engine(tmp_path):
    """NaN desired directions from 0.2 s (no manipulator, so the kernel runs): the FMU refuses them."""
    results = {}
    for engine in ("python", "compiled"):
        s = scenario.load(SIM1, ["duration=0.5", "trajectory='line'", "trajectory_time=0.4",
                                 f"engine='{engine}'"])
        system, observers, manipulators, path = simulation.build(s, output=tmp_path / f"{engine}.mcap",
                                                                 quiet=True)
        ref = system.by_name["reference"]
        ref.values[ref.times_ns >= 200_000_000] = np.nan
        ex = Execution(system, observers, manipulators, engine=engine)
        r = ex.run(s.duration_ns)
        assert ex.engine == engine
        results[engine] = (r, read_log(path))
    (rp, lp), (rc, lc) = results["python"], results["compiled"]
    assert rc.faulted and rc.stop_reason.startswith("fault: controller") and "t = 0.200000 s" in rc.stop_reason
    assert (rp.stop_reason, rp.t_end_ns) == (rc.stop_reason, rc.t_end_ns)
    assert lc.metadata["result"]["stop_reason"] == rc.stop_reason
    assert any(e.level == "error" and "controller" in e.message for e in lc.events)
    _assert_same_signals(lp, lc)


def test_the_python_engine_runs_when_the_system_needs_it(tmp_path, monkeypatch):
    # a fault injector alters signals: Python engine, and the run says why
    s = scenario.load(SIM1, ["duration=0.05", "fault.target='controller'", "fault.input='u[1,1]'",
                             "fault.time=1.0"])
    summary = simulation.run(s, record=False, quiet=True)
    assert summary.engine == "python" and "manipulators" in summary.engine_note
    # participants without a compiled form
    fakes = System([Integrator(), Gain()], ["plant.x -> controller.x", "controller.u -> plant.u"])
    assert "no compiled form" in unsupported(fakes, [], [])
    with pytest.raises(InputError, match="compiled engine cannot run this system"):
        Execution(fakes, engine="compiled").run(10_000_000)
    ex = Execution(fakes)
    assert ex.run(10_000_000).engine == "python" and ex.engine_note
    # the kernel cannot be built here: auto falls back and says so
    import cosim.native
    from cosim.native import NativeUnavailable

    def refuse(quiet=True):
        raise NativeUnavailable("no C compiler (test)")
    monkeypatch.setattr(cosim.native, "load", refuse)
    summary = simulation.run(scenario.load(SIM1, ["duration=0.05"]), record=False, quiet=True)
    assert summary.engine == "python" and summary.engine_note == "no C compiler (test)"


def test_a_subclass_that_overrides_a_hot_method_is_not_bypassed():
    from cosim.master.sources import TableSource

    class Counting(TableSource):
        def do_step(self, t_ns, dt_ns):
            super().do_step(t_ns, dt_ns)

    table = Counting("ref", Integrator().outputs, [0], [[1.0]], step_ns=1_000_000)
    system = System([table])
    assert "overrides do_step" in unsupported(system, [], [])
    assert unsupported(System([TableSource("ref", Integrator().outputs, [0], [[1.0]], step_ns=1_000_000)]),
                       [], []) is None


def test_unconnected_inputs_keep_their_start_values_in_the_kernel():
    """The kernel gathers connected inputs only; the others keep the buffer's initial values."""
    from cosim.master.fmu import FMUParticipant
    from cosim.master.participant import ports
    from cosim.master.sources import TableSource
    from cosim.models import ensure_fmu

    out = ports("u", "1", (1, 3))
    src = TableSource("src", out, [0, 2_000_000], [[3.0, 0.0, 4.0], [0.0, 2.0, 0.0]], step_ns=1_000_000)
    results = []
    for engine in ("python", "compiled"):
        meas = FMUParticipant(ensure_fmu("leg_directions", 2, quiet=True), "measurement", step_ns=1_000_000)
        system = System([src, meas], ["src.u[1,1] -> measurement.u_true[1,1]",
                                      "src.u[1,3] -> measurement.u_true[1,3]"])
        system.slots["measurement"].in_buffer[1] = 1.0      # u_true[1,2] is not connected
        rows = []

        class Rows(Observer):

            def sample_block(self, t_ns, phases, block):
                rows.extend(block.copy())
        ex = Execution(system, [Rows()], engine=engine)
        if engine == "python":     # the Python loop calls sample() at every step
            Rows.sample = lambda self, t, phase: rows.append(system.outputs.copy())
        ex.run(4_000_000)
        assert ex.engine == engine
        results.append(np.array(rows))
    assert np.array_equal(results[0], results[1])
    np.testing.assert_allclose(results[1][0, 3:6], np.array([3.0, 1.0, 4.0]) / np.sqrt(26))
    np.testing.assert_allclose(results[1][-1, 3:6], [0.0, 1.0, 0.0])


class _Rows(Observer):
    """Every exchange as a row, on either engine."""

    def start(self, system, t_ns):
        self.system, self.t, self.rows = system, [], []

    def sample(self, t_ns, phase):
        self.t.append(t_ns)
        self.rows.append(self.system.outputs.copy())

    def sample_block(self, t_ns, phases, block):
        self.t.extend(int(t) for t in t_ns)
        self.rows.extend(block.copy())


def _engines(make, duration_ns, engines=("python", "compiled")):
    out = {}
    for engine in engines:
        system = make()
        rows = _Rows()
        ex = Execution(system, [rows], engine=engine)
        out[engine] = (ex.run(duration_ns), np.array(rows.t), np.array(rows.rows), system, ex)
    return out


def test_an_error_in_pass_3_is_not_observed_on_either_engine():
    """An FMU without feedthrough takes its inputs in pass 3; one that refuses them stops both engines alike."""
    import ctypes

    from cosim.models import ensure_fmu
    from cosim.master.fmu import FMUParticipant
    from cosim.master.participant import Port
    from cosim.master.sources import TableSource

    proto = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p)

    class Picky(FMUParticipant):
        """fmi2SetReal returns fmi2Error for a NaN, as a strict FMU would."""

        def _bind_calls(self):
            super()._bind_calls()
            real = proto(ctypes.cast(self._fmu.dll.fmi2SetReal, ctypes.c_void_p).value)

            def set_real(instance, vr, n, values):
                status = real(instance, vr, n, values)
                v = ctypes.cast(values, ctypes.POINTER(ctypes.c_double))
                return 3 if any(v[i] != v[i] for i in range(n)) else status
            self._picky = proto(set_real)
            self._set_f64 = self._groups["input"][0].fn = self._picky

        def compiled(self):
            form = super().compiled()
            inputs = form.keep[0]           # the input groups' table: one Float64 group
            inputs[0].fn = ctypes.cast(self._picky, ctypes.c_void_p).value
            return form

    def make():
        fmu = Picky(ensure_fmu("quattro_vs", 2, quiet=True), "controller", step_ns=1_000_000)
        fmu.feedthrough = False
        names = [p.name for p in fmu.inputs]
        values = np.zeros((2, len(names)))
        values[:, [i for i, n in enumerate(names) if n.startswith("u") and n.endswith(",3]")]] = 1.0
        values[1] = np.nan
        ref = TableSource("ref", [Port(n, "") for n in names], [0, 5_000_000], values, step_ns=1_000_000)
        return System([ref, fmu], [f"ref.{n} -> controller.{n}" for n in names])
    out = _engines(make, 20_000_000)
    (rp, tp, Rp, _, _), (rc, tc, Rc, _, _) = out["python"], out["compiled"]
    assert rc.faulted and "fmi2SetReal" in rc.stop_reason and "t = 0.005000 s" in rc.stop_reason
    assert (rp.stop_reason, rp.t_end_ns, rp.steps) == (rc.stop_reason, rc.t_end_ns, rc.steps)
    assert tc[-1] == 4_000_000 and np.array_equal(tp, tc) and np.array_equal(Rp, Rc)


def test_steps_and_time_agree_when_the_next_exchange_fails(tmp_path):
    """A failure in passes 1-2 counts the steps before it, on both engines."""
    s = scenario.load(SIM1, ["duration=0.5", "trajectory='line'", "trajectory_time=0.4"])

    def make():
        system = simulation.build(s, record=False, quiet=True)[0]
        ref = system.by_name["reference"]
        ref.values[ref.times_ns >= 123_000_000] = np.nan
        return system
    out = _engines(make, s.duration_ns)
    (rp, tp, Rp, _, _), (rc, tc, Rc, _, _) = out["python"], out["compiled"]
    assert rc.faulted and (rp.steps, rp.t_end_ns, rp.stop_reason) == (rc.steps, rc.t_end_ns, rc.stop_reason)
    assert rc.t_end_ns == 123_000_000 and np.array_equal(tp, tc)
    assert np.allclose(Rp, Rc, rtol=1e-9, atol=1e-9, equal_nan=True)


def test_the_monitor_checks_the_same_exchanges_on_both_engines():
    """A monitor that records its failures instead of stopping: live on one engine, on blocks on the other,
    the same exchanges fail."""
    from cosim.master.monitor import Bound, DivergenceMonitor

    class WarnOnly(DivergenceMonitor):
        def _check(self, t_ns, rows):
            for t, row in zip(t_ns, rows):
                try:
                    super()._check(np.array([t]), row[None, :])
                except StopRun:
                    self.warned.append(int(t))

    runs = {}
    s = scenario.load(SIM1, ["duration=2.5", "noise.kind='white'", "noise.angle_deg=0.5", "noise.seed=4"])
    for engine in ("python", "compiled"):
        system, observers, manipulators, _ = simulation.build(s, record=False, quiet=True)
        monitor = WarnOnly([Bound("plant", "P[3]", -1.0, -0.88, "below z = -0.88 m")], every_ns=10_000_000)
        monitor.warned = []
        rows = _Rows()
        ex = Execution(system, [monitor, rows], manipulators, engine=engine)
        r = ex.run(s.duration_ns)
        assert ex.engine == engine and r.completed
        runs[engine] = (monitor.warned, np.array(rows.t), np.array(rows.rows))
    (wp, tp, Rp), (wc, tc, Rc) = runs["python"], runs["compiled"]
    assert len(wp) > 200 and wp == wc and all(t % 10_000_000 == 0 for t in wp)
    assert np.array_equal(tp, tc) and np.allclose(Rp, Rc, rtol=1e-9, atol=1e-9)
