"""cosim.outputs: output paths checked (and made) before any work, one line when impossible."""
import pytest

from cosim.errors import InputError
from cosim.outputs import output_dir, output_file


def test_an_output_directory_is_made_with_its_parents(tmp_path):
    out = output_dir(tmp_path / "a" / "b")
    assert out.is_dir()
    assert output_dir(out) == out               # an existing directory is fine


def test_an_existing_file_is_no_output_directory(tmp_path):
    f = tmp_path / "report"
    f.write_text("x")
    with pytest.raises(InputError, match=r"report is an existing file; give a directory"):
        output_dir(f)
    with pytest.raises(InputError, match=r"cannot create the output directory .*/report/sub: .*report is a file"):
        output_dir(f / "sub")
    with pytest.raises(InputError, match="cannot create the output directory /proc/no/such"):
        output_dir("/proc/no/such")
    assert f.read_text() == "x"


def test_an_output_file_needs_a_writable_place(tmp_path):
    assert output_file(tmp_path / "new" / "x.mcap").parent.is_dir()
    with pytest.raises(InputError, match="is a directory; give a file name"):
        output_file(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(InputError, match=r"cannot write the log .*file/x.mcap: .*file is a file, not a directory"):
        output_file(blocker / "x.mcap", "log")
