"""The compiled observation kernels, kept importable here: they live in
:mod:`evade.policies.obskernel` (beside :class:`~evade.policies.observation.Observer`, which
both the environments and the learned policies call)."""

from __future__ import annotations

from ..policies.obskernel import observe, observe_full

__all__ = ["observe", "observe_full"]
