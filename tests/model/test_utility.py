import numpy as np
import pytest

from fingerplan.model import InputError
from fingerplan.model.settings import Settings
from fingerplan.model.utility import CRITERIA, DEFAULT_WEIGHTS, ScoreRanges, Weights, level


def test_table1_totals_and_ranking():
    # Paper Table 1: scores per criterion (finger length, flexibility, modules, cycle time,
    # projection) of three configurations for the sphere, and their totals.
    scores = np.array([[4, 5, 3, 4, 4], [4, 5, 4, 4, 5], [4, 5, 2, 4, 3]])
    totals = Weights(dict(DEFAULT_WEIGHTS)).total(scores)
    assert totals == pytest.approx([4.25, 4.60, 3.90])
    ranking = np.argsort(-totals, kind="stable") + 1
    assert ranking.tolist() == [2, 1, 3]  # configuration 2 first, then 1, then 3


def test_table1_module_scores_follow_from_module_counts(paper_kit, egl90):
    # The text of 4.5: configuration 1 has six modules per finger, 2 has five, 3 has eight;
    # Table 1 scores them 3, 4 and 2. Five linear levels over 2..11 modules give exactly that.
    ranges = ScoreRanges.of(egl90, paper_kit)
    assert level([6, 5, 8], *ranges.modules).tolist() == [3, 4, 2]
    # Configuration 2 has no lateral projection (score 5); a single part is its whole family.
    assert level(0.0, *ranges.projection) == 5
    assert level(1.0, *ranges.flexibility, higher_is_better=True) == 5


def test_levels_cover_one_to_five():
    values = np.linspace(0, 100, 101)
    lower = level(values, 0, 100)
    higher = level(values, 0, 100, higher_is_better=True)
    assert set(lower.tolist()) == {1, 2, 3, 4, 5} and lower[0] == 5 and lower[-1] == 1
    assert higher[0] == 1 and higher[-1] == 5
    assert np.all(np.diff(lower) <= 0) and np.all(np.diff(higher) >= 0)


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({**DEFAULT_WEIGHTS, "finger_length": 0.5}, "sum to 1"),
        (
            {k: v for k, v in DEFAULT_WEIGHTS.items() if k != "modules"},
            "missing weights for modules",
        ),
        ({**DEFAULT_WEIGHTS, "beauty": 0.0}, "unknown criteria"),
        ({**DEFAULT_WEIGHTS, "modules": "a lot"}, "must be a number"),
        ({**DEFAULT_WEIGHTS, "modules": -0.05, "cycle_time": 0.15}, ">= 0"),
    ],
)
def test_bad_weights_are_clear_errors(values, match):
    with pytest.raises(InputError, match=match):
        Weights(values)


def test_parse_weights():
    w = Weights.parse("finger_length=0.25,projection=0.35")
    assert w.values["projection"] == 0.35 and set(w.values) == set(CRITERIA)
    with pytest.raises(InputError, match="criterion=weight"):
        Weights.parse("finger_length")
    with pytest.raises(InputError, match="not a number"):
        Weights.parse("finger_length=abc")


def test_settings_validate_and_serialise():
    s = Settings()
    assert s.to_dict()["weights"] == DEFAULT_WEIGHTS
    assert s.replace(units="in").scale == 25.4
    with pytest.raises(InputError, match="units"):
        Settings(units="furlong")
    with pytest.raises(InputError, match="mu"):
        Settings(mu=float("nan"))
    with pytest.raises(InputError, match="top_grasps"):
        Settings(top_grasps=0)


@pytest.mark.parametrize("name", ["soft_contact_radius", "torsional_mu", "part_clearance"])
@pytest.mark.parametrize("value", [-0.1, float("nan"), float("inf"), "1", True])
def test_contact_settings_refuse_negative_or_non_finite_values(name, value):
    with pytest.raises(InputError, match=name) as error:
        Settings(**{name: value})
    assert error.value.where == name


def test_contact_settings_defaults_and_serialisation():
    s = Settings()
    assert (s.soft_contact_radius, s.torsional_mu, s.part_clearance) == (0.25, None, 0.5)
    out = s.replace(torsional_mu=0.05, soft_contact_radius=0.0).to_dict()
    assert out["torsional_mu"] == 0.05 and out["soft_contact_radius"] == 0.0
