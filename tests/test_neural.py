"""Neural forward kinematics: data, network, trainers, storage, refinement, shipped models."""

import io
import json
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import one_line_error, run_cli

from spmkit import AgileEye, SphericalParallelManipulator
from spmkit.errors import InvalidInputError, ModelFileError, SingularPoseError
from spmkit.neural import (
    DEFAULT_MODELS,
    CascadeNetwork,
    NeuralFK,
    Workspace,
    load_dataset,
    make_dataset,
    mode_chart,
)
from spmkit.neural.network import forward
from spmkit.rotations import geodesic_distance

robot = AgileEye()


# ------------------------------------------------------------------ data
def test_dataset_is_ik_of_every_mode_and_split_75_25(tmp_path):
    ds = make_dataset(robot, 400, seed=3)
    assert ds.theta.shape == (8, 400, 3) and len(ds.train) == 300 and len(ds.test) == 100
    assert not set(ds.train) & set(ds.test)
    for m in range(8):
        np.testing.assert_array_equal(ds.theta[m], robot.ik(ds.euler, m))
    assert ds.workspace.contains(ds.euler).all()
    ds.save(tmp_path / "d.npz")
    back = load_dataset(tmp_path / "d.npz")
    np.testing.assert_array_equal(back.theta, ds.theta)
    meta = json.loads(str(np.load(tmp_path / "d.npz")["metadata"]))
    assert meta["seed"] == 3 and meta["robot"]["model"] == "agile-eye"
    assert meta["workspace"] == Workspace.box().to_dict()
    np.testing.assert_array_equal(make_dataset(robot, 400, seed=3).euler, ds.euler)


def test_default_workspace_margin_keeps_away_from_singularities(rng):
    ws = Workspace.box()
    e = ws.sample(100_000, rng)
    assert np.all(np.abs(ws.grid(5)) <= np.pi / 2 - 0.3 + 1e-15)
    # the true minimum over the box, by bounded local minimisation from many starts
    from scipy.optimize import minimize

    h = np.pi / 2 - 0.3
    best = min((minimize(lambda x: float(robot.distance_to_singularity(x)), x0,
                         method="L-BFGS-B", bounds=[(-h, h)] * 3)
                for x0 in rng.uniform(-h, h, (60, 3))), key=lambda r: r.fun)
    assert robot.distance_to_singularity(e).min() >= best.fun - 1e-9
    # the documented minimum (neural/dataset.py, docs/method.md): 0.0874 rad at a corner
    # theta = psi = -h, phi = -0.2873 (or one of its images under the symmetries)
    assert best.fun == pytest.approx(0.0874, abs=5e-5)
    assert abs(abs(best.x[1]) - h) < 1e-6 and sorted(np.abs(best.x).round(4)) == pytest.approx(
        sorted([0.2873, h, h]), abs=2e-4)


def test_mode_chart_makes_all_modes_the_same_data(rng):
    e = Workspace.box().sample(2000, rng)
    base = robot.ik(e, 0)
    for m in range(8):
        np.testing.assert_allclose(mode_chart(robot.ik(e, m), m), base, atol=1e-12)


# ------------------------------------------------------------------ network
def test_cascade_forward_matches_hand_computation():
    # 1 input -> 1 tansig -> 1 purelin; the output reads the input too (cascade)
    w1, b1 = np.array([[2.0]]), np.array([0.5])
    w2, b2 = np.array([[0.3, -1.5]]), np.array([0.1])  # columns: input, hidden
    x = np.array([[0.2], [-0.7]])
    got = forward([(w1, b1), (w2, b2)], x, (1, 1, 1), "cascade")
    h = np.tanh(2.0 * x + 0.5)
    np.testing.assert_allclose(got, 0.3 * x - 1.5 * h + 0.1, rtol=1e-15)
    ff = forward([(w1, b1), (np.array([[-1.5]]), b2)], x, (1, 1, 1), "feedforward")
    np.testing.assert_allclose(ff, -1.5 * h + 0.1, rtol=1e-15)


def _random_params(sizes, architecture, rng):
    from spmkit.neural.network import layer_inputs

    return [(rng.normal(size=(sizes[k + 1], sum(sizes[s] for s in src))),
             rng.normal(size=sizes[k + 1]))
            for k, src in enumerate(layer_inputs(sizes, architecture))]


@pytest.mark.parametrize("architecture", ["cascade", "feedforward"])
def test_batch_last_layout_is_the_transpose(architecture, rng):
    sizes = (6, 9, 4, 5)
    params = _random_params(sizes, architecture, rng)
    x = rng.uniform(-1, 1, (50, 6))
    batch_first = forward(params, x, sizes, architecture)
    batch_last = forward(params, x.T, sizes, architecture, batch_last=True)
    assert batch_last.shape == (5, 50)
    np.testing.assert_allclose(batch_last.T, batch_first, rtol=0, atol=1e-13)


def test_sincos2_features_are_sines_cosines_and_their_products(rng):
    from spmkit.neural.network import input_features, n_features

    x = rng.uniform(-3, 3, (40, 3))
    f = input_features(x, "sincos2")
    s, c = np.sin(x), np.cos(x)
    expected = [s[:, 0], s[:, 1], s[:, 2], c[:, 0], c[:, 1], c[:, 2]]
    base = list(expected)
    for i in range(6):
        for j in range(i, 6):
            if not (i == j and i < 3):  # sin^2 = 1 - cos^2 is left out
                expected.append(base[i] * base[j])
    assert f.shape == (40, 24) == (40, n_features(3, "sincos2"))
    np.testing.assert_allclose(f, np.stack(expected, axis=-1), rtol=0, atol=1e-15)
    # NumPy's feature-major fast path and the array-API path (JAX in training) agree
    jnp = pytest.importorskip("spmkit.neural.training").jax_x64().numpy  # float64 JAX
    np.testing.assert_allclose(np.asarray(input_features(jnp.asarray(x), "sincos2", jnp)), f,
                               rtol=0, atol=1e-15)
    assert input_features(x.reshape(4, 10, 3), "sincos2").shape == (4, 10, 24)
    net = CascadeNetwork((24, 2, 3), [(np.zeros((2, 24)), np.zeros(2)),
                                      (np.zeros((3, 26)), np.zeros(3))],
                         np.array([[-1.0] * 24, [1.0] * 24]), np.array([[-1.0] * 3, [1.0] * 3]),
                         features="sincos2")
    assert net.n_inputs == 3 and net(x).shape == (40, 3)
    with pytest.raises(InvalidInputError, match="unknown input features"):
        input_features(x, "fourier")


def test_network_applies_mapminmax_both_ways():
    net = CascadeNetwork((1, 1), [(np.array([[1.0]]), np.array([0.0]))],
                         np.array([[0.0], [10.0]]), np.array([[-2.0], [2.0]]))
    # identity in scaled units: [0, 10] -> [-1, 1] -> [-2, 2]
    np.testing.assert_allclose(net(np.array([[0.0], [5.0], [10.0]]))[:, 0], [-2, 0, 2])


def test_atan2_output_layer_is_atan2_of_unit_pairs():
    # 1 input -> 2 purelin units (a, b) -> angle atan2(a, b); no output scaling
    w = np.array([[3.0], [1.0]])  # a = 3 x, b = x + 0.5
    net = CascadeNetwork((1, 2), [(w, np.array([0.0, 0.5]))], np.array([[-1.0], [1.0]]),
                         np.array([[-np.pi], [np.pi]]), outputs="atan2")
    x = np.array([[-0.9], [0.1], [0.8]])
    np.testing.assert_allclose(net(x)[:, 0], np.arctan2(3 * x[:, 0], x[:, 0] + 0.5),
                               rtol=1e-15)
    assert net.n_outputs == 1 and net.describe()["outputs"] == "atan2"
    with pytest.raises(InvalidInputError, match="two units per output"):
        CascadeNetwork((1, 3), [(np.zeros((3, 1)), np.zeros(3))], np.array([[0.0], [1.0]]),
                       np.array([[0.0], [1.0]]), outputs="atan2")


def test_network_validates_its_weights():
    with pytest.raises(InvalidInputError, match="do not fit"):
        bad = [(np.zeros((4, 3)), np.zeros(4)), (np.zeros((3, 4)), np.zeros(3))]  # cascade: 3+4
        CascadeNetwork((3, 4, 3), bad, np.array([[-1.0] * 3, [1.0] * 3]),
                       np.array([[-1.0] * 3, [1.0] * 3]))
    with pytest.raises(InvalidInputError, match="non-finite"):
        CascadeNetwork((1, 1), [(np.array([[np.nan]]), np.zeros(1))],
                       np.array([[0.0], [1.0]]), np.array([[0.0], [1.0]]))


# ------------------------------------------------------------------ training
training = pytest.importorskip("spmkit.neural.training")


def test_traingdm_step_against_hand_computation():
    import jax.numpy as jnp

    p, v = {"w": jnp.array([1.0, -2.0])}, {"w": jnp.array([0.5, 0.0])}
    g = {"w": jnp.array([2.0, -1.0])}
    new_p, new_v = training.gdm_step(p, v, g, lr=0.4, mc=0.95)
    # dX = mc dX_prev - lr (1 - mc) grad
    np.testing.assert_allclose(new_v["w"], [0.95 * 0.5 - 0.4 * 0.05 * 2.0, 0.4 * 0.05 * 1.0])
    np.testing.assert_allclose(new_p["w"], [1.0 + 0.435, -2.0 + 0.02])


def test_paper_trainer_reaches_its_goal_on_a_small_problem():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (200, 1))
    y = 0.5 * x + 0.2 * x**2
    net, hist = training.train_network(x, y, trainer="paper", hidden=(4,), goal=1e-4,
                                       max_epochs=20_000, seed=1)
    assert hist.stop_reason == "goal" and hist.train_mse[-1] <= 1e-4
    assert np.mean((net(x) - y) ** 2) <= 1e-4 * (1 + 1e-9)
    assert hist.epochs < 20_000
    # the momentum trainer is monotone enough on this problem to have improved a lot
    assert hist.train_mse[0] > 100 * hist.train_mse[-1]


def test_nguyen_widrow_init_follows_matlab_calcnw():
    sizes = (3, 20, 7, 3)
    params = training.init_params(sizes, "cascade", 4, "nguyen-widrow")
    for (w, b), fan_in in zip(params[:2], (3, 23), strict=True):
        s = w.shape[0]
        magnitude = 2 * 0.7 * s ** (1 / fan_in)  # x2: tansig's active input range [-2, 2]
        np.testing.assert_allclose(np.linalg.norm(w, axis=1), magnitude, rtol=1e-14)
        np.testing.assert_allclose(b, magnitude * np.linspace(-1, 1, s) * np.sign(w[:, 0]),
                                   rtol=1e-14)
    w_out, b_out = params[2]  # purelin: rands
    assert w_out.shape == (3, 30) and np.abs(w_out).max() <= 1 and np.abs(b_out).max() <= 1
    assert np.ptp(b_out) > 0  # not the zero biases of glorot
    np.testing.assert_array_equal(training.init_params(sizes, "cascade", 4, "nguyen-widrow")[1][0],
                                  params[1][0])
    with pytest.raises(InvalidInputError, match="init"):
        training.init_params(sizes, "cascade", 4, "he")


def test_paper_trainer_in_float32_follows_float64():
    ds = make_dataset(robot, 400, seed=2)
    x, y = ds.split(0)
    xt, yt = ds.split(0, "test")
    kw = {"trainer": "paper", "hidden": (8, 4), "seed": 3, "max_epochs": 3000, "test": (xt, yt)}
    _, h64 = training.train_network(x, y, **kw)
    net32, h32 = training.train_network(x, y, precision="float32", **kw)
    # the same traingdm run: float32 rounding (~1e-7 relative) stays far below the
    # MSE's 30x fall over 3000 momentum epochs
    assert h64.train_mse[0] > 30 * h64.train_mse[-1]
    np.testing.assert_allclose(h32.train_mse, h64.train_mse, rtol=1e-4)
    assert all(w.dtype == np.float64 for w, _ in net32.params)
    assert net32.info["precision"] == "float32"
    # the reported final MSE is recomputed in float64 with the returned weights
    assert net32.info["final_train_mse"] == pytest.approx(np.mean((net32(x) - y) ** 2), rel=1e-12)
    with pytest.raises(InvalidInputError, match="float32"):
        training.train_network(x, y, precision="float32", max_epochs=2)
    # the test MSE is evaluated every TEST_EVERY epochs and held in between; the first is
    # that of the initial weights, computed here by NumPy
    test_mse = np.reshape(h64.test_mse, (-1, training.TEST_EVERY))
    np.testing.assert_array_equal(test_mse, test_mse[:, :1].repeat(training.TEST_EVERY, 1))
    assert len(np.unique(test_mse[:, 0])) == len(test_mse)
    sizes = (3, 8, 4, 3)
    start = CascadeNetwork(sizes, training.init_params(sizes, "cascade", 3),
                           np.stack([x.min(0), x.max(0)]), np.stack([y.min(0), y.max(0)]))
    assert test_mse[0, 0] == pytest.approx(np.mean((start(xt) - yt) ** 2), rel=1e-12)


def test_lm_trainer_on_fk_data_reaches_a_stated_loss_and_is_reproducible():
    ds = make_dataset(robot, 600, seed=1)
    x, y = ds.split(0)
    xt, yt = ds.split(0, "test")
    net, hist = training.train_network(x, y, hidden=(10, 5), seed=2, test=(xt, yt),
                                       max_epochs=60)
    assert hist.train_mse[-1] < 2e-3 and len(hist.test_mse) == hist.epochs
    assert hist.stop_reason in ("validation", "max_epochs", "mu_max", "min_grad")
    again, _ = training.train_network(x, y, hidden=(10, 5), seed=2, test=(xt, yt), max_epochs=60)
    np.testing.assert_array_equal(net(xt), again(xt))


def test_lm_in_jacobian_blocks_is_the_same_training(monkeypatch):
    ds = make_dataset(robot, 300, seed=4)
    x, y = ds.split(0)
    kw = {"hidden": (6, 3), "seed": 1, "max_epochs": 15, "max_fail": 15}
    one, h1 = training.train_network(x, y, **kw)
    # 93 weights: blocks of ~50 samples
    monkeypatch.setattr(training, "JACOBIAN_BLOCK_BYTES", 8 * 50 * 3 * 93)
    blocks, h2 = training.train_network(x, y, **kw)
    # J^T J summed over 4 blocks: the same normal equations up to rounding
    np.testing.assert_allclose(h2.train_mse, h1.train_mse, rtol=1e-8)
    np.testing.assert_allclose(blocks(x), one(x), rtol=0, atol=1e-8)


def test_atan2_outputs_train_below_the_linear_layer_and_survive_save_load(tmp_path):
    ds = make_dataset(robot, 600, seed=1)
    x, y = ds.split(0)
    xt, yt = ds.split(0, "test")
    kw = {"hidden": (10, 5), "seed": 2, "features": "sincos", "max_epochs": 60,
          "max_fail": 60, "test": (xt, yt)}
    net, hist = training.train_network(x, y, outputs="atan2", **kw)
    _, lin_hist = training.train_network(x, y, **kw)
    assert net.layer_sizes == (6, 10, 5, 6) and net.n_outputs == 3
    assert hist.train_mse[-1] < 2e-4  # stated loss (rad^2) after 60 LM epochs
    assert min(hist.test_mse) < min(lin_hist.test_mse)
    # the returned weights are those of the best validation epoch (LM early stopping)
    best = int(np.argmin(hist.validation_mse))
    np.testing.assert_allclose(np.mean((net(xt) - yt) ** 2), hist.test_mse[best], rtol=1e-9)
    model = NeuralFK(robot, dict.fromkeys(range(8), net), ds.workspace, {})
    back = NeuralFK.load(model.save(tmp_path / "a.npz"))
    np.testing.assert_array_equal(back.predict(robot.ik(ds.euler, 3), 3),
                                  model.predict(robot.ik(ds.euler, 3), 3))
    assert back.networks[0].outputs == "atan2"


# ------------------------------------------------------------------ model files
@pytest.fixture(scope="module")
def small_model():
    training = pytest.importorskip("spmkit.neural.training")
    ds = make_dataset(robot, 1500, seed=5)
    x, y = ds.split(0)
    net, _ = training.train_network(x, y, hidden=(12, 6), seed=0, max_epochs=150, max_fail=20)
    return NeuralFK(robot, dict.fromkeys(range(8), net), ds.workspace, {"note": "test"})


def test_save_load_predicts_identically(tmp_path, small_model, rng):
    path = small_model.save(tmp_path / "m.npz")
    back = NeuralFK.load(path)
    th = robot.ik(Workspace.box().sample(500, rng), 5)
    np.testing.assert_array_equal(back.predict(th, 5), small_model.predict(th, 5))
    assert back.shared and back.metadata["note"] == "test"
    meta = json.loads(str(np.load(path)["metadata"]))
    assert meta["robot"]["model"] == "agile-eye" and meta["spmkit_version"]
    assert meta["networks"][0]["layer_sizes"] == [3, 12, 6, 3]


def test_load_refuses_other_geometry_and_corrupt_files(tmp_path, small_model):
    path = small_model.save(tmp_path / "m.npz")
    with pytest.raises(ModelFileError, match="trained for robot"):
        NeuralFK.load(path, robot=SphericalParallelManipulator(60, 80, 40, 50, degrees=True))
    raw = path.read_bytes()
    (tmp_path / "cut.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ModelFileError, match="not a readable model"):
        NeuralFK.load(tmp_path / "cut.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip at all")
    with pytest.raises(ModelFileError):
        NeuralFK.load(tmp_path / "junk.npz")
    with pytest.raises(ModelFileError, match="readable"):
        NeuralFK.load(tmp_path / "missing.npz")
    # a valid NPZ that lacks a weight, or has a foreign format tag
    z = dict(np.load(path))
    meta = json.loads(str(z["metadata"]))
    buf = io.BytesIO()
    np.savez(buf, **{k: v for k, v in z.items() if k != "net0_W1"})
    buf.seek(0)
    with pytest.raises(ModelFileError, match="inconsistent"):
        NeuralFK.load(buf)
    meta["format"] = "something-else"
    buf = io.BytesIO()
    np.savez(buf, **{**z, "metadata": np.array(json.dumps(meta))})
    buf.seek(0)
    with pytest.raises(ModelFileError, match="not an spmkit"):
        NeuralFK.load(buf)


def test_refinement_reaches_1e_10_in_every_mode(small_model, rng):
    e = Workspace.box().sample(3000, rng)
    for m in range(8):
        th = robot.ik(e, m)
        pose, ok = small_model.solve(th, m, return_converged=True)
        assert ok.all()
        assert geodesic_distance(pose, e).max() < 1e-10  # the trained (box) assembly mode


def test_refinement_rejects_folded_lockups():
    # a guess at an all-legs-folded lock-up (R a signed permutation): closure holds
    # there for every theta, but it is no assembly mode
    theta = np.array([0.3, -0.2, 0.4])
    lockup = np.array([np.pi / 2, 0.0, np.pi / 2])  # R maps e2 -> e1, e3 -> e2, e1 -> e3
    _, ok = robot.refine_fk(theta, lockup + 1e-9)
    assert not ok
    pose, ok = robot.refine_fk(theta, robot.fk(theta)[0] + 0.05)
    assert ok and geodesic_distance(pose, robot.fk(theta)[0]) < 1e-12


def test_solve_falls_back_to_the_nearest_exact_mode_where_newton_fails(small_model,
                                                                       monkeypatch, rng):
    from scipy.spatial.transform import Rotation

    e = Workspace.box().sample(3000, rng)
    th = robot.ik(e, 2)

    def answers_off_by(angle):  # stand-in network answers at a known geodesic error
        axis = rng.normal(size=e.shape)
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        return (Rotation.from_rotvec(angle * axis) * Rotation.from_euler("ZYX", e)).as_euler(
            "ZYX")

    near = answers_off_by(0.45)
    monkeypatch.setattr(small_model, "predict", lambda t, m=0: near)
    _, newton = small_model.solve(th, 2, fallback_radius=0, on_invalid="nan",
                                  return_converged=True)
    assert (~newton).sum() > 10  # 0.45 rad off, Newton alone leaves its basin now and then
    out = small_model.solve(th, 2)  # would raise if any element failed
    assert geodesic_distance(out, e).max() < 1e-12  # the box's assembly mode everywhere
    with pytest.raises(SingularPoseError):
        small_model.solve(th, 2, fallback_radius=0)
    far = answers_off_by(0.7)  # beyond the 0.5 rad radius nothing is taken in Newton's place
    monkeypatch.setattr(small_model, "predict", lambda t, m=0: far)
    _, ok = small_model.solve(th, 2, on_invalid="nan", return_converged=True)
    _, newton = small_model.solve(th, 2, fallback_radius=0, on_invalid="nan",
                                  return_converged=True)
    assert (~ok).sum() > 10
    np.testing.assert_array_equal(ok, newton)


def test_fallback_refuses_a_mode_the_answer_does_not_clearly_point_at(small_model,
                                                                      monkeypatch, rng):
    from scipy.spatial.transform import Rotation

    e = Workspace.box().sample(3000, rng)
    th = robot.ik(e, 0)

    def rotated(angle):
        axis = rng.normal(size=e.shape)
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        return (Rotation.from_rotvec(angle * axis) * Rotation.from_euler("ZYX", e)).as_euler(
            "ZYX")

    answers, decoy = rotated(0.45), rotated(1.2)
    monkeypatch.setattr(small_model, "predict", lambda t, m=0: answers)
    _, newton = small_model.solve(th, 0, fallback_radius=0, on_invalid="nan",
                                  return_converged=True)
    # a robot whose FK also reports a second mode 1.2 rad from the true one
    monkeypatch.setattr(robot, "fk", lambda t, on_invalid="raise": np.stack(
        [e[~newton], decoy[~newton]], axis=1))
    out, ok = small_model.solve(th, 0, on_invalid="nan", return_converged=True)
    d_true = geodesic_distance(e[~newton], answers[~newton])
    d_decoy = geodesic_distance(decoy[~newton], answers[~newton])
    d1, d2 = np.minimum(d_true, d_decoy), np.maximum(d_true, d_decoy)
    clear = (d1 <= 0.5) & (2 * d1 < d2)
    assert clear.any() and (~clear).any()
    assert not ok[~newton][~clear].any()  # ambiguous: refused
    took_true = clear & (d_true < d_decoy)
    assert ok[~newton][took_true].all()
    assert geodesic_distance(out[~newton][took_true], e[~newton][took_true]).max() < 1e-12


def test_solve_far_outside_raises_or_nans(small_model):
    th = np.array([[0.1, 0.2, 0.3], [np.pi / 2, 0.0, 0.0]])  # the second: folded lock-up
    with pytest.raises(SingularPoseError, match="batch element"):
        small_model.solve(th)
    out = small_model.solve(th, on_invalid="nan")
    assert np.isfinite(out[0]).all() and np.isnan(out[1]).all()
    assert small_model.in_domain(th[:1]).all()
    assert not small_model.in_domain([[3.1, 3.1, 3.1]]).any()


# ------------------------------------------------------------------ shipped models
@pytest.mark.parametrize("kind", DEFAULT_MODELS)
def test_shipped_models_load_and_their_accuracy_is_true(kind):
    model = NeuralFK.load_default(kind)
    meta = model.metadata
    assert meta["kind"] == kind and "recipe" in meta and "history" in meta
    stated = meta["accuracy"]["network"]["0"]["geodesic_deg"]
    fresh = Workspace.box().sample(20_000, np.random.default_rng(99))
    for m in (0, 3, 7):
        th = robot.ik(fresh, m)
        err = np.rad2deg(geodesic_distance(model.predict(th, m), fresh))
        # a different sample of the same box: the median is stable, the RMS tail-driven
        assert np.median(err) == pytest.approx(stated["median"], rel=0.10)
        assert np.sqrt(np.mean(err**2)) == pytest.approx(stated["rms"], rel=0.25)
        pose = model.solve(th, m)
        assert geodesic_distance(pose, fresh).max() < 1e-10
        # the networks' inputs (after the fixed feature layer) lie in their training range
        assert model.in_domain(th, m).mean() > 0.98
        assert not model.in_domain(robot.ik([2.5, 0.0, 0.0], m), m)


def test_load_default_rejects_unknown_kind():
    with pytest.raises(InvalidInputError, match="kind"):
        NeuralFK.load_default("huge")


def test_spmkit_train_reproduces_the_shipped_lm_model():
    # The shipped model's first epochs, reproduced (the whole training takes two minutes:
    # CI trains tiny recipes but one, tests/test_neural_any_spm.py).  Its metadata holds
    # the training's loss per epoch; the same recipe, data and seed give the same losses
    # (XLA's kernels round differently on other CPUs: to 1e-6 relative here).
    from spmkit.neural.defaults import train_default

    epochs = 12
    model = train_default("levenberg-marquardt", 0, evaluate=False, max_epochs=epochs)
    shipped = NeuralFK.load_default("levenberg-marquardt")
    ours = model.metadata["history"]["0"]["train"]
    theirs = shipped.metadata["history"]["0"]["train"]
    assert ours["epoch"] == theirs["epoch"][:epochs]
    np.testing.assert_allclose(ours["mse"], theirs["mse"][:epochs], rtol=1e-6, atol=0)
    assert ours["mse"][-1] < 0.2 * ours["mse"][0]  # (it learns: the check can fail)
    recipe = {**model.metadata["recipe"], "hidden": list(model.metadata["recipe"]["hidden"])}
    assert recipe | {"max_epochs": epochs} == shipped.metadata["recipe"] | {"max_epochs": epochs}


@pytest.mark.parametrize("kind", DEFAULT_MODELS)
def test_inference_with_the_scaling_folded_in_matches_the_plain_pipeline(kind, rng):
    from spmkit.neural.network import input_features, mapminmax, output_layer

    net = NeuralFK.load_default(kind).networks[0]
    x = rng.uniform(-1.2, 1.2, (3000, 3))
    xs = mapminmax(input_features(x, net.features), *net.input_range)
    plain = output_layer(forward(net.params, xs, net.layer_sizes, net.architecture),
                         net.outputs, net.target_range)
    np.testing.assert_allclose(net(x), plain, rtol=0, atol=1e-13)  # rad


@pytest.mark.parametrize("architecture", ["cascade", "feedforward"])
def test_folded_scaling_holds_for_random_networks(architecture, rng):
    from spmkit.neural.network import mapminmax, unmapminmax

    sizes = (6, 7, 5, 3)
    params = _random_params(sizes, architecture, rng)
    in_range = np.stack([-rng.uniform(0.5, 1, 6), rng.uniform(0.5, 1, 6)])
    out_range = np.stack([-rng.uniform(1, 2, 3), rng.uniform(1, 2, 3)])
    net = CascadeNetwork(sizes, params, in_range, out_range, architecture, features="sincos")
    x = rng.uniform(-3, 3, (200, 3))
    xs = mapminmax(np.concatenate([np.sin(x), np.cos(x)], axis=1), *in_range)
    plain = unmapminmax(forward(params, xs, sizes, architecture), *out_range)
    np.testing.assert_allclose(net(x), plain, rtol=0, atol=1e-12)


# ------------------------------------------------------------ careless and hostile input
# (each failed on the code before the fix it guards: the trust rounds' findings)
ROOT = Path(__file__).resolve().parents[1]


PAPER = ROOT / "examples" / "paper_scenario.toml"


@pytest.mark.parametrize("metadata", ["1.0", "[1, 2]", "null", '"text"',
                                      '{"format": "spmkit-neural-fk", "format_version": 1, '
                                      '"robot": "agile-eye"}'])
def test_model_files_with_odd_metadata_raise_model_file_error(tmp_path, metadata):
    p = tmp_path / "m.npz"
    np.savez(p, metadata=np.array(metadata))
    with pytest.raises(ModelFileError):
        NeuralFK.load(p)


def test_a_single_array_file_is_not_a_model(tmp_path):
    p = tmp_path / "m.npy"
    np.save(p, np.zeros(3))
    with pytest.raises(ModelFileError, match=r"not an \.npz"):
        NeuralFK.load(p)


@pytest.mark.parametrize("argv, message", [
    (["--out", "FILE"], "exists and is not a folder"),
    (["--out", ""], "the folder name is empty"),
    (["--out", "/proc/spmkit-no"], "cannot write into"),
    (["--robot", ""], "--robot: empty"),
    (["--robot", "PAPER", "--per-mode"], "--per-mode"),
])
def test_train_refuses_its_arguments_before_training(tmp_path, capsys, argv, message):
    pytest.importorskip("jax")
    f = tmp_path / "file"
    f.write_text("x")
    argv = [str(f) if a == "FILE" else str(PAPER) if a == "PAPER" else a for a in argv]
    t0 = time.perf_counter()
    res = run_cli(capsys, "train", *argv, "--quiet")
    assert message in one_line_error(res)
    assert time.perf_counter() - t0 < 30  # long before a network would train


def test_model_files_with_bad_arrays_or_numbers_are_refused(tmp_path):
    from spmkit.errors import ModelFileError
    from spmkit.neural import NeuralFK
    from spmkit.neural.fk import DEFAULT_MODELS  # noqa: F401

    src = ROOT / "src" / "spmkit" / "neural" / "models" / "best.npz"
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["metadata"]))
    key = next(k for k in arrays if k.endswith("W0"))
    for bad in (arrays[key].astype(np.float16), arrays[key].astype(complex),
                arrays[key].astype(str), np.full_like(arrays[key], np.nan)):
        p = tmp_path / "bad.npz"
        np.savez(p, **(arrays | {key: bad}))
        with pytest.raises(ModelFileError):
            NeuralFK.load(p)
    m = json.loads(json.dumps(meta))
    mode = next(iter(m["accuracy"]["network"]))
    m["accuracy"]["network"][mode]["geodesic_deg"]["p99"] = float("nan")
    p = tmp_path / "nan.npz"
    np.savez(p, **(arrays | {"metadata": np.array(json.dumps(m))}))
    with pytest.raises(ModelFileError, match="p99"):
        NeuralFK.load(p)
