"""Quality of one grasp: the certified epsilon bracket and the conic holding check together."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fingerplan.geometry.grasps import Contacts, Grasp
from fingerplan.model import Gripper, Settings
from fingerplan.solvers.epsilon import epsilon_bracket
from fingerplan.solvers.holding import holding_check

__all__ = ["GraspQuality", "grasp_quality"]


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
            "hold_status": self.status,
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
        ``mu`` and ``safety`` are used.
    """
    contacts = grasp.contacts(settings.mu)
    bracket = epsilon_bracket(
        contacts.points,
        contacts.normals,
        contacts.mu,
        center_of_mass,
        torque_scale,
        contacts.torsional_mu,
    )
    hold = holding_check(len(contacts), contacts.soft).check(
        contacts.points,
        contacts.normals,
        contacts.mu,
        center_of_mass,
        mass_kg,
        gripper.force_max,
        contacts.torsional_mu,
        safety=settings.safety,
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
    )
