"""The smooth surfaces a curved grasp holds: the fitted spheres and cylinders, as collision shapes.

A part file is a tessellation. Where the grasp search fitted a sphere or a cylinder to a
patch of it (:mod:`fingerplan.geometry.surfaces`) and put a point or line contact on it,
the plan's holding check works on that fitted primitive: the contacts lie on it, their
normals are its normals. The real part is that smooth surface, not the export's facets. A
convex decomposition of the tessellation keeps the facets: a 48-sided prism gripped at two
of its corners rolls half a facet (3.75 degrees) onto a flat under a side load, and an
icosphere touches a pad at a vertex or a facet instead of at the sphere's point. Such a
rotation is the tessellation's, not the part's, and it must not decide a verdict.

So the simulator collides the grasped surface as the primitive the plan fitted, a MuJoCo
sphere or cylinder (smooth to machine precision), and drops the convex pieces that lie
inside it (they add nothing but facets). Pieces that reach outside the primitive (a flange,
a stem beside a gripped cap) stay as they are. The primitive's radius is the fit's, that of
the tessellation's outermost vertices, so it holds every vertex of the patch: the part is
neither shrunk nor moved, and the contact planes are the plan's. Mass and inertia stay the
mesh's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Primitive", "grasp_primitives", "inside"]

CONTACT_TOL_REL = 1e-4
"""A contact lies on a primitive when its distance to the surface is within this share of
the radius (plus :data:`CONTACT_TOL_MM`)."""

CONTACT_TOL_MM = 2e-3
"""Absolute part of the tolerance, mm (plan.json rounds to 1e-6 mm)."""

INSIDE_TOL_REL = 5e-3
"""A convex piece is inside a primitive when no vertex is further out (radially, or past a
cylinder's end) than this share of the radius, plus :data:`CONTACT_TOL_MM`: a convex
decomposition's pieces are approximate hulls and may overshoot the surface by that much."""


def _frozen(value) -> np.ndarray:
    array = np.array(value, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, slots=True)
class Primitive:
    """A sphere or a finite cylinder fitted to the grasped surface (file frame, mm).

    Attributes
    ----------
    kind : {"sphere", "cylinder"}
    center : (3,) float
        The sphere's centre, or the cylinder's centre (midway along its length).
    axis : (3,) float
        The cylinder's unit axis (zeros for a sphere).
    radius : float
        mm.
    half_length : float
        Half the cylinder's length along its axis, mm (0 for a sphere).
    """

    kind: str
    center: np.ndarray
    axis: np.ndarray
    radius: float
    half_length: float = 0.0

    def __post_init__(self):
        if self.kind not in ("sphere", "cylinder"):
            raise ValueError(f"a primitive is a sphere or a cylinder, got {self.kind!r}")
        object.__setattr__(self, "center", _frozen(self.center))
        object.__setattr__(self, "axis", _frozen(self.axis))

    def distance(self, points) -> np.ndarray:
        """Signed distance of points ``(n, 3)`` from the curved surface, outward positive.

        For a cylinder, the distance from its axis minus the radius (the end caps are not
        counted: see :func:`inside`).
        """
        offset = np.asarray(points, dtype=float).reshape(-1, 3) - self.center
        if self.kind == "cylinder":
            offset = offset - np.outer(offset @ self.axis, self.axis)
        return np.linalg.norm(offset, axis=1) - self.radius

    def along(self, points) -> np.ndarray:
        """Position of points along the cylinder's axis from its centre, mm (0 for a sphere)."""
        if self.kind != "cylinder":
            return np.zeros(len(np.asarray(points).reshape(-1, 3)))
        return (np.asarray(points, dtype=float).reshape(-1, 3) - self.center) @ self.axis


def inside(primitive: Primitive, points) -> bool:
    """Whether every point lies in the primitive's solid (within its tolerance)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    tol = INSIDE_TOL_REL * primitive.radius + CONTACT_TOL_MM
    if np.any(primitive.distance(points) > tol):
        return False
    if primitive.kind == "cylinder":
        return bool(np.all(np.abs(primitive.along(points)) <= primitive.half_length + tol))
    return True


def grasp_primitives(vertices, faces, points, kind: str) -> tuple:
    """Return the fitted primitives the contacts of a curved grasp lie on.

    Parameters
    ----------
    vertices : (n, 3) float
        The part mesh, file frame, mm.
    faces : (f, 3) int
    points : (m, 3) float
        The grasp's contact points, file frame, mm.
    kind : str
        The grasp's kind: only ``"line"`` and ``"point"`` grasps lie on fitted primitives.

    Returns
    -------
    tuple of Primitive
        Every convex sphere or cylinder of the mesh that holds some contact (none for
        flat grasps or when no fitted surface holds the contacts, e.g. a freeform patch).
    """
    if kind not in ("line", "point"):
        return ()
    import trimesh

    from fingerplan.geometry.surfaces import surface_regions

    mesh = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    surfaces = surface_regions(mesh)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    vertices = np.asarray(mesh.vertices, dtype=float)
    found: list[Primitive] = []
    for surface in surfaces.curved:
        if not surface.convex:
            continue
        if surface.kind == "sphere":
            primitive = Primitive("sphere", surface.center, np.zeros(3), surface.radius)
        else:
            axis = np.asarray(surface.axis, dtype=float)
            on = vertices[np.unique(np.asarray(mesh.faces)[surface.faces])]
            t = (on - surface.center) @ axis
            middle = 0.5 * float(t.min() + t.max())
            primitive = Primitive(
                "cylinder",
                np.asarray(surface.center, dtype=float) + middle * axis,
                axis,
                surface.radius,
                0.5 * float(t.max() - t.min()),
            )
        tol = CONTACT_TOL_REL * primitive.radius + CONTACT_TOL_MM
        on_surface = np.abs(primitive.distance(points)) <= tol
        if primitive.kind == "cylinder":
            on_surface &= np.abs(primitive.along(points)) <= primitive.half_length + tol
        if on_surface.any():
            found.append(primitive)
    return tuple(found)
