import copy

import pytest

from fingerplan.check import check_plan
from fingerplan.physics.cases import simulate_part
from fingerplan.physics.check import check_simulation


@pytest.fixture(scope="module")
def recorded(cube_plan_data):
    return simulate_part(cube_plan_data, "cube30", ("nominal", "required", "placement")).to_dict()


@pytest.fixture
def simulated(cube_plan, recorded):
    cube_plan["parts"][0]["simulation"] = copy.deepcopy(recorded)
    return cube_plan


def test_a_recorded_simulation_is_sound(simulated):
    part = simulated["parts"][0]
    assert check_simulation(part) == []
    assert check_plan(simulated) == []


def test_a_verdict_that_does_not_follow_is_found(simulated):
    part = simulated["parts"][0]
    part["simulation"]["cases"]["nominal"]["verdict"] = "drops"
    problems = check_simulation(part)
    assert any("does not follow" in p for p in problems)
    assert any("not the nominal case's" in p for p in problems)
    assert check_plan(simulated)


def test_a_slip_beyond_the_threshold_recorded_as_holding_is_found(simulated):
    case = simulated["parts"][0]["simulation"]["cases"]["required"]
    case["slip_mm"] = case["phases"]["lift"][0] = 9.0
    case["verdict"] = "holds"
    assert any("does not follow" in p for p in check_simulation(simulated["parts"][0]))


def test_robustness_must_follow_from_the_placement_cases(simulated):
    sim = simulated["parts"][0]["simulation"]
    sim["robustness"]["position_mm"] = 5.0
    assert any("robustness position_mm" in p for p in check_simulation(simulated["parts"][0]))


def test_a_part_file_changed_since_the_simulation_is_found(simulated, tmp_path):
    import trimesh

    path = tmp_path / "other.stl"
    trimesh.creation.box([30.0, 30.0, 30.0]).apply_translation([1, 0, 0]).export(path)
    simulated["parts"][0]["file"] = str(path)
    problems = check_simulation(simulated["parts"][0])
    assert any("changed since it was simulated" in p for p in problems)


def test_an_unstable_case_needs_its_reason(simulated):
    case = simulated["parts"][0]["simulation"]["cases"]["nominal"]
    case["verdict"], case["reason"] = "unstable", ""
    assert any("without a reason" in p for p in check_simulation(simulated["parts"][0]))


@pytest.mark.slow
def test_a_rerun_gives_the_recorded_verdicts_and_slips(simulated):
    part = simulated["parts"][0]
    assert check_simulation(part, simulated, rerun=True) == []
    part["simulation"]["cases"]["z+1"]["slip_mm"] = 0.25
    part["simulation"]["cases"]["z+1"]["phases"]["lift"][0] = 0.25
    problems = check_simulation(part, simulated, rerun=True)
    assert any("re-run slips" in p for p in problems)
