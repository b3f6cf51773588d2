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
    A finite real number of magnitude at most :data:`MAX_MAGNITUDE` (optionally > 0 or >= 0).
``integer(value, where, *, minimum=None, maximum=None) -> int``
    An integer (optionally >= ``minimum``, <= ``maximum``); ``4.0`` is not an integer.
``string(value, where) -> str``, ``table(value, where) -> dict``
    A ``str`` / a ``dict`` (a TOML table).
``sequence(value, where) -> list``
    A list, tuple or 1-D-or-more NumPy array, as a list.
``point(value, where, dim=None) -> tuple[float, ...]``
    A point of finite coordinates: 2 or 3 of them when ``dim`` is None, else exactly ``dim``.
``check_keys(d, allowed, where, *, extra="") -> None``
    Every key of the table ``d`` is one of ``allowed``.
``memory_limit() -> int`` / ``check_memory(nbytes, where, what) -> None``
    The memory bound (:data:`MEMORY_LIMIT`, or the ``EVADE_MEMORY_LIMIT`` environment
    variable in GiB) and the check of an estimate against it, before anything is allocated.

The bounds (docs/bounds.md): every real number is at most :data:`MAX_MAGNITUDE` = 1e12 in
magnitude, so that products of a few of them stay far from overflow; an estimated allocation
above :func:`memory_limit` is refused.

The wordings, for reference: ``expected a number, got "1" (a string)``, ``must be finite, got
nan``, ``must be positive, got 0``, ``must be zero or positive, got -1``, ``must be >= 4, got
2``, ``expected a point [x, y], got [1, 2, 3]``, ``unknown key (allowed in [sim]: dt, steps,
seed)``, ``must be at most 1e+12 in magnitude, got 1e+308 (the bound on every number,
docs/bounds.md)``, ``needs about 16 GiB, more than the memory bound of 4 GiB``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable

from .errors import EvadeError

__all__ = [
    "MAX_MAGNITUDE",
    "MEMORY_LIMIT",
    "check_keys",
    "check_memory",
    "integer",
    "is_integer",
    "is_number",
    "memory_limit",
    "number",
    "point",
    "sequence",
    "show",
    "string",
    "table",
    "type_name",
]

#: The largest magnitude of any real number given as input (coordinates, radii, speeds, gains,
#: the field's C, q, g, policy options): products of a few such numbers stay finite.
MAX_MAGNITUDE = 1e12

#: The default memory bound in bytes (4 GiB): an input whose estimated allocation exceeds it is
#: refused before anything is allocated. The environment variable ``EVADE_MEMORY_LIMIT`` (in
#: GiB) replaces it.
MEMORY_LIMIT = 4 * 2**30

_GIB = 2**30


def show(value) -> str:
    """A short, TOML-like rendering of a value for error messages.

    Parameters
    ----------
    value : object
        Anything.

    Returns
    -------
    str
        ``true``/``false`` for booleans, a JSON string for strings, an integer of 17 digits
        or more in three significant digits (``1e+400``), else the ``repr`` (cut to 60
        characters).

    Examples
    --------
    >>> show(True), show("ring"), show(0.5)
    ('true', '"ring"', '0.5')
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, int) and abs(value) >= 10**16:  # too long to read: 9.22e+18
        digits = str(abs(value))
        head = (digits[0] + "." + digits[1:3]).rstrip("0").rstrip(".")
        return f"{'-' if value < 0 else ''}{head}e+{len(digits) - 1}"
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
        ``{where}: must be at most 1e+12 in magnitude, got ...`` (:data:`MAX_MAGNITUDE`),
        ``{where}: must be positive, got ...`` or ``{where}: must be zero or positive, got ...``.

    Examples
    --------
    >>> number(2, "sim.dt", positive=True)
    2.0
    >>> try:
    ...     number(1e308, "field.g")
    ... except EvadeError as exc:
    ...     print(str(exc).split(" (")[0])
    field.g: must be at most 1e+12 in magnitude, got 1e+308
    """
    if not is_number(value):
        raise EvadeError(f"{where}: expected a number, got {show(value)} ({type_name(value)})")
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the floats
        x = math.inf if value > 0 else -math.inf
    else:
        if not math.isfinite(x):
            raise EvadeError(f"{where}: must be finite, got {show(value)}")
    if abs(x) > MAX_MAGNITUDE:
        raise EvadeError(
            f"{where}: must be at most {MAX_MAGNITUDE:g} in magnitude, got "
            f"{show(int(value)) if is_integer(value) else format(x, '.6g')} "
            "(the bound on every number, docs/bounds.md)"
        )
    if positive and x <= 0:
        raise EvadeError(f"{where}: must be positive, got {show(value)}")
    if nonnegative and x < 0:
        raise EvadeError(f"{where}: must be zero or positive, got {show(value)}")
    return x


def integer(value, where: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer, as an ``int``.

    Parameters
    ----------
    value : object
        The value to check (see :func:`is_integer`).
    where : str
        The field's name, the start of any error message.
    minimum : int, optional
        The least value allowed.
    maximum : int, optional
        The largest value allowed.

    Returns
    -------
    int

    Raises
    ------
    EvadeError
        ``{where}: expected an integer, got ...``, or ``{where}: must be positive, got 0``
        (``minimum=1``), ``must be zero or positive`` (``minimum=0``), ``must be >= 4``,
        ``must be <= 1000`` (``maximum``).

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
        raise EvadeError(f"{where}: must be {what}, got {show(n)}")
    if maximum is not None and n > maximum:
        raise EvadeError(f"{where}: must be <= {maximum}, got {show(n)}")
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
        ``{where}: expected a string, got ...``, or text that no file can hold (a lone
        surrogate, which UTF-8 cannot encode).
    """
    if not isinstance(value, str):
        raise EvadeError(f"{where}: expected a string, got {show(value)} ({type_name(value)})")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        bad = value[exc.start : exc.end]
        raise EvadeError(
            f"{where}: not valid Unicode text: {bad!r} at {exc.start} (a lone surrogate) "
            "cannot be written to a file"
        ) from None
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


def memory_limit() -> int:
    """The memory bound in bytes: ``EVADE_MEMORY_LIMIT`` (GiB) if set, else :data:`MEMORY_LIMIT`.

    Returns
    -------
    int

    Raises
    ------
    EvadeError
        ``EVADE_MEMORY_LIMIT: expected a positive number of GiB, got ...``.
    """
    text = os.environ.get("EVADE_MEMORY_LIMIT", "").strip()
    if not text:
        return int(MEMORY_LIMIT)
    try:
        gib = float(text)
    except ValueError:
        gib = math.nan
    if not (math.isfinite(gib) and 0 < gib <= MAX_MAGNITUDE):
        raise EvadeError(f"EVADE_MEMORY_LIMIT: expected a positive number of GiB, got {text!r}")
    return int(gib * _GIB)


def _gib(nbytes: float) -> str:
    return f"{nbytes / _GIB:.3g} GiB"


def check_memory(nbytes: float, where: str, what: str) -> None:
    """Raise unless an estimated allocation of ``nbytes`` fits in :func:`memory_limit`.

    Parameters
    ----------
    nbytes : float
        The estimate (it may be huge, or infinite, for absurd input).
    where : str
        The field to change, the start of the message.
    what : str
        What needs the memory, e.g. ``"a field grid of 2147483648 x 2147483648 cells"``.

    Raises
    ------
    EvadeError
        ``{where}: {what} needs about 16 GiB, more than the memory bound of 4 GiB (set
        EVADE_MEMORY_LIMIT in GiB to raise it; docs/bounds.md)``, or ``needs far more than``.

    Examples
    --------
    >>> check_memory(2**20, "field.cells", "a grid of 1024 cells")
    """
    limit = memory_limit()
    if not nbytes <= limit:  # also NaN
        need = f"about {_gib(nbytes)}, more" if nbytes < 1e30 else "far more"
        raise EvadeError(
            f"{where}: {what} needs {need} than the memory bound of {_gib(limit)} (set "
            "EVADE_MEMORY_LIMIT in GiB to raise it; docs/bounds.md)"
        )
