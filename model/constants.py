"""Physical constants and the numerical tolerances of the whole project, in one place.

Every comparison of floats that needs slack takes its slack from :data:`TOLERANCES`
(except the geometry package's own, which are still inline). Each value says what it is
measured in and why it has the size it has; change one only with the test that pins it.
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


TOLERANCES = Tolerances()
"""The tolerances every module uses."""
