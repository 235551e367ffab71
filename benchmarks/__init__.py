"""Benchmarks: speed, memory and scaling against the physical limit (the bare plant).

Run ``python -m benchmarks [--quick] [--json] [--only NAME ...]``. Each module
``bench_*.py`` exposes ``run(quick: bool) -> dict`` of figures; timings are
medians of repetitions with their spread, and ratios are measured side by side
in the same process because absolute times on a shared machine drift.
"""
