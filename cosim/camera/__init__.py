"""What the cameras see as images: MuJoCo's offscreen rendering of the Quattro from a camera rig.

The measurement model itself (pinhole camera, rod contours, edge fits, directions, first order) is the
numpy reference :mod:`cosim.kinematics.camera`; this package draws the same cameras' images with MuJoCo, for
checking that model, for logs, and for a later image-based mode (docs/camera.md).
"""
