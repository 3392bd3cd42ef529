"""The certificate of a design: bounds that hold over the whole continuous workspace.

The workspace (:class:`~spmkit.design.workspace.Workspace`) is cut into boxes of
tilt-and-torsion angles; every orientation of a box is reached from its centre by a
turn of the platform of at most ``r`` rad (:meth:`Cells.radius`).  At the centre the
working mode's inverse kinematics gives the joints ``q``, the axes ``u_i, w_i, v_i``,
the rows ``j_i = w_i x v_i`` of J and the diagonal ``k_i = (u_i x w_i) . v_i`` of K.
Along any motion of the platform of length ``s <= r`` from the centre (leg i, with
``s1 = sin(alpha1_i)``, ``s2 = sin(alpha2_i)``):

* ``|v_i'| <= 1`` per rad of turn; the closure ``w_i(q_i) . v_i = cos(alpha2_i)`` moves
  the joint at ``|q_i'| <= s2 / |k_i|`` (``dq`` times ``k_i`` balances ``j_i . omega``),
  and ``|w_i'| = s1 |q_i'|``;
* so ``|k_i|`` stays above ``|k_i(0)| - s1 (x + s)`` with ``x`` the joint's travel, and
  the travel stays below the least root ``X_i`` of ``s1 X^2 - (|k_i| - s1 r) X + s2 r =
  0`` (a continuity argument: the travel cannot first reach ``X_i`` inside the box).
  Where the root exists, the joint's solution continues over the whole box with
  ``|k_i| >= k_min = |k_i| - s1 (X_i + r) > 0``: every orientation of the box has an
  inverse kinematics solution on the same branch (the working mode's bit is the sign
  of ``k_i``), and no serial singularity;
* the rows ``m_i = j_i / k_i`` of ``K^-1 J`` move by at most ``(s1 X_i + r) / k_min +
  s2 s1 (X_i + r) / (|k_i| k_min)``; with ``E`` the root of their squares' sum (a bound
  of the Frobenius, hence the 2-norm, of the change), Weyl's inequality bounds the
  singular values: ``KCI >= (sigma_min - E) / (sigma_max + E)`` over the box.

The declared requirements are certified the same way: a joint's margin to its range
by ``X_i``; the legs' interference by how far each link's centre line moves (a
proximal link's points by ``R_p X_i``, a distal link's by ``R_d max(s1 X_i, r) /
cos(alpha2_i / 2)``, :meth:`~spmkit.robots.body.LegBody.pair_motion`); the static
torques to first order exactly (:func:`_static_terms`); a user's
:class:`~spmkit.constraints.Constraint` by its own :meth:`~spmkit.constraints.
Constraint.bound` of the motion out to the orientation and back (a turn of ``2 r``,
joint travel ``2 max X_i``).

A branch and bound refines the boxes whose bound falls short (below ``min_kci``, a
negative margin, or, for the objective, more than ``tolerance`` below the best value
sampled) until every bound holds or the box budget is spent.  The certified minimum is
the least box bound; the certified mean the measure-weighted mean of the box bounds.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..constraints import Constraint, margins_of
from ..errors import InvalidInputError
from ..robots.inertia import arc_frame
from ..rotations import matrix_to_euler
from .workspace import Cells, Workspace

__all__ = ["Certificate", "Requirements", "bound_cells", "certify", "requirement_margins"]

Array = NDArray[np.float64]
ROUNDING = 1e-12  #: subtracted from every bound (the rounding of the centre's values)
MIN_RADIUS = 1e-7  #: boxes are not split below this radius (rad)
OBJECTIVES = ("min_kci", "mean_kci", "max_torque")
WEAK = 48  #: box centres a failed certificate reports (where the bounds are least)


@dataclass(frozen=True)
class Requirements:
    """What must hold at every orientation of the workspace.

    Attributes
    ----------
    min_kci : float
        KCI at least this (>= 0; a KCI above 0 is always required: no singularity).
    joint_range : JointRange or None
        Every joint within its range.
    body : LegBody or None
        With ``clearance``: the legs' link tubes at least ``clearance`` apart.
    clearance : float
        In the body's length unit.
    constraints : tuple of Constraint
        A user's constraints (each bound to the robot with ``for_robot``).
    max_torque : float or None
        N m: every joint's static torque (gravity on the links, platform and payload of
        the body's masses) at most this.
    interference : bool
        With a body: its tubes must not interfere (as the planner requires of a robot with
        a body); False: the body gives only the masses.
    """

    min_kci: float = 0.0
    joint_range: Any = None
    body: Any = None
    clearance: float = 0.0
    constraints: tuple[Constraint, ...] = ()
    max_torque: float | None = None
    interference: bool = True

    @property
    def static(self) -> bool:
        """The static torques are measured: the body has masses and gravity."""
        return (self.body is not None and self.body.has_masses
                and self.body.gravity is not None and bool(np.any(self.body.gravity)))

    def labels(self) -> list[str]:
        """The names of the margin columns :func:`bound_cells` gives, in order."""
        out = []
        if self.joint_range is not None:
            out += [f"joint {i + 1} range" for i in range(3)]
        if self.body is not None and self.interference:
            from ..robots.body import LINK_PAIRS

            out += [f"links {self.body.pair_label(i)}" for i in range(len(LINK_PAIRS))]
        for c in self.constraints:
            out.append(c.name)
        return out


@dataclass(frozen=True)
class CellBounds:
    """Values at the boxes' centres and bounds over the boxes (one row per box).

    ``kci`` (N,): at the centre (NaN: unreachable there); ``lower`` (N,): KCI >= this
    over the box (-inf: the box's reach is not proven); ``margins``, ``margin_lower``
    (N, k): the requirements' margins at the centre and over the box (k columns,
    :meth:`Requirements.labels`, user constraints reduced to their least column);
    ``torque``, ``torque_upper`` (N,): the largest static joint torque (N m) at the
    centre and over the box (0 without masses and gravity; inf: not bounded)."""

    kci: Array
    lower: Array
    margins: Array
    margin_lower: Array
    torque: Array
    torque_upper: Array

    def take(self, keep: NDArray[np.bool_]) -> CellBounds:
        """The rows ``keep``."""
        return CellBounds(*(x[keep] for x in self._fields()))

    def join(self, other: CellBounds) -> CellBounds:
        """These rows, then ``other``'s."""
        return CellBounds(*(np.concatenate([a, b]) for a, b in
                            zip(self._fields(), other._fields(), strict=True)))

    def _fields(self) -> tuple[Array, ...]:
        return (self.kci, self.lower, self.margins, self.margin_lower, self.torque,
                self.torque_upper)


def _joint_travel(k: Array, r: Array, s1: Array, s2: Array) -> Array:
    """The least root X (N, 3) of ``s1 X^2 - (|k| - s1 r) X + s2 r = 0`` (NaN: none)."""
    b = np.abs(k) - s1 * r[:, None]
    disc = b * b - 4.0 * s1 * s2 * r[:, None]
    ok = (b > 0) & (disc >= 0)
    root = np.sqrt(np.where(ok, disc, 0.0))
    # the smaller root, in the form that does not cancel: 2 c / (b + sqrt(disc))
    x = 2.0 * s2 * r[:, None] / np.where(ok, b + root, 1.0)
    return np.where(ok, x, np.nan)


def _row_derivatives(t: Array, j: Array, k: Array, kappa: Array, u: Array, w: Array,
                     v: Array) -> Array:
    """The derivatives (N, 3, 9) of the rows of ``K^-1 J`` (flattened) along the platform
    turning at unit speed about each base axis ``e_1, e_2, e_3`` (columns)."""
    n = len(j)
    out = np.empty((n, 3, 9))
    for a in range(3):
        omega = np.zeros(3)
        omega[a] = 1.0
        dq = (j @ omega) / kappa  # (N, 3): the closure's joint speeds
        dw = t * dq[..., None]
        dv = np.cross(omega, v)
        dj = np.cross(dw, v) + np.cross(w, dv)
        dk = np.einsum("nij,ij->ni", dj, u)
        dm = dj / k[..., None] - j * (dk / (k * k))[..., None]
        out[:, a] = dm.reshape(n, 9)
    return out


def _row_second_derivatives(t: Array, p: Array, j: Array, k: Array, kappa: Array,
                            u: Array, w: Array, v: Array) -> Array:
    """A bound (N,) of ``||M''||_F`` at the centres over every unit-speed turn of the
    platform about a fixed axis (``M = K^-1 J``), from its exact second derivatives.

    Along ``omega`` (unit, constant): ``v' = omega x v``, ``q' = omega . j / kappa``,
    ``w' = q' t``, ``t' = -q' p`` (``p = w - a``, the turning part of ``w``), ``kappa q''
    = omega . j' - q' kappa'``, ``w'' = q'' t + q' t'``, ``j'' = w'' x v + 2 w' x v' + w x
    v''``, ``k = j . u`` and ``m = j / k``.  The quadratic form ``H[omega, omega]`` is
    evaluated on 6 directions and polarised; ``sup |H[omega, omega]| <= (sum_ab
    ||H_ab||^2)^(1/2)``.
    """
    n = len(j)
    dirs = [np.eye(3)[a] for a in range(3)] + [
        (np.eye(3)[a] + np.eye(3)[b]) / math.sqrt(2.0) for a, b in ((0, 1), (0, 2), (1, 2))]
    out = []
    for omega in dirs:
        v1 = np.cross(omega, v)
        v2 = np.cross(omega, v1)
        q1 = (j @ omega) / kappa
        w1 = t * q1[..., None]
        t1 = -p * q1[..., None]
        j1 = np.cross(w1, v) + np.cross(w, v1)
        kap1 = np.einsum("nij,nij->ni", t1, v) + np.einsum("nij,nij->ni", t, v1)
        q2 = ((j1 @ omega) - q1 * kap1) / kappa
        w2 = t * q2[..., None] + t1 * q1[..., None]
        j2 = np.cross(w2, v) + 2.0 * np.cross(w1, v1) + np.cross(w, v2)
        k1 = np.einsum("nij,ij->ni", j1, u)
        k2 = np.einsum("nij,ij->ni", j2, u)
        m2 = (j2 / k[..., None] - 2.0 * j1 * (k1 / k ** 2)[..., None]
              - j * (k2 / k ** 2)[..., None] + 2.0 * j * (k1 ** 2 / k ** 3)[..., None])
        out.append(m2.reshape(n, 9))
    h = np.zeros((n, 3, 3, 9))
    for a_ in range(3):
        h[:, a_, a_] = out[a_]
    for idx, (a_, b_) in enumerate(((0, 1), (0, 2), (1, 2))):
        h[:, a_, b_] = h[:, b_, a_] = out[3 + idx] - 0.5 * (out[a_] + out[b_])
    return np.sqrt((h * h).sum(axis=(1, 2, 3)))


def _speed_levels(kmin: Array, s1: Array, s2: Array) -> tuple[Array, ...]:
    """Bounds of a leg's rates along a unit-speed turn of the platform, where ``|k| >=
    kmin``: ``|q'|``, ``|j'|``, ``|kappa'|``, ``|q''|``, ``|w''|``, ``|j''|`` (see
    :func:`_second_derivative`)."""
    q1 = s2 / kmin
    j1 = s1 * q1 + 1.0
    k1 = s1 * (q1 + 1.0)
    q2 = (j1 + q1 * k1) / kmin
    w2 = s1 * (q2 + q1 * q1)
    j2 = w2 + 2.0 * s1 * q1 + 1.0
    return q1, j1, k1, q2, w2, j2


def _third_derivative(kmin: Array, s1: Array, s2: Array) -> Array:
    """A bound (N, 3) of the third derivative of each row of ``K^-1 J`` along any
    unit-speed turn of the platform about a fixed axis, where ``|k_i| >= kmin``.

    The levels of :func:`_second_derivative` one order further (with ``q3`` the third
    derivative of the joint: ``kappa q3 = omega . j'' - 2 kappa' q'' - kappa'' q'``,
    ``|kappa''| <= s1 (|q''| + q'^2) + 2 s1 |q'| + s1``, ``|w3| <= s1 (|q3| + 3 |q'| |q''|
    + |q'|^3)``, ``|j3| <= |w3| + 3 |w''| + 3 s1 |q'| + 1``), and of the central
    projection for vectors in any direction: ``|dP[h]| <= |h| (1/c + 1/c^2)``,
    ``|d2P[h, k]| <= 2 |h| |k| (1/c^2 + 1/c^3)``, ``|d3P[h, h, h]| <= 6 |h|^3 (1/c^3 +
    1/c^4)``; ``m3 = d3P[jh', jh', jh'] + 3 d2P[jh', jh''] + dP[jh3]``.
    """
    q1, j1, k1, q2, w2, j2 = _speed_levels(kmin, s1, s2)
    kap2 = w2 + 2.0 * s1 * q1 + s1
    q3 = (j2 + 2.0 * k1 * q2 + kap2 * q1) / kmin
    w3 = s1 * (q3 + 3.0 * q1 * q2 + q1 ** 3)
    j3 = w3 + 3.0 * w2 + 3.0 * s1 * q1 + 1.0
    c = np.minimum(kmin / s2, 1.0)
    h1, h2, h3 = j1 / s2, j2 / s2, j3 / s2
    return (6.0 * h1 ** 3 * (1 / c ** 3 + 1 / c ** 4) + 6.0 * h1 * h2 * (1 / c ** 2 + 1 / c ** 3)
            + h3 * (1 / c + 1 / c ** 2))


def _second_derivative(kmin: Array, s1: Array, s2: Array) -> Array:
    """A bound (N, 3) of the second derivative of each row ``m_i`` of ``K^-1 J`` along any
    unit-speed turn of the platform about a fixed axis, where ``|k_i| >= kmin``.

    ``m = P(jh)`` with ``jh = j / s2`` a unit vector and ``P(x) = x / (x . u)`` the
    central projection onto the plane ``x . u = 1``; for ``h`` normal to ``x``,
    ``|dP[h]| <= |h| / c^2`` and ``|d2P[h, h]| <= 2 |h|^2 sqrt(1 - c^2) / |c|^3`` with
    ``c = x . u = k / s2``, and ``dP[x] = 0``; so ``|m''| <= |d2P[jh', jh']| +
    |dP[jh'']|``.  The speeds: ``|v'|, |v''| <= 1``; ``q' = omega . j / kappa``, ``|q'| <=
    s2 / kmin``; ``|j'| <= s1 |q'| + 1``; ``|kappa'| <= s1 (|q'| + 1)``; ``q'' = (omega .
    j' - q' kappa') / kappa``; ``|w''| <= s1 (|q''| + q'^2)``; ``|j''| <= |w''| + 2 s1 |q'| +
    1``.
    """
    _, j1, _, _, _, j2 = _speed_levels(kmin, s1, s2)
    c = np.minimum(kmin / s2, 1.0)
    return (2.0 * (j1 / s2) ** 2 * np.sqrt(1.0 - c * c) / c ** 3 + (j2 / s2) / (c * c))


def _kci_bounds(m: Array, j: Array, k: Array, t: Array, kappa: Array, u: Array, w: Array,
                v: Array, kmin: Array, r: Array, s1: Array, s2: Array, a_terms: Array
                ) -> tuple[Array, Array, Array, Array]:
    """The KCI (N,) at the centres and its lower bound (N,) over balls of radius ``r``;
    also (N, 4): the least singular value of ``K^-1 J``, the bound of its change, of
    its derivative (per rad) and of its second derivative; and its derivatives (N, 3, 9).

    ``M(p) = M + Delta`` with ``Delta = sum_a delta_a D_a + Q`` (``D_a`` the exact
    derivatives at the centre, ``|delta| <= r``, ``||Q|| <= r^2 / 2`` times the rows'
    second-derivative bounds).  Two bounds, the larger kept: Weyl's, ``sigma`` moved by
    ``||Delta||``; and one exact to first order: in the basis of the singular vectors
    ``|(M + Delta) x|^2 >= x^T (S^2 + 2 sym(S U^T Delta V)) x``, whose least eigenvalue
    is bounded by the Schur complement of the least singular value's row (the smaller
    root of ``(a - mu)(c - mu) = b^2``, ``a`` the least ``sigma^2`` moved by its gradient,
    ``b`` the coupling, ``c`` the next ``sigma^2`` moved by its block's norm), and the
    largest singular value from above alike (plus ``||Delta||^2``).
    """
    uu, sv, vt = np.linalg.svd(m)  # sv descending
    d = _row_derivatives(t, j, k, kappa, u, w, v)  # (N, 3 directions, 9)
    dm = d.reshape(-1, 3, 3, 3)
    lin = np.sqrt((d * d).sum(axis=(1, 2)))  # >= the 2-norm of delta -> sum delta_a D_a
    with np.errstate(divide="ignore", invalid="ignore"):
        crude = np.sqrt((_second_derivative(kmin, s1, s2) ** 2).sum(axis=1))
        third = np.sqrt((_third_derivative(kmin, s1, s2) ** 2).sum(axis=1))
    exact = _row_second_derivatives(t, w - a_terms, j, k, kappa, u, w, v)
    # the remainder after the first order: the crude second-order bound, or the exact
    # second derivative at the centre with a third-order remainder (the smaller)
    q = np.fmin(0.5 * r * r * crude, 0.5 * r * r * exact + r ** 3 / 6.0 * third)
    quad = np.fmin(crude, exact + r * third)  # ||M''|| anywhere in the ball
    e = r * lin + q
    with np.errstate(invalid="ignore"):
        weyl = np.maximum((sv[:, 2] - e) / (sv[:, 0] + e), 0.0)
    # the derivatives in the singular bases, ascending order: A_a = U^T D_a V
    order = [2, 1, 0]
    us, vs, ss = uu[:, :, order], np.swapaxes(vt, 1, 2)[:, :, order], sv[:, order]
    a_ = np.einsum("nim,naij,njl->naml", us, dm, vs)  # (N, 3 directions, 3, 3)
    p = ss[:, None, :, None] * a_ + ss[:, None, None, :] * np.swapaxes(a_, 2, 3)

    def norm2(x: Array) -> Array:  # a bound of the 2-norm of delta -> x(delta): Frobenius
        return np.sqrt((x.reshape(len(x), -1) ** 2).sum(axis=1))

    def root(a: Array, c: Array, b: Array, sign: float) -> Array:
        return 0.5 * ((a + c) + sign * np.sqrt((a - c) ** 2 + 4.0 * b * b))

    pq = 2.0 * ss[:, 2] * q  # the remainder's share of the quadratic form
    lo = root(ss[:, 0] ** 2 - r * norm2(p[:, :, 0, 0]), ss[:, 1] ** 2 - r * norm2(
        p[:, :, 1:, 1:]), r * norm2(p[:, :, 0, 1:]), -1.0) - pq
    hi = root(ss[:, 2] ** 2 + r * norm2(p[:, :, 2, 2]), ss[:, 1] ** 2 + r * norm2(
        p[:, :, :2, :2]), r * norm2(p[:, :, 2, :2]), 1.0) + pq + e * e
    with np.errstate(invalid="ignore", divide="ignore"):
        schur = np.sqrt(np.maximum(lo, 0.0) / hi)
    bound = np.fmax(weyl, schur)
    return (sv[:, 2] / sv[:, 0], np.where(np.isfinite(e), bound, -np.inf),
            np.c_[sv[:, 2], e, lin, quad], d)


def bound_cells(robot: Any, mode: int, workspace: Workspace, cells: Cells,
                req: Requirements) -> CellBounds:
    """The values at the centres of ``cells`` and their bounds over the boxes (see the
    module docstring)."""
    n = len(cells)
    rot = workspace.rotations(cells.centres)
    euler = matrix_to_euler(rot)
    q = robot.ik(euler, mode, on_invalid="nan")
    reach = np.isfinite(q).all(axis=1)
    legs = robot.legs
    qz = np.nan_to_num(q)
    a, b, c = legs.joint_terms
    w = a + b * np.cos(qz)[..., None] + c * np.sin(qz)[..., None]
    t = -b * np.sin(qz)[..., None] + c * np.cos(qz)[..., None]  # dw/dq, |t| = sin(alpha1)
    v = legs.platform_axes_of(rot)
    u = legs.base_axes
    j = np.cross(w, v)
    k = np.einsum("nij,ij->ni", j, u)
    kappa = np.einsum("nij,nij->ni", t, v)  # the closure's dq-derivative, |kappa| = |k|
    s1, s2 = np.sin(legs.arcs[:, 0]), np.sin(legs.arcs[:, 1])
    r = cells.radius()
    x = _joint_travel(k, r, s1, s2)
    kmin = np.abs(k) - s1 * (x + r[:, None])
    good = reach & (np.abs(k) > 0).all(axis=1)
    m = j / np.where(k != 0, k, 1.0)[..., None]  # K^-1 J (rows of good boxes)
    kci = np.full(n, np.nan)
    lower = np.full(n, -np.inf)
    sizes, deriv = np.zeros((n, 4)), np.zeros((n, 3, 9))
    sizes[:, 1] = np.inf
    if good.any():
        kci[good], lower[good], sizes[good], deriv[good] = _kci_bounds(
            m[good], j[good], k[good], t[good], kappa[good], u, w[good], v[good], kmin[good],
            r[good], s1, s2, a)
    kci[reach & ~good] = 0.0
    proven = good & np.isfinite(lower) & (kmin > 0).all(axis=1)
    lower = np.where(proven, lower - ROUNDING, -np.inf)
    margins, margin_lower = _requirement_bounds(robot, req, q, rot, w, v, x, r)
    margins[~reach] = -np.inf
    margin_lower[~proven] = -np.inf
    torque, torque_upper = np.zeros(n), np.zeros(n)
    if req.static:
        torque, torque_upper = _torque_bounds(robot, req, q, euler, rot, m, w, v, r, kmin,
                                              s1, s2, sizes, deriv, proven)
    return CellBounds(kci, lower, margins, margin_lower, torque, torque_upper)


def _torque_bounds(robot: Any, req: Requirements, q: Array, euler: Array, rot: Array,
                   m: Array, w: Array, v: Array, r: Array, kmin: Array,
                   s1: Array, s2: Array, sizes: Array, deriv: Array,
                   proven: NDArray[np.bool_]) -> tuple[Array, Array]:
    """The largest static joint torque (N,) at the centres (N m) and a bound (N,) over
    the boxes, exact to first order: ``|tau_i| <= |tau_i(0)| + r |grad tau_i(0)| + r^2 / 2
    C_i`` with ``C_i`` a bound of the second derivative along every unit-speed turn of
    the box (:func:`_static_terms`)."""
    from ..robots.dynamics import inverse_dynamics

    n = len(q)
    masses = req.body.mass_model_of(robot)
    torque = np.zeros(n)
    upper = np.full(n, np.inf)
    sc, e, lin, quad = sizes.T
    ok = proven & (sc > e)
    if not ok.any():
        return torque, upper
    zero = np.zeros((int(ok.sum()), 3))
    tau = np.abs(inverse_dynamics(robot, masses, q[ok], zero, zero, poses=euler[ok]))
    torque[ok] = tau.max(axis=1)
    _, grad, second = _static_terms(masses, rot[ok], m[ok], w[ok], v[ok],
                                    robot.legs.base_axes, deriv[ok], kmin[ok], s1, s2,
                                    sc[ok] - e[ok], lin[ok] + r[ok] * quad[ok], quad[ok],
                                    r[ok])
    rr = r[ok, None]
    total = tau + rr * np.linalg.norm(grad, axis=2) + 0.5 * rr * rr * second
    bound = total.max(axis=1) * (1.0 + 1e-12) + ROUNDING
    upper[ok] = np.where(np.isnan(bound), np.inf, bound)  # (no NaN ever passes as proof)
    return torque, upper


def _leibniz(f: tuple[Array, ...], g: tuple[Array, ...]) -> tuple[Array, Array, Array]:
    """Bounds of a product's value and first two derivatives from its factors' (``|f|,
    |f'|, |f''|`` and ``g``'s)."""
    return (f[0] * g[0], f[1] * g[0] + f[0] * g[1],
            f[2] * g[0] + 2.0 * f[1] * g[1] + f[0] * g[2])


def _static_terms(masses: Any, rot: Array, m: Array, w: Array, v: Array, u: Array,
                  deriv: Array, kmin: Array, s1: Array, s2: Array, sl: Array,
                  m1: Array, quad: Array, r: Array) -> tuple[Array, Array, Array]:
    """The static joint torques at the centres, their exact gradients and a bound of
    their second derivatives over the boxes.

    At rest every body's moment about O is ``y_b = m_b g x rho_b`` (``rho_b`` its centre
    of mass, base frame) and the torques (geometric joint sense) are ``tau = P^T Y + Z``
    with ``P = M^-1`` (``omega = P qdot``, ``M = K^-1 J``), ``Y = y_p + sum_i b_i h_i``
    and ``Z_i = u_i . (y_proximal_i + y_distal_i) - (u_i . b_i) h_i``, where ``b_i = v_i x
    (w_i x v_i) = w_i - cos(alpha2_i) v_i`` and ``h_i = w_i . y_distal_i / sin^2
    alpha2_i`` (the distal link turns at ``omega_d = qdot_i u_i + b1 w_i``, ``b1 = ((omega
    - qdot_i u_i) x v_i) . n_i / sin^2 alpha2_i``, ``n_i = w_i x v_i``).

    Along a unit-speed turn ``omega`` at the centre: ``q' = m_i . omega``, ``w' = q' u x w``,
    ``v' = omega x v``, ``rho_p' = omega x rho_p``, ``rho_proximal' = q' u x rho``,
    ``rho_distal' = omega_d x rho``, ``P' = -P M' P``.  Over the box: ``||P|| <= 1 / sl``,
    ``||M'|| <= m1``, ``||M''|| <= quad``; the legs' rates by :func:`_speed_levels`
    (``|w'| <= s1 |q'|``, ``|v'|, |v''| <= 1``); a distal link's centre ``rho = A_w w +
    A_v v + A_n n`` (its frame: x = w, z = n / sin alpha2); the products' derivatives by
    Leibniz' rule.  Returns ``tau`` (N, 3), ``grad`` (N, 3 joints, 3 directions) and the
    bound (N, 3).
    """
    g = np.asarray(masses.gravity, dtype=np.float64)
    nb = len(m)
    p = np.linalg.inv(m)  # omega = P qdot
    cos2 = np.einsum("nij,nij->ni", w, v)
    sin2sq = s2 * s2
    carried = masses.carried
    rho_p = rot @ np.asarray(carried.com, dtype=np.float64)
    frames_p = arc_frame(np.broadcast_to(u, w.shape), w)
    frames_d = arc_frame(w, v)
    rho_x = np.stack([frames_p[:, i] @ np.asarray(masses.proximal[i].com, dtype=np.float64)
                      for i in range(3)], axis=1)
    rho_d = np.stack([frames_d[:, i] @ np.asarray(masses.distal[i].com, dtype=np.float64)
                      for i in range(3)], axis=1)
    mass_x = np.array([b.mass for b in masses.proximal])[:, None]
    mass_d = np.array([b.mass for b in masses.distal])[:, None]

    def moment(mass: Any, rho: Array) -> Array:
        return mass * np.cross(g, rho)

    b = w - cos2[..., None] * v
    yd = moment(mass_d, rho_d)
    h = np.einsum("nij,nij->ni", w, yd) / sin2sq
    ub = np.einsum("nij,ij->ni", b, u)
    big_y = moment(carried.mass, rho_p) + np.einsum("nij,ni->nj", b, h)
    z = np.einsum("nij,ij->ni", moment(mass_x, rho_x) + yd, u) - ub * h
    tau_p = np.einsum("nij,ni->nj", p, big_y)  # the part through the platform, P^T Y
    tau = tau_p + z
    n_ = np.cross(w, v)
    uw = np.cross(np.broadcast_to(u, w.shape), w)
    grad = np.empty((nb, 3, 3))
    grad_p = np.empty((nb, 3, 3))
    dm = deriv.reshape(-1, 3, 3, 3)
    for a_ in range(3):
        omega = np.eye(3)[a_]
        q1 = m @ omega
        w1 = uw * q1[..., None]
        v1 = np.cross(omega, v)
        b1 = np.einsum("nij,nij->ni", np.cross(omega - q1[..., None] * u, v), n_) / sin2sq
        omega_d = q1[..., None] * u + b1[..., None] * w
        yd1 = moment(mass_d, np.cross(omega_d, rho_d))
        h1 = (np.einsum("nij,nij->ni", w1, yd) + np.einsum("nij,nij->ni", w, yd1)) / sin2sq
        bb1 = w1 - cos2[..., None] * v1
        y1 = (moment(carried.mass, np.cross(omega, rho_p)) + np.einsum("nij,ni->nj", bb1, h)
              + np.einsum("nij,ni->nj", b, h1))
        yx1 = moment(mass_x, q1[..., None] * np.cross(u, rho_x))
        z1 = (np.einsum("nij,ij->ni", yx1 + yd1, u) - np.einsum("nij,ij->ni", bb1, u) * h
              - ub * h1)
        p1 = -p @ dm[:, a_] @ p
        grad_p[:, :, a_] = np.einsum("nij,ni->nj", p1, big_y) + np.einsum("nij,ni->nj", p, y1)
        grad[:, :, a_] = grad_p[:, :, a_] + z1
    return tau, grad, _static_second(masses, cos2, kmin, s1, s2, sl, m1, quad, r, tau_p,
                                     grad_p)


def _static_second(masses: Any, cos2: Array, kmin: Array, s1: Array, s2: Array,
                   sl: Array, m1: Array, quad: Array, r: Array, tau_p: Array,
                   grad_p: Array) -> Array:
    """The bound (N, 3) of the static torques' second derivatives over the boxes (see
    :func:`_static_terms`; ``cos2`` (N, 3) the legs' ``w_i . v_i``, ``tau_p`` and
    ``grad_p`` the platform part ``P^T Y`` and its gradient at the centres)."""
    gn = float(np.linalg.norm(masses.gravity))
    carried = masses.carried
    sin2sq = s2 * s2
    mass_x = np.array([b.mass for b in masses.proximal])[:, None]
    mass_d = np.array([b.mass for b in masses.distal])[:, None]
    q1, _, _, q2, w2, _ = _speed_levels(kmin, s1, s2)
    one = np.ones_like(kmin)
    ww = (one, s1 * q1, w2)  # |w|, |w'|, |w''|
    vv = (one, one, one)
    nn = (s2 * one, ww[1] + 1.0, ww[2] + 2.0 * ww[1] + 1.0)  # n = w x v
    com_d = np.array([b_.com for b_ in masses.distal], dtype=np.float64)
    cot = cos2 / s2
    aw = np.abs(com_d[:, 0] - com_d[:, 1] * cot)
    av, an = np.abs(com_d[:, 1]) / s2, np.abs(com_d[:, 2]) / s2
    rd = tuple(aw * ww[k] + av * vv[k] + an * nn[k] for k in range(3))
    rd = (np.linalg.norm(com_d, axis=1) * one, rd[1], rd[2])
    ydk = tuple(mass_d[:, 0] * gn * x for x in rd)
    hk = tuple(x / sin2sq for x in _leibniz(ww, ydk))
    bk = (s2 * one, ww[1] + np.abs(cos2), ww[2] + np.abs(cos2))
    beta = _leibniz(bk, hk)
    yk = tuple(carried.mass * gn * float(np.linalg.norm(carried.com)) + x.sum(axis=1)
               for x in beta)
    com_x = np.array([np.linalg.norm(b_.com) for b_ in masses.proximal])
    zx2 = mass_x[:, 0] * gn * com_x * (q2 + q1 * q1)
    z2 = zx2 + ydk[2] + _leibniz(bk, hk)[2]
    jp = 1.0 / sl
    pp = (2.0 * jp ** 3 * m1 ** 2 + jp ** 2 * quad, jp ** 2 * m1, jp)  # ||P''||, ||P'||, ||P||
    crude = pp[0] * yk[0] + 2.0 * pp[1] * yk[1] + pp[2] * yk[2]
    # or from M^T T = Y (T = P^T Y): M^T T'' = Y'' - 2 M'^T T' - M''^T T, with T and T'
    # over the box from their centre values and T'' itself: T'' <= a + c T''
    g0 = np.linalg.norm(tau_p, axis=1)
    g1 = np.sqrt((grad_p * grad_p).sum(axis=(1, 2)))
    a = jp * (yk[2] + 2.0 * m1 * g1 + quad * (g0 + r * g1))
    c = jp * (2.0 * m1 * r + 0.5 * quad * r * r)
    with np.errstate(divide="ignore", invalid="ignore"):
        fixed = np.where(c < 1.0, a / (1.0 - c), np.inf)
    return np.fmin(crude, fixed)[:, None] + z2


def requirement_margins(robot: Any, req: Requirements, q: Array, rot: Array,
                        w: Array | None = None, v: Array | None = None
                        ) -> list[tuple[str, Array]]:
    """The requirements' margins at configurations, each ``(kind, (N, k))``: ``"joint"``
    (joint ranges, rad), ``"body"`` (the legs' tubes: centre-line distance ``- 2
    link_radius - clearance``, the body's unit), then one ``"user"`` per constraint of
    ``req`` (its columns; -inf where ``q`` is NaN).  The certificate and the search's grid
    score both read them.

    Parameters
    ----------
    robot : SphericalManipulator
    req : Requirements
    q : ndarray, shape (N, 3)
        Joint values (rad).
    rot : ndarray, shape (N, 3, 3)
        Platform rotations.
    w, v : ndarray, shape (N, 3, 3), optional
        The legs' intermediate and platform axes of ``q`` and ``rot`` (computed here when
        the body needs them and they are not given).
    """
    out: list[tuple[str, Array]] = []
    if req.joint_range is not None:
        out.append(("joint", req.joint_range.margins(q)))
    if req.body is not None and req.interference:
        body = req.body
        legs = robot.legs
        w = legs.intermediate_axes(q) if w is None else w
        v = legs.platform_axes_of(rot) if v is None else v
        out.append(("body", body.pair_distances(legs.base_axes, v, w)
                    - 2.0 * body.link_radius - req.clearance))
    ok = np.isfinite(q).all(axis=1)
    for c in req.constraints:
        mk = margins_of(c.for_robot(robot), q[ok], rot[ok]) if ok.any() else None
        m = np.full((len(q), 1 if mk is None else mk.shape[1]), -np.inf)
        if mk is not None:
            m[ok] = mk
        out.append(("user", m))
    return out


def _requirement_bounds(robot: Any, req: Requirements, q: Array, rot: Array, w: Array,
                        v: Array, x: Array, r: Array) -> tuple[Array, Array]:
    """The requirements' margins (N, k) at the centres and their bounds over the boxes."""
    cols, lows = [], []
    travel = np.nan_to_num(x, nan=np.inf)
    ok = np.isfinite(q).all(axis=1)
    users = iter(req.constraints)
    for kind, m in requirement_margins(robot, req, q, rot, w, v):
        if kind == "joint":
            cols.append(m)
            lows.append(m - travel)
        elif kind == "body":
            a2 = robot.legs.arcs[:, 1]
            distal = (np.maximum(np.sin(robot.legs.arcs[:, 0]) * travel, r[:, None])
                      / np.cos(0.5 * a2))
            cols.append(m)
            lows.append(m - req.body.pair_motion(travel, distal))
        else:
            bound = next(users).for_robot(robot)
            low = np.full(len(q), -np.inf)
            if ok.any():
                # the motion out to any orientation of the box and back: turn 2 r, travel 2 X
                jj, rr, mm = (np.repeat(a, 2, axis=0) for a in (q[ok], rot[ok], m[ok]))
                steps = np.repeat(2.0 * r[ok], 2)[:-1]
                jsteps = np.repeat(2.0 * travel[ok].max(axis=1), 2)[:-1]
                b = np.asarray(bound.bound(jj, rr, mm, steps, jsteps), dtype=np.float64)[0::2]
                low[ok] = np.nan_to_num(b.min(axis=1), nan=-np.inf)
            cols.append(m.min(axis=1)[:, None])
            lows.append(low[:, None])
    n = len(q)
    if not cols:
        return np.empty((n, 0)), np.empty((n, 0))
    return np.concatenate(cols, axis=1), np.concatenate(lows, axis=1) - ROUNDING


@dataclass(frozen=True)
class Certificate:
    """What a design's certificate proved over the continuous workspace.

    Attributes
    ----------
    proven : bool
        Every orientation of the workspace has an inverse kinematics solution in the
        working mode (one branch, no singularity), its KCI >= ``min_kci_lower`` >=
        the required ``min_kci``, and every requirement holds (``margins`` >= 0).
    objective : str
        ``"min_kci"``, ``"mean_kci"`` or ``"max_torque"``.
    value : float
        The certified objective: a lower bound of the least KCI over the workspace, or
        of its mean (Haar measure); for ``max_torque`` an upper bound (N m) of the
        largest static joint torque.  -inf (+inf for ``max_torque``) when not proven.
    sampled : float
        The same measure over the boxes' centres (the least, the weighted mean, the
        largest torque): ``value <= sampled`` (``>=`` for ``max_torque``).
    min_kci_lower : float
        The certified lower bound of the least KCI.
    margins : dict of str to float
        Each requirement's certified least margin (its unit).
    cells : int
        Boxes of the final partition.
    max_radius, min_radius : float
        The largest and the smallest box radius (rad).
    reason : str
        Empty when proven, else what failed (and where: ``witness``).
    witness : list of float or None
        ``(phi, theta, sigma)`` deg of a box centre where a requirement fails.
    seconds : float
    method : str
    max_torque : float or None
        With masses and gravity: the certified bound (N m) of every joint's static torque
        over the workspace.
    weak : ndarray, shape (K, 3)
        Where it failed: the centres (rad) of the boxes with the least bound of the
        quantity that failed (empty when proven); the search adds them to its grid.
    """

    proven: bool
    objective: str
    value: float
    sampled: float
    min_kci_lower: float
    margins: dict[str, float]
    cells: int
    max_radius: float
    min_radius: float
    reason: str = ""
    witness: list[float] | None = None
    seconds: float = 0.0
    weak: Array = field(default_factory=lambda: np.empty((0, 3)), repr=False)
    max_torque: float | None = None
    method: str = field(default="branch and bound over tilt-and-torsion boxes: inverse "
                                 "kinematics at the centre, joint travel and Weyl bounds of "
                                 "the singular values of K^-1 J over the box")

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (numbers; -inf as None)."""
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {"proven": self.proven, "objective": self.objective, "value": num(self.value),
                "sampled": num(self.sampled), "min_kci_lower": num(self.min_kci_lower),
                "margins": {k: num(v) for k, v in self.margins.items()},
                "cells": self.cells, "max_radius_rad": self.max_radius,
                "min_radius_rad": self.min_radius, "reason": self.reason,
                "witness_deg": self.witness, "seconds": self.seconds, "method": self.method,
                "max_static_torque_nm": (None if self.max_torque is None
                                         else num(self.max_torque))}


def _measures(objective: str, b: CellBounds, weight: Array) -> tuple[float, float]:
    """The certified and the sampled objective of the boxes."""
    if objective == "min_kci":
        return float(b.lower.min()), float(np.nanmin(b.kci))
    if objective == "max_torque":  # an upper bound, and the largest sampled
        return float(b.torque_upper.max()), float(b.torque.max())
    total = weight.sum()
    return (float((weight * np.maximum(b.lower, 0.0)).sum() / total),
            float((weight * np.nan_to_num(b.kci)).sum() / total))


def _to_refine(objective: str, b: CellBounds, weight: Array, req: Requirements,
               tolerance: float) -> NDArray[np.bool_]:
    """The boxes whose bounds fall short."""
    need = _short_of(b, req)
    value, sampled = _measures(objective, b, weight)
    if objective == "min_kci":
        need |= b.lower < sampled * (1.0 - tolerance)
    elif objective == "max_torque":
        # (the absolute slack: the bound's rounding term, where every torque is 0)
        need |= ~(b.torque_upper <= sampled * (1.0 + tolerance) + 2.0 * ROUNDING)
    elif value < sampled * (1.0 - tolerance):
        gap = weight * (np.nan_to_num(b.kci) - np.maximum(b.lower, 0.0))
        order = np.argsort(gap)[::-1]
        share = np.cumsum(gap[order])
        need[order[: int(np.searchsorted(share, 0.5 * share[-1])) + 1]] = True
    return need


def _failure(b: CellBounds, cells: Cells, req: Requirements) -> tuple[str, int] | None:
    """What fails at a box centre (no bound can mend it), and which box."""
    labels = req.labels()
    bad = np.flatnonzero(~np.isfinite(b.kci))
    if len(bad):
        return "unreachable in the working mode", int(bad[0])
    low = np.flatnonzero(~(b.kci > max(req.min_kci, 0.0)))
    if len(low):
        i = int(low[np.argmin(b.kci[low])])
        return f"KCI {b.kci[i]:.4g} below min_kci {req.min_kci:g}", i
    neg = np.argwhere(b.margins < 0)
    if len(neg):
        i, col = (int(t) for t in neg[0])
        return f"{labels[col]}: margin {b.margins[i, col]:.4g} < 0", i
    if req.max_torque is not None and (b.torque > req.max_torque).any():
        i = int(np.argmax(b.torque))
        return f"static torque {b.torque[i]:.4g} N m above max_torque {req.max_torque:g}", i
    return None


def certify(robot: Any, mode: int, workspace: Workspace, req: Requirements, *,
            objective: str = "min_kci", tolerance: float = 0.01, max_cells: int = 400_000,
            settle: int = 40_000, initial: tuple[int, int, int] = (8, 16, 6)) -> Certificate:
    """Prove the design over the continuous workspace (see the module docstring).

    Parameters
    ----------
    robot : SphericalManipulator
        The design.
    mode : int
        Its working mode.
    workspace : Workspace
    req : Requirements
    objective : {"min_kci", "mean_kci", "max_torque"}
        What is bounded to within ``tolerance`` (relative) of its sampled value.
    tolerance : float
        Relative gap, in (0, 1), at which the refinement stops.
    max_cells : int
        The largest partition (the bound reached with it is reported otherwise).
    settle : int
        Beyond this many boxes the proof stops when a requirement (KCI >= ``min_kci``,
        every margin >= 0, the torques) is unproven on a box whose centre meets it with
        less room than a tenth of the box's bound spread: a requirement met with no room,
        as a margin that stays at 0, cannot be proven by any partition.
    initial : (int, int, int)
        Tilt bands, azimuth sectors and torsion slices of the first partition.

    Returns
    -------
    Certificate
    """
    if objective not in OBJECTIVES:
        raise InvalidInputError(f"objective must be one of {', '.join(OBJECTIVES)}, got "
                                f"{objective!r}")
    if (objective == "max_torque" or req.max_torque is not None) and not req.static:
        raise InvalidInputError("static torques need a body with masses and gravity")
    if not 0 < tolerance < 1:
        raise InvalidInputError(f"tolerance must lie in (0, 1), got {tolerance!r}")
    t0 = time.perf_counter()
    cells = workspace.cells(*initial)
    b = bound_cells(robot, mode, workspace, cells, req)
    reason, witness = "", None
    while True:
        fail = _failure(b, cells, req)
        if fail is not None:
            reason, i = fail
            witness = np.rad2deg(cells.centres[i]).round(6).tolist()
            break
        need = _to_refine(objective, b, cells.measure, req, tolerance)
        need &= cells.radius() > MIN_RADIUS
        if not need.any() or len(cells) + need.sum() > max_cells:
            break
        if len(cells) > settle and _stuck(b, req):
            max_cells = len(cells)  # (the message names the partition reached)
            break
        index = np.flatnonzero(need)
        fresh = cells.split(index)
        keep = np.ones(len(cells), dtype=bool)
        keep[index] = False
        halves = Cells(fresh.lower[keep.sum():], fresh.upper[keep.sum():])
        b = b.take(keep).join(bound_cells(robot, mode, workspace, halves, req))
        cells = fresh
    value, sampled = _measures(objective, b, cells.measure)
    min_lower = float(b.lower.min())
    margin_low = b.margin_lower.min(axis=0) if len(cells) else np.empty(0)
    margins = dict(zip(req.labels(), (float(m) for m in margin_low), strict=True))
    reason = reason or _unproven(b, req, max_cells)
    proven = not reason
    r = cells.radius()
    worst = -math.inf if objective != "max_torque" else math.inf
    return Certificate(proven, objective, value if proven else worst, sampled,
                       min_lower, margins, len(cells), float(r.max()), float(r.min()),
                       reason, witness, time.perf_counter() - t0,
                       np.empty((0, 3)) if proven else _weak(b, cells, req),
                       float(b.torque_upper.max()) if req.static else None)


def _short_of(b: CellBounds, req: Requirements) -> NDArray[np.bool_]:
    """The boxes whose bounds do not (yet) prove a requirement."""
    out = ~(b.lower > max(req.min_kci, 0.0)) | (b.margin_lower < 0).any(axis=1)
    if req.max_torque is not None:
        out |= ~(b.torque_upper <= req.max_torque)
    return out


def _stuck(b: CellBounds, req: Requirements) -> bool:
    """Some box leaves a requirement unproven with its centre's value within a tenth of
    its bound's spread from the requirement: the requirement holds with no room there
    (as a margin that stays at 0), or fails between the centres; smaller boxes shrink the
    spread, not the room."""
    def tight(gap: Array, spread: Array, unproven: NDArray[np.bool_]) -> bool:
        sel = unproven & np.isfinite(spread)
        return bool((gap[sel] < 0.1 * spread[sel]).any())

    if tight(b.kci - req.min_kci, b.kci - b.lower, ~(b.lower > max(req.min_kci, 0.0))):
        return True
    if tight(b.margins, b.margins - b.margin_lower, b.margin_lower < 0):
        return True
    return req.max_torque is not None and tight(req.max_torque - b.torque,
                                                b.torque_upper - b.torque,
                                                ~(b.torque_upper <= req.max_torque))


def _unproven(b: CellBounds, req: Requirements, cells: int) -> str:
    """Which requirement the bounds of a partition of ``cells`` boxes do not prove ("":
    every one proven)."""
    low = float(b.lower.min())
    margin_low = b.margin_lower.min(axis=0) if len(b.lower) else np.empty(0)
    if not low > max(req.min_kci, 0.0):
        return f"KCI >= {req.min_kci:g} not proven within {cells} boxes (certified {low:.4g})"
    if (margin_low < 0).any():
        col = int(np.argmin(margin_low))
        return (f"{req.labels()[col]} not proven within {cells} boxes (certified margin "
                f"{margin_low[col]:.4g})")
    if req.max_torque is not None and not b.torque_upper.max() <= req.max_torque:
        return (f"static torque <= {req.max_torque:g} N m not proven within {cells} boxes "
                f"(certified {b.torque_upper.max():.4g} N m)")
    return ""


def _weak(b: CellBounds, cells: Cells, req: Requirements, count: int = WEAK) -> Array:
    """The centres (K, 3) of the boxes with the least bound of the quantity that fails
    most (the KCI's shortfall below ``min_kci``, or a margin's)."""
    short = np.c_[max(req.min_kci, 0.0) - np.nan_to_num(b.lower, neginf=-1.0),
                  -np.nan_to_num(b.margin_lower, neginf=-1e300)]
    if req.max_torque is not None:  # the torque's shortfall relative to its limit
        over = np.nan_to_num(b.torque_upper, posinf=1e300) / req.max_torque - 1.0
        short = np.c_[short, over]
    col = int(np.argmax(short.max(axis=0)))
    order = np.argsort(-short[:, col])[:count]
    return cells.centres[order]
