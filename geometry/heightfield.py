"""Height fields over a rectangle: depth maps of meshes, exact lower bounds, watertight solids.

A :class:`Raster` is a regular grid of nodes over a rectangle ``[x0, x1] x [y0, y1]``; a
height field ``H`` is one value per node, ``(ny + 1, nx + 1)``, indexed ``[j, i]`` (row j
at ``ys[j]``, column i at ``xs[i]``). Between the nodes it is linear on two triangles per
cell, split along the diagonal from node ``(i, j)`` to ``(i + 1, j + 1)``: that surface is
the one :func:`heightfield_mesh` meshes, so everything said about ``H`` holds for the solid.

**Depth maps.** :func:`depth_map` gives, at every node, the lowest point of a triangle mesh
on the vertical line through it (the lower envelope; ``inf`` where the mesh is not above
the node), and the face it lies on. It is a z-buffer: each face's projection is scanned
row by row, so a long thin triangle costs its rows, not its area.

**Exact bounds between the nodes.** A surface ``H`` lies below a mesh everywhere over the
rectangle when it does at every vertex of the overlay of the mesh's projection with the
raster's triangles. There the difference of the two piecewise-linear functions has its
least values: at the nodes, at the mesh's vertices, and where the mesh's edges cross the
raster's lines. Not every edge matters: where two faces seen from below meet in a concave
edge of the solid, the lower envelope is the smaller of two linear functions, which is
least at an end of a segment, never at the crossing. So only the other edges are crossed:
convex edges (valleys of the envelope) and edges that bound a face seen from below against
one that is not (silhouettes, where the envelope jumps). :func:`lower_points` collects these
points and :func:`lower_to` lowers the nodes of the raster triangle that holds any point
``H`` lies above, which makes ``H`` lie below the mesh everywhere (lowering only removes
material). Convex edges with a slight kink (a finely tessellated smooth surface: a cone of
ten thousand facets) are left out, each dipping at most :data:`KINK_DIP` between two nodes;
together they are the smooth surface's curvature between the nodes, ``h^2 kappa / 8`` for a
raster step ``h`` and curvature ``kappa`` of the envelope (0.1 micrometre at a radius of
10 mm for the default step).

The depth maps and crossings are our own code: they are rasterisation of triangles on a
known regular grid, a few vectorised lines; a ray-casting library would cast the same
vertical rays one by one (libigl's ``ray_mesh_intersect`` takes one ray, trimesh's ray
module without Embree is far slower per ray).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fingerplan.model.constants import TOLERANCES

__all__ = [
    "Raster",
    "raster",
    "depth_map",
    "lower_points",
    "cell_minimum",
    "interpolate",
    "lower_to",
    "ball_erosion",
    "heightfield_mesh",
]

_EPS = TOLERANCES.grid


@dataclass(frozen=True, eq=False, slots=True)
class Raster:
    """A regular grid of nodes over a rectangle, mm.

    Attributes
    ----------
    xs : (nx + 1,) float
    ys : (ny + 1,) float
    """

    xs: np.ndarray
    ys: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny + 1, nx + 1)``: the shape of a height field."""
        return len(self.ys), len(self.xs)

    @property
    def step(self) -> tuple[float, float]:
        """Node spacing along x and y, mm."""
        return float(self.xs[1] - self.xs[0]), float(self.ys[1] - self.ys[0])

    @property
    def nodes(self) -> np.ndarray:
        """Node positions ``(ny + 1, nx + 1, 2)``, mm."""
        x, y = np.meshgrid(self.xs, self.ys)
        return np.stack([x, y], axis=-1)

    @property
    def weights(self) -> np.ndarray:
        """Area each node stands for, ``(ny + 1, nx + 1)`` mm^2; they sum to the rectangle's."""
        hx, hy = self.step
        wx = np.full(len(self.xs), hx)
        wy = np.full(len(self.ys), hy)
        wx[[0, -1]] /= 2
        wy[[0, -1]] /= 2
        return np.outer(wy, wx)

    def local(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Return points' coordinates in node units: ``u`` along x, ``v`` along y."""
        points = np.asarray(points, dtype=float)
        hx, hy = self.step
        return (points[..., 0] - self.xs[0]) / hx, (points[..., 1] - self.ys[0]) / hy


def raster(lo, hi, step: float, max_cells: int = 512) -> Raster:
    """Return a raster over ``[lo, hi]`` (x and y) with cells of at most ``step``, mm.

    The cell count per side is capped at ``max_cells`` (the step then grows).
    """
    lo, hi = np.asarray(lo, float)[:2], np.asarray(hi, float)[:2]
    n = np.clip(np.ceil((hi - lo) / step).astype(int), 1, max_cells)
    return Raster(np.linspace(lo[0], hi[0], n[0] + 1), np.linspace(lo[1], hi[1], n[1] + 1))


def _expand(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(owner, start + k)`` for ``k < count`` of every owner, vectorised."""
    counts = np.maximum(counts, 0)
    owner = np.repeat(np.arange(len(counts)), counts)
    first = np.cumsum(counts) - counts
    offset = np.arange(len(owner)) - np.repeat(first, counts)
    return owner, starts[owner] + offset


def depth_map(vertices, faces, grid: Raster) -> tuple[np.ndarray, np.ndarray]:
    """Return the lowest point of a closed mesh above every node, and the face it lies on.

    A vertical line enters a closed, outward mesh through a face seen from below, so only
    those faces (normal's z < 0) are scanned.

    Parameters
    ----------
    vertices : (v, 3) float
        mm.
    faces : (f, 3) int
    grid : Raster

    Returns
    -------
    z : (ny + 1, nx + 1) float
        mm; ``inf`` where no face lies above the node.
    face : (ny + 1, nx + 1) int
        Index into ``faces``; -1 where ``z`` is ``inf``.
    """
    ny, nx = grid.shape
    z_out = np.full(grid.shape, np.inf)
    face_out = np.full(grid.shape, -1, dtype=np.int64)
    tri = np.asarray(vertices, float)[np.asarray(faces, np.int64)]
    if not len(tri):
        return z_out, face_out
    u, v = grid.local(tri)
    z = tri[..., 2]
    det = (u[:, 1] - u[:, 0]) * (v[:, 2] - v[:, 0]) - (u[:, 2] - u[:, 0]) * (v[:, 1] - v[:, 0])
    keep = (
        (det < -TOLERANCES.edge_on)  # clockwise seen from above: the face looks down
        & (u.max(1) >= -_EPS)
        & (u.min(1) <= nx - 1 + _EPS)
        & (v.max(1) >= -_EPS)
        & (v.min(1) <= ny - 1 + _EPS)
    )
    index = np.flatnonzero(keep)
    if not len(index):
        return z_out, face_out
    u, v, z, det = u[index], v[index], z[index], det[index]
    # The plane's gradient in node units.
    du1, dv1 = u[:, 1] - u[:, 0], v[:, 1] - v[:, 0]
    du2, dv2 = u[:, 2] - u[:, 0], v[:, 2] - v[:, 0]
    dz1, dz2 = z[:, 1] - z[:, 0], z[:, 2] - z[:, 0]
    grad_u = (dz1 * dv2 - dz2 * dv1) / det
    grad_v = (du1 * dz2 - du2 * dz1) / det
    base = z[:, 0] - grad_u * u[:, 0] - grad_v * v[:, 0]
    # Vertices sorted by v: the long edge 0-2 spans every row, 0-1 and 1-2 share them.
    order = np.argsort(v, axis=1)
    u = np.take_along_axis(u, order, 1)
    v = np.take_along_axis(v, order, 1)
    j0 = np.clip(np.ceil(v[:, 0] - _EPS), 0, ny - 1).astype(np.int64)
    j1 = np.clip(np.floor(v[:, 2] + _EPS), 0, ny - 1).astype(np.int64)
    tri_of, row = _expand(j0, j1 - j0 + 1)
    if not len(row):
        return z_out, face_out

    def slope(a, b):
        dv = v[:, b] - v[:, a]
        step = u[:, b] - u[:, a]
        return np.divide(step, dv, out=np.zeros_like(dv), where=dv > TOLERANCES.divisor)

    s02, s01, s12 = slope(0, 2), slope(0, 1), slope(1, 2)
    r = row.astype(float)
    t = tri_of
    x_long = u[t, 0] + np.clip(r - v[t, 0], 0.0, None) * s02[t]
    lower = r < v[t, 1]
    x_short = np.where(
        lower,
        u[t, 0] + np.clip(r - v[t, 0], 0.0, None) * s01[t],
        u[t, 1] + np.clip(r - v[t, 1], 0.0, None) * s12[t],
    )
    i0 = np.maximum(np.ceil(np.minimum(x_long, x_short) - _EPS), 0).astype(np.int64)
    i1 = np.minimum(np.floor(np.maximum(x_long, x_short) + _EPS), nx - 1).astype(np.int64)
    pair, col = _expand(i0, i1 - i0 + 1)
    t_of, r = tri_of[pair], row[pair]
    depth = base[t_of] + grad_u[t_of] * col + grad_v[t_of] * r
    flat_index = r * nx + col
    order = np.lexsort((depth, flat_index))
    flat_index, depth, t_of = flat_index[order], depth[order], t_of[order]
    first = np.ones(len(flat_index), dtype=bool)
    first[1:] = flat_index[1:] != flat_index[:-1]
    z_out.ravel()[flat_index[first]] = depth[first]
    face_out.ravel()[flat_index[first]] = index[t_of[first]]
    return z_out, face_out


KINK_DIP = 1e-3
"""A convex edge whose kink can dip at most this far below the raster between two nodes is
not crossed (a finely tessellated smooth surface), mm."""


def _crossed_edges(mesh, grid: Raster) -> np.ndarray:
    """Return the edges whose crossings with raster lines can hold the envelope's minimum.

    Every edge with a face seen from below (normal's z < 0) on one side, except concave
    edges between two such faces, and convex ones whose kink is so slight that it dips at
    most :data:`KINK_DIP` below a raster triangle (the two faces' slopes differ by ``s``:
    at most ``s`` times half the triangle's diameter).
    """
    normals = mesh.face_normals
    down = normals[:, 2] < -_EPS
    adjacency = mesh.face_adjacency
    edges = mesh.face_adjacency_edges
    a, b = down[adjacency[:, 0]], down[adjacency[:, 1]]
    both = a & b
    # Seen from below, a concave edge of the solid is a ridge of its lower envelope (the
    # smaller of two planes); a convex one is a valley, which can dip between the nodes.
    convex = mesh.face_adjacency_convex
    slope = np.zeros((len(normals), 2))
    slope[down] = -normals[down, :2] / normals[down, 2:3]
    kink = np.linalg.norm(slope[adjacency[:, 0]] - slope[adjacency[:, 1]], axis=1)
    diameter = float(np.hypot(*grid.step))
    slight = kink * diameter / 2 <= KINK_DIP
    safe = both & (~convex | slight)
    keep = (a | b) & ~safe
    if 2 * len(adjacency) == 3 * len(mesh.faces):  # closed: every edge has two faces
        return edges[keep]
    # Edges used by one face only (an open mesh) are crossed too.
    unique, counts = np.unique(np.sort(mesh.edges, axis=1), axis=0, return_counts=True)
    return np.vstack([edges[keep], unique[counts == 1]])


def _line_crossings(pa, pb, ua, ub, va, vb, grid: Raster, diagonals: bool) -> list:
    """Return where segments cross the raster's lines u = i, v = j (and u - v = k)."""
    ny, nx = grid.shape
    out = []
    families = [(ua, ub, 0, nx - 1), (va, vb, 0, ny - 1)]
    if diagonals:
        families.append((ua - va, ub - vb, -(ny - 1), nx - 1))
    for s_a, s_b, lo_k, hi_k in families:
        lo = np.maximum(np.ceil(np.minimum(s_a, s_b) - _EPS), lo_k)
        hi = np.minimum(np.floor(np.maximum(s_a, s_b) + _EPS), hi_k)
        ds = s_b - s_a
        ok = (hi >= lo) & (np.abs(ds) > TOLERANCES.divisor)
        lo = np.where(ok, lo, 0).astype(np.int64)
        count = np.where(ok, hi - lo + 1, 0).astype(np.int64)
        edge, k = _expand(lo, count)
        if not len(edge):
            continue
        t = np.clip((k - s_a[edge]) / ds[edge], 0.0, 1.0)[:, None]
        out.append(pa[edge] + t * (pb[edge] - pa[edge]))
    return out


def lower_points(mesh, grid: Raster, diagonals: bool = True) -> np.ndarray:
    """Return the points of a mesh where a surface over the raster must lie below it.

    The mesh's vertices over the rectangle and the crossings of its non-convex and
    silhouette edges with the raster's lines (x, y and, with ``diagonals``, the cells'
    diagonals); with the nodes' depth map these are every vertex of the overlay that can
    hold the least difference (module docstring).

    Returns
    -------
    (n, 3) float
        mm.
    """
    ny, nx = grid.shape
    vertices = np.asarray(mesh.vertices, float)
    u, v = grid.local(vertices)
    inside = (u >= -_EPS) & (u <= nx - 1 + _EPS) & (v >= -_EPS) & (v <= ny - 1 + _EPS)
    out = [vertices[inside]]
    edges = _crossed_edges(mesh, grid)
    if len(edges):
        ua, ub, va, vb = u[edges[:, 0]], u[edges[:, 1]], v[edges[:, 0]], v[edges[:, 1]]
        near = (
            (np.maximum(ua, ub) >= -_EPS)
            & (np.minimum(ua, ub) <= nx - 1 + _EPS)
            & (np.maximum(va, vb) >= -_EPS)
            & (np.minimum(va, vb) <= ny - 1 + _EPS)
        )
        edges = edges[near]
        ua, ub, va, vb = ua[near], ub[near], va[near], vb[near]
        out += _line_crossings(
            vertices[edges[:, 0]], vertices[edges[:, 1]], ua, ub, va, vb, grid, diagonals
        )
    return np.vstack(out) if out else np.zeros((0, 3))


def _triangle(grid: Raster, points) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the raster triangle holding each point: three node indices (flat), weights."""
    ny, nx = grid.shape
    u, v = grid.local(points)
    i = np.clip(np.floor(u), 0, nx - 2).astype(np.int64)
    j = np.clip(np.floor(v), 0, ny - 2).astype(np.int64)
    fu, fv = np.clip(u - i, 0.0, 1.0), np.clip(v - j, 0.0, 1.0)
    n00, n10, n01, n11 = j * nx + i, j * nx + i + 1, (j + 1) * nx + i, (j + 1) * nx + i + 1
    lower = fu >= fv  # the triangle (i, j), (i + 1, j), (i + 1, j + 1)
    nodes = np.where(
        lower[:, None],
        np.stack([n00, n10, n11], axis=1),
        np.stack([n00, n01, n11], axis=1),
    )
    weights = np.where(
        lower[:, None],
        np.stack([1 - fu, fu - fv, fv], axis=1),
        np.stack([1 - fv, fv - fu, fu], axis=1),
    )
    return nodes, weights, u, v


def interpolate(height: np.ndarray, grid: Raster, points) -> np.ndarray:
    """Return a height field's value at points (x, y), on its raster triangles, (n,)."""
    points = np.atleast_2d(np.asarray(points, float))
    if not len(points):
        return np.zeros(0)
    nodes, weights, _u, _v = _triangle(grid, points)
    return np.sum(height.ravel()[nodes] * weights, axis=1)


def lower_to(height: np.ndarray, grid: Raster, points, margin: float = 0.0) -> np.ndarray:
    """Lower a height field so that it lies ``margin`` below every point, return the copy.

    The nodes of the raster triangle holding a point the surface lies above are lowered
    to the point's height; nodes only ever go down.

    Parameters
    ----------
    height : (ny + 1, nx + 1) float
    grid : Raster
    points : (n, 3) float
        mm; points outside the rectangle are ignored.
    margin : float
        mm.
    """
    out = np.array(height, dtype=float)
    points = np.asarray(points, float).reshape(-1, 3)
    if not len(points):
        return out
    ny, nx = grid.shape
    u, v = grid.local(points)
    inside = (u >= -_EPS) & (u <= nx - 1 + _EPS) & (v >= -_EPS) & (v <= ny - 1 + _EPS)
    points = points[inside]
    if not len(points):
        return out
    flat = out.ravel()
    for _ in range(3):  # the second pass only meets round-off
        nodes, weights, _u, _v = _triangle(grid, points)
        level = points[:, 2] - margin
        above = np.sum(flat[nodes] * weights, axis=1) > level + TOLERANCES.lowering
        if not above.any():
            break
        np.minimum.at(flat, nodes[above].ravel(), np.repeat(level[above], 3))
    return out


def cell_minimum(height_at_nodes: np.ndarray, grid: Raster, points) -> np.ndarray:
    """Return the least of node values and points in every raster cell, ``(ny, nx)``.

    A cell takes its four corner nodes and every point on it or its border (points on a
    border count for the cells on both sides).
    """
    ny, nx = grid.shape
    h = np.asarray(height_at_nodes, float)
    out = np.minimum(np.minimum(h[:-1, :-1], h[:-1, 1:]), np.minimum(h[1:, :-1], h[1:, 1:]))
    points = np.asarray(points, float).reshape(-1, 3)
    if len(points):
        u, v = grid.local(points)
        flat = out.ravel()
        side = (-TOLERANCES.border, TOLERANCES.border)
        for du in side:
            for dv in side:
                i = np.floor(u + du).astype(np.int64)
                j = np.floor(v + dv).astype(np.int64)
                ok = (i >= 0) & (i < nx - 1) & (j >= 0) & (j < ny - 1)
                np.minimum.at(flat, j[ok] * (nx - 1) + i[ok], points[ok, 2])
    return out


def ball_erosion(depth: np.ndarray, grid: Raster, radius: float) -> np.ndarray:
    """Return the lowest point of a depth map's surface grown by a ball, set back by it.

    ``out[q] = min over nodes p within radius of q of depth[p] + r - sqrt(r^2 - |p - q|^2)``:
    the lower envelope of the surface grown by ``radius`` and moved up by ``radius``, so
    that a flat face keeps its height and a face tilted by theta from the z axis drops by
    ``r (1 / cos theta - 1)`` (the vertical gap of a ball's offset).
    """
    hx, hy = grid.step
    ki, kj = int(radius // hx), int(radius // hy)
    out = np.array(depth, dtype=float)
    if ki == 0 and kj == 0:
        return out
    ny, nx = depth.shape
    padded = np.full((ny + 2 * kj, nx + 2 * ki), np.inf)
    padded[kj : kj + ny, ki : ki + nx] = depth
    for dj in range(-kj, kj + 1):
        for di in range(-ki, ki + 1):
            rho2 = (di * hx) ** 2 + (dj * hy) ** 2
            if (di == 0 and dj == 0) or rho2 > radius**2:
                continue
            rise = radius - np.sqrt(radius**2 - rho2)
            shifted = padded[kj + dj : kj + dj + ny, ki + di : ki + di + nx]
            np.minimum(out, shifted + rise, out=out)
    return out


FAN_BLOCKS = (32, 16, 8, 4)
"""Sizes (cells) of the aligned square blocks a planar stretch of a surface is meshed as."""


def _planar_blocks(height: np.ndarray, size: int, covered: np.ndarray) -> np.ndarray:
    """Return ``(j, i)`` of the aligned blocks of ``size`` cells that are planar and free."""
    ny, nx = height.shape
    if ny - 1 < size or nx - 1 < size:
        return np.zeros((0, 2), dtype=np.int64)
    windows = np.lib.stride_tricks.sliding_window_view(height, (size + 1, size + 1))
    blocks = windows[::size, ::size]
    corner = blocks[..., 0, 0]
    along_i = (blocks[..., 0, -1] - corner) / size
    along_j = (blocks[..., -1, 0] - corner) / size
    steps = np.arange(size + 1, dtype=float)
    plane = (
        corner[..., None, None]
        + along_i[..., None, None] * steps[None, None, None, :]
        + along_j[..., None, None] * steps[None, None, :, None]
    )
    flat = np.all(np.abs(blocks - plane) <= TOLERANCES.length, axis=(-2, -1))
    bj, bi = flat.shape
    taken = covered[: bj * size, : bi * size].reshape(bj, size, bi, size).any(axis=(1, 3))
    return np.argwhere(flat & ~taken) * size


def heightfield_mesh(height: np.ndarray, grid: Raster, bottom: float = 0.0):
    """Return the solid between ``z = bottom`` and a height field as a closed mesh.

    The top is the raster's triangles at ``height``, where a square block of cells is
    planar (the untouched face, flat floors) a fan from its centre through every node on
    its border instead, so that it meets its neighbours' triangles edge to edge; the
    bottom is one plane, the four sides strips down from the border nodes: a watertight,
    outward-oriented mesh of exactly the piecewise-linear surface (the heights must lie
    above ``bottom``).

    Returns
    -------
    vertices : (v, 3) float
    faces : (f, 3) int
    """
    ny, nx = grid.shape
    x, y = np.meshgrid(grid.xs, grid.ys)
    top = np.stack([x, y, height], axis=-1).reshape(-1, 3)
    idx = np.arange(ny * nx).reshape(ny, nx)
    covered = np.zeros((ny - 1, nx - 1), dtype=bool)
    fans: list[np.ndarray] = []
    centres: list[np.ndarray] = []
    for size in FAN_BLOCKS:
        blocks = _planar_blocks(height, size, covered)
        if not len(blocks):
            continue
        for j, i in blocks:
            covered[j : j + size, i : i + size] = True
        k = np.arange(size)
        # The block's border, counter-clockwise seen from above, relative to its corner.
        ring = np.concatenate(
            [k, size + k * nx, size * nx + size - k, (size - k) * nx]
        )  # flat offsets: bottom row, right column, top row, left column
        origin = blocks[:, 0] * nx + blocks[:, 1]
        border = origin[:, None] + ring[None, :]
        centre = len(top) + sum(len(c) for c in centres) + np.arange(len(blocks))
        nxt = np.roll(np.arange(len(ring)), -1)
        fans.append(
            np.stack([np.repeat(centre, len(ring)), border.ravel(), border[:, nxt].ravel()], 1)
        )
        mid = size / 2
        centres.append(
            np.column_stack(
                [
                    np.interp(blocks[:, 1] + mid, np.arange(nx), grid.xs),
                    np.interp(blocks[:, 0] + mid, np.arange(ny), grid.ys),
                    (height.ravel()[origin] + height.ravel()[origin + size * nx + size]) / 2,
                ]
            )
        )
    free = ~covered.ravel()
    a, b = idx[:-1, :-1].ravel()[free], idx[:-1, 1:].ravel()[free]
    c, d = idx[1:, :-1].ravel()[free], idx[1:, 1:].ravel()[free]
    # Upward normals: (i, j), (i + 1, j), (i + 1, j + 1) and (i, j), (i + 1, j + 1), (i, j + 1).
    top_faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1), *fans])
    top = np.vstack([top, *centres])
    # The border, counter-clockwise seen from above.
    ring = np.concatenate([idx[0, :-1], idx[:-1, -1], idx[-1, :0:-1], idx[:0:-1, 0]])
    m = len(ring)
    base = len(top)
    bottom_vertices = top[ring].copy()
    bottom_vertices[:, 2] = bottom
    nxt = np.roll(np.arange(m), -1)
    upper, lower = ring, base + np.arange(m)
    side = np.concatenate(
        [np.stack([upper, lower, lower[nxt]], 1), np.stack([upper, lower[nxt], upper[nxt]], 1)]
    )
    # The bottom: a fan from its centre, seen from below (clockwise from above).
    middle = base + m
    bottom_faces = np.stack([np.full(m, middle), lower[nxt], lower], 1)
    centre_vertex = np.array([[grid.xs.mean(), grid.ys.mean(), bottom]])
    vertices = np.vstack([top, bottom_vertices, centre_vertex])
    return vertices, np.vstack([top_faces, side, bottom_faces]).astype(np.int64)
