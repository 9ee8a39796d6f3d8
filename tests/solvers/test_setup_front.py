"""The front of utility against setup time, against every plan of tiny instances."""

import itertools

import numpy as np
import pytest

from fingerplan.model.utility import level
from fingerplan.solvers.cover import CoverData, module_changes
from fingerplan.solvers.ordering import best_order
from fingerplan.solvers.setup_front import FrontSettings, setup_front


def _instance(rng, n_parts=4, n_seqs=5, density=0.55):
    sequences = tuple(tuple(rng.integers(0, 4, rng.integers(0, 4)).tolist()) for _ in range(n_seqs))
    rows = [(p, 0, s) for p in range(n_parts) for s in range(n_seqs) if rng.random() < density]
    cand = np.array(rows, dtype=np.int64).reshape(-1, 3)
    utility = rng.integers(1, 30, len(cand)) * 1000
    flex_levels = level(np.arange(n_parts + 1) / n_parts, 0, 1, higher_is_better=True)
    data = CoverData(n_parts, sequences, cand, utility, 3000, flex_levels)
    fails = rng.random(len(cand)) < 0.2
    # An asymmetric setup cost: taking modules off is quicker than mounting them.
    extra = rng.integers(1, 9, (n_seqs, n_seqs))

    def cost(a, b):
        return 3 * module_changes(sequences[a], sequences[b]) + int(extra[a, b]) * (a != b)

    return data, fails, cost


def _every_plan(data, fails, cost, most):
    """(setup, gripped, utility) of every assignment with at most ``most`` configurations."""
    options = [
        [-1]
        + [c for c in range(len(data.candidates)) if data.candidates[c, 0] == p and not fails[c]]
        for p in range(data.n_parts)
    ]
    for combo in itertools.product(*options):
        a = np.array(combo)
        picked = a[a >= 0]
        seqs = sorted(set(data.candidates[picked, 2].tolist()))
        if len(seqs) > most:
            continue
        counts = np.bincount(data.candidates[picked, 2], minlength=len(data.sequences))
        util = int(data.utility[picked].sum()) + int(data.flex_values[counts[counts > 0]].sum())
        _, setup, _ = best_order(seqs, cost)
        yield setup, len(picked), util


def _front(plans):
    """The best (gripped, utility) within each setup time, where it improves."""
    best = {}
    for setup, gripped, util in plans:
        best[setup] = max(best.get(setup, (-1, -1)), (gripped, util))
    front, top = [], None
    for setup in sorted(best):
        if top is None or best[setup] > top:
            top = best[setup]
            front.append((setup, *top))
    return front


@pytest.mark.parametrize("seed", range(10))
def test_front_matches_every_plan(seed):
    rng = np.random.default_rng(seed)
    data, fails, cost = _instance(rng)
    most = 3
    settings = FrontSettings(time_limit=30, max_configs=most, max_points=20, workers=2, seed=seed)
    result = setup_front(data, lambda idx: ~fails[idx], cost, settings)
    points = result.points
    assert result.complete
    expected = _front(_every_plan(data, fails, cost, most))
    got = [(p.setup, p.gripped, round(p.utility * 10_000)) for p in points]
    assert all(p.status == "OPTIMAL" for p in points)
    assert got == expected
    for p in points:
        # Each point is a verified plan with its setup time over its best order.
        picked = p.assignment[p.assignment >= 0]
        assert not fails[picked].any()
        assert set(p.sequences) == set(data.candidates[picked, 2].tolist())
        _, least, _ = best_order(list(p.sequences), cost)
        along = sum(cost(a, b) for a, b in zip(p.sequences, p.sequences[1:], strict=False))
        assert along == least == p.setup


def test_a_family_nothing_grips_has_an_empty_front():
    data = CoverData(2, ((0,),), np.zeros((0, 3), np.int64), np.zeros(0, np.int64), 1, [1, 1, 1])
    result = setup_front(data, lambda idx: np.ones(len(idx), bool), lambda a, b: 1)
    assert result.points == () and result.complete


def test_a_front_cut_short_says_so():
    rng = np.random.default_rng(3)
    data, fails, cost = _instance(rng)
    settings = FrontSettings(time_limit=30, max_configs=3, max_points=1)
    result = setup_front(data, lambda idx: ~fails[idx], cost, settings)
    assert len(result.points) == 1
    assert not result.complete or result.points[0].setup == 0
