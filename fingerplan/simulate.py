"""Simulating a plan's grasps and exporting its configurations (the front door of physics).

>>> from fingerplan.simulate import simulate_plan, with_simulation  # doctest: +SKIP
>>> records = simulate_plan(plan, executor="processes:2")  # doctest: +SKIP
>>> data = with_simulation(plan, records)  # every gripped part gains "simulation"

Every gripped part of a plan.json (a dict) is simulated in MuJoCo through the standard cases
of :mod:`fingerplan.physics.cases` (nominal force, required force, reduced friction,
placement errors); parts run independently on an executor (:mod:`fingerplan.executors`),
each task carrying the plan and a part's name. A part that cannot be simulated (missing or
changed file, failed decomposition, unstable simulation) is its record's verdict with the
reason; the others are simulated.

For a planner that wants to keep only grasps that hold in simulation,
:func:`fingerplan.physics.cases.holds_in_simulation` answers for one part entry with one
nominal case (a lazy verifier of candidates, like the collision oracle).
"""

from __future__ import annotations

import copy
import functools
import logging

from fingerplan.executors import Executor, make_executor
from fingerplan.physics.cases import CASES, holds_in_simulation, simulate_part
from fingerplan.physics.records import PartSimulation
from fingerplan.physics.settings import PhysicsSettings, Thresholds

__all__ = [
    "CASES",
    "export_configuration",
    "failed_parts",
    "holds_in_simulation",
    "simulate_plan",
    "with_simulation",
]

log = logging.getLogger(__name__)


def _task(plan, which, force, settings, thresholds, options, name) -> PartSimulation:
    return simulate_part(
        plan,
        name,
        which,
        force=force,
        settings=PhysicsSettings.from_dict(settings),
        thresholds=Thresholds.from_dict(thresholds),
        **options,
    )


def simulate_plan(
    plan: dict,
    parts=None,
    cases=CASES,
    *,
    executor="local",
    force: float | None = None,
    settings: PhysicsSettings | None = None,
    thresholds: Thresholds | None = None,
    progress=None,
    **case_options,
) -> dict:
    """Simulate a plan's gripped parts; return ``{name: PartSimulation}`` in plan order.

    Parameters
    ----------
    plan : dict
        plan.json as a dict.
    parts : sequence of str, optional
        Names of the parts to simulate (default: every gripped part). A name that is not
        a gripped part of the plan gets a ``failed`` record saying so.
    cases : sequence of str
        Case groups of :data:`~fingerplan.physics.cases.CASES`.
    executor : str or Executor
        Where parts run (``"local"``, ``"processes:2"``, ``"dask-local:2"``...).
    force : float, optional
        Nominal gripping force, N (default: the plan's gripper's ``force_max``).
    settings, thresholds
        See :mod:`fingerplan.physics.settings`.
    progress : callable, optional
        Called with each part's outcome as it finishes.
    **case_options
        ``friction_factor``, ``position_mm``, ``rotation_deg``.

    Returns
    -------
    dict
    """
    settings = settings or PhysicsSettings()
    thresholds = thresholds or Thresholds()
    gripped = [p["name"] for p in plan.get("parts", []) if p.get("status") == "gripped"]
    names = list(gripped if parts is None else parts)
    fn = functools.partial(
        _task,
        plan,
        tuple(cases),
        force,
        settings.to_dict(),
        thresholds.to_dict(),
        dict(case_options),
    )
    ex = executor if isinstance(executor, Executor) else make_executor(executor)
    outcomes = ex.map(fn, names, on_done=progress)
    out = {}
    for name, outcome in zip(names, outcomes, strict=True):
        if outcome.ok:
            out[name] = outcome.value
        else:
            reason = outcome.error.splitlines()[0] if outcome.error else "the task failed"
            log.warning("part %s: simulation failed: %s", name, reason)
            out[name] = PartSimulation(name, "failed", reason, "failed")
    return out


def with_simulation(plan: dict, records: dict) -> dict:
    """Return a copy of the plan whose simulated parts carry their ``simulation`` entry."""
    data = copy.deepcopy(plan)
    for part in data.get("parts", []):
        record = records.get(part.get("name"))
        if record is not None:
            part["simulation"] = record.to_dict()
    return data


def failed_parts(records: dict) -> list:
    """Return the names of parts whose simulation failed or went unstable."""
    return [
        name
        for name, r in records.items()
        if r.status == "failed" or any(c.verdict in ("failed", "unstable") for c in r.cases)
    ]


def export_configuration(
    plan: dict, config_id: str, fmt: str, out_dir, *, part: str | None = None, **options
) -> list:
    """Write a configuration (and optionally a part at its grasp) as MJCF, URDF or GLB.

    See :func:`fingerplan.physics.export.export`; returns the files written.
    """
    from fingerplan.physics.export import export

    return export(plan, config_id, fmt, out_dir, part=part, **options)


# -- command-line logic (``fingerplan simulate`` and ``fingerplan export``) ----------------


def read_plan(path) -> dict:
    """Read a plan.json file.

    Raises
    ------
    InputError
        When it cannot be read or is not a plan.
    """
    import json
    from pathlib import Path

    from fingerplan.model import InputError

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise InputError(f"cannot read the plan: {error.strerror}", str(path)) from None
    except ValueError as error:
        raise InputError(f"not a plan.json: {error}", str(path)) from None
    if not isinstance(data, dict) or "parts" not in data or "gripper" not in data:
        raise InputError("not a plan.json: it has no parts or gripper", str(path))
    return data


def _worst(plan: dict, records: dict) -> dict:
    """Return ``{configuration: its part with the worst nominal verdict and slip}``."""
    order = {"failed": 5, "unstable": 4, "drops": 3, "slips": 2, "holds": 1}
    worst: dict[str, tuple] = {}
    for part in plan.get("parts", []):
        record = records.get(part.get("name"))
        if record is None or not record.cases:
            continue
        main = record.cases[0]
        key = (order.get(record.verdict, 0), main.slip_mm if main.slip_mm == main.slip_mm else 0)
        config = part.get("configuration")
        if config not in worst or key > worst[config][0]:
            worst[config] = (key, part["name"])
    return {c: name for c, (_, name) in worst.items()}


def simulate_command(
    plan_path,
    *,
    parts=None,
    cases=CASES,
    out=None,
    executor="local",
    force: float | None = None,
    figures=None,
    progress=None,
) -> tuple[int, list]:
    """Simulate a plan file and write it back with ``simulation`` per part.

    Parameters
    ----------
    plan_path : str or Path
    parts : sequence of str, optional
    cases : sequence of str
    out : str or Path, optional
        Where to write the plan (default: back to ``plan_path``); ``"-"``: stdout.
    executor : str
    force : float, optional
    figures : str or Path, optional
        A folder for each configuration's worst part: its slip over time and a frame strip.
    progress : callable, optional

    Returns
    -------
    exit_code : int
        0, or 1 when a part failed to simulate (or went unstable).
    lines : list of str
        What to tell the user.
    """
    import sys
    from pathlib import Path

    from fingerplan.outputs import atomic_write
    from fingerplan.plan import plan_json

    plan = read_plan(plan_path)
    records = simulate_plan(plan, parts, cases, executor=executor, force=force, progress=progress)
    data = with_simulation(plan, records)
    lines = []
    for name, r in records.items():
        cases_text = ", ".join(f"{c.name} {c.verdict}" for c in r.cases)
        slip = f"{r.cases[0].slip_mm:.3g} mm" if r.cases else "-"
        tail = f" ({r.reason})" if r.reason else ""
        lines.append(f"{name}: {r.verdict}, slip {slip}; {cases_text}{tail}")
    counts: dict[str, int] = {}
    for r in records.values():
        counts[r.verdict] = counts.get(r.verdict, 0) + 1
    lines.append(
        f"simulated {len(records)} part(s): "
        + ", ".join(f"{n} {v}" for v, n in sorted(counts.items()))
    )
    if figures:
        lines += _figures(plan, records, Path(figures), force)
    target = plan_path if out is None else out
    if str(target) == "-":
        sys.stdout.write(plan_json(data))
    else:
        atomic_write(target, plan_json(data))
        lines.append(f"wrote {target}")
    return (1 if failed_parts(records) else 0), lines


def _figures(plan, records, folder, force) -> list:
    from fingerplan.physics.cases import simulate_part
    from fingerplan.physics.render import RenderUnavailable, frame_strip, slip_plot

    lines = []
    for config, name in _worst(plan, records).items():
        record = records[name]
        if record.status != "simulated":
            continue
        # The traces are not kept in records; the nominal, required and friction cases
        # are simulated again (deterministic) to draw them.
        traced = simulate_part(
            plan, name, ("nominal", "required", "friction"), force=force, trace=True
        )
        path = slip_plot(traced, folder / f"slip-{config}-{name}.png",
                         title=f"{config}: {name}, slip over time")  # fmt: skip
        lines.append(f"wrote {path}")
        try:
            strip = frame_strip(plan, name, folder / f"frames-{config}-{name}.png", force=force)
            lines.append(f"wrote {strip['path']} (rendered with {strip['backend']})")
        except RenderUnavailable as error:
            lines.append(f"no frame strip: {error.message}")
    return lines


def export_command(plan_path, config_id: str, fmt: str, out_dir, part=None) -> list:
    """Export a plan file's configuration; return the lines to tell the user."""
    plan = read_plan(plan_path)
    files = export_configuration(plan, config_id, fmt, out_dir, part=part)
    return [f"wrote {f}" for f in files]
