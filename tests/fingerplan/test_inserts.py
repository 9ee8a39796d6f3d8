"""`fingerplan inserts PLAN.json --out DIR` on a real plan, and its bad inputs."""

from __future__ import annotations

import json

import pytest
import trimesh

from fingerplan.check import check_plan
from fingerplan.cli import main
from fingerplan.geometry.spectrum import write_spectrum
from fingerplan.inserts import check_inserts


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    root = tmp_path_factory.mktemp("inserts")
    files = {p.stem: p for p in write_spectrum(root / "spectrum")}
    parts = [str(files["spherical-5"]), str(files["flat-3"])]
    plan = root / "plan.json"
    assert main(["plan", *parts, "--json", str(plan), "--time-limit", "20"]) == 0
    return plan


@pytest.mark.slow
def test_inserts_command_writes_checked_stls_and_plan(plan_file, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["inserts", str(plan_file), "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    data = json.loads((out / "plan.json").read_text())
    assert data["inserts"], printed
    served = {s["part"] for i in data["inserts"] for s in i["served"]}
    assert served == {"spherical-5", "flat-3"}
    for entry in data["inserts"]:
        mesh = trimesh.load_mesh(out / entry["file"])
        assert mesh.is_watertight and abs(mesh.volume - entry["volume"]) < 1e-2
        assert entry["finger"] in ("right", "left") and len(entry["insert_to_tip"]) == 4
        for s in entry["served"]:
            assert len(s["tip_to_gripper"]) == 4 and s["contact_area"] > 0 and s["holds"]
    assert check_inserts(out / "plan.json") == []
    assert check_plan(out / "plan.json") == []  # the rest of the plan still checks


def test_inserts_command_refuses_a_kit_without_an_insert(plan_file, tmp_path, capsys):
    from fingerplan.model.catalog import catalog_dir

    text = (catalog_dir() / "wbk-paper.toml").read_text()
    start = text.index("[tip.insert]")
    end = text.index("[modules.B_1]")
    kit = tmp_path / "plain.toml"
    kit.write_text(text[:start] + text[end:])
    data = json.loads(plan_file.read_text())
    data["kit"]["file"] = str(kit)
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(data))
    assert main(["inserts", str(plan), "--out", str(tmp_path / "out")]) == 2
    assert "declares no insert" in capsys.readouterr().err


def test_inserts_command_refuses_what_is_not_a_plan(tmp_path, capsys):
    bad = tmp_path / "plan.json"
    bad.write_text("{}")
    assert main(["inserts", str(bad), "--out", str(tmp_path / "out")]) == 2
    assert "not a plan.json" in capsys.readouterr().err


@pytest.fixture(scope="module")
def spectrum_parts(tmp_path_factory):
    root = tmp_path_factory.mktemp("parts")
    files = {p.stem: p for p in write_spectrum(root / "spectrum")}
    return [str(files["spherical-5"]), str(files["flat-3"])]


@pytest.mark.slow
def test_plan_with_inserts_always_writes_checked_inserts_and_report(spectrum_parts, tmp_path):
    out = tmp_path / "always"
    args = ["plan", *spectrum_parts, "--inserts", "always", "--out", str(out)]
    assert main([*args, "--time-limit", "20"]) == 0
    data = json.loads((out / "plan.json").read_text())
    assert data["settings"]["inserts"] == "always"
    assert {o["status"] for o in data["insert_parts"]} == {"insert"}
    assert sum(g["pairs"] for g in data["insert_groups"].values()) == len(data["inserts"]) // 2
    for entry in data["inserts"]:
        assert (out / entry["file"]).is_file()
        assert len(entry["served"]) == len(entry["parts"]) >= 1
    assert check_plan(out / "plan.json") == []
    assert main(["check", str(out / "plan.json")]) == 0
    report = (out / "report.html").read_text()
    assert "Fingertip inserts" in report and "insert pair K1-1" in report
    # A missing STL is found by the check.
    (out / data["inserts"][0]["file"]).unlink()
    assert any("is not there" in p for p in check_plan(out / "plan.json"))


@pytest.mark.slow
def test_where_needed_gives_inserts_only_below_the_margin(spectrum_parts, tmp_path):
    from functools import partial

    from fingerplan.family import plan_family as plan_with
    from fingerplan.model import DEFAULT_GRIPPER, DEFAULT_KIT, Settings

    plan_family = partial(plan_with, gripper=DEFAULT_GRIPPER, kit=DEFAULT_KIT)
    loose = plan_family(spectrum_parts, settings=Settings(inserts="where-needed"))
    assert loose.inserts is not None
    # The spectrum's parts need a small share of the gripper's force: all keep their pads.
    assert loose.inserts.pairs == 0
    assert all(o.status == "pads" and "within" in o.reason for o in loose.inserts.parts.values())
    tight = plan_family(
        spectrum_parts, settings=Settings(inserts="where-needed", insert_margin=1e-4)
    )
    assert tight.inserts.pairs >= 1
    served = {o for o, r in tight.inserts.parts.items() if r.status == "insert"}
    assert served  # an insert serves a part only where it needs less force than the pads
    pads = {p.name: p.grip.grasp.quality.required_force for p in tight.parts}
    for insert in tight.inserts.inserts:
        for s in insert.served:
            assert s.quality.required_force < pads[s.part]
    # The configurations are the pads' own.
    assert [c.parts for c in tight.configurations] == [c.parts for c in loose.configurations]
    never = plan_family(spectrum_parts)
    assert never.inserts is None
    text = never.to_json(timings=False)
    for key in ('"inserts"', '"insert_parts"', '"insert_groups"', '"insert_margin"'):
        assert key not in text
    assert text == plan_family(spectrum_parts, settings=Settings(inserts="never")).to_json(
        timings=False
    )
