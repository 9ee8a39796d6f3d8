"""Surfaces of a part mesh: flat regions grown over coplanar triangles, and curved primitives.

Paper section 3 grows a region from a triangle over its neighbours while they stay coplanar.
Here that is done for every face at once: adjacent faces whose normals differ by at most
:data:`REGION_ANGLE_DEG` are joined (connected components of the face-adjacency graph), and a
component is accepted as one flat region only if every face's normal lies within the same
angle of the component's area-weighted mean normal, so slow drift along a finely tessellated
curve cannot chain into a "flat" region. A component that drifts is split by growing from its
largest face, keeping only faces within the angle of that seed's normal, and repeating.

Curved surfaces are found first: components of the graph of *smooth* edges (dihedral angle at
most :data:`SMOOTH_ANGLE_DEG`) that bend somewhere are fitted with a sphere (vertices within
:data:`FIT_TOLERANCE` of the radius) and, failing that, a cylinder (the axis is the direction
the normals are most nearly perpendicular to; faces whose normals are within
:data:`CYLINDER_AXIS_DEG` of perpendicular, at least 30 % of the patch's area and turning at
least 30 degrees about the axis, are fitted with a circle). The faces of a fitted primitive
are no flat region: a cylinder's tessellation strips are line contacts, not pads. A fitted
primitive's radius is that of its outermost vertices (innermost for a bore), where a flat
pad touches the tessellated surface: the contact planes then hold the whole mesh, and a
finer triangulation of the same surface (extra vertices inside the chords) leaves it
unchanged. A patch
that fits neither (a fillet blend, a freeform surface) stays as small flat regions. Bores
are fitted too and marked ``convex=False``.

Scanned flat faces have noisy normals: the 1 degree growth breaks them into single
triangles tilted by degrees, whose pairs fail the horizontal test. Flat regions joined by
gentle edges (:data:`NOISE_ANGLE_DEG`) whose vertices all lie within :data:`FIT_DISTANCE`
of their least-squares plane become one region, with the normal fitted to its points.

Everything here is in the file frame and independent of the pose, so it is computed once per
part and reused for every pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

from fingerplan.model.constants import TOLERANCES

from .mesh import Part

__all__ = [
    "REGION_ANGLE_DEG",
    "SMOOTH_ANGLE_DEG",
    "CurvedSurface",
    "Surfaces",
    "surface_regions",
    "coplanar_labels",
    "length_tolerance",
    "CYLINDER_AXIS_DEG",
    "FIT_TOLERANCE",
    "LENGTH_TOLERANCE_REL",
]

REGION_ANGLE_DEG = 1.0
"""Faces are coplanar when their normals differ by at most this (and from the region's mean)."""

SMOOTH_ANGLE_DEG = 15.0
"""Edges with a smaller dihedral angle are smooth: a curve tessellated with 24+ segments."""

CYLINDER_AXIS_DEG = 2.0
"""A cylinder's faces have normals within this of perpendicular to its axis."""

FIT_TOLERANCE = 0.01
"""Vertices of a fitted sphere or cylinder lie within this fraction of its radius: a model
parameter (how round a tessellated surface must be to be taken as one), not a float slack."""

MIN_CURVED_FACES = 8
"""Fewer faces than this do not make a curved surface."""

NOISE_ANGLE_DEG = 20.0
"""Flat faces joined by edges of at most this dihedral angle may be one rough flat face."""

FIT_DISTANCE = 0.1
"""A rough flat face's vertices lie within this of its fitted plane, mm (the default contact
tolerance), or within :data:`NOISE_FLATNESS_REL` of its size."""

NOISE_LARGEST_SHARE = 0.25
"""A patch is rough only if none of its regions holds more than this share of its area."""

NOISE_FLATNESS_REL = 0.01
"""A rough flat face's vertices may also lie within this fraction of its size of its plane
(a 60 mm scanned face: 0.6 mm), where a pad touches its highest points all over it."""

LENGTH_TOLERANCE_REL = 1e-4
"""Distance tolerance as a fraction of the part's bounding-box diagonal."""


class MeshArrays:
    """Plain numpy copies of the mesh arrays used here (trimesh re-hashes on every access)."""

    def __init__(self, mesh: trimesh.Trimesh):
        self.vertices = np.asarray(mesh.vertices).view(np.ndarray)
        self.faces = np.asarray(mesh.faces).view(np.ndarray)
        self.face_normals = np.asarray(mesh.face_normals).view(np.ndarray)
        self.area_faces = np.asarray(mesh.area_faces).view(np.ndarray)
        self.triangles_center = np.asarray(mesh.triangles_center).view(np.ndarray)
        self.face_adjacency = np.asarray(mesh.face_adjacency).view(np.ndarray)
        self.face_adjacency_angles = np.asarray(mesh.face_adjacency_angles).view(np.ndarray)
        self.extents = np.asarray(mesh.extents)


def length_tolerance(mesh: trimesh.Trimesh) -> float:
    """Return the distance below which two points of ``mesh`` count as the same, mm."""
    return max(LENGTH_TOLERANCE_REL * float(np.linalg.norm(mesh.extents)), TOLERANCES.same_point)


@dataclass(frozen=True, eq=False, slots=True)
class CurvedSurface:
    """A sphere or cylinder fitted to a smooth patch of the mesh (file frame, mm).

    Attributes
    ----------
    id : int
        Surface id, after the flat regions' ids.
    kind : {"cylinder", "sphere"}
    center : (3,) float
        The sphere's centre, or a point on the cylinder's axis.
    axis : (3,) float
        The cylinder's unit axis (zeros for a sphere).
    radius : float
    convex : bool
        True when the part lies inside the primitive (a shaft), False for a bore.
    faces : (k,) int
        Mesh faces on the primitive.
    step_deg : float
        Largest dihedral angle between its adjacent faces: the tessellation step.
    area : float
        mm^2.
    """

    id: int
    kind: str
    center: np.ndarray
    axis: np.ndarray
    radius: float
    convex: bool
    faces: np.ndarray
    step_deg: float
    area: float


@dataclass(frozen=True, eq=False, slots=True)
class Surfaces:
    """Flat regions and curved primitives of a part (file frame, mm).

    Attributes
    ----------
    face_region : (F,) int
        Flat region of each face; -1 for faces on a curved surface.
    normals : (R,) x 3 float
        Area-weighted unit normal of each flat region (outward).
    offsets : (R,) float
        Plane offset: the region lies on ``normals[i] . x = offsets[i]``.
    areas : (R,) float
        mm^2.
    centroids : (R, 3) float
        Area-weighted centroid of each flat region, mm.
    curved : tuple of CurvedSurface
        Their ids are ``R, R + 1, ...``.
    angle_tol_deg : float
        The coplanarity tolerance used.
    """

    face_region: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    areas: np.ndarray
    centroids: np.ndarray
    curved: tuple
    angle_tol_deg: float
    _order: np.ndarray
    _starts: np.ndarray

    @property
    def n_regions(self) -> int:
        """Number of flat regions."""
        return len(self.areas)

    def region_faces(self, region: int) -> np.ndarray:
        """Return the faces (k,) of flat region ``region``, ascending."""
        return self._order[self._starts[region] : self._starts[region + 1]]


def surface_regions(
    part: Part | trimesh.Trimesh,
    *,
    angle_tol_deg: float = REGION_ANGLE_DEG,
    smooth_angle_deg: float = SMOOTH_ANGLE_DEG,
    fit_distance: float = FIT_DISTANCE,
) -> Surfaces:
    """Split a part's surface into flat regions and curved primitives.

    Parameters
    ----------
    part : Part or trimesh.Trimesh
    angle_tol_deg : float
        Coplanarity tolerance of flat regions, degrees.
    smooth_angle_deg : float
        Largest dihedral angle inside a curved surface, degrees.
    fit_distance : float
        Rough flat faces whose vertices lie within this of a common plane are one region
        with that plane's normal, mm (0: off).

    Returns
    -------
    Surfaces
    """
    mesh = part.mesh if isinstance(part, Part) else part
    mesh = MeshArrays(mesh)
    n_faces = len(mesh.faces)
    curved, on_curve = _curved_surfaces(mesh, angle_tol_deg, smooth_angle_deg)
    labels = coplanar_labels(mesh, angle_tol_deg, mask=~on_curve)
    labels, fitted = _merge_noisy(mesh, labels, fit_distance)
    n_regions = int(labels.max()) + 1 if (labels >= 0).any() else 0
    areas_f = mesh.area_faces
    normals_f = mesh.face_normals
    flat = labels >= 0
    sums = np.zeros((n_regions, 3))
    np.add.at(sums, labels[flat], normals_f[flat] * areas_f[flat, None])
    areas = np.bincount(labels[flat], weights=areas_f[flat], minlength=n_regions)
    normals = sums / np.maximum(np.linalg.norm(sums, axis=1), TOLERANCES.tiny)[:, None]
    for region, (normal, _) in fitted.items():
        normals[region] = normal
    centroids = mesh.triangles_center
    offsets = np.bincount(
        labels[flat],
        weights=np.einsum("ij,ij->i", normals[labels[flat]], centroids[flat]) * areas_f[flat],
        minlength=n_regions,
    ) / np.maximum(areas, TOLERANCES.tiny)
    for region, (_, offset) in fitted.items():
        offsets[region] = offset
    region_centroids = np.zeros((n_regions, 3))
    np.add.at(region_centroids, labels[flat], centroids[flat] * areas_f[flat, None])
    region_centroids /= np.maximum(areas, TOLERANCES.tiny)[:, None]
    order = np.argsort(np.where(flat, labels, n_regions), kind="stable")[: int(flat.sum())]
    starts = np.searchsorted(labels[order], np.arange(n_regions + 1))
    curved = tuple(
        CurvedSurface(**{**fields, "id": n_regions + k}) for k, fields in enumerate(curved)
    )
    for array in (labels, normals, offsets, areas, region_centroids, order, starts):
        array.setflags(write=False)
    assert len(labels) == n_faces
    return Surfaces(
        labels, normals, offsets, areas, region_centroids, curved, angle_tol_deg, order, starts
    )


def coplanar_labels(mesh, angle_tol_deg: float = REGION_ANGLE_DEG, mask=None) -> np.ndarray:
    """Group adjacent coplanar faces into regions.

    Parameters
    ----------
    mesh : trimesh.Trimesh or MeshArrays
    angle_tol_deg : float
        Adjacent faces join when their normals differ by at most this; a region's faces all
        lie within it of the region's mean normal.
    mask : (F,) bool, optional
        Faces to group; the others get label -1.

    Returns
    -------
    (F,) int
        Region label per face, numbered by each region's lowest face index.
    """
    if isinstance(mesh, trimesh.Trimesh):
        mesh = MeshArrays(mesh)
    n_faces = len(mesh.faces)
    mask = np.ones(n_faces, bool) if mask is None else np.asarray(mask, bool)
    tol = np.radians(angle_tol_deg)
    adjacency = mesh.face_adjacency
    keep = (mesh.face_adjacency_angles <= tol) & mask[adjacency[:, 0]] & mask[adjacency[:, 1]]
    graph = _graph(adjacency[keep], n_faces)
    _, labels = connected_components(graph, directed=False)
    normals = mesh.face_normals
    areas = mesh.area_faces
    n_labels = int(labels.max()) + 1
    sums = np.zeros((n_labels, 3))
    np.add.at(sums, labels, normals * (areas[:, None] + TOLERANCES.tiny))
    mean = sums / np.maximum(np.linalg.norm(sums, axis=1), TOLERANCES.tiny)[:, None]
    cos_face = np.einsum("ij,ij->i", normals, mean[labels])
    worst = np.full(n_labels, 1.0)
    np.minimum.at(worst, labels, np.where(mask, cos_face, 1.0))
    drifted = np.flatnonzero(worst < np.cos(tol) - TOLERANCES.cosine)
    if len(drifted):
        next_label = n_labels
        cos_tol = np.cos(tol)
        for label in drifted:
            faces = np.flatnonzero((labels == label) & mask)
            sub = graph[faces][:, faces]
            free = np.ones(len(faces), bool)
            while free.any():
                seed = np.flatnonzero(free)[np.argmax(areas[faces][free])]
                close = free & (normals[faces] @ normals[faces[seed]] >= cos_tol)
                close[seed] = True  # a zero-area face has a zero normal: it is its own region
                near = np.flatnonzero(close)
                start = int(np.searchsorted(near, seed))
                members = near[
                    breadth_first_order(
                        sub[near][:, near], start, directed=False, return_predecessors=False
                    )
                ]
                labels[faces[members]] = next_label
                free[members] = False
                next_label += 1
    labels = np.where(mask, labels, -1)
    _, first = np.unique(labels, return_index=True)
    kept = np.sort(first[labels[first] >= 0])
    renumber = np.full(int(labels.max()) + 2, -1)
    renumber[labels[kept]] = np.arange(len(kept))
    return renumber[labels]


def _merge_noisy(mesh, labels: np.ndarray, distance: float) -> tuple:
    """Join the coplanar regions of rough flat faces into one region with a fitted plane.

    A scanned flat face is many small regions: its triangles' normals scatter by degrees.
    Flat faces joined by edges of at most :data:`NOISE_ANGLE_DEG` form a patch; a patch of
    several regions, none holding more than :data:`NOISE_LARGEST_SHARE` of its area, whose
    vertices all lie within ``distance`` (or :data:`NOISE_FLATNESS_REL` of the patch's
    size) of their least-squares plane (area-weighted) becomes one region with that plane's
    normal, its plane moved out to the patch's outermost vertex so that it supports the
    whole patch. Exact CAD flats are one region already and stay as they are.

    Returns ``(labels, {region: (fitted unit normal, plane offset)})``, renumbered like
    :func:`coplanar_labels`.
    """
    fitted = {}
    flat = labels >= 0
    if distance <= 0 or flat.sum() < 2:
        return labels, fitted
    adjacency = mesh.face_adjacency
    keep = (
        (mesh.face_adjacency_angles <= np.radians(NOISE_ANGLE_DEG))
        & flat[adjacency[:, 0]]
        & flat[adjacency[:, 1]]
        & (labels[adjacency[:, 0]] != labels[adjacency[:, 1]])
    )
    if not keep.any():
        return labels, fitted
    n_faces = len(labels)
    _, patch = connected_components(_graph(adjacency[keep], n_faces), directed=False)
    # patches with more than one region
    pairs = np.unique(np.stack([patch[flat], labels[flat]], axis=1), axis=0)
    regions_per_patch = np.bincount(pairs[:, 0], minlength=patch.max() + 1)
    candidates = np.flatnonzero(regions_per_patch > 1)
    if len(candidates) == 0:
        return labels, fitted
    labels = labels.copy()
    next_label = int(labels.max()) + 1
    order = np.argsort(patch, kind="stable")
    starts = np.searchsorted(patch[order], np.arange(patch.max() + 2))
    for p in candidates:
        faces = order[starts[p] : starts[p + 1]]
        faces = faces[flat[faces]]
        weights = mesh.area_faces[faces]
        if weights.sum() <= 0:
            continue
        # a rough face is many small regions; a CAD flat with its chamfers is one large one
        shares = np.bincount(labels[faces], weights=weights)
        if shares.max() > NOISE_LARGEST_SHARE * weights.sum():
            continue
        corners = mesh.vertices[np.unique(mesh.faces[faces])]
        centre = (mesh.triangles_center[faces] * weights[:, None]).sum(axis=0) / weights.sum()
        spread = (mesh.triangles_center[faces] - centre) * np.sqrt(weights)[:, None]
        normal = np.linalg.svd(spread, full_matrices=False)[2][-1]
        mean = (mesh.face_normals[faces] * weights[:, None]).sum(axis=0)
        if normal @ mean < 0:
            normal = -normal
        size = float(np.linalg.norm(np.ptp(corners, axis=0)))
        height = (corners - centre) @ normal
        if np.abs(height).max() > max(distance, NOISE_FLATNESS_REL * size):
            continue
        labels[faces] = next_label
        fitted[next_label] = (normal, float((corners @ normal).max()))
        next_label += 1
    # renumber by each region's lowest face, as coplanar_labels does
    _, first = np.unique(np.where(labels >= 0, labels, -1), return_index=True)
    kept = np.sort(first[labels[first] >= 0])
    renumber = np.full(int(labels.max()) + 2, -1)
    renumber[labels[kept]] = np.arange(len(kept))
    fitted = {int(renumber[k]): v for k, v in fitted.items()}
    return renumber[labels], fitted


def _graph(edges: np.ndarray, n: int):
    data = np.ones(len(edges), bool)
    return coo_matrix((data, (edges[:, 0], edges[:, 1])), shape=(n, n)).tocsr()


# -- curved primitives --------------------------------------------------------------------


def _curved_surfaces(mesh: MeshArrays, flat_deg: float, smooth_deg: float):
    """Fit spheres and cylinders to the smooth, bending patches of ``mesh``.

    Returns ``(list of CurvedSurface fields without id, (F,) bool mask of their faces)``.
    """
    n_faces = len(mesh.faces)
    on_curve = np.zeros(n_faces, bool)
    adjacency = mesh.face_adjacency
    angles = mesh.face_adjacency_angles
    smooth = angles <= np.radians(smooth_deg)
    bending = smooth & (angles > np.radians(flat_deg))
    if not bending.any():
        return [], on_curve
    graph = _graph(adjacency[smooth], n_faces)
    _, labels = connected_components(graph, directed=False)
    bend_labels = np.unique(labels[adjacency[bending, 0]])
    sizes = np.bincount(labels)
    found = []
    tol = length_tolerance(mesh)
    for label in bend_labels:
        if sizes[label] < MIN_CURVED_FACES:
            continue
        faces = np.flatnonzero(labels == label)
        fit = _fit_sphere(mesh, faces, tol) or _fit_cylinder(mesh, faces, tol)
        if fit is None:
            continue
        members = fit["faces"]
        inside = np.zeros(n_faces, bool)
        inside[members] = True
        edge_in = inside[adjacency[:, 0]] & inside[adjacency[:, 1]]
        fit["step_deg"] = float(np.degrees(angles[edge_in].max())) if edge_in.any() else 0.0
        fit["area"] = float(mesh.area_faces[members].sum())
        fit["faces"] = np.sort(members)
        for key in ("center", "axis", "faces"):
            fit[key].setflags(write=False)
        on_curve[members] = True
        found.append(fit)
    return found, on_curve


def _convex(normals, centroids, center, axis=None) -> bool:
    offset = centroids - center
    if axis is not None:
        offset = offset - np.outer(offset @ axis, axis)
    return bool(np.einsum("ij,ij->i", normals, offset).mean() > 0)


def _fit_sphere(mesh, faces, tol):
    vertex_ids = np.unique(mesh.faces[faces])
    points = mesh.vertices[vertex_ids]
    normals = mesh.face_normals[faces]
    spread = np.linalg.eigvalsh(normals.T @ normals / len(faces))
    if spread[0] < 0.05:  # the normals do not span three directions
        return None
    center = _round_fit(points, tol)
    if center is None:
        return None
    centroids = mesh.triangles_center[faces]
    convex = _convex(normals, centroids, center)
    reach = np.linalg.norm(points - center, axis=1)
    return {
        "kind": "sphere",
        "center": center,
        "axis": np.zeros(3),
        "radius": float(reach.max() if convex else reach.min()),
        "convex": convex,
        "faces": faces,
    }


def _fit_cylinder(mesh, faces, tol):
    normals = mesh.face_normals[faces]
    weights = mesh.area_faces[faces]
    moment = (normals * weights[:, None]).T @ normals / weights.sum()
    _, vectors = np.linalg.eigh(moment)
    axis = vectors[:, 0]
    inliers = faces[np.abs(normals @ axis) <= np.sin(np.radians(CYLINDER_AXIS_DEG))]
    if len(inliers) < MIN_CURVED_FACES or weights[np.isin(faces, inliers)].sum() < 0.3 * (
        weights.sum()
    ):
        return None
    inlier_normals = mesh.face_normals[inliers]
    # refine the axis on the inliers alone: the normal of their normals' best-fit plane
    _, vectors = np.linalg.eigh(inlier_normals.T @ inlier_normals)
    axis = vectors[:, 0]
    axis = axis * (1.0 if _first_nonzero_positive(axis) else -1.0)
    basis = _plane_basis(axis)
    points = mesh.vertices[np.unique(mesh.faces[inliers])]
    flat = points @ basis.T
    center_2d = _round_fit(flat, tol)
    if center_2d is None:
        return None
    # the normals must turn around the axis by a visible angle, else this is a flat strip
    if _angular_span(inlier_normals, basis) < np.radians(2 * SMOOTH_ANGLE_DEG):
        return None
    along = float(points.mean(axis=0) @ axis)
    center = center_2d @ basis + along * axis
    centroids = mesh.triangles_center[inliers]
    convex = _convex(inlier_normals, centroids, center, axis)
    reach = np.linalg.norm(flat - center_2d, axis=1)
    return {
        "kind": "cylinder",
        "center": center,
        "axis": axis,
        "radius": float(reach.max() if convex else reach.min()),
        "convex": convex,
        "faces": inliers,
    }


def _round_fit(points: np.ndarray, tol: float):
    """Centre of the least-squares circle (2-D points) or sphere (3-D) through ``points``.

    The algebraic fit ``|p|^2 = 2 c.p + (r^2 - |c|^2)``; ``None`` when it has no real radius
    or a point lies further than ``FIT_TOLERANCE * r + tol`` from it.
    """
    design = np.column_stack([2 * points, np.ones(len(points))])
    solution, *_ = np.linalg.lstsq(design, (points**2).sum(axis=1), rcond=None)
    center = solution[:-1]
    radius_sq = solution[-1] + center @ center
    if radius_sq <= 0:
        return None
    radius = float(np.sqrt(radius_sq))
    residual = np.abs(np.linalg.norm(points - center, axis=1) - radius)
    if residual.max() > FIT_TOLERANCE * radius + tol:
        return None
    return center


def _angular_span(normals: np.ndarray, basis: np.ndarray) -> float:
    """Angle (rad) the directions ``normals`` cover around the axis normal to ``basis``."""
    angles = np.sort(np.arctan2(normals @ basis[1], normals @ basis[0]))
    gaps = np.diff(np.append(angles, angles[0] + 2 * np.pi))
    return float(2 * np.pi - gaps.max())


def _first_nonzero_positive(vector, eps=TOLERANCES.direction) -> bool:
    for value in vector:
        if abs(value) > eps:
            return value > 0
    return True


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) spanning the plane perpendicular to ``normal``."""
    other = np.eye(3)[np.argmin(np.abs(normal))]
    first = np.cross(normal, other)
    first /= np.linalg.norm(first)
    return np.stack([first, np.cross(normal, first)])
