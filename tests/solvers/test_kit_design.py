"""The design model against brute force on small synthetic instances.

Every count vector is tried and every assignment of every part to one of its passing
candidates (or to none) whose sequence the counts allow: the best by (gripped, fewest
configurations, least cost, utility, smallest counts) must be what the staged solves find.
"""

import itertools

import numpy as np
import pytest

from fingerplan.model.utility import flexibility_levels, level
from fingerplan.solvers.kit_design import DesignData, DesignSettings, DesignSolver, SpanCut


def _instance(seed: int, n_parts=3, n_seq=6):
    rng = np.random.default_rng(seed)
    low = np.array([0, 0, 0])
    high = np.array([2, 1, 1])
    size = np.array([1, 2, 1])  # the second group is a mirror pair
    need = rng.integers(0, high + 1, size=(n_seq, 3))
    need[0] = 0  # the empty sequence
    length = (need * size).sum(axis=1)
    m_max = int(size @ high)
    levels = np.array(
        [[int(level(k + 2, 2.0, 2.0 + m)) for m in range(m_max + 1)] for k in range(m_max + 1)]
    )
    rows, utility = [], []
    for p in range(n_parts):
        for s in rng.choice(n_seq, size=3, replace=False):
            for g in range(2):
                rows.append((p, g, int(s)))
                utility.append(int(rng.integers(10, 60)))
    data = DesignData(
        n_parts=n_parts,
        low=low,
        high=high,
        price=np.array([3, 5, 4]),
        size=size,
        need=need,
        length=length,
        dx=rng.integers(0, 2, size=n_seq),
        dx_values=np.array([-12.5, 0.0]),
        candidates=np.array(rows),
        utility=np.array(utility),
        module_weight=7,
        module_levels=levels,
        flex_weight=3,
        flex_levels=flexibility_levels(n_parts),
    )
    fails = set(rng.choice(len(rows), size=len(rows) // 4, replace=False).tolist())
    return data, fails


def _oracle(fails):
    return lambda idx: np.array([c not in fails for c in idx])


def _designs(data):
    ranges = (range(lo, hi + 1) for lo, hi in zip(data.low, data.high, strict=True))
    return (np.array(c) for c in itertools.product(*ranges))


def _brute(data: DesignData, fails: set, forbidden_in=None):
    best = None
    options = {p: [None] for p in range(data.n_parts)}
    for c, (p, _, _) in enumerate(data.candidates.tolist()):
        if c not in fails:
            options[p].append(c)
    for counts in _designs(data):
        held = data.holds(counts)
        span = data.span(counts)
        banned = forbidden_in(span) if forbidden_in else set()
        for pick in itertools.product(*options.values()):
            ok = all(
                c is None
                or (
                    held[data.candidates[c, 2]]
                    and (int(data.candidates[c, 0]), int(data.candidates[c, 1])) not in banned
                )
                for c in pick
            )
            if not ok:
                continue
            assignment = np.array([-1 if c is None else c for c in pick])
            v = data.value(counts, assignment)
            key = (v["gripped"], -v["configurations"], -v["cost"], v["utility"], -v["tie_break"])
            if best is None or key > best[0]:
                best = (key, v)
    return best[1]


@pytest.mark.parametrize("seed", range(6))
def test_the_stages_find_the_brute_force_optimum(seed):
    data, fails = _instance(seed)
    solver = DesignSolver(data, _oracle(fails), DesignSettings(time_limit=30, workers=1))
    solution = solver.solve()
    assert solution.status == "OPTIMAL"
    expected = _brute(data, fails)
    assert {k: solution.values[k] for k in expected} == expected
    # The answer passed the oracle.
    assert not set(solution.assignment[solution.assignment >= 0].tolist()) & fails


@pytest.mark.parametrize("seed", range(3))
def test_a_span_cut_forbids_grasps_only_in_its_span(seed):
    data, fails = _instance(seed + 10)
    # Designs whose sequences span both pad offsets lack grasp 0 of every part.
    cut = SpanCut(0, 1, frozenset((p, 0) for p in range(data.n_parts)))
    solver = DesignSolver(data, _oracle(fails), DesignSettings(time_limit=30, workers=1))
    solver.add_span_cut(cut)
    solution = solver.solve()
    expected = _brute(data, fails, lambda span: cut.forbidden if span == (0, 1) else set())
    assert solution.status == "OPTIMAL"
    assert {k: solution.values[k] for k in expected} == expected


def test_weighted_objective_matches_brute_force():
    data, fails = _instance(3)
    weights = {"gripped": 1000, "configurations": 100, "cost": 10, "utility": 1}
    solver = DesignSolver(
        data,
        _oracle(fails),
        DesignSettings(time_limit=30, workers=1, weights=weights),
    )
    solution = solver.solve()
    assert solution.status == "OPTIMAL"

    def score(v):
        return (
            1000 * v["gripped"] - 100 * v["configurations"] - 10 * v["cost"] + v["utility"]
        )

    best = None
    options = {p: [None] for p in range(data.n_parts)}
    for c, (p, _, _) in enumerate(data.candidates.tolist()):
        if c not in fails:
            options[p].append(c)
    for counts in _designs(data):
        held = data.holds(counts)
        for pick in itertools.product(*options.values()):
            if all(c is None or held[data.candidates[c, 2]] for c in pick):
                v = data.value(counts, np.array([-1 if c is None else c for c in pick]))
                best = score(v) if best is None else max(best, score(v))
    assert score(solution.values) == best


def test_hitting_points_bound_the_configurations():
    from fingerplan.solvers.kit_design import hitting_points

    # Three parts on a line: the first two cannot share a point, the third meets either.
    intervals = [[(0.0, 1.0)], [(2.0, 3.0)], [(0.5, 2.5), (9.0, 9.5)]]
    points = sorted({hi for part in intervals for _, hi in part})
    assert hitting_points(intervals, points, least_for=3) == (3, 2)
    assert hitting_points(intervals, points, most=1) == (2, 1)
    assert hitting_points(intervals, points, least_for=1)[1] == 1
