"""The 24 axis-aligned rotations, as integer 3 x 3 matrices indexed 0..23.

Every rotation in a kit is a multiple of 90 degrees about a module axis, so every
orientation a finger can reach is one of the 24 rotations of the cube. Index 0 is the
identity. Composition and lookup tables let kinematics and the CP-SAT model track
orientations as small integers.
"""

from __future__ import annotations

import numpy as np

from .constants import TOLERANCES
from .errors import CatalogError

__all__ = [
    "ROTATIONS",
    "COMPOSE",
    "elementary_rotation",
    "rotation_index",
    "rotation_from_steps",
]

_AXES = {"x": 0, "y": 1, "z": 2}


def elementary_rotation(axis: str, angle_deg: float, where: str = "rotation") -> np.ndarray:
    """Return the integer matrix of a rotation about ``axis`` by a multiple of 90 degrees.

    Parameters
    ----------
    axis : {"x", "y", "z"}
    angle_deg : float
        Must be a multiple of 90 (paper eq. 2-4).
    where : str
        Named in the error message.

    Returns
    -------
    (3, 3) int64 array

    Raises
    ------
    CatalogError
        If the axis is unknown or the angle is not a multiple of 90 degrees.
    """
    if axis not in _AXES:
        raise CatalogError(f"rotation axis must be 'x', 'y' or 'z', got {axis!r}", where)
    quarter = float(angle_deg) / 90.0
    if not np.isfinite(quarter) or abs(quarter - round(quarter)) > TOLERANCES.rotation:
        raise CatalogError(
            f"rotation angle must be a multiple of 90 degrees, got {angle_deg!r}", where
        )
    turns = int(round(quarter)) % 4
    c = (1, 0, -1, 0)[turns]
    s = (0, 1, 0, -1)[turns]
    i = _AXES[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    matrix = np.zeros((3, 3), dtype=np.int64)
    matrix[i, i] = 1
    matrix[j, j] = c
    matrix[j, k] = -s
    matrix[k, j] = s
    matrix[k, k] = c
    return matrix


def _generate() -> np.ndarray:
    identity = np.eye(3, dtype=np.int64)
    generators = [elementary_rotation("x", 90), elementary_rotation("y", 90)]
    found = [identity]
    frontier = [identity]
    while frontier:
        nxt = []
        for m in frontier:
            for g in generators:
                p = m @ g
                if not any(np.array_equal(p, q) for q in found):
                    found.append(p)
                    nxt.append(p)
        frontier = nxt
    # Sort for a stable, readable order: identity first, then lexicographic.
    rest = sorted(found[1:], key=lambda m: tuple(m.ravel()))
    return np.stack([identity, *rest])


ROTATIONS: np.ndarray = _generate()
ROTATIONS.setflags(write=False)
_KEYS = {tuple(m.ravel()): i for i, m in enumerate(ROTATIONS)}


def rotation_index(matrix: np.ndarray) -> int:
    """Return the index in :data:`ROTATIONS` of an integer rotation matrix.

    Raises
    ------
    KeyError
        If ``matrix`` is not one of the 24 axis rotations.
    """
    key = tuple(np.rint(np.asarray(matrix)).astype(np.int64).ravel())
    return _KEYS[key]


def _compose_table() -> np.ndarray:
    table = np.zeros((24, 24), dtype=np.int8)
    for a in range(24):
        for b in range(24):
            table[a, b] = rotation_index(ROTATIONS[a] @ ROTATIONS[b])
    return table


COMPOSE: np.ndarray = _compose_table()
"""``COMPOSE[a, b]`` is the index of ``ROTATIONS[a] @ ROTATIONS[b]``."""
COMPOSE.setflags(write=False)


def rotation_from_steps(steps, where: str = "rotation") -> np.ndarray:
    """Compose elementary rotations given as ``[[axis, degrees], ...]`` (intrinsic order).

    An empty list is the identity. Each step rotates about an axis of the frame produced
    by the steps before it, so ``[["y", 90], ["x", 90]]`` is ``R_y(90) @ R_x(90)``.

    Raises
    ------
    CatalogError
        If a step is not an ``[axis, degrees]`` pair or is not a multiple of 90 degrees.
    """
    matrix = np.eye(3, dtype=np.int64)
    if not isinstance(steps, (list, tuple)):
        raise CatalogError(f"expected a list of [axis, degrees] pairs, got {steps!r}", where)
    for n, step in enumerate(steps):
        if (
            not isinstance(step, (list, tuple))
            or len(step) != 2
            or not isinstance(step[0], str)
            or isinstance(step[1], bool)
            or not isinstance(step[1], (int, float))
        ):
            raise CatalogError(
                f'step {n} must be an [axis, degrees] pair like ["x", 90], got {step!r}', where
            )
        matrix = matrix @ elementary_rotation(step[0], step[1], where)
    return matrix
