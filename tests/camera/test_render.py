"""MuJoCo's headless rendering of the rig agrees with the camera model (skipped without headless GL)."""

import numpy as np
import pytest

from cosim.errors import InputError
from cosim.kinematics import camera as cm

render = pytest.importorskip("cosim.camera.render")
if render.gl_backend() not in render.HEADLESS_BACKENDS:
    pytest.skip(f"no headless OpenGL (MuJoCo imported with {render.gl_backend()!r})", allow_module_level=True)

R_ROD = 0.008


@pytest.fixture(scope="module")
def views(headless_render):
    P = np.array([0.05, -0.25, -0.85])
    rig = cm.default_rig((640, 480))
    with headless_render.RigRenderer(rig, start=P) as r:
        return P, rig, [r.render(k) for k in range(len(rig))]


def test_the_rendered_rod_edges_lie_on_the_model_contour_lines(views):
    """Edges found in the image within 0.5 px (median along each line) of the model's lines, for most lines.

    Lines next to another rod in the image can lock onto its edge instead (the profile scan is
    +-12 px), so not all: at least 80 % of the 32 lines of each view."""
    P, rig, images = views
    rods = cm.quattro_rods(P)
    for cam, img in zip(rig, images):
        assert img.shape == (480, 640, 3) and img.dtype == np.uint8
        med = []
        for i in range(4):
            for j in range(2):
                off = render.edge_offsets_px(img, cam, *rods[i, j], R_ROD)
                med += list(np.nanmedian(off, axis=1))
        med = np.array(med)
        assert np.mean(np.abs(med) < 0.5) >= 0.8, med


def test_a_shifted_model_no_longer_matches(views):
    """The check can fail: move the camera model 5 mm sideways and the edges are pixels off."""
    P, rig, images = views
    rods = cm.quattro_rods(P)
    moved = rig[0].replace(position_m=rig[0].position_m + 0.005 * rig[0].R_base_cam[:, 0])
    med = [np.nanmedian(render.edge_offsets_px(images[0], moved, *rods[i, j], R_ROD), axis=1)
           for i in range(4) for j in range(2)]
    assert np.mean(np.abs(np.array(med)) < 0.5) < 0.3


def test_an_off_centre_principal_point_is_refused():
    cam = cm.default_rig((640, 480))[0]
    off = cam.replace(intrinsics=cam.intrinsics.replace(principal_point_px=(300.0, 240.0)))
    with pytest.raises(InputError, match="centred principal point"):
        render.RigRenderer(off)
