"""Every status and reason code a plan can carry: the one table ``fingerplan check`` uses.

Statuses are the enums of :mod:`fingerplan.model.status`. Reason codes are counted per
step in a part's ``reasons``: the grasp search's drop reasons, the cheap object-dependent
rules of the per-part stage, and each verifier's codes under its step. A new rule or
verifier adds its codes where it is defined (``geometry``'s tables, a verifier's
``codes``); this table collects them.
"""

from __future__ import annotations

from fingerplan.geometry.checks import RULES
from fingerplan.geometry.grasps import DROP_REASONS
from fingerplan.geometry.placement import PLACEMENT_RULES
from fingerplan.model.status import GraspStatus, PartStatus, PlanStatus, known
from fingerplan.verify import OPTIONAL_VERIFIERS, VERIFIERS

__all__ = [
    "PartStatus",
    "PlanStatus",
    "GraspStatus",
    "known",
    "REASON_CODES",
    "INDEPENDENT_RULES",
    "check_reasons",
]

INDEPENDENT_RULES = RULES
"""Object-independent rules (``fingerplan configs``), in the order they are tested."""


def _reason_codes() -> dict:
    table = {"grasps": tuple(DROP_REASONS), "configurations": tuple(PLACEMENT_RULES)}
    for verifier in (*VERIFIERS, *OPTIONAL_VERIFIERS):
        table[verifier.step] = tuple(dict.fromkeys(table.get(verifier.step, ()) + verifier.codes))
    return table


REASON_CODES = _reason_codes()
"""Step -> the reason codes a part's ``reasons`` may count under it."""


def check_reasons(reasons, where: str) -> list:
    """Return the problems of a part's ``reasons``: unknown steps or codes, bad counts."""
    problems = []
    if not isinstance(reasons, dict):
        return [f"{where}: reasons must be a dict, got {type(reasons).__name__}"]
    for step, counts in reasons.items():
        codes = REASON_CODES.get(step)
        if codes is None:
            problems.append(f"{where}: unknown reason step {step!r}")
            continue
        for code, n in (counts or {}).items():
            if code not in codes:
                problems.append(f"{where}: unknown reason code {code!r} under {step}")
            elif not isinstance(n, int) or n < 0:
                problems.append(f"{where}: count of {step} {code} is not a count: {n!r}")
    return problems
