"""Utility analysis of finger configurations (paper 4.5, Table 1).

Each criterion is scored 1..5 by dividing its range linearly into five levels, then
weighted: finger length (deviation of the pad's z from the part's ideal length), flexibility
(share of the family the configuration grips), number of modules, cycle time (jaw travel from
the pre-grasp opening) and projection (|Y| of the pad) are the paper's five; grasp quality
(the grasp's certified epsilon and its holding margin, the lower of their two levels) is
ours, with weight 0 in the paper's weights and 0.3 in the ``robust`` preset. The ranges are
fixed by the gripper, the kit and the friction, not by the candidates at hand, so a
configuration's score does not depend on which other configurations are being compared and
sums of scores are a linear objective.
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
    "PAPER_CRITERIA",
    "DEFAULT_WEIGHTS",
    "ROBUST_WEIGHTS",
    "WEIGHT_PRESETS",
    "Weights",
    "ScoreRanges",
    "level",
    "quality_level",
    "flexibility_levels",
]

CRITERIA = (
    "finger_length",
    "flexibility",
    "modules",
    "cycle_time",
    "projection",
    "grasp_quality",
)
"""Criteria: the paper's five in its order (Table 1), then grasp quality."""

PAPER_CRITERIA = CRITERIA[:5]
"""The paper's criteria (Table 1)."""

DEFAULT_WEIGHTS = {
    "finger_length": 0.30,
    "flexibility": 0.30,
    "modules": 0.05,
    "cycle_time": 0.05,
    "projection": 0.30,
    "grasp_quality": 0.0,
}
"""Weights of the paper's pairwise comparison (Table 1); grasp quality, not the paper's, 0."""

ROBUST_WEIGHTS = {
    "finger_length": 0.20,
    "flexibility": 0.20,
    "modules": 0.05,
    "cycle_time": 0.05,
    "projection": 0.20,
    "grasp_quality": 0.30,
}
"""The ``robust`` preset: grasp quality weighs as much as the paper's three heavy criteria
did, each of which gives up a third of its weight to it (their order among themselves kept)."""

WEIGHT_PRESETS = {"paper": DEFAULT_WEIGHTS, "robust": ROBUST_WEIGHTS}
"""Named weight sets, for ``--weights NAME`` (``NAME,criterion=w,...`` changes some)."""

ADDED_LATER = {"grasp_quality": 0.0}
"""Criteria added after the paper's five, and the weight they have where a weight set (a
plan written before them) does not name them."""

LEVELS = 5


@dataclass(frozen=True, eq=False, slots=True)
class Weights:
    """Weights of the criteria; they must be finite, >= 0 and sum to 1.

    Parameters
    ----------
    values : dict
        ``{criterion: weight}`` with every name of :data:`CRITERIA` (a criterion of
        :data:`ADDED_LATER` left out has weight 0).
    """

    values: dict

    def __post_init__(self):
        values = self.values
        if not isinstance(values, dict):
            raise InputError(f"weights must map criteria to numbers, got {values!r}", "weights")
        values = {**{k: v for k, v in ADDED_LATER.items() if k not in values}, **values}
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

        The first item may name a preset of :data:`WEIGHT_PRESETS` (``"robust"``,
        ``"robust,modules=0.1,cycle_time=0.0"``); criteria left out keep the preset's
        weight (the paper's without one). The result must still sum to 1.
        """
        if text is None:
            return cls(dict(DEFAULT_WEIGHTS))
        values = dict(DEFAULT_WEIGHTS)
        items = [s.strip() for s in text.split(",") if s.strip()]
        if items and "=" not in items[0] and items[0] in WEIGHT_PRESETS:
            values = dict(WEIGHT_PRESETS[items.pop(0)])
        for item in items:
            name, sep, number = item.partition("=")
            if not sep:
                presets = ", ".join(WEIGHT_PRESETS)
                raise InputError(
                    f"expected criterion=weight or a preset ({presets}) first, got {item!r}",
                    "--weights",
                )
            try:
                values[name.strip()] = float(number)
            except ValueError:
                raise InputError(
                    f"weight of {name.strip()} is not a number: {number!r}", "--weights"
                ) from None
        return cls(values)

    def vector(self) -> np.ndarray:
        """Weights as a (len(CRITERIA),) array in :data:`CRITERIA` order."""
        return np.array([self.values[c] for c in CRITERIA])

    def total(self, scores) -> np.ndarray:
        """Weighted sum of scores ``(..., len(CRITERIA))`` in criteria order -> ``(...)``.

        Scores over the paper's five criteria only (``(..., 5)``, Table 1) are summed with
        their weights when the criteria added later weigh 0.
        """
        scores = np.asarray(scores, dtype=float)
        vector = self.vector()
        if scores.shape[-1:] == (len(PAPER_CRITERIA),):
            if np.any(vector[len(PAPER_CRITERIA) :] != 0):
                raise ValueError("scores of the paper's five criteria need grasp_quality = 0")
            vector = vector[: len(PAPER_CRITERIA)]
        return scores @ vector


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


def quality_level(epsilon, required_force, mu: float, force_max: float) -> np.ndarray:
    """Score grasps 1..5 by their certified epsilon and holding margin: the lower level.

    Parameters
    ----------
    epsilon : float or (n,) float
        The certified lower bound of each grasp's Ferrari-Canny epsilon (L1, torques over the
        torque scale). With every contact normal along the jaw axis, a unit of normal force
        resists at most ``mu`` of force across it, so epsilon lies in ``[0, mu]``: five
        levels over that range.
    required_force : float or (n,) float
        Least gripping force that holds the part, N (``inf``: none does).
    mu : float
        Friction between pad and part.
    force_max : float
        The gripper's largest gripping force, N.

    Returns
    -------
    int or (n,) int
        ``min(level(epsilon, 0, mu), level(1 - required_force / force_max, 0, 1))``, both
        higher is better: a grasp is as good as the weaker of its resistance to disturbing
        wrenches and the force it leaves in reserve.
    """
    force = np.asarray(required_force, dtype=float)
    with np.errstate(invalid="ignore"):
        margin = np.where(np.isfinite(force), 1.0 - force / max(force_max, TOLERANCES.span), 0.0)
    robust = level(epsilon, 0.0, mu, higher_is_better=True)
    reserve = level(margin, 0.0, 1.0, higher_is_better=True)
    return np.minimum(robust, reserve)


@dataclass(frozen=True, eq=False, slots=True)
class ScoreRanges:
    """The range of each criterion, fixed by gripper, kit and friction.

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
    epsilon : (float, float)
        Certified epsilon of the grasp, 0 .. mu (see :func:`quality_level`).
    force_max : float
        The gripper's largest gripping force, N: the holding margin is
        ``1 - required_force / force_max``, over 0 .. 1.
    """

    finger_length: tuple
    flexibility: tuple
    modules: tuple
    cycle_time: tuple
    projection: tuple
    epsilon: tuple = (0.0, 0.3)
    force_max: float = math.inf

    @classmethod
    def of(cls, gripper: Gripper, kit: Kit, mu: float = 0.3) -> ScoreRanges:
        """Return the ranges for a gripper and kit, and the friction ``mu`` of the run."""
        return cls(
            finger_length=(0.0, gripper.max_finger_length),
            flexibility=(0.0, 1.0),
            modules=(2.0, 2.0 + kit.max_modules),
            cycle_time=(0.0, gripper.stroke),
            projection=(0.0, gripper.projection_a),
            epsilon=(0.0, float(mu)),
            force_max=float(gripper.force_max),
        )

    def quality(self, epsilon, required_force) -> np.ndarray:
        """Grasp-quality levels of grasps (see :func:`quality_level`)."""
        return quality_level(epsilon, required_force, self.epsilon[1], self.force_max)

    def scores(
        self, length_deviation, share, modules, travel, projection, epsilon, required_force
    ) -> np.ndarray:
        """Score raw criteria values (broadcastable arrays) -> (..., 6) int, criteria order."""
        return np.stack(
            np.broadcast_arrays(
                level(length_deviation, *self.finger_length),
                level(share, *self.flexibility, higher_is_better=True),
                level(modules, *self.modules),
                level(travel, *self.cycle_time),
                level(np.abs(projection), *self.projection),
                self.quality(epsilon, required_force),
            ),
            axis=-1,
        )


def flexibility_levels(n_parts: int) -> np.ndarray:
    """Flexibility score of a configuration serving 0..n_parts of n_parts, ``(n + 1,)`` int."""
    served = np.arange(n_parts + 1)
    return level(served / max(n_parts, 1), 0.0, 1.0, higher_is_better=True)
