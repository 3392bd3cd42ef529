"""03 - Neural forward kinematics: the shipped networks against the exact solver."""

import numpy as np

from spmkit import AgileEye
from spmkit.neural import NeuralFK, Workspace
from spmkit.rotations import geodesic_distance

robot = AgileEye()
poses = Workspace.box().sample(10_000, np.random.default_rng(1))
for kind in ("paper", "levenberg-marquardt", "best"):
    model = NeuralFK.load_default(kind)
    theta = robot.ik(poses, working_mode=3)
    raw = np.rad2deg(geodesic_distance(model.predict(theta, 3), poses))
    refined = geodesic_distance(model.solve(theta, 3), poses)
    print(f"{kind:20s} network RMS {np.sqrt(np.mean(raw**2)):.4f} deg, "
          f"+ refinement max {refined.max():.1e} rad")
