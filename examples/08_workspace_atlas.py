"""
A workspace atlas and a geometry sweep
======================================

For one geometry, the working mode's orientation workspace on a grid covering
SO(3): where it is reachable, its KCI and its distance to the legs' singular
set. Then a small sweep over the link arcs: the global conditioning index (the
workspace-averaged KCI of Gosselin & Angeles) and the singularity-free share of
SO(3). ``spmkit atlas`` does the same from the command line, with the planner's
feasibility between random start/goal pairs, and runs large sweeps on Dask.
"""

import numpy as np

from spmkit import SphericalParallelManipulator
from spmkit.atlas import geometry_sweep, sweep_grid, workspace_map
from spmkit.report.atlas_figures import plot_sweep, plot_workspace_map

robot = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
wmap = workspace_map(robot, working_mode=0, points=41)
print({k: round(v, 4) for k, v in wmap.summary().items()})
fig_map = plot_workspace_map(wmap, psi=0.0)

# %%
# The sweep: alpha1 and alpha2 from 40 to 120 degrees, beta and gamma fixed.
grid = sweep_grid({"alpha1": np.linspace(40, 120, 9), "alpha2": np.linspace(40, 120, 9),
                   "beta": 40.0, "gamma": 50.0}, degrees=True)
sweep = geometry_sweep(grid, samples=1024, seed=0)
best = int(np.nanargmax(sweep.gci))
print(f"{len(grid)} geometries in {sweep.wall_time_s:.2f} s; best GCI "
      f"{sweep.gci[best]:.3f} at alpha1, alpha2 = "
      f"{np.rad2deg(grid[best, :2]).round(1).tolist()} deg")
fig_sweep = plot_sweep(sweep)
assert sweep.valid.all() and 0 < sweep.gci[best] <= 1
