"""Another master runs the whole loop: Simulation 1 with the three FMI 2.0 FMUs in libcosim (PyPI libcosimpy),
wired by name from the FMUs' own model descriptions, nothing of the project's master in the loop.

libcosim's fixed-step algorithm is Jacobi (every simulator steps, then values are transferred), so a
direct-feedthrough participant's output reaches its target one communication step later than on the
project's Gauss-Seidel master (docs/cosimulation.md). Run with the same coupling (a scenario's
``algorithm = "jacobi"``), the two masters end within 1e-9 m of each other. With the project's
default coupling both settle on the same equilibrium, the goal for legs {1,3} and the hidden robot's
other mode for {1,2}; {1,2} converges slowly near its Type 2 singularity, so after Simulation 1's 4 s
the two extra milliseconds of loop delay still show, by 8e-9 m.
"""
import numpy as np
import pytest
from fmpy import read_model_description

from cosim import scenario, simulation
from cosim.kinematics import leg_directions
from cosim.models import ensure_fmu
from tests.models.conftest import ROOT

libcosim = pytest.importorskip("libcosimpy.CosimExecution", reason="libcosimpy (libcosim) is not installed")


def _run_in_libcosim(legs, start, goal, duration_s):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    fmus = {name: ensure_fmu(model, 2, quiet=True)
            for name, model in (("plant", "quattro_mujoco"), ("measurement", "leg_directions"),
                                ("controller", "quattro_vs"))}
    # value references by name, read from each FMU's modelDescription.xml as any tool would
    vr = {name: {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}
          for name, path in fmus.items()}
    ex = CosimExecution.from_step_size(step_size=1_000_000)           # 1 ms for all three
    idx = {name: ex.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name=name))
           for name, path in fmus.items()}
    for j in range(3):
        ex.real_initial_value(idx["plant"], vr["plant"][f"start[{j + 1}]"], float(start[j]))
    u_d = leg_directions(np.array(goal))
    for i in range(1, 5):
        for k in range(1, 4):
            ex.real_initial_value(idx["controller"], vr["controller"][f"u_d[{i},{k}]"], float(u_d[i - 1, k - 1]))
            ex.connect_real_variables(idx["plant"], vr["plant"][f"u[{i},{k}]"],
                                      idx["measurement"], vr["measurement"][f"u_true[{i},{k}]"])
            ex.connect_real_variables(idx["measurement"], vr["measurement"][f"u[{i},{k}]"],
                                      idx["controller"], vr["controller"][f"u[{i},{k}]"])
        ex.boolean_initial_value(idx["controller"], vr["controller"][f"observe[{i}]"], i in legs)
        ex.connect_real_variables(idx["plant"], vr["plant"][f"q[{i}]"], idx["controller"], vr["controller"][f"q[{i}]"])
        ex.connect_real_variables(idx["controller"], vr["controller"][f"qdot_cmd[{i}]"],
                                  idx["plant"], vr["plant"][f"qdot_cmd[{i}]"])
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    assert ex.simulate_until(target_time=int(round(duration_s * 1e9)))
    return np.array(observer.last_real_values(idx["plant"], [vr["plant"][f"P[{j}]"] for j in (1, 2, 3)]))


@pytest.mark.parametrize("legs", ["13", "12"])
def test_libcosim_ends_simulation_1_where_cosim_run_ends(legs):
    s = scenario.load(ROOT / "scenarios" / f"sim1_legs{legs}.toml")
    theirs = _run_in_libcosim(s.legs, s.start, s.goal, s.duration)
    same_coupling = np.array(simulation.run(s.with_values(algorithm="jacobi"), record=False, quiet=True)
                             .final_position)
    assert np.linalg.norm(theirs - same_coupling) < 1e-9, (theirs, same_coupling)
    ours = np.array(simulation.run(s, record=False, quiet=True).final_position)
    assert np.linalg.norm(theirs - ours) < (1e-9 if legs == "13" else 2e-8), (theirs, ours)
