"""Check a part's recorded simulation (plan.json ``simulation``) without trusting it.

From the record alone: every case's verdict is what its measured slip, rotation and pad
contact give against the recorded thresholds; its largest slip is the largest of its
phases'; the part's verdict is its nominal case's; the robustness follows from the
placement cases' verdicts; the time step is the recorded settings'. With the part file at
hand its sha256 is compared with the recorded one. Optionally (``rerun=True``, with the
plan) the cases are simulated again with the recorded settings and must give the same
verdicts (and, on the same MuJoCo version, the same slips).
"""

from __future__ import annotations

import math
from pathlib import Path

from .records import VERDICTS, robustness
from .settings import PhysicsSettings, Thresholds

__all__ = ["check_simulation", "simulation_problems"]

SLIP_TOL = 1e-5
"""Tolerance on recorded slips (plan.json rounds to 1e-6), mm and degrees."""


class _Recorded:
    """A recorded case seen through the attributes :func:`robustness` reads."""

    def __init__(self, name, verdict):
        self.name, self.verdict = name, verdict

    @property
    def holds(self):
        return self.verdict == "holds"


def _number(value) -> float:
    return float("nan") if value is None else float(value)


def check_simulation(part: dict, plan: dict | None = None, *, rerun: bool = False) -> list:
    """Verify a part's ``simulation`` entry; return the problems, each naming the part.

    See :func:`simulation_problems`.
    """
    return [
        f"part {part.get('name', '?')}: {p}" for p in simulation_problems(part, plan, rerun=rerun)
    ]


def simulation_problems(part: dict, plan: dict | None = None, *, rerun: bool = False) -> list:
    """Verify a part's ``simulation`` entry; return the problems found (empty: sound).

    The problems start with ``"simulation"`` (the caller names the part).

    Parameters
    ----------
    part : dict
        The part's entry of plan.json, with its ``simulation``.
    plan : dict, optional
        The whole plan (needed to re-run).
    rerun : bool
        Simulate the recorded cases again and compare.

    Returns
    -------
    list of str
    """
    where = "simulation"
    sim = part.get("simulation")
    if sim is None:
        return []
    if not isinstance(sim, dict):
        return [f"{where} is not a record"]
    problems = []
    status = sim.get("status")
    if status not in ("simulated", "failed"):
        return [f"{where}: unknown status {status!r}"]
    if sim.get("verdict") not in VERDICTS:
        problems.append(f"{where}: unknown verdict {sim.get('verdict')!r}")
    if status == "failed":
        if not sim.get("reason"):
            problems.append(f"{where}: failed without a reason")
        if sim.get("verdict") != "failed":
            problems.append(f"{where}: failed, yet its verdict is {sim.get('verdict')!r}")
        return problems
    try:
        thresholds = Thresholds.from_dict(sim["thresholds"])
        settings = PhysicsSettings.from_dict(sim["settings"])
    except (KeyError, TypeError, ValueError) as error:
        return [f"{where}: unreadable settings or thresholds ({error})"]
    if sim.get("engine", {}).get("name") != "mujoco":
        problems.append(f"{where}: engine is not recorded as mujoco")
    if not math.isclose(float(sim.get("timestep", -1)), settings.timestep):
        problems.append(f"{where}: time step differs from its settings'")
    cases = sim.get("cases", {})
    if not cases:
        problems.append(f"{where}: no case recorded")
    for name, case in cases.items():
        problems += _check_case(f"{where} case {name}", case, thresholds)
    main = cases.get("nominal") or (next(iter(cases.values())) if cases else None)
    if main is not None and sim.get("verdict") != main.get("verdict"):
        problems.append(f"{where}: verdict {sim.get('verdict')} is not the nominal case's")
    offsets = {
        n: (c["offset"]["y_mm"], c["offset"]["z_mm"], c["offset"]["rx_deg"])
        for n, c in cases.items()
        if any(c.get("offset", {}).get(k) for k in ("y_mm", "z_mm", "rx_deg"))
    }
    recorded = [_Recorded(n, c.get("verdict")) for n, c in cases.items()]
    expect = robustness(recorded, offsets)
    got = sim.get("robustness", {})
    for key in ("position_mm", "rotation_deg"):
        value = got.get(key)
        same = (value is None and expect[key] is None) or (
            value is not None and expect[key] is not None and math.isclose(value, expect[key])
        )
        if not same:
            problems.append(
                f"{where}: robustness {key} {got.get(key)} does not follow from its cases "
                f"({expect[key]})"
            )
    problems += _check_file(where, part, sim)
    if rerun and not problems:
        problems += _rerun(where, part, plan, sim, settings, thresholds)
    return problems


def _check_case(where: str, case: dict, thresholds: Thresholds) -> list:
    problems = []
    verdict = case.get("verdict")
    if verdict not in VERDICTS:
        return [f"{where}: unknown verdict {verdict!r}"]
    if verdict in ("unstable", "failed"):
        if not case.get("reason"):
            problems.append(f"{where}: {verdict} without a reason")
        return problems
    slip, turn = _number(case.get("slip_mm")), _number(case.get("slip_deg"))
    rest = case.get("rest") or {}
    speed = max((_number(v[0]) for v in rest.values()), default=float("nan"))
    expect = thresholds.verdict(slip, turn, bool(case.get("pads_touch")), speed)
    if expect != verdict:
        problems.append(
            f"{where}: verdict {verdict} does not follow from slip {slip} mm, {turn} deg, "
            f"still moving {speed} mm/s, pads touching {case.get('pads_touch')} (the "
            f"thresholds give {expect})"
        )
    phases = case.get("phases", {})
    if phases:
        top = max(_number(v[0]) for v in phases.values())
        turned = max(_number(v[1]) for v in phases.values())
        if not (
            math.isclose(top, slip, abs_tol=SLIP_TOL) or (math.isnan(top) and math.isnan(slip))
        ):
            problems.append(f"{where}: slip {slip} mm is not the largest of its phases ({top})")
        if not (
            math.isclose(turned, turn, abs_tol=SLIP_TOL)
            or (math.isnan(turned) and math.isnan(turn))
        ):
            problems.append(f"{where}: rotation {turn} deg is not the largest of its phases")
    final = _number(case.get("final_slip_mm"))
    if final > slip + SLIP_TOL:
        problems.append(f"{where}: final slip {final} mm exceeds its largest {slip} mm")
    try:
        if float(case["force"]) <= 0 or float(case["mu"]) <= 0:
            problems.append(f"{where}: force and mu must be positive")
    except (KeyError, TypeError, ValueError):
        problems.append(f"{where}: no force or mu recorded")
    return problems


def _check_file(where: str, part: dict, sim: dict) -> list:
    from .cell import file_sha256

    recorded = sim.get("file_sha256")
    path = Path(part.get("file") or "")
    if not recorded or not path.is_file():
        return []
    if file_sha256(path) != recorded:
        return [f"{where}: the part file changed since it was simulated (sha256 differs)"]
    return []


def _rerun(where, part, plan, sim, settings, thresholds) -> list:
    from .cases import simulate_cell
    from .cell import CellError, read_cell
    from .decompose import DecompositionError, DecompositionSettings
    from .model import Case

    if plan is None:
        return [f"{where}: re-running needs the plan"]
    try:
        cell = read_cell(plan, part)
    except CellError as error:
        return [f"{where}: cannot re-run: {error.message}"]
    cases = []
    for name, c in sim["cases"].items():
        o = c.get("offset", {})
        offset = (o.get("y_mm", 0.0), o.get("z_mm", 0.0), o.get("rx_deg", 0.0))
        cases.append(Case(name, float(c["force"]), float(c["mu"]), offset, c.get("loads", "shake")))
    d = dict(sim.get("decomposition", {}))
    try:
        decomposition = DecompositionSettings(
            **{
                k: d[k]
                for k in ("threshold", "max_hulls", "resolution", "max_hull_vertices", "seed")
                if k in d
            }  # fmt: skip
        )
        again = simulate_cell(
            cell, cases, settings=settings, thresholds=thresholds, decomposition=decomposition
        )
    except (DecompositionError, ValueError) as error:
        return [f"{where}: cannot re-run: {error}"]
    same_engine = again.engine.get("version") == sim.get("engine", {}).get("version")
    problems = []
    for result in again.cases:
        old = sim["cases"][result.name]
        if result.verdict != old["verdict"]:
            problems.append(
                f"{where} case {result.name}: re-run gives {result.verdict}, recorded "
                f"{old['verdict']}"
            )
        elif same_engine and result.verdict in ("holds", "slips", "drops"):
            if not math.isclose(result.slip_mm, _number(old["slip_mm"]), abs_tol=SLIP_TOL):
                problems.append(
                    f"{where} case {result.name}: re-run slips {result.slip_mm:.6f} mm, "
                    f"recorded {old['slip_mm']}"
                )
    return problems
