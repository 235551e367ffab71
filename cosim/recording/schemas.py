"""The one place that defines how signals are encoded in a log.

Project signals (every participant's outputs) are ROS 2 message definitions
(encoding ``ros2msg``) of float64 fields, one per port, the unit and meaning in
a comment, messages encoded as CDR: a 4-byte encapsulation header (little
endian) and the doubles in field order, 8-byte aligned from the first, so a
row of a participant's output buffer is the message body as it is. Foxglove
decodes ros2msg/CDR natively, and so does any ROS 2 MCAP tool. Channel
metadata repeats the port names and units as JSON for readers that want them
without parsing the schema.

Foxglove's own schemas (SceneUpdate, FrameTransforms, Log) come from the
foxglove-sdk package, encoded as protobuf by it.
"""
from __future__ import annotations

import json
import re

import numpy as np

from cosim.errors import WiringError

SCHEMA_PREFIX = "quattro_cosim/msg/"
ENCODING_SCHEMA = "ros2msg"
ENCODING_MESSAGE = "cdr"
#: CDR encapsulation: representation id 0x0001 (CDR, little endian), options 0
CDR_HEADER = b"\x00\x01\x00\x00"
#: metadata record that marks a log as ours (its absence means another program wrote it)
LOG_MARKER = "quattro_cosim"
LOG_FORMAT_VERSION = "1"

_FIELD_OK = re.compile(r"^[a-z][a-z0-9_]*[a-z0-9]$|^[a-z]$")


def field_name(port_name: str) -> str:
    """A ros2msg field name for a port: "u[2,3]" -> "u_2_3", "P.x" -> "p_x"."""
    name = re.sub(r"[^a-z0-9]+", "_", port_name.lower()).strip("_")
    name = re.sub(r"_+", "_", name)
    if not name or not name[0].isalpha():
        name = "v_" + name
    return name


def schema_name(participant: str) -> str:
    base = "".join(part.capitalize() for part in re.split(r"[^A-Za-z0-9]+", participant) if part)
    return SCHEMA_PREFIX + (base or "Signals")


def message_definition(participant: str, ports) -> str:
    """ros2msg text for a participant's outputs, units and descriptions as comments."""
    lines = [f"# outputs of participant '{participant}' (quattro-cosim); SI units",
             "# one message per communication step of the participant; log time = simulated time in ns"]
    seen = {}
    for port in ports:
        f = field_name(port.name)
        if f in seen:
            raise WiringError(f"{participant}: ports {seen[f]!r} and {port.name!r} map to the same log field {f!r}")
        if not _FIELD_OK.match(f):
            raise WiringError(f"{participant}: port {port.name!r} gives an invalid log field {f!r}")
        seen[f] = port.name
        comment = " ".join(x for x in (f"[{port.unit}]" if port.unit else "", port.name,
                                       port.description) if x)
        lines.append(f"float64 {f}  # {comment}")
    return "\n".join(lines) + "\n"


def channel_metadata(ports) -> dict[str, str]:
    return {"ports": json.dumps([p.name for p in ports]), "units": json.dumps([p.unit for p in ports])}


def encode_row(values: np.ndarray) -> bytes:
    """One CDR message from a float64 row."""
    return CDR_HEADER + np.ascontiguousarray(values, dtype="<f8").tobytes()


def decode_rows(payloads: list[bytes], n_fields: int) -> np.ndarray:
    """Stack CDR messages of ``n_fields`` float64 into an (n, n_fields) array."""
    if not payloads:
        return np.zeros((0, n_fields))
    size = 4 + 8 * n_fields
    body = b"".join(payloads)
    if len(body) != size * len(payloads):
        raise ValueError("messages of unexpected length")
    raw = np.frombuffer(body, dtype=np.uint8).reshape(len(payloads), size)[:, 4:]
    return np.ascontiguousarray(raw).view("<f8").reshape(len(payloads), n_fields).astype(float)
