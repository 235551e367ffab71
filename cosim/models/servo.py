"""The drives' speed of response, for the analyses and the sampled-loop model (cosim.sweep.model).

:data:`SERVO_TIME_CONSTANT_S` is the 63 % rise time of the joint rates after a
step of a consistent velocity command (qdot_cmd = J_inv tau_p, |tau_p| = 0.1 m/s
along x) at P = (0, 0, -0.85) m, with the plant FMU's default parameters. The
response is close to a first-order lag (overshoot 0.3 %); over the poses and
directions docs/plant.md lists it measures 2.5 to 4.7 ms. :func:`step_response`
measures it on the plant FMU (4.428 ms at the defaults);
tests/models/test_fidelity.py (test_rise_time_within_2_percent_of_before) holds
that measurement within 2 % of 4.43 ms.
"""
from __future__ import annotations

import math

import numpy as np

from cosim.errors import PlantError

#: servo time constant (s), see the module docstring
SERVO_TIME_CONSTANT_S = 0.0044


def step_response(parameters=None, start=(0.0, 0.0, -0.85), direction=(1.0, 0.0, 0.0), speed_mps: float = 0.1,
                  duration_s: float = 0.15, timestep_s: float | None = None, fmi_version: int = 2) -> dict:
    """Measure the drives' response to a step of a consistent velocity command, on the plant FMU.

    From rest at ``start`` (m), qdot_cmd steps at t = 0 to J_inv(start) tau_p with
    tau_p = speed_mps * direction / |direction| and is held. The response is the
    projection of the four measured joint rates on the command,
    s(t) = qdot(t) . qdot_cmd / |qdot_cmd|^2 (1 in steady state), at every physics step.

    Parameters
    ----------
    parameters : mapping, optional
        Plant FMU parameters by name (``servo_kv``, ``eq_solref[1]``, ...).
    timestep_s : float, optional
        The physics step (default: the FMU's).

    Returns
    -------
    dict with
        t63_s: time at which s first reaches 1 - 1/e (the servo time constant), s
        overshoot: max s - 1
        settling_s: last time |s - 1| > 2 %, s
        t (n,), s (n,): the sampled response
    """
    from cosim.kinematics import first_order
    from cosim.master.fmu import FMUParticipant
    from cosim.models import ensure_fmu
    from cosim.models.quattro_mjcf import PHYSICS

    h = float(timestep_s or PHYSICS["timestep"])
    params = {f"start[{j + 1}]": float(v) for j, v in enumerate(start)}
    params["timestep"] = h
    params.update(parameters or {})
    step_ns = int(round(h * 1e9))
    plant = FMUParticipant(ensure_fmu("quattro_mujoco", fmi_version, quiet=True), "plant", step_ns=step_ns,
                           parameters=params)
    try:
        plant.initialize(0)
        d = np.asarray(direction, dtype=float)
        qdot_cmd = first_order(np.asarray(start, dtype=float))[2] @ (speed_mps * d / np.linalg.norm(d))
        out = np.empty(len(plant.outputs))
        rates = [plant.port_index(f"qdot[{i}]") for i in range(1, 5)]
        n = int(round(duration_s / h))
        s = np.empty(n + 1)
        plant.get_outputs(out)
        s[0] = out[rates] @ qdot_cmd
        plant.set_inputs(qdot_cmd)
        for k in range(n):
            plant.do_step(k * step_ns, step_ns)
            plant.get_outputs(out)
            s[k + 1] = out[rates] @ qdot_cmd
    finally:
        plant.terminate()
    s /= qdot_cmd @ qdot_cmd
    t = np.arange(n + 1) * h
    level = 1.0 - math.exp(-1.0)
    k = int(np.argmax(s >= level))
    if s[k] < level:
        raise PlantError(f"the drive response did not reach {level:.3f} within {duration_s} s")
    t63 = t[k - 1] + (level - s[k - 1]) / (s[k] - s[k - 1]) * (t[k] - t[k - 1])
    outside = np.nonzero(np.abs(s - 1.0) > 0.02)[0]
    return {"t63_s": float(t63), "overshoot": float(s.max() - 1.0),
            "settling_s": float(t[outside[-1]]) if len(outside) else 0.0, "t": t, "s": s}
