"""Compiled loops of the control period (numba), with the same arithmetic as plain numpy.

Every function here is written as scalar loops over few samples, compiled by
numba, or interpreted (``compiled=False``, the same arithmetic).  The closure
Newton and the regularity test are the closure core's
(:mod:`spmkit.robots.closure`), as every other consumer's.

Conventions: joint axes ``w_i(theta_i) = a_i + b_i cos(theta_i) + c_i sin(theta_i)``
(a revolute joint turns its link about a fixed axis), platform axes ``v_i = R p_i``,
closure ``w_i . v_i = cos(alpha2_i)``; rotations (3, 3); ZYX Euler angles.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._numba import njit
from ..constraints import rules
from ..robots.closure import is_regular, newton, regularity
from ..robots.closure.newton import quaternion_of
from ..robots.kci_kernels import euler_matrices
from ..robots.kci_kernels import joint_axes as _joint_axes
from ..robots.kci_kernels import kci_of as _kci

Array = NDArray[np.float64]

#: closure residual of an accepted solution (the regularity test is the closure core's)
TOL = 1e-12
ITERATIONS = 12
LOCK = 1e-12  #: cos(theta) below this is gimbal lock (as spmkit.rotations.matrix_to_euler)


@njit(cache=True)
def _wrap(x: float) -> float:
    y = (x + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if y == -math.pi else y


@njit(cache=True)
def _euler(r: Array, out: Array) -> None:
    ct = math.hypot(r[0, 0], r[1, 0])
    out[1] = math.atan2(-r[2, 0], ct)
    if ct < LOCK:
        out[0] = _wrap(math.atan2(-r[0, 1], r[1, 1]))
        out[2] = 0.0
    else:
        out[0] = _wrap(math.atan2(r[1, 0], r[0, 0]))
        out[2] = _wrap(math.atan2(r[2, 1], r[2, 2]))


@njit(cache=True)
def fk_samples(theta: Array, guesses: Array, chain: bool, sign: float, a: Array, b: Array,
               c: Array, p: Array, closure: Array, u: Array) -> tuple[Array, Array, Array,
                                                                      Array, Array]:
    """FK of joint samples (N, 3) in the branch of det J's ``sign``.

    Sample k starts from ``guesses[k]`` (N, 3, 3), or with ``chain`` from sample
    k-1's solution (the first from ``guesses[0]``), by the closure Newton of
    :func:`spmkit.robots.closure.newton`.  Returns the rotations (N, 3, 3), Euler
    angles (N, 3), KCI (N,) = 1/cond2(K^-1 J), the row-normalised det J (N,) and
    whether each is a regular solution on the branch (N,): the one test of
    :func:`spmkit.robots.closure.is_regular` (residual <= TOL, no parallel
    singularity, no folded leg: never the Agile Eye's lock-ups, which close for any
    joints) with det J of the sign asked for (0: either).
    """
    n = theta.shape[0]
    rots = np.empty((n, 3, 3))
    euler = np.empty((n, 3))
    kci = np.zeros(n)
    dets = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    w, amat, q = np.empty((3, 3)), np.empty((3, 3)), np.empty(4)
    rot = guesses[0].copy()
    for k in range(n):
        if not chain or k == 0:
            rot[:, :] = guesses[k]
        _joint_axes(theta[k], a, b, c, w)
        quaternion_of(rot, q)
        err = newton(w, q, p, closure, ITERATIONS, TOL, rot)[0]
        det_j, det_k = regularity(w, rot, p, u)
        rots[k] = rot
        _euler(rot, euler[k])
        dets[k] = det_j
        ok[k] = is_regular(err, det_j, det_k, TOL) and (sign == 0.0 or (det_j > 0) == (sign > 0))
        kci[k] = _kci(w, rot, p, u, amat)
    return rots, euler, kci, dets, ok


@njit(cache=True)
def _geodesic(ra: Array, rb: Array) -> float:
    """Rotation angle of ra^T rb, by atan2 (accurate near 0 and pi)."""
    m = ra.T @ rb
    x = m[2, 1] - m[1, 2]
    y = m[0, 2] - m[2, 0]
    z = m[1, 0] - m[0, 1]
    return math.atan2(0.5 * math.sqrt(x * x + y * y + z * z),
                      0.5 * (m[0, 0] + m[1, 1] + m[2, 2] - 1.0))


@njit(cache=True)
def ball_margins(euler: Array, rots: Array, centers: Array, center_rots: Array, radii: Array,
                 geodesic: bool) -> Array:
    """``distance - radius`` (N, B) from poses (Euler (N, 3) and rotations (N, 3, 3)) to balls."""
    n, nb = euler.shape[0], centers.shape[0]
    out = np.empty((n, nb))
    for k in range(n):
        for j in range(nb):
            if geodesic:
                out[k, j] = _geodesic(center_rots[j], rots[k]) - radii[j]
            else:
                s = 0.0
                for i in range(3):
                    e = euler[k, i] - centers[j, i]
                    e -= 2.0 * math.pi * np.round(e / (2.0 * math.pi))
                    s += e * e
                out[k, j] = math.sqrt(s) - radii[j]
    return out


@njit(cache=True)
def chords(euler: Array, rots: Array, geodesic: bool) -> Array:
    """Pose distances (N-1,) between consecutive samples."""
    n = euler.shape[0]
    out = np.empty(max(n - 1, 0))
    for k in range(n - 1):
        if geodesic:
            out[k] = _geodesic(rots[k], rots[k + 1])
        else:
            s = 0.0
            for i in range(3):
                e = euler[k + 1, i] - euler[k, i]
                e -= 2.0 * math.pi * np.round(e / (2.0 * math.pi))
                s += e * e
            out[k] = math.sqrt(s)
    return out


@njit(cache=True)
def ik_samples(euler: Array, a: Array, b: Array, c: Array, p: Array, closure: Array,
               signs: Array, near: Array, lower: Array, upper: Array) -> Array:
    """IK (N, 3) of poses (N, 3): per leg ``theta = atan2(c.v, b.v) + sign acos((cos(alpha2)
    - a.v) / rho)``, the branch ``signs`` (3,) of the working mode, each angle the turn
    nearest ``near`` (3,) (moved by 2 pi into [lower, upper] if it falls outside); NaN
    where a leg has no solution."""
    n = euler.shape[0]
    rots = euler_matrices(euler)
    out = np.empty((n, 3))
    for k in range(n):
        for i in range(3):
            v0 = rots[k, 0, 0] * p[i, 0] + rots[k, 0, 1] * p[i, 1] + rots[k, 0, 2] * p[i, 2]
            v1 = rots[k, 1, 0] * p[i, 0] + rots[k, 1, 1] * p[i, 1] + rots[k, 1, 2] * p[i, 2]
            v2 = rots[k, 2, 0] * p[i, 0] + rots[k, 2, 1] * p[i, 1] + rots[k, 2, 2] * p[i, 2]
            cb = b[i, 0] * v0 + b[i, 1] * v1 + b[i, 2] * v2
            cs = c[i, 0] * v0 + c[i, 1] * v1 + c[i, 2] * v2
            rhs = closure[i] - (a[i, 0] * v0 + a[i, 1] * v1 + a[i, 2] * v2)
            rho = math.hypot(cb, cs)
            if rho < 1e-12 or abs(rhs) > rho + 1e-12:
                out[k, i] = np.nan
            else:
                t = math.atan2(cs, cb) + signs[i] * math.acos(min(1.0, max(-1.0, rhs / rho)))
                t = near[i] + _wrap(t - near[i])
                if t > upper[i]:
                    t -= 2.0 * math.pi
                elif t < lower[i]:
                    t += 2.0 * math.pi
                out[k, i] = t
    return out


@njit(cache=True)
def principal(euler: Array) -> Array:
    """The principal ZYX form (N, 3) of Euler triples (N, 3): the same rotations."""
    rots = euler_matrices(euler)
    out = np.empty_like(euler)
    for k in range(euler.shape[0]):
        _euler(rots[k], out[k])
    return out


@njit(cache=True)
def config_margins(theta: Array, euler: Array, rots: Array, kci: Array, centers: Array,
                   center_rots: Array, radii: Array, clearance: float, geodesic: bool,
                   min_kci: float, lower: Array, upper: Array) -> Array:
    """Smallest margins (N, 3) of configurations: to a ball (distance - radius -
    clearance; inf without balls), ``KCI - min_kci``, to a joint stop (rad)."""
    n, nb = euler.shape[0], centers.shape[0]
    out = np.empty((n, 3))
    m = ball_margins(euler, rots, centers, center_rots, radii, geodesic)
    for k in range(n):
        low = np.inf
        for j in range(nb):
            low = min(low, m[k, j] - clearance)
        out[k, 0] = low
        out[k, 1] = kci[k] - min_kci
        r = np.inf
        for i in range(3):
            r = min(r, theta[k, i] - lower[i], upper[i] - theta[k, i])
        out[k, 2] = r
    return out


_interval_bound = njit(cache=True)(rules.interval_bound)
_kci_change = njit(cache=True)(rules.kci_change)


@njit(cache=True)
def path_bounds(theta: Array, euler: Array, rots: Array, kci: Array, speed: Array,
                dt: Array, chord: Array, centers: Array, center_rots: Array, radii: Array,
                clearance: float, geodesic: bool, min_kci: float, lower: Array,
                upper: Array, vmax: Array, amax: Array, arc_factor: float,
                slope_factor: float) -> tuple[float, int, float, float]:
    """Certified lower bounds over a sampled motion (N samples, N-1 intervals), by the
    rules of :mod:`spmkit.constraints.rules` (the planner's constraints' own): a ball's
    margin moves by at most ``arc_factor c``; the KCI's by :func:`~spmkit.constraints.
    rules.kci_change`; a joint's by ``V dt``, V = min(vmax, max(|v_a|, |v_b|) + amax dt /
    2) (its speed bound over the period).  Returns (ball bound, its ball, KCI bound,
    joint-range bound)."""
    n, nb = euler.shape[0], centers.shape[0]
    m = ball_margins(euler, rots, centers, center_rots, radii, geodesic)
    ball_low, ball_k = np.inf, -1
    turn = arc_factor * chord
    for j in range(nb):
        col = m[:, j] - clearance
        low = col[0] if n == 1 else _interval_bound(col, turn).min()
        if low < ball_low:
            ball_low, ball_k = low, j
    margin = kci - min_kci
    kci_low = (margin[0] if n == 1 else
               _interval_bound(margin, _kci_change(margin, chord, slope_factor,
                                                   arc_factor)).min())
    range_low = np.inf
    for i in range(3):
        stop = np.minimum(theta[:, i] - lower[i], upper[i] - theta[:, i])
        if n == 1:
            range_low = min(range_low, stop[0])
            continue
        v = np.minimum(vmax[i], np.maximum(speed[:-1, i], speed[1:, i]) + 0.5 * amax[i] * dt)
        range_low = min(range_low, _interval_bound(stop, v * dt).min())
    return ball_low, ball_k, kci_low, range_low


@njit(cache=True)
def certify_samples(theta: Array, speed: Array, dt: Array, guess: Array, sign: float,
                    a: Array, b: Array, c: Array, p: Array, closure: Array, u: Array,
                    centers: Array, center_rots: Array, radii: Array, clearance: float,
                    geodesic: bool, min_kci: float, lower: Array, upper: Array, vmax: Array,
                    amax: Array, arc_factor: float, slope_factor: float, pose_step: float,
                    rest_margin: float) -> tuple[int, int, float, Array, Array, Array]:
    """The FK of a sampled motion (chained from ``guess``) and every bound of
    :func:`path_bounds`, in one call.

    Returns ``(code, ball, longest chord, rotations, Euler angles, KCI)`` with code 0:
    certified; 1: the FK leaves the tracked branch; 2: a chord exceeds ``pose_step``
    (sample finer); 3: ball ``ball`` would be entered; 4: the KCI bound; 5: a joint
    range; 6: a bound failed but every sample is feasible (sample finer).  The last
    sample (where the motion comes to rest) must keep ``rest_margin``
    from every constraint: a state at rest on a boundary could never be certified to
    move again (a bound between samples falls below the mean of its ends).
    """
    rots, euler, kci, _, ok = fk_samples(theta, guess, True, sign, a, b, c, p, closure, u)
    n = theta.shape[0]
    for k in range(n):
        if not ok[k]:
            return 1, -1, 0.0, rots, euler, kci
    ch = chords(euler, rots, geodesic)
    longest = 0.0
    for k in range(n - 1):
        longest = max(longest, ch[k])
    if longest > pose_step:
        return 2, -1, longest, rots, euler, kci
    ball, kb, kci_low, joint = path_bounds(theta, euler, rots, kci, speed, dt, ch, centers,
                                           center_rots, radii, clearance, geodesic, min_kci,
                                           lower, upper, vmax, amax, arc_factor,
                                           slope_factor)
    end = config_margins(theta[n - 1:], euler[n - 1:], rots[n - 1:], kci[n - 1:], centers,
                         center_rots, radii, clearance, geodesic, min_kci, lower, upper)
    if not (ball >= 0.0 and kci_low >= 0.0 and joint >= 0.0):
        # a bound failed: if every sample is feasible, finer samples may certify it
        every = config_margins(theta, euler, rots, kci, centers, center_rots, radii,
                               clearance, geodesic, min_kci, lower, upper)
        feasible = True
        for k in range(n):
            for i in range(3):
                if not every[k, i] >= 0.0:
                    feasible = False
        if feasible:
            return 6, -1, longest, rots, euler, kci
    if not (ball >= 0.0 and end[0, 0] >= rest_margin):
        if not ball >= 0.0:
            return 3, kb, longest, rots, euler, kci
        bm = ball_margins(euler[n - 1:], rots[n - 1:], centers, center_rots, radii, geodesic)
        kb, low = 0, np.inf
        for j in range(centers.shape[0]):
            if bm[0, j] < low:
                kb, low = j, bm[0, j]
        return 3, kb, longest, rots, euler, kci
    if not (kci_low >= 0.0 and end[0, 1] >= rest_margin):
        return 4, -1, longest, rots, euler, kci
    if not (joint >= 0.0 and end[0, 2] >= rest_margin):
        return 5, -1, longest, rots, euler, kci
    return 0, -1, longest, rots, euler, kci


@njit(cache=True)
def goal_of(target: Array, rate: Array, has_rate: bool, near: Array, sign: float,
            a: Array, b: Array, c: Array, p: Array, closure: Array, u: Array, signs: Array,
            centers: Array, center_rots: Array, radii: Array, clearance: float,
            geodesic: bool, min_kci: float, lower: Array, upper: Array, vmax: Array,
            margin: float) -> tuple[int, int, Array, Array, Array, Array, float]:
    """The goal of a target pose (3,): its principal form, IK (the turn nearest ``near``)
    and, with ``has_rate``, the joint velocity of the target's Euler rate (scaled into 0.9
    x vmax); then whether it is safe by ``margin`` and in the tracked branch.

    Returns ``(code, ball, pose, joints, joint rate, rotation, kci)``: code 0 safe;
    1 no IK; 2 another assembly mode; 3 inside ball ``ball``'s keep-out; 4 KCI; 5 joint
    range.
    """
    pose = principal(target.reshape(1, 3))
    joints = ik_samples(pose, a, b, c, p, closure, signs, near, lower, upper)
    qd = np.zeros(3)
    rot = euler_matrices(pose)
    for i in range(3):
        if not math.isfinite(joints[0, i]):
            return 1, -1, pose[0], joints[0], qd, rot[0], 0.0
    rots, _, kci, _, ok = fk_samples(joints, rot, False, sign, a, b, c, p, closure, u)
    same = 0.0
    for i in range(3):
        for j in range(3):
            same += rots[0, i, j] * rot[0, i, j]
    if not ok[0] or same < 3.0 - 1e-9:
        return 2, -1, pose[0], joints[0], qd, rot[0], kci[0]
    m = config_margins(joints, pose, rot, kci, centers, center_rots, radii, clearance,
                       geodesic, min_kci, lower, upper)
    if m[0, 0] < margin:
        bm = ball_margins(pose, rot, centers, center_rots, radii, geodesic)
        kb, low = 0, np.inf
        for j in range(centers.shape[0]):
            if bm[0, j] < low:
                kb, low = j, bm[0, j]
        return 3, kb, pose[0], joints[0], qd, rot[0], kci[0]
    if m[0, 1] < margin:
        return 4, -1, pose[0], joints[0], qd, rot[0], kci[0]
    if m[0, 2] < margin:
        return 5, -1, pose[0], joints[0], qd, rot[0], kci[0]
    if has_rate:
        big = max(1.0, abs(rate[0]), abs(rate[1]), abs(rate[2]))
        h = 1e-6 / big
        ahead = np.empty((1, 3))
        for i in range(3):  # (the target as given: its rate is in its own Euler form)
            ahead[0, i] = target[i] + h * rate[i]
        j2 = ik_samples(principal(ahead), a, b, c, p, closure, signs, joints[0], lower,
                        upper)
        scale = 0.0
        for i in range(3):
            qd[i] = (j2[0, i] - joints[0, i]) / h
            scale = max(scale, abs(qd[i]) / (0.9 * vmax[i]))
        if not math.isfinite(scale):
            qd[:] = 0.0
        elif scale > 1.0:
            for i in range(3):
                qd[i] /= scale
    return 0, -1, pose[0], joints[0], qd, rot[0], kci[0]


@njit(cache=True)
def goals_of(poses: Array, near: Array, sign: float, a: Array, b: Array, c: Array, p: Array,
             closure: Array, u: Array, signs: Array, centers: Array, center_rots: Array,
             radii: Array, clearance: float, geodesic: bool, min_kci: float, lower: Array,
             upper: Array, vmax: Array, margin: float) -> tuple[NDArray[np.int64], Array, Array]:
    """:func:`goal_of` of many target poses (n, 3) without rates: their codes (n,), joints
    and principal poses (n, 3) (NaN joints where there is no IK)."""
    n = poses.shape[0]
    codes = np.empty(n, dtype=np.int64)
    joints, out = np.empty((n, 3)), np.empty((n, 3))
    zero = np.zeros(3)
    for k in range(n):
        code, _, pose, j, _, _, _ = goal_of(poses[k], zero, False, near, sign, a, b, c, p,
                                            closure, u, signs, centers, center_rots, radii,
                                            clearance, geodesic, min_kci, lower, upper, vmax,
                                            margin)
        codes[k] = code
        joints[k], out[k] = j, pose
    return codes, joints, out
