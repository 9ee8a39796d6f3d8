"""The enumeration path: select configurations among the enumerated ones, then build the plan.

The candidates of every part become a :class:`~fingerplan.solvers.cover.CoverData`; the
CP-SAT cover asks the :class:`~fingerplan.verify.VerifierChain` about what it proposes;
:func:`assemble` turns the verified cover into the plan's typed records.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from fingerplan.geometry.kinematics import Chains, finger_boxes, mirror_x
from fingerplan.model import PartStatus, PlanStatus, Settings
from fingerplan.model.utility import CRITERIA, flexibility_levels
from fingerplan.pipeline import Candidates, PartGrasps
from fingerplan.results import (
    Grip,
    ModuleBox,
    Objective,
    Pad,
    ParetoPoint,
    PartOutcome,
    PlacedGrasp,
    Plan,
    PlannedConfiguration,
    SolverReport,
    StablePose,
    StageReport,
    UtilityScores,
)
from fingerplan.setup_times import changeover_cost, setup_front_of, setup_times, with_setup
from fingerplan.solvers.cover import UTILITY_SCALE, CoverData, module_changes, solve_cover
from fingerplan.solvers.settings import cover_settings
from fingerplan.stop import StopRequest
from fingerplan.verify import VERIFIERS, CandidatePool, VerifierChain

__all__ = ["cover_data", "solve", "assemble", "candidate_grip", "stable_pose_of"]

_FLEX = CRITERIA.index("flexibility")


def _weights_int(settings: Settings) -> np.ndarray:
    return np.rint(settings.weights.vector() * UTILITY_SCALE).astype(np.int64)


def cover_data(stages, candidates, chains: Chains, settings: Settings) -> tuple[CoverData, list]:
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
    rows: list = []
    utility: list = []
    index: list = []
    preference: list = []
    for p, cand in enumerate(candidates):
        if cand is None or len(cand) == 0:
            continue
        rows.append(np.stack([np.full(len(cand), p), cand.variant, cand.config], axis=1))
        utility.append(cand.scores @ partial)
        index.extend((p, r) for r in range(len(cand)))
        # a part planned among several poses: the more stable wins a tie
        among = stages[p].pose_among > 1
        shown = [stages[p].presented(v.pose).pose for v in cand.variants]
        rank = np.array([s.index if among and s else 0 for s in shown], dtype=np.int64)
        preference.append(rank[cand.variant])
    n_parts = len(stages)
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
        flex_levels=flexibility_levels(n_parts),
        preference=np.concatenate(preference) if any(p.any() for p in preference) else None,
    )
    return data, index


def solve(
    stages,
    candidates,
    chains: Chains,
    kit,
    gripper,
    settings: Settings,
    *,
    pareto: bool = True,
    setup_front: bool = False,
    stop: StopRequest | None = None,
    solver_progress=None,
    verifiers=VERIFIERS,
    executor: str = "local",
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
    pareto : bool
        Also solve the Pareto front (best utility with 1, 2, ... configurations).
    setup_front : bool
        Also solve the front of utility against setup time (where the kit has a setup
        table).
    stop : StopRequest, optional
    solver_progress : callable, optional
        ``solver_progress(stage, objective, bound)``.
    verifiers : sequence of VerifierFactory
    executor : str
        Where a verifier may spread a batch of candidates.

    Returns
    -------
    Plan
        Its timings hold the cover and each verifier; ``interrupted`` when stopped.
    """
    data, index = cover_data(stages, candidates, chains, settings)
    times = setup_times(kit)
    if times is not None:
        data = replace(data, changeover=changeover_cost(kit, times))
    pool = CandidatePool(stages, candidates, chains, gripper, settings, executor)
    chain = VerifierChain(pool, verifiers)

    def ask(idx):
        """Answer the cover: whether each candidate (by index) passes every verifier."""
        verdict = np.zeros(len(idx), dtype=bool)
        groups: dict = {}
        for k, c in enumerate(np.asarray(idx).tolist()):
            p, v, config = (int(x) for x in data.candidates[c])
            groups.setdefault((p, v), []).append((k, config))
        answers = chain.check_many(
            [(p, v, [config for _, config in items]) for (p, v), items in groups.items()]
        )
        for items, ok in zip(groups.values(), answers, strict=True):
            for (k, _), good in zip(items, ok, strict=True):
                verdict[k] = good
        return verdict

    cover = solve_cover(
        data,
        ask,
        cover_settings(settings, pareto=pareto),
        progress=solver_progress,
        stop=stop,
    )
    plan = assemble(kit, gripper, settings, chains, stages, candidates, data, index, cover, chain)
    timings = {"cover": cover.solve_seconds}
    if times is not None:
        plan = with_setup(plan, times)
        if setup_front and not cover.stopped and cover.gripped:
            t = time.perf_counter()
            front = setup_front_of(plan, data, ask, times, cover.assignment, stop)
            plan = replace(plan, setup_front=front)
            timings["setup_front"] = time.perf_counter() - t
    timings.update(chain.seconds)
    stopped = bool(cover.stopped or (stop is not None and stop.requested))
    return replace(plan, timings=timings, interrupted=stopped)


def _describe(counts: dict) -> str:
    items = sorted(((n, r) for r, n in counts.items() if n), reverse=True)
    return ", ".join(f"{n} {r.replace('_', ' ')}" for n, r in items)


def missed_reason(stage: PartGrasps, cand: Candidates | None, refused: dict, limited: bool):
    """Why a part is not gripped, in one line, and the counts behind it by step and rule.

    Parameters
    ----------
    stage : PartGrasps
    cand : Candidates or None
    refused : dict
        ``{step: {code: candidates}}`` the verifiers refused.
    limited : bool
        The plan has as many configurations as allowed.
    """
    reasons: dict = {
        "grasps": {k: v for k, v in stage.counts.items() if k not in ("found", "hold") and v}
    }
    if stage.status != "ok":
        return stage.reason, reasons
    cheap = {k: v for k, v in (cand.refused if cand else {}).items() if v}
    reasons["configurations"] = cheap
    if cand is None or len(cand) == 0:
        return (
            f"every configuration is refused for each of its {len(stage.grasps)} grasps: "
            + (_describe(cheap) or "no configuration"),
            reasons,
        )
    for step, counts in refused.items():
        reasons[step] = dict(counts)
    total = {code: n for counts in refused.values() for code, n in counts.items()}
    if total and sum(total.values()) >= len(cand):
        verb = "collides" if set(refused) == {"motion"} else "is refused when verified"
        return f"every candidate configuration {verb}: " + _describe(total), reasons
    if limited:
        return "not gripped within the allowed number of configurations", reasons
    return "no verified configuration was found in the time limit", reasons


def _grip(stage: PartGrasps, cand: Candidates, row: int, chains: Chains, frame, flex, weights):
    """Return the record of how candidate ``row`` holds the part, and its scene."""
    chain = int(cand.config[row])
    variant = cand.variants[int(cand.variant[row])]
    stage = stage.presented(variant.pose)
    assert stage.pose is not None and stage.vertices is not None
    shift = np.eye(4)
    shift[:3, 3] = cand.part_shift[row]
    part_to_gripper = shift @ frame.rest_to_grasp @ stage.pose.part_to_rest
    scores = cand.scores[row].copy()
    scores[_FLEX] = flex
    jaw = float(cand.jaw_x[row])
    one = chains.subset([chain])
    right = finger_boxes(one, jaw)[0]
    right = right[: int(one.tip_slot[0]) + 1]
    left = mirror_x(right)
    config = chains.sequences.configuration(chain)
    pad = chains.pad_center[chain]
    # towards the other finger, or away from it for an inside grip
    normal = tuple(int(v) for v in np.rint(chains.pad_normal[chain]))
    grip = Grip(
        mass=stage.mass,
        center_of_mass=stage.center_of_mass,
        pose=stage.pose.part_to_rest,
        grasp=PlacedGrasp.of(
            variant.grasp,
            variant.quality,
            stage.pose.rest_to_part,
            stage.torque_scale,
            slide=variant.slide,
        ),
        part_to_gripper=part_to_gripper,
        jaw_x=jaw,
        pre_grasp_jaw_x=float(cand.pre_jaw_x[row]),
        table_z=float(cand.table_z[row]),
        pads=(
            Pad("right", np.array([jaw + pad[0], pad[1], pad[2]]), normal),
            Pad("left", np.array([-(jaw + pad[0]), pad[1], pad[2]]), (-normal[0], *normal[1:])),
        ),
        right=tuple(ModuleBox(m, b) for m, b in zip(config.right_modules, right, strict=True)),
        left=tuple(ModuleBox(m, b) for m, b in zip(config.left_modules, left, strict=True)),
        utility=UtilityScores.of(scores, weights),
    )
    rest_to_gripper = shift @ frame.rest_to_grasp
    vertices = np.c_[stage.vertices, np.ones(len(stage.vertices))] @ rest_to_gripper.T
    scene = {
        "vertices": vertices[:, :3],
        "faces": stage.faces,
        "jaw_x": jaw,
        "table_z": float(cand.table_z[row]),
    }
    return grip, scene


def stable_pose_of(stage: PartGrasps) -> StablePose | None:
    """Return the stable pose a part is planned in, where it was chosen or given by number."""
    pose = stage.pose
    if pose is None or stage.pose_among < 1 or pose.given:
        return None
    return StablePose(pose.index, pose.tilt_angle_deg, pose.probability, stage.pose_among)


def candidate_grip(pool: CandidatePool, part: int, variant: int, config: int):
    """Return the grip (and scene) a candidate of a verifier's pool would give the plan.

    The same records :func:`assemble` makes for a chosen candidate (flexibility scored
    as for a one-part configuration), so that what a verifier checks is what the plan
    holds.
    """
    stage, cand = pool.parts[part], pool.candidates[part]
    assert cand is not None, f"part {part} has no candidates"
    row = pool.row(part, variant, config)
    flex = flexibility_levels(1)[1]
    frame = pool.frame(part, variant)
    return _grip(stage, cand, row, pool.chains, frame, flex, pool.settings.weights)


def assemble(kit, gripper, settings, chains, stages, candidates, data, index, cover, chain):
    """Turn a verified cover into the plan's records (timings are left to the caller)."""
    order = list(cover.sequences)
    ids = {s: f"K{i + 1}" for i, s in enumerate(order)}
    served: dict = {s: [] for s in order}
    picked = {p: int(c) for p, c in enumerate(cover.assignment) if c >= 0}
    for p, c in picked.items():
        served[int(data.candidates[c, 2])].append(stages[p].name)
    refused = chain.failures()
    limited = settings.max_configs is not None and cover.configurations >= settings.max_configs
    outcomes, scenes = [], {}
    for p, stage in enumerate(stages):
        cand = candidates[p]
        if p not in picked:
            status = PartStatus.FAILED if stage.status == "failed" else PartStatus.UNGRIPPABLE
            reason, reasons = missed_reason(stage, cand, refused.get(p, {}), limited)
            outcomes.append(
                PartOutcome(
                    stage.name,
                    stage.source,
                    status,
                    reason,
                    reasons,
                    None,
                    stage.warnings,
                    body=stage.body,
                )
            )
            continue
        _, row = index[picked[p]]
        config = int(cand.config[row])
        frame = chain.pool.frame(p, int(cand.variant[row]))
        level = data.flex_levels[len(served[config])]
        grip, scenes[stage.name] = _grip(stage, cand, row, chains, frame, level, settings.weights)
        shown = stage.presented(cand.variants[int(cand.variant[row])].pose)
        outcomes.append(
            PartOutcome(
                stage.name,
                stage.source,
                PartStatus.GRIPPED,
                "",
                {},
                ids[config],
                shown.warnings,
                grip,
                body=stage.body,
                stable_pose=stable_pose_of(shown),
            )
        )
    planned = []
    previous = None
    for s in order:
        changes = (
            None
            if previous is None
            else module_changes(data.sequences[previous], data.sequences[s])
        )
        planned.append(
            PlannedConfiguration(
                ids[s],
                chains.sequences.configuration(s),
                s,
                tuple(served[s]),
                changes,
                chains.pad_center[s].copy(),
            )
        )
        previous = s
    objective = Objective(
        gripped=cover.gripped,
        configurations=cover.configurations,
        utility=cover.utility,
        mean_utility=cover.utility / cover.gripped if cover.gripped else None,
        module_changes=cover.module_changes,
        bound=cover.bound,
        gap=cover.gap,
    )
    solver = SolverReport(
        stages=tuple(StageReport.of(s) for s in cover.stages),
        oracle_calls=cover.oracle_calls,
        cuts=cover.cuts,
        candidates=int(len(data.candidates)),
        sequences=int(len(chains)),
    )
    return Plan(
        kit=kit,
        gripper=gripper,
        settings=settings,
        chains=chains,
        configurations=tuple(planned),
        parts=tuple(outcomes),
        status=PlanStatus(cover.status),
        objective=objective,
        solver=solver,
        pareto=tuple(ParetoPoint.of(p) for p in cover.pareto),
        timings={},
        scenes=scenes,
    )
