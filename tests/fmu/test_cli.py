"""cosim fmu build / info / validate."""
import json
import shutil
import zipfile

import pytest

from cosim.cli import main
from tests.fmu.harness import VARIABLES


def run(capsys, *argv):
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_info_lists_every_variable(fmus, capsys):
    status, out, err = run(capsys, "fmu", "info", "quattro_vs")
    assert status == 0 and not err
    for v in VARIABLES:
        assert v.name in out or v.causality == "independent"     # FMI 2 leaves time out
    assert "FMI 2.0" in out and "rad/s" in out


def test_info_json(fmus, capsys):
    status, out, _ = run(capsys, "fmu", "info", str(fmus[3]), "--json")
    assert status == 0
    described = json.loads(out)
    assert described["fmi_version"] == "3.0"
    by_name = {v["name"]: v for v in described["variables"]}
    assert by_name["status"]["type"] == "Int32" and by_name["observe[1]"]["start"] is True
    assert by_name["qdot_cmd[2]"]["unit"] == "rad/s" and by_name["l1"]["start"] == 0.38


def test_validate_the_project_fmus(fmus, capsys):
    status, out, _ = run(capsys, "fmu", "validate", "quattro_vs", "quattro_vs_fmi3")
    assert status == 0
    assert out.count(": ok") == 2


def test_validate_reports_problems(fmus, tmp_path, capsys):
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(fmus[2]) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":   # a unit nobody defines
                data = data.replace(b'unit="rad/s"', b'unit="furlong/fortnight"', 1)
            dst.writestr(item, data)
    status, out, _ = run(capsys, "fmu", "validate", str(broken), "--json")
    assert status == 1
    problems = json.loads(out)["problems"][str(broken)]
    assert any("furlong/fortnight" in p for p in problems)


@pytest.mark.parametrize("make_bad, words", [
    (lambda d: d / "missing.fmu", "no such file"),
    (lambda d: (d / "notes.fmu").write_text("not a zip") and d / "notes.fmu", "not a zip archive"),
    (lambda d: _empty_zip(d / "empty.fmu"), "no modelDescription.xml"),
], ids=["missing", "not-zip", "no-description"])
@pytest.mark.parametrize("verb", ["info", "validate"])
def test_bad_fmu_argument_is_one_line_exit_2(tmp_path, capsys, make_bad, words, verb):
    status, out, err = run(capsys, "fmu", verb, str(make_bad(tmp_path)))
    assert status == 2 and not out
    assert err.count("\n") == 1 and words in err


def _empty_zip(path):
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("readme.txt", "hello")
    return path


def test_build_rebuilds_an_fmu(fmus, capsys, tmp_path):
    before = fmus[3].stat().st_mtime_ns
    keep = shutil.copy2(fmus[3], tmp_path / "before.fmu")
    status, out, _ = run(capsys, "fmu", "build", "--model", "quattro_vs", "--fmi", "3", "--json")
    assert status == 0
    assert json.loads(out) == {"fmus": [str(fmus[3])]}
    assert fmus[3].stat().st_mtime_ns > before
    with zipfile.ZipFile(fmus[3]) as new, zipfile.ZipFile(keep) as old:
        assert sorted(new.namelist()) == sorted(old.namelist())
