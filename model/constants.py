"""Physical constants and the numerical tolerances of the whole project, in one place.

Every comparison of floats in the model, geometry and solvers packages that needs slack
takes it from :data:`TOLERANCES` (``tests/model/test_constants.py`` keeps geometry free of
inline slacks); the checks of plan.json and the simulator name theirs beside the rounding
they allow for. Each value says what it is measured in and why it has the size it has;
change one only with the test that pins it. Model parameters a user could meaningfully
tune (the grasp search's angular tolerances, the shell gap of
:data:`fingerplan.geometry.mesh.GAP_TOLERANCE`, a fitted surface's residual) are named,
documented constants of the modules that use them.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GRAVITY", "Tolerances", "TOLERANCES"]

GRAVITY = 9.81
"""Acceleration of gravity, m/s^2 (weights in N are mass in kg times this)."""


@dataclass(frozen=True, eq=False, slots=True)
class Tolerances:
    """Numerical tolerances (lengths in mm unless said otherwise).

    Attributes
    ----------
    rule : float
        Slack of the float object-independent rules (``geometry.checks``); the sequence
        model's exact integer rules reproduce the float rules with it.
    slide : float
        A pad slid up by less than this is not slid at all (the grasp is kept as found).
    slide_zero : float
        A slide of at most this is no slide when a grasp is clipped at the higher pad.
    lattice : float
        Largest distance, in the sequence model's length units, of a scaled catalog value
        from an integer that still counts as on the lattice.
    integer_bound : float
        Slack when a scaled float bound is rounded to an integer bound in the sequence
        cover (widths, housing clearance), length units.
    unit_normal : float
        A contact normal within this of unit length is renormalised; further off, refused.
    rotation : float
        Quarter turns within this of an integer count as a multiple of 90 degrees.
    weights_sum : float
        Utility weights must sum to 1 within this.
    level : float
        Slack of the utility's level boundaries (a value on a boundary gets the level above).
    span : float
        Smallest range of a utility criterion (avoids dividing by zero).
    cover_utility : float
        Slack when a scaled utility bound is turned back into an integer, and when a
        cover's utility is compared with its assignment's (utility units).
    closure : float
        Least force-closure margin, N per N of total normal force.
    resist : float
        Smallest wrench per N of normal force that counts as resisting a load direction.
    rank : float
        Relative size of a singular value that counts towards a matrix's rank.
    pad_spread : float
        Contacts of a pad spread less than this along a direction of the pad plane,
        relative to the contacts' extent (at least 1 mm), do not spread along it: no
        pressure gradient there (a line, opposite points).
    zero_wrench : float
        An epsilon upper bound below this is zero.
    hull_visible : float
        A point this far above a facet plane of a wrench hull is outside it.
    hull_beneath : float
        The final hull check allows vertices this far above a facet plane.
    angle : float
        Angles equal within this, rad.
    check_position : float
        ``fingerplan check``: positions agree within this (plan.json rounds to 1e-6).
    check_contact : float
        ``fingerplan check``: grasp points and the table plane agree within this.
    check_rigid : float
        ``fingerplan check``: a rotation is orthonormal with determinant 1 within this.
    check_contact_extra : float
        ``fingerplan check``: added to the contact tolerance when boxes are set back.
    check_angle_deg : float
        ``fingerplan check``: grasp normals along the jaw axis within this, degrees (the
        grasp search uses 2).
    length : float
        Lengths equal within this, mm: float round-off on coordinates of a few hundred mm
        (about 1e-13 mm) stays far below it, and no design length comes near it. A jaw at
        the stroke's end, a point on a box face or a pad's edge, boxes that only touch
        (eq. 9), a pad position as long as the best, the floor of an insert, a flat raster
        block, the search distance of two shells' gap.
    area : float
        Areas equal within this, mm^2 (pad positions that cover as much as the best).
    direction : float
        A component of a unit vector within this of zero is zero; the sign convention of an
        axis then falls to its next component.
    divisor : float
        A divisor at most this in magnitude counts as zero and is not divided by (a unit
        vector's component, the sine of a rotation angle, a raster edge's extent in cells).
    tiny : float
        Floor of a norm, an area or a volume that is divided by: only an exact zero meets
        it, which then gives zero rather than NaN.
    grid : float
        Slack of raster coordinates, in cells: a point within this of a node or a border lies
        on it (rounding a span to the nodes it covers, inside tests).
    border : float
        A point is looked up this far, in cells, on either side of a raster line, so that a
        point on a border counts for the cells on both sides.
    edge_on : float
        A triangle whose projection has a doubled signed area of at most this, in cells
        squared, is seen edge-on (it covers no raster node, and faces no way).
    barycentric : float
        A raster node whose barycentric coordinates are within this of the triangle's lie in
        it, so a node on an edge shared by two triangles belongs to both.
    lowering : float
        A surface this little above a level, mm, is at it: lowering a raster under points
        stops at round-off.
    cosine : float
        Cosines equal within this (a face normal exactly at the angle allowed is within it).
    zero_area : float
        A face whose area is at most this times the square of the mesh's scale (at least
        1 mm) has none, and is dropped as degenerate.
    zero_volume : float
        A shell or a body whose volume is at most this times the cube of the part's
        bounding-box diagonal (at least 1e-3 mm) has none (a flat sheet, an open surface).
    same_point : float
        Two points of a part at most this far apart, mm, are one point, however small the
        part (the floor of :func:`fingerplan.geometry.surfaces.length_tolerance`).
    area_tie : float
        Faces whose area is within this fraction of the largest tie (stable poses).
    pose_affine : float
        A given pose's last row is 0 0 0 1 within this.
    pose_rigid : float
        A given pose's rotation is orthonormal within this (each entry of R^T R).
    flush : float
        A box face within this of the pad plane, mm, is flush with the pad (the pad face is
        not moved when boxes are grown or set back).
    imprint : float
        An insert's imprinted surface at most this below the levels it must reach, mm,
        reaches them.
    """

    rule: float = 1e-9
    slide: float = 1e-6
    slide_zero: float = 1e-9
    lattice: float = 1e-6
    integer_bound: float = 1e-6
    unit_normal: float = 1e-6
    rotation: float = 1e-9
    weights_sum: float = 1e-6
    level: float = 1e-9
    span: float = 1e-12
    cover_utility: float = 1e-9
    closure: float = 1e-6
    resist: float = 1e-9
    rank: float = 1e-9
    pad_spread: float = 1e-6
    zero_wrench: float = 1e-12
    hull_visible: float = 1e-10
    hull_beneath: float = 1e-9
    angle: float = 1e-9
    check_position: float = 1e-4
    check_contact: float = 1e-3
    check_rigid: float = 1e-6
    check_contact_extra: float = 1e-6
    check_angle_deg: float = 2.5
    length: float = 1e-9
    area: float = 1e-9
    direction: float = 1e-9
    divisor: float = 1e-12
    tiny: float = 1e-300
    grid: float = 1e-9
    border: float = 1e-7
    edge_on: float = 1e-12
    barycentric: float = 1e-9
    lowering: float = 1e-12
    cosine: float = 1e-12
    zero_area: float = 1e-12
    zero_volume: float = 1e-9
    same_point: float = 1e-6
    area_tie: float = 1e-6
    pose_affine: float = 1e-9
    pose_rigid: float = 1e-6
    flush: float = 1e-6
    imprint: float = 1e-6


TOLERANCES = Tolerances()
"""The tolerances every module uses."""
