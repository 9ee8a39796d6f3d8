"""Contact sets of a grasp as arrays: points, inward normals, friction and unit wrenches.

A contact set is independent of meshes: ``points (m, 3)`` in mm, ``normals (m, 3)`` unit
vectors pointing into the part, Coulomb friction ``mu (m,)``, soft-finger torsion
``torsional_mu (m,)`` in mm, and the part's ``center_of_mass (3,)`` in mm.

Contact model (Murray, Li and Sastry, *A Mathematical Introduction to Robotic
Manipulation*, 1994, sec. 5.2, "soft-finger contact"): contact ``i`` transmits a force
``f = f_n n + f_1 t1 + f_2 t2`` with ``||(f_1, f_2)|| <= mu f_n`` and a moment ``tau n``
about its normal with ``|tau| <= torsional_mu f_n`` (N mm). Friction and torsion are
bounded independently; ``torsional_mu = 0`` is a point contact with friction. The moment
of contact ``i`` about the centre of mass ``c`` is ``(p_i - c) x f + tau n``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fingerplan.model import InputError
from fingerplan.model.constants import TOLERANCES

__all__ = ["ContactSet", "tangent_basis", "wrench_basis"]

_UNIT_TOL = TOLERANCES.unit_normal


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
