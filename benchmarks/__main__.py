"""python -m benchmarks [--quick] [--json] [--only NAME ...]"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import sys
import time

# the camera benchmark renders headless: MuJoCo reads MUJOCO_GL when it is first imported (by any benchmark)
os.environ.setdefault("MUJOCO_GL", "egl")

MODULES = ["bench_plant", "bench_fidelity", "bench_fmu", "bench_cosim", "bench_live", "bench_kinematics",
           "bench_analysis", "bench_sweep", "bench_camera", "bench_recording"]


def machine() -> dict:
    info = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return info


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions and shorter runs")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--only", nargs="+", choices=[m[6:] for m in MODULES], help="run only these")
    args = parser.parse_args(argv)
    results = {"machine": machine(), "quick": args.quick, "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    for name in MODULES:
        if args.only and name[6:] not in args.only:
            continue
        mod = importlib.import_module(f"benchmarks.{name}")
        t0 = time.perf_counter()
        if not args.json:
            print(f"[{name}] running ...", file=sys.stderr, flush=True)
        figures = mod.run(quick=args.quick)
        results.update(figures)
        if not args.json:
            for k, v in figures.items():
                print(f"  {k:40s} {v:.6g}" if isinstance(v, float) else f"  {k:40s} {v}")
            print(f"  ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    if args.json:
        json.dump(results, sys.stdout, indent=1)
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
