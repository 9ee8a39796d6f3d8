"""The typed records of a plan, their one serialiser, and the optional-result pattern."""

import dataclasses
import json

import numpy as np
import pytest
import trimesh

from fingerplan import plan as plan_module
from fingerplan.check import PART_CHECKS, check_plan
from fingerplan.cli import main
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.model import PartStatus, PlanStatus
from fingerplan.plan import grasp_json, part_json
from fingerplan.results import Grip, PartOutcome, PlacedGrasp
from fingerplan.single import find_part_grasps


def test_grasp_serialiser_writes_torsion_only_where_used():
    flat = find_part_grasps(trimesh.creation.box((30, 20, 10)))
    line = find_part_grasps(spectrum_part("cylindrical", 5))
    for stage, soft in ((flat, False), (line, True)):
        ranked = stage.grasps[0]
        placed = PlacedGrasp.of(
            ranked.grasp, ranked.quality, stage.pose.rest_to_part, stage.torque_scale
        )
        data = grasp_json(placed)
        assert all(("torsional_mu" in c) == soft for c in data["contacts"])
        # The file frame: the grasp points are on the part as it lies in its file.
        points = np.array(data["points"])
        back = stage.pose.to_rest(points)
        assert np.allclose(back, ranked.grasp.points, atol=1e-5)


def test_grasps_json_uses_the_plan_json_grasp(tmp_path, capsys):
    path = tmp_path / "block.stl"
    trimesh.creation.box((30, 20, 10)).export(path)
    assert main(["grasps", str(path), "--json", "--top", "1"]) == 0
    data = json.loads(capsys.readouterr().out)
    (g,) = data["grasps"]
    keys = {"kind", "points", "normals", "width", "slide", "contacts", "torque_scale"}
    assert keys | {"epsilon", "holds", "required_force", "score"} <= set(g)


def test_plan_records_are_typed(small_plan):
    plan = small_plan
    assert isinstance(plan.status, PlanStatus) and plan.status == "OPTIMAL"
    part = plan.parts[0]
    assert isinstance(part.status, PartStatus) and isinstance(part.grip, Grip)
    assert part.grip.grasp.points.shape == (2, 3)
    assert [p.finger for p in part.grip.pads] == ["right", "left"]
    assert plan.objective.gripped == plan.gripped
    assert plan.solver.model == "enumerate" and plan.solver.stages[0].stage == "gripped"
    # Former dict access still reads plan.json's values.
    assert plan.objective["gap"] == plan.to_dict()["objective"]["gap"]
    assert part.data["grasp"] == plan.to_dict()["parts"][0]["grasp"]


@dataclasses.dataclass(frozen=True, eq=False, slots=True)
class _Verdict:
    fails: bool


@dataclasses.dataclass(frozen=True, eq=False, slots=True)
class _InspectedPart(PartOutcome):
    inspection: _Verdict | None = None


def test_an_optional_part_result_is_one_field_one_serialiser_one_check(small_plan, monkeypatch):
    monkeypatch.setitem(
        plan_module.PART_RESULTS, "inspection", lambda v: {"inspection": {"fails": v.fails}}
    )
    monkeypatch.setitem(
        PART_CHECKS,
        "inspection",
        lambda part, context: ["it fails inspection"] * part["inspection"]["fails"],
    )
    base = small_plan.parts[0]
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(PartOutcome)}
    # Without the result nothing changes; with it, one key more, checked.
    assert part_json(_InspectedPart(**fields)) == part_json(base)
    failed = part_json(_InspectedPart(**fields, inspection=_Verdict(True)))
    assert failed["inspection"] == {"fails": True}
    data = small_plan.to_dict()
    data["parts"][0] = failed
    problems = check_plan(data)
    assert any("it fails inspection" in p for p in problems)
    data["parts"][0] = part_json(_InspectedPart(**fields, inspection=_Verdict(False)))
    assert check_plan(data) == []


def test_unknown_statuses_and_reason_codes_are_refused(small_plan):
    data = small_plan.to_dict()
    data["status"] = "ALMOST"
    data["parts"][0]["status"] = "held"
    problems = check_plan(data)
    assert any("ALMOST" in p for p in problems) and any("'held'" in p for p in problems)


@pytest.mark.parametrize("step", ["grasps", "configurations", "motion"])
def test_reason_codes_come_from_the_one_table(step):
    from fingerplan.codes import REASON_CODES

    assert REASON_CODES[step]
    assert len(set(REASON_CODES[step])) == len(REASON_CODES[step])


@pytest.mark.slow
@pytest.mark.parametrize("model", ["enumerate", "sequence"])
def test_a_task_that_raises_is_one_failed_part_with_one_line(
    model, small_family, caplog, monkeypatch
):
    import logging

    from fingerplan import pipeline
    from fingerplan.family import plan_family
    from fingerplan.model import Settings

    real = pipeline.stable_pose

    def stable_pose(part):
        # A bug in the per-part stage, for one part only: the others must still plan.
        if part.name == "broken":
            raise RuntimeError("an unexpected bug\nwith a second line")
        return real(part)

    monkeypatch.setattr(pipeline, "stable_pose", stable_pose)
    good = pipeline.as_task(small_family[0])
    broken = dataclasses.replace(pipeline.as_task(small_family[1]), name="broken")
    with caplog.at_level(logging.DEBUG, logger="fingerplan.planner"):
        plan = plan_family(
            [good, broken], "schunk-egl-90", "wbk-paper", Settings(time_limit=10), model=model
        )
    failed = plan.parts[1]
    assert failed.status == "failed"
    assert failed.reason == "RuntimeError: an unexpected bug"
    assert "Traceback" in caplog.text  # the whole error is in the debug log only
    assert plan.parts[0].status == "gripped"
    assert check_plan(plan) == []
