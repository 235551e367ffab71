"""Both FMUs run standalone in fmpy.simulate_fmu, driven by input signals."""
import numpy as np
import pytest
from fmpy import simulate_fmu

from cosim.control import control_law
from tests.fmu.harness import VARIABLES
from tests.fmu.conftest import pose_inputs

T = 1e-3
INPUTS = [v.name for v in VARIABLES if v.causality == "input"]
OUTPUTS = [v.name for v in VARIABLES if v.causality == "output"]


def signals(n: int) -> np.ndarray:
    """Inputs at t_j = j T, j = 0..n: the platform moving at 0.1 m/s along y, the goal fixed."""
    rows = np.zeros(n + 1, dtype=[("time", float)] + [(name, float) for name in INPUTS])
    rows["time"] = np.arange(n + 1) * T
    for j in range(n + 1):
        u, u_d, q = pose_inputs([0.1, 0.04 + 0.1 * j * T, -0.93], [0.0, -0.25, -0.7])
        for name, value in zip(INPUTS, np.concatenate([u.ravel(), u_d.ravel(), q])):
            rows[name][j] = value
    return rows


@pytest.mark.parametrize("legs", [(1, 3), (1, 2, 3, 4)])
def test_simulate_fmu_with_input_signals(fmus, version, legs):
    n = 40
    inputs = signals(n)
    observe = {f"observe[{i}]": i in legs for i in range(1, 5)}
    result = simulate_fmu(str(fmus[version]), start_time=0.0, stop_time=n * T, output_interval=T,
                          input=inputs, output=OUTPUTS, start_values=observe)
    assert len(result) == n + 1 and np.allclose(result["time"], inputs["time"])
    assert np.all(result["status"] == 0)
    # fmpy reads the outputs at t_j before it sets the inputs of t_j, so row j shows the sample of
    # t_{j-1} (row 0: the sample of t_0, taken when the outputs are read after initialization)
    for j in range(n + 1):
        row = inputs[max(j - 1, 0)]
        u = np.array([row[f"u[{i},{k}]"] for i in range(1, 5) for k in range(1, 4)]).reshape(4, 3)
        u_d = np.array([row[f"u_d[{i},{k}]"] for i in range(1, 5) for k in range(1, 4)]).reshape(4, 3)
        q = np.array([row[f"q[{i}]"] for i in range(1, 5)])
        ref = control_law(u, u_d, q, [i in legs for i in range(1, 5)])
        got = np.array([result[f"qdot_cmd[{i}]"][j] for i in range(1, 5)])
        # fmpy interpolates the inputs at t_j: equal to rounding, not bit for bit
        np.testing.assert_allclose(got, ref.qdot_cmd, rtol=1e-9, atol=0)
        assert result["sigma_min"][j] == pytest.approx(ref.sigma_min, rel=1e-9)
