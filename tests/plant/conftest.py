"""Helpers of the plant tests: outputs by port name, and a fixed-rate command loop."""
import numpy as np

from cosim.plant import OUTPUTS

#: the paper's Simulation 1 start (m)
PAPER_START = (0.1, 0.04, -0.93)
INDEX = {port.name: i for i, port in enumerate(OUTPUTS)}
Q, QDOT, TAU = (slice(INDEX[f"{name}[1]"], INDEX[f"{name}[4]"] + 1) for name in ("q", "qdot", "tau"))
P = slice(INDEX["P.x"], INDEX["P.z"] + 1)
QUAT = slice(INDEX["quat.w"], INDEX["quat.z"] + 1)
U = slice(INDEX["u[1,1]"], INDEX["u[4,3]"] + 1)
TILT, RESIDUAL = INDEX["tilt"], INDEX["residual"]


def outputs(plant) -> np.ndarray:
    out = np.empty(len(plant.outputs))
    plant.get_outputs(out)
    return out


def run(plant, seconds, command, command_period_s=0.001):
    """Drive ``plant`` for ``seconds``: every command period read the outputs, then set
    ``command(outputs) -> qdot_cmd`` and step. Returns the outputs at each command, (n, 33)."""
    plant.initialize(0)
    per_command = int(round(command_period_s / plant.params.timestep_s))
    rows, t_ns = [], 0
    for _ in range(int(round(seconds / command_period_s))):
        out = outputs(plant)
        rows.append(out)
        plant.set_inputs(np.asarray(command(out), dtype=float))
        for _ in range(per_command):
            plant.do_step(t_ns, plant.step_ns)
            t_ns += plant.step_ns
    rows.append(outputs(plant))
    return np.array(rows)
