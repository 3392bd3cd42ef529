"""Write ``nominal.toml`` and ``data.csv``: a sample calibration (seeded, reproducible).

The nominal robot is the symmetric SPM with the Agile Eye's arcs given by its axes; the
build has its axes off by up to a degree, its arcs by up to half a degree and its encoder
zeros by up to two degrees; 200 measured poses within +-0.6 rad of home, the readings with
0.01 deg of noise, the orientations with 0.05 deg per axis.  Run:
``python examples/calibration/make_data.py`` (the files beside it are its output).
"""

from pathlib import Path

import numpy as np
import tomli_w
from scipy.spatial.transform import Rotation

from spmkit.calibration import robot_from_parameters
from spmkit.robots import describe
from spmkit.robots.axes import AxesSPM

HERE = Path(__file__).resolve().parent
rng = np.random.default_rng(2026)
b = np.arccos(1 / np.sqrt(3))
ang = np.deg2rad([0.0, 120.0, 240.0])
ring = np.stack([np.sin(b) * np.cos(ang), np.sin(b) * np.sin(ang), np.cos(b) * np.ones(3)], 1)
nominal = AxesSPM(ring * [1, 1, -1], ring, np.pi / 2, np.pi / 2)
d = np.deg2rad
error = np.concatenate([np.r_[rng.normal(0, d(0.7), 4), rng.uniform(-d(0.5), d(0.5), 2),
                              rng.uniform(-d(2), d(2))] for _ in range(3)])
build = robot_from_parameters(nominal, error)
e = rng.uniform(-0.6, 0.6, (400, 3))
q = build.ik(e, 0, on_invalid="nan")
keep = np.flatnonzero(np.isfinite(q).all(axis=1))[:200]
q = q[keep] + rng.normal(0, d(0.01), (len(keep), 3))
rot = Rotation.from_rotvec(rng.normal(0, d(0.05), (len(keep), 3))) * Rotation.from_euler(
    "ZYX", e[keep])
(HERE / "nominal.toml").write_text("# the nominal robot of the sample calibration\n"
                                   + tomli_w.dumps({"units": "rad", "robot": describe(nominal)}))
rows = ["theta1,theta2,theta3,qx,qy,qz,qw"] + [
    ",".join(f"{x:.12g}" for x in (*j, *quat)) for j, quat in zip(q, rot.as_quat(), strict=True)]
(HERE / "data.csv").write_text("\n".join(rows) + "\n")
