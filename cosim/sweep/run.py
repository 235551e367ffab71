"""A whole sweep: validate, run on Dask, write the table, the figures and the report.

``DIR`` (default ``sweeps/<name>/``) receives:

=========================  ============================================================
``results.csv``            one row per point, sorted by point (cosim.sweep.results)
``sweep.md``               prediction and simulation side by side (cosim.sweep.report)
``settling_time.png``      settling time against the period, model dashed (cosim.sweep.plots)
``final_error.png``        final error against the period, model stability limits
``prediction.csv``         the model's curves drawn on the figures
``stability_limits.csv``   the model's stability limits drawn on the figures
``logs/point-NNNN.mcap``   each run's log, with ``logs=True`` (``--logs``)
=========================  ============================================================
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cosim.sweep import plots, report, results
from cosim.sweep.metrics import BAND
from cosim.sweep.runner import ClusterInfo, check_scheduler, run_points


@dataclass
class SweepResult:
    """What a sweep wrote and found."""

    table_path: Path
    rows: list[dict]
    files: list[Path] = field(default_factory=list)
    cluster: ClusterInfo | None = None
    run_s: float = 0.0
    interrupted: bool = False      # Ctrl-C: a partial table, unrun points marked "interrupted: not run"

    def as_json(self) -> dict:
        return {"table": str(self.table_path), "rows": self.rows, "interrupted": self.interrupted}


def default_output(sweep) -> Path:
    return Path("sweeps") / sweep.name


def run_sweep(sweep, outdir=None, *, workers: int | None = None, scheduler: str | None = None,
              logs: bool = False, client=None, progress=None, figures: bool = True, band: float = BAND) -> SweepResult:
    """Run a validated sweep (cosim.sweep.spec) and write its results into ``outdir``.

    Parameters
    ----------
    sweep : cosim.sweep.spec.Sweep
    outdir : path, optional
        Default ``sweeps/<sweep name>``; made (or refused with an InputError) before anything runs.
    workers : int, optional
        Worker processes of the embedded LocalCluster (default: one per core).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``) to use instead.
    logs : bool
        Write every run's MCAP log into ``outdir/logs/``.
    client : distributed.Client, optional
        Run on this client's cluster (overrides workers and scheduler).
    progress : callable(done, total), optional
    figures : bool
        Draw the figures and write sweep.md (the table is always written).

    A Ctrl-C (KeyboardInterrupt) while the points run cancels the rest and
    still writes the table and the report, with the unrun points' stop reason
    ``interrupted: not run``; ``interrupted`` is then set in the result.
    """
    from cosim.outputs import output_dir
    if scheduler is not None and client is None:
        scheduler = check_scheduler(scheduler)   # a wrong address is one line before anything is built or written
    outdir = output_dir(outdir if outdir is not None else default_output(sweep))
    _ensure_fmus(sweep)
    run = run_points(sweep.points, log_dir=outdir / "logs" if logs else None, workers=workers, scheduler=scheduler,
                     client=client, progress=progress, band=band, scheduler_checked=scheduler is not None)
    table = results.rows(sweep, run.figures, table_dir=outdir)
    table_path = results.write_table(outdir / results.TABLE_NAME, results.columns(sweep), table)
    files = [table_path]
    if figures:
        files += write_report(sweep, table, outdir, cluster=run.cluster, run_s=run.run_s)
    return SweepResult(table_path=table_path, rows=table, files=files, cluster=run.cluster, run_s=run.run_s,
                       interrupted=run.interrupted)


def write_report(sweep, table, outdir: Path, *, cluster=None, run_s=None) -> list[Path]:
    """The figures, their data and sweep.md; returns the files written."""
    outdir = Path(outdir)
    note = plots.can_plot(sweep)
    drawn = plots.plot_sweep(sweep, table, outdir) if note is None else []
    md = report.report_markdown(sweep, table, files=drawn, cluster=cluster, run_s=run_s,
                                limits=plots.stability_limits(sweep), plot_note=note)
    path = outdir / "sweep.md"
    path.write_text(md)
    return drawn + [path]


def _ensure_fmus(sweep) -> None:
    """Build the project's FMUs and the compiled engine once, here, rather than racing in every worker."""
    from cosim.models import ensure_fmu
    from cosim.native import available
    for version in sorted({p.scenario.fmi_version for p in sweep.points if not p.scenario.controller_fmu}):
        ensure_fmu("quattro_vs", version, quiet=True)
    for version in sorted({p.scenario.fmi_version for p in sweep.points if p.scenario.camera is not None}):
        ensure_fmu("leg_camera", version, quiet=True)
    if any(p.scenario.engine != "python" for p in sweep.points):
        available()     # a local cluster's workers then load it from the cache; a failure is theirs to report
