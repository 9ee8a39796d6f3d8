"""Fingertip inserts: parts flat pads cannot hold (or hold weakly) gripped with inserts.

The parts come from seeded generators: cones standing on their base, heavy balls, bevel
gears gripped across their teeth, and a flat block. Every insert is checked to be a single
watertight solid, clear of its part at the grasp, while closing and during the descent, by
FCL (triangle against triangle) and by the sampled re-check, which uses neither.
"""

from __future__ import annotations

import manifold3d as m3
import numpy as np
import pytest
import trimesh

from fingerplan.geometry import inserts as ig
from fingerplan.geometry.collision import meshes_collide
from fingerplan.geometry.grasps import find_grasps
from fingerplan.geometry.kinematics import forward_kinematics
from fingerplan.geometry.mesh import load_part
from fingerplan.geometry.pose import stable_pose
from fingerplan.inserts import (
    check_inserts,
    configuration_frames,
    design_inserts,
    design_part_insert,
    slice_grasp,
    write_inserts,
)
from fingerplan.model import (
    Configuration,
    InsertSpec,
    SequenceSet,
    Settings,
    load_gripper,
    load_kit,
)
from fingerplan.quality import grasp_quality

KIT = load_kit("wbk-paper")
GRIPPER = load_gripper("schunk-egl-90")
RIGHT = ("A", "B_2", "D")
SETTINGS = Settings()
REACH = float(KIT.tip.insert.size[:2].max()) / 2

# -- seeded part generators ----------------------------------------------------------------


def cone(seed: int) -> trimesh.Trimesh:
    """A cone presented with its axis along the gripping direction (in a fixture).

    The pads would meet its base and its apex: a disk against a point, no grasp.
    """
    rng = np.random.default_rng(seed)
    radius, height = rng.uniform(8.0, 9.4), rng.uniform(24.0, 32.0)
    mesh = trimesh.creation.cone(radius, height, sections=int(rng.integers(48, 96)))
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    mesh.apply_translation([-height / 2, 0.0, radius + 1.0])
    return mesh


def ball(seed: int) -> tuple[trimesh.Trimesh, float]:
    """A ball and a high density (g/cm^3): tungsten-heavy, held by pads at two points only."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(16.0, 20.0)
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    mesh.apply_translation([0.0, 0.0, radius])
    return mesh, float(rng.uniform(17.0, 19.3))


def bevel_gear(seed: int) -> trimesh.Trimesh:
    """A bevel gear standing on its small face: trapezoidal teeth on a cone frustum.

    Its teeth slope outwards towards the top, so no tooth face is vertical: no pad grasp.
    """
    rng = np.random.default_rng(seed)
    teeth = int(rng.integers(16, 24))
    root, tip = rng.uniform(16.0, 18.0), 0.0
    tip = root + rng.uniform(2.5, 3.5)
    points = []
    for k in range(teeth):
        base = 2 * np.pi * k / teeth
        step = 2 * np.pi / teeth
        for fraction, r in ((0.0, root), (0.2, tip), (0.45, tip), (0.65, root)):
            angle = base + fraction * step
            points.append([r * np.cos(angle), r * np.sin(angle)])
    section = m3.CrossSection([np.array(points)])
    height = rng.uniform(10.0, 14.0)
    solid = m3.Manifold.extrude(section, height, n_divisions=4, scale_top=(1.35, 1.35))
    return ig.to_trimesh(solid)


def block(seed: int) -> trimesh.Trimesh:
    """A flat block, larger than the pad on its gripped faces."""
    rng = np.random.default_rng(seed)
    size = [rng.uniform(36.0, 44.0), rng.uniform(30.0, 40.0), rng.uniform(26.0, 32.0)]
    mesh = trimesh.creation.box(size)
    mesh.apply_translation([0.0, 0.0, size[2] / 2])
    return mesh


# -- helpers --------------------------------------------------------------------------------


def _chains():
    config = Configuration(KIT, RIGHT[1:-1])
    return forward_kinematics(SequenceSet.from_configurations(KIT, [config]))


def _pad_quality(mesh, tmp_path, density=2.7, name="part"):
    """The best pad grasp's quality of a part, through the pads' own path (None: no grasp)."""
    path = tmp_path / f"{name}.stl"
    mesh.export(path)
    part = load_part(path, density=density)
    pose = stable_pose(part)
    search = find_grasps(part, pose, max_width=2 * GRIPPER.jaw_open_x)
    com = pose.part_to_rest[:3, :3] @ part.center_of_mass + pose.part_to_rest[:3, 3]
    scale = float(np.max(np.linalg.norm(part.mesh.vertices - part.center_of_mass, axis=1)))
    best = None
    for grasp in search.grasps:
        q = grasp_quality(grasp, com, scale, part.mass, GRIPPER, SETTINGS)
        if best is None or (q.holds, q.epsilon_lower) > (best.holds, best.epsilon_lower):
            best = q
    return best, part


def _insert(mesh, height, density=2.7, name="part"):
    chains = _chains()
    grasp = slice_grasp(mesh, height, chains, GRIPPER, REACH)
    assert not isinstance(grasp, str), grasp
    volume = mesh.volume
    mass = volume * density * 1e-6
    com = mesh.center_mass
    scale = float(np.max(np.linalg.norm(mesh.vertices - com, axis=1)))
    frames = configuration_frames(KIT, RIGHT)
    result = design_part_insert(
        name,
        mesh,
        grasp["part_to_gripper"],
        np.eye(4),
        grasp["jaw_x"],
        grasp["pre_grasp_jaw_x"],
        grasp["width"],
        frames,
        KIT,
        GRIPPER,
        SETTINGS,
        mass=mass,
        center_of_mass=com,
        torque_scale=scale,
    )
    return result, grasp, mass, com, scale


def _assert_clear(result):
    """FCL: the insert meets the part neither at the grasp (beyond touching) nor moving."""
    for k in range(2):
        shaped, part = result.inserts[k], result.imprints.imprints[k].part
        assert shaped.mesh.is_watertight and shaped.mesh.is_volume
        assert len(shaped.solid.decompose()) == 1
        travel = result.grasp.travel
        # Closing: the part comes from the pre-grasp opening to half the contact tolerance
        # short of the grasp (at the grasp it touches the insert: an FCL collision).
        start = SETTINGS.contact_tolerance / 2
        closing = np.outer(np.linspace(start, travel, 12), [0.0, 0.0, 1.0])
        descent = travel * np.array([0.0, 0.0, 1.0]) + np.outer(
            np.linspace(0.0, 60.0, 25), result.grasp.descent[k]
        )
        hits = meshes_collide(
            shaped.mesh.vertices,
            shaped.mesh.faces,
            part.vertices,
            part.faces,
            np.vstack([closing, descent[1:]]),
        )
        assert not hits.any(), np.flatnonzero(hits)


def _plan(name, mesh, grasp, mass, com, scale, file):
    """A one-part plan.json as `fingerplan plan` writes it (the fields inserts read)."""
    pad = _chains().pad_center[0]
    return {
        "kit": {"name": KIT.name, "file": KIT.path},
        "gripper": {"name": GRIPPER.name, "file": GRIPPER.path},
        "settings": SETTINGS.to_dict(),
        "configurations": [
            {"id": "K1", "right": list(RIGHT), "left": list(RIGHT), "parts": [name]}
        ],
        "objective": {"gripped": 1, "configurations": 1},
        "parts": [
            {
                "name": name,
                "file": str(file),
                "status": "gripped",
                "configuration": "K1",
                "part_to_gripper": np.asarray(grasp["part_to_gripper"]).tolist(),
                "pose": np.eye(4).tolist(),
                "jaw_x": grasp["jaw_x"],
                "pre_grasp_jaw_x": grasp["pre_grasp_jaw_x"],
                "mass": mass,
                "center_of_mass": np.asarray(com).tolist(),
                "grasp": {"width": grasp["width"], "torque_scale": scale},
                "pads": [
                    {"finger": "right", "center": [grasp["jaw_x"] + pad[0], pad[1], pad[2]]},
                    {"finger": "left", "center": [-(grasp["jaw_x"] + pad[0]), pad[1], pad[2]]},
                ],
            }
        ],
    }


# -- tests ----------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_cone_has_no_pad_grasp_but_holds_in_inserts(seed, tmp_path):
    mesh = cone(seed)
    pads, _part = _pad_quality(mesh, tmp_path)
    assert pads is None or not pads.holds
    height = float(mesh.bounds[1, 2] + mesh.bounds[0, 2]) / 2  # on the axis
    result, grasp, mass, com, scale = _insert(mesh, height)
    assert result.ok, result.reason
    assert result.quality.holds and result.quality.epsilon_lower > 0
    assert np.all(result.contact_area > 20.0)
    _assert_clear(result)
    # The whole path: plan.json -> inserts -> STL files -> the sampled re-check.
    file = tmp_path / "cone.stl"
    mesh.export(file)
    plan = _plan("cone", mesh, grasp, mass, com, scale, file)
    design = design_inserts(plan, {"cone": mesh})
    assert design.parts["cone"].status == "insert"
    written = write_inserts(design, plan, tmp_path / "out")
    assert len(written["stls"]) == 2
    assert check_inserts(written["plan"]) == []


@pytest.mark.slow
def test_heavy_ball_holds_with_a_higher_margin(tmp_path):
    mesh, density = ball(3)
    pads, part = _pad_quality(mesh, tmp_path, density=density)
    assert pads is not None  # pads find the two-point grasp ...
    result, *_ = _insert(mesh, float(mesh.bounds[1, 2]) / 2, density=density)
    assert result.ok, result.reason
    # ... but the insert's patches hold with a larger epsilon and less force.
    assert result.quality.epsilon_lower > pads.epsilon_upper
    assert result.quality.required_force < pads.required_force
    _assert_clear(result)


@pytest.mark.slow
def test_bevel_gear_across_its_teeth(tmp_path):
    mesh = bevel_gear(7)
    pads, _part = _pad_quality(mesh, tmp_path)
    result, *_ = _insert(mesh, REACH + 1.5)
    assert result.ok, result.reason
    assert result.quality.holds
    if pads is not None:
        assert result.quality.epsilon_lower >= pads.epsilon_lower
    _assert_clear(result)


def test_flat_block_keeps_at_least_the_pad_area(tmp_path):
    mesh = block(5)
    result, *_ = _insert(mesh, float(mesh.bounds[1, 2]) / 2)
    assert result.ok, result.reason
    pad_area = float(np.prod(KIT.tip.pad_size))  # the block's faces cover the whole pad
    assert np.all(result.contact_area >= pad_area - 1e-6), result.contact_area
    _assert_clear(result)


def test_insert_frames_put_the_blank_on_the_pads():
    chains = _chains()
    frames = configuration_frames(KIT, RIGHT)
    poses = frames.insert_to_gripper(20.0)
    pad = chains.pad_center[0]
    assert np.allclose(poses[0, :3, 3], [20.0 + pad[0], pad[1], pad[2]])
    assert np.allclose(poses[1, :3, 3], [-(20.0 + pad[0]), pad[1], pad[2]])
    # Each blank's z axis points at the other finger; both frames are rotations.
    assert np.allclose(poses[0, :3, 2], [-1, 0, 0]) and np.allclose(poses[1, :3, 2], [1, 0, 0])
    for k in range(2):
        assert np.isclose(np.linalg.det(poses[k, :3, :3]), 1.0)


def test_keepout_that_swallows_the_contact_is_reported(tmp_path):
    spec = KIT.tip.insert
    swallowing = InsertSpec(
        size=spec.size,
        keepouts=[[0.0, 0.0, 20.0, spec.thickness - spec.min_wall]],
        min_wall=spec.min_wall,
        clearance=spec.clearance,
        density=spec.density,
    )
    from dataclasses import replace

    kit = replace(KIT, tip=replace(KIT.tip, insert=swallowing))
    mesh = block(5)
    chains = _chains()
    grasp = slice_grasp(mesh, 14.0, chains, GRIPPER, REACH)
    result = design_part_insert(
        "block",
        mesh,
        grasp["part_to_gripper"],
        np.eye(4),
        grasp["jaw_x"],
        grasp["pre_grasp_jaw_x"],
        grasp["width"],
        configuration_frames(kit, RIGHT),
        kit,
        GRIPPER,
        SETTINGS,
        mass=0.1,
        center_of_mass=mesh.center_mass,
        torque_scale=30.0,
    )
    assert not result.ok
    assert "keep-out" in result.reason


def test_sampled_check_finds_a_part_entering_an_insert(tmp_path):
    import json

    mesh = block(5)
    height = float(mesh.bounds[1, 2]) / 2
    result, grasp, mass, com, scale = _insert(mesh, height)
    file = tmp_path / "block.stl"
    mesh.export(file)
    plan = _plan("block", mesh, grasp, mass, com, scale, file)
    design = design_inserts(plan, {"block": mesh})
    written = write_inserts(design, plan, tmp_path / "out")
    assert check_inserts(written["plan"]) == []
    # The right insert replaced by the uncut blank (its volume stated): the block, which
    # sits in the insert, is inside it at the grasp and while the jaws open.
    data = json.loads(written["plan"].read_text())
    entry = data["inserts"][0]
    lo, hi = ig.blank_box(KIT.tip.insert)
    blank = trimesh.creation.box(bounds=[lo, hi])
    blank.apply_transform(np.asarray(entry["insert_to_tip"], float))
    blank.export(tmp_path / "out" / entry["file"])
    entry["volume"] = float(blank.volume)
    written["plan"].write_text(json.dumps(data))
    problems = check_inserts(written["plan"])
    assert any("enters the insert at the grasp" in p for p in problems), problems
    assert any("enters the insert closing" in p for p in problems), problems


def test_blank_too_small_for_the_contact_is_reported():
    from dataclasses import replace

    spec = KIT.tip.insert
    tiny = InsertSpec(
        size=[1.2, 1.2, spec.thickness],
        keepouts=np.zeros((0, 4)),
        min_wall=spec.min_wall,
        clearance=spec.clearance,
        density=spec.density,
    )
    kit = replace(KIT, tip=replace(KIT.tip, insert=tiny))
    mesh = cone(0)
    height = float(mesh.bounds[1, 2] + mesh.bounds[0, 2]) / 2
    grasp = slice_grasp(mesh, height, _chains(), GRIPPER, 0.6)
    result = design_part_insert(
        "cone",
        mesh,
        grasp["part_to_gripper"],
        np.eye(4),
        grasp["jaw_x"],
        grasp["pre_grasp_jaw_x"],
        grasp["width"],
        configuration_frames(kit, RIGHT),
        kit,
        GRIPPER,
        SETTINGS,
        mass=0.05,
        center_of_mass=mesh.center_mass,
        torque_scale=30.0,
    )
    assert not result.ok
    assert "touches the part over" in result.reason, result.reason
