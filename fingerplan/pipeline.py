"""The per-part stage: load, pose, grasps and their quality, then the cheap configuration checks.

Everything here works on one part and returns picklable records (arrays, shapely
geometries, frozen dataclasses), so it can run in worker processes or on a Dask cluster;
meshes travel as file bytes. The expensive collision sweeps are not run here: they are asked
for lazily, by the verifiers of :mod:`fingerplan.verify`, only for what the optimiser
proposes.
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from fingerplan.geometry.grasps import Grasp, clip_at, find_grasps, rank_grasps
from fingerplan.geometry.kinematics import Chains
from fingerplan.geometry.mesh import PartError, load_part, load_parts
from fingerplan.geometry.placement import PLACEMENT_RULES, GraspFrame, Placement, place_part
from fingerplan.geometry.pose import Pose, pick_pose, pose_from_matrix, stable_pose, stable_poses
from fingerplan.model import FingerplanError, Gripper, InputError, Settings
from fingerplan.model.constants import TOLERANCES
from fingerplan.model.utility import CRITERIA, ScoreRanges
from fingerplan.quality import GraspQuality, grasp_quality

__all__ = [
    "PartTask",
    "RankedGrasp",
    "PartGrasps",
    "GraspVariant",
    "Candidates",
    "grasp_stage",
    "candidate_stage",
    "part_stage",
    "part_stage_for",
    "place",
    "variant_frame",
    "width_range",
    "as_task",
    "as_tasks",
    "unique_names",
    "presented_tasks",
    "split_task",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False, slots=True)
class PartTask:
    """One part to plan, as it travels to a worker.

    Attributes
    ----------
    name : str
    data : bytes
        The file's contents.
    file_type : str
        ``"stl"``, ``"obj"``, ...
    source : str
        Where the bytes came from (for messages and the plan).
    pose : (4, 4) float or None
        A resting pose given by the user (file frame -> resting frame).
    error : str
        Why the part could not even be read (it then fails in its stage, and the family
        goes on without it).
    pose_index : int or None
        Which of the part's stable poses to rest it in (0: the most stable, the default).
    body : int or None
        For a file of several separate bodies: which one this part is (the order of
        :func:`~fingerplan.geometry.mesh.load_parts`); None loads the file as one part.
    source_name : str
        Set by :func:`split_task`: the name of the whole file's part (its stem), the bodies'
        own names being ``name#1``, ``name#2``, ... (a file of one body keeps its name and
        ``body`` None).
    """

    name: str
    data: bytes
    file_type: str
    source: str = ""
    pose: np.ndarray | None = None
    error: str = ""
    pose_index: int | None = None
    body: int | None = None
    source_name: str = ""


@dataclass(frozen=True, eq=False, slots=True)
class RankedGrasp:
    """A grasp that holds, with its quality, in the resting frame."""

    grasp: Grasp
    quality: GraspQuality
    score: float


@dataclass(frozen=True, eq=False, slots=True)
class PartGrasps:
    """Grasp synthesis of one part (kit-independent apart from the pad and width range).

    Attributes
    ----------
    name, source : str
    status : str
        ``"ok"``, ``"failed"`` (the file could not be used) or ``"no_grasp"``.
    reason_code, reason : str
        Why the part has no grasp, if it has none.
    warnings, repairs : tuple of str
    mass : float
        kg.
    center_of_mass : (3,) float
        File frame, mm.
    torque_scale : float
        Largest distance from the centre of mass to the mesh, mm.
    pose : Pose or None
    vertices, faces : arrays or None
        The part's mesh in the resting frame.
    grasps : tuple of RankedGrasp
        The grasps that hold, best first (spread over surfaces).
    counts : dict
        ``found``, ``hold`` and the drop reasons of the grasp search.
    seconds : dict
        Per step.
    body : int or None
        Which body of its file the part is (``PartTask.body``).
    pose_among : int
        How many stable poses the part was planned among: 0 for the default (the most
        stable) or a given matrix, 1 for a pose given by number, K for ``Settings.poses``.
    alternatives : tuple of PartGrasps
        The part in its other stable poses that have grasps (``Settings.poses`` > 1), each
        with its own pose, mesh and grasps, more stable first; see :meth:`presented`.
    stable_poses : tuple of Pose
        Every stable pose of the part, most stable first, when asked for
        (:func:`grasp_stage` with ``all_poses``); empty otherwise.
    file_sha256 : str
        sha256 of the bytes the part was read from (set by the planner; ``""`` unknown).
    """

    name: str
    source: str
    status: str
    reason_code: str = ""
    reason: str = ""
    warnings: tuple = ()
    repairs: tuple = ()
    mass: float = 0.0
    center_of_mass: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque_scale: float = 0.0
    pose: Pose | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    grasps: tuple = ()
    counts: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)
    body: int | None = None
    pose_among: int = 0
    alternatives: tuple = ()
    stable_poses: tuple = ()
    file_sha256: str = ""

    @property
    def presentations(self) -> tuple:
        """The part in each pose it may be planned in: itself, then its alternatives."""
        return (self, *self.alternatives)

    def presented(self, pose: int) -> PartGrasps:
        """Return the part in presentation ``pose`` (0: itself; see :attr:`presentations`)."""
        return self if pose == 0 else self.alternatives[pose - 1]

    @property
    def center_of_mass_rest(self) -> np.ndarray:
        """Centre of mass in the resting frame, mm."""
        assert self.pose is not None, "a failed part has no pose"
        return self.pose.to_rest(self.center_of_mass[None])[0]

    @property
    def height(self) -> float:
        """Height of the resting part, mm."""
        assert self.vertices is not None, "a failed part has no mesh"
        return float(self.vertices[:, 2].max())


def as_task(item, index: int = 0, pose=None):
    """Turn a part given as a path, ``(name, bytes[, type])`` or a trimesh mesh into a task.

    Raises
    ------
    InputError
        If the item is none of these, or a path cannot be read.
    """
    from pathlib import Path

    if isinstance(item, PartTask):
        return item
    if isinstance(item, (str, Path)):
        path = Path(item)
        try:
            data = path.read_bytes()
        except OSError as error:
            reason = f"cannot read the part file: {error.strerror}"
            return PartTask(path.stem, b"", "stl", str(path), pose, error=reason)
        kind = path.suffix.lstrip(".").lower() or "stl"
        return PartTask(path.stem, data, kind, str(path), pose)
    if isinstance(item, tuple) and len(item) in (2, 3) and isinstance(item[1], (bytes, bytearray)):
        name, data = item[0], bytes(item[1])
        kind = item[2] if len(item) == 3 else "stl"
        return PartTask(str(name), data, kind, f"<{name}>", pose)
    if hasattr(item, "export") and hasattr(item, "faces"):
        name = getattr(item, "metadata", {}).get("name") or f"part-{index + 1}"
        # OBJ with full precision: STL would round the mesh to float32 on the way.
        data = item.export(file_type="obj", digits=15, include_normals=False).encode()
        return PartTask(name, data, "obj", f"<{name}>", pose)
    raise InputError(
        "a part must be a file path, a (name, bytes) pair or a mesh", f"part {index + 1}"
    )


def width_range(chains: Chains, gripper: Gripper) -> tuple[float, float]:
    """Return the smallest and largest grasp width any of the chains reaches, mm."""
    if len(chains) == 0:
        return 0.0, 0.0
    dx = chains.pad_center[:, 0]
    return 2 * (gripper.jaw_closed_x + float(dx.min())), 2 * (gripper.jaw_open_x + float(dx.max()))


def _failed(task: PartTask, code: str, reason: str, **extra) -> PartGrasps:
    return PartGrasps(task.name, task.source, "failed", code, reason, body=task.body, **extra)


def grasp_stage(
    task: PartTask,
    gripper: Gripper,
    pad_size,
    widths: tuple[float, float],
    settings: Settings,
    *,
    contact: str = "auto",
    all_poses: bool = False,
) -> PartGrasps:
    """Load a part, find its resting pose, its grasps and their quality, and rank them.

    Parameters
    ----------
    task : PartTask
    gripper : Gripper
        Its maximum gripping force decides which grasps hold.
    pad_size : (2,) float
        The fingertip's pad, mm.
    widths : (float, float)
        Grasp widths the kit can reach with this gripper, mm.
    settings : Settings
    contact : {"auto", "always", "never"}
        When the depth-map contact search runs (:func:`find_grasps`); with ``"auto"`` it
        runs again, with ``"always"``, when none of the fast path's grasps holds.
    all_poses : bool
        Also list every stable pose of the part (``PartGrasps.stable_poses``); grasps are
        still found only in the pose(s) planned.

    Returns
    -------
    PartGrasps
        Never raises for a bad part: a failure is a status and a reason. The part rests
        in its most stable pose, in ``task.pose`` or pose number ``task.pose_index``; with
        ``settings.poses`` > 1 the grasps of its other poses are its ``alternatives``.
    """
    t0 = time.perf_counter()
    if task.error:
        return _failed(task, "unreadable", task.error)
    try:
        part = _load_task(task, settings)
    except PartError as error:
        return _failed(task, error.reason, error.message)
    except FingerplanError as error:
        return _failed(task, "unreadable", error.message)
    loaded = time.perf_counter() - t0
    t1 = time.perf_counter()
    among = 0
    try:
        if task.pose is not None:
            poses: tuple = (pose_from_matrix(part, task.pose),)
        elif task.pose_index is not None:
            poses, among = (pick_pose(part, task.pose_index),), 1
        elif settings.poses > 1:
            poses = stable_poses(part, limit=settings.poses)
            among = len(poses)
        else:
            poses = (stable_pose(part),)
    except PartError as error:
        return _failed(task, error.reason, error.message, warnings=part.warnings)
    listed: tuple = ()
    if all_poses:
        try:
            listed = stable_poses(part)
        except PartError:
            listed = ()  # a given matrix on a part without a stable pose
    posing = time.perf_counter() - t1
    surfaces = None
    presented = []
    for pose in poses:
        stage, surfaces = _in_pose(
            task, part, pose, gripper, pad_size, widths, settings, contact, surfaces
        )
        presented.append(replace(stage, pose_among=among, stable_poses=listed))
    found = [stage for stage in presented if stage.status == "ok"]
    first = found[0] if found else presented[0]
    seconds = {"load": loaded, "pose": posing}
    for stage in presented:
        for key, value in stage.seconds.items():
            seconds[key] = seconds.get(key, 0.0) + value
    if found:
        seconds["total"] = time.perf_counter() - t0
        return replace(first, seconds=seconds, alternatives=tuple(found[1:]))
    if len(presented) > 1:
        tried = len(presented)
        reason = f"{first.reason} (its {tried} most stable poses give no grasp that holds)"
        return replace(first, reason=reason, seconds=seconds)
    return replace(first, seconds=seconds)


@functools.lru_cache(maxsize=1)
def _bodies(data: bytes, loading: tuple) -> tuple:
    """Load the separate bodies of a file, cached for its bodies' tasks (one file at a time).

    A file split into bodies is loaded to count them and again for each body's task; the
    tasks of one file run one after another on the local executor and in one worker's
    chunk, so the last file's bodies are kept rather than loaded again for each (the parts
    are never modified after loading).
    """
    return load_parts(data, **dict(loading))


def _loading(task: PartTask, settings: Settings) -> dict[str, Any]:
    return dict(
        name=task.name,
        units=settings.units,
        density=settings.density,
        file_type=task.file_type,
        max_faces=settings.max_faces,
        max_load_faces=settings.max_load_faces,
    )


def _load_task(task: PartTask, settings: Settings):
    """Load a task's part: the whole file, or one of its bodies."""
    loading = _loading(task, settings)
    if task.body is None and not task.source_name:
        return load_part(task.data, **loading)
    loading["name"] = task.source_name or task.name
    bodies = _bodies(task.data, tuple(sorted(loading.items())))
    body = 0 if task.body is None else task.body  # None: a split file of one body
    if not 0 <= body < len(bodies):
        raise PartError(
            "bad_setting", f"there is no body {body}: the file holds {len(bodies)}, from 0"
        )
    return bodies[body]


def as_tasks(parts, poses=None) -> list:
    """Turn a family's parts into tasks (:func:`as_task`), each with a name of its own.

    Parameters
    ----------
    parts : sequence
        Paths, ``(name, bytes[, type])`` or meshes.
    poses : sequence of (4, 4) float or None, optional
        Per part.

    Returns
    -------
    list of PartTask
        Named as :func:`unique_names` names them.
    """
    poses = list(poses) if poses is not None else [None] * len(parts)
    return unique_names([as_task(item, i, poses[i]) for i, item in enumerate(parts)])


def unique_names(tasks: list) -> list:
    """Return the tasks with unique names, so that plan.json can refer to each by its name.

    Parts of the same name from files in different folders are named by their path from
    the folders' common parent (``a/gear`` and ``b/gear``); any name still taken after that
    (the same file twice, parts given in memory) gets `` (2)``, `` (3)``, ... in order.
    """
    import os
    from pathlib import PurePath

    groups: dict = {}
    for k, task in enumerate(tasks):
        groups.setdefault(task.name, []).append(k)
    names = [task.name for task in tasks]
    for group in groups.values():
        sources = [tasks[k].source for k in group]
        if len(group) < 2 or any(not s or s.startswith("<") for s in sources):
            continue
        paths = [PurePath(os.path.abspath(s)) for s in sources]
        if len(set(paths)) < 2:
            continue
        common = PurePath(os.path.commonpath([str(p.parent) for p in paths]))
        for k, path in zip(group, paths, strict=True):
            names[k] = path.with_suffix("").relative_to(common).as_posix()
    used: set = set()
    for k, name in enumerate(names):
        count, unique = 1, name
        while unique in used:
            count += 1
            unique = f"{name} ({count})"
        used.add(unique)
        names[k] = unique
    return [t if t.name == n else replace(t, name=n) for t, n in zip(tasks, names, strict=True)]


def presented_tasks(tasks: list, pose_index: int | None, split: bool, settings: Settings) -> list:
    """Return the tasks as a run presents them.

    Each in stable pose ``pose_index`` where no pose is given (None: as they are), and with
    ``split`` each body of a file its own task.
    """
    if pose_index is not None:
        tasks = [
            replace(t, pose_index=pose_index) if t.pose is None and t.pose_index is None else t
            for t in tasks
        ]
    if split:
        tasks = [one for t in tasks for one in split_task(t, settings)]
    return tasks


def split_task(task: PartTask, settings: Settings) -> list:
    """Return one task per separate body of a task's file (``--split``), named ``name#k``.

    A file of one body stays one task, with its plain name; a file that cannot be loaded
    as bodies stays one task and fails in its stage with the loader's reason.
    """
    if task.error or task.body is not None:
        return [task]
    loading = _loading(task, settings)
    try:
        bodies = _bodies(task.data, tuple(sorted(loading.items())))
    except FingerplanError:
        return [replace(task, body=0, source_name=task.name)]
    if len(bodies) == 1:
        return [replace(task, source_name=task.name)]  # loaded once, from the cache
    return [
        replace(task, name=f"{task.name}#{k + 1}", body=k, source_name=task.name)
        for k in range(len(bodies))
    ]


def _in_pose(task, part, pose, gripper, pad_size, widths, settings, contact, surfaces):
    """Find, check and rank a loaded part's grasps in one resting pose.

    Returns
    -------
    (PartGrasps, Surfaces)
        The part's surfaces, to be reused in its other poses.
    """
    seconds: dict = {}
    vertices = pose.to_rest(part.mesh.vertices)
    faces = np.asarray(part.mesh.faces)
    base: dict[str, Any] = dict(
        warnings=tuple(part.warnings) + tuple(pose.warnings),
        repairs=tuple(part.repairs),
        mass=float(part.mass),
        center_of_mass=np.array(part.center_of_mass),
        torque_scale=float(part.max_radius),
        pose=pose,
        vertices=vertices,
        faces=faces,
        body=task.body,
    )
    t2 = time.perf_counter()
    options: dict[str, Any] = dict(
        min_width=max(0.0, widths[0]),
        max_width=widths[1],
        min_pad_bottom=settings.table_clearance,
        contact_tolerance=settings.contact_tolerance,
        grip=settings.grip,
        clearance=settings.part_clearance,
    )
    search = find_grasps(part, pose, pad_size, surfaces=surfaces, contact=contact, **options)
    seconds["grasps"] = time.perf_counter() - t2
    com_rest = pose.to_rest(part.center_of_mass[None])[0]

    def holding(grasps):
        t = time.perf_counter()
        out = []
        for grasp in grasps:
            quality = grasp_quality(grasp, com_rest, part.max_radius, part.mass, gripper, settings)
            if quality.holds:
                out.append((grasp, quality))
        seconds["quality"] = seconds.get("quality", 0.0) + time.perf_counter() - t
        return out

    held = holding(search.grasps)
    if not held and contact == "auto" and not search.settings["depth_search"]:
        # the fast path's grasps all fail: let the pads find what they touch anywhere
        t3 = time.perf_counter()
        search = find_grasps(
            part, pose, pad_size, surfaces=search.surfaces, contact="always", **options
        )
        seconds["grasps"] += time.perf_counter() - t3
        held = holding([g for g in search.grasps if g.method == "depth"])
    counts = {"found": len(search.grasps), "hold": len(held), **search.dropped}
    if not held:
        if search.grasps:
            reason = (
                f"none of its {len(search.grasps)} grasps holds the part with at most "
                f"{gripper.force_max:g} N (safety factor {settings.safety:g})"
            )
            code = "does_not_hold"
        else:
            reason, code = search.why(), "no_grasp"
            size = search.size_reason()
            if size is not None:
                code, reason = size[0], f"{size[1]} ({reason})"
            if widths[1] > 0 and np.min(part.extents) > widths[1]:
                reason = f"the part is wider than the fingers open ({widths[1]:.0f} mm): " + reason
                code = "too_wide"
        stage = PartGrasps(
            task.name, task.source, "no_grasp", code, reason, counts=counts, seconds=seconds, **base
        )
        return stage, search.surfaces
    ranking = rank_grasps(
        [g for g, _ in held], [q.epsilon_lower for _, q in held], top=settings.top_grasps
    )
    ranked = tuple(
        RankedGrasp(held[i][0], held[i][1], float(s))
        for i, s in zip(ranking.order, ranking.scores, strict=True)
    )
    stage = PartGrasps(
        task.name, task.source, "ok", grasps=ranked, counts=counts, seconds=seconds, **base
    )
    return stage, search.surfaces


@dataclass(frozen=True, eq=False, slots=True)
class GraspVariant:
    """A ranked grasp with its pad at a given height: slid up so the fingertip clears the table.

    Attributes
    ----------
    index : int
        The ranked grasp it comes from.
    slide : float
        How far the pad moved up from the grasp's own pad centre, mm.
    grasp : Grasp
        The grasp as the pad then touches it.
    quality : GraspQuality
    pose : int
        The presentation of the part it is a grasp of (:meth:`PartGrasps.presented`; 0 but
        for a part planned among several poses).
    """

    index: int
    slide: float
    grasp: Grasp
    quality: GraspQuality
    pose: int = 0


@dataclass(frozen=True, eq=False, slots=True)
class Candidates:
    """(grasp variant, configuration) pairs of one part that pass the cheap rules.

    Attributes
    ----------
    variants : tuple of GraspVariant
    variant, config : (n,) int
        Index into ``variants`` and into the valid chains.
    jaw_x, pre_jaw_x, table_z, travel, length_deviation : (n,) float
        From :class:`~fingerplan.geometry.placement.Placement` of the variant.
    part_shift : (n, 3) float
    scores : (n, len(CRITERIA)) int
        Utility levels in criteria order, flexibility as for a one-part family, grasp
        quality from the variant's epsilon and required force.
    refused : dict
        ``{rule: pairs refused}`` over every grasp and configuration.
    config_reason : (N,) int8
        Per configuration, the furthest rule it reached over all grasps (0: some grasp
        passes the cheap rules).
    seconds : float
    """

    variants: tuple
    variant: np.ndarray
    config: np.ndarray
    jaw_x: np.ndarray
    pre_jaw_x: np.ndarray
    table_z: np.ndarray
    travel: np.ndarray
    length_deviation: np.ndarray
    part_shift: np.ndarray
    scores: np.ndarray
    refused: dict
    config_reason: np.ndarray
    seconds: float = 0.0

    def __len__(self) -> int:
        return len(self.variant)


def variant_frame(grasps: PartGrasps, variant: GraspVariant) -> GraspFrame:
    """Build the grasp frame of a grasp variant of a part (in the variant's pose)."""
    grasps = grasps.presented(variant.pose)
    g = variant.grasp
    return GraspFrame.build(
        grasps.vertices,
        grasps.faces,
        g.points,
        g.axis,
        g.width,
        grasps.center_of_mass_rest,
        grasps.mass,
        g.inside,
    )


def slid_grasp(grasp: Grasp, slide: float) -> Grasp | None:
    """Return the grasp with its pad ``slide`` mm higher on the part (None: no contact left)."""
    if slide <= TOLERANCES.slide_zero:
        return grasp
    return clip_at(grasp, np.asarray(grasp.pad_center) + np.array([0.0, slide]))


def place(chains, frame, gripper, settings, collide=False, slide_ok=None) -> Placement:
    """Place a grasp frame against chains with the run's margins.

    ``collide``: also sweep the motion through FCL; ``slide_ok``: which pad slides the
    grasp allows, as :func:`~fingerplan.geometry.placement.place_part` takes it.
    """
    return place_part(
        chains,
        frame,
        gripper,
        pre_grasp_margin=settings.pre_grasp_margin,
        table_clearance=settings.table_clearance,
        housing_clearance=settings.housing_clearance,
        contact_tolerance=settings.contact_tolerance,
        part_clearance=settings.part_clearance,
        safety=settings.safety,
        slide_ok=slide_ok,
        collide=collide,
    )


_TABLE = PLACEMENT_RULES.index("table") + 1
_SLIDE_TOL = TOLERANCES.slide


def candidate_stage(
    grasps: PartGrasps, chains: Chains, gripper: Gripper, ranges: ScoreRanges, settings: Settings
) -> Candidates:
    """Apply the cheap object-dependent rules to every grasp of a part and every chain.

    A part planned among several poses has the grasps of each (:attr:`PartGrasps.presentations`):
    its variants say which pose they are in, so the cover, choosing one candidate per part,
    chooses the pose with it.

    A configuration whose fingertip reaches further than the grasp's pad allows makes the
    part slide up the pad until the fingertip clears the table (the object-dependent
    checks, README "How it plans" step 6): the grasp is clipped at the higher pad position
    (a *variant*), its quality checked again, and the configuration placed against it.

    Parameters
    ----------
    grasps : PartGrasps
        With status ``"ok"``.
    chains : Chains
        Configurations valid for the gripper.
    gripper : Gripper
    ranges : ScoreRanges
        Ranges of the utility criteria.
    settings : Settings

    Returns
    -------
    Candidates
    """
    start = time.perf_counter()
    variants = []
    parts = []
    refused = {rule: 0 for rule in PLACEMENT_RULES}
    furthest = np.zeros(len(chains), dtype=np.int8)
    reached = np.zeros(len(chains), dtype=bool)
    for k, view in enumerate(grasps.presentations):
        com = view.center_of_mass_rest
        for g, ranked in enumerate(view.grasps):
            first = GraspFrame.build(
                view.vertices,
                view.faces,
                ranked.grasp.points,
                ranked.grasp.axis,
                ranked.grasp.width,
                com,
                grasps.mass,
                ranked.grasp.inside,
            )
            placed = place(chains, first, gripper, settings)
            reason = placed.reason.copy()
            slides = np.where(reason == 0, np.round(placed.slide, 6), -1.0)
            for slide in np.unique(slides[slides >= 0]):
                rows = np.flatnonzero(slides == slide)
                if slide <= _SLIDE_TOL:
                    variant = GraspVariant(g, 0.0, ranked.grasp, ranked.quality, k)
                    here = placed
                    local = rows
                else:
                    moved = slid_grasp(ranked.grasp, float(slide))
                    quality = None
                    if moved is not None:
                        quality = grasp_quality(
                            moved, com, grasps.torque_scale, grasps.mass, gripper, settings
                        )
                    if moved is None or quality is None or not quality.holds:
                        reason[rows] = _TABLE
                        continue
                    variant = GraspVariant(g, float(slide), moved, quality, k)
                    here = place(
                        chains.subset(rows), variant_frame(grasps, variant), gripper, settings
                    )
                    reason[rows] = here.reason
                    local = np.arange(len(rows))
                keep = here.reason[local] == 0
                if not keep.any():
                    continue
                variants.append(variant)
                index = len(variants) - 1
                sel = local[keep]
                parts.append(
                    dict(
                        variant=np.full(sel.size, index),
                        config=rows[keep],
                        jaw_x=here.jaw_x[sel],
                        pre_jaw_x=here.pre_jaw_x[sel],
                        table_z=here.table_z[sel],
                        travel=here.travel[sel],
                        length_deviation=here.length_deviation[sel],
                        part_shift=here.part_shift[sel],
                    )
                )
            for j, rule in enumerate(PLACEMENT_RULES):
                refused[rule] += int((reason == j + 1).sum())
            reached |= reason == 0
            furthest = np.maximum(furthest, reason.astype(np.int8))
    furthest[reached] = 0
    keys = ("variant", "config", "jaw_x", "pre_jaw_x", "table_z", "travel", "length_deviation")
    arrays = {k: np.concatenate([p[k] for p in parts]) if parts else np.zeros(0) for k in keys}
    shift = np.concatenate([p["part_shift"] for p in parts]) if parts else np.zeros((0, 3))
    config = arrays["config"].astype(np.int64)
    of_row = arrays["variant"].astype(np.int64)
    epsilon = np.array([v.quality.epsilon_lower for v in variants], dtype=float)
    force = np.array([v.quality.required_force for v in variants], dtype=float)
    scores = ranges.scores(
        arrays["length_deviation"],
        1.0,
        chains.module_count[config],
        arrays["travel"],
        chains.pad_center[config, 1],
        epsilon[of_row],
        force[of_row],
    ).reshape(-1, len(CRITERIA))
    return Candidates(
        variants=tuple(variants),
        variant=of_row,
        config=config,
        jaw_x=arrays["jaw_x"],
        pre_jaw_x=arrays["pre_jaw_x"],
        table_z=arrays["table_z"],
        travel=arrays["travel"],
        length_deviation=arrays["length_deviation"],
        part_shift=shift,
        scores=scores,
        refused=refused,
        config_reason=furthest,
        seconds=time.perf_counter() - start,
    )


def part_stage(task, gripper, pad_size, widths, chains, ranges, settings):
    """Run the whole per-part stage; a module-level function, so it pickles for workers.

    Returns
    -------
    (PartGrasps, Candidates or None)
        No candidates for a part without grasps.
    """
    grasps = grasp_stage(task, gripper, pad_size, widths, settings)
    if grasps.status != "ok":
        return grasps, None
    return grasps, candidate_stage(grasps, chains, gripper, ranges, settings)


def part_stage_for(gripper, kit, chains, settings):
    """Return :func:`part_stage` bound to a gripper, kit and its valid chains, for workers."""
    return functools.partial(
        part_stage,
        gripper=gripper,
        pad_size=kit.tip.pad_size,
        widths=width_range(chains, gripper),
        chains=chains,
        ranges=ScoreRanges.of(gripper, kit, settings.mu),
        settings=settings,
    )
