"""Inside grips: pads facing outwards between inner walls, jaws opening to grip."""

import numpy as np
import pytest

from fingerplan.geometry.checks import check_chains, facing_outwards
from fingerplan.geometry.grasps import find_grasps
from fingerplan.geometry.kinematics import forward_kinematics
from fingerplan.geometry.mesh import load_part
from fingerplan.geometry.placement import PLACEMENT_RULES, GraspFrame, place_part
from fingerplan.geometry.pose import stable_pose
from fingerplan.geometry.spectrum import characteristic_size, spectrum_part
from fingerplan.model import InputError, Settings, load_gripper, load_kit
from fingerplan.model.sequences import enumerate_sequences
from fingerplan.pipeline import as_task, grasp_stage, width_range


@pytest.fixture(scope="module")
def tray():
    part = load_part(spectrum_part("hollow", 7), name="hollow-7")
    return part, stable_pose(part)


@pytest.fixture(scope="module")
def swivel(data_dir):
    kit = load_kit(data_dir / "wbk-swivel.toml")
    gripper = load_gripper("schunk-egl-90")
    chains = forward_kinematics(enumerate_sequences(kit))
    return kit, gripper, chains


def _search(tray, grip):
    part, pose = tray
    return find_grasps(part, pose, max_width=220.0, min_pad_bottom=1.0, grip=grip)


def test_inner_walls_of_a_tray_give_inside_grasps(tray):
    c = characteristic_size(7)
    inner = c - 2 * 0.1 * c
    inside = _search(tray, "inside")
    assert len(inside) == 2 and all(g.inside for g in inside.grasps)
    for grasp in inside.grasps:
        assert grasp.width == pytest.approx(inner, rel=1e-6)
        # the pads press outwards: row 0 (the +axis pad) pushes along +axis
        np.testing.assert_allclose(grasp.normals, [grasp.axis, -grasp.axis], atol=1e-9)
        assert (grasp.points[0] - grasp.points[1]) @ grasp.axis == pytest.approx(inner)
        # the pads stay above the tray's floor, 0.1 c thick
        assert grasp.pad_center[1] - grasp.pad_size[1] / 2 >= 0.1 * c - 1e-6
    # wall thickness pairs are outside grips, not searched here
    assert inside.dropped["external"] > 0
    outside = _search(tray, "outside")
    assert not any(g.inside for g in outside.grasps) and outside.dropped["internal"] > 0
    both = _search(tray, "both")
    assert len(both) == len(inside) + len(outside)


def test_pad_direction_rules(swivel):
    kit, gripper, chains = swivel
    outward = facing_outwards(chains)
    assert 0 < outward.sum() < len(chains)
    counts = {
        g: int(check_chains(chains, gripper, grip=g).valid.sum())
        for g in ("outside", "inside", "both")
    }
    assert counts["both"] == counts["outside"] + counts["inside"] and counts["inside"] > 0
    inside = chains.subset(check_chains(chains, gripper, grip="inside").valid)
    assert facing_outwards(inside).all()
    # wbk-paper has no module that turns the fingertip round: no inside grip at all
    paper = forward_kinematics(enumerate_sequences(load_kit("wbk-paper")))
    assert check_chains(paper, gripper, grip="inside").valid.sum() == 0
    with pytest.raises(ValueError):
        check_chains(chains, gripper, grip="sideways")


def test_inside_grasp_is_placed_opening_the_jaws(tray, swivel):
    part, pose = tray
    kit, gripper, chains = swivel
    both = chains.subset(check_chains(chains, gripper, grip="both").valid)
    grasp = _search(tray, "inside").grasps[0]
    frame = GraspFrame.build(
        pose.to_rest(part.mesh.vertices),
        part.mesh.faces,
        grasp.points,
        grasp.axis,
        grasp.width,
        pose.to_rest(part.center_of_mass[None])[0],
        part.mass,
        inside=True,
    )
    placed = place_part(both, frame, gripper)
    outward = facing_outwards(both)
    code = PLACEMENT_RULES.index("pad_direction") + 1
    assert np.all(placed.reason[~outward] == code)
    assert np.all(placed.reason[outward] != code)
    ok = placed.ok
    assert ok.any(), placed.counts()
    # nearly closed on the way in, opening by the pre-grasp margin to grip
    np.testing.assert_allclose(placed.travel[ok], 5.0)
    assert np.all(placed.pre_jaw_x[ok] < placed.jaw_x[ok])
    # an outside grasp is refused by every outward-facing configuration
    outside = _search(tray, "outside").grasps[1]
    frame = GraspFrame.build(
        pose.to_rest(part.mesh.vertices),
        part.mesh.faces,
        outside.points,
        outside.axis,
        outside.width,
        pose.to_rest(part.center_of_mass[None])[0],
        part.mass,
    )
    placed = place_part(both, frame, gripper, collide=False)
    assert np.all(placed.reason[outward] == code)


def test_inside_grip_setting_reaches_the_grasp_stage(tray, swivel, tmp_path):
    kit, gripper, chains = swivel
    valid = chains.subset(check_chains(chains, gripper, grip="inside").valid)
    path = tmp_path / "tray.stl"
    spectrum_part("hollow", 7).export(path)
    stage = grasp_stage(
        as_task(path),
        gripper,
        kit.tip.pad_size,
        width_range(valid, gripper),
        Settings(grip="inside"),
    )
    assert stage.status == "ok"
    assert all(r.grasp.inside for r in stage.grasps)
    assert all(r.quality.holds for r in stage.grasps)
    with pytest.raises(InputError):
        Settings(grip="sideways")
