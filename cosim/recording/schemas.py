"""The one place that defines how signals are encoded in a log.

Project signals (every participant's outputs) are ROS 2 message definitions
(encoding ``ros2msg``), one field per port in the port's own type (FMI 3
Float64 -> float64, Float32 -> float32, Int8 .. UInt64 -> int8 .. uint64,
Boolean -> bool, Enumeration -> int64, String -> string, Binary -> uint8[]),
the elements of an FMI 3 array variable as one fixed-size array field
(``float64[6] x`` for a 2 x 3 array, row-major), the unit and meaning in a
comment. Messages are CDR: a 4-byte encapsulation header (little endian),
then the fields in order, each aligned to its own size from the start of the
body, a string as a uint32 length (with its NUL) and its bytes, a uint8[] as
a uint32 count and its bytes. So a message of 8-byte fields only is a row of
the master's slots as it is; any other fixed-size message is one numpy
structured record (:func:`layout`). Foxglove decodes ros2msg/CDR natively, and
so does any ROS 2 MCAP tool (the tests decode every type with
mcap-ros2-support). Channel metadata repeats the port names, units and types
as JSON for readers that want them without parsing the schema.

Foxglove's own schemas (SceneUpdate, FrameTransforms, Log) come from the
foxglove-sdk package, encoded as protobuf by it.
"""
from __future__ import annotations

import json
import math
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


#: the ros2msg type of each FMI 3 type, and the size of one element (0: variable)
ROS_TYPES = {"Float64": ("float64", 8), "Float32": ("float32", 4), "Int8": ("int8", 1), "UInt8": ("uint8", 1),
             "Int16": ("int16", 2), "UInt16": ("uint16", 2), "Int32": ("int32", 4), "UInt32": ("uint32", 4),
             "Int64": ("int64", 8), "UInt64": ("uint64", 8), "Boolean": ("bool", 1), "Enumeration": ("int64", 8),
             "String": ("string", 0), "Binary": ("uint8[]", 0)}
_NUMPY = {"Float64": "<f8", "Float32": "<f4", "Int8": "i1", "UInt8": "u1", "Int16": "<i2", "UInt16": "<u2",
          "Int32": "<i4", "UInt32": "<u4", "Int64": "<i8", "UInt64": "<u8", "Boolean": "?", "Enumeration": "<i8"}


def fields(ports) -> list[tuple[str, str, int, list]]:
    """The message's fields: (field name, FMI type, element count, the ports) in order; the elements
    of one array variable make one field."""
    out = []
    for port in ports:
        type_ = getattr(port, "type", "Float64")
        variable, shape = getattr(port, "variable", ""), getattr(port, "shape", ())
        # ros2msg has no array of uint8[]: a Binary array's elements stay fields of their own
        whole = bool(shape) and type_ != "Binary"
        if whole and out and out[-1][3][-1].variable == variable and out[-1][3][-1].shape == shape \
                and len(out[-1][3]) < math.prod(shape):
            name, t, n, members = out[-1]
            out[-1] = (name, t, n + 1, members + [port])
            continue
        out.append((field_name(variable if whole else port.name), type_, 1, [port]))
    return out


def message_definition(participant: str, ports) -> str:
    """ros2msg text for a participant's outputs, units and descriptions as comments."""
    lines = [f"# outputs of participant '{participant}' (quattro-cosim); SI units",
             "# one message per communication step of the participant; log time = simulated time in ns"]
    seen = {}
    for f, type_, n, members in fields(ports):
        port = members[0]
        if f in seen:
            raise WiringError(f"{participant}: ports {seen[f]!r} and {port.name!r} map to the same log field {f!r}")
        if not _FIELD_OK.match(f):
            raise WiringError(f"{participant}: port {port.name!r} gives an invalid log field {f!r}")
        seen[f] = port.name
        what = port.name if len(members) == 1 else f"{port.variable}, shape {'x'.join(map(str, port.shape))}"
        kind = " Enumeration" if type_ == "Enumeration" else ""
        comment = " ".join(x for x in (f"[{port.unit}]" if port.unit else "", what + kind,
                                       port.description) if x)
        ros = ROS_TYPES[type_][0]
        declared = f"{ros}[{n}]" if type_ != "Binary" and (len(members) > 1 or port.shape) else ros
        lines.append(f"{declared} {f}  # {comment}")
    return "\n".join(lines) + "\n"


def channel_metadata(ports) -> dict[str, str]:
    return {"ports": json.dumps([p.name for p in ports]), "units": json.dumps([p.unit for p in ports]),
            "types": json.dumps([getattr(p, "type", "Float64") for p in ports])}


def layout(types) -> np.dtype | None:
    """The message of ports of these types as one numpy record (header, then one field ``f<j>`` per
    port at its CDR offset), or None when it has strings or binaries (messages of varying size)."""
    names, formats, offsets = ["header"], ["V4"], [0]
    at = 0                                   # from the start of the body, where CDR alignment counts
    for j, type_ in enumerate(types):
        size = ROS_TYPES[type_][1]
        if size == 0:
            return None
        at = -(-at // size) * size
        names.append(f"f{j}")
        formats.append(_NUMPY[type_])
        offsets.append(4 + at)
        at += size
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": 4 + at})


def slots_only(types) -> bool:
    """Whether messages of these types are the master's slots as they are (8-byte fields only)."""
    return all(ROS_TYPES[t][1] == 8 for t in types)


def pack_records(rows: np.ndarray, types, record: np.dtype) -> np.ndarray:
    """Messages (n,) of ``record`` (:func:`layout`) from rows (n, len(types)) of slots."""
    out = np.zeros(len(rows), dtype=record)
    out["header"] = CDR_HEADER
    ints = rows.view(np.int64)
    for j, type_ in enumerate(types):
        column = rows[:, j]
        if type_ in ("Float64", "Float32"):
            out[f"f{j}"] = column
        elif type_ == "UInt64":
            out[f"f{j}"] = column.view(np.uint64)
        elif type_ == "Boolean":
            out[f"f{j}"] = ints[:, j] != 0
        else:
            out[f"f{j}"] = ints[:, j]
    return out


def encode_message(row: np.ndarray, objects: list, types) -> bytes:
    """One CDR message of any types: ``row`` the slots, ``objects`` the String/Binary values by position."""
    body = bytearray()

    def align(n):
        body.extend(b"\0" * (-len(body) % n))
    ints = row.view(np.int64)
    for j, type_ in enumerate(types):
        size = ROS_TYPES[type_][1]
        if type_ == "String":
            data = (objects[j] if isinstance(objects[j], str) else "").encode("utf-8") + b"\0"
            align(4)
            body += len(data).to_bytes(4, "little") + data
        elif type_ == "Binary":
            data = bytes(objects[j] or b"")
            align(4)
            body += len(data).to_bytes(4, "little") + data
        else:
            align(size)
            if type_ in ("Float64", "Float32"):
                value = np.array(row[j], dtype=_NUMPY[type_])
            elif type_ == "UInt64":
                value = np.array(row[j:j + 1].view(np.uint64)[0], dtype="<u8")
            elif type_ == "Boolean":
                value = np.array(ints[j] != 0, dtype="?")
            else:
                value = np.array(ints[j], dtype=_NUMPY[type_])
            body += value.tobytes()
    return CDR_HEADER + bytes(body)


def decode_message(data: bytes, types) -> list:
    """The values of one CDR message of these types (numbers, bools, str, bytes), in order."""
    body = memoryview(data)[4:]
    at = 0
    out = []
    for type_ in types:
        size = ROS_TYPES[type_][1]
        if size == 0:
            at += -at % 4
            n = int.from_bytes(body[at:at + 4], "little")
            raw = bytes(body[at + 4:at + 4 + n])
            at += 4 + n
            out.append(raw[:-1].decode("utf-8", "replace") if type_ == "String" else raw)
        else:
            at += -at % size
            value = np.frombuffer(body[at:at + size], dtype=_NUMPY[type_])[0]
            at += size
            out.append(value.item())
    return out
