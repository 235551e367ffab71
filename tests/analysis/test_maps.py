"""`cosim accuracy-map`: shape, orientation and masking of the eq. 21 map."""
import json

import numpy as np
import pytest

from cosim.analysis.maps import accuracy_map, reach_extent
from cosim.cli import main
from cosim.errors import InputError
from cosim.kinematics import ALL_LEG_SETS, lowest_reach_z, max_position_error, reach_margin, reachable

PHI = np.radians(0.01)


def test_json_rows_are_y_columns_are_x_and_unreachable_is_null(tmp_path, capsys):
    assert main(["accuracy-map", "--legs", "1,2", "--z", "-0.85", "--grid", "21", "-o", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    x, y, m = np.array(out["x"]), np.array(out["y"]), out["max_error_m"]
    assert len(m) == len(y) == 21 and all(len(row) == len(x) for row in m)
    X, Y = np.meshgrid(x, y)
    inside = np.all(reach_margin(np.stack([X, Y, np.full_like(X, -0.85)], -1)) > 1e-9, axis=-1)
    assert inside.any() and (~inside).any()
    assert np.array_equal(np.array([[v is not None for v in row] for row in m]), inside)
    # orientation: an off-diagonal reachable point
    iy, ix = next((i, j) for i, j in zip(*np.nonzero(inside)) if abs(x[j] - y[i]) > 0.1)
    assert m[iy][ix] == pytest.approx(float(max_position_error([x[ix], y[iy], -0.85], (1, 2), PHI)), rel=1e-12)
    for ext in ("png", "npz", "csv"):
        assert (tmp_path / f"accuracy_map_legs12_z-850mm.{ext}").exists()


def test_default_extent_holds_the_whole_reachable_plane():
    half = reach_extent(-0.85)
    x = np.linspace(-1.4, 1.4, 561)
    X, Y = np.meshgrid(x, x)
    ok = reachable(np.stack([X, Y, np.full_like(X, -0.85)], -1))
    assert np.abs(X[ok]).max() < half and np.abs(Y[ok]).max() < half < 1.4
    amap = accuracy_map((1, 3), -0.85, PHI, grid=41)
    edge = np.concatenate([amap.max_error_m[0, 0], amap.max_error_m[0, -1], amap.max_error_m[0, :, 0]])
    assert np.all(np.isnan(edge))          # the border of the square is outside the workspace


def test_all_sets_share_one_grid_and_mask(tmp_path, capsys):
    assert main(["accuracy-map", "--all", "--grid", "15", "-o", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [tuple(m["legs"]) for m in out["maps"]] == list(ALL_LEG_SETS)
    masks = [[[v is None for v in row] for row in m["max_error_m"]] for m in out["maps"]]
    assert all(mask == masks[0] for mask in masks)
    data = np.load(tmp_path / "accuracy_map_all_z-850mm.npz")
    assert data["max_error_m"].shape == (11, 15, 15)
    lines = (tmp_path / "accuracy_map_all_z-850mm.csv").read_text().splitlines()
    assert len(lines) == 2 + 15 * 15 and lines[1].count(",") == 12


def test_each_set_of_a_multi_map_is_its_own_single_map():
    sets = [(1, 2), (1, 2, 3), (1, 2, 3, 4)]
    multi = accuracy_map(sets, -0.9, PHI, grid=17, extent=0.5)
    for legs in sets:
        single = accuracy_map(legs, -0.9, PHI, grid=17, extent=0.5)
        np.testing.assert_array_equal(multi.for_legs(legs), single.max_error_m[0])


def test_bad_requests_are_input_errors(tmp_path, capsys):
    with pytest.raises(InputError, match="no platform position at z"):
        accuracy_map((1, 2), -3.0)
    with pytest.raises(SystemExit) as exit_:
        main(["accuracy-map", "--legs", "1,5"])
    assert exit_.value.code == 2
    assert main(["accuracy-map", "--legs", "1,2", "--z", "-3", "-o", str(tmp_path)]) == 2
    assert "no platform position" in capsys.readouterr().err


# -- with a camera ---------------------------------------------------------------------------------------
def _setup(rig=None, sigma=0.5):
    from cosim.kinematics import camera as cm
    from cosim.kinematics.camera_accuracy import CameraSetup
    from cosim.models.quattro_mjcf import BodyParams
    plant = BodyParams()
    return CameraSetup(rig=rig if rig is not None else cm.default_rig((640, 480)), edge=cm.EdgeModel(sigma_px=sigma),
                       rod_radius_m=plant.rod_radius_m, arm_radius_m=plant.arm_radius_m)


def test_camera_map_values_are_eq21_with_the_camera_and_unseen_points_are_masked():
    from cosim.kinematics import camera as cm
    # one camera with a narrow lens: part of the plane leaves its view
    narrow = (cm.post_camera(0.0, -0.3, 1.5, (0.0, 0.0, -0.6), cm.Intrinsics.from_fov(np.radians(40), (640, 480))),)
    setup = _setup(narrow)
    amap = accuracy_map((1, 3), -0.85, grid=15, camera=setup)
    reach = amap.reachable
    seen = amap.visible[0]
    assert seen.any() and (reach & ~seen).any()                      # some reachable points are unseen
    assert np.array_equal(np.isfinite(amap.max_error_m[0]), reach & seen)
    X, Y = np.meshgrid(amap.x, amap.y)
    P = np.stack([X, Y, np.full_like(X, -0.85)], -1)
    iy, ix = next((i, j) for i, j in zip(*np.nonzero(seen)) if abs(amap.x[j] - amap.y[i]) > 0.05)
    direct = setup.accuracy(P[iy, ix], (1, 3))
    assert amap.max_error_m[0, iy, ix] == pytest.approx(float(direct.max_error_m), rel=1e-9)
    # a reachable unseen point really is unseen for leg 1 or 3
    jy, jx = np.argwhere(reach & ~seen)[0]
    _, vis, _ = setup.covariance(P[jy, jx])
    assert not (vis[0] and vis[2])


def test_camera_map_cli_json_and_a_camera_that_sees_nothing(tmp_path, capsys):
    assert main(["accuracy-map", "--legs", "1,3", "--grid", "7", "--camera", "--resolution", "640", "480",
                 "-o", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["phi_rad"] is None and len(out["camera"]["cameras"]) == 2 and out["camera"]["sigma_px"] == 0.5
    assert np.array(out["visible"]).shape == (7, 7)
    assert (tmp_path / "accuracy_map_legs13_z-850mm_camera.png").exists()
    status = main(["accuracy-map", "--legs", "1,3", "--grid", "7", "--camera-at", "2", "0", "-0.6", "4", "0", "-0.6",
                   "-o", str(tmp_path)])
    err = capsys.readouterr().err
    assert status == 2 and "sees every leg of {1,3} at no reachable point" in err and err.count("\n") == 1


def test_a_plane_outside_the_workspace_says_where_the_workspace_is(tmp_path, capsys):
    lowest = lowest_reach_z()
    for z in (5.0, 0.0):
        with pytest.raises(InputError, match=rf"z = {z:g} m is reachable: it is not below the base; the platform "
                                             rf"works from z = {lowest:.3f} m up to \(not including\) the base"):
            accuracy_map((1, 2), z)
    with pytest.raises(InputError, match=r"z = -1.2 m is reachable: it is below the lowest reach"):
        reach_extent(-1.2)
    assert reach_extent(lowest + 0.01) > 0            # just above the lowest point: a small disc
    assert main(["accuracy-map", "--legs", "1,2", "--z", "5", "-o", str(tmp_path), "--grid", "3"]) == 2
    err = capsys.readouterr().err
    assert "not below the base" in err and "0.44" not in err and err.count("\n") == 1


@pytest.mark.parametrize("kwargs, message", [
    ({"phi_rad": np.radians(90.0)}, "cone half-angle phi must be from 1e-06 to 10 deg, got 90 deg"),
    ({"grid": 10 ** 6}, "grid must be a whole number of points from 2 to 2001"),
    ({"extent": 1e9}, r"extent must be a half-width above 0 and at most 1.501 m"),
])
def test_every_map_parameter_has_a_range(kwargs, message):
    with pytest.raises(InputError, match=message):
        accuracy_map((1, 2), -0.85, **{"grid": 5, **kwargs})


def test_an_output_directory_that_cannot_be_made_is_refused_before_the_map(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["accuracy-map", "--legs", "1,2", "-o", str(blocker)]) == 2
    assert "is an existing file; give a directory" in capsys.readouterr().err
