"""Neural FK for a general SPM: trained here (the slow test of the suite, about 2.5 min)."""

from pathlib import Path

import numpy as np
import pytest

from spmkit import AgileEye, Scenario, SphericalParallelManipulator, plan
from spmkit.cli import main
from spmkit.errors import InvalidInputError, ModelFileError, ScenarioError
from spmkit.neural import NeuralFK
from spmkit.neural.dataset import Workspace, default_workspace
from spmkit.rotations import geodesic_distance

pytest.importorskip("jax")
ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "general_spm_scenario.toml"
GENERAL = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    # trained through the command line: spmkit train --robot SCENARIO.toml
    import contextlib
    import io
    import json

    out = tmp_path_factory.mktemp("model")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["train", "--robot", str(SCENARIO), "--trainer", "best", "--seed", "0",
                     "--out", str(out), "--json", "--quiet"])
    assert code == 0
    summary = json.loads(buf.getvalue())["best"]
    path = Path(summary["path"])
    assert path == out / "general_spm_scenario-best.npz" and path.is_file()
    m = NeuralFK.load(path)
    assert summary["rms_deg"] == m.metadata["accuracy"]["network"]["0"]["geodesic_deg"]["rms"]
    assert m.robot == GENERAL and summary["workspace"] == m.workspace.to_dict()
    return m, path


@pytest.mark.slow
def test_a_network_for_a_general_spm_meets_its_targets(model):
    m, _ = model
    # the workspace: at least +-0.5 rad on every axis, reachable and regular
    assert np.all(np.asarray(m.workspace.upper) >= 0.5)
    assert np.all(np.asarray(m.workspace.lower) <= -0.5)
    # accuracy on fresh poses, measured here independently of the stored report
    rng = np.random.default_rng(123)
    fresh = m.workspace.sample(5000, rng)
    theta = GENERAL.ik(fresh, 0)
    err = np.rad2deg(geodesic_distance(m.predict(theta, 0), fresh))
    assert np.sqrt(np.mean(err ** 2)) <= 0.05  # deg RMS (target; stretch 0.01)
    refined = m.solve(theta, 0)
    assert geodesic_distance(refined, fresh).max() <= 1e-10
    stored = m.metadata["accuracy"]["network"]["0"]["geodesic_deg"]["rms"]
    assert stored == pytest.approx(np.sqrt(np.mean(err ** 2)), rel=0.3)
    with pytest.raises(InvalidInputError, match="no network for working mode 1"):
        m.predict(theta, 1)


@pytest.mark.slow
def test_the_saved_network_loads_with_its_robot_and_plans(model, tmp_path):
    m, path = model
    back = NeuralFK.load(path)
    assert back.robot == GENERAL and back.chart_offsets.keys() == {0}
    theta = GENERAL.ik(np.array([[0.1, -0.2, 0.3]]), 0)
    np.testing.assert_array_equal(back.predict(theta, 0), m.predict(theta, 0))
    with pytest.raises(ModelFileError, match="trained for robot"):
        NeuralFK.load(path, robot=AgileEye())
    # the scenario with planner.model_file: the neural FK plans, verified with the exact FK
    text = SCENARIO.read_text().replace('fk = "exact"', f'fk = "neural"\nmodel_file = "{path}"')
    p = tmp_path / "neural.toml"
    p.write_text(text)
    s = Scenario.from_file(p)
    assert s.options.fk == "neural" and s.options.model_file == str(path)
    res = plan(s)
    assert res.success and res.verification.passed, res.reason
    exact = plan(s, fk="exact")
    assert len(res.trajectory.detours) == len(exact.trajectory.detours)
    # a model for another geometry: one line, exit 2
    other = tmp_path / "other.toml"
    other.write_text(text.replace("alpha1 = 60", "alpha1 = 62"))
    with pytest.raises(ScenarioError, match=r"planner\.model_file: .*trained for robot"):
        plan(Scenario.from_file(other))
    assert main(["plan", str(other), "--out", str(tmp_path / "o")]) == 2


def test_default_workspaces():
    assert default_workspace(AgileEye()) == Workspace.box()
    ws = default_workspace(GENERAL)
    h = ws.upper[0]
    assert ws.lower == (-h, -h, -h) and h >= 0.5
    e = np.random.default_rng(5).uniform(-h, h, (2000, 3))
    assert np.isfinite(GENERAL.ik(e, 0)).all() and (GENERAL.kci(e, 0) >= 0.02).all()
    with pytest.raises(InvalidInputError, match="recipe must be one of"):
        NeuralFK.train(GENERAL, "bogus")
    with pytest.raises(InvalidInputError, match="working_modes"):
        NeuralFK.train(GENERAL, "best", working_modes=(9,))


def test_a_general_spm_without_a_model_file_says_what_to_give(tmp_path):
    text = SCENARIO.read_text().replace('fk = "exact"', 'fk = "neural"')
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError, match=r"needs a network trained for this robot "
                                            r"\(planner.model_file"):
        plan(Scenario.from_file(p))  # (the scenario is data: planning needs the network)
    p.write_text(text.replace('fk = "neural"', 'model_file = "missing.npz"'))
    with pytest.raises(ScenarioError, match=r"planner\.model_file: no such model file"):
        Scenario.from_file(p)


def test_a_dataset_of_a_general_spm_uses_its_own_workspace():
    from spmkit.neural.dataset import make_dataset

    d = make_dataset(GENERAL, 200, seed=1)
    ws = default_workspace(GENERAL, tuple(range(8)), seed=1)
    assert d.workspace == ws and d.theta.shape == (8, 200, 3)
    np.testing.assert_allclose(GENERAL.ik(d.euler, 5), d.theta[5], atol=1e-12)
