"""
Actuator torques of the paper's motion, a torque limit, and the closed chain in MuJoCo
======================================================================================

The paper's scenario gets masses: link tubes of aluminium (3 mm radius, on spheres of 4-6
and 7-9 cm), a 0.3 kg camera 4 cm above the centre, gravity along -z. The closed chain's
inverse dynamics gives the three actuator torques along the planned motion
(:meth:`~spmkit.robots.SphericalManipulator.inverse_dynamics`), a ``max_torque`` limit
sets the duration, and the plan replayed in MuJoCo (extra ``sim``) follows spmkit's
torques.
"""

from importlib import resources

import matplotlib.pyplot as plt
import numpy as np

from spmkit import Scenario, plan
from spmkit.planner.torques import torque_profile

BODY = """
[robot.body]
proximal_sphere = [0.04, 0.05, 0.06]   # m (one per leg: the links never meet)
distal_sphere = [0.07, 0.08, 0.09]
link_radius = 0.003
unit = "m"
density = 2700.0                       # kg/m^3: the tubes' masses
gravity = [0.0, 0.0, -9.81]

[robot.body.payload]                   # a camera, in the platform frame
mass = 0.3
com = [0.0, 0.0, 0.04]
inertia = [1e-4, 1e-4, 5e-5, 0.0, 0.0, 0.0]
"""
paper = (resources.files("spmkit.scenarios") / "paper.toml").read_text()
text = paper.replace("working_mode = 0\n", "working_mode = 0\n" + BODY, 1)
s = Scenario.from_dict(__import__("tomllib").loads(text))
masses = s.body.mass_model_of(s.robot)
print(f"masses: proximal {[round(b.mass, 4) for b in masses.proximal]} kg, distal "
      f"{[round(b.mass, 4) for b in masses.distal]} kg, platform {masses.platform.mass:.4f} "
      f"kg, payload {masses.payload.mass} kg")

r = plan(s)
prof = torque_profile(r.scenario, r.trajectory)
print(f"the paper's motion ({r.trajectory.duration:g} s): peak torques "
      f"{np.round(prof.peak, 4).tolist()} N m, of which gravity "
      f"{np.round(np.abs(prof.gravity).max(axis=0), 4).tolist()} N m")

# a torque limit and no duration: the shortest plan within it
limited = text.replace("duration = 4.0\n", "").replace("avoidance_duration = 1.0",
                                                       "avoidance_duration = 0.05")
limited = limited.replace("[planner]", "[limits]\nmax_torque = 0.45\n\n[planner]")
fast = plan(Scenario.from_dict(__import__("tomllib").loads(limited)))
row = fast.verification.limits["max_torque"]
print(f"with max_torque = 0.45 N m: {fast.trajectory.duration:.3f} s, verified "
      f"{fast.verification.passed}, peak / limit {row['ratio']:.3f}")
fast_prof = torque_profile(fast.scenario, fast.trajectory)

fig, axes = plt.subplots(2, 1, figsize=(8, 6.5))
for ax, p, title in ((axes[0], prof, f"the paper's motion, {r.trajectory.duration:g} s"),
                     (axes[1], fast_prof, f"max_torque = 0.45 N m: "
                                          f"{fast.trajectory.duration:.3f} s")):
    for j in range(3):
        ax.plot(p.times, p.torque[:, j], label=f"theta{j + 1}")
        ax.plot(p.times, p.gravity[:, j], ls=":", color=f"C{j}")
    ax.set_title(title + " (dotted: gravity)")
    ax.set_ylabel("torque [N m]")
    ax.grid(alpha=0.3)
axes[1].axhline(0.45, color="k", ls="--", lw=0.8)
axes[1].axhline(-0.45, color="k", ls="--", lw=0.8)
axes[1].set_xlabel("time [s]")
axes[0].legend()
fig.tight_layout()

# the plan in MuJoCo: spmkit's torques as feed-forward, a weak PD (10 Hz)
try:
    from spmkit.integrations.mujoco import simulate
    sim = simulate(r.scenario, r.trajectory, timestep=2e-4)
except ImportError:
    print("MuJoCo is not installed (pip install 'spmkit[sim]')")
else:
    d = sim.to_dict()
    print(f"MuJoCo: joint tracking error {d['tracking_error_rad']:.2g} rad over "
          f"{d['duration_s']:g} s, loop closure {d['loop_error_m']:.2g} m, PD torque at most "
          f"{max(d['peak_feedback_nm']):.2g} N m beside {max(d['peak_feedforward_nm']):.3g} N m")
plt.show()
