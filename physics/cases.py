"""Simulating a plan's part: the standard cases, the part's verdict, and the threshold force.

The standard cases of a gripped part (:func:`standard_cases`):

* ``nominal``: the gripper's force (``force_max`` of the plan's gripper) at the plan's mu;
* ``required``: the plan's ``required_force`` (the force the holding program says resists
  ``safety`` times the weight in every direction) at the plan's mu;
* ``friction``: the gripper's force at ``friction_factor`` (default 0.5) times mu;
* ``y+1``, ``y-1``, ``z+1``, ``z-1``, ``rx+2``, ``rx-2``: the gripper's force with the part
  placed off its nominal pose by the position error (mm) along y or z, or the rotation
  error (degrees) about x; the largest errors under which every such case held are the
  grasp's ``robustness``.

:func:`simulate_part` runs the cases of one part entry of plan.json and never raises for
the part's own problems: a missing or changed part file, a failed decomposition or a
simulation that blew up are that part's ``failed`` or ``unstable`` verdict with the reason.
:func:`threshold_force` finds the least gripping force that holds by bisection.
:func:`holds_in_simulation` is the one-call verdict a planner can use to verify a candidate
grasp lazily.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import mujoco

from .cell import Cell, CellError, read_cell
from .decompose import DecompositionError, DecompositionSettings, decompose
from .model import Case
from .records import PartSimulation, robustness
from .run import run_case
from .settings import PhysicsSettings, Thresholds

__all__ = [
    "CASES",
    "Threshold",
    "engine",
    "holds_in_simulation",
    "simulate_cell",
    "simulate_part",
    "standard_cases",
    "threshold_force",
]

CASES = ("nominal", "required", "friction", "placement")
"""Groups of standard cases; ``placement`` stands for the six placement errors."""


def engine() -> dict:
    """Return the physics engine's name and version (for plan.json)."""
    return {"name": "mujoco", "version": mujoco.__version__}


def _placement_name(axis: str, value: float) -> str:
    return f"{axis}{'+' if value > 0 else '-'}{abs(value):g}"


def standard_cases(
    cell: Cell,
    which=CASES,
    *,
    force: float | None = None,
    friction_factor: float = 0.5,
    position_mm=(1.0,),
    rotation_deg=(2.0,),
) -> tuple[tuple, dict]:
    """Return a part's standard cases and the placement errors of the placement cases.

    Parameters
    ----------
    cell : Cell
    which : sequence of str
        Groups from :data:`CASES`.
    force : float, optional
        The nominal gripping force, N (default: the gripper's ``force_max``).
    friction_factor : float
        mu of the ``friction`` case over the plan's.
    position_mm, rotation_deg : sequence of float
        Placement error levels; each is tried with both signs.

    Returns
    -------
    cases : tuple of Case
    offsets : dict
        ``{case name: (dy, dz, rx_deg)}`` of the placement cases.
    """
    unknown = set(which) - set(CASES)
    if unknown:
        raise ValueError(f"unknown cases {sorted(unknown)}; use {', '.join(CASES)}")
    nominal = float(cell.force_max if force is None else force)
    cases, offsets = [], {}
    if "nominal" in which:
        cases.append(Case("nominal", nominal, cell.mu))
    if "required" in which:
        cases.append(Case("required", cell.required_force, cell.mu))
    if "friction" in which:
        cases.append(Case("friction", nominal, cell.mu * friction_factor))
    if "placement" in which:
        for level in position_mm:
            for axis, k in (("y", 0), ("z", 1)):
                for sign in (1.0, -1.0):
                    shift = [0.0, 0.0, 0.0]
                    shift[k] = sign * float(level)
                    name = _placement_name(axis, sign * level)
                    cases.append(Case(name, nominal, cell.mu, tuple(shift)))
                    offsets[name] = tuple(shift)
        for level in rotation_deg:
            for sign in (1.0, -1.0):
                offset = (0.0, 0.0, sign * float(level))
                name = _placement_name("rx", sign * level)
                cases.append(Case(name, nominal, cell.mu, offset))
                offsets[name] = offset
    return tuple(cases), offsets


def simulate_cell(
    cell: Cell,
    cases,
    *,
    offsets: dict | None = None,
    settings: PhysicsSettings | None = None,
    thresholds: Thresholds | None = None,
    decomposition: DecompositionSettings | None = None,
    cache=True,
    trace: bool = False,
) -> PartSimulation:
    """Decompose a cell's part and simulate the given cases.

    Returns
    -------
    PartSimulation
        ``failed`` when the decomposition fails; otherwise every case's result and, as the
        part's verdict, the ``nominal`` case's (else the first case's).
    """
    import trimesh

    settings = settings or PhysicsSettings()
    thresholds = thresholds or Thresholds()
    start = time.perf_counter()
    common: dict[str, Any] = {
        "engine": engine(),
        "timestep": settings.timestep,
        "file_sha256": cell.file_sha256,
        "settings": settings.to_dict(),
        "thresholds": thresholds.to_dict(),
    }
    mesh = trimesh.Trimesh(cell.vertices, cell.faces, process=False)
    try:
        pieces = decompose(
            mesh,
            decomposition,
            # one body of a split file: the file's hash would name its other bodies too
            content_hash=(cell.file_sha256 or None) if cell.body is None else None,
            units=cell.units,
            cache=cache,
            where=f"part {cell.name}",
        )
    except DecompositionError as error:
        return PartSimulation(
            cell.name,
            "failed",
            f"convex decomposition failed: {error.message}",
            "failed",
            seconds=time.perf_counter() - start,
            **common,
        )
    results = tuple(
        run_case(cell, pieces.hulls, case, settings, thresholds, trace=trace) for case in cases
    )
    main = next((r for r in results if r.name == "nominal"), results[0] if results else None)
    failed = main is None or main.verdict == "failed"
    return PartSimulation(
        cell.name,
        "failed" if failed else "simulated",
        (main.reason if main is not None else "no case to simulate") if failed else "",
        main.verdict if main is not None else "failed",
        cases=results,
        seconds=time.perf_counter() - start,
        decomposition={**(decomposition or DecompositionSettings()).to_dict(), **pieces.to_dict()},
        robustness=robustness(results, offsets or {}),
        **common,
    )


def simulate_part(
    plan: dict,
    part,
    which=CASES,
    *,
    force: float | None = None,
    settings: PhysicsSettings | None = None,
    thresholds: Thresholds | None = None,
    decomposition: DecompositionSettings | None = None,
    cache=True,
    trace: bool = False,
    kit=None,
    **case_options,
) -> PartSimulation:
    """Simulate one gripped part of a plan through its standard cases.

    Parameters
    ----------
    plan : dict
        plan.json as a dict.
    part : str or dict
        The part's name or its entry of ``plan["parts"]``.
    which : sequence of str
        Case groups (:data:`CASES`).
    force : float, optional
        Nominal gripping force, N (default: the gripper's ``force_max``).
    settings, thresholds, decomposition
    cache : bool or Path
        The decomposition cache (see :func:`~.decompose.decompose`).
    trace : bool
        Keep each case's slip over time.
    kit : Kit, optional
        The plan's kit, loaded once by the caller.
    **case_options
        ``friction_factor``, ``position_mm``, ``rotation_deg`` (see
        :func:`standard_cases`).

    Returns
    -------
    PartSimulation
        Never raises for the part's own problems: they are its ``failed`` status.
    """
    name = part.get("name", "?") if isinstance(part, dict) else str(part)
    settings = settings or PhysicsSettings()
    thresholds = thresholds or Thresholds()
    start = time.perf_counter()
    try:
        cell = read_cell(plan, part, kit=kit)
    except CellError as error:
        return PartSimulation(
            name,
            "failed",
            f"{error.reason}: {error.message}",
            "failed",
            engine=engine(),
            timestep=settings.timestep,
            seconds=time.perf_counter() - start,
            settings=settings.to_dict(),
            thresholds=thresholds.to_dict(),
        )
    cases, offsets = standard_cases(cell, which, force=force, **case_options)
    return simulate_cell(
        cell,
        cases,
        offsets=offsets,
        settings=settings,
        thresholds=thresholds,
        decomposition=decomposition,
        cache=cache,
        trace=trace,
    )


def holds_in_simulation(plan: dict, part, *, force: float | None = None, **options) -> bool:
    """Return whether a part's grasp holds in simulation at the gripper's force.

    The lazy verifier of a candidate: one ``nominal`` case (about 0.3 s once the part's
    decomposition is cached). ``options`` go to :func:`simulate_part`.
    """
    return simulate_part(plan, part, ("nominal",), force=force, **options).holds


@dataclass(frozen=True, eq=False, slots=True)
class Threshold:
    """The least gripping force that holds in simulation, found by bisection.

    Attributes
    ----------
    force : float
        The smallest force tried that held, N (``inf`` if none held).
    below : float
        The largest force tried that did not hold, N (0 if all held).
    required_force : float
        The plan's, N.
    ratio : float
        ``force / required_force``.
    loads : str
        The load profile (see :class:`~.model.Case`).
    runs : int
    seconds : float
    """

    force: float
    below: float
    required_force: float
    ratio: float
    loads: str
    runs: int
    seconds: float

    def to_dict(self) -> dict:
        """Return the result as JSON-ready numbers."""
        return {
            "force": self.force if math.isfinite(self.force) else None,
            "below": self.below,
            "required_force": self.required_force,
            "ratio": self.ratio if math.isfinite(self.ratio) else None,
            "loads": self.loads,
            "runs": self.runs,
            "seconds": round(self.seconds, 3),
        }


def threshold_force(
    plan: dict,
    part,
    *,
    loads: str = "claim",
    mu: float | None = None,
    rel_tol: float = 0.01,
    bracket=(0.5, 2.1),
    max_runs: int = 16,
    settings: PhysicsSettings | None = None,
    thresholds: Thresholds | None = None,
    decomposition: DecompositionSettings | None = None,
    cache=True,
    kit=None,
) -> Threshold:
    """Find the least gripping force under which a part's grasp holds, by bisection.

    The search is geometric, starting from ``bracket`` times the plan's
    ``required_force`` and widening the bracket (by a factor 4 a side) until its ends
    drop and hold; it stops when the ends are within ``rel_tol`` of each other.

    Parameters
    ----------
    plan : dict
    part : str or dict
    loads : str
        ``"claim"`` (default): the plan's own load cases, ``safety`` times the weight along
        +-x, +-y, +-z, so that the result compares with ``required_force`` directly;
        ``"shake"`` or ``"gravity"``.
    mu : float, optional
        Default: the plan's.
    rel_tol : float
    bracket : (2,) float
        Initial bracket as factors of ``required_force``.
    max_runs : int
        Simulations at most.

    Returns
    -------
    Threshold

    Raises
    ------
    CellError, DecompositionError
        When the part cannot be simulated at all.
    """
    import trimesh

    settings = settings or PhysicsSettings()
    thresholds = thresholds or Thresholds()
    start = time.perf_counter()
    cell = read_cell(plan, part, kit=kit)
    pieces = decompose(
        trimesh.Trimesh(cell.vertices, cell.faces, process=False),
        decomposition,
        content_hash=cell.file_sha256 or None,
        units=cell.units,
        cache=cache,
        where=f"part {cell.name}",
    )
    mu = cell.mu if mu is None else float(mu)
    runs = 0

    def holds(force):
        nonlocal runs
        runs += 1
        result = run_case(cell, pieces.hulls, Case("threshold", force, mu, loads=loads),
                          settings, thresholds)  # fmt: skip
        return result.verdict == "holds"

    required = cell.required_force
    lo, hi = (float(f) * required for f in bracket)
    # Widen the bracket until its lower end drops and its upper end holds.
    lo_holds, widened = holds(lo), False
    while lo_holds and runs < max_runs:
        hi, lo, widened = lo, lo / 4, True
        lo_holds = holds(lo)
    if lo_holds:
        hi, lo = lo, 0.0
    else:
        hi_holds = widened or holds(hi)  # a widened upper end is a lower end that held
        while not hi_holds and runs < max_runs:
            lo, hi = hi, hi * 4
            hi_holds = holds(hi)
        if not hi_holds:
            hi = math.inf
    while runs < max_runs and 0 < lo and hi < math.inf and hi / lo > 1 + rel_tol:
        mid = math.sqrt(lo * hi)
        if holds(mid):
            hi = mid
        else:
            lo = mid
    return Threshold(
        force=hi,
        below=lo,
        required_force=required,
        ratio=hi / required if required > 0 else math.inf,
        loads=loads,
        runs=runs,
        seconds=time.perf_counter() - start,
    )
