"""``plan.json``: the one place where a plan's records become JSON, and anyone can re-check it.

``plan.json`` carries, per part, its status and reason, its configuration, the grasp (points,
normals, width, contacts, epsilon bracket) in the file's own coordinates, the transform
``part_to_gripper`` from the file (mm) to the gripper frame G at the grasp, the jaw position,
the table plane, the pads and every module box of both fingers in G; per configuration its
module sequence and the parts it serves; and the optimiser's status, bound and timings.

Numbers are rounded here and only here: lengths, transforms and utilities to 6 decimals,
the epsilon bracket to 9 (see :meth:`~fingerplan.quality.GraspQuality.to_dict`). The grasp
serialiser :func:`grasp_json` is also what ``fingerplan grasps --json`` prints.

Optional results. A later step adds a result to a part, a configuration or the plan as one
field of its record (default ``None``) and one serialiser in :data:`PART_RESULTS`,
:data:`CONFIGURATION_RESULTS` or :data:`PLAN_RESULTS`: it is called only when the field is
set and returns the JSON fields to add, so a plan without the result is written byte for
byte as before. Its check goes into :mod:`fingerplan.check` the same way.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import numpy as np

from fingerplan import __version__
from fingerplan.geometry.kinematics import Chains
from fingerplan.model.setup import TMU_SECONDS
from fingerplan.quality import holding_model
from fingerplan.results import (
    DesignPoint,
    DesignReport,
    Grip,
    Insert,
    InsertDesign,
    Objective,
    ParetoPoint,
    PartOutcome,
    PlacedGrasp,
    Plan,
    PlannedConfiguration,
    SequenceModelReport,
    SolverReport,
    StablePose,
    StageReport,
    UtilityScores,
)

__all__ = [
    "SCHEMA",
    "FRAMES",
    "PART_RESULTS",
    "CONFIGURATION_RESULTS",
    "PLAN_RESULTS",
    "PartOutcome",
    "PlannedConfiguration",
    "Plan",
    "rounded",
    "plan_json",
    "plan_dict",
    "part_json",
    "grip_json",
    "grasp_json",
    "stable_pose_json",
    "simulation_json",
    "configuration_json",
    "gripper_json",
    "kit_json",
    "utility_dict",
    "design_json",
    "record_json",
    "inserts_json",
    "changeover_json",
    "setup_table_json",
]

SCHEMA = 1

FRAMES = {
    "gripper": (
        "G: origin at the centre of the jaw guide's top face; x along the jaws (right jaw at "
        "+x), z from the housing towards the fingertips, y = z x x; the housing is at z <= 0"
    ),
    "file": "the part file's own coordinates, scaled to mm",
    "rest": "the part resting on its support face: table at z = 0, +z up",
}

DIGITS = 6
"""Decimals of every length, transform and utility in plan.json."""


def rounded(value, digits: int = DIGITS):
    """Return numbers (any shape) rounded for plan.json, as lists without negative zeros."""
    array = np.round(np.asarray(value, dtype=float), digits) + 0.0  # no negative zeros
    return array.tolist()


def plan_json(data: dict) -> str:
    """Return the ``plan.json`` text of a plan's dict (sorted keys, stable across runs)."""
    return json.dumps(data, indent=1, sort_keys=True) + "\n"


# -- grasps -----------------------------------------------------------------------------------


def grasp_json(grasp: PlacedGrasp) -> dict:
    """Return a grasp as plan.json holds it (and ``fingerplan grasps --json`` prints it).

    ``method`` is written for grasps found from depth maps (``"depth"``; absent: from flat
    regions and fitted primitives) and ``inside`` for inside grips (absent: outside), so
    the plans of the paper's grasps read as before.
    """
    contacts = grasp.contacts
    items = []
    for i in range(len(contacts)):
        item: dict[str, Any] = {
            "point": rounded(contacts.points[i]),
            "normal": rounded(contacts.normals[i]),
            "mu": float(contacts.mu[i]),
        }
        if contacts.torsional_mu[i] > 0:
            item["torsional_mu"] = float(contacts.torsional_mu[i])
        items.append(item)
    extra = {}
    if grasp.bare_pads is not None:
        extra["bare_pads"] = {k: round(float(v), DIGITS) for k, v in grasp.bare_pads.items()}
    return {
        **extra,
        "kind": grasp.kind,
        "points": rounded(grasp.points),
        "normals": rounded(grasp.normals),
        "width": round(grasp.width, DIGITS),
        "slide": round(grasp.slide, DIGITS),
        "contacts": items,
        "torque_scale": round(grasp.torque_scale, DIGITS),
        **grasp.quality.to_dict(),
        **({"method": grasp.method} if grasp.method != "region" else {}),
        **({"inside": True} if grasp.inside else {}),
    }


def utility_dict(scores, weights) -> dict:
    """Return the scores of one part in one configuration and their weighted total."""
    return _utility_json(UtilityScores.of(scores, weights))


def _utility_json(utility: UtilityScores) -> dict:
    return {"scores": dict(utility.scores), "total": round(utility.total, DIGITS)}


# -- parts ------------------------------------------------------------------------------------


def grip_json(grip: Grip) -> dict:
    """Return the plan.json fields of a gripped part: grasp, transforms, pads, boxes, utility."""
    return {
        "mass": grip.mass,
        "center_of_mass": rounded(grip.center_of_mass),
        "pose": rounded(grip.pose),
        "grasp": grasp_json(grip.grasp),
        "part_to_gripper": rounded(grip.part_to_gripper),
        "jaw_x": round(grip.jaw_x, DIGITS),
        "pre_grasp_jaw_x": round(grip.pre_grasp_jaw_x, DIGITS),
        "table_z": round(grip.table_z, DIGITS),
        "pads": [
            {"finger": p.finger, "center": rounded(p.center), "normal": [int(v) for v in p.normal]}
            for p in grip.pads
        ],
        "boxes": {
            "right": [{"module": b.module, "box": rounded(b.box)} for b in grip.right],
            "left": [{"module": b.module, "box": rounded(b.box)} for b in grip.left],
        },
        "utility": _utility_json(grip.utility),
    }


def stable_pose_json(pose: StablePose) -> dict:
    """Return the plan.json entry of the stable pose a part is presented in."""
    return {
        "stable_pose": {
            "index": int(pose.index),
            "tilt_angle_deg": round(pose.tilt_angle_deg, DIGITS),
            "probability": round(pose.probability, DIGITS)
            if np.isfinite(pose.probability)
            else None,
            "among": int(pose.among),
        }
    }


def simulation_json(simulation) -> dict:
    """Return a part's ``simulation`` entry from its :class:`~.physics.records.PartSimulation`."""
    return simulation.to_dict()


PART_RESULTS: dict[str, Callable[[Any], dict]] = {
    "grip": grip_json,
    "body": lambda body: {"body": int(body)},
    "stable_pose": stable_pose_json,
    # The hash of the bytes the part was read from ("" when unreadable: null).
    "file_sha256": lambda digest: {"file_sha256": digest or None},
    "simulation": lambda simulation: {"simulation": simulation_json(simulation)},
}
"""Optional per-part results: :class:`PartOutcome` field -> the plan.json fields it adds.

Called only when the field is not None. The grip of a gripped part is written at the top
level of the part's entry (schema 1); the others add their own key.
"""


def part_json(part: PartOutcome) -> dict:
    """Return a part's entry of ``plan.json``."""
    out = {
        "name": part.name,
        "file": part.source,
        "status": str(part.status),
        "reason": part.reason,
        "reasons": _plain(part.reasons),
        "configuration": part.configuration,
        "warnings": list(part.warnings),
    }
    for name, serialise in PART_RESULTS.items():
        value = getattr(part, name, None)
        if value is not None:
            out.update(serialise(value))
    return out


def _plain(reasons) -> dict:
    """Copy the nested reason counts as plain dicts."""
    return {k: (dict(v) if isinstance(v, dict) else v) for k, v in reasons.items()}


# -- configurations, objective, solver --------------------------------------------------------


CONFIGURATION_RESULTS: dict[str, Callable[[Any], dict]] = {}
"""Optional per-configuration results (inserts, setup times): field -> plan.json fields."""


def configuration_json(config: PlannedConfiguration, chains: Chains | None = None) -> dict:
    """Return a configuration's entry of ``plan.json``."""
    pad = config.pad_offset
    if pad is None:
        if chains is None:
            raise ValueError("a configuration without its pad offset needs the plan's chains")
        pad = chains.pad_center[config.chain]
    out = {
        "id": config.id,
        "right": list(config.configuration.right_modules),
        "left": list(config.configuration.left_modules),
        "modules": len(config.configuration.right_modules),
        "pad_offset": rounded(pad),
        "parts": list(config.parts),
        "changes_from_previous": config.changes_from_previous,
    }
    for name, serialise in CONFIGURATION_RESULTS.items():
        value = getattr(config, name, None)
        if value is not None:
            out.update(serialise(value))
    return out


def _objective_json(o: Objective) -> dict:
    return {
        "gripped": o.gripped,
        "configurations": o.configurations,
        "utility": round(o.utility, DIGITS),
        "mean_utility": None if o.mean_utility is None else round(o.mean_utility, DIGITS),
        "module_changes": o.module_changes,
        "bound": None if o.bound is None else round(o.bound, DIGITS),
        "gap": None if o.gap is None else round(o.gap, DIGITS),
    }


def _stage_json(stage: StageReport, seconds: bool) -> dict:
    out = {
        "stage": stage.stage,
        "status": str(stage.status),
        "objective": stage.objective,
        "bound": stage.bound,
        "iterations": stage.iterations,
        **stage.extra,
    }
    if seconds:
        out["seconds"] = stage.seconds
    return out


def _sequence_model_json(report: SequenceModelReport) -> dict:
    return {
        "status": None if report.status is None else str(report.status),
        "slots": report.slots,
        "greedy_configurations": report.greedy_configurations,
        "iterations": report.iterations,
        "cuts": report.cuts,
        "oracle_calls": report.oracle_calls,
        "utility": None if report.utility is None else round(report.utility, DIGITS),
        "bound": None if report.bound is None else round(report.bound, DIGITS),
        "variables": report.variables,
        "constraints": report.constraints,
        "pool": report.pool,
    }


def _solver_json(solver: SolverReport, seconds: bool) -> dict:
    out: dict[str, Any] = {
        "stages": [_stage_json(s, seconds) for s in solver.stages],
        "oracle_calls": solver.oracle_calls,
        "cuts": solver.cuts,
        "candidates": solver.candidates,
        "sequences": solver.sequences,
    }
    if solver.sequence_model is not None:
        out["model"] = solver.model
        out["sequence_model"] = _sequence_model_json(solver.sequence_model)
    return out


def _pareto_json(point: ParetoPoint) -> dict:
    out: dict[str, Any] = {"configurations": point.configurations}
    for key in ("used", "gripped", "utility"):
        value = getattr(point, key)
        if value is not None:
            out[key] = value
    out["status"] = str(point.status)
    out.update(point.extra)
    return out


def record_json(record) -> dict:
    """Return the plan.json form of an objective, solver report, stage or Pareto point."""
    if isinstance(record, Objective):
        return _objective_json(record)
    if isinstance(record, SolverReport):
        return _solver_json(record, seconds=True)
    if isinstance(record, StageReport):
        return _stage_json(record, seconds=True)
    if isinstance(record, SequenceModelReport):
        return _sequence_model_json(record)
    if isinstance(record, ParetoPoint):
        return _pareto_json(record)
    raise TypeError(f"no plan.json form for {type(record).__name__}")


# -- the plan ---------------------------------------------------------------------------------


def kit_json(kit) -> dict:
    """Return plan.json's ``kit``: name, file, module counts and mirrors."""
    return {
        "name": kit.name,
        "file": kit.path,
        "counts": {n: int(c) for n, c in zip(kit.names, kit.counts, strict=True)},
        "mirrors": {m.name: m.mirror for m in kit.modules},
    }


def gripper_json(g) -> dict:
    """Return plan.json's ``gripper``: stroke, closed jaw, force, reach, housing."""
    return {
        "name": g.name,
        "file": g.path,
        "stroke": g.stroke,
        "jaw_closed_x": g.jaw_closed_x,
        "force_min": g.force_min,
        "force_max": g.force_max,
        "max_finger_length": g.max_finger_length,
        "projection": {"a": g.projection_a, "b": g.projection_b},
        "housing": rounded(g.housing),
        "assumed": list(g.assumed),
    }


def _served_json(s) -> dict:
    return {
        "part": s.part,
        "tip_to_gripper": rounded(s.tip_to_gripper),
        "jaw_x": round(float(s.jaw_x), DIGITS),
        "pre_grasp_jaw_x": round(float(s.pre_grasp_jaw_x), DIGITS),
        "depth": round(float(s.depth), DIGITS),
        "contact_area": round(float(s.contact_area), 3),
        "contacts": [
            {"point": rounded(p), "normal": rounded(n)}
            for p, n in zip(s.contact_points, s.contact_normals, strict=True)
        ],
        **s.quality.to_dict(),
    }


def _insert_json(insert: Insert) -> dict:
    return {
        "id": insert.id,
        "pair": insert.pair,
        "configuration": insert.configuration,
        "finger": insert.finger,
        "file": insert.file,
        "frame": "the fingertip's frame A, mm",
        "volume": round(insert.volume, 3),
        "mass": round(insert.mass, 9),
        "watertight": bool(insert.mesh.is_watertight),
        "insert_to_tip": rounded(insert.insert_to_tip),
        "parts": list(insert.parts),
        "served": [_served_json(s) for s in insert.served],
    }


def inserts_json(design: InsertDesign) -> dict:
    """Return a plan's inserts as plan.json fields: inserts, insert_parts, insert_groups.

    ``inserts`` has one entry per finger's insert (its STL file in the fingertip's frame,
    volume, mass, and per part it serves its 4 x 4 pose in G at that part's grasp, jaw
    positions, depth, contact area and contacts, and the insert grasp's quality);
    ``insert_parts`` says for every part whether an insert holds it or it keeps its pads
    (and why); ``insert_groups`` the insert pairs per configuration.
    """
    return {
        "inserts": [_insert_json(i) for i in design.inserts],
        "insert_parts": [
            {
                "part": name,
                "status": o.status,
                "configuration": o.configuration,
                "pair": o.pair,
                "reason": o.reason,
            }
            for name, o in design.parts.items()
        ],
        "insert_groups": {k: dict(v) for k, v in design.groups.items()},
    }


# -- kit design -------------------------------------------------------------------------------


def _design_point_json(point: DesignPoint) -> dict:
    out: dict[str, Any] = {}
    if point.front:
        out["front"] = point.front
        out["limit"] = None if point.limit is None else round(float(point.limit), DIGITS)
    out.update(
        {
            "counts": {k: int(v) for k, v in point.counts.items()},
            "cost": round(float(point.cost), DIGITS),
            "gripped": int(point.gripped),
            "configurations": int(point.configurations),
            "utility": round(float(point.utility), DIGITS),
            "status": str(point.status),
            "plan": list(point.configuration_labels),
        }
    )
    return out


def design_json(report: DesignReport, seconds: bool = True) -> dict:
    """Return what kit design found as a JSON-ready dict (``design.json``, ``--json``).

    Parameters
    ----------
    report : DesignReport
    seconds : bool
        Include wall times (plan.json's ``design`` entry leaves them out).
    """
    design, start = report.design, report.start
    stages = []
    for stage in report.stages:
        entry = {k: v for k, v in stage.items() if seconds or k != "seconds"}
        stages.append(entry)
    out: dict[str, Any] = {
        "status": str(report.status),
        "objective": report.objective,
        "currency": report.currency,
        "space": report.space,
        "design": _design_point_json(design),
        "starting_kit": _design_point_json(start),
        "comparison": {
            "gripped": design.gripped - start.gripped,
            "configurations": design.configurations - start.configurations,
            "utility": round(design.utility - start.utility, DIGITS),
            "cost": round(design.cost - start.cost, DIGITS),
        },
        "bounds": dict(report.bounds),
        "fronts": [_design_point_json(p) for p in report.fronts],
        "stages": stages,
        "solver": dict(report.solver),
        "notes": list(report.notes),
    }
    if seconds:
        out["seconds"] = {k: round(float(v), 3) for k, v in report.seconds.items()}
    return out


PLAN_RESULTS: dict[str, Callable[[Any], dict]] = {
    "inserts": inserts_json,
    "design": lambda report: {"design": design_json(report, seconds=False)},
}
"""Optional per-plan results (inserts, stock, cost): :class:`Plan` field -> plan.json fields."""


def plan_dict(plan: Plan, timings: bool = True) -> dict:
    """Return a plan as the JSON-ready dict of ``plan.json``.

    Parameters
    ----------
    plan : Plan
    timings : bool
        Include wall times (leave out to compare plans byte for byte).
    """
    out: dict[str, Any] = {
        "fingerplan": __version__,
        "schema": SCHEMA,
        "units": {"length": "mm", "force": "N", "mass": "kg", "time": "s"},
        "frames": FRAMES,
        "kit": kit_json(plan.kit),
        "gripper": gripper_json(plan.gripper),
        "settings": plan.settings.to_dict(),
        "holding_model": holding_model(plan.settings, plan.gripper),
        "status": str(plan.status),
        "interrupted": plan.interrupted,
        "objective": _objective_json(plan.objective),
        "solver": _solver_json(plan.solver, seconds=timings),
        "pareto": [_pareto_json(p) for p in plan.pareto],
        "configurations": [configuration_json(c, plan.chains) for c in plan.configurations],
        "parts": [part_json(p) for p in plan.parts],
    }
    if timings:
        out["timings"] = {k: round(float(v), 4) for k, v in plan.timings.items()}
    for name, serialise in PLAN_RESULTS.items():
        value = getattr(plan, name, None)
        if value is not None:
            out.update(serialise(value))
    return out


# -- shop floor: setup times, stock and cost, schedules, the setup front ----------------------


def changeover_json(change, steps: bool = True) -> dict:
    """Return a changeover (or a build) as plan.json holds it: time (s), operations, steps.

    Times are ``time`` in the plan's time unit (s), never ``seconds``: a plan.json written
    without its timings holds no key of that name.
    """
    out: dict[str, Any] = {
        "time": round(change.seconds, DIGITS),
        "tmu": round(change.tmu, 4),
        "operations": dict(change.operations),
    }
    if steps:
        out["steps"] = [_step_json(s) for s in change.steps]
    return out


def _step_json(step) -> dict:
    out: dict[str, Any] = {
        "finger": step.finger,
        "operation": step.operation,
        "module": step.module,
    }
    if step.carried:
        out["carried"] = list(step.carried)
    if step.on:
        out["on"] = step.on
    if step.becomes:
        out["becomes"] = step.becomes
    return out


def setup_table_json(table) -> dict:
    """Return a setup table: every MTM block's TMU and each operation's blocks."""
    return {
        "file": table.path,
        "source": table.source,
        "assumed": list(table.assumed),
        "s_per_tmu": TMU_SECONDS,
        "blocks": {code: tmu for code, tmu in table.blocks.items()},
        "operations": {op: list(codes) for op, codes in table.operations.items()},
        "turnable": [list(g) for g in table.turnable],
        "bolt_side": table.bolt_side,
    }


def _configuration_setup_json(setup) -> dict:
    change = None
    if setup.changeover is not None:
        change = {"from": setup.previous, **changeover_json(setup.changeover)}
    return {"setup": {"build": changeover_json(setup.build, steps=False), "changeover": change}}


def _plan_setup_json(setup) -> dict:
    return {
        "setup": {
            "time": round(setup.seconds, DIGITS),
            "tmu": round(setup.tmu, 4),
            "changeovers": setup.changeovers,
            "order": "exact" if setup.exact else "greedy",
            "table": setup_table_json(setup.table),
        }
    }


def _stock_json(stock) -> dict:
    items = []
    for item in stock.items:
        entry: dict[str, Any] = {
            "module": item.module,
            "right": item.right,
            "left": item.left,
            "total": item.total,
            "kit_per_finger": item.kit,
            "enough": item.enough,
        }
        if item.price is not None:
            entry["price"] = item.price
        items.append(entry)
    out: dict[str, Any] = {"modules": items}
    if stock.cost is not None:
        out.update(currency=stock.currency, cost=round(stock.cost, DIGITS))
        out["unpriced"] = list(stock.unpriced)
    return {"stock": out}


def _schedule_json(schedule) -> dict:
    rows = []
    for row in schedule.rows:
        cycle = None if row.cycle_seconds is None else round(row.cycle_seconds, DIGITS)
        rows.append(
            {
                "part": row.part,
                "lot": row.lot,
                "line": row.line,
                "configuration": row.configuration,
                "cycle_time": cycle,
            }
        )
    changes = [
        {
            "row": c.row,
            "from": c.source,
            "to": c.target,
            **changeover_json(c.changeover, steps=False),
        }
        for c in schedule.changeovers
    ]
    return {
        "schedule": {
            "file": schedule.file,
            "ordered": schedule.ordered,
            "order": "given" if schedule.ordered else ("exact" if schedule.exact else "greedy"),
            "rows": rows,
            "first": schedule.first,
            "build_time": round(schedule.build_seconds, DIGITS),
            "changeovers": changes,
            "setup_time": round(schedule.setup_seconds, DIGITS),
            "gripping_time": round(schedule.gripping_seconds, DIGITS),
        }
    }


def _setup_front_json(front) -> dict:
    return {
        "setup_front": {
            "complete": front.complete,
            "points": [
                {
                    "setup_time": round(p.setup_seconds, DIGITS),
                    "gripped": p.gripped,
                    "utility": round(p.utility, DIGITS),
                    "configurations": [list(c) for c in p.configurations],
                    "status": str(p.status),
                    "plan": p.plan,
                }
                for p in front.points
            ],
        }
    }


CONFIGURATION_RESULTS["setup"] = _configuration_setup_json
PLAN_RESULTS["setup"] = _plan_setup_json
PLAN_RESULTS["setup_front"] = _setup_front_json
PLAN_RESULTS["stock"] = _stock_json
PLAN_RESULTS["schedule"] = _schedule_json
