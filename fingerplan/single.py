"""One part: its grasps, and every configuration that grips it, ranked by utility (paper 4.5).

Like the paper's Table 2, the result counts the kit's sequences, those the gripper permits
regardless of the part, and those that really grip it, with the time of each step; and it
says, per rule, why every other configuration failed. A thin front over
:mod:`fingerplan.planner` (the :class:`~fingerplan.planner.Rank` goal).
"""

from __future__ import annotations

from fingerplan.model import DEFAULT_GRIPPER, DEFAULT_KIT, Settings
from fingerplan.pipeline import PartGrasps, as_task, grasp_stage, presented_tasks
from fingerplan.planner import Problem, Rank, plan, prepare
from fingerplan.ranking import PartPlan, RankedConfiguration

__all__ = ["RankedConfiguration", "PartPlan", "plan_part", "find_part_grasps", "PartGrasps"]


def _tasks(part, pose, pose_index, split, settings) -> list:
    return presented_tasks([as_task(part, 0, pose)], pose_index, split, settings)


def find_part_grasps(
    part,
    gripper=DEFAULT_GRIPPER,
    kit=DEFAULT_KIT,
    settings=None,
    pose=None,
    *,
    pose_index: int | None = None,
    split: bool = False,
    all_poses: bool = False,
):
    """Load one part and find its ranked, holding grasps (no configurations).

    Parameters
    ----------
    part : path, (name, bytes) or mesh
    gripper, kit : name, TOML path or record
    settings : Settings, optional
    pose : (4, 4) float, optional
        The part's resting pose (file -> resting frame); the most stable if not given.
    pose_index : int, optional
        Rest it in its stable pose of this number instead (0: the most stable).
    split : bool
        Find the grasps of each separate body of the file.
    all_poses : bool
        Also list every stable pose (``PartGrasps.stable_poses``).

    Returns
    -------
    PartGrasps, or with ``split`` a tuple of them (one per body, ``name#1``, ...)
    """
    problem = Problem.build(gripper, kit, settings, model="enumerate")
    found = tuple(
        grasp_stage(
            task,
            problem.gripper,
            problem.kit.tip.pad_size,
            problem.widths(),
            problem.settings,
            all_poses=all_poses,
        )
        for task in _tasks(part, pose, pose_index, split, problem.settings)
    )
    return found if split else found[0]


def plan_part(
    part,
    gripper,
    kit,
    settings: Settings | None = None,
    pose=None,
    *,
    pose_index: int | None = None,
    split: bool = False,
):
    """Rank every configuration that grips one part.

    Parameters
    ----------
    part : path, (name, bytes) or mesh
    gripper, kit : name, TOML path or record
    settings : Settings, optional
    pose : (4, 4) float, optional
        The part's resting pose (file -> resting frame); found if not given.
    pose_index : int, optional
        Rest it in its stable pose of this number instead (0: the most stable);
        ``settings.poses`` > 1 ranks the configurations over that many poses.
    split : bool
        Rank each separate body of the file.

    Returns
    -------
    PartPlan, or with ``split`` a tuple of them (one per body)
        With no ranked configuration, and the reasons, when nothing grips the part.
    """
    problem = Problem.build(gripper, kit, settings, model="enumerate")
    ranked = tuple(
        plan(problem, prepare(problem, [task]), Rank())
        for task in _tasks(part, pose, pose_index, split, problem.settings)
    )
    return ranked if split else ranked[0]
