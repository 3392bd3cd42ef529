"""Closed-form Agile Eye kinematics, written once over an array-ops namespace.

The same formulas run on NumPy arrays (batches) and on Python floats with the
``math`` module (one pose: a NumPy call on a 3-vector costs about 1 us, a
``math`` call 50 ns, which is what the 20 us single-pose latency needs).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
#: Below this, a leg's IK (hypot of the atan2 arguments) or the FK elimination is degenerate.
SINGULAR_EPS = 1e-12


class NumpyOps:
    sin, cos, atan2, hypot, copysign, sqrt = (np.sin, np.cos, np.arctan2, np.hypot, np.copysign,
                                              np.sqrt)
    where = staticmethod(np.where)
    logical_or = staticmethod(np.logical_or)


class MathOps:
    sin, cos, atan2, hypot, copysign, sqrt = (math.sin, math.cos, math.atan2, math.hypot,
                                              math.copysign, math.sqrt)

    @staticmethod
    def where(cond: bool, a: float, b: float) -> float:
        return a if cond else b

    @staticmethod
    def logical_or(a: bool, b: bool) -> bool:
        return a or b


def shift_pi(x: Any, bit: Any) -> Any:
    """``x + pi * bit`` for ``x`` in (-pi, pi], wrapped back to (-pi, pi]."""
    y = x + math.pi * bit
    return y - TWO_PI * (y > math.pi)


def wrap_half(x: Any) -> Any:
    """Wrap any angle modulo pi to (-pi/2, pi/2] (works on floats and arrays)."""
    return HALF_PI - (HALF_PI - x) % math.pi


def ik_terms(ops: Any, cf: Any, sf: Any, ct: Any, st: Any, cp: Any, sp: Any) -> tuple[Any, ...]:
    """Arguments of theta_i = atan2(num_i, den_i): (R32, R22), (R13, R33), (R21, R11)."""
    return (ct * sp, sf * st * sp + cf * cp,
            cf * st * cp + sf * sp, ct * cp,
            sf * ct, cf * ct)


def ik_core(ops: Any, terms: tuple[Any, ...], bits: tuple[Any, Any, Any]) -> tuple[Any, ...]:
    """Joint angles and the degeneracy flag (a folded leg) from :func:`ik_terms`."""
    n1, d1, n2, d2, n3, d3 = terms
    eps2 = SINGULAR_EPS * SINGULAR_EPS
    bad = ops.logical_or(ops.logical_or(n1 * n1 + d1 * d1 < eps2, n2 * n2 + d2 * d2 < eps2),
                         n3 * n3 + d3 * d3 < eps2)
    return (shift_pi(ops.atan2(n1, d1), bits[0]), shift_pi(ops.atan2(n2, d2), bits[1]),
            shift_pi(ops.atan2(n3, d3), bits[2]), bad)


def fk_box_core(ops: Any, s1: Any, c1: Any, s2: Any, c2: Any, t3: Any) -> tuple[Any, ...]:
    """The assembly mode in the Euler box (-pi/2, pi/2]^3 and the degeneracy flag.

    Leg 3 gives phi = theta3 (mod pi).  Legs 1 and 2 are linear-homogeneous in
    (cos psi, sin psi); their compatibility is tan(theta) = N / D.  psi then
    follows from the better-conditioned of legs 1 and 2.
    """
    phi = wrap_half(t3)
    sf, cf = ops.sin(phi), ops.cos(phi)
    n = c1 * s2 - s1 * c2 * sf * cf
    d = c1 * c2 * cf + s1 * s2 * sf
    sgn = ops.copysign(1.0, d)
    r = ops.hypot(n, d)
    rs = ops.where(r > 0, r, 1.0)
    ct, st = (sgn * d) / rs, (sgn * n) / rs  # theta in [-pi/2, pi/2]: cos(theta) >= 0
    th = ops.atan2(sgn * n, sgn * d)
    a1, b1 = s1 * cf, c1 * ct - s1 * sf * st  # leg 1: b1 sin(psi) = a1 cos(psi)
    a2, b2 = s2 * ct - c2 * cf * st, c2 * sf  # leg 2: b2 sin(psi) = a2 cos(psi)
    h1, h2 = ops.hypot(a1, b1), ops.hypot(a2, b2)
    use1 = h1 >= h2
    a, b = ops.where(use1, a1, a2), ops.where(use1, b1, b2)
    sb = ops.copysign(1.0, b)
    psi = ops.atan2(sb * a, sb * b)  # in [-pi/2, pi/2]
    psi = ops.where(psi <= -HALF_PI, HALF_PI, psi)
    bad = ops.logical_or(r < SINGULAR_EPS, ops.where(use1, h1, h2) < SINGULAR_EPS)
    return phi, th, psi, bad


def modes_from_box(phi: Any, th: Any, psi: Any) -> tuple[tuple[Any, Any, Any], ...]:
    """The 4 assembly modes (canonical order) from the box mode, wrapped to (-pi, pi]."""
    phi_pi = phi + math.pi - TWO_PI * (phi > 0)  # phi in (-pi/2, pi/2]
    psi_pi = psi + math.pi - TWO_PI * (psi > 0)
    pi_psi = math.pi - psi - TWO_PI * (psi < 0)
    return ((phi, th, psi), (phi, th, psi_pi), (phi_pi, -th, pi_psi), (phi_pi, -th, -psi))
