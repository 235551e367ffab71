"""Synthetic run logs, written through the real master and recorder.

A synthetic run replaces the MuJoCo plant and the controller FMU by tables
(:class:`cosim.master.sources.TableSource`) that play a trajectory computed
from the kinematics, so that the analyses can be tested and benchmarked on
logs whose answer is known, without MuJoCo or an FMU:

* the platform approaches a chosen final position exponentially along a
  straight line, P(t) = final + (start - final) exp(-t / tau);
* the plant's q, u come from the inverse kinematics of P(t) (eq. 4, 10),
  qdot = J_inv Pdot (eq. 9), the torques are a smooth made-up load;
* the measurement is the normalised u at the controller period;
* the reference is the real one (:func:`cosim.simulation.reference_table` of
  the scenario), with the real port list;
* the controller outputs e_i = u_i x u_di (eq. 15) for the observed legs,
  their norms, tau_p = Pdot, qdot_cmd = qdot and the smallest singular value
  of the stacked N^T.

The participants have the names, ports and rates of a real run, and the log
carries the "scenario" metadata that :func:`cosim.simulation.build` writes.
The final position may be the goal or any other point, e.g. the other
assembly mode of the hidden robot of legs {1,2}.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.analysis.rundata import hold
from cosim.errors import PlantError
from cosim.kinematics import (DEFAULT_GEOMETRY, error_matrices, first_order, interaction_matrices,
                              inverse_kinematics, leg_directions, leg_index, stack)
from cosim.master import Execution, Port, System, ports
from cosim.master.sources import TableSource

#: the plant FMU's output ports that a log's /plant channel holds (cosim.models.plant; tests/analysis compare)
PLANT_PORTS: tuple[Port, ...] = (
    ports("q", "rad", 4, "motor angle q_i (eq. 2)")
    + ports("qdot", "rad/s", 4, "motor rate")
    + ports("tau", "N.m", 4, "drive torque applied to motor i")
    + ports("P", "m", 3, "controlled point P, base frame")
    + ports("quat", "", 4, "platform orientation relative to its initial one")
    + (Port("tilt", "rad", "rotation angle of the platform from its initial orientation"),)
    + ports("u", "", (4, 3), "leg direction u_i (eq. 10), base frame")
    + (Port("residual", "m", "largest loop-closure constraint violation"),)
    + ports("drive_rate", "rad/s", 4, "rate drive i followed")
    + ports("drive_offset", "rad", 4, "reference angle of drive i minus its start angle")
)
#: the controller FMU's outputs (cosim.models.controller)
CONTROLLER_PORTS: tuple[Port, ...] = (
    ports("qdot_cmd", "rad/s", 4, "commanded velocity of actuator i (eq. 18)")
    + ports("e", "", (4, 3), "error of leg i (eq. 15)")
    + ports("e_norm", "", 4, "norm of the error of leg i")
    + ports("tau_p", "m/s", 3, "Cartesian command (eq. 17)")
    + (Port("sigma_min", "1/m", "smallest singular value of the stacked N^T"),
       Port("status", "", "0 ok", "Int32"))          # all zero: the same bits as an int64 0 in its slot
)
#: the measurement FMU's outputs (cosim.models.directions)
MEASUREMENT_PORTS: tuple[Port, ...] = (ports("u", "", (4, 3), "measured unit leg direction")
                                       + ports("angle_error", "rad", 4, "angle of the measurement error"))


@dataclass(frozen=True)
class SyntheticRun:
    """What was written, and the answers an analysis should find.

    Attributes
    ----------
    path : Path
    scenario : cosim.scenario.Scenario
    final : ndarray, shape (3,)
        Position the platform approaches (m).
    tau_s : float
        Time constant of the approach (s).
    plant_step_s : float
    crossing_s : float or None
        Analytic time after which |P - goal| stays below the scenario
        tolerance (None unless ``final`` is the goal).
    """

    path: Path
    scenario: object
    final: np.ndarray
    tau_s: float
    plant_step_s: float
    crossing_s: float | None


class _FailingTable(TableSource):
    """A table that fails like a plant would, at a given time."""

    def __init__(self, *args, fail_at_ns: int | None = None, **kw):
        super().__init__(*args, **kw)
        self.fail_at_ns = fail_at_ns

    def do_step(self, t_ns: int, dt_ns: int) -> None:
        if self.fail_at_ns is not None and t_ns >= self.fail_at_ns:
            raise PlantError(f"synthetic plant failure at t = {t_ns * 1e-9:.4f} s")
        super().do_step(t_ns, dt_ns)


def _kinematics(P, Pdot, geometry):
    """q (n, 4), u (n, 4, 3) and qdot = J_inv Pdot (n, 4) along positions P (n, 3) moving at Pdot."""
    q = inverse_kinematics(P, geometry)
    u = leg_directions(P, q, geometry)
    _, _, J_inv = first_order(q=q, u=u, geometry=geometry)
    return q, u, np.einsum("nij,nj->ni", J_inv, Pdot)


def write_synthetic_log(path, *, start=(0.1, 0.04, -0.93), goal=(0.0, -0.25, -0.7), legs=(1, 3),
                        final=None, duration_s: float = 2.0, tau_s: float = 0.2, tolerance: float = 1e-4,
                        plant_step_s: float = 0.0005, controller_period_s: float = 0.001,
                        trajectory: str = "step", noise_angle_deg: float = 0.0, fail_at_s: float | None = None,
                        flush_every_s: float = 1.0, geometry=DEFAULT_GEOMETRY) -> SyntheticRun:
    """Record a synthetic run to ``path`` (see the module docstring).

    Parameters
    ----------
    path : path-like
        The MCAP file to write.
    start, goal : sequence of 3 floats
        Scenario start and goal (m).
    legs : sequence of int
        Observed legs (1-based).
    final : sequence of 3 floats, optional
        Where the platform goes (m); default the goal.
    duration_s, tau_s : float
        Length of the run and time constant of the approach (s).
    tolerance : float
        Scenario tolerance (m).
    plant_step_s, controller_period_s : float
        Rates of the plant and of the other participants (s).
    trajectory : str
        Scenario trajectory ("step" or "line"); only the reference follows it.
    noise_angle_deg : float
        Written to the scenario as noise.angle_deg (noise.kind "white" if > 0);
        the synthetic measurement itself is noise-free.
    fail_at_s : float, optional
        Make the plant fail at this time (a fault: an error event, the run stops).
    flush_every_s : float
        Recorder chunk flush interval (s): small values give many chunks.

    Returns
    -------
    SyntheticRun
    """
    from cosim.recording.recorder import Recorder
    from cosim.scenario import from_mapping
    from cosim.simulation import REFERENCE_PORTS, reference_table

    s = from_mapping({"start": list(start), "goal": list(goal), "legs": list(legs), "duration": duration_s,
                      "tolerance": tolerance, "plant_timestep": plant_step_s,
                      "controller_period": controller_period_s, "trajectory": trajectory,
                      "noise": {"kind": "white" if noise_angle_deg > 0 else "none",
                                "angle_deg": noise_angle_deg}},
                     name=Path(path).stem)
    P0 = np.asarray(start, dtype=float)
    goal_a = np.asarray(goal, dtype=float)
    Pf = goal_a if final is None else np.asarray(final, dtype=float)

    def trajectory_at(t_s):
        decay = np.exp(-t_s / tau_s)[:, None]
        return Pf + (P0 - Pf) * decay, -(P0 - Pf) * decay / tau_s

    ref_times, ref_rows = reference_table(s)

    n_plant = s.duration_ns // s.plant_step_ns + 1
    t_plant = np.arange(n_plant, dtype=np.int64) * s.plant_step_ns
    P, Pdot = trajectory_at(t_plant * 1e-9)
    q, u, qdot = _kinematics(P, Pdot, geometry)
    tau = 10.0 * np.cos(q) + 0.5 * qdot                     # a made-up smooth load (N m)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n_plant, 1))
    plant_rows = np.concatenate([q, qdot, tau, P, quat, np.zeros((n_plant, 1)), u.reshape(n_plant, 12),
                                 np.full((n_plant, 1), 1e-9), qdot, q - q[:1]], axis=1)

    n_ctrl = s.duration_ns // s.period_ns + 1
    t_ctrl = np.arange(n_ctrl, dtype=np.int64) * s.period_ns
    Pc, Pcdot = trajectory_at(t_ctrl * 1e-9)
    u_d = hold(ref_times, ref_rows[:, :12], t_ctrl).reshape(n_ctrl, 4, 3)
    qc, uc, qcdot = _kinematics(Pc, Pcdot, geometry)
    idx = leg_index(s.legs)
    e = np.zeros_like(uc)
    e[:, idx] = np.cross(uc[:, idx], u_d[:, idx])
    NT = stack(error_matrices(u_d, interaction_matrices(q=qc, u=uc, geometry=geometry)), s.legs)
    sigma = np.linalg.svd(NT, compute_uv=False)[:, -1]
    ctrl_rows = np.concatenate([qcdot, e.reshape(n_ctrl, 12), np.linalg.norm(e, axis=-1), Pcdot,
                                sigma[:, None], np.zeros((n_ctrl, 1))], axis=1)
    meas_rows = np.concatenate([(uc / np.linalg.norm(uc, axis=-1, keepdims=True)).reshape(n_ctrl, 12),
                                np.zeros((n_ctrl, 4))], axis=1)

    fail_ns = None if fail_at_s is None else int(round(fail_at_s * 1e9))
    participants = [
        _FailingTable("plant", PLANT_PORTS, t_plant, plant_rows, step_ns=s.plant_step_ns, fail_at_ns=fail_ns),
        TableSource("measurement", MEASUREMENT_PORTS, t_ctrl, meas_rows, step_ns=s.period_ns),
        TableSource("reference", REFERENCE_PORTS, ref_times, ref_rows, step_ns=s.period_ns),
        TableSource("controller", CONTROLLER_PORTS, t_ctrl, ctrl_rows, step_ns=s.controller_step_ns),
    ]
    recorder = Recorder(path, metadata={"scenario": s.as_dict()}, flush_every_s=flush_every_s)
    Execution(System(participants), [recorder]).run(s.duration_ns, handle_sigint=False)

    crossing = None
    if np.array_equal(Pf, goal_a):
        # |P - goal| = |P0 - goal| e^(-t/tau)
        d0 = float(np.linalg.norm(P0 - goal_a))
        crossing = tau_s * math.log(d0 / tolerance) if d0 >= tolerance else 0.0
    return SyntheticRun(path=Path(path), scenario=s, final=Pf, tau_s=tau_s, plant_step_s=plant_step_s,
                        crossing_s=crossing)
