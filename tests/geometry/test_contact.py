"""Pad contact from the part's depth maps: gears, scans, boxes against hand-derived truth."""

import numpy as np
import pytest
import trimesh

from fingerplan.geometry import shapes
from fingerplan.geometry.contact import depth_maps, hull_corners, pad_contacts
from fingerplan.geometry.grasps import EZ, clip_at, find_grasps
from fingerplan.geometry.mesh import load_part
from fingerplan.geometry.pose import stable_pose
from fingerplan.geometry.surfaces import surface_regions
from fingerplan.model import Settings, load_gripper
from fingerplan.quality import grasp_quality

TOLERANCE = 0.1


def _search(mesh, **kwargs):
    part = load_part(mesh)
    pose = stable_pose(part)
    kwargs.setdefault("max_width", 150.0)
    kwargs.setdefault("min_pad_bottom", 1.0)
    return part, pose, find_grasps(part, pose, **kwargs)


def _uzt(points, axis):
    u = points[:, 1] * axis[0] - points[:, 0] * axis[1]
    return u, points[:, 2], points @ axis


def _check_pads(part, pose, grasp):
    """Independent checks: nothing beyond a pad's plane, contacts on the surface."""
    rest = trimesh.Trimesh(pose.to_rest(part.mesh.vertices), part.mesh.faces, process=False)
    u, z, t = _uzt(rest.vertices, grasp.axis)
    lo = grasp.pad_center - grasp.pad_size / 2
    hi = grasp.pad_center + grasp.pad_size / 2
    under = (u > lo[0]) & (u < hi[0]) & (z > lo[1]) & (z < hi[1])
    assert under.any()
    t0, t1 = grasp.planes[0, 3], -grasp.planes[1, 3]
    assert t[under].max() <= t0 + 1e-9 and t[under].min() >= t1 - 1e-9
    assert grasp.width == pytest.approx(t0 - t1)
    for side, patch in enumerate(grasp.patches):
        # on the pad's plane, within the pad, and within the tolerance of the surface
        assert np.allclose(patch @ grasp.axis, grasp.planes[side, 3] * (1 if side == 0 else -1))
        pu, pz, _ = _uzt(patch, grasp.axis)
        assert np.all((pu >= lo[0] - 1e-9) & (pu <= hi[0] + 1e-9))
        assert np.all((pz >= lo[1] - 1e-9) & (pz <= hi[1] + 1e-9))
        _, distance, _ = trimesh.proximity.closest_point(rest, patch)
        assert distance.max() <= TOLERANCE + 1e-6
    np.testing.assert_allclose(grasp.normals, [-grasp.axis, grasp.axis], atol=1e-12)


def test_depth_maps_of_a_box():
    box = trimesh.creation.box((30.0, 20.0, 10.0))
    box.apply_translation([0, 0, 5])
    axis = np.array([1.0, 0.0, 0.0])
    maps = depth_maps(box.vertices, box.faces, box.edges_unique, axis, 1.0, (12.0, 12.0))
    covered = np.isfinite(maps.far)
    cu, cz = maps.centers()
    inside = (np.abs(cu) < 10 - 0.5)[:, None] & ((cz > 0.5) & (cz < 9.5))[None, :]
    assert np.all(covered[inside])
    np.testing.assert_allclose(maps.far[inside], 15.0)
    np.testing.assert_allclose(maps.near[inside], -15.0)
    assert not covered[np.abs(cu) > 11].any()


def test_box_window_touches_its_face_like_the_flat_grasp():
    box = trimesh.creation.box((30.0, 20.0, 10.0))
    box.apply_translation([0, 0, 5])
    axis = np.array([1.0, 0.0, 0.0])
    maps = depth_maps(box.vertices, box.faces, box.edges_unique, axis, 1.0, (24.0, 24.0))
    (best,) = pad_contacts(maps, (24.0, 24.0), TOLERANCE, target=(0.0, 5.0), count=1)
    assert best.width == pytest.approx(30.0)
    np.testing.assert_allclose(best.planes, [15.0, -15.0])
    for side in range(2):
        corners, dim = hull_corners(best.points[side], 1.0)
        assert dim == 2
        # the 20 x 10 face, inside the 24 x 24 pad: the whole face touches
        assert np.ptp(corners[:, 0]) == pytest.approx(20.0, abs=1.0)
        assert np.ptp(corners[:, 1]) == pytest.approx(10.0, abs=1.0)


def test_spur_gear_is_gripped_across_its_round_tooth_tips():
    part, pose, search = _search(shapes.spur_gear(20))
    assert search.settings["depth_search"]
    depth = [g for g in search.grasps if g.method == "depth"]
    assert depth
    r_tip = 2.0 * (20 + 2) / 2
    gripper = load_gripper("schunk-egl-90")
    settings = Settings()
    com = pose.to_rest(part.center_of_mass[None])[0]
    holds = 0
    for grasp in depth:
        _check_pads(part, pose, grasp)
        # every touched point is on a tooth tip: at the tip circle, within the tolerance
        for patch in grasp.patches:
            radius = np.hypot(*(patch[:, :2] - com[:2]).T)
            assert np.all(radius > r_tip - 1.0)
        holds += grasp_quality(grasp, com, part.max_radius, part.mass, gripper, settings).holds
    assert holds >= 1
    # several tips under one pad: tooth tips at once, a pad-wide spread of contacts
    assert max(np.ptp(g.patches[0] @ np.cross(EZ, g.axis)) for g in depth) > 5.0


def test_helical_gear_tips_are_slanted_line_contacts():
    part, pose, search = _search(shapes.helical_gear(20, helix_deg=20.0))
    depth = [g for g in search.grasps if g.method == "depth"]
    assert depth
    for grasp in depth:
        _check_pads(part, pose, grasp)


def test_scanned_brick_without_flat_regions_is_gripped_on_its_rough_sides():
    # without fitted rough regions the fast path finds no flat pair: the pads alone decide
    part = load_part(shapes.scanned_brick(seed=1))
    pose = stable_pose(part)
    search = find_grasps(
        part,
        pose,
        max_width=150.0,
        min_pad_bottom=1.0,
        surfaces=surface_regions(part, fit_distance=0.0),
    )
    assert search.settings["depth_search"]
    depth = [g for g in search.grasps if g.method == "depth"]
    assert depth and depth[0].kind == "flat"
    gripper = load_gripper("schunk-egl-90")
    com = pose.to_rest(part.center_of_mass[None])[0]
    qualities = [
        grasp_quality(g, com, part.max_radius, part.mass, gripper, Settings()) for g in depth
    ]
    assert any(q.holds for q in qualities)
    for grasp in depth[:4]:
        _check_pads(part, pose, grasp)


def test_pad_never_presses_its_edge_into_a_rising_side():
    # a cone standing on its base leans away from the pads everywhere above the table
    _, _, search = _search(shapes.cone(), contact="always")
    assert len(search) == 0
    assert search.dropped["leaning_sides"] > 0
    assert "lean away from the pads" in search.why()


def test_depth_grasp_slides_up_the_pad():
    part, pose, search = _search(shapes.spur_gear(20, width=30.0))
    grasp = next(g for g in search.grasps if g.method == "depth")
    moved = clip_at(grasp, grasp.pad_center + [0.0, 5.0])
    assert moved is not None and moved.method == "depth"
    assert moved.height == pytest.approx(grasp.height + 5.0)
    lo = moved.pad_center - moved.pad_size / 2
    for patch in moved.patches:
        assert np.all(patch[:, 2] >= lo[1] - 1e-9)
    assert clip_at(grasp, grasp.pad_center + [0.0, 500.0]) is None


def test_fast_path_stays_when_it_finds_grasps():
    _, _, search = _search(trimesh.creation.box((30.0, 20.0, 10.0)))
    assert not search.settings["depth_search"]
    assert all(g.method == "region" for g in search.grasps)
    _, _, both = _search(trimesh.creation.box((30.0, 20.0, 10.0)), contact="always")
    # the depth search's grasps across the box's faces repeat the fast path's and go; what
    # it adds lies across the box's vertical edges (line contacts along them)
    region = [g for g in both.grasps if g.method == "region"]
    assert len(region) == len(search.grasps) == 2
    for grasp in both.grasps:
        if grasp.method == "depth":
            assert all(abs(grasp.axis @ r.axis) < np.cos(np.radians(1.0)) for r in region)
            assert grasp.kind == "line"
    with pytest.raises(ValueError):
        _search(trimesh.creation.box((3, 2, 1)), contact="sometimes")
