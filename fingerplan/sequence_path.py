"""The sequence-model path: configurations decided by CP-SAT, for kits beyond enumeration.

A greedy pass (one slot at a time, each the sequence that grips most remaining parts)
gives the number of slots K and a verified starting plan; the K-slot model then optimises
the whole plan. The final assignment is solved exactly over the sequences the model
proposed (the enumeration path on that pool), so the plan is as good as the model's and
every number in it comes from the same exact pipeline and the same verifiers.

Time budget: each greedy step gets :data:`GREEDY_SHARE` of the time left (at least
:data:`GREEDY_MIN` s), the K-slot model what then remains, and the final selection over
the pool :data:`FINAL_SHARE` of the time limit (at least :data:`FINAL_MIN` s).
"""

from __future__ import annotations

import time
from dataclasses import replace

from fingerplan.geometry.checks import check_chains
from fingerplan.geometry.kinematics import forward_kinematics
from fingerplan.geometry.placement import GraspFrame
from fingerplan.model import PlanStatus, SequenceSet
from fingerplan.model.utility import ScoreRanges
from fingerplan.pipeline import candidate_stage
from fingerplan.results import Plan, SequenceModelReport
from fingerplan.solvers.cover_sequences import Demand, solve_sequence_cover
from fingerplan.solvers.settings import sequence_cover_settings
from fingerplan.stop import StopRequest
from fingerplan.verify import VERIFIERS, CandidatePool, VerifierChain

from . import cover_path

__all__ = ["solve", "GREEDY_SHARE", "GREEDY_MIN", "FINAL_SHARE", "FINAL_MIN"]

GREEDY_SHARE = 0.25
"""Share of the time left that one greedy step may take."""
GREEDY_MIN = 1.0
"""Least seconds of one greedy step."""
FINAL_SHARE = 0.2
"""Share of the time limit for the exact selection over the proposed sequences."""
FINAL_MIN = 5.0
"""Least seconds of the exact selection."""


class SequenceVerifier:
    """Exact verdicts of (part, grasp, sequence) for the sequence model, cached.

    The sequence is placed like an enumerated configuration (the cheap rules of the
    per-part stage) and then asked of the same verifiers as every other candidate.
    """

    def __init__(self, stages, kit, gripper, settings, verifiers=VERIFIERS):
        self.stages, self.kit, self.gripper, self.settings = stages, kit, gripper, settings
        self.verifiers = verifiers
        self.ranges = ScoreRanges.of(gripper, kit, settings.mu)
        self.cache: dict = {}

    def __call__(self, part, grasp, sequence) -> bool:
        """Return whether the part, held by its grasp, passes every check in this sequence."""
        key = (part, grasp, tuple(sequence))
        if key not in self.cache:
            chains = forward_kinematics(SequenceSet.from_configurations(self.kit, [sequence]))
            view, ranked = _flat_grasps(self.stages[part])[grasp]
            stage = replace(view, grasps=(ranked,), alternatives=())
            cand = candidate_stage(stage, chains, self.gripper, self.ranges, self.settings)
            ok = False
            if len(cand):
                pool = CandidatePool([stage], [cand], chains, self.gripper, self.settings)
                chain = VerifierChain(pool, self.verifiers)
                ok = bool(chain.check(0, int(cand.variant[0]), [0])[0])
            self.cache[key] = ok
        return self.cache[key]


def _flat_grasps(stage) -> list:
    """Every grasp of a part over the poses it may be planned in: (part in that pose, grasp)."""
    return [(view, ranked) for view in stage.presentations for ranked in view.grasps]


def _demands(stages, ranges: ScoreRanges) -> list:
    demands = []
    for p, stage in enumerate(stages):
        if stage.status != "ok":
            continue
        for g, (view, ranked) in enumerate(_flat_grasps(stage)):
            grasp = ranked.grasp
            quality = ranges.quality(ranked.quality.epsilon_lower, ranked.quality.required_force)
            frame = GraspFrame.build(
                view.vertices,
                view.faces,
                grasp.points,
                grasp.axis,
                grasp.width,
                view.center_of_mass_rest,
                view.mass,
            )
            demands.append(
                Demand(
                    p,
                    g,
                    grasp.width,
                    frame.height,
                    frame.part_height,
                    frame.half_extent,
                    int(quality),
                )
            )
    return demands


def solve(
    stages,
    kit,
    gripper,
    settings,
    *,
    pareto: bool = True,
    setup_front: bool = False,
    stop: StopRequest | None = None,
    solver_progress=None,
    verifiers=VERIFIERS,
    executor: str = "local",
) -> Plan:
    """Plan prepared parts with configurations decided by the sequence model.

    Parameters
    ----------
    stages : list of PartGrasps
        The parts' grasps (found for any width).
    kit, gripper, settings
    pareto : bool
        Also solve the Pareto front of the final selection.
    setup_front : bool
        Also solve the front of utility against setup time of the final selection.
    stop : StopRequest, optional
    solver_progress : callable, optional
    verifiers : sequence of VerifierFactory
    executor : str
        Where a verifier may spread a batch of candidates of the final selection.

    Returns
    -------
    Plan
        ``solver.sequence_model`` says how the model went.
    """
    start = time.perf_counter()
    stopped = (lambda: stop.requested) if stop is not None else (lambda: False)
    ranges = ScoreRanges.of(gripper, kit, settings.mu)
    demands = _demands(stages, ranges)
    oracle = SequenceVerifier(stages, kit, gripper, settings, verifiers)
    budget = settings.time_limit

    def cover(parts, slots, time_limit, initial=None, partial=False):
        chosen = [d for d in demands if d.part in parts]
        options = sequence_cover_settings(
            settings, slots=slots, ranges=ranges, time_limit=time_limit
        )
        return solve_sequence_cover(
            kit,
            gripper,
            len(stages),
            chosen,
            oracle,
            options,
            solver_progress,
            stop,
            initial,
            partial,
        )

    # Greedy: one slot at a time, the sequence that grips most of the remaining parts.
    remaining = {d.part for d in demands}
    pool: list = []
    greedy_seqs: list = []
    greedy_assign: dict = {}
    limit = settings.max_configs or len(stages)
    while remaining and len(greedy_seqs) < limit and not stopped():
        left = budget - (time.perf_counter() - start)
        if left <= 0:
            break
        one = cover(remaining, 1, max(GREEDY_MIN, left * GREEDY_SHARE), partial=True)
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
    if left > 0 and demands and not stopped():
        main = cover({d.part for d in demands}, slots, left, (greedy_seqs, greedy_assign))
        pool.extend(main.proposed)
        pool.extend(main.sequences)
    # The final, exact assignment over the sequences found.
    unique = list(dict.fromkeys(tuple(s) for s in pool))
    if unique:
        chains = forward_kinematics(SequenceSet.from_configurations(kit, unique))
        chains = chains.subset(check_chains(chains, gripper).valid)
    else:
        chains = forward_kinematics(SequenceSet.from_configurations(kit, [()])).subset([])
    candidates = [
        candidate_stage(s, chains, gripper, ranges, settings) if s.status == "ok" else None
        for s in stages
    ]
    final = settings.replace(time_limit=max(FINAL_MIN, settings.time_limit * FINAL_SHARE))
    plan = cover_path.solve(
        stages,
        candidates,
        chains,
        kit,
        gripper,
        final,
        pareto=pareto,
        setup_front=setup_front,
        stop=stop,
        solver_progress=solver_progress,
        verifiers=verifiers,
        executor=executor,
    )
    # The final selection ran with a share of the time limit; the plan reports the settings
    # it was asked to plan with.
    status = plan.status
    if main is not None and main.status != "OPTIMAL" and status == "OPTIMAL":
        status = PlanStatus.FEASIBLE  # optimal over the pool, not proven over every sequence
    if main is None:
        status = PlanStatus.FEASIBLE if plan.gripped else plan.status
    report = SequenceModelReport(
        status=None if main is None else PlanStatus(main.status),
        slots=slots,
        greedy_configurations=len(greedy_seqs),
        iterations=None if main is None else main.iterations,
        cuts=None if main is None else main.cuts,
        oracle_calls=len(oracle.cache),
        utility=None if main is None else main.objective,
        bound=None if main is None else main.bound,
        variables=None if main is None else main.model_size.get("variables"),
        constraints=None if main is None else main.model_size.get("constraints"),
        pool=len(unique),
    )
    objective = plan.objective
    if main is not None and main.status in ("OPTIMAL", "FEASIBLE"):
        # Bound and gap of the reported (rounded) utility, as plan.json has always said.
        utility = round(objective.utility, 6)
        bound = max(utility, main.bound)
        gap = 0.0 if bound <= 0 else (bound - utility) / bound
        objective = replace(objective, bound=bound, gap=gap)
    return replace(
        plan,
        settings=settings,
        status=status,
        objective=objective,
        solver=replace(plan.solver, sequence_model=report),
        timings={**plan.timings, "sequence_model": time.perf_counter() - start},
    )
