"""Utility analysis of finger configurations (paper 4.5, Table 1).

Five criteria, each scored 1..5 by dividing its range linearly into five levels, then
weighted: finger length (deviation of the pad's z from the part's ideal length), flexibility
(share of the family the configuration grips), number of modules, cycle time (jaw travel from
the pre-grasp opening) and projection (|Y| of the pad). The ranges are fixed by the gripper
and the kit, not by the candidates at hand, so a configuration's score does not depend on
which other configurations are being compared and sums of scores are a linear objective.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constants import TOLERANCES
from .errors import InputError
from .records import Gripper, Kit

__all__ = [
    "CRITERIA",
    "DEFAULT_WEIGHTS",
    "Weights",
    "ScoreRanges",
    "level",
    "flexibility_levels",
]

CRITERIA = ("finger_length", "flexibility", "modules", "cycle_time", "projection")
"""Criteria in the paper's order (Table 1)."""

DEFAULT_WEIGHTS = {
    "finger_length": 0.30,
    "flexibility": 0.30,
    "modules": 0.05,
    "cycle_time": 0.05,
    "projection": 0.30,
}
"""Weights of the paper's pairwise comparison (Table 1)."""

LEVELS = 5


@dataclass(frozen=True, eq=False, slots=True)
class Weights:
    """Weights of the five criteria; they must be finite, >= 0 and sum to 1.

    Parameters
    ----------
    values : dict
        ``{criterion: weight}`` with every name of :data:`CRITERIA`.
    """

    values: dict

    def __post_init__(self):
        values = self.values
        if not isinstance(values, dict):
            raise InputError(f"weights must map criteria to numbers, got {values!r}", "weights")
        unknown = sorted(set(values) - set(CRITERIA))
        missing = [c for c in CRITERIA if c not in values]
        if unknown:
            raise InputError(
                f"unknown criteria {unknown}; the criteria are {', '.join(CRITERIA)}", "weights"
            )
        if missing:
            raise InputError(f"missing weights for {', '.join(missing)}", "weights")
        clean = {}
        for c in CRITERIA:
            w = values[c]
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w):
                raise InputError(f"weight of {c} must be a number, got {w!r}", "weights")
            if w < 0:
                raise InputError(f"weight of {c} must be >= 0, got {w}", "weights")
            clean[c] = float(w)
        total = sum(clean.values())
        if abs(total - 1.0) > TOLERANCES.weights_sum:
            raise InputError(f"weights must sum to 1, they sum to {total:g}", "weights")
        object.__setattr__(self, "values", clean)

    @classmethod
    def parse(cls, text: str | None) -> Weights:
        """Parse ``"finger_length=0.3,flexibility=0.3,..."``; None gives the defaults.

        Criteria left out keep their default weight; the result must still sum to 1.
        """
        if text is None:
            return cls(dict(DEFAULT_WEIGHTS))
        values = dict(DEFAULT_WEIGHTS)
        for item in filter(None, (s.strip() for s in text.split(","))):
            name, sep, number = item.partition("=")
            if not sep:
                raise InputError(f"expected criterion=weight, got {item!r}", "--weights")
            try:
                values[name.strip()] = float(number)
            except ValueError:
                raise InputError(
                    f"weight of {name.strip()} is not a number: {number!r}", "--weights"
                ) from None
        return cls(values)

    def vector(self) -> np.ndarray:
        """Weights as a (5,) array in :data:`CRITERIA` order."""
        return np.array([self.values[c] for c in CRITERIA])

    def total(self, scores) -> np.ndarray:
        """Weighted sum of scores ``(..., 5)`` in criteria order -> utility ``(...)`` in [1, 5]."""
        return np.asarray(scores, dtype=float) @ self.vector()


def level(value, low: float, high: float, higher_is_better: bool = False) -> np.ndarray:
    """Score values 1..5 by dividing ``[low, high]`` linearly into five levels.

    Parameters
    ----------
    value : float or (n,) float
    low, high : float
        The criterion's range; values outside it are clipped.
    higher_is_better : bool
        Flexibility is better when higher; the other criteria when lower.

    Returns
    -------
    int or (n,) int
        5 for the best fifth of the range down to 1 for the worst.
    """
    span = max(high - low, TOLERANCES.span)
    fraction = np.clip((np.asarray(value, dtype=float) - low) / span, 0.0, 1.0)
    step = np.minimum(np.floor(fraction * LEVELS + TOLERANCES.level), LEVELS - 1).astype(int)
    return 1 + step if higher_is_better else LEVELS - step


@dataclass(frozen=True, eq=False, slots=True)
class ScoreRanges:
    """The range of each criterion, fixed by gripper and kit.

    Attributes
    ----------
    finger_length : (float, float)
        Deviation from the ideal pad height, 0 .. the gripper's maximum finger length, mm.
    flexibility : (float, float)
        Share of the family gripped, 0 .. 1.
    modules : (float, float)
        Modules per finger with base and tip, 2 .. 2 + the kit's largest sequence.
    cycle_time : (float, float)
        Jaw travel from pre-grasp opening to grasp, 0 .. the stroke, mm.
    projection : (float, float)
        |Y| of the pad, 0 .. the projection limit's a, mm.
    """

    finger_length: tuple
    flexibility: tuple
    modules: tuple
    cycle_time: tuple
    projection: tuple

    @classmethod
    def of(cls, gripper: Gripper, kit: Kit) -> ScoreRanges:
        """Return the ranges for a gripper and kit."""
        return cls(
            finger_length=(0.0, gripper.max_finger_length),
            flexibility=(0.0, 1.0),
            modules=(2.0, 2.0 + kit.max_modules),
            cycle_time=(0.0, gripper.stroke),
            projection=(0.0, gripper.projection_a),
        )

    def scores(self, length_deviation, share, modules, travel, projection) -> np.ndarray:
        """Score raw criteria values (broadcastable arrays) -> (..., 5) int, criteria order."""
        return np.stack(
            np.broadcast_arrays(
                level(length_deviation, *self.finger_length),
                level(share, *self.flexibility, higher_is_better=True),
                level(modules, *self.modules),
                level(travel, *self.cycle_time),
                level(np.abs(projection), *self.projection),
            ),
            axis=-1,
        )


def flexibility_levels(n_parts: int) -> np.ndarray:
    """Flexibility score of a configuration serving 0..n_parts of n_parts, ``(n + 1,)`` int."""
    served = np.arange(n_parts + 1)
    return level(served / max(n_parts, 1), 0.0, 1.0, higher_is_better=True)
