"""Setup times of a plan: each configuration built and changed over to, in seconds.

The kit's setup table (or the one a user gives instead) turns every changeover into MTM
building blocks (:mod:`fingerplan.model.setup`); the cover orders the configurations for the
least setup time, the module changes breaking ties, and this module writes the times into
the plan's records.
"""

from __future__ import annotations

from dataclasses import replace

from fingerplan.model import Kit
from fingerplan.model.catalog import load_setup
from fingerplan.model.setup import SetupTable, SetupTimes
from fingerplan.model.status import PlanStatus
from fingerplan.results import ConfigurationSetup, Plan, PlanSetup, SetupFront, SetupFrontPoint
from fingerplan.solvers.cover import CoverData, module_changes
from fingerplan.solvers.ordering import EXACT_UP_TO
from fingerplan.solvers.setup_front import FrontSettings, setup_front

__all__ = [
    "ORDER_WEIGHT",
    "FRONT_SHARE",
    "FRONT_MIN",
    "FRONT_EXTRA",
    "setup_times",
    "changeover_cost",
    "with_setup",
    "with_table",
    "setup_front_of",
]

FRONT_SHARE = 0.25
"""Share of the time limit the front of utility against setup time may take."""
FRONT_MIN = 5.0
"""Least seconds of that front."""
FRONT_EXTRA = 2
"""The front's plans may use this many configurations more than the plan (as the Pareto
front of utility against configurations does)."""

ORDER_WEIGHT = 10**6
"""Setup orders compare hundredths of a TMU first and module changes second."""


def with_table(kit: Kit, setup=None) -> Kit:
    """Return the kit with a setup table given instead of its own (a path or a table)."""
    if setup is None:
        return kit
    return replace(kit, setup=load_setup(setup))


def setup_times(kit: Kit, table: SetupTable | None = None) -> SetupTimes | None:
    """Return the kit's changeover times (None when it has no setup table)."""
    table = table or kit.setup
    return None if table is None else SetupTimes(kit, table)


def changeover_cost(kit: Kit, times: SetupTimes):
    """Return ``cost(a, b)`` over module index tuples: setup time, then module changes."""
    names = kit.names

    def cost(a, b) -> int:
        units = times.units(tuple(names[i] for i in a), tuple(names[i] for i in b))
        return units * ORDER_WEIGHT + module_changes(a, b)

    return cost


def with_setup(plan: Plan, times: SetupTimes) -> Plan:
    """Return the plan with every configuration's build and changeover time, and the total."""
    configs = []
    previous = None
    seconds = tmu = 0.0
    for config in plan.configurations:
        sequence = config.configuration.sequence
        change = None
        if previous is not None:
            change = times.changeover(previous.configuration.sequence, sequence)
            seconds += change.seconds
            tmu += change.tmu
        setup = ConfigurationSetup(
            times.build(sequence), change, None if previous is None else previous.id
        )
        configs.append(replace(config, setup=setup))
        previous = config
    total = PlanSetup(
        table=times.table,
        seconds=seconds,
        tmu=tmu,
        changeovers=max(0, len(configs) - 1),
        exact=len(configs) <= EXACT_UP_TO,
    )
    return replace(plan, configurations=tuple(configs), setup=total)


def setup_front_of(
    plan: Plan, data: CoverData, oracle, times: SetupTimes, anchor=None, stop=None
) -> SetupFront:
    """Solve the front of utility against setup time for a plan's cover instance.

    The front is solved in tenths of a TMU (MTM-1's values have one decimal), which keeps
    its objective, with the tie-break, within CP-SAT's integers; each point's seconds are
    then those of its changeovers.

    Returns
    -------
    SetupFront
        Points by rising setup time (the plan's own marked), and whether it is whole.
    """
    names = plan.kit.names
    sequences = [tuple(names[i] for i in s) for s in data.sequences]
    settings = plan.settings
    most = len(plan.configurations) + FRONT_EXTRA
    if settings.max_configs is not None:
        most = min(most, settings.max_configs)
    options = FrontSettings(
        time_limit=max(FRONT_MIN, settings.time_limit * FRONT_SHARE),
        max_configs=most,
        workers=settings.workers,
        seed=settings.seed,
    )
    front = setup_front(
        data,
        oracle,
        lambda a, b: (times.units(sequences[a], sequences[b]) + 5) // 10,
        options,
        anchor=anchor,
        stop=stop,
    )
    own = {c.configuration.sequence for c in plan.configurations}
    base, tip = plan.kit.base.name, plan.kit.tip.name
    out = []
    for point in front.points:
        order = [sequences[s] for s in point.sequences]
        seconds = sum(
            times.changeover(a, b).seconds for a, b in zip(order, order[1:], strict=False)
        )
        out.append(
            SetupFrontPoint(
                setup_seconds=float(seconds),
                gripped=point.gripped,
                utility=point.utility,
                configurations=tuple((base, *s, tip) for s in order),
                status=PlanStatus(point.status),
                plan=set(order) == own,
            )
        )
    return SetupFront(tuple(out), front.complete)
