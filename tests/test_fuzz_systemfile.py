"""Fuzzing the system-file reader: any file is a system that runs, or one InputError line, never a traceback.

Files are mostly a valid two-participant system (a table feeding the project's
measurement FMU) with some keys, values, connections or parameters changed,
so that the reader's later checks are reached; a system that loads is run for
a few milliseconds, and ends completed, diverged or faulted with its reason.
"""
import tempfile
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cosim import systemfile
from cosim.errors import InputError
from tests.fuzz import assert_one_plain_line, budget, numbers

_VALID = {
    "duration": "0.004",
    "connections": "['path.x -> camera.u_true[1,1]']",
    "participants.path": {"table": "{time = [0.0, 0.002], x = [1.0, 2.0]}", "step": "0.001"},
    "participants.camera": {"fmu": "'leg_directions'", "step": "0.001", "parameters": "{kind = 1, angle = 0.001}"},
}
_TOP_KEYS = ["duration", "master_step", "engine", "algorithm", "output", "connections", "colour", "limits"]
_PART_KEYS = ["table", "constant", "fmu", "step", "parameters", "gain"]

toml_value = st.one_of(
    numbers(-2.0, 2.0).map(lambda v: repr(float(v)).replace("nan", "nan").replace("inf", "inf")),
    st.sampled_from(["0.001", "0.0015", "0", "-1", "1e308", "nan", "inf", "'x'", "true", "[]", "{}", "[1, 2]",
                     "'auto'", "'python'", "'jacobi'", "'leg_directions'", "'quattro_vs_fmi3'", "'missing.fmu'",
                     "{x = 1.0}", "{time = [0.0], x = [nan]}", "{time = [0.0, 0.001], x = [1.0]}",
                     "{kind = 'white'}", "{angle = -1}", "{seed = 1.5}", "{'u_true[1,1]' = true}",
                     "{kind = 9}", "{nothing = 1}", "{'observe[1]' = 2}"]),
    st.text(max_size=10).map(lambda t: '"' + t.replace("\\", "").replace('"', "") + '"'),
)
connection = st.one_of(
    st.sampled_from(["path.x -> camera.u_true[1,1]", "path.x -> camera.u_true[1,1] as Int32",
                     "path.x -> camera.u_true[1,1] as Float64", "path.y -> camera.u_true[1,1]",
                     "path -> camera", "camera.u -> path.x", "path.x -> nobody.in", "camera.u[1,1] -> camera.u_true[1,2]",
                     "path.x camera.u_true", "path.x -> camera.u_true[1,1] as", "a.b -> c.d as Double"]),
    st.text(max_size=24))
connections = st.lists(connection, max_size=3).map(lambda cs: "[" + ", ".join(repr(c) for c in cs) + "]")


@st.composite
def system_files(draw):
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in _VALID.items()}
    for _ in range(draw(st.integers(0, 3))):
        target = draw(st.sampled_from(["top", "path", "camera"]))
        if target == "top":
            key = draw(st.sampled_from(_TOP_KEYS))
            data[key] = draw(connections) if key == "connections" else draw(toml_value)
        else:
            table = data[f"participants.{target}"]
            key = draw(st.sampled_from(_PART_KEYS))
            if draw(st.booleans()) and key in table:
                del table[key]
            else:
                table[key] = draw(toml_value)
    top = [f"{k} = {v}" for k, v in data.items() if not k.startswith("participants.") and k != "limits"]
    text = "\n".join(top) + "\n"
    if "limits" in data:
        text += f"[limits]\n'path.x' = {data['limits']}\n"
    for k, v in data.items():
        if k.startswith("participants."):
            text += f"[{k}]\n" + "".join(f"{kk} = {vv}\n" for kk, vv in v.items())
    return text


def check(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "system.toml"
        path.write_text(text)
        try:
            summary = systemfile.run(path, record=False)
        except InputError as exc:
            assert_one_plain_line(str(exc))
            return
    assert summary.stop_reason == "completed" or summary.faulted, summary.stop_reason
    assert_one_plain_line(summary.stop_reason)


QUICK, LONG = budget(40, 1000)


def test_the_valid_base_runs():
    check("\n".join(f"{k} = {v}" for k, v in _VALID.items() if not k.startswith("participants.")) + "\n"
          + "".join(f"[{k}]\n" + "".join(f"{kk} = {vv}\n" for kk, vv in v.items())
                    for k, v in _VALID.items() if k.startswith("participants.")))


@QUICK
@given(system_files())
def test_fuzz_system_files(text):
    check(text)


@pytest.mark.slow
@LONG
@given(system_files())
def test_fuzz_system_files_long(text):
    check(text)
