"""Fingertip inserts shaped to the parts they grip: imprints, solids and contacts (manifold3d).

An insert is the blank a kit's fingertip declares (:class:`~fingerplan.model.InsertSpec`)
minus the **imprint** of every part it serves. Everything here is in mm.

**Frames.** The insert frame I of a finger has its origin at the pad centre on the pad face
(the blank's mounting face), ``z_I`` along the pad's outward normal (towards the part),
``x_I`` along the first pad axis and ``y_I = z_I x x_I``. The blank is ``|x_I| <= a / 2``,
``|y_I| <= b / 2``, ``0 <= z_I <= t`` for ``size = (a, b, t)``. STL files are written in the
fingertip's frame A (``insert_to_tip``); for the left finger A is the frame the mirrored
chain gives its fingertip, ``M_x (right tip frame) M_y`` (a proper rotation).

**The insert grasp.** A part keeps the pose plan.json gives it (``part_to_gripper``); only
the jaws move. With the pads the part touches the pad plane; with inserts of thickness
``t`` the jaws stand ``t - d`` further open, so that the part sits ``d`` deep in each
insert: ``jaw = jaw_pad + t - d``. The pre-grasp opening grows by ``t`` (clipped to the
stroke), so the open inserts stand where the open pads' fingertips stood, which the plan
has proven clear of the descent. The depth ``d`` is the most the wall, the other finger and
the keep-outs allow (see :func:`insert_grasp` and :func:`design_imprints`).

**The imprint** of a part on one finger is the part swept along the closing motion, from
the pre-grasp opening to the grasp, grown by the printing clearance ``c`` and set back by
``c`` along the closing direction: in I, ``P (+) K`` with the convex kernel
``K = hull(B + h z_I, B + (h + s) z_I)``, ``B`` a ball of radius ``c`` (an icosahedron with
in-radius ``c`` and a vertex at ``-h z_I``, so ``K`` touches the origin), ``s`` the jaw
travel. Equivalently: the part's imprint grown by ``c`` everywhere, and the jaws close
``c`` further, until the insert meets the part. Where the part's surface faces the insert
squarely the insert's surface is the part's own (the gap is 0); it opens to ``c`` where the
surface runs along the closing direction, ``c (1 - cos theta)`` for a surface tilted by
``theta`` from square-on (a ball would give exactly this). So the contact surface is the
un-grown imprint on the closing side, and the sides the part slides past keep the full
clearance. Where the open inserts would still meet the part during the descent, the part's
descent at the pre-grasp opening is swept too (``hull(B, B + L e)``, ``e`` the descent
direction, no set-back).

**Minkowski sums.** manifold3d's own ``minkowski_sum`` is exact but slow for non-convex
parts (a hull per face pair, then a union). The imprint is built from the same pieces with
fewer of them: the part is cut to the region that can reach the blank, split into
connected pieces and, while a piece is not convex, halved by planes (exact: the sum
distributes over the union). A convex piece's sum is the hull of the vertex sums; a
non-convex one's is the piece itself with ``hull(f (+) K)`` for every face ``f`` whose
piece reaches the blank (``0`` is in ``K``, so nothing else is needed). manifold3d unites
the pieces (``batch_boolean``) and subtracts them from the blank.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import igl
import manifold3d as m3
import numpy as np
import trimesh

from fingerplan.model import Fingertip, InsertSpec
from fingerplan.model.rotations import ROTATIONS

__all__ = [
    "MIN_CLEARANCE",
    "GAP_BETWEEN_INSERTS",
    "InsertFrames",
    "InsertGrasp",
    "Imprint",
    "ContactPatch",
    "ShapedInsert",
    "insert_frames",
    "insert_grasp",
    "design_imprints",
    "shape_insert",
    "contact_patch",
    "select_contacts",
    "to_manifold",
    "to_trimesh",
    "surface_distance",
    "inside",
]

MIN_CLEARANCE = 0.01
"""Smallest clearance the kernel is built with, mm: a zero clearance gives flat hulls."""

GAP_BETWEEN_INSERTS = 0.5
"""Least gap between the two inserts' outer faces at the grasp, mm."""

SPLIT_DEPTH = 5
"""How often a non-convex piece of a part is halved before its faces are summed one by one."""

MIN_SPLIT_FACES = 48
"""A non-convex piece with fewer faces is summed face by face without halving."""

CONVEX_RTOL = 1e-7
"""A piece is convex when its hull's volume exceeds its own by at most this fraction."""

SAMPLE_EDGE = 0.5
"""Longest triangle edge when the part's surface is sampled for contacts, mm."""

DESCENT_MARGIN = 1.0
"""The descent sweep starts this far beyond the blank, mm."""

_EZ = np.array([0.0, 0.0, 1.0])


def to_manifold(vertices, faces) -> m3.Manifold:
    """Return a manifold3d solid of a closed triangle mesh (vertices in mm).

    Raises
    ------
    ValueError
        If manifold3d refuses the mesh (it is not a closed, oriented 2-manifold).
    """
    # Double precision where this manifold3d has it: a part's vertices are not rounded.
    kind = getattr(m3, "Mesh64", None)
    dtype = np.float64 if kind is not None else np.float32
    mesh = (kind or m3.Mesh)(
        vert_properties=np.array(vertices, dtype=dtype, order="C"),
        tri_verts=np.array(faces, dtype=np.uint64 if kind is not None else np.uint32, order="C"),
    )
    solid = m3.Manifold(mesh)
    status = solid.status()
    if status != m3.Error.NoError:
        raise ValueError(f"manifold3d refuses the mesh: {status.name}")
    return solid


def to_trimesh(solid: m3.Manifold) -> trimesh.Trimesh:
    """Return a manifold3d solid as a trimesh (float64 vertices, mm)."""
    mesh = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    return trimesh.Trimesh(vertices, faces, process=False)


def surface_distance(mesh: trimesh.Trimesh, points) -> np.ndarray:
    """Return each point's distance to a mesh's surface, (n,) mm (libigl's AABB tree)."""
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(points) or not len(mesh.faces):
        return np.full(len(points), np.inf)
    squared, _face, _closest = igl.point_mesh_squared_distance(
        points,
        np.ascontiguousarray(mesh.vertices, dtype=np.float64),
        np.ascontiguousarray(mesh.faces, dtype=np.int64),
    )
    return np.sqrt(np.asarray(squared, dtype=float))


def inside(mesh: trimesh.Trimesh, points) -> np.ndarray:
    """Return which points lie inside a closed mesh, (n,) bool (libigl's fast winding number).

    The winding number is 1 inside and 0 outside a closed, outward mesh, and robust to the
    rays along faces and edges that trip up crossing counts.
    """
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(points) or not len(mesh.faces):
        return np.zeros(len(points), dtype=bool)
    winding = igl.fast_winding_number(
        np.ascontiguousarray(mesh.vertices, dtype=np.float64),
        np.ascontiguousarray(mesh.faces, dtype=np.int64),
        points,
    )
    return np.asarray(winding, dtype=float) > 0.5


def _frame(rotation, origin) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = origin
    return out


@dataclass(frozen=True, eq=False, slots=True)
class InsertFrames:
    """Where the insert frame I sits on a configuration's fingertips.

    Attributes
    ----------
    insert_to_tip : (4, 4) float
        I in the fingertip's frame A (the same for both fingers).
    tip_to_gripper_open : (2, 4, 4) float
        The right and left fingertip's frame A in G with the right jaw at x = 0 (the left
        one's at -0); see :meth:`insert_to_gripper`.
    """

    insert_to_tip: np.ndarray
    tip_to_gripper_open: np.ndarray

    def insert_to_gripper(self, jaw_x: float) -> np.ndarray:
        """Return I of the right and left finger in G with the right jaw at ``jaw_x``, (2, 4, 4)."""
        out = self.tip_to_gripper_open.copy()
        out[0, 0, 3] += jaw_x
        out[1, 0, 3] -= jaw_x
        return out @ self.insert_to_tip


def insert_frames(tip: Fingertip, tip_rotation, tip_origin) -> InsertFrames:
    """Return the insert frames of a configuration.

    Parameters
    ----------
    tip : Fingertip
    tip_rotation : (3, 3) int
        Orientation of the right fingertip's frame A in G.
    tip_origin : (3,) float
        Its input interface in G with the right jaw at x = 0, mm.

    Returns
    -------
    InsertFrames
    """
    x_axis = tip.pad_axes[0].astype(float)
    z_axis = tip.pad_normal.astype(float)
    y_axis = np.cross(z_axis, x_axis)
    insert_to_tip = _frame(np.stack([x_axis, y_axis, z_axis], axis=1), tip.pad_center)
    right = _frame(np.asarray(tip_rotation, dtype=float), np.asarray(tip_origin, dtype=float))
    mirror_x, mirror_y = np.diag([-1.0, 1, 1, 1]), np.diag([1.0, -1, 1, 1])
    left = mirror_x @ right @ mirror_y
    return InsertFrames(insert_to_tip, np.stack([right, left]))


def keepouts_in_insert(tip: Fingertip) -> np.ndarray:
    """Return the blank's holes in I as ``(x, y, radius, depth)`` rows, (k, 4), mm."""
    spec = tip.insert
    x_axis = tip.pad_axes[0].astype(float)
    y_axis = np.cross(tip.pad_normal.astype(float), x_axis)
    out = np.zeros((len(spec.keepouts), 4))
    for i, (a, b, diameter, depth) in enumerate(spec.keepouts):
        offset = a * tip.pad_axes[0] + b * tip.pad_axes[1]
        out[i] = [offset @ x_axis, offset @ y_axis, diameter / 2, depth]
    return out


@dataclass(frozen=True, eq=False, slots=True)
class InsertGrasp:
    """Where the jaws stand when inserts grip a part that plan.json places.

    Attributes
    ----------
    jaw_x, pre_grasp_jaw_x : float
        The right jaw at the grasp and at the pre-grasp opening, mm.
    depth : float
        How deep the part's grasp points sit in each insert, mm.
    travel : float
        ``pre_grasp_jaw_x - jaw_x``, mm.
    insert_to_gripper : (2, 4, 4) float
        I of the right and left finger in G at the grasp.
    descent : (2, 3) float
        The part's motion relative to each insert during the descent, unit, in I.
    """

    jaw_x: float
    pre_grasp_jaw_x: float
    depth: float
    travel: float
    insert_to_gripper: np.ndarray
    descent: np.ndarray


def max_depth(spec: InsertSpec, grasp_width: float) -> float:
    """Return the deepest a part may sit in the inserts: wall behind it, gap between them."""
    wall = spec.thickness - spec.min_wall
    between = grasp_width / 2 - GAP_BETWEEN_INSERTS / 2
    return float(min(wall, between))


def insert_grasp(
    frames: InsertFrames,
    spec: InsertSpec,
    jaw_x: float,
    pre_grasp_jaw_x: float,
    jaw_open_x: float,
    depth: float,
) -> InsertGrasp | str:
    """Place the jaws for a grasp with inserts, or say why they cannot stand there.

    Parameters
    ----------
    frames : InsertFrames
    spec : InsertSpec
    jaw_x, pre_grasp_jaw_x : float
        The plan's right jaw at the pad grasp and at its pre-grasp opening, mm.
    jaw_open_x : float
        The gripper's full opening, mm.
    depth : float
        How deep the part should sit in the inserts, mm (>= 0).

    Returns
    -------
    InsertGrasp, or a reason (str)
    """
    if depth < 0:
        return "the part cannot sit in the inserts: no depth is left for it"
    jaw = jaw_x + spec.thickness - depth
    if jaw > jaw_open_x + 1e-9:
        return f"the inserts need the jaws at {jaw:.2f} mm, past the stroke's {jaw_open_x:.2f} mm"
    pre = min(pre_grasp_jaw_x + spec.thickness, jaw_open_x)
    pre = max(pre, jaw)
    poses = frames.insert_to_gripper(jaw)
    # In G the part comes from +z towards the gripper while it descends.
    descent = np.stack([poses[k, :3, :3].T @ _EZ for k in range(2)])
    return InsertGrasp(float(jaw), float(pre), float(depth), float(pre - jaw), poses, descent)


# -- kernels --------------------------------------------------------------------------------


def _ball(clearance: float) -> np.ndarray:
    """Vertices of an icosahedron with in-radius ``clearance`` and a vertex at -z, (12, 3)."""
    ico = trimesh.creation.icosahedron()
    vertices = ico.vertices / np.linalg.norm(ico.vertices[0])
    # Turn vertex 0 onto -z.
    v0 = vertices[0]
    target = -_EZ
    axis = np.cross(v0, target)
    if np.linalg.norm(axis) < 1e-12:
        rotation = np.eye(3) if v0 @ target > 0 else np.diag([1.0, -1, -1])
    else:
        angle = math.acos(float(np.clip(v0 @ target, -1, 1)))
        rotation = trimesh.transformations.rotation_matrix(angle, axis)[:3, :3]
    vertices = vertices @ rotation.T
    inradius = np.min(
        np.abs(np.einsum("ij,ij->i", ico.face_normals @ rotation.T, vertices[ico.faces[:, 0]]))
    )
    return vertices * (clearance / inradius)


def closing_kernel(clearance: float, travel: float) -> np.ndarray:
    """Vertices of ``K = hull(B + h z, B + (h + travel) z)`` in I (see the module docstring)."""
    ball = _ball(max(clearance, MIN_CLEARANCE))
    h = -ball[:, 2].min()
    return np.vstack([ball + h * _EZ, ball + (h + travel) * _EZ])


def descent_kernel(clearance: float, direction, length: float) -> np.ndarray:
    """Vertices of ``hull(B, B + length e)``: the descent swept, grown, not set back."""
    ball = _ball(max(clearance, MIN_CLEARANCE))
    return np.vstack([ball, ball + length * np.asarray(direction, dtype=float)])


# -- Minkowski sums by pieces ---------------------------------------------------------------


def _convex(solid: m3.Manifold) -> bool:
    volume = solid.volume()
    return solid.hull().volume() - volume <= CONVEX_RTOL * max(volume, 1e-12)


def _leaves(solid: m3.Manifold, depth: int) -> list:
    """Split a solid into pieces that are convex or cannot usefully be halved again."""
    out = []
    for piece in solid.decompose():
        if piece.is_empty():
            continue
        if _convex(piece):
            out.append((piece, True))
        elif depth == 0 or piece.num_tri() < MIN_SPLIT_FACES:
            out.append((piece, False))
        else:
            box = np.asarray(piece.bounding_box(), dtype=float)
            lo, hi = box[:3], box[3:]
            axis = int(np.argmax(hi - lo))
            normal = np.zeros(3)
            normal[axis] = 1.0
            first, second = piece.split_by_plane(normal, float((lo[axis] + hi[axis]) / 2))
            out += _leaves(first, depth - 1) + _leaves(second, depth - 1)
    return out


def _boxes_meet(lo, hi, box_lo, box_hi) -> np.ndarray:
    return np.all((lo <= box_hi) & (hi >= box_lo), axis=-1)


def minkowski_pieces(solid: m3.Manifold, kernel: np.ndarray, box_lo, box_hi) -> list:
    """Return convex and non-convex pieces whose union is ``solid (+) hull(kernel)`` near a box.

    Parameters
    ----------
    solid : manifold3d.Manifold
        Already cut to the region that can reach the box.
    kernel : (k, 3) float
        Vertices of a convex kernel containing the origin, mm.
    box_lo, box_hi : (3,) float
        Only what reaches this box matters.

    Returns
    -------
    list of manifold3d.Manifold
    """
    k_lo, k_hi = kernel.min(axis=0), kernel.max(axis=0)
    pieces = []
    for leaf, convex in _leaves(solid, SPLIT_DEPTH):
        vertices = np.asarray(leaf.to_mesh64().vert_properties, dtype=float)[:, :3]
        if convex:
            points = (vertices[:, None, :] + kernel[None, :, :]).reshape(-1, 3)
            pieces.append(m3.Manifold.hull_points(points))
            continue
        pieces.append(leaf)
        mesh = leaf.to_mesh64()
        triangles = vertices[np.asarray(mesh.tri_verts, dtype=np.int64)]
        reach = _boxes_meet(
            triangles.min(axis=1) + k_lo, triangles.max(axis=1) + k_hi, box_lo, box_hi
        )
        for triangle in triangles[reach]:
            points = (triangle[:, None, :] + kernel[None, :, :]).reshape(-1, 3)
            pieces.append(m3.Manifold.hull_points(points))
    return pieces


def _cut(solid: m3.Manifold, lo, hi) -> m3.Manifold:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return solid ^ m3.Manifold.cube(list(hi - lo)).translate(list(lo))


# -- imprints -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, slots=True)
class Imprint:
    """What one part takes out of one finger's blank.

    Attributes
    ----------
    solid : manifold3d.Manifold
        The imprint cut to the blank (plus a hair), in I.
    part : trimesh.Trimesh
        The part at the grasp, in I.
    seconds : float
    """

    solid: m3.Manifold
    part: trimesh.Trimesh
    seconds: float


def blank_box(spec: InsertSpec) -> tuple[np.ndarray, np.ndarray]:
    """Return the blank as ``(lo, hi)`` corners in I, mm."""
    a, b, t = spec.size
    return np.array([-a / 2, -b / 2, 0.0]), np.array([a / 2, b / 2, t])


def imprint(
    part_in_insert: trimesh.Trimesh,
    spec: InsertSpec,
    travel: float,
    descent=None,
) -> Imprint:
    """Return the imprint of a part at its grasp on one finger's blank.

    Parameters
    ----------
    part_in_insert : trimesh.Trimesh
        The part at the grasp, in I (closed, outward).
    spec : InsertSpec
    travel : float
        Jaw travel from the pre-grasp opening to the grasp, mm.
    descent : (3,) float, optional
        The part's direction of motion relative to the insert while the gripper descends,
        in I; the descent at the pre-grasp opening is swept too when given.

    Returns
    -------
    Imprint

    Raises
    ------
    ValueError
        If manifold3d refuses the part's mesh.
    """
    start = time.perf_counter()
    lo, hi = blank_box(spec)
    eps = 1e-3
    part = to_manifold(part_in_insert.vertices, part_in_insert.faces)
    kernel = closing_kernel(spec.clearance, travel)
    reach = np.abs(kernel[:, :2]).max() + eps
    big = 1e4
    # Only what lies below the blank's outer face (the sweep moves the part outwards) and
    # within the kernel's reach of its sides can end up inside the blank.
    region = _cut(
        part, [lo[0] - reach, lo[1] - reach, -big], [hi[0] + reach, hi[1] + reach, hi[2] + eps]
    )
    pieces = []
    if not region.is_empty():
        pieces += minkowski_pieces(region, kernel, lo - eps, hi + eps)
    if descent is not None:
        direction = np.asarray(descent, dtype=float)
        start_part = part.translate(list(travel * _EZ))
        r = np.abs(_ball(max(spec.clearance, MIN_CLEARANCE))).max() + eps
        # The part comes along +direction (an axis of I); all of it that lies before the
        # blank along that axis sweeps through.
        box_lo = lo - r + np.where(direction > 0.5, -big, 0.0)
        box_hi = hi + r + np.where(direction < -0.5, big, 0.0)
        coming = _cut(start_part, box_lo, box_hi)
        if not coming.is_empty():
            extent = np.asarray(coming.bounding_box(), dtype=float)
            far = max(float(lo @ direction), float(hi @ direction))
            near = min(float(extent[:3] @ direction), float(extent[3:] @ direction))
            length = max(far - near, 0.0) + 2 * r
            kernel_d = descent_kernel(spec.clearance, direction, length)
            pieces += minkowski_pieces(coming, kernel_d, lo - eps, hi + eps)
    if pieces:
        solid = _cut(m3.Manifold.batch_boolean(pieces, m3.OpType.Add), lo - 2 * eps, hi + 2 * eps)
    else:
        solid = m3.Manifold()
    solid.num_tri()  # evaluate here, so that the time is the imprint's
    return Imprint(solid, part_in_insert, time.perf_counter() - start)


TIP_RELIEF = 1.0
"""Radius round a sharp tip that is relieved rather than seated on, mm."""

SEAT_MIN_FACING = 0.2
"""Samples whose normal is within this cosine of square to the closing seat the part."""


def _sharp_vertices(part: trimesh.Trimesh, lo, hi) -> np.ndarray:
    """Vertices inside a box where the surface turns by more than 60 degrees (tips)."""
    near = np.flatnonzero(np.all((part.vertices >= lo) & (part.vertices <= hi), axis=1))
    if not len(near):
        return near
    sharp = []
    normals = part.face_normals
    for v in near:
        faces = part.vertex_faces[v]
        faces = faces[faces >= 0]
        if len(faces) and np.min(normals[faces] @ part.vertex_normals[v]) < 0.5:
            sharp.append(v)
    return np.array(sharp, dtype=np.int64)


def seat_offset(solid: m3.Manifold, part: trimesh.Trimesh, spec: InsertSpec):
    """How much further the part could close into its imprint before it first touches.

    Square-on the imprint fits the part; on faces inclined to the closing (a cone's socket)
    the grown imprint leaves a gap that the jaws would close. For each surface sample and
    each smooth vertex facing the closing by more than :data:`SEAT_MIN_FACING`, the
    distance along the closing to the imprint's surface is its gap over that cosine; the
    least of them, slightly shortened. Sharp tips (a cone's apex) would touch first and
    seat the part on a point: they are left out, and get a relief instead.

    Returns
    -------
    offset : float
        mm (>= 0).
    tips : (k, 3) float
        The sharp vertices in the blank, in I.
    """
    lo, hi = blank_box(spec)
    points, normals, _areas = surface_samples(part, lo, hi)
    tips = _sharp_vertices(part, lo, hi)
    near = np.all((part.vertices >= lo) & (part.vertices <= hi), axis=1)
    near[tips] = False
    # The mesh's own vertices too: on a faceted surface they stand out furthest.
    points = np.vstack([points, part.vertices[near]])
    normals = np.vstack([normals, part.vertex_normals[near]])
    facing = -normals[:, 2]
    use = facing > SEAT_MIN_FACING
    for tip in part.vertices[tips]:  # the tips' neighbourhoods get the relief
        use &= np.linalg.norm(points - tip, axis=1) > TIP_RELIEF
    if not use.any() or solid.is_empty():
        return 0.0, part.vertices[tips]
    gaps = surface_distance(to_trimesh(solid), points[use])
    along = gaps / facing[use]
    return float(max(0.0, 0.95 * along.min() - 1e-4)), part.vertices[tips]


def _seated(found: Imprint, spec: InsertSpec) -> Imprint:
    """Move an imprint towards the part by its seat offset (the part closes into it)."""
    offset, tips = seat_offset(found.solid, found.part, spec)
    if offset <= 0:
        return found
    lo, hi = blank_box(spec)
    moved = found.solid.translate([0.0, 0.0, offset])
    if len(tips):
        radius = max(TIP_RELIEF, offset + max(spec.clearance, MIN_CLEARANCE)) + 0.05
        relief = [m3.Manifold.sphere(radius, 16).translate(list(tip)) for tip in tips]
        moved = m3.Manifold.batch_boolean([moved, *relief], m3.OpType.Add)
    moved = _cut(moved, lo - 2e-3, hi + 2e-3)
    return Imprint(moved, found.part, found.seconds)


def forbidden_prisms(spec: InsertSpec, holes: np.ndarray) -> list:
    """Return the regions the imprint must stay out of, as ``(solid, top_z)`` pairs in I.

    The wall behind the imprint (``z_I < min_wall``) and every hole grown by the wall.
    """
    lo, hi = blank_box(spec)
    wall = spec.min_wall
    out = []
    if wall > 0:
        out.append((_cut_box(lo, [hi[0], hi[1], wall]), wall))
    for x, y, radius, depth in holes:
        top = min(depth + wall, spec.thickness + 1.0)
        grown = (radius + wall) / math.cos(math.pi / 48)  # the polygon round the circle
        cylinder = m3.Manifold.cylinder(top, grown, circular_segments=48).translate([x, y, 0.0])
        out.append((cylinder, top))
    return out


def _cut_box(lo, hi) -> m3.Manifold:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return m3.Manifold.cube(list(hi - lo)).translate(list(lo))


def intrusion(solid: m3.Manifold, prisms: list) -> float:
    """Return how far an imprint reaches into the forbidden prisms along ``-z_I``, mm (>= 0)."""
    worst = 0.0
    for prism, top in prisms:
        inside = solid ^ prism
        if inside.is_empty() or inside.volume() < 1e-9:
            continue
        low = float(np.asarray(inside.bounding_box())[2])
        worst = max(worst, top - low)
    return worst


def holes_solid(spec: InsertSpec, holes: np.ndarray) -> m3.Manifold:
    """Return the fastening holes as one solid in I (they are drilled from the mounting face)."""
    parts = [
        m3.Manifold.cylinder(depth + 0.01, radius, circular_segments=48).translate([x, y, -0.01])
        for x, y, radius, depth in holes
    ]
    return m3.Manifold.batch_boolean(parts, m3.OpType.Add) if parts else m3.Manifold()


@dataclass(frozen=True, eq=False, slots=True)
class DesignedImprints:
    """A part's imprints on both fingers at its insert grasp.

    Attributes
    ----------
    grasp : InsertGrasp
    imprints : tuple of two Imprint
        Right, left.
    reduced : float
        How much shallower than the deepest the part had to sit for the keep-outs, mm.
    seconds : float
    """

    grasp: InsertGrasp
    imprints: tuple
    reduced: float
    seconds: float


def design_imprints(
    part_vertices_gripper: np.ndarray,
    faces: np.ndarray,
    frames: InsertFrames,
    spec: InsertSpec,
    holes: np.ndarray,
    jaw_x: float,
    pre_grasp_jaw_x: float,
    grasp_width: float,
    jaw_open_x: float,
) -> DesignedImprints | str:
    """Place a part's insert grasp as deep as allowed and cut its imprint on both fingers.

    The depth starts at the deepest the wall and the other insert allow; where an imprint
    reaches into the wall behind it or around a hole, the part is raised by that much
    (the imprint at a shallower depth lies within the deeper one moved back) and cut again.

    Parameters
    ----------
    part_vertices_gripper : (v, 3) float
        The part at the plan's grasp in G, mm.
    faces : (f, 3) int
    frames : InsertFrames
    spec : InsertSpec
    holes : (k, 4) float
        :func:`keepouts_in_insert`.
    jaw_x, pre_grasp_jaw_x, grasp_width, jaw_open_x : float
        From the plan and the gripper, mm.

    Returns
    -------
    DesignedImprints, or a reason (str)
    """
    start = time.perf_counter()
    prisms = forbidden_prisms(spec, holes)
    depth = max_depth(spec, grasp_width)
    deepest = depth
    for _attempt in range(4):
        grasp = insert_grasp(frames, spec, jaw_x, pre_grasp_jaw_x, jaw_open_x, depth)
        if isinstance(grasp, str):
            return grasp
        imprints = []
        for k in range(2):
            gripper_to_insert = np.linalg.inv(grasp.insert_to_gripper[k])
            vertices = trimesh.transform_points(part_vertices_gripper, gripper_to_insert)
            mesh = trimesh.Trimesh(vertices, faces, process=False)
            try:
                imprints.append(imprint(mesh, spec, grasp.travel, grasp.descent[k]))
            except ValueError as error:
                return f"the imprint cannot be cut: {error}"
        imprints = [_seated(i, spec) for i in imprints]
        over = max(intrusion(i.solid, prisms) for i in imprints)
        if over <= 1e-6:
            return DesignedImprints(
                grasp, tuple(imprints), deepest - depth, time.perf_counter() - start
            )
        depth = depth - over - 1e-3
        if depth < 0:
            return (
                "a keep-out (the wall behind the insert or a fastening hole) leaves no room for "
                "the part's imprint"
            )
    return "the imprint keeps reaching into a keep-out"


# -- the shaped insert ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False, slots=True)
class ShapedInsert:
    """One finger's insert: the blank minus holes and imprints, a single solid.

    Attributes
    ----------
    solid : manifold3d.Manifold
        In I.
    mesh : trimesh.Trimesh
        The same, watertight, in I.
    volume : float
        mm^3.
    mass : float
        kg.
    dropped_volume : float
        Material cut loose from the body by the imprints and left out, mm^3.
    seconds : float
    """

    solid: m3.Manifold
    mesh: trimesh.Trimesh
    volume: float
    mass: float
    dropped_volume: float
    seconds: float


def shape_insert(spec: InsertSpec, holes: np.ndarray, imprints) -> ShapedInsert | str:
    """Subtract the holes and the imprints from the blank, keep the body on the mounting face.

    Parameters
    ----------
    spec : InsertSpec
    holes : (k, 4) float
    imprints : iterable of manifold3d.Manifold
        In I.

    Returns
    -------
    ShapedInsert, or a reason (str)
    """
    start = time.perf_counter()
    lo, hi = blank_box(spec)
    cuts = [s for s in imprints if not s.is_empty()]
    if len(spec.keepouts):
        cuts.append(holes_solid(spec, holes))
    solid = _cut_box(lo, hi)
    if cuts:
        solid = solid - m3.Manifold.batch_boolean(cuts, m3.OpType.Add)
    if solid.status() != m3.Error.NoError:
        return f"the boolean failed: {solid.status().name}"
    pieces = [p for p in solid.decompose() if not p.is_empty()]
    if not pieces:
        return "nothing of the blank is left"
    volumes = [p.volume() for p in pieces]
    body = pieces[int(np.argmax(volumes))]
    dropped = float(sum(volumes) - max(volumes))
    mesh = to_trimesh(body)
    if not mesh.is_watertight or not mesh.is_winding_consistent:
        return "the shaped insert is not a watertight solid"
    volume = float(body.volume())
    return ShapedInsert(
        body, mesh, volume, volume * spec.density * 1e-6, dropped, time.perf_counter() - start
    )


# -- contacts -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, slots=True)
class ContactPatch:
    """Where a part's surface lies within the contact tolerance of an insert's surface.

    Attributes
    ----------
    points : (n, 3) float
        Sample points of the part's surface in contact, in I.
    normals : (n, 3) float
        The part's outward unit normals there (pointing into the insert), in I.
    areas : (n,) float
        Surface area each sample stands for, mm^2.
    gaps : (n,) float
        Distance to the insert's surface, mm.
    candidates : (m, 3) float
        Every sample tested (a superset of ``points``), in I; with ``candidate_normals``,
        ``candidate_areas`` and ``in_contact`` (m,) bool.
    """

    points: np.ndarray
    normals: np.ndarray
    areas: np.ndarray
    gaps: np.ndarray
    candidates: np.ndarray = field(repr=False)
    candidate_normals: np.ndarray = field(repr=False)
    candidate_areas: np.ndarray = field(repr=False)
    in_contact: np.ndarray = field(repr=False)

    @property
    def area(self) -> float:
        """Contact area, mm^2."""
        return float(self.areas.sum())


def surface_samples(part: trimesh.Trimesh, lo, hi, edge: float = SAMPLE_EDGE):
    """Sample a part's surface inside a box: subdivided triangles' centroids, normals, areas.

    Returns
    -------
    points, normals : (n, 3) float
    areas : (n,) float
    """
    triangles = part.triangles
    keep = _boxes_meet(triangles.min(axis=1), triangles.max(axis=1), lo, hi)
    faces = part.faces[keep]
    normals_face = part.face_normals[keep]
    if not len(faces):
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    vertices, sub, index = trimesh.remesh.subdivide_to_size(
        part.vertices, faces, max_edge=edge, max_iter=20, return_index=True
    )
    tri = vertices[sub]
    centers = tri.mean(axis=1)
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    inside = np.all((centers >= lo) & (centers <= hi), axis=1) & (areas > 0)
    return centers[inside], normals_face[index][inside], areas[inside]


def contact_patch(
    insert: trimesh.Trimesh,
    part_in_insert: trimesh.Trimesh,
    spec: InsertSpec,
    tolerance: float,
) -> ContactPatch:
    """Find where a part at its grasp lies within ``tolerance`` of an insert's surface.

    Parameters
    ----------
    insert : trimesh.Trimesh
        The shaped insert, in I.
    part_in_insert : trimesh.Trimesh
        The part at the grasp, in I.
    spec : InsertSpec
    tolerance : float
        Contact tolerance, mm.

    Returns
    -------
    ContactPatch
    """
    lo, hi = blank_box(spec)
    pad = tolerance + 1e-6
    points, normals, areas = surface_samples(part_in_insert, lo - pad, hi + pad)
    # Where the part's surface does not face the closing motion the clearance keeps at
    # least c between it and the insert: only a clearance within the tolerance lets it touch.
    if max(spec.clearance, MIN_CLEARANCE) > tolerance:
        possible = normals[:, 2] < 0
    else:
        possible = np.ones(len(points), dtype=bool)
    gaps = np.full(len(points), np.inf)
    if possible.any() and len(insert.faces):
        gaps[possible] = surface_distance(insert, points[possible])
    touch = gaps <= tolerance
    return ContactPatch(
        points[touch],
        normals[touch],
        areas[touch],
        gaps[touch],
        points,
        normals,
        areas,
        touch,
    )


def select_contacts(
    points: np.ndarray, normals: np.ndarray, count: int, scale: float
) -> np.ndarray:
    """Choose up to ``count`` spread-out contacts of a patch (farthest-point sampling).

    Forces at a subset of the points in contact are forces the whole patch can apply, so a
    grasp with the subset holds no better than the patch: its quality is a lower bound.

    Parameters
    ----------
    points, normals : (n, 3) float
    count : int
    scale : float
        Length that weighs a unit difference of normals against positions, mm.

    Returns
    -------
    (k,) int
        Indices, k = min(count, n).
    """
    n = len(points)
    if n <= count:
        return np.arange(n)
    features = np.hstack([points, scale * normals])
    center = np.average(points, axis=0)
    chosen = [int(np.argmax(np.linalg.norm(points - center, axis=1)))]
    distance = np.linalg.norm(features - features[chosen[0]], axis=1)
    while len(chosen) < count:
        nxt = int(np.argmax(distance))
        if distance[nxt] <= 0:
            break
        chosen.append(nxt)
        distance = np.minimum(distance, np.linalg.norm(features - features[nxt], axis=1))
    return np.array(chosen, dtype=np.int64)


def tip_pose(chains, row: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Return the right fingertip's orientation (3, 3) and input interface (3,) at jaw 0."""
    slot = int(chains.tip_slot[row])
    return ROTATIONS[int(chains.orientations[row, slot])], np.asarray(chains.origins[row, slot])
