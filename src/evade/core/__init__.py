"""Shared basics under every layer: errors, validators, atomic files, tables."""

from .errors import EvadeError, SolverError

__all__ = ["EvadeError", "SolverError"]
