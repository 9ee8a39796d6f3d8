"""Family cover through the sequence model: configurations as CP-SAT variables, not columns.

For kits too large to enumerate, the configurations themselves are decided by CP-SAT: K
slots of :mod:`~fingerplan.solvers.sequence_model` (exact integer geometry and every
object-independent rule), each part assigned to one used slot and one of its grasps. What
can be said linearly about a part is in the model: the grasp width within the slot's
stroke, the pad slid up the part until the fingertip clears the table, the part clear of
the housing, and every utility score (finger length, modules, cycle time, projection,
flexibility) as exact integer thresholds. Everything else about the part (collisions along
the motion, the fingers meeting, the jaw moments, whether a slid grasp still holds) is
asked of the oracle after each solution; a failure becomes a no-good on that sequence for
that part and grasp, in every slot, and CP-SAT solves again from a hint.

One solve optimises the lexicographic objective at once: parts gripped, then slots used
(fewest configurations), then total utility, as one weighted sum.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from ortools.sat.python import cp_model

from fingerplan.model import Gripper, Kit, Settings
from fingerplan.model.constants import TOLERANCES
from fingerplan.model.utility import CRITERIA, LEVELS, ScoreRanges, flexibility_levels, level

from .cover import UTILITY_SCALE, solve_stoppably
from .sequence_model import LENGTH_UNITS_PER_MM, SOLVER_PARAMETERS, build_sequence_model
from .status import solver_status

__all__ = ["Demand", "SequenceCoverSettings", "SequenceCoverResult", "solve_sequence_cover"]

UNITS = LENGTH_UNITS_PER_MM

_DEFAULTS = Settings()


@dataclass(frozen=True, eq=False, slots=True)
class Demand:
    """What one grasp of one part asks of a configuration (mm).

    Attributes
    ----------
    part, grasp : int
    width : float
        Between the contact planes.
    height : float
        Of the grasp points above the table.
    part_height : float
        Of the part's top above the table.
    half_extent : float
        Largest distance of the part from the grasp centre along the jaw axis.
    quality : int
        The grasp's quality level 1..5 (:func:`~fingerplan.model.utility.quality_level`) as
        found; a pad slid up the part changes the grasp, and the exact selection over the
        proposed sequences afterwards scores the slid grasp itself.
    """

    part: int
    grasp: int
    width: float
    height: float
    part_height: float
    half_extent: float
    quality: int = LEVELS


@dataclass(frozen=True, eq=False, slots=True)
class SequenceCoverSettings:
    """Settings of a sequence-model cover (mm, s).

    Made from a run's settings by :func:`~fingerplan.solvers.settings.sequence_cover_settings`;
    the defaults are those of :class:`~fingerplan.model.Settings`.
    """

    slots: int
    weights: np.ndarray
    ranges: ScoreRanges
    pre_grasp_margin: float = _DEFAULTS.pre_grasp_margin
    table_clearance: float = _DEFAULTS.table_clearance
    housing_clearance: float = _DEFAULTS.housing_clearance
    time_limit: float = _DEFAULTS.time_limit
    workers: int = _DEFAULTS.workers
    seed: int = _DEFAULTS.seed


@dataclass(frozen=True, eq=False, slots=True)
class SequenceCoverResult:
    """A verified plan from the sequence model.

    Attributes
    ----------
    status : str
        ``OPTIMAL`` when the last solve was proven optimal (and its solution passed the
        oracle): no better plan exists over every sequence of the kit. ``FEASIBLE`` when a
        time limit stopped it; ``NO_SOLUTION`` when no verified plan was found.
    sequences : list of tuple of str
        The configuration of each used slot.
    assignment : dict
        ``part -> (grasp, slot index into sequences)``.
    objective, bound : float
        Total utility (1..5 per part, summed) of the plan and the proven bound.
    iterations, cuts, oracle_calls : int
    seconds : float
    model_size : dict
    """

    status: str
    sequences: list
    assignment: dict
    objective: float
    bound: float
    iterations: int
    cuts: int
    oracle_calls: int
    seconds: float
    model_size: dict = field(default_factory=dict)
    proposed: list = field(default_factory=list)


def _thresholds(low: float, high: float, higher_is_better: bool, top: int) -> list:
    """Integer values (length units) where the score of a criterion changes.

    ``level(v / UNITS)`` steps at these values; returns, for j = 1..4, the smallest integer
    ``u >= 0`` at which the score has dropped (or risen) by j levels, exact against
    :func:`~fingerplan.model.utility.level` (checked around each step).
    """
    out = []
    span = high - low
    for j in range(1, LEVELS):
        guess = math.floor((low + j * span / LEVELS) * UNITS) - 2
        u = max(guess, 0)
        best = 5 - j if not higher_is_better else 1 + j
        while u <= top:
            score = int(level(u / UNITS, low, high, higher_is_better))
            if (not higher_is_better and score <= best) or (higher_is_better and score >= best):
                break
            u += 1
        out.append(u)
    return out


class _Builder:
    """The K-slot model with the part assignments and the utility."""

    def __init__(self, kit: Kit, gripper: Gripper, n_parts: int, demands, settings):
        self.settings = settings
        self.n_parts = n_parts
        self.demands = list(demands)
        sm = build_sequence_model(kit, gripper, settings.slots, symmetry_breaking=True)
        self.sm = sm
        m = sm.model
        self.m = m
        s = settings
        k_range = range(s.slots)
        w = [int(round(x)) for x in np.asarray(s.weights) * UTILITY_SCALE]
        weight = dict(zip(CRITERIA, w, strict=True))
        r = s.ranges
        x_open, x_closed = gripper.jaw_open_x, gripper.jaw_closed_x
        tc = round(s.table_clearance * UNITS)
        hc = s.housing_clearance

        # Reach of each slot: the largest z of its boxes (an empty position's box is a
        # point at the tip's interface, never beyond the tip, so all positions may count).
        self.depth = {}
        for k in k_range:
            zmax = [sm.tip_box[k, 5], sm.base_box[5]]
            zmax += [sm.box[k, i, 5] for i in range(sm.length)]
            bound = 10 * max(1, abs(int(sm.base_box[5]))) + 10**6
            reach = m.new_int_var(-bound, bound, f"reach_{k}")
            m.add_max_equality(reach, zmax)
            self.depth[k] = reach - sm.pad_z[k]

        # Per-slot scores: modules (by table) and projection (thresholds on |Y|).
        top = round(r.projection[1] * UNITS) + 1
        proj_steps = _thresholds(*r.projection, False, top)
        n_max = sm.length
        module_levels = [int(level(n + 2, *r.modules)) for n in range(n_max + 1)]
        self.slot_score = {}
        for k in k_range:
            mod = m.new_int_var(1, LEVELS, f"modules_score_{k}")
            m.add_element(sm.n_modules[k], module_levels, mod)
            drops = []
            for j, t in enumerate(proj_steps):
                b = m.new_bool_var(f"projection_drop_{k}_{j}")
                m.add(sm.abs_pad_y[k] <= t - 1).only_enforce_if(~b)
                drops.append(b)
            self.slot_score[k] = weight["modules"] * mod + weight["projection"] * (
                LEVELS - sum(drops)
            )

        len_steps = _thresholds(*r.finger_length, False, round(r.finger_length[1] * UNITS) + 1)
        cyc_steps = _thresholds(*r.cycle_time, False, round(r.cycle_time[1] * UNITS) + 1)
        self.pick, self.value = {}, {}
        by_part = {p: [] for p in range(n_parts)}
        by_slot = {k: [] for k in k_range}
        slot_max = weight["modules"] * LEVELS + weight["projection"] * LEVELS
        for d in self.demands:
            lo = math.ceil(UNITS * (d.width / 2 - x_open) - TOLERANCES.integer_bound)
            hi = math.floor(UNITS * (d.width / 2 - x_closed) + TOLERANCES.integer_bound)
            h = round(d.height * UNITS)
            clear = math.ceil(UNITS * (d.part_height - d.height + hc) - TOLERANCES.integer_bound)
            travel_a = round(UNITS * (d.half_extent + s.pre_grasp_margin - d.width / 2))
            travel_b0 = round(UNITS * (x_open - d.width / 2))
            for k in k_range:
                x = m.new_bool_var(f"pick_{d.part}_{d.grasp}_{k}")
                self.pick[d.part, d.grasp, k] = x
                by_part[d.part].append(x)
                by_slot[k].append(x)
                m.add_implication(x, sm.used[k])
                # The grasp width within the slot's stroke.
                m.add(sm.pad_x[k] >= lo).only_enforce_if(x)
                m.add(sm.pad_x[k] <= hi).only_enforce_if(x)
                # The pad slides up the part until the fingertip clears the table.
                slide = m.new_int_var(0, 10**6, f"slide_{d.part}_{d.grasp}_{k}")
                m.add_max_equality(slide, [0, self.depth[k] + tc - h])
                # The part stays clear of the housing.
                deviation = sm.pad_z[k] + slide - clear
                m.add(deviation >= 0).only_enforce_if(x)
                # Finger length: deviation from the ideal length, by thresholds.
                drops = []
                for j, t in enumerate(len_steps):
                    b = m.new_bool_var(f"length_drop_{d.part}_{d.grasp}_{k}_{j}")
                    m.add(deviation <= t - 1).only_enforce_if([~b, x])
                    drops.append(b)
                # Cycle time: jaw travel min(A, B + pad_x), by thresholds.
                cycle = []
                for j, t in enumerate(cyc_steps):
                    if travel_a < t:
                        continue
                    b = m.new_bool_var(f"cycle_drop_{d.part}_{d.grasp}_{k}_{j}")
                    m.add(travel_b0 + sm.pad_x[k] <= t - 1).only_enforce_if([~b, x])
                    cycle.append(b)
                score = (
                    weight["finger_length"] * (LEVELS - sum(drops))
                    + weight["cycle_time"] * (LEVELS - sum(cycle))
                    + weight["grasp_quality"] * int(d.quality)
                    + self.slot_score[k]
                )
                upper = (
                    weight["finger_length"] + weight["cycle_time"] + weight["grasp_quality"]
                ) * LEVELS + slot_max
                v = m.new_int_var(0, upper, f"utility_{d.part}_{d.grasp}_{k}")
                m.add(v <= score)
                m.add(v <= upper * x)
                self.value[d.part, d.grasp, k] = v

        # Each part is gripped once or declared not gripped; a used slot grips a part.
        self.missed = {p: m.new_bool_var(f"missed_{p}") for p in range(n_parts)}
        for p in range(n_parts):
            m.add_exactly_one([*by_part[p], self.missed[p]])
        flex_table = [
            weight["flexibility"] * n * int(f) for n, f in enumerate(flexibility_levels(n_parts))
        ]
        flex = []
        for k in k_range:
            m.add_bool_or(by_slot[k]).only_enforce_if(sm.used[k])
            served = m.new_int_var(0, n_parts, f"served_{k}")
            m.add(served == sum(by_slot[k]))
            f = m.new_int_var(0, max(flex_table), f"flex_{k}")
            m.add_element(served, flex_table, f)
            flex.append(f)
        self.utility = sum(self.value.values()) + sum(flex)
        self.gripped = n_parts - sum(self.missed.values())
        self.used = sum(sm.used[k] for k in k_range)
        u_max = 5 * UTILITY_SCALE * max(n_parts, 1) + 1
        w_used = u_max
        w_gripped = w_used * (s.slots + 1)
        m.maximize(self.gripped * w_gripped - self.used * w_used + self.utility)
        self.scales = (w_gripped, w_used)

    def forbid(self, part, grasp, sequence):
        """No-good: this part and grasp may not use this sequence, in any slot."""
        for k in range(self.settings.slots):
            self.sm.add_forbid(k, sequence, enforce=self.pick[part, grasp, k])

    def read(self, solver):
        """Return (sequences per used slot, part -> (grasp, used-slot index))."""
        sm = self.sm
        decoded = sm.decode(solver)
        used = [k for k in range(self.settings.slots) if solver.boolean_value(sm.used[k])]
        index = {k: i for i, k in enumerate(used)}
        assignment = {}
        for (p, g, k), x in self.pick.items():
            if solver.boolean_value(x):
                assignment[p] = (g, index[k])
        return [decoded[k] for k in used], assignment

    def hint(self, sequences, assignment):
        """Hint a verified plan: its sequences in the slots' order, its picks."""
        sm, m = self.sm, self.m
        empty = sm.empty_code
        kit = sm.kit

        def codes(seq):
            padded = [kit.index(n) for n in seq] + [empty] * (sm.length - len(seq))
            return padded

        order = sorted(range(len(sequences)), key=lambda i: codes(sequences[i]))
        slot_of = {old: new for new, old in enumerate(order)}
        sm.clear_hints()
        for new, old in enumerate(order):
            sm.hint(new, sequences[old])
        picked = {(p, g, slot_of[k]) for p, (g, k) in assignment.items()}
        for key, x in self.pick.items():
            m.add_hint(x, key in picked)
        for p, x in self.missed.items():
            m.add_hint(x, p not in assignment)
        for k in range(len(sequences), self.settings.slots):
            m.add_hint(sm.used[k], False)


class _Seen(cp_model.CpSolverSolutionCallback):
    """Collects the sequences of every solution CP-SAT finds during one solve."""

    def __init__(self, sm):
        super().__init__()
        self.sm = sm
        self.sequences = []

    def on_solution_callback(self):
        sm = self.sm
        for k, seq in enumerate(sm.decode(self)):
            if self.boolean_value(sm.used[k]):
                self.sequences.append(seq)


def solve_sequence_cover(
    kit: Kit,
    gripper: Gripper,
    n_parts: int,
    demands,
    oracle,
    settings: SequenceCoverSettings,
    progress=None,
    stop=None,
    initial=None,
    partial: bool = False,
) -> SequenceCoverResult:
    """Plan a family through the sequence model, verifying every solution with the oracle.

    Parameters
    ----------
    kit, gripper
    n_parts : int
    demands : sequence of Demand
    oracle : callable
        ``oracle(part, grasp, sequence) -> bool``: the exact check of everything not in
        the model (collisions along the motion, the fingers meeting, moments, a slid grasp
        still holding).
    settings : SequenceCoverSettings
    progress : callable, optional
        ``progress(stage, objective, bound)``.
    stop : StopRequest, optional
    initial : (sequences, assignment), optional
        A verified plan to start from (hint) and to fall back on.
    partial : bool
        Accept the first solution with its failing picks dropped (or moved to a grasp of
        the part that passes on the same sequences) instead of solving again: a greedy step.

    Returns
    -------
    SequenceCoverResult
        ``proposed`` lists every sequence CP-SAT found on the way (each one valid for the
        gripper), for an exact selection over them afterwards.
    """
    start = time.perf_counter()
    builder = _Builder(kit, gripper, n_parts, demands, settings)
    size = builder.sm.size()
    verdicts = {}
    calls = cuts = iterations = 0
    best = None
    status = "NO_SOLUTION"
    value = bound = 0.0
    proposed = []
    if initial is not None and initial[0]:
        builder.hint(*initial)
    while True:
        remaining = settings.time_limit - (time.perf_counter() - start)
        if remaining <= 0 or (stop is not None and stop.requested):
            break
        solver = cp_model.CpSolver()
        solver.parameters.max_time_in_seconds = remaining
        solver.parameters.num_workers = settings.workers
        solver.parameters.random_seed = settings.seed
        solver.parameters.catch_sigint_signal = False
        for key, item in SOLVER_PARAMETERS.items():
            setattr(solver.parameters, key, item)
        seen = _Seen(builder.sm)
        code = solve_stoppably(solver, builder.m, stop, seen)
        iterations += 1
        if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
            status = solver_status(code)
            break
        sequences, assignment = builder.read(solver)
        proposed.extend(seen.sequences)
        proposed.extend(sequences)
        # Check every demand against every sequence seen, not only the picks: a few cheap
        # oracle calls tell the next solve each sequence's true reach.
        for seq in dict.fromkeys(seen.sequences + sequences):
            for d in builder.demands:
                key = (d.part, d.grasp, seq)
                if key not in verdicts:
                    verdicts[key] = bool(oracle(*key))
                    calls += 1
                    if not verdicts[key]:
                        builder.forbid(*key)
                        cuts += 1
        failed = [
            (p, g, sequences[k])
            for p, (g, k) in assignment.items()
            if not verdicts[p, g, sequences[k]]
        ]
        w_gripped, w_used = builder.scales
        objective = solver.objective_value
        top = solver.best_objective_bound
        if not failed:
            gripped = len(assignment)
            utility = objective - gripped * w_gripped + len(sequences) * w_used
            best = (sequences, assignment)
            value = utility / UTILITY_SCALE
            limit = top - gripped * w_gripped + len(sequences) * w_used
            bound = max(value, limit / UTILITY_SCALE)
            status = "OPTIMAL" if code == cp_model.OPTIMAL else "FEASIBLE"
            if progress:
                progress("sequence model", value, bound)
            # Optimal, or stopped by the time limit: either way this is the plan.
            break
        if partial:
            kept = _repaired(assignment, sequences, builder.demands, verdicts)
            if kept[1]:
                best, status = kept, "FEASIBLE"
                break
    if best is None and initial is not None and initial[0]:
        best, status = initial, "FEASIBLE"
    if status == "OPTIMAL" and (time.perf_counter() - start) >= settings.time_limit:
        status = "FEASIBLE"
    sequences, assignment = best if best is not None else ([], {})
    return SequenceCoverResult(
        status,
        sequences,
        assignment,
        value,
        bound,
        iterations,
        cuts,
        calls,
        time.perf_counter() - start,
        size,
        list(dict.fromkeys(proposed)),
    )


def _repaired(assignment, sequences, demands, verdicts) -> tuple[list, dict]:
    """Keep the picks that passed; move a failed part to a grasp that passes, if any.

    Returns the sequences still used and the assignment renumbered onto them.
    """
    out = {}
    for p, (g, k) in assignment.items():
        if verdicts.get((p, g, sequences[k])):
            out[p] = (g, k)
            continue
        for d in demands:
            if d.part != p:
                continue
            for j, seq in enumerate(sequences):
                if verdicts.get((p, d.grasp, seq)):
                    out[p] = (d.grasp, j)
                    break
            if p in out:
                break
    # A sequence left without parts is dropped.
    used = sorted({k for _, k in out.values()})
    renumber = {k: i for i, k in enumerate(used)}
    return [sequences[k] for k in used], {p: (g, renumber[k]) for p, (g, k) in out.items()}
