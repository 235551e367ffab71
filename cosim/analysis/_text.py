"""Number formatting for what people read: millimetres, without a "-0.000"."""
from __future__ import annotations


def mm(x: float) -> str:
    """Metres as millimetres with three decimals."""
    v = 1e3 * float(x)
    return f"{0.0 if abs(v) < 5e-4 else v:.3f}"


def point_mm(P) -> str:
    """A position (m) as "(x, y, z) mm"."""
    return "(" + ", ".join(mm(c) for c in P) + ") mm"
