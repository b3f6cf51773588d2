"""Validators of user input: one set for every layer (scenario files, shapes, fields, policies).

Each validator takes the value and ``where``, the name of the field being checked (such as
``"pursuers.radius"`` or ``"world.obstacles[2].circle.center"``), and either returns the value
in a plain Python form or raises :class:`~evade.core.errors.EvadeError` with a one-line message
that starts with ``where``::

    pursuers.radius: must be positive, got -0.3

API (stable; other layers build on it):

``show(value) -> str``
    A short TOML-like rendering of a value, for messages.
``type_name(value) -> str``
    ``"a number"``, ``"a string"``, ``"a table"``... for messages.
``is_number(value) -> bool`` / ``is_integer(value) -> bool``
    Python or NumPy real numbers / integers; a ``bool`` is neither.
``number(value, where, *, positive=False, nonnegative=False) -> float``
    A finite real number (optionally > 0 or >= 0).
``integer(value, where, *, minimum=None) -> int``
    An integer (optionally >= ``minimum``); ``4.0`` is not an integer.
``string(value, where) -> str``, ``table(value, where) -> dict``
    A ``str`` / a ``dict`` (a TOML table).
``sequence(value, where) -> list``
    A list, tuple or 1-D-or-more NumPy array, as a list.
``point(value, where, dim=None) -> tuple[float, ...]``
    A point of finite coordinates: 2 or 3 of them when ``dim`` is None, else exactly ``dim``.
``check_keys(d, allowed, where, *, extra="") -> None``
    Every key of the table ``d`` is one of ``allowed``.

The wordings, for reference: ``expected a number, got "1" (a string)``, ``must be finite, got
nan``, ``must be positive, got 0``, ``must be zero or positive, got -1``, ``must be >= 4, got
2``, ``expected a point [x, y], got [1, 2, 3]``, ``unknown key (allowed in [sim]: dt, steps,
seed)``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable

from .errors import EvadeError

__all__ = [
    "check_keys",
    "integer",
    "is_integer",
    "is_number",
    "number",
    "point",
    "sequence",
    "show",
    "string",
    "table",
    "type_name",
]


def show(value) -> str:
    """A short, TOML-like rendering of a value for error messages.

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    str
        ``true``/``false`` for booleans, a JSON string for strings, else the ``repr``
        (cut to 60 characters).

    Examples
    --------
    >>> show(True), show("ring"), show(0.5)
    ('true', '"ring"', '0.5')
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def type_name(value) -> str:
    """The kind of a value in words (``"a number"``, ``"a table"``...), for error messages.

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    str
        ``"a boolean"``, ``"an integer"``, ``"a number"``, ``"a string"``, ``"a table"``,
        ``"a list"``, or the type's name for anything else.
    """
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list | tuple):
        return "a list"
    return type(value).__name__


def _numpy_kind(value) -> str:
    """The dtype kind of a NumPy scalar or array, or ``""`` for anything else."""
    if type(value).__module__ != "numpy":
        return ""
    dtype = getattr(value, "dtype", None)
    return getattr(dtype, "kind", "")


def is_number(value) -> bool:
    """Whether ``value`` is a real number: ``int``, ``float`` or a NumPy int/float scalar.

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    bool
        False for ``bool`` (``True`` is not a number here), strings and complex numbers.
        NaN and infinities are numbers (:func:`number` refuses them).
    """
    if isinstance(value, bool):
        return False
    if isinstance(value, int | float):
        return True
    return _numpy_kind(value) in ("i", "u", "f")  # numpy scalars from Python-built input


def is_integer(value) -> bool:
    """Whether ``value`` is an integer: ``int`` or a NumPy integer scalar (never ``bool``).

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    bool
        False for floats, even integral ones such as ``4.0``.
    """
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    return _numpy_kind(value) in ("i", "u")


def number(value, where: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite real number, as a ``float``.

    Parameters
    ----------
    value : object
        The value to check (see :func:`is_number`).
    where : str
        The field's name, the start of any error message.
    positive : bool
        Require ``value > 0``.
    nonnegative : bool
        Require ``value >= 0``.

    Returns
    -------
    float

    Raises
    ------
    EvadeError
        ``{where}: expected a number, got ...``, ``{where}: must be finite, got ...``,
        ``{where}: must be positive, got ...`` or ``{where}: must be zero or positive, got ...``.

    Examples
    --------
    >>> number(2, "sim.dt", positive=True)
    2.0
    """
    if not is_number(value):
        raise EvadeError(f"{where}: expected a number, got {show(value)} ({type_name(value)})")
    x = float(value)
    if not math.isfinite(x):
        raise EvadeError(f"{where}: must be finite, got {show(value)}")
    if positive and x <= 0:
        raise EvadeError(f"{where}: must be positive, got {show(value)}")
    if nonnegative and x < 0:
        raise EvadeError(f"{where}: must be zero or positive, got {show(value)}")
    return x


def integer(value, where: str, *, minimum: int | None = None) -> int:
    """An integer, as an ``int``.

    Parameters
    ----------
    value : object
        The value to check (see :func:`is_integer`).
    where : str
        The field's name, the start of any error message.
    minimum : int, optional
        The least value allowed.

    Returns
    -------
    int

    Raises
    ------
    EvadeError
        ``{where}: expected an integer, got ...``, or ``{where}: must be positive, got 0``
        (``minimum=1``), ``must be zero or positive`` (``minimum=0``), ``must be >= 4``.

    Examples
    --------
    >>> integer(8, "pursuers.ring.count", minimum=1)
    8
    """
    if not is_integer(value):
        raise EvadeError(f"{where}: expected an integer, got {show(value)} ({type_name(value)})")
    n = int(value)
    if minimum is not None and n < minimum:
        what = {0: "zero or positive", 1: "positive"}.get(minimum, f">= {minimum}")
        raise EvadeError(f"{where}: must be {what}, got {n}")
    return n


def string(value, where: str) -> str:
    """A ``str``.

    Parameters
    ----------
    value : object
        The value to check.
    where : str
        The field's name, the start of any error message.

    Returns
    -------
    str

    Raises
    ------
    EvadeError
        ``{where}: expected a string, got ...``.
    """
    if not isinstance(value, str):
        raise EvadeError(f"{where}: expected a string, got {show(value)} ({type_name(value)})")
    return value


def table(value, where: str) -> dict:
    """A ``dict`` (a TOML table).

    Parameters
    ----------
    value : object
        The value to check.
    where : str
        The field's name, the start of any error message.

    Returns
    -------
    dict
        ``value`` itself.

    Raises
    ------
    EvadeError
        ``{where}: expected a table, got ...``.
    """
    if not isinstance(value, dict):
        raise EvadeError(f"{where}: expected a table, got {show(value)} ({type_name(value)})")
    return value


def sequence(value, where: str) -> list:
    """A list, tuple or NumPy array (of one dimension or more), as a new ``list``.

    Parameters
    ----------
    value : object
        The value to check. Strings and dicts are not sequences here.
    where : str
        The field's name, the start of any error message.

    Returns
    -------
    list
        The items (the rows, for a 2-D array).

    Raises
    ------
    EvadeError
        ``{where}: expected a list, got ...``.
    """
    if type(value).__module__ == "numpy" and getattr(value, "ndim", 0) >= 1:
        return list(value)  # an array from Python-built input
    if not isinstance(value, list | tuple):
        raise EvadeError(f"{where}: expected a list, got {show(value)} ({type_name(value)})")
    return list(value)


_POINT_FORMS = {2: "[x, y]", 3: "[x, y, z]"}


def point(value, where: str, dim: int | None = None) -> tuple[float, ...]:
    """A point of finite coordinates, as a tuple of floats.

    Parameters
    ----------
    value : object
        A list, tuple or 1-D NumPy array of numbers.
    where : str
        The field's name, the start of any error message; a bad coordinate ``k`` is named
        ``{where}[k]``.
    dim : int, optional
        The number of coordinates required; None accepts 2 or 3.

    Returns
    -------
    tuple of float

    Raises
    ------
    EvadeError
        ``{where}: expected a point [x, y], got ...`` (``[x, y] or [x, y, z]`` when ``dim`` is
        None), or the :func:`number` message of a bad coordinate.

    Examples
    --------
    >>> point([1, 2], "evader.start", dim=2)
    (1.0, 2.0)
    """
    dims = (2, 3) if dim is None else (dim,)
    try:
        n = -1 if isinstance(value, str | bytes | dict) else len(value)
    except TypeError:  # no length (a number, a 0-d array...)
        n = -1
    if n not in dims or getattr(value, "ndim", 1) != 1:
        form = " or ".join(_POINT_FORMS.get(d, f"of {d} coordinates") for d in dims)
        raise EvadeError(f"{where}: expected a point {form}, got {show(value)}")
    return tuple(number(x, f"{where}[{k}]") for k, x in enumerate(value))


def check_keys(d: dict, allowed: Iterable[str], where: str, *, extra: str = "") -> None:
    """Raise unless every key of the table ``d`` is one of ``allowed``.

    Parameters
    ----------
    d : dict
        The table (see :func:`table`).
    allowed : iterable of str
        The keys allowed, listed in that order in the message.
    where : str
        The table's name; ``""`` for the top level of a document.
    extra : str
        Appended to the list of allowed keys in the message (e.g. ``" and policy options"``).

    Raises
    ------
    EvadeError
        ``{where}.{key}: unknown key (allowed in [{where}]: a, b, c)``.
    """
    allowed = tuple(allowed)
    for key in d:
        if key not in allowed:
            path = f"{where}.{key}" if where else str(key)
            scope = f"in [{where}]" if where else "at the top level"
            raise EvadeError(f"{path}: unknown key (allowed {scope}: {', '.join(allowed)}{extra})")
