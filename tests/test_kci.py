"""The closed-form KCI and the KCI from joint angles and pose, against the SVD."""

import numpy as np
import pytest

from spmkit import AgileEye, SphericalParallelManipulator
from spmkit.errors import InvalidInputError
from spmkit.singularities import kci_of_matrix

ROBOTS = [AgileEye(), SphericalParallelManipulator(*np.deg2rad([60, 80, 40, 50]))]


@pytest.mark.parametrize("robot", ROBOTS, ids=["agile-eye", "general"])
def test_closed_form_kci_matches_the_svd(robot):
    rng = np.random.default_rng(0)
    e = rng.uniform(-1.2, 1.2, (20_000, 3))
    for mode in (0, 3, 6):
        theta = robot.ik(e, mode, on_invalid="nan")
        ok = np.isfinite(theta).all(-1)
        svd = robot.kci(e[ok], mode)
        np.testing.assert_allclose(robot.kci(e[ok], mode, method="closed-form"), svd,
                                   rtol=0, atol=1e-9)
        # from the joint angles and the pose: no IK, the same number
        np.testing.assert_allclose(robot.kci_from_joints(theta[ok], e[ok]), svd,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(robot.kci_from_joints(theta[ok], e[ok],
                                                         method="closed-form"),
                                   svd, rtol=0, atol=1e-9)
        # the compiled kernel (the planner's screen and the tracker's): to rounding
        jacobi = robot.kci_from_joints(theta[ok].reshape(-1, 2, 3) if ok.sum() % 2 == 0
                                       else theta[ok], e[ok].reshape(-1, 2, 3)
                                       if ok.sum() % 2 == 0 else e[ok], method="jacobi")
        np.testing.assert_allclose(jacobi.reshape(-1), svd, rtol=0, atol=1e-12)


def test_closed_form_kci_at_isotropy_near_singularity_and_on_edge_matrices():
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(500, 3, 3)))
    # isotropic (orthogonal: KCI 1), nearly isotropic, repeated singular values, rank 2, zero
    scales = [np.ones(3), [1.0, 1.0, 1.0 - 1e-7], [2.0, 1.0, 1.0], [1.0, 1.0, 0.0],
              [1.0, 1e-4, 1e-4], [1.0, 1e-4, 2e-4], [1.0, 1.0, 1e-6], np.zeros(3)]
    for sc in scales:
        a = q * np.asarray(sc)[None, None, :]
        svd = kci_of_matrix(a)
        cf = kci_of_matrix(a, method="closed-form")
        # where singular values coincide, the cubic's roots merge: 1e-8-level there
        np.testing.assert_allclose(cf, svd, rtol=0, atol=5e-8)
        # near a singularity the small singular value keeps its relative accuracy
        np.testing.assert_allclose(cf, svd, rtol=1e-4, atol=1e-15)
        assert np.all((cf >= 0) & (cf <= 1))


def test_kci_method_and_norm_are_checked():
    a = np.eye(3)[None]
    with pytest.raises(InvalidInputError, match="method"):
        kci_of_matrix(a, method="eig")
    with pytest.raises(InvalidInputError, match="2-norm"):
        kci_of_matrix(a, norm="frobenius", method="closed-form")
    assert kci_of_matrix(a, norm="frobenius")[0] == pytest.approx(1.0, abs=1e-15)
