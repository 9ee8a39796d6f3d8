"""Grasp quality in the plan: a utility criterion from the certified epsilon and holding margin.

Weight 0 in the paper's weights (Table 1 and every plan stay as they were, with one more
score per part), 0.3 in the ``robust`` preset. The real gear motor shows it deciding: held
with its 6 mm output shaft under the paper's weights (a short finger serves both parts best),
by its 37 mm can under ``robust``, on both cover paths.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from fingerplan.check import check_plan
from fingerplan.cli import main
from fingerplan.family import plan_family
from fingerplan.model import InputError, Settings, Weights
from fingerplan.model.utility import (
    CRITERIA,
    DEFAULT_WEIGHTS,
    ROBUST_WEIGHTS,
    ScoreRanges,
    quality_level,
)

REAL = Path(__file__).resolve().parents[1] / "data" / "real"
MOTOR_FAMILY = [REAL / "o2ac_gearmotor.stl", REAL / "isaac_bolt_m8.obj"]


def test_quality_is_the_lower_of_the_epsilon_and_margin_levels():
    mu, force_max = 0.3, 600.0
    # epsilon over 0..mu, margin 1 - F / F_max over 0..1, five levels each
    assert quality_level(0.29, 1.0, mu, force_max) == 5
    assert quality_level(0.0715, 15.4, mu, force_max) == 2  # the gear motor's can
    assert quality_level(0.0172, 62.6, mu, force_max) == 1  # its output shaft
    assert quality_level(0.29, 500.0, mu, force_max) == 1  # robust, but little force left
    assert quality_level(0.29, np.inf, mu, force_max) == 1
    levels = quality_level(np.linspace(0, mu, 11), 0.0, mu, force_max)
    assert levels.tolist() == [1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 5]
    ranges = ScoreRanges.of(_gripper(), _kit(), mu=0.6)
    assert ranges.epsilon == (0.0, 0.6) and ranges.force_max == 600.0
    assert ranges.quality(0.29, 1.0) == 3  # half of mu = 0.6


def _gripper():
    from fingerplan.model import load_gripper

    return load_gripper("schunk-egl-90")


def _kit():
    from fingerplan.model import load_kit

    return load_kit("wbk-paper")


def test_weights_presets_and_the_paper_weights():
    assert CRITERIA[-1] == "grasp_quality" and DEFAULT_WEIGHTS["grasp_quality"] == 0.0
    robust = Weights.parse("robust")
    assert robust.values == ROBUST_WEIGHTS and sum(robust.values.values()) == pytest.approx(1)
    assert Weights.parse("paper").values == DEFAULT_WEIGHTS
    changed = Weights.parse("robust,modules=0.1,cycle_time=0.0")
    assert changed.values["modules"] == 0.1 and changed.values["grasp_quality"] == 0.3
    # weights written before the criterion (five names) still load, grasp quality 0
    old = {k: v for k, v in DEFAULT_WEIGHTS.items() if k != "grasp_quality"}
    assert Weights(old).values["grasp_quality"] == 0.0
    assert Settings(weights=old).weights.values == DEFAULT_WEIGHTS
    with pytest.raises(InputError, match="preset"):
        Weights.parse("sturdy")
    # Table 1's rows score the paper's five criteria: only with grasp quality at 0
    rows = np.array([[4, 5, 3, 4, 4], [4, 5, 4, 4, 5], [4, 5, 2, 4, 3]])
    assert Weights(dict(DEFAULT_WEIGHTS)).total(rows) == pytest.approx([4.25, 4.60, 3.90])
    with pytest.raises(ValueError, match="grasp_quality"):
        robust.total(rows)


@pytest.fixture(scope="module")
def motor_plans():
    out = {}
    for model in ("enumerate", "sequence"):
        for weights in ("paper", "robust"):
            settings = Settings(weights=Weights.parse(weights), time_limit=20.0)
            out[model, weights] = plan_family(
                MOTOR_FAMILY, "schunk-egl-90", "wbk-paper", settings, model=model
            )
    return out


@pytest.mark.slow
@pytest.mark.parametrize("model", ["enumerate", "sequence"])
def test_robust_weights_hold_the_gear_motor_by_its_can(motor_plans, model):
    paper, robust = motor_plans[model, "paper"], motor_plans[model, "robust"]
    for plan in (paper, robust):
        assert plan.status == "OPTIMAL" and plan.gripped == 2 and len(plan.configurations) == 1
        assert check_plan(plan) == []
    motor = {w: p.parts[0].grip for w, p in (("paper", paper), ("robust", robust))}
    # paper: one short finger (A-D) for both, the motor by its 6 mm output shaft
    assert paper.configurations[0].configuration.label == "A-D"
    assert motor["paper"].grasp.width == pytest.approx(6.0, abs=0.1)
    assert motor["paper"].utility.scores["grasp_quality"] == 1
    # robust: one module more, the motor by its 37 mm can, epsilon four times as high
    assert robust.configurations[0].configuration.label == "A-B_1-D"
    assert motor["robust"].grasp.width == pytest.approx(36.8, abs=0.1)
    assert motor["robust"].utility.scores["grasp_quality"] == 2
    assert (
        motor["robust"].grasp.quality.epsilon_lower > 4 * motor["paper"].grasp.quality.epsilon_lower
    )
    # the criterion decides: with the paper's weights the can's plan is worth less
    assert paper.objective.utility == pytest.approx(9.9)
    assert robust.objective.utility == pytest.approx(8.0)
    if model == "sequence":
        # the sequence model's own integer utility counts grasp quality too
        assert robust.solver.sequence_model.utility == pytest.approx(robust.objective.utility)


def test_check_recomputes_the_grasp_quality_level(small_plan):
    data = json.loads(small_plan.to_json())
    assert check_plan(data) == []
    gripped = [p for p in data["parts"] if p["status"] == "gripped"]
    for part in gripped:
        assert set(part["utility"]["scores"]) == set(CRITERIA)
    part = gripped[0]
    level = part["utility"]["scores"]["grasp_quality"]
    part["utility"]["scores"]["grasp_quality"] = 6 - level if level != 3 else 4
    problems = check_plan(data)
    assert any("grasp quality" in p and "does not follow" in p for p in problems), problems
    part["utility"]["scores"]["grasp_quality"] = level
    part["utility"]["total"] += 0.5
    assert any("weighted sum" in p for p in check_plan(data))


def test_plan_with_robust_weights_on_the_command_line(capsys, small_family, tmp_path):
    out = tmp_path / "plan.json"
    code = main(["plan", *map(str, small_family[:2]), "--weights", "robust", "--json", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["settings"]["weights"] == ROBUST_WEIGHTS
    assert main(["check", str(out)]) == 0
    for part in data["parts"]:
        scores, total = part["utility"]["scores"], part["utility"]["total"]
        assert total == pytest.approx(sum(ROBUST_WEIGHTS[c] * scores[c] for c in CRITERIA))
    capsys.readouterr()
    code = main(["plan", str(small_family[0]), "--weights", "robust,grasp_quality=0.5"])
    assert code == 2 and "sum to 1" in capsys.readouterr().err
