"""Fingertip inserts shaped to the parts they grip: imprints, solids and contacts.

An insert is the blank a kit's fingertip declares (:class:`~fingerplan.model.InsertSpec`)
cut down to the **imprint** of every part it serves. Everything here is in mm.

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

**The shaped surface is a height field along the jaw axis.** The jaws close and open along
``z_I``, so whatever of the blank lies above the part's lowest point in a column
(``x_I, y_I``) would meet the part while closing from the pre-grasp opening (or keep it
from leaving when the jaws open): the insert is the blank below a surface ``z_I = H(x, y)``,
and the imprint is all above it (the closing sweep of the part within the blank). ``H`` is
held at the nodes of a raster over the blank's face (:data:`RASTER_STEP`) and is linear on
the raster's triangles (:mod:`fingerplan.geometry.heightfield`); the STL is exactly that
surface over the blank, the holes drilled by manifold3d.

**The imprint** of a part on one finger: at every node, the lowest point of the part above
it (a depth map), grown by the printing clearance ``c`` with a ball and set back by ``c``
along the closing (:func:`~fingerplan.geometry.heightfield.ball_erosion`): where the part
faces the insert squarely the surface is the part's own (the gap is 0), a face tilted by
``theta`` keeps ``c (1 - cos theta)`` to it, and the sides it slides past keep ``c``.
Where the open inserts would still meet the part during the descent, the part's descent at
the pre-grasp opening is swept over the raster's cells and grown by ``c``. Then the surface
is lowered wherever the part's exact shape between the nodes dips below it (its vertices
and the crossings of its non-convex and silhouette edges with the raster's lines, which is
where a piecewise-linear surface can first meet it), so it lies below the part everywhere
over the blank: at the grasp, and all the way out along ``+z_I`` while the jaws open.

**Seating.** Square-on the imprint fits the part; on faces inclined to the closing (a
cone's socket) the grown imprint leaves a gap that the jaws would close. The surface is
raised by nearly the least vertical gap left between it and the part (the part closes that
much further into it), away from sharp tips (a cone's apex), which get a spherical relief
instead, and lowered again wherever that meets the part.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import igl
import manifold3d as m3
import numpy as np
import trimesh

from fingerplan.geometry import heightfield as hf
from fingerplan.model import Fingertip, InsertSpec
from fingerplan.model.constants import TOLERANCES
from fingerplan.model.rotations import ROTATIONS

__all__ = [
    "RASTER_STEP",
    "blank_corners",
    "GAP_BETWEEN_INSERTS",
    "InsertFrames",
    "InsertGrasp",
    "Imprint",
    "ContactPatch",
    "ShapedInsert",
    "insert_frames",
    "insert_grasp",
    "insert_raster",
    "imprint",
    "design_imprints",
    "shape_insert",
    "contact_patch",
    "select_contacts",
    "to_manifold",
    "to_trimesh",
    "surface_distance",
    "inside",
]

RASTER_STEP = 0.1
"""Spacing of the raster the shaped surface is held on, mm."""

MAX_RASTER_CELLS = 480
"""Most raster cells along a side of the blank (a larger blank gets a coarser raster)."""

GAP_BETWEEN_INSERTS = 0.5
"""Least gap between the two inserts' outer faces at the grasp, mm."""

TIP_RELIEF = 1.0
"""Radius round a sharp tip that is relieved rather than seated on, mm."""

SEAT_SHARE = 0.95
"""Share of the least vertical gap the surface is raised by to seat the part."""

SEAT_MARGIN = 1e-4
"""And this much less, mm."""

SURFACE_MARGIN = 1e-5
"""The shaped surface lies this far below the part, mm: more than an STL file's float32
rounding of its coordinates."""

MIN_FLOOR = 0.05
"""Least material under the shaped surface even where the kit asks for no wall, mm."""

MIN_COSINE = 0.1
"""A contact point stands for at most its node's area over this cosine."""

MAX_VERTICAL_GAP = 5.0
"""Points farther than this above the shaped surface (vertically) are not asked, mm: their
distance to it exceeds any contact tolerance on all but near-vertical faces, which keep the
clearance and do not touch."""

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
    if spec is None:
        return np.zeros((0, 4))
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
    if jaw > jaw_open_x + TOLERANCES.length:
        return f"the inserts need the jaws at {jaw:.2f} mm, past the stroke's {jaw_open_x:.2f} mm"
    pre = min(pre_grasp_jaw_x + spec.thickness, jaw_open_x)
    pre = max(pre, jaw)
    poses = frames.insert_to_gripper(jaw)
    # In G the part comes from +z towards the gripper while it descends.
    descent = np.stack([poses[k, :3, :3].T @ _EZ for k in range(2)])
    return InsertGrasp(float(jaw), float(pre), float(depth), float(pre - jaw), poses, descent)


# -- the raster and the imprint -------------------------------------------------------------


def blank_box(spec: InsertSpec) -> tuple[np.ndarray, np.ndarray]:
    """Return the blank as ``(lo, hi)`` corners in I, mm."""
    a, b, t = spec.size
    return np.array([-a / 2, -b / 2, 0.0]), np.array([a / 2, b / 2, t])


def blank_corners(spec: InsertSpec) -> np.ndarray:
    """Return the blank's 8 corners (8, 3) in I, mm."""
    lo, hi = blank_box(spec)
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def insert_raster(spec: InsertSpec, step: float = RASTER_STEP) -> hf.Raster:
    """Return the raster over the blank's face on which every insert of ``spec`` is shaped."""
    lo, hi = blank_box(spec)
    return hf.raster(lo, hi, step, MAX_RASTER_CELLS)


@dataclass(frozen=True, eq=False, slots=True)
class Imprint:
    """What one part takes out of one finger's blank: the insert surface it alone leaves.

    Attributes
    ----------
    surface : (ny + 1, nx + 1) float
        The insert's surface over the raster, ``z_I`` in mm (the blank's face where the part
        takes nothing); it lies below the part everywhere over the blank.
    part : trimesh.Trimesh
        The part at the grasp, in I.
    depth : (ny + 1, nx + 1) float
        The part's lowest point above each node, mm (``inf`` where it is not above it).
    face : (ny + 1, nx + 1) int
        The part's face there (-1 where ``depth`` is ``inf``).
    seat : float
        How far the surface was raised to seat the part, mm.
    tips : (k, 3) float
        The part's sharp tips in the blank that were relieved, in I.
    seconds : float
    """

    surface: np.ndarray
    part: trimesh.Trimesh
    depth: np.ndarray
    face: np.ndarray
    seat: float
    tips: np.ndarray
    seconds: float


def _sharp_vertices(part: trimesh.Trimesh, lo, hi) -> np.ndarray:
    """Vertices inside a box where the surface turns by more than 60 degrees (tips)."""
    vertices = part.vertices
    near = np.all((vertices >= lo) & (vertices <= hi), axis=1)
    if not near.any():
        return np.zeros(0, dtype=np.int64)
    corners = part.faces.ravel()
    dots = np.einsum(
        "ij,ij->i", np.repeat(part.face_normals, 3, axis=0), part.vertex_normals[corners]
    )
    least = np.full(len(vertices), np.inf)
    np.minimum.at(least, corners, dots)
    return np.flatnonzero(near & (least < 0.5))


def _descent_cap(part, points, depth, grid, spec, travel, direction) -> np.ndarray | None:
    """Upper bound of the surface from the part's descent at the pre-grasp opening.

    The part at the pre-grasp opening (``travel`` along ``+z_I``) comes along
    ``direction`` (an axis of I); every cell it passes over gets the least height of the
    part's points over the cells downstream of it, less the clearance (and its
    neighbours within the clearance the same). Each node is then kept at or below the
    cells around it: the surface lies below the swept part grown by the clearance.
    Returns None when the part at the pre-grasp opening stays above the blank.
    """
    clearance = spec.clearance
    if float(part.vertices[:, 2].min()) + travel >= spec.thickness + clearance:
        return None
    direction = np.asarray(direction, dtype=float)
    axis = int(np.argmax(np.abs(direction[:2])))
    sign = 1 if direction[axis] > 0 else -1
    hx, hy = grid.step
    step = (hx, hy)[axis]
    # A raster aligned with the blank's, long enough downstream to hold the whole part.
    lo, hi = blank_box(spec)
    extent = part.bounds
    pad = int(math.ceil(clearance / min(hx, hy))) + 1
    lo_n = [-pad, -pad]
    hi_n = [len(grid.xs) - 1 + pad, len(grid.ys) - 1 + pad]
    if sign > 0:
        far = (extent[1, axis] - hi[axis]) / step
        hi_n[axis] += max(0, int(math.ceil(far)))
    else:
        far = (lo[axis] - extent[0, axis]) / step
        lo_n[axis] -= max(0, int(math.ceil(far)))
    wide = hf.Raster(
        grid.xs[0] + hx * np.arange(lo_n[0], hi_n[0] + 1),
        grid.ys[0] + hy * np.arange(lo_n[1], hi_n[1] + 1),
    )
    wide_depth, _face = hf.depth_map(part.vertices, part.faces, wide)
    cells = hf.cell_minimum(wide_depth, wide, hf.lower_points(part, wide, diagonals=False))
    cells = cells + travel
    # Downstream minimum along the descent (cells index [j, i]: axis 0 is y).
    along = 1 if axis == 0 else 0
    if sign > 0:
        cells = np.flip(np.minimum.accumulate(np.flip(cells, along), axis=along), along)
    else:
        cells = np.minimum.accumulate(cells, axis=along)
    k = int(math.ceil(clearance / min(hx, hy)))
    if k:
        padded = np.pad(cells, k, constant_values=np.inf)
        grown = cells.copy()
        for dj in range(-k, k + 1):
            for di in range(-k, k + 1):
                np.minimum(
                    grown,
                    padded[k + dj : k + dj + cells.shape[0], k + di : k + di + cells.shape[1]],
                    out=grown,
                )
        cells = grown
    cells = cells - clearance
    # Back on the blank's raster: each node below the (up to four) cells around it.
    j0, i0 = -lo_n[1], -lo_n[0]
    ny, nx = grid.shape
    sub = cells[j0 - 1 : j0 + ny, i0 - 1 : i0 + nx]
    return np.minimum(
        np.minimum(sub[:-1, :-1], sub[:-1, 1:]), np.minimum(sub[1:, :-1], sub[1:, 1:])
    )


def part_maps(part: trimesh.Trimesh, grid: hf.Raster) -> tuple:
    """Return a part's depth map, its faces there and its :func:`~.heightfield.lower_points`."""
    depth, face = hf.depth_map(part.vertices, part.faces, grid)
    return depth, face, hf.lower_points(part, grid)


def _shifted(part: trimesh.Trimesh, maps: tuple, shift: float) -> tuple:
    """Return the part and its maps moved by ``shift`` along ``z_I``."""
    moved = trimesh.Trimesh(part.vertices + [0.0, 0.0, shift], part.faces, process=False)
    depth, face, points = maps
    return moved, (depth + shift, face, points + [0.0, 0.0, shift])


def _around(grid: hf.Raster, point, radius: float):
    """Return the nodes within ``radius`` of a point in x and y (a window), squared distances."""
    i0 = int(np.searchsorted(grid.xs, point[0] - radius))
    i1 = int(np.searchsorted(grid.xs, point[0] + radius, side="right"))
    j0 = int(np.searchsorted(grid.ys, point[1] - radius))
    j1 = int(np.searchsorted(grid.ys, point[1] + radius, side="right"))
    window = (slice(j0, j1), slice(i0, i1))
    dx = grid.xs[i0:i1] - point[0]
    dy = grid.ys[j0:j1] - point[1]
    return window, dy[:, None] ** 2 + dx[None, :] ** 2


def imprint(
    part_in_insert: trimesh.Trimesh,
    spec: InsertSpec,
    travel: float,
    descent=None,
    grid: hf.Raster | None = None,
    maps: tuple | None = None,
) -> Imprint:
    """Return the insert surface one part leaves on one finger's blank at its grasp.

    The surface (module docstring) is the blank's face cut down to the part's closing
    sweep grown by the clearance and set back by it, the descent at the pre-grasp opening
    swept and grown, the part seated into it and its sharp tips relieved; then lowered
    wherever the part's exact shape between the nodes lies below it.

    Parameters
    ----------
    part_in_insert : trimesh.Trimesh
        The part at the grasp, in I (closed, outward).
    spec : InsertSpec
    travel : float
        Jaw travel from the pre-grasp opening to the grasp, mm.
    descent : (3,) float, optional
        The part's direction of motion relative to the insert while the gripper descends,
        in I (an axis of I); the descent at the pre-grasp opening is swept when given.
    grid : Raster, optional
        By default :func:`insert_raster`.
    maps : tuple, optional
        The part's :func:`part_maps` on ``grid``, if already known.

    Returns
    -------
    Imprint
    """
    start = time.perf_counter()
    grid = grid or insert_raster(spec)
    lo, hi = blank_box(spec)
    part = part_in_insert
    depth, face, points = maps if maps is not None else part_maps(part, grid)
    surface = np.minimum(hf.ball_erosion(depth, grid, spec.clearance), spec.thickness)
    if descent is not None:
        cap = _descent_cap(part, points, depth, grid, spec, travel, descent)
        if cap is not None:
            surface = np.minimum(surface, cap)
    margin = SURFACE_MARGIN
    surface = hf.lower_to(np.minimum(surface, depth - margin), grid, points, margin)
    # Seat the part: raise the surface by the least vertical gap left, away from sharp tips.
    tip_index = _sharp_vertices(part, lo - spec.clearance, hi + spec.clearance)
    tips = part.vertices[tip_index]
    shadow = np.isfinite(depth) & (depth < spec.thickness)
    for tip in tips:  # nodes whose point of the part lies near a tip do not seat it
        window, rho2 = _around(grid, tip, TIP_RELIEF)
        near = rho2 + (np.where(shadow[window], depth[window], np.inf) - tip[2]) ** 2
        shadow[window] &= near > TIP_RELIEF**2
    seat = 0.0
    if shadow.any():
        gap = float(np.min((depth - surface)[shadow]))
        seat = max(0.0, SEAT_SHARE * gap - SEAT_MARGIN)
    if seat > 0:
        raised = np.minimum(surface + seat, spec.thickness)
        radius = max(TIP_RELIEF, seat + spec.clearance) + 0.05
        for tip in tips:  # a spherical relief round each tip
            window, rho2 = _around(grid, tip, radius)
            cap = tip[2] - np.sqrt(np.clip(radius**2 - rho2, 0.0, None))
            raised[window] = np.where(
                rho2 < radius**2, np.minimum(raised[window], cap), raised[window]
            )
        surface = hf.lower_to(np.minimum(raised, depth - margin), grid, points, margin)
    surface.setflags(write=False)
    return Imprint(surface, part, depth, face, seat, tips, time.perf_counter() - start)


def forbidden_levels(spec: InsertSpec, holes: np.ndarray, grid: hf.Raster) -> np.ndarray:
    """Return the least height the surface may have at each node, mm.

    The wall behind the shaped surface everywhere, and ``depth + min_wall`` over every
    raster cell that meets a fastening hole grown by the wall (all four of its nodes, so
    that the surface between them keeps it too).
    """
    wall = max(spec.min_wall, MIN_FLOOR)
    out = np.full(grid.shape, wall)
    if not len(holes):
        return out
    xs, ys = grid.xs, grid.ys
    for x, y, radius, depth in holes:
        top = min(depth + wall, spec.thickness)
        reach = radius + wall
        dx = np.maximum(np.maximum(xs[:-1] - x, x - xs[1:]), 0.0)
        dy = np.maximum(np.maximum(ys[:-1] - y, y - ys[1:]), 0.0)
        meets = (dy[:, None] ** 2 + dx[None, :] ** 2) <= reach**2
        nodes = np.zeros(grid.shape, dtype=bool)
        nodes[:-1, :-1] |= meets
        nodes[:-1, 1:] |= meets
        nodes[1:, :-1] |= meets
        nodes[1:, 1:] |= meets
        out = np.where(nodes, np.maximum(out, top), out)
    return out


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
    """Place a part's insert grasp as deep as allowed and shape its imprint on both fingers.

    The depth starts at the deepest the wall and the other insert allow; where the surface
    falls below the wall behind it or around a hole, the part is raised by that much and
    shaped again.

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
    grid = insert_raster(spec)
    levels = forbidden_levels(spec, holes, grid)
    depth = max_depth(spec, grasp_width)
    deepest = depth
    first = []  # each finger's part and maps at the deepest depth
    for _attempt in range(4):
        grasp = insert_grasp(frames, spec, jaw_x, pre_grasp_jaw_x, jaw_open_x, depth)
        if isinstance(grasp, str):
            return grasp
        imprints = []
        for k in range(2):
            if _attempt == 0:
                gripper_to_insert = np.linalg.inv(grasp.insert_to_gripper[k])
                vertices = trimesh.transform_points(part_vertices_gripper, gripper_to_insert)
                mesh = trimesh.Trimesh(vertices, faces, process=False)
                maps = part_maps(mesh, grid)
                first.append((mesh, maps))
            else:
                # A shallower grasp opens the jaws: the part moves along +z_I in I.
                mesh, maps = _shifted(*first[k], deepest - depth)
            imprints.append(imprint(mesh, spec, grasp.travel, grasp.descent[k], grid, maps))
        over = max(float(np.max(levels - i.surface)) for i in imprints)
        if over <= TOLERANCES.imprint:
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


@dataclass(frozen=True, eq=False)
class ShapedInsert:
    """One finger's insert: the blank cut down to its parts' surfaces, minus the holes.

    The planner needs only the surface; the solid and its mesh (for the STL, the render
    and the checks) are built on first use and kept.

    Attributes
    ----------
    surface : (ny + 1, nx + 1) float
        Its shaped face over the raster, ``z_I`` in mm.
    grid : Raster
    spec : InsertSpec
    holes : (k, 4) float
        :func:`keepouts_in_insert`.
    volume : float
        mm^3, of the solid (the raster's prisms less the holes' 48-gon prisms).
    mass : float
        kg.
    seconds : float
    """

    surface: np.ndarray
    grid: hf.Raster
    spec: InsertSpec
    holes: np.ndarray
    volume: float
    mass: float
    seconds: float
    _built: dict = field(default_factory=dict, repr=False)

    def _build(self) -> dict:
        if not self._built:
            vertices, faces = hf.heightfield_mesh(self.surface, self.grid)
            solid = to_manifold(vertices, faces)
            if len(self.holes):
                solid = solid - holes_solid(self.spec, self.holes)
            if solid.status() != m3.Error.NoError:
                raise ValueError(f"the boolean failed: {solid.status().name}")
            pieces = [p for p in solid.decompose() if not p.is_empty()]
            if not pieces:
                raise ValueError("nothing of the blank is left")
            volumes = [p.volume() for p in pieces]
            body = pieces[int(np.argmax(volumes))]
            mesh = to_trimesh(body)
            if not mesh.is_watertight or not mesh.is_winding_consistent:
                raise ValueError("the shaped insert is not a watertight solid")
            self._built.update(solid=body, mesh=mesh, dropped=float(sum(volumes) - max(volumes)))
        return self._built

    @property
    def solid(self) -> m3.Manifold:
        """The insert as a manifold3d solid in I (raises ValueError if it cannot be built)."""
        return self._build()["solid"]

    @property
    def mesh(self) -> trimesh.Trimesh:
        """The insert as a watertight mesh in I, mm."""
        return self._build()["mesh"]

    @property
    def dropped_volume(self) -> float:
        """Material cut loose from the body and left out, mm^3 (none on a height field)."""
        return self._build()["dropped"]


def _hole_area(radius: float, segments: int = 48) -> float:
    return 0.5 * segments * radius**2 * math.sin(2 * math.pi / segments)


def shape_insert(
    spec: InsertSpec, holes: np.ndarray, surfaces, grid: hf.Raster | None = None
) -> ShapedInsert | str:
    """Cut the blank down to the lowest of its parts' surfaces, with its holes.

    Parameters
    ----------
    spec : InsertSpec
    holes : (k, 4) float
    surfaces : iterable of (ny + 1, nx + 1) float or Imprint
        In I, on ``grid``.
    grid : Raster, optional
        By default :func:`insert_raster`.

    Returns
    -------
    ShapedInsert, or a reason (str)
    """
    start = time.perf_counter()
    grid = grid or insert_raster(spec)
    surface = np.full(grid.shape, float(spec.thickness))
    for s in surfaces:
        surface = np.minimum(surface, getattr(s, "surface", s))
    if not np.all(surface >= MIN_FLOOR - TOLERANCES.length):
        return "nothing of the blank is left under the imprints"
    hx, hy = grid.step
    # Each cell's two triangles: the mean of their nodes times half the cell.
    corners = surface[:-1, :-1] + surface[1:, 1:]
    volume = float(hx * hy / 6 * np.sum(2 * corners + surface[:-1, 1:] + surface[1:, :-1]))
    volume -= sum(_hole_area(radius) * depth for _x, _y, radius, depth in holes)
    surface.setflags(write=False)
    return ShapedInsert(
        surface,
        grid,
        spec,
        np.asarray(holes, float),
        volume,
        volume * spec.density * 1e-6,
        time.perf_counter() - start,
    )


# -- contacts -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, slots=True)
class ContactPatch:
    """Where a part's surface lies within the contact tolerance of an insert's surface.

    Attributes
    ----------
    points : (n, 3) float
        Points of the part's surface in contact (its lowest point above a raster node), in I.
    normals : (n, 3) float
        The part's outward unit normals there (pointing into the insert), in I.
    areas : (n,) float
        Surface area each point stands for, mm^2.
    gaps : (n,) float
        Distance to the insert's surface, mm.
    nodes : (n,) int
        The raster node of each point (flat index).
    candidates : (m, 3) float
        Every point tested (a superset of ``points``), in I; with ``candidate_normals``,
        ``candidate_areas`` and ``in_contact`` (m,) bool.
    """

    points: np.ndarray
    normals: np.ndarray
    areas: np.ndarray
    gaps: np.ndarray
    nodes: np.ndarray
    candidates: np.ndarray = field(repr=False)
    candidate_normals: np.ndarray = field(repr=False)
    candidate_areas: np.ndarray = field(repr=False)
    in_contact: np.ndarray = field(repr=False)

    @property
    def area(self) -> float:
        """Contact area, mm^2."""
        return float(self.areas.sum())

    def subset(self, mask) -> ContactPatch:
        """Return the patch with only the contacts where ``mask`` (n,) holds."""
        return ContactPatch(
            self.points[mask],
            self.normals[mask],
            self.areas[mask],
            self.gaps[mask],
            self.nodes[mask],
            self.candidates,
            self.candidate_normals,
            self.candidate_areas,
            self.in_contact,
        )


def contact_patch(
    insert: ShapedInsert,
    found: Imprint,
    spec: InsertSpec,
    tolerance: float,
    grid: hf.Raster | None = None,
) -> ContactPatch:
    """Find where a part at its grasp lies within ``tolerance`` of an insert's surface.

    The part's surface is taken at its lowest point above every raster node (the surface
    the insert faces), each standing for its node's share of the blank's face divided by
    the cosine of its tilt; its distance to the insert's shaped face is exact (libigl's
    AABB tree on the raster's triangles).

    Parameters
    ----------
    insert : ShapedInsert
        In I.
    found : Imprint
        The part's own imprint (its depth map and the part in I).
    spec : InsertSpec
    tolerance : float
        Contact tolerance, mm.
    grid : Raster, optional

    Returns
    -------
    ContactPatch
    """
    grid = grid or insert_raster(spec)
    depth = found.depth
    candidate = np.isfinite(depth) & (depth <= spec.thickness + tolerance)
    nodes = np.flatnonzero(candidate.ravel())
    xy = grid.nodes.reshape(-1, 2)[nodes]
    points = np.column_stack([xy, depth.ravel()[nodes]])
    normals = found.part.face_normals[found.face.ravel()[nodes]]
    tilt = np.maximum(np.abs(normals[:, 2]), MIN_COSINE)
    areas = grid.weights.ravel()[nodes] / tilt
    gaps = np.full(len(points), np.inf)
    # Where the part's surface does not face the closing motion the clearance keeps at
    # least c between it and the insert: only a clearance within the tolerance lets it touch.
    possible = normals[:, 2] < 0 if spec.clearance > tolerance else np.ones(len(points), bool)
    vertical = points[:, 2] - insert.surface.ravel()[nodes]
    # The vertical gap bounds the distance from above; where it is within the tolerance
    # the point touches, elsewhere the exact distance decides.
    sure = possible & (vertical <= tolerance)
    gaps[sure] = np.maximum(vertical[sure], 0.0)
    ask = possible & ~sure & (vertical <= MAX_VERTICAL_GAP)
    if ask.any():
        top_vertices, top_faces = _top_surface(insert.surface, grid, nodes[ask], tolerance)
        gaps[ask] = surface_distance_to(top_vertices, top_faces, points[ask])
    touch = gaps <= tolerance
    return ContactPatch(
        points[touch],
        normals[touch],
        areas[touch],
        gaps[touch],
        nodes[touch],
        points,
        normals,
        areas,
        touch,
    )


def _top_surface(surface: np.ndarray, grid: hf.Raster, nodes, reach: float):
    """Return the raster triangles of a surface within ``reach`` (in x, y) of some nodes."""
    ny, nx = grid.shape
    x, y = np.meshgrid(grid.xs, grid.ys)
    vertices = np.stack([x, y, surface], axis=-1).reshape(-1, 3)
    hx, hy = grid.step
    ki, kj = int(math.ceil(reach / hx)) + 1, int(math.ceil(reach / hy)) + 1
    near = np.zeros((ny - 1, nx - 1), dtype=bool)
    j, i = np.divmod(np.asarray(nodes), nx)
    for dj in range(-kj, kj):
        for di in range(-ki, ki):
            jj, ii = j + dj, i + di
            ok = (jj >= 0) & (jj < ny - 1) & (ii >= 0) & (ii < nx - 1)
            near[jj[ok], ii[ok]] = True
    cj, ci = np.nonzero(near)
    a, b = cj * nx + ci, cj * nx + ci + 1
    c, d = (cj + 1) * nx + ci, (cj + 1) * nx + ci + 1
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return vertices, faces


def surface_distance_to(vertices, faces, points) -> np.ndarray:
    """Return each point's distance to a triangle soup's surface, (n,) mm (libigl's AABB tree)."""
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    squared, _face, _closest = igl.point_mesh_squared_distance(
        points,
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.int64),
    )
    return np.sqrt(np.asarray(squared, dtype=float))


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
