"""Forward kinematics of module chains, batched as (N, S) arrays of module slots.

A finger is the chain base, modules, fingertip (paper eq. 7-8): module k is mounted at
``T_k = T_{k-1} [R_{k-1} | p_{k-1}]`` with ``T_0`` the right jaw. Every rotation is one of
the 24 axis rotations, so every module envelope is an axis-aligned box in the gripper
frame G, ``(xmin, xmax, ymin, ymax, zmin, zmax)`` (eq. 9). Slots are indexed 0 (base),
1..L (modules), L + 1 (tip); slots past the tip are empty (NaN boxes).

The right finger is computed with its jaw at x = 0; :func:`finger_boxes` shifts it to a
jaw position. The left finger is its mirror image in the yz-plane: the mirrored module
sequence (C_3 <-> C_4) mounted on the left jaw, which is rotated 180 degrees about z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fingerplan.model import Kit, SequenceSet
from fingerplan.model.constants import TOLERANCES
from fingerplan.model.rotations import COMPOSE, ROTATIONS, rotation_index

__all__ = [
    "Chains",
    "ModuleTables",
    "module_tables",
    "forward_kinematics",
    "finger_boxes",
    "mirror_x",
    "boxes_overlap",
]

_XXYYZZ = np.array([0, 0, 1, 1, 2, 2])
_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


@dataclass(frozen=True, eq=False, slots=True)
class ModuleTables:
    """Per (orientation, module code) lookup tables of one kit.

    Module codes are ``0..T-1`` for the kit's modules, ``T`` for the base, ``T + 1`` for
    the fingertip and ``T + 2`` for an empty slot (NaN box, no step, no turn).

    Attributes
    ----------
    box : (24, T + 3, 6) float
        Envelope of the module, relative to its input interface, in G, when its frame A has
        orientation ``o``.
    step : (24, T + 3, 3) float
        Displacement from input to output interface in G (zero for the tip).
    turn : (24, T + 3) int8
        Orientation of the next module's frame.
    pad_center, pad_normal, pad_extent, tip_direction : (24, 3)
        The fingertip's pad centre, pad normal, pad half-extent and z axis in G, relative
        to its input interface, per orientation of the fingertip.
    """

    box: np.ndarray
    step: np.ndarray
    turn: np.ndarray
    base_code: int
    tip_code: int
    empty_code: int
    pad_center: np.ndarray
    pad_normal: np.ndarray
    pad_extent: np.ndarray
    tip_direction: np.ndarray


def _rotated_box(box: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    lo, hi = box[[0, 2, 4]], box[[1, 3, 5]]
    corners = lo + _CORNERS * (hi - lo)
    turned = corners @ rotation.T
    return np.stack([turned.min(0), turned.max(0)], axis=1).ravel()


def module_tables(kit: Kit) -> ModuleTables:
    """Build the lookup tables of a kit's modules for every orientation."""
    parts = [*kit.modules, kit.base, kit.tip]
    codes = len(parts) + 1
    box = np.full((24, codes, 6), np.nan)
    step = np.zeros((24, codes, 3))
    turn = np.zeros((24, codes), dtype=np.int8)
    for o, rotation in enumerate(ROTATIONS):
        turn[o, -1] = o
        for c, part in enumerate(parts):
            box[o, c] = _rotated_box(part.box, rotation)
            step[o, c] = rotation @ part.output_position
            turn[o, c] = COMPOSE[o, rotation_index(part.output_rotation)]
    tip = kit.tip
    pad_center = ROTATIONS @ tip.pad_center
    pad_normal = ROTATIONS @ tip.pad_normal
    # The pad is a rectangle spanned by two rotated axes: its half-extent is |R u| + |R v|.
    pad_extent = sum(
        np.abs(ROTATIONS @ (axis * size / 2))
        for axis, size in zip(tip.pad_axes, tip.pad_size, strict=True)
    )
    tip_direction = ROTATIONS[:, :, 2].copy()
    tables = (box, step, turn, pad_center, pad_normal, pad_extent, tip_direction)
    for array in tables:
        array.setflags(write=False)
    n = len(kit.modules)
    return ModuleTables(
        box, step, turn, n, n + 1, n + 2, pad_center, pad_normal, pad_extent, tip_direction
    )


@dataclass(frozen=True, eq=False, slots=True)
class Chains:
    """Right fingers of N sequences with the jaw at x = 0, in the gripper frame G (mm).

    Attributes
    ----------
    sequences : SequenceSet
    tables : ModuleTables
        The kit's lookup tables the chains were computed with.
    codes : (N, S) int16
        Module code per slot (see :class:`ModuleTables`), -1 where empty.
    orientations : (N, S) int8
        Index into ``ROTATIONS`` of each slot's frame A.
    origins : (N, S, 3) float
        Input interface of each slot (``t_k`` of eq. 8).
    boxes : (N, S, 6) float
        Envelope of each slot; NaN where empty. Computed on first use, so rules that need
        only the pad run on all chains without materialising every box.
    tip_slot : (N,) int
    pad_center : (N, 3) float
    pad_normal : (N, 3) int
    tip_direction : (N, 3) int
        z axis of the fingertip's frame: the last mounting direction.
    pad_box : (N, 6) float
        The pad square as a flat box in G.
    """

    sequences: SequenceSet
    tables: ModuleTables
    codes: np.ndarray
    orientations: np.ndarray
    origins: np.ndarray
    tip_slot: np.ndarray
    pad_center: np.ndarray
    pad_normal: np.ndarray
    tip_direction: np.ndarray
    pad_box: np.ndarray
    _boxes: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.tip_slot)

    @property
    def boxes(self) -> np.ndarray:
        """(N, S, 6) float: envelope of each slot in G, NaN where empty (computed on first use)."""
        if self._boxes is None:
            lookup = np.where(self.codes >= 0, self.codes, self.tables.empty_code)
            boxes = self.tables.box[self.orientations, lookup] + self.origins[..., _XXYYZZ]
            boxes.setflags(write=False)
            object.__setattr__(self, "_boxes", boxes)
        return self._boxes

    @property
    def present(self) -> np.ndarray:
        """(N, S) bool: which slots hold a module."""
        return self.codes >= 0

    @property
    def module_count(self) -> np.ndarray:
        """(N,) int: modules per finger, base and tip included."""
        return self.tip_slot + 1

    @property
    def reach(self) -> np.ndarray:
        """(N,) float: largest z of any module, mm."""
        return np.nanmax(self.boxes[:, :, 5], axis=1)

    def subset(self, rows) -> Chains:
        """Return the chains at ``rows`` (an index or boolean array)."""
        boxes = None if self._boxes is None else self._boxes[rows]
        return Chains(
            self.sequences.subset(rows),
            self.tables,
            *(getattr(self, name)[rows] for name in _ROW_FIELDS),
            boxes,
        )


_ROW_FIELDS = (
    "codes",
    "orientations",
    "origins",
    "tip_slot",
    "pad_center",
    "pad_normal",
    "tip_direction",
    "pad_box",
)


def forward_kinematics(sequences: SequenceSet, tables: ModuleTables | None = None) -> Chains:
    """Compute every module's frame and box for N right fingers at once (eq. 7-8).

    Parameters
    ----------
    sequences : SequenceSet
        N sequences of at most n modules.
    tables : ModuleTables, optional
        Precomputed :func:`module_tables` of the kit.

    Returns
    -------
    Chains
        With S = n + 2 slots per finger.
    """
    kit = sequences.kit
    tables = module_tables(kit) if tables is None else tables
    n_rows, n_mid = sequences.modules.shape
    slots = n_mid + 2
    tip_slot = sequences.lengths.astype(np.int64) + 1
    codes = np.full((n_rows, slots), -1, dtype=np.int16)
    codes[:, 0] = tables.base_code
    codes[:, 1 : n_mid + 1] = sequences.modules
    codes[np.arange(n_rows), tip_slot] = tables.tip_code
    # An empty slot indexes the tables' last entry: NaN box, no step, no turn.
    lookup = np.where(codes >= 0, codes, tables.empty_code).astype(np.intp)

    orient = np.zeros(n_rows, dtype=np.intp)
    origin = np.zeros((n_rows, 3))
    orientations = np.zeros((slots, n_rows), dtype=np.int8)
    origins = np.zeros((slots, n_rows, 3))
    # Loop over the short axis (slots); vectorise over sequences. Slot-major while filling.
    for s in range(slots):
        code = lookup[:, s]
        orientations[s] = orient
        origins[s] = origin
        origin = origin + tables.step[orient, code]
        orient = tables.turn[orient, code].astype(np.intp)
    orientations = np.ascontiguousarray(orientations.T)
    origins = np.ascontiguousarray(origins.transpose(1, 0, 2))

    rows = np.arange(n_rows)
    tip_orient = orientations[rows, tip_slot].astype(np.intp)
    pad_center = origins[rows, tip_slot] + tables.pad_center[tip_orient]
    pad_normal = tables.pad_normal[tip_orient]
    tip_direction = tables.tip_direction[tip_orient]
    extent = tables.pad_extent[tip_orient]
    pad_box = np.stack([pad_center - extent, pad_center + extent], axis=2).reshape(n_rows, 6)
    return Chains(
        sequences,
        tables,
        codes,
        orientations,
        origins,
        tip_slot,
        pad_center,
        pad_normal,
        tip_direction,
        pad_box,
    )


def mirror_x(boxes: np.ndarray) -> np.ndarray:
    """Reflect boxes ``(..., 6)`` in the yz-plane: x -> -x."""
    out = boxes.copy()
    out[..., 0] = -boxes[..., 1]
    out[..., 1] = -boxes[..., 0]
    return out


def finger_boxes(chains: Chains, jaw_x, side: str = "right") -> np.ndarray:
    """Return the module boxes of one finger at a jaw position.

    Parameters
    ----------
    chains : Chains
    jaw_x : float or (N,) float
        x of the right jaw, mm (the left jaw is at ``-jaw_x``).
    side : {"right", "left"}

    Returns
    -------
    (N, S, 6) float
    """
    shift = np.broadcast_to(np.asarray(jaw_x, dtype=float), (len(chains),))
    boxes = chains.boxes.copy()
    boxes[..., 0] += shift[:, None]
    boxes[..., 1] += shift[:, None]
    if side == "right":
        return boxes
    if side == "left":
        return mirror_x(boxes)
    raise ValueError(f"side must be 'right' or 'left', got {side!r}")


def boxes_overlap(a: np.ndarray, b: np.ndarray, tol: float = TOLERANCES.length) -> np.ndarray:
    """Test open-interior overlap of boxes (eq. 9): touching faces do not overlap.

    Parameters
    ----------
    a, b : (..., 6) float
        Broadcastable arrays of boxes. NaN boxes never overlap.

    Returns
    -------
    (...) bool
    """
    with np.errstate(invalid="ignore"):
        return (
            (a[..., 0] < b[..., 1] - tol)
            & (b[..., 0] < a[..., 1] - tol)
            & (a[..., 2] < b[..., 3] - tol)
            & (b[..., 2] < a[..., 3] - tol)
            & (a[..., 4] < b[..., 5] - tol)
            & (b[..., 4] < a[..., 5] - tol)
        )
