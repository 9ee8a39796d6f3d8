"""Kit design: module counts as CP-SAT variables, over the sequences they make available.

A *design* is a count per module group (a module, or a module and its mirror, which the
left finger needs in equal number) within bounds. A configuration (module sequence) can be
built with a design exactly when the design holds, per group, at least as many modules as
the sequence uses; the design's plan is then the usual family cover over those
configurations. So the design problem is the family cover of
:mod:`~fingerplan.solvers.cover` over a *universe* of sequences, with the counts as
integer variables and one implication per built sequence and group::

    build_s  =>  count_g >= need_{s,g}

The universe holds every valid sequence of the design space whose own cost (the cheapest
design that holds it) is within a budget B; every design of cost <= B can then build all
of its sequences from the universe, so over designs of cost <= B the model is exact (the
caller arranges that the optimum's cost is within B, and proves the rest; see
:mod:`fingerplan.kitdesign`).

Candidates (part, grasp, sequence) and their verification are those of the cover: only the
best candidate of each (part, sequence) pair takes part, the verifiers are asked lazily
about what the solver proposes, each failure is a cut, and the solver solves again from a
hint. The utility of a design's plan is what the planner gives that design: the modules
criterion is scored against the design's own largest sequence (its module count per
finger, a variable), by table; flexibility by table as in the cover.

A design's grasps depend on the grasp widths its sequences reach (the planner finds them
for that span, the best ``top_grasps``). The model starts from a superset (every grasp
that holds, any width), and the caller *refines* it for the span of a design the solver
proposed: under a literal that is true exactly when a design reaches that span, the grasps
the planner would not find for it are forbidden. The model stays a relaxation for spans
not refined yet, and is exact for those that are.

Objective, lexicographic unless weights are given, each stage optimal before the next:
parts gripped (max), configurations (min), cost (min), utility (max), and a tie-break
(the counts smallest in group order), so that the designed kit is unique.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from ortools.sat.python import cp_model

from .cover import representatives, solve_stoppably
from .status import CP_SAT_STATUS

log = logging.getLogger(__name__)

__all__ = [
    "DesignData",
    "SpanCut",
    "DesignSettings",
    "DesignStage",
    "DesignSolution",
    "DesignSolver",
    "STAGES",
    "OBJECTIVE_TERMS",
    "hitting_points",
]

STAGES = ("gripped", "configurations", "cost", "utility", "tie_break")
"""The lexicographic stages, in order."""

OBJECTIVE_TERMS = ("gripped", "configurations", "cost", "utility")
"""The terms a weighted objective may weigh (gripped and utility count up, the others down)."""


@dataclass(frozen=True, eq=False, slots=True)
class SpanCut:
    """Grasps a design reaching one span of grasp widths does not have.

    Attributes
    ----------
    low, high : int
        Indices into :attr:`DesignData.dx_values`: the span of designs whose smallest pad
        offset is ``dx_values[low]`` and largest ``dx_values[high]``.
    forbidden : frozenset of (part, grasp)
        Grasps (indices into the universe's grasps of each part) such a design lacks.
    """

    low: int
    high: int
    forbidden: frozenset


@dataclass(frozen=True, eq=False, slots=True)
class DesignData:
    """A kit-design instance over a universe of sequences.

    Attributes
    ----------
    n_parts : int
    low, high : (G,) int
        Bounds on each group's count.
    price : (G,) int
        Scaled price of one count of each group (a mirror pair: both modules).
    size : (G,) int
        Modules one count of a group adds to a finger's inventory (2 for a mirror pair).
    need : (S, G) int
        Counts each universe sequence needs per group.
    length : (S,) int
        Modules between base and tip of each sequence.
    dx : (S,) int
        Index into ``dx_values`` of each sequence's pad offset along x.
    dx_values : (D,) float
        The distinct pad offsets of the universe, ascending, mm.
    candidates : (C, 3) int
        ``(part, grasp, sequence)`` that passed the cheap rules.
    utility : (C,) int
        Scaled utility of each candidate without the modules and flexibility criteria.
    module_weight : int
        Scaled weight of the modules criterion.
    module_levels : (L + 1, M + 1) int
        ``module_levels[n, m]``: modules score (1..5) of a sequence of n modules in a
        design of m modules per finger.
    flex_weight : int
    flex_levels : (n_parts + 1,) int
    max_configs : int or None
    """

    n_parts: int
    low: np.ndarray
    high: np.ndarray
    price: np.ndarray
    size: np.ndarray
    need: np.ndarray
    length: np.ndarray
    dx: np.ndarray
    dx_values: np.ndarray
    candidates: np.ndarray
    utility: np.ndarray
    module_weight: int
    module_levels: np.ndarray
    flex_weight: int
    flex_levels: np.ndarray
    max_configs: int | None = None

    def __post_init__(self):
        for name in ("low", "high", "price", "size", "length", "dx", "utility"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.int64))
        need = np.asarray(self.need, dtype=np.int64).reshape(len(self.length), len(self.low))
        object.__setattr__(self, "need", need)
        cand = np.asarray(self.candidates, dtype=np.int64).reshape(-1, 3)
        object.__setattr__(self, "candidates", cand)
        object.__setattr__(self, "module_levels", np.asarray(self.module_levels, np.int64))
        object.__setattr__(self, "flex_levels", np.asarray(self.flex_levels, np.int64))
        if len(self.utility) != len(cand):
            raise ValueError("utility must have one value per candidate")
        if np.any(self.low > self.high) or np.any(self.low < 0):
            raise ValueError("bounds must satisfy 0 <= low <= high")

    @property
    def groups(self) -> int:
        """G."""
        return len(self.low)

    def cost(self, counts) -> int:
        """Scaled cost of a design."""
        return int(np.dot(self.price, np.asarray(counts, dtype=np.int64)))

    def modules(self, counts) -> int:
        """Modules per finger of a design (its largest sequence)."""
        return int(np.dot(self.size, np.asarray(counts, dtype=np.int64)))

    def holds(self, counts) -> np.ndarray:
        """Which universe sequences a design can build, (S,) bool."""
        return np.all(self.need <= np.asarray(counts, dtype=np.int64)[None, :], axis=1)

    def span(self, counts) -> tuple[int, int] | None:
        """``(low, high)`` dx indices of the sequences a design can build (None: none)."""
        held = self.holds(counts)
        if not held.any():
            return None
        return int(self.dx[held].min()), int(self.dx[held].max())

    def value(self, counts, assignment) -> dict:
        """Return the objective terms of a design and an assignment, without the solver.

        ``assignment[p]`` is the candidate of part p, or -1.
        """
        a = np.asarray(assignment, dtype=np.int64)
        picked = a[a >= 0]
        seqs = self.candidates[picked, 2]
        m = self.modules(counts)
        utility = int(self.utility[picked].sum())
        utility += int(self.module_weight * self.module_levels[self.length[seqs], m].sum())
        used, served = np.unique(seqs, return_counts=True)
        served_n = served.astype(np.int64)
        utility += int((self.flex_weight * served_n * self.flex_levels[served_n]).sum())
        return {
            "gripped": int(picked.size),
            "configurations": len(used),
            "cost": self.cost(counts),
            "utility": utility,
            "tie_break": self.tie_break(counts),
        }

    def tie_break(self, counts) -> int:
        """Mixed-radix rank of the counts: smaller for smaller counts in group order."""
        rank = 0
        for g in range(self.groups):
            rank = rank * int(self.high[g] - self.low[g] + 1) + int(counts[g] - self.low[g])
        return rank


@dataclass(frozen=True, eq=False, slots=True)
class DesignSettings:
    """Settings of a design solve (seconds, CP-SAT workers and seed).

    Attributes
    ----------
    weights : dict or None
        ``{term: weight}`` over :data:`OBJECTIVE_TERMS` for one weighted objective
        (``gripped * w - configurations * w - cost * w + utility * w``, each term in its own
        unit: parts, configurations, the scaled cost, scaled utility); None: lexicographic.
    """

    time_limit: float = 300.0
    workers: int = 2
    seed: int = 0
    weights: dict | None = None


@dataclass(frozen=True, eq=False, slots=True)
class DesignStage:
    """One solved stage: its status, value and proven bound (in the stage's own units)."""

    name: str
    status: str
    value: float | None
    bound: float | None
    iterations: int
    seconds: float


@dataclass(frozen=True, eq=False, slots=True)
class DesignSolution:
    """A verified design: counts, the plan's assignment and the objective terms."""

    status: str
    counts: np.ndarray
    assignment: np.ndarray
    values: dict
    stages: tuple
    oracle_calls: int = 0
    cuts: int = 0


@dataclass(eq=False, slots=True)
class _Model:
    model: cp_model.CpModel
    count: list
    pick: dict
    build: dict
    missed: dict
    gripped: object
    configurations: object
    cost: object
    utility: object
    tie_break: object


class _Oracle:
    """Verdicts per candidate, cached: 1 passes, -1 fails, 0 not asked yet."""

    def __init__(self, oracle, n: int):
        self.oracle = oracle
        self.known = np.zeros(n, dtype=np.int8)
        self.calls = 0

    def check(self, indices) -> np.ndarray:
        indices = np.unique(np.asarray(indices, dtype=np.int64))
        todo = indices[self.known[indices] == 0]
        if todo.size:
            verdict = np.asarray(self.oracle(todo), dtype=bool)
            self.calls += int(todo.size)
            self.known[todo] = np.where(verdict, 1, -1)
        return self.known[indices] > 0


class DesignSolver:
    """The staged, lazily verified solves of one design instance.

    Parameters
    ----------
    data : DesignData
    oracle : callable
        ``oracle(candidates: (n,) int) -> (n,) bool``: whether each candidate passes every
        verifier.
    settings : DesignSettings
    stop : StopRequest, optional
    progress : callable, optional
        ``progress(stage, value, bound)``.
    grasp : (C,) int, optional
        The grasp of each candidate (span cuts name grasps); default the candidates'
        second column.
    configurations_at_least : callable, optional
        ``f(gripped) -> k``: a proven lower bound on the configurations of any design
        gripping that many parts (added to the configurations stage).
    """

    def __init__(
        self,
        data: DesignData,
        oracle,
        settings: DesignSettings,
        stop=None,
        progress=None,
        grasp=None,
        configurations_at_least=None,
    ):
        self.data = data
        self.oracle = _Oracle(oracle, len(data.candidates))
        self.settings = settings
        self.stop = stop
        self.progress = progress
        self.cuts: list[SpanCut] = []
        self.configurations_at_least = configurations_at_least
        self.start = time.perf_counter()
        self.cut_count = 0
        # Per (part, grasp): its candidates, for the span cuts.
        self._grasp = data.candidates[:, 1] if grasp is None else np.asarray(grasp, np.int64)
        self._by_grasp: dict = {}
        for c, (p, g) in enumerate(
            zip(data.candidates[:, 0].tolist(), self._grasp.tolist(), strict=True)
        ):
            self._by_grasp.setdefault((p, g), []).append(c)

    # -- model --------------------------------------------------------------------------

    def remaining(self) -> float:
        """Seconds left of the time limit."""
        return self.settings.time_limit - (time.perf_counter() - self.start)

    @property
    def stopped(self) -> bool:
        """A stop was requested."""
        return self.stop is not None and self.stop.requested

    def add_span_cut(self, cut: SpanCut) -> None:
        """Refine the model for one span (see the module docstring)."""
        self.cuts.append(cut)

    def _span_literal(self, m: cp_model.CpModel, count, cut: SpanCut, cache: dict):
        """Return a literal true exactly when the design's pad offsets span ``cut``."""
        data = self.data

        def reaches(below: bool, level: int):
            # Some sequence the design holds has dx <= (or >=) dx_values[level].
            key = (below, level)
            if key in cache:
                return cache[key]
            rows = np.flatnonzero(data.dx <= level if below else data.dx >= level)
            needs = _minimal(data.need[rows]) if rows.size else []
            lits = []
            for need in needs:
                lits.append(_holds_literal(m, count, need, cache))
            lit = m.new_bool_var(f"reach_{'lo' if below else 'hi'}_{level}")
            if lits:
                m.add_bool_or(lits).only_enforce_if(lit)
                for x in lits:
                    m.add_implication(x, lit)
            else:
                m.add(lit == 0)
            cache[key] = lit
            return lit

        parts = [reaches(True, cut.low), reaches(False, cut.high)]
        negated = []
        if cut.low > 0:
            negated.append(reaches(True, cut.low - 1))
        if cut.high < len(data.dx_values) - 1:
            negated.append(reaches(False, cut.high + 1))
        lit = m.new_bool_var(f"span_{cut.low}_{cut.high}")
        m.add_bool_and([*parts, *(~x for x in negated)]).only_enforce_if(lit)
        m.add_bool_or([*(~x for x in parts), *negated]).only_enforce_if(~lit)
        return lit

    def _live(self) -> np.ndarray:
        """Return the candidates that take part.

        The representatives, and every candidate of the (part, sequence) pairs a span cut
        touches (which of them is best there depends on the span).
        """
        data = self.data
        live = representatives(data, np.flatnonzero(self.oracle.known < 0))
        affected: set = set()
        for cut in self.cuts:
            for key in cut.forbidden:
                affected.update(
                    (key[0], int(data.candidates[c, 2])) for c in self._by_grasp.get(key, ())
                )
        if affected:
            live = np.union1d(live, self._pair_candidates(affected))
        return live

    def _undominated(self, live: np.ndarray, by_utility: bool = False) -> np.ndarray:
        """Return the sequences no other one dominates, (S,) bool.

        Sequence t dominates s when the design's counts allow t wherever they allow s (t
        needs no more of any group) and t grips every part s grips, through candidates no
        span cut touches: any plan using s can use t instead, with the same kit, no fewer
        parts and no more configurations. ``by_utility`` asks more, for the stages that
        weigh utility with the parts and configurations fixed at their optimum: t is no
        longer than s (the modules criterion) and its best candidate for each such part has
        at least the utility of s's. t is then never in the same plan as s (serving the
        parts of both with one configuration less would beat the optimum), so the swap
        keeps the number of configurations and each configuration's share of the family
        (flexibility). Of equal sequences the first is kept.
        """
        data = self.data
        S = len(data.length)
        cand = data.candidates[live]
        cut = np.zeros(len(live), dtype=bool)
        touched = {key for c in self.cuts for key in c.forbidden}
        if touched:
            cut = np.array(
                [
                    (int(p), int(self._grasp[c])) in touched
                    for c, p in zip(live, cand[:, 0], strict=True)
                ],
                dtype=bool,
            )
        value = data.utility[live] if by_utility else np.ones(len(live), dtype=np.int64)
        best = np.full((S, data.n_parts), -1, dtype=np.int64)
        sure = np.full((S, data.n_parts), -1, dtype=np.int64)
        np.maximum.at(best, (cand[:, 2], cand[:, 0]), value)
        np.maximum.at(sure, (cand[~cut, 2], cand[~cut, 0]), value[~cut])
        present = np.flatnonzero((best >= 0).any(axis=1))
        keep = np.zeros(S, dtype=bool)
        keep[present] = True
        need = data.need[present]
        length = data.length[present]
        best_p, sure_p = best[present], sure[present]
        for i, s in enumerate(present.tolist()):
            served = best_p[i] >= 0
            covers = np.all(sure_p[:, served] >= best_p[i, served], axis=1)
            covers &= np.all(need <= need[i], axis=1)
            if by_utility:
                covers &= length <= length[i]
            covers[i] = False
            for j in np.flatnonzero(covers).tolist():
                equal = (
                    np.array_equal(best_p[i], sure_p[j])
                    and np.array_equal(need[i], need[j])
                    and length[i] == length[j]
                )
                if not equal or present[j] < s:
                    keep[s] = False
                    break
        return keep

    def _affordable(self, cost: int) -> np.ndarray:
        """Sequences some design of at most this (scaled) cost holds, (S,) bool."""
        data = self.data
        least = (np.maximum(data.need, data.low[None, :]) * data.price[None, :]).sum(axis=1)
        return least <= cost

    def _modules_at(self, cost: int) -> list:
        """Every modules-per-finger count of a design of exactly this (scaled) cost."""
        data = self.data
        reach = {0: {0}}
        for g in range(data.groups):
            nxt: dict = {}
            for c0, ms in reach.items():
                for k in range(int(data.low[g]), int(data.high[g]) + 1):
                    c1 = c0 + int(data.price[g]) * k
                    if c1 > cost:
                        break
                    nxt.setdefault(c1, set()).update(m + int(data.size[g]) * k for m in ms)
            reach = nxt
        return sorted(reach.get(cost, set()))

    def _build(self, extra=(), utility=False, keep=None, modules=None) -> _Model:
        """Build the model.

        Parameters
        ----------
        extra : callables adding constraints
        utility : bool
            Build the utility terms (flexibility and modules criterion by table).
        keep : (S,) bool, optional
            Only these sequences take part.
        modules : int, optional
            Modules per finger every design of this solve has: the modules criterion is
            then a constant per candidate.
        """
        data = self.data
        m = cp_model.CpModel()
        live = self._live()
        if keep is not None:
            live = live[keep[data.candidates[live, 2]]]
        cand = data.candidates
        count = [
            m.new_int_var(int(data.low[g]), int(data.high[g]), f"count_{g}")
            for g in range(data.groups)
        ]
        pick = {int(c): m.new_bool_var(f"pick_{c}") for c in live}
        seqs = sorted({int(cand[c, 2]) for c in pick})
        build = {s: m.new_bool_var(f"build_{s}") for s in seqs}
        missed = {p: m.new_bool_var(f"missed_{p}") for p in range(data.n_parts)}
        by_part: dict = {p: [] for p in range(data.n_parts)}
        by_seq: dict = {s: [] for s in seqs}
        lengths: dict = {p: [] for p in range(data.n_parts)}
        for c, x in pick.items():
            p, s = int(cand[c, 0]), int(cand[c, 2])
            by_part[p].append(x)
            by_seq[s].append(x)
            if data.length[s]:
                lengths[p].append((int(data.length[s]), x))
        for p in range(data.n_parts):
            m.add_exactly_one([*by_part[p], missed[p]])
        for c, x in pick.items():
            m.add_implication(x, build[int(cand[c, 2])])
        # A built sequence grips a part, and the design holds its modules.
        for s in seqs:
            m.add_bool_or(by_seq[s]).only_enforce_if(build[s])
            for g in np.flatnonzero(data.need[s]).tolist():
                m.add(count[g] >= int(data.need[s, g])).only_enforce_if(build[s])
        # Span cuts: a design of that span lacks the forbidden grasps.
        cache: dict = {}
        for cut in self.cuts:
            lit = None
            for key in cut.forbidden:
                for c in self._by_grasp.get(key, ()):
                    if c in pick:
                        if lit is None:
                            lit = self._span_literal(m, count, cut, cache)
                        m.add_implication(pick[c], ~lit)
        gripped = data.n_parts - sum(missed.values())
        configurations = sum(build.values())
        cost = sum(int(data.price[g]) * count[g] for g in range(data.groups))
        total = 0
        if utility:
            total = self._utility_terms(m, count, pick, by_part, by_seq, lengths, missed, modules)
        tie: Any = 0
        for g in range(data.groups):
            tie = tie * int(data.high[g] - data.low[g] + 1) + (count[g] - int(data.low[g]))
        if data.max_configs is not None:
            m.add(configurations <= data.max_configs)
        out = _Model(m, count, pick, build, missed, gripped, configurations, cost, total, tie)
        for fix in extra:
            m.add(fix(out))
        return out

    def _utility_terms(self, m, count, pick, by_part, by_seq, lengths, missed, modules):
        """Return the plan's utility: candidates, flexibility by table, modules criterion."""
        data = self.data
        cand = data.candidates
        levels = data.module_levels
        constant = {}
        for c in pick:
            value = int(data.utility[c])
            if modules is not None and data.module_weight:
                value += int(data.module_weight * levels[data.length[cand[c, 2]], modules])
            constant[c] = value
        flex = []
        served_table = [
            int(data.flex_weight * n * data.flex_levels[n]) for n in range(data.n_parts + 1)
        ]
        for s, xs in by_seq.items():
            k = len(xs)
            f = m.new_int_var(0, max(served_table[: k + 1]), f"flex_{s}")
            served = m.new_int_var(0, k, f"served_{s}")
            m.add(served == sum(xs))
            m.add_element(served, served_table[: k + 1], f)
            flex.append(f)
        module_terms = []
        if modules is None and data.module_weight and pick:
            # The modules score depends on the design's size: one table per part, indexed by
            # its sequence's length and the design's modules per finger.
            width = levels.shape[1]
            table = [int(data.module_weight * v) for v in levels.ravel()]
            m_var = m.new_int_var(
                int(np.dot(data.size, data.low)), int(np.dot(data.size, data.high)), "modules"
            )
            m.add(m_var == sum(int(data.size[g]) * count[g] for g in range(data.groups)))
            top = max(table)
            for p in range(data.n_parts):
                if not by_part[p]:
                    continue
                n_p = m.new_int_var(0, levels.shape[0] - 1, f"length_{p}")
                m.add(n_p == sum(n * x for n, x in lengths[p]))
                index = m.new_int_var(0, len(table) - 1, f"module_index_{p}")
                m.add(index == n_p * width + m_var)
                score = m.new_int_var(0, top, f"module_score_{p}")
                m.add_element(index, table, score)
                term = m.new_int_var(0, top, f"module_term_{p}")
                m.add(term <= score)
                m.add(term <= top * (1 - missed[p]))
                module_terms.append(term)
        return sum(v * pick[c] for c, v in constant.items()) + sum(flex) + sum(module_terms)

    def _pair_candidates(self, pairs: set) -> np.ndarray:
        """Every candidate of these (part, sequence) pairs not known to fail."""
        data = self.data
        ok = self.oracle.known >= 0
        rows = [
            c
            for c, (p, _, s) in enumerate(data.candidates.tolist())
            if ok[c] and (p, s) in pairs
        ]
        return np.array(rows, dtype=np.int64)

    # -- solving ------------------------------------------------------------------------

    def _solver(self, budget: float) -> cp_model.CpSolver:
        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = max(0.05, budget)
        solver.parameters.num_workers = self.settings.workers
        solver.parameters.random_seed = self.settings.seed
        # As in the cover: symmetry detection costs seconds per solve with a hint, and the
        # lazy loop solves often.
        solver.parameters.symmetry_level = 0
        solver.parameters.catch_sigint_signal = False
        return solver

    def _read(self, solver, cm: _Model) -> tuple[np.ndarray, np.ndarray]:
        counts = np.array([solver.value(v) for v in cm.count], dtype=np.int64)
        assignment = np.full(self.data.n_parts, -1, dtype=np.int64)
        for c, x in cm.pick.items():
            if solver.boolean_value(x):
                assignment[self.data.candidates[c, 0]] = c
        return counts, assignment

    def _hint(self, cm: _Model, hint) -> None:
        if hint is None:
            return
        counts, assignment = hint
        for g, v in enumerate(counts):
            cm.model.add_hint(cm.count[g], int(v))
        if assignment is None:
            return
        chosen = {int(c) for c in assignment if c >= 0}
        for c, x in cm.pick.items():
            cm.model.add_hint(x, c in chosen)
        for p, x in cm.missed.items():
            cm.model.add_hint(x, int(assignment[p]) < 0 or int(assignment[p]) not in cm.pick)
        used = {int(self.data.candidates[c, 2]) for c in chosen}
        for s, x in cm.build.items():
            cm.model.add_hint(x, s in used)

    def verified(self, name, objective, sense, hint, fixes=(), budget=None, **build):
        """Solve one stage until its answer passes the oracle.

        ``build`` is passed to the model's construction (``utility``, ``keep``, ``modules``).

        Returns
        -------
        (status, counts, assignment, value, bound, iterations)
            counts and assignment are None when nothing was found in time.
        """
        data = self.data
        deadline = time.perf_counter() + (self.remaining() if budget is None else budget)
        iterations = 0
        while True:
            left = min(self.remaining(), deadline - time.perf_counter())
            if left <= 0 or self.stopped:
                return "UNKNOWN", None, None, None, None, iterations
            cm = self._build(fixes, **build)
            expr = objective(cm)
            if sense == "max":
                cm.model.maximize(expr)
            else:
                cm.model.minimize(expr)
            self._hint(cm, hint)
            solver = self._solver(left)
            code = solve_stoppably(solver, cm.model, self.stop)
            iterations += 1
            status = CP_SAT_STATUS.get(code, "UNKNOWN")
            if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
                return str(status), None, None, None, None, iterations
            counts, assignment = self._read(solver, cm)
            picked = assignment[assignment >= 0]
            seqs = np.unique(data.candidates[picked, 2])
            # Ask about everything the chosen sequences could serve: the next solve then
            # knows their true reach.
            chosen = set(seqs.tolist())
            around = np.array(
                [c for c in cm.pick if int(data.candidates[c, 2]) in chosen], dtype=np.int64
            )
            self.oracle.check(np.concatenate([picked, around]))
            bad = picked[self.oracle.known[picked] < 0]
            self.cut_count += int(sum(1 for c in cm.pick if self.oracle.known[c] < 0))
            value, bound = solver.objective_value, solver.best_objective_bound
            log.debug(
                "%s: solve %d %s value %s bound %s, %d picks failed, %.2f s",
                name,
                iterations,
                status,
                value,
                bound,
                bad.size,
                solver.wall_time,
            )
            if bad.size == 0:
                if self.progress:
                    self.progress(name, value, bound)
                return str(status), counts, assignment, value, bound, iterations
            assignment = assignment.copy()
            assignment[np.isin(assignment, bad)] = -1
            hint = (counts, assignment)

    def verify_representatives(self, mask=None) -> None:
        """Ask about every candidate that takes part until all that remain pass.

        One batch of cheap collision queries up front saves the re-solves of finding the
        failures one solution at a time (each stage then solves once, unless time ran out).
        ``mask`` (S,) bool limits this to the candidates of those sequences.
        """
        while self.remaining() > 0 and not self.stopped:
            reps = self._live()
            if mask is not None:
                reps = reps[mask[self.data.candidates[reps, 2]]]
            todo = reps[self.oracle.known[reps] == 0]
            if todo.size == 0:
                return
            self.oracle.check(todo)

    def solve(
        self,
        hint=None,
        fixes=(),
        stages=STAGES,
        at_cost: int | None = None,
        budget: float | None = None,
    ) -> DesignSolution:
        """Solve the stages (or the weighted objective) in order, from a hint if given.

        Parameters
        ----------
        hint : (counts, assignment) or None
            A design to start from (the assignment may be None; it need not be verified).
        fixes : sequence of callables
            ``fix(model) -> constraint`` added to every stage (a front's limit).
        stages : sequence of str
            Which of :data:`STAGES` to solve, in order (default all).
        at_cost : int, optional
            Only designs of exactly this (scaled) cost.
        budget : float, optional
            Seconds for all the stages (default: what remains of the time limit).
        """
        weights = self.settings.weights
        if weights:
            return self._solve_weighted(weights, hint, fixes)
        done = []
        status_all = "OPTIMAL"
        best = None
        values: dict = {}
        fixed = list(fixes)
        objectives = {
            "gripped": (lambda cm: cm.gripped, "max"),
            "configurations": (lambda cm: cm.configurations, "min"),
            "cost": (lambda cm: cm.cost, "min"),
            "utility": (lambda cm: cm.utility, "max"),
            "tie_break": (lambda cm: cm.tie_break, "min"),
        }
        start_hint = hint
        if at_cost is not None:
            values["cost"] = int(at_cost)
            fixed.append(_fix("cost", int(at_cost)))
        deadline = None if budget is None else time.perf_counter() + budget
        self.verify_representatives(None if at_cost is None else self._affordable(at_cost))
        keep = self._undominated(self._live())
        kept_for: dict = {}
        for name in stages:
            objective, sense = objectives[name]
            options: dict = {}
            if name in ("gripped", "configurations", "cost"):
                options["keep"] = keep
            elif "cost" in values:
                # The cost is fixed: only sequences a design of that cost can hold, none
                # dominated for utility, and the modules criterion is a constant if every
                # design of that cost has one size.
                cost = values["cost"]
                if cost not in kept_for:
                    affordable = self._affordable(cost)
                    live = self._live()
                    live = live[affordable[self.data.candidates[live, 2]]]
                    kept_for[cost] = affordable & self._undominated(live, by_utility=True)
                options["keep"] = kept_for[cost]
                sizes = self._modules_at(cost)
                options["modules"] = sizes[0] if len(sizes) == 1 else None
            if name in ("utility", "tie_break"):
                options["utility"] = True
            stage_fixes = list(fixed)
            if name == "configurations" and self.configurations_at_least is not None:
                lower = int(self.configurations_at_least(values["gripped"]))
                stage_fixes.append(lambda cm, k=lower: cm.configurations >= k)
            t = time.perf_counter()
            left = None if deadline is None else max(0.0, deadline - t)
            status, counts, assignment, value, bound, its = self.verified(
                name,
                objective,
                sense,
                best if best is not None else start_hint,
                stage_fixes,
                budget=left,
                **options,
            )
            if counts is not None:
                best = (counts, assignment)
            if status != "OPTIMAL":
                status_all = "FEASIBLE" if best is not None else str(status)
            if best is None:
                done.append(DesignStage(name, status, None, None, its, time.perf_counter() - t))
                break
            achieved = self.data.value(*best)[name]
            done.append(
                DesignStage(
                    name,
                    status,
                    float(achieved),
                    None if bound is None else float(bound),
                    its,
                    time.perf_counter() - t,
                )
            )
            values[name] = achieved
            fixed.append(_fix(name, achieved))
        if best is None:
            empty = np.full(self.data.n_parts, -1, dtype=np.int64)
            return DesignSolution(
                status_all if status_all != "OPTIMAL" else "NO_SOLUTION",
                self.data.low.copy(),
                empty,
                {},
                tuple(done),
                self.oracle.calls,
                self.cut_count,
            )
        counts, assignment = best
        return DesignSolution(
            status_all,
            counts,
            assignment,
            self.data.value(counts, assignment),
            tuple(done),
            self.oracle.calls,
            self.cut_count,
        )

    def _solve_weighted(self, weights: dict, hint, fixes) -> DesignSolution:
        w = {k: int(weights.get(k, 0)) for k in OBJECTIVE_TERMS}

        def objective(cm):
            return (
                w["gripped"] * cm.gripped
                - w["configurations"] * cm.configurations
                - w["cost"] * cm.cost
                + w["utility"] * cm.utility
            )

        self.verify_representatives()
        t = time.perf_counter()
        status, counts, assignment, value, bound, its = self.verified(
            "weighted", objective, "max", hint, list(fixes), utility=True
        )
        stages = [
            DesignStage(
                "weighted",
                status,
                value,
                bound,
                its,
                time.perf_counter() - t,
            )
        ]
        if counts is None:
            if hint is None:
                empty = np.full(self.data.n_parts, -1, dtype=np.int64)
                return DesignSolution("NO_SOLUTION", self.data.low.copy(), empty, {}, tuple(stages))
            counts, assignment = hint
            status = "FEASIBLE"
        # Among equally good designs, the counts smallest in group order.
        score = _weighted(self.data, w, counts, assignment)
        tie = self.verified(
            "tie_break",
            lambda cm: cm.tie_break,
            "min",
            (counts, assignment),
            [*fixes, lambda cm: objective(cm) >= score],
            utility=True,
        )
        if tie[1] is not None:
            counts, assignment = tie[1], tie[2]
        stages.append(
            DesignStage(
                "tie_break", tie[0], float(self.data.tie_break(counts)), tie[4], tie[5], 0.0
            )
        )
        overall = "OPTIMAL" if status == "OPTIMAL" and tie[0] == "OPTIMAL" else "FEASIBLE"
        return DesignSolution(
            overall,
            counts,
            assignment,
            self.data.value(counts, assignment),
            tuple(stages),
            self.oracle.calls,
            self.cut_count,
        )


def _weighted(data: DesignData, w: dict, counts, assignment) -> int:
    v = data.value(counts, assignment)
    return (
        w["gripped"] * v["gripped"]
        - w["configurations"] * v["configurations"]
        - w["cost"] * v["cost"]
        + w["utility"] * v["utility"]
    )


def _fix(name: str, value: int):
    """Return a constraint holding a stage's term at the value reached."""
    if name == "gripped":
        return lambda cm: cm.gripped == value
    if name == "configurations":
        return lambda cm: cm.configurations == value
    if name == "cost":
        return lambda cm: cm.cost == value
    if name == "utility":
        return lambda cm: cm.utility >= value
    return lambda cm: cm.tie_break == value


def _minimal(needs: np.ndarray) -> list:
    """Return the minimal rows of a (n, G) int array under the componentwise order."""
    unique = np.unique(needs, axis=0)
    order = np.argsort(unique.sum(axis=1), kind="stable")
    kept: list = []
    for row in unique[order]:
        if not any(np.all(k <= row) for k in kept):
            kept.append(row)
    return kept


def _holds_literal(m: cp_model.CpModel, count, need, cache: dict):
    """Return a literal true exactly when every group's count reaches ``need``."""
    key = ("holds", tuple(int(x) for x in need))
    if key in cache:
        return cache[key]
    parts = []
    for g, k in enumerate(need.tolist()):
        if k <= 0:
            continue
        at = ("at_least", g, k)
        if at not in cache:
            lit = m.new_bool_var(f"count_{g}_at_least_{k}")
            m.add(count[g] >= k).only_enforce_if(lit)
            m.add(count[g] <= k - 1).only_enforce_if(~lit)
            cache[at] = lit
        parts.append(cache[at])
    if not parts:
        lit = m.new_bool_var("always")
        m.add(lit == 1)
    else:
        lit = m.new_bool_var(f"holds_{len(cache)}")
        m.add_bool_and(parts).only_enforce_if(lit)
        m.add_bool_or([~x for x in parts]).only_enforce_if(~lit)
    cache[key] = lit
    return lit


def hitting_points(intervals, points, most: int | None = None, least_for: int | None = None):
    """Return ``(parts hit, points used)`` of points hitting the parts' interval unions.

    Parameters
    ----------
    intervals : list of list of (float, float)
        Per part, the intervals one point must fall in (any of them) to hit it.
    points : sequence of float
        Where points may go: the intervals' right ends suffice (a point moved right to the
        nearest right end of the intervals holding it still hits them all).
    most : int, optional
        Maximise the parts hit with at most this many points.
    least_for : int, optional
        Minimise the points hitting at least this many parts.

    Falls back to the trivial bounds (every part, one point) if not proven in 30 s.
    """
    m = cp_model.CpModel()
    use = [m.new_bool_var(f"point_{i}") for i in range(len(points))]
    hit = []
    for k, part in enumerate(intervals):
        h = m.new_bool_var(f"hit_{k}")
        covering = [use[i] for i, x in enumerate(points) if any(lo <= x <= hi for lo, hi in part)]
        if covering:
            m.add_bool_or(covering).only_enforce_if(h)
        else:
            m.add(h == 0)
        hit.append(h)
    if most is not None:
        m.add(sum(use) <= most)
        m.maximize(sum(hit))
    else:
        m.add(sum(hit) >= int(least_for or 0))
        m.minimize(sum(use))
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = 30.0
    solver.parameters.num_workers = 1
    code = solver.solve(m)
    if code != cp_model.OPTIMAL:
        # Not proven: fall back to the trivial bounds.
        return (len(intervals), 1) if least_for is None else (least_for, 1)
    return int(sum(solver.value(h) for h in hit)), int(sum(solver.value(u) for u in use))
