import time

import cvxpy as cp
import numpy as np
import pytest

from fingerplan.model import InputError
from fingerplan.solvers.contacts import ContactSet, pad_distribution, wrench_basis
from fingerplan.solvers.holding import (
    CONE_MODELS,
    DIRECTIONS,
    NORMAL_MODELS,
    HoldingCheck,
    build_holding_problem,
    check_forces,
    holding_check,
    load_wrenches,
)

G = 9.81


def _box_grasp(half_width=20.0, pad=10.0):
    corners = [(s * half_width, y, z) for s in (1, -1) for y in (-pad, pad) for z in (-pad, pad)]
    points = np.array(corners)
    normals = np.zeros_like(points)
    normals[:, 0] = -np.sign(points[:, 0])
    return points, normals


def _two_points():
    return np.array([[20.0, 0, 0], [-20.0, 0, 0]]), np.array([[-1.0, 0, 0], [1.0, 0, 0]])


def _random_grasp(seed, m):
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(m, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return 30.0 * direction, -direction, rng.uniform(0.3, 0.8, m)


def _random_pads(seed, per_pad):
    """Two opposite pads of random contacts (x = +-w), a random centre of mass."""
    rng = np.random.default_rng(seed)
    half = rng.uniform(5.0, 30.0)
    spots = rng.uniform(-12.0, 12.0, size=(2 * per_pad, 2))
    points = np.column_stack([np.repeat([half, -half], per_pad), spots])
    normals = np.zeros_like(points)
    normals[:, 0] = -np.sign(points[:, 0])
    com = rng.normal(scale=[2.0, 10.0, 10.0])
    return points, normals, rng.uniform(0.2, 0.6), com


def _direct_min_force(points, normals, mu, com, wrench, torsional_mu=None, cone="separate",
                      side=None):  # fmt: skip
    """min sum f_n s.t. G f = -w with exact cones: a plain cvxpy model, no parameters.

    With ``side``, the normal forces are those of two rigid pads along x, written out here:
    ``f_n = sigma_k + s_k (g_y y + g_z z)`` with ``s_0 = 1, s_1 = -1``.
    """
    contacts = ContactSet(points, normals, mu, com, torsional_mu)
    basis = wrench_basis(contacts, 1.0)
    f = cp.Variable((contacts.count, 4))
    constraints = [cp.sum([basis[i].T @ f[i] for i in range(contacts.count)]) == -wrench]
    if cone == "separate":
        constraints += [
            cp.norm(f[:, 1:3], axis=1) <= cp.multiply(contacts.mu, f[:, 0]),
            cp.abs(f[:, 3]) <= cp.multiply(contacts.torsional_mu, f[:, 0]),
        ]
    else:
        soft = contacts.torsional_mu > 0
        twist = np.where(soft, contacts.mu / np.where(soft, contacts.torsional_mu, 1.0), 0.0)
        scaled = cp.hstack([f[:, 1:3], cp.reshape(cp.multiply(twist, f[:, 3]), (-1, 1), "C")])
        constraints.append(cp.norm(scaled, axis=1) <= cp.multiply(contacts.mu, f[:, 0]))
        if not soft.all():
            constraints.append(f[~soft, 3] == 0)
    if side is not None:
        level, gradient = cp.Variable(2), cp.Variable(2)
        sign = np.where(np.asarray(side) == 0, 1.0, -1.0)
        pads = np.eye(2)[np.asarray(side)]
        constraints.append(f[:, 0] == pads @ level + cp.multiply(sign, points[:, 1:] @ gradient))
    constraints.append(f[:, 0] >= 0)
    problem = cp.Problem(cp.Minimize(cp.sum(f[:, 0])), constraints)
    problem.solve(solver=cp.CLARABEL)
    return problem.value if problem.status == cp.OPTIMAL else np.inf


@pytest.fixture(scope="module")
def check8():
    return HoldingCheck(8)


@pytest.mark.parametrize("normals", NORMAL_MODELS)
@pytest.mark.parametrize("cone", CONE_MODELS)
@pytest.mark.parametrize("torsion", [True, False])
def test_program_is_dpp(normals, cone, torsion):
    program = build_holding_problem(8, torsion, normals=normals, cone=cone)
    assert program.problem.is_dcp(dpp=True)
    assert program.problem.is_dpp()


def test_box_holds_with_the_hand_formula_force(check8):
    points, normals = _box_grasp()
    mass, mu, safety = 1.0, 0.3, 2.0
    result = check8.check(points, normals, mu, np.zeros(3), mass, 600.0, safety=safety)
    weight = safety * mass * G
    assert result.status == "optimal"
    assert result.holds and result.force_closure and result.reason == ""
    # Gravity across the jaw axis is held by friction: total normal force W / mu.
    for d in (2, 3, 4, 5):
        assert result.direction_forces[d] == pytest.approx(weight / mu, rel=1e-6)
    # Gravity along the jaw axis is held by one pad pressing: W.
    for d in (0, 1):
        assert result.direction_forces[d] == pytest.approx(weight, rel=1e-6)
    assert result.required_force == pytest.approx(weight / mu, rel=1e-6)
    # Each pad presses with W / (2 mu).
    per_pad = [result.contact_forces[points[:, 0] * s > 0, 0].sum() for s in (1, -1)]
    assert per_pad == pytest.approx([weight / (2 * mu)] * 2, rel=1e-5)
    # The forces themselves hold, checked without the solver.
    wrench = load_wrenches(mass, safety)[:, result.worst_direction]
    residual, violation = check_forces(
        points, normals, mu, np.zeros(3), result.contact_forces, wrench
    )
    assert residual < 1e-5 * weight
    assert violation < 1e-5 * weight
    # The closure margin: eight equal normal forces 1/8, no tangential force.
    assert result.closure_margin == pytest.approx(mu / 8, rel=1e-6)


def test_box_fails_when_the_gripper_is_too_weak(check8):
    points, normals = _box_grasp()
    needed = 2.0 * 1.0 * G / 0.3
    result = check8.check(points, normals, 0.3, np.zeros(3), 1.0, 0.99 * needed)
    assert not result.holds
    assert result.force_closure
    assert "needs" in result.reason
    assert check8.check(points, normals, 0.3, np.zeros(3), 1.0, 1.01 * needed).holds


def test_acceleration_adds_its_inertial_load(check8):
    points, normals = _box_grasp()
    still = check8.check(points, normals, 0.3, np.zeros(3), 1.0, 600.0)
    lifted = check8.check(points, normals, 0.3, np.zeros(3), 1.0, 600.0, acceleration=[0, 0, G])
    # Accelerating upwards at g doubles the load with gravity along -z and cancels +z.
    assert lifted.direction_forces[5] == pytest.approx(2 * still.direction_forces[5], rel=1e-6)
    assert lifted.direction_forces[4] == pytest.approx(0.0, abs=1e-6)


def test_two_points_without_torsion_are_not_force_closure(check8):
    points, normals = _two_points()
    result = check8.check(points, normals, 0.5, np.zeros(3), 0.1, 100.0)
    assert not result.force_closure
    assert not result.holds
    assert "5 of 6" in result.reason
    # Pure forces are still resisted: only the moment about the axis is missing.
    assert np.all(np.isfinite(result.direction_forces))


def test_two_points_with_torsion_are_force_closure_and_hold(check8):
    points, normals = _two_points()
    result = check8.check(points, normals, 0.5, np.zeros(3), 0.1, 100.0, torsional_mu=2.0)
    assert result.force_closure
    assert result.holds
    assert result.required_force == pytest.approx(2 * 0.1 * G / 0.5, rel=1e-6)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("cone", CONE_MODELS)
def test_free_normal_forces_match_a_direct_conic_model(seed, cone):
    points, normals, mu = _random_grasp(seed, 4 + seed)
    com = np.array([1.0, -1.0, 2.0])
    torsion = np.full(len(points), 1.5) if seed % 2 else None
    check = HoldingCheck(8, normals="free", cone=cone)
    result = check.check(points, normals, mu, com, 0.5, 1e4, torsional_mu=torsion)
    loads = load_wrenches(0.5, 2.0)
    for d in range(6):
        direct = _direct_min_force(points, normals, mu, com, loads[:, d], torsion, cone)
        if np.isfinite(direct):
            assert result.direction_forces[d] == pytest.approx(direct, rel=1e-5, abs=1e-6)
        else:
            assert not np.isfinite(result.direction_forces[d])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("cone", CONE_MODELS)
def test_rigid_pads_match_a_direct_conic_model(seed, cone):
    points, normals, mu, com = _random_pads(seed, 2 + seed % 3)
    torsion = np.full(len(points), 0.8) if seed % 2 else None
    side = (points[:, 0] < 0).astype(int)
    result = HoldingCheck(8, cone=cone).check(points, normals, mu, com, 0.5, 1e4, torsion)
    loads = load_wrenches(0.5, 2.0)
    for d in range(6):
        direct = _direct_min_force(points, normals, mu, com, loads[:, d], torsion, cone, side)
        assert result.direction_forces[d] == pytest.approx(direct, rel=1e-5, abs=1e-6)
    wrench = loads[:, result.worst_direction]
    residual, violation = check_forces(
        points, normals, mu, com, result.contact_forces, wrench, torsion, cone=cone, side=side
    )
    assert residual < 1e-5 * result.required_force and violation < 1e-5 * result.required_force


def test_rigid_pads_never_need_less_than_free_normal_forces():
    for seed in range(6):
        points, normals, mu, com = _random_pads(seed, 3)
        rigid = HoldingCheck(8).check(points, normals, mu, com, 0.5, 1e4)
        free = HoldingCheck(8, normals="free", cone="elliptic").check(
            points, normals, mu, com, 0.5, 1e4
        )
        assert rigid.required_force >= free.required_force * (1 - 1e-6)


def test_pad_distribution_is_affine_with_opposite_gradients():
    points, normals, mu, com = _random_pads(3, 4)
    side = (points[:, 0] < 0).astype(int)
    basis = pad_distribution(ContactSet(points, normals, mu, com), side)
    assert basis.shape == (8, 4)
    np.testing.assert_array_equal(basis[:, 0], side == 0)
    np.testing.assert_array_equal(basis[:, 1], side == 1)
    # the gradient columns are linear in (y, z), with opposite signs on the two pads
    sign = np.where(side == 0, 1.0, -1.0)[:, None]
    design = np.column_stack([points[:, 1:] * sign, sign, np.ones(8)])
    for column in basis[:, 2:].T:
        fit, *_ = np.linalg.lstsq(np.column_stack([design, basis[:, :2]]), column, rcond=None)
        np.testing.assert_allclose(np.column_stack([design, basis[:, :2]]) @ fit, column, atol=1e-9)
    assert np.abs(basis[:, 2:]).max(axis=0) == pytest.approx([1.0, 1.0])
    # contacts that do not spread: no gradient at all
    two = pad_distribution(ContactSet(*_two_points(), 0.3, np.zeros(3)), [0, 1])
    np.testing.assert_array_equal(two[:, 2:], 0.0)


def test_check_forces_refuses_forces_one_rigid_pad_cannot_produce():
    points = np.array([[10.0, 0, -5], [10.0, 0, 5], [-10.0, 0, -5], [-10.0, 0, 5]])
    normals = -np.sign(points[:, :1]) * np.array([[1.0, 0, 0]])
    side = [0, 0, 1, 1]
    squeeze = np.zeros((4, 4))
    squeeze[:, 0] = 1.0
    fine = check_forces(points, normals, 0.3, np.zeros(3), squeeze, np.zeros(6), side=side)
    assert fine[1] < 1e-12
    # both pads pressing their top end harder: no rigid motion of the part does that
    skewed = squeeze.copy()
    skewed[[1, 3], 0] = 1.5
    skewed[[0, 2], 0] = 0.5
    residual, violation = check_forces(
        points, normals, 0.3, np.zeros(3), skewed, np.zeros(6), side=side
    )
    assert residual < 1e-9 and violation > 0.4


def test_rigid_pads_need_two_opposite_pads():
    points, normals, mu = _random_grasp(0, 6)
    with pytest.raises(InputError, match="two opposite pads"):
        HoldingCheck(8).check(points, normals, mu, np.zeros(3), 0.5, 100.0)
    box_points, box_normals = _box_grasp()
    with pytest.raises(InputError, match="side"):
        HoldingCheck(8).check(
            box_points, box_normals, 0.3, np.zeros(3), 0.5, 100.0, side=np.zeros(8, int)
        )


def test_one_check_serves_differing_contact_counts(check8):
    box_points, box_normals = _box_grasp()
    line_points = np.array([[15.0, 0, -8], [15.0, 0, 8], [-15.0, 0, -8], [-15.0, 0, 8]])
    line_normals = -np.sign(line_points[:, :1]) * np.array([[1.0, 0, 0]])
    two_points, two_normals = _two_points()
    cases = [
        (box_points, box_normals, None),
        (two_points, two_normals, 2.0),
        (line_points, line_normals, 1.0),
        (box_points[:6], box_normals[:6], None),
    ]
    problem = check8.program.problem
    for points, normals, torsion in cases:
        shared = check8.check(points, normals, 0.4, np.zeros(3), 0.3, 300.0, torsion)
        exact = HoldingCheck(len(points)).check(
            points, normals, 0.4, np.zeros(3), 0.3, 300.0, torsion
        )
        assert shared.holds == exact.holds
        assert shared.force_closure == exact.force_closure
        np.testing.assert_allclose(shared.direction_forces, exact.direction_forces, rtol=1e-5)
        assert shared.contact_forces.shape == (len(points), 4)
    assert check8.program.problem is problem


def test_program_is_compiled_once_and_reused():
    check = HoldingCheck(8)
    problem = check.program.problem
    points, normals = _box_grasp()
    start = time.perf_counter()
    check.check(points, normals, 0.3, np.zeros(3), 1.0, 600.0)
    first = time.perf_counter() - start
    compiled = problem._cache.param_prog
    later = []
    for k in range(5):
        start = time.perf_counter()
        check.check(points * (1 + 0.1 * k), normals, 0.2 + 0.1 * k, np.zeros(3), 1.0, 600.0)
        later.append(time.perf_counter() - start)
    assert check.program.problem is problem
    assert problem._cache.param_prog is compiled  # the canonicalisation was not redone
    assert first > 3 * np.median(later)


def test_solver_statuses_are_mapped(monkeypatch):
    check = HoldingCheck(8)
    points, normals = _box_grasp()
    check.check(points, normals, 0.3, np.zeros(3), 1.0, 600.0)
    problem = check.program.problem

    def fails(**_):
        raise cp.error.SolverError("Solver 'CLARABEL' failed.")

    monkeypatch.setattr(problem, "solve", fails)
    result = check.check(points, normals, 0.3, np.zeros(3), 1.0, 600.0)
    assert (result.status, result.holds) == ("solver_error", False)
    assert "failed" in result.reason

    for status, name in [
        (cp.INFEASIBLE, "infeasible"),
        (cp.INFEASIBLE_INACCURATE, "infeasible_inaccurate"),
        (cp.UNBOUNDED, "unbounded"),
        (cp.UNBOUNDED_INACCURATE, "unbounded_inaccurate"),
        (cp.USER_LIMIT, "iteration_limit"),
        (cp.SOLVER_ERROR, "solver_error"),
    ]:

        def reports(status=status, **_):
            problem._status = status

        monkeypatch.setattr(problem, "solve", reports)
        result = check.check(points, normals, 0.3, np.zeros(3), 1.0, 600.0)
        assert (result.status, result.holds, result.force_closure) == (name, False, False)
        assert result.reason
        assert np.all(np.isinf(result.direction_forces))

    # An inaccurate optimum is accepted, and flagged.
    def inaccurate(**_):
        problem._status = cp.OPTIMAL_INACCURATE

    monkeypatch.setattr(problem, "solve", inaccurate)
    result = check.check(points, normals, 0.3, np.zeros(3), 1.0, 600.0)
    assert result.status == "optimal_inaccurate"
    assert result.holds
    assert "inaccurate" in result.reason


def test_weightless_part_needs_no_force(check8):
    points, normals = _box_grasp()
    result = check8.check(points, normals, 0.3, np.zeros(3), 0.0, 0.0)
    assert result.holds
    assert result.required_force == 0.0


def test_shared_checks_are_cached_by_slot_count():
    assert holding_check(3) is holding_check(4)
    assert holding_check(1).max_contacts == 2
    assert holding_check(5) is holding_check(8)
    assert holding_check(9).max_contacts == 16
    assert holding_check(8, False) is not holding_check(8, True)
    assert not holding_check(8, False).program.torsion
    rng = np.random.default_rng(3)
    points = rng.normal(size=(12, 3))
    points *= 25 / np.linalg.norm(points, axis=1, keepdims=True)
    assert holding_check(8, normals="free") is not holding_check(8)
    assert holding_check(8).model == "rigid-pad/elliptic"
    result = holding_check(12, normals="free").check(
        points, -points / 25, 0.5, np.zeros(3), 0.2, 500.0
    )
    assert result.holds
    assert len(DIRECTIONS) == result.direction_forces.size


@pytest.mark.parametrize(
    "change",
    [
        {"mass_kg": -1.0},
        {"max_force_N": float("nan")},
        {"safety": 0.0},
        {"acceleration": [0.0, 1.0]},
        {"points": np.zeros((9, 3)), "normals": np.tile([0.0, 0, 1], (9, 1))},
    ],
)
def test_invalid_input_raises_input_error(check8, change):
    points, normals = _box_grasp()
    arguments = {
        "points": points,
        "normals": normals,
        "mu": 0.3,
        "center_of_mass": np.zeros(3),
        "mass_kg": 1.0,
        "max_force_N": 100.0,
    } | change
    with pytest.raises(InputError):
        check8.check(**arguments)


@pytest.mark.parametrize("seed", range(4))
def test_program_without_torsion_gives_the_same_result(seed):
    points, normals, mu = _random_grasp(seed, 6)
    com = np.random.default_rng(seed).normal(scale=2.0, size=3)
    full = HoldingCheck(8, normals="free").check(points, normals, mu, com, 0.4, 300.0)
    small = HoldingCheck(8, torsion=False, normals="free").check(
        points, normals, mu, com, 0.4, 300.0
    )
    assert (small.holds, small.force_closure) == (full.holds, full.force_closure)
    np.testing.assert_allclose(small.direction_forces, full.direction_forces, rtol=1e-6)
    np.testing.assert_allclose(small.closure_margin, full.closure_margin, atol=1e-7)
    assert small.contact_forces.shape == (6, 4) and np.all(small.contact_forces[:, 3] == 0)
    # The problem itself is smaller: no moment variables, a third fewer cones.
    sizes = [c.size for c in HoldingCheck(8, torsion=False).program.problem.variables()]
    assert sum(sizes) < sum(c.size for c in HoldingCheck(8).program.problem.variables())


def test_check_without_torsion_refuses_soft_contacts():
    points, normals = _two_points()
    with pytest.raises(InputError, match="torsion"):
        HoldingCheck(2, torsion=False).check(points, normals, 0.5, np.zeros(3), 0.1, 100.0, 1.0)


def test_result_does_not_depend_on_the_checks_before():
    # Workers check grasps in different orders; each result must come out the same to the
    # last bit whatever the same check solved before it.
    grasps = [_random_grasp(seed, 8) for seed in range(4)]
    forward, backward = HoldingCheck(8, normals="free"), HoldingCheck(8, normals="free")
    ahead = [forward.check(p, n, mu, np.zeros(3), 0.5, 500.0) for p, n, mu in grasps]
    behind = [backward.check(p, n, mu, np.zeros(3), 0.5, 500.0) for p, n, mu in grasps[::-1]]
    for one, other in zip(ahead, behind[::-1], strict=True):
        assert np.array_equal(one.direction_forces, other.direction_forces)
        assert np.array_equal(one.contact_forces, other.contact_forces)
        assert one.closure_margin == other.closure_margin
