"""Lazy verification of candidates: a chain of verifiers, each with its own reason codes.

A *candidate* is a (part, grasp variant, configuration) triple that passed the cheap rules
of the per-part stage. The expensive checks are asked for only for what an optimiser
proposes: the cover, the sequence model and the ranking of one part all ask a
:class:`VerifierChain`, which asks its verifiers in order and remembers every verdict.
A candidate passes when every verifier passes it; the first that refuses gives the reason.

To add a verifier (a physics simulation that cuts a grasp that drops, say): subclass
:class:`Verifier` with a ``name`` (its timing key), a ``step`` (the key its refusals are
counted under in a part's ``reasons``) and its ``codes``, and add the class to
:data:`VERIFIERS` (or pass it in a problem's ``verifiers``). Neither the cover nor the
sequence model changes.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from fingerplan.geometry.kinematics import Chains
from fingerplan.geometry.placement import PLACEMENT_RULES, GraspFrame
from fingerplan.model import Gripper, Settings
from fingerplan.pipeline import Candidates, PartGrasps, place, variant_frame

__all__ = [
    "CandidatePool",
    "Verifier",
    "CollisionVerifier",
    "VerifierChain",
    "VerifierFactory",
    "VERIFIERS",
]


@dataclass(frozen=True, eq=False, slots=True)
class CandidatePool:
    """What the verifiers see: the prepared parts, their candidates and the configurations.

    Attributes
    ----------
    parts : sequence of PartGrasps
    candidates : sequence of Candidates or None
        Per part (None for a part without grasps).
    chains : Chains
        The configurations the candidates index.
    gripper : Gripper
    settings : Settings
    """

    parts: Sequence[PartGrasps]
    candidates: Sequence[Candidates | None]
    chains: Chains
    gripper: Gripper
    settings: Settings
    _frames: dict = field(default_factory=dict)
    _rows: dict = field(default_factory=dict)

    def frame(self, part: int, variant: int) -> GraspFrame:
        """Return the grasp frame of a part's grasp variant (built once)."""
        key = (part, variant)
        if key not in self._frames:
            cand = self.candidates[part]
            assert cand is not None, f"part {part} has no candidates"
            self._frames[key] = variant_frame(self.parts[part], cand.variants[variant])
        return self._frames[key]

    def row(self, part: int, variant: int, config: int) -> int:
        """Return the row of a candidate in its part's :class:`Candidates` (jaw_x etc.)."""
        if part not in self._rows:
            cand = self.candidates[part]
            assert cand is not None, f"part {part} has no candidates"
            pairs = zip(cand.variant.tolist(), cand.config.tolist(), strict=True)
            self._rows[part] = {pair: r for r, pair in enumerate(pairs)}
        return self._rows[part][variant, config]


class Verifier(ABC):
    """One lazy check of candidates.

    Class attributes
    ----------------
    name : str
        Its key in a plan's timings.
    step : str
        The key its refusals are counted under in a part's ``reasons``.
    codes : tuple of str
        Every reason code it answers with.
    """

    name: str = ""
    step: str = ""
    codes: tuple = ()

    def __init__(self, pool: CandidatePool):
        self.pool = pool

    @abstractmethod
    def check(self, part: int, variant: int, configs: np.ndarray) -> list:
        """Return, per configuration, ``""`` where the candidate passes, else a reason code.

        Parameters
        ----------
        part : int
            Index into the pool's parts.
        variant : int
            Index into the part's grasp variants.
        configs : (k,) int
            Indices into the pool's chains, each a candidate of that part and variant.
        """


class CollisionVerifier(Verifier):
    """The whole motion swept through FCL: descent at the pre-grasp opening, then closing."""

    name = "collisions"
    step = "motion"
    codes = ("descent", "closing")

    def check(self, part: int, variant: int, configs: np.ndarray) -> list:
        """See :meth:`Verifier.check`."""
        pool = self.pool
        placed = place(
            pool.chains.subset(np.asarray(configs, dtype=np.int64)),
            pool.frame(part, variant),
            pool.gripper,
            pool.settings,
            collide=True,
        )
        return ["" if r == 0 else PLACEMENT_RULES[int(r) - 1] for r in placed.reason]


VerifierFactory = Callable[[CandidatePool], Verifier]
"""A verifier class (or any callable making a verifier for a pool)."""

VERIFIERS: tuple = (CollisionVerifier,)
"""The verifiers every plan uses by default, in the order they are asked."""


class VerifierChain:
    """Asks each verifier in turn, only about what those before it passed; caches verdicts.

    Parameters
    ----------
    pool : CandidatePool
    verifiers : sequence of VerifierFactory
        Default :data:`VERIFIERS`.
    """

    def __init__(self, pool: CandidatePool, verifiers: Sequence[VerifierFactory] = VERIFIERS):
        self.pool = pool
        self.verifiers = [make(pool) for make in verifiers]
        self.cache: dict[tuple[int, int, int], tuple[int, str]] = {}
        """``(part, variant, config) -> (verifier index or -1, reason code or "")``."""
        self.seconds = {v.name: 0.0 for v in self.verifiers}

    def check(self, part: int, variant: int, configs) -> np.ndarray:
        """Return whether each candidate passes every verifier, (k,) bool."""
        configs = [int(c) for c in np.asarray(configs, dtype=np.int64).ravel()]
        todo = list(dict.fromkeys(c for c in configs if (part, variant, c) not in self.cache))
        for k, verifier in enumerate(self.verifiers):
            if not todo:
                break
            start = time.perf_counter()
            codes = verifier.check(part, variant, np.array(todo, dtype=np.int64))
            self.seconds[verifier.name] += time.perf_counter() - start
            passed = []
            for c, code in zip(todo, codes, strict=True):
                if code:
                    if code not in verifier.codes:
                        raise ValueError(f"{verifier.name} answered the unknown code {code!r}")
                    self.cache[part, variant, c] = (k, code)
                else:
                    passed.append(c)
            todo = passed
        for c in todo:
            self.cache[part, variant, c] = (-1, "")
        return np.array([self.cache[part, variant, c][1] == "" for c in configs], dtype=bool)

    def reason(self, part: int, variant: int, config: int) -> str:
        """Return the reason code a checked candidate was refused with, or ``""``."""
        return self.cache[part, variant, config][1]

    def failures(self) -> dict:
        """Return the refusals per part: ``{part: {step: {code: candidates}}}``."""
        out: dict[int, dict[str, dict[str, int]]] = {}
        for (p, _v, _c), (k, code) in self.cache.items():
            if code:
                counts = out.setdefault(p, {}).setdefault(self.verifiers[k].step, {})
                counts[code] = counts.get(code, 0) + 1
        return out

    def refused_configs(self) -> dict:
        """Return, per (part, config), the reason code of its first refused candidate."""
        out: dict[tuple[int, int], str] = {}
        for (p, _v, c), (_k, code) in self.cache.items():
            if code:
                out.setdefault((p, c), code)
        return out

    @property
    def total_seconds(self) -> float:
        """Seconds spent in every verifier."""
        return float(sum(self.seconds.values()))
