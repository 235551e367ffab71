"""Argument types and output helpers shared by the verb modules."""
from __future__ import annotations

import argparse
import json
import math
import sys


from cosim.errors import InputError
from cosim.jsonable import to_jsonable  # noqa: F401 - re-exported for the verb modules
from cosim.kinematics import parse_legs


def finite_float(text: str) -> float:
    """argparse type: a finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def whole_type(low: int | None = None, high: int | None = None):
    """argparse type: a whole number, at least ``low`` and at most ``high`` where given."""
    def whole(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if high is not None and low is not None and not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} must be between {low} and {high}")
        if low is not None and high is None and value < low:
            raise argparse.ArgumentTypeError(f"{text!r} must be at least {low}")
        if high is not None and low is None and value > high:
            raise argparse.ArgumentTypeError(f"{text!r} must be at most {high}")
        return value
    return whole


def legs_type(text: str) -> tuple[int, ...]:
    """argparse type: a leg set such as 1,3."""
    try:
        return parse_legs(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_pose(parser: argparse.ArgumentParser, what: str = "platform position") -> None:
    for axis in "XYZ":
        below = "; below the base, Z < 0" if axis == "Z" else ""
        parser.add_argument(axis, type=finite_float, help=f"{axis.lower()} of the {what} (m, base frame{below})")


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the result as JSON (SI units)")


def print_json(obj) -> None:
    json.dump(to_jsonable(obj), sys.stdout, indent=None, allow_nan=False)
    sys.stdout.write("\n")


def table(rows: list[list[str]], header: list[str]) -> str:
    """A plain text table with right-aligned columns."""
    cells = [header] + rows
    widths = [max(len(r[c]) for r in cells) for c in range(len(header))]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(lines)


def mm(x: float) -> str:
    """Metres as millimetres for people, without a "-0.000"."""
    v = 1e3 * float(x)
    return f"{0.0 if abs(v) < 5e-4 else v:.3f}"


def port_type(text: str) -> int:
    """argparse type: a TCP port, 0 for any free one."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (1 to 65535, or 0 for any free port)") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value} is not a port number (1 to 65535, or 0 for any free port)")
    return value


def add_live(parser: argparse.ArgumentParser, what: str, *, pace_default=None) -> None:
    """The live options: serve over the Foxglove WebSocket protocol, and pace against the wall clock."""
    from cosim.live.server import DEFAULT_RATE_HZ
    g = parser.add_argument_group("live view (Foxglove WebSocket protocol, foxglove-sdk's server)")
    g.add_argument("--live", action="store_true", help=what)
    g.add_argument("--host", help="address to listen on with --live (default 127.0.0.1: this machine only; "
                                  "0.0.0.0: every interface)")
    g.add_argument("--port", type=port_type, help="port to listen on with --live (default 8765; 0: any free port, "
                                                  "printed)")
    g.add_argument("--live-rate", type=positive_float, metavar="HZ",
                   help=f"live messages per channel per simulated second, at most (default {DEFAULT_RATE_HZ:g}; "
                        "the log keeps every message)")
    default = "" if pace_default is None else f" (default {pace_default:g})"
    g.add_argument("--pace", type=positive_float, metavar="FACTOR", default=pace_default,
                   help="simulated seconds per wall-clock second: 1 = real time, 0.5 = half speed" + default
                        + ("; without it, as fast as possible" if pace_default is None else ""))


def live_session(args, *, always: bool = False):
    """The LiveSession the live options ask for, or None; bad combinations are bad input."""
    from cosim.live.session import LiveSession
    if not (args.live or always):
        given = [flag for flag, value in (("--host", args.host), ("--port", args.port),
                                          ("--live-rate", args.live_rate)) if value is not None]
        if given:
            raise InputError(f"{', '.join(given)} only go with --live")
        return None
    given = {"host": args.host or None, "port": args.port, "rate_hz": args.live_rate}   # else LiveSession's defaults
    return LiveSession(**{key: value for key, value in given.items() if value is not None})


def say(report, line: str) -> None:
    """A line on stderr, above the progress bar ``report`` if it is one (a tqdm bar writes it)."""
    if report is not None:
        from tqdm import tqdm
        if isinstance(report, tqdm):
            report.write(line, file=sys.stderr)
            return
    print(line, file=sys.stderr, flush=True)


def announce_live(live, report=None, *, goals: bool = False) -> None:
    """Say where the live session serves once it listens (``goals``: and how a viewer sends a goal)."""
    more = '; goals on /goal as {"position_m": [x, y, z]}' if goals else ""
    live.on_ready = lambda url: say(report, f"live            {url} (Foxglove: Open connection, Foxglove "
                                            f"WebSocket){more}")


def add_camera(parser: argparse.ArgumentParser) -> None:
    """The camera options of the verbs that take eq. 21 with a camera."""
    g = parser.add_argument_group("camera (eq. 21 with the direction errors of a camera instead of the cone)")
    g.add_argument("--camera", action="store_true",
                   help="use the recommended camera rig (two cameras; cosim camera-study, docs/camera.md)")
    g.add_argument("--camera-at", nargs=6, type=finite_float, action="append", metavar=("X", "Y", "Z", "TX", "TY", "TZ"),
                   help="a camera at (X, Y, Z) m looking at (TX, TY, TZ) m, base z up the image; repeat for more "
                        "cameras (replaces the recommended rig)")
    g.add_argument("--resolution", nargs=2, type=int, metavar=("W", "H"),
                   help="image size in px (default: the recommended 2048 1536)")
    g.add_argument("--fov-deg", type=positive_float, help="horizontal field of view (deg; default 60)")
    g.add_argument("--pixel-noise-px", type=positive_float, default=0.5,
                   help="edge-point noise, standard deviation per coordinate (px; default 0.5)")
    g.add_argument("--k-sigma", type=positive_float, default=1.0,
                   help="the direction errors range over their k-sigma ellipsoids (default 1)")


def camera_from_args(args):
    """A CameraSetup from the camera options, or None when none was given."""
    if not (args.camera or args.camera_at or args.resolution or args.fov_deg):
        return None
    import math

    from cosim.kinematics import camera as cm
    from cosim.kinematics.camera_accuracy import CameraSetup
    from cosim.models.quattro_mjcf import BodyParams
    res = tuple(args.resolution) if args.resolution else cm.DEFAULT_RIG_RESOLUTION_PX
    fov = math.radians(args.fov_deg if args.fov_deg else cm.DEFAULT_RIG_FOV_DEG)
    if not fov < math.pi:
        raise InputError(f"--fov-deg must be below 180, got {args.fov_deg!r}")
    intr = cm.Intrinsics.from_fov(fov, res)               # InputError for a resolution that is not positive
    if args.camera_at:
        rig = tuple(cm.Camera.look_at(a[:3], a[3:], intr, name=f"cam{k + 1}") for k, a in enumerate(args.camera_at))
    else:
        rig = cm.default_rig(res, fov)
    plant = BodyParams()
    return CameraSetup(rig=rig, edge=cm.EdgeModel(sigma_px=args.pixel_noise_px), rod_radius_m=plant.rod_radius_m,
                       arm_radius_m=plant.arm_radius_m, k_sigma=args.k_sigma)
