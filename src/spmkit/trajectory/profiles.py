"""The normalised motion profiles of the paper: S(tau) (Eq. 10) and S*(tau*) (Eqs. 11-12).

* ``S(tau) = -20 tau^7 + 70 tau^6 - 84 tau^5 + 35 tau^4`` is the 4-5-6-7
  polynomial: S(0) = 0, S(1) = 1 and zero velocity, acceleration and jerk at both
  ends.  Outside [0, 1] it holds its end values.
* ``S*(tau*) = A sin(pi/2 tau*) + B cos(pi/2 tau*) + C sin(pi tau*) + D cos(pi tau*)
  + E sin(3pi/2 tau*) + F cos(3pi/2 tau*) + G sin(2pi tau*) + H cos(2pi tau*) + I tau*``
  (the bracket of Eq. 11, i.e. S* with L = 1).  Its 9 coefficients solve the 9
  conditions of Eq. (12): S*(0) = S*(1) = 0, S*(1/2) = 1/2 and first, second and
  third derivatives zero at tau* = 0 and 1.  The system is nonsingular but badly
  conditioned (condition number about 5e5) and the coefficients cancel, so it is
  solved in float64 and its residuals are checked.  Outside [0, 1], S* = 0.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray

from ..errors import InvalidInputError

__all__ = [
    "AVOIDANCE_COEFFICIENTS",
    "AVOIDANCE_FREQUENCIES",
    "NORMAL_POLYNOMIAL",
    "avoidance_bound",
    "avoidance_peak",
    "avoidance_system",
    "avoidance_term",
    "avoidance_terms",
    "normal_peak",
    "normal_peak_any",
    "normal_polynomial",
    "normal_polynomials",
]

Array = NDArray[np.float64]

#: S(tau) of Eq. (10) as a numpy Polynomial in tau.
NORMAL_POLYNOMIAL = Polynomial([0, 0, 0, 0, 35, -84, 70, -20])
_NORMAL_DERIVS = tuple(NORMAL_POLYNOMIAL.deriv(n) for n in range(5))
#: Column n: the coefficients (ascending powers of tau) of d^n S / d tau^n.
_NORMAL_MATRIX = np.stack([np.pad(p.coef, (0, 8 - len(p.coef))) for p in _NORMAL_DERIVS],
                          axis=1)

#: Angular frequencies (rad per unit tau*) of the sin/cos pairs of Eq. (11): A,B / C,D / E,F / G,H.
AVOIDANCE_FREQUENCIES = np.array([0.5, 1.0, 1.5, 2.0]) * np.pi


def _check_derivative(derivative: int) -> None:
    if (isinstance(derivative, bool | np.bool_) or not isinstance(derivative, int | np.integer)
            or derivative not in (0, 1, 2, 3, 4)):
        raise InvalidInputError(f"derivative must be 0, 1, 2, 3 or 4, got {derivative!r}")


def normal_polynomials(tau: ArrayLike, max_derivative: int = 3) -> Array:
    """S(tau) and its derivatives 0..``max_derivative``, stacked: shape (max_derivative + 1, ...).

    Outside [0, 1] the profile holds: S = 0 before, 1 after, derivatives 0.
    """
    _check_derivative(max_derivative)
    t = np.asarray(tau, dtype=np.float64)
    tc = np.clip(t, 0.0, 1.0).ravel()
    powers = np.empty((tc.size, 8))  # Vandermonde matrix by cumulative products
    powers[:, 0] = 1.0
    np.cumprod(np.broadcast_to(tc[:, None], (tc.size, 7)), axis=1, out=powers[:, 1:])
    out = (powers @ _NORMAL_MATRIX[:, :max_derivative + 1]).T.reshape((-1,) + t.shape)
    out[1:, (t < 0.0) | (t > 1.0)] = 0.0
    return out


def normal_polynomial(tau: ArrayLike, derivative: int = 0) -> Array:
    """S(tau) of Eq. (10) or its ``derivative``-th derivative with respect to tau.

    Parameters
    ----------
    tau : array_like, any shape
        Normalised time ``t / T``.  Outside [0, 1] the profile holds: S = 0
        before, 1 after, all derivatives 0.
    derivative : {0, 1, 2, 3, 4}

    Returns
    -------
    ndarray, same shape as ``tau``
    """
    _check_derivative(derivative)
    return normal_polynomials(tau, derivative)[derivative]


def _basis(tau: Array, max_derivative: int) -> Array:
    """Basis functions of Eq. (11) (columns A..I), derivatives 0..n: shape (n + 1, ..., 9).

    sin and cos are evaluated once; the n-th derivative of sin(w t) is
    w^n sin(w t + n pi / 2), a signed swap of sin and cos.
    """
    t = np.asarray(tau, dtype=np.float64)
    x = AVOIDANCE_FREQUENCIES * t[..., None]
    sn, cs = np.sin(x), np.cos(x)
    cycle = ((sn, cs), (cs, -sn), (-sn, -cs), (-cs, sn))
    out = np.empty((max_derivative + 1,) + t.shape + (9,))
    for n in range(max_derivative + 1):
        scale = AVOIDANCE_FREQUENCIES**n
        out[n, ..., 0:8:2] = scale * cycle[n % 4][0]
        out[n, ..., 1:8:2] = scale * cycle[n % 4][1]
        out[n, ..., 8] = t if n == 0 else (1.0 if n == 1 else 0.0)
    return out


def avoidance_system() -> tuple[Array, Array]:
    """The 9 x 9 linear system ``M @ [A..I] = rhs`` of the conditions of Eq. (12).

    Rows: S*(0), S*(1), S*(1/2), S*'(0), S*'(1), S*''(0), S*''(1), S*'''(0), S*'''(1).
    """
    b = _basis(np.array([0.0, 1.0, 0.5]), 3)
    rows = [b[0, 0], b[0, 1], b[0, 2]]
    for n in (1, 2, 3):
        rows += [b[n, 0], b[n, 1]]
    rhs = np.zeros(9)
    rhs[2] = 0.5
    return np.stack(rows), rhs


@cache
def _coefficients() -> Array:
    m, rhs = avoidance_system()
    coef = np.linalg.solve(m, rhs)
    residual = np.max(np.abs(m @ coef - rhs))
    if residual > 1e-9:  # pragma: no cover - a broken LAPACK
        raise ArithmeticError(f"Eq. (12) solved with residual {residual:.3g}")
    coef.setflags(write=False)
    return coef


#: Coefficients A, B, C, D, E, F, G, H, I of Eq. (11), solved from Eq. (12).
AVOIDANCE_COEFFICIENTS: Array = _coefficients()


@cache
def _sin_cos_gains(max_derivative: int) -> tuple[Array, Array]:
    """Coefficients of sin(w t) and cos(w t) in the n-th derivative of S*, n = 0..max: (4, n+1)."""
    n = np.arange(max_derivative + 1)
    scale = AVOIDANCE_FREQUENCIES[:, None] ** n  # (4, n + 1)
    a, b = AVOIDANCE_COEFFICIENTS[0:8:2, None], AVOIDANCE_COEFFICIENTS[1:8:2, None]
    # d^n/dt^n [a sin + b cos] = w^n [a sin(x + n pi/2) + b cos(x + n pi/2)]
    cs_n, sn_n = np.cos(n * np.pi / 2).round(), np.sin(n * np.pi / 2).round()
    return scale * (a * cs_n - b * sn_n), scale * (a * sn_n + b * cs_n)


def avoidance_window_terms(tau_star: Array, max_derivative: int = 3) -> Array:
    """S* and its derivatives 0..n at points inside [0, 1]: shape (n + 1, k) for k points.

    One sin and one cos per frequency and point, then two small matrix products.
    """
    t = np.asarray(tau_star, dtype=np.float64)
    x = t[:, None] * AVOIDANCE_FREQUENCIES
    gs, gc = _sin_cos_gains(max_derivative)
    out = (np.sin(x) @ gs + np.cos(x) @ gc).T
    out[0] += AVOIDANCE_COEFFICIENTS[8] * t
    if max_derivative >= 1:
        out[1] += AVOIDANCE_COEFFICIENTS[8]
    return out


def avoidance_terms(tau_star: ArrayLike, max_derivative: int = 3) -> Array:
    """S* (L = 1) and its derivatives 0..``max_derivative``: shape (max_derivative + 1, ...).

    Only the samples inside [0, 1] are evaluated; outside, every order is exactly 0.
    """
    _check_derivative(max_derivative)
    t = np.asarray(tau_star, dtype=np.float64)
    out = np.zeros((max_derivative + 1,) + t.shape)
    inside = (t >= 0.0) & (t <= 1.0)
    if inside.any():
        out[:, inside] = avoidance_window_terms(t[inside], max_derivative)
    return out


def avoidance_term(tau_star: ArrayLike, derivative: int = 0) -> Array:
    """The bracket of Eq. (11) (S* with L = 1) or its derivative with respect to tau*.

    Parameters
    ----------
    tau_star : array_like, any shape
        Normalised time inside the avoidance window, ``(t - t0*) / T*``.
        Outside [0, 1] the term and all its derivatives are exactly 0.
    derivative : {0, 1, 2, 3, 4}
        The 4th derivative is not zero at the window edges: S* is C3, not C4.

    Returns
    -------
    ndarray, same shape as ``tau_star``
    """
    _check_derivative(derivative)
    return avoidance_terms(tau_star, derivative)[derivative]


@cache
def normal_peak(derivative: int) -> float:
    """Max over [0, 1] of ``|d^n S / d tau^n|`` (n = 1, 2, 3), at the next derivative's roots."""
    if derivative not in (1, 2, 3):
        raise InvalidInputError(f"derivative must be 1, 2 or 3, got {derivative!r}")
    p = _NORMAL_DERIVS[derivative]
    crit = _NORMAL_DERIVS[derivative + 1].roots()
    crit = np.real(crit[(np.abs(np.imag(crit)) < 1e-12)])
    crit = crit[(crit >= 0) & (crit <= 1)]
    return float(np.max(np.abs(p(np.concatenate([crit, [0.0, 1.0]])))))


@cache
def avoidance_peak(derivative: int) -> float:
    """Max over [0, 1] of ``|d^n S* / d tau*^n|`` (n = 0..3), to about 1e-12 relative.

    A grid of 20 001 points brackets every local extremum (S* has at most a few
    dozen); each bracketing maximum is polished by ``scipy.optimize.minimize_scalar``.
    """
    if derivative not in (0, 1, 2, 3):
        raise InvalidInputError(f"derivative must be 0, 1, 2 or 3, got {derivative!r}")
    from scipy.optimize import minimize_scalar

    grid = np.linspace(0.0, 1.0, 20001)
    vals = np.abs(avoidance_window_terms(grid, derivative)[derivative])
    best = float(vals.max())
    inner = np.flatnonzero((vals[1:-1] >= vals[:-2]) & (vals[1:-1] >= vals[2:])) + 1
    for k in inner:
        res = minimize_scalar(
            lambda x: -abs(float(avoidance_window_terms(np.array([x]), derivative)[derivative, 0])),
            bounds=(grid[k - 1], grid[k + 1]), method="bounded", options={"xatol": 1e-12})
        best = max(best, -float(res.fun))
    return best


@cache
def normal_peak_any(derivative: int) -> float:
    """Max over [0, 1] of ``|d^n S / d tau^n|`` for any n in 0..7 (exact, polynomial roots)."""
    if derivative not in range(8):
        raise InvalidInputError(f"derivative must be in 0..7, got {derivative!r}")
    p = NORMAL_POLYNOMIAL.deriv(derivative) if derivative else NORMAL_POLYNOMIAL
    q = p.deriv()
    crit = q.roots() if q.degree() > 0 else np.array([])
    crit = np.real(crit[np.abs(np.imag(crit)) < 1e-12])
    crit = crit[(crit >= 0) & (crit <= 1)]
    return float(np.max(np.abs(p(np.concatenate([crit, [0.0, 1.0]])))))


@cache
def avoidance_bound(derivative: int) -> float:
    """An upper bound of ``max |d^n S* / d tau*^n|`` over [0, 1], any n >= 0.

    The exact peak (:func:`avoidance_peak`) for n <= 3; above,
    ``sum_j (|A_j| + |B_j|) omega_j^n`` (the linear term has no such derivative).
    """
    if not isinstance(derivative, int) or derivative < 0:
        raise InvalidInputError(f"derivative must be an integer >= 0, got {derivative!r}")
    if derivative <= 3:
        return avoidance_peak(derivative) * (1 + 1e-9)
    c = np.abs(AVOIDANCE_COEFFICIENTS[:8])
    return float(np.sum((c[0::2] + c[1::2]) * AVOIDANCE_FREQUENCIES**derivative))
