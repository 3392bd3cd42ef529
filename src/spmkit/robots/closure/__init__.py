"""The closure equations of a 3-RRR SPM: one numeric core for every consumer.

:mod:`~spmkit.robots.closure.newton` holds the closure Newton and the regularity
test (the only copies; the tracker's kernels call them too),
:mod:`~spmkit.robots.closure.solver` every solution of the closure (the
all-solution FK of any leg geometry) by the elimination of
:mod:`~spmkit.robots.closure.elimination` and the certified roots of
:mod:`~spmkit.robots.closure.roots`.  Everything is compiled by numba (IEEE
arithmetic, no fast-math) and runs interpreted, with the same arithmetic, where
numba cannot compile.
"""

from .newton import MAX_STEP, SINGULAR_TOL, is_regular, newton, newton_closure, regularity
from .parallel import threads
from .solver import CHUNK, CLOSURE_TOL, ClosureSolver, Solutions

__all__ = ["CHUNK", "CLOSURE_TOL", "MAX_STEP", "SINGULAR_TOL", "ClosureSolver", "Solutions",
           "is_regular", "newton", "newton_closure", "regularity", "threads"]
