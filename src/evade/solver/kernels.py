"""The compiled solver kernels under their former module name (a re-export, kept so that
``from evade.solver import kernels`` goes on working). Imported only when Numba is there.

The kernels now live by dimension:

- :mod:`evade.solver.nb_common`: the ``_jit``/``_fast`` decorators and the kernels both
  dimensions share (``nb_dot``, ``nb_cg_step``, ``nb_direction``, ``_chol_solve``,
  ``_merge_boxes``, ``_invert_boxes``);
- :mod:`evade.solver.nb_plane`: the 2-D multigrid kernels (``nb_matvec`` … ``nb_coarsen``,
  ``nb_sweep``, ``nb_residual_restrict``, ``nb_vcycle``, ``nb_pcg_iterate``,
  ``nb_coarsen_box``, ``nb_update_levels``, ``nb_start``);
- :mod:`evade.solver.nb_space`: the 3-D multigrid kernels (``nb_rbgs3``, ``nb_sweeps3``,
  ``nb_residual3``, ``nb_matvec_dot3``, ``nb_restrict3``, ``nb_prolong_add3``,
  ``nb_residual_restrict3``, ``nb_coarsen_box3``, ``nb_coarsen3``, ``nb_vcycle3``,
  ``nb_pcg_iterate3``, ``nb_start3``, ``nb_update_levels3``).

The field kernels that used to be here as well (extension, sampling, arg-max, warm start,
solution arrays) belong to the layer above and are not re-exported (the solver does not
import the fields): :mod:`evade.fields.nb_plane` has ``nb_extend``, ``nb_window_sample``,
``nb_window_sample_at``, ``nb_argmax_where``, ``nb_extrapolate``, ``nb_fill_uncovered``,
``nb_equilibrium`` and ``nb_solution_arrays``; :mod:`evade.fields.nb_space` has
``nb_extend3``, ``nb_fill_uncovered3`` and ``nb_sample3``.
"""

from .nb_common import _chol_solve as _chol_solve
from .nb_common import _fast as _fast
from .nb_common import _invert_boxes as _invert_boxes
from .nb_common import _jit as _jit
from .nb_common import _merge_boxes as _merge_boxes
from .nb_common import nb_cg_step, nb_direction, nb_dot
from .nb_plane import _half_row as _half_row
from .nb_plane import _residual_at as _residual_at
from .nb_plane import (
    nb_coarsen,
    nb_coarsen_box,
    nb_matvec,
    nb_matvec_dot,
    nb_pcg_iterate,
    nb_prolong_add,
    nb_rbgs,
    nb_residual,
    nb_residual_restrict,
    nb_restrict,
    nb_start,
    nb_sweep,
    nb_update_levels,
    nb_vcycle,
)
from .nb_space import _fsum3 as _fsum3
from .nb_space import _half_plane3 as _half_plane3
from .nb_space import _row3 as _row3
from .nb_space import (
    nb_coarsen_box3,
    nb_matvec_dot3,
    nb_prolong_add3,
    nb_rbgs3,
    nb_residual3,
    nb_residual_restrict3,
    nb_restrict3,
    nb_sweeps3,
)

__all__ = [
    "nb_cg_step",
    "nb_coarsen",
    "nb_coarsen_box",
    "nb_coarsen_box3",
    "nb_direction",
    "nb_dot",
    "nb_matvec",
    "nb_matvec_dot",
    "nb_matvec_dot3",
    "nb_pcg_iterate",
    "nb_prolong_add",
    "nb_prolong_add3",
    "nb_rbgs",
    "nb_rbgs3",
    "nb_residual",
    "nb_residual3",
    "nb_residual_restrict",
    "nb_residual_restrict3",
    "nb_restrict",
    "nb_restrict3",
    "nb_start",
    "nb_sweep",
    "nb_sweeps3",
    "nb_update_levels",
    "nb_vcycle",
]
