"""The camera in a run: the measurement participant a ``[camera]`` table selects, its wiring, its observers.

The participant keeps the name ``measurement`` and the outputs ``u[i,j]`` and ``angle_error[i]`` of the
leg-direction FMU it replaces, so the controller, the log's ``/measurement`` topic and the analyses take
it as they take that one. Its input is the plant's ``body_pose[13,7]``.

* ``mode = "geometric"``: the leg_camera FMU (cosim.models.camera), on either engine;
* ``mode = "image"``: :class:`cosim.camera.image_mode.ImageCamera`, a Python participant (MuJoCo renders
  and edge fits at each frame), on the Python engine only.

With ``image_rate_hz`` the run also records the cameras' views (cosim.camera.images.ImageObserver).
"""
from __future__ import annotations

from cosim.camera.config import CameraSetup, setup
from cosim.master import Connection


def camera_setup(s) -> CameraSetup:
    """The resolved ``[camera]`` table of a scenario (already validated by the scenario)."""
    return setup(s.camera, controller_period_s=s.controller_period, plant_timestep_s=s.plant_timestep)


def measurement(s, cs: CameraSetup, *, quiet: bool = False):
    """The measurement participant of a scenario with a camera."""
    if cs.mode == "image":
        from cosim.camera.image_mode import ImageCamera
        return ImageCamera(cs, s.legs, name="measurement")
    from cosim.master.fmu import FMUParticipant
    from cosim.models import ensure_fmu
    return FMUParticipant(ensure_fmu("leg_camera", s.fmi_version, quiet=quiet), "measurement", step_ns=cs.step_ns,
                          parameters=cs.fmu_parameters(s.legs))


def pose_connections(n_bodies: int = 13) -> list:
    """The plant's body poses into the camera."""
    return [Connection("plant", f"body_pose[{b},{k}]", "measurement", f"body_pose[{b},{k}]")
            for b in range(1, n_bodies + 1) for k in range(1, 8)]


def image_observer(s, cs: CameraSetup, recorder):
    """The observer that renders the cameras' views into the log, or None without images."""
    if not cs.image_rate_hz:
        return None
    from cosim.camera.images import ImageObserver
    return ImageObserver(cs, recorder, legs=s.legs)
