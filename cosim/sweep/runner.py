"""Run the points of a sweep on Dask and collect one result row per point.

Each point is one task, :func:`run_point`, executed in a Dask worker process:
it builds the point's system with :func:`cosim.simulation.build`, runs it and
computes the step figures (:mod:`cosim.sweep.metrics`) from the plant's
signals at its physics rate, either

* without a log: from a small observer (:class:`PlantTrace`) that keeps the
  plant's physics-rate samples of ``P`` and ``qdot`` as they are exchanged
  (the rows the recorder takes), or
* with a log (``--logs``): from the MCAP file the run wrote, read back with
  :func:`cosim.analysis.rundata.load_run` (the same samples, float64 for
  float64, so the figures are identical).

A run that diverges, faults or raises is a result, not a failure of the sweep:
its row says why in ``stop_reason`` (``"diverged: ..."``, ``"fault: ..."``,
``"error: ..."``). A worker that dies (killed, out of memory) makes its point a
row with ``stop_reason = "error: worker lost: ..."``.

Clusters: an embedded :class:`distributed.LocalCluster` (one single-threaded
worker process per core, ``processes=True``) unless a scheduler address is
given, in which case the workers of that cluster run the points; they must be
able to import this same ``cosim`` (same machine, same environment).
"""
from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.errors import InputError, RunError
from cosim.master.execution import Observer
from cosim.sweep.metrics import BAND, step_figures

#: how long to wait for an external scheduler to answer, and for its first worker (s)
CONNECT_TIMEOUT_S = 20.0
#: how long the check of a scheduler address waits for an answer (s)
PROBE_TIMEOUT_S = 5.0

#: the figures a run contributes to its row, in table order (see cosim.sweep.results)
RUN_COLUMNS = ("converged", "settling_time_s", "final_error_m", "overshoot_m", "peak_qdot_rad_s",
               "stop_reason", "log")


class PlantTrace(Observer):
    """Keeps the plant's ``P`` (m) and ``qdot`` (rad/s) at every communication point of the plant.

    A block observer on the compiled engine (the rows the recorder takes), a
    live one on the Python engine. After the run: ``t`` (n,) s, ``P`` (n, 3) m,
    ``qdot`` (n, 4) rad/s, the initial instant included.

    ``columns`` (output names of the participant) keeps other outputs instead;
    ``t_ns`` (n,) and ``rows`` (n, len(columns)) are then the trace
    (``P`` and ``qdot`` are the default columns' slices).
    """

    #: the default columns: P[1..3], then qdot[1..4]
    COLUMNS = tuple(f"P[{j}]" for j in (1, 2, 3)) + tuple(f"qdot[{i}]" for i in range(1, 5))

    def __init__(self, participant: str = "plant", columns=COLUMNS):
        self.participant = participant
        self.columns = tuple(columns)
        self._times, self._rows = [], []

    def start(self, system, t_ns: int) -> None:
        self.system = system
        self._columns = np.array([system.signal(self.participant, name) for name in self.columns], dtype=np.intp)
        self._stride = system.slots[self.participant].stride

    def sample(self, t_ns: int, phase: int) -> None:
        if phase % self._stride == 0:
            self._times.append(np.array([t_ns], dtype=np.int64))
            self._rows.append(self.system.outputs[self._columns][None, :])

    def sample_block(self, t_ns, phases, rows) -> None:
        on = phases % self._stride == 0
        self._times.append(np.asarray(t_ns[on], dtype=np.int64))
        self._rows.append(rows[on][:, self._columns])

    @property
    def t_ns(self) -> np.ndarray:
        return np.concatenate(self._times) if self._times else np.empty(0, dtype=np.int64)

    @property
    def rows(self) -> np.ndarray:
        return np.concatenate(self._rows) if self._rows else np.empty((0, len(self.columns)))

    @property
    def t(self) -> np.ndarray:
        return self.t_ns * 1e-9

    @property
    def P(self) -> np.ndarray:
        return self.rows[:, :3]

    @property
    def qdot(self) -> np.ndarray:
        return self.rows[:, 3:]


def run_point(scenario, log_path: str | None = None, band: float = BAND) -> dict:
    """Run one point and return its figures (the ``RUN_COLUMNS`` and ``initial_error_m``).

    Parameters
    ----------
    scenario : cosim.scenario.Scenario
        The point's validated scenario.
    log_path : str, optional
        Write the run's MCAP log there and compute the figures from it.
    band : float
        Settling band, a fraction of the initial error.

    Returns
    -------
    dict
        converged (bool), settling_time_s, final_error_m, overshoot_m (m),
        peak_qdot_rad_s, initial_error_m, stop_reason (str), log (str, "" for
        none), sim_time_s, wall_s. Never raises for a failed run: an exception
        becomes ``stop_reason = "error: <type>: <message>"`` with NaN figures.
    """
    wall0 = time.perf_counter()
    try:
        return _run_point(scenario, log_path, band, wall0)
    except Exception as exc:     # a failed run is a result; the sweep goes on
        message = " ".join(str(exc).split()) or "no message"
        return failed_row(f"error: {type(exc).__name__}: {message}", log_path or "",
                          wall_s=time.perf_counter() - wall0)


def failed_row(stop_reason: str, log: str = "", wall_s: float = math.nan) -> dict:
    """The figures of a point that produced no signals."""
    return {"converged": False, "settling_time_s": math.nan, "final_error_m": math.nan, "overshoot_m": math.nan,
            "peak_qdot_rad_s": math.nan, "initial_error_m": math.nan, "stop_reason": stop_reason, "log": log,
            "sim_time_s": math.nan, "wall_s": wall_s}


def _run_point(s, log_path, band, wall0) -> dict:
    from cosim.simulation import run
    record = log_path is not None
    if record:
        Path(log_path).parent.mkdir(parents=True, exist_ok=True)
    trace = None if record else PlantTrace()
    summary = run(s, record=record, output=log_path, quiet=True, observers=[trace] if trace else [])
    if record:
        from cosim.analysis.rundata import load_run
        data = load_run(summary.log)
        t, P, qdot = data.plant.t, data.plant["P"], data.plant["qdot"]
    else:
        t, P, qdot = trace.t, trace.P, trace.qdot
    fig = step_figures(t, P, qdot, s.goal, band)
    return {"converged": summary.converged, "settling_time_s": fig.settling_time_s,
            "final_error_m": summary.final_error_m, "overshoot_m": fig.overshoot_m,
            "peak_qdot_rad_s": fig.peak_qdot_rad_s, "initial_error_m": fig.initial_error_m,
            "stop_reason": summary.stop_reason, "log": summary.log or "", "sim_time_s": summary.sim_time_s,
            "wall_s": time.perf_counter() - wall0}


# -- clusters -----------------------------------------------------------------------------

@dataclass
class ClusterInfo:
    """What the sweep ran on."""

    kind: str                 # "local" or "external"
    address: str
    workers: int
    startup_s: float          # cluster start (or connection) and worker warm-up (s)
    details: dict = field(default_factory=dict)


def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:     # not on Linux
        return max(1, os.cpu_count() or 1)


def _warm_up() -> dict:
    """Import what a run needs in a worker, so the first point does not pay for it; report the worker."""
    import cosim
    import cosim.simulation  # noqa: F401 - imports fmpy, the master
    return {"cosim": str(Path(cosim.__file__).resolve().parent), "pid": os.getpid()}


@contextlib.contextmanager
def _on_sigint(handler):
    """SIGINT handled by ``handler`` (a function or signal.SIG_IGN) while inside; in the main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


_ADDRESS_HELP = "give tcp://HOST:PORT of a running `dask scheduler`, e.g. tcp://127.0.0.1:8786"


def check_scheduler(address: str, timeout_s: float = PROBE_TIMEOUT_S) -> str:
    """The normalised address of a running Dask scheduler, or an InputError saying what is wrong.

    Checked before a :class:`distributed.Client` is made, because a Client
    that fails to connect blocks for twice its timeout when it is collected
    and prints an ignored TimeoutError: a malformed address, a host that does
    not resolve, a port where nothing listens or something that is not a
    Dask scheduler each give one line at once (within ``timeout_s``).
    """
    import asyncio
    import socket

    from distributed.comm import connect
    from distributed.comm.addressing import get_address_host_port, normalize_address
    if not isinstance(address, str) or not address.strip():
        raise InputError(f"the Dask scheduler address is empty; {_ADDRESS_HELP}")
    try:
        normalized = normalize_address(address.strip())
        host, port = get_address_host_port(normalized)
    except (ValueError, TypeError) as exc:
        raise InputError(f"{address!r} is not a Dask scheduler address ({' '.join(str(exc).split())}); "
                         f"{_ADDRESS_HELP}") from None
    if not host or not 0 < port < 65536:
        raise InputError(f"{address!r} is not a Dask scheduler address (host {host!r}, port {port}); {_ADDRESS_HELP}")
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            pass
    except socket.gaierror:
        raise InputError(f"cannot connect to the Dask scheduler at {normalized}: unknown host {host!r}") from None
    except ConnectionRefusedError:
        raise InputError(f"cannot connect to the Dask scheduler at {normalized}: nothing listens there; "
                         f"start one with: dask scheduler --port {port}") from None
    except OSError as exc:        # unreachable, timed out
        raise InputError(f"cannot connect to the Dask scheduler at {normalized}: "
                         f"{exc.strerror or 'no answer within ' + format(timeout_s, 'g') + ' s'}") from None

    async def identity():
        comm = await connect(normalized, timeout=timeout_s)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            comm.abort()
    try:     # in a private event loop, bounded as a whole: a server that is not Dask may never answer
        reply = asyncio.run(asyncio.wait_for(identity(), timeout_s))
    except Exception:
        reply = None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise InputError(f"{normalized} answers but is not a Dask scheduler; {_ADDRESS_HELP}")
    return normalized


@contextlib.contextmanager
def cluster(workers: int | None = None, scheduler: str | None = None, *, scheduler_checked: bool = False):
    """A Dask client: on an embedded LocalCluster, or connected to ``scheduler``.

    ``scheduler`` is probed first (:func:`check_scheduler`) unless ``scheduler_checked``
    says the caller did already and passes its normalised address.

    Yields (client, ClusterInfo). The embedded cluster has ``workers``
    single-threaded worker processes (default: one per core), no dashboard,
    and is closed on exit; an external cluster is only disconnected from.
    Every worker imports cosim before the first point (the warm-up, counted in
    ``startup_s``); a worker that cannot is an InputError.
    """
    import logging

    from distributed import Client, LocalCluster
    t0 = time.perf_counter()
    if scheduler is not None:
        if not scheduler_checked:
            scheduler = check_scheduler(scheduler)
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except Exception as exc:     # it went away since the check
            raise InputError(f"cannot connect to the Dask scheduler at {scheduler}: "
                             f"{' '.join(str(exc).split())}") from None
        local = None
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except (TimeoutError, OSError):
            client.close()
            raise InputError(f"the Dask scheduler at {scheduler} has no workers (waited "
                             f"{CONNECT_TIMEOUT_S:g} s); start some with: dask worker {scheduler} --nthreads 1") \
                from None
    else:
        n = default_workers() if workers is None else int(workers)
        if n < 1:
            raise InputError(f"--workers must be at least 1, got {n}")
        # the scheduler's HTTP server (dashboard, health) on a free port: 8787 may be another cluster's.
        # Dask's own logs are silenced: a failed run is a row of the table, a lost worker too, and the
        # shutdown can log a harmless heartbeat race as an error
        # the workers are started ignoring SIGINT (inherited through exec): a Ctrl-C at the terminal
        # reaches the whole process group, and only this process should act on it (a partial table)
        with _on_sigint(signal.SIG_IGN):
            local = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                                 silence_logs=logging.CRITICAL)
            client = Client(local, set_as_default=False)
            client.wait_for_workers(n)
    try:
        try:
            found = client.run(_warm_up)
        except Exception as exc:
            raise InputError(f"a Dask worker cannot import cosim ({type(exc).__name__}: {exc}); start the workers "
                             "from this project's environment (the venv with quattro-cosim installed)") from None
        info = ClusterInfo(kind="external" if local is None else "local", address=client.scheduler.address,
                           workers=len(found), startup_s=time.perf_counter() - t0,
                           details={"workers": found})
        yield client, info
    finally:
        client.close()
        if local is not None:
            local.close()


# -- running a sweep ------------------------------------------------------------------------

@dataclass
class SweepRun:
    """Figures of every point, in point order, and how the sweep ran."""

    figures: list[dict]       # run_point's dict per point, index = point index
    cluster: ClusterInfo
    run_s: float              # from the first submission to the last result (s)
    interrupted: bool = False  # Ctrl-C: the points not finished have the stop reason INTERRUPTED


def run_points(points, *, log_dir: Path | None = None, workers: int | None = None, scheduler: str | None = None,
               client=None, progress=None, band: float = BAND, scheduler_checked: bool = False) -> SweepRun:
    """Run every point of a sweep on Dask.

    Parameters
    ----------
    points : sequence of cosim.sweep.spec.SweepPoint
    log_dir : Path, optional
        Write each run's log there as ``point-NNNN.mcap`` (an absolute path is
        passed to the workers).
    workers, scheduler, scheduler_checked :
        The cluster (see :func:`cluster`); ignored when ``client`` is given.
    client : distributed.Client, optional
        Use this client's cluster as it is (tests, benchmarks).
    progress : callable(done, total), optional
        Called after each finished point.
    band : float
        Settling band (fraction of the initial error).
    """
    if client is not None:
        info = ClusterInfo(kind="given", address=client.scheduler.address,
                           workers=len(client.scheduler_info().get("workers", {})), startup_s=0.0)
        return _submit_all(client, info, points, log_dir, progress, band)
    with cluster(workers, scheduler, scheduler_checked=scheduler_checked) as (client, info):
        return _submit_all(client, info, points, log_dir, progress, band)


def log_name(index: int) -> str:
    return f"point-{index:04d}.mcap"


def _submit_all(client, info, points, log_dir, progress, band) -> SweepRun:
    from distributed import as_completed
    if log_dir is not None:
        log_dir = Path(log_dir).resolve()
        log_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    futures = {}
    token = f"{os.getpid()}-{time.time_ns()}"
    for p in points:
        log_path = str(log_dir / log_name(p.index)) if log_dir is not None else None
        # longest simulated runs first: a shorter tail when the runs differ in length
        future = client.submit(run_point, p.scenario, log_path, band, key=f"cosim-sweep-{token}-{p.index:05d}",
                               pure=False, priority=int(p.scenario.duration_ns // 1_000_000))
        futures[future] = (p.index, log_path)
    figures: dict[int, dict] = {}
    done = 0
    interrupted = False
    # Ctrl-C sets a flag read between waits: a KeyboardInterrupt raised inside Dask's client code can
    # leave its locks broken (measured: "cannot release un-acquired lock"), so none is let in there
    stop = threading.Event()
    with _on_sigint(lambda signum, frame: stop.set()):
        try:
            results = as_completed(list(futures), loop=client.loop)
            while not results.is_empty() and not stop.is_set():
                finished = results.next_batch(block=False)
                if not finished:
                    stop.wait(0.05)
                for future in finished:
                    index, log_path = futures[future]
                    try:
                        figures[index] = future.result()
                    except Exception as exc:  # the task itself failed: the worker died or could not unpickle
                        message = " ".join(str(exc).split()) or "no message"
                        figures[index] = failed_row(f"error: worker lost: {type(exc).__name__}: {message}",
                                                    log_path or "")
                    done += 1
                    if progress is not None:
                        progress(done, len(futures))
            interrupted = not results.is_empty()
        except KeyboardInterrupt:   # from a progress callback, or a second Ctrl-C outside the handler
            interrupted = True
        except BaseException:
            client.cancel(list(futures))
            raise
    if interrupted:
        # keep what finished: the caller writes a partial table, the rest marked as not run
        client.cancel(list(futures))
        for future, (index, log_path) in futures.items():
            figures.setdefault(index, failed_row(INTERRUPTED, log_path or ""))
    missing = [p.index for p in points if p.index not in figures]
    if missing:
        raise RunError(f"the Dask cluster returned no result for points {missing}")
    return SweepRun(figures=[figures[p.index] for p in points], cluster=info, run_s=time.perf_counter() - t0,
                    interrupted=interrupted)


#: the stop reason of the points a Ctrl-C left unrun
INTERRUPTED = "interrupted: not run"

