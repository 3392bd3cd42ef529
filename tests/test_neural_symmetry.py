"""The half-turn symmetry of the Agile Eye and the networks folded by it."""

import io
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from spmkit import AgileEye, SphericalParallelManipulator
from spmkit.errors import InvalidInputError, ModelFileError
from spmkit.neural import NeuralFK, Workspace, mode_chart
from spmkit.neural.symmetry import (
    EULER_SIGNS,
    JOINT_SIGNS,
    check_symmetry,
    fold,
    fold_data,
    unfold,
)

robot = AgileEye()
HALF_TURNS = [None, [1, 0, 0], [0, 1, 0], [0, 0, 1]]  # group elements 0..3
angles = arrays(np.float64, (7, 3), elements=st.floats(-3.1, 3.1))


@pytest.mark.parametrize("k", [1, 2, 3])
def test_euler_signs_are_the_conjugation_by_a_half_turn(k, rng):
    e = rng.uniform(-1.5, 1.5, (500, 3))
    q = Rotation.from_rotvec(np.pi * np.array(HALF_TURNS[k]))
    conj = q * Rotation.from_euler("ZYX", e) * q.inv()
    flipped = Rotation.from_euler("ZYX", e * EULER_SIGNS[k])
    np.testing.assert_allclose(flipped.as_matrix(), conj.as_matrix(), atol=1e-14)


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("mode", range(8))
def test_joint_signs_follow_the_euler_signs_in_every_working_mode(k, mode, rng):
    e = Workspace.box().sample(500, rng)
    chart = mode_chart(robot.ik(e, mode), mode)
    flipped = mode_chart(robot.ik(e * EULER_SIGNS[k], mode), mode)
    np.testing.assert_allclose(flipped, chart * JOINT_SIGNS[k], atol=1e-12)


def test_the_four_elements_form_a_group():
    for table in (JOINT_SIGNS, EULER_SIGNS):
        products = {tuple(a * b) for a in table for b in table}
        assert products == {tuple(row) for row in table}


@settings(max_examples=60, deadline=None)
@given(angles)
def test_fold_lands_in_the_quarter_and_is_undone_by_its_element(theta):
    folded, element = fold(theta)
    assert (folded[:, 0] >= 0).all() and (folded[:, 2] >= 0).all()
    np.testing.assert_array_equal(np.abs(folded), np.abs(theta))
    np.testing.assert_array_equal(folded * JOINT_SIGNS[element], theta)  # self-inverse
    again, identity = fold(folded)
    np.testing.assert_array_equal(again, folded)
    assert (identity == 0).all()
    np.testing.assert_array_equal(unfold(unfold(theta, element), element), theta)


def test_fold_data_keeps_pairs_consistent(rng):
    e = Workspace.box().sample(2000, rng)
    x, y = fold_data(robot.ik(e, 0), e)
    np.testing.assert_allclose(robot.ik(y, 0), x, atol=1e-12)  # still IK pairs
    assert (x[:, [0, 2]] >= 0).all()


def test_a_robot_without_the_symmetry_is_refused():
    check_symmetry(robot, "half-turns")
    other = SphericalParallelManipulator(60, 80, 40, 50, degrees=True)
    with pytest.raises(InvalidInputError, match="lacks the half-turn symmetry"):
        check_symmetry(other, "half-turns")
    with pytest.raises(InvalidInputError, match="symmetry must be"):
        check_symmetry(robot, "mirror")


@pytest.fixture(scope="module")
def folded_model():
    model = NeuralFK.load_default("best")
    assert model.symmetry == "half-turns"
    return model


@pytest.mark.parametrize("mode", [0, 6])
def test_a_folded_model_is_exactly_equivariant(folded_model, mode, rng):
    e = Workspace.box().sample(3000, rng)
    th = robot.ik(e, mode)
    base = folded_model.predict(th, mode)
    for k in (1, 2, 3):
        flipped_theta = robot.ik(e * EULER_SIGNS[k], mode)
        np.testing.assert_allclose(folded_model.predict(flipped_theta, mode),
                                   base * EULER_SIGNS[k], atol=1e-12)


def test_folded_model_round_trips_and_refuses_a_bad_symmetry(folded_model, tmp_path, rng):
    path = folded_model.save(tmp_path / "m.npz")
    back = NeuralFK.load(path)
    assert back.symmetry == "half-turns"
    th = robot.ik(Workspace.box().sample(500, rng), 3)
    np.testing.assert_array_equal(back.predict(th, 3), folded_model.predict(th, 3))
    z = dict(np.load(path))
    meta = json.loads(str(z["metadata"]))
    assert meta["symmetry"] == "half-turns" and "folded" in meta["convention"]
    meta["symmetry"] = "mirror"
    buf = io.BytesIO()
    np.savez(buf, **{**z, "metadata": np.array(json.dumps(meta))})
    buf.seek(0)
    with pytest.raises(ModelFileError, match="symmetry"):
        NeuralFK.load(buf)


def test_unfolded_use_of_a_folded_network_is_wrong(folded_model, rng):
    # the networks only know the quarter: without the fold the answer is far off,
    # so the fold is really part of the model
    e = Workspace.box().sample(2000, rng)
    th = robot.ik(e, 0)
    plain = NeuralFK(robot, folded_model.networks, folded_model.workspace)
    outside = (th[:, 0] < -0.2) | (th[:, 2] < -0.2)
    err = np.abs(plain.predict(th[outside]) - e[outside]).max(axis=1)
    assert np.median(err) > 0.03  # rad; folded: ~4e-5 rad
