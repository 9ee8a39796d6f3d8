"""A production schedule run with a plan's configurations: changeovers, setup and cycle times.

A schedule is a CSV file with a header naming the columns ``part`` and ``lot`` (the lot
size, pieces); lines that are empty or start with ``#`` are skipped. In production order,
every row whose part needs another configuration than the row before costs a changeover,
timed by the kit's setup table. Unordered (``ordered=False``), the rows are produced
configuration by configuration, the configurations in the order of least setup time (exact
for up to 10). Each gripped part's cycle time is the jaw's closing time: the gripper's
``closing_time`` scaled by the travel from the pre-grasp opening to the grasp over the
stroke.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from pathlib import Path

from fingerplan.model import InputError, PartStatus
from fingerplan.results import Plan, Schedule, ScheduleChangeover, ScheduleRow
from fingerplan.setup_times import ORDER_WEIGHT, setup_times
from fingerplan.solvers.cover import module_changes
from fingerplan.solvers.ordering import best_order

__all__ = ["ScheduleFile", "read_schedule", "plan_schedule", "cycle_seconds", "walk"]

PART_KEYS = ("part",)
LOT_KEYS = ("lot", "lot_size", "lot size", "quantity")


@dataclass(frozen=True, eq=False, slots=True)
class ScheduleFile:
    """What a schedule file says: ``(part, lot, line)`` rows, in the file's order."""

    file: str
    rows: tuple
    ordered: bool = True


def read_schedule(path, parts=None, ordered: bool = True) -> ScheduleFile:
    """Read a schedule CSV file.

    Parameters
    ----------
    path : str or Path
    parts : sequence of str, optional
        The family's part names; a row naming another part is refused.
    ordered : bool
        The rows are in production order (False: any order will do).

    Raises
    ------
    InputError
        Naming the file, the line and the key (column): a missing column, an unknown
        part, a lot size that is not a whole number of at least 1.
    """
    path = Path(str(path))
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as error:
        raise InputError(f"cannot read the schedule: {error.strerror}", str(path)) from None
    except UnicodeDecodeError:
        raise InputError("the schedule is not UTF-8 text", str(path)) from None
    lines = [
        (n, line)
        for n, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise InputError("the schedule is empty: expected a header 'part,lot' and rows", str(path))
    header_line, header = lines[0]
    try:
        names = [c.strip().lower() for c in next(csv.reader([header]))]
    except csv.Error as error:
        raise InputError(f"not CSV: {error}", f"{path}, line {header_line}") from None
    where = f"{path}, line {header_line}"
    part_col = next((names.index(k) for k in PART_KEYS if k in names), None)
    lot_col = next((names.index(k) for k in LOT_KEYS if k in names), None)
    if part_col is None or lot_col is None:
        missing = "part" if part_col is None else "lot"
        raise InputError(
            f"key '{missing}': expected a header naming the columns 'part' and 'lot', "
            f"got {header.strip()!r}",
            where,
        )
    known = None if parts is None else list(parts)
    rows = []
    for n, line in lines[1:]:
        where = f"{path}, line {n}"
        try:
            cells = next(csv.reader([line]))
        except csv.Error as error:
            raise InputError(f"not CSV: {error}", where) from None
        if len(cells) <= max(part_col, lot_col):
            raise InputError(f"expected {len(names)} columns, got {len(cells)}", where)
        part, lot_text = cells[part_col].strip(), cells[lot_col].strip()
        if not part:
            raise InputError("key 'part': expected a part's name, got nothing", where)
        if known is not None and part not in known:
            listed = ", ".join(known[:8]) + (", ..." if len(known) > 8 else "")
            raise InputError(
                f"key 'part': {part!r} is not a part of the family (it has {listed})", where
            )
        try:
            lot = int(lot_text)
        except ValueError:
            lot = None
        if lot is None or lot < 1:
            raise InputError(
                f"key 'lot': expected a whole number of pieces, at least 1, got {lot_text!r}",
                where,
            )
        rows.append((part, lot, n))
    if not rows:
        raise InputError("the schedule has a header but no rows", str(path))
    return ScheduleFile(str(path), tuple(rows), ordered)


def cycle_seconds(gripper, jaw_x: float, pre_grasp_jaw_x: float) -> float:
    """Return the jaw's closing time for one piece: travel over stroke, of the closing time."""
    travel = max(0.0, float(pre_grasp_jaw_x) - float(jaw_x))
    return float(gripper.closing_time) * travel / float(gripper.stroke)


def walk(times, configurations: dict, order) -> list:
    """Return the changeovers of running rows in order: ``(row, source, target, Changeover)``.

    Parameters
    ----------
    times : SetupTimes
    configurations : dict
        Configuration id -> right-finger module names (base and tip excluded).
    order : sequence of (row index, configuration id or None)
        Rows whose part is not gripped (None) are skipped.
    """
    out = []
    current = None
    for row, config in order:
        if config is None:
            continue
        if current is not None and config != current:
            change = times.changeover(configurations[current], configurations[config])
            out.append((row, current, config, change))
        current = config
    return out


def plan_schedule(plan: Plan, schedule) -> Plan:
    """Return the plan with a schedule's changeovers, setup and gripping times.

    Parameters
    ----------
    plan : Plan
    schedule : ScheduleFile or path
        A path is read in production order.

    Raises
    ------
    InputError
        If a row names a part the plan does not have, or the kit has no setup table.
    """
    names = [p.name for p in plan.parts]
    if not isinstance(schedule, ScheduleFile):
        schedule = read_schedule(schedule, names)
    times = setup_times(plan.kit)
    if times is None:
        raise InputError(
            "the kit has no [setup] table to time changeovers; give one with --setup FILE",
            schedule.file,
        )
    parts = {p.name: p for p in plan.parts}
    sequences = {c.id: c.configuration.sequence for c in plan.configurations}
    rows = []
    for part, lot, line in schedule.rows:
        if part not in parts:
            raise InputError(f"key 'part': {part!r} is not a part of the plan", f"line {line}")
        outcome = parts[part]
        cycle = None
        config = None
        if outcome.status == PartStatus.GRIPPED and outcome.grip is not None:
            config = outcome.configuration
            cycle = cycle_seconds(plan.gripper, outcome.grip.jaw_x, outcome.grip.pre_grasp_jaw_x)
        rows.append(ScheduleRow(part, lot, line, config, cycle))
    exact = True
    if not schedule.ordered:
        needed = list(dict.fromkeys(r.configuration for r in rows if r.configuration))
        index = {cid: k for k, cid in enumerate(sequences)}
        kit_index = {m: i for i, m in enumerate(plan.kit.names)}

        def cost(a, b):
            sa, sb = sequences[a], sequences[b]
            modules = module_changes(
                tuple(kit_index[m] for m in sa), tuple(kit_index[m] for m in sb)
            )
            return times.units(sa, sb) * ORDER_WEIGHT + modules

        order, _, exact = best_order(sorted(needed, key=lambda c: index[c]), cost)
        rank = {cid: k for k, cid in enumerate(order)}
        gripped = [r for r in rows if r.configuration is not None]
        gripped.sort(key=lambda r: rank[r.configuration])  # stable: file order within
        rows = gripped + [r for r in rows if r.configuration is None]
    changes = walk(times, sequences, [(k, r.configuration) for k, r in enumerate(rows)])
    first = next((r.configuration for r in rows if r.configuration), None)
    build = 0.0 if first is None else times.build(sequences[first]).seconds
    result = Schedule(
        file=schedule.file,
        ordered=schedule.ordered,
        rows=tuple(rows),
        changeovers=tuple(ScheduleChangeover(k, a, b, c) for k, a, b, c in changes),
        first=first,
        build_seconds=build,
        setup_seconds=float(sum(c.seconds for *_, c in changes)),
        gripping_seconds=float(sum(r.lot * r.cycle_seconds for r in rows if r.cycle_seconds)),
        exact=exact,
    )
    return replace(plan, schedule=result)
