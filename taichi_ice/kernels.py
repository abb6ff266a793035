"""Compatibility facade: the solver's kernels and slot constants, now in one file per phase
under :mod:`taichi_ice.solver` (read that package's docstring first)."""

from .solver.broadphase import *  # noqa: F401,F403
from .solver.broadphase import k_brute_pairs, k_clear_cells, k_grid_pairs  # noqa: F401
from .solver.hydro import drag_update, hydrostatic_load, vertical_update  # noqa: F401
from .solver.layout import *  # noqa: F401,F403
from .solver.step import (  # noqa: F401
    DUO_GRAIN,
    SHARE_BATCH,
    SHARE_ORDER,
    SOLVE_CHUNK,
    k_advance_duo,
    k_advance_serial,
    k_begin_period,
    k_broadphase,
    k_integrate,
    k_kinetic_energy,
    k_mobilities,
    k_narrowphase,
    k_pre,
    k_report,
    k_solve,
    k_solve_all,
    k_step,
    k_write_floe,
)
from .solver.vessel import AREA_FIX  # noqa: F401
