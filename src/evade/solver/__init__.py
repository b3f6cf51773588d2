"""Solvers of the field's linear system: multigrid-preconditioned CG."""

from .multigrid import MGResult, VCycle, build_hierarchy, mg_pcg

__all__ = ["MGResult", "VCycle", "build_hierarchy", "mg_pcg"]
