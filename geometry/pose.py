"""The pose a part rests in on the table: support faces, tilt angles, the resting frame.

Paper 4.2: the part is presented in its preferred orientation, the one with the largest tilt
angle. Candidate support faces are the planar facets of the convex hull (hull faces grouped
within :data:`HULL_ANGLE_DEG`). The **tilt angle** of a face is the smallest angle the part
must be tipped about an edge of its support polygon (the hull facet, which is the convex hull
of everything that touches the table) before its centre of mass passes over that edge::

    tilt = atan(d / h)

with ``d`` the distance from the centre of mass's projection to the nearest polygon edge
(negative when the projection falls outside: the part topples) and ``h`` the height of the
centre of mass above the face.

**Support.** A part rests on a hull facet whatever of it touches the table there: a face, a
foot ring (a mug), feet or edges. The facet is a stable support when the centre of mass
projects inside it with a margin of :data:`STABLE_MARGIN_REL` of the part's size (reason
``"unstable"`` otherwise); every stable facet is a **stable pose**, and the most stable, the
one with the largest tilt angle, is the default (paper 4.2). A hull facet cannot make the part
penetrate the table: its plane supports the whole mesh. The part's own surface lying in the
table plane (mesh faces whose normal is within :data:`CONTACT_ANGLE_DEG` of the support normal
and whose vertices are within the length tolerance of the plane) is reported as the contact
area; a ring or feet have none, and that no longer bars the pose.

**Probability.** Each pose carries the quasi-static probability that the part, dropped in a
uniformly random orientation, comes to rest in it (Goldberg et al., as trimesh's
``compute_stable_poses`` with an exact centre of mass): every hull triangle is hit first with
the probability of the solid angle it subtends from the centre of mass, and one whose
centre-of-mass projection falls outside it topples across the edge towards that projection,
until a triangle holds it. The triangles of a facet add up.

The **resting frame**: table plane z = 0, +z up away from the table, the part at z >= 0, the
origin below the centre of mass. Of the rotations that take the support normal to -z the
smallest is used (a half-turn about x when the normal is +z), so a part modelled standing on
its preferred face keeps its x and y axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.spatial import ConvexHull, QhullError, cKDTree

from fingerplan.model.constants import TOLERANCES

from .mesh import Part, PartError
from .surfaces import coplanar_labels, length_tolerance

__all__ = [
    "HULL_ANGLE_DEG",
    "CONTACT_ANGLE_DEG",
    "MIN_CONTACT_FRACTION",
    "STABLE_MARGIN_REL",
    "SupportFace",
    "Pose",
    "stable_pose",
    "stable_poses",
    "pick_pose",
    "rest_probabilities",
    "pose_from_matrix",
    "rotation_to_table",
]

HULL_ANGLE_DEG = 0.5
"""Hull faces whose normals differ by at most this form one support facet."""

CONTACT_ANGLE_DEG = 1.0
"""A mesh face lies flat on the table when its normal is within this of the support normal."""

MIN_CONTACT_FRACTION = 0.01
"""A given pose with less planar contact than this fraction of its support polygon is
reported as resting on edges or points (a note, not a refusal)."""

STABLE_MARGIN_REL = 1e-3
"""A support is stable when the centre of mass projects inside it by at least this fraction
of the part's bounding-box diagonal (0.1 mm on a 100 mm part): a projection on or next to
an edge, within rounding, does not count."""

MAX_CANDIDATES = 200
"""Support faces listed in :attr:`Pose.candidates`, those with the largest tilt angles."""

TILT_TIE_DEG = 1e-3
"""Tilt angles closer than this are a tie, broken by support area (equal within a relative
1e-6), then by the normal: the one nearest -z in the file frame, then -y, then -x, so a part
drawn standing on its preferred face keeps standing on it."""


@dataclass(frozen=True, eq=False, slots=True)
class SupportFace:
    """One candidate support face (a convex-hull facet), in the file frame.

    Attributes
    ----------
    normal : (3,) float
        Outward unit normal of the face.
    area : float
        Area of the support polygon, mm^2.
    tilt_angle_deg : float
        Negative when the centre of mass projects outside the polygon.
    contact_area : float
        Area of the part's own surface lying in the face's plane, mm^2.
    height : float
        Height of the centre of mass above the face, mm.
    allowed : bool
        A stable pose.
    reason : str
        ``""`` when allowed, else ``"unstable"``, or ``"merged"`` for a facet of a rough face
        whose pose another facet of it stands for.
    probability : float
        Quasi-static probability of coming to rest on this face (see the module docstring).
    margin : float
        Distance of the centre of mass's projection inside the polygon's nearest edge, mm
        (negative outside).
    """

    normal: np.ndarray
    area: float
    tilt_angle_deg: float
    contact_area: float
    height: float
    allowed: bool
    reason: str = ""
    probability: float = 0.0
    margin: float = 0.0


@dataclass(frozen=True, eq=False, slots=True)
class Pose:
    """A resting pose of a part.

    Attributes
    ----------
    part_to_rest : (4, 4) float
        Rigid transform from the file frame (mm) to the resting frame.
    support_normal : (3,) float
        Outward unit normal of the support face, file frame.
    tilt_angle_deg : float
        Tilt angle of the pose (see the module docstring).
    given : bool
        True when the pose was given by the user rather than chosen.
    candidates : tuple of SupportFace
        The candidate support faces by decreasing tilt angle, at most
        :data:`MAX_CANDIDATES` of them (for a given pose: the one face it rests on).
    warnings : tuple of str
        Doubts about a given pose (unstable, resting on an edge).
    probability : float
        Quasi-static probability of the pose (NaN for a given pose).
    index : int
        Its place among the part's stable poses, 0 the most stable (-1 for a given pose).
    """

    part_to_rest: np.ndarray
    support_normal: np.ndarray
    tilt_angle_deg: float
    given: bool
    candidates: tuple = ()
    warnings: tuple = ()
    probability: float = float("nan")
    index: int = -1

    def __post_init__(self):
        for name, shape in (("part_to_rest", (4, 4)), ("support_normal", (3,))):
            array = np.array(getattr(self, name), dtype=float)
            if array.shape != shape:
                raise ValueError(f"Pose.{name} must have shape {shape}, got {array.shape}")
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def rotation(self) -> np.ndarray:
        """The rotation (3, 3) of :attr:`part_to_rest`."""
        return self.part_to_rest[:3, :3]

    @property
    def rest_to_part(self) -> np.ndarray:
        """The inverse transform (4, 4), resting frame to file frame."""
        inverse = np.eye(4)
        inverse[:3, :3] = self.rotation.T
        inverse[:3, 3] = -self.rotation.T @ self.part_to_rest[:3, 3]
        return inverse

    def to_rest(self, points: np.ndarray) -> np.ndarray:
        """Map points (n, 3) from the file frame to the resting frame, mm."""
        return np.asarray(points, float) @ self.rotation.T + self.part_to_rest[:3, 3]


def rotation_to_table(normal: np.ndarray) -> np.ndarray:
    """Return the smallest rotation (3, 3) taking unit ``normal`` to -z.

    A half-turn about x when ``normal`` is +z, the identity when it is already -z.
    """
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(normal, down)
    sine, cosine = np.linalg.norm(axis), float(normal @ down)
    if sine < TOLERANCES.divisor:
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + skew + skew @ skew * ((1 - cosine) / sine**2)


def stable_pose(part: Part, *, min_contact_fraction: float | None = None) -> Pose:
    """Choose the resting pose with the largest tilt angle (paper 4.2).

    Parameters
    ----------
    part : Part
    min_contact_fraction : float, optional
        Ignored (kept for callers of the planar-contact rule it once set).

    Returns
    -------
    Pose
        The most stable of :func:`stable_poses`, with every candidate face, its tilt angle,
        probability and whether it is stable.

    Raises
    ------
    PartError
        ``reason="no_stable_pose"`` when no support face is stable; give the pose with
        :func:`pose_from_matrix` instead.
    """
    return stable_poses(part, limit=1)[0]


def stable_poses(part: Part, *, limit: int = MAX_CANDIDATES) -> tuple:
    """Return every stable resting pose of a part, the most stable first.

    Parameters
    ----------
    part : Part
    limit : int
        At most this many poses.

    Returns
    -------
    tuple of Pose
        Ordered by tilt angle (ties: larger support, then the normal nearest -z, -y, -x in
        the file frame); ``Pose.index`` is the place in this order and ``Pose.probability``
        its quasi-static probability. Every pose shares the same ``candidates``.

    Raises
    ------
    PartError
        ``reason="no_stable_pose"`` when no support face is stable.
    """
    faces = _support_faces(part)
    normals, areas, tilt, heights, allowed = (
        faces["normals"],
        faces["areas"],
        faces["tilt"],
        faces["heights"],
        faces["allowed"],
    )
    order = np.lexsort((normals[:, 0], normals[:, 1], normals[:, 2], -areas, -tilt))
    reasons = faces["reasons"]
    candidates = tuple(
        SupportFace(
            normal=normals[i],
            area=float(areas[i]),
            tilt_angle_deg=float(tilt[i]),
            contact_area=float(faces["contact"][i]),
            height=float(heights[i]),
            allowed=bool(allowed[i]),
            reason=str(reasons[i]),
            probability=float(faces["probability"][i]),
            margin=float(faces["distance"][i]),
        )
        for i in order[:MAX_CANDIDATES]
    )
    if not allowed.any():
        best = order[0]
        raise PartError(
            "no_stable_pose",
            f"no face of the convex hull is a stable support: the centre of mass projects "
            f"inside none of them by {faces['margin']:.2g} mm (best tilt angle "
            f"{tilt[best]:.1f} deg); give the pose explicitly",
            part.name,
        )
    remaining = np.flatnonzero(allowed)
    poses: list[Pose] = []
    com = part.center_of_mass
    while len(remaining) and len(poses) < limit:
        chosen = _choose(remaining, tilt, areas, normals)
        remaining = remaining[remaining != chosen]
        rotation = rotation_to_table(normals[chosen])
        poses.append(
            Pose(
                part_to_rest=_rest_transform(rotation, com, heights[chosen]),
                support_normal=normals[chosen],
                tilt_angle_deg=float(tilt[chosen]),
                given=False,
                candidates=candidates,
                probability=float(faces["probability"][chosen]),
                index=len(poses),
            )
        )
    return tuple(poses)


def pick_pose(part: Part, index: int, poses: tuple | None = None) -> Pose:
    """Return stable pose number ``index`` of a part (0: the most stable).

    Parameters
    ----------
    part : Part
    index : int
    poses : tuple of Pose, optional
        The part's :func:`stable_poses`, if already computed.

    Raises
    ------
    PartError
        ``reason="bad_pose"`` when the part has no pose of that number,
        ``"no_stable_pose"`` when it has none at all.
    """
    poses = stable_poses(part) if poses is None else poses
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise PartError("bad_pose", f"a pose number is an integer, got {index!r}", part.name)
    if not 0 <= index < len(poses):
        raise PartError(
            "bad_pose",
            f"there is no pose {index}: the part has {len(poses)} stable "
            f"pose{'s' if len(poses) != 1 else ''}, numbered 0 to {len(poses) - 1} "
            "(0 the most stable)",
            part.name,
        )
    return poses[int(index)]


def _support_faces(part: Part) -> dict:
    """Hull facets of a part with their tilt angles, contact, probabilities and stability."""
    mesh = part.mesh
    hull = mesh.convex_hull
    com = part.center_of_mass
    tol = length_tolerance(mesh)
    labels = coplanar_labels(hull, HULL_ANGLE_DEG)
    n_facets = int(labels.max()) + 1
    face_area = hull.area_faces
    sums = np.zeros((n_facets, 3))
    np.add.at(sums, labels, hull.face_normals * face_area[:, None])
    normals = sums / np.linalg.norm(sums, axis=1)[:, None]
    areas = np.bincount(labels, weights=face_area, minlength=n_facets)
    # a hull facet's plane supports the whole part: its offset is that of its own corners
    corner_offsets = np.einsum("fkd,fd->fk", hull.triangles, normals[labels]).max(axis=1)
    offsets = np.full(n_facets, -np.inf)
    np.maximum.at(offsets, labels, corner_offsets)
    heights = offsets - normals @ com
    distance = _edge_distance(hull, labels, normals, com - heights[:, None] * normals)
    tilt = np.degrees(np.arctan2(distance, heights))
    contact = _planar_contact(mesh, normals, offsets, tol)
    margin = max(STABLE_MARGIN_REL * float(np.linalg.norm(mesh.extents)), tol)
    probability = np.bincount(labels, weights=rest_probabilities(hull, com), minlength=n_facets)
    allowed = (tilt > 0) & (distance >= margin)
    reasons = np.where(allowed, "", "unstable").astype(object)
    _rocking(hull, labels, normals, com, heights, distance, tilt, probability, allowed, reasons)
    return {
        "normals": normals,
        "areas": areas,
        "heights": heights,
        "distance": distance,
        "tilt": tilt,
        "contact": contact,
        "probability": probability,
        "allowed": allowed,
        "reasons": reasons,
        "margin": margin,
    }


ROCK_DEG = 5.0
"""Hull facets within this angle of a stable facet, connected to it, are the rough face it
belongs to (a scanned or cast face: many facets a few degrees apart)."""

MAX_ROCKING = 32
"""Stable facets examined for a rough face, the most probable first (a rough face's facets
hold its probability; a finely faceted sphere's thousands of facets each hold little)."""

ROCK_FACTOR = 3.0
"""A rough face counts as one support when tipping off it takes this many times more than
the part rocks on it (a curved face, a cylinder lying on its side, rolls instead)."""


def _rocking(hull, labels, normals, com, heights, distance, tilt, probability, allowed, reasons):
    """Merge the stable facets of a rough face into one pose with the face's tilt angle.

    A noisy bottom's hull is many facets a few degrees apart; the part rests on whichever
    holds the centre of mass and rocks onto its neighbours, but it topples off only past the
    rough face's outline. Each stable facet's rough face is the connected set of facets
    within :data:`ROCK_DEG` of it; when the tilt angle over the face's outline exceeds
    :data:`ROCK_FACTOR` times the rocking angle (the largest angle between the facet and the
    face's facets), the facet gets that tilt angle and the face's whole probability, and the
    other stable facets of the face are merged into it (reason ``"merged"``). Arrays are
    changed in place.
    """
    stable = np.flatnonzero(allowed)
    stable = stable[np.lexsort((stable, -probability[stable]))][:MAX_ROCKING]
    n_facets = len(normals)
    pairs = labels[np.asarray(hull.face_adjacency)]
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    if len(stable) == 0 or len(pairs) == 0:
        return
    graph = coo_matrix(
        (np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n_facets, n_facets)
    ).tocsr()
    graph = (graph + graph.T).tocsr()
    chord = 2 * np.sin(np.radians(ROCK_DEG) / 2)
    nearby = cKDTree(normals).query_ball_point(normals[stable], chord)
    corners = np.asarray(hull.vertices)[np.asarray(hull.faces)]
    faces_of = np.argsort(labels, kind="stable")
    starts = np.searchsorted(labels[faces_of], np.arange(n_facets + 1))
    found = []
    for s, close in zip(stable, nearby, strict=True):
        if len(close) < 2:
            continue
        # the facets within the rocking angle connected to s (a breadth-first walk)
        allowed_set = set(close)
        members_list, queue, seen = [], [int(s)], {int(s)}
        while queue:
            f = queue.pop()
            members_list.append(f)
            for g in graph.indices[graph.indptr[f] : graph.indptr[f + 1]]:
                g = int(g)
                if g in allowed_set and g not in seen:
                    seen.add(g)
                    queue.append(g)
        members = np.array(sorted(members_list))
        if len(members) < 2:
            continue
        cosines = np.clip(normals[members] @ normals[s], -1.0, 1.0)
        spread = float(np.degrees(np.arccos(cosines.min())))
        faces = np.concatenate([faces_of[starts[m] : starts[m + 1]] for m in members])
        basis = _plane_basis(normals[s])
        flat = corners[faces].reshape(-1, 3) @ basis.T
        foot = com @ basis.T
        # no outline reaches further than its furthest corner: skip hopeless faces early
        reach = float(np.linalg.norm(flat - foot, axis=1).max())
        if np.degrees(np.arctan2(reach, heights[s])) <= max(ROCK_FACTOR * spread, tilt[s]):
            continue
        try:
            outline = ConvexHull(flat)
        except (QhullError, ValueError):
            continue
        inside = float(-(outline.equations[:, :2] @ foot + outline.equations[:, 2]).max())
        rough_tilt = float(np.degrees(np.arctan2(inside, heights[s])))
        if rough_tilt > ROCK_FACTOR * spread and rough_tilt > tilt[s]:
            found.append((s, set(members.tolist()), rough_tilt, inside))
    # stable facets whose rough faces overlap are one pose: the likeliest stands for it
    found.sort(key=lambda item: (-probability[item[0]], item[0]))
    taken = set()
    for s, members, rough_tilt, inside in found:
        if s in taken:
            continue
        group = set(members)
        for other, other_members, _, _ in found:
            if other != s and other not in taken and other_members & group:
                group |= other_members
        for other in group - {s}:
            if allowed[other]:
                allowed[other] = False
                reasons[other] = "merged"
        rest = sorted(group - {s})
        probability[s] += float(probability[rest].sum())
        probability[rest] = 0.0
        tilt[s] = rough_tilt
        distance[s] = inside
        taken |= group


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) spanning the plane perpendicular to ``normal``."""
    other = np.eye(3)[np.argmin(np.abs(normal))]
    first = np.cross(normal, other)
    first /= np.linalg.norm(first)
    return np.stack([first, np.cross(normal, first)])


def rest_probabilities(hull, center_of_mass) -> np.ndarray:
    """Quasi-static probability of coming to rest on each triangle of a convex hull.

    Parameters
    ----------
    hull : trimesh.Trimesh
        A convex, outward-wound hull.
    center_of_mass : (3,) float
        Inside the hull, mm.

    Returns
    -------
    (t,) float
        Zero for triangles the part topples off; the sum is 1 (less if toppling loops).

    Notes
    -----
    The model of trimesh's ``compute_stable_poses`` (one sample at the exact centre of
    mass), vectorised over the hull: trimesh walks the toppling graph in Python with
    networkx, 0.36 s for a hull of 1,900 triangles, too slow for a 50k-face scan.
    """
    triangles = np.asarray(hull.triangles)
    normals = np.asarray(hull.face_normals)
    com = np.asarray(center_of_mass, float)
    n = len(triangles)
    if n == 0:
        return np.zeros(0)
    # first hit: the solid angle each triangle subtends from the centre of mass
    a, b, c = (triangles[:, k] - com for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))
    div = (
        la * lb * lc
        + np.einsum("ij,ij->i", a, b) * lc
        + np.einsum("ij,ij->i", a, c) * lb
        + np.einsum("ij,ij->i", b, c) * la
    )
    first_hit = np.abs(2.0 * np.arctan2(det, div)) / (4.0 * np.pi)
    # toppling: across the edge whose wedge from the centroid holds the projection
    depth = np.einsum("ij,ij->i", com - triangles[:, 0], normals)
    projection = com - depth[:, None] * normals
    centroid = triangles.mean(axis=1)
    q = projection - centroid
    edge_of = np.zeros(n, dtype=np.int64)
    inside = np.ones(n, bool)
    for k in range(3):
        start = triangles[:, k] - centroid
        end = triangles[:, (k + 1) % 3] - centroid
        # outside the triangle beyond edge k: on the far side of the edge's line
        edge = end - start
        beyond = np.einsum("ij,ij->i", np.cross(edge, projection - triangles[:, k]), normals) < 0
        inside &= ~beyond
        wedge = (np.einsum("ij,ij->i", np.cross(start, q), normals) >= 0) & (
            np.einsum("ij,ij->i", np.cross(q, end), normals) >= 0
        )
        edge_of = np.where(wedge, k, edge_of)
    neighbour = _edge_neighbours(hull)
    successor = np.where(inside, np.arange(n), neighbour[np.arange(n), edge_of])
    successor = np.where(successor < 0, np.arange(n), successor)
    for _ in range(int(np.ceil(np.log2(max(n, 2)))) + 2):
        successor = successor[successor]
    rests = inside[successor]
    return np.bincount(successor[rests], weights=first_hit[rests], minlength=n)


def _edge_neighbours(hull) -> np.ndarray:
    """Triangle (t, 3) across edge k (corner k to k + 1) of each hull triangle; -1 if none."""
    faces = np.asarray(hull.faces)
    n = len(faces)
    edges = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    ends = np.sort(edges, axis=1).astype(np.int64)
    key = ends[:, 0] * (int(faces.max()) + 1) + ends[:, 1]
    order = np.argsort(key, kind="stable")
    pair = key[order][1:] == key[order][:-1]
    neighbour = np.full(3 * n, -1, dtype=np.int64)
    left, right = order[:-1][pair], order[1:][pair]
    neighbour[left] = right // 3
    neighbour[right] = left // 3
    return neighbour.reshape(n, 3)


def _choose(allowed, tilt, areas, normals) -> int:
    best = tilt[allowed].max()
    tied = allowed[tilt[allowed] >= best - TILT_TIE_DEG]
    tied = tied[areas[tied] >= areas[tied].max() * (1 - TOLERANCES.area_tie)]
    key = np.round(normals[tied], 6)
    return int(tied[np.lexsort((key[:, 0], key[:, 1], key[:, 2]))[0]])


def _rest_transform(rotation, com, height) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = -rotation @ com + np.array([0.0, 0.0, height])
    return matrix


def _edge_distance(hull, labels, normals, feet) -> np.ndarray:
    """Signed distance (f,) from each facet's foot point to the nearest edge of the facet.

    Positive inside the facet polygon. Boundary edges keep the winding of their hull face,
    counter-clockwise seen from outside, so ``normal x edge`` points into the polygon.
    """
    edges = hull.edges
    unique = hull.edges_unique_inverse
    rows = np.argsort(unique, kind="stable")
    first, second = rows[0::2], rows[1::2]
    boundary = labels[first // 3] != labels[second // 3]
    rows = np.concatenate([first[boundary], second[boundary]])
    facet = labels[rows // 3]
    start = hull.vertices[edges[rows, 0]]
    direction = hull.vertices[edges[rows, 1]] - start
    inward = np.cross(normals[facet], direction)
    inward /= np.linalg.norm(inward, axis=1)[:, None]
    signed = np.einsum("ij,ij->i", feet[facet] - start, inward)
    distance = np.full(len(normals), np.inf)
    np.minimum.at(distance, facet, signed)
    return distance


def _planar_contact(mesh, normals, offsets, tol) -> np.ndarray:
    """Area (f,) of mesh faces lying flat in each support plane ``normals . x = offsets``."""
    chord = 2 * np.sin(np.radians(CONTACT_ANGLE_DEG) / 2)
    pairs = (
        cKDTree(normals)
        .sparse_distance_matrix(cKDTree(mesh.face_normals), chord, output_type="ndarray")
        .view(np.recarray)
    )
    facet, face = pairs.i.astype(np.int64), pairs.j.astype(np.int64)
    heights = np.einsum("ijk,ik->ij", mesh.triangles[face], normals[facet])
    flat = np.all(np.abs(heights - offsets[facet][:, None]) <= tol, axis=1)
    return np.bincount(facet[flat], weights=mesh.area_faces[face[flat]], minlength=len(normals))


def pose_from_matrix(part: Part, matrix) -> Pose:
    """Accept a user-given pose and put the part on the table.

    Parameters
    ----------
    part : Part
    matrix : (4, 4) array_like
        Rigid transform from the file frame to a frame whose +z points away from the table.
        Its translation is replaced: the part is moved so its lowest point is at z = 0 and
        its centre of mass above the origin.

    Returns
    -------
    Pose
        ``given=True``, with the tilt angle of the support polygon the part then stands on;
        ``warnings`` say if it rests on an edge or a point or would topple.

    Raises
    ------
    PartError
        ``reason="bad_setting"`` when the matrix is not 4 x 4, not finite or not rigid.
    """
    try:
        matrix = np.array(matrix, dtype=float)
    except (TypeError, ValueError):
        raise PartError(
            "bad_setting", "the pose must be a 4 x 4 matrix of numbers", part.name
        ) from None
    if matrix.shape != (4, 4):
        raise PartError("bad_setting", f"the pose must be 4 x 4, got {matrix.shape}", part.name)
    if not np.isfinite(matrix).all():
        raise PartError("bad_setting", "the pose holds NaN or infinite values", part.name)
    rotation = matrix[:3, :3]
    if not np.allclose(matrix[3], [0, 0, 0, 1], atol=TOLERANCES.pose_affine):
        raise PartError("bad_setting", "the pose's last row must be 0 0 0 1", part.name)
    rigid = np.allclose(rotation.T @ rotation, np.eye(3), atol=TOLERANCES.pose_rigid)
    if not rigid or np.linalg.det(rotation) < 0:
        raise PartError(
            "bad_setting",
            "the pose's rotation is not a proper rotation (orthonormal, determinant +1)",
            part.name,
        )
    com = part.center_of_mass
    rest = (part.mesh.vertices - com) @ rotation.T
    height = -float(rest[:, 2].min())
    transform = _rest_transform(rotation, com, height)
    support_normal = rotation.T @ np.array([0.0, 0.0, -1.0])
    tol = length_tolerance(part.mesh)
    rest[:, 2] += height
    touching = rest[rest[:, 2] <= tol][:, :2]
    warnings = []
    area, distance = 0.0, 0.0
    try:
        hull = ConvexHull(touching)
        area = float(hull.volume)
        # hull.equations: a . p + b <= 0 inside, a unit; distance of the origin to each edge
        distance = float(-hull.equations[:, 2].max())
    except (QhullError, ValueError):
        warnings.append("the part rests on an edge or a point, not on a face")
    tilt = float(np.degrees(np.arctan2(distance, height)))
    top = np.array([(part.mesh.vertices @ support_normal).max()])
    contact = float(_planar_contact(part.mesh, support_normal[None], top, tol)[0])
    if area and tilt <= 0:
        warnings.append(
            f"the centre of mass is outside the support polygon (tilt {tilt:.1f} deg): "
            "the part would topple"
        )
    face = SupportFace(
        normal=support_normal,
        area=area,
        tilt_angle_deg=tilt,
        contact_area=contact,
        height=height,
        allowed=not warnings,
        reason="" if not warnings else "unstable",
        margin=float(distance),
    )
    return Pose(
        part_to_rest=transform,
        support_normal=support_normal,
        tilt_angle_deg=tilt,
        given=True,
        candidates=(face,),
        warnings=tuple(warnings),
    )
