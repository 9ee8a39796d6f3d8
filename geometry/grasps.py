"""Grasp candidates of a two-finger parallel gripper on a resting part, and their ranking.

Everything is in the **resting frame** (see :mod:`fingerplan.geometry.pose`), in mm. A grasp
presses two parallel pads against the part along a horizontal **axis** ``a``. The **pad
plane** is perpendicular to ``a``; points in it have coordinates ``(u, z)`` with ``u`` along
``ez x a`` (horizontal) and ``z`` the height. Both pads share one centre ``(u, z)``.

**Flat grasps** (paper section 3). Two flat regions (:mod:`fingerplan.geometry.surfaces`)
make a candidate pair when their normals are opposite within ``parallel_tol_deg``, both
horizontal within ``horizontal_tol_deg``, both at least ``min_contact_area`` large, and they
face away from each other (an outside grip: the part lies between them). ``a`` is the
horizontal direction between the two normals. Both regions are projected along ``a`` into
the pad plane, and the **pad centre** is chosen where the pad square covers the most of
their overlap ``A & B``. The preferred centre is the point of the overlap nearest the
centre of mass's projection (least gravity torque); it is taken when the pad there covers
as much as the pad or the overlap allows, within :data:`TIE_FRACTION` of the pad area.
Otherwise every position is scored on a raster of :data:`RASTER_CELLS_PER_PAD` cells per
pad side with a summed-area table, and of the positions within the same tie margin of the
best the one nearest the preferred centre is taken. Positions where the pad square would
overlap part material lying outside either contact plane within ``pad_depth`` (a step, the
walls around a pocket floor, the far wall of a narrow cavity) are excluded: the fingertip
would have no room there. Each pad's **contact polygon** is its region intersected with the
``pad_size`` square centred there; both must be at least ``min_contact_area``.

**Curved grasps.** A convex cylinder gives a **line** contact on each side: the generator
lines at ``+-r a``, with ``a`` perpendicular to the cylinder axis (the contact runs along
the axis, clipped to the pad); a convex sphere gives a **point** contact on each side. For
a sphere or a vertical cylinder any horizontal ``a`` works: the first of 12 directions, from
the resting frame's x axis in 15 degree steps, that finds surface on both sides and no
obstruction is used. Line and point contacts are kept, with soft-finger torsional friction
(see :meth:`Grasp.contacts`), not dropped. A line's pad centre is put on the line (or past
its end, if the line is short and something blocks the pad lower down) where the pad covers
the longest piece, nearest the centre of mass.

Pairs that fail are counted per reason in :attr:`GraspSearch.dropped`: ``not_horizontal``,
``internal`` (the regions face each other or the cylinder is a bore: an inside grip),
``too_narrow``, ``too_wide``, ``no_overlap``, ``too_small_contact``, ``pad_obstructed``,
``no_opposite_side`` (a curved patch that does not reach round to the opposite side).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field, replace

import numpy as np
import shapely
import trimesh
from scipy.spatial import cKDTree
from shapely.geometry import LineString, Point, box
from shapely.ops import nearest_points

from fingerplan.model.constants import TOLERANCES
from fingerplan.model.settings import GRIPS

from .mesh import Part
from .pose import Pose
from .surfaces import Surfaces, length_tolerance, surface_regions

__all__ = [
    "PAD_SIZE",
    "MIN_CONTACT_AREA",
    "MIN_CONTACT_LENGTH",
    "PARALLEL_TOL_DEG",
    "PAD_DEPTH",
    "HORIZONTAL_TOL_DEG",
    "CORNER_TOLERANCE",
    "CONTACT_MODES",
    "GRIPS",
    "DEPTH_GRASPS_PER_AXIS",
    "MAX_DEPTH_GRASPS",
    "MIN_DEPTH_CONTACT_LENGTH",
    "MAX_HULL_AXES",
    "DEPTH_DIRECTIONS_DEG",
    "SOFT_CONTACT_RADIUS_MM",
    "DROP_REASONS",
    "Contacts",
    "Grasp",
    "GraspSearch",
    "Ranking",
    "find_grasps",
    "clip_at",
    "rank_grasps",
    "soft_torsion",
]

PAD_SIZE = (24.0, 24.0)
"""Pad extent (u, z), mm: the wbk fingertip's 24 x 24 mm active surface."""

MIN_CONTACT_AREA = 2.0
"""Smallest contact polygon accepted for a flat grasp, mm^2 (the edge of a thin plate)."""

MIN_CONTACT_LENGTH = 1.0
"""Shortest line contact accepted, mm."""

PARALLEL_TOL_DEG = 2.0
"""Largest angle between one normal and the reverse of the other, degrees: a model parameter
of the grasp search (how far from antiparallel a pair of faces may be and still be gripped),
not a float slack; ``fingerplan check`` allows a little more
(:attr:`~fingerplan.model.constants.Tolerances.check_angle_deg`)."""

HORIZONTAL_TOL_DEG = 2.0
"""Largest angle between a contact normal and the horizontal plane, degrees: a model
parameter of the grasp search, like :data:`PARALLEL_TOL_DEG`."""

PAD_DEPTH = 25.0
"""Depth of the fingertip behind its pad, mm (wbk tip: 25 mm): part material closer than
this outside a contact plane, over the pad, leaves the fingertip no room."""

RASTER_CELLS_PER_PAD = 24
"""Raster cells along the shorter pad side when placing the pad (1 mm for a 24 mm pad)."""

MAX_RASTER_CELLS = 250_000
"""Cap on raster size; the cells grow beyond it."""

CLEAR_STAGES = (4, 32)
"""How many of the largest obstacle triangles are rastered by each stage of placing a
pad: often the first few block every position and the rest need not be rastered, and
each later stage rasters only triangles reaching a position still clear (a cost
setting, not a model one)."""

AXIS_CACHE_BYTES = 64_000_000
"""Memory a grasp search keeps per-axis face data in (extents, projected obstacles), bytes;
beyond it the oldest axis goes (a cost setting: for a 200k-face part one axis needs about
37 MB)."""

CORNER_TOLERANCE = 0.01
"""Contact-hull corners closer than this fraction of the pad's shorter side to the hull
without them go (0.24 mm for a 24 mm pad): a model parameter that simplifies a tessellated
contact outline, not a float slack."""

LINE_STEPS_PER_PAD = 48
"""Pad positions tried along a line contact, per pad length (0.5 mm for a 24 mm pad)."""

TIE_FRACTION = 0.005
"""Pad positions covering within this fraction of the pad area of the best are a tie."""

LINE_SAMPLES = 8
"""Samples of a line contact's elastic bed for the holding check (see
:meth:`Grasp.holding_contacts`)."""

SOFT_CONTACT_RADIUS_MM = 0.25
"""Radius of the patch a pad flattens onto a line or point contact, mm (the default of
:class:`fingerplan.model.Settings`: a hard pad's Hertzian patch at about 100 N)."""

HERTZ_TORSION_FACTOR = 3 * math.pi / 16
"""Torsional friction of a Hertzian (elliptic) pressure disc of radius a: mu * 3 pi a / 16."""

DIRECTIONS_DEG = (0, 15, -15, 30, -30, 45, -45, 60, -60, 75, -75, 90)
"""Axis directions tried, about z from the resting frame's x, for rotationally free grasps."""

DROP_REASONS = (
    "not_horizontal",
    "internal",
    "too_narrow",
    "too_wide",
    "no_overlap",
    "too_small_contact",
    "pad_obstructed",
    "no_opposite_side",
    "no_contact",
    "leaning_sides",
    "external",
)

CONTACT_MODES = ("auto", "always", "never")
"""When the depth-map contact search runs: ``"auto"`` when the fast path finds no grasp,
``"always"`` besides it, ``"never"``."""

DEPTH_GRASPS_PER_AXIS = 2
"""Pad windows kept per axis by the depth-map search (a pad apart)."""

MIN_DEPTH_CONTACT_LENGTH = 3.0
"""Shortest line contact the depth-map search accepts, mm: three raster cells."""

SMALL_PART_MM = 12.0
"""A part without grasps whose resting extents all stay below this (half the wbk pad) is
reported as too small."""

MAX_DEPTH_GRASPS = 8
"""Depth-map grasps kept per part, those with the widest contact."""

MAX_HULL_AXES = 8
"""Axes the depth-map search takes from the convex hull's vertical facets: the normals of the
largest (with their opposite sides), down to 5 % of the largest one's area."""

DEPTH_DIRECTIONS_DEG = (0, 30, 60, 90, 120, 150)
"""Axes the depth-map search always tries besides, about z from the resting frame's x."""

EZ = np.array([0.0, 0.0, 1.0])


def soft_torsion(mu: float, contact_radius: float = SOFT_CONTACT_RADIUS_MM) -> float:
    """Return the torsional friction coefficient of a soft-finger contact, mm.

    The contact transmits a moment about its normal up to ``torsional_mu * f_n``. For a
    Hertzian pressure distribution over a disc of radius ``a`` (an elastic pad pressed onto
    a point or a line) the largest moment is ``(3 pi / 16) mu a f_n``.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient.
    contact_radius : float
        ``a``, mm.
    """
    return HERTZ_TORSION_FACTOR * mu * contact_radius


def _frozen(array, dtype=float) -> np.ndarray:
    array = np.array(array, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, slots=True)
class Contacts:
    """Point contacts of a grasp (resting frame, mm).

    Attributes
    ----------
    points : (n, 3) float
    normals : (n, 3) float
        Unit, pointing into the part.
    mu : (n,) float
        Coulomb friction coefficient.
    torsional_mu : (n,) float
        Soft-finger torsional friction, mm (moment about the normal per newton of normal
        force); zero for the corners of a flat patch.
    side : (n,) int
        0 or 1: the pad (grasp point) each contact belongs to.
    weight : (n,) float
        Share of its pad's elastic bed each contact stands for (its part of the contact's
        length or area; see :meth:`Grasp.holding_contacts`), 1 for every contact when not
        given: each contact is as stiff as any other.
    """

    points: np.ndarray
    normals: np.ndarray
    mu: np.ndarray
    torsional_mu: np.ndarray
    side: np.ndarray
    weight: np.ndarray | None = None

    def __post_init__(self):
        for name in ("points", "normals", "mu", "torsional_mu"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "side", _frozen(self.side, np.int64))
        weight = np.ones(len(self.points)) if self.weight is None else self.weight
        object.__setattr__(self, "weight", _frozen(weight))

    def __len__(self) -> int:
        return len(self.points)

    @property
    def soft(self) -> bool:
        """Whether any contact carries a moment about its normal (``torsional_mu > 0``)."""
        return bool(np.any(self.torsional_mu > 0))


@dataclass(frozen=True, eq=False, slots=True)
class Grasp:
    """A grasp candidate in the resting frame (mm).

    Attributes
    ----------
    points : (2, 3) float
        Grasp points: the pad centre on each contact surface. Row 0 is on the +axis side.
    normals : (2, 3) float
        Unit surface normals at the contacts, pointing into the part (row 0 about -axis).
    axis : (3,) float
        Unit, horizontal, from point 1 to point 0.
    width : float
        Distance between the two contact planes along the axis at the pad centre.
    height : float
        z of the grasp points.
    kind : {"flat", "line", "point"}
    patches : tuple of two (k, 3) float arrays
        Each pad's contact: for "flat" the corners of the convex hull of the pad's contact
        polygon, for "line" the two ends of the contact segment, for "point" the point.
    regions : tuple of two shapely geometries
        The full contact surfaces in pad-plane coordinates ``(u, z)``: polygons for "flat",
        the contact line for "line", the point for "point".
    surface_ids : (2,) int
        Ids of the two surfaces (flat regions, then curved surfaces) in :class:`Surfaces`.
    planes : (2, 4) float
        Contact plane of each side, ``n . x = d`` as ``(n, d)`` with ``n`` outward.
    pad_center : (2,) float
        The pad centre ``(u, z)`` in the pad plane.
    pad_size : (2,) float
        Pad extent along ``u`` and ``z``.
    contact_area : (2,) float
        Area of each pad's contact polygon (0 for line and point contacts), mm^2.
    contact_length : (2,) float
        Length of each line contact (0 otherwise), mm.
    method : {"region", "depth"}
        How the grasp was found: from flat regions and fitted primitives (the fast path), or
        from the part's depth maps over the pad window (:mod:`fingerplan.geometry.contact`);
        a depth grasp's ``regions`` are the touched points (MultiPoint) of each side.
    inside : bool
        An inside grip: the pads face outwards, into walls facing each other across empty
        space, and the jaws open to grip; ``normals`` then point along ``+axis`` on row 0.
    """

    points: np.ndarray
    normals: np.ndarray
    axis: np.ndarray
    width: float
    height: float
    kind: str
    patches: tuple
    regions: tuple
    surface_ids: np.ndarray
    planes: np.ndarray
    pad_center: np.ndarray
    pad_size: np.ndarray
    contact_area: np.ndarray = field(default_factory=lambda: np.zeros(2))
    contact_length: np.ndarray = field(default_factory=lambda: np.zeros(2))
    method: str = "region"
    inside: bool = False

    def __post_init__(self):
        for name in (
            "points",
            "normals",
            "axis",
            "planes",
            "pad_center",
            "pad_size",
            "contact_area",
            "contact_length",
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "surface_ids", _frozen(self.surface_ids, np.int64))
        object.__setattr__(self, "patches", tuple(_frozen(p).reshape(-1, 3) for p in self.patches))

    @property
    def u_axis(self) -> np.ndarray:
        """The pad plane's horizontal axis ``ez x axis`` (3,)."""
        return np.cross(EZ, self.axis)

    def contact_points(self) -> np.ndarray:
        """Return the point contacts (n, 3): patch corners, line ends or the points."""
        return np.vstack(self.patches)

    def contacts(self, mu: float = 0.3, torsional_mu: float | None = None) -> Contacts:
        """Return the grasp as point contacts with friction.

        A rigid flat pad on a flat patch is modelled exactly by Coulomb point contacts at
        the corners of the patch's convex hull. Line and point contacts add soft-finger
        torsion about their normal: ``torsional_mu`` defaults to :func:`soft_torsion` of
        ``mu`` with a contact radius of :data:`SOFT_CONTACT_RADIUS_MM` (0.044 mm at
        mu = 0.3), applied at each line end and at each point.

        Parameters
        ----------
        mu : float
            Coulomb friction coefficient.
        torsional_mu : float, optional
            Torsional coefficient, mm, for line and point contacts.

        Returns
        -------
        Contacts
        """
        if torsional_mu is None:
            torsional_mu = soft_torsion(mu)
        gamma = 0.0 if self.kind == "flat" else float(torsional_mu)
        sides = np.concatenate([np.full(len(p), k) for k, p in enumerate(self.patches)])
        n = len(sides)
        return Contacts(
            points=self.contact_points(),
            normals=self.normals[sides],
            mu=np.full(n, float(mu)),
            torsional_mu=np.full(n, gamma),
            side=sides,
        )

    def holding_contacts(
        self,
        mu: float = 0.3,
        torsional_mu: float | None = None,
        line_samples: int = LINE_SAMPLES,
    ) -> Contacts:
        """Return the contacts the holding check presses.

        **Line**: each pad is a rigid plate on a uniform elastic layer (a Winkler
        foundation) pressing the line: the pressure along it follows the part's rigid
        motion, affine along the line and, summed over both pads, the same everywhere on
        it, whatever the part's tilt. The line is sampled at the midpoints of
        ``line_samples`` equal pieces (equal weights), each with soft-finger torsion
        ``torsional_mu`` (as :meth:`contacts`); 8 samples are within 1 % of the continuous
        line. Lumped at its two ends, a line would resist a moment about the jaw axis with
        its whole squeeze at the longest lever, twice as well as it can.

        **Flat** and **point**: :meth:`contacts`, the corners of each pad's contact polygon
        (a stiff pad on a flat face can tip onto any edge of it) and the points.

        Parameters
        ----------
        mu : float
        torsional_mu : float, optional
            Torsional coefficient of line and point contacts, mm (default as
            :meth:`contacts`).
        line_samples : int

        Returns
        -------
        Contacts
            With ``weight``: each line's samples share 1.
        """
        if torsional_mu is None:
            torsional_mu = soft_torsion(mu)
        if self.kind != "line":
            return self.contacts(mu, torsional_mu)
        t = (np.arange(line_samples) + 0.5) / line_samples
        points = np.vstack([p[0] + np.outer(t, p[-1] - p[0]) for p in self.patches])
        side = np.repeat([0, 1], line_samples)
        n = len(side)
        return Contacts(
            points=points,
            normals=self.normals[side],
            mu=np.full(n, float(mu)),
            torsional_mu=np.full(n, float(torsional_mu)),
            side=side,
            weight=np.full(n, 1.0 / line_samples),
        )


@dataclass(frozen=True, eq=False, slots=True)
class GraspSearch:
    """The grasp candidates of a part in a pose, and why the other pairs were dropped.

    Attributes
    ----------
    grasps : tuple of Grasp
    dropped : dict
        ``{reason: number of pairs}`` for every reason in :data:`DROP_REASONS`.
    pose : Pose
    surfaces : Surfaces
    n_regions : int
        Flat regions of the part.
    n_large : int
        Flat regions of at least ``min_contact_area``.
    n_curved : int
        Curved surfaces (cylinders, spheres, convex or not).
    settings : dict
        The parameters of the search.
    seconds : float
    extents : (3,) float
        The resting part's extents along x, y and z (its height), mm.
    """

    grasps: tuple
    dropped: dict
    pose: Pose
    surfaces: Surfaces
    n_regions: int
    n_large: int
    n_curved: int
    settings: dict
    seconds: float
    extents: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def size_reason(self) -> tuple | None:
        """Return ``(code, sentence)`` when a part without grasps is too thin or too small.

        Too thin: it stands lower above the table than the pads reach down plus the shortest
        contact. Too small: every extent below :data:`SMALL_PART_MM`. None otherwise (and
        whenever there are grasps).
        """
        if self.grasps:
            return None
        from .contact import PAD_EDGE_MARGIN

        height = float(self.extents[2])
        bottom = self.settings.get("min_pad_bottom") or 0.0
        reach = bottom + PAD_EDGE_MARGIN
        if height < reach + self.settings["min_contact_length"]:
            return (
                "too_thin",
                f"too thin to pick up: it stands {height:.3g} mm high on the table, and the "
                f"pads touch nothing lower than {reach:g} mm above it",
            )
        if float(np.max(self.extents)) < SMALL_PART_MM:
            size = " x ".join(f"{e:.3g}" for e in self.extents)
            return (
                "too_small",
                f"too small to grip: {size} mm as it rests, and no contact under the "
                f"{self.settings['pad_size'][0]:g} mm pads is large enough to hold it",
            )
        return None

    def __len__(self) -> int:
        return len(self.grasps)

    def why(self) -> str:
        """Explain in one sentence why there is no grasp (or how many there are)."""
        if self.grasps:
            return f"{len(self.grasps)} grasp candidates"
        area = self.settings["min_contact_area"]
        if self.n_large == 0 and self.n_curved == 0:
            return (
                f"no grasp: none of the {self.n_regions} flat regions reaches {area:g} mm^2 "
                "and no cylinder or sphere was found"
            )
        counts = [(n, r) for r, n in self.dropped.items() if n]
        if not counts:
            return "no grasp: no two surfaces of the part are opposite each other"
        if self.dropped.get("leaning_sides") and not any(
            n for r, n in self.dropped.items() if r in ("no_contact", "too_small_contact")
        ):
            return (
                "no grasp: its sides lean away from the pads everywhere above the table "
                "(a cone standing on its base), so a pad would touch it with its edge only; "
                f"of the opposite surface pairs, {_count_text(counts)}"
            )
        return f"no grasp: of the opposite surface pairs, {_count_text(counts)}"


def _count_text(counts) -> str:
    return ", ".join(f"{n} {r.replace('_', ' ')}" for n, r in sorted(counts, reverse=True))


def find_grasps(
    part: Part,
    pose: Pose,
    pad_size=PAD_SIZE,
    *,
    min_width: float = 0.0,
    max_width: float = math.inf,
    min_contact_area: float = MIN_CONTACT_AREA,
    min_contact_length: float = MIN_CONTACT_LENGTH,
    parallel_tol_deg: float = PARALLEL_TOL_DEG,
    horizontal_tol_deg: float = HORIZONTAL_TOL_DEG,
    min_pad_bottom: float | None = None,
    pad_depth: float = PAD_DEPTH,
    clearance: float = 0.0,
    surfaces: Surfaces | None = None,
    contact: str = "auto",
    contact_tolerance: float = 0.1,
    grip: str = "outside",
) -> GraspSearch:
    """Find the grasp candidates of a part resting in a pose.

    Parameters
    ----------
    part : Part
    pose : Pose
    pad_size : (2,) float
        Pad extent (u, z), mm.
    min_width, max_width : float
        Grasp widths accepted, mm (the gripper's span).
    min_contact_area : float
        Smallest contact polygon of a flat grasp on each side, mm^2.
    min_contact_length : float
        Shortest line contact, mm.
    parallel_tol_deg, horizontal_tol_deg : float
        Tolerances on anti-parallel and horizontal normals, degrees.
    min_pad_bottom : float, optional
        If given, the pad square stays above this height (e.g. the table clearance), mm.
    pad_depth : float
        Room the fingertip needs behind its pad, mm: material outside a contact plane
        within this distance, over the pad, blocks the pad there.
    clearance : float
        Gap the fingertip's sides and end keep to that material, mm: it blocks the pad
        within this distance of the pad square too (0: touching allowed).
    surfaces : Surfaces, optional
        The part's :func:`surface_regions`, to reuse them across poses.
    contact : {"auto", "always", "never"}
        When the depth-map contact search (:mod:`fingerplan.geometry.contact`) runs beside
        the fast path of flat regions and fitted primitives: only when that finds no grasp,
        always, or never.
    contact_tolerance : float
        A pad touches the part where the part's surface comes within this of its plane, mm
        (the depth-map search).
    grip : {"outside", "inside", "both"}
        Outside grips (pads pressing inwards), inside grips (pads pressing outwards against
        walls facing each other across empty space: flat wall pairs), or both.

    Returns
    -------
    GraspSearch

    Raises
    ------
    ValueError
        For an unknown ``contact`` or ``grip``, or a bad pad size.
    """
    start = time.perf_counter()
    surfaces = surface_regions(part) if surfaces is None else surfaces
    if len(surfaces.face_region) != len(part.mesh.faces):
        raise ValueError(
            f"surfaces has {len(surfaces.face_region)} faces, part {part.name} has "
            f"{len(part.mesh.faces)}: pass the surface_regions of this part"
        )
    pad = np.array(pad_size, float).reshape(2)
    if np.any(pad <= 0):
        raise ValueError(f"pad_size must be positive, got {pad_size!r}")
    if contact not in CONTACT_MODES:
        raise ValueError(f"contact must be one of {', '.join(CONTACT_MODES)}, got {contact!r}")
    if grip not in GRIPS:
        raise ValueError(f"grip must be one of {', '.join(GRIPS)}, got {grip!r}")
    if not (np.isfinite(contact_tolerance) and contact_tolerance >= 0):
        raise ValueError(f"contact_tolerance must be >= 0 mm, got {contact_tolerance!r}")
    ctx = _Context(part, pose, pad, (min_width, max_width), min_contact_area, min_pad_bottom)
    ctx.depth = float(pad_depth)
    ctx.clearance = max(0.0, float(clearance))
    dropped = Counter({reason: 0 for reason in DROP_REASONS})
    grasps = []
    outside = grip in ("outside", "both")
    inside = grip in ("inside", "both")
    _flat_grasps(
        ctx, surfaces, parallel_tol_deg, horizontal_tol_deg, grasps, dropped, outside, inside
    )
    if outside:
        for surface in surfaces.curved:
            outcome = _curved_grasp(ctx, surface, min_contact_length, horizontal_tol_deg)
            if isinstance(outcome, Grasp):
                grasps.append(outcome)
            else:
                dropped[outcome] += 1
    depth_ran = outside and (contact == "always" or (contact == "auto" and not grasps))
    if depth_ran:
        base = surfaces.n_regions + len(surfaces.curved)
        found = _depth_grasps(
            ctx,
            part,
            base,
            float(contact_tolerance),
            min_contact_length,
            dropped,
            horizontal_tol_deg,
        )
        grasps.extend(_new_only(found, grasps, ctx.tol))
    settings = {
        "pad_size": pad.tolist(),
        "min_width": float(min_width),
        "max_width": float(max_width),
        "min_contact_area": float(min_contact_area),
        "min_contact_length": float(min_contact_length),
        "parallel_tol_deg": float(parallel_tol_deg),
        "horizontal_tol_deg": float(horizontal_tol_deg),
        "min_pad_bottom": None if min_pad_bottom is None else float(min_pad_bottom),
        "pad_depth": float(pad_depth),
        "contact": contact,
        "contact_tolerance": float(contact_tolerance),
        "grip": grip,
        "depth_search": bool(depth_ran),
        "clearance": max(0.0, float(clearance)),
    }
    return GraspSearch(
        grasps=tuple(grasps),
        dropped=dict(dropped),
        pose=pose,
        surfaces=surfaces,
        n_regions=surfaces.n_regions,
        n_large=int((surfaces.areas >= min_contact_area).sum()),
        n_curved=len(surfaces.curved),
        settings=settings,
        seconds=time.perf_counter() - start,
        extents=np.ptp(ctx.vertices, axis=0),
    )


class _Context:
    """The part in the resting frame, shared by the pair evaluations of one search."""

    def __init__(self, part, pose, pad, widths, min_area, min_pad_bottom):
        mesh = part.mesh
        self.vertices = pose.to_rest(mesh.vertices)
        self.faces = mesh.faces
        self.triangles = self.vertices[self.faces]
        self.face_normals = mesh.face_normals @ pose.rotation.T
        self.com = pose.to_rest(part.center_of_mass[None])[0]
        self.tol = length_tolerance(mesh)
        self.pad = pad
        self.min_width, self.max_width = widths
        self.min_area = min_area
        self.depth = PAD_DEPTH
        self.clearance = 0.0
        self._polygons = {}
        self._by_axis = _ByteCache(AXIS_CACHE_BYTES)
        self.z_hi = self.triangles[..., 2].max(axis=1)
        self.z_lo = self.triangles[..., 2].min(axis=1)
        self.min_center_z = None if min_pad_bottom is None else min_pad_bottom + pad[1] / 2
        self.rotation = pose.rotation
        self.translation = pose.part_to_rest[:3, 3]
        self._edges = mesh.edges_unique

    @property
    def edges(self) -> np.ndarray:
        """Unique edges (e, 2) of the mesh."""
        return np.asarray(self._edges)

    @property
    def grow(self) -> float:
        """How much the pad square grows for the obstruction test, mm.

        The clearance and the length tolerance on top (so that the collision checks,
        which keep exactly the clearance, never decide on rounding), or ``-tol`` without
        a clearance (touching allowed).
        """
        return self.clearance + self.tol if self.clearance > 0 else -self.tol

    def width_reason(self, width: float) -> str | None:
        if width < self.min_width - self.tol:
            return "too_narrow"
        if width > self.max_width + self.tol:
            return "too_wide"
        return None

    def region_polygon(self, surfaces, region: int, axis: np.ndarray):
        """Region ``region`` projected along ``axis`` into the pad plane (cached)."""
        key = (region, *np.round(axis, 12))
        if key not in self._polygons:
            triangles = self.triangles[surfaces.region_faces(region)]
            self._polygons[key] = _union_triangles(self.uz(triangles, axis), self.tol)
        return self._polygons[key]

    def uz(self, points: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """Pad-plane coordinates (..., 2) of points (..., 3) for a grasp axis."""
        u = points[..., 1] * axis[0] - points[..., 0] * axis[1]
        return np.stack([u, points[..., 2]], axis=-1)

    def obstruction(self, axis, t_max, t_min, window):
        """Material just outside either contact plane, projected into the pad plane.

        Faces reaching into the slab ``(t_max, t_max + depth)`` along ``axis`` (side 0) or
        ``(t_min - depth, t_min)`` (side 1) whose projection meets ``window`` (a box).
        """
        t_hi, t_lo, u_hi, u_lo = self._face_extents(axis)
        u0, z0, u1, z1 = window.bounds
        beyond = (u_hi >= u0) & (u_lo <= u1) & (self.z_hi >= z0) & (self.z_lo <= z1)
        beyond &= ((t_hi > t_max + self.tol) & (t_lo < t_max + self.depth)) | (
            (t_lo < t_min - self.tol) & (t_hi > t_min - self.depth)
        )
        if not beyond.any():
            return None
        return self._obstacle(axis, beyond)

    def gap_obstruction(self, axis, t_low, t_high, window):
        """Material in the gap ``(t_low, t_high)`` along ``axis``, projected into the pad plane.

        For an inside grip: faces reaching into the gap between the two walls whose
        projection meets ``window``.
        """
        t_hi, t_lo, u_hi, u_lo = self._face_extents(axis)
        u0, z0, u1, z1 = window.bounds
        near = (u_hi >= u0) & (u_lo <= u1) & (self.z_hi >= z0) & (self.z_lo <= z1)
        near &= (t_hi > t_low + self.tol) & (t_lo < t_high - self.tol)
        if not near.any():
            return None
        return self._obstacle(axis, near)

    def _face_extents(self, axis):
        """Per face (F,): largest and smallest t along ``axis`` and u across it (cached)."""
        key = ("extents", *np.round(axis, 12))
        found = self._by_axis.get(key)
        if found is None:
            t = (self.vertices @ axis)[self.faces]
            u = (self.vertices[:, 1] * axis[0] - self.vertices[:, 0] * axis[1])[self.faces]
            found = (_corner_max(t), _corner_min(t), _corner_max(u), _corner_min(u))
            self._by_axis.put(key, found, sum(a.nbytes for a in found))
        return found

    def _obstacle(self, axis, faces: np.ndarray):
        """Return the obstacle of faces ``faces`` (F,) bool projected along ``axis``, or None.

        The faces' triangles in face order, less those of no more than ``tol**2`` area
        (:meth:`_Obstacle.large`); each face's is worked out once per axis (cached).
        """
        key = ("obstacle", *np.round(axis, 12))
        known = self._by_axis.get(key)
        n = len(self.faces)
        if known is None:
            known = {
                "done": np.zeros(n, bool),
                "kept": np.zeros(n, bool),
                "uz": np.zeros((n, 3, 2)),
                "lo": np.zeros((n, 2)),
                "hi": np.zeros((n, 2)),
                "inward": np.zeros((n, 3, 2)),
                "offset": np.zeros((n, 3)),
            }
            self._by_axis.put(key, known, sum(a.nbytes for a in known.values()))
        new = np.flatnonzero(faces & ~known["done"])
        if len(new):
            known["done"][new] = True
            uz = self.uz(self.triangles[new], axis)
            kept = _Obstacle.large(uz, self.tol)
            if kept.any():
                fresh = _Obstacle(uz[kept])
                rows = new[kept]
                known["kept"][rows] = True
                for name in ("uz", "lo", "hi", "inward", "offset"):
                    known[name][rows] = getattr(fresh, name)
        chosen = np.flatnonzero(faces & known["kept"])
        if len(chosen) == 0:
            return None
        return _Obstacle.from_arrays(**{name: known[name][chosen] for name in _Obstacle.FIELDS})


def _corner_max(values: np.ndarray) -> np.ndarray:
    """``values.max(axis=1)`` of per-triangle values (k, 3, ...), elementwise (faster)."""
    return np.maximum(np.maximum(values[:, 0], values[:, 1]), values[:, 2])


def _corner_min(values: np.ndarray) -> np.ndarray:
    """``values.min(axis=1)`` of per-triangle values (k, 3, ...), elementwise (faster)."""
    return np.minimum(np.minimum(values[:, 0], values[:, 1]), values[:, 2])


class _ByteCache:
    """Entries by key, the oldest dropped once they hold more than ``budget`` bytes.

    The newest entry stays even when it alone is larger.
    """

    def __init__(self, budget: int):
        self.budget = int(budget)
        self._entries = {}
        self._sizes = {}

    def get(self, key):
        return self._entries.get(key)

    def put(self, key, value, nbytes: int) -> None:
        self._entries.pop(key, None)
        self._sizes.pop(key, None)
        while self._entries and sum(self._sizes.values()) + nbytes > self.budget:
            oldest = next(iter(self._entries))
            del self._entries[oldest], self._sizes[oldest]
        self._entries[key] = value
        self._sizes[key] = int(nbytes)


class _Obstacle:
    """Projected triangles (k, 3, 2) of material a pad must not overlap."""

    def __init__(self, uz: np.ndarray):
        e1, e2 = uz[:, 1] - uz[:, 0], uz[:, 2] - uz[:, 0]
        clockwise = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
        uz = uz.copy()
        uz[clockwise] = uz[clockwise][:, ::-1]
        self.uz = uz
        self.lo, self.hi = _corner_min(uz), _corner_max(uz)
        edges = uz[:, [1, 2, 0]] - uz
        inward = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
        inward /= np.maximum(np.linalg.norm(inward, axis=-1, keepdims=True), TOLERANCES.tiny)
        self.inward = inward  # (k, 3, 2) unit edge normals pointing into the triangle
        self.offset = np.einsum("kjd,kjd->kj", inward, uz)  # inside: inward . p >= offset

    FIELDS = ("uz", "lo", "hi", "inward", "offset")

    @classmethod
    def from_arrays(cls, **arrays) -> _Obstacle:
        """Return the obstacle of the given :attr:`FIELDS` arrays (as ``__init__`` sets them)."""
        obstacle = object.__new__(cls)
        for name in cls.FIELDS:
            setattr(obstacle, name, arrays[name])
        return obstacle

    def subset(self, index) -> _Obstacle:
        """Return the obstacle of triangles ``index`` (s,) only."""
        return _Obstacle.from_arrays(**{name: getattr(self, name)[index] for name in self.FIELDS})

    @staticmethod
    def large(uz: np.ndarray, tol: float) -> np.ndarray:
        """Whether each triangle (k, 3, 2) is more than ``tol**2`` in area (k,) bool."""
        e1, e2 = uz[:, 1] - uz[:, 0], uz[:, 2] - uz[:, 0]
        area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        return area > tol * tol

    def hits(self, boxes) -> np.ndarray:
        """Whether each open box (m, 4) ``(u0, z0, u1, z1)`` overlaps a triangle (m,) bool.

        Separating-axis test: a box and a triangle are apart when their projections on the
        u axis, the z axis or one of the triangle's edge normals do not overlap.
        """
        boxes = np.atleast_2d(np.asarray(boxes, float))
        hit = np.zeros(len(boxes), bool)
        step = max(1, 4_000_000 // len(self.uz))
        for start in range(0, len(boxes), step):
            chunk = boxes[start : start + step]
            near = (
                (self.hi[None, :, 0] > chunk[:, None, 0])
                & (self.lo[None, :, 0] < chunk[:, None, 2])
                & (self.hi[None, :, 1] > chunk[:, None, 1])
                & (self.lo[None, :, 1] < chunk[:, None, 3])
            )
            b, t = np.nonzero(near)
            if len(b) == 0:
                continue
            # the box's corner furthest along each inward normal: if even that one is
            # outside an edge, the edge separates them
            normals = self.inward[t]  # (p, 3, 2)
            u = np.where(normals[..., 0] > 0, chunk[b, 2][:, None], chunk[b, 0][:, None])
            z = np.where(normals[..., 1] > 0, chunk[b, 3][:, None], chunk[b, 1][:, None])
            reach = normals[..., 0] * u + normals[..., 1] * z
            touching = (reach > self.offset[t]).all(axis=1)
            hit[start + np.unique(b[touching])] = True
        return hit

    def raster(self, origin, cell: float, shape, margin: float) -> np.ndarray:
        """Cells (shape) whose centre lies within ``margin`` of a triangle (mitred).

        Cell ``(i, j)`` has its centre at ``origin + (i + 0.5, j + 0.5) * cell``.
        """
        mask = np.zeros(shape, bool)
        start = np.ceil((self.lo - margin - origin) / cell - 0.5).astype(np.int64)
        stop = np.floor((self.hi + margin - origin) / cell - 0.5).astype(np.int64)
        start = np.maximum(start, 0)
        stop = np.minimum(stop, np.array(shape) - 1)
        extent = np.maximum(stop - start + 1, 0)
        sizes = extent[:, 0] * extent[:, 1]
        pieces = max(1, int(sizes.sum() // 2_000_000))
        for chunk in np.array_split(np.arange(len(self.uz)), pieces):
            which = np.repeat(chunk, sizes[chunk])
            if len(which) == 0:
                continue
            first = np.repeat(np.cumsum(sizes[chunk]) - sizes[chunk], sizes[chunk])
            offsets = np.arange(len(which)) - first
            rows = extent[which, 1]
            i = start[which, 0] + offsets // rows
            j = start[which, 1] + offsets % rows
            pu = origin[0] + (i + 0.5) * cell
            pz = origin[1] + (j + 0.5) * cell
            normals = self.inward[which]
            signed = normals[..., 0] * pu[:, None] + normals[..., 1] * pz[:, None]
            inside = (signed >= self.offset[which] - margin).all(axis=1)
            mask[i[inside], j[inside]] = True
        return mask


def _union_triangles(uz: np.ndarray, tol: float):
    """Union of 2-D triangles (k, 3, 2) as a shapely geometry, or None when it is empty."""
    if len(uz) == 0:
        return None
    e1, e2 = uz[:, 1] - uz[:, 0], uz[:, 2] - uz[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    uz = uz[area > tol * tol]
    if len(uz) == 0:
        return None
    polygons = shapely.polygons(uz)
    try:
        union = shapely.coverage_union_all(polygons)
        if not union.is_valid:
            raise ValueError
    except Exception:  # overlapping or degenerate input: fall back to a general union
        try:
            # Exact first: snapping to a grid anchored at the frame's origin would make the
            # result depend on where the part lies (a rigid motion could move it by tol).
            union = shapely.union_all(polygons)
            if not union.is_valid:
                union = union.buffer(0)
        except shapely.errors.GEOSException:
            union = shapely.union_all(polygons, grid_size=tol)
    return None if union.is_empty else union


# -- flat grasps --------------------------------------------------------------------------


def _canonical(axis: np.ndarray) -> bool:
    """Whether ``axis`` points to +x (or +y when along y): the sign grasp axes are given."""
    if abs(axis[0]) > TOLERANCES.direction:
        return axis[0] > 0
    return axis[1] > 0


def _flat_grasps(
    ctx, surfaces, parallel_tol_deg, horizontal_tol_deg, grasps, dropped, outside=True, inside=False
):
    normals = surfaces.normals @ ctx.rotation.T
    large = np.flatnonzero(surfaces.areas >= ctx.min_area)
    if len(large) < 2:
        return
    chord = 2 * np.sin(np.radians(parallel_tol_deg) / 2)
    tree = cKDTree(normals[large])
    pairs = tree.query_ball_point(-normals[large], chord)
    i_idx = np.repeat(np.arange(len(large)), [len(p) for p in pairs])
    j_idx = np.concatenate([np.asarray(p, dtype=np.int64) for p in pairs])
    keep = i_idx < j_idx
    first, second = large[i_idx[keep]], large[j_idx[keep]]
    horizontal = np.abs(normals[:, 2]) <= np.sin(np.radians(horizontal_tol_deg))
    level = horizontal[first] & horizontal[second]
    dropped["not_horizontal"] += int((~level).sum())
    first, second = first[level], second[level]
    # axis from the +axis region's normal to the other's, canonical sign (vectorised)
    axes = normals[first] - normals[second]
    axes[:, 2] = 0.0
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    zero = TOLERANCES.direction
    flip = (axes[:, 0] < -zero) | ((np.abs(axes[:, 0]) <= zero) & (axes[:, 1] < 0))
    axes[flip] *= -1.0
    first, second = np.where(flip, second, first), np.where(flip, first, second)
    centroids = surfaces.centroids @ ctx.rotation.T + ctx.translation
    width = np.einsum("ij,ij->i", centroids[first] - centroids[second], axes)
    internal = width <= ctx.tol
    # an inside pair faces each other across a gap: the region facing -axis lies at +axis
    facing = width < -ctx.tol
    if not inside:
        dropped["internal"] += int(internal.sum())
    else:
        dropped["internal"] += int((internal & ~facing).sum())
    if not outside:
        dropped["external"] += int((~internal).sum())
    gap = np.abs(width)
    live = (~internal if outside else np.zeros(len(width), bool)) | (facing if inside else False)
    narrow = live & (gap < ctx.min_width - ctx.tol)
    wide = live & (gap > ctx.max_width + ctx.tol)
    dropped["too_narrow"] += int(narrow.sum())
    dropped["too_wide"] += int(wide.sum())
    go = live & ~(narrow | wide)
    is_inside = facing[go]
    first, second, axes = first[go], second[go], axes[go]
    # the +axis side first: for an inside pair that is the region facing -axis
    first, second = np.where(is_inside, second, first), np.where(is_inside, first, second)
    apart = _bounds_apart(ctx, surfaces, first, second, axes)
    dropped["no_overlap"] += int(apart.sum())
    first, second, axes, is_inside = (
        first[~apart],
        second[~apart],
        axes[~apart],
        is_inside[~apart],
    )
    # pairs of one axis one after the other, so that its cached face data serve them all;
    # the outcomes kept in pair order
    keys = [tuple(np.round(axis, 12)) for axis in axes]
    outcomes = [None] * len(keys)
    for k in sorted(range(len(keys)), key=keys.__getitem__):
        outcomes[k] = _flat_pair(
            ctx, surfaces, normals, int(first[k]), int(second[k]), axes[k], bool(is_inside[k])
        )
    for outcome in outcomes:
        if isinstance(outcome, Grasp):
            grasps.append(outcome)
        else:
            dropped[outcome] += 1


def _bounds_apart(ctx, surfaces, first, second, axes) -> np.ndarray:
    """Whether each pair's regions surely miss each other in the pad plane (p,) bool.

    Each region's vertices are bounded by intervals along its own horizontal in-plane
    direction and its horizontal normal; interval arithmetic turns these into a (slightly
    generous) u-range for any pair axis, and z-ranges are exact.
    """
    apart = np.zeros(len(first), bool)
    if len(first) == 0:
        return apart
    order, starts = surfaces._order, surfaces._starts
    lengths = np.diff(starts)
    nonempty = np.flatnonzero(lengths > 0)
    face_region = np.repeat(np.arange(surfaces.n_regions), lengths)
    corners = ctx.triangles[order]  # faces grouped by region, (f, 3, 3)
    centroids = surfaces.centroids @ ctx.rotation.T + ctx.translation
    normals = surfaces.normals @ ctx.rotation.T
    across = normals.copy()
    across[:, 2] = 0.0
    across /= np.maximum(np.linalg.norm(across, axis=1), TOLERANCES.tiny)[:, None]
    along = np.stack([-across[:, 1], across[:, 0], np.zeros(len(across))], axis=1)
    offset = corners - centroids[face_region][:, None, :]
    bounds = {}
    for name, values in (
        ("z", corners[..., 2]),
        ("a", np.einsum("fkd,fd->fk", offset, along[face_region])),
        ("b", np.einsum("fkd,fd->fk", offset, across[face_region])),
    ):
        lo = np.zeros(surfaces.n_regions)
        hi = np.zeros(surfaces.n_regions)
        lo[nonempty] = np.minimum.reduceat(values.min(axis=1), starts[:-1][nonempty])
        hi[nonempty] = np.maximum.reduceat(values.max(axis=1), starts[:-1][nonempty])
        bounds[name] = (lo, hi)
    z_lo, z_hi = bounds["z"]
    apart |= np.minimum(z_hi[first], z_hi[second]) - np.maximum(z_lo[first], z_lo[second]) <= 0
    u_dir = np.stack([-axes[:, 1], axes[:, 0], np.zeros(len(axes))], axis=1)

    def u_range(regions):
        center = np.einsum("pd,pd->p", centroids[regions], u_dir)
        lo, hi = center.copy(), center.copy()
        for name, directions in (("a", along), ("b", across)):
            k = np.einsum("pd,pd->p", directions[regions], u_dir)
            ends = np.stack([k * bounds[name][0][regions], k * bounds[name][1][regions]])
            lo += ends.min(axis=0)
            hi += ends.max(axis=0)
        return lo, hi

    lo0, hi0 = u_range(first)
    lo1, hi1 = u_range(second)
    apart |= np.minimum(hi0, hi1) - np.maximum(lo0, lo1) <= 0
    return apart


def _flat_pair(ctx, surfaces, normals, r0, r1, axis, inside=False):
    tri0 = ctx.triangles[surfaces.region_faces(r0)]
    tri1 = ctx.triangles[surfaces.region_faces(r1)]
    t0, t1 = tri0 @ axis, tri1 @ axis
    uz0, uz1 = ctx.uz(tri0, axis).reshape(-1, 2), ctx.uz(tri1, axis).reshape(-1, 2)
    lo, hi = (
        np.maximum(uz0.min(axis=0), uz1.min(axis=0)),
        np.minimum(uz0.max(axis=0), uz1.max(axis=0)),
    )
    if np.any(hi - lo <= ctx.tol):
        return "no_overlap"
    if np.prod(hi - lo) < ctx.min_area:
        return "too_small_contact"
    poly0 = ctx.region_polygon(surfaces, r0, axis)
    poly1 = ctx.region_polygon(surfaces, r1, axis)
    if poly0 is None or poly1 is None:
        return "too_small_contact"
    overlap = poly0.intersection(poly1)
    if overlap.is_empty or overlap.area <= 0:
        return "no_overlap"
    if overlap.area < ctx.min_area:
        return "too_small_contact"
    half = ctx.pad / 2 + ctx.clearance
    u0, z0, u1, z1 = overlap.bounds
    window = box(u0 - half[0], z0 - half[1], u1 + half[0], z1 + half[1])
    if inside:
        # the fingertips sit in the gap between the walls: material there blocks them
        blocked = ctx.gap_obstruction(axis, t1.max(), t0.min(), window)
    else:
        blocked = ctx.obstruction(axis, t0.max(), t1.min(), window)
    target = _nearest_point(overlap, ctx.uz(ctx.com, axis))
    center = _best_center(
        overlap, blocked, ctx.pad, target, ctx.min_center_z, ctx.tol, ctx.clearance
    )
    if center is None:
        return "pad_obstructed"
    planes = np.array(
        [[*normals[r], surfaces.offsets[r] + normals[r] @ ctx.translation] for r in (r0, r1)]
    )
    return _make_flat(ctx, axis, center, (poly0, poly1), planes, (r0, r1), inside)


def _make_flat(ctx, axis, center, regions, planes, ids, inside=False):
    """Build a flat grasp with the pad at ``center``; a reason string if it does not hold."""
    min_area = ctx.min_area
    square = box(*(center - ctx.pad / 2), *(center + ctx.pad / 2))
    patches, areas = [], []
    for side in range(2):
        contact = regions[side].intersection(square)
        area = float(contact.area) if not contact.is_empty else 0.0
        if area < min_area:
            return "too_small_contact"
        corners = _corners(contact, ctx.pad)
        patches.append(_lift(corners, planes[side], axis))
        areas.append(area)
    points = np.vstack([_lift(center[None], planes[side], axis) for side in range(2)])
    width = float((points[0] - points[1]) @ axis)
    reason = ctx.width_reason(width)
    if reason:
        return reason
    return Grasp(
        points=points,
        normals=-planes[:, :3],
        axis=axis,
        width=width,
        height=float(center[1]),
        kind="flat",
        patches=tuple(patches),
        regions=tuple(regions),
        surface_ids=np.array(ids),
        planes=planes,
        pad_center=center,
        pad_size=ctx.pad,
        contact_area=np.array(areas),
        inside=inside,
    )


def _corners(contact, pad) -> np.ndarray:
    """Corners (k, 2) of the convex hull of a contact, dropping those that barely bend it.

    Douglas-Peucker keeps a subset of the hull's corners, so the simplified hull lies inside
    the true one: the contact model stays on the safe side.
    """
    hull = contact.convex_hull
    if hull.geom_type != "Polygon":
        return np.asarray(hull.coords)
    simple = hull.simplify(CORNER_TOLERANCE * float(np.min(pad)), preserve_topology=True)
    return np.asarray(simple.exterior.coords)[:-1]


def _lift(uz: np.ndarray, plane: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Points (k, 3) on ``plane`` (n, d) whose pad-plane coordinates are ``uz`` (k, 2)."""
    normal, offset = plane[:3], plane[3]
    u_axis = np.cross(EZ, axis)
    base = np.outer(uz[:, 0], u_axis) + np.outer(uz[:, 1], EZ)
    t = (offset - base @ normal) / (normal @ axis)
    return base + np.outer(t, axis)


def _nearest_point(geometry, point) -> np.ndarray:
    target = Point(*point)
    if geometry.covers(target):
        return np.asarray(point, float)
    nearest = nearest_points(geometry, target)[0]
    return np.array([nearest.x, nearest.y])


def _best_center(overlap, blocked, pad, target, min_center_z, tol, clearance=0.0):
    """Pad centre (2,) covering the most of ``overlap`` without touching ``blocked``.

    With ``clearance``, the pad also keeps that far from ``blocked``. Returns None when
    every position is blocked.
    """
    slack = TIE_FRACTION * pad.prod()
    # first the ideal: the target itself, when the pad there is covered or covers it all
    square = box(*(target - pad / 2 + tol), *(target + pad / 2 - tol))
    # heights compare within ``tol``: the raster's cell centres carry the rounding of the
    # part's coordinates, and a lost cell row costs a millimetre of contact
    grow = clearance + tol if clearance > 0 else -tol
    clear = box(*(target - pad / 2 - grow), *(target + pad / 2 + grow))
    target_ok = (min_center_z is None or target[1] >= min_center_z - tol) and (
        blocked is None or not blocked.hits(clear.bounds)[0]
    )
    target_area = overlap.intersection(square).area if target_ok else 0.0
    if target_ok and target_area >= min(overlap.area, float(pad.prod())) - slack:
        return np.asarray(target, float)
    cell = float(pad.min()) / RASTER_CELLS_PER_PAD
    u0, z0, u1, z1 = overlap.bounds
    # cells reach a pad beyond the overlap, so window centres cover every pad position
    # that touches it (centres up to half a pad outside)
    span = np.array([u1 - u0, z1 - z0]) + 2 * pad
    cell = max(cell, float(np.sqrt(span.prod() / MAX_RASTER_CELLS)))
    window = np.maximum(np.round(pad / cell).astype(int), 1)
    counts = np.ceil(span / cell).astype(int) + 1
    origin = np.array([u0, z0]) - pad
    cu = origin[0] + (np.arange(counts[0]) + 0.5) * cell
    cz = origin[1] + (np.arange(counts[1]) + 0.5) * cell
    grid_u, grid_z = np.meshgrid(cu, cz, indexing="ij")
    shapely.prepare(overlap)
    inside = shapely.contains_xy(overlap, grid_u, grid_z).astype(np.int64)
    covered = _window_sums(inside, window) * cell * cell
    # centre of the window whose lower-left cell is (i, j)
    centers_u = origin[0] + (np.arange(covered.shape[0]) + window[0] / 2) * cell
    centers_z = origin[1] + (np.arange(covered.shape[1]) + window[1] / 2) * cell
    cu_grid, cz_grid = np.meshgrid(centers_u, centers_z, indexing="ij")
    ok = covered > 0
    if min_center_z is not None:
        ok &= cz_grid >= min_center_z - tol
    if blocked is not None:
        margin = 0.75 * cell + (clearance + tol if clearance > 0 else 0.0)
        ok = _clear_windows(blocked, origin, cell, grid_u.shape, margin, window, ok)
    if not ok.any():
        return None
    best = covered[ok].max()
    # the raster is coarse: take the exact target itself when it is as good
    if target_ok and target_area >= min(best, overlap.area) - slack:
        return np.asarray(target, float)
    tied = ok & (covered >= best - slack - TOLERANCES.area)
    distance = (cu_grid - target[0]) ** 2 + (cz_grid - target[1]) ** 2
    distance = np.where(tied, distance, np.inf)
    i, j = np.unravel_index(np.argmin(distance), distance.shape)
    return np.array([cu_grid[i, j], cz_grid[i, j]])


def _clear_windows(blocked, origin, cell, shape, margin, window, ok) -> np.ndarray:
    """Return the windows of ``ok`` that no cell of ``blocked``'s raster falls in.

    Exactly ``ok & (_window_sums(blocked.raster(origin, cell, shape, margin), window) ==
    0)``, found in stages so that an obstructed pad costs less than the whole raster: the
    triangles of the largest area first, then of the others only those whose cells (their
    bounding box) reach a window still clear, since cells in no such window change nothing.

    Parameters
    ----------
    blocked : _Obstacle
    origin : (2,) float
        Lower-left corner of the cell grid, mm.
    cell : float
        Cell size, mm.
    shape : (2,) int
        Cells of the grid.
    margin : float
        As :meth:`_Obstacle.raster`, mm.
    window : (2,) int
        Cells of a pad window.
    ok : (a, b) bool
        Candidate windows by lower-left cell, as :func:`_window_sums` indexes them.

    Returns
    -------
    (a, b) bool
    """
    ok = ok.copy()
    wu, wz = min(window[0], shape[0]), min(window[1], shape[1])
    e1, e2 = blocked.uz[:, 1] - blocked.uz[:, 0], blocked.uz[:, 2] - blocked.uz[:, 0]
    order = np.argsort(-(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]), kind="stable")
    bounds = [0, *(b for b in CLEAR_STAGES if b < len(order)), len(order)]
    stages = [order[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    for k, stage in enumerate(stages):
        if not ok.any():
            break
        if k > 0:
            stage = stage[_reach_clear(blocked, stage, origin, cell, shape, margin, (wu, wz), ok)]
        if len(stage) == 0:
            continue
        hit = blocked.subset(stage).raster(origin, cell, shape, margin)
        ok &= _window_sums(hit.astype(np.int64), window) == 0
    return ok


def _reach_clear(blocked, stage, origin, cell, shape, margin, window, ok) -> np.ndarray:
    """Whether each triangle ``stage`` (s,) of ``blocked`` has a cell in a window of ``ok``.

    A triangle's cells lie in the box of cells :meth:`_Obstacle.raster` tests it over; a
    window (lower-left cell ``(a, b)``, ``window`` cells) meets the box when ``a`` lies in
    ``[start - wu + 1, stop]`` and ``b`` likewise, counted on a summed table of ``ok``.
    """
    lo, hi = blocked.lo[stage], blocked.hi[stage]
    start = np.ceil((lo - margin - origin) / cell - 0.5).astype(np.int64)
    stop = np.floor((hi + margin - origin) / cell - 0.5).astype(np.int64)
    start = np.maximum(start, 0)
    stop = np.minimum(stop, np.array(shape) - 1)
    table = np.zeros((ok.shape[0] + 1, ok.shape[1] + 1), dtype=np.int64)
    table[1:, 1:] = ok.cumsum(0).cumsum(1)
    a0 = np.clip(start[:, 0] - window[0] + 1, 0, ok.shape[0])
    b0 = np.clip(start[:, 1] - window[1] + 1, 0, ok.shape[1])
    a1 = np.clip(stop[:, 0] + 1, 0, ok.shape[0])
    b1 = np.clip(stop[:, 1] + 1, 0, ok.shape[1])
    count = table[a1, b1] - table[a0, b1] - table[a1, b0] + table[a0, b0]
    return (stop >= start).all(axis=1) & (a1 > a0) & (b1 > b0) & (count > 0)


def _window_sums(mask: np.ndarray, window) -> np.ndarray:
    """Sum ``mask`` (m, n) over every ``window`` (wu, wz) block, indexed by lower-left cell."""
    table = np.zeros((mask.shape[0] + 1, mask.shape[1] + 1), dtype=np.int64)
    table[1:, 1:] = mask.cumsum(0).cumsum(1)
    wu, wz = min(window[0], mask.shape[0]), min(window[1], mask.shape[1])
    return table[wu:, wz:] - table[:-wu, wz:] - table[wu:, :-wz] + table[:-wu, :-wz]


# -- curved grasps ------------------------------------------------------------------------


def _curved_grasp(ctx, surface, min_length, horizontal_tol_deg):
    if not surface.convex:
        return "internal"
    center = ctx.rotation @ surface.center + ctx.translation
    normals = ctx.face_normals[surface.faces]
    spread = np.cos(np.radians(surface.step_deg + 0.5))
    if surface.kind == "cylinder":
        d = ctx.rotation @ surface.axis
        if abs(d[2]) >= np.cos(np.radians(horizontal_tol_deg)):
            directions = _directions()
        else:
            a = np.cross(d, EZ)
            a /= np.linalg.norm(a)
            directions = [a if _canonical(a) else -a]
    else:
        d = None
        directions = _directions()
    reason = "no_opposite_side"
    for a in directions:
        side0 = normals @ a >= spread
        side1 = normals @ -a >= spread
        if not (side0.any() and side1.any()):
            continue
        if surface.kind == "cylinder":
            outcome = _line_grasp(ctx, surface, center, d, a, side0, side1, min_length)
        else:
            outcome = _point_grasp(ctx, surface, center, a)
        if isinstance(outcome, Grasp):
            return outcome
        reason = outcome
        if reason in ("too_wide", "too_narrow", "too_small_contact", "no_overlap"):
            return reason
    return reason


def _directions():
    angles = np.radians(DIRECTIONS_DEG)
    return [np.array([np.cos(t), np.sin(t), 0.0]) for t in angles]


def _tangent_planes(center, a, radius):
    return np.array([[*a, center @ a + radius], [*(-a), -(center @ a) + radius]])


def _line_grasp(ctx, surface, center, d, a, side0, side1, min_length):
    r = surface.radius
    width = 2 * r
    reason = ctx.width_reason(width)
    if reason:
        return reason
    faces = surface.faces
    ranges = []
    for side in (side0, side1):
        s = (ctx.triangles[faces[side]].reshape(-1, 3) - center) @ d
        ranges.append((s.min(), s.max()))
    s_lo, s_hi = max(ranges[0][0], ranges[1][0]), min(ranges[0][1], ranges[1][1])
    if s_hi - s_lo < min_length:
        return "no_overlap" if s_hi <= s_lo else "too_small_contact"
    e = ctx.uz(d, a)
    with np.errstate(divide="ignore"):
        reach = float(np.min(np.where(np.abs(e) > TOLERANCES.divisor, ctx.pad / np.abs(e), np.inf)))
    planes = _tangent_planes(center, a, r)
    blocked = ctx.obstruction(a, planes[0, 3], -planes[1, 3], _line_window(ctx, center, d, a))
    # candidate pad centres along the line, 1/8 pad apart, ordered by distance to the CoM
    s_com = float((ctx.com - center) @ d)
    # the pad centre may sit past an end of the line as long as the pad still covers some
    first, last = s_lo - reach / 2 + min_length, s_hi + reach / 2 - min_length
    step = max(float(ctx.pad.min()) / LINE_STEPS_PER_PAD, (last - first) / 1024)
    samples = np.arange(first, last + step, step)
    special = [s_com, s_lo + reach / 2, s_hi - reach / 2, (s_lo + s_hi) / 2]
    samples = np.unique(np.clip(np.concatenate([samples, special]), first, last))
    lo = np.maximum(samples - reach / 2, s_lo)
    hi = np.minimum(samples + reach / 2, s_hi)
    length = hi - lo
    good = length >= min_length
    if blocked is not None and good.any():
        axis_uz = ctx.uz(center + np.outer(samples, d), a)
        squares = np.hstack([axis_uz - ctx.pad / 2 - ctx.grow, axis_uz + ctx.pad / 2 + ctx.grow])
        good &= ~blocked.hits(squares)
    if not good.any():
        return "pad_obstructed" if (length >= min_length).any() else "too_small_contact"
    best = length[good].max()
    pick = np.flatnonzero(good & (length >= best - TOLERANCES.length))
    k = pick[np.argmin(np.abs(samples[pick] - s_com))]
    axis_point = center + samples[k] * d
    ends = center + np.outer([lo[k], hi[k]], d)
    full = center + np.outer([s_lo, s_hi], d)
    line = LineString(ctx.uz(full, a))
    return Grasp(
        points=np.stack([axis_point + r * a, axis_point - r * a]),
        normals=np.stack([-a, a]),
        axis=a,
        width=width,
        height=float(axis_point[2]),
        kind="line",
        patches=(ends + r * a, ends - r * a),
        regions=(line, line),
        surface_ids=np.array([surface.id, surface.id]),
        planes=planes,
        pad_center=ctx.uz(axis_point, a),
        pad_size=ctx.pad,
        contact_length=np.full(2, float(hi[k] - lo[k])),
    )


def _line_window(ctx, center, d, a):
    extent = float(np.abs(ctx.vertices - center).max())
    ends = ctx.uz(center + np.outer([-extent, extent], d), a)
    lo, hi = ends.min(axis=0) - ctx.pad - ctx.clearance, ends.max(axis=0) + ctx.pad + ctx.clearance
    return box(*lo, *hi)


def _point_grasp(ctx, surface, center, a):
    r = surface.radius
    reason = ctx.width_reason(2 * r)
    if reason:
        return reason
    planes = _tangent_planes(center, a, r)
    uz = ctx.uz(center, a)
    # The pad may sit higher than the point it touches (to clear the table), as long as
    # the point stays on the pad.
    pad_uz = uz.copy()
    if ctx.min_center_z is not None and pad_uz[1] < ctx.min_center_z:
        pad_uz[1] = ctx.min_center_z
    square = box(*(pad_uz - ctx.pad / 2 + ctx.tol), *(pad_uz + ctx.pad / 2 - ctx.tol))
    if not square.covers(Point(*uz)):
        return "pad_obstructed"
    clear = box(*(pad_uz - ctx.pad / 2 - ctx.grow), *(pad_uz + ctx.pad / 2 + ctx.grow))
    blocked = ctx.obstruction(a, planes[0, 3], -planes[1, 3], clear)
    if blocked is not None and blocked.hits(clear.bounds)[0]:
        return "pad_obstructed"
    touch = np.stack([center + r * a, center - r * a])
    points = np.vstack([_lift(pad_uz[None], planes[side], a) for side in range(2)])
    return Grasp(
        points=points,
        normals=np.stack([-a, a]),
        axis=a,
        width=2 * r,
        height=float(pad_uz[1]),
        kind="point",
        patches=(touch[:1], touch[1:]),
        regions=(Point(*uz), Point(*uz)),
        surface_ids=np.array([surface.id, surface.id]),
        planes=planes,
        pad_center=pad_uz,
        pad_size=ctx.pad,
    )


# -- depth-map grasps ---------------------------------------------------------------------


def _depth_axes(ctx, horizontal_tol_deg: float) -> list:
    """Grasp axes for the depth-map search: vertical hull facets first, then fixed directions.

    A pad pressed on a part touches its convex hull: where the hull has a vertical facet (a
    flat side, the span between two tooth tips) the pad touches along all of it. Their
    horizontal normals binned by the degree (a facet and its opposite side share a bin),
    the :data:`MAX_HULL_AXES` bins of largest area, then the :data:`DEPTH_DIRECTIONS_DEG`
    not within a degree of one, with the canonical sign.
    """
    try:
        hull = trimesh.Trimesh(ctx.vertices, ctx.faces, process=False).convex_hull
        normals, areas = np.asarray(hull.face_normals), np.asarray(hull.area_faces)
    except Exception:  # qhull on a degenerate mesh: fall back to the fixed directions
        normals, areas = np.zeros((0, 3)), np.zeros(0)
    level = np.abs(normals[:, 2]) <= np.sin(np.radians(horizontal_tol_deg))
    flat = normals[level].copy()
    areas = areas[level]
    flat[:, 2] = 0.0
    length = np.linalg.norm(flat, axis=1)
    keep = length > 0
    flat, areas = flat[keep] / length[keep][:, None], areas[keep]
    angle = np.degrees(np.arctan2(flat[:, 1], flat[:, 0])) % 180.0
    bins = np.round(angle).astype(int) % 180
    total = np.bincount(bins, weights=areas, minlength=180)
    doubled = np.radians(2 * angle)
    axes = []
    for b in np.argsort(-total, kind="stable")[:MAX_HULL_AXES]:
        if total[b] <= 0.05 * total.max():
            break
        mine = bins == b
        # mean of axis directions (defined modulo 180 degrees): halve the doubled angle
        sin = float(np.sum(np.sin(doubled[mine]) * areas[mine]))
        cos = float(np.sum(np.cos(doubled[mine]) * areas[mine]))
        axes.append(float(np.degrees(np.arctan2(sin, cos)) / 2) % 180.0)
    for d in DEPTH_DIRECTIONS_DEG:
        if all(abs((d - a + 90.0) % 180.0 - 90.0) > 1.0 for a in axes):
            axes.append(float(d) % 180.0)
    out = []
    for a in axes:
        vector = np.array([np.cos(np.radians(a)), np.sin(np.radians(a)), 0.0])
        out.append(vector if _canonical(vector) else -vector)
    return out


def _depth_grasps(ctx, part, base_id, tolerance, min_length, dropped, horizontal_tol_deg):
    """Grasps from the part's depth maps along each axis (see :mod:`.contact`)."""
    from .contact import depth_maps, pad_contacts

    cell = float(ctx.pad.min()) / RASTER_CELLS_PER_PAD
    horizontal = float(np.linalg.norm(np.ptp(ctx.vertices[:, :2], axis=0)))
    height = float(np.ptp(ctx.vertices[:, 2]))
    area = (horizontal + 2 * ctx.pad[0] + 2 * cell) * (height + 2 * ctx.pad[1] + 2 * cell)
    cell = max(cell, float(np.sqrt(area / MAX_RASTER_CELLS)))
    found = []
    for axis in _depth_axes(ctx, horizontal_tol_deg):
        maps = depth_maps(ctx.vertices, ctx.faces, ctx.edges, axis, cell, ctx.pad)
        windows = pad_contacts(
            maps,
            ctx.pad,
            tolerance,
            min_width=max(ctx.min_width - ctx.tol, 0.0),
            max_width=ctx.max_width + ctx.tol,
            min_center_z=ctx.min_center_z,
            target=ctx.uz(ctx.com, axis),
            count=DEPTH_GRASPS_PER_AXIS,
        )
        for window in windows:
            outcome = _depth_grasp(ctx, axis, window, base_id + 2 * len(found), min_length, cell)
            if isinstance(outcome, Grasp):
                found.append((window.score, outcome))
            else:
                dropped[outcome] += 1
        if not windows:
            # would a pad touch it at all, pressing its edge in?
            leaning = pad_contacts(
                maps,
                ctx.pad,
                tolerance,
                min_width=max(ctx.min_width - ctx.tol, 0.0),
                max_width=ctx.max_width + ctx.tol,
                min_center_z=ctx.min_center_z,
                count=1,
                edge_margin=0.0,
                lie_against=False,
            )
            dropped["leaning_sides" if leaning else "no_contact"] += 1
    found.sort(key=lambda item: -item[0])
    return [g for _, g in found[:MAX_DEPTH_GRASPS]]


def _depth_patches(min_area, points, planes, axis, min_length, cell):
    """Contacts of each side from its touched points: ``(kind, patches, areas, lengths)``.

    A side whose points spread less than a cell across is a line (its two ends); otherwise
    the corners of their convex hull (a hull smaller than ``min_area`` is a line too). A line
    shorter than ``max(min_length, MIN_DEPTH_CONTACT_LENGTH)`` is no contact: the raster
    cannot tell it from a point, and two rastered points are no grasp to certify. The grasp
    is "flat" when both sides are, else "line". None when a side has no contact.
    """
    from .contact import hull_corners

    patches, dims, areas, lengths = [], [], [], []
    for side in range(2):
        if len(points[side]) == 0:
            return None
        corners, dim = hull_corners(points[side], cell)
        if dim == 2 and len(corners) > 4:
            # corners that barely bend the hull go (inside it: the model stays safe), as
            # for flat grasps' contact polygons
            simple = shapely.Polygon(corners).simplify(
                CORNER_TOLERANCE * RASTER_CELLS_PER_PAD * cell
            )
            if simple.geom_type == "Polygon" and not simple.is_empty:
                corners = np.asarray(simple.exterior.coords)[:-1]
        if dim == 2:
            x, y = corners[:, 0], corners[:, 1]
            area = 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))
            if area < min_area:
                ends = _far_pair(points[side])
                corners, dim, area = ends, 1, 0.0
        else:
            area = 0.0
        length = float(np.linalg.norm(corners[-1] - corners[0])) if dim == 1 else 0.0
        if dim == 0 or (dim == 1 and length < max(min_length, MIN_DEPTH_CONTACT_LENGTH)):
            return None
        patches.append(_lift(corners, planes[side], axis))
        dims.append(dim)
        areas.append(area)
        lengths.append(length)
    kind = "flat" if min(dims) == 2 else "line"
    return kind, tuple(patches), np.array(areas), np.array(lengths)


def _far_pair(points: np.ndarray) -> np.ndarray:
    """Return the two points (2, 2) furthest apart along the points' main direction."""
    centered = points - points.mean(axis=0)
    direction = np.linalg.svd(centered, full_matrices=False)[2][0]
    along = centered @ direction
    return points[[np.argmin(along), np.argmax(along)]]


def _depth_grasp(ctx, axis, window, first_id, min_length, cell):
    """Build a grasp from a :class:`~.contact.PadContact`; a reason string if it fails."""
    t0, t1 = window.planes
    planes = np.array([[*axis, t0], [*(-axis), -t1]])
    made = _depth_patches(ctx.min_area, window.points, planes, axis, min_length, cell)
    if made is None:
        return "too_small_contact"
    kind, patches, areas, lengths = made
    center = np.asarray(window.center, float)
    points = np.vstack([_lift(center[None], planes[side], axis) for side in range(2)])
    width = float((points[0] - points[1]) @ axis)
    reason = ctx.width_reason(width)
    if reason:
        return reason
    return Grasp(
        points=points,
        normals=-planes[:, :3],
        axis=axis,
        width=width,
        height=float(center[1]),
        kind=kind,
        patches=patches,
        regions=tuple(shapely.multipoints(r) for r in window.region),
        surface_ids=np.array([first_id, first_id + 1]),
        planes=planes,
        pad_center=center,
        pad_size=ctx.pad,
        contact_area=areas,
        contact_length=lengths,
        method="depth",
    )


def _new_only(found, grasps, tol) -> list:
    """Depth-map grasps that repeat no grasp already found (same axis and width).

    The same axis and width are the same two surfaces: the fast path has already put its pad
    where it covers the most of them.
    """
    out = []
    for g in found:
        same = any(
            abs(float(g.axis @ h.axis)) > np.cos(np.radians(1.0))
            and abs(g.width - h.width) <= max(10 * tol, 0.1)
            for h in list(grasps) + out
        )
        if not same:
            out.append(g)
    return out


# -- moving the pad -----------------------------------------------------------------------


def clip_at(
    grasp: Grasp,
    center_uz,
    *,
    min_contact_area: float = MIN_CONTACT_AREA,
    min_contact_length: float = MIN_CONTACT_LENGTH,
) -> Grasp | None:
    """Return the same grasp with the pad centred elsewhere in the pad plane.

    Used to slide the pad up until the fingertip clears the table: the contact surfaces
    stay, the pad square moves, and the contact patches are what it then covers.

    Parameters
    ----------
    grasp : Grasp
    center_uz : (2,) float
        New pad centre ``(u, z)`` in the pad plane, mm.
    min_contact_area, min_contact_length : float
        What still counts as a contact, mm^2 and mm.

    Returns
    -------
    Grasp or None
        None when the pad no longer covers enough of either contact surface. Material
        around the new position is not checked again (the collision checks of the
        configuration do that).
    """
    center = np.asarray(center_uz, float).reshape(2)
    axis, pad, planes = grasp.axis, grasp.pad_size, grasp.planes
    square = box(*(center - pad / 2), *(center + pad / 2))
    points = np.vstack([_lift(center[None], planes[side], axis) for side in range(2)])
    if grasp.method == "depth":
        return _clip_depth(grasp, center, points, min_contact_area, min_contact_length)
    if grasp.kind == "flat":
        patches, areas = [], []
        for side in range(2):
            contact = grasp.regions[side].intersection(square)
            if contact.is_empty or contact.area < min_contact_area:
                return None
            patches.append(_lift(_corners(contact, pad), planes[side], axis))
            areas.append(contact.area)
        return replace(
            grasp,
            points=points,
            width=float((points[0] - points[1]) @ axis),
            height=float(center[1]),
            patches=tuple(patches),
            pad_center=center,
            contact_area=np.array(areas),
        )
    if grasp.kind == "line":
        piece = grasp.regions[0].intersection(square)
        if piece.is_empty or piece.length < min_contact_length:
            return None
        ends = np.asarray(piece.coords)[[0, -1]]
        return replace(
            grasp,
            points=points,
            height=float(center[1]),
            patches=tuple(_lift(ends, planes[side], axis) for side in range(2)),
            pad_center=center,
            contact_length=np.full(2, float(piece.length)),
        )
    if not square.covers(grasp.regions[0]):
        return None
    return replace(grasp, points=points, height=float(center[1]), pad_center=center)


def _clip_depth(grasp, center, points, min_area, min_length):
    """Return a depth-map grasp with its pad at ``center``, touching what the pad covers."""
    from .contact import PAD_EDGE_MARGIN

    lo = center - grasp.pad_size / 2 + PAD_EDGE_MARGIN
    hi = center + grasp.pad_size / 2 - PAD_EDGE_MARGIN
    kept = []
    for side in range(2):
        touched = shapely.get_coordinates(grasp.regions[side])
        slack = TOLERANCES.length
        inside = np.all((touched >= lo - slack) & (touched <= hi + slack), axis=1)
        kept.append(touched[inside])
    cell = float(grasp.pad_size.min()) / RASTER_CELLS_PER_PAD
    made = _depth_patches(min_area, kept, grasp.planes, grasp.axis, min_length, cell)
    if made is None:
        return None
    kind, patches, areas, lengths = made
    return replace(
        grasp,
        points=points,
        width=float((points[0] - points[1]) @ grasp.axis),
        height=float(center[1]),
        kind=kind,
        patches=patches,
        pad_center=center,
        contact_area=areas,
        contact_length=lengths,
    )


# -- ranking ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, slots=True)
class Ranking:
    """Grasps ranked by quality, spread over the part's surfaces (paper Fig. 8b).

    Attributes
    ----------
    order : (k,) int
        Indices into the grasps given, best first.
    scores : (k,) float
        The re-weighted score each grasp was picked with.
    epsilon : (k,) float
        Its epsilon.
    grasps : tuple of Grasp
        The grasps in ranked order.
    spread : float
        The weight used.
    """

    order: np.ndarray
    scores: np.ndarray
    epsilon: np.ndarray
    grasps: tuple
    spread: float

    def __len__(self) -> int:
        return len(self.order)


def rank_grasps(grasps, epsilon, top: int | None = None, spread: float = 0.5) -> Ranking:
    """Rank grasps by epsilon, re-weighted so the best ones use different surfaces.

    Greedy (paper Fig. 8b): at each rank, every remaining grasp is scored
    ``epsilon * spread ** k``, where ``k`` counts how often its surfaces were already used
    by the grasps ranked above it (each of its distinct surfaces adds the number of earlier
    grasps using it), and the best score is taken. ``spread = 1`` is the plain epsilon
    order; ``spread = 0`` puts every grasp on a fresh surface pair before any repeat. A
    negative epsilon (no force closure) is made more negative instead: ``epsilon *
    (2 - spread ** k)``. Ties go to the higher epsilon, then to the lower index. NaN
    epsilons rank last.

    Parameters
    ----------
    grasps : sequence of Grasp
    epsilon : (n,) float
        Quality of each grasp (e.g. the lower end of its epsilon bracket).
    top : int, optional
        Rank only this many.
    spread : float
        Weight in [0, 1] per earlier use of a surface.

    Returns
    -------
    Ranking
    """
    grasps = tuple(grasps)
    eps = np.asarray(epsilon, dtype=float).reshape(-1)
    if len(eps) != len(grasps):
        raise ValueError(f"epsilon has {len(eps)} values for {len(grasps)} grasps")
    if not 0.0 <= spread <= 1.0:
        raise ValueError(f"spread must be in [0, 1], got {spread!r}")
    n = len(grasps)
    k_max = n if top is None else max(0, min(int(top), n))
    base = np.where(np.isnan(eps), -np.inf, eps)
    surfaces = [sorted(set(int(s) for s in g.surface_ids)) for g in grasps]
    uses = Counter()
    remaining = np.ones(n, bool)
    order, scores = [], []
    index = np.arange(n)
    for _ in range(k_max):
        repeats = np.array([sum(uses[s] for s in surfaces[i]) for i in range(n)], float)
        weight = spread**repeats
        score = np.where(base >= 0, base * weight, base * (2 - weight))
        score = np.where(remaining, score, -np.inf)
        candidates = np.flatnonzero(remaining)
        key = np.lexsort((index[candidates], -base[candidates], -score[candidates]))
        pick = int(candidates[key[0]])
        order.append(pick)
        scores.append(float(score[pick]))
        remaining[pick] = False
        for s in surfaces[pick]:
            uses[s] += 1
    order = np.array(order, dtype=np.int64)
    return Ranking(
        order=_frozen(order, np.int64),
        scores=_frozen(scores),
        epsilon=_frozen(eps[order] if n else []),
        grasps=tuple(grasps[i] for i in order),
        spread=float(spread),
    )
