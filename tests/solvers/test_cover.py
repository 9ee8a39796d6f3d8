import itertools

import numpy as np
import pytest

from fingerplan.model.utility import level
from fingerplan.solvers.cover import (
    UTILITY_SCALE,
    CoverData,
    CoverSettings,
    build_cover_model,
    check_cover,
    module_changes,
    representatives,
    solve_cover,
    undominated_sequences,
)
from fingerplan.stop import StopRequest


def _instance(rng, n_parts=5, n_seqs=5, n_grasps=2, density=0.5, values=30, flex_levels=None):
    sequences = tuple(tuple(rng.integers(0, 4, rng.integers(0, 4)).tolist()) for _ in range(n_seqs))
    rows = [
        (p, g, s)
        for p in range(n_parts)
        for g in range(n_grasps)
        for s in range(n_seqs)
        if rng.random() < density
    ]
    cand = np.array(rows, dtype=np.int64).reshape(-1, 3)
    utility = rng.integers(1, values, len(cand)) * 1000
    if flex_levels is None:
        flex_levels = level(np.arange(n_parts + 1) / n_parts, 0, 1, higher_is_better=True)
    data = CoverData(n_parts, sequences, cand, utility, 3000, flex_levels)
    fails = rng.random(len(cand)) < 0.25
    return data, fails


def _alike(rng, base, copies, **kwargs):
    """An instance whose parts come in ``copies`` alike copies of ``base`` parts each."""
    data, fails = _instance(rng, n_parts=base, **kwargs)
    cand = np.concatenate([data.candidates + [i * base, 0, 0] for i in range(copies)])
    n_parts = base * copies
    levels = level(np.arange(n_parts + 1) / n_parts, 0, 1, higher_is_better=True)
    utility = np.tile(data.utility, copies)
    alike = CoverData(n_parts, data.sequences, cand, utility, data.flex_weight, levels)
    return alike, np.tile(fails, copies)


def _with_worse_copies(data, fails, originals):
    """Add a copy of each original sequence with a module more, gripping its parts worse."""
    sequences, cand, utility, fail = (
        list(data.sequences),
        [data.candidates],
        [data.utility],
        [fails],
    )
    for q in originals:
        mine = data.candidates[:, 2] == q
        cand.append(data.candidates[mine] * [1, 1, 0] + [0, 0, len(sequences)])
        utility.append(data.utility[mine] - 500)
        fail.append(fails[mine])
        sequences.append((*data.sequences[q], 1))
    data = CoverData(
        data.n_parts,
        tuple(sequences),
        np.concatenate(cand),
        np.concatenate(utility),
        data.flex_weight,
        data.flex_levels,
    )
    return data, np.concatenate(fail)


def _assignments(data, fails):
    """Every assignment of representatives (one per part, or none) that passes the oracle."""
    reps = set(representatives(data, np.flatnonzero(fails)).tolist())
    options = [
        [-1] + [c for c in sorted(reps) if data.candidates[c, 0] == p] for p in range(data.n_parts)
    ]
    for combo in itertools.product(*options):
        yield np.array(combo, dtype=np.int64)


def _values(data, a):
    """(gripped, configurations, utility, modules) of an assignment."""
    picked = a[a >= 0]
    seqs = sorted(set(data.candidates[picked, 2].tolist()))
    counts = np.bincount(data.candidates[picked, 2], minlength=len(data.sequences))
    util = int(data.utility[picked].sum()) + int(data.flex_values[counts[counts > 0]].sum())
    modules = sum(len(data.sequences[s]) + 2 for s in seqs)
    return len(picked), len(seqs), util, modules


def _brute_plan(data, fails, seed):
    """The unique plan: lexicographic optimum with the seeded tie-break of stage 3."""
    tie = np.random.default_rng(seed).integers(0, 1000, size=len(data.candidates))
    best = None
    for a in _assignments(data, fails):
        gripped, configs, util, modules = _values(data, a)
        key = (gripped, -configs, util, -modules, -int(tie[a[a >= 0]].sum()))
        if best is None or key > best[0]:
            best = (key, a)
    return best[1]


def _brute_front(data, fails, upper):
    """Per k: the most parts, then utility, then the fewest configurations, with <= k."""
    front = {k: None for k in range(1, upper + 1)}
    for a in _assignments(data, fails):
        gripped, configs, util, _ = _values(data, a)
        for k in range(max(configs, 1), upper + 1):
            key = (gripped, util, -configs)
            if front[k] is None or key > front[k]:
                front[k] = key
    return {k: (g, u / UTILITY_SCALE, -c) for k, (g, u, c) in front.items()}


def _brute_force(data, fails):
    """Lexicographic optimum by enumerating every assignment."""
    options = [
        [-1]
        + [c for c in range(len(data.candidates)) if data.candidates[c, 0] == p and not fails[c]]
        for p in range(data.n_parts)
    ]
    best = None
    for combo in itertools.product(*options):
        a = np.array(combo)
        picked = a[a >= 0]
        seqs = sorted(set(data.candidates[picked, 2].tolist()))
        counts = np.bincount(data.candidates[picked, 2], minlength=len(data.sequences))
        util = int(data.utility[picked].sum()) + int(data.flex_values[counts[counts > 0]].sum())
        modules = sum(len(data.sequences[s]) + 2 for s in seqs)
        key = (len(picked), -len(seqs), util, -modules)
        if best is None or key > best:
            best = key
    return best


def _best_order(data, seqs):
    return min(
        (
            sum(
                module_changes(data.sequences[x], data.sequences[y])
                for x, y in zip(order, order[1:], strict=False)
            )
            for order in itertools.permutations(seqs)
        ),
        default=0,
    )


@pytest.mark.parametrize("seed", range(12))
def test_matches_brute_force_on_random_instances(seed):
    rng = np.random.default_rng(seed)
    data, fails = _instance(rng)
    calls = []

    def oracle(idx):
        calls.append(len(idx))
        return ~fails[idx]

    result = solve_cover(
        data, oracle, CoverSettings(time_limit=20, workers=2, seed=seed, pareto=False)
    )
    assert result.status in ("OPTIMAL", "EMPTY")
    expected = _brute_force(data, fails)
    modules = sum(len(data.sequences[s]) + 2 for s in result.sequences)
    got = (result.gripped, -result.configurations, round(result.utility * UTILITY_SCALE), -modules)
    assert got == expected
    # Setup order: the fewest module changes over every order of the chosen configurations.
    assert result.module_changes == _best_order(data, list(result.sequences))
    # The checker agrees, with and without the oracle, and nothing failing was used.
    assert check_cover(data, result, oracle=lambda idx: ~fails[idx]) == []
    assert result.oracle_calls == sum(calls) <= len(data.candidates)


def test_lazy_oracle_asks_only_about_proposals():
    rng = np.random.default_rng(3)
    data, fails = _instance(rng, n_parts=8, n_seqs=12, n_grasps=3, density=0.4)
    result = solve_cover(data, lambda idx: ~fails[idx], CoverSettings(time_limit=20, pareto=False))
    assert result.status == "OPTIMAL"
    assert result.oracle_calls < len(data.candidates)
    assert result.cuts <= int(fails.sum())


def test_pareto_front_is_monotone():
    rng = np.random.default_rng(8)
    data, fails = _instance(rng, n_parts=6, n_seqs=6, density=0.45)
    result = solve_cover(data, lambda idx: ~fails[idx], CoverSettings(time_limit=30))
    front = [p for p in result.pareto if "gripped" in p]
    assert front and front[0]["configurations"] == 1
    keys = [(p["gripped"], p["utility"]) for p in front]
    assert keys == sorted(keys)  # more configurations never make it worse
    at_k = next(p for p in front if p["configurations"] == result.configurations)
    assert at_k["gripped"] == result.gripped and at_k["utility"] >= result.utility - 1e-9


def test_empty_family():
    data = CoverData(3, (), np.zeros((0, 3), int), np.zeros(0, int), 3000, [1, 2, 4, 5])
    result = solve_cover(data, lambda idx: np.ones(len(idx), bool))
    assert result.status == "EMPTY" and result.gripped == 0 and (result.assignment == -1).all()


def test_everything_fails_the_oracle():
    rng = np.random.default_rng(1)
    data, _ = _instance(rng)
    result = solve_cover(data, lambda idx: np.zeros(len(idx), bool), CoverSettings(pareto=False))
    assert result.gripped == 0 and result.configurations == 0
    assert result.status == "OPTIMAL"


def test_model_is_inspectable_unsolved():
    rng = np.random.default_rng(2)
    data, _ = _instance(rng)
    cm = build_cover_model(data, excluded=[0, 1])
    assert 0 not in cm.pick and 2 in cm.pick
    assert cm.model.validate() == ""


def test_module_changes():
    assert module_changes((0, 1, 2), (0, 1, 2)) == 0
    assert module_changes((0, 1), (0, 2)) == 2 * 2  # remove 1, mount 2, on both fingers
    assert module_changes((), (3, 4)) == 4


def _front_values(result):
    return {p["configurations"]: (p["gripped"], p["utility"], p["used"]) for p in result.pareto}


@pytest.mark.parametrize("copies", [1, 2])
@pytest.mark.parametrize("seed", range(6))
def test_plan_and_front_match_brute_force(seed, copies):
    # With copies, parts come in alike pairs: the counting model solves the points and,
    # with half as many kinds as parts, the first two phases of stage 3.
    rng = np.random.default_rng(100 + seed)
    base = 6 // copies
    data, fails = _alike(rng, base, copies, n_seqs=5, n_grasps=2, density=0.5, values=3)
    result = solve_cover(data, lambda idx: ~fails[idx], CoverSettings(time_limit=30, seed=seed))
    if result.status == "EMPTY":
        return
    assert result.status == "OPTIMAL"
    if copies > 1 and result.gripped:
        assert result.stages[-1]["iterations"] == 3  # stage 3 in phases
    expected = _brute_plan(data, fails, seed)
    assert result.assignment.tolist() == expected.tolist()
    assert check_cover(data, result, oracle=lambda idx: ~fails[idx]) == []
    # Every point proven, and each the true optimum with at most k configurations.
    assert all(p["status"] == "OPTIMAL" for p in result.pareto)
    upper = max(p["configurations"] for p in result.pareto)
    assert _front_values(result) == _brute_front(data, fails, upper)


@pytest.mark.parametrize("seed", range(4))
def test_levels_that_fall_use_the_per_part_models(seed):
    # Flexibility that falls with the share: neither dominance for the points nor the
    # counting model applies; the per-part models must give the same optima.
    rng = np.random.default_rng(200 + seed)
    levels = np.array([1, 5, 2, 4, 1, 3, 1])
    data, fails = _instance(rng, n_parts=6, n_seqs=5, density=0.45, values=4, flex_levels=levels)
    result = solve_cover(data, lambda idx: ~fails[idx], CoverSettings(time_limit=30, seed=seed))
    assert result.status == "OPTIMAL"
    assert result.assignment.tolist() == _brute_plan(data, fails, seed).tolist()
    upper = max(p["configurations"] for p in result.pareto)
    assert _front_values(result) == _brute_front(data, fails, upper)
    assert all(p["status"] == "OPTIMAL" for p in result.pareto)


@pytest.mark.parametrize("copies", [1, 4])
def test_same_plan_and_front_for_any_workers_serial_or_parallel(copies):
    rng = np.random.default_rng(5)
    data, fails = _alike(rng, 16 // copies * 2, copies, n_seqs=8, density=0.35, values=3)
    results = []
    for workers in (1, 2):
        for parallel in (False, True):
            settings = CoverSettings(time_limit=60, workers=workers, pareto_parallel=parallel)
            result = solve_cover(data, lambda idx: ~fails[idx], settings)
            assert result.status == "OPTIMAL"
            assert all(p["status"] == "OPTIMAL" for p in result.pareto)
            assert check_cover(data, result, oracle=lambda idx: ~fails[idx]) == []
            results.append((result.assignment.tolist(), result.sequences, result.pareto))
    assert all(r == results[0] for r in results)
    keys = [(p["gripped"], p["utility"]) for p in results[0][2]]
    assert keys == sorted(keys)


@pytest.mark.parametrize("seed", range(6))
def test_dropped_sequences_are_beaten_by_a_kept_one(seed):
    rng = np.random.default_rng(300 + seed)
    data, fails = _instance(rng, n_parts=8, n_seqs=12, n_grasps=2, density=0.5, values=4)
    data, fails = _with_worse_copies(data, fails, [0])
    failed = np.flatnonzero(fails)
    tie = np.random.default_rng(seed).integers(0, 1000, size=len(data.candidates))
    keep = undominated_sequences(data, failed, tie)
    reps = representatives(data, failed)
    used = set(data.candidates[reps, 2].tolist())
    assert set(keep.tolist()) <= used
    assert len(data.sequences) - 1 not in keep
    # The plan over the kept sequences alone is the plan over all.
    result = solve_cover(data, lambda idx: ~fails[idx], CoverSettings(seed=seed, pareto=False))
    assert set(result.sequences) <= set(keep.tolist())


@pytest.mark.parametrize("asked", [1.0, 0.5])
@pytest.mark.parametrize("seed", range(8))
def test_no_optimum_needs_a_dropped_sequence(seed, asked):
    # Every assignment over every sequence, against those over the kept ones alone; the
    # sequences kept with only some verdicts known must do for whatever the rest are.
    rng = np.random.default_rng(400 + seed)
    data, fails = _instance(rng, n_parts=5, n_seqs=7, n_grasps=2, density=0.6, values=3)
    tie = np.random.default_rng(seed).integers(0, 1000, size=len(data.candidates))
    known = np.zeros(len(data.candidates), dtype=np.int8)
    told = rng.random(len(data.candidates)) < asked
    known[told] = np.where(fails[told], -1, 1)
    keep = set(undominated_sequences(data, (), tie, known=known).tolist())
    rows = []
    for a in _assignments(data, fails):
        gripped, configs, util, modules = _values(data, a)
        dropped = not set(data.candidates[a[a >= 0], 2].tolist()) <= keep
        rows.append((gripped, configs, util, (util, -modules, -int(tie[a[a >= 0]].sum())), dropped))
    assert any(r[4] for r in rows) or asked < 1
    kept = [r for r in rows if not r[4]]
    fewest = {}
    for g, k, *_ in rows:
        fewest[g] = min(fewest.get(g, k), k)
    for g, k, util, key, dropped in rows:
        if not dropped:
            continue
        # Values: as many parts, no more configurations, no less utility without it.
        assert any(g2 >= g and k2 <= k and u2 >= util for g2, k2, u2, _, _ in kept)
        # Stage 3 (the fewest configurations for its parts): strictly better without it.
        if k == fewest[g]:
            assert any(g2 == g and k2 == k and key2 > key for g2, k2, _, key2, _ in kept)


def test_an_unchecked_representative_is_judged_by_what_it_could_turn_out_to_be():
    # One part, two sequences of one module each. Sequence 0 has one candidate; sequence 1
    # two of the same utility, its representative (the first) losing the tie-break to
    # sequence 0's candidate, the second winning it.
    cand = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 1]])
    data = CoverData(1, ((1,), (2,)), cand, [1000, 1000, 1000], 3000, [1, 5])
    tie = np.array([500, 900, 100])

    def kept(verdicts):
        return undominated_sequences(data, (), tie, known=np.array(verdicts)).tolist()

    assert kept([1, 1, 0]) == [0]  # sequence 1's representative passed: it loses the tie
    assert kept([1, -1, 0]) == [0, 1]  # it failed: the next one wins the tie
    assert kept([1, 0, 0]) == [0, 1]  # not asked yet: it may fail
    assert kept([0, 1, 0]) == [0, 1]  # sequence 0 not asked: it proves nothing
    assert undominated_sequences(data, (), tie).tolist() == [0]  # every one taken to pass


def test_oracle_asked_about_undominated_representatives_only():
    rng = np.random.default_rng(11)
    data, fails = _instance(rng, n_parts=10, n_seqs=10, n_grasps=3, density=0.4, values=5)
    data, fails = _with_worse_copies(data, fails, range(10))
    fails[data.candidates[:, 0] == 0] = True  # part 0 collides everywhere
    asked = np.zeros(len(data.candidates), dtype=bool)

    def oracle(idx):
        assert not asked[idx].any()  # each candidate asked once
        asked[idx] = True
        return ~fails[idx]

    result = solve_cover(data, oracle, CoverSettings(time_limit=30))
    assert result.status == "OPTIMAL"
    reps = representatives(data, np.flatnonzero(fails))
    # What checking every representative would ask: each (part, sequence) pair's
    # candidates down to its first that passes.
    every = 0
    for p, q in {(int(p), int(q)) for p, _, q in data.candidates}:
        group = np.flatnonzero((data.candidates[:, 0] == p) & (data.candidates[:, 2] == q))
        group = group[np.lexsort((group, -data.utility[group]))]
        passing = np.flatnonzero(~fails[group])
        every += passing[0] + 1 if passing.size else group.size
    assert result.oracle_calls == asked.sum() < every
    assert set(np.flatnonzero(asked & ~fails).tolist()) <= set(reps.tolist())
    assert result.cuts == int((asked & fails).sum())
    # A part left ungripped had every candidate asked about (and each failed), so its
    # reason can say that every candidate collides.
    assert result.assignment[0] == -1
    for p in np.flatnonzero(result.assignment < 0):
        mine = data.candidates[:, 0] == p
        assert asked[mine].all() and fails[mine].all()


@pytest.mark.parametrize("when", ["oracle", "progress"])
def test_a_stop_returns_a_verified_plan(when):
    # A stop while the oracle is first asked (the checks are cut short: the lazy checks of
    # each solve take over) or after the first stage's solution.
    rng = np.random.default_rng(9)
    data, fails = _instance(rng, n_parts=8, n_seqs=8, density=0.5, values=4)
    stop = StopRequest()

    def oracle(idx):
        if when == "oracle":
            stop.request()
        return ~fails[idx]

    def progress(*_):
        if when == "progress":
            stop.request()

    result = solve_cover(data, oracle, CoverSettings(time_limit=30), progress=progress, stop=stop)
    assert result.stopped and result.status == "FEASIBLE" and result.pareto == []
    assert result.gripped > 0
    assert check_cover(data, result, oracle=lambda idx: ~fails[idx]) == []
