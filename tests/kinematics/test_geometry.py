import numpy as np
import pytest

from cosim.errors import InputError
from cosim.kinematics import ALL_LEG_SETS, DEFAULT_GEOMETRY, Geometry, format_legs, parse_legs


def test_paper_defaults_and_frames():
    g = DEFAULT_GEOMETRY
    assert (g.l1, g.l2, g.r_A, g.r_C) == (0.380, 0.825, 0.296, 0.102)
    np.testing.assert_allclose(g.theta, np.array([-3, -1, 1, 3]) * np.pi / 4)
    # y_i = z x x_i, right-handed leg frames
    np.testing.assert_allclose(np.cross([0, 0, 1], g.e), g.y, atol=1e-15)
    np.testing.assert_allclose(g.A[0], 0.296 * np.array([-1, -1, 0]) / np.sqrt(2))


def test_eleven_leg_sets():
    assert len(ALL_LEG_SETS) == 11
    assert ALL_LEG_SETS[0] == (1, 2) and ALL_LEG_SETS[-1] == (1, 2, 3, 4)
    assert format_legs((1, 3)) == "{1,3}"


@pytest.mark.parametrize("text, legs", [("1,3", (1, 3)), ("3,1", (1, 3)), ("1, 2, 3, 4", (1, 2, 3, 4)),
                                        ([2, 4], (2, 4))])
def test_parse_legs(text, legs):
    assert parse_legs(text) == legs


@pytest.mark.parametrize("bad, word", [("1", "1 leg"), ("1,5", "unknown leg 5"), ("1,1", "repeats"),
                                       ("0,2", "unknown leg 0"), ("a,b", "not a comma"),
                                       ("1,2,3,4,4", "repeats"), ([1.5, 2], "whole")])
def test_bad_leg_sets_name_the_problem(bad, word):
    with pytest.raises(InputError, match=word):
        parse_legs(bad)


def test_geometry_rejects_unknown_and_nonpositive():
    with pytest.raises(InputError, match="unknown parameter"):
        DEFAULT_GEOMETRY.replace(l3=1.0)
    with pytest.raises(InputError, match="l1 must be a positive"):
        Geometry(l1=-0.1)
    assert DEFAULT_GEOMETRY.replace(l1=0.4).l1 == 0.4
