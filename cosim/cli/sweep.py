"""Verbs on the sampled-loop model and sweeps: ``cosim predict`` and ``cosim sweep``."""
from __future__ import annotations

import sys

from cosim.cli._common import add_json, finite_float, print_json, table, whole_type


def register(subparsers) -> None:
    _register_predict(subparsers)
    _register_sweep(subparsers)


def _register_predict(subparsers) -> None:
    p = subparsers.add_parser("predict", help="predict stability and settling of the sampled loop",
                              description="Linear model of the sampled visual-servo loop (python-control): "
                                          "zero-order hold at the period, the latency, and the plant's velocity "
                                          "servo. Prints stability, spectral radius, damping and settling time.")
    p.add_argument("--lambda", dest="lam", type=finite_float, default=5.0,
                   help="gain (1/s), 0.001 to 10000; default 5")
    p.add_argument("--period", type=finite_float, required=True, help="sample period (s), 1e-6 to 10")
    p.add_argument("--latency", type=finite_float, default=0.0, help="computation delay (s), 0 <= L < period")
    p.add_argument("--servo-time-constant", type=finite_float, default=None,
                   help="velocity-servo time constant (s), 0 (ideal drives) or 1e-6 to 10; default: the plant's "
                        "measured value")
    p.add_argument("--band", type=finite_float, default=0.02,
                   help="settling band as a fraction of the initial error, above 0 and below 1; default 0.02")
    add_json(p)
    p.set_defaults(handler=_predict)


def _predict(args) -> int:
    from cosim.ranges import PERIOD
    from cosim.sweep.model import predict, stability_limit
    p = predict(args.lam, args.period, args.latency, args.servo_time_constant, band=args.band)
    search_s = PERIOD.high                  # stability_limit searches up to the longest valid period
    limit = stability_limit(p.lam, p.latency_s / p.period_s, p.servo_time_constant_s, high_s=search_s)
    if args.json:
        print_json({**p.as_json(), "stability_limit_period_s": limit})
        return 0
    print(f"lambda {p.lam:g} 1/s, period {1e3 * p.period_s:g} ms, latency {1e3 * p.latency_s:g} ms, "
          f"servo time constant {1e3 * p.servo_time_constant_s:.3g} ms")
    print(f"stable            {'yes' if p.stable else 'no'} (spectral radius {p.spectral_radius:.5f})")
    print(f"damping ratio     {p.damping_ratio:.3f} (dominant pole)")
    settle = f"{p.settling_time_s:.3f} s" if p.stable else "never (unstable)"
    print(f"settling time     {settle} (to {100 * p.band:g} % of the initial error)")
    if p.stable:
        print(f"overshoot         {100 * p.overshoot:.1f} % of the initial error")
    bound = (f"stable at every period up to {search_s:g} s" if limit >= search_s
             else f"period < {1e3 * limit:.1f} ms")
    print(f"stability limit   {bound} at this latency fraction ({100 * p.latency_s / p.period_s:.0f} % of the period)")
    return 0


# -- cosim sweep ------------------------------------------------------------------------------

def _register_sweep(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="run a scenario over a grid of values on Dask, against the model",
                              description="Run a sweep file (a base scenario plus [grid] lists and/or [[points]] "
                                          "of scenario keys, see docs/sweeps.md) as parallel runs on Dask, and "
                                          "write one result table (results.csv), figures against the sample "
                                          "period with the model's prediction, and sweep.md. Runs that diverge "
                                          "or fail are rows of the table. Exit status 0 when every point ran "
                                          "(whatever its outcome), 2 on bad input.")
    p.add_argument("sweep", help="sweep file, e.g. scenarios/sweeps/period_latency.toml")
    p.add_argument("-o", "--output", metavar="DIR", help="output directory (default: sweeps/NAME)")
    p.add_argument("--workers", type=whole_type(1), default=None, metavar="N",
                   help="worker processes of the embedded Dask cluster (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="use a running Dask scheduler (tcp://host:port) and its workers instead")
    p.add_argument("--logs", action="store_true", help="record every run's MCAP log into DIR/logs/")
    add_json(p)
    p.set_defaults(handler=_sweep)


def _sweep(args) -> int:
    from cosim.errors import InputError
    from cosim.sweep import spec
    from cosim.sweep.run import default_output, run_sweep
    if args.scheduler is not None and args.workers is not None:
        raise InputError("--workers applies to the embedded cluster; with --scheduler the cluster's own "
                         "workers run the points")
    sweep = spec.load(args.sweep)
    outdir = args.output or default_output(sweep)
    bar = None
    if sys.stderr.isatty() and not args.json:
        from tqdm import tqdm
        bar = tqdm(total=len(sweep), unit="run", desc=f"sweep {sweep.name}", file=sys.stderr, leave=False)

    def progress(done, total):
        bar.update(done - bar.n)
    try:
        result = run_sweep(sweep, outdir, workers=args.workers, scheduler=args.scheduler, logs=args.logs,
                           progress=progress if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    status = 130 if result.interrupted else 0
    if result.interrupted:
        done = sum(1 for r in result.rows if r["stop_reason"] != "interrupted: not run")
        print(f"cosim sweep: interrupted after {done} of {len(result.rows)} runs; the table has them, "
              "the others are marked 'interrupted: not run'", file=sys.stderr)
    if args.json:
        print_json(result.as_json())
        return status
    print(_summary_table(sweep, result.rows))
    c = result.cluster
    print(f"{len(result.rows)} runs on {c.workers} worker(s): start-up {c.startup_s:.1f} s, "
          f"runs {result.run_s:.1f} s wall")
    for f in result.files:
        print(f"wrote {f}")
    return status


def _summary_table(sweep, rows) -> str:
    import math

    from cosim.sweep.report import _fmt_value, _outcome
    keys = list(sweep.keys) + (["latency"] if "latency_fraction" in sweep.keys else [])

    def num(x, scale=1.0, fmt="{:.3f}"):
        return "inf" if x == math.inf else ("-" if not math.isfinite(x) else fmt.format(scale * x))
    header = ["point", *keys, "model stable", "model settle (s)", "settle (s)", "final err (mm)", "outcome"]
    body = [[str(r["point"]), *[_fmt_value(k, r[k]) for k in keys],
             "yes" if r["predicted_stable"] else "no", num(r["predicted_settling_time_s"]),
             num(r["settling_time_s"]), num(r["final_error_m"], 1e3, "{:.4g}"), _outcome(r)] for r in rows]
    return table(body, header)
