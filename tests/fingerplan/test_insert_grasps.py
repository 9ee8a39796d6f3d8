"""Parts flat pads cannot grip, gripped by fingertip inserts on the plan's configurations.

Generated parts: a cone standing on its small end (a cup's outside, its sides leaning
outwards) and a bevel gear from :func:`fingerplan.geometry.shapes.bevel_gear` standing on
its teeth's wide end, beside a block the pads hold. Pads find no grasp on either; with
``--inserts where-needed`` both are gripped by one shared insert pair of the block's
configuration, and ``fingerplan check`` passes, failing again once the plan is tampered with.
"""

from __future__ import annotations

import json
from functools import partial

import numpy as np
import pytest
import trimesh

from fingerplan.check import check_plan
from fingerplan.cli import main
from fingerplan.family import plan_family as plan_with
from fingerplan.geometry import shapes
from fingerplan.model import DEFAULT_GRIPPER, DEFAULT_KIT, PartStatus, Settings
from fingerplan.outputs import write_insert_stls

plan_family = partial(plan_with, gripper=DEFAULT_GRIPPER, kit=DEFAULT_KIT)


@pytest.fixture(scope="module")
def family(tmp_path_factory):
    root = tmp_path_factory.mktemp("insert-grasps")
    meshes = {
        "block": trimesh.creation.box([40.0, 34.0, 28.0]),
        "cone": shapes.cone(radius=11.0, top_radius=15.0, height=30.0),
        "bevel-gear": shapes.bevel_gear(teeth=18, module=2.5, width=16.0, taper=0.6, hub=0.0),
    }
    files = {}
    for name, mesh in meshes.items():
        files[name] = root / f"{name}.stl"
        mesh.export(files[name])
    # The cone stands on its small end, as its file has it (its stable pose is the other end).
    poses = [None, np.eye(4), None]
    return [str(f) for f in files.values()], poses


@pytest.fixture(scope="module")
def planned(family, tmp_path_factory):
    files, poses = family
    plan = plan_family(files, poses=poses, settings=Settings(inserts="where-needed"))
    out = tmp_path_factory.mktemp("planned")
    (out / "plan.json").write_text(plan.to_json())
    write_insert_stls(plan, out)
    return plan, out / "plan.json"


@pytest.mark.slow
def test_pads_cannot_grip_them_without_inserts(family):
    files, poses = family
    plan = plan_family(files, poses=poses)
    status = {p.name: p for p in plan.parts}
    assert status["block"].status == PartStatus.GRIPPED
    for name in ("cone", "bevel-gear"):
        assert status[name].status == PartStatus.UNGRIPPABLE
        assert status[name].reason.startswith("no grasp")
        assert "with inserts" not in status[name].reason
    text = plan.to_json(timings=False)
    assert '"insert' not in text and "bare_pads" not in text


@pytest.mark.slow
def test_insert_grasps_are_rated_with_the_plans_friction(family, tmp_path):
    files, poses = family
    plan = plan_family(files, poses=poses, settings=Settings(inserts="where-needed", mu=0.6))
    assert plan.gripped == 3
    write_insert_stls(plan, tmp_path)
    assert check_plan(plan.to_dict(), directory=tmp_path) == []


@pytest.mark.slow
def test_simulate_reject_takes_no_insert_grasp(family):
    files, poses = family
    settings = Settings(inserts="where-needed", simulate="reject")
    plan = plan_family(files, poses=poses, settings=settings)
    parts = {p.name: p for p in plan.parts}
    assert parts["block"].status == PartStatus.GRIPPED
    for name in ("cone", "bevel-gear"):
        assert parts[name].status == PartStatus.UNGRIPPABLE
        assert "with inserts: not tried: --simulate reject" in parts[name].reason
    assert check_plan(plan.to_dict()) == []


@pytest.mark.slow
def test_where_needed_grips_them_with_inserts_and_the_plan_checks(planned):
    plan, path = planned
    parts = {p.name: p for p in plan.parts}
    assert plan.gripped == 3 and len(plan.configurations) == 1
    config = plan.configurations[0]
    for name in ("cone", "bevel-gear"):
        part = parts[name]
        assert part.status == PartStatus.GRIPPED and part.configuration == config.id
        assert part.grip.grasp.kind == "insert" and part.grip.grasp.quality.holds
        assert part.grip.grasp.quality.required_force <= plan.gripper.force_max
        assert name in config.parts
        assert plan.inserts.parts[name].status == "insert"
    assert parts["block"].grip.grasp.kind == "flat"
    # One pair serves both (the fewest pairs for the configuration).
    assert plan.inserts.groups[config.id]["pairs"] == 1
    served = {s.part for i in plan.inserts.inserts for s in i.served}
    assert served == {"cone", "bevel-gear"}
    assert plan.objective.gripped == 3 and plan.objective.bound is None
    assert check_plan(path) == []
    data = json.loads(path.read_text())
    entry = next(p for p in data["parts"] if p["name"] == "cone")
    assert entry["grasp"]["kind"] == "insert" and set(entry["grasp"]["bare_pads"]) == {
        "jaw_x",
        "pre_grasp_jaw_x",
        "height",
        "angle",
    }


def _tampered(path, tmp_path, change):
    data = json.loads(path.read_text())
    entry = next(p for p in data["parts"] if p["name"] == "cone")
    change(entry, data)
    out = tmp_path / "plan.json"
    out.write_text(json.dumps(data))
    for insert in data["inserts"]:
        (tmp_path / insert["file"]).write_bytes((path.parent / insert["file"]).read_bytes())
    return check_plan(out)


@pytest.mark.slow
def test_a_moved_contact_fails_the_check(planned, tmp_path):
    _plan, path = planned

    def move(entry, _data):
        entry["grasp"]["contacts"][0]["point"][1] += 2.0

    problems = _tampered(path, tmp_path, move)
    assert any("not the ones its inserts state" in p for p in problems), problems


@pytest.mark.slow
def test_a_lowered_force_fails_the_check(planned, tmp_path):
    _plan, path = planned

    def lower(entry, data):
        entry["grasp"]["required_force"] = 0.01
        entry["grasp"]["gripping_force"] = 0.01
        data["holding_model"]["force_floor"] = 0.0

    problems = _tampered(path, tmp_path, lower)
    assert any("do not hold it at the stated 0.01 N" in p for p in problems), problems


@pytest.mark.slow
def test_an_insert_part_in_a_deeper_seat_fails_the_check(planned, tmp_path):
    _plan, path = planned

    def deeper(entry, _data):
        entry["grasp"]["bare_pads"]["jaw_x"] += 20.0

    problems = _tampered(path, tmp_path, deeper)
    assert any("bare pads" in p for p in problems), problems


@pytest.mark.slow
def test_cli_plans_and_checks_insert_grasps(family, tmp_path, capsys):
    files, _poses = family
    gear = [f for f in files if f.endswith("bevel-gear.stl")][0]
    block = [f for f in files if f.endswith("block.stl")][0]
    assert main(["plan", block, gear, "--json", str(tmp_path / "never.json")]) == 1
    out = tmp_path / "out"
    code = main(
        ["plan", block, gear, "--inserts", "where-needed", "--out", str(out), "--no-render"]
    )
    printed = capsys.readouterr()
    assert code == 0, printed.err
    data = json.loads((out / "plan.json").read_text())
    entry = next(p for p in data["parts"] if p["name"] == "bevel-gear")
    assert entry["status"] == "gripped" and entry["grasp"]["kind"] == "insert"
    assert main(["check", str(out / "plan.json")]) == 0
