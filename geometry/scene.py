"""3-D scenes of a configuration gripping a part, as trimesh scenes (GLB) and triangles.

Colours follow the paper's figures: gripper blue, modules grey, fingertip red, part
orange, with the gripper frame's axes drawn (x red, y green, z blue). Geometry is built in
the gripper frame G and turned so that the gripper is on top (G's -z is up) when shown.
"""

from __future__ import annotations

import numpy as np
import trimesh

__all__ = ["COLORS", "configuration_scene", "scene_triangles", "G_TO_VIEW"]

COLORS = {
    "gripper": (60, 110, 200, 150),
    "module": (160, 160, 165, 255),
    "tip": (210, 40, 40, 255),
    "part": (245, 150, 40, 255),
    "table": (225, 225, 225, 255),
    "x": (220, 30, 30, 255),
    "y": (30, 170, 30, 255),
    "z": (30, 60, 220, 255),
}

G_TO_VIEW = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
"""Rotation taking G (z towards the fingertips) to a y-up view with the gripper on top."""


def _box_mesh(box, color) -> trimesh.Trimesh:
    lo, hi = np.asarray(box[::2], float), np.asarray(box[1::2], float)
    mesh = trimesh.creation.box(extents=np.maximum(hi - lo, 1e-3))
    mesh.apply_translation((lo + hi) / 2)
    mesh.visual.face_colors = color
    return mesh


def _axis(direction: int, length: float, color) -> trimesh.Trimesh:
    radius = 1.5
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=12)
    mesh.apply_translation((0, 0, length / 2))
    if direction == 0:
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    elif direction == 1:
        mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    mesh.visual.face_colors = color
    return mesh


def configuration_scene(
    right_boxes,
    left_boxes,
    tip_slot: int,
    housing,
    part_vertices=None,
    part_faces=None,
    table_z: float | None = None,
    labels=None,
) -> trimesh.Scene:
    """Build the scene of one configuration, optionally gripping a part.

    Parameters
    ----------
    right_boxes, left_boxes : (S, 6) float
        Module boxes of each finger in G (NaN rows are skipped), mm.
    tip_slot : int
        Row of the fingertip.
    housing : (6,) float
        The gripper housing box in G.
    part_vertices : (v, 3) float, optional
        The part in G at the grasp.
    part_faces : (f, 3) int, optional
    table_z : float, optional
        Draw the table plane there.
    labels : sequence of str, optional
        Module names per row, used as node names.

    Returns
    -------
    trimesh.Scene
        In the view frame (y up, gripper on top); geometry named by what it shows.
    """
    scene = trimesh.Scene()

    def add(mesh, name):
        mesh.apply_transform(G_TO_VIEW)
        scene.add_geometry(mesh, node_name=name, geom_name=name)

    add(_box_mesh(housing, COLORS["gripper"]), "gripper")
    for side, boxes in (("right", right_boxes), ("left", left_boxes)):
        for row, box in enumerate(np.asarray(boxes, float)):
            if np.isnan(box).any():
                continue
            kind = "tip" if row == tip_slot else "module"
            name = labels[row] if labels is not None else str(row)
            add(_box_mesh(box, COLORS[kind]), f"{side}_{row}_{name}")
    if part_vertices is not None:
        part = trimesh.Trimesh(
            np.asarray(part_vertices, float), np.asarray(part_faces), process=False
        )
        part.visual.face_colors = COLORS["part"]
        add(part, "part")
    size = float(np.nanmax(np.abs(np.concatenate([np.ravel(right_boxes), np.ravel(housing)]))))
    # Long enough to stick out of the housing, which the x and y axes start inside.
    reach = np.abs(np.asarray(housing, float)).reshape(3, 2).max(axis=1)
    deepest = float(np.nanmax(np.asarray(right_boxes, float)[:, 5]))
    for i, key in enumerate("xyz"):
        # z runs down between the fingers, past the fingertips, so it shows.
        length = deepest + 25.0 if i == 2 else reach[i] + 30.0
        add(_axis(i, length, COLORS[key]), f"axis_{key}")
    if table_z is not None:
        span = 2.2 * size
        add(_box_mesh([-span, span, -span, span, table_z, table_z + 1.0], COLORS["table"]), "table")
    return scene


def scene_triangles(scene: trimesh.Scene, skip=("table",)):
    """Flatten a scene into triangles for drawing.

    Returns
    -------
    triangles : (n, 3, 3) float
        In the scene's frame.
    colors : (n, 4) float
        RGBA in 0..1.
    """
    triangles, colors = [], []
    for name in scene.graph.nodes_geometry:
        if name in skip:
            continue
        transform, geom_name = scene.graph[name]
        mesh = scene.geometry[geom_name]
        verts = trimesh.transform_points(mesh.vertices, transform)
        triangles.append(verts[mesh.faces])
        colors.append(np.asarray(mesh.visual.face_colors, float) / 255.0)
    if not triangles:
        return np.zeros((0, 3, 3)), np.zeros((0, 4))
    return np.concatenate(triangles), np.concatenate(colors)


ASSEMBLY_COLORS = {
    "built": (175, 175, 180, 255),
    "new": (245, 200, 30, 255),
    "tip": (210, 40, 40, 255),
    "arrow": (30, 150, 60, 255),
    "bolt": (25, 25, 25, 255),
    "jaw": (60, 110, 200, 255),
}
"""Colours of an assembly step: modules already mounted grey, this step's yellow, the
fingertip red, the arrow to where the next module goes green, the locking bolt black and
the gripper jaw blue."""


def _arrow(start, direction, length: float, color) -> trimesh.Trimesh:
    """Return an arrow from ``start`` along an axis ``direction`` (G): shaft and head."""
    direction = np.asarray(direction, float)
    direction = direction / np.linalg.norm(direction)
    shaft = trimesh.creation.cylinder(radius=1.8, height=0.7 * length, sections=12)
    shaft.apply_translation((0, 0, 0.35 * length))
    head = trimesh.creation.cone(radius=4.5, height=0.3 * length, sections=16)
    head.apply_translation((0, 0, 0.7 * length))
    mesh = trimesh.util.concatenate([shaft, head])
    align = trimesh.geometry.align_vectors([0, 0, 1], direction)
    mesh.apply_transform(align)
    mesh.apply_translation(np.asarray(start, float))
    mesh.visual.face_colors = color
    return mesh


def assembly_scene(boxes, new_row: int, tip_row: int, arrow=None, bolt=None, jaw=None):
    """Build the scene of one assembly step: the chain mounted so far on one finger.

    Parameters
    ----------
    boxes : (k, 6) float
        The boxes of the modules mounted so far, base first, in G (mm).
    new_row : int
        The row mounted in this step (drawn in the highlight colour).
    tip_row : int
        The fingertip's row, or -1.
    arrow : ((3,) float, (3,) int), optional
        Start and direction of the arrow that shows the new module's output (where the
        next module goes, or the pad of the fingertip).
    bolt : ((3,) float, (3,) int), optional
        Where the new module's locking bolt sits (on the face of its input interface) and
        the direction it points out of the module.
    jaw : (6,) float, optional
        A box standing for the gripper jaw the finger is mounted on.

    Returns
    -------
    trimesh.Scene
        In the view frame (y up, gripper on top).
    """
    scene = trimesh.Scene()

    def add(mesh, name):
        mesh.apply_transform(G_TO_VIEW)
        scene.add_geometry(mesh, node_name=name, geom_name=name)

    if jaw is not None:
        add(_box_mesh(jaw, ASSEMBLY_COLORS["jaw"]), "jaw")
    for row, box in enumerate(np.asarray(boxes, float)):
        kind = "new" if row == new_row else ("tip" if row == tip_row else "built")
        add(_box_mesh(box, ASSEMBLY_COLORS[kind]), f"module_{row}")
    if arrow is not None:
        add(_arrow(arrow[0], arrow[1], 28.0, ASSEMBLY_COLORS["arrow"]), "arrow")
    if bolt is not None:
        point, out = np.asarray(bolt[0], float), np.asarray(bolt[1], float)
        pin = trimesh.creation.cylinder(radius=3.0, height=9.0, sections=12)
        pin.apply_translation((0, 0, 4.5))
        pin.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], out))
        pin.apply_translation(point)
        pin.visual.face_colors = ASSEMBLY_COLORS["bolt"]
        add(pin, "bolt")
    return scene
