"""The ``fingerplan`` command line.

Exit codes: 0 done; 1 some parts or inputs failed and the rest is reported; 2 usage error.
Every error a user can cause prints one line (what, where, what to do); ``--debug`` shows
the traceback.

Only what a command needs is imported, and only when it runs: the parser of a subcommand
is filled in when that subcommand is given, so ``fingerplan --help`` loads neither numpy
nor the planner.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import sys

EXIT_OK, EXIT_PARTIAL, EXIT_USAGE = 0, 1, 2

COMMANDS = {
    "catalog": "list the built-in kits and grippers",
    "configs": "count a kit's module sequences a gripper accepts",
    "grasps": "find where a part can be gripped, and how well",
    "plan": "plan the fewest configurations that grip a part family",
    "whatif": "compare changed kits on a part family",
    "kit-design": "choose the kit (module counts and lengths) for a part family",
    "check": "re-check a plan.json without the optimiser",
    "inserts": "shape the fingertip inserts of a plan.json to its parts",
    "simulate": "simulate a plan's grasps in MuJoCo",
    "export": "export a configuration as MJCF, URDF or GLB",
    "demo": "plan the paper's workpiece spectrum and write a report",
}

WIDE = 10_000
"""Console width when the output is not a terminal: lines and tables are never cut."""


@functools.cache
def _defaults():
    """Every option's default is the setting's own default."""
    from fingerplan.model import Settings

    return Settings()


def __getattr__(name: str):
    if name == "DEFAULTS":  # the former module constant, built on first use
        return _defaults()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit 2, as argparse does, but without usage spam
        self.exit(EXIT_USAGE, f"fingerplan: error: {message} (see 'fingerplan --help')\n")


def _print_json(data) -> None:
    sys.stdout.write(json.dumps(data, indent=2) + "\n")


def _console():
    """Rich console on stdout: the terminal's width, or no limit when piped or redirected."""
    from rich.console import Console

    if sys.stdout.isatty():
        return Console()
    return Console(width=WIDE)


def _table(title, columns, right=()):
    """Return a rich table whose cells wrap rather than cut a long name (``right`` aligned)."""
    from rich.table import Table

    table = Table(title=title)
    for col in columns:
        table.add_column(col, overflow="fold", justify="right" if col in right else "left")
    return table


# -- catalog --------------------------------------------------------------------------------


def cmd_catalog(args) -> int:
    """List the built-in kits and grippers."""
    from fingerplan.model import list_catalog

    found = list_catalog()
    if args.json:
        _print_json(found)
        return EXIT_OK
    table = _table("fingerplan catalog", ("kind", "name", "description"))
    for kind in ("kits", "grippers"):
        for name, entry in found[kind].items():
            note = " [assumed values]" if entry.get("assumed") else ""
            table.add_row(kind[:-1], name, entry["description"] + note)
    _console().print(table)
    print("Give a kit or gripper by name, or as the path of your own .toml file.")
    return EXIT_OK


# -- configs --------------------------------------------------------------------------------


def cmd_configs(args) -> int:
    """Count every module sequence of a kit and those a gripper accepts."""
    from fingerplan.api import configurations
    from fingerplan.geometry.checks import RULE_TEXT

    result = configurations(args.kit, args.gripper)
    summary = result.summary()
    if args.json:
        _print_json(summary)
        return EXIT_OK
    console = _console()
    console.print(
        f"kit [bold]{summary['kit']}[/] with gripper [bold]{summary['gripper']}[/]: "
        f"{summary['sequences']:,} sequences, [green]{summary['valid']:,} valid[/] "
        f"({summary['seconds']:.3f} s)"
    )
    table = _table(
        "refused, by first rule broken", ("rule", "sequences", "meaning"), right=("sequences",)
    )
    for rule, count in summary["rejected"].items():
        table.add_row(rule, f"{count:,}", RULE_TEXT[rule])
    console.print(table)
    if args.list:
        for label in result.valid.sequences.labels():
            print(label)
    return EXIT_OK


# -- shared options -------------------------------------------------------------------------


def _add_part_options(p) -> None:
    from fingerplan.model.settings import UNITS_TO_MM

    p.add_argument(
        "--units",
        default=_defaults().units,
        choices=list(UNITS_TO_MM),
        help="unit of the part files",
    )
    p.add_argument(
        "--density", type=float, default=_defaults().density, help="g/cm^3 (default aluminium)"
    )
    p.add_argument("--mu", type=float, default=_defaults().mu, help="friction between pad and part")
    p.add_argument(
        "--safety", type=float, default=_defaults().safety, help="factor on the part's weight"
    )
    p.add_argument(
        "--part-clearance",
        type=float,
        default=_defaults().part_clearance,
        metavar="MM",
        help="gap every finger face but the pads keeps to the part, mm",
    )
    p.add_argument(
        "--soft-contact-radius",
        type=float,
        default=_defaults().soft_contact_radius,
        metavar="MM",
        help="radius of the patch a pad flattens onto a line or point contact, mm: sets "
        "their torsional friction (3 pi / 16) mu a",
    )
    p.add_argument(
        "--torsional-mu",
        type=float,
        default=_defaults().torsional_mu,
        metavar="MM",
        help="torsional friction of line and point contacts, mm (default: from "
        "--soft-contact-radius)",
    )
    from fingerplan.model.settings import GRIPS

    p.add_argument(
        "--grip",
        default=_defaults().grip,
        choices=list(GRIPS),
        help="outside grips (pads facing each other, the paper's), inside grips (pads facing "
        "outwards into a bore or between inner walls, jaws opening to grip), or both",
    )


def _add_split_option(p) -> None:
    p.add_argument(
        "--split",
        action="store_true",
        help="plan each separate body of a file as its own part, named FILE#1, FILE#2, ... "
        "(by default a file of bodies more than 0.05 mm apart is refused)",
    )


def _add_pose_option(p, what: str) -> None:
    p.add_argument(
        "--pose",
        metavar="N|MATRIX",
        help=f"{what}: stable pose number N (0: the most stable, see 'grasps --json'), or a "
        "4 x 4 file->rest matrix (JSON, inline or in a file)",
    )


def _add_solver_options(p, time_help: str) -> None:
    p.add_argument("--time-limit", type=float, default=_defaults().time_limit, help=time_help)
    p.add_argument("--workers", type=int, default=_defaults().workers, help="CP-SAT search workers")
    p.add_argument("--seed", type=int, default=_defaults().seed, help="seed of every random choice")


def _add_plan_options(p) -> None:
    from fingerplan.model.catalog import DEFAULT_GRIPPER, DEFAULT_KIT
    from fingerplan.model.settings import INSERT_MODES

    p.add_argument("--gripper", default=DEFAULT_GRIPPER, help="gripper name or .toml path")
    p.add_argument("--kit", default=DEFAULT_KIT, help="kit name or .toml path")
    _add_part_options(p)
    p.add_argument("--top", type=int, default=_defaults().top_grasps, help="grasps kept per part")
    p.add_argument(
        "--poses",
        type=int,
        default=_defaults().poses,
        metavar="K",
        help="let the plan choose, per part, among its K most stable resting poses",
    )
    p.add_argument(
        "--weights",
        default=None,
        help="utility weights: a preset (paper, robust) and/or criterion=weight,... e.g. "
        "robust or projection=0.3,grasp_quality=0.1,... (criteria: finger_length, "
        "flexibility, modules, cycle_time, projection, grasp_quality)",
    )
    p.add_argument(
        "--max-configs",
        type=int,
        default=_defaults().max_configs,
        help="at most this many configurations",
    )
    _add_solver_options(p, "seconds for the optimiser")
    p.add_argument(
        "--executor",
        default="local",
        help="where parts are prepared: local, processes[:N], dask-local[:N], dask://HOST:PORT",
    )
    p.add_argument(
        "--inserts",
        default=_defaults().inserts,
        choices=list(INSERT_MODES),
        help="fingertip inserts shaped to the parts: never (the pads), where-needed (parts "
        "the pads hold with less margin than --insert-margin), always (every configuration)",
    )
    p.add_argument(
        "--insert-margin",
        type=float,
        default=_defaults().insert_margin,
        help="with --inserts where-needed: a part whose pad grasp needs more than this share "
        "of the gripper's force gets an insert",
    )
    p.add_argument(
        "--model",
        default="auto",
        choices=["auto", "enumerate", "sequence"],
        help="enumerate every sequence and select, or let the sequence model decide them "
        "(auto: the sequence model for kits beyond enumeration)",
    )


def _settings(args):
    from fingerplan.model import Weights

    # Options a subcommand does not have keep the settings' defaults.
    given = {
        "units": args.units,
        "density": args.density,
        "mu": args.mu,
        "safety": args.safety,
        "part_clearance": args.part_clearance,
        "soft_contact_radius": args.soft_contact_radius,
        "torsional_mu": args.torsional_mu,
        "top_grasps": getattr(args, "top", _defaults().top_grasps),
        "max_configs": getattr(args, "max_configs", _defaults().max_configs),
        "time_limit": getattr(args, "time_limit", _defaults().time_limit),
        "workers": getattr(args, "workers", _defaults().workers),
        "seed": getattr(args, "seed", _defaults().seed),
        "inserts": getattr(args, "inserts", _defaults().inserts),
        "insert_margin": getattr(args, "insert_margin", _defaults().insert_margin),
        "grip": getattr(args, "grip", _defaults().grip),
        "poses": getattr(args, "poses", _defaults().poses),
    }
    weights = getattr(args, "weights", None)
    if weights is not None:
        given["weights"] = Weights.parse(weights)
    simulate = getattr(args, "simulate", None)
    if simulate is not None:
        given["simulate"] = simulate
    return _defaults().replace(**given)


def _pose_index(args) -> int | None:
    """Read ``--pose N``: a stable pose number, or None when ``--pose`` is not a number.

    A negative number, or a number beside ``--poses K`` > 1 (which lets the plan choose),
    is a usage error.
    """
    from fingerplan.model import InputError

    text = (getattr(args, "pose", None) or "").strip()
    if not text.lstrip("-").isdigit():
        return None
    index = int(text)
    if index < 0:
        raise InputError(f"a stable pose number is 0 or more, got {index}", "--pose")
    if getattr(args, "poses", 1) > 1:
        raise InputError(
            f"--pose {index} rests every part in one pose, --poses {args.poses} lets the plan "
            "choose among several: give one of them",
            "--pose",
        )
    return index


def _pose(args):
    """Read ``--pose``: a 4 x 4 file -> resting frame matrix as JSON, inline or in a file."""
    text = getattr(args, "pose", None)
    if not text or _pose_index(args) is not None:
        return None
    import numpy as np

    from fingerplan.model import InputError

    source = text
    if not text.lstrip().startswith("["):
        try:
            with open(text) as handle:
                source = handle.read()
        except OSError as error:
            raise InputError(f"cannot read the pose: {error.strerror}", text) from None
    try:
        matrix = np.array(json.loads(source), dtype=float)
    except (ValueError, TypeError):
        raise InputError("expected a 4 x 4 matrix as JSON, [[...], ...]", "--pose") from None
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise InputError(f"expected a finite 4 x 4 matrix, got shape {matrix.shape}", "--pose")
    return matrix


def _quiet(args) -> bool:
    return bool(getattr(args, "json", None)) or not sys.stderr.isatty()


class _Progress:
    """Rich progress on stderr for long work; silent when piped or under --json."""

    def __init__(self, enabled: bool, total: int, label: str):
        self.bar = None
        self.simulations = 0
        if enabled and total:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

            self.bar = Progress(
                "[progress.description]{task.description}",
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self.task = self.bar.add_task(label, total=total)

    def __enter__(self):
        if self.bar:
            self.bar.start()
        return self

    def __exit__(self, *exc):
        if self.bar:
            self.bar.stop()

    def advance(self, *_):
        if self.bar:
            self.bar.advance(self.task)

    def solver(self, stage, objective, bound):
        if self.bar:
            self.bar.update(self.task, description=f"optimising: {stage} {objective:g}")

    def simulated(self, *_):
        if self.bar:
            self.simulations += 1
            self.bar.update(self.task, description=f"simulated {self.simulations} grasp(s)")


# -- grasps ---------------------------------------------------------------------------------


def cmd_grasps(args) -> int:
    """Find where a part can be gripped, and how well."""
    from fingerplan.model import load_gripper
    from fingerplan.quality import holding_model
    from fingerplan.single import find_part_grasps

    settings = _settings(args)
    found = find_part_grasps(
        args.part,
        args.gripper,
        args.kit,
        settings,
        _pose(args),
        pose_index=_pose_index(args),
        split=args.split,
        all_poses=True,
    )
    results = found if args.split else (found,)
    data = [_grasps_dict(result, args.top) for result in results]
    # What every required_force assumes, as plan.json states it.
    model = holding_model(settings, load_gripper(args.gripper))
    for entry in data:
        entry["holding_model"] = model
    if args.json:
        _print_json(data if args.split else data[0])
    else:
        for entry in data:
            _print_grasps(entry)
    return EXIT_OK if all(r.status == "ok" for r in results) else EXIT_PARTIAL


def _grasps_dict(result, top) -> dict:
    from fingerplan.plan import grasp_json, rounded
    from fingerplan.results import PlacedGrasp

    out = {
        "part": result.name,
        "file": result.source,
        "status": str(result.status),
        "reason": result.reason,
        "warnings": list(result.warnings),
        "repairs": list(result.repairs),
    }
    if result.body is not None:
        out["body"] = result.body
    if result.pose is None:
        return out
    pose = result.pose
    out.update(
        mass=round(result.mass, 6),
        center_of_mass=rounded(result.center_of_mass),
        resting_pose=rounded(pose.part_to_rest, 9),
        pose_index=pose.index if not pose.given else None,
        tilt_angle_deg=round(pose.tilt_angle_deg, 4),
        torque_scale=round(result.torque_scale, 6),
        counts=dict(result.counts),
        stable_poses=[_pose_json(p) for p in result.stable_poses],
    )
    grasps = []
    for ranked in result.grasps[:top]:
        placed = PlacedGrasp.of(
            ranked.grasp, ranked.quality, pose.rest_to_part, result.torque_scale
        )
        entry = grasp_json(placed)
        grasps.append(
            {
                **entry,
                "method": placed.method,
                "inside": placed.inside,
                "score": round(ranked.score, 9),
            }
        )
    out["grasps"] = grasps
    return out


def _pose_json(pose) -> dict:
    """One stable pose for ``grasps --json``: number, support normal, tilt, probability."""
    import math

    import numpy as np

    from fingerplan.plan import rounded

    margin = None
    for face in pose.candidates:
        if np.allclose(face.normal, pose.support_normal, atol=1e-9):
            margin = round(face.margin, 6)
            break
    return {
        "index": pose.index,
        "normal": rounded(pose.support_normal),
        "tilt_angle_deg": round(pose.tilt_angle_deg, 4),
        "probability": round(pose.probability, 6) if math.isfinite(pose.probability) else None,
        "margin": margin,
        "part_to_rest": rounded(pose.part_to_rest, 9),
    }


def _print_grasps(data) -> None:
    console = _console()
    for w in data.get("warnings", []):
        console.print(f"[yellow]warning:[/] {w}")
    if data["status"] != "ok":
        console.print(f"[bold]{data['part']}[/]: [red]{data['status']}[/]: {data['reason']}")
        return
    number = "" if data.get("pose_index") is None else f"pose {data['pose_index']} of "
    listed = len(data.get("stable_poses", []))
    console.print(
        f"[bold]{data['part']}[/]: mass {data['mass'] * 1000:.1f} g, {number}{listed} stable "
        f"poses, tilt angle {data['tilt_angle_deg']:.1f} deg, {data['counts']['found']} "
        f"grasps found, {data['counts']['hold']} hold"
    )
    columns = ("#", "kind", "width mm", "epsilon lower", "epsilon upper", "force N")
    table = _table(
        "grasps, best first (spread over the part's surfaces)",
        columns,
        right=[c for c in columns if c != "kind"],
    )
    for i, g in enumerate(data["grasps"], start=1):
        force = "-" if g["required_force"] is None else f"{g['required_force']:.1f}"
        kind = g["kind"] + (" (depth)" if g["method"] == "depth" else "")
        table.add_row(
            str(i),
            kind + (" inside" if g["inside"] else ""),
            f"{g['width']:.2f}",
            f"{g['epsilon']['lower']:.4f}",
            f"{g['epsilon']['upper']:.4f}",
            force,
        )
    console.print(table)


# -- plan -----------------------------------------------------------------------------------


def cmd_plan(args) -> int:
    """Plan one part (``--rank``) or a family."""
    if args.rank:
        return _plan_rank(args)
    from pathlib import Path

    from fingerplan.family import plan_family
    from fingerplan.stop import stopping_on_sigint

    settings = _settings(args)
    schedule = None
    if args.schedule:
        from fingerplan.schedule import read_schedule

        # Read before planning, so that a bad schedule fails at once.
        names = [Path(part).stem for part in args.parts]
        schedule = read_schedule(args.schedule, names, ordered=not args.reorder)
    elif args.reorder:
        from fingerplan.model import InputError

        raise InputError("--reorder needs a schedule: --schedule FILE.csv", "--reorder")
    setup = _setup_table(args)
    pose = _pose(args)
    with (
        stopping_on_sigint() as stop,
        _Progress(not _quiet(args), len(args.parts), "preparing parts") as bar,
    ):
        plan = plan_family(
            args.parts,
            args.gripper,
            args.kit,
            settings,
            executor=args.executor,
            progress=bar.advance,
            solver_progress=bar.solver,
            model=args.model,
            stop=stop,
            setup=setup,
            setup_front=args.setup_front,
            poses=None if pose is None else [pose] * len(args.parts),
            split=args.split,
            pose_index=_pose_index(args),
            simulation_progress=bar.simulated,
        )
    if schedule is not None:
        from fingerplan.schedule import plan_schedule

        plan = plan_schedule(plan, schedule)
    if args.json:
        from fingerplan.outputs import atomic_write

        if args.json == "-":
            sys.stdout.write(plan.to_json())
        else:
            from pathlib import Path

            from fingerplan.outputs import write_insert_stls

            atomic_write(args.json, plan.to_json())
            write_insert_stls(plan, Path(args.json).parent)
    if args.out:
        from fingerplan.outputs import write_outputs

        written = write_outputs(plan, args.out, renders=not args.no_render, pdf=args.pdf)
        if args.json != "-":
            _print_written(written)
    if args.json != "-":
        _print_plan_summary([plan])
    if plan.interrupted and args.json != "-":
        sys.stderr.write(
            "fingerplan: stopped early: the plan written is the best found so far"
            + ("" if plan.objective.gap is None else f" (gap {plan.objective.gap:.4f})")
            + "\n"
        )
    missed = [p for p in plan.parts if p.status != "gripped"]
    unfinished = plan.interrupted or plan.status not in ("OPTIMAL", "EMPTY")
    return EXIT_PARTIAL if missed or unfinished or _simulation_failed(plan) else EXIT_OK


def _simulation_failed(plan) -> bool:
    """Whether a gripped part's simulation could not run or went unstable."""
    if not any(p.simulation is not None for p in plan.parts):
        return False
    from fingerplan.simulate import failed_parts

    records = {p.name: p.simulation for p in plan.parts if p.simulation is not None}
    return bool(failed_parts(records))


def _print_simulation_summary(console, plan) -> None:
    """One line of verdicts per plan, and a line per part that does not hold."""
    records = [p for p in plan.parts if p.simulation is not None]
    if not records:
        return
    counts: dict = {}
    for p in records:
        counts[p.simulation.verdict] = counts.get(p.simulation.verdict, 0) + 1
    text = ", ".join(f"{n} {v}" for v, n in sorted(counts.items()))
    console.print(f"  simulated at the gripper's force ({plan.gripper.force_max:g} N): {text}")
    for p in records:
        sim = p.simulation
        if sim.verdict != "holds":
            why = sim.reason or next((c.reason for c in sim.cases if c.name == "nominal"), "")
            console.print(f"  [yellow]{p.name}[/]: {sim.verdict} in simulation: {why}")


def _setup_table(args):
    """Read ``--setup FILE`` (a TOML file with a [setup] table), or None."""
    if not getattr(args, "setup", None):
        return None
    from fingerplan.model.catalog import load_setup

    return load_setup(args.setup)


def _print_written(written) -> None:
    extra = [written[k] for k in ("assembly", "assembly_pdf") if written.get(k)]
    also = "".join(f", {path}" for path in extra)
    print(f"wrote {written['report']}{also} and {len(written['plans'])} plan file(s)")


def _print_plan_summary(plans) -> None:
    console = _console()
    columns = ("gripper", "kit", "parts", "gripped", "configurations", "utility", "status")
    table = _table("fingerplan", (*columns, "setup s", "seconds"))
    for plan in plans:
        s = plan.summary()
        table.add_row(
            plan.gripper.name,
            plan.kit.name,
            str(s["parts"]),
            str(s["gripped"]),
            str(s["configurations"]),
            f"{s['utility']:.2f}",
            s["status"],
            "-" if plan.setup is None else f"{plan.setup.seconds:.1f}",
            f"{plan.timings.get('total', 0.0):.1f}",
        )
    console.print(table)
    for plan in plans:
        for c in plan.configurations:
            setup = ""
            if c.setup is not None and c.setup.changeover is not None:
                setup = f", changeover from {c.setup.previous} {c.setup.changeover.seconds:.1f} s"
            console.print(
                f"  {plan.gripper.name} {c.id}: {c.configuration.label}  "
                f"({', '.join(c.parts)}){setup}"
            )
        for p in plan.parts:
            if p.status != "gripped":
                console.print(f"  [yellow]{p.name}[/]: {p.status}: {p.reason}")
        _print_simulation_summary(console, plan)
        if plan.stock is not None:
            held = ", ".join(f"{i.module} {i.total}" for i in plan.stock.items)
            cost = ""
            if plan.stock.cost is not None:
                cost = f"; the finger set costs {plan.stock.cost:.2f} {plan.stock.currency}"
                if plan.stock.unpriced:
                    cost += f" (without {', '.join(plan.stock.unpriced)}: no price)"
            short = [i.module for i in plan.stock.items if not i.enough]
            lack = f"; the kit lacks {', '.join(short)}" if short else ""
            console.print(f"  {plan.gripper.name} modules to hold: {held}{cost}{lack}")
        if plan.schedule is not None:
            sch = plan.schedule
            order = "in the file's order" if sch.ordered else "reordered for least setup"
            console.print(
                f"  schedule {sch.file} ({order}): {len(sch.rows)} lots, "
                f"{len(sch.changeovers)} changeovers, setup {sch.setup_seconds:.1f} s "
                f"(first build {sch.build_seconds:.1f} s), gripping {sch.gripping_seconds:.1f} s"
            )
            skipped = [r.part for r in sch.rows if r.configuration is None]
            if skipped:
                console.print(f"  [yellow]not produced, not gripped[/]: {', '.join(skipped)}")


def _plan_rank(args) -> int:
    from fingerplan.single import plan_part

    settings = _settings(args)
    pose = _pose(args)
    results = []
    for part in args.parts:
        ranked = plan_part(
            part,
            args.gripper,
            args.kit,
            settings,
            pose,
            pose_index=_pose_index(args),
            split=args.split,
        )
        results += list(ranked) if args.split else [ranked]
    if args.json:
        data = [r.to_dict(args.top) for r in results]
        text = json.dumps(data if len(data) > 1 else data[0], indent=2)
        if args.json == "-":
            sys.stdout.write(text + "\n")
        else:
            from fingerplan.outputs import atomic_write

            atomic_write(args.json, text + "\n")
    if args.json != "-":
        console = _console()
        for r in results:
            t = r.table()
            console.print(
                f"[bold]{t['workpiece']}[/]: {t['total_configurations']:,} configurations "
                f"({t['configurations_seconds']:.2f} s), "
                f"{t['permitted_configurations']} permitted, "
                f"{t['gripping_configurations']} grip it ({t['checks_seconds']:.2f} s); grasps "
                f"{t['grasp_point_determination_seconds']:.2f} s; total {t['total_seconds']:.2f} s"
            )
            if not r.ranked:
                console.print(f"  [red]nothing grips it[/]: {r.part.reason or r.refused_dependent}")
                continue
            columns = ("rank", "configuration", "utility", "length", "flex", "modules", "cycle")
            table = _table(None, (*columns, "proj", "quality", "epsilon", "force N"))
            for item in r.ranked[: args.top]:
                s = item.scores
                quality = item.variant.quality
                table.add_row(
                    str(item.rank),
                    item.configuration.label,
                    f"{item.utility:.2f}",
                    str(s["finger_length"]),
                    str(s["flexibility"]),
                    str(s["modules"]),
                    str(s["cycle_time"]),
                    str(s["projection"]),
                    str(s["grasp_quality"]),
                    f"{quality.epsilon_lower:.4f}",
                    f"{quality.required_force:.1f}",
                )
            console.print(table)
            refused = {k: v for k, v in r.refused_dependent.items() if v}
            if refused:
                console.print(
                    "  others refused: " + ", ".join(f"{k} {v}" for k, v in refused.items())
                )
    return EXIT_OK if all(r.ranked for r in results) else EXIT_PARTIAL


# -- whatif ---------------------------------------------------------------------------------


def cmd_whatif(args) -> int:
    """Compare the kit with changed versions of it on a part family."""
    from fingerplan.whatif import what_if

    variants = [v.split(";") for v in args.change]
    result = what_if(
        args.parts,
        args.gripper,
        args.kit,
        variants,
        _settings(args),
        candidates=args.try_ or None,
        executor=args.executor,
    )
    data = result.to_dict()
    if args.json:
        _print_json(data)
        return EXIT_OK
    priced = data["base"].get("cost") is not None
    columns = ("kit", "sequences", "valid", "gripped", "configurations", "utility")
    table = _table(
        f"what if: {data['parts']} parts, kit {args.kit}, gripper {args.gripper}",
        (*columns, *(("cost",) if priced else ()), "change"),
    )
    for entry in [data["base"], *data["variants"]]:
        d = entry["delta"]
        change = (
            ""
            if entry is data["base"]
            else f"{d['gripped']:+d} parts, {d['configurations']:+d} configs, {d['utility']:+.2f}"
        )
        if "cost" in d:
            change += f", {d['cost']:+.2f} {entry.get('currency', '')}".rstrip()
        cost = [f"{entry['cost']:.2f}" if entry.get("cost") is not None else "-"] if priced else []
        table.add_row(
            entry["kit"],
            f"{entry['sequences']:,}",
            "-" if entry["valid"] is None else str(entry["valid"]),
            str(entry["gripped"]),
            str(entry["configurations"]),
            f"{entry['utility']:.2f}",
            *cost,
            change,
        )
    console = _console()
    console.print(table)
    console.print("best first: " + ", ".join(data["ranking"]))
    return EXIT_OK


# -- kit-design -----------------------------------------------------------------------------


def cmd_kit_design(args) -> int:
    """Design the kit for a part family: counts (and lengths) chosen by the optimiser."""
    from fingerplan.design_space import Bounds
    from fingerplan.kitdesign import design_kit
    from fingerplan.stop import stopping_on_sigint

    bounds = Bounds(
        max_count=args.max_count,
        min_count=args.min_count,
        lengths=args.lengths,
        prices=args.prices,
    )
    settings = _settings(args)
    quiet = _quiet(args)

    def step(text):
        if not quiet:
            sys.stderr.write(f"kit-design: {text}\n")

    with stopping_on_sigint() as stop:
        design = design_kit(
            args.parts,
            args.gripper,
            args.from_kit,
            bounds,
            settings,
            weights=args.objective,
            executor=args.executor,
            stop=stop,
            step=step,
            fronts=not args.no_fronts,
        )
    data = design.to_dict()
    written = design.write(args.out, renders=not args.no_render) if args.out else None
    if args.json:
        from fingerplan.outputs import atomic_write

        text = json.dumps(data, indent=2) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
        else:
            atomic_write(args.json, text)
    if args.json != "-":
        _print_design(data)
        if written:
            print(
                f"wrote {written['kit']}, {written['design']}, {written['report']} and "
                f"{len(written['plans'])} plan file(s)"
            )
    missed = [p for p in design.plan.parts if p.status != "gripped"]
    unfinished = design.status != "OPTIMAL" or design.plan.interrupted
    return EXIT_PARTIAL if missed or unfinished else EXIT_OK


def _print_design(data) -> None:
    design, start = data["design"], data["starting_kit"]
    unit = data["currency"]
    table = _table(
        f"kit design: {data['status']} ({data['objective']})",
        ("kit", "modules per finger", "cost", "gripped", "configurations", "utility"),
        right=("cost", "gripped", "configurations", "utility"),
    )
    for label, entry in ((data["space"]["starting_kit"], start), ("designed", design)):
        counts = ", ".join(f"{n} x{c}" for n, c in entry["counts"].items() if c) or "none"
        table.add_row(
            label,
            counts,
            f"{entry['cost']:g} {unit}",
            str(entry["gripped"]),
            str(entry["configurations"]),
            f"{entry['utility']:.2f}",
        )
    console = _console()
    console.print(table)
    for label in design["plan"]:
        console.print(f"  configuration {label}")
    if data["fronts"]:
        front = _table(
            "fronts",
            ("front", "limit", "cost", "configurations", "utility", "status", "counts"),
            right=("limit", "cost", "configurations", "utility"),
        )
        for point in data["fronts"]:
            counts = ", ".join(f"{n} x{c}" for n, c in point["counts"].items() if c)
            front.add_row(
                point["front"],
                f"{point['limit']:g}",
                f"{point['cost']:g}",
                str(point["configurations"]),
                f"{point['utility']:.2f}",
                point["status"],
                counts,
            )
        console.print(front)
    bounds = data["bounds"]
    console.print(
        f"proven over every kit of the space ({data['space']['designs']:,} count vectors): "
        f"gripped <= {bounds['gripped_at_most']}, configurations >= "
        f"{bounds['configurations_at_least']}, every kit of cost <= "
        f"{bounds['exact_up_to_cost']:g} modelled exactly"
    )
    for note in data["notes"]:
        console.print(f"note: {note}")


def _fill_kit_design(p) -> None:
    """Add the options of ``kit-design`` to its parser."""
    from fingerplan.model.catalog import DEFAULT_GRIPPER, DEFAULT_KIT
    from fingerplan.model.settings import DESIGN_TIME_LIMIT

    p.add_argument("parts", nargs="+", metavar="PART", help="part files")
    p.add_argument("--gripper", default=DEFAULT_GRIPPER, help="gripper name or .toml path")
    p.add_argument(
        "--from",
        dest="from_kit",
        default=DEFAULT_KIT,
        metavar="KIT",
        help="the starting kit (its module types, base and fingertip): name or .toml path",
    )
    p.add_argument(
        "--max-count",
        default=None,
        metavar="N[,M=N...]",
        help="most of each module per finger (default 4); M=N for one module",
    )
    p.add_argument(
        "--min-count", default=None, metavar="N[,M=N...]", help="least of each module (default 0)"
    )
    p.add_argument(
        "--lengths",
        default=None,
        metavar="[M=]L,L,...",
        help="standard lengths of the straight modules, mm (M: the module they copy)",
    )
    p.add_argument("--prices", default=None, metavar="M=P,...", help="prices the kit lacks")
    p.add_argument(
        "--objective",
        default=None,
        metavar="TERM=W,...",
        help="weights of gripped, configurations, cost, utility (default: lexicographic)",
    )
    _add_part_options(p)
    p.add_argument("--top", type=int, default=_defaults().top_grasps, help="grasps kept per part")
    p.add_argument(
        "--weights",
        default=None,
        help="utility weights: a preset (paper, robust) and/or criterion=weight,... as for plan",
    )
    p.add_argument(
        "--max-configs", type=int, default=_defaults().max_configs, help="at most this many"
    )
    _add_solver_options(p, f"seconds for the whole design (default {DESIGN_TIME_LIMIT:g})")
    p.set_defaults(time_limit=DESIGN_TIME_LIMIT)
    p.add_argument("--executor", default="local", help="where parts are prepared")
    p.add_argument("--out", metavar="DIR", help="write kit.toml, design.json, plan.json, report")
    p.add_argument("--json", metavar="FILE", help="write design.json there ('-': stdout)")
    p.add_argument("--no-render", action="store_true", help="skip the 3-D renders")
    p.add_argument("--no-fronts", action="store_true", help="skip the cost fronts")
    p.set_defaults(func=cmd_kit_design)


# -- check ----------------------------------------------------------------------------------


def cmd_check(args) -> int:
    """Re-check a plan.json without the optimiser."""
    import json as _json
    from pathlib import Path

    from fingerplan.check import check_plan
    from fingerplan.model import InputError

    path = Path(args.plan)
    try:
        data = _json.loads(path.read_text())
    except OSError as error:
        raise InputError(f"cannot read the plan: {error.strerror}", str(path)) from None
    except ValueError as error:
        raise InputError(f"not a plan.json: {error}", str(path)) from None
    problems = check_plan(data, directory=path.parent)
    if args.json:
        _print_json({"plan": str(path), "sound": not problems, "problems": problems})
    elif problems:
        for problem in problems:
            print(f"{path}: {problem}")
    else:
        print(f"{path}: sound ({len(data.get('parts', []))} parts checked)")
    return EXIT_PARTIAL if problems else EXIT_OK


# -- inserts --------------------------------------------------------------------------------


def cmd_inserts(args) -> int:
    """Design the fingertip inserts of an existing plan; write their STLs and the plan."""
    from fingerplan.inserts import design_inserts, write_inserts
    from fingerplan.plan import inserts_json

    design = design_inserts(args.plan)
    written = write_inserts(design, args.plan, args.out)
    pads = {n: e for n, e in design.parts.items() if e.status != "insert"}
    if args.json:
        _print_json(inserts_json(written["design"]))
    else:
        for cid, group in design.groups.items():
            note = "" if group["proven"] else " (fewest found, not proven)"
            print(f"{cid}: {group['pairs']} insert pair(s){note}")
        for insert in written["design"].inserts:
            areas = ", ".join(f"{s.part} {s.contact_area:.0f} mm^2" for s in insert.served)
            print(f"  {insert.file}: {insert.volume:.0f} mm^3, {insert.mass * 1000:.1f} g; {areas}")
        for name, entry in pads.items():
            print(f"  {name}: keeps its pads: {entry.reason}")
        print(f"wrote {len(written['stls'])} STL files and {written['plan']}")
    return EXIT_PARTIAL if pads else EXIT_OK


# -- simulate and export ---------------------------------------------------------------------


def cmd_simulate(args) -> int:
    """Simulate a plan's grasps in MuJoCo and write the plan with ``simulation`` per part."""
    from fingerplan.simulate import simulate_command

    cases = [c.strip() for c in args.cases.split(",") if c.strip()]
    code, lines = simulate_command(
        args.plan,
        parts=args.parts,
        cases=cases,
        out=args.out,
        executor=args.executor,
        force=args.force,
        figures=args.figures,
    )
    stream = sys.stderr if args.out == "-" else sys.stdout
    for line in lines:
        stream.write(line + "\n")
    return code


def cmd_export(args) -> int:
    """Export a configuration as MJCF, URDF or GLB."""
    from fingerplan.simulate import export_command

    for line in export_command(args.plan, args.config, args.format, args.out, args.part):
        print(line)
    return EXIT_OK


# -- demo -----------------------------------------------------------------------------------


def cmd_demo(args) -> int:
    """Plan the paper's workpiece spectrum with both grippers and write the report."""
    from pathlib import Path

    from fingerplan.family import plan_family
    from fingerplan.geometry.spectrum import write_spectrum
    from fingerplan.model.catalog import DEMO_GRIPPERS
    from fingerplan.outputs import write_outputs
    from fingerplan.stop import stopping_on_sigint

    out = Path(args.out)
    setup = _setup_table(args)
    files = write_spectrum(out / "spectrum")
    settings = _settings(args)
    plans = []
    with stopping_on_sigint() as stop:
        for gripper in DEMO_GRIPPERS:
            if stop.requested:
                break
            label = f"{gripper}: preparing parts"
            with _Progress(not _quiet(args), len(files), label) as bar:
                plans.append(
                    plan_family(
                        files,
                        gripper,
                        args.kit,
                        settings,
                        executor=args.executor,
                        progress=bar.advance,
                        solver_progress=bar.solver,
                        stop=stop,
                        setup=setup,
                        setup_front=True,
                    )
                )
    written = write_outputs(
        plans,
        out,
        renders=not args.no_render,
        report_title="fingerplan demo: the paper's workpiece spectrum",
        pdf=args.pdf,
    )
    _print_plan_summary(plans)
    sheets = "".join(f", {written[k]}" for k in ("assembly", "assembly_pdf") if written.get(k))
    print(
        f"wrote {written['report']}{sheets}, {len(written['plans'])} plans, "
        f"{len(written['scenes'])} scenes, {len(written['images'])} images "
        f"and {len(files)} part files to {out}"
    )
    return EXIT_PARTIAL if any(p.interrupted for p in plans) else EXIT_OK


# -- parser ---------------------------------------------------------------------------------


def _add_output_options(p) -> None:
    p.add_argument("--no-render", action="store_true", help="skip the 3-D renders")
    p.add_argument(
        "--pdf",
        action="store_true",
        help="also print the assembly sheets to assembly.pdf (needs Chromium)",
    )
    p.add_argument(
        "--setup", metavar="FILE", help="MTM setup times: a .toml file with a [setup] table"
    )


def _fill(name: str, p) -> None:
    """Add the options of subcommand ``name`` to its parser."""
    from fingerplan.model.catalog import DEFAULT_GRIPPER, DEFAULT_KIT

    if name == "catalog":
        p.add_argument("--json", action="store_true", help="print JSON")
        p.set_defaults(func=cmd_catalog)
    elif name == "configs":
        p.add_argument("--kit", default=DEFAULT_KIT, help="kit name or .toml path")
        p.add_argument("--gripper", default=DEFAULT_GRIPPER, help="gripper name or .toml path")
        p.add_argument("--json", action="store_true", help="print JSON")
        p.add_argument("--list", action="store_true", help="also list every valid sequence")
        p.set_defaults(func=cmd_configs)
    elif name == "grasps":
        p.add_argument("part", help="part file (STL, OBJ, PLY, ...)")
        top = _defaults().top_grasps
        p.add_argument("--top", type=int, default=top, help="show the N best grasps")
        p.add_argument("--gripper", default=DEFAULT_GRIPPER, help="gripper (its force and span)")
        p.add_argument("--kit", default=DEFAULT_KIT, help="kit (its pad and reach)")
        _add_part_options(p)
        p.add_argument("--json", action="store_true", help="print JSON")
        _add_pose_option(p, "the resting pose")
        _add_split_option(p)
        p.set_defaults(func=cmd_grasps)
    elif name == "plan":
        p.add_argument("parts", nargs="+", metavar="PART", help="part files")
        _add_plan_options(p)
        from fingerplan.model.settings import SIMULATE

        p.add_argument(
            "--simulate",
            default=_defaults().simulate,
            choices=list(SIMULATE),
            help="simulate the plan's grasps in MuJoCo (verify), and also cut the candidates "
            "that slip or drop at the gripper's force (reject)",
        )
        p.add_argument("--rank", action="store_true", help="rank every configuration for each part")
        _add_pose_option(p, "every part's resting pose")
        _add_split_option(p)
        p.add_argument("--json", metavar="FILE", help="write plan.json there ('-': stdout)")
        p.add_argument(
            "--out", metavar="DIR", help="write plan.json, report.html, assembly sheets, renders"
        )
        _add_output_options(p)
        p.add_argument(
            "--schedule",
            metavar="FILE.csv",
            help="a production schedule (columns part, lot): its changeovers and times",
        )
        p.add_argument(
            "--setup-front",
            action="store_true",
            help="also the front of utility against setup time (a quarter of --time-limit)",
        )
        p.add_argument(
            "--reorder",
            action="store_true",
            help="the schedule's lots may run in any order: find the least setup time",
        )
        p.set_defaults(func=cmd_plan)
    elif name == "whatif":
        p.add_argument("parts", nargs="+", metavar="PART", help="part files")
        _add_plan_options(p)
        p.add_argument(
            "--change",
            action="append",
            default=[],
            metavar="CHANGES",
            help="a kit variant: add:NEW=LIKE[,length=L][,count=N], remove:M, count:M=N|+N, "
            "length:M=L; join several with ';' (repeatable)",
        )
        p.add_argument(
            "--try",
            dest="try_",
            action="append",
            default=[],
            metavar="CHANGE",
            help="a single change to rank (repeatable; default: one more of each module)",
        )
        p.add_argument("--json", action="store_true", help="print JSON")
        p.set_defaults(func=cmd_whatif)
    elif name == "kit-design":
        _fill_kit_design(p)
    elif name == "check":
        p.add_argument("plan", help="a plan.json file")
        p.add_argument("--json", action="store_true", help="print JSON")
        p.set_defaults(func=cmd_check)
    elif name == "inserts":
        p.add_argument("plan", help="a plan.json file")
        p.add_argument("--out", required=True, metavar="DIR", help="where the STLs and plan go")
        p.add_argument("--json", action="store_true", help="print the inserts as JSON")
        p.set_defaults(func=cmd_inserts)
    elif name == "simulate":
        p.add_argument("plan", help="a plan.json file")
        p.add_argument("--parts", nargs="+", metavar="PART", help="only these parts")
        p.add_argument(
            "--cases",
            default="nominal,required,friction,placement",
            help="nominal, required, friction, placement (comma-separated)",
        )
        p.add_argument("--force", type=float, help="nominal gripping force, N (default: the max)")
        p.add_argument("--executor", default="local", help="where parts are simulated")
        p.add_argument("--out", metavar="FILE", help="write the plan there (default: in place)")
        p.add_argument("--figures", metavar="DIR", help="slip plots and frame strips there")
        p.set_defaults(func=cmd_simulate)
    elif name == "export":
        p.add_argument("plan", help="a plan.json file")
        p.add_argument("--config", required=True, help="configuration id (K1, ...)")
        p.add_argument("--format", required=True, choices=["mjcf", "urdf", "glb"])
        p.add_argument("--out", required=True, metavar="DIR", help="output folder")
        p.add_argument("--part", help="also a part the configuration grips, at its grasp")
        p.set_defaults(func=cmd_export)
    elif name == "demo":
        p.add_argument("--out", default="fingerplan-demo", metavar="DIR", help="output directory")
        p.add_argument("--kit", default=DEFAULT_KIT, help="kit name or .toml path")
        _add_solver_options(p, "seconds per optimiser run")
        p.add_argument("--executor", default="local", help="where parts are prepared")
        _add_output_options(p)
        _add_part_options(p)
        p.set_defaults(func=cmd_demo, json=None)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Build the argument parser.

    Parameters
    ----------
    command : str, optional
        Fill in only this subcommand's options (``""``: none, for the top-level help);
        default every subcommand's.
    """
    parser = _Parser(
        prog="fingerplan",
        description="Configure gripper fingers from a modular construction kit.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, text in COMMANDS.items():
        p = sub.add_parser(name, help=text)
        if command is None or command == name:
            _fill(name, p)
    return parser


def _command(argv) -> str:
    """Return the subcommand named in ``argv`` (its first word not an option), or ``""``."""
    for word in argv:
        if word in COMMANDS:
            return word
        if not word.startswith("-"):
            return ""
    return ""


def main(argv=None) -> int:
    """Run the command line; return the exit code.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command(argv))
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:
        return int(stop.code or 0)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    from fingerplan.model import FingerplanError

    try:
        return args.func(args)
    except FingerplanError as error:
        if args.debug:
            raise
        sys.stderr.write(f"fingerplan: error: {error}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("fingerplan: interrupted\n")
        return EXIT_PARTIAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
