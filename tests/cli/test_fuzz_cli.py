"""Fuzzing every CLI verb's arguments (system files aside): random and adversarial values give one line
and exit 2, or a result that is finite and in range; never a traceback, a warning or a hang.

Each verb runs in this process through cosim.cli.main, under a watchdog that turns a hang into a
failure (60 s per example: far beyond what any example needs, not a measure of speed). Verbs whose
valid arguments start long work (paper, sweep) are fuzzed with arguments that each make the command
invalid somewhere, so that what is checked is how they are refused.
"""
import contextlib
import io
import json
import math
import signal
import string
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cosim import ranges
from cosim.analysis.synthetic import write_synthetic_log
from cosim.cli import main
from tests.fuzz import assert_one_plain_line, budget, number_text

ROOT = Path(__file__).resolve().parents[2]
SIM1 = ROOT / "scenarios" / "sim1_legs13.toml"
WATCHDOG_S = 60


class Hung(BaseException):
    """An example ran past the watchdog."""


@contextlib.contextmanager
def watchdog(seconds: float):
    def expire(signum, frame):
        raise Hung(f"no answer after {seconds} s")
    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def invoke(argv):
    """(exit status, stdout, stderr) of ``cosim argv``; an escaping exception fails the test, as a traceback would."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings(), \
            watchdog(WATCHDOG_S):
        warnings.simplefilter("error", RuntimeWarning)      # numpy's overflow and invalid-value spew
        try:
            status = main([str(a) for a in argv])
        except SystemExit as exc:                           # argparse's usage errors
            status = exc.code
    return status, out.getvalue(), err.getvalue()


def bad_input(argv, status, err) -> None:
    assert status == 2, (argv, status, err)
    assert_one_plain_line(err)
    assert err.startswith("cosim") and "error:" in err and "Warning" not in err, (argv, err)


def finite_numbers(obj) -> list[float]:
    """Every number in a JSON value; JSON cannot hold NaN (print_json refuses it), so all are finite."""
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in finite_numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in finite_numbers(v)]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return []
    assert math.isfinite(obj)
    return [obj]


def outcome(argv, check_json=None, ok=(0,)):
    """Run ``argv``: a bad-input line, or (exit status in ``ok``) a JSON result that ``check_json`` accepts."""
    status, out, err = invoke(argv)
    if status == 2:
        bad_input(argv, status, err)
        return None
    assert status in ok, (argv, status, err)
    assert "Traceback" not in err and "Warning" not in err, (argv, err)
    if check_json is not None and "--json" in argv:
        result = json.loads(out)
        finite_numbers(result)
        check_json(result)
    return status


# -- strategies ------------------------------------------------------------------------------------
horizontal = number_text(-0.6, 0.6, ["0.1", "0", "-0.25", "0.04", "-0.3"])
height = number_text(-1.3, 0.3, ["-0.9", "-0.7", "-0.85", "-1.1"])
legs = st.one_of(st.sampled_from(["1,2", "1,3", "2,4", "1,2,3", "1,2,3,4", "3,1", "1", "1,1", "0,5", "", "a,b",
                                  "1.5,2", "1,2,3,4,5", "-1,2"]), st.text(max_size=6))
phi_deg = number_text(0.0, 12.0, ["0.01", "0.1", "5"])
safe_name = st.text(alphabet=string.ascii_letters + string.digits + "._- é", min_size=1, max_size=12)
flag = st.booleans()


def check_ik(r):
    q, u = np.array(r["q"]), np.array(r["u"])
    assert q.shape == (4,) and np.all(np.abs(q) <= math.pi)
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), 1.0, atol=1e-9)


def check_accuracy(r):
    assert r["max_error_m"] >= 0 and ranges.CONE_HALF_ANGLE.contains(r["phi_rad"])


def check_map(r):
    maps = [r["max_error_m"]] if "max_error_m" in r else [m["max_error_m"] for m in r["maps"]]
    assert all(v is None or v >= 0 for m in maps for row in m for v in row)
    assert r["z"] < 0 and ranges.CONE_HALF_ANGLE.contains(r["phi_rad"])


def check_predict(r):
    assert r["spectral_radius"] >= 0 and 0 < r["band"] < 1 and 0 <= r["stability_limit_period_s"] <= 10
    assert r["settling_time_s"] is None or r["settling_time_s"] >= 0       # None: infinite (unstable)
    assert r["stable"] == (r["spectral_radius"] < 1)


def check_run(r):
    assert len(r["final_position"]) == 3 and r["final_error_m"] >= 0 and r["sim_time_s"] > 0


def check_selection(r):
    assert ranges.CONE_HALF_ANGLE.contains(r["phi_rad"]) and ranges.GAIN.contains(r["lambda"]) and r["sets"]


# -- one test per verb -----------------------------------------------------------------------------
def kinematics_argv(data):
    verb = data.draw(st.sampled_from(["ik", "modes", "accuracy"]))
    argv = [verb, data.draw(horizontal), data.draw(horizontal), data.draw(height)]
    if verb != "ik":
        argv += ["--legs", data.draw(legs)]
    if verb == "accuracy" and data.draw(flag):
        argv += ["--phi-deg", data.draw(phi_deg)]
    return argv + (["--json"] if data.draw(flag) else [])


def check_kinematics(data):
    argv = kinematics_argv(data)
    outcome(argv, {"ik": check_ik, "modes": finite_numbers, "accuracy": check_accuracy}[argv[0]])


def check_accuracy_map(data, tmp):
    argv = ["accuracy-map", *(["--all"] if data.draw(flag) else ["--legs", data.draw(legs)]),
            "-o", tmp / data.draw(safe_name), "--json"]
    # a valid grid is kept small (a 2001 x 2001 map is a minute's work per leg set)
    argv += ["--grid", data.draw(st.one_of(st.integers(2, 7).map(str),
                                           st.sampled_from(["0", "1", "-3", "2002", "1e3", "2.5", "x", ""])))]
    for option, values in (("--z", height), ("--phi-deg", phi_deg), ("--extent", number_text(0, 2, ["0.5", "1"]))):
        if data.draw(flag):
            argv += [option, data.draw(values)]
    outcome(argv, check_map)


def check_predict_verb(data):
    argv = ["predict", "--period", data.draw(number_text(0, 0.5, ["0.01", "0.2", "1e-6"])), "--json"]
    for option, values in (("--lambda", number_text(0, 50, ["5", "0.001"])),
                           ("--latency", number_text(0, 0.01, ["0", "0.005"])),
                           ("--servo-time-constant", number_text(0, 0.05, ["0", "0.0044", "1e-7"])),
                           ("--band", number_text(0, 1, ["0.02", "0.5"]))):
        if data.draw(flag):
            argv += [option, data.draw(values)]
    outcome(argv, check_predict)


SCENARIO_OVERRIDES = {
    "lambda": number_text(0, 20, ["5", "50"]), "controller_period": st.sampled_from(["0.001", "0.002", "0.0005", "0.0012", "0",
                                                                         "1e300", "-1", "'x'"]),
    "latency": st.sampled_from(["0", "0.0005", "0.001", "-0.001", "nan", "1e9"]),
    "plant_timestep": st.sampled_from(["0.0005", "0.00025", "0.001", "1e-9", "0.1", "inf"]),
    "trajectory": st.sampled_from(["'line'", "'step'", "'spline'", "3"]),
    "trajectory_time": number_text(0, 0.05, ["0.01"]),
    "noise.kind": st.sampled_from(["'white'", "'constant'", "'pink'"]),
    "noise.angle_deg": number_text(0, 12, ["0.01", "1"]), "noise.seed": number_text(-5, 5, ["3"]),
    "tolerance": number_text(0, 2, ["1e-4"]), "sigma_threshold": number_text(0, 12, ["0.001"]),
    "fmi_version": st.sampled_from(["2", "3", "1", "'2'"]), "scene_rate": number_text(0, 2000, ["30"]), "engine": st.sampled_from(["'auto'", "'python'", "'compiled'", "'fast'"]),
    "legs": st.sampled_from(["[1,3]", "[1,2,3,4]", "[1]", "[5,6]", "'1,2'", "[]"]),
    "start": st.sampled_from(["[0.1,0.04,-0.93]", "[0,0,0.5]", "[1e308,0,-0.7]", "[0,0]", "'x'", "[nan,0,-0.9]"]),
    "goal": st.sampled_from(["[0,-0.25,-0.7]", "[0,0,-2]", "[0.0,-0.3,-0.85]"]),
}


def check_run_verb(data, tmp):
    keys = data.draw(st.lists(st.sampled_from(sorted(SCENARIO_OVERRIDES)), max_size=4, unique=True))
    argv = ["run", SIM1]
    for key in keys:
        argv += ["--set", f"{key}={data.draw(SCENARIO_OVERRIDES[key])}"]
    argv += ["--set", "duration=0.02", "--json"]        # last: a valid example is a short run
    argv += ["-o", tmp / f"{data.draw(safe_name)}.mcap"] if data.draw(flag) else ["--no-record"]
    if data.draw(flag):
        argv += ["--engine", data.draw(st.sampled_from(["auto", "python", "compiled", "fast"]))]
    outcome(argv, check_run, ok=(0, 1))


def check_select_legs(data):
    positions = st.one_of(st.sampled_from([("0.1", "0.04", "-0.93"), ("0", "-0.25", "-0.7"), ("0", "-0.3", "-0.85")]),
                          st.tuples(horizontal, horizontal, height))
    argv = ["select-legs", "--start", *data.draw(positions), "--goal", *data.draw(positions),
            "--sets", data.draw(legs), "--json"]
    if data.draw(flag):
        argv += ["--phi-deg", data.draw(phi_deg)]
    if data.draw(flag):
        argv += ["--trajectory", data.draw(st.sampled_from(["line", "step", "spline"])),
                 "--trajectory-time", data.draw(number_text(0, 1, ["0.5"]))]
    if data.draw(flag):
        argv += ["--lambda", data.draw(number_text(0, 20, ["5"]))]
    outcome(argv, check_selection, ok=(0, 1))


def check_analyze(data, tmp, log):
    kind = data.draw(st.sampled_from(["log", "bytes", "missing", "directory"]))
    target = log
    if kind == "bytes":
        target = tmp / f"{data.draw(safe_name)}.mcap"
        target.write_bytes(data.draw(st.binary(max_size=300)))
    elif kind == "missing":
        target = tmp / "no" / "such.mcap"
    elif kind == "directory":
        target = tmp
    argv = ["analyze", target, "--no-figures", "--json", "-o", tmp / "out" / data.draw(safe_name)]
    if data.draw(flag):
        argv += ["--phi-deg", data.draw(phi_deg)]
    outcome(argv, finite_numbers)


def check_plant_export(data, tmp):
    argv = ["plant", "export", "-o", data.draw(st.one_of(st.just("-"), safe_name.map(lambda n: tmp / f"{n}.xml"),
                                                        st.just(tmp / "taken" / "x.xml")))]
    if data.draw(flag):
        argv += ["--start", data.draw(horizontal), data.draw(horizontal), data.draw(height)]
    outcome(argv)


def check_fmu_verbs(data, tmp):
    path = tmp / f"{data.draw(safe_name)}.fmu"
    path.write_bytes(data.draw(st.binary(max_size=200)))
    target = data.draw(st.one_of(st.just(path), st.just(tmp), st.just("fmi2"), st.just("fmi4"), safe_name))
    argv = ["fmu", data.draw(st.sampled_from(["info", "validate"])), target]
    outcome(argv + (["--json"] if data.draw(flag) else []), ok=(0, 1))


def check_paper(data, tmp):
    # a valid --seeds starts the whole reproduction (minutes): every example has an invalid one
    seeds = data.draw(st.one_of(st.integers(max_value=0), st.integers(min_value=1001), number_text(1.5, 2.5)
                                .filter(lambda s: not s.strip().lstrip("+").isdigit())))
    out = data.draw(st.one_of(st.just(tmp / "paper"), st.just(tmp / "taken"), st.just("/proc/cosim/paper")))
    status, _, err = invoke(["paper", "--seeds", seeds, "-o", out, "--no-figures"])
    bad_input(["paper", seeds], status, err)


def check_sweep(data, tmp):
    # nothing listens on port 1 of this host: a sweep that validates stops at the scheduler, before it runs
    body = data.draw(st.one_of(
        st.binary(max_size=200),
        st.builds(lambda grid, fixed: (f'base = "{SIM1}"\n[set]\n{fixed}\n[grid]\n{grid}\n').encode(),
                  st.sampled_from(["lambda = [2.0, 5.0]", "controller_period = [0.001, 0.0012]", "legs = [1, 3]",
                                   "noise.seed = [1, 2]", "latency_fraction = [0.0, 1.5]", "lambda = []",
                                   "duration = [1e12]", "speed = [1]", "lambda = [1e9]"]),
                  st.sampled_from(["", "tolerance = 2e-4", "duration = 0.02", "noise.angle_deg = 1e6"]))))
    path = tmp / "sweep.toml"
    path.write_bytes(body)
    argv = ["sweep", path, "-o", tmp / "sweep_out" / data.draw(safe_name), "--json",
            "--scheduler", data.draw(st.one_of(st.just("tcp://127.0.0.1:1"), st.just("localhost"),
                                               st.text(alphabet=string.ascii_letters + ":/ ", max_size=12)))]
    if data.draw(flag):
        argv += ["--workers", data.draw(number_text(0, 4))]
    status, _, err = invoke(argv)
    bad_input(argv, status, err)


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz")
    (path / "taken").write_text("a file where a directory is wanted\n")
    return path


@pytest.fixture(scope="module")
def log(tmp):
    path = tmp / "run.mcap"
    write_synthetic_log(path, start=(0.1, 0.04, -0.93), goal=(0.0, -0.25, -0.7), legs=(1, 3), duration_s=0.2)
    return path


def _pair(check, quick, long, *fixtures):
    """The default fuzz test of ``check`` and its slow variant with the long budget."""
    fast_settings, slow_settings = budget(quick, long)

    def run(data, request):
        check(data, *[request.getfixturevalue(f) for f in fixtures])

    @fast_settings
    @given(data=st.data())
    def quick_test(request, data):
        run(data, request)

    @pytest.mark.slow
    @slow_settings
    @given(data=st.data())
    def long_test(request, data):
        run(data, request)
    return quick_test, long_test


test_fuzz_kinematics, test_fuzz_kinematics_long = _pair(check_kinematics, 50, 3000)
test_fuzz_accuracy_map, test_fuzz_accuracy_map_long = _pair(check_accuracy_map, 6, 300, "tmp")
test_fuzz_predict, test_fuzz_predict_long = _pair(check_predict_verb, 10, 300)
test_fuzz_run, test_fuzz_run_long = _pair(check_run_verb, 12, 300, "tmp")
test_fuzz_select_legs, test_fuzz_select_legs_long = _pair(check_select_legs, 6, 100)
test_fuzz_analyze, test_fuzz_analyze_long = _pair(check_analyze, 12, 500, "tmp", "log")
test_fuzz_plant_export, test_fuzz_plant_export_long = _pair(check_plant_export, 6, 200, "tmp")
test_fuzz_fmu_verbs, test_fuzz_fmu_verbs_long = _pair(check_fmu_verbs, 8, 300, "tmp")
test_fuzz_paper, test_fuzz_paper_long = _pair(check_paper, 8, 300, "tmp")
test_fuzz_sweep, test_fuzz_sweep_long = _pair(check_sweep, 8, 300, "tmp")
