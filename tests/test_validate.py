"""The shared validators of evade.core.validate: what each accepts, refuses, and says."""

import math

import numpy as np
import pytest

from evade.core.errors import EvadeError
from evade.core.validate import (
    check_keys,
    integer,
    is_integer,
    is_number,
    number,
    point,
    sequence,
    show,
    string,
    table,
    type_name,
)


def test_show_and_type_name():
    assert show(True) == "true" and show(False) == "false"
    assert show("ring") == '"ring"'
    assert show(0.5) == "0.5"
    long = show(list(range(100)))
    assert len(long) == 60 and long.endswith("...")
    assert type_name(True) == "a boolean"
    assert type_name(3) == "an integer"
    assert type_name(3.0) == "a number"
    assert type_name("x") == "a string"
    assert type_name({}) == "a table"
    assert type_name([]) == type_name(()) == "a list"
    assert type_name(None) == "NoneType"


@pytest.mark.parametrize("value", [1, 1.5, -2, np.float64(0.5), np.int32(3), np.uint8(2)])
def test_is_number_accepts(value):
    assert is_number(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), "1", None, 1j, [1], {}])
def test_is_number_refuses(value):
    assert not is_number(value)


def test_is_integer():
    assert is_integer(3) and is_integer(np.int64(3)) and is_integer(np.uint16(3))
    assert not is_integer(True)
    assert not is_integer(3.0)
    assert not is_integer(np.float64(3.0))
    assert not is_integer("3")


def test_number_values():
    assert number(2, "a") == 2.0 and isinstance(number(2, "a"), float)
    assert number(np.float32(0.25), "a") == 0.25
    assert number(0, "a", nonnegative=True) == 0.0
    assert number(-1.5, "a") == -1.5


@pytest.mark.parametrize(
    ("value", "kw", "message"),
    [
        (True, {}, r"^sim\.dt: expected a number, got true \(a boolean\)$"),
        ("0.1", {}, r'^sim\.dt: expected a number, got "0\.1" \(a string\)$'),
        (math.nan, {}, r"^sim\.dt: must be finite, got nan$"),
        (math.inf, {}, r"^sim\.dt: must be finite, got inf$"),
        (-math.inf, {"nonnegative": True}, r"^sim\.dt: must be finite"),
        (0, {"positive": True}, r"^sim\.dt: must be positive, got 0$"),
        (-0.3, {"positive": True}, r"^sim\.dt: must be positive, got -0\.3$"),
        (-1, {"nonnegative": True}, r"^sim\.dt: must be zero or positive, got -1$"),
    ],
)
def test_number_refuses(value, kw, message):
    with pytest.raises(EvadeError, match=message):
        number(value, "sim.dt", **kw)


def test_integer():
    assert integer(4, "field.cells", minimum=4) == 4
    assert type(integer(np.int64(7), "n")) is int
    with pytest.raises(EvadeError, match=r"^n: expected an integer, got 4\.0 \(a number\)$"):
        integer(4.0, "n")
    with pytest.raises(EvadeError, match=r"^n: expected an integer, got true \(a boolean\)$"):
        integer(True, "n")
    with pytest.raises(EvadeError, match=r"^n: must be positive, got 0$"):
        integer(0, "n", minimum=1)
    with pytest.raises(EvadeError, match=r"^n: must be zero or positive, got -1$"):
        integer(-1, "n", minimum=0)
    with pytest.raises(EvadeError, match=r"^field\.cells: must be >= 4, got 2$"):
        integer(2, "field.cells", minimum=4)


def test_string_and_table():
    assert string("x", "name") == "x"
    with pytest.raises(EvadeError, match=r"^name: expected a string, got 3 \(an integer\)$"):
        string(3, "name")
    d = {"a": 1}
    assert table(d, "sim") is d
    with pytest.raises(EvadeError, match=r"^sim: expected a table, got \[1\] \(a list\)$"):
        table([1], "sim")


def test_sequence():
    assert sequence((1, 2), "xs") == [1, 2]
    rows = sequence(np.zeros((3, 2)), "xs")
    assert len(rows) == 3 and rows[0].shape == (2,)
    for bad in ("ab", {"a": 1}, 3, np.float64(1.0)):
        with pytest.raises(EvadeError, match=r"^xs: expected a list, got "):
            sequence(bad, "xs")


def test_point():
    assert point([1, 2], "p") == (1.0, 2.0)
    assert point((1, 2, 3), "p") == (1.0, 2.0, 3.0)
    assert point(np.array([1.5, 2.5]), "p", dim=2) == (1.5, 2.5)
    assert all(type(c) is float for c in point(np.array([1, 2]), "p"))
    with pytest.raises(EvadeError, match=r"^evader\.start: expected a point \[x, y\], got "):
        point([1, 2, 3], "evader.start", dim=2)
    with pytest.raises(EvadeError, match=r"^p: expected a point \[x, y, z\], got \[1, 2\]$"):
        point([1, 2], "p", dim=3)
    with pytest.raises(EvadeError, match=r"^p: expected a point \[x, y\] or \[x, y, z\]"):
        point([1], "p")
    for bad in ("12", b"12", {"x": 1, "y": 2}, 5, np.float64(1.0), np.zeros((2, 2))):
        with pytest.raises(EvadeError, match=r"^p: expected a point"):
            point(bad, "p", dim=2)
    with pytest.raises(EvadeError, match=r"^p\[1\]: must be finite, got nan$"):
        point([0, math.nan], "p")
    with pytest.raises(EvadeError, match=r'^p\[0\]: expected a number, got "1" \(a string\)$'):
        point(["1", 2], "p")
    with pytest.raises(EvadeError, match=r"^p\[0\]: expected a number, got true"):
        point([True, 2], "p")


def test_check_keys():
    check_keys({"dt": 1, "steps": 2}, ("dt", "steps", "seed"), "sim")
    with pytest.raises(
        EvadeError, match=r"^sim\.dtt: unknown key \(allowed in \[sim\]: dt, steps\)$"
    ):
        check_keys({"dtt": 1}, ("dt", "steps"), "sim")
    with pytest.raises(EvadeError, match=r"^nme: unknown key \(allowed at the top level: name"):
        check_keys({"nme": 1}, ["name"], "")
    with pytest.raises(EvadeError, match=r"and options\)$"):
        check_keys({"x": 1}, ("a",), "evader", extra=" and options")


def test_errors_are_value_errors():
    with pytest.raises(ValueError, match="^q: "):
        number(None, "q")
