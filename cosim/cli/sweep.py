"""Verbs on the sampled-loop model and sweeps: predict (and sweep, when it lands)."""
from __future__ import annotations

from cosim.cli._common import add_json, finite_float, positive_float, print_json


def register(subparsers) -> None:
    p = subparsers.add_parser("predict", help="predict stability and settling of the sampled loop",
                              description="Linear model of the sampled visual-servo loop (python-control): "
                                          "zero-order hold at the period, the latency, and the plant's velocity "
                                          "servo. Prints stability, spectral radius, damping and settling time.")
    p.add_argument("--lambda", dest="lam", type=positive_float, default=5.0, help="gain (1/s), default 5")
    p.add_argument("--period", type=positive_float, required=True, help="sample period (s)")
    p.add_argument("--latency", type=finite_float, default=0.0, help="computation delay (s), 0 <= L < period")
    p.add_argument("--servo-time-constant", type=finite_float, default=None,
                   help="velocity-servo time constant (s); default: the plant's measured value")
    p.add_argument("--band", type=positive_float, default=0.02, help="settling band (fraction), default 0.02")
    add_json(p)
    p.set_defaults(handler=_predict)


def _predict(args) -> int:
    from cosim.sweep.model import predict, stability_limit
    p = predict(args.lam, args.period, args.latency, args.servo_time_constant, band=args.band)
    limit = stability_limit(args.lam, args.latency / args.period, p.servo_time_constant_s)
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
    print(f"stability limit   period < {1e3 * limit:.1f} ms at this latency fraction "
          f"({100 * args.latency / args.period:.0f} % of the period)")
    return 0
