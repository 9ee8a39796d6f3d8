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
