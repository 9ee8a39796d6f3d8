"""Validation of the simulator itself on a 30 mm aluminium cube gripped at its faces.

Coulomb: the gripping force F is the sum of the two jaw forces (each pad presses F / 2),
so two pads hold a weight W against sliding while mu F / 2 + mu F / 2 >= W, i.e. at
F >= W / mu (W / (2 mu) per jaw). With safety factor s the plan's required_force is
s W / mu.
"""

import pytest

from fingerplan.physics.cases import threshold_force
from fingerplan.physics.cell import read_cell
from fingerplan.physics.decompose import decompose
from fingerplan.physics.model import Case
from fingerplan.physics.run import run_case

G = 9.81


@pytest.fixture
def cube(cube_plan):
    import trimesh

    cell = read_cell(cube_plan, "cube30")
    pieces = decompose(trimesh.Trimesh(cell.vertices, cell.faces, process=False))
    return cell, pieces.hulls


def test_the_plans_required_force_is_the_coulomb_value(cube):
    cell, _ = cube
    assert cell.required_force == pytest.approx(cell.safety * cell.mass * G / cell.mu, rel=1e-4)


def test_cube_holds_at_100_newtons(cube):
    cell, hulls = cube
    result = run_case(cell, hulls, Case("nominal", 100.0, 0.3))
    assert result.verdict == "holds", result.reason
    assert result.slip_mm < 0.01 and result.slip_deg < 0.05
    assert result.pads_touch
    assert set(result.phases) >= {"lift", "+x", "-x", "+y", "-y", "+z", "-z", "hold"}
    # Flat faces on flat pads: nothing but the pads touches the cube.
    assert result.other_contacts == ()


def test_cube_drops_at_a_tenth_of_a_newton(cube):
    cell, hulls = cube
    result = run_case(cell, hulls, Case("weak", 0.1, 0.3))
    assert result.verdict == "drops"
    assert result.slip_mm > 5.0
    # It fell back onto the table.
    assert any(c["with"] == "table" for c in result.other_contacts)


@pytest.mark.slow
def test_threshold_under_a_vertical_load_is_weight_over_mu(cube_plan):
    cell = read_cell(cube_plan, "cube30")
    weight = cell.mass * G
    found = threshold_force(cube_plan, "cube30", loads="gravity", rel_tol=0.01)
    coulomb = weight / cell.mu  # the gripping force; W / (2 mu) per jaw
    assert found.below < found.force
    assert found.force == pytest.approx(coulomb, rel=0.10)
    # Measured: within 1 % (the bisection's resolution).
    assert abs(found.force / coulomb - 1) < 0.02


@pytest.mark.slow
def test_threshold_of_the_plans_load_cases_is_the_required_force(cube_plan):
    found = threshold_force(cube_plan, "cube30", loads="claim", rel_tol=0.01)
    assert found.ratio == pytest.approx(1.0, abs=0.03)


def test_half_the_friction_needs_twice_the_force(cube):
    cell, hulls = cube
    coulomb = cell.mass * G / 0.15
    assert run_case(cell, hulls, Case("above", 1.1 * coulomb, 0.15, loads="gravity")).holds
    assert not run_case(cell, hulls, Case("below", 0.9 * coulomb, 0.15, loads="gravity")).holds
