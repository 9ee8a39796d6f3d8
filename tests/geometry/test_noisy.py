"""Scanned surfaces: flat faces with noisy normals are fitted regions, not tilted triangles."""

import numpy as np
import pytest
import trimesh

from fingerplan.geometry import shapes
from fingerplan.geometry.grasps import find_grasps
from fingerplan.geometry.mesh import load_part
from fingerplan.geometry.pose import stable_pose
from fingerplan.geometry.surfaces import surface_regions


def _scanned_mug():
    mug = shapes.mug()
    vertices, faces = trimesh.remesh.subdivide_to_size(mug.vertices, mug.faces, 5.0)
    return shapes._jitter(trimesh.Trimesh(vertices, faces), 0.05, seed=0)


def test_rough_sides_of_a_scanned_brick_are_one_fitted_region_each():
    part = load_part(shapes.scanned_brick(seed=0))
    pose = stable_pose(part)
    surfaces = surface_regions(part)
    normals = surfaces.normals @ pose.rotation.T
    for direction, area in (([1, 0, 0], 40 * 25), ([0, 1, 0], 60 * 25)):
        for sign in (1, -1):
            side = np.flatnonzero(normals @ (sign * np.array(direction)) > np.cos(np.radians(1)))
            biggest = surfaces.areas[side].max()
            # the whole side, not single triangles: fitted normals within a degree
            assert biggest > 0.9 * area
    # its plane is moved out to the side's highest point: no vertex beyond it
    k = int(np.argmax(surfaces.areas))
    faces = surfaces.region_faces(k)
    corners = part.mesh.vertices[np.unique(part.mesh.faces[faces])]
    assert (corners @ surfaces.normals[k]).max() == pytest.approx(surfaces.offsets[k])


def test_scanned_mug_keeps_its_pairs_horizontal():
    part = load_part(_scanned_mug())
    pose = stable_pose(part)
    noisy = find_grasps(part, pose, max_width=150.0, min_pad_bottom=1.0)
    raw = find_grasps(
        part,
        pose,
        max_width=150.0,
        min_pad_bottom=1.0,
        surfaces=surface_regions(part, fit_distance=0.0),
        contact="never",
    )
    assert raw.dropped["not_horizontal"] > 20_000
    assert noisy.dropped["not_horizontal"] < 0.05 * raw.dropped["not_horizontal"]
    assert len(noisy) >= 1 and noisy.grasps[0].width == pytest.approx(80.0, abs=0.5)


def test_exact_flats_are_untouched_by_the_fit():
    box = trimesh.creation.box((30.0, 20.0, 10.0))
    fitted = surface_regions(box)
    plain = surface_regions(box, fit_distance=0.0)
    np.testing.assert_array_equal(fitted.face_region, plain.face_region)
    np.testing.assert_array_equal(fitted.normals, plain.normals)
    np.testing.assert_array_equal(fitted.offsets, plain.offsets)
