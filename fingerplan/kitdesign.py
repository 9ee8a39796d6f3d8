"""Kit design: which kit to buy for a part family, proven over a stated design space.

The design space (:class:`~fingerplan.design_space.DesignSpace`) is every count vector
within the user's bounds over the module types of a starting kit (straight modules at the
standard lengths given, angled modules, base and fingertip as in the kit), a module and its
mirror counted together. Each count vector is a kit, and **a kit is worth what the planner
makes of it**: its grasps found for the widths its sequences reach, its configurations
enumerated and checked, its utility scored against its own size, the same verifiers. The
objective, lexicographic unless weights are given: most parts gripped, then fewest
configurations, then least cost, then highest utility, then (to make the answer unique) the
counts smallest in the space's order.

How it is solved and proven (:mod:`fingerplan.solvers.kit_design` is the model):

1. The starting kit is planned as it is; the least kit of the space that builds its
   configurations gives a first budget B (or, if the space cannot build them, the cheapest
   kit's cost).
2. Every valid sequence of every kit of cost at most B is enumerated
   (:func:`~fingerplan.design_space.universe`): any kit of cost <= B builds only those.
3. Every grasp of every part that holds is found (any width), and the cheap rules are
   applied to every (part, grasp, sequence): the candidates.
4. The CP-SAT model (counts as variables, each built sequence requiring its modules, the
   family cover over the candidates, the verifiers asked lazily) is solved stage by stage.
   Its grasps are a superset of any kit's; for the span of widths the optimum's kit
   reaches, the planner's own grasps for that span are found and the others forbidden
   under that span, and the model is solved again until the optimum's span is refined.
5. The optimum is proven over the whole space when every stage is proven, its cost is
   within B (so every cheaper kit was in the model, exactly), the parts gripped reach the
   number with a grasp at all, and the configurations reach the least number a grasp-width
   relaxation allows (one pad offset per configuration must put every part's grasp within
   the stroke). Otherwise B grows, while the time and the enumeration allow, and the
   result is reported with what is proven and what is not.
6. The designed kit is planned by the planner itself (``fingerplan plan`` gives the same
   plan from its TOML file), and compared with the starting kit.

Fronts: least cost with one or two configurations more than the optimum (then the best
utility at that cost), and the best utility for each higher cost in the enumerated budget.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fingerplan.design_space import Bounds, DesignSpace, Universe, named_values, universe
from fingerplan.executors import open_executor
from fingerplan.model import (
    GraspStatus,
    InputError,
    Kit,
    PlanStatus,
    Settings,
    load_gripper,
    load_kit,
)
from fingerplan.model.kitfile import kit_toml
from fingerplan.model.settings import DESIGN_TIME_LIMIT
from fingerplan.model.utility import CRITERIA, ScoreRanges, flexibility_levels, level
from fingerplan.pipeline import PartGrasps, as_tasks, candidate_stage
from fingerplan.planner import Cover, Problem, plan, prepare
from fingerplan.results import DesignPoint, DesignReport, Plan
from fingerplan.solvers.cover import UTILITY_SCALE
from fingerplan.solvers.kit_design import (
    OBJECTIVE_TERMS,
    DesignData,
    DesignSettings,
    DesignSolver,
    SpanCut,
    hitting_points,
)
from fingerplan.stop import StopRequest
from fingerplan.verify import CandidatePool, VerifierChain

__all__ = ["KitDesign", "design_kit", "parse_objective_weights", "RELAXED_TOP"]

log = logging.getLogger(__name__)

RELAXED_TOP = 1_000_000
"""Grasps kept per part in the superset the model starts from (all that hold)."""

FRONT_EXTRA_CONFIGURATIONS = 2
"""The cost-configurations front goes this many configurations beyond the optimum."""

FRONT_POINTS = 2
"""Cost steps beyond the optimum's that the cost-utility front enumerates."""

SEQUENCE_LIMIT = 2_000_000
"""Most sequences the enumeration of a budget may keep."""

FRONT_SEQUENCE_LIMIT = 400_000
"""Most sequences the wider enumeration of the cost-utility front may keep."""

FRONT_SHARE = 0.1
"""Share of the time limit one point of the cost-utility front may take."""

FRONT_MIN_SECONDS = 5.0
"""Least seconds of one front point."""

_FLEX = CRITERIA.index("flexibility")
_MODULES = CRITERIA.index("modules")


def parse_objective_weights(text) -> dict | None:
    """Read ``gripped=W,configurations=W,cost=W,utility=W`` (None: lexicographic).

    Raises
    ------
    InputError
        For an unknown term or a weight that is not a number >= 0.
    """
    if text is None or text == "":
        return None
    out = {}
    for name, value in named_values(text, "term=weight", "--objective"):
        if name not in OBJECTIVE_TERMS:
            raise InputError(
                f"unknown term {name!r}; the terms are {', '.join(OBJECTIVE_TERMS)}",
                "--objective",
            )
        try:
            weight = float(value)
        except (TypeError, ValueError):
            raise InputError(
                f"the weight of {name} must be a number, got {value!r}", "--objective"
            ) from None
        if not (math.isfinite(weight) and weight >= 0):
            raise InputError(f"the weight of {name} must be >= 0, got {value!r}", "--objective")
        out[name] = weight
    if not any(out.values()):
        raise InputError("at least one weight must be positive", "--objective")
    return out


@dataclass(frozen=True, eq=False, slots=True)
class KitDesign:
    """The result of :func:`design_kit`.

    Attributes
    ----------
    report : DesignReport
        What was found and proven (also in ``plan.design``).
    kit : Kit
        The designed kit.
    plan : Plan
        Its plan, by the planner, with ``design`` set.
    start_plan : Plan
        The starting kit's plan.
    space : DesignSpace
    toml : str
        The designed kit as a kit file.
    """

    report: DesignReport
    kit: Kit
    plan: Plan
    start_plan: Plan
    space: DesignSpace
    toml: str

    @property
    def status(self) -> PlanStatus:
        """``OPTIMAL`` when proven over the space."""
        return self.report.status

    def to_dict(self, seconds: bool = True) -> dict:
        """Return the design as the JSON-ready dict of ``design.json``."""
        from fingerplan.plan import design_json

        return design_json(self.report, seconds=seconds)

    def write(self, out_dir, renders: bool = True) -> dict:
        """Write ``kit.toml``, the designed kit's ``plan.json`` and report, ``design.json``.

        The plan written refers to the kit file written beside it, so ``fingerplan check``
        and ``fingerplan plan`` find the kit.

        Returns
        -------
        dict
            ``{"kit": path, "design": path, "plans": [...], "report": path, ...}``.
        """
        import json

        from fingerplan.outputs import atomic_write, write_outputs

        out = Path(out_dir)
        kit_path = atomic_write(out / "kit.toml", self.toml)
        on_file = load_kit(kit_path)
        written = write_outputs(replace(self.plan, kit=on_file), out, renders=renders)
        written["kit"] = kit_path
        written["design"] = atomic_write(
            out / "design.json", json.dumps(self.to_dict(), indent=1) + "\n"
        )
        return written


def _grasp_key(grasp) -> tuple:
    """Identify a grasp across grasp searches of one part (the same numbers come out)."""
    return (
        grasp.kind,
        np.asarray(grasp.points, dtype=float).round(9).tobytes(),
        np.asarray(grasp.normals, dtype=float).round(9).tobytes(),
        round(float(grasp.width), 9),
    )


def _candidates_task(stage: PartGrasps, chains, gripper, ranges, settings):
    """Apply the cheap rules over the universe to one part (a task)."""
    if stage.status != GraspStatus.OK:
        return None
    return candidate_stage(stage, chains, gripper, ranges, settings)


def _dx_window(gripper, dx_low: float, dx_high: float) -> tuple[float, float]:
    """Grasp widths a kit reaches, as :func:`~fingerplan.pipeline.width_range` computes them."""
    return 2 * (gripper.jaw_closed_x + float(dx_low)), 2 * (gripper.jaw_open_x + float(dx_high))


class _Run:
    """One kit-design run: the data it builds and the solves, with its clock and executor."""

    def __init__(self, parts, gripper, space: DesignSpace, settings, weights, ex, stop, progress):
        self.gripper = gripper
        self.space = space
        self.settings = settings
        self.weights = weights
        self.ex = ex
        self.stop = stop
        self.progress = progress
        self.tasks = as_tasks(parts)
        self.start = time.perf_counter()
        self.seconds: dict = {}
        self.scale = space.price_scale()
        self.envelope = space.envelope()
        self.windows: dict = {}  # window -> {part: set of grasp keys}
        self.span_cuts: list = []  # (dx_low, dx_high, {(part, key)})
        self.verdicts: dict = {}  # (part, grasp key, slide, sequence) -> bool
        self.notes: list = []

    def tick(self, name: str, since: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - since

    def remaining(self) -> float:
        return self.settings.time_limit - (time.perf_counter() - self.start)

    def stop_requested(self) -> bool:
        return self.stop is not None and self.stop.requested

    # -- grasps ---------------------------------------------------------------------------

    def relaxed_grasps(self):
        """Every grasp that holds, any width: a superset of any kit's grasps."""
        t = time.perf_counter()
        settings = self.settings.replace(top_grasps=RELAXED_TOP)
        problem = Problem(self.gripper, self.envelope, settings, "sequence")
        prepared = prepare(
            problem,
            self.tasks,
            executor=self.ex,
            grasps_only=True,
            widths=(0.0, math.inf),
        )
        self.stages = prepared.stages
        self.keys = [[_grasp_key(r.grasp) for r in s.grasps] for s in self.stages]
        self.tick("grasps", t)

    def window_grasps(self, window) -> dict:
        """Return the planner's grasps of every part for one span of widths (grasp keys)."""
        if window not in self.windows:
            t = time.perf_counter()
            problem = Problem(self.gripper, self.envelope, self.settings, "sequence")
            prepared = prepare(
                problem,
                self.tasks,
                executor=self.ex,
                grasps_only=True,
                widths=window,
            )
            found = {}
            for p, stage in enumerate(prepared.stages):
                keys = {_grasp_key(r.grasp) for r in stage.grasps}
                if not keys <= set(self.keys[p]):
                    self.notes.append(
                        f"part {stage.name}: a grasp found for widths {window[0]:g}-"
                        f"{window[1]:g} mm is not among those of every width"
                    )
                found[p] = keys
            self.windows[window] = found
            self.tick("grasps_per_span", t)
        return self.windows[window]

    # -- bounds over the whole space --------------------------------------------------------

    def relaxation_bounds(self, target: int | None = None) -> tuple[int, int]:
        """``(gripped_at_most, configurations_at_least)`` over every kit of the space.

        A configuration has one pad offset dx along the jaw; a part can be gripped by it
        only through a grasp of width w with the jaw ``w / 2 - dx`` in the stroke. So the
        configurations of a plan are points dx hitting, for every gripped part, one of its
        grasps' intervals ``[w / 2 - open, w / 2 - closed]``: the least number of points
        hitting ``target`` parts bounds the configurations from below (an exact small
        CP-SAT model over the intervals' right ends). Parts gripped are at most those with
        a grasp, or as many as ``max_configs`` points hit.
        """
        g = self.gripper
        tol = 1e-6
        intervals = []
        for stage in self.stages:
            if stage.status != GraspStatus.OK or not stage.grasps:
                continue
            intervals.append(
                [
                    (
                        r.grasp.width / 2 - g.jaw_open_x - tol,
                        r.grasp.width / 2 - g.jaw_closed_x + tol,
                    )
                    for r in stage.grasps
                ]
            )
        points = sorted({hi for part in intervals for _, hi in part})
        limit = self.settings.max_configs
        grippable = len(intervals)
        if limit is not None and intervals:
            grippable = hitting_points(intervals, points, most=limit)[0]
        want = grippable if target is None else target
        if want == 0:
            return grippable, 0
        return grippable, hitting_points(intervals, points, least_for=want)[1]

    # -- the model over one budget ----------------------------------------------------------

    def build(self, budget: int, limit: int = SEQUENCE_LIMIT):
        """Enumerate the universe of a budget and build the design instance over it."""
        t = time.perf_counter()
        u = universe(self.space, self.gripper, budget, limit=limit)
        self.sequences = u.chains.sequences
        self.tick("universe", t)
        t = time.perf_counter()
        ranges = ScoreRanges.of(self.gripper, self.envelope, self.settings.mu)
        fn = functools.partial(
            _candidates_task,
            chains=u.chains,
            gripper=self.gripper,
            ranges=ranges,
            settings=self.settings,
        )
        outcomes = self.ex.map(fn, list(self.stages))
        candidates = []
        for stage, outcome in zip(self.stages, outcomes, strict=True):
            if not outcome.ok:
                first = outcome.error.splitlines()[0]
                raise InputError(f"the cheap rules failed: {first}", stage.name)
            candidates.append(outcome.value)
        self.tick("candidates", t)
        return u, candidates, self._data(u, candidates)

    def _data(self, u: Universe, candidates) -> DesignData:
        space, settings = self.space, self.settings
        weights = np.rint(settings.weights.vector() * UTILITY_SCALE).astype(np.int64)
        partial = weights.copy()
        partial[_FLEX] = 0
        partial[_MODULES] = 0
        rows, utility, grasp = [], [], []
        for p, cand in enumerate(candidates):
            if cand is None or len(cand) == 0:
                continue
            rows.append(np.stack([np.full(len(cand), p), cand.variant, cand.config], axis=1))
            utility.append(cand.scores @ partial)
            grasp.append(np.array([cand.variants[v].index for v in cand.variant], np.int64))
        n = len(self.stages)
        dx = u.chains.pad_center[:, 0]
        dx_values = np.unique(dx)
        lengths = u.chains.sequences.lengths.astype(np.int64)
        m_max = int(np.dot(space.sizes(), space.high))
        l_max = max(int(lengths.max(initial=0)), m_max)
        levels = np.array(
            [
                [int(level(k + 2, 2.0, 2.0 + m)) for m in range(m_max + 1)]
                for k in range(l_max + 1)
            ],
            dtype=np.int64,
        )
        data = DesignData(
            n_parts=n,
            low=space.low,
            high=space.high,
            price=np.rint(space.group_prices() * self.scale).astype(np.int64),
            size=space.sizes(),
            need=u.need,
            length=lengths,
            dx=np.searchsorted(dx_values, dx),
            dx_values=dx_values,
            candidates=np.concatenate(rows) if rows else np.zeros((0, 3), np.int64),
            utility=np.concatenate(utility) if utility else np.zeros(0, np.int64),
            module_weight=int(weights[_MODULES]),
            module_levels=levels,
            flex_weight=int(weights[_FLEX]),
            flex_levels=flexibility_levels(n),
            max_configs=settings.max_configs,
        )
        self._grasp_of = np.concatenate(grasp) if grasp else np.zeros(0, np.int64)
        return data

    def oracle(self, u: Universe, candidates, data: DesignData):
        """Return the verifiers' answer per candidate index, cached across budgets."""
        chain = VerifierChain(
            CandidatePool(
                list(self.stages), list(candidates), u.chains, self.gripper, self.settings
            )
        )
        names = self.space.names
        seqs = u.chains.sequences

        def key(c):
            p, v, s = (int(x) for x in data.candidates[c])
            variant = candidates[p].variants[v]
            sequence = tuple(names[t] for t in seqs.modules[s, : seqs.lengths[s]])
            return (p, self.keys[p][variant.index], round(variant.slide, 6), sequence)

        def ask(indices):
            t = time.perf_counter()
            verdict = np.zeros(len(indices), dtype=bool)
            groups: dict = {}
            for k, c in enumerate(np.asarray(indices).tolist()):
                cached = self.verdicts.get(key(c))
                if cached is not None:
                    verdict[k] = cached
                    continue
                p, v, s = (int(x) for x in data.candidates[c])
                groups.setdefault((p, v), []).append((k, s, c))
            for (p, v), items in groups.items():
                ok = chain.check(p, v, [s for _, s, _ in items])
                for (k, _, c), good in zip(items, ok, strict=True):
                    verdict[k] = bool(good)
                    self.verdicts[key(c)] = bool(good)
            self.tick("verifiers", t)
            return verdict

        return ask

    def cuts_for(self, data: DesignData) -> list:
        """Return the span cuts found so far, in this instance's indices."""
        out = []
        values = data.dx_values.tolist()
        for dx_low, dx_high, forbidden in self.span_cuts:
            if dx_low not in values or dx_high not in values:
                continue
            out.append(SpanCut(values.index(dx_low), values.index(dx_high), frozenset(forbidden)))
        return out

    def refine(self, data: DesignData, counts) -> bool:
        """Refine the span of a design's kit; return whether it was new."""
        span = data.span(counts)
        if span is None:
            window = (0.0, 0.0)
            dx_low = dx_high = math.nan
        else:
            dx_low, dx_high = float(data.dx_values[span[0]]), float(data.dx_values[span[1]])
            window = _dx_window(self.gripper, dx_low, dx_high)
        if any(c[0] == dx_low and c[1] == dx_high for c in self.span_cuts) or span is None:
            return False
        found = self.window_grasps(window)
        forbidden = set()
        for p, keys in enumerate(self.keys):
            for g, key in enumerate(keys):
                if key not in found[p]:
                    forbidden.add((p, g))
        self.span_cuts.append((dx_low, dx_high, forbidden))
        return True

    def settings_for_solver(self) -> DesignSettings:
        return DesignSettings(
            time_limit=max(0.1, self.remaining()),
            workers=self.settings.workers,
            seed=self.settings.seed,
            weights=_integer_weights(self.weights, self.scale),
        )


def _integer_weights(weights: dict | None, scale: int) -> dict | None:
    """Weights per natural unit (part, configuration, currency, utility) as integers."""
    if not weights:
        return None
    unit = 10_000
    terms = {k: float(weights.get(k, 0.0)) for k in OBJECTIVE_TERMS}
    # gripped and configurations count whole parts and configurations; cost is scaled by
    # the price scale, utility by UTILITY_SCALE: bring all to one integer unit.
    factor = {
        "gripped": scale * UTILITY_SCALE,
        "configurations": scale * UTILITY_SCALE,
        "cost": UTILITY_SCALE,
        "utility": scale,
    }
    return {k: int(round(terms[k] * unit)) * factor[k] for k in OBJECTIVE_TERMS}


def _plan_point(
    space: DesignSpace, plan_: Plan, counts, status, front="", limit=None
) -> DesignPoint:
    per_module = space.module_counts(counts)
    return DesignPoint(
        counts={n: int(c) for n, c in zip(space.names, per_module.tolist(), strict=True)},
        cost=space.cost(counts),
        gripped=plan_.gripped,
        configurations=len(plan_.configurations),
        utility=float(plan_.objective.utility),
        status=PlanStatus(status),
        front=front,
        limit=limit,
        configuration_labels=tuple(c.configuration.label for c in plan_.configurations),
    )


def _model_point(
    space, data: DesignData, counts, assignment, status, front="", limit=None, labels=()
) -> DesignPoint:
    values = data.value(counts, assignment)
    per_module = space.module_counts(counts)
    return DesignPoint(
        counts={n: int(c) for n, c in zip(space.names, per_module.tolist(), strict=True)},
        cost=space.cost(counts),
        gripped=values["gripped"],
        configurations=values["configurations"],
        utility=values["utility"] / UTILITY_SCALE,
        status=PlanStatus(status),
        front=front,
        limit=limit,
        configuration_labels=tuple(labels),
    )


def _kit_cost(space: DesignSpace, kit: Kit) -> float:
    """Cost of any kit at the space's prices (a module not in the space: its own, or 1)."""
    from fingerplan.model.kitfile import kit_prices

    own, _ = kit_prices(kit)
    names = space.names
    total = space.base_price
    for module, count in zip(kit.modules, kit.counts.tolist(), strict=True):
        if module.name in names:
            price = float(space.prices[names.index(module.name)])
        else:
            price = own.get(module.name, 1.0 if not space.priced else math.nan)
        total += price * count
    return float(total)


def _uses_forbidden(data: DesignData, grasp_of: np.ndarray, assignment, cut: SpanCut) -> bool:
    picked = assignment[assignment >= 0]
    return any((int(data.candidates[c, 0]), int(grasp_of[c])) in cut.forbidden for c in picked)


def design_kit(
    parts,
    gripper,
    kit,
    bounds: Bounds | dict | None = None,
    settings: Settings | None = None,
    *,
    weights=None,
    executor="local",
    stop: StopRequest | None = None,
    progress=None,
    step=None,
    fronts: bool = True,
) -> KitDesign:
    """Design the kit for a part family: module counts (and lengths) chosen by CP-SAT.

    Parameters
    ----------
    parts : sequence
        Part files, ``(name, bytes)`` pairs or meshes.
    gripper : name, TOML path or record
    kit : name, TOML path or record
        The starting kit: its module types, base and fingertip.
    bounds : Bounds or dict, optional
        ``max_count``, ``min_count``, ``lengths``, ``prices`` (see
        :class:`~fingerplan.design_space.Bounds`).
    settings : Settings, optional
        ``time_limit`` is the whole design's (default
        :data:`~fingerplan.model.settings.DESIGN_TIME_LIMIT`); the rest as for a plan.
    weights : dict or str, optional
        ``{gripped, configurations, cost, utility}`` weights of one weighted objective
        (per part, per configuration, per unit of cost, per utility point); default
        lexicographic.
    executor : str or Executor
        Where the parts' stages run.
    stop : StopRequest, optional
    progress : callable, optional
        ``progress(stage, value, bound)`` for each verified improving solution.
    step : callable, optional
        ``step(text)`` as each step begins.
    fronts : bool
        Also the cost-configurations and cost-utility fronts.

    Returns
    -------
    KitDesign
    """
    settings = settings or Settings(time_limit=DESIGN_TIME_LIMIT)
    if settings.grip != "outside":
        # The design space's configurations are the paper's, pads facing each other.
        raise InputError(
            f"grip {settings.grip!r}: kit design plans outside grips only; use --grip outside",
            "--grip",
        )
    gripper, start_kit = load_gripper(gripper), load_kit(kit)
    if isinstance(bounds, dict):
        bounds = Bounds(**bounds)
    space = DesignSpace.build(start_kit, bounds)
    weights = parse_objective_weights(weights)
    say = step or (lambda text: log.info("%s", text))
    with open_executor(executor) as ex:
        run = _Run(parts, gripper, space, settings, weights, ex, stop, progress)
        say("planning the starting kit")
        t = time.perf_counter()
        start_problem = Problem.build(gripper, start_kit, settings)
        # A stop (Ctrl-C) ends the searches early (the starting kit's cover, the design's
        # solves), never the parts' stages: every plan made has all its parts.
        start_prepared = prepare(start_problem, run.tasks, executor=ex)
        start_plan = plan(start_problem, start_prepared, Cover(pareto=False), stop=stop)
        run.tick("starting_kit", t)
        say("finding every grasp that holds")
        run.relaxed_grasps()
        g_ub, k_lb = run.relaxation_bounds()
        need = space.need_of([c.configuration for c in start_plan.configurations])
        if need is not None and np.all(need <= space.high) and start_plan.gripped:
            budget = int(round(space.cost(need) * run.scale))
        else:
            budget = int(round(space.cost(space.low) * run.scale))
        step_cost = int(max(1, np.rint(space.group_prices() * run.scale).min(initial=1)))
        result = _search(run, budget, step_cost, g_ub, say)
        solution, data, solver, u, candidates, budget, proven, notes = result
        run.seconds["to_optimum"] = time.perf_counter() - run.start
        point_fronts: list = []
        if run.stop_requested():
            notes.append("stopped early (Ctrl-C): the design is the best found so far")
            proven = False
        found = solution is not None and bool(solution.values)
        if fronts and found and not weights and not run.stop_requested():
            say("fronts: cost against configurations and utility")
            point_fronts = _fronts(run, solution, data, solver, budget, step_cost, say)
        counts = solution.counts if solution is not None else space.low.copy()
        say("planning the designed kit")
        t = time.perf_counter()
        per_module = space.module_counts(counts).tolist()
        held = ", ".join(
            f"{n} x{c}" for n, c in zip(space.names, per_module, strict=True) if c
        )
        designed = space.kit(
            counts,
            name=f"{start_kit.name}-designed",
            description=f"designed by fingerplan kit-design from {start_kit.name}: "
            + (held or "no modules between base and fingertip"),
        )
        problem = Problem.build(gripper, designed, settings)
        prepared = prepare(problem, run.tasks, executor=ex)
        designed_plan = plan(problem, prepared, Cover(pareto=not run.stop_requested()))
        run.tick("designed_kit", t)
    model_point = (
        _model_point(
            space,
            data,
            counts,
            solution.assignment,
            "OPTIMAL" if proven else "FEASIBLE",
            labels=tuple(c.configuration.label for c in designed_plan.configurations),
        )
        if solution is not None and solution.values
        else _plan_point(space, designed_plan, counts, "FEASIBLE")
    )
    if solution is not None and solution.values:
        same = (
            designed_plan.gripped == model_point.gripped
            and len(designed_plan.configurations) == model_point.configurations
            and abs(designed_plan.objective.utility - model_point.utility) <= 1e-6
        )
        if not same:
            proven = False
            notes.append(
                "the planner's plan of the designed kit differs from the design model's "
                f"(gripped {designed_plan.gripped}, configurations "
                f"{len(designed_plan.configurations)}, utility "
                f"{designed_plan.objective.utility:.6f})"
            )
            model_point = _plan_point(space, designed_plan, counts, "FEASIBLE")
    start_point = DesignPoint(
        counts={n: int(c) for n, c in zip(start_kit.names, start_kit.counts.tolist(), strict=True)},
        cost=_kit_cost(space, start_kit),
        gripped=start_plan.gripped,
        configurations=len(start_plan.configurations),
        utility=float(start_plan.objective.utility),
        status=PlanStatus(start_plan.status),
        configuration_labels=tuple(c.configuration.label for c in start_plan.configurations),
    )
    k_final = run.relaxation_bounds(target=model_point.gripped)[1] if model_point.gripped else 0
    report = DesignReport(
        status=PlanStatus.OPTIMAL if proven else PlanStatus.FEASIBLE,
        space=space.to_dict(),
        design=replace(model_point, status=PlanStatus.OPTIMAL if proven else PlanStatus.FEASIBLE),
        start=start_point,
        bounds={
            "gripped_at_most": g_ub,
            "configurations_at_least": k_final,
            "exact_up_to_cost": budget / run.scale,
        },
        objective="lexicographic: gripped, configurations, cost, utility"
        if not weights
        else ", ".join(f"{k}={v:g}" for k, v in weights.items()),
        fronts=tuple(point_fronts),
        stages=tuple(
            {
                "stage": s.name,
                "status": str(s.status),
                "value": s.value,
                "bound": s.bound,
                "iterations": s.iterations,
                "seconds": round(s.seconds, 3),
            }
            for s in (solution.stages if solution is not None else ())
        ),
        solver={
            "sequences": len(u) if u is not None else 0,
            "sequences_enumerated": u.enumerated if u is not None else 0,
            "candidates": int(len(data.candidates)) if data is not None else 0,
            "oracle_calls": solution.oracle_calls if solution is not None else 0,
            "cuts": solution.cuts if solution is not None else 0,
            "spans_refined": len(run.span_cuts),
        },
        notes=tuple(notes + run.notes),
        currency=space.currency,
        seconds={**run.seconds, "total": time.perf_counter() - run.start},
    )
    toml = kit_toml(
        designed,
        prices=None if not space.priced else _prices_of(space, designed),
        currency=space.currency if space.priced else "",
        header=_header(report, space),
    )
    return KitDesign(
        report=report,
        kit=designed,
        plan=replace(designed_plan, design=report),
        start_plan=start_plan,
        space=space,
        toml=toml,
    )


def _prices_of(space: DesignSpace, kit: Kit) -> dict:
    names = space.names
    out = {m.name: float(space.prices[names.index(m.name)]) for m in kit.modules}
    return out


def _header(report: DesignReport, space: DesignSpace) -> str:
    d = report.design
    return "\n".join(
        [
            f"Designed by fingerplan kit-design from {space.start.name} ({report.status}).",
            f"Grips {d.gripped} parts with {d.configurations} configurations, utility "
            f"{d.utility:.4f}, cost {d.cost:g} {space.currency} per finger set.",
            "Counts are per finger; the physical kit holds two sets.",
        ]
    )


def _search(run: _Run, budget: int, step_cost: int, g_ub: int, say):
    """Solve over growing budgets until the optimum is proven or time or size runs out."""
    notes: list = []
    solution = data = solver = u = candidates = None
    proven = False
    hint = None
    while True:
        say(f"enumerating every sequence of the kits of cost <= {budget / run.scale:g}")
        try:
            u, candidates, data = run.build(budget)
        except InputError as error:
            if solution is None:
                raise
            notes.append(f"the budget could not grow further: {error.message}")
            break
        ask = run.oracle(u, candidates, data)
        solver = DesignSolver(
            data,
            ask,
            run.settings_for_solver(),
            run.stop,
            run.progress,
            grasp=run._grasp_of,
            configurations_at_least=lambda g: run.relaxation_bounds(target=g)[1],
        )
        for cut in run.cuts_for(data):
            solver.add_span_cut(cut)
        say(f"solving over {len(u):,} sequences and {len(data.candidates):,} candidates")
        t = time.perf_counter()
        while True:
            solution = solver.solve(hint)
            if not solution.values:
                break
            if not run.refine(data, solution.counts):
                break
            cut = run.cuts_for(data)[-1]
            solver.add_span_cut(cut)
            if not _uses_forbidden(data, run._grasp_of, solution.assignment, cut):
                break  # the cut only removes options: the solution is still optimal
            say("the optimum's grasps differ for its widths: solving again")
            hint = (solution.counts, None)
        run.tick("solve", t)
        if not solution.values:
            notes.append(f"no design found ({solution.status})")
            break
        values = solution.values
        hint = (solution.counts, None)
        optimal = solution.status == "OPTIMAL"
        if run.weights:
            needed = _weighted_budget(run, data, values, g_ub)
            within = needed is not None and budget >= needed
            proven = optimal and within
            if proven or not optimal or needed is None:
                if needed is None:
                    notes.append(
                        "without a weight on cost, only kits of cost <= the budget are covered"
                    )
                break
            budget = max(budget + step_cost, int(needed))
            continue
        within = values["cost"] <= budget
        _, k_lb = run.relaxation_bounds(target=values["gripped"])
        at_bounds = values["gripped"] >= g_ub and values["configurations"] <= k_lb
        proven = optimal and within and at_bounds
        if proven or not optimal or run.stop_requested() or run.remaining() <= 0:
            if not optimal:
                notes.append("a stage was not proven optimal in the time limit")
            break
        if not within:
            budget = values["cost"]
            continue
        # Gripped or configurations short of their relaxation bounds: a costlier kit may do
        # better. Grow the budget while time and the enumeration allow.
        if run.remaining() < run.settings.time_limit * 0.25:
            notes.append(
                f"gripped {values['gripped']} (at most {g_ub}) and configurations "
                f"{values['configurations']} (at least {k_lb}) are optimal over the kits of cost "
                f"<= {budget / run.scale:g}; costlier kits were not searched"
            )
            break
        budget += step_cost
    return solution, data, solver, u, candidates, budget, proven, notes


def _weighted_budget(run: _Run, data: DesignData, values: dict, g_ub: int):
    """Return the cost beyond which no design can beat the one found (weighted)."""
    w = run.settings_for_solver().weights
    if not w or w["cost"] <= 0:
        return None
    score = (
        w["gripped"] * values["gripped"]
        - w["configurations"] * values["configurations"]
        - w["cost"] * values["cost"]
        + w["utility"] * values["utility"]
    )
    best_other = w["gripped"] * g_ub + w["utility"] * 5 * UTILITY_SCALE * g_ub
    return (best_other - score) // w["cost"]


def _fronts(run: _Run, solution, data: DesignData, solver: DesignSolver, budget, step_cost, say):
    """Return the cost-configurations front and the cost-utility front (within a budget)."""
    points = []
    values = solution.values
    g_star, k_star = values["gripped"], values["configurations"]
    limit = run.settings.max_configs
    # Fewer configurations than the optimum cannot grip as many parts; more may cost less
    # (or, at the same cost, give more utility).
    for k in range(k_star + 1, k_star + 1 + FRONT_EXTRA_CONFIGURATIONS):
        if k > max(1, g_star) or (limit is not None and k > limit) or run.remaining() <= 0:
            break
        fixes = [
            lambda cm, g=g_star: cm.gripped == g,
            lambda cm, k=k: cm.configurations <= k,
        ]
        point, why = _front_point(
            run, data, solver, fixes, solution, "cost_configurations", k, budget
        )
        if point is None:
            run.notes.append(f"cost-configurations front at {k}: {why}")
            break
        points.append(point)
    # More utility for more cost: the best utility at each cost a step or two beyond the
    # optimum's, as far as the enumeration allows.
    best_u = values["utility"]
    wider = budget + FRONT_POINTS * step_cost
    if run.remaining() <= run.settings.time_limit * 0.1 or run.stop_requested():
        run.notes.append("the cost-utility front was left for lack of time")
        return points
    try:
        say(f"the cost-utility front: kits of cost <= {wider / run.scale:g}")
        u, candidates, data2 = run.build(wider, limit=FRONT_SEQUENCE_LIMIT)
    except InputError:
        wider = budget + step_cost
        try:
            u, candidates, data2 = run.build(wider, limit=FRONT_SEQUENCE_LIMIT)
        except InputError as error:
            run.notes.append(f"the cost-utility front was left: {error.message}")
            return points
    solver2 = DesignSolver(
        data2,
        run.oracle(u, candidates, data2),
        run.settings_for_solver(),
        run.stop,
        grasp=run._grasp_of,
        configurations_at_least=lambda g: run.relaxation_bounds(target=g)[1],
    )
    for cut in run.cuts_for(data2):
        solver2.add_span_cut(cut)
    levels = _cost_levels(data2, values["cost"], wider)
    for cost in levels:
        if run.remaining() <= 0 or run.stop_requested():
            run.notes.append("the cost-utility front was cut short by the time limit")
            break
        fixes = [
            lambda cm, g=g_star: cm.gripped == g,
            lambda cm, k=k_star: cm.configurations == k,
        ]
        point, why = _front_point(
            run,
            data2,
            solver2,
            fixes,
            None,
            "cost_utility",
            cost / run.scale,
            wider,
            at_cost=cost,
            seconds=max(FRONT_MIN_SECONDS, run.settings.time_limit * FRONT_SHARE),
        )
        if point is None:
            continue
        if int(round(point.utility * UTILITY_SCALE)) > best_u:
            points.append(point)
            best_u = int(round(point.utility * UTILITY_SCALE))
    return points


def _cost_levels(data: DesignData, low: int, high: int) -> list:
    """Every (scaled) cost a design can have in ``(low, high]``, ascending."""
    reach = {0}
    for g in range(data.groups):
        reach = {
            c + int(data.price[g]) * k
            for c in reach
            for k in range(int(data.low[g]), int(data.high[g]) + 1)
            if c + int(data.price[g]) * k <= high
        }
    return sorted(c for c in reach if low < c <= high)


def _front_point(
    run, data, solver, fixes, hint, front, limit, budget, at_cost=None, seconds=None
):
    """Solve one front point: least cost under ``fixes`` (or at the given cost).

    Then the most utility, then the tie-break. Returns ``(point, None)``, or ``(None, why
    there is none)``.
    """
    stages = ("cost", "utility", "tie_break") if at_cost is None else ("utility", "tie_break")
    while True:
        sol = solver.solve(
            None if hint is None else (hint.counts, None),
            fixes,
            stages,
            at_cost=at_cost,
            budget=seconds,
        )
        if not sol.values:
            if sol.status == "INFEASIBLE":
                return None, (
                    f"no kit of the space does better (proven over cost <= {budget / run.scale:g})"
                )
            return None, f"not solved ({sol.status})"
        if not run.refine(data, sol.counts):
            break
        cut = run.cuts_for(data)[-1]
        solver.add_span_cut(cut)
        if not _uses_forbidden(data, run._grasp_of, sol.assignment, cut):
            break
    if sol.values["cost"] > budget:
        return None, f"no kit of cost <= {budget / run.scale:g} does better"
    status = "OPTIMAL" if sol.status == "OPTIMAL" else "FEASIBLE"
    value = limit if limit is not None else sol.values["cost"] / run.scale
    labels = _labels(run, data, sol.assignment)
    point = _model_point(run.space, data, sol.counts, sol.assignment, status, front, value, labels)
    return point, None


def _labels(run: _Run, data: DesignData, assignment) -> tuple:
    """Return the configurations of an assignment as ``A-...-D`` labels."""
    seqs = sorted({int(data.candidates[c, 2]) for c in assignment if c >= 0})
    names = run.space.names
    sequences = run.sequences
    base, tip = run.space.start.base.name, run.space.start.tip.name
    out = []
    for s in seqs:
        mods = [names[t] for t in sequences.modules[s, : sequences.lengths[s]]]
        out.append("-".join([base, *mods, tip]))
    return tuple(out)
