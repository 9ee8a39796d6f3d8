"""Check a plan without the optimiser: from plan.json's own numbers, and the part files.

What is checked:

* every part is accounted for (gripped with a configuration that lists it, or not gripped
  with a reason), and the objective's counts match;
* every configuration respects the kit: base first, tip last, module counts within the kit's
  per-finger counts, the left finger the mirror of the right;
* per gripped part: the jaw lies in the stroke; the module boxes are what the kit's
  kinematics give at that jaw position; the pads sit on the grasp points that
  ``part_to_gripper`` carries into the gripper frame, facing each other along x; the grasp
  normals point along the jaw axis; nothing passes the table; and, when the part file can
  be read, the part rests on the table, stays clear of the housing and no module box enters
  it at the grasp or along the motion (sampled with trimesh, independently of FCL): faces
  flush with the pad plane may touch it within the contact tolerance, every other face
  keeps the part clearance;
* every status and reason code is one of the table in :mod:`fingerplan.codes`;
* the holding model (``holding_model``, when the plan states one): the friction and
  torsion it names are the settings' and the contacts', its force floor the gripper's
  minimum, and every gripped part's gripping force is its required force or that floor,
  within the gripper's maximum.

Optional results (a simulation verdict per part, inserts per configuration, stock and cost
per plan) are checked by the functions registered for their plan.json key in
:data:`PART_CHECKS`, :data:`CONFIGURATION_CHECKS` and :data:`PLAN_CHECKS`; each runs only
where its key is present, so plans written before the result existed still check.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fingerplan.codes import PartStatus, PlanStatus, check_reasons, known
from fingerplan.model import CatalogError, Configuration, FingerplanError, load_gripper, load_kit
from fingerplan.model.constants import TOLERANCES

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
    """

    plan: dict
    kit: Any
    gripper: Any
    meshes: dict | None


Check = Callable[[dict, CheckContext], list]
"""``check(entry, context) -> problems``; the entry holds the registered key."""

PART_CHECKS: dict[str, Check] = {}
"""plan.json key of an optional per-part result -> its check (run when the key is there)."""

CONFIGURATION_CHECKS: dict[str, Check] = {}
"""plan.json key of an optional per-configuration result -> its check."""

PLAN_CHECKS: dict[str, Check] = {}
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


def check_plan(plan, meshes=None, sample: int = 6) -> list:
    """Verify a plan; return the problems found (an empty list means it is sound).

    Parameters
    ----------
    plan : dict, Plan, or path of a plan.json
    meshes : dict, optional
        ``{part name: trimesh.Trimesh}`` in the file's coordinates (mm); by default each
        part's file is read (parts whose file cannot be read get no mesh checks).
    sample : int
        Sample points per box edge for the collision re-check.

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
    context = CheckContext(data, kit, gripper, meshes)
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
            problems += _check_part(part, configs[cid], kit, gripper, settings, meshes, sample)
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


def _check_part(part, config, kit, gripper, settings, meshes, sample) -> list:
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
    if not np.allclose(points[0], expect["right"], atol=near) or not np.allclose(
        points[1], expect["left"], atol=near
    ):
        problems.append(f"{where}: the pads are not on the grasp points")
    normals = np.asarray(grasp["normals"], float) @ rot.T
    limit = np.cos(np.radians(ANGLE_TOL_DEG))
    if normals[0] @ [-1, 0, 0] < limit or normals[1] @ [1, 0, 0] < limit:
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


def _mesh(part, settings, meshes):
    if meshes is not None:
        return meshes.get(part["name"])
    path = Path(part.get("file") or "")
    if not path.is_file():
        return None
    from fingerplan.geometry.mesh import load_part

    try:
        return load_part(
            path, units=settings.get("units", "mm"), density=settings.get("density", 2.7)
        ).mesh
    except FingerplanError:
        return None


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
    top = vertices[:, 2].min()
    # The boxes at the grasp, swept in closing, and swept in the descent from above.
    at_grasp = right.copy()
    closing = at_grasp.copy()
    closing[:, 1] += pre - jaw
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
        right_flush = np.abs(both[:, 0] - (pad_x["right"] + shift)) <= TOL
        left_flush = np.abs(both[:, 1] - (pad_x["left"] - shift)) <= TOL
        inner[right_flush, 0] = both[right_flush, 0] + tolerance
        inner[left_flush, 1] = both[left_flush, 1] - tolerance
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
    mu = float(settings.get("mu", 0.3))
    if abs(float(model.get("mu", -1)) - mu) > TOLERANCES.check_rigid:
        problems.append(f"holding model: mu {model.get('mu')} is not the settings' {mu}")
    torsion = settings.get("torsional_mu")
    if torsion is None:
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
    for part in data["parts"]:
        if part.get("status") == PartStatus.GRIPPED and "grasp" in part:
            problems += _check_forces(part, torsion, max(floor, 0.0), gripper)
    return problems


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
