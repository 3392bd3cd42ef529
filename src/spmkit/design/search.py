"""The design search: global (differential evolution), local refinement, then the proof.

:func:`synthesize` climbs the grid score of :class:`~spmkit.design.evaluate.Evaluator`
over the design variables (every working mode tried per design unless the spec fixes
one): SciPy's differential evolution, seeded, on about 70 % of the budget (its
population evaluated in batches, on a Dask cluster if given, with the same result),
then Nelder-Mead from its best design on the rest.  The best designs found are then
certified over the continuous workspace (:func:`~spmkit.design.certificate.certify`) in
the order of their score until one is proven, and the next ones while their score
beats the best certified value; the winner is the best certified design.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._version import __version__
from ..constraints import Constraint, check_constraint
from ..errors import DesignError, InvalidInputError
from .certificate import Certificate, certify
from .evaluate import Evaluator, torque_score
from .spec import GEOMETRY, DesignSpec

__all__ = ["DesignResult", "certified_score", "pareto_front", "synthesize"]

Array = NDArray[np.float64]
CANDIDATES = 4  #: designs certified at most per round
ROUNDS = 4  #: rounds of search and proof (the exchange: see synthesize)
SHARE = 0.25  #: of a failed proof's shortfall, the first tightening of the requirement
MAX_CELLS = 250_000  #: the boxes of a certificate, at most
FAILURES = 2  #: failed proofs in a round before the exchange
KCI_SHORT = 0.2  #: the largest KCI shortfall a failed proof counts, relative to min_kci
DISTINCT = math.radians(0.5)  #: designs closer than this (every variable) count as one


@dataclass(frozen=True)
class DesignResult:
    """The designed robot and the evidence.

    Attributes
    ----------
    spec : DesignSpec
    robot : SphericalParallelManipulator
        The winner, with the spec's joint ranges and body (``with_machine``).
    parameters : dict of str to float
        Its geometry: alpha1, alpha2, beta, gamma (rad).
    working_mode : int
    objective : float
        The certified objective (``certificate.value``): a lower bound of the least or
        mean KCI, or for ``max_torque`` an upper bound (N m) of every static joint
        torque.
    certificate : Certificate
    score : float
        The winner's grid score (:class:`~spmkit.design.evaluate.Evaluator`).
    history : ndarray, shape (E, V + 1)
        Every evaluated design (the variables, rad) and its score, in order.
    certified : list of dict
        The designs certified: parameters (deg), mode, score, certificate.
    evaluations : int
        Designs evaluated by the search (``len(history)``).
    seed : int
    seconds : float
        Wall time of the search and the proofs.
    """

    spec: DesignSpec
    robot: Any
    parameters: dict[str, float]
    working_mode: int
    objective: float
    certificate: Certificate
    score: float
    history: Array
    certified: list[dict[str, Any]]
    evaluations: int
    seed: int
    seconds: float

    def best_designs(self, count: int = 10) -> list[dict[str, Any]]:
        """The ``count`` best distinct designs evaluated (grid scores; degrees)."""
        out: list[dict[str, Any]] = []
        for i in _distinct(self.history, count):
            g = {**self.spec.fixed, **dict(zip(self.spec.names, self.history[i, :-1],
                                               strict=True))}
            out.append({**{f"{k}_deg": math.degrees(g[k]) for k in GEOMETRY},
                        "score": float(self.history[i, -1])})
        return out

    def to_dict(self) -> dict[str, Any]:
        """design.json: the parameters (deg), mode, objective, certificate, evidence."""
        return {"spmkit_version": __version__, "spec": self.spec.to_dict(),
                "parameters_deg": {k: math.degrees(v) for k, v in self.parameters.items()},
                "working_mode": self.working_mode,
                "objective": {"name": self.spec.objective, "certified": self.objective,
                              "grid_score": self.score},
                "certificate": self.certificate.to_dict(),
                "evaluations": self.evaluations, "seed": self.seed,
                "seconds": self.seconds, "certified_designs": self.certified,
                "best_designs": self.best_designs(),
                "pareto_front": pareto_front(self),
                "convention": "geometry alpha1, alpha2, beta, gamma of the symmetric 3-RRR "
                              "SPM (spmkit.robots.SphericalParallelManipulator); workspace "
                              "in tilt-and-torsion angles about the base z axis; "
                              "KCI = 1/cond2(K^-1 J)"}


def certified_score(objective: str, value: float) -> float:
    """A certified objective on the grid score's scale (larger is better): the value
    itself, or ``1 / (1 + torque)`` for ``max_torque``."""
    if objective == "max_torque":
        return torque_score(value) if math.isfinite(value) else -math.inf
    return value


def pareto_front(result: DesignResult) -> list[dict[str, float]]:
    """The evaluated designs that meet every requirement on the grid and that no other
    beats in both the score and compactness (a smaller ``alpha1 + alpha2``), by
    increasing ``alpha1 + alpha2`` (deg)."""
    names = result.spec.names
    h = result.history[result.history[:, -1] >= 0]
    if not len(h):
        return []
    g = {k: np.full(len(h), v) for k, v in result.spec.fixed.items()}
    g |= {k: h[:, i] for i, k in enumerate(names)}
    size = np.degrees(g["alpha1"] + g["alpha2"])
    order = np.lexsort((-h[:, -1], size))
    front, best = [], -np.inf
    for i in order:
        if h[i, -1] > best + 1e-12:
            best = h[i, -1]
            front.append({"alpha1_plus_alpha2_deg": float(size[i]), "score": float(best),
                          **{f"{k}_deg": float(np.degrees(g[k][i])) for k in GEOMETRY}})
    return front


class _Recorder:
    """Evaluates designs (locally or on Dask) and keeps every design and its score."""

    def __init__(self, evaluator: Evaluator, client: Any,
                 progress: Callable[[int], None] | None) -> None:
        self.evaluator, self.client, self.progress = evaluator, client, progress
        self.rows: list[Array] = []

    def _keep(self, xs: Sequence[Array], values: Sequence[float]) -> None:
        for x, f in zip(xs, values, strict=True):
            self.rows.append(np.r_[np.asarray(x, dtype=np.float64), -f])
        if self.progress is not None:
            self.progress(len(xs))

    def one(self, x: Array) -> float:
        f = self.evaluator(x)
        self._keep([x], [f])
        return f

    def map(self, func: Callable[[Array], float], xs: Any) -> list[float]:
        xs = [np.asarray(x, dtype=np.float64) for x in xs]
        if self.client is not None:
            futures = self.client.map(self.evaluator, xs, pure=False)
            try:
                values = [float(v) for v in self.client.gather(futures)]
            except Exception as exc:  # a task that failed its retries (e.g. KilledWorker)
                from ..errors import ClusterError

                raise ClusterError(f"a design evaluation failed on the cluster "
                                   f"({type(exc).__name__}: {exc})") from None
        else:
            values = [float(func(x)) for x in xs]
        self._keep(xs, values)
        return values


def _search(spec: DesignSpec, rec: _Recorder, seed: int, budget: int) -> None:
    """Differential evolution, then Nelder-Mead, within ``budget`` evaluations."""
    from scipy.optimize import differential_evolution

    bounds = spec.bounds
    dims = len(bounds)
    popsize = max(1, min(8, budget // (3 * dims)))  # per variable (SciPy's multiplier)
    generations = max(1, int(0.7 * budget) // (popsize * dims) - 1)
    differential_evolution(rec.evaluator, bounds, popsize=popsize, maxiter=generations,
                           seed=seed, polish=False, tol=0.0, init="sobol",
                           updating="deferred", workers=rec.map)
    rest = budget - len(rec.rows)
    if rest >= 2 * (dims + 1):
        h = np.array(rec.rows)
        _refine(spec, rec, h[np.argmax(h[:, -1]), :-1], rest)


def _distinct(rows: Array, count: int, feasible: bool = False) -> list[int]:
    """The rows (designs and scores, (E, V + 1)) of the ``count`` best distinct designs
    (no two closer than ``DISTINCT`` in every variable), best first; ``feasible``: only
    those that meet every requirement on the grid (score >= 0)."""
    out: list[int] = []
    for i in np.argsort(-rows[:, -1], kind="stable"):
        if len(out) == count or (feasible and rows[i, -1] < 0):
            break
        if not any(np.abs(rows[i, :-1] - rows[k, :-1]).max() < DISTINCT for k in out):
            out.append(int(i))
    return out


def _infeasible(rows: Array) -> DesignError:
    """The error of a search whose every design misses a requirement on the grid (a score
    ``-1 - share`` names the unreachable share of the grid: the reach is ``2 + score``)."""
    best = float(rows[:, -1].max())
    if best < -1:
        return DesignError(f"no design reaches the whole workspace: the best design found "
                           f"reaches {100 * (2 + best):.1f} % of its grid in "
                           f"{len(rows)} evaluations (shrink the workspace or widen the "
                           "ranges)")
    return DesignError(f"no design meets the requirements on the whole workspace in "
                       f"{len(rows)} evaluations (the best falls short by "
                       f"{-best / (1 + best):.3g}: lower min_kci or the clearance, or widen "
                       "the ranges)")


def _refine(spec: DesignSpec, rec: _Recorder, x0: Array, budget: int) -> None:
    """Nelder-Mead from ``x0`` within ``budget`` evaluations (5 % of each range first)."""
    from scipy.optimize import minimize

    bounds = spec.bounds
    dims = len(bounds)
    lo, hi = np.array(bounds).T
    step = 0.05 * (hi - lo)
    simplex = np.vstack([x0] + [np.clip(x0 + np.where(np.arange(dims) == i, np.where(
        x0 + step <= hi, step, -step), 0.0), lo, hi) for i in range(dims)])
    minimize(rec.one, x0, method="Nelder-Mead", bounds=bounds,
             options={"maxfev": budget, "initial_simplex": simplex, "xatol": 1e-5,
                      "fatol": 1e-7})


def _certify_all(spec: DesignSpec, ev: Evaluator, req: Any, found: list[Array],
                 certified: list[dict[str, Any]]
                 ) -> tuple[tuple[Certificate, Array, int, float] | None,
                            list[tuple[Array, Certificate]]]:
    """Certify the candidates in order of score while one could still win: the best
    proven (certificate, design, mode, score) or None, and the failed ones."""
    best: tuple[Certificate, Array, int, float] | None = None
    failed: list[tuple[Array, Certificate]] = []
    for x in found:
        score, mode = ev.score(x)
        if best is not None and score * (1.0 - spec.tolerance) <= certified_score(
                spec.objective, best[0].value):
            break  # its certified value cannot beat the best's by more than the tolerance
        cert = certify(ev.robot(x), mode, spec.workspace, req, objective=spec.objective,
                       tolerance=spec.tolerance, max_cells=MAX_CELLS)
        certified.append({**{f"{k}_deg": math.degrees(v) for k, v in ev.geometry(x).items()},
                          "working_mode": mode, "score": score,
                          "certificate": cert.to_dict()})
        if not cert.proven:
            failed.append((x, cert))
            if len(failed) == FAILURES and best is None:
                break  # the next ones, as close in score, fail alike: the exchange instead
        elif best is None or certified_score(spec.objective, cert.value) > certified_score(
                spec.objective, best[0].value):
            best = (cert, x, mode, score)
    return best, failed


def _backoff(old: dict[str, float], failed: list[Certificate], req: Any) -> dict[str, float]:
    """The requirements' tightening on the grid after a round of failed proofs: each
    kind that failed by at least ``SHARE`` of its largest certified shortfall (the bound's
    shortfall overstates the true one) and twice its earlier tightening.  The KCI's
    shortfall counts at most ``KCI_SHORT`` of ``min_kci``: a proof stopped on a design
    that meets it with no room leaves boxes unproven, whose bound (0) is no measure."""
    short: dict[str, float] = {"kci": max(req.min_kci - c.min_kci_lower for c in failed)}
    if req.min_kci > 0:
        short["kci"] = min(short["kci"], KCI_SHORT * req.min_kci)
    if req.max_torque is not None:
        short["torque"] = max(c.max_torque - req.max_torque for c in failed
                              if c.max_torque is not None)
    for c in failed:
        for label, m in c.margins.items():
            kind = ("joint" if label.startswith("joint ") else "body"
                    if label.startswith("links ") else "user")
            short[kind] = max(short.get(kind, -math.inf), -m)
    out = dict(old)
    for kind, s in short.items():
        if math.isfinite(s) and s > 0:
            out[kind] = max(2.0 * old.get(kind, 0.0), SHARE * s)
    return out


def synthesize(spec: DesignSpec, *, seed: int | None = None, client: Any = None,
               progress: Callable[[int], None] | None = None,
               constraints: Sequence[Constraint] = (),
               evaluations: int | None = None) -> DesignResult:
    """Design the SPM of ``spec``: search, then certify (see the module docstring).

    Parameters
    ----------
    spec : DesignSpec
        From :func:`~spmkit.design.load_design` or :func:`~spmkit.design.parse_design`.
    seed : int, optional
        The search's seed (default: the spec's).  The result depends on nothing else.
    client : distributed.Client, optional
        Evaluate the search's populations on this Dask cluster.
    progress : callable(int), optional
        Called with the number of designs of each evaluated batch.
    constraints : sequence of Constraint
        A user's constraints every orientation of the workspace must also keep
        (certified with their own bounds).
    evaluations : int, optional
        The search's budget (default: the spec's).

    Returns
    -------
    DesignResult

    Raises
    ------
    DesignError
        No design meets the requirements on the grid, or none could be certified.
    """
    if not isinstance(spec, DesignSpec):
        raise InvalidInputError(f"spec must be a DesignSpec (spmkit.design.load_design), got "
                                f"{type(spec).__name__}")
    if isinstance(constraints, Constraint) or not isinstance(constraints, Sequence):
        raise InvalidInputError("constraints must be a sequence of Constraint")
    checked = tuple(check_constraint(c, f"constraints[{k}]") for k, c in enumerate(constraints))
    seed = spec.seed if seed is None else seed
    budget = spec.evaluations if evaluations is None else evaluations
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidInputError(f"seed must be an integer >= 0, got {seed!r}")
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 20:
        raise InvalidInputError(f"evaluations must be an integer >= 20, got {budget!r}")
    t0 = time.perf_counter()
    req = replace(spec.requirements, constraints=checked)
    ev = Evaluator(spec.names, spec.fixed, spec.workspace, req, spec.objective, spec.modes)
    rec = _Recorder(ev, client, progress)
    _search(spec, rec, seed, budget)
    certified: list[dict[str, Any]] = []
    start, extra, backoff = 0, np.empty((0, 3)), {}
    for round_ in range(ROUNDS):
        rows = np.array(rec.rows[start:])
        found = [rows[i, :-1] for i in _distinct(rows, CANDIDATES, feasible=True)]
        if not found:
            raise _infeasible(rows)
        best, failed = _certify_all(spec, ev, req, found, certified)
        if best is not None or round_ == ROUNDS - 1:
            break
        # the exchange: where the proofs failed joins the grid, the failed requirements
        # are tightened on it by their certified shortfall, and the search resumes there
        extra = np.concatenate([extra] + [c.weak for _, c in failed])
        backoff = _backoff(backoff, [c for _, c in failed], req)
        ev = Evaluator(spec.names, spec.fixed, spec.workspace, req, spec.objective,
                       spec.modes, extra=extra, backoff=backoff)
        rec.evaluator, start = ev, len(rec.rows)
        for x, _ in failed:
            _refine(spec, rec, x, max(4 * (len(x) + 1), budget // (4 * len(failed))))
    if best is None:
        reasons = [r["certificate"]["reason"] for r in certified]
        raise DesignError(f"the best designs found meet the requirements on the grid but "
                          f"not over the whole workspace ({reasons[-1]}); widen the ranges, "
                          "lower min_kci or the clearance, or raise design.evaluations")
    rows = np.array(rec.rows)
    cert, x, mode, score = best
    robot = ev.robot(x).with_machine(joint_range=req.joint_range, body=req.body)
    return DesignResult(spec, robot, ev.geometry(x), mode, cert.value, cert, score, rows,
                        certified, len(rows), seed, time.perf_counter() - t0)
