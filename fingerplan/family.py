"""Plan a part family: per-part stages (on an executor), then the verified CP-SAT cover."""

from __future__ import annotations

import functools
import logging
import math
import time

import numpy as np

from fingerplan.configurations import configurations
from fingerplan.executors import make_executor
from fingerplan.geometry.kinematics import finger_boxes, mirror_x
from fingerplan.geometry.placement import PLACEMENT_RULES
from fingerplan.model import Settings, load_gripper, load_kit
from fingerplan.model.utility import CRITERIA, ScoreRanges, flexibility_levels
from fingerplan.pipeline import (
    Candidates,
    CollisionOracle,
    PartGrasps,
    as_task,
    candidate_stage,
    grasp_stage,
    width_range,
)
from fingerplan.plan import PartOutcome, Plan, PlannedConfiguration, rounded, utility_dict
from fingerplan.solvers.cover import (
    UTILITY_SCALE,
    CoverData,
    CoverSettings,
    module_changes,
    solve_cover,
)
from fingerplan.stop import STOP

__all__ = ["plan_family", "part_stage", "cover_data", "cover_plan", "collect"]

log = logging.getLogger(__name__)

_FLEX = CRITERIA.index("flexibility")


def part_stage(task, gripper, pad_size, widths, chains, ranges, settings):
    """Run the whole per-part stage; a module-level function, so it pickles for workers.

    Returns
    -------
    (PartGrasps, Candidates or None)
    """
    grasps = grasp_stage(task, gripper, pad_size, widths, settings)
    if grasps.status != "ok":
        return grasps, None
    return grasps, candidate_stage(grasps, chains, gripper, ranges, settings)


def part_stage_for(gripper, kit, chains, settings):
    """Return :func:`part_stage` bound to a gripper, kit and its valid chains, for workers."""
    return functools.partial(
        part_stage,
        gripper=gripper,
        pad_size=kit.tip.pad_size,
        widths=width_range(chains, gripper),
        chains=chains,
        ranges=ScoreRanges.of(gripper, kit),
        settings=settings,
    )


def _weights_int(settings: Settings) -> np.ndarray:
    return np.rint(settings.weights.vector() * UTILITY_SCALE).astype(np.int64)


def cover_data(stages, candidates, chains, settings: Settings) -> tuple[CoverData, list]:
    """Build the cover instance: one candidate per (part, grasp variant, configuration).

    Returns
    -------
    CoverData
    index : list of (part, row)
        Where each cover candidate comes from.
    """
    weights = _weights_int(settings)
    partial = weights.copy()
    partial[_FLEX] = 0
    rows, utility, index = [], [], []
    for p, cand in enumerate(candidates):
        if cand is None or len(cand) == 0:
            continue
        rows.append(np.stack([np.full(len(cand), p), cand.variant, cand.config], axis=1))
        utility.append(cand.scores @ partial)
        index.extend((p, r) for r in range(len(cand)))
    n_parts = len(stages)
    ranges_flex = flexibility_levels(n_parts)
    sequences = tuple(
        tuple(int(m) for m in chains.sequences.modules[i, : chains.sequences.lengths[i]])
        for i in range(len(chains))
    )
    data = CoverData(
        n_parts=n_parts,
        sequences=sequences,
        candidates=np.concatenate(rows) if rows else np.zeros((0, 3), np.int64),
        utility=np.concatenate(utility) if utility else np.zeros(0, np.int64),
        flex_weight=int(weights[_FLEX]),
        flex_levels=ranges_flex,
    )
    return data, index


def _describe(counts: dict) -> str:
    items = sorted(((n, r) for r, n in counts.items() if n), reverse=True)
    return ", ".join(f"{n} {r.replace('_', ' ')}" for n, r in items)


def _missed_reason(stage: PartGrasps, cand: Candidates | None, oracle_fails: dict, limited: bool):
    """Why a part is not gripped, in words, and the counts behind it by step and rule."""
    reasons = {
        "grasps": {k: v for k, v in stage.counts.items() if k not in ("found", "hold") and v}
    }
    if stage.status != "ok":
        return stage.reason, reasons
    refused = {k: v for k, v in (cand.refused if cand else {}).items() if v}
    reasons["configurations"] = refused
    if cand is None or len(cand) == 0:
        return (
            f"every configuration is refused for each of its {len(stage.grasps)} grasps: "
            + (_describe(refused) or "no configuration"),
            reasons,
        )
    if oracle_fails:
        reasons["motion"] = dict(oracle_fails)
        if sum(oracle_fails.values()) >= len(cand):
            return "every candidate configuration collides: " + _describe(oracle_fails), reasons
    if limited:
        return "not gripped within the allowed number of configurations", reasons
    return "no verified configuration was found in the time limit", reasons


def plan_family(
    parts,
    gripper,
    kit,
    settings: Settings | None = None,
    *,
    executor: str = "local",
    poses=None,
    progress=None,
    solver_progress=None,
    model: str = "auto",
) -> Plan:
    """Plan the fewest finger configurations that grip a part family with the best utility.

    Parameters
    ----------
    parts : sequence
        Part files (paths), ``(name, bytes[, type])`` pairs or trimesh meshes.
    gripper, kit : str or record
        Built-in names, TOML paths or records.
    settings : Settings, optional
    executor : str
        Where the per-part stage runs: ``local``, ``processes[:N]``, ``dask-local[:N]`` or
        ``dask://HOST:PORT``.
    poses : sequence of (4, 4) or None, optional
        A resting pose per part (None: the stable pose is found).
    progress : callable, optional
        ``progress(outcome)`` as each part's stage finishes.
    solver_progress : callable, optional
        ``solver_progress(stage, objective, bound)`` for each improving verified solution.
    model : {"auto", "enumerate", "sequence"}
        Enumerate every sequence and select among them (exact, for kits that can be
        enumerated), or decide the configurations with the sequence model (kits beyond
        enumeration); ``auto`` picks by the kit's number of sequences.

    Returns
    -------
    Plan
        Every part is accounted for: gripped, ungrippable (with reasons) or failed.
    """
    settings = settings or Settings()
    gripper, kit = load_gripper(gripper), load_kit(kit)
    start = time.perf_counter()
    timings = {}
    poses = list(poses) if poses is not None else [None] * len(parts)
    tasks = [as_task(item, i, poses[i]) for i, item in enumerate(parts)]
    if choose_model(kit, model) == "sequence":
        # Too many sequences to enumerate: prepare the parts' grasps only, and let the
        # sequence model decide the configurations.
        grasp_fn = functools.partial(
            grasp_stage,
            gripper=gripper,
            pad_size=kit.tip.pad_size,
            widths=(0.0, math.inf),
            settings=settings,
        )
        t = time.perf_counter()
        with make_executor(executor) as ex:
            outcomes = ex.map(grasp_fn, tasks, on_done=progress, stop=lambda: STOP.requested)
        timings["parts"] = time.perf_counter() - t
        stages = [
            o.value if o.ok else PartGrasps(t.name, t.source, "failed", "task_failed", o.error)
            for t, o in zip(tasks, outcomes, strict=True)
        ]
        plan = plan_with_sequence_model(stages, kit, gripper, settings, solver_progress)
        timings.update(plan.timings)
        timings["total"] = time.perf_counter() - start
        object.__setattr__(plan, "timings", timings)
        if STOP.requested:
            object.__setattr__(plan, "interrupted", True)
        return plan
    config_set = configurations(kit, gripper)
    chains = config_set.valid
    timings["configurations"] = config_set.seconds
    stage_fn = part_stage_for(gripper, kit, chains, settings)
    t = time.perf_counter()
    with make_executor(executor) as ex:
        outcomes = ex.map(stage_fn, tasks, on_done=progress, stop=lambda: STOP.requested)
    timings["parts"] = time.perf_counter() - t
    stages, candidates = collect(tasks, outcomes)
    timings["grasps"] = sum(s.seconds.get("total", 0.0) for s in stages)
    timings["candidates"] = sum(c.seconds for c in candidates if c is not None)

    plan = cover_plan(stages, candidates, chains, kit, gripper, settings, solver_progress)
    timings.update(plan.timings)
    timings["total"] = time.perf_counter() - start
    object.__setattr__(plan, "timings", timings)
    return plan


def collect(tasks, outcomes) -> tuple[list, list]:
    """Unpack executor outcomes into stages and candidates; a failed task is a failed part."""
    stages, candidates = [], []
    for task, outcome in zip(tasks, outcomes, strict=True):
        if outcome.ok:
            stages.append(outcome.value[0])
            candidates.append(outcome.value[1])
        else:
            first = outcome.error.splitlines()[0] if outcome.error else "the task failed"
            if first == "stopped":
                first = "not prepared: the run was stopped (Ctrl-C) first"
            stages.append(PartGrasps(task.name, task.source, "failed", "task_failed", first))
            candidates.append(None)
    return stages, candidates


def cover_plan(
    stages, candidates, chains, kit, gripper, settings, solver_progress=None, pareto=True
) -> Plan:
    """Solve the verified cover of prepared parts and assemble the plan.

    Parameters
    ----------
    stages : list of PartGrasps
    candidates : list of Candidates or None
    chains : Chains
        The configurations the candidates index.
    kit, gripper : records
    settings : Settings
    solver_progress : callable, optional
    pareto : bool
        Also solve the Pareto front (best utility with 1, 2, ... configurations).

    Returns
    -------
    Plan
    """
    data, index = cover_data(stages, candidates, chains, settings)
    oracle = CollisionOracle(stages, candidates, chains, gripper, settings)

    def ask(idx):
        verdict = np.zeros(len(idx), dtype=bool)
        groups = {}
        for k, c in enumerate(np.asarray(idx).tolist()):
            p, v, config = (int(x) for x in data.candidates[c])
            groups.setdefault((p, v), []).append((k, config))
        for (p, v), items in groups.items():
            ok = oracle.check(p, v, [config for _, config in items])
            for (k, _), good in zip(items, ok, strict=True):
                verdict[k] = good
        return verdict

    cover = solve_cover(
        data,
        ask,
        CoverSettings(
            time_limit=settings.time_limit,
            workers=settings.workers,
            seed=settings.seed,
            max_configs=settings.max_configs,
            pareto=pareto,
        ),
        progress=solver_progress,
        stop=STOP,
    )
    plan = _assemble(kit, gripper, settings, chains, stages, candidates, data, index, cover, oracle)
    if cover.stopped or STOP.requested:
        object.__setattr__(plan, "interrupted", True)
    object.__setattr__(
        plan, "timings", {"cover": cover.solve_seconds, "collisions": oracle.seconds}
    )
    return plan


def _assemble(kit, gripper, settings, chains, stages, candidates, data, index, cover, oracle):
    weights = settings.weights
    order = list(cover.sequences)
    ids = {s: f"K{i + 1}" for i, s in enumerate(order)}
    served = {s: [] for s in order}
    picked = {p: int(c) for p, c in enumerate(cover.assignment) if c >= 0}
    for p, c in picked.items():
        served[int(data.candidates[c, 2])].append(stages[p].name)
    flex = data.flex_levels
    outcomes, scenes = [], {}
    oracle_fails = {}
    for (p, _variant, _config), (code, _module) in oracle.cache.items():
        if code:
            rule = PLACEMENT_RULES[code - 1]
            counts = oracle_fails.setdefault(p, {})
            counts[rule] = counts.get(rule, 0) + 1
    limited = settings.max_configs is not None and cover.configurations >= settings.max_configs
    for p, stage in enumerate(stages):
        cand = candidates[p]
        if p not in picked:
            status = "failed" if stage.status == "failed" else "ungrippable"
            reason, reasons = _missed_reason(stage, cand, oracle_fails.get(p, {}), limited)
            outcomes.append(
                PartOutcome(stage.name, stage.source, status, reason, reasons, None, stage.warnings)
            )
            continue
        c = picked[p]
        _, row = index[c]
        chain = int(cand.config[row])
        variant = cand.variants[int(cand.variant[row])]
        config_id = ids[chain]
        frame = oracle.frame(p, int(cand.variant[row]))
        shift = np.eye(4)
        shift[:3, 3] = cand.part_shift[row]
        part_to_gripper = shift @ frame.rest_to_grasp @ stage.pose.part_to_rest
        rest_to_file = stage.pose.rest_to_part
        scores = cand.scores[row].copy()
        scores[_FLEX] = flex[len(served[chain])]
        jaw = float(cand.jaw_x[row])
        one = chains.subset([chain])
        right = finger_boxes(one, jaw)[0]
        tip = int(one.tip_slot[0])
        right = right[: tip + 1]
        left = mirror_x(right)
        config = chains.sequences.configuration(chain)
        pad = chains.pad_center[chain]
        grasp = variant.grasp
        quality = variant.quality
        rot = rest_to_file[:3, :3]
        contacts = quality.contacts
        data_out = {
            "mass": stage.mass,
            "center_of_mass": rounded(stage.center_of_mass),
            "pose": rounded(stage.pose.part_to_rest),
            "grasp": {
                "kind": grasp.kind,
                "points": rounded(grasp.points @ rot.T + rest_to_file[:3, 3]),
                "normals": rounded(grasp.normals @ rot.T),
                "width": round(float(grasp.width), 6),
                "slide": round(float(variant.slide), 6),
                "contacts": [
                    {
                        "point": rounded(rot @ contacts.points[i] + rest_to_file[:3, 3]),
                        "normal": rounded(rot @ contacts.normals[i]),
                        "mu": float(contacts.mu[i]),
                        **(
                            {"torsional_mu": float(contacts.torsional_mu[i])}
                            if contacts.torsional_mu[i] > 0
                            else {}
                        ),
                    }
                    for i in range(len(contacts))
                ],
                "torque_scale": round(stage.torque_scale, 6),
                **quality.to_dict(),
            },
            "part_to_gripper": rounded(part_to_gripper),
            "jaw_x": round(jaw, 6),
            "pre_grasp_jaw_x": round(float(cand.pre_jaw_x[row]), 6),
            "table_z": round(float(cand.table_z[row]), 6),
            "pads": [
                {
                    "finger": "right",
                    "center": rounded([jaw + pad[0], pad[1], pad[2]]),
                    "normal": [-1, 0, 0],
                },
                {
                    "finger": "left",
                    "center": rounded([-(jaw + pad[0]), pad[1], pad[2]]),
                    "normal": [1, 0, 0],
                },
            ],
            "boxes": {
                "right": [
                    {"module": m, "box": rounded(b)}
                    for m, b in zip(config.right_modules, right, strict=True)
                ],
                "left": [
                    {"module": m, "box": rounded(b)}
                    for m, b in zip(config.left_modules, left, strict=True)
                ],
            },
            "utility": utility_dict(scores, weights),
        }
        vertices_g = (
            np.c_[stage.vertices, np.ones(len(stage.vertices))] @ (shift @ frame.rest_to_grasp).T
        )[:, :3]
        scenes[stage.name] = {
            "vertices": vertices_g,
            "faces": stage.faces,
            "jaw_x": jaw,
            "table_z": float(cand.table_z[row]),
        }
        outcomes.append(
            PartOutcome(
                stage.name, stage.source, "gripped", "", {}, config_id, stage.warnings, data_out
            )
        )
    planned = []
    previous = None
    for s in order:
        config = chains.sequences.configuration(s)
        changes = (
            None
            if previous is None
            else module_changes(data.sequences[previous], data.sequences[s])
        )
        planned.append(PlannedConfiguration(ids[s], config, s, tuple(served[s]), changes))
        previous = s
    objective = {
        "gripped": cover.gripped,
        "configurations": cover.configurations,
        "utility": round(cover.utility, 6),
        "mean_utility": round(cover.utility / cover.gripped, 6) if cover.gripped else None,
        "module_changes": cover.module_changes,
        "bound": round(cover.bound, 6),
        "gap": round(cover.gap, 6),
    }
    solver = {
        "stages": cover.stages,
        "oracle_calls": cover.oracle_calls,
        "cuts": cover.cuts,
        "candidates": int(len(data.candidates)),
        "sequences": int(len(chains)),
    }
    return Plan(
        kit=kit,
        gripper=gripper,
        settings=settings,
        chains=chains,
        configurations=tuple(planned),
        parts=tuple(outcomes),
        status=cover.status,
        objective=objective,
        solver=solver,
        pareto=cover.pareto,
        timings={},
        scenes=scenes,
    )


# -- kits beyond enumeration: the sequence model ----------------------------------------------


ENUMERATION_LIMIT = 2_000_000
"""Kits with more sequences than this are planned through the sequence model by default."""


def choose_model(kit, requested: str) -> str:
    """Return ``"enumerate"`` or ``"sequence"`` for a kit (``"auto"`` decides by its size)."""
    from fingerplan.model import InputError
    from fingerplan.model.sequences import count_sequences

    if requested not in ("auto", "enumerate", "sequence"):
        raise InputError(f"model must be auto, enumerate or sequence, got {requested!r}", "--model")
    if requested != "auto":
        return requested
    return "sequence" if count_sequences(kit) > ENUMERATION_LIMIT else "enumerate"


class _SequenceOracle:
    """Exact verdicts of (part, grasp, sequence) for the sequence model, cached."""

    def __init__(self, stages, kit, gripper, settings):
        self.stages, self.kit, self.gripper, self.settings = stages, kit, gripper, settings
        self.ranges = ScoreRanges.of(gripper, kit)
        self.cache = {}

    def __call__(self, part, grasp, sequence) -> bool:
        from dataclasses import replace

        from fingerplan.geometry.kinematics import forward_kinematics
        from fingerplan.model import SequenceSet

        key = (part, grasp, tuple(sequence))
        if key not in self.cache:
            chains = forward_kinematics(SequenceSet.from_configurations(self.kit, [sequence]))
            stage = replace(self.stages[part], grasps=(self.stages[part].grasps[grasp],))
            cand = candidate_stage(stage, chains, self.gripper, self.ranges, self.settings)
            ok = False
            if len(cand):
                oracle = CollisionOracle([stage], [cand], chains, self.gripper, self.settings)
                ok = bool(oracle.check(0, int(cand.variant[0]), [0])[0])
            self.cache[key] = ok
        return self.cache[key]


def plan_with_sequence_model(stages, kit, gripper, settings, solver_progress=None):
    """Plan prepared parts with configurations decided by the sequence model.

    A greedy pass (one slot at a time, each the sequence that grips most remaining parts)
    gives the number of slots K and a verified starting plan; the K-slot model then
    optimises the whole plan. The final assignment is solved exactly over the sequences
    the model proposed (the enumeration path on that pool), so the plan is as good as the
    model's and every number in it comes from the same exact pipeline.

    Returns
    -------
    Plan
    """
    from fingerplan.geometry.checks import check_chains
    from fingerplan.geometry.kinematics import forward_kinematics
    from fingerplan.geometry.placement import GraspFrame
    from fingerplan.model import SequenceSet
    from fingerplan.solvers.cover_sequences import (
        Demand,
        SequenceCoverSettings,
        solve_sequence_cover,
    )

    start = time.perf_counter()
    ranges = ScoreRanges.of(gripper, kit)
    demands = []
    for p, stage in enumerate(stages):
        if stage.status != "ok":
            continue
        for g, ranked in enumerate(stage.grasps):
            grasp = ranked.grasp
            frame = GraspFrame.build(
                stage.vertices,
                stage.faces,
                grasp.points,
                grasp.axis,
                grasp.width,
                stage.center_of_mass_rest,
                stage.mass,
            )
            demands.append(
                Demand(p, g, grasp.width, frame.height, frame.part_height, frame.half_extent)
            )
    oracle = _SequenceOracle(stages, kit, gripper, settings)
    budget = settings.time_limit

    def cover(parts, slots, time_limit, initial=None, partial=False):
        chosen = [d for d in demands if d.part in parts]
        options = SequenceCoverSettings(
            slots=slots,
            weights=settings.weights.vector(),
            ranges=ranges,
            pre_grasp_margin=settings.pre_grasp_margin,
            table_clearance=settings.table_clearance,
            housing_clearance=settings.housing_clearance,
            time_limit=time_limit,
            workers=settings.workers,
            seed=settings.seed,
        )
        return solve_sequence_cover(
            kit,
            gripper,
            len(stages),
            chosen,
            oracle,
            options,
            solver_progress,
            STOP,
            initial,
            partial,
        )

    # Greedy: one slot at a time, the sequence that grips most of the remaining parts.
    remaining = {d.part for d in demands}
    pool, greedy_seqs, greedy_assign = [], [], {}
    limit = settings.max_configs or len(stages)
    while remaining and len(greedy_seqs) < limit and not STOP.requested:
        left = budget - (time.perf_counter() - start)
        if left <= 0:
            break
        one = cover(remaining, 1, max(1.0, left / 4), partial=True)
        pool.extend(one.proposed)
        if not one.sequences or not one.assignment:
            break
        seq = one.sequences[0]
        greedy_seqs.append(seq)
        pool.append(seq)
        for p, (g, _) in one.assignment.items():
            greedy_assign[p] = (g, len(greedy_seqs) - 1)
            remaining.discard(p)
    # One slot per greedy configuration, and one more for the parts the greedy pass left.
    slots = max(1, len(greedy_seqs) + (1 if remaining else 0))
    if settings.max_configs is not None:
        slots = min(slots, settings.max_configs)
    left = budget - (time.perf_counter() - start)
    main = None
    if left > 0 and demands and not STOP.requested:
        main = cover({d.part for d in demands}, slots, left, (greedy_seqs, greedy_assign))
        pool.extend(main.proposed)
        pool.extend(main.sequences)
    # The final, exact assignment over the sequences found.
    unique = list(dict.fromkeys(tuple(s) for s in pool))
    if unique:
        chains = forward_kinematics(SequenceSet.from_configurations(kit, unique))
        valid = check_chains(chains, gripper).valid
        chains = chains.subset(valid)
    else:
        chains = forward_kinematics(SequenceSet.from_configurations(kit, [()])).subset([])
    candidates = [
        candidate_stage(s, chains, gripper, ranges, settings) if s.status == "ok" else None
        for s in stages
    ]
    final = settings.replace(time_limit=max(5.0, settings.time_limit * 0.2))
    plan = cover_plan(stages, candidates, chains, kit, gripper, final, solver_progress)
    status = plan.status
    if main is not None and main.status != "OPTIMAL" and status == "OPTIMAL":
        status = "FEASIBLE"  # optimal over the pool, not proven over every sequence
    if main is None:
        status = "FEASIBLE" if plan.gripped else plan.status
    solver = dict(plan.solver)
    solver["model"] = "sequence"
    solver["sequence_model"] = {
        "status": None if main is None else main.status,
        "slots": slots,
        "greedy_configurations": len(greedy_seqs),
        "iterations": None if main is None else main.iterations,
        "cuts": None if main is None else main.cuts,
        "oracle_calls": len(oracle.cache),
        "utility": None if main is None else round(main.objective, 6),
        "bound": None if main is None else round(main.bound, 6),
        "variables": None if main is None else main.model_size.get("variables"),
        "constraints": None if main is None else main.model_size.get("constraints"),
        "pool": len(unique),
    }
    objective = dict(plan.objective)
    if main is not None and main.status in ("OPTIMAL", "FEASIBLE"):
        bound = max(objective["utility"], main.bound)
        objective["bound"] = round(bound, 6)
        objective["gap"] = round(0.0 if bound <= 0 else (bound - objective["utility"]) / bound, 6)
    object.__setattr__(plan, "status", status)
    object.__setattr__(plan, "solver", solver)
    object.__setattr__(plan, "objective", objective)
    object.__setattr__(
        plan, "timings", {**plan.timings, "sequence_model": time.perf_counter() - start}
    )
    return plan
