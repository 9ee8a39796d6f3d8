"""Family cover: the fewest finger configurations that grip a part family, best utility first.

Columns are module sequences that passed the object-independent rules; a *candidate* is a
(part, grasp, sequence) triple that passed the cheap object-dependent rules (stroke, table,
housing, moments). Whether a candidate's motion is collision-free is asked of an *oracle*
(the FCL sweeps) only for what the optimiser proposes: CP-SAT cannot add constraints during
search, so after each solution every assignment is checked, each failure becomes a cut
(that candidate is forbidden) and CP-SAT solves again from a hint. Every plan returned has
passed the oracle.

The objective is lexicographic, solved in stages, each optimal before the next begins:

1. grip as many parts as possible;
2. with as few configurations as possible;
3. with the highest total utility (paper Table 1; flexibility is the share of the family a
   configuration serves); among plans of equal utility, the fewest modules to mount, then a
   seeded tie-break, so the optimum is unique and comes out the same whatever the number of
   workers;
4. set up in the order with the fewest module changes between consecutive configurations
   (exact over orders, by dynamic programming).

Setup effort is minimised over the order of the chosen configurations, not over the choice
among equal-utility plans: a CP-SAT stage "fewest changes subject to optimal utility" was
not proven optimal within 100 s on the 35-part spectrum, so the number of modules to mount
stands in for it in the tie-break of stage 3.

A Pareto front (best utility with at most 1, 2, ... configurations) is solved the same way.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from ortools.sat.python import cp_model

from .status import CP_SAT_STATUS as _STATUS

__all__ = [
    "UTILITY_SCALE",
    "CoverData",
    "CoverResult",
    "CoverSettings",
    "build_cover_model",
    "representatives",
    "solve_cover",
    "greedy_cover",
    "module_changes",
    "check_cover",
]

log = logging.getLogger(__name__)

UTILITY_SCALE = 10_000
"""Utility values are integers in units of 1 / UTILITY_SCALE (weights have 4 decimals)."""



@dataclass(frozen=True, eq=False, slots=True)
class CoverData:
    """A family-cover instance over enumerated module sequences.

    Attributes
    ----------
    n_parts : int
        Parts in the family (all of them, grippable or not).
    sequences : tuple of tuple of int
        Module indices of every sequence a candidate may use (for setup effort).
    candidates : (C, 3) int
        ``(part, grasp, sequence)`` triples that passed the cheap rules.
    utility : (C,) int
        Scaled utility of each candidate for its part, flexibility excluded.
    flex_weight : int
        Scaled weight of flexibility.
    flex_levels : (n_parts + 1,) int
        Flexibility level (1..5) of a configuration serving n parts.
    """

    n_parts: int
    sequences: tuple
    candidates: np.ndarray
    utility: np.ndarray
    flex_weight: int
    flex_levels: np.ndarray

    def __post_init__(self):
        candidates = np.asarray(self.candidates, dtype=np.int64).reshape(-1, 3)
        object.__setattr__(self, "candidates", candidates)
        object.__setattr__(self, "utility", np.asarray(self.utility, dtype=np.int64))
        object.__setattr__(self, "flex_levels", np.asarray(self.flex_levels, dtype=np.int64))
        if len(self.utility) != len(candidates):
            raise ValueError("utility must have one value per candidate")

    @property
    def flex_values(self) -> np.ndarray:
        """(n_parts + 1,) int: total scaled flexibility utility of a configuration serving n."""
        served = np.arange(self.n_parts + 1)
        return self.flex_weight * served * self.flex_levels


@dataclass(frozen=True, eq=False, slots=True)
class CoverSettings:
    """Solver settings: seconds for everything, CP-SAT workers and seed."""

    time_limit: float = 60.0
    workers: int = 2
    seed: int = 0
    max_configs: int | None = None
    pareto: bool = True
    pareto_extra: int = 2
    log_search: bool = False


@dataclass(frozen=True, eq=False, slots=True)
class CoverResult:
    """A verified family plan.

    Attributes
    ----------
    status : str
        ``OPTIMAL`` when every stage was proven optimal, ``FEASIBLE`` when a time limit cut
        a stage short (the plan is verified, its optimality not proven), ``NO_SOLUTION`` when
        no verified plan was found in time, ``EMPTY`` when no part has a candidate.
    sequences : tuple of int
        Sequences built, in setup order.
    assignment : (n_parts,) int
        The candidate each part uses, -1 where it is not gripped.
    gripped, configurations, utility, module_changes
        Objective values (utility as a float on the paper's 1..5 scale, summed over parts).
    bound : float
        Proven upper bound on the total utility at this number of configurations.
    gap : float
        ``(bound - utility) / bound``.
    stages : list of dict
        Per stage: name, status, objective, bound, iterations, seconds.
    pareto : list of dict
        Per number of configurations k: gripped parts, utility and status.
    oracle_calls, cuts : int
        Oracle verdicts asked for and candidates cut by them.
    build_seconds, solve_seconds : float
    """

    status: str
    sequences: tuple
    assignment: np.ndarray
    gripped: int
    configurations: int
    utility: float
    module_changes: int
    bound: float
    gap: float
    stages: list = field(default_factory=list)
    pareto: list = field(default_factory=list)
    oracle_calls: int = 0
    cuts: int = 0
    build_seconds: float = 0.0
    solve_seconds: float = 0.0
    stopped: bool = False


def module_changes(a, b) -> int:
    """Count the module mountings and removals that rebuild both fingers from ``a`` to ``b``.

    A finger is a stack: keep the longest common prefix, remove the rest of ``a`` from the top
    down, mount the rest of ``b``; twice, for the two fingers.
    """
    common = 0
    for u, v in zip(a, b, strict=False):
        if u != v:
            break
        common += 1
    return 2 * (len(a) + len(b) - 2 * common)


class _Oracle:
    """Caches verdicts of the collision oracle per candidate: 1 passes, -1 fails, 0 unknown."""

    def __init__(self, oracle, n_candidates: int, known=None):
        self.oracle = oracle
        self.known = np.zeros(n_candidates, dtype=np.int8) if known is None else known.copy()
        self.calls = 0

    def check(self, indices) -> np.ndarray:
        indices = np.unique(np.asarray(indices, dtype=np.int64))
        todo = indices[self.known[indices] == 0]
        if todo.size:
            verdict = np.asarray(self.oracle(todo), dtype=bool)
            self.calls += todo.size
            self.known[todo] = np.where(verdict, 1, -1)
        return self.known[indices] > 0

    @property
    def failed(self) -> np.ndarray:
        return np.flatnonzero(self.known < 0)


def greedy_cover(data: CoverData, oracle: _Oracle, max_configs=None) -> np.ndarray:
    """Build a verified cover greedily: the sequence serving most uncovered parts first.

    Returns
    -------
    (n_parts,) int
        Candidate per part, -1 where none could be verified.
    """
    cand = data.candidates
    assignment = np.full(data.n_parts, -1, dtype=np.int64)
    open_parts = np.zeros(data.n_parts, dtype=bool)
    open_parts[np.unique(cand[:, 0])] = True
    used = 0
    while open_parts.any() and (max_configs is None or used < max_configs):
        alive = (oracle.known >= 0) & open_parts[cand[:, 0]]
        if not alive.any():
            break
        seqs = cand[alive, 2]
        parts = cand[alive, 0]
        # Parts each sequence could still serve (distinct), best utility as tie-break.
        pairs = np.unique(np.stack([seqs, parts], axis=1), axis=0)
        counts = np.bincount(pairs[:, 0], minlength=len(data.sequences))
        best = int(np.argmax(counts))
        rows = np.flatnonzero(alive & (cand[:, 2] == best))
        rows = rows[oracle.check(rows)]  # rows are sorted and unique, as check returns them
        if rows.size == 0:
            continue
        order = rows[np.lexsort((rows, -data.utility[rows]))]
        served = False
        for c in order:
            p = cand[c, 0]
            if open_parts[p]:
                assignment[p] = c
                open_parts[p] = False
                served = True
        used += served
    return assignment


@dataclass(eq=False, slots=True)
class CoverModel:
    """The CP-SAT model of a cover instance, built once per stage.

    Attributes
    ----------
    model : cp_model.CpModel
    pick : dict
        ``pick[c]`` is true when candidate c grips its part.
    build : dict
        ``build[s]`` is true when sequence s is one of the configurations.
    missed : dict
        ``missed[p]`` is true when part p is declared not gripped.
    served : dict
        ``served[s]``: number of parts sequence s grips.
    gripped, configurations, utility : linear expressions
    """

    model: cp_model.CpModel
    pick: dict
    build: dict
    missed: dict
    served: dict
    flex: dict
    gripped: object
    configurations: object
    utility: object


def representatives(data: CoverData, excluded=()) -> np.ndarray:
    """Return the best remaining candidate of every (part, sequence) pair, sorted.

    Two candidates of one part on one sequence differ only in the grasp and its utility:
    any plan using the worse can use the better instead and lose nothing (same parts, same
    configurations, no less utility). So only the best not yet known to fail takes part;
    when it fails, the next best comes in.
    """
    live = np.setdiff1d(np.arange(len(data.candidates)), np.asarray(excluded, dtype=np.int64))
    if live.size == 0:
        return live
    part, seq = data.candidates[live, 0], data.candidates[live, 2]
    order = np.lexsort((live, -data.utility[live], seq, part))
    ranked = live[order]
    first = np.r_[True, (np.diff(part[order]) != 0) | (np.diff(seq[order]) != 0)]
    return np.sort(ranked[first])


def build_cover_model(data: CoverData, excluded=()) -> CoverModel:
    r"""Build the CP-SAT selection model (no objective).

    .. math::

        \sum_{c \in C_p} pick_c + missed_p = 1 \quad \forall p, \qquad
        pick_c \le build_{s(c)}, \qquad
        build_s \le \sum_{c \in C_s} pick_c, \qquad
        utility = \sum_c u_c\, pick_c + \sum_s w_f\, n_s\, \mathrm{level}(n_s / P)

    Parameters
    ----------
    data : CoverData
    excluded : array of int
        Candidates known to fail the oracle (left out of the model). Of the others, only
        the :func:`representatives` of each (part, sequence) pair enter.
    """
    model = cp_model.CpModel()
    cand = data.candidates
    live = representatives(data, excluded).tolist()
    pick = {c: model.new_bool_var(f"pick_{c}") for c in live}
    seqs = sorted({int(cand[c, 2]) for c in live})
    build = {s: model.new_bool_var(f"build_{s}") for s in seqs}
    missed = {p: model.new_bool_var(f"missed_{p}") for p in range(data.n_parts)}
    by_part = {p: [] for p in range(data.n_parts)}
    by_seq = {s: [] for s in seqs}
    for c in live:
        by_part[int(cand[c, 0])].append(pick[c])
        by_seq[int(cand[c, 2])].append(pick[c])

    # Each part is gripped by exactly one candidate, or declared not gripped.
    for p in range(data.n_parts):
        model.add_exactly_one([*by_part[p], missed[p]])
    # A candidate needs its sequence built; a built sequence grips at least one part.
    for c in live:
        model.add_implication(pick[c], build[int(cand[c, 2])])
    for s in seqs:
        model.add_bool_or(by_seq[s]).only_enforce_if(build[s])
    # Flexibility: the utility of serving n parts with one configuration, by table.
    served, flex = {}, {}
    table = [int(v) for v in data.flex_values]
    for s in seqs:
        served[s] = model.new_int_var(0, len(by_seq[s]), f"served_{s}")
        model.add(served[s] == sum(by_seq[s]))
        flex[s] = model.new_int_var(0, max(table), f"flex_{s}")
        model.add_element(served[s], table[: len(by_seq[s]) + 1], flex[s])
    gripped = data.n_parts - sum(missed.values())
    configurations = sum(build.values())
    utility = sum(int(data.utility[c]) * pick[c] for c in live) + sum(flex.values())
    return CoverModel(model, pick, build, missed, served, flex, gripped, configurations, utility)


def solve_stoppably(solver: cp_model.CpSolver, model: cp_model.CpModel, stop, callback=None) -> int:
    """Solve in a worker thread, so the main thread stays free to see Ctrl-C and stop it."""
    if stop is None:
        return solver.solve(model, callback)
    result = {}
    with stop.watching(solver):
        worker = threading.Thread(
            target=lambda: result.setdefault("code", solver.solve(model, callback))
        )
        worker.start()
        while worker.is_alive():
            worker.join(0.1)
    return result["code"]


def _read(solver, cm: CoverModel, data: CoverData) -> np.ndarray:
    assignment = np.full(data.n_parts, -1, dtype=np.int64)
    for c, var in cm.pick.items():
        if solver.boolean_value(var):
            assignment[data.candidates[c, 0]] = c
    return assignment


class _Stages:
    """Runs the staged, verified solves of one instance."""

    def __init__(self, data: CoverData, oracle: _Oracle, settings: CoverSettings, progress, stop):
        self.stop = stop
        self.data = data
        self.oracle = oracle
        self.settings = settings
        self.progress = progress
        self.start = time.perf_counter()
        self.cuts = 0
        self.build_seconds = 0.0
        self.main_status = "UNKNOWN"
        rng = np.random.default_rng(settings.seed)
        self.tie = rng.integers(0, 1000, size=len(data.candidates))

    @property
    def stopped(self) -> bool:
        """True once a stop was requested (Ctrl-C)."""
        return self.stop is not None and self.stop.requested

    def remaining(self) -> float:
        return self.settings.time_limit - (time.perf_counter() - self.start)

    def model(self) -> CoverModel:
        t = time.perf_counter()
        cm = build_cover_model(self.data, self.oracle.failed)
        self.build_seconds += time.perf_counter() - t
        return cm

    def _solver(self, budget: float) -> cp_model.CpSolver:
        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = max(0.05, budget)
        solver.parameters.num_workers = self.settings.workers
        solver.parameters.random_seed = self.settings.seed
        solver.parameters.log_search_progress = self.settings.log_search
        # With a solution hint, CP-SAT 9.15's symmetry detection costs about 2 s per solve
        # on these models (measured: 2.1 s against 0.06 s without); the lazy loop solves
        # many times, so it is off.
        solver.parameters.symmetry_level = 0
        # Probing in presolve adds hundreds of thousands of binary clauses here and slowed
        # the utility stage (35-part spectrum: 14 s without, 25 s with).
        solver.parameters.cp_model_probing_level = 0
        # Ctrl-C is handled by the caller, which stops the search through ``stop``.
        solver.parameters.catch_sigint_signal = False
        return solver

    def hint(self, cm: CoverModel, assignment: np.ndarray | None):
        cm.model.clear_hints()
        if assignment is None:
            return
        picked = set(assignment[assignment >= 0].tolist())
        seqs = {int(self.data.candidates[c, 2]) for c in picked}
        for c, var in cm.pick.items():
            cm.model.add_hint(var, c in picked)
        for s, var in cm.build.items():
            cm.model.add_hint(var, s in seqs)
        for p, var in cm.missed.items():
            cm.model.add_hint(var, assignment[p] < 0 or assignment[p] not in cm.pick)
        # A complete hint: an incomplete one costs CP-SAT seconds to complete.
        served = {s: 0 for s in cm.build}
        for c in picked:
            if c in cm.pick:
                served[int(self.data.candidates[c, 2])] += 1
        table = self.data.flex_values
        for s, var in cm.served.items():
            cm.model.add_hint(var, served[s])
            cm.model.add_hint(cm.flex[s], int(table[served[s]]))

    def verified(self, name, make, objective, sense, hint, budget=None):
        """Solve, verify every assignment with the oracle, exclude failures, repeat.

        Parameters
        ----------
        make : callable
            ``make() -> CoverModel`` with the stage's constraints; called for every solve,
            so candidates found failing are left out and the next best of their group
            (same part and sequence) comes in.
        objective : callable
            ``objective(cm)`` -> the linear expression to optimise.
        sense : {"max", "min"}
        hint : (n_parts,) int or None
        budget : float, optional
            Seconds this stage may take (default: all that remain).

        Returns
        -------
        (status, assignment, objective value, bound, iterations)
            The assignment has passed the oracle; it is None if none was found in time.
        """
        deadline = time.perf_counter() + (self.remaining() if budget is None else budget)
        best_ok = None
        iterations = 0
        value = bound = None
        while True:
            budget = min(self.remaining(), deadline - time.perf_counter())
            if budget <= 0 or self.stopped:
                status = "FEASIBLE" if best_ok is not None else "UNKNOWN"
                return status, best_ok, value, bound, iterations
            cm = make()
            if sense == "max":
                cm.model.maximize(objective(cm))
            else:
                cm.model.minimize(objective(cm))
            self.hint(cm, hint)
            solver = self._solver(budget)
            code = solve_stoppably(solver, cm.model, self.stop)
            iterations += 1
            status = _STATUS.get(code, "UNKNOWN")
            if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
                return status, best_ok, value, bound, iterations
            assignment = _read(solver, cm, self.data)
            value = solver.objective_value
            bound = solver.best_objective_bound
            picked = assignment[assignment >= 0]
            seqs = np.unique(self.data.candidates[picked, 2])
            # Ask about everything the chosen sequences could serve, so the next solve
            # knows their true reach.
            around = np.flatnonzero(np.isin(self.data.candidates[:, 2], seqs))
            self.oracle.check(np.concatenate([picked, around]))
            bad = picked[self.oracle.known[picked] < 0]
            # A part whose pick failed gets all its candidates checked: one batch of
            # cheap collision queries saves the CP-SAT re-solves of finding them one by one.
            failing_parts = np.unique(self.data.candidates[bad, 0])
            if failing_parts.size:
                self.oracle.check(
                    np.flatnonzero(np.isin(self.data.candidates[:, 0], failing_parts))
                )
            self.cuts += sum(1 for c in cm.pick if self.oracle.known[c] < 0)
            if bad.size == 0:
                if self.progress:
                    self.progress(name, value, bound)
                return status, assignment, value, bound, iterations
            hint = assignment.copy()
            hint[np.isin(hint, bad)] = -1

    def verify_representatives(self):
        """Check every (part, sequence) representative until all that remain pass."""
        while True:
            reps = representatives(self.data, self.oracle.failed)
            todo = reps[self.oracle.known[reps] == 0]
            if todo.size == 0:
                return
            self.oracle.check(todo)

    def record(self, name, status, value, bound, iterations, start):
        return {
            "stage": name,
            "status": status,
            "objective": None if value is None else float(value),
            "bound": None if bound is None else float(bound),
            "iterations": iterations,
            "seconds": round(time.perf_counter() - start, 4),
        }


def _order(data: CoverData, seqs) -> tuple[tuple, int]:
    """Order configurations to minimise module changes (exact for up to 10, else greedy)."""
    seqs = list(seqs)
    if len(seqs) <= 1:
        return tuple(seqs), 0
    cost = {
        (a, b): module_changes(data.sequences[a], data.sequences[b]) for a in seqs for b in seqs
    }
    n = len(seqs)
    if n <= 10:
        # Held-Karp over subsets: open path, any start.
        best = {}
        for i, s in enumerate(seqs):
            best[(1 << i, i)] = (0, (s,))
        for mask in range(1, 1 << n):
            for last in range(n):
                if (mask, last) not in best:
                    continue
                c0, path = best[(mask, last)]
                for nxt in range(n):
                    if mask >> nxt & 1:
                        continue
                    key = (mask | 1 << nxt, nxt)
                    c1 = c0 + cost[(seqs[last], seqs[nxt])]
                    cand = (c1, (*path, seqs[nxt]))
                    if key not in best or cand < best[key]:
                        best[key] = cand
        full = (1 << n) - 1
        c, path = min(best[(full, i)] for i in range(n))
        return path, c
    path = [min(seqs)]
    left = set(seqs) - {path[0]}
    total = 0
    while left:
        nxt = min(left, key=lambda s: (cost[(path[-1], s)], s))
        total += cost[(path[-1], nxt)]
        path.append(nxt)
        left.remove(nxt)
    return tuple(path), total


def solve_cover(
    data: CoverData, oracle, settings: CoverSettings | None = None, progress=None, stop=None
):
    """Find the verified lexicographically best cover of a part family.

    Parameters
    ----------
    data : CoverData
    oracle : callable
        ``oracle(candidates: (n,) int) -> (n,) bool``, True where the candidate's motion is
        collision-free. Asked only about candidates the optimiser considers.
    settings : CoverSettings
    progress : callable, optional
        ``progress(stage, objective, bound)`` after each verified improving solution.
    stop : StopRequest, optional
        When it is requested (Ctrl-C), the running solve stops and the best verified plan
        so far is returned with status ``FEASIBLE`` (``stopped`` in the result).

    Returns
    -------
    CoverResult
    """
    settings = settings or CoverSettings()
    start = time.perf_counter()
    cache = _Oracle(oracle, len(data.candidates))
    run = _Stages(data, cache, settings, progress, stop)
    empty_assignment = np.full(data.n_parts, -1, dtype=np.int64)
    if len(data.candidates) == 0:
        return CoverResult("EMPTY", (), empty_assignment, 0, 0, 0.0, 0, 0.0, 0.0, solve_seconds=0.0)
    stages = []
    greedy = greedy_cover(data, cache, settings.max_configs)
    status_all = "OPTIMAL"

    def stage(name, objective, sense, hint, fixes=()):
        nonlocal status_all
        t = time.perf_counter()

        def make():
            cm = run.model()
            for fix in fixes:
                cm.model.add(fix(cm))
            if settings.max_configs is not None:
                cm.model.add(cm.configurations <= settings.max_configs)
            return cm

        status, assignment, value, bound, its = run.verified(name, make, objective, sense, hint)
        stages.append(run.record(name, status, value, bound, its, t))
        if status != "OPTIMAL":
            status_all = "FEASIBLE" if assignment is not None or best is not None else "NO_SOLUTION"
        return assignment, value, bound

    # Stage 1: grip as many parts as possible.
    best = None
    a1, g_star, _ = stage("gripped", lambda cm: cm.gripped, "max", greedy)
    best = a1 if a1 is not None else greedy
    g_star = int(round(g_star)) if a1 is not None else int((greedy >= 0).sum())
    # Stage 2: with the fewest configurations.
    a2, k_star, _ = stage(
        "configurations",
        lambda cm: cm.configurations,
        "min",
        best,
        fixes=[lambda cm: cm.gripped == g_star],
    )
    if a2 is not None:
        best = a2
    k_star = _count_configs(data, best)
    # Stage 3: with the highest total utility; among equals, the fewest modules to mount,
    # then a seeded tie-break, so that the optimum is unique and any worker count finds it.
    tie_scale = int(run.tie.max(initial=0)) * data.n_parts + 1
    lengths = np.array([len(q) + 2 for q in data.sequences], dtype=np.int64)
    tie_range = (int(lengths.max(initial=2)) * max(1, k_star) + 1) * tie_scale

    def lexicographic(cm):
        modules = sum(int(lengths[s]) * var for s, var in cm.build.items())
        tie = sum(int(run.tie[c]) * var for c, var in cm.pick.items())
        return cm.utility * tie_range - modules * tie_scale - tie

    # The utility stage is the long solve: ask the oracle about every candidate that can
    # take part first, so that the solution it ends with is verified even when the time
    # limit stops it (a second, repairing solve may not fit).
    run.verify_representatives()
    a3, _, u_bound = stage(
        "utility",
        lexicographic,
        "max",
        best,
        fixes=[lambda cm: cm.gripped == g_star, lambda cm: cm.configurations == k_star],
    )
    if a3 is not None:
        best = a3
    u_value = _utility(data, best)
    utility_record = stages[-1]
    if utility_record["objective"] is not None:
        # Report the utility stage in utility units, not its lexicographic composite.
        utility_record["objective"] = u_value / UTILITY_SCALE
    if u_bound is not None:
        # The bound is on utility * tie_range minus terms in [0, tie_range).
        u_bound = float(np.ceil(u_bound / tie_range - 1e-9))
    u_bound = max(u_value, u_bound if u_bound is not None else u_value)
    if utility_record["bound"] is not None:
        utility_record["bound"] = u_bound / UTILITY_SCALE
    order, changes = _order(data, sorted(set(data.candidates[best[best >= 0], 2].tolist())))
    if run.stopped:
        status_all = "FEASIBLE" if (best >= 0).any() or status_all != "NO_SOLUTION" else status_all
    run.main_status = status_all
    pareto = _pareto(run, data, best, k_star, g_star) if settings.pareto and not run.stopped else []
    gap = 0.0 if u_bound <= 0 else max(0.0, (u_bound - u_value) / u_bound)
    if status_all == "NO_SOLUTION" and (best >= 0).any():
        status_all = "FEASIBLE"
    return CoverResult(
        status=status_all,
        sequences=order,
        assignment=best,
        gripped=int((best >= 0).sum()),
        configurations=len(order),
        utility=u_value / UTILITY_SCALE,
        module_changes=changes,
        bound=u_bound / UTILITY_SCALE,
        gap=gap,
        stages=stages,
        pareto=pareto,
        oracle_calls=cache.calls,
        cuts=run.cuts,
        build_seconds=run.build_seconds,
        solve_seconds=time.perf_counter() - start,
        stopped=run.stopped,
    )


def _count_configs(data, assignment) -> int:
    return len(set(data.candidates[assignment[assignment >= 0], 2].tolist()))


def _utility(data: CoverData, assignment) -> int:
    picked = assignment[assignment >= 0]
    total = int(data.utility[picked].sum())
    seqs, counts = np.unique(data.candidates[picked, 2], return_counts=True)
    return total + int(data.flex_values[counts].sum())


def _pareto(run: _Stages, data: CoverData, best, k_star, g_star) -> list:
    """Best gripped count and utility with at most k configurations, k = 1, 2, ...

    The point k = K* is the plan itself. Each other point gets a tenth of the time limit
    (at least 2 s); a point not proven in that time is reported with its status.
    """
    front = []
    upper = min(len(data.sequences), k_star + run.settings.pareto_extra)
    if run.settings.max_configs is not None:
        upper = min(upper, run.settings.max_configs)
    weight = int(data.utility.max(initial=0) + data.flex_values.max(initial=0)) * data.n_parts + 1
    per_point = max(2.0, run.settings.time_limit / 10)

    def point(k, assignment, status):
        return {
            "configurations": k,
            "used": _count_configs(data, assignment),
            "gripped": int((assignment >= 0).sum()),
            "utility": _utility(data, assignment) / UTILITY_SCALE,
            "status": status,
        }

    previous = None  # the assignment of the point k - 1, once k - 1 >= K*
    for k in range(1, upper + 1):
        if k == k_star:
            front.append(point(k, best, run.main_status))
            previous = best
            continue
        if run.remaining() <= 0:
            front.append({"configurations": k, "status": "NOT_SOLVED"})
            continue

        def make(k=k):
            cm = run.model()
            cm.model.add(cm.configurations <= k)
            return cm

        # The point k - 1 is a plan with at most k configurations: start from it, and
        # never report less than it (the front cannot fall as k grows).
        hint = previous if k > k_star else None
        status, assignment, value, bound, _ = run.verified(
            f"pareto_{k}",
            make,
            lambda cm: cm.gripped * weight + cm.utility,
            "max",
            hint,
            budget=per_point,
        )
        if previous is not None and (
            assignment is None or _score(data, assignment) < _score(data, previous)
        ):
            assignment = previous
        if assignment is None:
            front.append({"configurations": k, "status": status})
            continue
        front.append(point(k, assignment, status))
        if k > k_star:
            previous = assignment
    return front


def _score(data: CoverData, assignment) -> tuple:
    """(gripped, utility) of an assignment, the order the Pareto points are compared in."""
    return int((np.asarray(assignment) >= 0).sum()), _utility(data, assignment)


def check_cover(data: CoverData, result: CoverResult, oracle=None) -> list:
    """Verify a cover without the solver; return the problems found (empty when sound).

    Checks that each part has at most one candidate and it is its own, that the listed
    sequences are exactly those used, that the objective values match the assignment and,
    given an oracle, that every assignment passes it.
    """
    problems = []
    a = np.asarray(result.assignment)
    if a.shape != (data.n_parts,):
        return [f"assignment has shape {a.shape}, expected ({data.n_parts},)"]
    for p, c in enumerate(a):
        if c >= 0 and data.candidates[c, 0] != p:
            problems.append(f"part {p} is assigned candidate {c} of part {data.candidates[c, 0]}")
    used = set(data.candidates[a[a >= 0], 2].tolist())
    if used != set(result.sequences):
        problems.append(f"configurations {sorted(result.sequences)} but used {sorted(used)}")
    if int((a >= 0).sum()) != result.gripped:
        problems.append("gripped count does not match the assignment")
    if abs(_utility(data, a) / UTILITY_SCALE - result.utility) > 1e-9:
        problems.append("utility does not match the assignment")
    order = list(result.sequences)
    changes = sum(
        module_changes(data.sequences[x], data.sequences[y])
        for x, y in zip(order, order[1:], strict=False)
    )
    if changes != result.module_changes:
        problems.append("module changes do not match the configuration order")
    if oracle is not None and (a >= 0).any():
        ok = np.asarray(oracle(a[a >= 0]), dtype=bool)
        if not ok.all():
            problems.append(f"candidates {a[a >= 0][~ok].tolist()} fail the oracle")
    return problems
