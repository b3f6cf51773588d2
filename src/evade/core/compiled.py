"""Whether the optional compiled kernels (Numba, the ``fast`` extra) can be used.

Numba itself is imported only when a kernel is first needed, so ``import evade`` stays light.
"""

import importlib.util

__all__ = ["HAVE_NUMBA"]

HAVE_NUMBA = importlib.util.find_spec("numba") is not None
