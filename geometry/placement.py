"""Object-dependent checks (paper 4.4.2): place a part between the pads, trace the motion.

For one grasp and N configurations at once: the part is put so its grasp points meet the
pad centres with the grasp axis along x (eq. 13-15); the jaw position for the grasp width
must lie in the stroke; where the fingertip would pass the table, the part slides up the
pad until the finger clears the table; the part must not reach the housing; the fingers
must not meet each other at the grasp; and the whole motion — descent from above at the
pre-grasp opening, then closing to the grasp — must not bring any module into the part.
A box swept along one axis is a longer box, so each module needs one FCL query per phase.

**Inside grips** (paper 4.4.2): the pads face outwards and press against walls facing each
other across empty space; the fingers descend nearly closed (the pre-grasp opening is the
grasp's less the pre-grasp margin) and open to grip. Only configurations whose right pad
faces +x take such a grasp, and those take no outside one (rule ``pad_direction``); the fingers
must not meet at the pre-grasp opening either. Stroke, table, housing, moments and the swept
collision checks are the same.

Frames: the **grasp frame** F has its origin at the grasp centre (midway between the grasp
points), x along the grasp axis towards the right pad's contact, z pointing down into the
table (the gripper's approach direction), y = z x x. It has the gripper frame's axes, so a
placed part is F translated by ``(0, Y, Z + slide)`` in G, with (Y, Z) the pad centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fingerplan.model import Gripper
from fingerplan.model.constants import GRAVITY, TOLERANCES

from .collision import MeshCollider
from .kinematics import Chains, boxes_overlap, finger_boxes, mirror_x

__all__ = [
    "PLACEMENT_RULES",
    "clearance_boxes",
    "PLACEMENT_TEXT",
    "GraspFrame",
    "Placement",
    "grasp_frame",
    "place_part",
]

PLACEMENT_RULES = (
    "too_wide",
    "too_narrow",
    "table",
    "housing",
    "fingers_collide",
    "moments",
    "descent",
    "closing",
    "pad_direction",
)
"""Reason codes of the object-dependent checks (``pad_direction`` is tested first)."""

PLACEMENT_TEXT = {
    "too_wide": "the grasp is wider than the fingers open",
    "too_narrow": "the grasp is narrower than the fingers close",
    "table": "the fingertip cannot reach low enough without hitting the table",
    "housing": "the part would reach the gripper housing: the fingers are too short",
    "fingers_collide": "the two fingers meet each other at the grasp",
    "moments": "the part's load exceeds the jaw's permissible moments",
    "descent": "a module hits the part while the open gripper descends",
    "closing": "a module hits the part while the jaws close (open, for an inside grip)",
    "pad_direction": "the pads face the wrong way for the grasp (an inside grip needs pads "
    "facing outwards, an outside grip pads facing each other)",
}


def grasp_frame(points: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Return the 4 x 4 transform from the resting frame to the grasp frame F.

    Parameters
    ----------
    points : (2, 3) float
        Grasp points in the resting frame (table z = 0, +z up); row 0 is touched by the right
        pad.
    axis : (3,) float
        Horizontal unit vector from point 1 to point 0.

    Returns
    -------
    (4, 4) float
        Rotation rows are F's axes in the resting frame (x = axis, z = down).
    """
    x = np.asarray(axis, dtype=float)
    x = x - np.array([0.0, 0.0, x[2]])
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, x)
    rotation = np.stack([x, y, z])
    center = np.mean(np.asarray(points, dtype=float), axis=0)
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = -rotation @ center
    return transform


@dataclass(frozen=True, eq=False, slots=True)
class GraspFrame:
    """A part prepared for one grasp: its mesh in the grasp frame F, with an FCL model.

    Attributes
    ----------
    rest_to_grasp : (4, 4) float
    width : float
        Distance between the contact planes along x, mm.
    height : float
        Height of the grasp points above the table, mm.
    part_height : float
        Height of the part's top above the table, mm.
    half_extent : float
        Largest |x| of the part in F: where the pads clear it, mm.
    center_of_mass : (3,) float
        In F, mm.
    weight : float
        The part's weight, N.
    vertices, faces : (v, 3) float, (f, 3) int
        The part's mesh in F.
    inside : bool
        An inside grip (pads facing outwards).
    collider : MeshCollider
        The FCL model of the mesh, built on first use.
    """

    rest_to_grasp: np.ndarray
    width: float
    height: float
    part_height: float
    half_extent: float
    center_of_mass: np.ndarray
    weight: float
    vertices: np.ndarray
    faces: np.ndarray
    inside: bool = False
    _collider: MeshCollider | None = None

    @property
    def collider(self) -> MeshCollider:
        """The FCL model of the part in F (built once, on first use)."""
        if self._collider is None:
            object.__setattr__(self, "_collider", MeshCollider(self.vertices, self.faces))
        return self._collider

    @classmethod
    def build(
        cls, vertices_rest, faces, points, axis, width, center_of_mass_rest, mass_kg, inside=False
    ):
        """Prepare a resting part (vertices in the resting frame) for one grasp."""
        transform = grasp_frame(points, axis)
        vertices = np.asarray(vertices_rest, dtype=float) @ transform[:3, :3].T + transform[:3, 3]
        com = transform[:3, :3] @ np.asarray(center_of_mass_rest, dtype=float) + transform[:3, 3]
        height = float(np.mean(np.asarray(points)[:, 2]))
        return cls(
            rest_to_grasp=transform,
            width=float(width),
            height=height,
            part_height=float(np.max(np.asarray(vertices_rest)[:, 2])),
            half_extent=float(np.max(np.abs(vertices[:, 0]))),
            center_of_mass=com,
            weight=float(mass_kg) * GRAVITY,
            vertices=vertices,
            faces=np.asarray(faces),
            inside=bool(inside),
        )


@dataclass(frozen=True, eq=False, slots=True)
class Placement:
    """Verdicts and numbers of one grasp against N configurations (mm).

    Attributes
    ----------
    reason : (N,) int8
        0 if the configuration passes, else 1 + index into :data:`PLACEMENT_RULES`.
    jaw_x : (N,) float
        Right jaw at the grasp.
    pre_jaw_x : (N,) float
        Right jaw at the pre-grasp opening.
    slide : (N,) float
        How far the pad sits above the grasp point so the fingertip clears the table.
    table_z : (N,) float
        z of the table plane in G.
    part_shift : (N, 3) float
        Position of F's origin in G: ``part_to_gripper = T(part_shift) @ rest_to_grasp``.
    travel : (N,) float
        Jaw travel from pre-grasp opening to grasp.
    length_deviation : (N,) float
        Pad z above the ideal (shortest housing-clearing) finger length.
    module : (N,) int
        Slot of the module that collided, -1 if none.
    """

    reason: np.ndarray
    jaw_x: np.ndarray
    pre_jaw_x: np.ndarray
    slide: np.ndarray
    table_z: np.ndarray
    part_shift: np.ndarray
    travel: np.ndarray
    length_deviation: np.ndarray
    module: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """(N,) bool."""
        return self.reason == 0

    def counts(self) -> dict:
        """Return ``{rule: count of configurations it refused}``."""
        tally = np.bincount(self.reason, minlength=len(PLACEMENT_RULES) + 1)
        return {r: int(tally[i + 1]) for i, r in enumerate(PLACEMENT_RULES)}


def clearance_boxes(
    boxes, pad_x: float, tolerance: float, clearance: float, outward: bool = False
) -> np.ndarray:
    """Return right-finger boxes as the part must stay out of them.

    The pad touches the part, and so may module faces flush with it: a face at the pad
    plane that faces the part (``xmin == pad_x``) is set back by ``tolerance``, so a contact
    within it never depends on rounding (or on where the part lay in its file). Every other
    face keeps ``clearance`` to the part: the box grows by it (by ``-tolerance`` when
    ``clearance`` is 0), so no grasp rests on a fingertip's end face or side.

    Parameters
    ----------
    boxes : (k, 6) float
        ``(xmin, xmax, ymin, ymax, zmin, zmax)`` of the right finger's modules, mm.
    pad_x : float
        x of the right pad's plane, mm.
    tolerance, clearance : float
        mm.
    outward : bool
        The pad faces +x (an inside grip): the face at the pad plane is then ``xmax``.

    Returns
    -------
    (k, 6) float
    """
    grow = clearance if clearance > 0 else -tolerance
    out = np.array(boxes, dtype=float)
    face = 1 if outward else 0
    flush = np.abs(out[:, face] - pad_x) <= TOLERANCES.flush
    out[:, ::2] -= grow
    out[:, 1::2] += grow
    set_back = -tolerance if outward else tolerance
    out[flush, face] = np.asarray(boxes, dtype=float)[flush, face] + set_back
    return out


def _set(reason, mask, code):
    reason[(reason == 0) & mask] = code


def place_part(
    chains: Chains,
    frame: GraspFrame,
    gripper: Gripper,
    *,
    pre_grasp_margin: float = 5.0,
    table_clearance: float = 1.0,
    housing_clearance: float = 1.0,
    contact_tolerance: float = 0.1,
    part_clearance: float = 0.0,
    safety: float = 2.0,
    slide_ok=None,
    collide: bool = True,
) -> Placement:
    """Check one grasp against N configurations along the whole gripping motion.

    Parameters
    ----------
    chains : Chains
        Configurations that passed the object-independent rules.
    frame : GraspFrame
    gripper : Gripper
    pre_grasp_margin : float
        Clearance of the pads from the part's widest point before closing, mm.
    table_clearance : float
        Smallest gap between any module and the table, mm.
    housing_clearance : float
        Smallest gap between the part's top and the housing (z = 0), mm.
    contact_tolerance : float
        Faces flush with the pad plane (the pad's own and coplanar module faces) are set
        back by this much, so their touching the part is not a collision, mm.
    part_clearance : float
        Every other face of every module keeps this gap to the part at the grasp and along
        the motion: the swept boxes grow by it, mm. 0: those faces are set back by
        ``contact_tolerance`` too (touching allowed).
    safety : float
        Factor on the weight for the moment check.
    slide_ok : callable, optional
        ``slide_ok(slides: (k,) float) -> (k,) bool``: whether the grasp still holds with the
        pad that far above its grasp point (the contact is what the moved pad covers).
        Default: any slide is fine.
    collide : bool
        Run the FCL sweeps (False: only the cheap rules, for a pre-filter).

    Returns
    -------
    Placement
    """
    n = len(chains)
    reason = np.zeros(n, dtype=np.int8)
    code = {r: i + 1 for i, r in enumerate(PLACEMENT_RULES)}
    pad = chains.pad_center
    tol = TOLERANCES.length

    jaw_x = frame.width / 2.0 - pad[:, 0]
    outward = np.all(chains.pad_normal == np.array([1, 0, 0]), axis=1)
    _set(reason, outward != frame.inside, code["pad_direction"])
    _set(reason, jaw_x > gripper.jaw_open_x + tol, code["too_wide"])
    _set(reason, jaw_x < gripper.jaw_closed_x - tol, code["too_narrow"])

    # The fingertip must clear the table: slide the part up the pad where needed.
    depth = chains.reach - pad[:, 2]
    slide = np.maximum(0.0, depth + table_clearance - frame.height)
    if slide_ok is not None and np.any(slide > tol):
        values, where = np.unique(np.round(slide, 6), return_inverse=True)
        fine = np.asarray(slide_ok(values), dtype=bool)
        _set(reason, ~fine[where.reshape(-1)], code["table"])
    shift = np.stack([np.zeros(n), pad[:, 1], pad[:, 2] + slide], axis=1)
    table_z = shift[:, 2] + frame.height
    top_z = shift[:, 2] + frame.height - frame.part_height
    _set(reason, top_z < housing_clearance - tol, code["housing"])
    ideal = frame.part_height - frame.height - slide + housing_clearance
    length_deviation = pad[:, 2] - ideal

    if frame.inside:
        # nearly closed on the way in, opening to grip
        pre_jaw_x = np.clip(jaw_x - pre_grasp_margin, gripper.jaw_closed_x, jaw_x)
        travel = jaw_x - pre_jaw_x
    else:
        pre_jaw_x = np.clip(
            frame.half_extent + pre_grasp_margin - pad[:, 0], jaw_x, gripper.jaw_open_x
        )
        pre_jaw_x = np.maximum(pre_jaw_x, jaw_x)
        travel = pre_jaw_x - jaw_x

    right = finger_boxes(chains, jaw_x)
    meet = np.any(boxes_overlap(right[:, :, None, :], mirror_x(right)[:, None, :, :]), axis=(1, 2))
    if frame.inside:
        near = finger_boxes(chains, pre_jaw_x)
        meet |= np.any(
            boxes_overlap(near[:, :, None, :], mirror_x(near)[:, None, :, :]), axis=(1, 2)
        )
    _set(reason, meet, code["fingers_collide"])

    # Moments of the part's load (weight x safety, half per jaw) about each jaw.
    com = frame.center_of_mass + shift
    force = frame.weight * safety / 2.0
    moment_x = np.abs(com[:, 1]) * force / 1000.0
    moment_y = np.maximum(np.abs(com[:, 0] - jaw_x), np.abs(com[:, 0] + jaw_x)) * force / 1000.0
    limits = gripper.max_moments_Nm
    _set(reason, (moment_x > limits[0]) | (moment_y > limits[1]), code["moments"])

    module = np.full(n, -1, dtype=np.int64)
    if collide:
        pre = finger_boxes(chains, pre_jaw_x)
        for i in np.flatnonzero(reason == 0):
            tip = chains.tip_slot[i]
            live = slice(0, tip + 1)
            # Descent: every module at the pre-grasp opening, swept from above the part.
            down = pre[i, live].copy()
            down[:, 4] = np.minimum(down[:, 4], top_z[i] - 1.0)
            for phase, boxes, jaw in (("descent", down, pre_jaw_x[i]), ("closing", None, jaw_x[i])):
                if boxes is None:
                    # Closing (opening, inside): every module swept in x from the pre-grasp
                    # opening to the grasp
                    boxes = right[i, live].copy()
                    boxes[:, 0] = np.minimum(boxes[:, 0], pre[i, live, 0])
                    boxes[:, 1] = np.maximum(boxes[:, 1], pre[i, live, 1])
                boxes = clearance_boxes(
                    boxes, jaw + pad[i, 0], contact_tolerance, part_clearance, frame.inside
                )
                both = np.concatenate([boxes, mirror_x(boxes)])
                hit = frame.collider.collide_boxes(both, shift[i])
                if hit.any():
                    reason[i] = code[phase]
                    module[i] = int(np.flatnonzero(hit)[0] % (tip + 1))
                    break
    return Placement(
        reason, jaw_x, pre_jaw_x, slide, table_z, shift, travel, length_deviation, module
    )
