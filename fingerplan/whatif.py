"""What-if studies on a kit's contents: add or remove module types, change counts or lengths.

Each variant of the kit is planned for the same part family (the parts' grasps are found
once and shared); the report compares coverage, number of configurations and utility with
the base kit, and ranks candidate changes by what they add.
"""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from fingerplan.executors import open_executor
from fingerplan.geometry.checks import CheckResult
from fingerplan.model import (
    InputError,
    Kit,
    Module,
    PlanStatus,
    Settings,
    load_gripper,
    load_kit,
)
from fingerplan.model.sequences import count_sequences
from fingerplan.pipeline import as_tasks
from fingerplan.planner import Cover, Prepared, Problem, candidates_for, plan, prepare
from fingerplan.stop import StopRequest

__all__ = ["KitChange", "apply_changes", "WhatIf", "what_if"]

log = logging.getLogger(__name__)

KINDS = ("add", "remove", "count", "length")


@dataclass(frozen=True, eq=False, slots=True)
class KitChange:
    """One change to a kit.

    Forms (as text): ``add:NEW=LIKE`` (a copy of module LIKE named NEW, optionally
    ``,length=L`` and ``,count=N``), ``remove:M``, ``count:M=N`` (``+N`` adds), and
    ``length:M=L`` (straight modules). A module with a mirror (C_3 and C_4) changes
    together with it, since the left finger mirrors the right.
    """

    kind: str
    module: str
    like: str | None = None
    count: int | None = None
    length: float | None = None
    relative: bool = False

    @property
    def label(self) -> str:
        """The change as text, in the form :meth:`parse` reads."""
        if self.kind == "add":
            extra = "".join(
                f",{k}={v:g}" for k, v in (("length", self.length), ("count", self.count)) if v
            )
            return f"add:{self.module}={self.like}{extra}"
        if self.kind == "remove":
            return f"remove:{self.module}"
        if self.kind == "count":
            return f"count:{self.module}={'+' if self.relative else ''}{self.count}"
        return f"length:{self.module}={self.length:g}"

    @classmethod
    def parse(cls, text) -> KitChange:
        """Read a change from text or a dict (``{"add": "B_4", "like": "B_3"}``).

        Raises
        ------
        InputError
            If the text is not one of the forms.
        """
        if isinstance(text, KitChange):
            return text
        if isinstance(text, dict):
            kind = next((k for k in KINDS if k in text), None)
            if kind is None:
                raise InputError(f"a change needs one of {', '.join(KINDS)}", str(text))
            return cls._build(kind, str(text[kind]), text, str(text))
        kind, sep, rest = str(text).partition(":")
        if not sep or kind not in KINDS or not rest:
            raise InputError(
                "expected add:NEW=LIKE[,length=L][,count=N], remove:M, count:M=N or length:M=L",
                f"change {text!r}",
            )
        head, *options = rest.split(",")
        module, eq, value = head.partition("=")
        fields = {}
        for option in options:
            key, eq2, val = option.partition("=")
            if not eq2:
                raise InputError(f"expected key=value, got {option!r}", f"change {text!r}")
            fields[key.strip()] = val.strip()
        if kind == "add":
            fields["like"] = value
        elif kind in ("count", "length"):
            if not eq:
                raise InputError(f"{kind} needs a value: {kind}:M=N", f"change {text!r}")
            fields[kind] = value
        return cls._build(kind, module.strip(), fields, f"change {text!r}")

    @classmethod
    def _build(cls, kind, module, fields, where) -> KitChange:
        def number(key, integer):
            raw = fields.get(key)
            if raw is None or raw == "":
                return None, False
            relative = isinstance(raw, str) and raw.startswith("+")
            try:
                value = int(raw) if integer else float(raw)
            except (TypeError, ValueError):
                kind_name = "an integer" if integer else "a number"
                raise InputError(f"{key} must be {kind_name}, got {raw!r}", where) from None
            if (integer and value < 0) or (
                not integer and not (math.isfinite(value) and value > 0)
            ):
                raise InputError(f"{key} must be positive, got {raw!r}", where)
            return value, relative

        count, relative = number("count", True)
        length, _ = number("length", False)
        like = fields.get("like") or None
        if kind == "add" and not like:
            raise InputError("add needs the module to copy: add:NEW=LIKE", where)
        return cls(kind, module, like, count, length, relative)


def _resized(module: Module, length: float, name: str | None = None) -> Module:
    if module.kind != "straight" or not np.allclose(module.output_rotation, np.eye(3)):
        raise InputError(
            f"only straight modules have a length to change; {module.name} is {module.kind}",
            f"module {module.name}",
        )
    box = module.box.copy()
    box[5] = box[4] + length
    return Module(
        name or module.name,
        module.kind,
        box,
        np.array([*module.output_position[:2], box[4] + length]),
        module.output_rotation,
        mirror=name or module.mirror,
        source=f"{module.source} (length changed to {length:g} mm)".strip(),
    )


def apply_changes(kit: Kit, changes) -> Kit:
    """Return the kit with the changes applied, in order.

    Raises
    ------
    InputError
        For an unknown module, a name already taken, or a length on an angled module.
    """
    modules = list(kit.modules)
    counts = [int(c) for c in kit.counts]
    prices = dict(kit.prices)
    names = [m.name for m in modules]
    labels = []

    def find(name, change):
        if name not in names:
            raise InputError(
                f"unknown module {name!r}; the kit has {', '.join(names)}", change.label
            )
        return names.index(name)

    for change in (KitChange.parse(c) for c in changes):
        labels.append(change.label)
        if change.kind == "add":
            if change.module in names or change.module in (kit.base.name, kit.tip.name):
                raise InputError(f"the kit already has a module {change.module!r}", change.label)
            like = modules[find(change.like, change)]
            if like.mirror != like.name:
                raise InputError(
                    f"{like.name} has a mirror ({like.mirror}); raise their counts instead",
                    change.label,
                )
            new = (
                _resized(like, change.length, change.module)
                if change.length
                else replace(like, name=change.module, mirror=change.module)
            )
            if like.name in prices:
                prices[new.name] = prices[like.name]
            modules.append(new)
            names.append(new.name)
            counts.append(1 if change.count is None else change.count)
            continue
        i = find(change.module, change)
        pair = {i, names.index(modules[i].mirror)}
        for j in pair:
            if change.kind == "remove":
                counts[j] = 0
            elif change.kind == "count":
                assert change.count is not None
                counts[j] = counts[j] + change.count if change.relative else change.count
            else:
                assert change.length is not None
                modules[j] = _resized(modules[j], change.length)
    # replace keeps the kit's setup table, prices and currency.
    return replace(
        kit,
        name=f"{kit.name}+{'+'.join(labels)}" if labels else kit.name,
        modules=tuple(modules),
        counts=np.array(counts),
        path="",
        prices=prices,
    )


@dataclass(frozen=True, eq=False, slots=True)
class Variant:
    """One kit variant and its plan's summary."""

    label: str
    kit: Kit
    summary: dict
    plan: object = None

    def key(self) -> tuple:
        """Lexicographic goodness: more gripped, fewer configurations, more utility."""
        s = self.summary
        return (s["gripped"], -s["configurations"], round(s["utility"], 6))


@dataclass(frozen=True, eq=False, slots=True)
class WhatIf:
    """Results of a what-if study.

    Attributes
    ----------
    base : Variant
    variants : tuple of Variant
        Each requested change set, in order.
    ranking : tuple of Variant
        The variants, best first (more parts gripped, then fewer configurations, then more
        utility), each with its difference from the base.
    seconds : float
    """

    base: Variant
    variants: tuple
    ranking: tuple
    seconds: float
    parts: int = 0
    notes: tuple = field(default_factory=tuple)

    def to_dict(self) -> dict:
        """Return the study as a JSON-ready dict."""

        def entry(v):
            out = {"kit": v.label, **v.summary}
            b = self.base.summary
            out["delta"] = {
                "gripped": v.summary["gripped"] - b["gripped"],
                "configurations": v.summary["configurations"] - b["configurations"],
                "utility": round(v.summary["utility"] - b["utility"], 6),
            }
            if v.summary.get("cost") is not None and b.get("cost") is not None:
                out["delta"]["cost"] = round(v.summary["cost"] - b["cost"], 6)
            return out

        return {
            "parts": self.parts,
            "base": entry(self.base),
            "variants": [entry(v) for v in self.variants],
            "ranking": [v.label for v in self.ranking],
            "seconds": round(self.seconds, 3),
        }


def _variant(problem: Problem) -> dict:
    """Summarise an enumerable kit variant: its sequences and those the gripper takes."""
    config_set = problem.configurations
    assert config_set is not None
    return {
        "sequences": len(config_set.sequences),
        "valid": len(config_set.valid),
        "configurations_seconds": round(config_set.seconds, 4),
    }


def _travelling(problem: Problem) -> Problem:
    """Return the problem as it travels to a worker: the valid chains, not every sequence.

    The plan needs only the configurations the gripper accepts; the variant's summary
    (how many sequences there are) is taken in the client before.
    """
    config_set = problem.configurations
    if config_set is None:
        return problem
    valid = config_set.valid
    slim = replace(
        config_set,
        sequences=valid.sequences,
        checks=CheckResult(np.zeros(len(valid), dtype=np.int8)),
    )
    return replace(problem, configurations=slim)


def _summary(plan, extra) -> dict:
    s = plan.summary()
    out = {
        "gripped": s["gripped"],
        "configurations": s["configurations"],
        "utility": round(float(s["utility"] or 0.0), 6),
        "status": s["status"],
        "plan": [c.configuration.label for c in plan.configurations],
        **extra,
    }
    if plan.stock is not None and plan.stock.cost is not None:
        # What the finger set of the variant's plan costs at the kit's prices.
        out.update(cost=round(plan.stock.cost, 6), currency=plan.stock.currency)
    return out


def _not_planned(extra) -> dict:
    """Return the summary of a variant whose plan was given up (the study was stopped)."""
    return {
        "gripped": 0,
        "configurations": 0,
        "utility": 0.0,
        "status": str(PlanStatus.NOT_SOLVED),
        "plan": [],
        **extra,
    }


def _build_variant(kit: Kit, gripper, settings) -> tuple:
    """Build one variant's problem (a task): ``(travelling problem, widths, summary)``."""
    problem = Problem.build(gripper, kit, settings)
    if problem.path == "enumerate":
        extra = _variant(problem)
    else:
        extra = {"sequences": count_sequences(problem.kit), "valid": None}
    return _travelling(problem), problem.widths(), extra


def _value(outcome, label):
    """Return a task's value, or raise its failure as the variant's."""
    if not outcome.ok:
        log.debug("kit variant %s failed:\n%s", label, outcome.error)
        first = outcome.error.splitlines()[0]
        raise InputError(f"planning the variant failed: {first}", label)
    return outcome.value


def _size(problem: Problem) -> int:
    """How much work a variant's plan is, roughly: its valid chains (the most if unknown)."""
    chains = problem.chains
    return 10**9 if chains is None else len(chains)


def plan_variant(
    problem: Problem,
    stages,
    *,
    threads: int | None = None,
    keep_plan: bool = False,
    stop: StopRequest | None = None,
) -> tuple:
    """Plan one kit variant's whole cover: candidates, verified cover, summary (one task).

    A module-level function of picklable arguments, so each variant of a sweep is one
    task on the executor: its candidates, its cover and its verifiers all run on the
    worker, and only the summary (and the plan, if asked for) comes back.

    Parameters
    ----------
    problem : Problem
        The variant (its valid chains, on the enumeration path).
    stages : sequence of PartGrasps
        The family's grasps, found once for every variant.
    threads : int, optional
        CP-SAT search workers of this task (a worker process is one core: 1); default
        the problem's settings.
    keep_plan : bool
        Return the whole plan too.
    stop : StopRequest, optional
        Only in the client's own process (local executor).

    Returns
    -------
    (summary dict, Plan or None)
    """
    if threads is not None and threads != problem.settings.workers:
        problem = replace(problem, settings=problem.settings.replace(workers=threads))
    started = time.perf_counter()
    stages = tuple(stages)
    candidates = None
    if problem.path == "enumerate":
        chains = problem.chains
        assert chains is not None
        candidates = candidates_for(stages, chains, problem.gripper, problem.kit, problem.settings)
    ready = Prepared(stages, candidates, {}, started)
    result = plan(problem, ready, Cover(pareto=False), stop=stop)
    return _summary(result, {}), (result if keep_plan else None)


def _plan_task(problem: Problem, stages, threads, keep_plan) -> tuple:
    """Plan a variant on a worker (no stop request travels there)."""
    return plan_variant(problem, stages, threads=threads, keep_plan=keep_plan)


def what_if(
    parts,
    gripper,
    kit,
    changes=(),
    settings: Settings | None = None,
    *,
    candidates=None,
    executor: str = "local",
    keep_plans: bool = False,
    stop: StopRequest | None = None,
) -> WhatIf:
    """Compare a kit with changed versions of it on a part family.

    Parameters
    ----------
    parts : sequence
        Part files, ``(name, bytes)`` pairs or meshes.
    gripper, kit : name, TOML path or record
    changes : sequence
        Variants to plan: each a change (text, dict or KitChange) or a list of changes
        applied together.
    settings : Settings, optional
    candidates : sequence, optional
        Single changes to try one by one and rank (default when ``changes`` is empty: one
        more of each module type).
    executor : str or Executor
        Where the parts' grasp search and the variants run: each variant's whole plan
        (candidates, cover, verifiers) is one task.
    keep_plans : bool
        Keep every variant's full :class:`~fingerplan.plan.Plan`.
    stop : StopRequest, optional
        Once requested, each remaining solve stops with the best plan found so far (on
        worker processes or Dask, the variants not yet planned are given up and reported
        ``NOT_SOLVED``).

    Returns
    -------
    WhatIf
    """
    settings = settings or Settings()
    gripper, base_kit = load_gripper(gripper), load_kit(kit)
    start = time.perf_counter()
    groups = [[c] if isinstance(c, (str, dict, KitChange)) else list(c) for c in changes]
    if candidates is None and not groups:
        candidates = [f"count:{m.name}=+1" for m in base_kit.modules if m.mirror >= m.name]
    groups += [[c] for c in (candidates or [])]
    kits = [base_kit] + [apply_changes(base_kit, g) for g in groups]
    labels = ["base"] + [" + ".join(KitChange.parse(c).label for c in g) for g in groups]
    tasks = as_tasks(parts)
    stopping = None if stop is None else (lambda: stop.requested)
    with open_executor(executor) as ex:
        # Each variant's sequences are enumerated and checked where it is built, and only
        # the valid ones come back.
        build = functools.partial(_build_variant, gripper=gripper, settings=settings)
        built = [_value(o, label) for o, label in zip(ex.map(build, kits), labels, strict=True)]
        problems = [b[0] for b in built]
        extras = [b[2] for b in built]
        # The parts' grasps do not depend on the kit beyond its reach: find them once, for
        # the widest span any variant reaches (any width, if a variant is beyond
        # enumeration).
        widths = (min(b[1][0] for b in built), max(b[1][1] for b in built))
        grasps = prepare(
            problems[0], tasks, executor=ex, stop=stop, grasps_only=True, widths=widths
        )
        # Each variant's whole plan is one task: candidates, cover and verifiers run on
        # the worker. In this process (local) every solve sees the stop request and ends
        # with its best plan so far; workers cannot, so a stop gives up the variants not
        # yet planned. A worker process is one core: its CP-SAT search runs on one thread
        # (a proven optimum does not depend on the number of search workers). The largest
        # variants go first, so that no worker is left with a long one at the end.
        order = sorted(range(len(problems)), key=lambda i: -_size(problems[i]))
        if ex.backend.inline:
            fn = functools.partial(
                plan_variant, stages=grasps.stages, keep_plan=keep_plans, stop=stop
            )
            done = ex.map(fn, [problems[i] for i in order])
        else:
            fn = functools.partial(
                _plan_task, stages=grasps.stages, threads=1, keep_plan=keep_plans
            )
            done = ex.map(fn, [problems[i] for i in order], stop=stopping)
        outcomes: list = [None] * len(problems)
        for i, outcome in zip(order, done, strict=True):
            outcomes[i] = outcome
    results = []
    for problem, label, extra, outcome in zip(problems, labels, extras, outcomes, strict=True):
        extra = {**extra, "model": str(problem.path)}
        if not outcome.ok and outcome.error == "stopped":
            summary, kept = _not_planned(extra), None
        else:
            summary, kept = _value(outcome, label)
            summary = {**summary, **extra}
        results.append(Variant(label, problem.kit, summary, kept))
    base, variants = results[0], tuple(results[1:])
    ranking = tuple(sorted(variants, key=lambda v: v.key(), reverse=True))
    return WhatIf(base, variants, ranking, time.perf_counter() - start, parts=len(tasks))
