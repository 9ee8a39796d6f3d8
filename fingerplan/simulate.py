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

Within a planning run (``Settings(simulate="verify" | "reject")``),
:func:`simulate_planned` simulates every gripped part of a
:class:`~fingerplan.results.Plan` the same way, and :func:`candidate_cell` builds the cell
of a candidate the cover proposes (the grip the plan would hold) for
:class:`fingerplan.verify.SimulationVerifier`, whose batches :func:`simulate_nominal`
runs (one nominal case per candidate, spread over the executor).
"""

from __future__ import annotations

import contextlib
import copy
import functools
import logging
from dataclasses import replace
from pathlib import Path

import numpy as np

from fingerplan.executors import Executor, make_executor
from fingerplan.physics.cases import (
    CASES,
    engine,
    holds_in_simulation,
    simulate_cell,
    simulate_part,
    standard_cases,
)
from fingerplan.physics.cell import Cell
from fingerplan.physics.records import PartSimulation
from fingerplan.physics.settings import PhysicsSettings, Thresholds

__all__ = [
    "CASES",
    "candidate_cell",
    "export_configuration",
    "failed_parts",
    "holds_in_simulation",
    "plan_frame",
    "prepared_mesh",
    "simulate_nominal",
    "simulate_plan",
    "simulate_planned",
    "with_simulation",
    "worst_part",
    "worst_parts",
]

log = logging.getLogger(__name__)


def _task(plan, which, force, settings, thresholds, options, item) -> PartSimulation:
    part, mesh = item
    if mesh is not None:
        name = part.get("name") if isinstance(part, dict) else part
        options = {**options, "meshes": {name: mesh}}
    return simulate_part(
        plan,
        part,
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
    kit=None,
    meshes: dict | None = None,
    trace: bool = False,
    stop=None,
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
    kit : Kit, optional
        The plan's kit (default: loaded from the plan's kit file or name, per part).
    meshes : dict, optional
        ``{name: trimesh.Trimesh}`` in the file frame for parts whose file is not to be
        read (parts given in memory); their hash is then not compared.
    trace : bool
        Keep each case's slip over time in the records (for plots).
    stop : StopRequest, optional
        Once requested, parts not yet simulated get a ``failed`` record saying so.
    **case_options
        ``friction_factor``, ``position_mm``, ``rotation_deg``.

    Returns
    -------
    dict
    """
    gripped = [p["name"] for p in plan.get("parts", []) if p.get("status") == "gripped"]
    names = list(gripped if parts is None else parts)
    items = [(name, (meshes or {}).get(name)) for name in names]
    records = _simulate(
        plan,
        items,
        cases,
        executor=executor,
        force=force,
        settings=settings,
        thresholds=thresholds,
        progress=progress,
        kit=kit,
        trace=trace,
        stop=stop,
        case_options=case_options,
    )
    return dict(zip(names, records, strict=True))


def _simulate(
    plan, items, cases, *, executor, force, settings, thresholds, progress, kit, trace, stop,
    case_options,
) -> list:  # fmt: skip
    """Simulate ``[(part name or entry, mesh or None)]``; one record per item, in order."""
    settings = settings or PhysicsSettings()
    thresholds = thresholds or Thresholds()
    options = dict(case_options, trace=trace)
    if kit is not None:
        options["kit"] = kit
    fn = functools.partial(
        _task,
        plan,
        tuple(cases),
        force,
        settings.to_dict(),
        thresholds.to_dict(),
        options,
    )
    ex = executor if isinstance(executor, Executor) else make_executor(executor)
    stopping = None if stop is None else (lambda: stop.requested)
    outcomes = ex.map(fn, items, on_done=progress, stop=stopping)
    out = []
    for (part, _), outcome in zip(items, outcomes, strict=True):
        if outcome.ok:
            out.append(outcome.value)
            continue
        name = part.get("name", "?") if isinstance(part, dict) else str(part)
        reason = outcome.error.splitlines()[0] if outcome.error else "the task failed"
        if reason == "stopped":
            reason = "not simulated: the run was stopped (Ctrl-C) first"
        log.warning("part %s: simulation failed: %s", name, reason)
        out.append(
            PartSimulation(
                name,
                "failed",
                reason,
                "failed",
                engine=engine(),
                timestep=settings.timestep,
                settings=settings.to_dict(),
                thresholds=thresholds.to_dict(),
            )
        )
    return out


def with_simulation(plan: dict, records: dict) -> dict:
    """Return a copy of the plan whose simulated parts carry their ``simulation`` entry."""
    data = copy.deepcopy(plan)
    for part in data.get("parts", []):
        record = records.get(part.get("name"))
        if record is not None:
            part["simulation"] = record.to_dict()
    return data


# -- simulations within a planning run ---------------------------------------------------
#
# A recorded simulation must be one anyone can run again from plan.json: at the plan's
# required force a grasp is on the edge of holding, and there a difference in the last
# digit of an input (plan.json rounds lengths to 1e-6 mm) can turn holds into slips. So a
# planning run simulates exactly the cell plan.json describes: the part's entry as
# plan.py writes it, read back by ``read_cell`` with the part file read as
# ``fingerplan simulate`` reads it. A part given in memory has no file to read; its
# resting mesh is carried back to its file frame instead.


def plan_frame(gripper, kit, settings) -> dict:
    """Return the plan-level fields of plan.json a cell is read with (settings, gripper, kit)."""
    from fingerplan.plan import gripper_json, kit_json

    return {"settings": settings.to_dict(), "gripper": gripper_json(gripper), "kit": kit_json(kit)}


def prepared_mesh(stage, settings):
    """Return a prepared part's mesh in its file frame as a cell reads it, and its sha256.

    Parameters
    ----------
    stage : PartGrasps
    settings : Settings

    Returns
    -------
    mesh : trimesh.Trimesh
        The part file read again (as :func:`~fingerplan.physics.cell.read_cell` reads
        it) when the part came from a file; else the resting mesh in the file frame.
    sha256 : str
        Of the file read (``""`` for a part given in memory).

    Raises
    ------
    CellError
        When the part file is missing, changed since it was prepared, or unreadable.
    """
    import trimesh

    from fingerplan.physics.cell import read_part

    source = Path(stage.source or "")
    if stage.source and source.is_file():
        return read_part(
            str(source), stage.file_sha256, settings.to_dict(), f"part {stage.name}", stage.body
        )
    assert stage.pose is not None and stage.vertices is not None, "a prepared part has a mesh"
    back = stage.pose.rest_to_part
    vertices = np.asarray(stage.vertices, dtype=float) @ back[:3, :3].T + back[:3, 3]
    return trimesh.Trimesh(vertices, np.asarray(stage.faces), process=False), ""


def candidate_cell(pool, part: int, variant: int, config: int, mesh, digest: str = "") -> Cell:
    """Build the cell of a candidate of a verifier's pool: the grip the plan would hold.

    The candidate's records (:func:`fingerplan.cover_path.candidate_grip`) are written as
    plan.json's part entry and read back as :func:`fingerplan.simulate.simulate_planned`
    reads the final plan's, so a candidate and the same grip in the plan are one cell.

    Parameters
    ----------
    pool : CandidatePool
    part, variant, config : int
        The candidate: a part, its grasp variant and a configuration (chain).
    mesh, digest
        From :func:`prepared_mesh`.
    """
    from fingerplan.cover_path import candidate_grip
    from fingerplan.model import PartStatus
    from fingerplan.physics.cell import read_cell
    from fingerplan.plan import part_json
    from fingerplan.results import PartOutcome

    stage = pool.parts[part]
    grip, _ = candidate_grip(pool, part, variant, config)
    kit = pool.chains.sequences.kit
    label = pool.chains.sequences.configuration(config).label
    outcome = PartOutcome(stage.name, stage.source, PartStatus.GRIPPED, configuration=label,
                          grip=grip, file_sha256=stage.file_sha256)  # fmt: skip
    frame = plan_frame(pool.gripper, kit, pool.settings)
    cell = read_cell(frame, part_json(outcome), kit=kit, meshes={stage.name: mesh})
    return replace(cell, file_sha256=digest)


def _nominal_task(cell) -> str:
    """Simulate the nominal case of one cell; return its verdict."""
    cases, _ = standard_cases(cell, ("nominal",))
    return simulate_cell(cell, cases).verdict


def _decompose_task(cell) -> bool:
    """Decompose a cell's part into the cache; return whether it could be."""
    import trimesh

    from fingerplan.physics.decompose import DecompositionError, decompose

    mesh = trimesh.Trimesh(cell.vertices, cell.faces, process=False)
    try:
        decompose(mesh, content_hash=cell.file_sha256 or None, units=cell.units,
                  where=f"part {cell.name}")  # fmt: skip
    except DecompositionError:
        return False  # the simulation says so, per candidate
    return True


def simulate_nominal(cells, *, executor="local") -> list:
    """Simulate the nominal case of candidates' cells on an executor; return the verdicts.

    Each part is decomposed once first (one task per part, into the decomposition
    cache), so that its candidates, spread over the workers, find its pieces cached.

    Parameters
    ----------
    cells : sequence of Cell
    executor : str or Executor

    Returns
    -------
    list of str
        Per cell, the nominal case's verdict (``"failed"`` where its task failed).
    """
    cells = list(cells)
    ex = executor if isinstance(executor, Executor) else make_executor(executor)
    with ex if not ex.backend.is_open and not ex.backend.inline else contextlib.nullcontext():
        if ex.workers > 1:
            first: dict = {}
            for cell in cells:
                first.setdefault((cell.name, cell.file_sha256), cell)
            ex.map(_decompose_task, list(first.values()))
        outcomes = ex.map(_nominal_task, cells)
    out = []
    for cell, outcome in zip(cells, outcomes, strict=True):
        if not outcome.ok:
            reason = outcome.error.splitlines()[0] if outcome.error else "the task failed"
            log.warning("simulating a candidate of %s failed: %s", cell.name, reason)
        out.append(outcome.value if outcome.ok else "failed")
    return out


def simulate_planned(
    plan,
    *,
    cases=CASES,
    executor="local",
    meshes: dict | None = None,
    trace: bool = True,
    stop=None,
    progress=None,
):
    """Simulate every gripped part of a plan; return it with each one's ``simulation`` set.

    The parts are simulated from the plan's own plan.json entries (see the note above),
    each part's cases one task on the executor.

    Parameters
    ----------
    plan : Plan
    cases : sequence of str
    executor : str or Executor
    meshes : dict, optional
        ``{part index: trimesh.Trimesh}``, file frame, for parts that have no file to read.
    trace : bool
        Keep the slip over time in the records (the report's plots; not in plan.json).
    stop : StopRequest, optional
        Once requested, parts not yet simulated get a ``failed`` record saying so.
    progress : callable, optional
        ``progress(outcome)`` as each part finishes.
    """
    data = plan.to_dict(timings=False)
    # Each part by its own entry (names need not be unique), with its mesh where given.
    chosen = [k for k, p in enumerate(data["parts"]) if p.get("status") == "gripped"]
    items = [(data["parts"][k], (meshes or {}).get(k)) for k in chosen]
    records = _simulate(
        data,
        items,
        cases,
        executor=executor,
        force=None,
        settings=None,
        thresholds=None,
        progress=progress,
        kit=plan.kit,
        trace=trace,
        stop=stop,
        case_options={},
    )
    found = dict(zip(chosen, records, strict=True))
    parts = tuple(
        replace(part, simulation=found[k]) if k in found else part
        for k, part in enumerate(plan.parts)
    )
    return replace(plan, parts=parts)


_SEVERITY = {"failed": 5, "unstable": 4, "drops": 3, "slips": 2, "holds": 1}


def _worst_of(items) -> dict:
    """Return ``{configuration: worst part's name}`` of ``(configuration, name, record)``."""
    worst: dict[str, tuple] = {}
    for config, name, record in items:
        if record is None or not record.cases:
            continue
        main = next((c for c in record.cases if c.name == "nominal"), record.cases[0])
        slip = main.slip_mm if main.slip_mm == main.slip_mm else 0.0
        key = (_SEVERITY.get(record.verdict, 0), slip)
        if config not in worst or key > worst[config][0]:
            worst[config] = (key, name)
    return {c: name for c, (_, name) in worst.items()}


def worst_parts(plan) -> dict:
    """Return ``{configuration id: the name of its part with the worst simulation}``.

    Worst: the nominal verdict's severity (failed, unstable, drops, slips, holds), then
    the nominal slip.
    """
    return _worst_of(
        (p.configuration, p.name, p.simulation) for p in plan.parts if p.simulation is not None
    )


def worst_part(plan) -> str | None:
    """Return the name of the plan's part with the worst simulation (None: none simulated)."""
    return _worst_of(
        ("plan", p.name, p.simulation) for p in plan.parts if p.simulation is not None
    ).get("plan")


def failed_parts(records: dict) -> list:
    """Return the names of parts whose simulation failed or went unstable.

    A grasp the simulator does not model (an inside grip, one in fingertip inserts:
    :data:`~fingerplan.physics.cell.NOT_MODELLED`) is not a failure: its record says so.
    """
    from fingerplan.physics.cell import NOT_MODELLED

    def not_modelled(record) -> bool:
        return record.status == "failed" and record.reason.split(":")[0] in NOT_MODELLED

    return [
        name
        for name, r in records.items()
        if not not_modelled(r)
        and (r.status == "failed" or any(c.verdict in ("failed", "unstable") for c in r.cases))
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
    return _worst_of(
        (p.get("configuration"), p.get("name"), records.get(p.get("name")))
        for p in plan.get("parts", [])
    )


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
