"""Results of grasp simulations: one record per case, one per part (plan.json ``simulation``).

A part's ``simulation`` entry of plan.json (:meth:`PartSimulation.to_dict`)::

    {"status": "simulated" | "failed", "reason": str, "verdict": "holds" | "slips" |
     "drops" | "unstable" | "failed",
     "engine": {"name": "mujoco", "version": "4.0.1"}, "timestep": s, "seconds": s,
     "file_sha256": str, "decomposition": {...}, "settings": {...}, "thresholds": {...},
     "cases": {name: {"force", "mu", "offset", "loads", "verdict", "reason",
                      "slip_mm", "slip_deg", "final_slip_mm", "final_slip_deg",
                      "phases": {phase: [mm, deg]}, "pads_touch", "other_contacts": [...],
                      "finger_contacts": [...],
                      "steps", "simulated_seconds", "seconds"}},
     "robustness": {"position_mm": x, "rotation_deg": x, "held": [...], "tested": [...]}}

Every verdict follows from the measurements and thresholds stored beside it
(:func:`~fingerplan.physics.check.check_simulation` verifies that).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["VERDICTS", "CaseResult", "PartSimulation", "Trace"]

VERDICTS = ("holds", "slips", "drops", "unstable", "failed")
"""Verdicts of a case: the first three measured, ``unstable`` when the simulation blew up,
``failed`` when it could not run."""


def _r(value, digits=6):
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


@dataclass(frozen=True, eq=False, slots=True)
class Trace:
    """The part's slip over time in one case (for plots; not stored in plan.json).

    Attributes
    ----------
    time : (n,) float
        s.
    slip_mm : (n,) float
        Translation of the part's centre of mass relative to the fingertips since the jaws
        closed, mm (0 before).
    slip_deg : (n,) float
        Rotation since then, degrees.
    phase : (n,) int
        Index into ``phases``.
    phases : tuple of str
    """

    time: np.ndarray
    slip_mm: np.ndarray
    slip_deg: np.ndarray
    phase: np.ndarray
    phases: tuple

    def __post_init__(self):
        for name, dtype in (("time", float), ("slip_mm", float), ("slip_deg", float),
                            ("phase", np.int16)):  # fmt: skip
            array = np.array(getattr(self, name), dtype=dtype)
            array.setflags(write=False)
            object.__setattr__(self, name, array)


@dataclass(frozen=True, eq=False, slots=True)
class CaseResult:
    """What one simulated case measured, and its verdict.

    Attributes
    ----------
    name : str
    case : dict
        The case's definition (force N, mu, offset, loads).
    verdict : str
        One of :data:`VERDICTS`.
    reason : str
        Why, in words (the measurement against its threshold, or what went wrong).
    slip_mm, slip_deg : float
        Largest translation (mm) and rotation (degrees) of the part relative to the
        fingertips from the end of closing to the end (NaN when it did not run).
    final_slip_mm, final_slip_deg : float
        The same at the end.
    phases : dict
        ``{phase: (slip_mm, slip_deg)}``, the largest in each phase after closing.
    pads_touch : bool
        Both pads touch the part at the end.
    other_contacts : tuple of dict
        Contacts of the part with anything but the pads' faces (the table only after the
        lift; a pad's edge or end face named ``"<pad> (edge)"``, a pad contact pulling the
        part into the pad ``"<pad> (reversed)"``): ``{"with": geom name, "phases": [...],
        "max_force": N}``.
    finger_contacts : tuple of dict
        Contacts of the fingers with the table, in the same form.
    rest : dict
        ``{phase: (mm/s, deg/s)}``: how fast the part still moved relative to the gripper
        at the end of each load's dwell (the load fully on) and at the end of the hold.
    steps : int
    simulated_seconds, seconds : float
        Simulated and wall time.
    trace : Trace or None
    """

    name: str
    case: dict
    verdict: str
    reason: str
    slip_mm: float = float("nan")
    slip_deg: float = float("nan")
    final_slip_mm: float = float("nan")
    final_slip_deg: float = float("nan")
    phases: dict = field(default_factory=dict)
    pads_touch: bool = False
    other_contacts: tuple = ()
    finger_contacts: tuple = ()
    rest: dict = field(default_factory=dict)
    steps: int = 0
    simulated_seconds: float = 0.0
    seconds: float = 0.0
    trace: Trace | None = None

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"unknown verdict {self.verdict!r}")

    @property
    def holds(self) -> bool:
        """Whether the case held."""
        return self.verdict == "holds"

    @property
    def rest_mm_s(self) -> float:
        """The fastest the part still moved at the end of a load or the hold, mm/s."""
        return max((v[0] for v in self.rest.values()), default=float("nan"))

    @property
    def rest_deg_s(self) -> float:
        """The fastest it still turned then, deg/s."""
        return max((v[1] for v in self.rest.values()), default=float("nan"))

    def to_dict(self) -> dict:
        """Return the case's entry of plan.json's ``simulation.cases``."""
        return {
            **self.case,
            "verdict": self.verdict,
            "reason": self.reason,
            "slip_mm": _r(self.slip_mm),
            "slip_deg": _r(self.slip_deg),
            "final_slip_mm": _r(self.final_slip_mm),
            "final_slip_deg": _r(self.final_slip_deg),
            "phases": {k: [_r(a), _r(b)] for k, (a, b) in self.phases.items()},
            "rest": {k: [_r(a), _r(b)] for k, (a, b) in self.rest.items()},
            "pads_touch": bool(self.pads_touch),
            "other_contacts": [dict(c) for c in self.other_contacts],
            "finger_contacts": [dict(c) for c in self.finger_contacts],
            "steps": int(self.steps),
            "simulated_seconds": _r(self.simulated_seconds, 4),
            "seconds": _r(self.seconds, 4),
        }


@dataclass(frozen=True, eq=False, slots=True)
class PartSimulation:
    """Every simulated case of one part, and the part's verdict.

    Attributes
    ----------
    name : str
    status : str
        ``"simulated"`` or ``"failed"`` (the input could not be simulated).
    reason : str
        Why it failed, or ``""``.
    verdict : str
        The nominal case's verdict (``"failed"`` when it did not run).
    cases : tuple of CaseResult
    engine : dict
        ``{"name": "mujoco", "version": ...}``.
    timestep : float
        s.
    seconds : float
        Wall time of all cases and the decomposition.
    file_sha256 : str
    decomposition : dict
        Method, pieces, volume error, seconds, cached.
    settings : dict
        The :class:`~.settings.PhysicsSettings` used.
    thresholds : dict
    robustness : dict
        The largest placement errors it held under (see :func:`robustness`).
    """

    name: str
    status: str
    reason: str
    verdict: str
    cases: tuple = ()
    engine: dict = field(default_factory=dict)
    timestep: float = 0.0
    seconds: float = 0.0
    file_sha256: str = ""
    decomposition: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    thresholds: dict = field(default_factory=dict)
    robustness: dict = field(default_factory=dict)

    def case(self, name: str) -> CaseResult:
        """Return a case by name."""
        for c in self.cases:
            if c.name == name:
                return c
        raise KeyError(f"no case {name!r}; simulated: {', '.join(c.name for c in self.cases)}")

    @property
    def holds(self) -> bool:
        """Whether the nominal case held."""
        return self.verdict == "holds"

    def to_dict(self) -> dict:
        """Return the part's ``simulation`` entry of plan.json."""
        return {
            "status": self.status,
            "reason": self.reason,
            "verdict": self.verdict,
            "engine": dict(self.engine),
            "timestep": self.timestep,
            "seconds": round(float(self.seconds), 4),
            "file_sha256": self.file_sha256,
            "decomposition": dict(self.decomposition),
            "settings": dict(self.settings),
            "thresholds": dict(self.thresholds),
            "cases": {c.name: c.to_dict() for c in self.cases},
            "robustness": dict(self.robustness),
        }


def robustness(cases, offsets: dict) -> dict:
    """Return the largest placement errors under which the grasp still held.

    Parameters
    ----------
    cases : sequence of CaseResult
    offsets : dict
        ``{case name: (dy, dz, rx_deg)}`` of the placement cases.

    Returns
    -------
    dict
        ``position_mm``: the largest ``|dy|`` or ``|dz|`` such that every tested position
        error up to it held (0 if the smallest did not, None if none was tested);
        ``rotation_deg`` likewise for ``|rx|``; ``held`` and ``tested``: case names.
    """
    by_name = {c.name: c for c in cases}
    tested = [n for n in offsets if n in by_name]
    held = [n for n in tested if by_name[n].holds]

    def largest(kind):
        levels = {}
        for n in tested:
            dy, dz, rx = offsets[n]
            size = max(abs(dy), abs(dz)) if kind == "position" else abs(rx)
            if size == 0 or (kind == "position") != (rx == 0):
                continue
            levels.setdefault(size, []).append(by_name[n].holds)
        if not levels:
            return None  # not tested
        best = 0.0
        for size in sorted(levels):
            if not all(levels[size]):
                break
            best = size
        return best

    return {
        "position_mm": largest("position"),
        "rotation_deg": largest("rotation"),
        "held": held,
        "tested": tested,
    }
