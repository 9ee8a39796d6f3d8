import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from fingerplan.geometry import shapes
from fingerplan.geometry.mesh import PartError, load_part
from fingerplan.geometry.pose import (
    HULL_ANGLE_DEG,
    pick_pose,
    pose_from_matrix,
    rotation_to_table,
    stable_pose,
    stable_poses,
)
from fingerplan.geometry.spectrum import SECTIONS, characteristic_size, spectrum_part

DATA = Path(__file__).parents[1] / "data" / "real"


def _part(mesh, name="part"):
    return load_part(mesh, name=name)


def _check_resting(part, pose):
    rest = pose.to_rest(part.mesh.vertices)
    assert rest[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    com = pose.to_rest(part.center_of_mass[None])[0]
    np.testing.assert_allclose(com[:2], 0.0, atol=1e-9)
    rotation = pose.rotation
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(rotation @ pose.support_normal, [0, 0, -1], atol=1e-9)
    return rest


def test_box_rests_on_its_largest_face():
    part = _part(trimesh.creation.box((30, 20, 10)))
    pose = stable_pose(part)
    assert abs(pose.support_normal[2]) == pytest.approx(1.0)
    assert pose.tilt_angle_deg == pytest.approx(math.degrees(math.atan2(10, 5)))
    assert not pose.given
    np.testing.assert_allclose(pose.support_normal, [0, 0, -1])  # ties prefer -z
    np.testing.assert_allclose(pose.rotation, np.eye(3))  # already resting: axes kept
    rest = _check_resting(part, pose)
    assert rest[:, 2].max() == pytest.approx(10.0)
    assert len(pose.candidates) == 6 and all(c.allowed for c in pose.candidates)
    tilts = [c.tilt_angle_deg for c in pose.candidates]
    assert tilts == sorted(tilts, reverse=True)


def test_rotated_box_still_rests_on_its_largest_face():
    rng = np.random.default_rng(7)
    rotation = Rotation.random(random_state=rng).as_matrix()
    mesh = trimesh.creation.box((30, 20, 10))
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = rng.uniform(-100, 100, 3)
    part = _part(mesh.apply_transform(transform))
    pose = stable_pose(part)
    assert abs(pose.support_normal @ rotation[:, 2]) == pytest.approx(1.0)
    rest = _check_resting(part, pose)
    assert np.ptp(rest[:, 2]) == pytest.approx(10.0)


@pytest.mark.parametrize(("height", "stands"), [(8.0, True), (40.0, False)])
def test_square_prism_stands_only_if_the_tilt_angle_says_so(height, stands):
    # standing: tipping over a 10 mm edge with the centre of mass h/2 up: atan(5 / (h/2));
    # lying on a 10 x h face, centre 5 mm up, nearest edge min(5, h/2) away: atan(min / 5)
    standing = math.degrees(math.atan2(5.0, height / 2))
    lying = math.degrees(math.atan2(min(5.0, height / 2), 5.0))
    assert (standing > lying) == stands
    part = _part(trimesh.creation.box((10, 10, height)))
    pose = stable_pose(part)
    assert pose.tilt_angle_deg == pytest.approx(max(standing, lying))
    assert (abs(pose.support_normal[2]) == pytest.approx(1.0)) == stands
    _check_resting(part, pose)


def test_mushroom_rests_on_the_face_with_the_larger_tilt_angle():
    size = 5
    c = characteristic_size(size)
    part = _part(spectrum_part("mushroom", size), "mushroom")
    # by hand: cap (radius c/2, height c/4) on a stem (radius c/4, length 3c/4); both
    # 48-gons, whose area factor cancels in the centre of mass
    cap, stem = (c / 2) ** 2 * (c / 4), (c / 4) ** 2 * (3 * c / 4)
    z_com = (stem * 3 * c / 8 + cap * (3 * c / 4 + c / 8)) / (stem + cap)
    inradius = math.cos(math.pi / SECTIONS)
    on_cap = math.degrees(math.atan2(c / 2 * inradius, c - z_com))
    on_stem = math.degrees(math.atan2(c / 4 * inradius, z_com))
    assert on_cap > on_stem
    assert part.center_of_mass[2] == pytest.approx(z_com)
    pose = stable_pose(part)
    assert pose.tilt_angle_deg == pytest.approx(on_cap)
    np.testing.assert_allclose(pose.support_normal, [0, 0, 1], atol=1e-9)
    stem_end = [f for f in pose.candidates if f.normal[2] < -0.999]
    assert len(stem_end) == 1 and stem_end[0].allowed
    assert stem_end[0].tilt_angle_deg == pytest.approx(on_stem)
    # hull facets spanning the cap rim and the stem rim touch the table along edges only:
    # a support all the same, but less stable than the cap
    cone = [f for f in pose.candidates if -0.999 < f.normal[2] < -0.01]
    assert cone and all(f.contact_area == 0 for f in cone)
    assert all(f.tilt_angle_deg < on_cap for f in cone)
    rest = _check_resting(part, pose)
    assert rest[:, 2].max() == pytest.approx(c)


def test_hollow_part_rests_on_its_bottom_not_its_rim():
    part = _part(spectrum_part("hollow", 4))
    pose = stable_pose(part)
    np.testing.assert_allclose(pose.support_normal, [0, 0, -1], atol=1e-9)
    rim = [f for f in pose.candidates if f.normal[2] > 0.999][0]
    assert rim.allowed and 0 < rim.contact_area < rim.area
    assert rim.tilt_angle_deg < pose.tilt_angle_deg


def test_part_touching_only_with_spikes_stands_on_its_feet():
    # an octahedron with a tall pyramid on every face: its hull is a cube touching the table
    # at four spike tips, whichever face it is put on; it stands on them like a stool
    vertices = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    octahedron = trimesh.convex.convex_hull(vertices)
    points = list(octahedron.vertices * 10)
    faces = []
    for a, b, c in octahedron.faces:
        apex = octahedron.vertices[[a, b, c]].mean(axis=0)
        points.append(apex / np.linalg.norm(apex) * 30)
        p = len(points) - 1
        faces += [[a, b, p], [b, c, p], [c, a, p]]
    spiky = trimesh.Trimesh(np.array(points), faces, process=False)
    part = _part(spiky, "caltrop")
    pose = stable_pose(part)
    rest = _check_resting(part, pose)
    feet = rest[rest[:, 2] <= 1e-9]
    assert len(feet) == 4
    # the cube's half side over its half side: 45 degrees to tip over an edge
    assert pose.tilt_angle_deg == pytest.approx(45.0)
    assert pose.candidates[0].contact_area == 0


def test_given_pose_is_put_on_the_table():
    part = _part(trimesh.creation.box((30, 20, 10)))
    matrix = trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0])
    matrix[:3, 3] = [100, 200, 300]  # replaced: the part is put on z = 0
    pose = pose_from_matrix(part, matrix)
    assert pose.given and pose.warnings == ()
    rest = _check_resting(part, pose)
    assert np.ptp(rest, axis=0) == pytest.approx([30, 10, 20])
    # now resting on the 30 x 10 face, centre of mass 10 mm up, nearest edge 5 mm away
    assert pose.tilt_angle_deg == pytest.approx(math.degrees(math.atan2(5, 10)))
    face = pose.candidates[0]
    assert (
        face.allowed and face.area == pytest.approx(300) and face.contact_area == pytest.approx(300)
    )


def test_given_pose_on_an_edge_warns():
    part = _part(trimesh.creation.box((30, 20, 10)))
    pose = pose_from_matrix(part, trimesh.transformations.rotation_matrix(math.pi / 4, [1, 0, 0]))
    assert pose.given and "edge" in pose.warnings[0]
    _check_resting(part, pose)


@pytest.mark.parametrize(
    "matrix",
    [np.eye(3), np.diag([2.0, 1, 1, 1]), np.diag([1.0, 1, -1, 1]), np.full((4, 4), np.nan), "x"],
)
def test_given_pose_must_be_rigid(matrix):
    part = _part(trimesh.creation.box((10, 10, 10)))
    with pytest.raises(PartError) as error:
        pose_from_matrix(part, matrix)
    assert error.value.reason == "bad_setting"


def test_rotation_to_table():
    for normal in ([0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, -0.4, 0.866]):
        normal = np.array(normal) / np.linalg.norm(normal)
        np.testing.assert_allclose(rotation_to_table(normal) @ normal, [0, 0, -1], atol=1e-12)


# -- every stable pose, rings, feet, scans --------------------------------------------------


def test_mug_stands_on_its_foot_ring():
    part = _part(shapes.mug(), "mug")
    pose = stable_pose(part)
    np.testing.assert_allclose(pose.support_normal, [0, 0, -1], atol=1e-9)
    rest = _check_resting(part, pose)
    # only the ring's lowest circle touches the table: no face lies flat on it
    touching = part.mesh.vertices[rest[:, 2] <= 1e-6]
    assert len(touching) == 64 and pose.candidates[0].contact_area == 0
    np.testing.assert_allclose(np.hypot(touching[:, 0], touching[:, 1]), 34.0, rtol=1e-9)


def test_scanned_brick_lies_on_its_noisy_bottom():
    for seed in range(3):
        part = _part(shapes.scanned_brick(seed=seed), "brick")
        pose = stable_pose(part)
        assert pose.support_normal[2] < -0.999
        assert pose.tilt_angle_deg > 20


def test_stable_poses_are_ordered_with_probabilities_like_trimesh():
    part = _part(trimesh.creation.box((30, 20, 10)))
    poses = stable_poses(part)
    assert [p.index for p in poses] == list(range(6))
    tilts = [p.tilt_angle_deg for p in poses]
    assert tilts == sorted(tilts, reverse=True)
    assert stable_pose(part).support_normal @ poses[0].support_normal == pytest.approx(1.0)
    assert sum(p.probability for p in poses) == pytest.approx(1.0)
    # trimesh's own quasi-static probabilities, matched by support normal
    for mesh in (trimesh.creation.box((30, 20, 10)), shapes.mug(), shapes.spur_gear()):
        part = _part(mesh)
        transforms, probabilities = trimesh.poses.compute_stable_poses(
            part.mesh, center_mass=part.center_of_mass
        )
        down = -transforms[:, 2, :3]
        for pose in stable_poses(part)[:6]:
            same = down @ pose.support_normal > np.cos(np.radians(HULL_ANGLE_DEG + 0.1))
            assert pose.probability == pytest.approx(probabilities[same].sum(), abs=1e-9)


def test_pick_pose_by_number_and_out_of_range():
    part = _part(trimesh.creation.box((30, 20, 10)), "box")
    poses = stable_poses(part)
    assert pick_pose(part, 2).support_normal @ poses[2].support_normal == pytest.approx(1.0)
    for bad in (6, -1):
        with pytest.raises(PartError) as error:
            pick_pose(part, bad, poses)
        assert error.value.reason == "bad_pose" and error.value.where == "box"
        assert "6 stable poses, numbered 0 to 5" in str(error.value)
    with pytest.raises(PartError) as error:
        pick_pose(part, "two")
    assert error.value.reason == "bad_pose"


def test_gear_motor_rests_on_its_boss_rim_and_can():
    # on its side the can rolls (2 degrees); tipped onto the boss's rim and the can's it
    # holds 7.8 degrees
    part = load_part(DATA / "o2ac_gearmotor.stl")
    pose = stable_pose(part)
    assert pose.tilt_angle_deg == pytest.approx(7.8, abs=0.05)
    assert pose.candidates[0].contact_area == 0


def test_finely_faceted_cylinder_on_its_side_still_rolls():
    # 180 strips 2 degrees apart: neighbours within the rocking angle, but tipping off them
    # takes no more than rocking on them: each strip keeps its own small tilt angle
    cylinder = trimesh.creation.cylinder(radius=10.0, height=100.0, sections=180)
    poses = stable_poses(_part(cylinder))
    assert poses[0].tilt_angle_deg == pytest.approx(math.degrees(math.atan2(10, 50)), rel=1e-3)
    sides = [p for p in poses if abs(p.support_normal[2]) < 1e-6]
    assert sides and max(p.tilt_angle_deg for p in sides) < 1.01
