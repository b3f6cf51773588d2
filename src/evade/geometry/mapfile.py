"""Reading ROS map_server / nav2 map files: the YAML keys, the image and its cell values.

The pixels are turned into map_server's cell values by :func:`map_cells` (the rule is in
:mod:`evade.geometry.occupancy`'s docstring); :func:`evade.geometry.occupancy.load_map` reads a
map's YAML file with these helpers and returns an
:class:`~evade.geometry.occupancy.OccupancyGrid`.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..core.errors import EvadeError
from ..core.validate import check_memory, number, show

__all__ = ["MAP_BYTES_PER_PIXEL", "MAP_KEYS", "MAP_MODES", "map_cells"]

#: The keys of a map's YAML file; ``mode`` is optional (``trinary``).
MAP_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
#: The modes read (map_server's ``raw`` is refused: its values are not occupancies).
MAP_MODES = ("trinary", "scale")
_REQUIRED = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")

# map_server's cell values
FREE, OCCUPIED, UNKNOWN = 0, 100, -1

#: Estimated bytes per pixel of a map while it is read and its distance tables are built
#: (about 190 measured): a map image larger than the memory bound allows is refused from its
#: header, before its pixels are read (docs/bounds.md).
MAP_BYTES_PER_PIXEL = 256


def map_cells(
    pixels: np.ndarray,
    *,
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.25,
    mode: str = "trinary",
) -> np.ndarray:
    """map_server's cell values of an 8-bit image, in the map's order (row 0 at the bottom).

    Parameters
    ----------
    pixels : ndarray of uint8, shape (rows, cols) or (rows, cols, channels)
        The image as read, top row first: grey (1 channel), grey and alpha (2), RGB (3) or
        RGBA (4).
    negate : bool, default False
        Dark pixels are free (``p = v / 255`` instead of ``(255 - v) / 255``).
    occupied_thresh, free_thresh : float
        ``p > occupied_thresh``: occupied (100); ``p < free_thresh``: free (0).
    mode : {"trinary", "scale"}
        Between the thresholds: unknown (-1), or in ``scale`` mode the linear value in 0..100
        (unknown where the alpha channel is not 255).

    Returns
    -------
    ndarray of int8, shape (rows, cols)

    Examples
    --------
    >>> import numpy as np
    >>> map_cells(np.array([[254, 205], [0, 254]], dtype=np.uint8), free_thresh=0.196).tolist()
    [[100, 0], [0, -1]]
    """
    a = np.asarray(pixels)
    if a.ndim == 2:
        a = a[:, :, None]
    channels = a.shape[2]
    has_alpha = channels in (2, 4)
    colour = a[:, :, : channels - 1] if has_alpha else a
    if mode == "trinary":
        value = a.astype(np.float64).sum(axis=2) / channels  # alpha averaged in
    else:
        value = colour.astype(np.float64).sum(axis=2) / colour.shape[2]
    if negate:
        value = 255.0 - value
    p = (255.0 - value) / 255.0
    out = np.full(p.shape, UNKNOWN, dtype=np.int8)
    if mode == "scale":
        ratio = (p - free_thresh) / (occupied_thresh - free_thresh)
        out[:] = np.rint(ratio * 100.0).clip(0, 100).astype(np.int8)
        if has_alpha:
            out[a[:, :, -1] != 255] = UNKNOWN
    out[p < free_thresh] = FREE
    out[p > occupied_thresh] = OCCUPIED
    return out[::-1].copy()


# -- reading map_server's files ----------------------------------------------------------


def _flag(value, where: str) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    raise EvadeError(f"{where}: expected 0 or 1 (or true/false), got {show(value)}")


def _thresh(value, where: str) -> float:
    x = number(value, where)
    if not 0.0 <= x <= 1.0:
        raise EvadeError(f"{where}: must be in [0, 1], got {show(value)}")
    return x


def _read_image(path: Path) -> np.ndarray:
    """The image as uint8 (rows, cols[, channels]), top row first."""
    from PIL import Image, UnidentifiedImageError

    where = "world.map.image"
    if not path.is_file():
        raise EvadeError(f"{where}: no file {str(path)!r}")
    try:
        with warnings.catch_warnings():  # the memory bound below decides, not Pillow's warning
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            im = Image.open(path)
        with im:
            cols, rows = im.size  # from the header: checked before the pixels are read
            check_memory(
                float(rows) * float(cols) * MAP_BYTES_PER_PIXEL,
                where,
                f"a map of {cols} x {rows} pixels ({path.name})",
            )
            im.load()
            kind = im.mode
            if kind == "1":
                im = im.convert("L")
            elif kind == "P":
                im = im.convert("RGBA" if "transparency" in im.info else "RGB")
            elif kind == "PA":
                im = im.convert("RGBA")
            elif kind not in ("L", "LA", "RGB", "RGBA"):
                raise EvadeError(
                    f"{where}: {path.name} is a {kind} image; expected 8-bit grey or colour "
                    "(PGM or PNG)"
                )
            pixels = np.array(im, dtype=np.uint8)
    except EvadeError:
        raise
    except (
        UnidentifiedImageError,
        Image.DecompressionBombError,
        OSError,
        ValueError,
        SyntaxError,
    ) as exc:
        why = " ".join(str(exc).split()) or type(exc).__name__
        raise EvadeError(f"{where}: cannot read {str(path)!r} as an image ({why})") from None
    return pixels
