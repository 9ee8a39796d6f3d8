"""One part: its grasps, and every configuration that grips it, ranked by utility (paper 4.5).

Like the paper's Table 2, the result counts the kit's sequences, those the gripper permits
regardless of the part, and those that really grip it, with the time of each step; and it
says, per rule, why every other configuration failed. A thin front over
:mod:`fingerplan.planner` (the :class:`~fingerplan.planner.Rank` goal).
"""

from __future__ import annotations

from fingerplan.model import DEFAULT_GRIPPER, DEFAULT_KIT, Settings
from fingerplan.pipeline import PartGrasps, as_task, grasp_stage
from fingerplan.planner import Problem, Rank, plan, prepare
from fingerplan.ranking import PartPlan, RankedConfiguration

__all__ = ["RankedConfiguration", "PartPlan", "plan_part", "find_part_grasps", "PartGrasps"]


def find_part_grasps(part, gripper=DEFAULT_GRIPPER, kit=DEFAULT_KIT, settings=None, pose=None):
    """Load one part and find its ranked, holding grasps (no configurations).

    Returns
    -------
    PartGrasps
    """
    problem = Problem.build(gripper, kit, settings, model="enumerate")
    return grasp_stage(
        as_task(part, 0, pose),
        problem.gripper,
        problem.kit.tip.pad_size,
        problem.widths(),
        problem.settings,
    )


def plan_part(part, gripper, kit, settings: Settings | None = None, pose=None) -> PartPlan:
    """Rank every configuration that grips one part.

    Parameters
    ----------
    part : path, (name, bytes) or mesh
    gripper, kit : name, TOML path or record
    settings : Settings, optional
    pose : (4, 4) float, optional
        The part's resting pose (file -> resting frame); found if not given.

    Returns
    -------
    PartPlan
        With no ranked configuration, and the reasons, when nothing grips the part.
    """
    problem = Problem.build(gripper, kit, settings, model="enumerate")
    prepared = prepare(problem, [as_task(part, 0, pose)])
    return plan(problem, prepared, Rank())
