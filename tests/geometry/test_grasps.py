import math
from dataclasses import replace

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from fingerplan.geometry.grasps import (
    DROP_REASONS,
    clip_at,
    find_grasps,
    rank_grasps,
    soft_torsion,
)
from fingerplan.geometry.mesh import load_part
from fingerplan.geometry.pose import pose_from_matrix, stable_pose
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.geometry.surfaces import surface_regions


def _search(mesh, matrix=None, **kwargs):
    part = load_part(mesh)
    pose = stable_pose(part) if matrix is None else pose_from_matrix(part, matrix)
    return part, pose, find_grasps(part, pose, **kwargs)


def _check_grasp(grasp):
    axis = grasp.axis
    assert axis[2] == pytest.approx(0.0, abs=1e-12)
    assert np.linalg.norm(axis) == pytest.approx(1.0)
    # row 0 on the +axis side, normals into the part, points the width apart
    np.testing.assert_allclose(grasp.normals[0] @ axis, -1.0, atol=1e-3)
    np.testing.assert_allclose(grasp.normals[1] @ axis, 1.0, atol=1e-3)
    assert (grasp.points[0] - grasp.points[1]) @ axis == pytest.approx(grasp.width)
    np.testing.assert_allclose(grasp.points[:, 2], grasp.height)
    for patch in grasp.patches:
        assert patch.ndim == 2 and patch.shape[1] == 3
    # the pad centre and the patches lie in the contact planes
    for side in range(2):
        normal, offset = grasp.planes[side, :3], grasp.planes[side, 3]
        assert grasp.points[side] @ normal == pytest.approx(offset, abs=1e-6)
        np.testing.assert_allclose(grasp.patches[side] @ normal, offset, atol=1e-6)


def test_box_gives_its_two_horizontal_axis_pairs():
    part, pose, search = _search(trimesh.creation.box((30, 20, 10)))
    assert len(search) == 2
    assert search.dropped["not_horizontal"] == 1
    assert set(search.dropped) == set(DROP_REASONS)
    by_width = {round(g.width, 6): g for g in search.grasps}
    assert set(by_width) == {30.0, 20.0}
    across_x, across_y = by_width[30.0], by_width[20.0]
    np.testing.assert_allclose(np.abs(across_x.axis), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(np.abs(across_y.axis), [0, 1, 0], atol=1e-12)
    # pads centred at the centre of mass: 24 x 24 pad on a 20 x 10 and a 30 x 10 face
    for grasp, area in ((across_x, 200.0), (across_y, 240.0)):
        _check_grasp(grasp)
        assert grasp.kind == "flat"
        assert grasp.height == pytest.approx(5.0)
        np.testing.assert_allclose(grasp.contact_area, area)
        assert [len(p) for p in grasp.patches] == [4, 4]
        assert len(set(grasp.surface_ids.tolist())) == 2


def test_hexagonal_prism_standing_gives_three_axes():
    prism = trimesh.creation.cylinder(radius=20, height=10, sections=6)
    part, pose, search = _search(prism)
    assert abs(pose.support_normal[2]) == pytest.approx(1.0)
    assert len(search) == 3
    assert all(g.kind == "flat" for g in search.grasps)
    for grasp in search.grasps:
        _check_grasp(grasp)
        assert grasp.width == pytest.approx(2 * 20 * math.cos(math.pi / 6))
    angles = sorted(math.degrees(math.atan2(g.axis[1], g.axis[0])) % 180 for g in search.grasps)
    np.testing.assert_allclose(np.diff(angles), [60, 60], atol=1e-6)


def test_cylinder_standing_gives_line_contacts_along_z():
    part, pose, search = _search(spectrum_part("cylindrical", 5))
    lines = [g for g in search.grasps if g.kind == "line"]
    assert len(lines) == 1 and len(search) == 1
    grasp = lines[0]
    _check_grasp(grasp)
    radius = part.extents[0] / 2
    assert grasp.width == pytest.approx(2 * radius, rel=1e-6)
    for patch in grasp.patches:
        direction = patch[1] - patch[0]
        np.testing.assert_allclose(np.abs(direction / np.linalg.norm(direction)), [0, 0, 1])
        assert np.linalg.norm(direction) == pytest.approx(24.0)
    np.testing.assert_allclose(grasp.contact_length, 24.0)


def test_cylinder_lying_gives_line_contacts_along_its_axis():
    cylinder = trimesh.creation.cylinder(radius=10, height=60, sections=48)
    on_side = trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0])
    part, pose, search = _search(cylinder, on_side)
    kinds = sorted(g.kind for g in search.grasps)
    assert kinds == ["flat", "line"]
    line = next(g for g in search.grasps if g.kind == "line")
    _check_grasp(line)
    assert line.width == pytest.approx(20.0, rel=1e-6)
    assert line.height == pytest.approx(10.0, abs=0.03)  # axis height: tessellation 0.02 mm
    cylinder_axis = pose.rotation @ [0, 0, 1]
    for patch in line.patches:
        direction = patch[1] - patch[0]
        assert abs(direction @ cylinder_axis) == pytest.approx(24.0)
    # the flat end faces give a grasp across the length
    ends = next(g for g in search.grasps if g.kind == "flat")
    assert ends.width == pytest.approx(60.0)
    np.testing.assert_allclose(np.abs(ends.axis), np.abs(cylinder_axis), atol=1e-9)


def test_sphere_gives_point_contacts():
    part, pose, search = _search(spectrum_part("spherical", 5))
    assert [g.kind for g in search.grasps] == ["point"]
    grasp = search.grasps[0]
    _check_grasp(grasp)
    diameter = part.extents.max()
    assert grasp.width == pytest.approx(diameter, rel=1e-6)
    com = pose.to_rest(part.center_of_mass[None])[0]
    assert grasp.height == pytest.approx(com[2], abs=1e-6)
    assert [len(p) for p in grasp.patches] == [1, 1]


def test_width_limits():
    box = trimesh.creation.box((30, 20, 10))
    _, _, narrow = _search(box, max_width=25)
    assert [round(g.width) for g in narrow.grasps] == [20]
    assert narrow.dropped["too_wide"] == 1
    _, _, wide = _search(box, min_width=25)
    assert [round(g.width) for g in wide.grasps] == [30]
    assert wide.dropped["too_narrow"] == 1
    _, _, none = _search(box, max_width=10)
    assert len(none) == 0 and "too wide" in none.why()
    _, _, ball = _search(spectrum_part("spherical", 7), max_width=50)
    assert len(ball) == 0 and ball.dropped["too_wide"] == 1


def test_plate_larger_than_any_stroke(data_dir):
    part = load_part(data_dir / "meshes" / "plate_holes.STL")
    search = find_grasps(part, stable_pose(part), max_width=200)
    assert len(search) == 0
    assert search.dropped["too_wide"] >= 2  # the plate's edges, and pairs across its holes
    assert "too wide" in search.why()


def test_organic_part_without_flat_regions_says_why(data_dir):
    part = load_part(data_dir / "meshes" / "busted.STL")
    search = find_grasps(part, stable_pose(part), contact="never")
    assert len(search) == 0
    assert "2 mm^2" in search.why()
    # where the pads lie against this 12 mm blob they touch single points only
    search = find_grasps(part, stable_pose(part))
    assert search.settings["depth_search"] and len(search) == 0
    assert search.dropped["too_small_contact"] > 0


def test_machined_parts_have_grasps(data_dir):
    for name in ("angle_block.STL", "featuretype.STL", "idler_riser.STL"):
        part = load_part(data_dir / "meshes" / name, units="in")
        search = find_grasps(part, stable_pose(part))
        assert len(search) >= 1, name
        for grasp in search.grasps:
            _check_grasp(grasp)


def test_grasps_do_not_depend_on_how_the_file_is_placed(data_dir):
    rng = np.random.default_rng(2024)
    mesh = trimesh.load(data_dir / "meshes" / "angle_block.STL", force="mesh")
    mesh.apply_scale(25.4)
    reference = _summary(load_part(mesh.copy()))
    for _ in range(3):
        transform = np.eye(4)
        transform[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        transform[:3, 3] = rng.uniform(-500, 500, 3)
        moved = _summary(load_part(mesh.copy().apply_transform(transform)))
        assert moved["tilt"] == pytest.approx(reference["tilt"], abs=1e-6)
        assert moved["dropped"] == reference["dropped"]
        np.testing.assert_allclose(moved["widths"], reference["widths"], atol=1e-6)
        # pad positions come from a 1 mm raster where the exact optimum is not taken
        np.testing.assert_allclose(moved["areas"], reference["areas"], rtol=0.05, atol=0.5)


def _summary(part):
    pose = stable_pose(part)
    search = find_grasps(part, pose)
    return {
        "tilt": pose.tilt_angle_deg,
        "dropped": search.dropped,
        "widths": sorted(g.width for g in search.grasps),
        "areas": sorted(float(g.contact_area.sum()) for g in search.grasps),
    }


def test_pad_cannot_reach_a_wall_inside_a_narrow_cavity():
    # hollow-4's cavity is 19 mm wide: no room for the 25 mm fingertip behind the pad
    _, _, small = _search(spectrum_part("hollow", 4))
    assert small.dropped["pad_obstructed"] == 4
    assert sorted(round(g.width, 2) for g in small.grasps) == [23.89, 23.89]
    _, _, large = _search(spectrum_part("hollow", 7))
    walls = [g for g in large.grasps if g.width < 10]
    assert len(walls) == 4 and large.dropped["pad_obstructed"] == 0


def test_pad_stays_off_the_mushroom_cap():
    part, pose, search = _search(spectrum_part("mushroom", 1))
    cap_top = 0.25 * 6.0
    stem = min(search.grasps, key=lambda g: g.width)
    assert stem.kind == "line" and stem.width == pytest.approx(3.0, rel=1e-6)
    assert stem.pad_center[1] - 12.0 >= cap_top - 1e-6
    assert stem.contact_length[0] == pytest.approx(6.0 - cap_top)


def test_min_pad_bottom_lifts_the_pad():
    _, _, search = _search(trimesh.creation.box((30, 20, 10)), min_pad_bottom=1.0)
    for grasp in search.grasps:
        assert grasp.pad_center[1] - 12.0 >= 1.0 - 1e-6
    assert sorted(float(g.contact_area[0]) for g in search.grasps) == pytest.approx([180, 216])


def test_clip_at_slides_the_pad():
    _, _, search = _search(trimesh.creation.box((30, 20, 10)))
    grasp = next(g for g in search.grasps if round(g.width) == 20)
    raised = clip_at(grasp, [grasp.pad_center[0], 13.0])
    _check_grasp(raised)
    assert raised.height == pytest.approx(13.0)
    np.testing.assert_allclose(raised.contact_area, 216.0)
    assert raised.width == pytest.approx(grasp.width)
    assert clip_at(grasp, [0.0, 40.0]) is None  # the pad is above the part
    # centred at 21.9 the pad covers 0.1 mm of the 10 mm high face: 2.4 mm^2
    assert clip_at(grasp, [0.0, 21.9]).contact_area == pytest.approx([2.4, 2.4])
    assert clip_at(grasp, [0.0, 21.9], min_contact_area=10.0) is None


def test_clip_at_line_and_point():
    _, _, search = _search(spectrum_part("cylindrical", 5))
    line = search.grasps[0]
    top = line.pad_center[1]
    higher = clip_at(line, [0.0, top + 10.0])
    assert higher is not None and higher.height == pytest.approx(top + 10.0)
    assert clip_at(line, [0.0, 500.0]) is None
    _, _, balls = _search(spectrum_part("spherical", 5))
    ball = balls.grasps[0]
    assert clip_at(ball, ball.pad_center + [0, 11.0]) is not None
    assert clip_at(ball, ball.pad_center + [0, 13.0]) is None


def test_contacts_model():
    _, _, boxes = _search(trimesh.creation.box((30, 20, 10)))
    flat = boxes.grasps[0].contacts(mu=0.5)
    assert len(flat) == 8 and np.all(flat.torsional_mu == 0) and np.all(flat.mu == 0.5)
    assert flat.side.tolist() == [0] * 4 + [1] * 4
    np.testing.assert_allclose(flat.normals[:4], np.tile(boxes.grasps[0].normals[0], (4, 1)))
    _, _, cylinders = _search(spectrum_part("cylindrical", 5))
    line = cylinders.grasps[0].contacts()
    assert len(line) == 4
    np.testing.assert_allclose(line.torsional_mu, soft_torsion(0.3))
    assert soft_torsion(0.3) == pytest.approx(3 * math.pi / 16 * 0.3 * 0.25)
    # The holding check presses a line at the midpoints of 8 equal pieces, alike.
    grasp = cylinders.grasps[0]
    bed = grasp.holding_contacts()
    assert len(bed) == 16 and bed.side.tolist() == [0] * 8 + [1] * 8
    np.testing.assert_allclose(bed.weight, 1 / 8)
    np.testing.assert_allclose(bed.torsional_mu, soft_torsion(0.3))
    for side, patch in enumerate(grasp.patches):
        samples = bed.points[bed.side == side]
        np.testing.assert_allclose(samples.mean(axis=0), patch.mean(axis=0), atol=1e-9)
        step = np.linalg.norm(samples[1] - samples[0])
        assert step == pytest.approx(np.linalg.norm(patch[-1] - patch[0]) / 8)
    # flat and point grasps are pressed at their contacts
    box_grasp = boxes.grasps[0]
    np.testing.assert_allclose(box_grasp.holding_contacts(0.5).points, flat.points)
    _, _, balls = _search(spectrum_part("spherical", 5))
    assert len(balls.grasps[0].holding_contacts()) == 2
    point = balls.grasps[0].contacts(torsional_mu=0.5)
    assert len(point) == 2 and np.all(point.torsional_mu == 0.5)
    np.testing.assert_allclose(balls.grasps[0].contact_points(), balls.grasps[0].points)


def test_surfaces_are_reusable_across_poses():
    part = load_part(trimesh.creation.box((30, 20, 10)))
    surfaces = surface_regions(part)
    assert surfaces.n_regions == 6 and surfaces.curved == ()
    first = find_grasps(part, stable_pose(part), surfaces=surfaces)
    side = pose_from_matrix(part, trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    second = find_grasps(part, side, surfaces=surfaces)
    assert sorted(round(g.width) for g in first.grasps) == [20, 30]
    assert sorted(round(g.width) for g in second.grasps) == [10, 30]


# -- ranking ------------------------------------------------------------------------------


def _grasps_on(surface_pairs):
    _, _, search = _search(trimesh.creation.box((30, 20, 10)))
    template = search.grasps[0]
    return [replace(template, surface_ids=np.array(pair)) for pair in surface_pairs]


PAIRS = [(0, 1), (0, 2), (1, 3), (4, 5), (6, 7)]
EPSILON = [1.0, 0.9, 0.8, 0.5, 0.4]


def test_ranking_by_epsilon_alone():
    ranking = rank_grasps(_grasps_on(PAIRS), EPSILON, spread=1.0)
    assert ranking.order.tolist() == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(ranking.scores, EPSILON)


def test_ranking_spreads_over_surfaces():
    # after grasp 0 (surfaces 0, 1), grasps 1 and 2 reuse one surface each: halved
    ranking = rank_grasps(_grasps_on(PAIRS), EPSILON, spread=0.5)
    assert ranking.order.tolist() == [0, 3, 1, 2, 4]
    np.testing.assert_allclose(ranking.scores, [1.0, 0.5, 0.45, 0.4, 0.4])
    np.testing.assert_allclose(ranking.epsilon, [1.0, 0.5, 0.9, 0.8, 0.4])
    fresh_first = rank_grasps(_grasps_on(PAIRS), EPSILON, spread=0.0)
    assert fresh_first.order.tolist() == [0, 3, 4, 1, 2]
    top = rank_grasps(_grasps_on(PAIRS), EPSILON, top=3, spread=0.5)
    assert top.order.tolist() == [0, 3, 1] and len(top.grasps) == 3


def test_ranking_is_deterministic_and_handles_ties_and_nan():
    grasps = _grasps_on([(0, 1), (0, 1), (2, 3), (4, 5)])
    epsilon = [0.5, 0.5, np.nan, -0.1]
    first = rank_grasps(grasps, epsilon)
    again = rank_grasps(grasps, epsilon)
    assert first.order.tolist() == again.order.tolist() == [0, 1, 3, 2]
    with pytest.raises(ValueError):
        rank_grasps(grasps, [1.0])
    with pytest.raises(ValueError):
        rank_grasps(grasps, epsilon, spread=2.0)


def test_ranking_a_real_part_spreads_over_its_walls():
    _, _, search = _search(spectrum_part("hollow", 7))
    # a quality that prefers wide grasps: pure ranking starts with both wide ones, which
    # share no surface; the four wall grasps each share an outer wall with a wide one
    epsilon = [g.width for g in search.grasps]
    ranking = rank_grasps(search.grasps, epsilon, top=4, spread=0.5)
    used = [set(g.surface_ids.tolist()) for g in ranking.grasps]
    assert used[0].isdisjoint(used[1])
    assert len(set().union(*used)) > 4
