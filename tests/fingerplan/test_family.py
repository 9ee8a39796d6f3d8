import copy
import json

import numpy as np
import pytest

from fingerplan.check import check_plan
from fingerplan.family import plan_family
from fingerplan.model import Settings


def test_plan_grips_the_family_and_passes_the_checker(small_plan):
    plan = small_plan
    assert plan.status == "OPTIMAL"
    assert plan.gripped == 5
    assert 1 <= len(plan.configurations) <= 5
    assert check_plan(plan) == []
    data = plan.to_dict()
    for part in data["parts"]:
        assert part["status"] == "gripped"
        for key in ("grasp", "part_to_gripper", "jaw_x", "table_z", "pads", "boxes", "utility"):
            assert key in part
        g = part["grasp"]
        for key in ("points", "normals", "width", "contacts", "torque_scale", "epsilon"):
            assert key in g
        assert np.shape(g["points"]) == (2, 3) and np.shape(part["part_to_gripper"]) == (4, 4)
    assert data["solver"]["oracle_calls"] > 0
    assert [p["configurations"] for p in data["pareto"]][:2] == [1, 2]


def _mutated(plan_dict, edit):
    data = copy.deepcopy(plan_dict)
    edit(data)
    return check_plan(data)


def test_checker_finds_what_is_wrong(small_plan):
    data = small_plan.to_dict()

    def move_box(d):
        d["parts"][0]["boxes"]["right"][1]["box"][0] += 5.0

    def jaw_out_of_stroke(d):
        d["parts"][0]["jaw_x"] = 500.0

    def part_into_fingers(d):
        # Slide the part sideways: the pads are no longer on its grasp points.
        d["parts"][0]["part_to_gripper"][0][3] += 8.0

    def drop_a_part(d):
        d["parts"][1]["status"] = "ungrippable"
        d["parts"][1]["reason"] = ""

    def break_kit_counts(d):
        d["configurations"][0]["right"] = ["A", "B_3", "B_3", "D"]

    def mirror_wrong(d):
        d["configurations"][0]["left"] = list(reversed(d["configurations"][0]["left"]))

    def floor_not_the_grippers(d):
        d["holding_model"]["force_floor"] = 1.0

    def grip_below_the_floor(d):
        d["parts"][0]["grasp"]["gripping_force"] = d["parts"][0]["grasp"]["required_force"]

    def torsion_not_the_settings(d):
        d["holding_model"]["torsional_mu"] *= 2

    def needs_more_than_the_gripper(d):
        d["parts"][0]["grasp"]["required_force"] = 1e4

    for edit, words in (
        (move_box, "boxes differ"),
        (jaw_out_of_stroke, "outside the stroke"),
        (part_into_fingers, "grasp points"),
        (drop_a_part, "without a reason"),
        (break_kit_counts, "more B_3"),
        (mirror_wrong, "mirrored"),
        (floor_not_the_grippers, "force floor"),
        (grip_below_the_floor, "gripping force"),
        (torsion_not_the_settings, "torsional_mu"),
        (needs_more_than_the_gripper, "more than the gripper"),
    ):
        problems = _mutated(data, edit)
        assert any(words in p for p in problems), (edit.__name__, problems)


def test_checker_sees_a_collision_from_the_mesh(small_plan):
    data = small_plan.to_dict()
    part = data["parts"][0]
    # Put the part 6 mm further into the right finger along x and the right pad with it:
    # the pad still touches, but the fingertip box now cuts through the part.
    part["part_to_gripper"][0][3] += 6.0
    problems = check_plan(data)
    assert any("meets the part" in p or "grasp points" in p for p in problems)


def test_checker_holds_every_face_but_the_pads_to_the_part_clearance(small_plan):
    import trimesh

    data = small_plan.to_dict()
    assert data["settings"]["part_clearance"] == 0.5
    part = data["parts"][0]
    # a speck of the part 0.2 mm below the right fingertip's end face, off the part itself
    tip = np.asarray(part["boxes"]["right"][-1]["box"])
    speck = trimesh.creation.box([2.0, 2.0, 0.5])
    speck.apply_translation([tip[:2].mean(), tip[2:4].mean(), tip[5] + 0.45])
    speck.apply_transform(np.linalg.inv(np.asarray(part["part_to_gripper"])))
    own = trimesh.load(part["file"], force="mesh")
    meshes = {p["name"]: trimesh.load(p["file"], force="mesh") for p in data["parts"]}
    meshes[part["name"]] = trimesh.util.concatenate([own, speck])
    problems = check_plan(data, meshes=meshes)
    assert any(part["name"] in p and "meets the part" in p for p in problems), problems
    # a plan from before the clearance: touching within the contact tolerance only
    del data["settings"]["part_clearance"]
    assert check_plan(data, meshes=meshes) == []


def test_plan_states_its_holding_model(small_plan):
    data = small_plan.to_dict()
    model = data["holding_model"]
    assert model["name"] == "rigid-pad/elliptic"
    assert model["force_floor"] == data["gripper"]["force_min"] == 50.0
    assert model["torsional_mu"] == pytest.approx(3 * np.pi / 16 * 0.3 * 0.25)
    for part in data["parts"]:
        grasp = part["grasp"]
        assert grasp["gripping_force"] == max(grasp["required_force"], 50.0)
    assert check_plan(data) == []
    # Each pad grasp's required force is solved again from its contacts.
    tampered = copy.deepcopy(data)
    grasp = tampered["parts"][0]["grasp"]
    grasp["required_force"] *= 0.9
    assert any("(solved again)" in p for p in check_plan(tampered))
    model["line_samples"] = 2  # a model this version does not compute
    assert any("holding model: line_samples 2" in p for p in check_plan(data))


def test_plan_json_is_valid_json_and_stable(small_plan):
    text = small_plan.to_json(timings=False)
    assert json.loads(text)["schema"] == 1
    assert text == small_plan.to_json(timings=False)
    assert "seconds" not in text


@pytest.mark.slow
def test_same_plan_for_other_worker_counts(small_family, quick, small_plan):
    other = plan_family(small_family, "schunk-egl-90", "wbk-paper", quick.replace(workers=1))
    a = json.loads(small_plan.to_json(timings=False))
    b = json.loads(other.to_json(timings=False))
    a["settings"].pop("workers"), b["settings"].pop("workers")
    assert _diff(a, b) == []


def test_empty_family():
    plan = plan_family([], "schunk-egl-90", "wbk-paper", Settings(time_limit=5))
    assert plan.gripped == 0 and plan.parts == () and plan.configurations == ()
    assert check_plan(plan) == []


def test_bad_parts_do_not_lose_the_others(small_family, quick, tmp_path, data_dir):
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"this is not a mesh at all")
    soup = data_dir / "meshes" / "soup.stl"
    plan = plan_family([junk, small_family[0], soup], "schunk-egl-90", "wbk-paper", quick)
    status = {p.name: (p.status, p.reason) for p in plan.parts}
    assert status["junk"][0] == "failed" and status["junk"][1]
    assert status["soup"][0] == "failed" and "volume" in status["soup"][1]
    assert status[small_family[0].stem][0] == "gripped"
    assert check_plan(plan) == []


def test_family_with_no_grippable_part(tmp_path, quick):
    import trimesh

    # A 400 mm block is wider than any configuration opens.
    big = trimesh.creation.box((400, 400, 30))
    path = tmp_path / "big.stl"
    big.export(path)
    plan = plan_family([path], "schunk-egl-90", "wbk-paper", quick)
    (part,) = plan.parts
    assert part.status == "ungrippable" and "wide" in part.reason
    assert plan.configurations == ()


def test_time_limit_too_short_still_returns_a_plan(small_family):
    plan = plan_family(small_family, "schunk-egl-90", "wbk-paper", Settings(time_limit=0.01))
    assert len(plan.parts) == 5
    assert plan.status in ("FEASIBLE", "NO_SOLUTION", "OPTIMAL")
    assert check_plan(plan) == []


def test_kit_that_reaches_no_grasp(tmp_path, small_family, quick):
    from fingerplan.model.catalog import catalog_dir

    # Only very long straight modules: every finger breaks the projection limit.
    text = (catalog_dir() / "wbk-table2.toml").read_text()
    start = text.index("[modules.B_2]")
    long_only = text[:start] + (
        '[modules.L]\nkind = "straight"\nsize = [25.0, 25.0, 200.0]\n'
        "output_position = [0.0, 0.0, 200.0]\noutput_rotation = []\ncount = 1\n"
    )
    kit = tmp_path / "long.toml"
    kit.write_text(long_only)
    plan = plan_family(small_family[:2], "schunk-egl-90", kit, quick)
    # A-D (no module) is still possible: short parts are gripped by it, nothing else.
    for c in plan.configurations:
        assert c.configuration.sequence == ()
    assert check_plan(plan) == []


def _diff(x, y, path=""):
    if type(x) is not type(y):
        return [f"{path}: {x!r} != {y!r}"]
    if isinstance(x, dict):
        return [
            d for k in sorted(set(x) | set(y)) for d in _diff(x.get(k), y.get(k), f"{path}/{k}")
        ]
    if isinstance(x, list):
        if len(x) != len(y):
            return [f"{path}: {len(x)} items != {len(y)}"]
        return [
            d
            for i, (u, v) in enumerate(zip(x, y, strict=True))
            for d in _diff(u, v, f"{path}[{i}]")
        ]
    return [] if x == y else [f"{path}: {x!r} != {y!r}"]


def test_parts_of_the_same_name_are_named_apart_and_the_plan_checks(tmp_path):
    from fingerplan.geometry.spectrum import spectrum_part
    from fingerplan.pipeline import as_tasks

    for folder, (kind, size) in {"a": ("flat", 3), "b": ("cylindrical", 4)}.items():
        (tmp_path / folder).mkdir()
        spectrum_part(kind, size).export(tmp_path / folder / "x.stl")
    files = [tmp_path / "a" / "x.stl", tmp_path / "b" / "x.stl", tmp_path / "b" / "x.stl"]
    plan = plan_family(files, "schunk-egl-90", "wbk-paper", Settings(time_limit=10))
    assert [p.name for p in plan.parts] == ["a/x", "b/x", "b/x (2)"]
    assert plan.gripped == 3 and check_plan(plan.to_dict()) == []
    # Parts given in memory under one name are numbered.
    mesh = spectrum_part("flat", 3)
    named = as_tasks([("p", b"solid"), ("p", b"solid"), mesh, mesh])
    assert [t.name for t in named] == ["p", "p (2)", "flat-3", "flat-3 (2)"]
