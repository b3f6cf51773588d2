"""Whether the optional compiled kernels (Numba, the ``fast`` extra) can be used.

Numba itself is imported only when a kernel is first needed, so ``import evade`` stays light.
"""

import importlib.util

__all__ = ["HAVE_NUMBA", "kernels"]

HAVE_NUMBA = importlib.util.find_spec("numba") is not None

_LOADED: dict = {}


def kernels(module: str):
    """The compiled-kernel module ``module`` (its full dotted name), imported on first use and
    then looked up in a dict: hot paths call this every step, where an ``import`` statement
    inside the function would cost a microsecond each time."""
    m = _LOADED.get(module)
    if m is None:
        import importlib

        m = _LOADED[module] = importlib.import_module(module)
    return m
