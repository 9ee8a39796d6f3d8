"""Pad contact on any surface: the part's depth maps along a grasp axis, over the pad window.

Everything is in the resting frame, in mm. For a horizontal grasp axis ``a`` the part is seen
along ``a`` on a raster of the pad plane ``(u, z)`` (``u`` along ``ez x a``, as in
:mod:`fingerplan.geometry.grasps`): per cell, the **far depth** is the largest ``t = x . a`` of
the part's surface over the cell and the **near depth** the smallest. A flat pad closing along
``-a`` stops where it first meets the part: over its window (the pad square at a centre
``(u, z)``) its plane is at the largest far depth ``T0``, and it **touches** the part at every
cell of the window whose far depth comes within the contact tolerance of ``T0``; nothing of the
part lies beyond the plane there, by construction. The other pad does the same from the other
side with the near depths. This is the contact of a rigid pad on whatever the part offers
there: the tips of a gear's teeth (several line contacts), a knurl, a cone's rim, a scanned
surface, with no normals, flat regions or fitted primitives involved.

A cell's depth is the largest (smallest) of the surface's depth at the cell centre (each
triangle rasterised), of the vertices in the cell and of points along the edges
:data:`EDGE_STEPS_PER_CELL` times per cell: a sharp edge or tip between cell centres is not
missed. Each cell keeps where on the surface its extreme depth lies, so the contacts are at
the touched points, not at cell centres.

A window counts only where the pad lies against the part: nothing just beyond the pad's edge
reaches further than its plane (otherwise the pad's edge would press into a surface rising
past it, as on a cone's side, where the contact normal is the part's, not the pad's).
Windows are scored by how widely the contacts on the weaker side spread (the area of their
bounding box), ties going to the window nearest the centre of mass; the best windows of each
axis, a pad apart, become grasps. The contact points are the corners of the convex hull of
what each pad touches, with the pad's normal: the exact wrench model of a rigid flat pad with
Coulomb friction, as for flat grasps. A side whose contacts lie on a line (one tooth tip) is a
line contact and one touching a single cell a point contact, both with soft-finger torsion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from scipy.spatial import ConvexHull, QhullError

from fingerplan.model.constants import TOLERANCES

__all__ = [
    "EDGE_STEPS_PER_CELL",
    "PAD_EDGE_MARGIN",
    "DepthMaps",
    "PadContact",
    "depth_maps",
    "pad_contacts",
    "hull_corners",
]

EDGE_STEPS_PER_CELL = 2
"""Points sampled along each edge per raster cell it crosses."""

PAD_EDGE_MARGIN = 1.0
"""Touched points closer than this to a pad's edge do not count as contacts, mm: a pad's edge
is rounded and placed to a millimetre or so; what only its edge would touch is not held (a
3 mm set screw lying on the table, below the pad's lowest millimetre)."""

SECOND_WINDOW_FRACTION = 0.5
"""Further windows of an axis are kept only with at least this fraction of the best score."""

MAX_CHUNK = 2_000_000
"""Largest (triangle, cell) batch rasterised at once."""


@dataclass(frozen=True, eq=False, slots=True)
class DepthMaps:
    """The part seen along a grasp axis on a raster of the pad plane (resting frame, mm).

    Attributes
    ----------
    axis : (3,) float
        The horizontal grasp axis ``a``.
    origin : (2,) float
        ``(u, z)`` of the corner of cell ``(0, 0)``; cell ``(i, j)`` has its centre at
        ``origin + (i + 0.5, j + 0.5) * cell``.
    cell : float
        Cell side, mm.
    far, near : (nu, nz) float
        Largest and smallest ``t = x . a`` of the surface over each cell (``-inf`` / ``inf``
        where the part does not cover the cell).
    far_at, near_at : (nu, nz, 2) float
        ``(u, z)`` of the surface point where each cell's far or near depth lies.
    """

    axis: np.ndarray
    origin: np.ndarray
    cell: float
    far: np.ndarray
    near: np.ndarray
    far_at: np.ndarray
    near_at: np.ndarray

    @property
    def shape(self) -> tuple:
        """Cells along ``u`` and ``z``."""
        return self.far.shape

    def centers(self) -> tuple:
        """Return the cell centres' ``u`` (nu,) and ``z`` (nz,), mm."""
        nu, nz = self.shape
        return (
            self.origin[0] + (np.arange(nu) + 0.5) * self.cell,
            self.origin[1] + (np.arange(nz) + 0.5) * self.cell,
        )


def _uzt(points: np.ndarray, axis: np.ndarray) -> np.ndarray:
    u = points[..., 1] * axis[0] - points[..., 0] * axis[1]
    return np.stack([u, points[..., 2], points @ axis], axis=-1)


def depth_maps(
    vertices: np.ndarray,
    faces: np.ndarray,
    edges: np.ndarray,
    axis: np.ndarray,
    cell: float,
    margin=(0.0, 0.0),
) -> DepthMaps:
    """Rasterise a mesh's far and near depths along a horizontal axis.

    Parameters
    ----------
    vertices : (v, 3) float
        Resting frame, mm.
    faces : (f, 3) int
    edges : (e, 2) int
        The mesh's unique edges.
    axis : (3,) float
        Horizontal unit grasp axis.
    cell : float
        Raster cell side, mm.
    margin : (2,) float
        Empty border around the part's outline in ``u`` and ``z``, mm (half a pad, so
        windows can be centred anywhere over the part).

    Returns
    -------
    DepthMaps
    """
    axis = np.asarray(axis, float)
    uzt = _uzt(np.asarray(vertices, float), axis)
    margin = np.asarray(margin, float)
    lo = uzt[:, :2].min(axis=0) - margin - cell
    hi = uzt[:, :2].max(axis=0) + margin + cell
    shape = np.maximum(np.ceil((hi - lo) / cell).astype(int), 1)
    n_cells = int(shape.prod())
    far = np.full(n_cells, -np.inf)
    near = np.full(n_cells, np.inf)
    samples = [_raster_samples(uzt, faces, lo, cell, shape)]
    samples.append(_cell_samples(uzt[:, :2], uzt[:, 2], lo, cell, shape))
    if len(edges):
        samples.append(_edge_samples(uzt, edges, lo, cell, shape))
    for index, t, _ in samples:
        np.maximum.at(far, index, t)
        np.minimum.at(near, index, t)
    far_at = np.zeros((n_cells, 2))
    near_at = np.zeros((n_cells, 2))
    for index, t, uz in samples:
        top = t >= far[index]
        far_at[index[top]] = uz[top]
        bottom = t <= near[index]
        near_at[index[bottom]] = uz[bottom]
    nu, nz = (int(s) for s in shape)
    return DepthMaps(
        axis=axis,
        origin=lo,
        cell=float(cell),
        far=far.reshape(nu, nz),
        near=near.reshape(nu, nz),
        far_at=far_at.reshape(nu, nz, 2),
        near_at=near_at.reshape(nu, nz, 2),
    )


def _cell_samples(uz: np.ndarray, t: np.ndarray, lo, cell, shape):
    ij = np.floor((uz - lo) / cell).astype(np.int64)
    ij = np.clip(ij, 0, np.asarray(shape) - 1)
    return ij[:, 0] * shape[1] + ij[:, 1], t, uz


def _edge_samples(uzt: np.ndarray, edges: np.ndarray, lo, cell, shape):
    """Points along each edge, ``EDGE_STEPS_PER_CELL`` per cell length in the pad plane."""
    a, b = uzt[edges[:, 0]], uzt[edges[:, 1]]
    length = np.linalg.norm(b[:, :2] - a[:, :2], axis=1)
    steps = np.ceil(length / cell * EDGE_STEPS_PER_CELL).astype(np.int64)
    steps = np.maximum(steps, 1)
    inner = steps - 1
    keep = inner > 0
    if not keep.any():
        return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2))
    which = np.repeat(np.flatnonzero(keep), inner[keep])
    first = np.repeat(np.cumsum(inner[keep]) - inner[keep], inner[keep])
    k = np.arange(len(which)) - first + 1
    f = (k / steps[which])[:, None]
    points = a[which] * (1 - f) + b[which] * f
    return _cell_samples(points[:, :2], points[:, 2], lo, cell, shape)


def _raster_samples(uzt: np.ndarray, faces: np.ndarray, lo, cell, shape):
    """Each triangle's depth at the centres of the cells it covers."""
    tri = uzt[faces]  # (f, 3, 3): u, z, t per corner
    p0, p1, p2 = tri[:, 0, :2], tri[:, 1, :2], tri[:, 2, :2]
    e1, e2 = p1 - p0, p2 - p0
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    live = np.abs(det) > TOLERANCES.edge_on * cell * cell
    tri, p0, e1, e2, det = tri[live], p0[live], e1[live], e2[live], det[live]
    if len(tri) == 0:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2))
    uz = tri[:, :, :2]
    start = np.ceil((uz.min(axis=1) - lo) / cell - 0.5).astype(np.int64)
    stop = np.floor((uz.max(axis=1) - lo) / cell - 0.5).astype(np.int64)
    start = np.maximum(start, 0)
    stop = np.minimum(stop, np.asarray(shape) - 1)
    extent = np.maximum(stop - start + 1, 0)
    sizes = extent[:, 0] * extent[:, 1]
    out_index, out_t, out_uz = [], [], []
    pieces = max(1, int(sizes.sum() // MAX_CHUNK) + 1)
    for chunk in np.array_split(np.flatnonzero(sizes), pieces):
        if len(chunk) == 0:
            continue
        which = np.repeat(chunk, sizes[chunk])
        first = np.repeat(np.cumsum(sizes[chunk]) - sizes[chunk], sizes[chunk])
        offsets = np.arange(len(which)) - first
        rows = extent[which, 1]
        i = start[which, 0] + offsets // rows
        j = start[which, 1] + offsets % rows
        pu = lo[0] + (i + 0.5) * cell
        pz = lo[1] + (j + 0.5) * cell
        du, dz = pu - p0[which, 0], pz - p0[which, 1]
        s = (du * e2[which, 1] - dz * e2[which, 0]) / det[which]
        r = (e1[which, 0] * dz - e1[which, 1] * du) / det[which]
        slack = TOLERANCES.barycentric
        inside = (s >= -slack) & (r >= -slack) & (s + r <= 1 + slack)
        t = tri[which, 0, 2] * (1 - s - r) + tri[which, 1, 2] * s + tri[which, 2, 2] * r
        out_index.append((i * shape[1] + j)[inside])
        out_t.append(t[inside])
        out_uz.append(np.stack([pu, pz], axis=1)[inside])
    if not out_index:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2))
    return np.concatenate(out_index), np.concatenate(out_t), np.concatenate(out_uz)


@dataclass(frozen=True, eq=False, slots=True)
class PadContact:
    """What two pads touch at one window (resting frame, mm).

    Attributes
    ----------
    center : (2,) float
        Pad centre ``(u, z)``. Touched points count only inside the pad less its edge
        margin.
    planes : (2,) float
        ``T0`` and ``T1``: the pads' planes ``x . a = T``, side 0 on the +a side.
    points : tuple of two (k, 2) float arrays
        ``(u, z)`` of the touched surface points of each side within the window.
    region : tuple of two (m, 2) float arrays
        ``(u, z)`` of every touched point of each side in the pad's column (any height),
        where the pad still touches if it slides up or down.
    score : float
        Area of the bounding box of the weaker side's contacts, mm^2 (cells counted whole).
    """

    center: np.ndarray
    planes: np.ndarray
    points: tuple
    region: tuple
    score: float

    @property
    def width(self) -> float:
        """Distance between the pad planes, mm."""
        return float(self.planes[0] - self.planes[1])


def pad_contacts(
    maps: DepthMaps,
    pad,
    tolerance: float,
    *,
    min_width: float = 0.0,
    max_width: float = np.inf,
    min_center_z: float | None = None,
    target=None,
    count: int = 2,
    edge_margin: float = PAD_EDGE_MARGIN,
    lie_against: bool = True,
) -> list:
    """Find the pad windows with the widest contact on both sides of a depth map.

    Parameters
    ----------
    maps : DepthMaps
    pad : (2,) float
        Pad extent ``(u, z)``, mm.
    tolerance : float
        A cell is touched when its depth is within this of the pad plane, mm.
    min_width, max_width : float
        Grasp widths accepted, mm.
    min_center_z : float, optional
        Lowest pad centre, mm (the pad stays clear of the table).
    target : (2,) float, optional
        Preferred centre (the centre of mass's projection): ties go to the nearest window.
    edge_margin : float
        Touched points closer than this to the pad's edge are no contacts, mm.
    lie_against : bool
        Keep only windows where the pad lies against the part (False: to tell why there
        is none).
    count : int
        Windows returned at most, each at least a pad from the others and scoring at least
        :data:`SECOND_WINDOW_FRACTION` of the best.

    Returns
    -------
    list of PadContact
        Best first.
    """
    pad = np.asarray(pad, float)
    cell = maps.cell
    window = np.maximum(np.round(pad / cell).astype(int), 1)
    far, near = maps.far, maps.near
    nu, nz = far.shape
    if nu < window[0] or nz < window[1]:
        return []
    # pad planes of every window, indexed by its lower-left cell
    top = _window_reduce(far, window, maximum_filter1d, -np.inf)
    bottom = _window_reduce(near, window, minimum_filter1d, np.inf)
    width = top - bottom
    # the pad must lie against the part, not press its edge into a surface rising beyond it
    # (a cone's side): the window grown by a cell ring may reach no further than the pad
    grown = window + 2
    top_ring = _window_reduce(
        np.pad(far, 1, constant_values=-np.inf), grown, maximum_filter1d, -np.inf
    )
    bottom_ring = _window_reduce(
        np.pad(near, 1, constant_values=np.inf), grown, minimum_filter1d, np.inf
    )
    tangent = (top_ring <= top + tolerance) & (bottom_ring >= bottom - tolerance)
    cu, cz = maps.centers()
    center_u = cu[: top.shape[0]] + (window[0] - 1) / 2 * cell
    center_z = cz[: top.shape[1]] + (window[1] - 1) / 2 * cell
    ok = np.isfinite(width) & (width >= min_width) & (width <= max_width)
    if lie_against:
        ok &= tangent
    if min_center_z is not None:
        ok &= (center_z >= min_center_z - TOLERANCES.length)[None, :]
    stride = max(1, int(window.min()) // 8)
    mask = np.zeros_like(ok)
    mask[::stride, ::stride] = True
    candidates = np.argwhere(ok & mask)
    if len(candidates) == 0:
        return []
    ring = int(np.ceil(edge_margin / cell - TOLERANCES.grid)) if edge_margin > 0 else 0
    spread = np.full(len(candidates), np.inf)
    for side, depth, plane in ((0, far, top), (1, near, bottom)):
        spread = np.minimum(
            spread, _spread(depth, plane, candidates, window, tolerance, side, ring)
        )
    score = spread * cell * cell
    centers = np.stack([center_u[candidates[:, 0]], center_z[candidates[:, 1]]], axis=1)
    if target is None:
        distance = np.zeros(len(candidates))
    else:
        distance = np.linalg.norm(centers - np.asarray(target, float), axis=1)
    order = np.lexsort((candidates[:, 1], candidates[:, 0], distance, -np.round(score, 6)))
    picked: list[int] = []
    for k in order:
        if score[k] <= 0 or (picked and score[k] < SECOND_WINDOW_FRACTION * score[picked[0]]):
            break
        if any(np.all(np.abs(centers[k] - centers[p]) < pad) for p in picked):
            continue
        picked.append(k)
        if len(picked) >= count:
            break
    out = []
    for k in picked:
        i, j = candidates[k]
        planes = np.array([top[i, j], bottom[i, j]])
        points, region = [], []
        lo = centers[k] - pad / 2 + edge_margin
        hi = centers[k] + pad / 2 - edge_margin
        for side, depth, at in ((0, far, maps.far_at), (1, near, maps.near_at)):
            plane = planes[side]
            touched = depth >= plane - tolerance if side == 0 else depth <= plane + tolerance
            column = np.zeros_like(touched)
            column[i : i + window[0], :] = True
            found = at[touched & column]
            found = found[(found[:, 0] >= lo[0]) & (found[:, 0] <= hi[0])]
            region.append(found)
            points.append(found[(found[:, 1] >= lo[1]) & (found[:, 1] <= hi[1])])
        out.append(
            PadContact(
                center=centers[k],
                planes=planes,
                points=tuple(points),
                region=tuple(region),
                score=float(score[k]),
            )
        )
    return out


def _window_reduce(values: np.ndarray, window, reduce, fill) -> np.ndarray:
    """Reduce ``values`` (nu, nz) over every window, indexed by its lower-left cell."""
    wu, wz = int(window[0]), int(window[1])
    # the 1-D filters centre their window at ``size // 2``; shift it to start at the cell
    out = reduce(values, wu, axis=0, mode="constant", cval=fill, origin=-(wu // 2))
    out = reduce(out, wz, axis=1, mode="constant", cval=fill, origin=-(wz // 2))
    return out[: values.shape[0] - wu + 1, : values.shape[1] - wz + 1]


def _spread(depth, plane, candidates, window, tolerance, side, ring=0) -> np.ndarray:
    """Bounding-box area (cells) of the touched cells of each candidate window.

    Cells within ``ring`` cells of the window's edge do not count.
    """
    wu, wz = int(window[0]), int(window[1])
    view = np.lib.stride_tricks.sliding_window_view(depth, (wu, wz))
    out = np.zeros(len(candidates))
    step = max(1, MAX_CHUNK // (wu * wz))
    for s in range(0, len(candidates), step):
        c = candidates[s : s + step]
        block = view[c[:, 0], c[:, 1]]
        level = plane[c[:, 0], c[:, 1]][:, None, None]
        touched = block >= level - tolerance if side == 0 else block <= level + tolerance
        if ring:
            touched[:, :ring] = touched[:, -ring:] = False
            touched[:, :, :ring] = touched[:, :, -ring:] = False
        rows = touched.any(axis=2)
        cols = touched.any(axis=1)
        extent_u = wu - np.argmax(rows[:, ::-1], axis=1) - np.argmax(rows, axis=1)
        extent_z = wz - np.argmax(cols[:, ::-1], axis=1) - np.argmax(cols, axis=1)
        out[s : s + step] = np.where(rows.any(axis=1), extent_u * extent_z, 0)
    return out


def hull_corners(points: np.ndarray, tol: float) -> tuple:
    """Corners of the convex hull of 2-D points, and its dimension.

    Returns ``(corners (k, 2), dimension)``: dimension 2 with the hull's corners, 1 with the
    two ends of a line (points within ``tol`` of a line), 0 with one point.
    """
    points = np.unique(np.round(np.asarray(points, float), 9), axis=0)
    if len(points) == 1:
        return points, 0
    centered = points - points.mean(axis=0)
    _, singular, vt = np.linalg.svd(centered, full_matrices=False)
    across = centered @ vt[-1] if len(singular) > 1 else np.zeros(len(points))
    along = centered @ vt[0]
    if np.ptp(along) <= tol:
        return points[:1], 0
    if np.ptp(across) <= tol:
        return points[[np.argmin(along), np.argmax(along)]], 1
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return points[[np.argmin(along), np.argmax(along)]], 1
    return points[hull.vertices], 2
