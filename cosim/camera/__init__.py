"""What the cameras see as images: MuJoCo's offscreen rendering of the Quattro from a camera rig.

The measurement model itself (pinhole camera, rod contours, edge fits, directions, first order) is the
numpy reference :mod:`cosim.kinematics.camera`; this package draws the same cameras' images with MuJoCo, for
checking that model, for logs, and for a later image-based mode (docs/camera.md).
"""
import os
import sys


def prefer_headless_gl() -> None:
    """Ask for MuJoCo's headless OpenGL (MUJOCO_GL=egl, unless the environment chooses) if mujoco is not
    imported yet: it picks its backend when first imported (cosim.camera.images.require_headless checks it took)."""
    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")
