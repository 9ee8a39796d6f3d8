"""Quality of one grasp: the certified epsilon bracket and the conic holding check together."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fingerplan.geometry.grasps import (
    HERTZ_TORSION_FACTOR,
    LINE_SAMPLES,
    Contacts,
    Grasp,
    soft_torsion,
)
from fingerplan.model import Gripper, Settings
from fingerplan.solvers.epsilon import epsilon_bracket
from fingerplan.solvers.holding import HOLDING_MODEL, holding_check

__all__ = [
    "GraspQuality",
    "grasp_quality",
    "rate_contacts",
    "holding_model",
    "torsional_coefficient",
]


@dataclass(frozen=True, eq=False, slots=True)
class GraspQuality:
    """How well a grasp holds its part.

    Attributes
    ----------
    contacts : Contacts
        The point contacts used, in the resting frame.
    epsilon_lower, epsilon_upper : float
        Certified bracket of the Ferrari-Canny epsilon (L1, torques over ``torque_scale``).
    epsilon_converged : bool
        The bracket is within the relative tolerance.
    holds : bool
        Force closure, and every load case resisted within the gripper's force.
    force_closure : bool
    required_force : float
        Least gripping force resisting the part's weight times the safety factor in every
        axis direction, N (``inf`` if some direction cannot be resisted).
    status : str
        Status of the conic solve.
    reason : str
        Why it does not hold; ``""`` when it does.
    seconds : float
    force_floor : float
        The least gripping force the gripper applies, N (its catalog minimum).
    """

    contacts: Contacts
    epsilon_lower: float
    epsilon_upper: float
    epsilon_converged: bool
    holds: bool
    force_closure: bool
    required_force: float
    status: str
    reason: str
    seconds: float
    force_floor: float = 0.0

    @property
    def gripping_force(self) -> float:
        """The force to grip with, N: ``required_force``, or the gripper's floor if higher."""
        return max(self.required_force, self.force_floor)

    def to_dict(self) -> dict:
        """JSON-ready summary (without the contacts)."""
        force = self.required_force
        # Rounded: the last digits of a conic solve are not reproducible bit for bit.
        return {
            "epsilon": {
                "lower": round(self.epsilon_lower, 9),
                "upper": round(self.epsilon_upper, 9),
            },
            "holds": bool(self.holds),
            "force_closure": bool(self.force_closure),
            "required_force": None if not np.isfinite(force) else round(float(force), 6),
            "gripping_force": None
            if not np.isfinite(force)
            else round(float(self.gripping_force), 6),
            "hold_status": self.status,
        }


def torsional_coefficient(settings: Settings) -> float:
    """Return the torsional friction of line and point contacts, mm.

    ``settings.torsional_mu`` when given, else ``(3 pi / 16) mu a`` with ``a`` the
    soft-contact radius (see :func:`~fingerplan.geometry.grasps.soft_torsion`).
    """
    if settings.torsional_mu is not None:
        return float(settings.torsional_mu)
    return soft_torsion(settings.mu, settings.soft_contact_radius)


HOLDING_MODEL_TEXT = {
    "name": "/".join(HOLDING_MODEL),
    "normal_forces": "rigid pads: affine over each pad's contacts, the two pads' "
    "gradients opposite; a line pressed through a uniform elastic layer (Winkler), "
    "each of its pieces as stiff as its length",
    "contacts": f"line: the midpoints of {LINE_SAMPLES} equal pieces of each line; "
    "flat: the corners of each pad's contact polygon; point: the point",
    "line_samples": LINE_SAMPLES,
    "friction": "one elliptic cone over sliding and torsion per contact",
    "torsion_at": "line samples and point contacts; none on flat patches",
    "load_cases": "safety x weight along +x, -x, +y, -y, +z, -z of the resting frame",
}
"""The parts of :func:`holding_model` that no setting changes: what this version computes."""


def holding_model(settings: Settings, gripper: Gripper) -> dict:
    """Return the assumptions behind every ``required_force`` of a run, for plan.json.

    Parameters
    ----------
    settings : Settings
    gripper : Gripper

    Returns
    -------
    dict
        ``name`` (``"<normals>/<cone>"`` of :mod:`fingerplan.solvers.holding`), the friction
        ``mu``, the torsion of line and point contacts (``torsional_mu`` in mm, and the
        ``soft_contact_radius`` it comes from unless set directly), the load cases
        (``safety`` times the weight along each axis) and the ``force_floor``: the least
        gripping force the gripper applies (its catalog ``gripping_force`` minimum, which
        the catalog may mark assumed), so a tiny part is gripped with that, not with its
        hundredths of a newton.
    """
    torsion = torsional_coefficient(settings)
    text = HOLDING_MODEL_TEXT
    return {
        **{key: text[key] for key in ("name", "normal_forces", "contacts", "line_samples")},
        "friction": text["friction"],
        "mu": float(settings.mu),
        "torsional_mu": round(torsion, 9),
        "torsional_mu_from": "setting"
        if settings.torsional_mu is not None
        else f"soft_contact_radius (3 pi / 16 = {HERTZ_TORSION_FACTOR:.6f} mu a)",
        "soft_contact_radius": float(settings.soft_contact_radius),
        "torsion_at": text["torsion_at"],
        "load_cases": text["load_cases"],
        "safety": float(settings.safety),
        "force_floor": float(gripper.force_min),
        "force_floor_from": "gripper gripping_force[0]"
        + (" (assumed)" if "gripping_force" in gripper.assumed else ""),
    }


def grasp_quality(
    grasp: Grasp,
    center_of_mass,
    torque_scale: float,
    mass_kg: float,
    gripper: Gripper,
    settings: Settings,
) -> GraspQuality:
    """Bracket a grasp's epsilon and check that the gripper can hold the part with it.

    Parameters
    ----------
    grasp : Grasp
        In the resting frame.
    center_of_mass : (3,) float
        In the resting frame, mm.
    torque_scale : float
        Largest distance from the centre of mass to the part's surface, mm.
    mass_kg : float
    gripper : Gripper
    settings : Settings
        ``mu``, ``safety``, ``soft_contact_radius`` and ``torsional_mu`` are used.
    """
    torsion = torsional_coefficient(settings)
    return rate_contacts(
        grasp.contacts(settings.mu, torsion),
        center_of_mass,
        torque_scale,
        mass_kg,
        gripper.force_max,
        settings.safety,
        bed=grasp.holding_contacts(settings.mu, torsion),
        force_floor=float(gripper.force_min) if math.isfinite(gripper.force_min) else 0.0,
    )


def rate_contacts(
    contacts: Contacts,
    center_of_mass,
    torque_scale: float,
    mass_kg: float,
    force_max: float,
    safety: float,
    *,
    bed: Contacts | None = None,
    force_floor: float = 0.0,
) -> GraspQuality:
    """Bracket the epsilon of contacts and check that a gripper holds the part with them.

    Parameters
    ----------
    contacts : Contacts
        In the resting frame; their epsilon bracket is the grasp's.
    center_of_mass : (3,) float
        In the resting frame, mm.
    torque_scale : float
        mm.
    mass_kg : float
    force_max : float
        The gripper's largest gripping force, N.
    safety : float
        Factor on the weight the grasp must resist in every direction.
    bed : Contacts, optional
        What two rigid pads press (:meth:`~fingerplan.geometry.grasps.Grasp.holding_contacts`:
        normal forces follow each pad's ``side`` and ``weight``); None: ``contacts``, each
        with a free normal force and one elliptic friction budget (an insert's contacts lie
        on a shaped surface, not in one pad plane).
    force_floor : float
        The gripper's least gripping force, N.
    """
    bracket = epsilon_bracket(
        contacts.points,
        contacts.normals,
        contacts.mu,
        center_of_mass,
        torque_scale,
        contacts.torsional_mu,
    )
    if bed is None:
        program = holding_check(len(contacts), contacts.soft, normals="free", cone="elliptic")
        hold = program.check(
            contacts.points,
            contacts.normals,
            contacts.mu,
            center_of_mass,
            mass_kg,
            force_max,
            contacts.torsional_mu,
            safety=safety,
        )
    else:
        hold = holding_check(len(bed), bed.soft).check(
            bed.points,
            bed.normals,
            bed.mu,
            center_of_mass,
            mass_kg,
            force_max,
            bed.torsional_mu,
            side=bed.side,
            weight=bed.weight,
            safety=safety,
        )
    return GraspQuality(
        contacts=contacts,
        epsilon_lower=float(bracket.lower),
        epsilon_upper=float(bracket.upper),
        epsilon_converged=bool(bracket.converged),
        holds=bool(hold.holds),
        force_closure=bool(hold.force_closure),
        required_force=float(hold.required_force),
        status=hold.status,
        reason=hold.reason,
        seconds=float(bracket.seconds + hold.seconds),
        force_floor=force_floor,
    )
