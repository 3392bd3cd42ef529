"""Compiled rows of the closed chain's inverse dynamics (:mod:`spmkit.robots.dynamics`).

The arithmetic of :func:`~spmkit.robots.dynamics.inverse_dynamics`'s vectorised numpy
path (its twin where numba does not compile, and the tests' reference), sample by
sample: the platform's angular velocity and acceleration from the closure's first and
second derivatives, the distal links' passive rates, every body's moment about O and
the virtual power of the moments.  The module docstring of
:mod:`spmkit.robots.dynamics` states the equations.  Vectors are tuples of three
floats and matrices tuples of three rows (no allocation per sample).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .._numba import njit
from .kci_kernels import euler_rows

Array = NDArray[np.float64]


@njit(cache=True)
def _v(x: Array) -> tuple[float, float, float]:
    return (x[0], x[1], x[2])


@njit(cache=True)
def _add(a, b):  # type: ignore[no-untyped-def]
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def _sub(a, b):  # type: ignore[no-untyped-def]
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def _mul(s, a):  # type: ignore[no-untyped-def]
    return (s * a[0], s * a[1], s * a[2])


@njit(cache=True)
def _dot(a, b):  # type: ignore[no-untyped-def]
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _cross(a, b):  # type: ignore[no-untyped-def]
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def _mv(m, x):  # type: ignore[no-untyped-def]
    """m x of a matrix given by its rows."""
    return (_dot(m[0], x), _dot(m[1], x), _dot(m[2], x))


@njit(cache=True)
def _mtv(m, x):  # type: ignore[no-untyped-def]
    """m^T x of a matrix given by its rows."""
    return _add(_add(_mul(x[0], m[0]), _mul(x[1], m[1])), _mul(x[2], m[2]))


@njit(cache=True)
def _solve(c, b):  # type: ignore[no-untyped-def]
    """The solution of the 3 x 3 system with rows r0, r1, r2 by Cramer's rule on the rows'
    cross products, ``c = (r1 x r2, r2 x r0, r0 x r1) / det``:
    x = b0 c0 + b1 c1 + b2 c2."""
    return _add(_add(_mul(b[0], c[0]), _mul(b[1], c[1])), _mul(b[2], c[2]))


@njit(cache=True)
def _frame_t(a, b):  # type: ignore[no-untyped-def]
    """The transpose (rows x, y, z) of ``inertia.arc_frame`` of the arc a -> b."""
    y = _sub(b, _mul(_dot(a, b), a))
    y = _mul(1.0 / math.sqrt(_dot(y, y)), y)
    return (a, y, _cross(a, y))


@njit(cache=True)
def _moment(ft, io, mass, com, omega, alpha, g):  # type: ignore[no-untyped-def]
    """``dynamics._moment`` of one body whose frame's transpose is ``ft`` (rows):
    F (I_O a + w x I_O w - m c x g), in the body frame."""
    w, a, gb = _mv(ft, omega), _mv(ft, alpha), _mv(ft, g)
    body = _sub(_add(_mv(io, a), _cross(w, _mv(io, w))), _mul(mass, _cross(com, gb)))
    return _mtv(ft, body)


@njit(cache=True)
def _w(ja, jb, jc, i, qi):  # type: ignore[no-untyped-def]
    """Leg i's intermediate axis at reading qi."""
    cq, sq = math.cos(qi), math.sin(qi)
    return (ja[i, 0] + jb[i, 0] * cq + jc[i, 0] * sq, ja[i, 1] + jb[i, 1] * cq + jc[i, 1] * sq,
            ja[i, 2] + jb[i, 2] * cq + jc[i, 2] * sq)


@njit(cache=True)
def _rhs(i, t1, t2, k, us, uw, ww, vv, wd, vd, omega):  # type: ignore[no-untyped-def]
    """Row i of the closure's second derivative (the platform's angular acceleration)."""
    return (t2[i] * k[i] + t1[i] * (_dot(_cross(us[i], wd[i]), vv[i]) + _dot(uw[i], vd[i]))
            + _dot(omega, _add(_cross(vd[i], ww[i]), _cross(vv[i], wd[i]))))


@njit(cache=True)
def _leg(i, d, t1, t2, ui, wi, vi, nrm, wdi, vdi, omega, alpha, jp, ios, mass, coms,
         gv):  # type: ignore[no-untyped-def]
    """Leg i's links' share (3,) of the torques: the proximal link's moment on its joint,
    the distal link's through its Jacobian."""
    dd = _dot(nrm, nrm)
    s = _sub(omega, _mul(t1[i], ui))
    sv = _cross(s, vi)
    b1 = _dot(sv, nrm) / dd
    sd = _sub(alpha, _mul(t2[i], ui))
    b2 = (_dot(_add(_cross(sd, vi), _cross(s, vdi)), nrm)
          + _dot(sv, _add(_cross(wdi, vi), _cross(wi, vdi)))) / dd
    om_d = _add(_mul(t1[i], ui), _mul(b1, wi))
    al_d = _add(_add(_mul(t2[i], ui), _mul(b2, wi)), _mul(b1, wdi))
    mp = _moment(_frame_t(ui, wi), ios[i], mass[i], coms[i], _mul(t1[i], ui),
                 _mul(t2[i], ui), gv)
    md = _moment(_frame_t(wi, vi), ios[3 + i], mass[3 + i], coms[3 + i], om_d, al_d, gv)
    m = _cross(vi, nrm)
    um, wmd, umd = _dot(ui, m), _dot(wi, md), _dot(ui, md)
    # the distal link's Jacobian column j: u_i d_j [i = j] + w_i db_j
    db = (_dot(m, jp[0]), _dot(m, jp[1]), _dot(m, jp[2]))
    own = d[i] * (_dot(ui, mp) + umd) - um * d[i] / dd * wmd  # (column i's extra terms)
    out = _mul(wmd / dd, db)
    if i == 0:
        return (out[0] + own, out[1], out[2])
    if i == 1:
        return (out[0], out[1] + own, out[2])
    return (out[0], out[1], out[2] + own)


@njit(cache=True)
def torques(q: Array, qd: Array, qdd: Array, e: Array, d: Array, u: Array, ja: Array,
            jb: Array, jc: Array, p: Array, inertia: Array, mass: Array, com: Array,
            g: Array, closure: Array, closure_tol: float, singular: float
            ) -> tuple[Array, NDArray[np.int64], Array]:
    """Actuator torques (n, 3) of samples (n, 3) of readings, rates, accelerations and
    poses.  ``d`` joint directions (3,), ``u`` base axes (3, 3), ``ja, jb, jc`` the joint
    terms of the intermediate axes (``w = a + b cos q + c sin q``), ``p`` platform axes
    (3, 3); bodies 0..2 proximal, 3..5 distal, 6 the carried platform and payload:
    ``inertia`` about O (7, 3, 3), ``mass`` (7,), ``com`` (7, 3); gravity ``g`` (3,).

    Also a status per sample (0; 1 the pose does not close the legs within
    ``closure_tol``, the ``closure`` values w_i . v_i = cos alpha2_i; 2 singular: ``|det|``
    of the rows w_i x v_i below ``singular``; NaN torques there) and the closure gaps."""
    n = q.shape[0]
    out = np.empty((n, 3))
    status = np.zeros(n, dtype=np.int64)
    gaps = np.zeros(n)
    gv = _v(g)
    ios, coms = inertia, com
    us = (_v(u[0]), _v(u[1]), _v(u[2]))
    ps = (_v(p[0]), _v(p[1]), _v(p[2]))
    for r in range(n):
        t1 = (d[0] * qd[r, 0], d[1] * qd[r, 1], d[2] * qd[r, 2])
        t2 = (d[0] * qdd[r, 0], d[1] * qdd[r, 1], d[2] * qdd[r, 2])
        rot = euler_rows(e[r, 0], e[r, 1], e[r, 2])
        w0, w1, w2 = (_w(ja, jb, jc, 0, q[r, 0]), _w(ja, jb, jc, 1, q[r, 1]),
                      _w(ja, jb, jc, 2, q[r, 2]))
        v0, v1, v2 = _mv(rot, ps[0]), _mv(rot, ps[1]), _mv(rot, ps[2])
        gap = max(abs(_dot(w0, v0) - closure[0]), abs(_dot(w1, v1) - closure[1]),
                  abs(_dot(w2, v2) - closure[2]))
        if not gap <= closure_tol:  # the poses must close the legs with these joints
            status[r] = 1
            gaps[r] = gap
            out[r, 0] = out[r, 1] = out[r, 2] = np.nan
            continue
        ww, vv = (w0, w1, w2), (v0, v1, v2)
        a0, a1, a2 = _cross(w0, v0), _cross(w1, v1), _cross(w2, v2)  # rows w_i x v_i
        uw = (_cross(us[0], w0), _cross(us[1], w1), _cross(us[2], w2))
        k = (_dot(uw[0], v0), _dot(uw[1], v1), _dot(uw[2], v2))
        det = _dot(a0, _cross(a1, a2))
        if not abs(det) >= singular:  # (the numpy path's refusal; NaN: not finite)
            status[r] = 2
            out[r, 0] = out[r, 1] = out[r, 2] = np.nan
            continue
        cof = (_mul(1.0 / det, _cross(a1, a2)), _mul(1.0 / det, _cross(a2, a0)),
               _mul(1.0 / det, _cross(a0, a1)))
        omega = _solve(cof, (t1[0] * k[0], t1[1] * k[1], t1[2] * k[2]))
        wd = (_mul(t1[0], uw[0]), _mul(t1[1], uw[1]), _mul(t1[2], uw[2]))
        vd = (_cross(omega, v0), _cross(omega, v1), _cross(omega, v2))
        rhs = (_rhs(0, t1, t2, k, us, uw, ww, vv, wd, vd, omega),
               _rhs(1, t1, t2, k, us, uw, ww, vv, wd, vd, omega),
               _rhs(2, t1, t2, k, us, uw, ww, vv, wd, vd, omega))
        alpha = _solve(cof, rhs)
        # the platform Jacobian's columns: A x = k_j d_j e_j
        jp = (_mul(k[0] * d[0], cof[0]), _mul(k[1] * d[1], cof[1]), _mul(k[2] * d[2], cof[2]))
        rot_t = ((rot[0][0], rot[1][0], rot[2][0]), (rot[0][1], rot[1][1], rot[2][1]),
                 (rot[0][2], rot[1][2], rot[2][2]))  # (the platform frame's transpose)
        mpl = _moment(rot_t, ios[6], mass[6], coms[6], omega, alpha, gv)
        tau = (_dot(jp[0], mpl), _dot(jp[1], mpl), _dot(jp[2], mpl))
        rows = (a0, a1, a2)
        for i in range(3):
            tau = _add(tau, _leg(i, d, t1, t2, us[i], ww[i], vv[i], rows[i], wd[i], vd[i],
                                 omega, alpha, jp, ios, mass, coms, gv))
        out[r, 0], out[r, 1], out[r, 2] = tau[0], tau[1], tau[2]
    return out, status, gaps
