"""Statuses a plan and its parts can have: the one table, as enums.

The enums are ``str`` subclasses, so a status compares equal to its text (``status ==
"gripped"``) and is written to JSON as that text; :func:`known` tells whether a text is
one of them (``fingerplan check`` uses it).
"""

from __future__ import annotations

from enum import Enum

__all__ = ["PartStatus", "PlanStatus", "GraspStatus", "known"]


class _Text(str, Enum):
    """A status that is also its text."""

    def __str__(self) -> str:
        return str(self.value)


class PartStatus(_Text):
    """What a plan does with one part."""

    GRIPPED = "gripped"
    """A configuration of the plan grips it."""
    UNGRIPPABLE = "ungrippable"
    """Loaded, but no configuration of the plan grips it (``reason`` says why)."""
    FAILED = "failed"
    """The input could not be used (``reason`` says why)."""


class GraspStatus(_Text):
    """Outcome of a part's grasp search (the per-part stage)."""

    OK = "ok"
    FAILED = "failed"
    NO_GRASP = "no_grasp"


class PlanStatus(_Text):
    """Status of a plan, or of one optimiser stage or Pareto point."""

    OPTIMAL = "OPTIMAL"
    """Every stage proven optimal."""
    FEASIBLE = "FEASIBLE"
    """Verified, optimality not proven (a time limit or Ctrl-C stopped a stage)."""
    INFEASIBLE = "INFEASIBLE"
    MODEL_INVALID = "MODEL_INVALID"
    UNKNOWN = "UNKNOWN"
    """The solver stopped before it found anything."""
    NO_SOLUTION = "NO_SOLUTION"
    """No verified plan was found in time."""
    EMPTY = "EMPTY"
    """No part has a candidate: nothing to optimise."""
    NOT_SOLVED = "NOT_SOLVED"
    """A Pareto point left for lack of time."""


def known(enum: type[_Text], text) -> bool:
    """Return whether ``text`` is the text of a member of ``enum``."""
    return text in {m.value for m in enum}
