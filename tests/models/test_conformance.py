"""Every FMU of the project, both FMI versions, checked by other people's tools: fmpy's validator and
fmutool -check (PyPI fmu-manipulation-toolbox), and run alone by fmpy's simulate_fmu."""
import shutil
import subprocess
import sys
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from cosim.models import MODELS, ensure_fmu

FMUS = [(name, v) for name in MODELS for v in (2, 3)]


@pytest.mark.parametrize("name, version", FMUS, ids=[f"{n}-fmi{v}" for n, v in FMUS])
def test_fmpy_validates_it(name, version):
    assert validate_fmu(str(ensure_fmu(name, version, quiet=True))) == []


def _fmutool() -> str:
    found = shutil.which("fmutool", path=str(Path(sys.executable).parent))
    if found is None:
        pytest.skip("fmutool (PyPI fmu-manipulation-toolbox) is not installed: pip install -e '.[test]'")
    return found


@pytest.mark.parametrize("name, version", FMUS, ids=[f"{n}-fmi{v}" for n, v in FMUS])
def test_fmutool_finds_it_compliant(name, version):
    out = subprocess.run([_fmutool(), "-input", str(ensure_fmu(name, version, quiet=True)), "-check"],
                         capture_output=True, text=True, timeout=120)
    text = out.stdout + out.stderr
    assert f"This FMU seems to be compliant with FMI-{version}.0" in text, text
    assert f"No semantic error against the FMI-{version} standard" in text, text
    assert "ERROR" not in text.replace("logStatusError", ""), text


@pytest.mark.parametrize("name, version", FMUS, ids=[f"{n}-fmi{v}" for n, v in FMUS])
def test_fmpy_simulates_it_alone(name, version):
    result = fmpy.simulate_fmu(str(ensure_fmu(name, version, quiet=True)), stop_time=0.02, step_size=0.001,
                                 output_interval=0.001)
    assert len(result) == 21 and result["time"][-1] == pytest.approx(0.02)
