"""Object-independent checks of finger configurations (paper 4.4.1), vectorised over chains.

Each rule has a reason code. :func:`check_chains` returns, per chain, the first rule it
breaks in :data:`RULES` order (cheap rules first, so expensive ones run only on the few
survivors), or, with ``all_rules=True``, a bit mask of every rule it breaks.

A rule is one function registered with :func:`rule` (its code, its meaning, and the order
of registration is the order of testing); the sequence model states the same rule as
integer constraints, registered under the same code in
:mod:`fingerplan.solvers.sequence_model`.

**Inside grips** (paper 4.4.1, inner grasps): with ``grip="inside"`` the right pad must face
+x, away from the other finger, so the pads press outwards into a bore or between inner walls
as the jaws open; the gripping space rule (no module between the pads) then does not apply
to those configurations, since the part is not between the pads. ``grip="both"`` accepts
either. The registered checks are the outside grips' (the paper's, and the sequence
model's); :func:`check_chains` swaps in the two that depend on the grip.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fingerplan.model import Gripper
from fingerplan.model.constants import TOLERANCES

from .kinematics import Chains, boxes_overlap, finger_boxes, mirror_x

__all__ = [
    "RULES",
    "RULE_TEXT",
    "CheckResult",
    "check_chains",
    "facing_outwards",
    "rule",
    "VALID",
]

TOL = TOLERANCES.rule

RuleCheck = Callable[[Chains, Gripper], np.ndarray]
"""``check(chains, gripper) -> (N,) bool``, True where a chain breaks the rule."""

_CHECKS: dict[str, RuleCheck] = {}
RULE_TEXT: dict[str, str] = {}
"""Reason code -> what the rule means, in words."""


def rule(code: str, text: str) -> Callable[[RuleCheck], RuleCheck]:
    """Register a rule's check under its reason code (tested in registration order)."""

    def register(check: RuleCheck) -> RuleCheck:
        if code in _CHECKS:
            raise ValueError(f"rule {code!r} is registered twice")
        _CHECKS[code] = check
        RULE_TEXT[code] = text
        return check

    return register


VALID = 0
"""``CheckResult.first`` value of a chain that passes every rule."""


@dataclass(frozen=True, eq=False, slots=True)
class CheckResult:
    """Verdicts of the object-independent rules.

    Attributes
    ----------
    first : (N,) int8
        0 if valid, else 1 + the index in :data:`RULES` of the first rule broken.
    broken : (N,) uint16 or None
        Bit ``i`` set when rule ``RULES[i]`` is broken; only with ``all_rules=True``.
    """

    first: np.ndarray
    broken: np.ndarray | None = None

    @property
    def valid(self) -> np.ndarray:
        """(N,) bool."""
        return self.first == VALID

    def counts(self) -> dict:
        """Return ``{rule: number of chains whose first broken rule it is}``, in rule order."""
        tally = np.bincount(self.first, minlength=len(RULES) + 1)
        return {rule: int(tally[i + 1]) for i, rule in enumerate(RULES)}

    def reasons(self, i: int) -> list:
        """Return the codes of the rules chain ``i`` breaks (all, if known, else the first)."""
        if self.broken is not None:
            return [r for k, r in enumerate(RULES) if self.broken[i] >> k & 1]
        return [] if self.first[i] == VALID else [RULES[self.first[i] - 1]]


@rule(
    "pad_normal",
    "the right pad does not face -x (towards the other finger), or +x for an inside grip",
)
def _pad_normal(ch: Chains, g: Gripper) -> np.ndarray:
    return _pad_facing(ch, "outside")


def _pad_facing(ch: Chains, grip: str) -> np.ndarray:
    """Whether each chain's right pad faces the wrong way for the grip, (N,) bool."""
    inward = np.all(ch.pad_normal == np.array([-1, 0, 0]), axis=1)
    if grip == "outside":
        return ~inward
    outward = facing_outwards(ch)
    return ~outward if grip == "inside" else ~(inward | outward)


def facing_outwards(chains: Chains) -> np.ndarray:
    """Whether each chain's right pad faces +x: an inside-grip configuration, (N,) bool."""
    return np.all(chains.pad_normal == np.array([1, 0, 0]), axis=1)


@rule("tip_direction", "the fingertip is mounted pointing -z (back towards the gripper)")
def _tip_direction(ch: Chains, g: Gripper) -> np.ndarray:
    return ch.tip_direction[:, 2] == -1


@rule("finger_length", "the pad centre is higher than the gripper's maximum finger length")
def _finger_length(ch: Chains, g: Gripper) -> np.ndarray:
    return ch.pad_center[:, 2] > g.max_finger_length + TOL


@rule("projection", "the pad's lever arm breaks the projection limit (eq. 12)")
def _projection(ch: Chains, g: Gripper) -> np.ndarray:
    lever = np.hypot(ch.pad_center[:, 0], ch.pad_center[:, 1])
    return ch.pad_center[:, 2] > g.projection_limit(lever) + TOL


@rule("below_base", "a module reaches below the base plane z = 0")
def _below_base(ch: Chains, g: Gripper) -> np.ndarray:
    return np.nanmin(ch.boxes[:, :, 4], axis=1) < -TOL


@rule("housing", "a module enters the gripper housing")
def _housing(ch: Chains, g: Gripper) -> np.ndarray:
    # The housing does not move; test the fingers over the whole stroke as one swept box.
    closed = finger_boxes(ch, g.jaw_closed_x)
    swept = closed.copy()
    swept[..., 1] += g.stroke
    return np.any(boxes_overlap(swept, g.housing), axis=1)


@rule("self_overlap", "two non-adjacent modules of one finger overlap")
def _self_overlap(ch: Chains, g: Gripper) -> np.ndarray:
    boxes = ch.boxes
    slots = boxes.shape[1]
    broken = np.zeros(len(ch), dtype=bool)
    for i in range(slots - 2):
        broken |= np.any(boxes_overlap(boxes[:, i : i + 1], boxes[:, i + 2 :]), axis=1)
    return broken


@rule("gripping_space", "a module other than the fingertip enters the space between the pads")
def _gripping_space(ch: Chains, g: Gripper) -> np.ndarray:
    right = finger_boxes(ch, g.jaw_open_x)
    pad_x = ch.pad_center[:, 0] + g.jaw_open_x
    space = ch.pad_box.copy()
    space[:, 0] = -pad_x
    space[:, 1] = pad_x
    others = right.copy()
    others[np.arange(len(ch)), ch.tip_slot] = np.nan
    # By symmetry the left finger enters the space exactly when the right one does.
    return np.any(boxes_overlap(others, space[:, None, :]), axis=1)


@rule("fingers_touch", "the two fingers touch at full opening (or the pads cross)")
def _fingers_touch(ch: Chains, g: Gripper) -> np.ndarray:
    right = finger_boxes(ch, g.jaw_open_x)
    crossed = ch.pad_center[:, 0] + g.jaw_open_x <= TOL
    # Only a finger reaching x < 0 at full opening can meet its mirror image.
    near = np.flatnonzero(~crossed & (np.nanmin(right[:, :, 0], axis=1) < 0))
    if near.size:
        r = right[near]
        left = mirror_x(r)
        touch = np.any(boxes_overlap(r[:, :, None, :], left[:, None, :, :]), axis=(1, 2))
        crossed[near] = touch
    return crossed


def _gripping_space_inside(ch: Chains, g: Gripper) -> np.ndarray:
    """Apply the gripping space rule where inside grips are allowed: outward pads are exempt."""
    out = np.zeros(len(ch), bool)
    inward = np.flatnonzero(~facing_outwards(ch))
    if len(inward):
        out[inward] = _gripping_space(ch.subset(inward), g)
    return out


RULES = tuple(_CHECKS)
"""Reason codes, in the order they are tested."""


def check_chains(
    chains: Chains, gripper: Gripper, all_rules: bool = False, grip: str = "outside"
) -> CheckResult:
    """Apply the object-independent rules to N right-finger chains.

    Parameters
    ----------
    chains : Chains
        From :func:`~fingerplan.geometry.kinematics.forward_kinematics`.
    gripper : Gripper
    all_rules : bool
        Test every rule on every chain and return the full bit mask (slower); by default a
        chain stops at its first broken rule.
    grip : {"outside", "inside", "both"}
        Which way the pads must face (see the module docstring).

    Returns
    -------
    CheckResult
    """
    if grip not in ("outside", "inside", "both"):
        raise ValueError(f"grip must be outside, inside or both, got {grip!r}")
    checks = dict(_CHECKS)
    if grip != "outside":
        checks["pad_normal"] = lambda ch, g: _pad_facing(ch, grip)
        checks["gripping_space"] = _gripping_space_inside
    n = len(chains)
    first = np.zeros(n, dtype=np.int8)
    broken = np.zeros(n, dtype=np.uint16) if all_rules else None
    alive = np.arange(n)
    for k, rule in enumerate(RULES):
        if all_rules:
            fails = checks[rule](chains, gripper)
            broken |= fails.astype(np.uint16) << np.uint16(k)
            first[(first == VALID) & fails] = k + 1
            continue
        if alive.size == 0:
            break
        fails = checks[rule](chains.subset(alive) if alive.size < n else chains, gripper)
        first[alive[fails]] = k + 1
        alive = alive[~fails]
    return CheckResult(first, broken)
