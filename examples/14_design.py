"""
Design synthesis: the SPM to build for a required workspace, certified
======================================================================

Which arcs and cone angles should a camera head have so that its platform reaches
every orientation within 30 deg of tilt and +-20 deg of torsion, as far from every
singularity as possible? ``spmkit.design.synthesize`` searches the geometry
(differential evolution, then Nelder-Mead, over the design variables and the working
modes) and then *proves* the winner over the continuous workspace: every orientation
reachable in one working mode, and its least KCI at least the reported value. A dense
independent check (random orientations) cannot find a lower one.

The spec here keeps the arcs at 90 deg and designs the cone angles beta and gamma
(the numbered example 13 is the time-optimal profile; this is 14).
"""

import math

import matplotlib.pyplot as plt
import numpy as np
from scipy.spatial.transform import Rotation

from spmkit.design import parse_design, synthesize
from spmkit.report.design import kci_map
from spmkit.rotations import matrix_to_euler, tilt_torsion

spec = parse_design({
    "units": "deg",
    "robot": {"model": "spm", "alpha1": 90, "alpha2": 90, "beta": [20, 60],
              "gamma": [30, 80]},
    "workspace": {"tilt": 30, "torsion": [-20, 20]},
    "design": {"objective": "min_kci", "min_kci": 0.2, "evaluations": 120},
})
result = synthesize(spec, seed=0)
p = {k: math.degrees(v) for k, v in result.parameters.items()}
c = result.certificate
print(f"winner: beta {p['beta']:.2f} deg, gamma {p['gamma']:.2f} deg, working mode "
      f"{result.working_mode}, {result.evaluations} designs evaluated")
print(f"certified: least KCI over the workspace >= {c.value:.4f} (boxes' centres: "
      f"{c.sampled:.4f}; {c.cells} boxes)")

# the independent check: 100 000 uniform random orientations of the workspace
ws = spec.workspace
r = Rotation.random(800_000, random_state=np.random.default_rng(1)).as_matrix()
tt = tilt_torsion(r, ws.axis)
inside = r[(tt[:, 1] <= ws.tilt) & (tt[:, 2] >= ws.torsion[0])
           & (tt[:, 2] <= ws.torsion[1])][:100_000]
kci = result.robot.kci(matrix_to_euler(inside), result.working_mode, on_invalid="nan")
print(f"dense check: {np.isfinite(kci).mean():.0%} reachable, least KCI {np.nanmin(kci):.4f} "
      f">= certified: {bool(np.nanmin(kci) >= c.value)}")

torsions, tilt, phi, k = kci_map(result)
fig, axes = plt.subplots(1, 3, figsize=(10, 3.4), subplot_kw={"projection": "polar"})
for ax, sigma, kk in zip(axes, torsions, k, strict=True):
    mesh = ax.pcolormesh(phi, np.degrees(tilt), kk, shading="auto", vmin=0, vmax=1)
    ax.set_title(f"torsion {math.degrees(sigma):.0f} deg", fontsize=9)
fig.colorbar(mesh, ax=list(axes), shrink=0.8, label="KCI")
fig.suptitle(f"KCI of the designed SPM over its workspace (certified >= {c.value:.3f})")
