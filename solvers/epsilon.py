"""Certified Ferrari-Canny epsilon of a contact set, as a bracket ``[lower, upper]``.

Works on contact arrays (see :mod:`fingerplan.solvers.contacts`): points and inward
normals ``(m, 3)`` in mm, friction ``mu (m,)``, soft-finger torsion ``torsional_mu (m,)`` in
mm, the centre of mass ``(3,)`` and the torque scale ``r`` in mm.

The quality measure (Ferrari and Canny 1992, L1 variant; the paper's section 3)
---------------------------------------------------------------------------------
A unit contact wrench of contact ``i`` is the wrench of a contact force with unit normal
component, torques about the centre of mass divided by ``r`` so wrenches are
dimensionless::

    w_i(a, s) = W_i^n + mu_i (a_1 W_i^1 + a_2 W_i^2) + s tm_i W_i^tau,   ||a|| <= 1, |s| <= 1

with ``W_i^n, W_i^1, W_i^2`` the wrenches of unit forces along ``n_i, t1_i, t2_i`` and
``W_i^tau = (0, n_i / r)`` the wrench of a unit moment about the normal (see
:func:`~fingerplan.solvers.contacts.wrench_basis`). With the L1 bound (sum of normal forces
<= 1) the grasp's wrench set is ``K = conv(U_i W_i)`` and

    epsilon = max {rho : B(0, rho) in K} = min_{||u|| = 1} h_K(u)

(0 when the origin is not interior to K: not force closure). epsilon is not one convex
program, so it is returned as a certified bracket:

* **Support function, closed form.** For a direction ``u`` let ``g_i = u . W_i^n``,
  ``b_i = u . W_i^1``, ``c_i = u . W_i^2``, ``e_i = u . W_i^tau``. Then::

      h_i(u) = g_i + mu_i sqrt(b_i^2 + c_i^2) + tm_i |e_i|,     h_K(u) = max_i h_i(u)

  attained at ``a = (b_i, c_i) / ||(b_i, c_i)||`` and ``s = sign(e_i)``: the friction disc
  and the torsion interval are bounded independently (soft-finger model of Murray, Li and
  Sastry), so their maxima add. Every unit ``u`` gives ``epsilon <= h_K(u)``.
* **Lower bound.** Any finite set of points of K spans a polytope ``P`` inside K, and the
  distance from the origin to the nearest facet plane of P is ``<= epsilon``. The points are
  the vertices of inscribed friction pyramids: directions on each contact's friction circle
  (``||a|| = 1``), for a soft contact taken at the ends ``s = -1, +1`` of the torsion
  interval (both for the initial edges, the one the support point needs for later ones),
  so every pyramid lies inside its cone.
* **Upper bound.** The least ``h_K`` over the facet normals of P met during refinement.

Refinement (the Expanding Polytope Algorithm of collision detection, applied to the
inscribed pyramids): start from 3 edges per contact, then insert the support point of K in
the direction of the lowest facets of P, which adds that direction as a pyramid edge of the
contact attaining ``h_K``. Each insertion updates P by beneath-beyond (only the facets it
sees are replaced), seeded by scipy's qhull; the final hull is checked (every facet plane
through its vertices, every point beneath every facet plane) and rebuilt by qhull if the
check fails.
Refinement stops when ``upper - lower <= rtol * upper``, or when a contact reaches
``max_edges`` edges.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from fingerplan.model import InputError
from fingerplan.model.constants import TOLERANCES

from .contacts import ContactSet, wrench_basis

__all__ = ["ZERO_WRENCH", "EpsilonBracket", "epsilon_bracket"]

logger = logging.getLogger(__name__)

ZERO_WRENCH = TOLERANCES.zero_wrench
"""Lengths in wrench space below this are floating-point round-off."""

_INITIAL_EDGES = 3
_VISIBLE = TOLERANCES.hull_visible  # a point this far above a facet plane is outside the hull
_BENEATH = TOLERANCES.hull_beneath  # the final check allows vertices this far above a facet plane
_GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))  # phase between contacts: avoids symmetric ties
_RIDGES = np.array([[j for j in range(6) if j != k] for k in range(6)])  # (6, 5)
_KEY_BITS = 12  # vertex indices below 4096: a ridge's five indices fit one int64 key
_RIDGE_KEY = (1 << _KEY_BITS) ** np.arange(4, -1, -1, dtype=np.int64)
_SUB_RIDGES = np.array([[j for j in range(5) if j != k] for k in range(5)])  # (5, 4)


@dataclass(frozen=True, eq=False, slots=True)
class EpsilonBracket:
    """Certified bounds on the Ferrari-Canny epsilon of a grasp.

    Attributes
    ----------
    lower, upper : float
        ``0 <= lower <= epsilon <= upper``; dimensionless (wrenches of unit total normal
        force, torques divided by the torque scale).
    edges : (m,) int
        Pyramid edges (friction-circle directions) per contact in the final polytope.
    converged : bool
        ``upper - lower <= rtol * upper``, or ``upper`` is zero within round-off.
    iterations : int
        Refinement rounds (one support point each).
    seconds : float
        Wall time.
    reason : str
        Why the grasp is not force closure or the bracket stayed wide; ``""`` otherwise.
    """

    lower: float
    upper: float
    edges: np.ndarray
    converged: bool
    iterations: int
    seconds: float
    reason: str = ""

    def __post_init__(self):
        edges = np.array(self.edges, dtype=np.int64)
        edges.setflags(write=False)
        object.__setattr__(self, "edges", edges)

    @property
    def force_closure(self) -> bool | None:
        """``True`` if certified force closure, ``False`` if certified not, else ``None``."""
        if self.lower > 0.0:
            return True
        if self.upper <= ZERO_WRENCH:
            return False
        return None


class _Degenerate(Exception):
    """The incremental hull met a configuration it cannot update reliably."""


class _Hull:
    """Simplicial convex hull of a growing point set in R^6, updated by beneath-beyond.

    Facets are stored in arrays that only grow: a facet replaced by an insertion is marked
    dead, so facet ids stay valid. ``neighbors[f, k]`` is the facet across the ridge of
    ``f`` that omits vertex ``simplices[f, k]``.

    Attributes
    ----------
    points : (N, 6) float
        The points given so far.
    simplices, neighbors : (F, 6) int
        Vertex indices and neighbouring facets per facet.
    normals, offsets : (F, 6), (F,) float
        Outward unit normal and signed distance of each facet plane from the origin.
    alive : (F,) bool
        Whether a facet is on the current hull.
    values : (F,) float
        A value per facet kept by the caller (here ``h_K`` at the normal), NaN until set.
    """

    __slots__ = ("points", "count", "simplices", "neighbors", "normals", "offsets")
    __slots__ += ("alive", "values", "size", "inserted", "trusted")

    def __init__(self, points: np.ndarray):
        self.points = np.zeros((max(64, 2 * len(points)), 6))
        self.points[: len(points)] = points
        self.count = len(points)
        self._build()

    def _build(self, trusted: bool = False) -> None:
        """Compute the hull of the current points with qhull.

        Raises
        ------
        QhullError
            If qhull fails with exact merging.
        """
        points = self.points[: self.count]
        # Without merging (Q0) qhull is twice as fast on the symmetric wrench sets of flat
        # pads but may leave a facet slightly concave: certify() checks and falls back to
        # qhull's exact merging (Qx, its default in 6-D), which is trusted.
        hull = None
        if not trusted:
            try:
                hull = ConvexHull(points, qhull_options="Q0")
            except QhullError:
                hull = None
        if hull is None:
            hull = ConvexHull(points)
            trusted = True
        self.trusted = trusted
        normals, offsets = hull.equations[:, :6], -hull.equations[:, 6]
        size = len(hull.simplices)
        capacity = max(1024, 4 * size)
        self.simplices = np.zeros((capacity, 6), dtype=np.int64)
        self.neighbors = np.zeros((capacity, 6), dtype=np.int64)
        self.normals = np.zeros((capacity, 6))
        self.offsets = np.zeros(capacity)
        self.alive = np.zeros(capacity, dtype=bool)
        self.values = np.full(capacity, np.nan)
        # Sorted vertex indices make every ridge's indices sorted too (keys need no sort);
        # a new facet appends the newest point, so it stays sorted.
        order = np.argsort(hull.simplices, axis=1)
        self.simplices[:size] = np.take_along_axis(hull.simplices, order, axis=1)
        self.neighbors[:size] = np.take_along_axis(hull.neighbors, order, axis=1)
        self.normals[:size] = normals
        self.offsets[:size] = offsets
        self.alive[:size] = True
        self.size = size
        self.inserted = 0

    @property
    def full(self) -> bool:
        """Whether the point count reached the limit of the ridge keys."""
        return self.count >= (1 << _KEY_BITS) - 1

    @property
    def facets(self) -> np.ndarray:
        """Ids of the facets on the current hull."""
        return np.flatnonzero(self.alive[: self.size])

    def add(self, point: np.ndarray) -> bool:
        """Add a point; return whether it lay outside the hull (and so changed it).

        Raises
        ------
        QhullError
            If the hull has to be rebuilt and qhull fails.
        """
        size = self.size
        height = self.normals[:size] @ point - self.offsets[:size]
        visible = (height > _VISIBLE) & self.alive[:size]
        if not visible.any():
            return False
        if self.count == len(self.points):
            self.points = np.concatenate((self.points, np.zeros_like(self.points)))
        self.points[self.count] = point
        self.count += 1
        try:
            self._insert(self.count - 1, height, visible)
            self.inserted += 1
        except _Degenerate:
            # _insert raises before changing anything, so the hull is still the old one.
            logger.debug("beneath-beyond insertion degenerate: rebuilding with qhull")
            try:
                self._build()
            except QhullError:
                self.count -= 1
                raise
        return True

    def _insert(self, index: int, height: np.ndarray, visible: np.ndarray) -> None:
        seen = np.flatnonzero(visible)
        across = self.neighbors[seen]
        slot_f, slot_k = np.nonzero(~visible[across])
        if slot_f.size == 0:
            raise _Degenerate
        old = seen[slot_f]  # visible facet on the horizon
        hidden = across[slot_f, slot_k]  # its hidden neighbour across the horizon ridge
        n = len(old)
        ridge = np.take_along_axis(self.simplices[old], _RIDGES[slot_k], axis=1)

        # The new plane contains the horizon ridge and the point: in the pencil spanned by
        # the two planes through the ridge, the combination that vanishes at the point.
        normals = (
            -height[hidden, None] * self.normals[old] + height[old, None] * self.normals[hidden]
        )
        length = np.sqrt(np.einsum("nd,nd->n", normals, normals))
        if length.min() <= ZERO_WRENCH:
            raise _Degenerate
        normals /= length[:, None]
        offsets = normals @ self.points[index]

        ids = self.size + np.arange(n)
        neighbors = np.zeros((n, 6), dtype=np.int64)
        neighbors[:, 5] = hidden
        # New facets meet each other across ridges holding the point and four ridge vertices.
        keys = (ridge[:, _SUB_RIDGES] @ _RIDGE_KEY[1:]).ravel()
        order = np.argsort(keys)
        first, second = order[0::2], order[1::2]
        if len(order) % 2 or np.any(keys[first] != keys[second]):
            raise _Degenerate
        neighbors[first // 5, first % 5] = ids[second // 5]
        neighbors[second // 5, second % 5] = ids[first // 5]
        # The hidden facets now border the new ones.
        back = self.neighbors[hidden] == old[:, None]
        if not np.all(back.sum(axis=1) == 1):
            raise _Degenerate
        self.neighbors[hidden, np.argmax(back, axis=1)] = ids

        end = self.size + n
        if end > len(self.alive):
            self._grow(end)
        self.simplices[ids, :5] = ridge
        self.simplices[ids, 5] = index
        self.neighbors[ids] = neighbors
        self.normals[ids] = normals
        self.offsets[ids] = offsets
        self.alive[seen] = False
        self.alive[ids] = True
        self.values[ids] = np.nan
        self.size = end

    def _grow(self, needed: int) -> None:
        capacity = max(needed, 2 * len(self.alive))
        for name in ("simplices", "neighbors", "normals", "offsets", "alive", "values"):
            array = getattr(self, name)
            grown = np.full((capacity,) + array.shape[1:], np.nan if name == "values" else 0)
            grown = grown.astype(array.dtype)
            grown[: len(array)] = array
            setattr(self, name, grown)

    def check(self) -> bool:
        """Return whether the facets bound the convex hull of the points, within round-off.

        Every facet plane must pass through its vertices and have every point beneath it.

        Insertions keep the facets a closed surface by construction (each replaces the
        visible facets by a cone from the new point over their boundary); these two tests
        make that surface the boundary of the convex hull of the points.
        """
        f = self.facets
        normals, offsets = self.normals[f], self.offsets[f]
        vertices = self.points[self.simplices[f]]  # (F, 6, 6)
        on_plane = np.einsum("fvd,fd->fv", vertices, normals) - offsets[:, None]
        if np.abs(on_plane).max() > _BENEATH:
            return False
        height = self.points[: self.count] @ normals.T - offsets
        return bool(height.max() <= _BENEATH)

    def certify(self) -> None:
        """Rebuild with qhull's exact merging if the facets fail :meth:`check`."""
        if (self.inserted or not self.trusted) and not self.check():
            logger.debug("hull check failed: rebuilding with qhull's exact merging")
            self._build(trusted=True)


class _WrenchSet:
    """The unit contact wrenches of a contact set and their closed-form support function."""

    __slots__ = ("basis", "stacked", "mu", "torsion", "soft", "count")

    def __init__(self, contacts: ContactSet, torque_scale: float):
        self.basis = wrench_basis(contacts, torque_scale)  # (m, 4, 6)
        self.count = contacts.count
        # (6, 4m): columns W^n of all contacts, then W^1, W^2, W^tau.
        self.stacked = np.ascontiguousarray(self.basis.transpose(2, 1, 0).reshape(6, -1))
        self.mu = contacts.mu
        self.torsion = contacts.torsional_mu
        self.soft = bool(np.any(self.torsion > 0))

    def projections(self, directions: np.ndarray) -> tuple[np.ndarray, ...]:
        """Return ``g, b, c, e`` ``(n, m)``: directions ``(n, 6)`` dotted with the basis."""
        m = self.count
        p = directions @ self.stacked
        return p[:, :m], p[:, m : 2 * m], p[:, 2 * m : 3 * m], p[:, 3 * m :]

    def support(self, directions: np.ndarray) -> np.ndarray:
        """Return ``h_i(u)`` ``(n, m)`` for unit directions ``(n, 6)``."""
        g, b, c, e = self.projections(directions)
        h = g + self.mu * np.sqrt(b * b + c * c)
        if self.soft:
            h += self.torsion * np.abs(e)
        return h

    def points(self, contact: np.ndarray, angle: np.ndarray, sign: np.ndarray) -> np.ndarray:
        """Return pyramid vertices ``(n, 6)`` of contacts at friction angles and torsion signs."""
        basis = self.basis[contact]
        tangential = np.cos(angle)[:, None] * basis[:, 1] + np.sin(angle)[:, None] * basis[:, 2]
        return (
            basis[:, 0]
            + self.mu[contact, None] * tangential
            + (sign * self.torsion[contact])[:, None] * basis[:, 3]
        )

    def signs(self, contact: int) -> tuple[float, ...]:
        """Torsion signs a pyramid edge of a contact is taken with."""
        return (-1.0, 1.0) if self.torsion[contact] > 0 else (0.0,)

    def maximizer(self, direction: np.ndarray) -> tuple[int, float, float, np.ndarray]:
        """Return the support point of K in a unit direction ``(6,)``.

        Returns
        -------
        contact, angle, sign, vertex
            The contact attaining ``h_K``, the friction-circle angle and torsion sign of its
            maximiser, and the maximiser ``(6,)``.
        """
        m = self.count
        p = direction @ self.stacked
        b, c, e = p[m : 2 * m], p[2 * m : 3 * m], p[3 * m :]
        i = int(np.argmax(p[:m] + self.mu * np.hypot(b, c) + self.torsion * np.abs(e)))
        angle = math.atan2(c[i], b[i])
        sign = (1.0 if e[i] >= 0 else -1.0) if self.torsion[i] > 0 else 0.0
        basis = self.basis[i]
        vertex = (
            basis[0]
            + self.mu[i] * (math.cos(angle) * basis[1] + math.sin(angle) * basis[2])
            + sign * self.torsion[i] * basis[3]
        )
        return i, angle, sign, vertex


class _Pyramids:
    """Edges (friction-circle angles) per contact and the torsion signs taken at each."""

    __slots__ = ("angles", "signs")

    def __init__(self, wrenches: _WrenchSet):
        self.angles = []
        self.signs = []
        for i in range(wrenches.count):
            phase = i * _GOLDEN_ANGLE + 2 * np.pi * np.arange(_INITIAL_EDGES) / _INITIAL_EDGES
            self.angles.append([float(a) for a in phase])
            self.signs.append([set(wrenches.signs(i)) for _ in phase])

    def vertices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return contact index, angle and torsion sign ``(N,)`` of every vertex."""
        rows = [
            (i, a, s)
            for i, (angles, signs) in enumerate(zip(self.angles, self.signs, strict=True))
            for a, taken in zip(angles, signs, strict=True)
            for s in sorted(taken)
        ]
        contact, angle, sign = zip(*rows, strict=True)
        return np.array(contact), np.array(angle), np.array(sign)

    def find(self, contact: int, angle: float) -> int | None:
        """Return the edge of a contact at an angle (within ``TOLERANCES.angle``), or ``None``."""
        for k, a in enumerate(self.angles[contact]):
            if abs((angle - a + math.pi) % (2 * math.pi) - math.pi) < TOLERANCES.angle:
                return k
        return None

    def record(self, contact: int, angle: float, sign: float, edge: int | None) -> None:
        """Note a vertex at an angle and sign: on a new edge, or on ``edge`` of the contact."""
        if edge is None:
            self.angles[contact].append(angle)
            self.signs[contact].append({sign})
        else:
            self.signs[contact][edge].add(sign)

    @property
    def counts(self) -> list[int]:
        """Edges per contact."""
        return [len(a) for a in self.angles]


def _null_direction(points: np.ndarray) -> tuple[int, np.ndarray | None]:
    """Return the rank of the points' span and a unit normal to it when it is not R^6."""
    _, singular, rows = np.linalg.svd(points, full_matrices=True)
    rank = int(np.sum(singular > TOLERANCES.rank * singular[0]))
    return rank, (rows[-1] if rank < 6 else None)


def _evaluate(hull: _Hull, wrenches: _WrenchSet, upper: float) -> float:
    """Return the least ``h_K`` over the normals of facets new since the last call.

    A facet at offset ``b`` has ``h_K >= b``, so facets at or above the current upper bound
    cannot lower it and are not evaluated.
    """
    facets = hull.facets
    fresh = facets[np.isnan(hull.values[facets])]
    hull.values[fresh] = np.inf
    fresh = fresh[hull.offsets[fresh] < upper]
    if fresh.size == 0:
        return upper
    values = wrenches.support(hull.normals[fresh]).max(axis=1)
    hull.values[fresh] = values
    return min(upper, float(values.min()))


def epsilon_bracket(
    points,
    normals,
    mu,
    center_of_mass,
    torque_scale: float,
    torsional_mu=None,
    *,
    rtol: float = 0.02,
    max_edges: int = 64,
) -> EpsilonBracket:
    """Bracket the Ferrari-Canny epsilon (L1) of a grasp between certified bounds.

    Parameters
    ----------
    points : (m, 3) float
        Contact points, mm.
    normals : (m, 3) float
        Unit contact normals pointing into the part.
    mu : float or (m,) float
        Coulomb friction coefficients.
    center_of_mass : (3,) float
        Centre of mass, mm, in the frame of ``points``.
    torque_scale : float
        Largest distance from the centre of mass to the part's surface, mm; torques are
        divided by it.
    torsional_mu : float or (m,) float, optional
        Soft-finger torsion coefficients, mm (moment about the normal ``<=
        torsional_mu * f_n``); ``None`` for point contacts.
    rtol : float
        Refine until ``upper - lower <= rtol * upper``.
    max_edges : int
        Most pyramid edges per contact.

    Returns
    -------
    EpsilonBracket
        ``lower <= epsilon <= upper``. A grasp that is not force closure gets ``lower = 0``
        and a reason; ``upper`` is 0 (within round-off) when that is certified.

    Raises
    ------
    InputError
        If the contact arrays, the torque scale or the settings are invalid.
    """
    start = time.perf_counter()
    contacts = ContactSet(points, normals, mu, center_of_mass, torsional_mu)
    if not (np.isfinite(torque_scale) and torque_scale > 0):
        raise InputError(f"torque_scale must be a positive length, got {torque_scale!r}")
    if not 0 < rtol < 1:
        raise InputError(f"rtol must lie in (0, 1), got {rtol!r}")
    if max_edges < _INITIAL_EDGES:
        raise InputError(f"max_edges must be at least {_INITIAL_EDGES}, got {max_edges!r}")
    wrenches = _WrenchSet(contacts, float(torque_scale))

    # Inscribed pyramids with 3 edges, rotated from contact to contact.
    pyramids = _Pyramids(wrenches)
    initial = wrenches.points(*pyramids.vertices())

    def result(lower, upper, converged, rounds, reason=""):
        return EpsilonBracket(
            lower=float(lower),
            upper=float(max(upper, lower)),
            edges=pyramids.counts,
            converged=bool(converged),
            iterations=rounds,
            seconds=time.perf_counter() - start,
            reason=reason,
        )

    def upper_along(direction):
        """Least support value over a direction and its opposite, clipped at 0."""
        values = wrenches.support(np.stack((direction, -direction))).max(axis=1)
        return max(0.0, float(values.min()))

    # A wrench set without 6-D linear span, or whose affine hull misses the origin, has
    # epsilon 0; the pyramids span the same subspace as the cones, so h_K certifies it.
    rank, direction = _null_direction(initial)
    if direction is not None:
        return result(
            0.0,
            upper_along(direction),
            True,
            0,
            f"not force closure: the contact wrenches span only {rank} of 6 dimensions",
        )
    centroid = initial.mean(axis=0)
    rank, direction = _null_direction(initial - centroid)
    if direction is not None:
        return result(
            0.0,
            upper_along(direction),
            True,
            0,
            "not force closure: the contact wrenches lie in a hyperplane off the origin",
        )
    try:
        hull = _Hull(initial)
    except QhullError as error:
        upper = min(upper_along(e) for e in np.eye(6))
        return result(0.0, upper, upper <= ZERO_WRENCH, 0, f"qhull failed: {error}".strip())

    upper = np.inf
    rounds = 0
    capped = False
    try:
        while True:
            upper = _evaluate(hull, wrenches, upper)
            facets = hull.facets
            offsets = hull.offsets[facets]
            lowest = int(np.argmin(offsets))
            if upper <= ZERO_WRENCH or offsets[lowest] >= (1.0 - rtol) * upper:
                break
            i, a, s, vertex = wrenches.maximizer(hull.normals[facets[lowest]])
            k = pyramids.find(i, a)
            if k is not None and s in pyramids.signs[i][k]:
                break  # the support point is a vertex already: h_K equals the offset
            if k is None and len(pyramids.angles[i]) >= max_edges or hull.full:
                capped = True
                break
            rounds += 1
            if not hull.add(vertex):
                break
            pyramids.record(i, a, s, k)
        hull.certify()
    except QhullError as error:
        return result(0.0, max(0.0, upper), False, rounds, f"qhull failed: {error}".strip())
    upper = max(0.0, _evaluate(hull, wrenches, upper))
    lower = max(0.0, float(hull.offsets[hull.facets].min()))
    converged = upper <= ZERO_WRENCH or upper - lower <= rtol * upper
    if upper <= ZERO_WRENCH:
        reason = "not force closure: a wrench direction has support 0 (certified)"
    elif lower <= 0.0:
        reason = (
            f"force closure undecided: the origin is not inside the inscribed pyramids' hull "
            f"with up to {max_edges} edges per contact"
        )
    elif not converged and capped:
        reason = f"bracket wider than rtol={rtol}: {max_edges} edges per contact reached"
    elif not converged:
        reason = f"bracket wider than rtol={rtol}: refinement stalled"
    else:
        reason = ""
    return result(lower, upper, converged, rounds, reason)
