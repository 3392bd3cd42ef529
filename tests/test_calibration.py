"""Calibration round trips: data from a perturbed build, made here by an independent model
(the inverse kinematics written from the definitions, not the library's), calibrate back."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spmkit.calibration import (
    PARAMETER_NAMES,
    calibrate,
    orientation_errors,
    robot_from_parameters,
)
from spmkit.errors import CalibrationWarning, InvalidInputError
from spmkit.robots.axes import AxesSPM
from spmkit.rotations import geodesic_distance

D = np.deg2rad
SQ, SR = D(0.01), D(0.05)  # joint and orientation noise (rad)


def nominal_robot():
    b = np.arccos(1 / np.sqrt(3))
    ang = D([0.0, 120.0, 240.0])
    u = np.stack([np.sin(b) * np.cos(ang), np.sin(b) * np.sin(ang), -np.cos(b) * np.ones(3)], 1)
    v = np.stack([np.sin(b) * np.cos(ang), np.sin(b) * np.sin(ang), np.cos(b) * np.ones(3)], 1)
    return AxesSPM(u, v, np.pi / 2, np.pi / 2, joint_directions=[1, -1, 1])


class Build:
    """A perturbed build: offsets +-2 deg, axes +-1 deg, arcs +-0.5 deg."""

    def __init__(self, nominal, rng):
        self.nominal = nominal
        turn = lambda x: Rotation.from_rotvec(rng.normal(size=(3, 3)) * D(1.0) / np.sqrt(2)  # noqa: E731
                                              ).apply(np.array(x))
        self.u, self.v = turn(nominal.base_axes), turn(nominal.platform_axes)
        self.a1 = nominal.alpha1_legs + rng.uniform(-D(0.5), D(0.5), 3)
        self.a2 = nominal.alpha2_legs + rng.uniform(-D(0.5), D(0.5), 3)
        self.off = rng.uniform(-D(2.0), D(2.0), 3)
        self.d = nominal.joint_directions

    def readings(self, rot):
        """Encoder readings (3,) of orientation matrix ``rot``, working mode 0, or None."""
        q = []
        for i in range(3):
            ui = self.u[i]
            ai = self.nominal.zero_directions[i] - (self.nominal.zero_directions[i] @ ui) * ui
            ai /= np.linalg.norm(ai)
            bi = np.cross(ui, ai)
            vi = rot @ self.v[i]
            # w(t) = cos a1 u + sin a1 (cos t a + sin t b) and w . v = cos a2
            a = np.sin(self.a1[i]) * (ai @ vi)
            b = np.sin(self.a1[i]) * (bi @ vi)
            c = np.cos(self.a2[i]) - np.cos(self.a1[i]) * (ui @ vi)
            h = np.hypot(a, b)
            if abs(c) > 0.999 * h:
                return None
            t = np.arctan2(b, a) + np.arccos(c / h)
            q.append(np.angle(np.exp(1j * (t - self.off[i]) * self.d[i])))
        return np.array(q)

    def parameters(self):
        """The build's deviations in the calibration's parameterisation."""
        from spmkit.calibration import _tangent_basis

        out = np.zeros((3, 7))
        for k, (new, old) in enumerate(((self.u, self.nominal.base_axes),
                                        (self.v, self.nominal.platform_axes))):
            e1, e2 = _tangent_basis(old)
            dot = np.einsum("ij,ij->i", new, old)
            out[:, 2 * k] = np.einsum("ij,ij->i", new, e1) / dot
            out[:, 2 * k + 1] = np.einsum("ij,ij->i", new, e2) / dot
        out[:, 4] = self.a1 - self.nominal.alpha1_legs
        out[:, 5] = self.a2 - self.nominal.alpha2_legs
        out[:, 6] = self.off - self.nominal.joint_offsets
        return out.ravel()

    def data(self, n, rng, noisy=True):
        q, rots = [], []
        while len(q) < n:
            rot = Rotation.from_euler("ZYX", rng.uniform(-0.6, 0.6, 3)).as_matrix()
            r = self.readings(rot)
            if r is not None:
                q.append(r)
                rots.append(rot)
        q, rots = np.array(q), Rotation.from_matrix(np.array(rots))
        if noisy:
            q = q + rng.normal(size=q.shape) * SQ
            rots = Rotation.from_rotvec(rng.normal(size=(n, 3)) * SR) * rots
        return q, rots


def rms_deg(e):
    return float(np.rad2deg(np.sqrt(np.nanmean(e ** 2))))


@pytest.mark.parametrize("seed", [0, 1])
def test_a_perturbed_build_calibrates_back_within_the_targets(seed):
    rng = np.random.default_rng(seed)
    nominal = nominal_robot()
    build = Build(nominal, rng)
    q, rots = build.data(200, rng)
    res = calibrate(nominal, q, rots, joint_noise=SQ, orientation_noise=SR)
    hq, hr = build.data(300, rng, noisy=False)  # held out, exact
    nominal_err = rms_deg(orientation_errors(nominal, hq, hr))
    calibrated_err = rms_deg(orientation_errors(res.robot, hq, hr))
    assert calibrated_err <= 2 * np.rad2deg(SR)  # the noise floor: 0.05 deg per axis
    assert calibrated_err * 10 <= nominal_err
    assert 0.7 < res.rms_after < 1.3 < res.rms_before  # residuals at the stated noise
    assert not res.outliers.any() and len(res.unobservable) == 0
    # the identified parameters are the build's, within 5 of their standard deviations
    assert np.all(np.abs(res.parameters - build.parameters()) <= 5 * res.std)


def test_the_99_percent_intervals_cover_the_truth_about_99_percent_of_the_time():
    hits = total = 0
    for seed in range(10, 22):
        rng = np.random.default_rng(seed)
        nominal = nominal_robot()
        build = Build(nominal, rng)
        q, rots = build.data(120, rng)
        res = calibrate(nominal, q, rots, joint_noise=SQ, orientation_noise=SR)
        ci = res.intervals(0.99)
        truth = build.parameters()
        hits += int(np.sum((ci[:, 0] <= truth) & (truth <= ci[:, 1])))
        total += len(truth)
    assert hits / total >= 0.96, hits / total  # 252 parameters: 0.99 expected


def test_gross_outliers_are_flagged_and_do_not_move_the_result():
    rng = np.random.default_rng(5)
    nominal = nominal_robot()
    build = Build(nominal, rng)
    q, rots = build.data(200, rng)
    bad = rng.choice(200, 10, replace=False)  # 5 %: orientations off by 5 to 20 deg
    axis = rng.normal(size=(10, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    wrong = Rotation.from_rotvec(axis * D(rng.uniform(5, 20, 10))[:, None])
    rv = rots.as_rotvec()
    rv[bad] = (wrong * rots[bad]).as_rotvec()
    res = calibrate(nominal, q, Rotation.from_rotvec(rv), joint_noise=SQ, orientation_noise=SR)
    hq, hr = build.data(300, rng, noisy=False)
    assert rms_deg(orientation_errors(res.robot, hq, hr)) <= 2 * np.rad2deg(SR)
    assert set(np.flatnonzero(res.outliers)) == set(bad)


def test_parameters_round_trip_and_the_report_has_every_parameter():
    nominal = nominal_robot()
    same = robot_from_parameters(nominal, np.zeros(21))
    for name in ("base_axes", "platform_axes", "alpha1_legs", "alpha2_legs",
                 "zero_directions", "joint_offsets", "joint_directions"):
        np.testing.assert_allclose(getattr(same, name), getattr(nominal, name), atol=1e-15)
    rng = np.random.default_rng(2)
    build = Build(nominal, rng)
    robot = robot_from_parameters(nominal, build.parameters())
    np.testing.assert_allclose(robot.base_axes, build.u, atol=1e-12)
    np.testing.assert_allclose(robot.platform_axes, build.v, atol=1e-12)
    # the library's IK of the rebuilt robot gives the independent model's readings
    rot = Rotation.from_euler("ZYX", [0.2, -0.1, 0.3])
    q = build.readings(rot.as_matrix())
    np.testing.assert_allclose(robot.ik(rot.as_euler("ZYX"), 0), q, atol=1e-12)
    res = calibrate(nominal, *build.data(40, rng))
    rows = res.table()
    assert [r["name"] for r in rows] == list(PARAMETER_NAMES) and len(rows) == 21
    assert all(r["ci99_deg"][0] <= r["deviation_deg"] <= r["ci99_deg"][1] for r in rows)


@pytest.mark.parametrize(("call", "match"), [
    (lambda r, q, o: calibrate("spm", q, o), "AxesSPM"),
    (lambda r, q, o: calibrate(r, q[:, :2], o), "shape"),
    (lambda r, q, o: calibrate(r, np.where(q > 0, np.nan, q), o), "finite"),
    (lambda r, q, o: calibrate(r, q, o.as_quat()), "scipy Rotation"),
    (lambda r, q, o: calibrate(r, q[:-1], o), "orientations"),
    (lambda r, q, o: calibrate(r, q[:5], o[:5]), "at least 8"),
    (lambda r, q, o: calibrate(r, q, o, joint_noise=-1.0), "joint_noise"),
    (lambda r, q, o: calibrate(r, q, o, orientation_noise=float("nan")), "orientation_noise"),
    (lambda r, q, o: calibrate(r, q, o).intervals(1.5), "level"),
    (lambda r, q, o: calibrate(r, q, o, frames="yes"), "frames must be"),
])
def test_bad_calibration_input_is_a_typed_error(call, match):
    rng = np.random.default_rng(0)
    nominal = nominal_robot()
    q, rots = Build(nominal, rng).data(20, rng)
    with pytest.raises(InvalidInputError, match=match):
        call(nominal, q, rots)


def _write_csv(path, q, rots):
    rows = ["theta1,theta2,theta3,qx,qy,qz,qw"] + [
        ",".join(f"{x:.17g}" for x in (*qi, *qu)) for qi, qu in zip(q, rots.as_quat(), strict=True)]
    path.write_text("\n".join(rows) + "\n")


def _robot_file(path, robot):
    import tomli_w

    from spmkit.robots.description import describe

    path.write_text(tomli_w.dumps({"robot": describe(robot)}))


def test_spmkit_calibrate_writes_a_robot_file_that_plans_and_loads(tmp_path, capsys,
                                                                   monkeypatch):
    import json

    from spmkit import Scenario, plan
    from spmkit.cli import main
    from spmkit.robots.description import load

    rng = np.random.default_rng(9)
    nominal = nominal_robot()
    build = Build(nominal, rng)
    q, rots = build.data(150, rng)
    data, nom, out = tmp_path / "data.csv", tmp_path / "nominal.toml", tmp_path / "cal.toml"
    _write_csv(data, q, rots)
    _robot_file(nom, nominal)
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["poses"] == 150 and not summary["outliers"] and 0.7 < summary["rms_after"] < 1.3
    robot = load(out)
    hq, hr = build.data(200, rng, noisy=False)
    assert rms_deg(orientation_errors(robot, hq, hr)) <= 2 * np.rad2deg(SR)
    # the calibrated robot plans (exact FK; a short motion about its home pose)
    s = Scenario.from_dict({"robot": {k: v for k, v in __import__("tomllib").loads(
        out.read_text())["robot"].items()}, "motion": {
        "start_pose": [0.1, 0.0, 0.0], "goal_pose": [0.3, 0.2, -0.1], "duration": 3.0,
        "avoidance_duration": 1.0}, "planner": {"fk": "exact"}})
    r = plan(s)
    assert r.success and r.verification.passed, r.reason
    # ... and shows in the report's viewer as itself
    scen = tmp_path / "scenario.toml"
    scen.write_text(out.read_text() + "\n[motion]\nstart_pose = [0.1, 0.0, 0.0]\n"
                    "goal_pose = [0.3, 0.2, -0.1]\nduration = 3.0\navoidance_duration = 1.0\n"
                    "[planner]\nfk = \"exact\"\n")
    assert main(["plan", str(scen), "--out", str(tmp_path / "p"), "--no-figures",
                 "--quiet"]) == 0
    page = (tmp_path / "p" / "report.html").read_text()
    assert "SPM by its axes, arcs (" in page and "Agile Eye" not in page
    # ... and trains a network (a tiny recipe: the pipeline, not the accuracy, is tested)
    from spmkit.neural import NeuralFK, recipes

    monkeypatch.setitem(recipes.RECIPES, "best",
                        dict(recipes.RECIPES["best"], n=600, max_epochs=5))
    monkeypatch.setattr(recipes, "N_EVALUATION", 2000)
    capsys.readouterr()
    assert main(["train", "--robot", str(out), "--out", str(tmp_path / "m"), "--json",
                 "--quiet"]) == 0
    model = NeuralFK.load(json.loads(capsys.readouterr().out)["best"]["path"])
    assert model.robot == robot
    theta = robot.ik(np.array([[0.2, -0.1, 0.1]]), 0)
    np.testing.assert_allclose(model.solve(theta, 0), [[0.2, -0.1, 0.1]], atol=1e-10)


@pytest.mark.parametrize(("content", "message"), [
    ("theta1,theta2\n1,2\n", "the header must be"),
    ("theta1,theta2,theta3,qx,qy,qz,qw\n", "no rows"),
    ("theta1,theta2,theta3,qx,qy,qz,qw\n0,0,0,0,0,0,1\n0,0,nan,0,0,0,1\n", "line 3 holds a NaN"),
    # issue 32 item 14: a duplicated header was "row 0"; it is the file's line 2
    ("theta1,theta2,theta3,qx,qy,qz,qw\ntheta1,theta2,theta3,qx,qy,qz,qw\n0,0,0,0,0,0,1\n",
     "line 2: not 7 numbers"),
    ("# a comment\ntheta1,theta2,theta3,qx,qy,qz,qw\n\n0,0,0,0,0,0,1\n0,0,0,0,0\n",
     "line 5: 5 columns, expected 7"),
    ("theta1,theta2,theta3,qx,qy,qz,qw\n0,0,0,0,0,0,2\n", "not a unit quaternion"),
    ("theta1,theta2,theta3,qx,qy,qz,qw\n0,0,0,0,0,1\n", "line 2: 6 columns, expected 7"),
    ("theta1,theta2,theta3,qx,qy,qz,qw\n" + "0,0,0,0,0,0,1\n" * 3, "at least 8"),
])
def test_bad_calibration_files_are_one_line(tmp_path, capsys, content, message):
    from spmkit.cli import main

    data, nom = tmp_path / "d.csv", tmp_path / "n.toml"
    data.write_text(content)
    _robot_file(nom, nominal_robot())
    out = tmp_path / "c.toml"
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not out.exists()


def test_every_robot_model_is_an_axes_robot_with_the_same_kinematics():
    from spmkit import AgileEye, SphericalParallelManipulator
    from spmkit.calibration import as_axes

    e = np.random.default_rng(4).uniform(-0.6, 0.6, (300, 3))
    for robot in (AgileEye(), SphericalParallelManipulator(60, 80, 40, 50, degrees=True)):
        axes = as_axes(robot)
        for mode in range(8):
            a = axes.ik(e, mode, on_invalid="nan")
            b = robot.ik(e, mode, on_invalid="nan")
            assert np.array_equal(np.isnan(a), np.isnan(b))
            ok = np.isfinite(a)
            assert np.abs(np.angle(np.exp(1j * (a[ok] - b[ok])))).max() < 1e-12


def test_suggested_poses_inform_more_than_random_ones():
    from spmkit.calibration import _normalised, robot_from_parameters, suggest_poses

    nominal = nominal_robot()
    chosen = suggest_poses(nominal, 30, candidates=1500, seed=1)
    assert chosen.shape == (30, 3) and np.isfinite(nominal.ik(chosen, 0)).all()
    random = np.random.default_rng(1).uniform(-0.6, 0.6, (400, 3))
    random = random[np.isfinite(nominal.ik(random, 0, on_invalid="nan")).all(axis=1)][:30]

    def logdet(e):  # the information of the poses, by central differences (independent)
        q, rot = nominal.ik(e, 0), Rotation.from_euler("ZYX", e).as_matrix()
        cols = []
        for k in range(21):
            x = np.zeros(21)
            x[k] = 1e-6
            cols.append(((_normalised(robot_from_parameters(nominal, x), q, rot, SQ, SR)
                          - _normalised(robot_from_parameters(nominal, -x), q, rot, SQ, SR))
                         / 2e-6).ravel())
        j = np.stack(cols, axis=1)
        return np.linalg.slogdet(j.T @ j)[1]

    assert logdet(chosen) > logdet(random) + 3.0  # e^3 = 20x the information volume
    with pytest.raises(InvalidInputError, match="n"):
        suggest_poses(nominal, 3)


def test_poses_that_cannot_tell_the_parameters_say_so(tmp_path, capsys):
    import json

    from spmkit.cli import main

    nominal = nominal_robot()
    q = np.tile(nominal.ik(np.zeros(3), 0), (12, 1))  # one pose, twelve times
    rots = Rotation.from_euler("ZYX", np.zeros((12, 3)))
    with pytest.warns(CalibrationWarning, match="cannot be identified"):
        res = calibrate(nominal, q, rots)
    assert len(res.unobservable) > 0 and np.isinf(res.std).any()
    assert np.all(np.isinf(res.intervals()[np.isinf(res.std)]))
    data, nom = tmp_path / "d.csv", tmp_path / "n.toml"
    _write_csv(data, q, rots)
    _robot_file(nom, nominal)
    # issue 32 item 5: refused (one line, exit 2, nothing written) unless --force
    assert main(["calibrate", str(data), "--robot", str(nom), "--out",
                 str(tmp_path / "c.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--force" in err and not (tmp_path / "c.toml").exists()
    assert main(["calibrate", str(data), "--robot", str(nom), "--out",
                 str(tmp_path / "c.toml"), "--json", "--force"]) == 0
    def no_constant(name):
        raise AssertionError(f"{name} is not JSON")

    summary = json.loads(capsys.readouterr().out, parse_constant=no_constant)
    assert summary["unobservable"] > 0 and any(r["std_deg"] is None
                                               for r in summary["parameters"])
    # ... and the workspace's predicted error is unbounded, said so
    assert summary["predicted_error_deg"]["max"] is None
    assert np.isinf(res.predicted_error(np.array([[0.3, 0.2, -0.1]]))).all()
    main(["calibrate", str(data), "--robot", str(nom), "--out", str(tmp_path / "c.toml"),
          "--force"])
    assert "unbounded (unobservable combinations)" in capsys.readouterr().out
    # measurements of another robot entirely: one line, exit 2, nothing written
    rng = np.random.default_rng(0)
    _write_csv(data, rng.uniform(-3, 3, (20, 3)), Rotation.random(20, random_state=1))
    out = tmp_path / "x.toml"
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "do not fit the robot" in err and not out.exists()


@pytest.mark.parametrize("axis", [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
def test_noisy_poses_about_one_axis_are_not_taken_for_a_calibration(tmp_path, capsys, axis):
    # issue 32 item 5: noise on poses about one axis lifted the singular values off zero:
    # "0 unobservable combinations", parameters off by 70 deg, exit 0, a predicted FK error
    # of 7.29e3 deg.  The combinations known no better than 5 deg are unidentified, with a
    # warning, and no angle anywhere exceeds 180 deg
    from spmkit.cli import main

    rng = np.random.default_rng(3)
    nominal = nominal_robot()
    build = Build(nominal, rng)
    q, rots = [], []
    while len(q) < 60:
        rot = Rotation.from_rotvec(np.array(axis) * rng.uniform(-0.8, 0.8)).as_matrix()
        r = build.readings(rot)
        if r is not None:
            q.append(r)
            rots.append(rot)
    q = np.array(q) + rng.normal(size=(60, 3)) * SQ
    rots = Rotation.from_rotvec(rng.normal(size=(60, 3)) * SR) * Rotation.from_matrix(rots)
    with pytest.warns(CalibrationWarning):
        res = calibrate(nominal, q, rots, joint_noise=SQ, orientation_noise=SR)
    assert len(res.unobservable) >= 3
    # independently: the Jacobian of the normalised residuals by central differences at the
    # fit has singular values whose inverse (a 1-sigma in rad) exceeds 5 deg, 3+ of them
    sv = res.singular_values
    assert (1 / sv > np.deg2rad(5)).sum() == len(res.unobservable)
    pe = res.predicted_error()
    pe = pe[~np.isnan(pe)]  # (NaN: unreachable)
    assert (np.isinf(pe) | (pe <= np.pi)).all() and np.isinf(pe).any()
    assert all(abs(r["deviation_deg"]) <= 180 for r in res.table())
    data, nom = tmp_path / "d.csv", tmp_path / "n.toml"
    _write_csv(data, q, rots)
    _robot_file(nom, nominal)
    out = tmp_path / "c.toml"
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out)]) == 2
    assert "cannot be identified" in capsys.readouterr().err and not out.exists()


def _gauged(build):
    """The build with the rigid rotations of its base and platform taken out of its axis and
    offset deviations (so the measurement frames carry them), rebuilt from the definitions."""
    from spmkit.calibration import _tangent_basis, rigid_directions

    g = rigid_directions(build.nominal)
    p = build.parameters()
    p = (p - g.T @ np.linalg.solve(g @ g.T, g @ p)).reshape(3, 7)
    for k, (name, old) in enumerate((("u", build.nominal.base_axes),
                                     ("v", build.nominal.platform_axes))):
        e1, e2 = _tangent_basis(old)
        x = old + p[:, 2 * k, None] * e1 + p[:, 2 * k + 1, None] * e2
        setattr(build, name, x / np.linalg.norm(x, axis=1, keepdims=True))
    build.off = build.nominal.joint_offsets + p[:, 6]
    return build


def test_rigid_directions_turn_the_whole_robot():
    from spmkit.calibration import rigid_directions

    nominal = nominal_robot()
    g = rigid_directions(nominal)
    e = np.array([[0.2, -0.1, 0.3], [-0.3, 0.2, 0.1]])
    q = nominal.ik(e, 0)
    eps = 1e-6
    for k in range(3):
        turn = Rotation.from_rotvec(eps * np.eye(3)[k])
        base = robot_from_parameters(nominal, eps * g[k])  # the base turned about axis k
        np.testing.assert_allclose(
            (Rotation.from_euler("ZYX", base.fk(q)[:, 0]) * (turn * Rotation.from_euler(
                "ZYX", e)).inv()).magnitude(), 0, atol=1e-11)
        plat = robot_from_parameters(nominal, eps * g[3 + k])  # the platform frame turned
        np.testing.assert_allclose(
            (Rotation.from_euler("ZYX", plat.fk(q)[:, 0]) * (Rotation.from_euler("ZYX", e)
                                                             * turn.inv()).inv()).magnitude(),
            0, atol=1e-11)


@pytest.mark.parametrize("seed", [3])
def test_measurement_frames_are_identified_with_the_build(seed):
    # any frames: the mocap world Y-up and turned, a marker at an arbitrary attitude
    rng = np.random.default_rng(seed)
    nominal = nominal_robot()
    build = _gauged(Build(nominal, rng))
    world = Rotation.from_rotvec(rng.normal(size=3) * 1.5)
    marker = Rotation.from_rotvec(rng.normal(size=3) * 1.5)
    q, rots = build.data(200, rng)
    res = calibrate(nominal, q, world * rots * marker, joint_noise=SQ, orientation_noise=SR,
                    frames=True)
    assert res.names[21:] == ("base.rx", "base.ry", "base.rz", "platform.rx", "platform.ry",
                              "platform.rz") and res.parameters.shape == (27,)
    assert not res.outliers.any() and len(res.unobservable) == 0
    assert 0.7 < res.rms_after < 1.3 < res.rms_before
    for est, truth, std in ((res.base_frame, world, res.std[21:24]),
                            (res.platform_frame, marker, res.std[24:])):
        err = (est * truth.inv()).as_rotvec()
        assert np.all(np.abs(err) <= 5 * std) and np.all(std < D(0.1)), (err, std)
    assert np.all(np.abs(res.parameters[:21] - build.parameters()) <= 5 * res.std[:21])
    # held out, measured in the world: the calibrated robot in its own frames
    hq, hr = build.data(300, rng, noisy=False)
    calibrated = rms_deg(orientation_errors(res.robot, hq, res.to_robot_frame(
        world * hr * marker)))
    assert calibrated <= 2 * np.rad2deg(SR)


def test_the_predicted_error_is_the_monte_carlo_spread_of_the_fk():
    rng = np.random.default_rng(7)
    nominal = nominal_robot()
    build = Build(nominal, rng)
    q, rots = build.data(60, rng)
    res = calibrate(nominal, q, rots, joint_noise=SQ, orientation_noise=SR)
    poses = rng.uniform(-0.5, 0.5, (40, 3))
    pred = res.predicted_error(poses)
    assert pred.shape == (40,) and np.isfinite(pred).all() and (pred > 0).all()
    # independent: robots drawn from the parameter covariance, their FK at fixed readings
    hq = res.robot.ik(poses, 0)
    draws = rng.multivariate_normal(res.parameters, res.covariance, 300)
    err = np.array([geodesic_distance(robot_from_parameters(nominal, d).refine_fk(hq, poses)[0],
                                      poses) for d in draws])
    spread = np.sqrt(np.mean(err ** 2, axis=0))
    np.testing.assert_allclose(pred, spread, rtol=0.15)
    # the bigger the data, the smaller the predicted error
    q2, rots2 = build.data(240, rng)
    more = calibrate(nominal, q2, rots2, joint_noise=SQ, orientation_noise=SR)
    assert np.median(more.predicted_error(poses)) < 0.7 * np.median(pred)
    # bad poses: a typed error
    with pytest.raises(InvalidInputError, match="poses must be finite"):
        res.predicted_error(np.array([[np.nan, 0, 0]]))


def test_spmkit_calibrate_with_frames_writes_the_report(tmp_path, capsys):
    import json

    from spmkit.cli import main
    from spmkit.robots.description import load

    rng = np.random.default_rng(11)
    nominal = nominal_robot()
    build = _gauged(Build(nominal, rng))
    world = Rotation.from_euler("xyz", [90.0, 0.0, 30.0], degrees=True)  # a Y-up mocap world
    marker = Rotation.from_euler("xyz", [0.0, 180.0, 15.0], degrees=True)
    q, rots = build.data(150, rng)
    data, nom, out = tmp_path / "data.csv", tmp_path / "nominal.toml", tmp_path / "cal.toml"
    _write_csv(data, q, world * rots * marker)
    _robot_file(nom, nominal)
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out), "--frames",
                 "--report", str(tmp_path / "r" / "cal report.html"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert 0.7 < summary["rms_after"] < 1.3 and summary["fk_error_rms_deg"] < 0.1
    for key, truth in (("base_quat", world), ("platform_quat", marker)):
        est = Rotation.from_quat(summary["frames"][key])
        assert np.rad2deg((est * truth.inv()).magnitude()) < 0.1
    pe = summary["predicted_error_deg"]
    assert 0 < pe["median"] <= pe["p95"] <= pe["max"] < 0.2 and pe["poses"] > 400
    page = (tmp_path / "r" / "cal report.html").read_text()
    assert page.count("<tr>") >= 27 + 7 and "platform.rz" in page and "data:image/png" in page
    hq, hr = build.data(200, rng, noisy=False)
    assert rms_deg(orientation_errors(load(out), hq, hr)) <= 2 * np.rad2deg(SR)
    assert "# measurement frames (x, y, z, w): base [" in out.read_text()
    # the default report beside the robot file; a report that is not .html: one line
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out), "--frames",
                 "--quiet"]) == 0
    assert out.with_suffix(".html").is_file()
    capsys.readouterr()
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out),
                 "--report", str(tmp_path / "r.txt")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--report must name a .html file" in err


def test_frames_from_poses_about_one_axis_are_refused(tmp_path, capsys):
    from spmkit.cli import main

    nominal = nominal_robot()
    e = np.zeros((20, 3))
    e[:, 0] = np.linspace(-0.5, 0.5, 20)  # turns about z only
    q = nominal.ik(e, 0)
    rots = Rotation.from_euler("ZYX", e)
    with pytest.raises(InvalidInputError, match="turn about one axis"):
        calibrate(nominal, q, rots, frames=True)
    data, nom, out = tmp_path / "d.csv", tmp_path / "n.toml", tmp_path / "c.toml"
    _write_csv(data, q, rots)
    _robot_file(nom, nominal)
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out),
                 "--frames"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "turn about one axis" in err and not out.exists()
    # a report that cannot be written: one line, and not even the robot file
    assert main(["calibrate", str(data), "--robot", str(nom), "--out", str(out),
                 "--report", str(data / "r.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--report: cannot write" in err and not out.exists()
