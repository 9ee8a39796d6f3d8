import numpy as np
import pytest

from fingerplan.check import check_plan
from fingerplan.family import plan_family
from fingerplan.geometry.spectrum import spectrum
from fingerplan.model import Settings, load_gripper, load_kit
from fingerplan.model.sequences import count_sequences
from fingerplan.model.utility import ScoreRanges, level
from fingerplan.planner import choose_model
from fingerplan.solvers.cover_sequences import _thresholds
from fingerplan.whatif import what_if

PARTS = ["spherical-4", "cylindrical-5", "mushroom-6", "flat-3"]


@pytest.fixture(scope="module")
def parts():
    spec = spectrum()
    return [spec[n] for n in PARTS]


@pytest.mark.slow
def test_both_paths_find_the_same_optimum(parts):
    settings = Settings(time_limit=60)
    by_columns = plan_family(parts, "schunk-egl-90", "wbk-paper", settings, model="enumerate")
    by_model = plan_family(parts, "schunk-egl-90", "wbk-paper", settings, model="sequence")
    assert by_columns.status == "OPTIMAL"
    assert by_model.solver.model == "sequence"
    assert by_model.solver.sequence_model.status == "OPTIMAL"
    for key in ("gripped", "configurations", "utility"):
        assert getattr(by_model.objective, key) == pytest.approx(
            getattr(by_columns.objective, key)
        )
    # The model's own utility is the pipeline's, to the last level.
    assert by_model.solver.sequence_model.utility == pytest.approx(by_model.objective.utility)
    assert check_plan(by_model) == []


@pytest.mark.slow
def test_a_kit_beyond_enumeration_is_planned_through_the_model(parts, data_dir):
    kit = load_kit(data_dir / "wbk-large.toml")
    assert kit.max_modules >= 12 and count_sequences(kit) > 10**8
    assert choose_model(kit, "auto") == "sequence"
    plan = plan_family(parts[:3], "schunk-egl-90", kit, Settings(time_limit=60))
    assert plan.solver.model == "sequence"
    assert plan.gripped == 3
    assert check_plan(plan) == []


@pytest.mark.slow
def test_what_if_with_a_variant_beyond_enumeration(parts):
    result = what_if(
        parts[:2],
        "schunk-egl-90",
        "wbk-paper",
        [["add:B_0=B_1,length=15,count=3", "count:B_1=3"]],
        Settings(time_limit=30),
    )
    (variant,) = result.variants
    assert variant.kit.max_modules >= 12 and variant.summary["sequences"] > 10**8
    assert variant.summary["model"] == "sequence"
    assert variant.summary["gripped"] >= result.base.summary["gripped"]


@pytest.mark.parametrize("criterion", ["finger_length", "cycle_time", "projection"])
def test_score_thresholds_match_the_float_levels(criterion):
    ranges = ScoreRanges.of(load_gripper("schunk-egl-90"), load_kit("wbk-paper"))
    low, high = getattr(ranges, criterion)
    top = round(high * 100) + 1
    steps = _thresholds(low, high, False, top)
    values = np.arange(0, top + 1)
    drops = np.array([sum(v >= t for t in steps) for v in values])
    assert np.array_equal(5 - drops, level(values / 100, low, high))


def test_a_sequence_model_plan_reports_the_given_settings(parts):
    settings = Settings(time_limit=7.5)
    plan = plan_family(parts[:1], "schunk-egl-90", "wbk-paper", settings, model="sequence")
    assert plan.solver.model == "sequence"
    assert plan.settings == settings
    assert plan.to_dict()["settings"]["time_limit"] == 7.5
    assert check_plan(plan) == []
