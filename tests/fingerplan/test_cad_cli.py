"""Real CAD parts through the command line: bodies split, poses numbered or chosen, inside grips.

Bad input (a shell count above the limit, a seam repair that would change the volume too
much, a pose number out of range) fails the part alone with one line, the rest of the
family is planned and the command exits 1.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from fingerplan.check import check_plan
from fingerplan.cli import main
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.single import find_part_grasps

REAL = Path(__file__).resolve().parents[1] / "data" / "real"
SWIVEL = Path(__file__).resolve().parents[1] / "data" / "wbk-swivel.toml"


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cad")
    out = {}
    # two parts side by side on one print plate, 37 mm apart
    block = trimesh.creation.box((30.0, 20.0, 10.0))
    rod = trimesh.creation.cylinder(radius=8.0, height=40.0).apply_translation([60.0, 0, 0])
    out["plate"] = folder / "plate.stl"
    trimesh.util.concatenate([block, rod]).export(out["plate"])
    out["block"] = folder / "block.stl"
    trimesh.creation.box((40.0, 30.0, 20.0)).export(out["block"])
    out["rod"] = folder / "rod.stl"
    spectrum_part("cylindrical", 4).export(out["rod"])
    # 1,001 one-millimetre cubes: more shells than the loader takes
    cubes = [
        trimesh.creation.box((1.0, 1.0, 1.0)).apply_translation(
            [2.0 * (i % 40), 2.0 * (i // 40), 0]
        )
        for i in range(1001)
    ]
    out["swarm"] = folder / "swarm.stl"
    trimesh.util.concatenate(cubes).export(out["swarm"])
    # a 2 mm cube whose lid sits 0.04 mm above its walls: closing the seam adds 2 % volume
    box = trimesh.creation.box((2.0, 2.0, 2.0))
    top = box.face_normals[:, 2] > 0.5
    lid = box.vertices.copy()
    lid[:, 2] += 0.04
    faces = box.faces.copy()
    faces[top] += len(box.vertices)
    out["gapped"] = folder / "gapped.stl"
    trimesh.Trimesh(np.vstack([box.vertices, lid]), faces, process=False).export(out["gapped"])
    out["tray"] = folder / "tray.stl"
    spectrum_part("hollow", 7).export(out["tray"])
    return out


def test_split_plans_each_body_as_its_own_part(capsys, files, tmp_path):
    code, out, err = _run(capsys, "plan", files["plate"], files["block"], "--json", "-")
    parts = {p["name"]: p for p in json.loads(out)["parts"]}
    assert code == 1 and parts["block"]["status"] == "gripped"
    assert parts["plate"]["status"] == "failed" and "--split" in parts["plate"]["reason"]
    assert "2 separate bodies" in parts["plate"]["reason"]
    plan = tmp_path / "plan.json"
    code, out, _ = _run(capsys, "plan", files["plate"], files["block"], "--split", "--json", plan)
    data = json.loads(plan.read_text())
    assert code == 0 and "plate#1" in out and "plate#2" in out
    parts = {p["name"]: p for p in data["parts"]}
    assert [(p["name"], p.get("body")) for p in data["parts"]] == [
        ("plate#1", 0),
        ("plate#2", 1),
        ("block", None),
    ]
    assert all(p["status"] == "gripped" for p in data["parts"])
    # the check loads each body of the file: the block is 10 mm high, the rod 16 mm
    assert parts["plate#1"]["grasp"]["width"] != parts["plate#2"]["grasp"]["width"]
    assert _run(capsys, "check", plan)[0] == 0
    # read back for the simulator, each body is itself (its mass; its own convex pieces)
    from fingerplan.physics.cell import read_cell

    cells = {name: read_cell(data, name) for name in ("plate#1", "plate#2")}
    for name, cell in cells.items():
        assert cell.mass == pytest.approx(parts[name]["mass"], rel=1e-6)
        assert cell.body == parts[name]["body"]
    assert cells["plate#1"].mass != pytest.approx(cells["plate#2"].mass, rel=0.01)
    parts["plate#1"]["body"] = 1
    problems = check_plan(data)
    assert any("plate#1" in p for p in problems), problems


def test_split_in_the_api_and_the_grasps_command(capsys, files):
    bodies = find_part_grasps(files["plate"], split=True)
    assert [b.name for b in bodies] == ["plate#1", "plate#2"] and [b.body for b in bodies] == [0, 1]
    assert all(b.status == "ok" for b in bodies)
    whole = find_part_grasps(files["block"], split=True)
    assert [b.name for b in whole] == ["block"] and whole[0].body is None
    code, out, _ = _run(capsys, "grasps", files["plate"], "--split", "--json")
    assert code == 0 and [d["part"] for d in json.loads(out)] == ["plate#1", "plate#2"]


def test_grasps_json_lists_every_stable_pose_and_each_method(capsys, files):
    code, out, _ = _run(capsys, "grasps", files["block"], "--json")
    data = json.loads(out)
    assert code == 0 and data["pose_index"] == 0
    poses = data["stable_poses"]
    assert [p["index"] for p in poses] == list(range(6))  # a box rests on any of its faces
    tilts = [p["tilt_angle_deg"] for p in poses]
    assert tilts == sorted(tilts, reverse=True)
    for pose in poses:
        assert set(pose) >= {"index", "normal", "tilt_angle_deg", "probability", "margin"}
        assert pose["margin"] > 0 and 0 < pose["probability"] <= 1
    assert sum(p["probability"] for p in poses) == pytest.approx(1.0, abs=1e-3)
    assert np.allclose(poses[0]["part_to_rest"], data["resting_pose"])
    assert all(g["method"] == "region" and g["inside"] is False for g in data["grasps"])


def test_pose_number_on_every_command(capsys, files):
    code, out, _ = _run(capsys, "grasps", files["block"], "--pose", "3", "--json")
    data = json.loads(out)
    assert code == 0 and data["pose_index"] == 3
    assert np.allclose(data["resting_pose"], data["stable_poses"][3]["part_to_rest"])
    code, out, _ = _run(capsys, "plan", files["block"], "--rank", "--pose", "3", "--json", "-")
    data = json.loads(out)
    assert code == 0 and data["ranked"] and all(r["pose"] == 3 for r in data["ranked"])
    code, out, _ = _run(capsys, "plan", files["block"], "--pose", "3", "--json", "-")
    data = json.loads(out)
    (part,) = data["parts"]
    assert code == 0 and part["stable_pose"]["index"] == 3 and part["stable_pose"]["among"] == 1
    assert check_plan(data) == []
    part["stable_pose"]["index"] = 4
    assert any("not stable pose 4" in p for p in check_plan(data))
    code, out, err = _run(capsys, "grasps", files["block"], "--pose", "9")
    assert code == 1 and "there is no pose 9: the part has 6 stable poses" in out + err
    # A negative number, or one beside --poses K, is a usage error.
    code, _, err = _run(capsys, "grasps", files["block"], "--pose", "-1")
    assert code == 2 and "a stable pose number is 0 or more" in err
    code, _, err = _run(capsys, "plan", files["block"], "--pose", "1", "--poses", "3")
    assert code == 2 and "give one of them" in err


def test_bad_input_fails_alone_through_the_command_line(capsys, files, tmp_path):
    plan = tmp_path / "plan.json"
    code, out, err = _run(
        capsys, "plan", files["block"], files["swarm"], files["gapped"], "--json", plan
    )
    data = json.loads(plan.read_text())
    parts = {p["name"]: p for p in data["parts"]}
    assert code == 1 and "Traceback" not in out + err
    assert parts["block"]["status"] == "gripped"
    for name, words in (
        ("swarm", "1,001 closed shells"),
        ("gapped", "would change the volume by"),
    ):
        assert parts[name]["status"] == "failed" and words in parts[name]["reason"]
        assert "\n" not in parts[name]["reason"]
        assert f"{name}: failed: " in out  # one line each in the summary
    assert _run(capsys, "check", plan)[0] == 0
    # a pose number out of range: that part fails, the others with the pose are planned
    code, out, _ = _run(capsys, "plan", files["block"], files["rod"], "--pose", "9", "--json", "-")
    parts = {p["name"]: p for p in json.loads(out)["parts"]}
    assert code == 1
    assert parts["block"]["status"] == "failed"
    assert parts["block"]["reason"].startswith("there is no pose 9: the part has 6 stable poses")
    assert parts["rod"]["status"] == "gripped" and parts["rod"]["stable_pose"]["index"] == 9


def test_the_cover_chooses_among_the_most_stable_poses(capsys, tmp_path):
    washer = REAL / "o2ac_washer.stl"
    peg = REAL / "isaac_rect_peg_12mm.obj"
    code, out, _ = _run(capsys, "plan", washer, peg, "--json", "-")
    parts = {p["name"]: p for p in json.loads(out)["parts"]}
    assert code == 1 and parts["o2ac_washer"]["status"] == "ungrippable"
    assert parts["o2ac_washer"]["reason"].startswith("too thin")
    assert "stable_pose" not in parts["isaac_rect_peg_12mm"]  # the default: as before
    plan = tmp_path / "plan.json"
    code, _, _ = _run(capsys, "plan", washer, peg, "--poses", "3", "--json", plan)
    data = json.loads(plan.read_text())
    parts = {p["name"]: p for p in data["parts"]}
    assert code == 0 and data["settings"]["poses"] == 3
    # lying flat it is too thin for the pads; standing on its rim it is gripped
    chosen = parts["o2ac_washer"]["stable_pose"]
    assert chosen["among"] == 3 and 0 < chosen["index"] < 3
    assert parts["o2ac_washer"]["grasp"]["width"] == pytest.approx(1.6, abs=0.01)
    assert parts["isaac_rect_peg_12mm"]["stable_pose"]["index"] == 0
    assert _run(capsys, "check", plan)[0] == 0
    data["parts"][0]["stable_pose"]["index"] = 0
    assert any("not stable pose 0" in p for p in check_plan(data))


def test_inside_grips_from_the_command_line(capsys, files, tmp_path):
    plan = tmp_path / "plan.json"
    code, _, _ = _run(
        capsys, "plan", files["tray"], "--kit", SWIVEL, "--grip", "inside", "--json", plan
    )
    data = json.loads(plan.read_text())
    (part,) = data["parts"]
    assert code == 0 and data["settings"]["grip"] == "inside"
    assert part["grasp"]["inside"] is True
    pads = {p["finger"]: p["normal"] for p in part["pads"]}
    assert pads == {"right": [1, 0, 0], "left": [-1, 0, 0]}  # facing outwards
    assert part["pre_grasp_jaw_x"] < part["jaw_x"]  # the jaws open to grip
    assert _run(capsys, "check", plan)[0] == 0
    code, out, _ = _run(capsys, "plan", files["tray"], "--kit", SWIVEL, "--json", "-")
    (part,) = json.loads(out)["parts"]
    assert code == 0 and "inside" not in part["grasp"]  # the paper's outside grip, as before
    code, _, err = _run(
        capsys, "plan", files["tray"], "--grip", "inside", "--model", "sequence", "--json", "-"
    )
    assert code == 2 and err.count("\n") == 1 and "sequence model" in err and "--grip" in err
