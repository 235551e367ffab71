"""ctypes mirrors of kernel.c's structures (checked against the C sizes at load)."""
from __future__ import annotations

import ctypes as c

K_FMI2, K_FMI3, K_TABLE = 1, 2, 5
OP_GET, OP_GATHER, OP_SET, OP_STEP, OP_CONVERT = 1, 2, 3, 4, 5
E_OK, E_SET, E_GET, E_STEP, E_TERMINATE, E_BAD_KIND, E_DISCARD, E_EARLY, E_CONVERT = 0, 1, 2, 3, 4, 6, 9, 10, 11
#: what each error code means, for messages
ERRORS = {E_SET: "setting inputs", E_GET: "getting outputs", E_STEP: "doStep",
          E_BAD_KIND: "an unknown participant kind", E_DISCARD: "a discarded step",
          E_EARLY: "early returns without end", E_CONVERT: "a conversion"}

_d = c.POINTER(c.c_double)
_i64 = c.POINTER(c.c_int64)


class Group(c.Structure):
    _fields_ = [("element", c.c_int32), ("pad", c.c_int32), ("fn", c.c_void_p), ("vr", c.c_void_p),
                ("nvr", c.c_int64), ("nvalues", c.c_int64), ("buf", c.c_void_p), ("slot", c.c_int64)]


class Fmu(c.Structure):
    _fields_ = [("fmi3", c.c_int32), ("pad", c.c_int32), ("instance", c.c_void_p), ("step_fn", c.c_void_p),
                ("status_fn", c.c_void_p), ("inputs", c.c_void_p), ("n_inputs", c.c_int64),
                ("outputs", c.c_void_p), ("n_outputs", c.c_int64), ("flags", c.c_bool * 3),
                ("last_time", c.c_double), ("max_early", c.c_int64), ("early_returns", c.c_int64),
                ("err_group", c.c_int64), ("t_ns", c.c_int64)]


class Table(c.Structure):
    _fields_ = [("times", _i64), ("values", _d), ("n_rows", c.c_int64), ("n_out", c.c_int64),
                ("row", c.c_int64), ("t_ns", c.c_int64)]


class Part(c.Structure):
    _fields_ = [("kind", c.c_int32), ("pad", c.c_int32), ("state", c.c_void_p), ("inp", _d)]


class Op(c.Structure):
    _fields_ = [("code", c.c_int32), ("part", c.c_int32), ("a", c.c_int64), ("b", c.c_int64)]


class Engine(c.Structure):
    _fields_ = [("parts", c.POINTER(Part)), ("n_parts", c.c_int64), ("ops", c.POINTER(Op)),
                ("sections", _i64), ("hyperperiod", c.c_int64), ("master_step_ns", c.c_int64),
                ("outputs", _d), ("n_outputs", c.c_int64), ("pairs", _i64), ("convs", _i64),
                ("err_code", c.c_int32), ("err_part", c.c_int32), ("err_k", c.c_int64), ("err_conv", c.c_int64),
                ("terminated", c.c_int32), ("term_part", c.c_int32)]


def declare(lib) -> None:
    """Prototypes of the exported functions, and a check that the mirrors match the C layout."""
    from cosim.native import NativeUnavailable
    lib.cosim_sizeof.argtypes = [c.c_int32]
    lib.cosim_sizeof.restype = c.c_int64
    for which, struct in ((-1, Engine), (-2, Part), (-3, Op), (-4, Group), (K_FMI2, Fmu), (K_TABLE, Table)):
        if lib.cosim_sizeof(which) != c.sizeof(struct):
            raise NativeUnavailable(f"the compiled engine's {struct.__name__} is {lib.cosim_sizeof(which)} bytes, "
                             f"its Python mirror {c.sizeof(struct)}: kernel.c and structs.py disagree")
    lib.cosim_exchange.argtypes = [c.POINTER(Engine), c.c_int64]
    lib.cosim_exchange.restype = c.c_int
    lib.cosim_inputs.argtypes = [c.POINTER(Engine), c.c_int64]
    lib.cosim_inputs.restype = c.c_int
    lib.cosim_run.argtypes = [c.POINTER(Engine), c.c_int64, c.c_int64, c.c_void_p]
    lib.cosim_run.restype = c.c_int64


def dptr(array) -> "c._Pointer":
    """A double* to a C-contiguous float64 numpy array (the caller keeps the array alive)."""
    if not (array.dtype == "float64" and array.flags.c_contiguous):
        raise TypeError(f"the kernel needs a C-contiguous float64 array, got {array.dtype} "
                        f"(contiguous: {array.flags.c_contiguous})")
    return array.ctypes.data_as(_d)


def i64ptr(array) -> "c._Pointer":
    """An int64_t* to a C-contiguous int64 numpy array (the caller keeps the array alive)."""
    if not (array.dtype == "int64" and array.flags.c_contiguous):
        raise TypeError(f"the kernel needs a C-contiguous int64 array, got {array.dtype} "
                        f"(contiguous: {array.flags.c_contiguous})")
    return array.ctypes.data_as(_i64)
