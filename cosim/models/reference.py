"""The reference FMU (references/quattro_reference/): a run's desired trajectory, played from a table.

The project's master plays the reference as a table participant (cosim.simulation.reference_table).
An SSP has no tables, so ``cosim ssp export`` ships the table in this FMU, in
``resources/reference.txt`` (:func:`table_text` is its one writer); a built FMU that nobody gave a
table holds the leg directions of :data:`cosim.models.controller.START_POSE`, a resting reference.
Outputs are the row at or before the FMU's time (zero-order hold), as the table participant plays
it, so a run with this FMU in place of the table records the same values.
"""
from __future__ import annotations

import numpy as np

from cosim.kinematics import N_LEGS, inverse_kinematics, leg_directions
from cosim.models.controller import START_POSE
from cosim.models.variables import Block, ModelSpec

#: where the C model reads its table
TABLE_FILE = "reference.txt"


def _resting():
    """The resting reference at START_POSE: the position and its leg directions."""
    P0 = np.asarray(START_POSE)
    return P0, leg_directions(P0, inverse_kinematics(P0))


def _spec() -> ModelSpec:
    P0, u0 = _resting()
    blocks = (
        Block("time", "Float64", "independent", "continuous", "simulation time", unit="s"),
        Block("u_d", "Float64", "output", "discrete",
              "desired direction of leg {i}, {axis} component (unit vector, base frame)", u0, (N_LEGS, 3),
              initial="calculated"),
        Block("P_d", "Float64", "output", "discrete", "desired platform position, {axis} component", P0, (3,),
              unit="m", initial="calculated"),
    )
    return ModelSpec(
        identifier="quattro_reference", prefix="QRF", name="quattro_reference",
        description=("Desired leg directions and platform position of the Adept Quattro against time, played "
                     "from resources/reference.txt with zero-order hold; a quattro-cosim reference"),
        blocks=blocks, sources=("table.c",), source_dir="references/quattro_reference",
        # the table is read once and never changes; a saved state would only copy its pointers
        can_get_set_state=False, step_size=0.001)


SPEC: ModelSpec = _spec()


def table_text(times_ns, rows) -> str:
    """The table file: a time (integer ns) and the 15 outputs per line, each number written exactly."""
    times_ns, rows = np.asarray(times_ns), np.asarray(rows, dtype=float)
    n_out = sum(b.count for b in SPEC.blocks if b.causality == "output")
    if rows.shape != (len(times_ns), n_out):
        raise ValueError(f"a reference table has {n_out} columns, got shape {rows.shape}")
    names = [n for b in SPEC.blocks if b.causality == "output" for n in b.element_names()]
    lines = [f"# quattro-cosim reference table: time (ns), then {', '.join(names)} (SI units); zero-order hold"]
    lines += [" ".join([str(int(t))] + [repr(float(x)) for x in row]) for t, row in zip(times_ns, rows)]
    return "\n".join(lines) + "\n"


def resources() -> dict:
    P0, u0 = _resting()
    return {TABLE_FILE: table_text([0], np.concatenate([u0.reshape(-1), P0])[None, :]).encode()}
