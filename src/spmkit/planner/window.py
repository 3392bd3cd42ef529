"""One detour window's problem: screen the plane's deflections, SQP, accept what verifies.

In a window ``[t0*, t0* + T*]`` the path is ``base + S*(tau*) D`` with the peak
deflection ``D = L w * gain`` (Eq. 16: ``gain`` is the stroke ``theta_F -
theta_I``, or ones with absolute scaling), so a deflection ``D`` is reachable at
every ``L >= max_j |D_j| / (w_max |gain_j|)``.  The plane of Eq. (14) is linear
in ``D``.  A polar grid of deflections in that plane is screened coarse to fine;
at each L of the schedule (ascending) the feasible grid points reachable at that
L seed SLSQP, and the first L with a feasible detour ends the search.  With
``polish`` (the last resort, for a window whose screen found no feasible grid
point): SLSQP from the least infeasible grid point at the largest L.

The constraints are the scenario's (:mod:`spmkit.planner.constraints`), each
asked for ``SAFETY`` of margin at every window sample (in its own unit), except
where the current path has less without violating (near the edges S* cannot add
any): there it must keep what it has.  A detour is accepted only if the
verification's own certified check passes on its window.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from ..trajectory.joint import Detour, JointTrajectory
from ..trajectory.profiles import avoidance_term
from .conflicts import NEAR_STRIDE, Conflict, PathEvaluator
from .constraints import BLOCK_ELEMENTS, SCREEN_REACH, PathConstraint
from .sizes import MAX_WINDOW_SAMPLES
from .verification import dense_check

__all__ = ["COARSE_SAMPLES", "FD_STEP", "FINE_BATCH", "POLISH_MAXITER", "SQP_FTOL",
           "DetourSolution", "Tried", "WindowProblem", "detour_objective", "plane_grid",
           "preference_order"]

Array = NDArray[np.float64]
Index = NDArray[np.intp]
#: the screen's first pass measures every candidate at this many window samples (evenly
#: spread, the ends included); the candidates feasible there are then measured at all
COARSE_SAMPLES = 9
FINE_BATCH = 16  #: candidates refined at once, in the order they are wanted
POLISH_MAXITER = 20  #: SLSQP iterations of the last resort
SQP_FTOL = 1e-5  #: SLSQP's stopping precision on the objective (rad of window length)
FD_STEP = 1.5e-8  #: relative forward-difference step of SLSQP's gradients (sqrt(eps))
#: samples added around a conflict found between the planning samples (by the
#: verification), so the screen sees what it must avoid
DENSE_AROUND = 33


@dataclass(frozen=True)
class DetourSolution:
    """The chosen detour and how it was found."""

    detour: Detour
    conflict: Conflict
    length: float  # objective value (rad)
    mean_kci: float  # over the window samples
    #: each constraint's least margin over the window's samples (its unit; the balls':
    #: those within SCREEN_REACH of the window, inf if none)
    min_margins: dict[str, float]
    tried: tuple[tuple[float, int, int], ...]  # (L, starts run, feasible solutions)
    evaluations: int


class Tried(list):
    """What a window tried, ``(L, starts, feasible)`` per amplitude, when it found no detour.

    ``least_infeasible`` is the largest (least negative) worst constraint value of
    its grid points reachable at the largest L.
    """

    def __init__(self, entries: list[tuple[float, int, int]], least_infeasible: float) -> None:
        super().__init__(entries)
        self.least_infeasible = least_infeasible


def _plane_basis(n: Array, away: Array) -> tuple[Array, Array]:
    """Orthonormal (e1, e2) spanning the plane normal to ``n``; e1 along ``away`` if it can."""
    perp = away - n * (n @ away)
    if np.linalg.norm(perp) > 1e-6 * max(np.linalg.norm(away), 1e-300):
        e1 = perp
    else:  # away is (nearly) along n: any direction normal to n
        e1 = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
    e1 = e1 - n * (n @ e1)  # twice Gram-Schmidt: normal to n to rounding
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return e1, e2 - n * (n @ e2)


def plane_grid(n: Array, ref: Array, base_c: Array, shape_c: float) -> Array:
    """The screen's peak deflections (481, 3), all in the plane of Eq. (14).

    The plane is ``n . (base_c + shape_c D - ref) = 0`` (the new path meets the
    plane P through ``ref`` normal to the motion ``n`` at the time ``t_c``); row 0
    is its point nearest to ``D = 0``, the others lie on 20 circles (radii
    0.005-1.5 rad, geometric) of 24 directions around it.
    """
    d0 = n * (n @ (ref - base_c)) / shape_c
    e1, e2 = _plane_basis(n, base_c - ref)
    radii = np.geomspace(0.005, 1.5, 20)
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    grid = (radii[:, None, None] * (np.cos(angles)[None, :, None] * e1
                                    + np.sin(angles)[None, :, None] * e2)).reshape(-1, 3)
    return d0 + np.concatenate([np.zeros((1, 3)), grid])


def detour_objective(kind: str, paths: Array, cross: Array, ref: Array) -> Array:
    """The objective (C,) of window paths (C, N, 3) with crossings of P ``cross`` (C, 3).

    ``"length"`` (Eqs. 17-18): the joint path length inside the window, the sum
    of the chords between samples.  ``"three-segment"`` (Eq. 13): ``|L1| + |L2| +
    |L3|``, window start to the crossing, the crossing's offset from ``ref``,
    crossing to window end.
    """
    if kind == "three-segment":
        return (np.linalg.norm(cross - paths[:, 0], axis=1)
                + np.linalg.norm(cross - ref, axis=1)
                + np.linalg.norm(paths[:, -1] - cross, axis=1))
    return np.linalg.norm(np.diff(paths, axis=1), axis=2).sum(axis=1)


def preference_order(length: Array, mean_kci: Array, tolerance: float) -> list[int]:
    """The order (indices) in which feasible detours are offered, the paper's preference.

    Among the detours at most ``tolerance`` (relative) longer than the shortest,
    the higher mean KCI first; then the others, shortest first.
    """
    near = length <= length.min() * (1 + tolerance)
    return sorted(range(len(length)),
                  key=lambda i: (not near[i], -mean_kci[i] if near[i] else length[i]))


class _Part:
    """One constraint of the window: its base columns and what each sample needs."""

    def __init__(self, c: PathConstraint, cols: Index, base: Array) -> None:
        self.c = c
        self.cols = cols  # the columns measured on the base window path
        # need: SAFETY where the base path violates, else what it has, at most SAFETY
        self.need = np.where(base < 0, c.safety, np.minimum(base, c.safety))
        self.edges = base[[0, -1]].ravel() if len(base) else np.empty(0)


class WindowProblem:
    """The detour problem of one window (see the module docstring).

    Parameters
    ----------
    evaluator : PathEvaluator
    traj : JointTrajectory
        The current trajectory.
    conflict : Conflict
    rate : float
        The planning rate (Hz) of the window's samples.
    t0, t_star : float
        The window (s).
    t_c, ref, n
        The closest approach time, the conflict's joint-space position and the
        path's unit tangent there (the plane of Eq. 14).
    first_pose : ndarray, shape (3,), optional
        The pose at ``t0`` (the assembly mode of the window's paths).
    """

    def __init__(self, evaluator: PathEvaluator, traj: JointTrajectory, conflict: Conflict,
                 rate: float, t0: float, t_star: float, t_c: float, ref: Array, n: Array,
                 first_pose: Array | None) -> None:
        self.ev, self.traj, self.conflict = evaluator, traj, conflict
        self.s = s = evaluator.scenario
        self.o = o = s.options
        self.t0, self.t_star, self.t_c, self.ref, self.n = t0, t_star, t_c, ref, n
        self.first_pose = first_pose
        count = min(max(int(np.ceil(t_star * rate)) + 1, 9), MAX_WINDOW_SAMPLES)
        wt = np.linspace(t0, t0 + t_star, count)
        if conflict.t_end - conflict.t_start < 1.0 / rate and t0 < conflict.t_worst < t0 + t_star:
            # a conflict between planning samples: samples around it, so the screen sees it
            span = max(2.0 / rate, 4.0 * (conflict.t_end - conflict.t_start))
            extra = np.linspace(conflict.t_worst - span, conflict.t_worst + span, DENSE_AROUND)
            wt = np.unique(np.r_[wt, extra[(extra > t0) & (extra < t0 + t_star)]])
        self.wt = wt
        self.base = traj.at(wt)
        self.base_c = traj.at(t_c)
        self.shape = avoidance_term((wt - t0) / t_star)[:, None]  # S*(tau*) at the samples
        self.shape_c = float(avoidance_term((t_c - t0) / t_star))
        self.wmax = o.weight_bound()
        self.gain = np.abs(traj.stroke) if o.scaling == "paper" else np.ones(3)
        self.sign = np.where(traj.stroke < 0, -1.0, 1.0) if o.scaling == "paper" else np.ones(3)
        self.schedule = sorted(o.amplitude_schedule())
        self.evaluations = 0
        self.parts: list[_Part] = []
        self.viable = self.shape_c >= 0.05  # else the window's edge: S* cannot move t_c
        if not self.viable:
            return
        base_poses = evaluator.poses(self.base, first_pose)
        self.base_poses = base_poses
        for c in evaluator.constraints:
            cols = c.active(base_poses, c.safety, NEAR_STRIDE)
            m = c.path_margins(self.base, base_poses, cols, fast=True)
            self.parts.append(_Part(c, cols, m))
        # S* vanishes at the window's edges and windows never overlap, so the path at an
        # edge sample is final: a window whose edge lies in a violation can never clear it
        edges = np.concatenate([p.edges for p in self.parts] + [np.zeros(0)])
        if (edges < 0).any() or not np.isfinite(edges).all() or not np.isfinite(
                base_poses[[0, -1]]).all():
            self.viable = False

    # ---------------------------------------------------------------- measuring
    def measure(self, deflections: Array, rows: Array | None = None, mean_kci: bool = False
                ) -> tuple[Array, Array, Array, Array]:
        """For deflections (C, 3): constraint values (C, M), length, mean KCI, and the least
        margin of each constraint (C, len(parts)) over the window's samples.

        ``rows`` selects window samples (default: all; the length is then that of the
        selected samples' polyline).  ``mean_kci`` asks for the mean KCI by SVD (else
        NaN).  In blocks of candidates, so the memory does not grow with the clutter.
        """
        step = max(1, BLOCK_ELEMENTS // len(self.wt))
        if len(deflections) <= step:
            return self._measure_block(deflections, rows, mean_kci)
        parts = [self._measure_block(deflections[i:i + step], rows, mean_kci)
                 for i in range(0, len(deflections), step)]
        return tuple(np.concatenate(p) for p in zip(*parts, strict=True))  # type: ignore

    def _constraint_values(self, part: _Part, paths: Array, poses: Array,
                           r: slice | Array) -> tuple[Array, Array]:
        """One constraint's value (C, M) (its worst column minus what it needs, capped) and
        its least margin per candidate (C,)."""
        c = part.c
        cands, m = paths.shape[:2]
        cols = c.active(poses, SCREEN_REACH, NEAR_STRIDE)
        if not len(cols):
            return np.full((cands, m), c.cap), np.full(cands, np.inf)
        need = np.full((m, len(cols)), c.safety)
        at = np.searchsorted(part.cols, cols)
        hit = at < len(part.cols)
        hit[hit] = part.cols[at[hit]] == cols[hit]
        need[:, hit] = part.need[r][:, at[hit]]
        value, low = np.full((cands, m), c.cap), np.full(cands, np.inf)
        chunk = max(1, BLOCK_ELEMENTS // (m * len(cols)))
        for i in range(0, cands, chunk):
            th = paths[i:i + chunk].reshape(-1, 3)
            po = poses[i:i + chunk].reshape(-1, 3)
            mg = c.path_margins(th, po, cols, fast=True).reshape(-1, m, len(cols))
            value[i:i + chunk] = np.minimum((mg - need).min(axis=2), c.cap)
            low[i:i + chunk] = mg.min(axis=(1, 2))
        return value, low

    def _measure_block(self, deflections: Array, rows: Array | None, mean_kci: bool
                       ) -> tuple[Array, Array, Array, Array]:
        self.evaluations += len(deflections)
        r = slice(None) if rows is None else rows
        paths = self.base[r] + self.shape[r] * deflections[:, None, :]  # (C, N, 3)
        c, m = paths.shape[:2]
        poses = self.ev.poses(paths, self.first_pose)
        blocks, lows = [], []
        for part in self.parts:
            value, least = self._constraint_values(part, paths, poses, r)
            blocks.append(value)
            lows.append(least)
        low = np.stack(lows, axis=1) if lows else np.zeros((c, 0))
        kci = np.full((c, m), np.nan)
        if mean_kci:
            kci = self.ev.kci(poses.reshape(-1, 3), "jacobi", paths.reshape(-1, 3)).reshape(c, m)
        # a sample without FK (a jump across a singularity, a failed refinement) violates
        has_fk = np.isfinite(poses).all(-1)
        cons = np.concatenate([np.where(has_fk & np.isfinite(b), b, -10.0) for b in blocks],
                              axis=1) if blocks else np.zeros((c, 0))
        length = detour_objective(self.o.objective, paths,
                                  self.base_c + self.shape_c * deflections, self.ref)
        return cons, length, kci.mean(axis=1), low

    def needed(self, deflections: Array) -> Array:
        """Smallest L of the schedule that reaches each deflection (C,) (inf if none)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.abs(deflections) > 1e-15,
                             np.abs(deflections) / (self.wmax * self.gain), 0.0).max(axis=1)
        idx = np.searchsorted(self.schedule, ratio * (1 - 1e-12))
        return np.where(idx < len(self.schedule), np.asarray(self.schedule + [np.inf])[idx],
                        np.inf)

    # ---------------------------------------------------------------- searching
    def _plane_residual(self, d: Array) -> float:
        return float(self.n @ (self.base_c + self.shape_c * d - self.ref))

    def sqp(self, start: Array, amplitude: float, maxiter: int = 60) -> Array | None:
        """SLSQP from the deflection ``start`` at ``amplitude``: the feasible optimum, or None.

        The objective's and the constraints' gradients are forward differences,
        the point and its three steps measured in one batch.
        """
        bound = self.wmax * amplitude * self.gain
        cache: dict[bytes, tuple[Array, Array, Array]] = {}

        def ev(d: Array) -> tuple[Array, Array, Array]:
            d = np.asarray(d, dtype=np.float64)
            key = d.tobytes()
            if key not in cache:
                h = FD_STEP * np.maximum(1.0, np.abs(d))
                c, ln, _, _ = self.measure(np.vstack([d, d + np.diag(h)]))
                cache[key] = (c, ln, h)
            return cache[key]

        def jac(d: Array) -> Array:
            _, ln, h = ev(d)
            return (ln[1:] - ln[0]) / h

        def cons_jac(d: Array) -> Array:
            c, _, h = ev(d)
            return ((c[1:] - c[0]) / h[:, None]).T

        res = minimize(lambda d: float(ev(d)[1][0]), np.clip(start, -bound, bound),
                       jac=jac, method="SLSQP", bounds=list(zip(-bound, bound, strict=True)),
                       constraints=[{"type": "eq", "fun": self._plane_residual,
                                     "jac": lambda d: self.shape_c * self.n},
                                    {"type": "ineq", "fun": lambda d: ev(d)[0][0],
                                     "jac": cons_jac}],
                       options={"maxiter": maxiter, "ftol": SQP_FTOL})
        d = np.clip(res.x, -bound, bound)
        plane_ok = abs(self._plane_residual(d)) < 1e-6 * (1 + np.linalg.norm(self.ref))
        return d if plane_ok and np.all(ev(d)[0][0] >= -1e-9) else None

    def solve(self, polish: bool = False) -> DetourSolution | Tried | list[Any]:
        """Screen, then SQP over the L schedule: the solution, or what was tried.

        With ``polish``, the last resort instead: SLSQP from the least infeasible grid
        point at the largest L.
        """
        if not self.viable:
            return []
        schedule = self.schedule
        cands = plane_grid(self.n, self.ref, self.base_c, self.shape_c)
        d0 = cands[0]
        reach = self.needed(cands)
        # coarse to fine: every candidate at COARSE_SAMPLES window samples (a violation
        # there is one of the full window: ``worst`` is an upper bound), then, lazily and
        # in the order they are wanted, the candidates feasible there at every sample
        coarse = np.unique(np.linspace(0, len(self.wt) - 1, COARSE_SAMPLES).round()
                           .astype(np.intp))
        worst = self.measure(cands, coarse)[0].min(axis=1)
        exact = np.zeros(len(cands), dtype=bool)
        length = detour_objective(self.o.objective, self.base + self.shape * cands[:, None, :],
                                  self.base_c + self.shape_c * cands, self.ref)

        def refine(idx: Index) -> None:
            todo = idx[~exact[idx]]
            if len(todo):
                worst[todo] = self.measure(cands[todo])[0].min(axis=1)
                exact[todo] = True

        def diverse(order: Array, k: int = 2) -> list[int]:
            """Up to ``k`` candidates from ``order``, at least 60 degrees apart in the plane."""
            chosen: list[int] = []
            for i in order:
                u = cands[i] - d0
                if all(np.dot(u, cands[j] - d0) <= 0.5 * np.linalg.norm(u)
                       * np.linalg.norm(cands[j] - d0) for j in chosen):
                    chosen.append(int(i))
                if len(chosen) == k:
                    break
            return chosen

        def feasible_starts(pool: Index, k: int = 2) -> list[int]:
            chosen: list[int] = []
            for lo in range(0, len(pool), FINE_BATCH):
                batch = pool[lo:lo + FINE_BATCH]
                refine(batch)
                chosen = diverse(np.r_[chosen, batch[worst[batch] >= 0]].astype(np.intp), k)
                if len(chosen) == k:
                    break
            return chosen

        tried: list[tuple[float, int, int]] = []
        best = None
        for amplitude in [] if polish else schedule:
            pool = np.flatnonzero((worst >= 0) & (reach <= amplitude))
            starts = feasible_starts(pool[np.argsort(length[pool], kind="stable")])
            if not starts:
                tried.append((amplitude, 0, 0))
                continue
            found = [cands[i] for i in starts]  # the grid points are feasible themselves
            found += [d for d in (self.sqp(cands[i], amplitude) for i in starts)
                      if d is not None]
            tried.append((amplitude, len(starts), len(found)))
            best = (amplitude, np.array(found))
            break
        if best is None and not polish:
            reachable = reach <= schedule[-1]
            return Tried(tried, float(worst[reachable].max()) if reachable.any() else -np.inf)
        if best is None:
            top = schedule[-1]
            ok = np.flatnonzero(reach <= top)
            starts = diverse(ok[np.argsort(-worst[ok], kind="stable")], 1)
            found = [d for d in (self.sqp(cands[i], top, POLISH_MAXITER) for i in starts)
                     if d is not None]
            tried.append((top, len(starts), len(found)))
            if not found:
                return tried
            need = self.needed(np.array(found))
            best = (float(need.min()), np.array(found)[need <= need.min()])
        return self._accept(best[0], best[1], tried)

    def _accept(self, amplitude: float, found: Array, tried: list[tuple[float, int, int]]
                ) -> DetourSolution | list[Any]:
        """The first feasible detour, in the paper's preference order, that passes the
        verification's certified check on its window (exact FK, no safety margin)."""
        _, f_len, f_kci, f_low = self.measure(found, mean_kci=True)
        order = preference_order(f_len, f_kci, self.o.kci_length_tolerance)
        t0, t_star = self.t0, self.t_star
        for pick in order:
            d = found[pick]
            w = d * self.sign / (amplitude * np.where(self.gain > 0, self.gain, 1.0))
            detour = Detour(t0, t_star, amplitude, np.clip(w, -self.wmax, self.wmax),
                            scaling=self.o.scaling)
            candidate = self.traj.with_detours([*self.traj.detours, detour])
            if dense_check(self.s, candidate, t0, t0 + t_star, self.first_pose,
                           complete=False).ok:
                lows = {p.c.key: float(f_low[pick, k]) for k, p in enumerate(self.parts)}
                return DetourSolution(detour, self.conflict, float(f_len[pick]),
                                      float(f_kci[pick]), lows, tuple(tried),
                                      self.evaluations)
        tried.append((amplitude, 0, 0))  # feasible at the samples only: not accepted
        return tried
