"""The sequence model against the ground truth: enumeration + kinematics + check_chains."""

import dataclasses
import math

import numpy as np
import pytest
from ortools.sat.python import cp_model

from fingerplan.geometry.checks import RULES, TOL, check_chains
from fingerplan.geometry.kinematics import forward_kinematics
from fingerplan.model import (
    CatalogError,
    InputError,
    SequenceSet,
    count_sequences,
    enumerate_sequences,
    load_kit,
)
from fingerplan.solvers.sequence_model import (
    LENGTH_UNITS_PER_MM,
    SOLVER_PARAMETERS,
    build_sequence_model,
    lattice_units,
    projection_table,
)

_CHECKED = {}


def _checked(kit, gripper, max_length):
    """Enumerate, compute kinematics and check every rule, once per kit and gripper."""
    key = (id(kit), id(gripper), max_length)
    if key not in _CHECKED:
        seqs = enumerate_sequences(kit, max_length)
        chains = forward_kinematics(seqs)
        broken = check_chains(chains, gripper, all_rules=True).broken
        _CHECKED[key] = (kit, gripper, seqs, chains, broken)  # keeps the ids alive
    return _CHECKED[key][2:]


def _valid(kit, gripper, max_length=None, rules=RULES):
    """Sequences breaking none of the rules, by the enumeration path: {names: pad in mm}."""
    seqs, chains, broken = _checked(kit, gripper, max_length)
    mask = sum(1 << RULES.index(rule) for rule in rules)
    ok = np.flatnonzero((broken & mask) == 0)
    names = kit.names
    rows = seqs.modules[ok].tolist()
    lengths = seqs.lengths[ok].tolist()
    return {
        tuple(names[t] for t in row[:length]): chains.pad_center[i]
        for i, row, length in zip(ok, rows, lengths, strict=True)
    }


def _check(kit, gripper, sequence):
    """Rules one sequence breaks, by the float path."""
    chains = forward_kinematics(SequenceSet.from_configurations(kit, [sequence]))
    return check_chains(chains, gripper, all_rules=True).reasons(0), chains.pad_center[0]


class _Collect(cp_model.CpSolverSolutionCallback):
    def __init__(self, sm, extra=()):
        super().__init__()
        self.sm, self.extra, self.solutions = sm, extra, []

    def on_solution_callback(self):
        sm = self.sm
        pads = [
            tuple(self.value(p[k]) for p in (sm.pad_x, sm.pad_y, sm.pad_z)) for k in range(sm.slots)
        ]
        used = tuple(self.boolean_value(sm.used[k]) for k in range(sm.slots))
        extra = tuple(self.boolean_value(b) for b in self.extra)
        self.solutions.append((tuple(sm.decode(self)), tuple(pads), used, extra))


def _enumerate(sm, extra=()):
    """Every solution of a model without objective, one worker, search in position order."""
    modules = [sm.module[k, i] for k in range(sm.slots) for i in range(sm.length)]
    sm.model.add_decision_strategy(modules, cp_model.CHOOSE_FIRST, cp_model.SELECT_MIN_VALUE)
    solver = cp_model.CpSolver()
    p = solver.parameters
    p.enumerate_all_solutions = True
    p.num_workers = 1
    p.search_branching = cp_model.FIXED_SEARCH
    p.linearization_level = 0
    for key, value in SOLVER_PARAMETERS.items():
        setattr(p, key, value)
    collect = _Collect(sm, extra)
    status = solver.solve(sm.model, collect)
    assert status == cp_model.OPTIMAL  # the search space was exhausted
    return collect.solutions


def _solve(sm, seconds=20.0, **params):
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 2
    solver.parameters.random_seed = 1
    solver.parameters.max_time_in_seconds = seconds
    for key, value in {**SOLVER_PARAMETERS, **params}.items():
        setattr(solver.parameters, key, value)
    return solver, solver.solve(sm.model)


def _assert_enumeration_matches(
    kit, gripper, max_length=None, rules=RULES, family=None, restrict=None
):
    """Enumerate the model's solutions and compare them with the enumeration path.

    ``family`` (a predicate on sequences) and ``restrict`` (adds the same restriction to
    the model) narrow both sides to a family of sequences.
    """
    expected = _valid(kit, gripper, max_length, rules)
    sm = build_sequence_model(kit, gripper, all_used=True, max_length=max_length, rules=rules)
    if family is not None:
        expected = {s: pad for s, pad in expected.items() if family(s)}
        restrict(sm)
    solutions = _enumerate(sm)
    found = [s[0][0] for s in solutions]
    assert len(found) == len(set(found)), "a sequence came out twice"
    assert set(found) == set(expected)
    for sequences, pads, _, _ in solutions:
        expected_pad = expected[sequences[0]] * LENGTH_UNITS_PER_MM
        assert pads[0] == tuple(expected_pad.tolist())
    return len(found)


@pytest.mark.parametrize(
    "kit_name, gripper_fixture",
    [
        ("wbk-table2", "egl90"),
        ("wbk-table2", "egi80"),
        pytest.param("wbk-paper", "egl90", marks=pytest.mark.slow),
    ],
)
def test_enumerated_solutions_are_exactly_the_valid_sequences(kit_name, gripper_fixture, request):
    kit, gripper = load_kit(kit_name), request.getfixturevalue(gripper_fixture)
    count = _assert_enumeration_matches(kit, gripper)
    if kit_name == "wbk-paper":
        assert count == 127  # of 253,534: what check_chains and `fingerplan configs` give


@pytest.mark.slow
def test_enumeration_matches_on_a_kit_that_turns_back(data_dir, egl90):
    # Below base, self overlap and fingers touching all occur with this kit.
    kit = load_kit(data_dir / "wbk-double-angles.toml")
    seqs = enumerate_sequences(kit)
    broken = check_chains(forward_kinematics(seqs), egl90, all_rules=True).broken
    for rule in ("below_base", "self_overlap", "fingers_touch"):
        assert ((broken >> RULES.index(rule)) & 1).any()
    assert _assert_enumeration_matches(kit, egl90) == 745


@pytest.fixture(scope="module")
def turning_kit(data_dir):
    return load_kit(data_dir / "wbk-double-angles.toml")


@pytest.mark.parametrize("rule", [r for r in RULES if r != "self_overlap"])
def test_each_rule_alone_is_the_float_rule(rule, turning_kit, egl90):
    # Every sequence of up to 4 modules of a kit that turns back; most of the rules are
    # never the only one a sequence breaks, so each is checked on its own. The EGL 90 with
    # an 80 mm finger length, so that the finger length binds where the projection does not.
    gripper = dataclasses.replace(egl90, max_finger_length=80.0)
    seqs = enumerate_sequences(turning_kit, 4)
    broken = check_chains(forward_kinematics(seqs), gripper, all_rules=True).broken
    assert 40 <= ((broken >> RULES.index(rule)) & 1).sum() <= len(seqs) - 200
    _assert_enumeration_matches(turning_kit, gripper, max_length=4, rules=[rule])


@pytest.mark.slow
@pytest.mark.parametrize(
    "prefix",
    [("B_2", "C_3", "C_3", "C_2"), ("C_3", "B_1", "C_1", "C_1"), ("C_4", "B_1", "C_1")],
)
def test_self_overlap_alone_is_the_float_rule(prefix, turning_kit, egl90):
    # The four chains of this kit that overlap themselves have 9 modules and start so.
    def family(sequence):
        return len(sequence) == 9 and sequence[: len(prefix)] == prefix

    def restrict(sm):
        for i, name in enumerate(prefix):
            sm.model.add(sm.is_module[0, i, turning_kit.index(name)] == 1)
        sm.model.add(sm.n_modules[0] == 9)

    members = [s for s in _valid(turning_kit, egl90, rules=[]) if family(s)]
    overlapping = set(members) - set(_valid(turning_kit, egl90, rules=["self_overlap"]))
    assert len(overlapping) == 1
    count = _assert_enumeration_matches(
        turning_kit, egl90, rules=["self_overlap"], family=family, restrict=restrict
    )
    assert count == len(members) - 1


def test_shorter_positions_give_the_valid_short_sequences(paper_kit, egi80):
    _assert_enumeration_matches(paper_kit, egi80, max_length=3)


def test_model_is_built_unsolved(paper_kit, egl90):
    sm = build_sequence_model(paper_kit, egl90, slots=2)
    assert sm.length == paper_kit.max_modules == 9
    assert not sm.model.has_objective()
    assert sm.model.validate() == ""
    size = sm.size()
    assert size["variables"] > 0 and size["constraints"] > 0
    assert sm.lattice == 50  # every wbk number is a multiple of 0.5 mm
    assert set(sm.module) == {(k, i) for k in range(2) for i in range(9)}
    assert len(sm.is_module) == 2 * 9 * 7
    assert sm.base_box == (-1250, 1250, -1250, 1250, 0, 1500)


def _float_projection_ok(gripper, x, y, z):
    """check_chains' projection rule on pad centres in mm (arrays)."""
    lever = np.hypot(x, y)
    return ~(z > gripper.projection_limit(lever) + TOL)


def _table_projection_ok(table, w_max, x, y, z):
    row = np.minimum(np.maximum(z, 0), w_max + 1)
    return x * x + y * y <= np.asarray(table)[row]


@pytest.mark.parametrize("gripper_fixture", ["egl90", "egi80"])
def test_projection_table_is_the_float_rule_on_the_whole_lattice(gripper_fixture, request):
    # Exhaustive: every lattice point (0.5 mm) with |x|, |y| <= a + 1 mm and z from below 0
    # to above b. Outside that box both rules refuse (lever > a, or Z > b).
    gripper = request.getfixturevalue(gripper_fixture)
    lattice = 50
    table, w_max = projection_table(gripper, lattice)
    g = lattice / LENGTH_UNITS_PER_MM
    reach = int(gripper.projection_a / g) + 2
    x, y = np.meshgrid(np.arange(0, reach + 1), np.arange(0, reach + 1), indexing="ij")
    x, y = x.ravel(), y.ravel()
    checked = 0
    for z in range(-3, w_max + 3):
        zz = np.full_like(x, z)
        exact = _table_projection_ok(table, w_max, x, y, zz)
        floats = _float_projection_ok(gripper, x * g, y * g, zz * g)
        assert np.array_equal(exact, floats), z
        checked += x.size
    assert checked > 10**6


@pytest.mark.parametrize("gripper_fixture", ["egl90", "egi80"])
def test_projection_table_is_the_float_rule_at_0_01_mm(gripper_fixture, request):
    # On the finest lattice, test the points on both sides of the boundary circle x^2 + y^2
    # = T(z) for a sample of heights, where a disagreement would show.
    gripper = request.getfixturevalue(gripper_fixture)
    table, w_max = projection_table(gripper, 1)
    rng = np.random.default_rng(5)
    for z in [0, 1, w_max - 1, w_max, *rng.integers(0, w_max, 40).tolist()]:
        radius = math.isqrt(table[z])
        x = np.arange(0, radius + 1)
        y_in = np.array([math.isqrt(table[z] - int(v) ** 2) for v in x])
        for y in (y_in, y_in + 1):
            zz = np.full_like(x, z)
            exact = _table_projection_ok(table, w_max, x, y, zz)
            floats = _float_projection_ok(gripper, x / 100, y / 100, zz / 100)
            assert np.array_equal(exact, floats), z


def test_projection_table_proof_by_hand(egl90):
    # At z = 0 the lever may reach a = 107 mm = 214 lattice steps: T(0) = 214^2.
    table, w_max = projection_table(egl90, 50)
    assert table[0] == 214**2
    assert w_max == 312 and table[w_max] == 0 and table[w_max + 1] == -1
    # Z = 136 mm (w = 272): R = 107 (1 - (136/156)^2) = 25.68 mm = 51.36 steps, squared 2637.4.
    assert table[272] == math.floor((214 * (1 - (272 / 312) ** 2)) ** 2) == 2637


def test_add_forbid_removes_exactly_that_sequence(table2_kit, egi80):
    valid = set(_valid(table2_kit, egi80))
    target = sorted(valid, key=len)[-1]
    sm = build_sequence_model(table2_kit, egi80, all_used=True)
    sm.add_forbid(0, target)
    assert {s[0][0] for s in _enumerate(sm)} == valid - {target}


def test_add_forbid_only_when_enforced(table2_kit, egi80):
    valid = set(_valid(table2_kit, egi80))
    target = sorted(valid)[0]
    sm = build_sequence_model(table2_kit, egi80, all_used=True)
    switch = sm.model.new_bool_var("switch")
    sm.add_forbid(0, target, enforce=switch)
    solutions = _enumerate(sm, extra=[switch])
    assert {s[0][0] for s in solutions if s[3][0]} == valid - {target}
    assert {s[0][0] for s in solutions if not s[3][0]} == valid


def test_sequence_literal_pins_the_slot(table2_kit, egl90):
    valid = set(_valid(table2_kit, egl90))
    sequence = sorted(valid, key=len)[-1]
    sm = build_sequence_model(table2_kit, egl90, all_used=True)
    sm.model.add_bool_and(sm.sequence_literal(0, sequence))
    solver, status = _solve(sm)
    assert status == cp_model.OPTIMAL
    assert sm.decode(solver) == [sequence]
    # An invalid sequence: no solution. The empty sequence: one literal, ~present[0].
    sm = build_sequence_model(table2_kit, egl90, all_used=True)
    sm.model.add_bool_and(sm.sequence_literal(0, ("C_1", "B_2")))
    assert _solve(sm)[1] == cp_model.INFEASIBLE
    assert len(sm.sequence_literal(0, ())) == 1


def test_sequence_literal_of_a_sequence_the_slot_cannot_hold(table2_kit, egl90):
    sm = build_sequence_model(table2_kit, egl90, all_used=True)
    too_many = sm.sequence_literal(0, ("C_1", "C_1"))
    assert len(too_many) == 1
    sm.add_forbid(0, ("C_1", "C_1"))  # a no-op
    sm.model.add_bool_or(too_many)
    assert _solve(sm)[1] == cp_model.INFEASIBLE
    with pytest.raises(CatalogError, match="unknown module"):
        sm.sequence_literal(0, ("X_9",))


def test_holds_literal_is_equivalent_to_the_conjunction(table2_kit, egi80):
    valid = set(_valid(table2_kit, egi80))
    target = sorted(valid)[-1]
    sm = build_sequence_model(table2_kit, egi80, all_used=True)
    holds = sm.holds(0, target)
    assert sm.holds(0, target) is holds
    solutions = _enumerate(sm, extra=[holds])
    assert [s[0][0] for s in solutions if s[3][0]] == [target]
    assert len(solutions) == len(valid)


def _fixed_to_hint(sm):
    return _solve(sm, fix_variables_to_their_hinted_value=True, num_workers=1)


@pytest.mark.slow
def test_hint_is_accepted(paper_kit, egl90):
    valid = _valid(paper_kit, egl90)
    first, second = sorted(valid, key=len)[-2:]
    sm = build_sequence_model(paper_kit, egl90, slots=2)
    other = sm.model.new_bool_var("other")
    sm.model.add_hint(other, True)
    sm.hint(0, first)
    sm.hint(1, first)
    sm.hint(0, second)  # replaces the first hint of slot 0
    assert sm.model.validate() == ""
    solver, status = _fixed_to_hint(sm)
    assert status in (cp_model.OPTIMAL, cp_model.FEASIBLE)
    assert sm.decode(solver) == [second, first]
    assert solver.boolean_value(other)


def test_hint_of_an_invalid_sequence_is_refused_when_fixed(paper_kit, egl90):
    sm = build_sequence_model(paper_kit, egl90)
    sm.hint(0, ("C_1", "B_1"))  # pad faces up
    assert _fixed_to_hint(sm)[1] == cp_model.INFEASIBLE
    with pytest.raises(CatalogError, match="cannot hold"):
        sm.hint(0, ("B_3", "B_3"))


@pytest.mark.slow
def test_unused_slots_are_empty_and_free_of_the_rules(table2_kit, egi80):
    valid = set(_valid(table2_kit, egi80))
    v = len(valid)
    sm = build_sequence_model(table2_kit, egi80, slots=2)
    solutions = _enumerate(sm)
    # Each slot: unused and empty, or used with a valid sequence.
    assert len(solutions) == (1 + v) ** 2
    for sequences, _, used, _ in solutions:
        for k in range(2):
            assert sequences[k] in valid if used[k] else sequences[k] == ()
    assert len({(s[0], s[2]) for s in solutions}) == len(solutions)


@pytest.mark.slow
def test_symmetry_breaking_orders_the_slots(table2_kit, egi80):
    valid = set(_valid(table2_kit, egi80))
    v = len(valid)
    sm = build_sequence_model(table2_kit, egi80, slots=2, symmetry_breaking=True)
    solutions = _enumerate(sm)
    # No slot used, one used (slot 0), or two different sequences in one order.
    assert len(solutions) == 1 + v + v * (v - 1) // 2
    for sequences, _, used, _ in solutions:
        assert used[0] >= used[1]
        if used[1]:
            codes = [
                [table2_kit.index(n) for n in s] + [99] * (sm.length - len(s)) for s in sequences
            ]
            assert codes[0] < codes[1]


def test_decode_without_a_solution_raises(table2_kit, egl90):
    sm = build_sequence_model(table2_kit, egl90, all_used=True)
    sm.model.add(sm.pad_z[0] >= 100_000)
    solver, status = _solve(sm)
    assert status == cp_model.INFEASIBLE
    with pytest.raises(ValueError, match="no solution"):
        sm.decode(solver)


def test_lengths_off_the_lattice_are_refused(paper_kit, egl90):
    module = paper_kit.modules[0]
    odd = dataclasses.replace(module, box=module.box + np.array([0, 0, 0, 0, 0, 0.005]))
    kit = dataclasses.replace(paper_kit, modules=(odd, *paper_kit.modules[1:]), _index=None)
    with pytest.raises(CatalogError, match="B_1 box.*not a multiple of 0.01 mm"):
        build_sequence_model(kit, egl90)
    gripper = dataclasses.replace(egl90, jaw_closed_x=13.004)
    with pytest.raises(CatalogError, match="jaw_closed_x"):
        build_sequence_model(paper_kit, gripper)
    # 0.01 mm is fine, and the pad lattice follows.
    fine = dataclasses.replace(module, output_position=module.output_position + [0, 0, 0.01])
    kit = dataclasses.replace(paper_kit, modules=(fine, *paper_kit.modules[1:]), _index=None)
    assert lattice_units(kit) == 1
    build_sequence_model(kit, egl90)


def test_bad_arguments(paper_kit, egl90):
    with pytest.raises(ValueError, match="unknown rules"):
        build_sequence_model(paper_kit, egl90, rules=["pad_normal", "elegance"])
    with pytest.raises(ValueError, match="slots"):
        build_sequence_model(paper_kit, egl90, slots=0)
    with pytest.raises(ValueError, match="max_length"):
        build_sequence_model(paper_kit, egl90, max_length=-1)


@pytest.fixture(scope="module")
def large_kit(data_dir):
    kit = load_kit(data_dir / "wbk-large.toml")
    assert kit.max_modules >= 12
    assert count_sequences(kit) > 10**8
    return kit


def test_large_kit_is_beyond_enumeration(large_kit):
    with pytest.raises(InputError, match="sequence model"):
        enumerate_sequences(large_kit)


@pytest.mark.slow
def test_large_kit_reaches_a_pad_window(large_kit, egl90):
    sm = build_sequence_model(large_kit, egl90, all_used=True)
    assert sm.length == large_kit.max_modules
    # A pad 60..70 mm outwards of the jaw and at least 25 mm to the side.
    sm.model.add(sm.pad_x[0] >= 60 * LENGTH_UNITS_PER_MM)
    sm.model.add(sm.pad_x[0] <= 70 * LENGTH_UNITS_PER_MM)
    sm.model.add(sm.abs_pad_y[0] >= 25 * LENGTH_UNITS_PER_MM)
    solver, status = _solve(sm, seconds=30)
    assert status in (cp_model.OPTIMAL, cp_model.FEASIBLE)
    (sequence,) = sm.decode(solver)
    reasons, pad = _check(large_kit, egl90, sequence)
    assert reasons == []
    assert np.array_equal(sm.pad_position(solver, 0), pad)
    assert 60 <= pad[0] <= 70 and abs(pad[1]) >= 25


@pytest.mark.slow
def test_large_kit_maximises_pad_x(large_kit, egl90):
    sm = build_sequence_model(large_kit, egl90, all_used=True)
    sm.model.maximize(sm.pad_x[0])
    sm.hint(0, ("B_1",))  # a valid start, as a greedy cover would give
    solver, status = _solve(sm, seconds=3)
    assert status in (cp_model.OPTIMAL, cp_model.FEASIBLE)
    (sequence,) = sm.decode(solver)
    reasons, pad = _check(large_kit, egl90, sequence)
    assert reasons == []
    assert pad[0] * LENGTH_UNITS_PER_MM == solver.objective_value
    # The projection limit bounds the lever by a = 107 mm.
    assert pad[0] <= egl90.projection_a
    assert solver.best_objective_bound <= egl90.projection_a * LENGTH_UNITS_PER_MM


@pytest.mark.slow
def test_maximum_pad_x_is_the_enumerated_one(paper_kit, egl90):
    valid = _valid(paper_kit, egl90)
    best = max(pad[0] for pad in valid.values())
    sm = build_sequence_model(paper_kit, egl90, all_used=True)
    sm.model.maximize(sm.pad_x[0])
    solver, status = _solve(sm)
    assert status == cp_model.OPTIMAL
    assert solver.objective_value == best * LENGTH_UNITS_PER_MM
    assert valid[sm.decode(solver)[0]][0] == best


def test_repaired_assignment_names_the_sequences_it_keeps():
    from fingerplan.solvers.cover_sequences import Demand, _repaired

    a, b = ("A",), ("B",)
    demands = [Demand(p, 0, 30.0, 10.0, 20.0, 15.0) for p in (0, 1)]
    # Part 0 was put on A and fails there but passes on B; part 1 passes on B.
    verdicts = {(0, 0, a): False, (0, 0, b): True, (1, 0, b): True}
    kept, assignment = _repaired({0: (0, 0), 1: (0, 1)}, [a, b], demands, verdicts)
    assert kept == [b] and assignment == {0: (0, 0), 1: (0, 0)}
    # A part with no passing grasp is dropped, and so is a sequence left without parts.
    verdicts[0, 0, b] = False
    kept, assignment = _repaired({0: (0, 0), 1: (0, 1)}, [a, b], demands, verdicts)
    assert kept == [b] and assignment == {1: (0, 0)}


def test_every_float_rule_has_its_constraints():
    from fingerplan.geometry.checks import RULE_TEXT
    from fingerplan.solvers.sequence_model import RULE_CONSTRAINTS, constraints

    assert list(RULE_CONSTRAINTS) == list(RULES) == list(RULE_TEXT)
    with pytest.raises(ValueError, match="register it there first"):
        constraints("no_such_rule")(lambda slot: None)
