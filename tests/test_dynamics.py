"""Inverse dynamics of the closed chain, checked against independent computations: the energy
balance with angular velocities from finite differences of the bodies' frames (built here from
the definitions), the virtual work of gravity, numerical integration of the tube inertias."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, Scenario, SphericalParallelManipulator, plan
from spmkit.errors import InvalidInputError, ScenarioError
from spmkit.robots.body import LegBody
from spmkit.robots.dynamics import MassModel, RigidBody, arc_tube, static_torques

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "paper_dynamics.toml"
GENERAL = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
BODY = LegBody([0.04, 0.05, 0.06], [0.07, 0.08, 0.09], 0.003, "m")
PAYLOAD = RigidBody(0.3, [0.01, -0.005, 0.04], [1e-4, 2e-4, 1.5e-4, 1e-5, 0.0, -2e-5])


def masses(robot, gravity=(0.0, 0.0, -9.81)):
    return MassModel.from_tubes(robot, BODY, 2700.0, gravity=gravity, payload=PAYLOAD)


def motion(robot, n=4001, T=1.0):
    e0 = np.array([0.1, -0.2, 0.15])
    q0 = robot.ik(e0, 0)
    t = np.linspace(0.0, T, n)
    w, a = np.array([3.0, 2.0, 5.0]), 0.3
    q = q0 + a * np.sin(np.outer(t, w))
    qd = a * w * np.cos(np.outer(t, w))
    qdd = -a * w ** 2 * np.sin(np.outer(t, w))
    return t, q, qd, qdd, robot.fk_path(q, e0)


def frames(robot, q, e):
    """The 7 bodies' frames from the definitions: links by (first axis, second axis)."""
    u = np.broadcast_to(robot.base_axes_array, q.shape + (3,))
    w = robot._intermediate_from_theta(q)
    rot = Rotation.from_euler("ZYX", e).as_matrix()
    v = np.einsum("nij,kj->nki", rot, robot._platform_from_matrix(np.eye(3)))

    def frame(a, b):
        y = b - np.sum(a * b, -1, keepdims=True) * a
        y /= np.linalg.norm(y, axis=-1, keepdims=True)
        return np.stack([a, y, np.cross(a, y)], -1)

    return [frame(u[:, i], w[:, i]) for i in range(3)] + [
        frame(w[:, i], v[:, i]) for i in range(3)] + [rot]


@pytest.mark.parametrize("robot", [AgileEye(), GENERAL], ids=["agile-eye", "general"])
def test_the_power_of_the_torques_is_the_rate_of_the_energy(robot):
    m = masses(robot)
    t, q, qd, qdd, e = motion(robot)
    tau = robot.inverse_dynamics(q, qd, qdd, m, poses=e)
    bodies = list(m.proximal) + list(m.distal) + [m.carried]
    h = t[1] - t[0]
    energy = np.zeros(len(t))
    for f, b in zip(frames(robot, q, e), bodies, strict=True):
        # angular velocity by central differences of the frame, kinetic energy about O
        omega = Rotation.from_matrix(f[2:] @ np.swapaxes(f[:-2], -1, -2)).as_rotvec() / (2 * h)
        io = f[1:-1] @ b.inertia_about_origin @ np.swapaxes(f[1:-1], -1, -2)
        kinetic = 0.5 * np.einsum("ni,nij,nj->n", omega, io, omega)
        potential = -b.mass * np.einsum("nij,j,i->n", f[1:-1], b.com, m.gravity)
        energy[1:-1] += kinetic + potential
    power = np.sum(tau * qd, axis=1)[2:-2]
    rate = (energy[3:-1] - energy[1:-3]) / (2 * h)
    scale = np.abs(power).max()
    assert scale > 1e-3
    np.testing.assert_allclose(power, rate, atol=2e-5 * scale)  # O(h^2) of the differences


def test_the_torques_are_lagranges_equations():
    # tau = d/dt (M qdot) - 1/2 qdot^T dM/dq qdot + dV/dq, with M from body rates taken by
    # finite differences of the frames (the FK by Newton): sees the gyroscopic terms too
    robot = GENERAL
    m = masses(robot, gravity=(0.0, 0.0, -9.81))
    bodies = list(m.proximal) + list(m.distal) + [m.carried]
    t = np.array([0.37])
    e0 = np.array([0.1, -0.2, 0.15])
    q0 = robot.ik(e0, 0)
    w, a = np.array([3.0, 2.0, 5.0]), 0.3

    def state(tt):
        return (q0 + a * np.sin(w * tt), a * w * np.cos(w * tt), -a * w ** 2 * np.sin(w * tt))

    q, qd, qdd = state(t[0])
    pose = robot.fk_path(np.array([q0, q]), e0)[-1]

    def fk(qq):
        return robot.refine_fk(qq, pose)[0]

    def mass_matrix(qq, eps=1e-5):
        cols = [[] for _ in bodies]
        for j in range(3):
            dq = eps * np.eye(3)[j]
            plus, minus = (frames(robot, (qq + s * dq)[None], fk(qq + s * dq)[None])
                           for s in (1, -1))
            for b in range(len(bodies)):
                cols[b].append(Rotation.from_matrix(plus[b][0] @ minus[b][0].T).as_rotvec()
                               / (2 * eps))
        here = frames(robot, qq[None], fk(qq)[None])
        out = np.zeros((3, 3))
        for b, body in enumerate(bodies):
            jb = np.array(cols[b]).T  # (3, joint)
            io = here[b][0] @ body.inertia_about_origin @ here[b][0].T
            out += jb.T @ io @ jb
        return out

    def potential(qq):
        here = frames(robot, qq[None], fk(qq)[None])
        return sum(-b.mass * fr[0] @ b.com @ m.gravity for fr, b in zip(here, bodies,
                                                                         strict=True))

    h, d = 1e-4, 1e-4
    (qp, qdp, _), (qm, qdm, _) = state(t[0] + h), state(t[0] - h)
    momentum_rate = (mass_matrix(qp) @ qdp - mass_matrix(qm) @ qdm) / (2 * h)
    dm = [(mass_matrix(q + d * np.eye(3)[k]) - mass_matrix(q - d * np.eye(3)[k])) / (2 * d)
          for k in range(3)]
    dv = [(potential(q + d * np.eye(3)[k]) - potential(q - d * np.eye(3)[k])) / (2 * d)
          for k in range(3)]
    lagrange = momentum_rate - 0.5 * np.array([qd @ dm[k] @ qd for k in range(3)]) + dv
    tau = robot.inverse_dynamics(q, qd, qdd, m, poses=fk(q))
    dynamic = tau - robot.inverse_dynamics(q, 0 * qd, 0 * qdd, m, poses=fk(q))
    assert np.abs(dynamic).max() > 1e-3  # the motion's own torques, not only gravity's
    np.testing.assert_allclose(tau, lagrange, atol=1e-6 * np.abs(dynamic).max())


def test_static_torques_are_the_virtual_work_of_gravity():
    robot = GENERAL
    m = masses(robot)
    e = np.array([0.2, -0.1, 0.3])
    q = robot.ik(e, 0)
    zero = np.zeros(3)
    tau = robot.inverse_dynamics(q, zero, zero, m, poses=e)

    def potential(qq):
        pose = robot.refine_fk(qq, e)[0]
        f = frames(robot, qq[None], pose[None])
        bodies = list(m.proximal) + list(m.distal) + [m.carried]
        return sum(-b.mass * fr[0] @ b.com @ m.gravity for fr, b in zip(f, bodies, strict=True))

    h = 1e-6
    grad = np.array([(potential(q + h * np.eye(3)[k]) - potential(q - h * np.eye(3)[k]))
                     / (2 * h) for k in range(3)])
    np.testing.assert_allclose(tau, grad, atol=1e-8)  # holding torque = dV/dq
    # the payload's moment alone: static_torques of its weight's moment about O
    only = MassModel((RigidBody(),) * 3, (RigidBody(),) * 3, payload=PAYLOAD,
                     gravity=m.gravity)
    c = Rotation.from_euler("ZYX", e).apply(PAYLOAD.com)
    moment = np.cross(c, PAYLOAD.mass * m.gravity)
    np.testing.assert_allclose(robot.inverse_dynamics(q, zero, zero, only, poses=e),
                               static_torques(robot, q, moment, poses=e), atol=1e-12)


def test_batches_are_the_loop_of_single_calls():
    robot = AgileEye()
    m = masses(robot)
    _, q, qd, qdd, e = motion(robot, n=7)
    batch = robot.inverse_dynamics(q.reshape(7, 1, 3), qd.reshape(7, 1, 3),
                                   qdd.reshape(7, 1, 3), m, poses=e.reshape(7, 1, 3))
    one = np.array([robot.inverse_dynamics(q[k], qd[k], qdd[k], m, poses=e[k]) for k in range(7)])
    assert batch.shape == (7, 1, 3)
    np.testing.assert_array_equal(batch[:, 0], one)


def test_a_tube_is_its_numerical_integral():
    r, a, rho, tube = 0.07, 1.9, 2700.0, 0.004
    b = arc_tube(r, a, tube, rho)
    # many points over the tube's volume: the arc's slices, each a disc
    s = (np.arange(4000) + 0.5) / 4000 * a
    rr = (np.arange(40) + 0.5) / 40 * tube
    ph = (np.arange(48) + 0.5) / 48 * 2 * np.pi
    S, RR, PH = np.meshgrid(s, rr, ph, indexing="ij")
    centre = r * np.stack([np.cos(S), np.sin(S), 0 * S], -1)
    radial = np.stack([np.cos(S), np.sin(S), 0 * S], -1)
    z = np.array([0.0, 0.0, 1.0])
    p = centre + RR[..., None] * (np.cos(PH)[..., None] * radial + np.sin(PH)[..., None] * z)
    dm = rho * (r * a / 4000) * (RR * tube / 40 * 2 * np.pi / 48)  # thin-tube volume element
    mass = dm.sum()
    dm, p = dm.ravel(), p.reshape(-1, 3)
    com = dm @ p / mass
    io = np.einsum("n,nij->ij", dm, np.einsum("nk,nk->n", p, p)[:, None, None] * np.eye(3)
                   - p[:, :, None] * p[:, None, :])
    assert b.mass == pytest.approx(mass, rel=1e-6)
    np.testing.assert_allclose(b.com, com, rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(b.inertia_about_origin, io, rtol=1e-3, atol=1e-12)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"mass": -1.0}, "mass"), ({"mass": 1.0, "com": [0, 0]}, "com"),
    ({"mass": 1.0, "inertia": [1, 1, 5, 0, 0, 0]}, "triangle"),
    ({"mass": 1.0, "inertia": [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]}, "symmetric"),
    ({"mass": 1.0, "inertia": [1, 1, np.nan, 0, 0, 0]}, "finite"),
])
def test_unphysical_bodies_are_typed_errors(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        RigidBody(**kwargs)


def test_bad_dynamics_input_is_a_typed_error():
    m = masses(AgileEye())
    with pytest.raises(InvalidInputError, match="MassModel"):
        AgileEye().inverse_dynamics(np.zeros(3), np.zeros(3), np.zeros(3), "masses")
    with pytest.raises(InvalidInputError, match="velocities"):
        AgileEye().inverse_dynamics(np.zeros(3), [np.nan, 0, 0], np.zeros(3), m)
    with pytest.raises(InvalidInputError, match="broadcast"):
        AgileEye().inverse_dynamics(np.zeros((4, 3)), np.zeros((5, 3)), np.zeros(3), m)
    with pytest.raises(InvalidInputError, match="unit to be one of"):
        LegBody(1.0, 1.2, 0.05, "inch", density=1000.0)


def test_the_scenario_file_holds_the_masses_and_round_trips(tmp_path):
    s = Scenario.from_file(SCENARIO)
    m = s.body.mass_model_of(s.robot)
    assert m.payload == RigidBody(0.3, [0.0, 0.0, 0.04], [1e-4, 1e-4, 5e-5, 0, 0, 0])
    np.testing.assert_array_equal(m.gravity, [0.0, 0.0, -9.81])
    assert m.proximal[1].mass == pytest.approx(2700 * np.pi * 0.003 ** 2 * 0.05 * np.pi / 2)
    from spmkit.robots import parse_robot

    assert parse_robot(s.to_dict()["robot"]).body == s.body
    bad = tmp_path / "bad.toml"
    bad.write_text(SCENARIO.read_text().replace("mass = 0.3", "mass = -0.3"))
    with pytest.raises(ScenarioError, match=r"robot\.body\.payload\.mass"):
        Scenario.from_file(bad)


def _with_limit(tmp_path, limit, duration=None):
    text = SCENARIO.read_text().replace("avoidance_duration = 1.0", "avoidance_duration = 0.05")
    text = text.replace("duration = 4.0\n", "" if duration is None else f"duration = {duration}\n")
    p = tmp_path / f"lim{limit}.toml"
    p.write_text(text.replace("[planner]", f"[limits]\nmax_torque = {limit}\n\n[planner]"))
    return p


def test_a_torque_limit_sets_the_duration_and_is_verified(tmp_path):
    from spmkit.planner.torques import torque_profile

    s = Scenario.from_file(_with_limit(tmp_path, 0.45))
    r = plan(s)
    assert r.success and r.verification.passed, r.reason
    row = r.verification.limits["max_torque"]
    assert row["ok"] and max(row["peak_bound"]) <= 0.45 and row["ratio"] > 0.98
    # independently: the torques of the planned motion, sampled 4x more densely
    prof = torque_profile(r.scenario, r.trajectory, rate_hz=4000.0)
    assert np.abs(prof.torque).max() <= 0.45
    # no faster than the base motion within the limit, and the time law is tight
    assert r.trajectory.duration >= s.duration and row["ratio"] > 0.95


def test_a_torque_limit_the_plan_breaks_names_the_joint_and_the_time(tmp_path, capsys):
    from spmkit.cli import main

    r = plan(Scenario.from_file(_with_limit(tmp_path, 0.45, duration=0.3)))
    assert not r.success and "limits.max_torque" in r.reason and "joint 2" in r.reason
    assert "at t = " in r.reason and "keeps the limits from" in r.reason
    # gravity alone beyond the limit: no duration helps, one line
    assert main(["plan", str(_with_limit(tmp_path, 0.2)), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "gravity alone needs more than 0.2 N m on joint 2" in err
    # a torque limit without masses: one line
    text = SCENARIO.read_text().replace("density = 2700.0\n", "")
    text = text.split("[robot.body.payload]")[0] + "[motion]" + text.split("[motion]")[1]
    p = tmp_path / "nomass.toml"
    p.write_text(text.replace("[planner]", "[limits]\nmax_torque = 1.0\n\n[planner]"))
    with pytest.raises(ScenarioError, match=r"limits\.max_torque: needs the masses"):
        Scenario.from_file(p)


@pytest.mark.parametrize(("call", "match"), [
    (lambda: RigidBody(1.0, [0, 0, 0], "abc"), "inertia must be numeric"),
    (lambda: RigidBody(1.0, [0, 0, 0], [1 + 1j, 1, 1, 0, 0, 0]), "real"),
    (lambda: RigidBody(1e9), "at most"),
    (lambda: MassModel(5, (RigidBody(),) * 3), "proximal must be 3"),
    (lambda: MassModel.from_tubes(AgileEye(), None, 2700.0), "LegBody"),
    (lambda: MassModel.from_tubes(AgileEye(), BODY, 2700.0, platform=5), "platform must be"),
    (lambda: MassModel.from_tubes(AgileEye(), BODY, 2700.0, gravity=np.zeros((2, 3))),
     "gravity must be 3"),
    (lambda: LegBody(1.0, 1.2, 0.05, "m", inertias=[1, 2]), "inertias must be a dict"),
    (lambda: arc_tube(-1.0, 1.0, 0.01, 1000.0), "radius"),
    (lambda: AgileEye().inverse_dynamics(np.zeros((4, 3)), np.zeros(3), np.zeros(3),
                                         masses(AgileEye()), poses=np.zeros((5, 3))),
     "do not match"),
    (lambda: AgileEye().inverse_dynamics(AgileEye().ik([0.1, 0.2, 0.3], 0), np.zeros(3),
                                         np.zeros(3), masses(AgileEye()),
                                         poses=[0.4, 0.2, 0.3]), "do not close the legs"),
])
def test_hostile_dynamics_input_is_a_typed_error(call, match):
    with pytest.raises(InvalidInputError, match=match):
        call()


def test_a_torque_limit_without_a_duration_is_met_even_without_detours(tmp_path):
    text = SCENARIO.read_text().split("[[obstacles]]")[0].replace('fk = "neural"',
                                                                  'fk = "exact"')
    text = text.replace("duration = 4.0\n", "").replace("avoidance_duration = 1.0",
                                                        "avoidance_duration = 0.05")
    p = tmp_path / "free.toml"
    p.write_text(text.replace("[planner]", "[limits]\nmax_torque = 0.45\n\n[planner]"))
    r = plan(Scenario.from_file(p))
    assert r.success and r.verification.passed, r.reason
    assert not r.trajectory.detours and r.verification.limits["max_torque"]["bound_ratio"] <= 1


@pytest.mark.parametrize(("edit", "message"), [
    (("density = 2700.0", "density = 1e308"), "robot.body: density must be at most"),
    (("mass = 0.3", "mass = 1e300"), "robot.body.payload: a rigid body's mass"),
    (("density = 2700.0", "density = 0.0"), None),
])
def test_extreme_or_massless_bodies_are_one_line(tmp_path, capsys, edit, message):
    from spmkit.cli import main

    text = SCENARIO.read_text().replace(*edit)
    if message is None:  # massless and weightless: a torque limit cannot choose a duration
        text = text.split("[robot.body.payload]")[0] + "[motion]" + text.split("[motion]")[1]
        text = text.replace("gravity = [0.0, 0.0, -9.81]\n", "").replace("duration = 4.0\n", "")
        text = text.replace("[planner]", "[limits]\nmax_torque = 1.0\n\n[planner]")
        message = "limits.max_torque: the motion needs no torque"
    p = tmp_path / "x.toml"
    p.write_text(text)
    assert main(["plan", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_a_loaded_robot_carries_its_masses():
    # issue 33 section 2: robot.inverse_dynamics(joints, velocities, accelerations) raised
    # TypeError (it wanted the masses that lived on the scenario's body)
    from spmkit.errors import InvalidInputError
    from spmkit.robots import AgileEye, load

    robot = load(ROOT / "examples" / "paper_dynamics.toml")
    assert robot.body is not None and robot == AgileEye()
    rng = np.random.default_rng(4)
    q = robot.ik(rng.uniform(-0.3, 0.3, (50, 3)), 0)
    qd, qdd = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    own = robot.inverse_dynamics(q, qd, qdd)
    given = robot.inverse_dynamics(q, qd, qdd, robot.body.mass_model_of(robot))
    np.testing.assert_array_equal(own, given)
    assert np.abs(own).max() > 1e-3
    with pytest.raises(InvalidInputError, match="carries no masses"):
        AgileEye().inverse_dynamics(q, qd, qdd)
    # the MJCF export takes the robot alone too
    from spmkit.integrations.mujoco import to_mjcf

    assert to_mjcf(robot) == to_mjcf(robot, robot.body.mass_model_of(robot), robot.body,
                                     joint_range=robot.joint_range)


@pytest.mark.parametrize("robot", [AgileEye(), GENERAL], ids=["agile-eye", "general"])
def test_the_compiled_torques_are_the_numpy_twins(robot):
    # the compiled rows (inverse_dynamics wherever numba compiles) against the vectorised
    # numpy path, relative to the conditioning of the closure (|det| of the rows w x v)
    from spmkit.robots import dynamics

    _, q, qd, qdd, e = motion(robot, n=3001)
    m = masses(robot)
    fast = robot.inverse_dynamics(q, qd, qdd, m, poses=e)
    ref = dynamics._torques(robot, m, q, qd, qdd, e)
    w = robot.legs.intermediate_axes(q)
    det = np.abs(np.linalg.det(np.cross(w, robot.legs.platform_axes_of(
        Rotation.from_euler("ZYX", e).as_matrix()))))
    scale = np.abs(ref).max()
    assert np.all(np.abs(fast - ref).max(axis=1) <= 1e-13 * scale / np.minimum(det, 1.0))
    assert np.abs(fast - ref).max() <= 1e-12 * scale / det.min()


def test_a_singular_pose_is_refused_by_both_paths(monkeypatch):
    # every pose singular (the threshold raised above any |det|): both paths refuse it
    from spmkit.robots import dynamics

    robot = AgileEye()
    _, q, qd, qdd, e = motion(robot, n=11)
    m = masses(robot)
    assert np.isfinite(robot.inverse_dynamics(q, qd, qdd, m, poses=e)).all()
    monkeypatch.setattr(dynamics, "SINGULAR_DET", 1e9)
    with pytest.raises(InvalidInputError, match="a pose is singular"):
        robot.inverse_dynamics(q, qd, qdd, m, poses=e)
    with pytest.raises(InvalidInputError, match="a pose is singular"):
        dynamics._torques(robot, m, q, qd, qdd, e)
