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
    "SimulationVerifier",
    "OPTIONAL_VERIFIERS",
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
    executor : str
        Where a verifier may spread its work (see :mod:`fingerplan.executors`).
    """

    parts: Sequence[PartGrasps]
    candidates: Sequence[Candidates | None]
    chains: Chains
    gripper: Gripper
    settings: Settings
    executor: str = "local"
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

    def check_many(self, groups) -> list:
        """Check several groups at once: ``[(part, variant, configs)] -> [[code]]``.

        The default asks :meth:`check` group by group; a verifier that can spread a batch
        over workers overrides it.
        """
        return [list(self.check(p, v, configs)) for p, v, configs in groups]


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


class SimulationVerifier(Verifier):
    """The candidate's grasp simulated in MuJoCo at the gripper's force (the ``nominal`` case).

    A candidate whose part slips or drops, whose simulation goes unstable or cannot run
    (a failed decomposition, a part file changed since it was prepared) is refused; the
    plan then holds only grasps that hold in simulation. The cell is the candidate's own
    grip as plan.json would state it (:func:`fingerplan.simulate.candidate_cell`), so
    the final plan's simulation of the same grasp is the same simulation. Used with
    ``Settings(simulate="reject")``; a large batch is spread over the pool's executor.
    """

    name = "simulation"
    step = "simulation"
    codes = (
        "slips_in_simulation",
        "drops_in_simulation",
        "unstable_in_simulation",
        "not_simulated",
    )

    VERDICT_CODES = {
        "holds": "",
        "slips": "slips_in_simulation",
        "drops": "drops_in_simulation",
        "unstable": "unstable_in_simulation",
        "failed": "not_simulated",
    }
    """The nominal case's verdict -> the reason code of a refusal."""

    SPREAD = 8
    """Batches of at least this many candidates go to the pool's executor."""

    def __init__(self, pool: CandidatePool):
        super().__init__(pool)
        self._meshes: dict = {}
        """Part -> (mesh, sha256) in its file frame, or the CellError reading it gave."""

    def check(self, part: int, variant: int, configs: np.ndarray) -> list:
        """See :meth:`Verifier.check`."""
        return self.check_many([(part, variant, configs)])[0]

    def _mesh(self, part: int):
        from fingerplan.physics.cell import CellError
        from fingerplan.simulate import prepared_mesh

        if part not in self._meshes:
            try:
                self._meshes[part] = prepared_mesh(self.pool.parts[part], self.pool.settings)
            except CellError as error:
                self._meshes[part] = error
        return self._meshes[part]

    def check_many(self, groups) -> list:
        """See :meth:`Verifier.check_many`: one nominal simulation per candidate."""
        from fingerplan.physics.cell import CellError
        from fingerplan.simulate import candidate_cell, simulate_nominal

        pool = self.pool
        cells: list = []
        slots = []
        for p, v, configs in groups:
            items: list = []
            for c in np.asarray(configs, dtype=np.int64).tolist():
                mesh = self._mesh(p)
                try:
                    if isinstance(mesh, CellError):
                        raise mesh
                    cells.append(candidate_cell(pool, p, v, int(c), *mesh))
                except CellError:
                    items.append(None)  # its part file cannot be read as it was planned
                    continue
                items.append(len(cells) - 1)
            slots.append(items)
        # A few candidates run here; a batch is worth spreading over the workers.
        executor = pool.executor if len(cells) >= self.SPREAD else "local"
        verdicts = simulate_nominal(cells, executor=executor)
        missing = self.VERDICT_CODES["failed"]
        return [
            [missing if k is None else self.VERDICT_CODES[verdicts[k]] for k in items]
            for items in slots
        ]


VerifierFactory = Callable[[CandidatePool], Verifier]
"""A verifier class (or any callable making a verifier for a pool)."""

VERIFIERS: tuple = (CollisionVerifier,)
"""The verifiers every plan uses by default, in the order they are asked."""

OPTIONAL_VERIFIERS: tuple = (SimulationVerifier,)
"""Verifiers a setting adds (``simulate="reject"``); their codes are known to every check."""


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
        return self.check_many([(part, variant, configs)])[0]

    def check_many(self, groups) -> list:
        """Check several ``(part, variant, configs)`` groups; return a (k,) bool per group.

        Each verifier is asked once about everything the ones before it passed, so a
        verifier that spreads a batch over workers sees the whole batch.
        """
        asked = [
            (int(p), int(v), [int(c) for c in np.asarray(configs, dtype=np.int64).ravel()])
            for p, v, configs in groups
        ]
        todo = [
            (p, v, list(dict.fromkeys(c for c in configs if (p, v, c) not in self.cache)))
            for p, v, configs in asked
        ]
        todo = [(p, v, configs) for p, v, configs in todo if configs]
        for k, verifier in enumerate(self.verifiers):
            if not todo:
                break
            start = time.perf_counter()
            answers = verifier.check_many(
                [(p, v, np.array(configs, dtype=np.int64)) for p, v, configs in todo]
            )
            self.seconds[verifier.name] += time.perf_counter() - start
            left = []
            for (p, v, configs), codes in zip(todo, answers, strict=True):
                passed = []
                for c, code in zip(configs, codes, strict=True):
                    if code:
                        if code not in verifier.codes:
                            raise ValueError(
                                f"{verifier.name} answered the unknown code {code!r}"
                            )
                        self.cache[p, v, c] = (k, code)
                    else:
                        passed.append(c)
                if passed:
                    left.append((p, v, passed))
            todo = left
        for p, v, configs in todo:
            for c in configs:
                self.cache[p, v, c] = (-1, "")
        return [
            np.array([self.cache[p, v, c][1] == "" for c in configs], dtype=bool)
            for p, v, configs in asked
        ]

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
