"""Height fields over a raster: depth maps against trimesh's rays, exact lowering, solids."""

from __future__ import annotations

import manifold3d as m3
import numpy as np
import trimesh

from fingerplan.geometry import heightfield as hf
from fingerplan.geometry import inserts as ig


def _notched_gear() -> trimesh.Trimesh:
    """A seeded star prism tilted about x and y: non-convex, every face oblique."""
    rng = np.random.default_rng(4)
    angles = np.linspace(0, 2 * np.pi, 15, endpoint=False)
    radii = np.where(np.arange(15) % 2 == 0, 6.0, 3.5) + rng.uniform(-0.3, 0.3, 15)
    section = m3.CrossSection([np.stack([radii * np.cos(angles), radii * np.sin(angles)], 1)])
    mesh = ig.to_trimesh(m3.Manifold.extrude(section, 5.0, n_divisions=3, scale_top=(1.3, 1.3)))
    mesh.apply_transform(trimesh.transformations.euler_matrix(0.4, -0.3, 0.2))
    mesh.apply_translation([0.3, -0.2, 10.0])
    return mesh


def test_depth_map_is_the_lowest_ray_hit():
    mesh = _notched_gear()
    grid = hf.raster([-9.0, -9.0], [9.0, 9.0], 0.25)
    depth, face = hf.depth_map(mesh.vertices, mesh.faces, grid)
    nodes = grid.nodes.reshape(-1, 2)
    origins = np.column_stack([nodes, np.full(len(nodes), -100.0)])
    directions = np.tile([0.0, 0.0, 1.0], (len(nodes), 1))
    hits, ray, _tri = mesh.ray.intersects_location(origins, directions)
    lowest = np.full(len(nodes), np.inf)
    np.minimum.at(lowest, ray, hits[:, 2])
    found = depth.ravel()
    assert np.isfinite(found).sum() > 500
    # Rays along an edge may miss in trimesh and hit here (or the reverse): compare the rest.
    both = np.isfinite(lowest) & np.isfinite(found)
    assert (np.isfinite(lowest) != np.isfinite(found)).sum() <= 0.01 * both.sum()
    assert np.allclose(found[both], lowest[both], atol=1e-9)
    # The face given is one the node's point lies on.
    picked = face.ravel()[both]
    points = np.column_stack([nodes[both], found[both]])
    plane = np.einsum("ij,ij->i", mesh.face_normals[picked], points - mesh.triangles[picked, 0])
    assert np.abs(plane).max() < 1e-9


def test_lowering_puts_the_surface_below_the_mesh_everywhere():
    mesh = _notched_gear()
    grid = hf.raster([-9.0, -9.0], [9.0, 9.0], 0.5)  # coarse: the part dips between nodes
    depth, _face = hf.depth_map(mesh.vertices, mesh.faces, grid)
    surface = np.minimum(depth, 20.0)
    points, _faces = trimesh.sample.sample_surface(mesh, 40_000, seed=1)
    u, v = grid.local(points)
    over = (u >= 0) & (u <= len(grid.xs) - 1) & (v >= 0) & (v <= len(grid.ys) - 1)
    points = points[over]
    # The surface through the nodes alone meets the part between them ...
    assert np.any(hf.interpolate(surface, grid, points) > points[:, 2] + 1e-3)
    lowered = hf.lower_to(surface, grid, hf.lower_points(mesh, grid))
    # ... lowered at the overlay's vertices it lies below every point of the part,
    assert np.all(hf.interpolate(lowered, grid, points) <= points[:, 2] + 1e-9)
    assert np.all(lowered <= surface)
    # and where the part lies above it far from any edge it is left alone.
    assert np.mean(lowered == surface) > 0.5


def test_heightfield_solid_is_watertight_with_its_volume():
    grid = hf.raster([-3.0, -2.0], [3.0, 2.0], 0.25)
    nodes = grid.nodes
    # Curved in one corner, a flat plateau elsewhere, meshed as fans over planar blocks.
    bump = np.sin(nodes[..., 0]) * np.cos(nodes[..., 1])
    height = np.where((nodes[..., 0] < -1.0) & (nodes[..., 1] < 0.0), 2.0 + bump, 2.6)
    vertices, faces = hf.heightfield_mesh(height, grid)
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    up = np.flatnonzero(mesh.face_normals[:, 2] > 0.5)
    cells = (len(grid.xs) - 1) * (len(grid.ys) - 1)
    assert len(up) < cells  # the plateau takes fewer triangles than the raster's two a cell
    # The volume is the integral of the piecewise-linear surface.
    hx, hy = grid.step
    cells = 2 * (height[:-1, :-1] + height[1:, 1:]) + height[:-1, 1:] + height[1:, :-1]
    assert np.isclose(mesh.volume, hx * hy / 6 * cells.sum(), rtol=1e-9)
    assert np.isclose(hf.interpolate(height, grid, nodes.reshape(-1, 2)), height.ravel()).all()


def test_ball_erosion_drops_a_tilted_plane_by_the_vertical_gap():
    grid = hf.raster([-2.0, -2.0], [2.0, 2.0], 0.02)
    slope = np.tan(np.radians(40))
    depth = 5.0 + slope * grid.nodes[..., 0]
    grown = hf.ball_erosion(depth, grid, 0.2)
    drop = (depth - grown)[50:-50, 50:-50]
    expected = 0.2 * (1 / np.cos(np.radians(40)) - 1)
    assert np.allclose(drop, drop.mean()) and abs(drop.mean() - expected) < 2e-3
