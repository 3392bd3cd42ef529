"""
Neural forward kinematics
=========================

The three shipped networks against the exact solver on 10 000 poses of the
workspace: the raw network's error, and the Newton refinement that makes
it exact.
"""

import numpy as np

from spmkit import AgileEye
from spmkit.neural import NeuralFK, Workspace
from spmkit.rotations import geodesic_distance

robot = AgileEye()
poses = Workspace.box().sample(10_000, np.random.default_rng(1))
errors = {}
for kind in ("paper", "levenberg-marquardt", "best"):
    model = NeuralFK.load_default(kind)
    theta = robot.ik(poses, working_mode=3)
    raw = np.rad2deg(geodesic_distance(model.predict(theta, 3), poses))
    refined = geodesic_distance(model.solve(theta, 3), poses)
    print(f"{kind:20s} network RMS {np.sqrt(np.mean(raw**2)):.4f} deg, "
          f"+ refinement max {refined.max():.1e} rad")
    errors[kind] = raw

# %%
# The raw networks' geodesic errors (the refinement removes them).
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
bins = np.logspace(-5, 1, 61)
for kind, raw in errors.items():
    ax.hist(raw, bins=bins, histtype="step", label=kind)
ax.set(xscale="log", xlabel="network error [deg]", ylabel="poses")
ax.legend()
