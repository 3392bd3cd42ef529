"""
Plan the paper's example
========================

The bundled scenario of the paper's Sec. 8: three obstacles and singular
points on the straight path; the planner's detours of Eq. (16), and the base
and planned paths in Euler space (the paper's Fig. 12).  Then the same
scenario within motion limits and without a duration.
"""

from importlib import resources

from spmkit import Scenario, plan

path = resources.files("spmkit.scenarios") / "paper.toml"
result = plan(Scenario.from_file(str(path)))
print("success:", result.success, "| FK:", result.fk, f"| {result.wall_time:.2f} s")
for d in result.detours:
    a, b, g = d.weights
    print(f"t0* = {d.start_time:.2f} s  L = {d.amplitude:g}  alpha = {a:.4f}  beta = {b:.4f}  "
          f"gamma = {g:.5f}  mean KCI = {d.mean_kci:.4f}  ({d.conflict})")
print("min KCI", round(result.stats.min_kci, 4), "mean KCI", round(result.stats.mean_kci, 4))
assert result.success

# the same scenario within motion limits and without a duration: the shortest plan that
# keeps them (the detours' peaks included, exact), found and then slowed down
import tomllib  # noqa: E402

text = path.read_text().replace("duration = 4.0\n", "") + (
    "\n[limits]\nmax_velocity = 0.5\nmax_acceleration = 0.4\nmax_jerk = 0.7\n")
limited = plan(Scenario.from_dict(tomllib.loads(text)))
ratios = ", ".join(f"{k.removeprefix('max_')} {v['ratio']:.3f}"
                   for k, v in limited.verification.limits.items())
print(f"within 0.5 rad/s, 0.4 rad/s^2, 0.7 rad/s^3: {limited.trajectory.duration:.2f} s, "
      f"verified {limited.success}, peak / limit: {ratios}")
assert limited.success

from spmkit.report.figures import plot_kci, plot_path_3d  # noqa: E402

fig = plot_path_3d(result)
fig_kci = plot_kci(result)
