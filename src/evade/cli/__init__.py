"""The ``evade`` command line (the top layer): ``run``, ``compare``, ``scenarios``,
``tournament`` and ``bench``."""

from .main import main

__all__ = ["main"]
