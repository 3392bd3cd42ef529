"""The closed chain in MuJoCo (extra ``sim``): its kinematics is spmkit's FK, spmkit's torques
drive its forward simulation along the motion, its contacts agree with the interference
distance."""

from pathlib import Path

import numpy as np
import pytest

from spmkit import AgileEye, Scenario, SphericalParallelManipulator
from spmkit.integrations.mujoco import JOINT_ORDER, configuration, joint_velocities, to_mjcf
from spmkit.robots.body import LegBody
from spmkit.robots.dynamics import MassModel, RigidBody
from spmkit.rotations import geodesic_distance, matrix_to_euler

mujoco = pytest.importorskip("mujoco")
ROOT = Path(__file__).resolve().parents[1]
GENERAL = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
BODY = LegBody([0.04, 0.05, 0.06], [0.07, 0.08, 0.09], 0.003, "m")
PAYLOAD = RigidBody(0.3, [0.01, -0.005, 0.04], [1e-4, 2e-4, 1.5e-4, 1e-5, 0.0, -2e-5])


def model(robot, body=BODY, **kw):
    masses = MassModel.from_tubes(robot, body, 2700.0, gravity=[0.0, 0.0, -9.81],
                                  payload=PAYLOAD)
    xml = to_mjcf(robot, masses, body, **kw)
    m = mujoco.MjModel.from_xml_string(xml)
    assert tuple(m.joint(j).name for j in range(m.njnt)) == JOINT_ORDER
    return m, mujoco.MjData(m), masses


def motion(robot, t):
    e0 = np.array([0.1, -0.2, 0.15])
    q0 = robot.ik(e0, 0)
    w, a = np.array([3.0, 2.0, 5.0]), 0.3
    q = q0 + a * np.sin(np.outer(t, w))
    return q, a * w * np.cos(np.outer(t, w)), -a * w ** 2 * np.sin(np.outer(t, w)), e0


@pytest.mark.parametrize("robot", [AgileEye(), GENERAL], ids=["agile-eye", "general"])
def test_the_platform_in_mujoco_is_the_fk_and_the_loops_close(robot):
    m, d, _ = model(robot)
    t = np.linspace(0, 1, 201)
    q, _, _, e0 = motion(robot, t)
    e = robot.fk_path(q, e0)
    qpos = configuration(robot, q, e)
    for k in range(len(t)):
        d.qpos[:] = qpos[k]
        mujoco.mj_forward(m, d)
        got = matrix_to_euler(d.body("platform").xmat.reshape(3, 3))
        assert geodesic_distance(got, e[k]) <= 1e-6
        assert np.abs(d.efc_pos[:d.ne]).max() <= 1e-12  # MuJoCo's own loop closure


@pytest.mark.parametrize("robot", [AgileEye(), GENERAL], ids=["agile-eye", "general"])
def test_spmkits_torques_drive_mujoco_along_the_motion(robot):
    m, d, masses = model(robot, timestep=1e-4)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # the legs' tubes overlap here
    h = m.opt.timestep
    t = np.arange(0.0, 1.0 + h / 2, h)
    q, qd, _, e0 = motion(robot, t)
    e = robot.fk_path(q, e0)
    # the torque over each step: at its midpoint (RK4 holds the control over the step)
    qm, qdm, qddm, _ = motion(robot, t[:-1] + h / 2)
    tau = robot.inverse_dynamics(qm, qdm, qddm, masses, poses=robot.fk_path(qm, e0))
    kp, kd = 0.05, 0.002  # N m/rad, N m s/rad: weak (0.05 x 1e-3 rad = 5e-5 N m)
    d.qpos[:] = configuration(robot, q[:1], e[:1])[0]
    d.qvel[:] = joint_velocities(robot, q[:1], qd[:1], e[:1])[0]
    act = [m.joint(f"theta{i}").qposadr[0] for i in (1, 2, 3)]
    worst = pose_gap = 0.0
    for k in range(len(t) - 1):
        d.ctrl[:] = tau[k] + kp * (q[k] - d.qpos[act]) + kd * (qd[k] - d.qvel[act])
        mujoco.mj_step(m, d)
        worst = max(worst, float(np.abs(d.qpos[act] - q[k + 1]).max()))
        if k % 250 == 0:  # MuJoCo's platform is spmkit's FK of MuJoCo's joints
            fk = robot.refine_fk(d.qpos[act], e[k + 1])[0]
            pose_gap = max(pose_gap, float(geodesic_distance(
                matrix_to_euler(d.body("platform").xmat.reshape(3, 3)), fk)))
    print(f"worst joint error {worst:.3g} rad, platform vs FK {pose_gap:.3g} rad")
    assert worst < 5e-4, worst  # (the issue asks 1e-3)
    assert pose_gap < 1e-6, pose_gap
    assert np.abs(tau).max() > 0.02  # a motion that needs torque (400x the PD at 1e-3 rad)


def test_without_spmkits_torques_mujoco_does_not_follow():
    # the same loop with the gravity torque only: the joints leave the motion
    robot = AgileEye()
    m, d, masses = model(robot)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    h = m.opt.timestep
    t = np.arange(0.0, 0.3, h)
    q, qd, qdd, e0 = motion(robot, t)
    e = robot.fk_path(q, e0)
    grav = robot.inverse_dynamics(q, 0 * qd, 0 * qdd, masses, poses=e)
    d.qpos[:] = configuration(robot, q[:1], e[:1])[0]
    d.qvel[:] = joint_velocities(robot, q[:1], qd[:1], e[:1])[0]
    for k in range(len(t) - 1):
        d.ctrl[:] = grav[k]
        mujoco.mj_step(m, d)
    assert np.abs(d.qpos[[0, 3, 5]] - q[-1]).max() > 1e-2


def test_mujoco_contacts_agree_with_the_interference_distance():
    robot = AgileEye()
    body = LegBody(0.05, 0.065, 0.004, "m")  # one sphere per link kind: the legs can touch
    m, d, _ = model(robot, body)
    rng = np.random.default_rng(4)
    e = rng.uniform(-0.9, 0.9, (400, 3))
    q = robot.ik(e, 0, on_invalid="nan")
    ok = np.isfinite(q).all(axis=1)
    e, q = e[ok], q[ok]
    dist = body.interference_distance(robot, e, 0)
    sure = np.abs(dist) > 2e-4  # the capsule chords stay within 2 % of the tube radius
    qpos = configuration(robot, q, e)
    agree = 0
    for k in np.flatnonzero(sure):
        d.qpos[:] = qpos[k]
        mujoco.mj_forward(m, d)
        agree += int((d.ncon > 0) == (dist[k] < 0))
    n = int(sure.sum())
    assert n > 100 and (dist[sure] < 0).any() and (dist[sure] > 0).any()
    assert agree == n


def test_export_mjcf_writes_a_model_with_the_names_other_tools_use(tmp_path, capsys):
    from spmkit.cli import main

    out = tmp_path / "robot.xml"
    scenario = ROOT / "examples" / "paper_dynamics.toml"
    assert main(["export-mjcf", str(scenario), "--out", str(out)]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    d = mujoco.MjData(m)
    assert [m.actuator(i).name for i in range(m.nu)] == ["theta1", "theta2", "theta3"]
    assert m.body("platform") is not None and m.nkey == 1 and m.key(0).name == "start"
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    s = Scenario.from_file(scenario)
    np.testing.assert_allclose(d.qpos[[0, 3, 5]], s.start, atol=1e-15)
    assert geodesic_distance(matrix_to_euler(d.body("platform").xmat.reshape(3, 3)),
                             s.initial_pose) <= 1e-9
    assert np.abs(d.efc_pos[:d.ne]).max() <= 1e-12 and d.ncon == 0
    assert m.nsite >= len(s.obstacles) + len(s.singular_points)
    capsys.readouterr()
    # a scenario without masses: one line, exit 2, nothing written
    bad = tmp_path / "bad.xml"
    assert main(["export-mjcf", str(ROOT / "src/spmkit/scenarios/paper.toml"), "--out",
                 str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs the masses" in err and not bad.exists()


def test_spmkit_simulate_replays_the_paper_motion_in_mujoco(tmp_path, capsys):
    import json

    from spmkit.cli import main

    out = tmp_path / "sim"
    scenario = ROOT / "examples" / "paper_dynamics.toml"
    assert main(["simulate", str(scenario), "--out", str(out), "--timestep", "2e-4",
                 "--json", "--quiet"]) == 0
    row = json.loads(capsys.readouterr().out)
    sim = row["simulation"]
    assert sim["tracking_error_rad"] < 1e-4 and sim["pose_gap_rad"] < 1e-4
    assert sim["contact_steps"] == 0 and sim["steps"] == 20000
    # the PD is weak beside spmkit's feed-forward torques
    assert max(sim["peak_feedback_nm"]) < 0.02 * max(sim["peak_feedforward_nm"])
    doc = json.loads((out / "plan.json").read_text())
    assert doc["simulation"] == sim and len(doc["torques"]["torque"]) == len(
        doc["torques"]["times"])
    page = (out / "report.html").read_text()
    assert "Simulation (MuJoCo)" in page and "Actuator torques of the planned motion" in page
    data = np.load(out / "simulation.npz")
    assert data["simulated"].shape == data["planned"].shape == (20001, 3)
    capsys.readouterr()
    assert main(["simulate", str(ROOT / "src/spmkit/scenarios/paper.toml"), "--out",
                 str(tmp_path / "x")]) == 2
    assert "simulate needs the masses" in capsys.readouterr().err


def test_an_unstable_simulation_is_one_error_and_no_log_file(tmp_path, monkeypatch, capsys):
    from spmkit.cli import main
    from spmkit.errors import InvalidInputError, SimulationError
    from spmkit.integrations.mujoco import simulate

    monkeypatch.chdir(tmp_path)
    s = Scenario.from_file(ROOT / "examples" / "paper_dynamics.toml")
    with pytest.raises(SimulationError, match="became unstable at t = "):
        simulate(s, s.trajectory(), timestep=2e-3)
    assert not list(tmp_path.glob("MUJOCO_LOG*"))
    assert mujoco.get_mju_user_warning() is None  # MuJoCo's handler given back
    for flag, value, message in (("--timestep", "1e-3", "--timestep must lie in"),
                                 ("--bandwidth", "1e4", "--bandwidth must lie in")):
        assert main(["simulate", str(ROOT / "examples" / "paper_dynamics.toml"), "--out",
                     str(tmp_path / "o"), flag, value]) == 2
        assert message in capsys.readouterr().err
    # an MJCF needs metres: a body in an unknown unit is refused
    masses = MassModel.from_tubes(AgileEye(), BODY, 2700.0)
    with pytest.raises(InvalidInputError, match="unit must be one of"):
        to_mjcf(AgileEye(), masses, LegBody(1.0, 1.2, 0.05, "inch"))
