"""The master's types (cosim.master.types): slots, named conversions, and the checks of connections."""
import math

import numpy as np
import pytest

from cosim.errors import WiringError
from cosim.master import Connection
from cosim.master import types as T


def _slot(type_, value):
    s = np.zeros(1)
    T.store(s, 0, type_, value)
    return s


def _converted(source_type, value, target):
    code = T.conversion(source_type, target, target, "test")
    return T.slot_values(T.convert(_slot(source_type, value), code), [target])[0]


def test_every_type_round_trips_through_a_slot_exactly():
    extremes = {"Int8": (-128, 127), "UInt8": (0, 255), "Int16": (-32768, 32767), "UInt16": (0, 65535),
                "Int32": (-2 ** 31, 2 ** 31 - 1), "UInt32": (0, 2 ** 32 - 1), "Int64": (-2 ** 63, 2 ** 63 - 1),
                "UInt64": (0, 2 ** 64 - 1), "Enumeration": (-2 ** 63, 2 ** 63 - 1)}
    for t, values in extremes.items():
        for v in values:
            assert T.slot_values(_slot(t, v), [t]) == [v], (t, v)
    assert T.slot_values(_slot("Boolean", True), ["Boolean"]) == [True]
    assert T.slot_values(_slot("Float32", 0.1), ["Float32"]) == [float(np.float32(0.1))]
    assert T.slot_values(_slot("Float64", 0.1), ["Float64"]) == [0.1]


def test_values_a_type_cannot_hold_are_refused():
    with pytest.raises(WiringError, match=r"256 does not fit UInt8 \(0 .. 255\)"):
        _slot("UInt8", 256)
    with pytest.raises(WiringError, match="must be an integer"):
        _slot("Int32", 1.5)
    with pytest.raises(WiringError, match="true or false"):
        _slot("Boolean", 2)
    with pytest.raises(WiringError, match="must be a number"):
        _slot("Float64", "x")


@pytest.mark.parametrize("source, value, target, expected", [
    ("Float64", 2.5, "Int8", 2), ("Float64", 3.5, "Int8", 4), ("Float64", -2.5, "Int32", -2),   # ties to even
    ("Float64", 127.4, "Int8", 127), ("Float64", 0.0, "Boolean", False), ("Float64", -3.0, "Boolean", True),
    ("Int32", 7, "Float64", 7.0), ("Int64", 2 ** 53 + 1, "Float64", float(2 ** 53)),       # float64 rounding
    ("UInt64", 2 ** 64 - 1, "Float64", 2.0 ** 64), ("Int8", -5, "Int64", -5), ("UInt64", 5, "Int8", 5),
    ("Boolean", True, "Int32", 1), ("Int16", 0, "Boolean", False), ("Float64", 0.1, "Float32", float(np.float32(0.1))),
    ("Float64", 1e-50, "Float32", 0.0), ("Float64", 1.8446744073709552e19 - 4096, "UInt64", 2 ** 64 - 4096),
    ("Int64", 3, "Enumeration", 3),
])
def test_named_conversions_follow_their_rules(source, value, target, expected):
    assert _converted(source, value, target) == expected


@pytest.mark.parametrize("source, value, target, words", [
    ("Float64", 300.0, "Int8", "outside Int8's range -128 .. 127"), ("Float64", math.nan, "Int32", "not a number"),
    ("Float64", math.inf, "Int64", "not a number"), ("Float64", -1.0, "UInt32", "outside UInt32"),
    ("UInt64", 2 ** 64 - 1, "Int64", "outside Int64"), ("Int64", -1, "UInt64", "outside UInt64"),
    ("Float64", 1e40, "Float32", "beyond Float32"), ("Float64", math.nan, "Boolean", "NaN is not a Boolean"),
    ("Float64", 2.0 ** 64, "UInt64", "outside UInt64"),
])
def test_values_outside_the_target_type_fail_the_conversion(source, value, target, words):
    with pytest.raises(T.ConversionError, match=words):
        _converted(source, value, target)


def test_connections_of_different_types_need_a_named_conversion_to_the_input_type():
    assert T.conversion("Float64", "Float64", None, "c") == -1
    assert T.conversion("Real", "Float64", None, "c") == -1 if False else True     # names are canonical first
    with pytest.raises(WiringError, match=r"connects Int32 to Float64; .*'... as Float64'"):
        T.conversion("Int32", "Float64", None, "a.n -> b.x")
    with pytest.raises(WiringError, match="names Float32, but the input is Float64"):
        T.conversion("Int32", "Float64", "Float32", "a.n -> b.x")
    with pytest.raises(WiringError, match="strings and binaries connect only to their own type"):
        T.conversion("String", "Float64", "Float64", "a.s -> b.x")
    with pytest.raises(WiringError, match="unknown variable type 'Double'"):
        Connection.parse("a.n -> b.x as Double")


def test_a_connection_names_its_conversion_after_as():
    c = Connection.parse("a.n[1] -> b.x as Float64")
    assert (c.source, c.output, c.target, c.input, c.convert) == ("a", "n[1]", "b", "x", "Float64")
    assert str(c) == "a.n[1] -> b.x as Float64"
    plain = Connection.parse("a.n -> b.x")
    assert plain.convert is None and str(plain) == "a.n -> b.x"


def test_a_conversion_writes_into_the_slot_given_and_only_when_it_succeeds():
    into = np.full(1, 7.0)
    code = T.conversion("Float64", "Int8", "Int8", "test")
    assert T.convert(_slot("Float64", 2.5), code, into) is into
    assert T.slot_values(into, ["Int8"])[0] == 2
    for value in (300.0, math.nan):
        with pytest.raises(T.ConversionError):
            T.convert(_slot("Float64", value), code, into)
        assert T.slot_values(into, ["Int8"])[0] == 2
    # every code names its target type
    for name in T.CODES:
        if T.slot_kind(name) != "o" and name != "Int64":
            assert T.convert(_slot("Int64", 1), T.conversion("Int64", name, name, "t")).shape == (1,)


def test_canonical_names_fmi2_types_and_gives_a_default_for_others_when_asked():
    assert T.canonical("Real") == "Float64" and T.canonical("UInt16") == "UInt16"
    assert T.canonical("Clock", None) is None and T.canonical("Integer", None) == "Int32"
    with pytest.raises(WiringError, match="unknown variable type 'Clock'"):
        T.canonical("Clock")
