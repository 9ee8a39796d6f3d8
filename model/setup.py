"""Setup times from MTM building blocks: what a changeover of the fingers takes, in seconds.

A finger is a stack from the gripper adapter (the base, which stays on the jaw) to the
fingertip. Each module sits on the pins of the module below it and is held there by the
locking bolt of its input interface (paper section 2: the SCHUNK BSWS quick-change jaw
system). A fitter rebuilds a finger from one module sequence to another with a handful of
manual operations, each a list of MTM-1 building blocks (reach, grasp, move, position, apply
pressure, turn, disengage, release) whose times in TMU (1 TMU = 0.036 s) the kit file states
in its ``[setup]`` table:

``loosen_bolt``, ``tighten_bolt``
    the locking bolt of one joint;
``remove_module``
    take a module off its pins, with whatever is mounted on it as one piece, and put it
    down;
``mount_module``
    take a module (or a piece set aside) and set it on the pins;
``turn_module``, ``turn_module_half``
    lift a module off its pins, turn it a quarter or half turn about the interface axis
    into another mounting orientation, and set it back (modules a kit declares
    ``turnable``: one body whose mounting orientations are different modules of the kit);
``change_insert``
    change the fingertip's insert.

A changeover works up each finger from the adapter: a module both sequences have in the same
place is kept; one that is to become another orientation of the same body is turned, with
what is on it; a run of modules is replaced by another, with the rest of the stack, which
both sequences share (at least the fingertip), lifted off at its joint as one piece and set
back on: the run is removed from the top down, the new one mounted from the bottom up. The
least time over every such series is found by dynamic programming, on each finger (the left
finger uses the mirror of every module).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .errors import CatalogError

if TYPE_CHECKING:  # pragma: no cover
    from .records import Kit

__all__ = [
    "TMU_SECONDS",
    "OPERATIONS",
    "BOLT_SIDES",
    "SetupTable",
    "SetupStep",
    "Changeover",
    "SetupTimes",
    "turn_quarters",
]

TMU_SECONDS = 0.036
"""One time measurement unit: 1e-5 hours (MTM-1)."""

OPERATIONS = {
    "loosen_bolt": "loosen the locking bolt of a joint",
    "tighten_bolt": "tighten the locking bolt of a joint",
    "remove_module": "take a module (with what is mounted on it) off its pins and put it down",
    "mount_module": "take a module (or a piece set aside) and set it on the pins",
    "turn_module": "lift a module off its pins, turn it a quarter turn, set it back",
    "turn_module_half": "lift a module off its pins, turn it a half turn, set it back",
    "change_insert": "change the fingertip's insert",
}
"""Every manual operation a setup table must state as a list of MTM blocks."""

BOLT_SIDES = ("+x", "-x", "+y", "-y")
"""Sides of a module's input interface (in its frame A) the locking bolt may be on."""

COST_UNITS_PER_TMU = 100
"""Setup orders are compared in integer hundredths of a TMU (exact sums)."""


@dataclass(frozen=True, eq=False, slots=True)
class SetupTable:
    """MTM-1 building blocks and the manual operations of a changeover made of them.

    Attributes
    ----------
    blocks : mapping
        MTM code (``"R10B"``) -> time in TMU.
    operations : mapping
        Operation (every key of :data:`OPERATIONS`) -> tuple of MTM codes, in order.
    motions : mapping
        MTM code -> what the block is, in words (optional per code).
    turnable : tuple of tuple of str
        Groups of modules that are one body in different mounting orientations (each
        turned about its input interface's z axis from the others).
    bolt_side : str
        Side of a module's input interface the locking bolt is on, in frame A (``"+y"``).
    source : str
        Where the block values come from.
    assumed : tuple of str
        Keys of the ``[setup]`` table whose values are assumed.
    path : str
        The file the table was read from (a kit file or a setup file).
    """

    blocks: Mapping[str, float]
    operations: Mapping[str, tuple]
    motions: Mapping[str, str] = field(default_factory=dict)
    turnable: tuple = ()
    bolt_side: str = "+y"
    source: str = ""
    assumed: tuple = ()
    path: str = ""

    def __post_init__(self):
        where = "setup"
        blocks = {}
        for code, tmu in dict(self.blocks).items():
            if isinstance(tmu, bool) or not isinstance(tmu, (int, float)):
                raise CatalogError(f"block {code!r} must be a number of TMU, got {tmu!r}", where)
            if not (math.isfinite(tmu) and 0 <= tmu <= 1e6):
                raise CatalogError(f"block {code!r} must be a TMU value >= 0, got {tmu!r}", where)
            blocks[str(code)] = float(tmu)
        operations = {}
        for name in OPERATIONS:
            if name not in self.operations:
                raise CatalogError(f"operation {name!r} is missing ({OPERATIONS[name]})", where)
        for name, codes in dict(self.operations).items():
            if name not in OPERATIONS:
                known = ", ".join(OPERATIONS)
                raise CatalogError(f"unknown operation {name!r}; known are {known}", where)
            codes = tuple(codes)
            for code in codes:
                if code not in blocks:
                    raise CatalogError(
                        f"operation {name!r} uses block {code!r}, which is not in the blocks",
                        where,
                    )
            operations[name] = codes
        if self.bolt_side not in BOLT_SIDES:
            raise CatalogError(
                f"bolt_side must be one of {', '.join(BOLT_SIDES)}, got {self.bolt_side!r}", where
            )
        object.__setattr__(self, "blocks", blocks)
        object.__setattr__(self, "operations", operations)
        object.__setattr__(self, "motions", dict(self.motions))
        object.__setattr__(self, "turnable", tuple(tuple(g) for g in self.turnable))
        object.__setattr__(self, "assumed", tuple(self.assumed))

    def tmu(self, operation: str) -> float:
        """Time of one operation, TMU."""
        return float(sum(self.blocks[code] for code in self.operations[operation]))

    def seconds(self, operation: str) -> float:
        """Time of one operation, s."""
        return self.tmu(operation) * TMU_SECONDS

    def units(self, operation: str) -> int:
        """Time of one operation in integer hundredths of a TMU (for exact sums)."""
        return int(round(self.tmu(operation) * COST_UNITS_PER_TMU))


@dataclass(frozen=True, eq=False, slots=True)
class SetupStep:
    """One manual operation on one finger.

    Attributes
    ----------
    finger : {"right", "left"}
    operation : str
        A key of :data:`OPERATIONS`.
    module : str
        The module operated on (the lowest of a piece lifted as one).
    carried : tuple of str
        Modules mounted on it that move with it (the piece above), bottom up.
    on : str
        The module it sits on, or is taken from or set on (its joint).
    becomes : str
        For a turn: the module (mounting orientation) it is turned into.
    """

    finger: str
    operation: str
    module: str
    carried: tuple = ()
    on: str = ""
    becomes: str = ""


@dataclass(frozen=True, eq=False, slots=True)
class Changeover:
    """The manual operations that rebuild both fingers from one configuration to another.

    Attributes
    ----------
    source, target : tuple of str
        Right-finger module sequences (base and tip excluded); ``source`` is None for a
        build from the bare adapters.
    steps : tuple of SetupStep
        In the order a fitter does them: the right finger, then the left.
    operations : dict
        Operation -> how many times it is done.
    tmu, seconds : float
        Total time.
    units : int
        Total time in hundredths of a TMU (exact; what setup orders compare).
    """

    source: tuple | None
    target: tuple
    steps: tuple
    operations: Mapping[str, int]
    tmu: float
    seconds: float
    units: int


def turn_quarters(a, b) -> int | None:
    """Return the quarter turns q (1..3) about z that make module ``a`` into ``b``, or None.

    ``b`` is ``a`` turned by ``q * 90`` degrees about the z axis of its input interface when
    its box, output position and output rotation are ``a``'s turned so.
    """
    for q in (1, 2, 3):
        c, s = ((0, 1), (-1, 0), (0, -1))[q - 1]
        turn = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        lo, hi = a.box[[0, 2, 4]], a.box[[1, 3, 5]]
        corners = np.array(np.meshgrid(*zip(lo, hi, strict=True), indexing="ij"))
        corners = corners.reshape(3, -1).T @ turn.T
        box = np.stack([corners.min(0), corners.max(0)], axis=1).ravel()
        if (
            np.allclose(box, b.box, atol=1e-9)
            and np.allclose(turn @ a.output_position, b.output_position, atol=1e-9)
            and np.array_equal(turn @ a.output_rotation @ turn.T, b.output_rotation)
        ):
            return q
    return None


def check_turnable(kit: Kit, groups: Sequence) -> None:
    """Check that each turnable group names the kit's modules, each a turn of the others.

    Raises
    ------
    CatalogError
    """
    by_name = {m.name: m for m in kit.modules}
    seen: set = set()
    for group in groups:
        for name in group:
            if name not in by_name:
                raise CatalogError(
                    f"turnable names {name!r}, which is not a module of the kit "
                    f"({', '.join(by_name)})",
                    "setup",
                )
            if name in seen:
                raise CatalogError(f"turnable names {name!r} in more than one group", "setup")
            seen.add(name)
        first = by_name[group[0]]
        for name in group[1:]:
            if turn_quarters(first, by_name[name]) is None:
                raise CatalogError(
                    f"turnable: {name} is not {first.name} turned about its input interface "
                    "(box, output position and rotation must match a quarter, half or "
                    "three-quarter turn)",
                    "setup",
                )


class SetupTimes:
    """Changeovers of one kit with one setup table, cached per pair of sequences.

    Parameters
    ----------
    kit : Kit
    table : SetupTable
    """

    def __init__(self, kit: Kit, table: SetupTable):
        self.kit = kit
        self.table = table
        by_name = {m.name: m for m in kit.modules}
        self._turn: dict = {}
        for group in table.turnable:
            for a in group:
                for b in group:
                    if a != b:
                        self._turn[a, b] = turn_quarters(by_name[a], by_name[b])
        self._mirror = {m.name: m.mirror for m in kit.modules}
        self._tmu = {op: table.tmu(op) for op in OPERATIONS}
        self._units = {op: table.units(op) for op in OPERATIONS}
        self._cache: dict = {}
        self._units_cache: dict = {}

    def _turn_operation(self, a: str, b: str) -> str | None:
        q = self._turn.get((a, b))
        if q is None:
            return None
        return "turn_module_half" if q == 2 else "turn_module"

    def _plan(self, a: tuple, b: tuple) -> tuple:
        """Solve the rebuild of one finger from stack ``a`` to ``b`` by dynamic programming.

        State ``(i, j)``: ``old[:i]`` stands as ``new[:j]`` (kept or turned), the rest is to
        do. Choices: keep ``old[i]``; turn it in place with what is on it; or lift the piece
        ``old[p:]`` off, take ``old[i:p]`` off, mount ``new[j:q]`` and set the piece back,
        its bottom module in the orientation ``new[q]`` (the same module, or a turn of it),
        then go on from ``(p + 1, q + 1)``. The lifts are found for every ``(i, j)`` at once
        from suffix minima (their time is linear in ``p`` and ``q``).

        Returns
        -------
        (best, old, new)
            ``best[i, j] = (units, steps, choice)``, the least (time, then number of steps).
        """
        tip = self.kit.tip.name
        old, new = (*a, tip), (*b, tip)
        n, m = len(old), len(new)
        u = self._units
        loosen, tighten = u["loosen_bolt"], u["tighten_bolt"]
        off, on = loosen + u["remove_module"], u["mount_module"] + tighten
        best: dict = {}
        # lifted[i, j]: least (off * p + on * q + best[p + 1, q + 1]) over p >= i, q >= j with
        # old[p] settable as new[q], as (units, steps, p, q).
        lifted: dict = {}
        infinity = (float("inf"), 0, -1, -1)
        for i in range(n, -1, -1):
            for j in range(m, -1, -1):
                if i == n or j == m:
                    lifted[i, j] = infinity
                    if i == n and j == m:
                        best[i, j] = (0, 0, ("done",))
                    continue
                here = infinity
                if old[i] == new[j] or self._turn_operation(old[i], new[j]) is not None:
                    above = best[i + 1, j + 1]
                    here = (off * i + on * j + above[0], 2 * i + 2 * j + above[1], i, j)
                lifted[i, j] = min(here, lifted[i + 1, j], lifted[i, j + 1])
                if old[i:] == new[j:]:
                    best[i, j] = (0, 0, ("done",))
                    continue
                options: list = []
                if old[i] == new[j]:
                    above = best[i + 1, j + 1]
                    options.append((above[0], above[1], ("keep",)))
                turn = self._turn_operation(old[i], new[j])
                if turn is not None:
                    above = best[i + 1, j + 1]
                    units = loosen + u[turn] + tighten + above[0]
                    options.append((units, 3 + above[1], ("turn", turn)))
                lift = lifted[i, j]
                if lift[2] >= 0:
                    units = off + on + lift[0] - off * i - on * j
                    steps = 4 + lift[1] - 2 * i - 2 * j
                    options.append((units, steps, ("lift", lift[2], lift[3])))
                best[i, j] = min(options, key=lambda o: (o[0], o[1]))
        return best, old, new

    def _finger(self, finger: str, a: tuple, b: tuple) -> list:
        """Return the cheapest operations that rebuild one finger from stack ``a`` to ``b``."""
        best, old, new = self._plan(a, b)
        base = self.kit.base.name
        steps: list = []
        i = j = 0
        while best[i, j][2][0] != "done":
            choice = best[i, j][2]
            below = (base, *new[:j])[-1]  # kept or turned into new[j - 1]
            if choice[0] == "keep":
                i, j = i + 1, j + 1
            elif choice[0] == "turn":
                steps += [
                    SetupStep(finger, "loosen_bolt", old[i], on=below),
                    SetupStep(finger, choice[1], old[i], old[i + 1 :], below, new[j]),
                    SetupStep(finger, "tighten_bolt", new[j], on=below),
                ]
                i, j = i + 1, j + 1
            else:
                p, q = choice[1], choice[2]
                steps += self._lift(finger, below, old[p:], old[i:p], new[j:q], new[q])
                i, j = p + 1, q + 1
        return steps

    def _finger_units(self, a: tuple, b: tuple) -> tuple:
        """Return (units, steps) of :meth:`_finger`'s choice, without building the steps."""
        best, _, _ = self._plan(a, b)
        return best[0, 0][:2]

    @staticmethod
    def _lift(finger, below, piece, gone, come, becomes) -> list:
        """Lift the piece, take the old run off, mount the new one, set the piece back."""
        steps = []
        under = (below, *gone)[-1]
        steps.append(SetupStep(finger, "loosen_bolt", piece[0], on=under))
        steps.append(SetupStep(finger, "remove_module", piece[0], piece[1:], under))
        for k in range(len(gone) - 1, -1, -1):
            on = (below, *gone[:k])[-1]
            steps.append(SetupStep(finger, "loosen_bolt", gone[k], on=on))
            steps.append(SetupStep(finger, "remove_module", gone[k], on=on))
        for k, module in enumerate(come):
            on = (below, *come[:k])[-1]
            steps.append(SetupStep(finger, "mount_module", module, on=on))
            steps.append(SetupStep(finger, "tighten_bolt", module, on=on))
        top = (below, *come)[-1]
        turned = "" if becomes == piece[0] else becomes
        steps.append(SetupStep(finger, "mount_module", piece[0], piece[1:], top, turned))
        steps.append(SetupStep(finger, "tighten_bolt", becomes, on=top))
        return steps

    def _build(self, finger: str, b: tuple) -> list:
        stack = (self.kit.base.name, *b, self.kit.tip.name)
        steps = []
        for k in range(1, len(stack)):
            steps.append(SetupStep(finger, "mount_module", stack[k], on=stack[k - 1]))
            steps.append(SetupStep(finger, "tighten_bolt", stack[k], on=stack[k - 1]))
        return steps

    def _mirrored(self, sequence: tuple) -> tuple:
        return tuple(self._mirror[m] for m in sequence)

    def _record(self, source, target, steps) -> Changeover:
        operations = {op: 0 for op in OPERATIONS}
        for step in steps:
            operations[step.operation] += 1
        tmu = float(sum(self._tmu[op] * n for op, n in operations.items()))
        units = int(sum(self._units[op] * n for op, n in operations.items()))
        return Changeover(
            source=source,
            target=target,
            steps=tuple(steps),
            operations={op: n for op, n in operations.items() if n},
            tmu=tmu,
            seconds=tmu * TMU_SECONDS,
            units=units,
        )

    def changeover(self, a, b, inserts: tuple | None = None) -> Changeover:
        """Return the operations and time that change both fingers from ``a`` to ``b``.

        Parameters
        ----------
        a, b : sequence of str
            Right-finger module names, base and tip excluded.
        inserts : (str, str), optional
            The fingertip inserts of ``a`` and ``b``; where they differ, both fingers get
            ``change_insert``.
        """
        a, b = tuple(a), tuple(b)
        key = (a, b, inserts)
        if key not in self._cache:
            steps = self._finger("right", a, b)
            steps += self._finger("left", self._mirrored(a), self._mirrored(b))
            if inserts is not None and inserts[0] != inserts[1]:
                tip = self.kit.tip.name
                steps += [SetupStep(f, "change_insert", tip) for f in ("right", "left")]
            self._cache[key] = self._record(a, b, steps)
        return self._cache[key]

    def build(self, b) -> Changeover:
        """Return the operations and time that build both fingers of ``b`` on bare adapters."""
        b = tuple(b)
        key = (None, b, None)
        if key not in self._cache:
            steps = self._build("right", b) + self._build("left", self._mirrored(b))
            self._cache[key] = self._record(None, b, steps)
        return self._cache[key]

    def units(self, a, b) -> int:
        """Time of the changeover from ``a`` to ``b`` in hundredths of a TMU.

        The same least time as :meth:`changeover` finds, without building its steps (for
        the many pairs an optimiser compares).
        """
        a, b = tuple(a), tuple(b)
        key = (a, b)
        if key not in self._units_cache:
            right = self._finger_units(a, b)
            left = self._finger_units(self._mirrored(a), self._mirrored(b))
            self._units_cache[key] = right[0] + left[0]
        return self._units_cache[key]
