"""The error type raised for bad user input and unsolvable requests."""

__all__ = ["EvadeError", "SolverError"]


class EvadeError(ValueError):
    """Bad input: the message names the offending field and the problem."""


class SolverError(RuntimeError):
    """A solve that could not reach its tolerance (never a silently wrong field)."""
