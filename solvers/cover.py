"""Family cover: the fewest finger configurations that grip a part family, best utility first.

Columns are module sequences that passed the object-independent rules; a *candidate* is a
(part, grasp, sequence) triple that passed the cheap object-dependent rules (stroke, table,
housing, moments). Whether a candidate's motion is collision-free is asked of an *oracle*
(the FCL sweeps), and only where the answer matters. Of the candidates of one part on one
sequence only the best that passes can take part in an optimum (its *representative*,
:func:`representatives`); a sequence that grips a subset of the parts another grips, none of
them better, can take part in none (it is *dominated*, :func:`undominated_sequences`; on the
35-part spectrum 9 of 104 sequences are not). So the oracle is asked about the
representatives of the undominated sequences, the next best coming in where one fails, until
all of them pass, and the stages are solved over those sequences alone. CP-SAT cannot add
constraints during search: should a solve still meet an unverified candidate (the checks cut
short by a stop or the time limit), every assignment it returns is checked, each failure cut,
and it solves again from a hint. Every plan returned has passed the oracle.

The objective is lexicographic, solved in stages, each optimal before the next begins:

1. grip as many parts as possible;
2. with as few configurations as possible;
3. with the highest total utility (paper Table 1; flexibility is the share of the family a
   configuration serves); among plans of equal utility, the fewest modules to mount, then a
   seeded tie-break, so the optimum is unique and comes out the same whatever the number of
   workers;
4. set up in the order with the least changeover cost between consecutive configurations:
   the setup time where the instance gives a changeover cost, else the module changes
   (exact over orders, by dynamic programming).

Setup effort is minimised over the order of the chosen configurations, not over the choice
among equal-utility plans: a CP-SAT stage "fewest changes subject to optimal utility" was
not proven optimal within 100 s on the 35-part spectrum, so the number of modules to mount
stands in for it in the tie-break of stage 3.

A Pareto front (best utility with at most 1, 2, ... configurations) is solved point by
point, each proven on its own, serially or in parallel, on a model that counts parts alike
on every sequence together (:class:`_Front`); where many parts are alike, the values of
stage 3 (utility, then modules) are found on it too.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from ortools.sat.python import cp_model

from .ordering import best_order
from .status import CP_SAT_STATUS as _STATUS

__all__ = [
    "UTILITY_SCALE",
    "CoverData",
    "CoverResult",
    "CoverSettings",
    "build_cover_model",
    "representatives",
    "undominated_sequences",
    "solve_cover",
    "greedy_cover",
    "module_changes",
    "check_cover",
]

log = logging.getLogger(__name__)

UTILITY_SCALE = 10_000
"""Utility values are integers in units of 1 / UTILITY_SCALE (weights have 4 decimals)."""

TIE_RANGE = 1000
"""The seeded tie-break draws from 0 .. TIE_RANGE - 1 per candidate, after its preference."""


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
    changeover : callable, optional
        ``changeover(a, b) -> int``, the cost of setting up sequence ``b`` after ``a``
        (module index tuples), which the setup order minimises; default
        :func:`module_changes`.
    preference : (C,) int, optional
        Among plans of equal utility and modules, smaller wins before the seeded tie-break
        (a part presented in a more stable pose); None: no preference.
    """

    n_parts: int
    sequences: tuple
    candidates: np.ndarray
    utility: np.ndarray
    flex_weight: int
    flex_levels: np.ndarray
    changeover: Callable[[tuple, tuple], int] | None = None
    preference: np.ndarray | None = None

    def __post_init__(self):
        candidates = np.asarray(self.candidates, dtype=np.int64).reshape(-1, 3)
        object.__setattr__(self, "candidates", candidates)
        object.__setattr__(self, "utility", np.asarray(self.utility, dtype=np.int64))
        object.__setattr__(self, "flex_levels", np.asarray(self.flex_levels, dtype=np.int64))
        if len(self.utility) != len(candidates):
            raise ValueError("utility must have one value per candidate")
        if self.preference is not None:
            preference = np.asarray(self.preference, dtype=np.int64)
            if preference.shape != (len(candidates),) or np.any(preference < 0):
                raise ValueError("preference must be one integer >= 0 per candidate")
            object.__setattr__(self, "preference", preference)

    @property
    def flex_values(self) -> np.ndarray:
        """(n_parts + 1,) int: total scaled flexibility utility of a configuration serving n."""
        served = np.arange(self.n_parts + 1)
        return self.flex_weight * served * self.flex_levels


@dataclass(frozen=True, eq=False, slots=True)
class CoverSettings:
    """Solver settings: seconds for everything, CP-SAT workers and seed.

    ``pareto_parallel`` solves the points of the Pareto front at the same time, the workers
    shared among them (None: when there are at least two workers and two points to solve);
    serially, each point starts from the one before. Either way each point is proven on its
    own, so the front is the same.
    """

    time_limit: float = 60.0
    workers: int = 2
    seed: int = 0
    max_configs: int | None = None
    pareto: bool = True
    pareto_extra: int = 2
    log_search: bool = False
    pareto_parallel: bool | None = None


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
        self._lock = threading.Lock()  # Pareto points may be solved in threads

    def check(self, indices) -> np.ndarray:
        indices = np.unique(np.asarray(indices, dtype=np.int64))
        with self._lock:
            todo = indices[self.known[indices] == 0]
            if todo.size:
                verdict = np.asarray(self.oracle(todo), dtype=bool)
                self.calls += todo.size
                self.known[todo] = np.where(verdict, 1, -1)
            return self.known[indices] > 0

    @property
    def failed(self) -> np.ndarray:
        return np.flatnonzero(self.known < 0)


def greedy_cover(data: CoverData, oracle: _Oracle, max_configs=None, among=None) -> np.ndarray:
    """Build a verified cover greedily: the sequence serving most uncovered parts first.

    Parameters
    ----------
    among : array of int, optional
        Only these candidates may be used (default: all).

    Returns
    -------
    (n_parts,) int
        Candidate per part, -1 where none could be verified.
    """
    cand = data.candidates
    allowed = np.ones(len(cand), dtype=bool)
    if among is not None:
        allowed[:] = False
        allowed[np.asarray(among, dtype=np.int64)] = True
    assignment = np.full(data.n_parts, -1, dtype=np.int64)
    open_parts = np.zeros(data.n_parts, dtype=bool)
    open_parts[np.unique(cand[allowed, 0])] = True
    used = 0
    while open_parts.any() and (max_configs is None or used < max_configs):
        alive = allowed & (oracle.known >= 0) & open_parts[cand[:, 0]]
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


class CandidateTable(Protocol):
    """Candidates ``(k, 3)`` int (part, grasp, sequence) and their utility ``(k,)``."""

    @property
    def candidates(self) -> np.ndarray: ...

    @property
    def utility(self) -> np.ndarray: ...


def representatives(data: CandidateTable, excluded=()) -> np.ndarray:
    """Return the best remaining candidate of every (part, sequence) pair, sorted.

    Two candidates of one part on one sequence differ only in the grasp and its utility:
    any plan using the worse can use the better instead and lose nothing (same parts, same
    configurations, no less utility). So only the best not yet known to fail takes part;
    when it fails, the next best comes in.
    """
    alive = np.ones(len(data.candidates), dtype=bool)
    alive[np.asarray(excluded, dtype=np.int64)] = False
    live = np.flatnonzero(alive)
    if live.size == 0:
        return live
    part, seq = data.candidates[live, 0], data.candidates[live, 2]
    order = np.lexsort((live, -data.utility[live], seq, part))
    ranked = live[order]
    first = np.r_[True, (np.diff(part[order]) != 0) | (np.diff(seq[order]) != 0)]
    return np.sort(ranked[first])


def undominated_sequences(data: CoverData, excluded=(), tie=None, known=None) -> np.ndarray:
    """Return the sequences, sorted, that no optimum of the lexicographic cover can do without.

    Sequence *a* dominates sequence *b* when *a* grips every part *b* grips (by their
    :func:`representatives`) and none worse, and moving any parts from *b* to *a* makes
    the plan strictly better in the order of stage 3: more utility, or as much with fewer
    modules to mount (*a* is shorter), or as much with as many modules and a smaller
    tie-break (*a*'s candidate wins the tie for each part of equal utility). Then:

    - a plan that builds *b* but not *a* improves by building *a* instead (the same
      parts in the same groups, so the same flexibility, gripped count and number of
      configurations); stage 3 (a fixed number of configurations) never uses *b*;
    - a plan that builds both grips as many parts with one configuration fewer by moving
      *b*'s parts to *a*, and loses no utility if flexibility is superadditive
      (``flex(m + n) >= flex(m) + flex(n)``, true for levels that do not fall with the
      share served); stages 1 and 2 and the Pareto points (values only) never need *b*.

    Each sequence is compared with those kept so far, the likeliest dominators first
    (most parts, most utility, fewest modules); every one dropped is dominated by one kept,
    so the optimum over the kept sequences is the optimum over all.

    Parameters
    ----------
    data : CoverData
    excluded : array of int
        Candidates known to fail the oracle.
    tie : (C,) int, optional
        The seeded tie-break of stage 3 (smaller wins); None: ties keep both sequences.
    known : (C,) int, optional
        The oracle's verdicts so far: 1 passes, -1 fails, 0 not asked. Given, only
        representatives that passed may dominate (one that collides proves nothing), and a
        representative not yet asked is judged by what it could turn out to be: itself or,
        should it fail, a candidate of no more utility with any tie-break among equals.
        None: every representative is taken to pass.

    Returns
    -------
    (S,) int
    """
    if known is not None:
        excluded = np.union1d(np.asarray(excluded, dtype=np.int64), np.flatnonzero(known < 0))
    reps = representatives(data, excluded)
    if reps.size == 0:
        return reps
    cand = data.candidates[reps]
    seqs, col = np.unique(cand[:, 2], return_inverse=True)
    n_seqs = len(seqs)
    covered = np.zeros((n_seqs, data.n_parts), dtype=bool)
    covered[col, cand[:, 0]] = True
    passed = covered.copy()
    if known is not None:
        passed[col, cand[:, 0]] = known[reps] > 0
    utility = np.zeros((n_seqs, data.n_parts), dtype=np.int64)
    utility[col, cand[:, 0]] = data.utility[reps]
    ties = np.zeros((n_seqs, data.n_parts), dtype=np.int64)
    lowest = ties.copy()  # the smallest tie-break a part's candidate on a sequence may have
    if tie is not None:
        tie = np.asarray(tie, dtype=np.int64)
        ties[col, cand[:, 0]] = tie[reps]
        lowest[:] = ties
        if known is not None:
            alive = np.ones(len(data.candidates), dtype=bool)
            alive[excluded] = False
            live = np.flatnonzero(alive & np.isin(data.candidates[:, 2], seqs))
            s_live = np.searchsorted(seqs, data.candidates[live, 2])
            p_live = data.candidates[live, 0]
            equal = data.utility[live] == utility[s_live, p_live]
            np.minimum.at(lowest, (s_live[equal], p_live[equal]), tie[live[equal]])
            lowest[passed] = ties[passed]
    lengths = np.array([len(data.sequences[s]) for s in seqs], dtype=np.int64)
    order = np.lexsort((seqs, lengths, -utility.sum(axis=1), -covered.sum(axis=1)))
    # Parts as bits, 64 to a word: whether a kept sequence's passed representatives grip
    # all of another's parts is a few word operations (most pairs fail it).
    words = -(-data.n_parts // 64)
    width = 8 * words
    as_bits = np.zeros((n_seqs, width), dtype=np.uint8)
    as_bits[:, : -(-data.n_parts // 8)] = np.packbits(covered, axis=1)
    cover_bits = as_bits.view(np.uint64)
    as_bits = np.zeros((n_seqs, width), dtype=np.uint8)
    as_bits[:, : -(-data.n_parts // 8)] = np.packbits(passed, axis=1)
    passed_bits = as_bits.view(np.uint64)
    kept = []
    for b in order.tolist():
        if kept:
            k = np.asarray(kept)
            k = k[((passed_bits[k] & cover_bits[b]) == cover_bits[b]).all(axis=1)]
        if kept and k.size:
            parts = covered[b]
            u_a, u_b = utility[np.ix_(k, parts)], utility[b, parts]
            t_a, t_b = ties[np.ix_(k, parts)], lowest[b, parts]
            grips = (u_a >= u_b).all(axis=1)
            better = (u_a > u_b).all(axis=1)
            wins_ties = ((u_a > u_b) | (t_a < t_b)).all(axis=1)
            length = lengths[k]
            shorter = (length < lengths[b]) | ((length == lengths[b]) & wins_ties) | better
            if (grips & shorter).any():
                continue
        kept.append(b)
    return np.sort(seqs[kept])


def build_cover_model(data: CoverData, excluded=(), sequences=None) -> CoverModel:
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
    sequences : array of int, optional
        Only candidates on these sequences enter (default: all).
    """
    model = cp_model.CpModel()
    cand = data.candidates
    live = representatives(data, excluded)
    if sequences is not None:
        live = live[np.isin(cand[live, 2], np.asarray(sequences, dtype=np.int64))]
    live = live.tolist()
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


@dataclass(frozen=True, slots=True)
class _Terms:
    """Expressions and variables of one copy of the counting model."""

    gripped: object
    configurations: object
    utility: object
    build: list
    counts: dict


class _Front:
    """The counting model: parts that are alike counted, not told apart.

    The Pareto points are values (gripped parts, utility, configurations used), and so are
    the utility and the modules of stage 3, so two parts with the same utility on every
    sequence are interchangeable there: one integer per (type of part,
    sequence, flexibility level) counts the parts of a type a sequence grips at that level
    (200 parts of the spectrum and its variants are 34 types over 16 sequences). Flexibility
    is linear per level: a part in a group at level L earns ``flex_weight * L``, and a group
    may be at level L only if it grips at least the level's threshold, so with levels that do
    not fall as the share grows the model's best is the true utility. Its LP relaxation is
    the per-part one (summed over alike parts) and is tight; CP-SAT's presolve turns the
    level links ``y <= n z`` into enforced clauses whose relaxation is weak, so it is off
    (200 parts, 4 configurations: 0.4 s against 25 s with the per-part element model).

    The model is built once; each solve works on a copy with its own bounds. Only the
    representatives on ``sequences`` take part, all of them verified.
    """

    def __init__(self, data: CoverData, excluded, sequences):
        cand = data.candidates
        reps = representatives(data, excluded)
        self.sequences = np.asarray(sequences, dtype=np.int64)
        reps = reps[np.isin(cand[reps, 2], self.sequences)]
        n_parts, n_seqs = data.n_parts, len(self.sequences)
        self.data = data
        self.rep = np.full((n_parts, n_seqs), -1, dtype=np.int64)
        col = np.searchsorted(self.sequences, cand[reps, 2])
        self.rep[cand[reps, 0], col] = reps
        utility = np.zeros((n_parts, n_seqs), dtype=np.int64)
        utility[cand[reps, 0], col] = data.utility[reps]
        key = np.concatenate([(self.rep >= 0).astype(np.int64), utility], axis=1)
        rows, first, kind = np.unique(key, axis=0, return_index=True, return_inverse=True)
        kind = kind.reshape(-1)
        self.kind = kind
        self.members = [np.flatnonzero(kind == t) for t in range(len(rows))]
        size = [len(m) for m in self.members]
        levels = data.flex_levels[1:]
        values = sorted({int(v) for v in levels})
        threshold = {v: int(np.argmax(levels >= v)) + 1 for v in values}
        self.level_of = np.array([0, *levels.tolist()], dtype=np.int64)
        model = cp_model.CpModel()
        self.build = [model.new_bool_var(f"build_{s}") for s in self.sequences.tolist()]
        self.missed = [model.new_int_var(0, n, f"missed_{t}") for t, n in enumerate(size)]
        self.count = {}  # (type, sequence column, level) -> int var
        gains = []
        for j in range(n_seqs):
            kinds = [t for t in range(len(rows)) if self.rep[first[t], j] >= 0]
            cap = sum(size[t] for t in kinds)
            on = []
            for v in values:
                if threshold[v] > cap:
                    continue
                z = model.new_bool_var(f"level_{j}_{v}")
                on.append(z)
                here = []
                for t in kinds:
                    y = model.new_int_var(0, size[t], f"count_{t}_{j}_{v}")
                    model.add(y <= size[t] * z)
                    self.count[t, j, v] = y
                    here.append(y)
                    gains.append((y, int(utility[first[t], j]) + data.flex_weight * v))
                model.add(sum(here) >= threshold[v] * z)
            model.add(sum(on) == self.build[j])
        by_kind = {t: [] for t in range(len(rows))}
        for (t, _j, _v), y in self.count.items():
            by_kind[t].append(y)
        for t, n in enumerate(size):
            model.add(sum(by_kind[t]) + self.missed[t] == n)
        self.model = model
        self.gains = gains

    @staticmethod
    def applies(data: CoverData) -> bool:
        """Tell whether flexibility levels never fall as the share grows (the model is exact)."""
        levels = data.flex_levels[1:]
        return data.flex_weight >= 0 and bool((np.diff(levels) >= 0).all())

    def terms(self, model: cp_model.CpModel) -> _Terms:
        """Return the expressions and variables of a copy of the model."""
        var = model.get_int_var_from_proto_index
        return _Terms(
            gripped=self.data.n_parts - sum(var(m.index) for m in self.missed),
            configurations=sum(var(b.index) for b in self.build),
            utility=sum(g * var(y.index) for y, g in self.gains),
            build=[var(b.index) for b in self.build],
            counts={key: var(y.index) for key, y in self.count.items()},
        )

    def hint(self, model: cp_model.CpModel, assignment) -> None:
        """Hint a copy with an assignment that uses only this model's sequences."""
        if assignment is None:
            return
        picked = assignment[assignment >= 0]
        if not np.isin(self.data.candidates[picked, 2], self.sequences).all():
            return
        col = np.searchsorted(self.sequences, self.data.candidates[picked, 2])
        var = model.get_int_var_from_proto_index
        served = np.bincount(col, minlength=len(self.sequences))
        level = self.level_of[served]
        tally = {}
        for p, j in zip(self.data.candidates[picked, 0].tolist(), col.tolist(), strict=True):
            key = (int(self.kind[p]), j, int(level[j]))
            tally[key] = tally.get(key, 0) + 1
        for key, y in self.count.items():
            model.add_hint(var(y.index), tally.get(key, 0))
        for j, b in enumerate(self.build):
            model.add_hint(var(b.index), bool(served[j]))
        missed = np.bincount(self.kind[assignment < 0], minlength=len(self.members))
        for t, m in enumerate(self.missed):
            model.add_hint(var(m.index), int(missed[t]))

    def solve(self, run, name, constrain, sense, hint, budget, workers=None):
        """Solve a copy of the model with what ``constrain(model, terms)`` adds.

        ``constrain`` adds the solve's constraints and returns its objective.

        Returns
        -------
        (status, assignment, objective value, bound)
            The assignment is None when none was found in time.
        """
        with run._lock:
            model = self.model.clone()
        terms = self.terms(model)
        objective = constrain(model, terms)
        if sense == "max":
            model.maximize(objective)
        else:
            model.minimize(objective)
        self.hint(model, hint)
        solver = run.solver(budget, workers)
        solver.parameters.cp_model_presolve = False  # see the class docstring
        code = solve_stoppably(solver, model, run.stop)
        status = _STATUS.get(code, "UNKNOWN")
        if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            return status, None, None, None
        value, bound = solver.objective_value, solver.best_objective_bound
        if run.progress and name is not None:
            with run._lock:
                run.progress(name, value, bound)
        return status, self.read(solver, terms.counts), value, bound

    def read(self, solver: cp_model.CpSolver, counts: dict) -> np.ndarray:
        """Return a solution's assignment: each type's parts, in order, to its counts."""
        assignment = np.full(self.data.n_parts, -1, dtype=np.int64)
        taken = [0] * len(self.members)
        for (t, j, _v), y in sorted(counts.items()):
            n = solver.value(y)
            parts = self.members[t][taken[t] : taken[t] + n]
            assignment[parts] = self.rep[parts, j]
            taken[t] += n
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
        self.build_seconds = 0.0
        self.main_status = "UNKNOWN"
        self._lock = threading.Lock()
        rng = np.random.default_rng(settings.seed)
        self.tie = rng.integers(0, TIE_RANGE, size=len(data.candidates))
        if data.preference is not None:
            self.tie = self.tie + TIE_RANGE * data.preference

    @property
    def stopped(self) -> bool:
        """True once a stop was requested (Ctrl-C)."""
        return self.stop is not None and self.stop.requested

    def remaining(self) -> float:
        return self.settings.time_limit - (time.perf_counter() - self.start)

    def model(self, sequences=None) -> CoverModel:
        t = time.perf_counter()
        cm = build_cover_model(self.data, self.oracle.failed, sequences)
        with self._lock:
            self.build_seconds += time.perf_counter() - t
        return cm

    def solver(self, budget: float, workers: int | None = None) -> cp_model.CpSolver:
        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = max(0.05, budget)
        solver.parameters.num_workers = workers or self.settings.workers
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

    def verified(self, name, make, objective, sense, hint, budget=None, workers=None, report=True):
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
        workers : int, optional
            CP-SAT workers (default: the settings').
        report : bool
            Tell ``progress`` about the verified solution.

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
            solver = self.solver(budget, workers)
            code = solve_stoppably(solver, cm.model, self.stop)
            iterations += 1
            status = _STATUS.get(code, "UNKNOWN")
            if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
                return status, best_ok, value, bound, iterations
            assignment = _read(solver, cm, self.data)
            value = solver.objective_value
            bound = solver.best_objective_bound
            picked = assignment[assignment >= 0]
            bad = picked[:0]
            if (self.oracle.known[picked] == 0).any():
                seqs = np.unique(self.data.candidates[picked, 2])
                # Ask about everything the chosen sequences could serve, so the next solve
                # knows their true reach.
                around = np.flatnonzero(np.isin(self.data.candidates[:, 2], seqs))
                self.oracle.check(np.concatenate([picked, around]))
                bad = picked[self.oracle.known[picked] < 0]
                # A part whose pick failed gets all its candidates checked: one batch of
                # cheap collision queries saves the CP-SAT re-solves of finding them one
                # by one.
                failing_parts = np.unique(self.data.candidates[bad, 0])
                if failing_parts.size:
                    self.oracle.check(
                        np.flatnonzero(np.isin(self.data.candidates[:, 0], failing_parts))
                    )
            if bad.size == 0:
                if self.progress and report:
                    with self._lock:
                        self.progress(name, value, bound)
                return status, assignment, value, bound, iterations
            hint = assignment.copy()
            hint[np.isin(hint, bad)] = -1

    def verify_undominated(self):
        """Check the representatives of the undominated sequences until they all pass.

        The sequences that would be undominated if every representative passed are
        checked first; then, with what the oracle said, the undominated ones are found
        again (only passed representatives dominate, unchecked ones are judged by what
        they could turn out to be) and the new ones checked, until every representative
        of every undominated sequence has passed. The other sequences need no checks: a
        passed one beats each. A part none of them grips then had all its candidates
        checked and failed. Returns the sequences, or None when a stop or the time limit
        cut it short.
        """
        known = self.oracle.known
        keep = undominated_sequences(self.data, self.oracle.failed, self.tie)
        judged = False  # keep was found from the verdicts, not as if all passed
        while True:
            reps = representatives(self.data, self.oracle.failed)
            todo = reps[np.isin(self.data.candidates[reps, 2], keep) & (known[reps] == 0)]
            if todo.size == 0 and judged:
                return keep
            if todo.size:
                if self.stopped or self.remaining() <= 0:
                    return None
                self.oracle.check(todo)
            keep = undominated_sequences(self.data, (), self.tie, known=known)
            judged = True

    def verify_representatives(self) -> bool:
        """Check every (part, sequence) representative until all that remain pass.

        Each round asks the oracle about all unchecked representatives at once; where one
        fails, the next best of its pair comes in for the next round. Returns True when
        every representative passes, False when a stop or the time limit cut it short.
        """
        while True:
            reps = representatives(self.data, self.oracle.failed)
            todo = reps[self.oracle.known[reps] == 0]
            if todo.size == 0:
                return True
            if self.stopped or self.remaining() <= 0:
                return False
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
    """Order configurations for the least changeover cost (exact for up to 10, else greedy).

    The cost is ``data.changeover`` where given (setup time), else the module changes.
    Returns the order and the module changes along it.
    """
    cost = data.changeover or module_changes
    path, _, _ = best_order(seqs, lambda a, b: cost(data.sequences[a], data.sequences[b]))
    changes = sum(
        module_changes(data.sequences[a], data.sequences[b])
        for a, b in zip(path, path[1:], strict=False)
    )
    return path, changes


def solve_cover(
    data: CoverData, oracle, settings: CoverSettings | None = None, progress=None, stop=None
):
    """Find the verified lexicographically best cover of a part family.

    Parameters
    ----------
    data : CoverData
    oracle : callable
        ``oracle(candidates: (n,) int) -> (n,) bool``, True where the candidate's motion is
        collision-free. Asked about the representatives (:func:`representatives`) of the
        undominated sequences (:func:`undominated_sequences`), the next best where one
        fails; may be called from more than one thread, one call at a time.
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
    # Every candidate that can take part in an optimum is checked before the first solve:
    # the solves then meet no unverified candidate, and the dominated sequences can go.
    # Cut short (stop, time limit), the lazy checks of each solve take over, over all.
    keep = run.verify_undominated()
    if keep is not None:
        reps = representatives(data, cache.failed)
        among = reps[np.isin(data.candidates[reps, 2], keep)]
        greedy = greedy_cover(data, cache, settings.max_configs, among=among)
    else:
        greedy = greedy_cover(data, cache, settings.max_configs)
    status_all = "OPTIMAL"

    def stage(name, objective, sense, hint, fixes=(), sequences=None):
        nonlocal status_all
        t = time.perf_counter()

        def make():
            cm = run.model(sequences)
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
    a1, g_star, _ = stage("gripped", lambda cm: cm.gripped, "max", greedy, sequences=keep)
    g_proven = stages[-1]["status"] == "OPTIMAL"
    best = a1 if a1 is not None else greedy
    g_star = int(round(g_star)) if a1 is not None else int((greedy >= 0).sum())
    # Stage 2: with the fewest configurations.
    a2, k_star, _ = stage(
        "configurations",
        lambda cm: cm.configurations,
        "min",
        best,
        fixes=[lambda cm: cm.gripped == g_star],
        sequences=keep,
    )
    # Stage 3 may leave out the dominated sequences only once K* is proven the fewest
    # (a plan building a dominated sequence and its dominator would need one more).
    keep_3 = keep if stages[-1]["status"] == "OPTIMAL" else None
    if a2 is not None:
        best = a2
    k_star = _count_configs(data, best)
    # Stage 3: with the highest total utility; among equals, the fewest modules to mount,
    # then a seeded tie-break, so that the optimum is unique and any worker count finds it.
    tie_scale = int(run.tie.max(initial=0)) * data.n_parts + 1
    lengths = np.array([len(q) + 2 for q in data.sequences], dtype=np.int64)
    tie_range = (int(lengths.max(initial=2)) * max(1, k_star) + 1) * tie_scale

    def modules(cm):
        return sum(int(lengths[s]) * var for s, var in cm.build.items())

    def tie(cm):
        return sum(int(run.tie[c]) * var for c, var in cm.pick.items())

    def lexicographic(cm):
        return cm.utility * tie_range - modules(cm) * tie_scale - tie(cm)

    front = None
    if keep is not None and _Front.applies(data):
        t = time.perf_counter()
        front = _Front(data, cache.failed, keep)
        run.build_seconds += time.perf_counter() - t
    phased = None
    # In phases where alike parts make the counting model small (it is then the faster:
    # 200 parts of the spectrum and its variants, 34 types, 1 s against 3 to 5 s); parts
    # all unlike, the per-part composite (a random 40-part instance: 8 s against 48 s).
    if front is not None and keep_3 is not None and 2 * len(front.members) <= data.n_parts:
        phased = _utility_in_phases(run, data, front, best, g_star, k_star, lengths, modules, tie)
    if phased is not None:
        best, u_bound, record = phased
        stages.append(record)
        if record["status"] != "OPTIMAL":
            status_all = "FEASIBLE"
    else:
        # The utility stage is the long solve: every candidate that can take part is
        # asked about first, so the solution it ends with is verified even when the time
        # limit stops it (a second, repairing solve may not fit).
        if keep_3 is None:
            run.verify_representatives()
        a3, _, u_bound = stage(
            "utility",
            lexicographic,
            "max",
            best,
            fixes=[lambda cm: cm.gripped == g_star, lambda cm: cm.configurations == k_star],
            sequences=keep_3,
        )
        if a3 is not None:
            best = a3
        if u_bound is not None:
            # The bound is on utility * tie_range minus terms in [0, tie_range).
            u_bound = float(np.ceil(u_bound / tie_range - 1e-9))
    u_value = _utility(data, best)
    utility_record = stages[-1]
    if utility_record["objective"] is not None:
        # Report the utility stage in utility units, not its lexicographic composite.
        utility_record["objective"] = u_value / UTILITY_SCALE
    u_bound = max(u_value, u_bound if u_bound is not None else u_value)
    if utility_record["bound"] is not None:
        utility_record["bound"] = u_bound / UTILITY_SCALE
    order, changes = _order(data, sorted(set(data.candidates[best[best >= 0], 2].tolist())))
    if run.stopped:
        status_all = "FEASIBLE" if (best >= 0).any() or status_all != "NO_SOLUTION" else status_all
    run.main_status = status_all
    pareto = []
    if settings.pareto and not run.stopped:
        # The points compare values only, which a dominated sequence never improves when
        # flexibility levels do not fall with the share (see undominated_sequences).
        pareto = _pareto(run, data, best, k_star, g_star, g_proven, front)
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
        cuts=int(cache.failed.size),
        build_seconds=run.build_seconds,
        solve_seconds=time.perf_counter() - start,
        stopped=run.stopped,
    )


def _utility_in_phases(run, data, front, hint, g_star, k_star, lengths, modules, tie):
    """Solve stage 3 as three solves with the optimum of its lexicographic composite.

    The most utility U* and then the fewest modules M* with it are values, found on the
    counting model (:class:`_Front`); the seeded tie-break tells candidates apart, so the
    last solve, the smallest tie-break with utility >= U* and modules <= M*, is on the
    per-part model. Three small proofs in place of one whose objective spans 13 digits
    (200 parts: about 1 s against 3 to 5 s).

    Returns
    -------
    (assignment, utility bound, stage record) or None
        None when the first solve found nothing in time (the caller solves the composite).
    """
    t = time.perf_counter()

    def fixed(model, x):
        model.add(x.gripped == g_star)
        model.add(x.configurations == k_star)

    def most_utility(model, x):
        fixed(model, x)
        return x.utility

    status_u, a_u, _, bound = front.solve(
        run, "utility", most_utility, "max", hint, run.remaining()
    )
    if a_u is None:
        return None
    u_star = _utility(data, a_u)

    def fewest_modules(model, x):
        fixed(model, x)
        model.add(x.utility >= u_star)
        return sum(
            int(lengths[s]) * b for s, b in zip(front.sequences.tolist(), x.build, strict=True)
        )

    status_m, a_m, _, _ = front.solve(run, None, fewest_modules, "min", a_u, run.remaining())
    a_m = a_u if a_m is None else a_m
    m_star = int(lengths[np.unique(data.candidates[a_m[a_m >= 0], 2])].sum())

    def make():
        cm = run.model(front.sequences)
        cm.model.add(cm.gripped == g_star)
        cm.model.add(cm.configurations == k_star)
        cm.model.add(cm.utility >= u_star)
        cm.model.add(modules(cm) <= m_star)
        return cm

    status_t, a_t, _, _, iterations = run.verified(
        "utility", make, lambda cm: -tie(cm), "max", a_m, report=False
    )
    assignment = a_m if a_t is None else a_t
    proven = status_u == status_m == status_t == "OPTIMAL"
    u_bound = None if bound is None else float(np.floor(bound + 1e-9))
    record = run.record(
        "utility", "OPTIMAL" if proven else "FEASIBLE", u_star, u_bound, 2 + iterations, t
    )
    return assignment, u_bound, record


def _count_configs(data, assignment) -> int:
    return len(set(data.candidates[assignment[assignment >= 0], 2].tolist()))


def _utility(data: CoverData, assignment) -> int:
    picked = assignment[assignment >= 0]
    total = int(data.utility[picked].sum())
    seqs, counts = np.unique(data.candidates[picked, 2], return_counts=True)
    return total + int(data.flex_values[counts].sum())


def _pareto(run: _Stages, data: CoverData, best, k_star, g_star, g_proven, front) -> list:
    """Best gripped count and utility with at most k configurations, k = 1, 2, ...

    The point k = K* is the plan itself. Each other point is a solve of its own, proven
    optimal or reported with its status, in at most a tenth of the time limit (at least
    2 s). Of the plans with the best gripped count and utility it reports the one with the
    fewest configurations (``used``), so that every value of a proven point is unique.
    A point k > K* grips the plan's parts and has at least its utility (the plan is one of
    its solutions); solved serially, a point also starts from the one before and has at
    least its value; solved in parallel (``CoverSettings.pareto_parallel``), the workers
    are shared among the points. A point never reports less than the one before.

    Parameters
    ----------
    g_proven : bool
        Stage 1 proved ``g_star`` the most parts that can be gripped.
    front : _Front or None
        The points' model over verified, undominated sequences (None: the points are
        solved on the per-part model over all sequences, with the oracle's checks).
    """
    settings = run.settings
    upper = min(len(data.sequences), k_star + settings.pareto_extra)
    if settings.max_configs is not None:
        upper = min(upper, settings.max_configs)
    weight = int(data.utility.max(initial=0) + data.flex_values.max(initial=0)) * data.n_parts + 1
    per_point = max(2.0, settings.time_limit / 10)
    todo = [k for k in range(1, upper + 1) if k != k_star]
    parallel = settings.pareto_parallel
    if parallel is None:
        parallel = settings.workers >= 2 and len(todo) >= 2
    threads = max(1, min(len(todo), settings.workers)) if parallel else 1

    def restrict(model, gripped, configurations, utility, k, previous):
        model.add(configurations <= k)
        if k > k_star:
            # The plan grips g* with K* <= k configurations: so does the optimum.
            model.add(gripped == g_star if g_proven else gripped >= g_star)
        if previous is not None:
            # A plan with fewer configurations is a solution: the optimum is no worse.
            g, u = _score(data, previous)
            model.add(gripped * weight + utility >= g * weight + u)

    def goal(gripped, configurations, utility, k):
        # Gripped parts, then utility, then the fewest configurations.
        return (gripped * weight + utility) * (k + 1) - configurations

    def solve(k, previous, workers):
        if run.remaining() <= 0 or run.stopped:
            return "NOT_SOLVED", None
        budget = min(per_point, run.remaining())
        if front is not None:

            def constrain(model, x):
                restrict(model, x.gripped, x.configurations, x.utility, k, previous)
                return goal(x.gripped, x.configurations, x.utility, k)

            status, assignment, *_ = front.solve(
                run, f"pareto_{k}", constrain, "max", previous, budget, workers
            )
            return status, assignment

        def make():
            cm = run.model()
            restrict(cm.model, cm.gripped, cm.configurations, cm.utility, k, previous)
            return cm

        status, assignment, *_ = run.verified(
            f"pareto_{k}",
            make,
            lambda cm: goal(cm.gripped, cm.configurations, cm.utility, k),
            "max",
            previous,
            budget=budget,
            workers=workers,
        )
        return status, assignment

    solved = {}
    if threads > 1:
        from concurrent.futures import ThreadPoolExecutor

        each = max(1, settings.workers // threads)
        with ThreadPoolExecutor(threads) as pool:
            futures = {k: pool.submit(solve, k, best if k > k_star else None, each) for k in todo}
            solved = {k: f.result() for k, f in futures.items()}
    else:
        previous = None
        for k in range(1, upper + 1):
            if k == k_star:
                previous = best
                continue
            solved[k] = solve(k, previous, None)
            if solved[k][1] is not None:
                previous = solved[k][1]

    points = []
    previous = None  # the assignment of the point k - 1
    for k in range(1, upper + 1):
        status, assignment = (run.main_status, best) if k == k_star else solved[k]
        if status == "NOT_SOLVED":
            points.append({"configurations": k, "status": status})
            continue
        if previous is not None and (
            assignment is None or _score(data, assignment) < _score(data, previous)
        ):
            assignment = previous
        if assignment is None:
            points.append({"configurations": k, "status": status})
            continue
        points.append(
            {
                "configurations": k,
                "used": _count_configs(data, assignment),
                "gripped": int((assignment >= 0).sum()),
                "utility": _utility(data, assignment) / UTILITY_SCALE,
                "status": status,
            }
        )
        previous = assignment
    return points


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
