import json
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
import trimesh
import yourdfpy

from fingerplan.physics.export import ExportError, export


@pytest.fixture(scope="module")
def exported(family_plan_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    plan = family_plan_data
    part = plan["configurations"][0]["parts"][0]
    files = {}
    for fmt in ("mjcf", "urdf", "glb"):
        files[fmt] = export(plan, "K1", fmt, out / fmt)
        files[fmt + "+part"] = export(plan, "K1", fmt, out / (fmt + "-part"), part=part)
    return plan, part, files


def test_mjcf_compiles_with_the_jaws_and_modules(exported):
    plan, _, files = exported
    model = mujoco.MjModel.from_xml_path(str(files["mjcf"][0]))
    config = plan["configurations"][0]
    stroke = plan["gripper"]["stroke"] * 1e-3
    jaw = model.joint("jaw_right")
    assert jaw.type[0] == mujoco.mjtJoint.mjJNT_SLIDE
    np.testing.assert_allclose(jaw.range, [0.0, stroke])
    assert model.ngeom == 1 + len(config["right"]) + len(config["left"])
    half = plan["gripper"]["force_max"] / 2
    np.testing.assert_allclose(model.actuator("jaw_right").ctrlrange, [-half, half])
    assert model.neq == 1  # the jaws move together
    # Closed at qpos 0: the right jaw at jaw_closed_x.
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.body("jaw_right").xpos[0] == pytest.approx(plan["gripper"]["jaw_closed_x"] * 1e-3)


def test_mjcf_with_a_part_grips_it_at_the_grasp_keyframe(exported):
    plan, part, files = exported
    model = mujoco.MjModel.from_xml_path(str(files["mjcf+part"][0]))
    # MJCF text keeps six significant digits.
    assert model.body("part").mass[0] == pytest.approx(
        next(p for p in plan["parts"] if p["name"] == part)["mass"], rel=1e-5
    )
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("grasp").id)
    mujoco.mj_forward(model, data)
    entry = next(p for p in plan["parts"] if p["name"] == part)
    assert data.body("jaw_right").xpos[0] == pytest.approx(entry["jaw_x"] * 1e-3, rel=1e-5)
    np.testing.assert_allclose(data.body("part").xpos, np.asarray(entry["part_to_gripper"])[:3, 3]
                               * 1e-3, atol=1e-8)  # fmt: skip


def test_urdf_loads_in_mujoco_and_yourdfpy(exported):
    plan, _, files = exported
    path = files["urdf"][0]
    model = mujoco.MjModel.from_xml_path(str(path))  # MuJoCo compiles the URDF
    assert model.njnt == 2 and model.neq == 1  # the left jaw mimics the right
    robot = yourdfpy.URDF.load(str(path))
    right = robot.joint_map["jaw_right"]
    assert right.type == "prismatic"
    assert right.limit.lower == 0.0
    assert right.limit.upper == pytest.approx(plan["gripper"]["stroke"] * 1e-3)
    assert right.limit.effort == pytest.approx(plan["gripper"]["force_max"] / 2)
    assert robot.joint_map["jaw_left"].mimic.joint == "jaw_right"
    config = plan["configurations"][0]
    modules = [name for name, j in robot.joint_map.items() if j.type == "fixed"]
    assert len(modules) == len(config["right"]) + len(config["left"])
    for name, link in robot.link_map.items():
        if name.startswith(("right_", "left_")):
            assert link.inertial.mass > 0
            assert link.collisions[0].geometry.box is not None
    # The URDF's boxes are the plan's: at a part's grasp opening, the fingertip is where
    # the plan's boxes put it.
    entry = next(p for p in plan["parts"] if p.get("configuration") == "K1")
    opening = (entry["jaw_x"] - plan["gripper"]["jaw_closed_x"]) * 1e-3
    robot.update_cfg({"jaw_right": opening})
    k = len(config["right"]) - 1
    tip = f"right_{k}_{config['right'][-1]}"
    size = robot.link_map[tip].collisions[0].geometry.box.size
    centre = robot.get_transform(tip)[:3, 3]
    np.testing.assert_allclose(
        np.ravel(np.c_[centre - size / 2, centre + size / 2]),
        np.asarray(entry["boxes"]["right"][k]["box"]) * 1e-3,
        atol=1e-9,
    )


def test_urdf_with_a_part_writes_its_mesh(exported):
    _, _, files = exported
    urdf, mesh = files["urdf+part"][0], files["urdf+part"][1]
    assert mesh.suffix == ".stl" and mesh.is_file()
    robot = yourdfpy.URDF.load(str(urdf))
    assert robot.link_map["part"].visuals[0].geometry.mesh.filename == mesh.name
    model = mujoco.MjModel.from_xml_path(str(urdf))
    assert model.nmesh == 1
    tree = ET.parse(urdf)
    assert tree.getroot().tag == "robot"


def test_glb_is_a_scene(exported):
    _, _, files = exported
    scene = trimesh.load(files["glb+part"][0])
    assert "part" in scene.geometry
    meta = json.loads(files["glb"][-1].read_text())
    assert meta["format"] == "glb" and meta["configuration"] == "K1"


def test_unknown_configuration_or_part(family_plan, tmp_path):
    with pytest.raises(ExportError, match="no configuration 'K9'"):
        export(family_plan, "K9", "mjcf", tmp_path)
    with pytest.raises(ExportError, match="does not grip"):
        export(family_plan, "K1", "mjcf", tmp_path, part="nothing")
    with pytest.raises(ExportError, match="unknown format"):
        export(family_plan, "K1", "sdf", tmp_path)
