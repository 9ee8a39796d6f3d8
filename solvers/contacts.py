"""Contact sets of a grasp as arrays: points, inward normals, friction and unit wrenches.

A contact set is independent of meshes: ``points (m, 3)`` in mm, ``normals (m, 3)`` unit
vectors pointing into the part, Coulomb friction ``mu (m,)``, soft-finger torsion
``torsional_mu (m,)`` in mm, and the part's ``center_of_mass (3,)`` in mm.

Contact model (Murray, Li and Sastry, *A Mathematical Introduction to Robotic
Manipulation*, 1994, sec. 5.2, "soft-finger contact"): contact ``i`` transmits a force
``f = f_n n + f_1 t1 + f_2 t2`` and a moment ``tau n`` about its normal (N mm);
``torsional_mu`` (mm) is the largest ``|tau| / f_n``, 0 for a point contact with friction.
How sliding and twisting share the friction budget is the holding program's choice (see
:mod:`fingerplan.solvers.holding`). The moment of contact ``i`` about the centre of mass
``c`` is ``(p_i - c) x f + tau n``.

Contacts of a parallel gripper come in two pads (``side`` 0 and 1). A rigid pad pressed by
one jaw cannot set the normal forces of its contacts one by one:
:func:`pad_distribution` gives the forces it can produce (affine over the pad, the two pads'
gradients opposite).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fingerplan.model import InputError
from fingerplan.model.constants import TOLERANCES

__all__ = [
    "ContactSet",
    "pad_axis",
    "pad_distribution",
    "pad_sides",
    "tangent_basis",
    "wrench_basis",
]

_UNIT_TOL = TOLERANCES.unit_normal
_SPREAD_TOL = TOLERANCES.pad_spread


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, slots=True)
class ContactSet:
    """Contacts of one grasp, checked and stored as read-only arrays.

    Parameters
    ----------
    points : (m, 3) float
        Contact points, mm.
    normals : (m, 3) float
        Unit normals pointing into the part (renormalised if within 1e-6 of unit length).
    mu : float or (m,) float
        Coulomb friction coefficients, >= 0.
    center_of_mass : (3,) float
        Centre of mass of the part, mm, in the frame of ``points``.
    torsional_mu : float or (m,) float or None
        Soft-finger torsion coefficients, mm, >= 0; ``None`` means point contacts (0).

    Raises
    ------
    InputError
        If a shape is wrong, a value is not finite, a normal is not of unit length or a
        coefficient is negative.
    """

    points: np.ndarray
    normals: np.ndarray
    mu: np.ndarray
    center_of_mass: np.ndarray
    torsional_mu: np.ndarray | None = None

    def __post_init__(self):
        points = np.array(self.points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise InputError(f"points must have shape (m, 3), got {points.shape}", "contacts")
        m = len(points)
        normals = np.array(self.normals, dtype=float)
        if normals.shape != (m, 3):
            raise InputError(f"normals must have shape {(m, 3)}, got {normals.shape}", "contacts")
        center = np.array(self.center_of_mass, dtype=float)
        if center.shape != (3,):
            raise InputError(f"center_of_mass must have shape (3,), got {center.shape}", "contacts")
        mu = self._coefficients(self.mu, m, "mu")
        torsion = self._coefficients(
            0.0 if self.torsional_mu is None else self.torsional_mu, m, "torsional_mu"
        )
        for name, array in (("points", points), ("normals", normals), ("center_of_mass", center)):
            if not np.all(np.isfinite(array)):
                raise InputError(f"{name} must be finite", "contacts")
        length = np.linalg.norm(normals, axis=1)
        if np.any(np.abs(length - 1.0) > _UNIT_TOL):
            bad = int(np.argmax(np.abs(length - 1.0)))
            raise InputError(
                f"normals must be unit vectors, normal {bad} has length {length[bad]:.6g}",
                "contacts",
            )
        normals = normals / length[:, None]
        object.__setattr__(self, "points", _read_only(points))
        object.__setattr__(self, "normals", _read_only(normals))
        object.__setattr__(self, "mu", _read_only(mu))
        object.__setattr__(self, "center_of_mass", _read_only(center))
        object.__setattr__(self, "torsional_mu", _read_only(torsion))

    @staticmethod
    def _coefficients(values, m: int, name: str) -> np.ndarray:
        array = np.array(values, dtype=float)
        if array.ndim == 0:
            array = np.full(m, float(array))
        if array.shape != (m,):
            raise InputError(
                f"{name} must be a scalar or have shape ({m},), got {array.shape}", "contacts"
            )
        if not np.all(np.isfinite(array)) or np.any(array < 0):
            raise InputError(f"{name} must be finite and >= 0, got {array.tolist()}", "contacts")
        return array

    @property
    def count(self) -> int:
        """Number of contacts m."""
        return len(self.points)

    @property
    def lever_arms(self) -> np.ndarray:
        """Contact points relative to the centre of mass ``(m, 3)``, mm."""
        return self.points - self.center_of_mass


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return two unit tangents completing each normal to a right-handed frame.

    ``t1`` is the z axis projected onto the tangent plane and normalised (the x axis for
    normals within 26 degrees of z); ``t2 = n x t1``.

    Parameters
    ----------
    normals : (m, 3) float
        Unit normals.

    Returns
    -------
    t1, t2 : (m, 3) float
        Unit tangents with ``(t1, t2, n)`` right-handed.
    """
    normals = np.asarray(normals, dtype=float)
    # The vertical first, wherever the normal is not near it: grasp normals are horizontal
    # in the resting frame, so the friction pyramids then sit the same way on the part
    # whatever its orientation in the file, and so does the epsilon bracket.
    axis = np.zeros_like(normals)
    axis[:, 2] = 1.0
    steep = np.abs(normals[:, 2]) > 0.9
    axis[steep] = 0.0
    axis[steep, 0] = 1.0
    t1 = axis - np.sum(axis * normals, axis=1, keepdims=True) * normals
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = normals[:, [1, 2, 0]] * t1[:, [2, 0, 1]] - normals[:, [2, 0, 1]] * t1[:, [1, 2, 0]]
    return t1, t2


def wrench_basis(contacts: ContactSet, torque_scale: float) -> np.ndarray:
    """Return the wrenches of unit contact force components, torques divided by a length.

    Parameters
    ----------
    contacts : ContactSet
    torque_scale : float
        Length the moments are divided by, mm (1 keeps them in N mm per N).

    Returns
    -------
    (m, 4, 6) float
        For each contact the wrench ``(force, moment / torque_scale)`` about the centre of
        mass of a unit normal force, unit forces along ``t1`` and ``t2`` (see
        :func:`tangent_basis`) and a unit moment about the normal (N mm), in that order.
    """
    n = contacts.normals
    t1, t2 = tangent_basis(n)
    arm = contacts.lever_arms / torque_scale
    basis = np.zeros((contacts.count, 4, 6))
    basis[:, 0, :3], basis[:, 1, :3], basis[:, 2, :3] = n, t1, t2
    forces = basis[:, :3, :3]
    for axis in range(3):  # moment = arm x force, written out (np.cross is slow on small arrays)
        a, b = (axis + 1) % 3, (axis + 2) % 3
        basis[:, :3, 3 + axis] = arm[:, a, None] * forces[..., b] - arm[:, b, None] * forces[..., a]
    basis[:, 3, 3:] = n / torque_scale
    return basis


PAD_TOL_DEG = 30.0
"""Largest angle between a contact normal and its pad's axis for :func:`pad_sides`."""


def pad_sides(normals) -> np.ndarray:
    """Return the pad (0 or 1) of each contact of a parallel grasp, from the normals.

    Contacts whose normal points along the first contact's normal are pad 0, those pointing
    against it pad 1.

    Parameters
    ----------
    normals : (m, 3) float
        Unit normals pointing into the part.

    Returns
    -------
    (m,) int

    Raises
    ------
    InputError
        If a normal is more than :data:`PAD_TOL_DEG` off the line of the first one, or all
        normals point the same way: the contacts are not two opposite pads.
    """
    normals = np.asarray(normals, dtype=float)
    along = normals @ normals[0]
    if np.any(np.abs(along) < np.cos(np.radians(PAD_TOL_DEG))) or np.all(along > 0):
        raise InputError(
            "the contacts are not two opposite pads of a parallel gripper: give each "
            "contact's pad (side), or check them with free normal forces (normals='free')",
            "contacts",
        )
    return np.where(along > 0, 0, 1).astype(np.int64)


def pad_axis(normals, side) -> np.ndarray:
    """Return the unit axis ``(3,)`` from pad 1 to pad 0: the mean of the pads' normals.

    ``sum(n_i, pad 0) - sum(n_i, pad 1)``, normalised; pad 0's normals point along it.
    """
    normals = np.asarray(normals, dtype=float)
    side = np.asarray(side)
    axis = normals[side == 0].sum(axis=0) - normals[side == 1].sum(axis=0)
    return axis / np.linalg.norm(axis)


def _check_sides(side, m: int) -> np.ndarray:
    side = np.asarray(side)
    if side.shape != (m,) or not np.all((side == 0) | (side == 1)):
        raise InputError(f"side must be {m} values of 0 or 1, got {side.tolist()}", "contacts")
    if not (np.any(side == 0) and np.any(side == 1)):
        raise InputError("side must name contacts on both pads (0 and 1)", "contacts")
    return side.astype(np.int64)


def pad_distribution(contacts: ContactSet, side, weight=None) -> np.ndarray:
    """Return the normal forces two rigid pads can produce, as a basis ``(m, 4)``.

    Each pad is a rigid plate pressed by one jaw against the part, and the part is rigid;
    the contacts give way elastically along their normals, all alike (equal stiffness per
    contact). A rigid motion of the part -- a translation and a small rotation ``theta`` --
    then changes the normal force of contact ``i`` on pad ``k`` by ``k_c (s_k a . d +
    s_k (a x theta) . q_i)``, with ``a`` the pad axis (:func:`pad_axis`), ``s_0 = 1, s_1 =
    -1`` and ``q_i`` the contact's position in the pad plane; the jaws' own positions add a
    constant per pad. So the normal forces are::

        f_n,i = sigma_k + s_k g . q_i          (contact i on pad k)

    with ``sigma_0, sigma_1`` the pads' levels and one gradient ``g`` in the pad plane,
    opposite on the two pads: a pad cannot press one end of its contact harder without the
    other pad pressing the other end harder. A twist about the axis changes no normal
    force. The caller keeps ``f_n >= 0`` (a contact cannot pull).

    When the contacts stand for pieces of an elastic bed of different size (a patch's
    area split into cells), contact ``i`` is as stiff as its share ``w_i`` and presses with
    ``w_i (sigma_k + s_k g . q_i)``.

    Parameters
    ----------
    contacts : ContactSet
    side : (m,) int
        The pad of each contact, 0 or 1.
    weight : (m,) float, optional
        Each contact's stiffness share, > 0 (default: all alike).

    Returns
    -------
    (m, 4) float
        Columns: unit ``sigma_0``, unit ``sigma_1``, and the two gradient directions, scaled
        so that the largest entry of each is 1 (a zero column where the contacts do not
        spread along a direction: the gradient along it changes nothing).

    Raises
    ------
    InputError
        If ``side`` is not 0 or 1 per contact with both pads present.
    """
    m = contacts.count
    side = _check_sides(side, m)
    w = np.ones(m) if weight is None else np.asarray(weight, dtype=float)
    if w.shape != (m,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise InputError(f"weight must be {m} positive numbers, got {w.tolist()}", "contacts")
    axis = pad_axis(contacts.normals, side)
    points = contacts.points - contacts.points.mean(axis=0)
    planar = points - np.outer(points @ axis, axis)
    basis = np.zeros((m, 4))
    basis[side == 0, 0] = 1.0
    basis[side == 1, 1] = 1.0
    sign = np.where(side == 0, 1.0, -1.0)
    # Principal directions of the contacts in the pad plane: a degenerate spread (a line,
    # opposite points) gives a zero column instead of an ill-scaled one.
    _, _, directions = np.linalg.svd(planar, full_matrices=False)
    extent = max(1.0, float(np.abs(points).max()))
    for j in range(min(2, len(directions))):
        column = planar @ directions[j]
        reach = float(np.abs(column).max())
        if reach <= _SPREAD_TOL * extent:
            continue
        basis[:, 2 + j] = sign * column / reach
    return basis * (w / w.max())[:, None]
