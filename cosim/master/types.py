"""The FMI variable types as the master carries them: one 8-byte slot per scalar.

Every port holds one scalar of one of FMI 3.0's types (FMI 2.0's Real,
Integer, Boolean, String and Enumeration are Float64, Int32, Boolean, String
and Enumeration). The master's value buffers are arrays of 8-byte slots, and a
slot holds its port's value exactly:

==============================  ===========================================
Float64, Float32                the value as a float64 (Float32 widened: exact)
Int8 .. Int64, UInt8 .. UInt32  the value as an int64
UInt64                          the value's 64 bits (an int64 slot read as uint64)
Boolean                         0 or 1 as an int64
Enumeration                     the item's value as an int64
String, Binary                  nothing: the value is a Python object beside the
                                buffer (the Python engine carries them)
==============================  ===========================================

So a connection between two ports of the same type copies 8 bytes, whatever
the type, and the slot buffers are float64 arrays whose integer slots are read
through an int64 view of the same memory (:func:`as_int64`, :func:`as_uint64`).

Any other connection is a conversion the system file names (``"a.n -> b.x as
Float64"``): :func:`conversion` checks that it is one this module defines,
and :func:`convert` performs it, failing with :class:`ConversionError` on a
value the target type cannot hold (the compiled engine performs the same
rules in C: cosim/native/kernel.c ``convert``).
"""
from __future__ import annotations

import math

import numpy as np

from cosim.errors import RunError, WiringError

#: FMI 3 type names, in the order an FMU's ports are grouped
TYPES = ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
         "Boolean", "Enumeration", "String", "Binary")
#: FMI 2's names of the types it has
FMI2_NAMES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
              "Enumeration": "Enumeration"}
FLOATS = ("Float64", "Float32")
#: types whose values are Python objects, not slots
OBJECTS = ("String", "Binary")
#: inclusive range of each integer type (Boolean and Enumeration as the slot holds them)
RANGES = {"Int8": (-2 ** 7, 2 ** 7 - 1), "UInt8": (0, 2 ** 8 - 1), "Int16": (-2 ** 15, 2 ** 15 - 1),
          "UInt16": (0, 2 ** 16 - 1), "Int32": (-2 ** 31, 2 ** 31 - 1), "UInt32": (0, 2 ** 32 - 1),
          "Int64": (-2 ** 63, 2 ** 63 - 1), "UInt64": (0, 2 ** 64 - 1), "Enumeration": (-2 ** 63, 2 ** 63 - 1),
          "Boolean": (0, 1)}
#: the codes cosim/native/kernel.c knows the types by (fmucore.h's fc_type order)
CODES = {name: i for i, name in enumerate(("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32",
                                           "UInt32", "Int64", "UInt64", "Boolean", "String", "Binary",
                                           "Enumeration"))}
#: the type of each code (the inverse of CODES)
_NAMES = {code: name for name, code in CODES.items()}


_RAISE = object()


def canonical(type_name: str, default=_RAISE):
    """The FMI 3 name of an FMI 2 or 3 type name ("Real" -> "Float64"); for others ``default``
    if given (None: a type the master does not carry, such as Clock), else WiringError."""
    if type_name in TYPES:
        return type_name
    if type_name in FMI2_NAMES:
        return FMI2_NAMES[type_name]
    if default is not _RAISE:
        return default
    raise WiringError(f"unknown variable type {type_name!r}; valid: {', '.join(TYPES)}")


def slot_kind(type_name: str) -> str:
    """How a slot holds the type: "f" float64, "i" int64, "u" uint64 bits, "o" a Python object."""
    if type_name in FLOATS:
        return "f"
    if type_name == "UInt64":
        return "u"
    if type_name in OBJECTS:
        return "o"
    return "i"


def as_int64(slots: np.ndarray) -> np.ndarray:
    """The int64 view of a float64 slot buffer (the same memory)."""
    return slots.view(np.int64)


def as_uint64(slots: np.ndarray) -> np.ndarray:
    """The uint64 view of a float64 slot buffer (the same memory)."""
    return slots.view(np.uint64)


def slot_values(slots: np.ndarray, types) -> list:
    """The values of slots (n,) of the given types (n,), as Python numbers (float, int or bool)."""
    out = []
    ints, uints = as_int64(slots), as_uint64(slots)
    for j, t in enumerate(types):
        kind = slot_kind(t)
        if kind == "f":
            out.append(float(slots[j]))
        elif kind == "u":
            out.append(int(uints[j]))
        elif t == "Boolean":
            out.append(bool(ints[j]))
        elif kind == "i":
            out.append(int(ints[j]))
        else:
            out.append(None)
    return out


def store(slots: np.ndarray, j: int, type_name: str, value) -> None:
    """Put a Python value into slot j as its type holds it; WiringError naming the problem."""
    kind = slot_kind(type_name)
    if kind == "o":
        return
    if kind == "f":
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise WiringError(f"a {type_name} value must be a number, got {value!r}")
        slots[j] = np.float32(value) if type_name == "Float32" else float(value)
        return
    if type_name == "Boolean":
        if not isinstance(value, (bool, np.bool_)) and value not in (0, 1):
            raise WiringError(f"a Boolean value must be true or false, got {value!r}")
        as_int64(slots)[j] = int(bool(value))
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise WiringError(f"an {type_name} value must be an integer, got {value!r}")
    lo, hi = RANGES[type_name]
    if not lo <= int(value) <= hi:
        raise WiringError(f"{value} does not fit {type_name} ({lo} .. {hi})")
    if kind == "u":
        as_uint64(slots)[j] = int(value)
    else:
        as_int64(slots)[j] = int(value)


# -- conversions ----------------------------------------------------------------------------------

class ConversionError(RunError):
    """A value a connection's conversion cannot carry into its target type (a run error)."""


def conversion(source: str, target: str, named: str | None, where: str) -> int:
    """The kernel's code of a connection from type ``source`` to ``target``: -1 for a plain copy.

    ``named`` is the type the system file names for the conversion (None: none named).
    Same types copy and need no name; different numeric or Boolean types convert
    when the target's type is named; strings, binaries and anything unnamed are
    a WiringError saying both ends and types (``where``).
    """
    if named is not None:
        named = canonical(named)
        if named != target:
            raise WiringError(f"{where}: the conversion names {named}, but the input is {target}; "
                              f"write 'as {target}' or connect an input of type {named}")
    if source == target:
        return -1
    if named is None:
        raise WiringError(f"{where}: connects {source} to {target}; connect ports of one type, or name the "
                          f"conversion: '... as {target}'")
    if slot_kind(source) == "o" or slot_kind(target) == "o":
        raise WiringError(f"{where}: {source} cannot be converted to {target} (strings and binaries connect "
                          "only to their own type)")
    return {"f": 0, "i": 1, "u": 2}[slot_kind(source)] * 16 + CODES[target]


def convert(value_bits: np.ndarray, code: int, out: np.ndarray | None = None) -> np.ndarray:
    """One converted slot (a 1-element float64 array of raw bits) for a conversion ``code``.

    ``out``: the 1-element float64 array to write it to (default: a new one), returned;
    it is written only when the conversion succeeds.

    Floats to integers round to the nearest (ties to even); integers to floats
    round as float64 does; anything to Boolean is "not zero"; to Float32 rounds
    to the nearest float32. A NaN or infinite value to an integer type, a value
    outside the target's range, and a finite value beyond Float32's are a
    ConversionError.
    """
    source_kind, target = divmod(code, 16)
    name = _NAMES[target]
    if source_kind == 0:
        x = float(value_bits[0])
        number = x
    elif source_kind == 1:
        number = int(as_int64(value_bits)[0])
        x = float(number)
    else:
        number = int(as_uint64(value_bits)[0])
        x = float(number)
    if out is None:
        out = np.zeros(1)
    if name == "Boolean":
        if source_kind == 0 and math.isnan(x):
            raise ConversionError("NaN is not a Boolean")
        as_int64(out)[0] = int(number != 0)
    elif name in FLOATS:
        if name == "Float32":
            with np.errstate(over="ignore"):
                y = float(np.float32(x))
            if math.isinf(y) and not math.isinf(x):
                raise ConversionError(f"{x!r} is beyond Float32's range")
            out[0] = y
        else:
            out[0] = x
    else:
        if source_kind == 0:
            if not math.isfinite(x):
                raise ConversionError(f"{x!r} is not a number an {name} can hold")
            number = int(np.rint(x))
        lo, hi = RANGES[name]
        if not lo <= number <= hi:
            raise ConversionError(f"{number} is outside {name}'s range {lo} .. {hi}")
        if name == "UInt64":
            as_uint64(out)[0] = number
        else:
            as_int64(out)[0] = number
    return out


__all__ = ["TYPES", "FMI2_NAMES", "OBJECTS", "RANGES", "CODES", "canonical", "slot_kind", "as_int64", "as_uint64",
           "slot_values", "store", "ConversionError", "conversion", "convert"]
