"""Shared by the camera tests: whether this machine renders headless (EGL or OSMesa)."""
import numpy as np
import pytest


@pytest.fixture(scope="session")
def headless_render():
    """cosim.camera.render, once a tiny offscreen render worked; the test is skipped otherwise (a machine
    without the Debian packages of docs/camera.md, section 8)."""
    render = pytest.importorskip("cosim.camera.render")
    if render.gl_backend() not in render.HEADLESS_BACKENDS:
        pytest.skip(f"no headless OpenGL (MuJoCo imported with {render.gl_backend()!r})")
    from cosim.kinematics import camera as cm
    try:
        with render.RigRenderer(cm.default_rig((64, 48)), start=np.array([0.05, -0.25, -0.85])) as r:
            r.render(0)
    except Exception as exc:        # noqa: BLE001 - a machine without working EGL/OSMesa
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    return render
