r"""Utility against setup time: the front of family plans, each best within its setup time.

The paper's outlook asks for "a trade-off ... between the quality of the configuration and
the setup effort". Each point of this front is a verified plan: the most parts gripped,
then the highest total utility, among plans whose configurations can be set up one after
the other within a setup time; of those, the one of least setup time. The points are
found by the epsilon-constraint method over the cover model of
:func:`~fingerplan.solvers.cover.build_cover_model`: the best plan is solved (with at most
``max_configs`` configurations), then the best with less setup time than it, and so on,
until a plan needs no changeover (one configuration) or none is left.

The setup time of a set of configurations is the least open path through them in the
changeover cost, which CP-SAT states exactly with a circuit over the sequences built and a
depot (an arc from the depot to the first configuration and from the last back):

.. math::

    \mathrm{circuit}(\{(0, s, first_s), (s, 0, last_s), (s, s, \lnot build_s),
    (a, b, arc_{ab})\}), \qquad setup = \sum_{a \ne b} c_{ab}\, arc_{ab}

Each solve maximises ``score * M - setup`` (score: gripped parts, then utility), so a point
is the least setup time of the best score within the bound. Its assignment is verified by
the oracle as the cover's are: a candidate found failing is left out and the point solved
again. A point is ``OPTIMAL`` when CP-SAT proved it and ``FEASIBLE`` when a time limit cut
it short (then a better plan within that setup time may exist).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ortools.sat.python import cp_model

from .cover import (
    UTILITY_SCALE,
    CoverData,
    build_cover_model,
    representatives,
    solve_stoppably,
)
from .ordering import best_order
from .status import CP_SAT_STATUS

__all__ = ["FrontSettings", "FrontPoint", "FrontResult", "setup_front", "TIE_RANGE"]

TIE_RANGE = 100
"""Seeded tie-break values per sequence are drawn from 0 .. TIE_RANGE - 1."""

OBJECTIVE_LIMIT = 2**60
"""Largest sum of |coefficient| x |bound| an objective may reach (CP-SAT refuses a model
whose objective could overflow 64-bit integers)."""


def _objective_reach(model: cp_model.CpModel) -> int:
    """Return the objective's offset and, over its terms, |coefficient| times |bound|."""
    proto = model.proto
    reach = abs(int(proto.objective.offset))
    for var, coef in zip(proto.objective.vars, proto.objective.coeffs, strict=True):
        domain = proto.variables[var if var >= 0 else -var - 1].domain
        reach += abs(int(coef)) * max(abs(int(domain[0])), abs(int(domain[-1])))
    return reach


@dataclass(frozen=True, eq=False, slots=True)
class FrontSettings:
    """Settings of the setup-time front.

    Attributes
    ----------
    time_limit : float
        Seconds for the whole front.
    max_configs : int
        Configurations a point may use.
    max_points : int
        Points at most.
    workers, seed : int
        CP-SAT's.
    """

    time_limit: float = 20.0
    max_configs: int = 4
    max_points: int = 12
    workers: int = 2
    seed: int = 0


@dataclass(frozen=True, eq=False, slots=True)
class FrontPoint:
    """One verified plan of the front.

    Attributes
    ----------
    setup : int
        Its changeovers over its best order, in the cost's units.
    gripped : int
    utility : float
        On the paper's 1..5 scale, summed over the parts.
    sequences : tuple of int
        Its configurations in their best setup order.
    assignment : (n_parts,) int
        The candidate each part uses, -1 where it is not gripped.
    status : str
        ``OPTIMAL`` or ``FEASIBLE``.
    """

    setup: int
    gripped: int
    utility: float
    sequences: tuple
    assignment: np.ndarray
    status: str


@dataclass(frozen=True, eq=False, slots=True)
class FrontResult:
    """The front: its points by rising setup time, and whether it is whole.

    ``complete`` is True when every point was proven and the last one needs no setup (or
    no plan sets up quicker), False when a time limit or ``max_points`` cut it short.
    """

    points: tuple
    complete: bool


class _Verdicts:
    """The oracle's verdicts per candidate: 1 passes, -1 fails, 0 not asked."""

    def __init__(self, oracle, n: int):
        self.oracle = oracle
        self.known = np.zeros(n, dtype=np.int8)

    def check(self, indices) -> None:
        indices = np.unique(np.asarray(indices, dtype=np.int64))
        todo = indices[self.known[indices] == 0]
        if todo.size:
            verdict = np.asarray(self.oracle(todo), dtype=bool)
            self.known[todo] = np.where(verdict, 1, -1)


def _utility(data: CoverData, assignment: np.ndarray) -> int:
    picked = assignment[assignment >= 0]
    _, counts = np.unique(data.candidates[picked, 2], return_counts=True)
    return int(data.utility[picked].sum()) + int(data.flex_values[counts].sum())


def setup_front(
    data: CoverData,
    oracle,
    cost: Callable[[int, int], int],
    settings: FrontSettings | None = None,
    *,
    anchor=None,
    stop=None,
) -> FrontResult:
    """Solve the front of utility against setup time.

    Parameters
    ----------
    data : CoverData
    oracle : callable
        ``oracle(candidates) -> (n,) bool``, as for :func:`~fingerplan.solvers.cover.solve_cover`.
    cost : callable
        ``cost(a, b) -> int``: the setup time (integer units) of sequence ``b`` after ``a``
        (indices into ``data.sequences``).
    settings : FrontSettings, optional
    anchor : (n_parts,) int, optional
        A verified assignment to start from (the plan's).
    stop : StopRequest, optional

    Returns
    -------
    FrontResult
        The points by rising setup time (and rising score), none when no part can be
        gripped, and whether the front is whole and proven.
    """
    settings = settings or FrontSettings()
    start = time.perf_counter()
    verdicts = _Verdicts(oracle, len(data.candidates))
    # Every candidate that can take part is asked about first, so that the solves meet
    # only verified ones (the next best of a pair comes in where one fails).
    while True:
        reps = representatives(data, np.flatnonzero(verdicts.known < 0))
        todo = reps[verdicts.known[reps] == 0]
        if todo.size == 0:
            break
        verdicts.check(todo)
    weight = int(data.utility.max(initial=0) + data.flex_values.max(initial=0)) * data.n_parts + 1
    costs: dict = {}

    def left() -> float:
        return settings.time_limit - (time.perf_counter() - start)

    def sweep(bound, floor, budget_points) -> tuple[list, bool]:
        """Points from ``bound`` down; whole when it reaches no setup, nothing, or ``floor``."""
        found: list = []
        while len(found) < budget_points and left() > 0:
            if stop is not None and stop.requested:
                return found, False
            hint = _within(data, verdicts, cost, costs, found, anchor, bound, settings.max_configs)
            point = _solve_point(
                data, verdicts, cost, costs, settings, bound, weight, left, stop, hint
            )
            if point is None:
                return found, False
            if point == "none" or (floor is not None and point.setup <= floor):
                return found, True  # no plan sets up quicker, or the rest is known
            last = found[-1] if found else None
            if last is not None and (point.gripped, point.utility) >= (last.gripped, last.utility):
                found[-1] = point  # a better score for less time: the last was cut short
            else:
                found.append(point)
            if point.setup == 0:
                return found, True
            bound = point.setup - 1
        return found, False

    if anchor is None:
        points, complete = sweep(None, None, settings.max_points)
    else:
        # From the plan's own setup time down to none first, then from the top (at most
        # max_configs configurations, any setup time) down to where that began.
        seqs = sorted(set(data.candidates[anchor[anchor >= 0], 2].tolist()))
        _, own, _ = best_order(seqs, lambda a, b: _cost(costs, cost, a, b))
        lower, whole_lower = sweep(own, None, settings.max_points)
        ceiling = max((p.setup for p in lower), default=-1)
        upper, whole_upper = sweep(None, ceiling, settings.max_points - len(lower))
        points, complete = lower + upper, whole_lower and whole_upper
    points = _undominated(points)
    complete = complete and all(p.status == "OPTIMAL" for p in points)
    return FrontResult(tuple(points), complete)


def _cost(costs: dict, cost, a, b) -> int:
    if (a, b) not in costs:
        costs[a, b] = int(cost(a, b))
    return costs[a, b]


def _undominated(points) -> list:
    """Points by rising setup time, each scoring more than every quicker one."""
    out: list = []
    for point in sorted(points, key=lambda p: (p.setup, -p.gripped, -p.utility)):
        if out and (point.gripped, point.utility) <= (out[-1].gripped, out[-1].utility):
            continue
        out.append(point)
    return out


def _model(data, verdicts, cost, costs, settings, bound):
    """Build one point's model: the cover, the setup path, at most ``bound`` of setup.

    Returns None when no sequence is left, else the cover model, the setup and score
    expressions and the path's variables ``(first, last, empty, arcs)``.
    """
    cm = build_cover_model(data, np.flatnonzero(verdicts.known < 0))
    model = cm.model
    nodes = sorted(cm.build)
    if not nodes:
        return None
    index = {s: k + 1 for k, s in enumerate(nodes)}
    arcs = []
    first = {s: model.new_bool_var(f"first_{s}") for s in nodes}
    last = {s: model.new_bool_var(f"last_{s}") for s in nodes}
    empty = model.new_bool_var("empty")
    # A path through the built sequences: from the depot (node 0) to the first, along the
    # changeovers, from the last back; a sequence not built is skipped (its self-loop).
    arcs.append((0, 0, empty))
    model.add(sum(cm.build.values()) == 0).only_enforce_if(empty)
    for s in nodes:
        arcs.append((0, index[s], first[s]))
        arcs.append((index[s], 0, last[s]))
        arcs.append((index[s], index[s], ~cm.build[s]))
    terms = []
    arcs_by: dict = {}
    for a in nodes:
        for b in nodes:
            if a == b:
                continue
            arc = model.new_bool_var(f"arc_{a}_{b}")
            arcs.append((index[a], index[b], arc))
            arcs_by[a, b] = arc
            if (a, b) not in costs:
                costs[a, b] = int(cost(a, b))
            terms.append(costs[a, b] * arc)
    model.add_circuit(arcs)
    setup = sum(terms)
    # At most this many configurations, within the setup time.
    model.add(cm.configurations <= settings.max_configs)
    if bound is not None:
        model.add(setup <= bound)
    return cm, setup, nodes, (first, last, empty, arcs_by)


def _solver(settings, budget: float) -> cp_model.CpSolver:
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = max(0.05, budget)
    solver.parameters.num_workers = settings.workers
    solver.parameters.random_seed = settings.seed
    solver.parameters.catch_sigint_signal = False
    # As in the cover (solvers/cover.py): symmetry detection and probing cost seconds per
    # solve on these models.
    solver.parameters.symmetry_level = 0
    solver.parameters.cp_model_probing_level = 0
    return solver


def _read(data, cm, solver) -> np.ndarray:
    assignment = np.full(data.n_parts, -1, dtype=np.int64)
    for c, var in cm.pick.items():
        if solver.boolean_value(var):
            assignment[data.candidates[c, 0]] = c
    return assignment


def _solve_point(data, verdicts, cost, costs, settings, bound, weight, left, stop, hint=None):
    """Solve one point (best score with setup <= bound), verified.

    Returns the point, ``"none"`` when no plan is within the bound, or None when none was
    found in time.

    ``hint`` is an assignment within the bound to start from.
    """
    while True:
        if left() <= 0:
            return None
        built = _model(data, verdicts, cost, costs, settings, bound)
        if built is None:
            return "none"
        cm, setup, nodes, path = built
        span = sum(sorted(costs.values(), reverse=True)[: settings.max_configs]) + 1
        score = cm.gripped * weight + cm.utility
        # Among plans of equal score and setup time, a seeded tie-break over the sequences
        # built, so that the point names the same configurations whatever the number of
        # workers (left out where the objective would outgrow CP-SAT's integers).
        tie = np.random.default_rng(settings.seed).integers(0, TIE_RANGE, len(data.sequences))
        scale = TIE_RANGE * settings.max_configs + 1
        ties = sum(int(tie[s]) * var for s, var in cm.build.items())
        cm.model.maximize((score * span - setup) * scale - ties)
        if _objective_reach(cm.model) >= OBJECTIVE_LIMIT:
            cm.model.maximize(score * span - setup)
        if hint is not None:
            _hint(cm, data, hint, *path, nodes, costs, cost)
        solver = _solver(settings, left() / 2)
        code = solve_stoppably(solver, cm.model, stop)
        if code == cp_model.INFEASIBLE:
            return "none"
        if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            return None
        assignment = _read(data, cm, solver)
        picked = assignment[assignment >= 0]
        verdicts.check(picked)
        if (verdicts.known[picked] < 0).any():
            continue  # a failing candidate is now left out: solve the point again
        status = CP_SAT_STATUS.get(code, "FEASIBLE")
        chosen = sorted(set(data.candidates[picked, 2].tolist()))
        order, total, _ = best_order(chosen, lambda a, b: costs.get((a, b)) or int(cost(a, b)))
        return FrontPoint(
            setup=int(total),
            gripped=int(picked.size),
            utility=_utility(data, assignment) / UTILITY_SCALE,
            sequences=tuple(order),
            assignment=assignment,
            status=status,
        )


def _best_on(data: CoverData, verdicts: _Verdicts, sequences) -> np.ndarray:
    """Each part on its best verified candidate among ``sequences`` (a start, not optimal)."""
    cand = data.candidates
    ok = np.isin(cand[:, 2], list(sequences)) & (verdicts.known > 0)
    assignment = np.full(data.n_parts, -1, dtype=np.int64)
    rows = np.flatnonzero(ok)
    for c in rows[np.lexsort((rows, -data.utility[rows]))]:
        if assignment[cand[c, 0]] < 0:
            assignment[cand[c, 0]] = c
    return assignment


def _within(data, verdicts, cost, costs, points, anchor, bound, most):
    """Return a verified assignment within ``bound`` of setup to start a solve from, or None.

    For the first point the best of the anchor and the anchor with one configuration more;
    then the best of dropping configurations from the last point, and of every single
    configuration (no setup).
    """
    options = []
    if bound is None:
        if anchor is None:
            return None
        # The anchor, and the anchor with one configuration more (the best of them).
        base = sorted(set(data.candidates[anchor[anchor >= 0], 2].tolist()))
        live = sorted(set(data.candidates[verdicts.known > 0, 2].tolist()) - set(base))
        options = [tuple(base)] + [(*base, s) for s in live]
        bound = np.iinfo(np.int64).max
        best, best_score = anchor, (int((anchor >= 0).sum()), _utility(data, anchor))
        for seqs in options[1:]:
            if len(seqs) > most:
                break
            assignment = _best_on(data, verdicts, seqs)
            score = (int((assignment >= 0).sum()), _utility(data, assignment))
            if score > best_score:
                best, best_score = assignment, score
        return best
    if anchor is not None:
        options.append(tuple(sorted(set(data.candidates[anchor[anchor >= 0], 2].tolist()))))
    if points:
        chosen = list(points[-1].sequences)
        for k in range(len(chosen)):
            options.append(tuple(chosen[:k] + chosen[k + 1 :]))
    options += [(s,) for s in sorted(set(data.candidates[verdicts.known > 0, 2].tolist()))]
    best, best_score = None, None
    for seqs in options:
        if not seqs or len(seqs) > most:
            continue
        _, total, _ = best_order(
            list(seqs), lambda a, b: costs[a, b] if (a, b) in costs else int(cost(a, b))
        )
        if total > bound:
            continue
        assignment = _best_on(data, verdicts, seqs)
        score = (int((assignment >= 0).sum()), _utility(data, assignment))
        if best_score is None or score > best_score:
            best, best_score = assignment, score
    return best


def _hint(cm, data, assignment, first, last, empty, arcs, nodes, costs, cost) -> None:
    """Hint a complete solution: the assignment, its sequences and their best path."""
    model = cm.model
    model.clear_hints()
    picked = {int(c) for c in assignment[assignment >= 0] if int(c) in cm.pick}
    built = sorted({int(data.candidates[c, 2]) for c in picked})
    for c, var in cm.pick.items():
        model.add_hint(var, c in picked)
    for s, var in cm.build.items():
        model.add_hint(var, s in built)
    for p, var in cm.missed.items():
        model.add_hint(var, not any(int(data.candidates[c, 0]) == p for c in picked))
    served = {s: 0 for s in cm.build}
    for c in picked:
        served[int(data.candidates[c, 2])] += 1
    table = data.flex_values
    for s, var in cm.served.items():
        model.add_hint(var, served[s])
        model.add_hint(cm.flex[s], int(table[served[s]]))
    # The path: the sequences in their best order.
    order, _, _ = best_order(
        built, lambda a, b: costs[a, b] if (a, b) in costs else int(cost(a, b))
    )
    model.add_hint(empty, not order)
    for s in nodes:
        model.add_hint(first[s], bool(order) and s == order[0])
        model.add_hint(last[s], bool(order) and s == order[-1])
    steps = set(zip(order, order[1:], strict=False))
    for (a, b), var in arcs.items():
        model.add_hint(var, (a, b) in steps)
