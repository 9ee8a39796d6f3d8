"""The planner: one interface from part files to a plan, whatever the path.

Every planning entry point (:func:`~fingerplan.family.plan_family`,
:func:`~fingerplan.single.plan_part`, :func:`~fingerplan.whatif.what_if`) runs the same
three steps::

    problem = Problem.build(gripper, kit, settings, model="auto")   # what is planned
    prepared = prepare(problem, parts, executor=..., stop=stop)     # the per-part stage
    result = plan(problem, prepared, Cover(), stop=stop)            # decide

``Problem`` fixes the gripper, kit and settings and how configurations are found: every
sequence enumerated and checked once (``enumerate``), or decided by the sequence model
(``sequence``, kits beyond enumeration). ``prepare`` runs the per-part stage on an
executor and turns every failed task into a failed part, here and nowhere else (one line of
reason in the plan; the traceback goes to the debug log). ``plan`` reaches a *goal*:
:class:`Cover` (the family plan, on either path) or :class:`Rank` (every configuration that
grips one part); both ask the problem's verifiers (:mod:`fingerplan.verify`) about what they
propose. A run is stopped early through the :class:`~fingerplan.stop.StopRequest` passed
in as ``stop``.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Generic, Protocol, TypeVar

from fingerplan.configurations import ConfigurationSet, configurations
from fingerplan.executors import Outcome, open_executor
from fingerplan.geometry.kinematics import Chains
from fingerplan.geometry.placement import PLACEMENT_RULES
from fingerplan.model import (
    GraspStatus,
    Gripper,
    InputError,
    Kit,
    Settings,
    load_gripper,
    load_kit,
)
from fingerplan.model.sequences import count_sequences
from fingerplan.model.utility import ScoreRanges
from fingerplan.pipeline import (
    PartGrasps,
    PartTask,
    as_tasks,
    candidate_stage,
    grasp_stage,
    part_stage_for,
    presented_tasks,
    width_range,
)
from fingerplan.ranking import PartPlan, rank_configurations
from fingerplan.results import Plan
from fingerplan.stop import StopRequest
from fingerplan.verify import (
    VERIFIERS,
    CandidatePool,
    SimulationVerifier,
    VerifierChain,
    VerifierFactory,
)

__all__ = [
    "ENUMERATION_LIMIT",
    "MODELS",
    "Problem",
    "Prepared",
    "Goal",
    "Cover",
    "Rank",
    "choose_model",
    "prepare",
    "candidates_for",
    "plan",
    "failed_part",
]

log = logging.getLogger(__name__)

ENUMERATION_LIMIT = 2_000_000
"""Kits with more sequences than this are planned through the sequence model by default."""

MODELS = ("auto", "enumerate", "sequence")
"""How configurations are found: ``auto`` picks by the kit's number of sequences."""


def choose_model(kit: Kit, requested: str) -> str:
    """Return ``"enumerate"`` or ``"sequence"`` for a kit (``"auto"`` decides by its size)."""
    if requested not in MODELS:
        raise InputError(f"model must be auto, enumerate or sequence, got {requested!r}", "--model")
    if requested != "auto":
        return requested
    return "sequence" if count_sequences(kit) > ENUMERATION_LIMIT else "enumerate"


@dataclass(frozen=True, eq=False, slots=True)
class Problem:
    """What is planned: gripper, kit, settings, and how configurations are found.

    Attributes
    ----------
    gripper : Gripper
    kit : Kit
    settings : Settings
    path : {"enumerate", "sequence"}
    configurations : ConfigurationSet or None
        Every sequence of the kit, checked against the gripper (the enumeration path).
    verifiers : tuple of VerifierFactory
        Asked, in order, about every candidate an optimiser proposes.
    """

    gripper: Gripper
    kit: Kit
    settings: Settings
    path: str
    configurations: ConfigurationSet | None = None
    verifiers: tuple = VERIFIERS

    @classmethod
    def build(
        cls,
        gripper,
        kit,
        settings: Settings | None = None,
        model: str = "auto",
        verifiers: Sequence[VerifierFactory] = VERIFIERS,
        setup=None,
    ) -> Problem:
        """Load the gripper and kit (names, TOML paths or records) and decide the path.

        On the enumeration path every sequence is enumerated and checked here (cached per
        kit and gripper within a process). ``setup`` (a TOML path with a ``[setup]`` table,
        or a :class:`~fingerplan.model.setup.SetupTable`) replaces the kit's setup times.
        """
        from fingerplan.setup_times import with_table

        gripper, kit = load_gripper(gripper), with_table(load_kit(kit), setup)
        settings = settings or Settings()
        path = choose_model(kit, model)
        if path == "sequence" and settings.grip != "outside":
            # The sequence model encodes the paper's pads, facing each other, only.
            raise InputError(
                f"grip {settings.grip!r} is planned over enumerated configurations only: the "
                f"sequence model knows outside grips alone (kit {kit.name} with "
                f"{count_sequences(kit):,} sequences); use --grip outside, or --model "
                "enumerate for a kit that can be enumerated",
                "--grip",
            )
        config_set = (
            configurations(kit, gripper, grip=settings.grip) if path == "enumerate" else None
        )
        return cls(gripper, kit, settings, path, config_set, _verifiers(verifiers, settings))

    @property
    def chains(self) -> Chains | None:
        """The configurations valid for the gripper (enumeration path), else None."""
        return None if self.configurations is None else self.configurations.valid

    def widths(self) -> tuple[float, float]:
        """Grasp widths worth finding: what the chains reach, or any on the sequence path."""
        chains = self.chains
        return (0.0, math.inf) if chains is None else width_range(chains, self.gripper)


def _verifiers(verifiers, settings: Settings) -> tuple:
    """Return the verifiers a run asks: with ``simulate="reject"`` the simulation's last."""
    out = tuple(verifiers)
    if settings.simulate == "reject" and SimulationVerifier not in out:
        out += (SimulationVerifier,)
    return out


@dataclass(frozen=True, eq=False, slots=True)
class Prepared:
    """The parts after the per-part stage.

    Attributes
    ----------
    stages : tuple of PartGrasps
        One per part, in input order; a part that failed has status ``failed``.
    candidates : tuple of (Candidates or None) or None
        Per part, over the problem's chains (enumeration path); None when the
        configurations are still to be decided (sequence path, or grasps only).
    timings : dict
        Seconds per step so far.
    started : float
        ``time.perf_counter()`` when preparing began.
    executor : str
        Where the parts were prepared; later per-part work (simulations) runs there too.
    """

    stages: tuple
    candidates: tuple | None
    timings: dict = field(default_factory=dict)
    started: float = field(default_factory=time.perf_counter)
    executor: str = "local"


def failed_part(task: PartTask, outcome: Outcome) -> PartGrasps:
    """Return the failed part of a task that raised or lost its worker: one line of reason.

    The whole error (with its traceback) goes to the debug log only.
    """
    error = outcome.error or "the task failed"
    log.debug("part %s failed:\n%s", task.name, error)
    first = error.splitlines()[0]
    if first == "stopped":
        first = "not prepared: the run was stopped (Ctrl-C) first"
    return PartGrasps(
        task.name, task.source, GraspStatus.FAILED, "task_failed", first, body=task.body
    )


def candidates_for(stages, chains: Chains, gripper: Gripper, kit: Kit, settings) -> tuple:
    """Apply the cheap object-dependent rules to prepared grasps over a kit's chains.

    Returns
    -------
    tuple of Candidates or None
        None for a part without grasps.
    """
    ranges = ScoreRanges.of(gripper, kit, settings.mu)
    out = []
    for s in stages:
        ok = s.status == GraspStatus.OK
        out.append(candidate_stage(s, chains, gripper, ranges, settings) if ok else None)
    return tuple(out)


def _candidates(problem: Problem, stages) -> tuple:
    chains = problem.chains
    if chains is None:
        raise ValueError("candidates need enumerated configurations")
    return candidates_for(stages, chains, problem.gripper, problem.kit, problem.settings)


def prepare(
    problem: Problem,
    parts,
    *,
    executor="local",
    poses=None,
    stop: StopRequest | None = None,
    progress=None,
    grasps_only: bool = False,
    widths: tuple[float, float] | None = None,
    split: bool = False,
    pose_index: int | None = None,
) -> Prepared:
    """Run the per-part stage for every part: load, pose, grasps, quality, cheap rules.

    Parameters
    ----------
    problem : Problem
    parts : sequence
        Part files (paths), ``(name, bytes[, type])`` pairs, trimesh meshes or tasks.
    executor : str or Executor
        ``local``, ``processes[:N]``, ``dask-local[:N]`` or ``dask://HOST:PORT``, or an
        executor the caller has opened (it stays open).
    poses : sequence of (4, 4) or None, optional
        A resting pose per part (None: the stable pose is found).
    stop : StopRequest, optional
        Once requested, parts not yet prepared fail with "the run was stopped".
    progress : callable, optional
        ``progress(outcome)`` as each part's stage finishes.
    grasps_only : bool
        Find the grasps and stop there (candidates are made later, per kit variant).
    widths : (float, float), optional
        Grasp widths to find (default :meth:`Problem.widths`).
    split : bool
        Plan each separate body of a file as its own part, ``name#1``, ``name#2``, ...
        (:func:`~fingerplan.pipeline.split_task`); by default a file of several bodies
        fails with the hint to split it.
    pose_index : int, optional
        Rest every part in its stable pose of this number (0: the most stable); a part
        without it fails alone (``bad_pose``).

    Returns
    -------
    Prepared
        Never raises for a bad part: it is a failed stage with a one-line reason.
    """
    started = time.perf_counter()
    timings: dict = {}
    if problem.configurations is not None:
        timings["configurations"] = problem.configurations.seconds
    tasks = presented_tasks(as_tasks(parts, poses), pose_index, split, problem.settings)
    chains = problem.chains
    with_candidates = chains is not None and not grasps_only
    if with_candidates:
        fn: Callable = part_stage_for(problem.gripper, problem.kit, chains, problem.settings)
    else:
        fn = functools.partial(
            grasp_stage,
            gripper=problem.gripper,
            pad_size=problem.kit.tip.pad_size,
            widths=problem.widths() if widths is None else widths,
            settings=problem.settings,
        )
    t = time.perf_counter()
    stopping = None if stop is None else (lambda: stop.requested)
    with open_executor(executor) as ex:
        outcomes = ex.map(fn, tasks, on_done=progress, stop=stopping)
    timings["parts"] = time.perf_counter() - t
    stages: list = []
    candidates: list = []
    for task, outcome in zip(tasks, outcomes, strict=True):
        if not outcome.ok:
            stages.append(failed_part(task, outcome))
            candidates.append(None)
        elif with_candidates:
            stages.append(outcome.value[0])
            candidates.append(outcome.value[1])
        else:
            stages.append(outcome.value)
        stages[-1] = replace(stages[-1], file_sha256=_digest(task))
    timings["grasps"] = sum(s.seconds.get("total", 0.0) for s in stages)
    if with_candidates:
        timings["candidates"] = sum(c.seconds for c in candidates if c is not None)
    return Prepared(
        tuple(stages),
        tuple(candidates) if with_candidates else None,
        timings,
        started,
        executor,
    )


def _digest(task: PartTask) -> str:
    """sha256 of the bytes a part was read from (``""`` when they could not be read)."""
    return "" if task.error else hashlib.sha256(task.data).hexdigest()


R = TypeVar("R", covariant=True)


class Goal(Protocol, Generic[R]):
    """What :func:`plan` reaches from prepared parts (:class:`Cover`, :class:`Rank`)."""

    def run(self, problem: Problem, prepared: Prepared, stop, solver_progress) -> R:
        """Decide, and return the result."""
        ...


@dataclass(frozen=True, slots=True)
class Cover:
    """Goal: the fewest configurations that grip the family with the best utility.

    Attributes
    ----------
    pareto : bool
        Also solve the Pareto front (best utility with 1, 2, ... configurations).
    setup_front : bool
        Also solve the front of utility against setup time (kits with a setup table).
    """

    pareto: bool = True
    setup_front: bool = False

    def run(self, problem: Problem, prepared: Prepared, stop, solver_progress) -> Plan:
        """Solve the verified cover on the problem's path; see :func:`plan`."""
        from fingerplan import cover_path, sequence_path

        common: dict[str, Any] = dict(
            pareto=self.pareto,
            setup_front=self.setup_front,
            stop=stop,
            solver_progress=solver_progress,
            verifiers=problem.verifiers,
            executor=prepared.executor,
        )
        chains = problem.chains
        if problem.path == "sequence" or chains is None:
            return sequence_path.solve(
                list(prepared.stages), problem.kit, problem.gripper, problem.settings, **common
            )
        candidates = prepared.candidates
        if candidates is None:
            candidates = _candidates(problem, prepared.stages)
        return cover_path.solve(
            list(prepared.stages),
            list(candidates),
            chains,
            problem.kit,
            problem.gripper,
            problem.settings,
            **common,
        )


@dataclass(frozen=True, slots=True)
class Rank:
    """Goal: every configuration that grips the (one) prepared part, ranked by utility."""

    def run(self, problem: Problem, prepared: Prepared, stop, solver_progress) -> PartPlan:
        """Rank the first prepared part's configurations; see :func:`plan`."""
        config_set = problem.configurations
        if config_set is None:
            raise InputError(
                "ranking every configuration needs a kit whose sequences can be enumerated",
                f"kit {problem.kit.name}",
            )
        chains = config_set.valid
        (stage,) = prepared.stages
        cand = None if prepared.candidates is None else prepared.candidates[0]
        if cand is None and stage.status == GraspStatus.OK:
            cand = _candidates(problem, prepared.stages)[0]
        independent = config_set.checks.counts()
        t = time.perf_counter()
        if cand is not None:
            pool = CandidatePool([stage], [cand], chains, problem.gripper, problem.settings)
            ranked, dependent = rank_configurations(
                stage, cand, chains, VerifierChain(pool, problem.verifiers)
            )
        else:
            ranked = ()
            dependent = {rule: 0 for rule in PLACEMENT_RULES}
            dependent["no_grasp"] = len(chains)
        seconds = {
            "configurations": config_set.seconds,
            "grasps": stage.seconds.get("total", time.perf_counter() - prepared.started),
            "checks": (cand.seconds if cand is not None else 0.0) + time.perf_counter() - t,
            "total": config_set.seconds + time.perf_counter() - prepared.started,
        }
        return PartPlan(
            stage,
            ranked,
            len(config_set.sequences),
            len(chains),
            independent,
            dependent,
            seconds,
        )


def plan(
    problem: Problem,
    prepared: Prepared,
    goal: Goal[R] = Cover(),  # type: ignore[assignment]  # noqa: B008 - a frozen record
    *,
    stop: StopRequest | None = None,
    solver_progress=None,
    simulation_progress=None,
) -> R:
    """Reach a goal from prepared parts: the one planning function.

    Parameters
    ----------
    problem : Problem
    prepared : Prepared
        From :func:`prepare` (for this problem, or grasps only: candidates are then made).
    goal : Cover or Rank
        The family cover (default) or the ranking of one part.
    stop : StopRequest, optional
        Once requested, the running solve stops and the best verified result so far is
        returned (a plan is then marked ``interrupted``).
    solver_progress : callable, optional
        ``solver_progress(stage, objective, bound)`` for each improving verified solution.
    simulation_progress : callable, optional
        ``simulation_progress(outcome)`` as each gripped part's simulation finishes (with
        ``Settings.simulate`` other than ``"off"``: the final plan's grasps are simulated on
        the executor the parts were prepared on, each part's cases one task).

    Returns
    -------
    Plan for :class:`Cover`, PartPlan for :class:`Rank`.
    """
    result = goal.run(problem, prepared, stop, solver_progress)
    if isinstance(result, Plan):
        from fingerplan.stock import with_stock

        planned: Plan = _with_file_hashes(result, prepared)
        if problem.settings.inserts != "never":
            from fingerplan.inserts import plan_inserts

            planned = plan_inserts(planned, prepared.stages)
        timings = {**prepared.timings, **planned.timings}
        if problem.settings.simulate != "off" and not (stop is not None and stop.requested):
            from fingerplan.simulate import simulate_planned

            t = time.perf_counter()
            planned = simulate_planned(
                planned,
                executor=prepared.executor,
                meshes=_meshes_in_memory(planned, prepared),
                stop=stop,
                progress=simulation_progress,
            )
            timings["simulate_plan"] = time.perf_counter() - t
        timings["total"] = time.perf_counter() - prepared.started
        interrupted = planned.interrupted or (stop is not None and stop.requested)
        result = replace(planned, timings=timings, interrupted=interrupted)  # type: ignore[assignment]
        result = with_stock(result)  # type: ignore[assignment]
    return result


def _meshes_in_memory(result: Plan, prepared: Prepared) -> dict:
    """Return ``{part index: mesh}``, file frame, of gripped parts without a file to read."""
    from pathlib import Path

    from fingerplan.simulate import prepared_mesh

    return {
        k: prepared_mesh(stage, result.settings)[0]
        for k, (part, stage) in enumerate(zip(result.parts, prepared.stages, strict=True))
        if part.grip is not None and not Path(stage.source or "").is_file()
    }


def _with_file_hashes(result: Plan, prepared: Prepared) -> Plan:
    """Give every part of a plan the sha256 of the bytes it was read from."""
    if len(prepared.stages) != len(result.parts):
        return result
    parts = tuple(
        replace(part, file_sha256=stage.file_sha256)
        for part, stage in zip(result.parts, prepared.stages, strict=True)
    )
    return replace(result, parts=parts)
