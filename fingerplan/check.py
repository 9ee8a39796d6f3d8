"""Check a plan without the optimiser: from plan.json's own numbers, and the part files.

What is checked:

* every part is accounted for (gripped with a configuration that lists it, or not gripped
  with a reason), and the objective's counts match;
* every configuration respects the kit: base first, tip last, module counts within the kit's
  per-finger counts, the left finger the mirror of the right;
* per gripped part: the jaw lies in the stroke; the module boxes are what the kit's
  kinematics give at that jaw position; the pads sit on the grasp points that
  ``part_to_gripper`` carries into the gripper frame, facing each other along x (a part
  gripped by inserts only: :func:`fingerplan.insert_grasps.check_insert_grasp`); the grasp
  normals point along the jaw axis; nothing passes the table; and, when the part file can
  be read, the part rests on the table, stays clear of the housing and no module box enters
  it at the grasp or along the motion (sampled with trimesh, independently of FCL): faces
  flush with the pad plane may touch it within the contact tolerance, every other face
  keeps the part clearance;
* every status and reason code is one of the table in :mod:`fingerplan.codes`;
* the holding model (``holding_model``, when the plan states one): the friction and
  torsion it names are the settings' and the contacts', its force floor the gripper's
  minimum, and every gripped part's gripping force is its required force or that floor,
  within the gripper's maximum; a pad grasp's required force is solved again from its
  contacts in plan.json (the same conic program, Clarabel) where the plan states this
  version's model;
* when the plan has fingertip inserts, each insert's STL (beside the plan.json) is a
  watertight solid of its stated volume inside the kit's blank that keeps its fastening
  holes and wall, and every part it serves stays out of it at the grasp, while the jaws
  close and during the descent (sampled, independently of FCL), its contacts on both.

Optional results (a simulation verdict per part, inserts per configuration, stock and cost
per plan) are checked by the functions registered for their plan.json key in
:data:`PART_CHECKS`, :data:`CONFIGURATION_CHECKS` and :data:`PLAN_CHECKS`; each runs only
where its key is present, so plans written before the result existed still check.
"""

from __future__ import annotations

import functools
import json
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fingerplan.codes import PartStatus, PlanStatus, check_reasons, known
from fingerplan.model import CatalogError, Configuration, FingerplanError, load_gripper, load_kit
from fingerplan.model.constants import TOLERANCES
from fingerplan.quality import HOLDING_MODEL_TEXT

__all__ = ["check_plan", "CheckContext", "PART_CHECKS", "CONFIGURATION_CHECKS", "PLAN_CHECKS"]

TOL = TOLERANCES.check_position
"""Tolerance on positions, mm (plan.json rounds to 1e-6)."""

ANGLE_TOL_DEG = TOLERANCES.check_angle_deg
"""Tolerance on the grasp normals' alignment with the jaw axis (the grasp search uses 2)."""

HERTZ_TORSION_FACTOR = 3 * np.pi / 16
"""Torsional friction of a Hertzian pressure disc of radius a: (3 pi / 16) mu a."""


@dataclass(frozen=True, eq=False, slots=True)
class CheckContext:
    """What a registered check may use besides its own JSON entry.

    Attributes
    ----------
    plan : dict
        The whole plan.json.
    kit, gripper
        Loaded from the plan's files or names.
    meshes : dict or None
        Part meshes given to :func:`check_plan`.
    directory : Path or None
        Where the plan.json lies (files it names, such as insert STLs, are beside it).
    """

    plan: dict
    kit: Any
    gripper: Any
    meshes: dict | None
    directory: Path | None = None


Check = Callable[[dict, CheckContext], list]
"""``check(entry, context) -> problems``; the entry holds the registered key."""

PART_CHECKS: dict[str, Check] = {}
"""plan.json key of an optional per-part result -> its check (run when the key is there)."""

CONFIGURATION_CHECKS: dict[str, Check] = {}
"""plan.json key of an optional per-configuration result -> its check."""


def _check_inserts(data: dict, context: CheckContext) -> list:
    """Check the plan's fingertip inserts (:func:`fingerplan.inserts.check_inserts`)."""
    from fingerplan.inserts import check_inserts

    return check_inserts(data, meshes=context.meshes, directory=context.directory)


PLAN_CHECKS: dict[str, Check] = {"inserts": _check_inserts}
"""plan.json key of an optional per-plan result -> its check (given the whole plan)."""


def _check_simulation(part: dict, context: CheckContext) -> list:
    """Check a part's recorded simulation (``fingerplan simulate``) from its own numbers."""
    from fingerplan.physics.check import simulation_problems

    return simulation_problems(part, context.plan)


PART_CHECKS["simulation"] = _check_simulation


def _check_file_sha256(part: dict, context: CheckContext) -> list:
    """Check a part's ``file_sha256``: a sha256 (or null), and its file's when it is there."""
    import hashlib
    import re

    digest = part.get("file_sha256")
    if digest is None:
        return []
    if not isinstance(digest, str) or not re.fullmatch(r"[0-9a-f]{64}", digest):
        return [f"file_sha256 is not a sha256: {digest!r}"]
    path = Path(part.get("file") or "")
    if context.meshes is not None or not path.is_file():
        return []
    if hashlib.sha256(path.read_bytes()).hexdigest() != digest:
        return [f"the part file {path} changed since planning (sha256 differs)"]
    return []


PART_CHECKS["file_sha256"] = _check_file_sha256


def _check_simulated(plan: dict, context: CheckContext) -> list:
    """Check what ``settings.simulate`` promises.

    A simulation per gripped part, and with ``reject`` only grasps that held at the
    gripper's force (a run stopped early may not have simulated).
    """
    from fingerplan.model.settings import SIMULATE

    mode = plan.get("settings", {}).get("simulate", "off")
    if mode not in SIMULATE:
        return [f"settings: unknown simulate {mode!r}"]
    if mode == "off" or plan.get("interrupted"):
        return []
    problems = []
    for part in plan.get("parts", []):
        if part.get("status") != PartStatus.GRIPPED:
            continue
        sim = part.get("simulation")
        if not isinstance(sim, dict):
            problems.append(f"part {part.get('name')}: simulate is {mode}, yet not simulated")
        elif mode == "reject" and sim.get("verdict") != "holds":
            problems.append(
                f"part {part.get('name')}: simulate is reject, yet its grasp {sim.get('verdict')} "
                "in simulation"
            )
    return problems


PLAN_CHECKS["settings"] = _check_simulated


def _registered(registry: dict, entry: dict, context: CheckContext, where: str) -> list:
    problems = []
    for key, check in registry.items():
        if key in entry:
            problems += [f"{where}: {p}" for p in check(entry, context)]
    return problems


def _load(plan):
    if isinstance(plan, (str, Path)):
        return json.loads(Path(plan).read_text())
    if hasattr(plan, "to_dict"):
        return plan.to_dict()
    return plan


def _record(data: dict, key: str, load):
    """Load the plan's kit or gripper (``key``) from its file, or else by its name."""
    entry = data.get(key, {})
    for source in (entry.get("file"), entry.get("name")):
        if source:
            try:
                return load(source)
            except CatalogError:
                continue
    raise CatalogError(f"the plan's {key} can be found neither at its file nor by name", key)


def check_plan(plan, meshes=None, sample: int = 6, directory=None) -> list:
    """Verify a plan; return the problems found (an empty list means it is sound).

    Parameters
    ----------
    plan : dict, Plan, or path of a plan.json
    meshes : dict, optional
        ``{part name: trimesh.Trimesh}`` in the file's coordinates (mm); by default each
        part's file is read (parts whose file cannot be read get no mesh checks).
    sample : int
        Sample points per box edge for the collision re-check.
    directory : path, optional
        Where the files the plan names lie (insert STLs); by default beside the plan.json.

    Returns
    -------
    list of str
    """
    data = _load(plan)
    problems = []
    for key in ("kit", "gripper", "parts", "configurations", "objective", "settings"):
        if key not in data:
            return [f"plan has no '{key}'"]
    try:
        kit, gripper = _record(data, "kit", load_kit), _record(data, "gripper", load_gripper)
    except FingerplanError as error:
        return [str(error)]
    settings = data["settings"]
    if directory is None and isinstance(plan, (str, Path)):
        directory = Path(plan).parent
    directory = None if directory is None else Path(directory)
    context = CheckContext(data, kit, gripper, meshes, directory)
    if not known(PlanStatus, data.get("status")):
        problems.append(f"unknown plan status {data.get('status')!r}")
    configs = {c["id"]: c for c in data["configurations"]}
    broken = _check_configurations(kit, configs)
    problems += broken
    for c in data["configurations"]:
        problems += _registered(CONFIGURATION_CHECKS, c, context, f"configuration {c['id']}")
    names = [p["name"] for p in data["parts"]]
    served: Counter = Counter()
    for c in configs.values():
        for name in c["parts"]:
            served[name] += 1
    gripped = 0
    for part in data["parts"]:
        where = f"part {part['name']}"
        status = part.get("status")
        problems += check_reasons(part.get("reasons", {}), where)
        problems += _registered(PART_CHECKS, part, context, where)
        if status == PartStatus.GRIPPED:
            gripped += 1
            cid = part.get("configuration")
            if cid not in configs:
                problems.append(f"{where}: configuration {cid!r} is not in the plan")
                continue
            if part["name"] not in configs[cid]["parts"] or served[part["name"]] != 1:
                problems.append(f"{where}: configuration {cid} does not list it exactly once")
            if any(b.startswith(f"configuration {cid}:") for b in broken):
                continue
            problems += _check_part(
                part, configs[cid], kit, gripper, settings, meshes, sample, data
            )
            problems += _check_utility(part, configs[cid], len(names), gripper, settings)
        elif status in (PartStatus.UNGRIPPABLE, PartStatus.FAILED):
            if not part.get("reason"):
                problems.append(f"{where}: {status} without a reason")
            if served[part["name"]]:
                problems.append(f"{where}: {status}, yet a configuration lists it")
        else:
            problems.append(f"{where}: unknown status {status!r}")
    unknown = set(served) - set(names)
    if unknown:
        problems.append(f"configurations list unknown parts {sorted(unknown)}")
    problems += _registered(PLAN_CHECKS, data, context, "plan")
    objective = data["objective"]
    if objective.get("gripped") != gripped:
        problems.append(f"objective says {objective.get('gripped')} gripped, parts say {gripped}")
    if objective.get("configurations") != len(configs):
        problems.append("objective's number of configurations does not match")
    return problems


def _check_configurations(kit, configs) -> list:
    problems = []
    base, tip = kit.base.name, kit.tip.name
    for cid, c in configs.items():
        right, left = c["right"], c["left"]
        if not right or right[0] != base or right[-1] != tip:
            problems.append(f"configuration {cid}: must run from {base} to {tip}, got {right}")
            continue
        try:
            config = Configuration(kit, tuple(right[1:-1]))
        except FingerplanError as error:
            problems.append(f"configuration {cid}: {error.message}")
            continue
        if list(config.left_modules) != left:
            problems.append(f"configuration {cid}: the left finger is not the right one mirrored")
    return problems


def _rigid(matrix) -> bool:
    m = np.asarray(matrix, float)
    r = m[:3, :3]
    return (
        m.shape == (4, 4)
        and np.allclose(r @ r.T, np.eye(3), atol=TOLERANCES.check_rigid)
        and np.isclose(np.linalg.det(r), 1.0, atol=TOLERANCES.check_rigid)
        and np.allclose(m[3], [0, 0, 0, 1])
    )


def _check_part(part, config, kit, gripper, settings, meshes, sample, plan_data=None) -> list:
    from fingerplan.geometry.kinematics import finger_boxes, forward_kinematics, mirror_x
    from fingerplan.model import SequenceSet

    where = f"part {part['name']}"
    problems = []
    jaw = float(part["jaw_x"])
    if not gripper.jaw_closed_x - TOL <= jaw <= gripper.jaw_open_x + TOL:
        problems.append(f"{where}: jaw at {jaw} outside the stroke")
    chain = forward_kinematics(
        SequenceSet.from_configurations(kit, [Configuration(kit, tuple(config["right"][1:-1]))])
    )
    right = finger_boxes(chain, jaw)[0][: len(config["right"])]
    left = mirror_x(right)
    for side, boxes in (("right", right), ("left", left)):
        listed = part["boxes"][side]
        if [b["module"] for b in listed] != config[side]:
            problems.append(f"{where}: {side} boxes do not follow the configuration's modules")
        elif not np.allclose([b["box"] for b in listed], boxes, atol=TOL):
            problems.append(f"{where}: {side} boxes differ from the kit's kinematics")
    pad = chain.pad_center[0]
    expect = {"right": [jaw + pad[0], pad[1], pad[2]], "left": [-(jaw + pad[0]), pad[1], pad[2]]}
    pads = {p["finger"]: p for p in part["pads"]}
    for side in ("right", "left"):
        if not np.allclose(pads[side]["center"], expect[side], atol=TOL):
            problems.append(f"{where}: {side} pad is not where the kinematics put it")
    transform = np.asarray(part["part_to_gripper"], float)
    if not _rigid(transform):
        problems.append(f"{where}: part_to_gripper is not a rigid transform")
        return problems
    rot, move = transform[:3, :3], transform[:3, 3]
    grasp = part["grasp"]
    points = np.asarray(grasp["points"], float) @ rot.T + move
    near = TOLERANCES.check_contact
    if grasp.get("kind") == "insert":
        # Gripped by inserts: the grasp points are where the bare pads would touch, and the
        # inserts stand between them and the pads.
        from fingerplan.insert_grasps import check_insert_grasp
        from fingerplan.inserts import plan_settings

        problems += check_insert_grasp(
            part, plan_data or {}, kit, pad, plan_settings(plan_data or {})
        )
    elif not np.allclose(points[0], expect["right"], atol=near) or not np.allclose(
        points[1], expect["left"], atol=near
    ):
        problems.append(f"{where}: the pads are not on the grasp points")
    normals = np.asarray(grasp["normals"], float) @ rot.T
    limit = np.cos(np.radians(ANGLE_TOL_DEG))
    inward = normals[0] @ [-1, 0, 0] >= limit and normals[1] @ [1, 0, 0] >= limit
    # an inside grip (pads facing outwards) only where the run allowed one
    outward = normals[0] @ [1, 0, 0] >= limit and normals[1] @ [-1, 0, 0] >= limit
    if not (inward or (outward and settings.get("grip", "outside") in ("inside", "both"))):
        problems.append(f"{where}: the grasp normals are not along the jaw axis")
    if not grasp.get("holds"):
        problems.append(f"{where}: its grasp does not hold")
    lower, upper = grasp["epsilon"]["lower"], grasp["epsilon"]["upper"]
    if not 0 <= lower <= upper:
        problems.append(f"{where}: epsilon bracket [{lower}, {upper}] is not a bracket")
    if any(c.get("mu", 0) <= 0 for c in grasp.get("contacts", [])):
        problems.append(f"{where}: a contact without friction")
    table = float(part["table_z"])
    clearance = float(settings.get("table_clearance", 0.0))
    if np.max(right[:, 5]) > table - clearance + TOL:
        problems.append(f"{where}: a module passes the table")
    mesh = _mesh(part, settings, meshes)
    if mesh is not None:
        problems += _check_mesh(where, mesh, transform, right, part, config, settings, sample)
    return problems


def _check_utility(part, config, n_parts: int, gripper, settings) -> list:
    """Check a gripped part's flexibility and grasp-quality levels and its weighted total.

    Flexibility follows from the parts its configuration grips, grasp quality from the
    grasp's epsilon and required force (:func:`~fingerplan.model.utility.quality_level`,
    at either end of plan.json's rounding), the total from the settings' weights.
    """
    from fingerplan.model.utility import flexibility_levels, quality_level

    where = f"part {part['name']}"
    utility = part.get("utility")
    if not isinstance(utility, dict) or not isinstance(utility.get("scores"), dict):
        return [f"{where}: gripped without utility scores"]
    scores, weights = utility["scores"], settings.get("weights", {})
    problems = []
    served = len(config["parts"])
    if scores.get("flexibility") != int(flexibility_levels(n_parts)[min(served, n_parts)]):
        problems.append(
            f"{where}: flexibility {scores.get('flexibility')} is not the level of "
            f"{served} of {n_parts} parts"
        )
    if "grasp_quality" in scores:
        grasp = part.get("grasp", {})
        lower = float(grasp.get("epsilon", {}).get("lower", 0.0))
        force = grasp.get("required_force")
        force = np.inf if force is None else float(force)
        mu = float(settings.get("mu", 0.3))
        levels = {
            int(quality_level(e, f, mu, gripper.force_max))
            for e in (lower - 1e-9, lower, lower + 1e-9)
            for f in (force - 1e-6, force, force + 1e-6)
        }
        if scores["grasp_quality"] not in levels:
            problems.append(
                f"{where}: grasp quality {scores['grasp_quality']} does not follow from its "
                f"epsilon {lower} and required force {force} N (level {min(levels)})"
            )
    unknown = sorted(set(scores) - set(weights)) if weights else []
    if unknown:
        problems.append(f"{where}: scores {unknown} have no weight in the settings")
    elif weights:
        total = sum(float(weights[c]) * float(v) for c, v in scores.items())
        if abs(total - float(utility.get("total", -1.0))) > TOL:
            problems.append(
                f"{where}: utility {utility.get('total')} is not the weighted sum of its "
                f"scores ({total:.6f})"
            )
    return problems


def _mesh(part, settings, meshes):
    if meshes is not None:
        return meshes.get(part["name"])
    loaded = _part_file(part, settings)
    return None if loaded is None else loaded.mesh


def _part_file(part, settings):
    """Load a part's file as the planner did (its body, for a split file), or None."""
    path = Path(part.get("file") or "")
    if not path.is_file():
        return None
    body = part.get("body")
    options = (
        settings.get("units", "mm"),
        float(settings.get("density", 2.7)),
        int(settings.get("max_faces", 200_000)),
        None if body is None else int(body),
    )
    return _load_part_file(str(path.resolve()), path.stat().st_mtime_ns, *options)


@functools.lru_cache(maxsize=4)
def _load_part_file(path: str, _mtime: int, units: str, density: float, max_faces: int, body):
    from fingerplan.geometry.mesh import load_body

    try:
        return load_body(path, body, units=units, density=density, max_faces=max_faces)
    except FingerplanError:
        return None


POSE_TOL = 1e-5
"""Tolerance on a re-derived resting pose's matrix entries (plan.json rounds to 1e-6)."""


def _check_stable_pose(part: dict, context: CheckContext) -> list:
    """Re-derive the stable pose a part is presented in from its file: number, matrix, tilt.

    The part's ``pose`` must be stable pose ``index`` of its file (most stable first), within
    the ``among`` the plan chose from, with that tilt angle and probability.
    """
    entry = part["stable_pose"]
    index, among = entry.get("index"), entry.get("among")
    if not isinstance(index, int) or not isinstance(among, int) or not 0 <= index:
        return [f"stable pose {entry} is not a pose number"]
    if among > 1 and index >= among:
        return [f"stable pose {index} is not among the {among} most stable the plan chose from"]
    if part.get("status") != PartStatus.GRIPPED or context.meshes is not None:
        return []
    loaded = _part_file(part, context.plan["settings"])
    if loaded is None:
        return []
    from fingerplan.geometry.pose import stable_poses

    try:
        poses = stable_poses(loaded, limit=index + 1)
    except FingerplanError as error:
        return [f"its file has no stable pose: {error.message}"]
    if index >= len(poses):
        return [f"its file has {len(poses)} stable poses, not a pose {index}"]
    pose = poses[index]
    problems = []
    if not np.allclose(pose.part_to_rest, np.asarray(part.get("pose"), float), atol=POSE_TOL):
        problems.append(f"its pose is not stable pose {index} of its file")
    if abs(pose.tilt_angle_deg - float(entry.get("tilt_angle_deg", -1.0))) > POSE_TOL:
        problems.append(f"stable pose {index} tilts {pose.tilt_angle_deg:.6f} deg, not so")
    stated = entry.get("probability")
    if stated is not None and abs(pose.probability - float(stated)) > POSE_TOL:
        problems.append(f"stable pose {index} has probability {pose.probability:.6f}, not so")
    return problems


PART_CHECKS["stable_pose"] = _check_stable_pose


def _grid(box, n):
    axes = [np.linspace(box[2 * k], box[2 * k + 1], n) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _check_mesh(where, mesh, transform, right, part, config, settings, sample) -> list:
    import trimesh

    from fingerplan.geometry.kinematics import mirror_x

    problems = []
    vertices = trimesh.transform_points(mesh.vertices, transform)
    table = float(part["table_z"])
    if abs(vertices[:, 2].max() - table) > TOLERANCES.check_contact:
        problems.append(f"{where}: the part does not rest on the table plane")
    if vertices[:, 2].min() < 0.0:
        problems.append(f"{where}: the part reaches into the gripper housing")
    placed = trimesh.Trimesh(vertices, mesh.faces, process=False)
    extra = TOLERANCES.check_contact_extra
    tolerance = float(settings.get("contact_tolerance", 0.1)) + extra
    # Faces flush with the pad plane may touch the part (within the tolerance); every other
    # face keeps the part clearance (plans from before it: touching within the tolerance).
    clearance = float(settings.get("part_clearance", 0.0))
    grow = clearance - extra if clearance > 0 else -tolerance
    jaw, pre = float(part["jaw_x"]), float(part["pre_grasp_jaw_x"])
    pad_x = {p["finger"]: float(p["center"][0]) for p in part["pads"]}
    # The face of each finger's boxes in the pad plane: the right pad faces -x (its boxes'
    # xmin, column 0) or, for an inside grip, +x (xmax, column 1); the left the other way.
    outward = any(p["finger"] == "right" and p["normal"][0] > 0 for p in part["pads"])
    face = {"right": 1 if outward else 0, "left": 0 if outward else 1}
    top = vertices[:, 2].min()
    # The boxes at the grasp, swept in closing (opening, for an inside grip), and swept in
    # the descent from above.
    at_grasp = right.copy()
    closing = at_grasp.copy()
    closing[:, 0] += min(0.0, pre - jaw)
    closing[:, 1] += max(0.0, pre - jaw)
    descent = right.copy()
    descent[:, :2] += pre - jaw
    descent[:, 4] = np.minimum(descent[:, 4], top - 1.0)
    phases = (
        ("at the grasp", at_grasp, 0.0),
        ("closing", closing, 0.0),
        ("descent", descent, pre - jaw),
    )
    for phase, boxes, shift in phases:
        both = np.concatenate([boxes, mirror_x(boxes)])
        inner = both.copy()
        inner[:, ::2] -= grow
        inner[:, 1::2] += grow
        n = len(boxes)
        for side, rows, offset in (("right", slice(0, n), shift), ("left", slice(n, None), -shift)):
            col = face[side]
            flush = np.zeros(len(both), dtype=bool)
            flush[rows] = np.abs(both[rows, col] - (pad_x[side] + offset)) <= TOL
            # past the pad plane by the tolerance, towards the part
            inner[flush, col] = both[flush, col] + (tolerance if col == 0 else -tolerance)
        for k, box in enumerate(inner):
            lo, hi = box[::2], box[1::2]
            inside = np.all((vertices > lo) & (vertices < hi), axis=1)
            points = _grid(box, sample)
            if inside.any() or placed.contains(points).any():
                side = "right" if k < len(boxes) else "left"
                module = config[side][k % len(boxes)]
                problems.append(f"{where}: {side} module {module} meets the part {phase}")
                break
    return problems


def _check_holding_model(data: dict, context: CheckContext) -> list:
    """Check the plan's holding model against its settings, gripper and gripped parts."""
    model, settings, gripper = data["holding_model"], data["settings"], context.gripper
    problems = []

    # A plan states what its forces assume; where it does, that must be what this version
    # computes (plans written before a key existed leave it out).
    for key, value in HOLDING_MODEL_TEXT.items():
        if key in model and model[key] != value:
            problems.append(f"holding model: {key} {model[key]!r} is not this version's {value!r}")
    mu = float(settings.get("mu", 0.3))
    if abs(float(model.get("mu", -1)) - mu) > TOLERANCES.check_rigid:
        problems.append(f"holding model: mu {model.get('mu')} is not the settings' {mu}")
    torsion = settings.get("torsional_mu")
    if torsion is None:
        # a plan from before the setting was written used a 1 mm radius
        torsion = HERTZ_TORSION_FACTOR * mu * float(settings.get("soft_contact_radius", 1.0))
    torsion = float(torsion)
    if abs(float(model.get("torsional_mu", -1)) - torsion) > TOLERANCES.check_rigid:
        problems.append(
            f"holding model: torsional_mu {model.get('torsional_mu')} does not follow from "
            f"the settings ({torsion:.9g} mm)"
        )
    floor = float(model.get("force_floor", -1))
    if abs(floor - gripper.force_min) > TOLERANCES.check_rigid:
        problems.append(
            f"holding model: force floor {model.get('force_floor')} N is not the gripper's "
            f"minimum gripping force {gripper.force_min:g} N"
        )
    resolve = model.get("line_samples") == HOLDING_MODEL_TEXT["line_samples"]
    for part in data["parts"]:
        if part.get("status") == PartStatus.GRIPPED and "grasp" in part:
            problems += _check_forces(part, torsion, max(floor, 0.0), gripper)
            if resolve and part["grasp"].get("kind") in ("flat", "line", "point"):
                problems += _check_required_force(part, settings, gripper)
    return problems


REQUIRED_FORCE_REL = 1e-3
"""Relative agreement of a re-solved required force with the stated one (plan.json rounds
the contacts to 1e-6 mm, the conic solver's tolerance is about 1e-8)."""


def _check_required_force(part: dict, settings: dict, gripper) -> list:
    """Solve a pad grasp's holding program again from plan.json; compare the force.

    The contacts are the grasp's (file frame), moved to the resting frame by the part's
    ``pose``; a line is pressed at the midpoints of ``LINE_SAMPLES`` equal pieces between
    its two ends, each a share of it (:meth:`~fingerplan.geometry.grasps.Grasp.holding_contacts`).
    """
    from fingerplan.geometry.grasps import LINE_SAMPLES
    from fingerplan.solvers.holding import holding_check

    where = f"part {part['name']}"
    grasp = part["grasp"]
    try:
        pose = np.asarray(part["pose"], float)
        rotation, shift = pose[:3, :3], pose[:3, 3]
        contacts = grasp["contacts"]
        points = np.array([c["point"] for c in contacts], float) @ rotation.T + shift
        normals = np.array([c["normal"] for c in contacts], float) @ rotation.T
        mu = np.array([c["mu"] for c in contacts], float)
        torsion = np.array([c.get("torsional_mu", 0.0) for c in contacts], float)
        sides = np.asarray(grasp["normals"], float) @ rotation.T
        com = rotation @ np.asarray(part["center_of_mass"], float) + shift
        mass, stated = float(part["mass"]), float(grasp["required_force"])
    except (KeyError, TypeError, ValueError):
        return [f"{where}: its grasp's contacts, pose or mass cannot be read"]
    side = np.argmax(normals @ sides.T, axis=1)
    weight = np.ones(len(points))
    if grasp["kind"] == "line":
        if sorted(np.bincount(side, minlength=2).tolist()) != [2, 2]:
            return [f"{where}: a line grasp's contacts are not two ends per side"]
        t = (np.arange(LINE_SAMPLES) + 0.5) / LINE_SAMPLES
        rows = [np.flatnonzero(side == k) for k in (0, 1)]
        points = np.vstack([points[r[0]] + np.outer(t, points[r[1]] - points[r[0]]) for r in rows])
        pick = np.repeat([r[0] for r in rows], LINE_SAMPLES)
        normals, mu, torsion, side = normals[pick], mu[pick], torsion[pick], side[pick]
        weight = np.full(len(points), 1.0 / LINE_SAMPLES)
    soft = bool(np.any(torsion > 0))
    hold = holding_check(len(points), soft).check(
        points,
        normals,
        mu,
        com,
        mass,
        gripper.force_max,
        torsion,
        side=side,
        weight=weight,
        safety=float(settings.get("safety", 2.0)),
    )
    again = float(hold.required_force)
    if not abs(again - stated) <= REQUIRED_FORCE_REL * max(stated, 1e-3):
        return [
            f"{where}: its contacts need {again:.6g} N to hold (solved again), not the stated "
            f"{stated:.6g} N"
        ]
    return []


def _check_forces(part: dict, torsion: float, floor: float, gripper) -> list:
    """Check a gripped part's torsion and forces against the holding model and gripper."""
    where = f"part {part['name']}"
    grasp = part["grasp"]
    problems = []
    for contact in grasp.get("contacts", []):
        stated = contact.get("torsional_mu")
        if stated is not None and abs(float(stated) - torsion) > TOLERANCES.check_rigid:
            problems.append(f"{where}: a contact's torsional_mu is not the holding model's")
            break
    required, gripping = grasp.get("required_force"), grasp.get("gripping_force")
    if required is None:
        return problems + [f"{where}: gripped without a required force"]
    if required > gripper.force_max + TOLERANCES.check_rigid:
        problems.append(
            f"{where}: needs {required} N, more than the gripper's {gripper.force_max:g} N"
        )
    if gripping is None or abs(float(gripping) - max(float(required), floor)) > TOL:
        problems.append(
            f"{where}: gripping force {gripping} is not the larger of the required force "
            f"{required} N and the floor {floor:g} N"
        )
    return problems


PLAN_CHECKS["holding_model"] = _check_holding_model


# -- optional results -------------------------------------------------------------------------


def _check_design(data: dict, context: CheckContext) -> list:
    """Check a designed kit's claims against its own plan and its design space.

    The counts lie within the space's bounds (a module and its mirror alike), the plan's kit
    holds exactly them, its modules are the space's, the cost is the prices times the
    counts, the parts gripped, configurations and utility claimed are the plan's, and a
    design said to be optimal meets the conditions of its proof (its cost within the cost
    modelled exactly and, for the lexicographic objective, gripped and configurations at
    their relaxation bounds).
    """
    problems = []
    entry = data["design"]
    space, design = entry.get("space", {}), entry.get("design", {})
    counts = design.get("counts", {})
    modules = {m["name"]: m for m in space.get("modules", [])}
    for group in space.get("groups", []):
        values = {int(counts.get(n, 0)) for n in group["modules"]}
        if len(values) != 1:
            problems.append(f"design: {' and '.join(group['modules'])} have different counts")
            continue
        value = values.pop()
        if not group["min"] <= value <= group["max"]:
            problems.append(
                f"design: {'/'.join(group['modules'])} = {value} is outside "
                f"{group['min']}..{group['max']}"
            )
    unknown = sorted(set(counts) - set(modules))
    if unknown:
        problems.append(f"design: counts of modules not in the space: {unknown}")
    held = {n: int(c) for n, c in data["kit"]["counts"].items() if c}
    claimed = {n: int(c) for n, c in counts.items() if c}
    if held != claimed:
        problems.append(f"design: the plan's kit holds {held}, the design says {claimed}")
    kit = context.kit
    if kit is not None:
        for module in kit.modules:
            own = modules.get(module.name)
            if own is not None and abs(module.length - own["length"]) > TOL:
                problems.append(f"design: {module.name} is not the space's module of that name")
    cost = float(space.get("base_and_tip_price", 0.0)) + sum(
        float(modules[n]["price"]) * c for n, c in claimed.items() if n in modules
    )
    if abs(cost - float(design.get("cost", math.nan))) > 1e-6:
        problems.append(f"design: cost {design.get('cost')} but the prices give {cost:g}")
    objective = data["objective"]
    for key in ("gripped", "configurations"):
        if design.get(key) != objective.get(key):
            problems.append(
                f"design: claims {key} {design.get(key)}, the plan {objective.get(key)}"
            )
    if abs(float(design.get("utility", math.nan)) - float(objective.get("utility"))) > 1e-6:
        problems.append("design: the utility claimed is not the plan's")
    if not known(PlanStatus, entry.get("status")):
        problems.append(f"design: unknown status {entry.get('status')!r}")
    bounds = entry.get("bounds", {})
    lexicographic = str(entry.get("objective", "")).startswith("lexicographic")
    if entry.get("status") == PlanStatus.OPTIMAL and lexicographic:
        if design.get("gripped") != bounds.get("gripped_at_most"):
            problems.append("design: optimal, yet gripped is below its bound")
        if design.get("configurations") != bounds.get("configurations_at_least"):
            problems.append("design: optimal, yet configurations are above their bound")
    if entry.get("status") == PlanStatus.OPTIMAL:
        if float(design.get("cost", math.inf)) > float(bounds.get("exact_up_to_cost", -1)) + 1e-9:
            problems.append("design: optimal, yet its cost is beyond the cost modelled exactly")
    return problems


PLAN_CHECKS["design"] = _check_design


# -- shop floor: setup times, stock and cost, schedules, the setup front ----------------------

SECONDS_TOL = 1e-5
"""Tolerance on recomputed times, s (plan.json rounds to 1e-6)."""


def _setup_times(data: dict, context: CheckContext):
    """Return the changeover times of the plan's setup table, or None and why not."""
    from fingerplan.model.setup import SetupTable, SetupTimes, check_turnable

    entry = data.get("setup", {}).get("table")
    if not isinstance(entry, dict):
        return None, "the plan's setup table is missing"
    try:
        table = SetupTable(
            blocks=entry["blocks"],
            operations={k: tuple(v) for k, v in entry["operations"].items()},
            turnable=tuple(tuple(g) for g in entry.get("turnable", [])),
            bolt_side=entry.get("bolt_side", "+y"),
            path=entry.get("file", ""),
        )
        check_turnable(context.kit, table.turnable)
    except (KeyError, TypeError, AttributeError) as error:
        return None, f"the setup table is malformed ({error})"
    except FingerplanError as error:
        return None, f"the setup table is refused: {error.message}"
    return SetupTimes(context.kit, table), ""


def _middle(config: dict) -> tuple:
    return tuple(config["right"][1:-1])


def _same_time(change, entry: dict, what: str) -> list:
    problems = []
    if abs(float(entry.get("time", -1.0)) - change.seconds) > SECONDS_TOL:
        problems.append(
            f"{what} takes {change.seconds:.6f} s by the setup table, the plan says "
            f"{entry.get('time')}"
        )
    if dict(entry.get("operations", {})) != dict(change.operations):
        problems.append(f"{what}: its operations are not those the setup table gives")
    return problems


def _check_configuration_setup(config: dict, context: CheckContext) -> list:
    times, why = _setup_times(context.plan, context)
    if times is None:
        return [why]
    setup = config["setup"]
    problems = _same_time(times.build(_middle(config)), setup.get("build", {}), "its build")
    order = [c["id"] for c in context.plan["configurations"]]
    k = order.index(config["id"])
    change = setup.get("changeover")
    if k == 0:
        if change is not None:
            problems.append("the first configuration has a changeover")
        return problems
    previous = context.plan["configurations"][k - 1]
    if change is None or change.get("from") != previous["id"]:
        return [*problems, f"its changeover is not from {previous['id']}, the one before it"]
    expected = times.changeover(_middle(previous), _middle(config))
    problems += _same_time(expected, change, f"the changeover from {previous['id']}")
    steps = [(s.get("finger"), s.get("operation"), s.get("module")) for s in change["steps"]]
    if steps != [(s.finger, s.operation, s.module) for s in expected.steps]:
        problems.append(f"the changeover from {previous['id']}: its steps differ")
    return problems


def _check_plan_setup(data: dict, context: CheckContext) -> list:
    from fingerplan.model.catalog import load_setup
    from fingerplan.setup_times import ORDER_WEIGHT
    from fingerplan.solvers.cover import module_changes
    from fingerplan.solvers.ordering import best_order

    times, why = _setup_times(data, context)
    if times is None:
        return [why]
    setup = data["setup"]
    problems = []
    table = setup["table"]
    file = table.get("file")
    if file and Path(file).is_file():
        try:
            own = load_setup(file)
        except FingerplanError as error:
            problems.append(f"its setup file no longer loads: {error}")
        else:
            ops = {k: list(v) for k, v in own.operations.items()}
            if dict(own.blocks) != table["blocks"] or ops != table["operations"]:
                problems.append(f"the setup table differs from its file {file}")
    configs = data["configurations"]
    sequences = [_middle(c) for c in configs]
    total = sum(
        times.changeover(a, b).seconds for a, b in zip(sequences, sequences[1:], strict=False)
    )
    if abs(total - float(setup.get("time", -1.0))) > SECONDS_TOL * max(1, len(configs)):
        problems.append(
            f"setup takes {total:.6f} s by the setup table, the plan says {setup.get('time')}"
        )
    if setup.get("changeovers") != max(0, len(configs) - 1):
        problems.append("the number of changeovers does not match the configurations")
    if setup.get("order") == "exact" and len(configs) > 1:
        index = {c["id"]: i for i, c in enumerate(configs)}
        names = {m: i for i, m in enumerate(context.kit.names)}

        def cost(a, b):
            sa, sb = sequences[index[a]], sequences[index[b]]
            ia, ib = tuple(names[m] for m in sa), tuple(names[m] for m in sb)
            return times.units(sa, sb) * ORDER_WEIGHT + module_changes(ia, ib)

        given = [c["id"] for c in configs]
        _, best, _ = best_order(given, cost)
        along = sum(cost(a, b) for a, b in zip(given, given[1:], strict=False))
        if along != best:
            problems.append("the setup order is not the one of least setup time")
    return problems


def _check_stock(data: dict, context: CheckContext) -> list:
    from fingerplan.stock import stock_of

    configs = []
    for c in data["configurations"]:
        try:
            configs.append(Configuration(context.kit, _middle(c)))
        except FingerplanError:
            return []  # the configuration itself is reported broken
    expected = stock_of(context.kit, configs)
    stock = data["stock"]
    problems = []
    given = {e.get("module"): e for e in stock.get("modules", [])}
    if set(given) != {i.module for i in expected.items}:
        problems.append("stock: it lists other modules than the configurations use")
    for item in expected.items:
        entry = given.get(item.module, {})
        counts = (entry.get("right"), entry.get("left"), entry.get("total"))
        if counts != (item.right, item.left, item.total):
            problems.append(
                f"stock of {item.module}: right, left, total {counts}, the configurations "
                f"need {(item.right, item.left, item.total)}"
            )
        if entry.get("kit_per_finger") != item.kit or entry.get("enough") != item.enough:
            problems.append(f"stock of {item.module}: the kit's count is misstated")
    if expected.cost is None:
        if "cost" in stock:
            problems.append("stock: a cost, but the kit has no prices")
    elif abs(float(stock.get("cost", -1.0)) - expected.cost) > 1e-6 * max(1.0, expected.cost):
        problems.append(
            f"stock: the finger set costs {expected.cost:.6f} {expected.currency} by the kit's "
            f"prices, the plan says {stock.get('cost')}"
        )
    return problems


def _check_schedule(data: dict, context: CheckContext) -> list:
    from fingerplan.model import InputError
    from fingerplan.schedule import cycle_seconds, read_schedule, walk

    times, why = _setup_times(data, context)
    if times is None:
        return [why]
    schedule = data["schedule"]
    parts = {p["name"]: p for p in data["parts"]}
    configs = {c["id"]: _middle(c) for c in data["configurations"]}
    rows = schedule.get("rows", [])
    problems = []
    for row in rows:
        part = parts.get(row.get("part"))
        where = f"schedule line {row.get('line')}"
        if part is None:
            problems.append(f"{where}: {row.get('part')!r} is not a part of the plan")
            continue
        if not isinstance(row.get("lot"), int) or row["lot"] < 1:
            problems.append(f"{where}: lot {row.get('lot')!r} is not a whole number >= 1")
        gripped = part.get("status") == PartStatus.GRIPPED
        if row.get("configuration") != (part.get("configuration") if gripped else None):
            problems.append(f"{where}: {part['name']} is not gripped by {row.get('configuration')}")
            continue
        if gripped:
            cycle = cycle_seconds(context.gripper, part["jaw_x"], part["pre_grasp_jaw_x"])
            if abs(cycle - float(row.get("cycle_time") or -1.0)) > SECONDS_TOL:
                problems.append(
                    f"{where}: the cycle time is {cycle:.6f} s, not {row['cycle_time']}"
                )
    if problems:
        return problems
    file = schedule.get("file")
    if schedule.get("ordered") and file and Path(file).is_file():
        try:
            given = read_schedule(file, list(parts)).rows
        except InputError as error:
            problems.append(f"its schedule file no longer reads: {error}")
        else:
            if [(r["part"], r["lot"], r["line"]) for r in rows] != [tuple(g) for g in given]:
                problems.append("the rows are not the schedule file's, in its order")
    order = [(k, r["configuration"]) for k, r in enumerate(rows)]
    expected = walk(times, configs, order)
    listed = schedule.get("changeovers", [])
    if [(c.get("row"), c.get("from"), c.get("to")) for c in listed] != [
        (k, a, b) for k, a, b, _ in expected
    ]:
        problems.append("the schedule's changeovers are not those its rows need")
    else:
        for c, (_, _, _, change) in zip(listed, expected, strict=True):
            problems += _same_time(change, c, f"the schedule's changeover {c['from']}->{c['to']}")
    setup = sum(c.seconds for *_, c in expected)
    if abs(setup - float(schedule.get("setup_time", -1.0))) > SECONDS_TOL * (1 + len(listed)):
        problems.append(
            f"the schedule's setup takes {setup:.6f} s, not {schedule.get('setup_time')}"
        )
    gripping = sum(r["lot"] * r["cycle_time"] for r in rows if r.get("cycle_time"))
    # Each cycle time is rounded to 1e-6 s in plan.json: so may each lot's share be.
    pieces = sum(r["lot"] for r in rows if isinstance(r.get("lot"), int))
    if abs(gripping - float(schedule.get("gripping_time", -1.0))) > 1e-6 * (1 + pieces):
        problems.append("the schedule's gripping time is not the sum of lot times cycle time")
    first = next((r["configuration"] for r in rows if r["configuration"]), None)
    build = 0.0 if first is None else times.build(configs[first]).seconds
    if schedule.get("first") != first or abs(build - schedule.get("build_time", -1.0)) > (
        SECONDS_TOL
    ):
        problems.append("the schedule's first configuration or its build time is misstated")
    if not schedule.get("ordered"):
        seen = [c for _, c in order if c is not None]
        runs = [c for k, c in enumerate(seen) if k == 0 or c != seen[k - 1]]
        if len(runs) != len(set(runs)):
            problems.append("a reordered schedule must run each configuration's lots together")
        elif schedule.get("order") == "exact" and len(runs) > 1:
            from fingerplan.solvers.ordering import best_order

            _, least, _ = best_order(runs, lambda a, b: times.units(configs[a], configs[b]))
            along = sum(
                times.units(configs[a], configs[b]) for a, b in zip(runs, runs[1:], strict=False)
            )
            if along != least:
                problems.append("the reordered schedule is not the one of least setup time")
    return problems


def _check_setup_front(data: dict, context: CheckContext) -> list:
    from fingerplan.solvers.ordering import best_order

    times, why = _setup_times(data, context)
    if times is None:
        return [why]
    problems = []
    entry = data["setup_front"]
    front = entry.get("points", []) if isinstance(entry, dict) else []
    if not isinstance(entry, dict) or not isinstance(entry.get("complete"), bool):
        problems.append("the setup front must hold its points and whether it is complete")
    for k, point in enumerate(front):
        stacks = [tuple(right[1:-1]) for right in point.get("configurations", [])]

        def units(a, b, stacks=stacks):
            return times.units(stacks[a], stacks[b])

        order, _, _ = best_order(range(len(stacks)), units)
        along = sum(
            times.changeover(a, b).seconds for a, b in zip(stacks, stacks[1:], strict=False)
        )
        least = sum(
            times.changeover(stacks[a], stacks[b]).seconds
            for a, b in zip(order, order[1:], strict=False)
        )
        if abs(along - float(point.get("setup_time", -1))) > SECONDS_TOL * 10:
            problems.append(f"setup front point {k}: its setup time is not that of its order")
        if along > least + SECONDS_TOL * 10:
            problems.append(
                f"setup front point {k}: its configurations set up quicker in another order"
            )
    for a, b in zip(front, front[1:], strict=False):
        rising = (a["gripped"], a["utility"]) < (b["gripped"], b["utility"])
        if not (a["setup_time"] < b["setup_time"] and rising):
            problems.append("the setup front is not ordered by setup time with rising utility")
            break
    return problems


CONFIGURATION_CHECKS["setup"] = _check_configuration_setup
PLAN_CHECKS["setup"] = _check_plan_setup
PLAN_CHECKS["stock"] = _check_stock
PLAN_CHECKS["schedule"] = _check_schedule
PLAN_CHECKS["setup_front"] = _check_setup_front
