"""Every configuration that grips one part, ranked by utility (paper 4.5), and why the others fail.

Like the paper's Table 2, the result counts the kit's sequences, those the gripper permits
regardless of the part, and those that really grip it, with the time of each step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fingerplan.geometry.placement import PLACEMENT_RULES
from fingerplan.model import Configuration, PartStatus
from fingerplan.model.utility import CRITERIA
from fingerplan.pipeline import Candidates, GraspVariant, PartGrasps
from fingerplan.verify import VerifierChain

__all__ = ["RankedConfiguration", "PartPlan", "rank_configurations"]


@dataclass(frozen=True, eq=False, slots=True)
class RankedConfiguration:
    """A configuration that grips the part, with its best grasp and utility.

    Attributes
    ----------
    rank : int
        1 for the best.
    configuration : Configuration
    chain : int
        Index into the valid chains.
    variant : GraspVariant
        The grasp it uses (its pad possibly slid up to clear the table).
    scores : dict
        Criterion -> level 1..5.
    utility : float
    jaw_x, pre_jaw_x, table_z, travel, length_deviation : float
        mm.
    part_shift : (3,) float
    pose_index : int or None
        The part's stable pose it is gripped in (0 the most stable), where poses were
        chosen among or given by number.
    """

    rank: int
    configuration: Configuration
    chain: int
    variant: GraspVariant
    scores: dict
    utility: float
    jaw_x: float
    pre_jaw_x: float
    table_z: float
    travel: float
    length_deviation: float
    part_shift: np.ndarray
    pose_index: int | None = None

    def to_dict(self) -> dict:
        """Return a JSON-ready summary (``pose``: the stable pose, where chosen or given)."""
        pose = {} if self.pose_index is None else {"pose": self.pose_index}
        return {
            **pose,
            "rank": self.rank,
            "configuration": self.configuration.label,
            "right": list(self.configuration.right_modules),
            "left": list(self.configuration.left_modules),
            "grasp": int(self.variant.index),
            "slide": round(self.variant.slide, 6),
            "width": round(float(self.variant.grasp.width), 6),
            "scores": dict(self.scores),
            "utility": round(self.utility, 6),
            "jaw_x": round(self.jaw_x, 6),
            "pre_grasp_jaw_x": round(self.pre_jaw_x, 6),
            "table_z": round(self.table_z, 6),
            "travel": round(self.travel, 6),
        }


@dataclass(frozen=True, eq=False, slots=True)
class PartPlan:
    """Every configuration that grips one part, ranked; and why the others do not.

    Attributes
    ----------
    part : PartGrasps
    ranked : tuple of RankedConfiguration
    sequences : int
        Distinct module sequences of the kit.
    permitted : int
        Sequences the gripper permits regardless of the part.
    refused_independent : dict
        Object-independent rule -> sequences refused (first rule broken).
    refused_dependent : dict
        Object-dependent rule -> permitted configurations that cannot grip the part, by the
        furthest rule they reached over all grasps.
    seconds : dict
        Grasp synthesis, configurations, object-dependent checks, total.
    """

    part: PartGrasps
    ranked: tuple
    sequences: int
    permitted: int
    refused_independent: dict
    refused_dependent: dict
    seconds: dict = field(default_factory=dict)

    @property
    def best(self) -> RankedConfiguration | None:
        """The best configuration, or None when nothing grips the part."""
        return self.ranked[0] if self.ranked else None

    def table(self) -> dict:
        """Return the paper's Table 2 row for this part: counts and times."""
        return {
            "workpiece": self.part.name,
            "grasp_point_determination_seconds": round(self.seconds.get("grasps", 0.0), 4),
            "total_configurations": self.sequences,
            "configurations_seconds": round(self.seconds.get("configurations", 0.0), 4),
            "permitted_configurations": self.permitted,
            "gripping_configurations": len(self.ranked),
            "checks_seconds": round(self.seconds.get("checks", 0.0), 4),
            "total_seconds": round(self.seconds.get("total", 0.0), 4),
        }

    def to_dict(self, top: int | None = None) -> dict:
        """Return the ranking as a JSON-ready dict (the ``top`` best only, if given)."""
        ranked = self.ranked if top is None else self.ranked[:top]
        return {
            "part": self.part.name,
            "file": self.part.source,
            "status": str(PartStatus.GRIPPED if self.ranked else self.part.status),
            "reason": self.part.reason if not self.ranked else "",
            "table": self.table(),
            "ranked": [r.to_dict() for r in ranked],
            "refused": {
                "object_independent": self.refused_independent,
                "object_dependent": self.refused_dependent,
            },
            "warnings": list(self.part.warnings),
        }


def rank_configurations(grasps: PartGrasps, cand: Candidates, chains, chain: VerifierChain):
    """Rank every configuration that grips a part, verified; count why the others fail.

    Parameters
    ----------
    grasps : PartGrasps
    cand : Candidates
        Its candidates over ``chains``.
    chains : Chains
    chain : VerifierChain
        Over a pool holding this one part (index 0).

    Returns
    -------
    ranked : tuple of RankedConfiguration
    dependent : dict
        Reason code -> configurations refused, by the furthest rule they reached.
    """
    settings = chain.pool.settings
    # Rounded: sums of weights like 0.3 * 4 + 0.05 * 5 differ in the last bit by order.
    utility = np.round(settings.weights.total(cand.scores), 9)
    # Per configuration, try its candidates best first and stop at the first that passes:
    # only the best grasp of each configuration matters for the ranking.
    order = np.lexsort((np.arange(len(cand)), -utility, cand.config))
    best = {}
    pending = order
    while pending.size:
        # One round: the best untried candidate of every configuration still open.
        first = pending[np.r_[True, cand.config[pending][1:] != cand.config[pending][:-1]]]
        for v in np.unique(cand.variant[first]):
            rows = first[cand.variant[first] == v]
            ok = chain.check(0, int(v), cand.config[rows])
            for r in rows[ok]:
                best[int(cand.config[r])] = ((utility[r], -r), r)
        done = np.isin(cand.config[pending], list(best)) | np.isin(pending, first)
        pending = pending[~done]
    ranking = sorted(best, key=lambda c: (-utility[best[c][1]], int(chains.module_count[c]), c))
    ranked: list = []
    for rank, c in enumerate(ranking, start=1):
        r = best[c][1]
        variant = cand.variants[int(cand.variant[r])]
        view = grasps.presented(variant.pose)
        shown = view.pose is not None and view.pose_among > 0 and not view.pose.given
        ranked.append(
            RankedConfiguration(
                rank=rank,
                configuration=chains.sequences.configuration(c),
                chain=c,
                variant=variant,
                scores=dict(zip(CRITERIA, (int(s) for s in cand.scores[r]), strict=True)),
                utility=float(utility[r]),
                jaw_x=float(cand.jaw_x[r]),
                pre_jaw_x=float(cand.pre_jaw_x[r]),
                table_z=float(cand.table_z[r]),
                travel=float(cand.travel[r]),
                length_deviation=float(cand.length_deviation[r]),
                part_shift=cand.part_shift[r].copy(),
                pose_index=view.pose.index if shown and view.pose is not None else None,
            )
        )
    # Why the other configurations fail: the cheap rule they reached, or the furthest
    # verifier's code (rules and codes in the order they are tested).
    codes = list(PLACEMENT_RULES)
    codes += [c for v in chain.verifiers for c in v.codes if c not in codes]
    dependent = {code: 0 for code in codes}
    gripping = set(best)
    checked: dict = {}
    for (_, _v, c), (_k, code) in chain.cache.items():
        if code:
            checked[c] = max(checked.get(c, 0), codes.index(code) + 1)
    for c in range(len(chains)):
        if c in gripping:
            continue
        furthest = int(cand.config_reason[c]) or checked.get(c, 0)
        if furthest:
            dependent[codes[furthest - 1]] += 1
    return tuple(ranked), dependent
