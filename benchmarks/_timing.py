"""Repetition and summary helpers shared by the benchmark modules."""
from __future__ import annotations

import statistics
import time

import numpy as np


def repeat(fn, repetitions: int) -> list[float]:
    """Wall times (s) of ``repetitions`` calls of fn()."""
    out = []
    for _ in range(repetitions):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def summary(times: list[float], scale: float = 1.0) -> tuple[float, float]:
    """(median, spread) of times times scale; spread = (max - min) / 2."""
    values = [t * scale for t in times]
    return statistics.median(values), (max(values) - min(values)) / 2


def median_ratio(a, b) -> float:
    """Median of the ratios a[i] / b[i], pair by pair (times of the same repetition)."""
    return float(np.median([x / y for x, y in zip(a, b)]))


def interleaved(fns: dict, repetitions: int) -> dict[str, list[float]]:
    """Time several functions in alternation, so drift of the machine hits them alike."""
    out = {name: [] for name in fns}
    for _ in range(repetitions):
        for name, fn in fns.items():
            prepare = getattr(fn, "prepare", None)
            if prepare is not None:      # untimed set-up of this repetition
                prepare()
            t0 = time.perf_counter()
            fn()
            out[name].append(time.perf_counter() - t0)
    return out
