"""Plan a part family: the fewest finger configurations that grip it with the best utility.

A thin front over :mod:`fingerplan.planner`: build the problem, prepare the parts on an
executor, reach the :class:`~fingerplan.planner.Cover` goal.
"""

from __future__ import annotations

from fingerplan.model import Settings
from fingerplan.pipeline import part_stage, part_stage_for
from fingerplan.planner import ENUMERATION_LIMIT, Cover, Problem, choose_model, plan, prepare
from fingerplan.results import Plan
from fingerplan.stop import StopRequest

__all__ = ["plan_family", "choose_model", "ENUMERATION_LIMIT", "part_stage", "part_stage_for"]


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
    stop: StopRequest | None = None,
    setup=None,
    setup_front: bool = False,
    split: bool = False,
    pose_index: int | None = None,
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
    stop : StopRequest, optional
        Once requested (the command line's Ctrl-C), the run finishes with what it has: the
        best plan found so far, marked ``interrupted``.
    setup : str, Path or SetupTable, optional
        MTM setup times to use instead of the kit's ``[setup]`` table (a TOML file with a
        ``[setup]`` table).
    setup_front : bool
        Also solve the front of total utility against setup time (a quarter of the time
        limit, at least 5 s; where the kit has a setup table).
    split : bool
        Plan each separate body of a file as its own part, named ``file#1``, ``file#2``, ...
        (by default a file of bodies further apart than 0.05 mm fails with that hint).
    pose_index : int, optional
        Rest every part in its stable pose of this number (0: the most stable); a part
        without one fails alone. ``settings.poses`` > 1 lets the cover choose instead.

    Returns
    -------
    Plan
        Every part is accounted for: gripped, ungrippable (with reasons) or failed.
    """
    problem = Problem.build(gripper, kit, settings, model, setup=setup)
    prepared = prepare(
        problem,
        parts,
        executor=executor,
        poses=poses,
        stop=stop,
        progress=progress,
        split=split,
        pose_index=pose_index,
    )
    goal = Cover(setup_front=setup_front)
    return plan(problem, prepared, goal, stop=stop, solver_progress=solver_progress)
