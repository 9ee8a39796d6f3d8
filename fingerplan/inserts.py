"""Fingertip inserts for a plan: shape them to the parts, rate the grasps, check and write them.

For every configuration of a plan, each finger gets an insert shaped to the parts the
configuration grips (:mod:`fingerplan.geometry.inserts` says how). One insert pair serves
all of them when every part keeps enough contact with it; otherwise the parts are split
into the fewest pairs that do, found by an exact search over the partitions (each insert
change is a setup step). A part keeps **enough contact** when, on each finger, the material
that its own insert would press on is kept over at least :data:`KEEP_FRACTION` of its contact
area (and :data:`MIN_CONTACT_AREA`), and the grasp on what is kept still holds. The final
pairs are then cut and every part's contact and quality are measured on them again.

A part that cannot get an insert (the blank too small for its imprint, a keep-out that
swallows the contact, a failed boolean, a grasp that does not hold) is reported with the
reason and keeps its pads; nothing else is lost.

The quality of a grasp with inserts is the pads' quality measure on the insert's contact
patch: up to :data:`CONTACTS_PER_FINGER` spread points of each patch, Coulomb friction
``settings.mu``, no torsion (a subset of the patch: a lower bound), the certified epsilon
bracket and the conic holding check. The holding check counts the gripping force as the
sum of the contact normal forces, as it does for pads; on an insert's inclined faces the
jaw force is the sum of the forces' components along the jaw axis instead.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import manifold3d as m3
import numpy as np
import trimesh

from fingerplan.geometry import inserts as ig
from fingerplan.geometry.grasps import MIN_CONTACT_AREA, Contacts
from fingerplan.model import (
    Configuration,
    FingerplanError,
    InputError,
    PartStatus,
    Settings,
    load_gripper,
    load_kit,
)
from fingerplan.quality import GraspQuality, rate_contacts
from fingerplan.results import Insert, InsertDesign, InsertOutcome, Plan, ServedPart

__all__ = [
    "CONTACTS_PER_FINGER",
    "KEEP_FRACTION",
    "MAX_SEARCH_NODES",
    "PartInsert",
    "Insert",
    "InsertDesign",
    "insert_quality",
    "design_part_insert",
    "slice_grasp",
    "configuration_frames",
    "design_inserts",
    "plan_inserts",
    "plan_settings",
    "write_inserts",
    "check_inserts",
]

log = logging.getLogger(__name__)

CONTACTS_PER_FINGER = 6
"""Contacts taken from each finger's patch for the quality measures."""

KEEP_FRACTION = 0.5
"""A part keeps enough contact on a shared insert with this share of its own contact area."""

IMPROVEMENT = 0.99
"""With where-needed, an insert must hold a part with at most this share of its pads' force."""

MAX_SEARCH_NODES = 20_000
"""Partitions tried when splitting a configuration's parts into the fewest insert pairs."""

FINGERS = ("right", "left")


def insert_quality(
    contacts: Contacts,
    center_of_mass,
    torque_scale: float,
    mass_kg: float,
    force_max: float,
    settings: Settings,
) -> GraspQuality:
    """Bracket the epsilon of an insert grasp and check that the gripper holds the part.

    Parameters
    ----------
    contacts : Contacts
        In the resting frame.
    center_of_mass : (3,) float
        In the resting frame, mm.
    torque_scale : float
        mm.
    mass_kg : float
    force_max : float
        The gripper's largest gripping force, N.
    settings : Settings
        ``safety`` is used.

    Returns
    -------
    GraspQuality
    """
    # An insert's contacts lie on a shaped surface, not in one pad plane: each contact's
    # normal force is free, sliding and twisting sharing one friction budget, as on pads.
    return rate_contacts(
        contacts, center_of_mass, torque_scale, mass_kg, force_max, settings.safety
    )


# -- one part -------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, slots=True)
class PartInsert:
    """One part gripped with inserts at one grasp of one configuration.

    Attributes
    ----------
    name : str
    ok : bool
        Whether inserts can grip it (``reason`` says why not).
    reason : str
    grasp : InsertGrasp or None
        Where the jaws stand.
    imprints : DesignedImprints or None
    inserts : tuple of two ShapedInsert, or ()
        The part's own insert pair (right, left), in each finger's insert frame I.
    patches : tuple of two ContactPatch, or ()
        Its contact on each of them.
    quality : GraspQuality or None
    rest_to_gripper : (4, 4) float
    mass, torque_scale : float
    center_of_mass : (3,) float
        Resting frame, mm.
    seconds : float
    force_limit : float
        An insert grasp of the part must need less force than this, N (where-needed:
        a little less than its pads' grasp; otherwise no limit).
    """

    name: str
    ok: bool
    reason: str = ""
    grasp: ig.InsertGrasp | None = None
    imprints: ig.DesignedImprints | None = None
    inserts: tuple = ()
    patches: tuple = ()
    quality: GraspQuality | None = None
    rest_to_gripper: np.ndarray = field(default_factory=lambda: np.eye(4))
    mass: float = 0.0
    torque_scale: float = 1.0
    center_of_mass: np.ndarray = field(default_factory=lambda: np.zeros(3))
    seconds: float = 0.0
    force_limit: float = float("inf")

    @property
    def contact_area(self) -> np.ndarray:
        """Contact area on the right and left insert, mm^2, (2,)."""
        return np.array([p.area for p in self.patches]) if self.patches else np.zeros(2)


def _contacts(patches, grasp, rest_to_gripper, mu, count) -> Contacts | None:
    point_sets, normal_sets, side_sets = [], [], []
    gripper_to_rest = np.linalg.inv(rest_to_gripper)
    for k, patch in enumerate(patches):
        if not len(patch.points):
            return None
        pick = ig.select_contacts(patch.points, patch.normals, count, 5.0)
        insert_to_rest = gripper_to_rest @ grasp.insert_to_gripper[k]
        point_sets.append(trimesh.transform_points(patch.points[pick], insert_to_rest))
        normal_sets.append(-patch.normals[pick] @ insert_to_rest[:3, :3].T)
        side_sets.append(np.full(len(pick), k))
    points, normals = np.vstack(point_sets), np.vstack(normal_sets)
    sides = np.concatenate(side_sets)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    n = len(points)
    return Contacts(points, normals, np.full(n, float(mu)), np.zeros(n), sides)


def _rate(patches, grasp, part: PartInsert, gripper, settings) -> GraspQuality | str:
    for k, patch in enumerate(patches):
        if patch.area < MIN_CONTACT_AREA:
            return (
                f"the {FINGERS[k]} insert touches the part over {patch.area:.1f} mm^2, "
                f"less than {MIN_CONTACT_AREA:g}"
            )
    contacts = _contacts(patches, grasp, part.rest_to_gripper, settings.mu, CONTACTS_PER_FINGER)
    if contacts is None:
        return "an insert does not touch the part"
    quality = insert_quality(
        contacts, part.center_of_mass, part.torque_scale, part.mass, gripper.force_max, settings
    )
    if not quality.holds:
        return f"the insert grasp does not hold: {quality.reason or 'no force closure'}"
    return quality


def design_part_insert(
    name: str,
    mesh: trimesh.Trimesh,
    part_to_gripper,
    pose,
    jaw_x: float,
    pre_grasp_jaw_x: float,
    grasp_width: float,
    frames: ig.InsertFrames,
    kit,
    gripper,
    settings: Settings,
    *,
    mass: float,
    center_of_mass,
    torque_scale: float,
) -> PartInsert:
    """Shape a part's own insert pair at one grasp and rate the grasp with it.

    This is the building block for a planner that uses inserts where pads fail: for one
    part at one candidate grasp and configuration it returns the inserts and their grasp
    quality, or the reason there are none.

    Parameters
    ----------
    name : str
    mesh : trimesh.Trimesh
        The part in its file's coordinates, mm (closed, outward).
    part_to_gripper, pose : (4, 4) float
        File -> G at the grasp, and file -> resting frame.
    jaw_x, pre_grasp_jaw_x, grasp_width : float
        The pad grasp's right jaw, pre-grasp opening and width, mm.
    frames : InsertFrames
        Of the configuration (:func:`configuration_frames`).
    kit : Kit
        Its fingertip declares the insert blank.
    gripper : Gripper
    settings : Settings
        ``contact_tolerance``, ``mu`` and ``safety`` are used.
    mass : float
        kg.
    center_of_mass : (3,) float
        Resting frame, mm.
    torque_scale : float
        mm.

    Returns
    -------
    PartInsert
    """
    start = time.perf_counter()
    spec = kit.tip.insert
    rest_to_gripper = np.asarray(part_to_gripper, float) @ np.linalg.inv(np.asarray(pose, float))
    base = PartInsert(
        name,
        False,
        rest_to_gripper=rest_to_gripper,
        mass=float(mass),
        torque_scale=float(torque_scale),
        center_of_mass=np.asarray(center_of_mass, float),
    )

    def fail(reason):
        return _replace(base, reason=reason, seconds=time.perf_counter() - start)

    if spec is None:
        return fail(f"the kit's fingertip {kit.tip.name} declares no insert")
    holes = ig.keepouts_in_insert(kit.tip)
    vertices = trimesh.transform_points(mesh.vertices, part_to_gripper)
    designed = ig.design_imprints(
        vertices,
        mesh.faces,
        frames,
        spec,
        holes,
        jaw_x,
        pre_grasp_jaw_x,
        grasp_width,
        gripper.jaw_open_x,
    )
    if isinstance(designed, str):
        return fail(designed)
    shaped, patches = [], []
    for k in range(2):
        solid = ig.shape_insert(spec, holes, [designed.imprints[k]])
        if isinstance(solid, str):
            return fail(f"the {FINGERS[k]} insert: {solid}")
        shaped.append(solid)
        patches.append(
            ig.contact_patch(solid, designed.imprints[k], spec, settings.contact_tolerance)
        )
    part = _replace(base, grasp=designed.grasp, imprints=designed)
    quality = _rate(patches, designed.grasp, part, gripper, settings)
    if isinstance(quality, str):
        return _replace(
            part,
            reason=quality,
            inserts=tuple(shaped),
            patches=tuple(patches),
            seconds=time.perf_counter() - start,
        )
    return _replace(
        part,
        ok=True,
        inserts=tuple(shaped),
        patches=tuple(patches),
        quality=quality,
        seconds=time.perf_counter() - start,
    )


def slice_grasp(
    mesh_rest: trimesh.Trimesh, height: float, chains, gripper, reach: float, margin: float = 5.0
):
    """Place a part for an insert grasp across it at a height.

    For parts without a pad grasp (a cone, a gear across its teeth), this gives the pose an
    insert grasp starts from: the grasp axis along the resting frame's x, the pad planes
    touching the part's extremes along it within ``reach`` of the grasp height and of its
    centre line (the blank's half-extent), the grasp centre on the pads' centre.

    Parameters
    ----------
    mesh_rest : trimesh.Trimesh
        The part in its resting frame (table z = 0, +z up), mm.
    height : float
        Height of the grasp centre, mm.
    chains : Chains
        One configuration (:func:`~fingerplan.geometry.kinematics.forward_kinematics`).
    gripper : Gripper
    reach : float
        Half-extent of the blank on the pad face, mm.
    margin : float
        Pre-grasp clearance of the pads, mm.

    Returns
    -------
    dict or str
        ``part_to_gripper`` (rest -> G), ``jaw_x``, ``pre_grasp_jaw_x``, ``width``, or why
        there is none.
    """
    solid = ig.to_manifold(mesh_rest.vertices, mesh_rest.faces)
    y_mid = float(np.mean(mesh_rest.bounds[:, 1]))
    big = 1e4
    band = solid ^ m3.Manifold.cube([2 * big, 2 * reach, 2 * reach]).translate(
        [-big, y_mid - reach, height - reach]
    )
    if band.is_empty():
        return f"the part has nothing within {reach:g} mm of {height:g} mm"
    box = np.asarray(band.bounding_box(), dtype=float)
    width = float(box[3] - box[0])
    center = np.array([(box[3] + box[0]) / 2, y_mid, height])
    pad = chains.pad_center[0]
    jaw = width / 2 - pad[0]
    if not gripper.jaw_closed_x <= jaw <= gripper.jaw_open_x:
        return f"the part is {width:.1f} mm wide there, outside the gripper's span"
    rest_to_gripper = np.diag([1.0, -1.0, -1.0, 1.0])
    rest_to_gripper[:3, 3] = np.array([0.0, pad[1], pad[2]]) - rest_to_gripper[:3, :3] @ center
    half = float(np.abs(mesh_rest.vertices[:, 0] - center[0]).max())
    pre = float(np.clip(half + margin - pad[0], jaw, gripper.jaw_open_x))
    return {
        "part_to_gripper": rest_to_gripper,
        "jaw_x": float(jaw),
        "pre_grasp_jaw_x": pre,
        "width": width,
    }


def _replace(record, **changes):
    from dataclasses import replace

    return replace(record, **changes)


def configuration_frames(kit, right_modules) -> ig.InsertFrames:
    """Return the insert frames of a configuration given by its right finger's modules."""
    from fingerplan.geometry.kinematics import forward_kinematics
    from fingerplan.model import SequenceSet

    config = Configuration(kit, tuple(right_modules[1:-1]))
    chains = forward_kinematics(SequenceSet.from_configurations(kit, [config]))
    rotation, origin = ig.tip_pose(chains)
    return ig.insert_frames(kit.tip, rotation, origin)


# -- sharing inserts ------------------------------------------------------------------------


KILL_EPS = 1e-6
"""A contact is lost on a shared insert where another part's surface lies this much lower, mm."""


def _kills(parts: list, tolerance: float) -> dict:
    """``kills[i, j]``: (2,) bool masks of part j's contacts that part i's imprints remove.

    All imprints of a finger lie on one raster, and the shared insert is the lowest of its
    parts' surfaces: part i takes a contact of part j away where its own surface lies
    below j's at that node.
    """
    out = {}
    for j, q in enumerate(parts):
        for i, p in enumerate(parts):
            if i == j:
                continue
            masks = []
            for k in range(2):
                nodes = q.patches[k].nodes
                own = q.imprints.imprints[k].surface.ravel()[nodes]
                other = p.imprints.imprints[k].surface.ravel()[nodes]
                masks.append(other < own - KILL_EPS)
            out[i, j] = masks
    return out


class _Sharing:
    """Whether a set of parts can share one insert pair, cached by the set."""

    def __init__(self, parts, kills, gripper, settings):
        self.parts, self.kills = parts, kills
        self.gripper, self.settings = gripper, settings
        self.cache = {}

    def keeps(self, j: int, group: frozenset) -> bool:
        part = self.parts[j]
        killers = frozenset(i for i in group if i != j and any(m.any() for m in self.kills[i, j]))
        key = (j, killers)
        if key in self.cache:
            return self.cache[key]
        patches = []
        ok = True
        for k, patch in enumerate(part.patches):
            lost = np.zeros(len(patch.points), dtype=bool)
            for i in killers:
                lost |= self.kills[i, j][k]
            kept = patch.areas[~lost].sum()
            if kept < max(KEEP_FRACTION * patch.area, MIN_CONTACT_AREA):
                ok = False
                break
            patches.append(patch.subset(~lost))
        if ok and killers:
            rated = _rate(patches, part.grasp, part, self.gripper, self.settings)
            ok = not isinstance(rated, str) and rated.required_force < part.force_limit
        self.cache[key] = ok
        return ok

    def fits(self, group: frozenset) -> bool:
        return all(self.keeps(j, group) for j in group)


def fewest_groups(n: int, fits, max_nodes: int = MAX_SEARCH_NODES) -> tuple[list, bool]:
    """Split items 0..n-1 into the fewest groups that each ``fits``.

    ``fits(frozenset)`` must hold for every single item and for every subset of a group it
    holds for (fewer imprints remove less). Branch and bound over the assignments in order,
    each item into an existing group or a new one.

    Returns
    -------
    groups : list of list of int
    proven : bool
        Whether the search finished within ``max_nodes`` (the count is then the least).
    """
    best = [[i] for i in range(n)]
    nodes = 0
    complete = True

    def search(i, groups):
        nonlocal best, nodes, complete
        if len(groups) >= len(best):
            return
        if i == n:
            best = [list(g) for g in groups]
            return
        nodes += 1
        if nodes > max_nodes:
            complete = False
            return
        for g in groups:
            if fits(frozenset(g) | {i}):
                g.append(i)
                search(i + 1, groups)
                g.pop()
        groups.append([i])
        search(i + 1, groups)
        groups.pop()

    search(0, [])
    return best, complete


# -- a plan's inserts -----------------------------------------------------------------------


def _plan_meshes(data, settings, meshes):
    from fingerplan.geometry.mesh import load_body

    out = {}
    for part in data["parts"]:
        if part.get("status") != "gripped":
            continue
        if meshes is not None and part["name"] in meshes:
            out[part["name"]] = meshes[part["name"]]
            continue
        try:
            out[part["name"]] = load_body(
                part["file"], part.get("body"), units=settings.units, density=settings.density
            ).mesh
        except (FingerplanError, KeyError, TypeError) as error:
            out[part["name"]] = str(getattr(error, "message", error))
    return out


def plan_settings(data: dict) -> Settings:
    """Return the :class:`Settings` a plan.json states (the defaults where it cannot say)."""
    stored = dict(data.get("settings", {}))
    known = {f for f in Settings.__dataclass_fields__}
    try:
        return Settings(**{k: v for k, v in stored.items() if k in known})
    except (FingerplanError, TypeError):
        return Settings()


def design_inserts(
    plan,
    meshes=None,
    *,
    kit=None,
    gripper=None,
    settings: Settings | None = None,
    where_needed: bool = False,
    designed: dict | None = None,
) -> InsertDesign:
    """Design the inserts of an existing plan.

    Parameters
    ----------
    plan : dict or path of a plan.json
    meshes : dict, optional
        ``{part name: trimesh.Trimesh}`` in file coordinates, mm; by default each part's
        file is read.
    kit : Kit or str, optional
        The kit with its insert blank; by default the plan's kit.
    gripper : Gripper or str, optional
        By default the plan's gripper.
    settings : Settings, optional
        By default the plan's own.
    where_needed : bool
        Only for the parts whose pad grasp needs more than ``settings.insert_margin`` of
        the gripper's largest force, and only where the insert holds them with less force
        than the pads (the others keep their pads, with the reason); by default for every
        gripped part. A part gripped by inserts only (grasp kind ``"insert"``) always gets
        them, without a force limit.
    designed : dict, optional
        ``{name: PartInsert}``: parts' own insert pairs already designed at their grasp
        (the insert-only parts, as the planner found them); the others are designed here.

    Returns
    -------
    InsertDesign

    Raises
    ------
    InputError
        If the plan cannot be read or its kit declares no insert.
    """
    start = time.perf_counter()
    data = _read_plan(plan)
    settings = settings or plan_settings(data)
    kit = load_kit(kit or data["kit"].get("file") or data["kit"]["name"])
    gripper = load_gripper(gripper or data["gripper"].get("file") or data["gripper"]["name"])
    if kit.tip.insert is None:
        raise InputError(
            f"kit {kit.name}'s fingertip {kit.tip.name} declares no insert: add a [tip.insert] "
            "table to the kit file",
            "kit",
        )
    meshes = _plan_meshes(data, settings, meshes)
    by_config = {c["id"]: c for c in data["configurations"]}
    report, inserts, groups = {}, [], {}
    for cid, config in by_config.items():
        frames = configuration_frames(kit, config["right"])
        solo = []
        for name in config["parts"]:
            part = next(p for p in data["parts"] if p["name"] == name)
            only = part["grasp"].get("kind") == "insert"
            pad_force = part["grasp"].get("required_force")
            pad_force = float("inf") if pad_force is None or only else float(pad_force)
            limit = settings.insert_margin * gripper.force_max
            if only and designed and name in designed:
                solo.append(designed[name])
                continue
            if where_needed and pad_force <= limit:
                report[name] = _pads(
                    cid,
                    f"its pads hold it with {pad_force:.1f} N, within {settings.insert_margin:g} "
                    f"of the gripper's {gripper.force_max:g} N",
                )
                continue
            mesh = meshes.get(name)
            if isinstance(mesh, str) or mesh is None:
                report[name] = _pads(cid, f"the part file cannot be read: {mesh}")
                continue
            # An insert-only part is placed from where its bare pads would stand.
            at = part["grasp"]["bare_pads"] if only else part
            result = design_part_insert(
                name,
                mesh,
                part["part_to_gripper"],
                part["pose"],
                float(at["jaw_x"]),
                float(at["pre_grasp_jaw_x"]),
                float(part["grasp"]["width"]),
                frames,
                kit,
                gripper,
                settings,
                mass=float(part["mass"]),
                center_of_mass=part["center_of_mass"],
                torque_scale=float(part["grasp"]["torque_scale"]),
            )
            if where_needed and not only:
                result = replace(result, force_limit=IMPROVEMENT * pad_force)
            if (
                result.ok
                and result.quality is not None
                and result.quality.required_force >= result.force_limit
            ):
                report[name] = _pads(
                    cid,
                    f"an insert would need {result.quality.required_force:.1f} N, less than 1% "
                    "below "
                    f"its pads' {pad_force:.1f} N",
                )
            elif result.ok:
                solo.append(result)
            else:
                report[name] = _pads(cid, result.reason)
        if not solo:
            groups[cid] = {"pairs": 0, "proven": True}
            continue
        kills = _kills(solo, settings.contact_tolerance)
        sharing = _Sharing(solo, kills, gripper, settings)
        partition, proven = fewest_groups(len(solo), sharing.fits)
        pairs = _cut_pairs(cid, partition, solo, frames, kit, gripper, settings, report)
        inserts += pairs
        groups[cid] = {"pairs": len(pairs) // 2, "proven": bool(proven)}
    return InsertDesign(tuple(inserts), report, groups, time.perf_counter() - start)


def plan_inserts(plan: Plan, stages=None) -> Plan:
    """Return a plan with the inserts its settings ask for (``settings.inserts``).

    ``never`` returns the plan unchanged. ``always`` designs inserts for every gripped
    part, ``where-needed`` for the parts its pads hold with less margin than
    ``settings.insert_margin`` (:func:`design_inserts`). The configurations and the parts'
    pad grips stay as the cover chose them: each configuration gets the fewest insert pairs
    that serve the parts given inserts, and a part an insert cannot serve keeps its pads,
    with the reason. The STL files are named ``insert-<id>.stl`` and are written beside the
    plan.json (:func:`fingerplan.outputs.write_insert_stls`).

    Given the parts' stages, the parts the pads leave ungripped are first tried with
    inserts on the plan's configurations (:mod:`fingerplan.insert_grasps`); those an
    insert grasp holds are gripped with it (grasp kind ``"insert"``) and share the
    configuration's insert pairs like the others.

    Parameters
    ----------
    plan : Plan
    stages : sequence of PartGrasps, optional
        The parts' stages in the plan's part order (without them, no part is added).

    Returns
    -------
    Plan
    """
    from dataclasses import replace

    mode = plan.settings.inserts
    if mode == "never" or not plan.configurations:
        return plan
    if plan.kit.tip.insert is None:
        raise InputError(
            f"--inserts {mode}: kit {plan.kit.name}'s fingertip {plan.kit.tip.name} declares "
            "no insert: add a [tip.insert] table to the kit file",
            "--inserts",
        )
    from fingerplan.insert_grasps import insert_grips, with_insert_grips, with_pair_quality

    start = time.perf_counter()
    chosen: dict = {}
    tried: dict = {}
    searched: dict = {}
    if stages is None:
        pass
    elif plan.settings.simulate == "reject":
        # reject keeps the grasps that hold in simulation, which models the flat pads only
        tried = {
            p.name: "not tried: --simulate reject keeps only grasps that hold in simulation, "
            "and the simulator models the kit's flat pads"
            for p in plan.parts
            if p.status == PartStatus.UNGRIPPABLE
        }
    else:
        chosen, tried, searched = insert_grips(plan, stages)
    pads_plan = plan
    while True:
        plan = with_insert_grips(pads_plan, stages, chosen, tried)
        design = _design_for(plan, mode, {n: f.design for n, f in chosen.items()})
        lost = [
            n for n in chosen if design.parts.get(n) is None or design.parts[n].status != "insert"
        ]
        if not lost:
            break
        for name in lost:  # its own pair failed after all: it stays ungripped, with the reason
            outcome = design.parts.get(name)
            tried[name] = outcome.reason if outcome is not None else "no insert pair serves it"
            del chosen[name]
    if chosen:
        plan = with_pair_quality(plan, design)
    named = tuple(_with_file(i, f"insert-{i.id}.stl") for i in design.inserts)
    design = InsertDesign(named, design.parts, design.groups, time.perf_counter() - start)
    timings = {**plan.timings, "inserts": design.seconds}
    if searched:
        timings["insert_grasps"] = sum(searched.values())
    return replace(plan, inserts=design, timings=timings)


def _design_for(plan: Plan, mode: str, designed: dict) -> InsertDesign:
    meshes = {}
    for part in plan.parts:
        view = plan.scenes.get(part.name)
        if part.grip is None or view is None:
            continue
        gripper_to_file = np.linalg.inv(part.grip.part_to_gripper)
        vertices = trimesh.transform_points(view["vertices"], gripper_to_file)
        meshes[part.name] = trimesh.Trimesh(vertices, view["faces"], process=False)
    return design_inserts(
        plan.to_dict(timings=False),
        meshes,
        kit=plan.kit,
        gripper=plan.gripper,
        settings=plan.settings,
        where_needed=mode == "where-needed",
        designed=designed,
    )


def _pads(configuration, reason) -> InsertOutcome:
    return InsertOutcome("pads", configuration, None, reason)


def _cut_pairs(cid, partition, solo, frames, kit, gripper, settings, report) -> list:
    """Cut each group's insert pair and measure every part on it.

    A part that fails on its group's pair goes to a pair of its own (its solo pair).
    """
    spec = kit.tip.insert
    holes = ig.keepouts_in_insert(kit.tip)
    out = []
    queue = [list(g) for g in partition]
    number = 0
    while queue:
        group = queue.pop(0)
        shaped, results = _cut_group(group, solo, spec, holes, gripper, settings)
        if not isinstance(shaped, str):
            # The printable solids: where one cannot be built (a failed boolean), the
            # group's parts keep their pads, with the reason.
            try:
                for k in range(2):
                    shaped[k].mesh  # noqa: B018 (builds the solid)
            except ValueError as error:
                reason = f"the {FINGERS[k]} insert cannot be built: {error}"
                results = {j: reason for j in group}
                if len(group) > 1:
                    queue = [[j] for j in group] + queue
                    continue
        failed = [j for j, r in results.items() if isinstance(r, str)]
        if failed and len(group) > 1:
            keep = [j for j in group if j not in failed]
            queue = [keep] + [[j] for j in failed] + queue
            continue
        number += 1
        pair = f"{cid}-{number}"
        for j, r in results.items():
            name = solo[j].name
            if isinstance(r, str):
                report[name] = _pads(cid, r)
            else:
                report[name] = InsertOutcome("insert", cid, pair, "")
        served = [j for j, r in results.items() if not isinstance(r, str)]
        if not served or isinstance(shaped, str):
            continue
        for k, finger in enumerate(FINGERS):
            entries = []
            for j in served:
                part, (patches, quality) = solo[j], results[j]
                tip_to_gripper = part.grasp.insert_to_gripper[k] @ np.linalg.inv(
                    frames.insert_to_tip
                )
                insert_to_gripper = part.grasp.insert_to_gripper[k]
                pick = np.flatnonzero(quality.contacts.side == k)
                rest_to_gripper = part.rest_to_gripper
                entries.append(
                    ServedPart(
                        part=part.name,
                        tip_to_gripper=tip_to_gripper,
                        insert_to_gripper=insert_to_gripper,
                        jaw_x=part.grasp.jaw_x,
                        pre_grasp_jaw_x=part.grasp.pre_grasp_jaw_x,
                        depth=part.grasp.depth,
                        contact_area=patches[k].area,
                        contact_points=trimesh.transform_points(
                            quality.contacts.points[pick], rest_to_gripper
                        ),
                        contact_normals=quality.contacts.normals[pick] @ rest_to_gripper[:3, :3].T,
                        quality=quality,
                    )
                )
            mesh = shaped[k].mesh.copy()
            mesh.apply_transform(frames.insert_to_tip)
            out.append(
                Insert(
                    id=f"{pair}-{finger}",
                    pair=pair,
                    configuration=cid,
                    finger=finger,
                    mesh=mesh,
                    volume=shaped[k].volume,
                    mass=shaped[k].mass,
                    insert_to_tip=frames.insert_to_tip,
                    parts=tuple(solo[j].name for j in served),
                    served=tuple(entries),
                )
            )
    return out


def _cut_group(group, solo, spec, holes, gripper, settings):
    if len(group) == 1:
        part = solo[group[0]]
        return list(part.inserts), {group[0]: (list(part.patches), part.quality)}
    shaped = []
    for k in range(2):
        solid = ig.shape_insert(spec, holes, [solo[j].imprints.imprints[k] for j in group])
        if isinstance(solid, str):
            return solid, {j: f"the shared insert: {solid}" for j in group}
        shaped.append(solid)
    results = {}
    for j in group:
        part = solo[j]
        patches = [
            ig.contact_patch(shaped[k], part.imprints.imprints[k], spec, settings.contact_tolerance)
            for k in range(2)
        ]
        quality = _rate(patches, part.grasp, part, gripper, settings)
        if not isinstance(quality, str) and quality.required_force >= part.force_limit:
            quality = "on the shared insert it needs no less force than on its pads"
        results[j] = quality if isinstance(quality, str) else (patches, quality)
    return shaped, results


def _read_plan(plan) -> dict:
    if isinstance(plan, dict):
        return plan
    if hasattr(plan, "to_dict"):
        return plan.to_dict()
    path = Path(plan)
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise InputError(f"cannot read the plan: {error.strerror}", str(path)) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"not a plan.json: {error}", str(path)) from None
    for key in ("kit", "gripper", "parts", "configurations"):
        if not isinstance(data, dict) or key not in data:
            raise InputError(f"not a plan.json: it has no '{key}'", str(path))
    return data


def write_inserts(design: InsertDesign, plan, out_dir) -> dict:
    """Write one STL per insert and the plan.json with its ``inserts`` into a directory.

    Returns
    -------
    dict
        ``{"plan": path, "stls": [paths]}``.
    """
    from fingerplan.outputs import atomic_write
    from fingerplan.plan import inserts_json, plan_json

    out = Path(out_dir)
    data = dict(_read_plan(plan))
    stls, written = [], []
    for insert in design.inserts:
        name = f"insert-{insert.id}.stl"
        stls.append(atomic_write(out / name, insert.mesh.export(file_type="stl")))
        written.append(_with_file(insert, name))
    design = InsertDesign(tuple(written), design.parts, design.groups, design.seconds)
    data.update(inserts_json(design))
    path = atomic_write(out / "plan.json", plan_json(data))
    return {"plan": path, "stls": stls, "design": design}


def _with_file(insert: Insert, name: str) -> Insert:
    return _replace(insert, file=name)


# -- checks ---------------------------------------------------------------------------------


def check_inserts(plan, meshes=None, directory=None, samples: int = 5, edge: float = 1.0) -> list:
    """Re-check a plan's inserts without the designer, the solvers or FCL.

    Per insert: its STL is a watertight solid of the stated volume that stays inside the
    kit's blank, leaves every fastening hole with its wall, and keeps the wall behind the
    shaped surface; per part it serves: the part (read from its file) does not enter the
    insert at the grasp, during the closing from the pre-grasp opening or during the
    descent (sampled surface points, trimesh containment), and every stored contact lies on
    both surfaces within the contact tolerance.

    Parameters
    ----------
    plan : dict or path of a plan.json with ``inserts``
    meshes : dict, optional
        ``{part name: trimesh.Trimesh}`` in file coordinates, mm.
    directory : path, optional
        Where the STLs are; by default beside the plan.json.
    samples : int
        Positions sampled along the closing (three times as many along the descent).
    edge : float
        Spacing of the surface samples, mm.

    Returns
    -------
    list of str
        The problems found; empty when the inserts are sound.
    """
    data = _read_plan(plan)
    base = (
        Path(directory)
        if directory
        else (Path(plan).parent if not isinstance(plan, dict) else Path("."))
    )
    settings = plan_settings(data)
    tolerance = settings.contact_tolerance + 1e-6
    problems = []
    try:
        kit = load_kit(data["kit"].get("file") or data["kit"]["name"])
    except FingerplanError as error:
        return [str(error)]
    spec = kit.tip.insert
    if spec is None:
        return (
            ["the plan has inserts, but its kit declares no insert blank"]
            if data.get("inserts")
            else []
        )
    parts = {p["name"]: p for p in data["parts"]}
    configs = {c["id"]: c for c in data["configurations"]}
    loaded = _plan_meshes(data, settings, meshes)
    lo, hi = ig.blank_box(spec)
    holes = ig.keepouts_in_insert(kit.tip)
    for entry in data.get("inserts", []):
        where = f"insert {entry.get('id')}"
        path = base / entry.get("file", "")
        if not path.is_file():
            problems.append(f"{where}: its STL {path} is not there")
            continue
        try:
            mesh = trimesh.load_mesh(path, file_type="stl", process=True)
        except (OSError, ValueError) as error:
            problems.append(f"{where}: cannot read {path}: {error}")
            continue
        if not mesh.is_watertight or not mesh.is_volume:
            problems.append(f"{where}: the STL is not a watertight solid")
            continue
        if abs(mesh.volume - float(entry["volume"])) > 1e-3 * max(1.0, float(entry["volume"])):
            problems.append(f"{where}: volume {mesh.volume:.3f} mm^3, plan says {entry['volume']}")
        insert_to_tip = np.asarray(entry["insert_to_tip"], float)
        local = ig.to_trimesh(ig.to_manifold(mesh.vertices, mesh.faces))
        local.apply_transform(np.linalg.inv(insert_to_tip))
        problems += _check_solid(where, local, spec, holes, lo, hi)
        config = configs.get(entry.get("configuration"))
        if config is None or entry.get("finger") not in FINGERS:
            problems.append(f"{where}: unknown configuration or finger")
            continue
        frames = configuration_frames(kit, config["right"])
        if not np.allclose(insert_to_tip, frames.insert_to_tip, atol=1e-6):
            problems.append(f"{where}: insert_to_tip is not the kit's pad frame")
        for served in entry.get("served", []):
            name = served["part"]
            if name not in entry.get("parts", []):
                problems.append(f"{where}: serves {name} without listing it")
            if name not in parts or parts[name].get("configuration") != entry["configuration"]:
                problems.append(f"{where}: serves {name}, which its configuration does not grip")
                continue
            part_mesh = loaded.get(name)
            if isinstance(part_mesh, str) or part_mesh is None:
                continue
            problems += _check_motion(
                where,
                local,
                part_mesh,
                parts[name],
                served,
                frames,
                entry["finger"],
                tolerance,
                samples,
                edge,
            )
    return problems


def _check_solid(where, local, spec, holes, lo, hi) -> list:
    problems = []
    tol = 1e-4
    if np.any(local.bounds[0] < lo - tol) or np.any(local.bounds[1] > hi + tol):
        problems.append(f"{where}: the insert leaves its blank")
    # Probe points: on each hole's wall cylinder and in the wall behind the shaped surface
    # the insert must be solid; in each hole it must be empty. One winding-number query.
    probes, labels, solid = [], [], []
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    for i, (x, y, radius, depth) in enumerate(holes):
        rings = []
        for r in (radius + 0.05, radius + spec.min_wall - 0.05):
            for z in np.linspace(0.05, min(depth + spec.min_wall, spec.thickness) - 0.05, 5):
                rings.append(
                    np.stack([x + r * np.cos(angles), y + r * np.sin(angles), np.full(16, z)], 1)
                )
        wall = np.vstack(rings)
        wall = wall[np.all((wall > lo + 0.02) & (wall < hi - 0.02), axis=1)]
        probes.append(wall)
        labels.append(f"{where}: fastening hole {i} does not keep its wall")
        solid.append(True)
        probes.append(
            np.stack(
                [
                    x + 0.5 * radius * np.cos(angles),
                    y + 0.5 * radius * np.sin(angles),
                    np.full(16, depth / 2),
                ],
                1,
            )
        )
        labels.append(f"{where}: fastening hole {i} is not open")
        solid.append(False)
    if spec.min_wall > 0:
        grid = np.stack(
            np.meshgrid(
                np.linspace(lo[0] + 0.05, hi[0] - 0.05, 13),
                np.linspace(lo[1] + 0.05, hi[1] - 0.05, 13),
                [0.05, spec.min_wall - 0.05],
                indexing="ij",
            ),
            -1,
        ).reshape(-1, 3)
        clear = np.ones(len(grid), dtype=bool)
        for x, y, radius, _depth in holes:
            clear &= np.hypot(grid[:, 0] - x, grid[:, 1] - y) > radius + 0.05
        probes.append(grid[clear])
        labels.append(
            f"{where}: the wall behind the shaped surface is thinner than {spec.min_wall:g} mm"
        )
        solid.append(True)
    if not probes:
        return problems
    sizes = [len(p) for p in probes]
    found = np.split(ig.inside(local, np.vstack(probes)), np.cumsum(sizes)[:-1])
    for hits, label, must in zip(found, labels, solid, strict=True):
        if len(hits) and (not hits.all() if must else hits.any()):
            problems.append(label)
    return problems


def _check_motion(
    where, local, part_mesh, part, served, frames, finger, tolerance, samples, edge
) -> list:
    problems = []
    name = served["part"]
    k = FINGERS.index(finger)
    jaw, pre = float(served["jaw_x"]), float(served["pre_grasp_jaw_x"])
    tip_to_gripper = np.asarray(served["tip_to_gripper"], float)
    expected = frames.insert_to_gripper(jaw)[k] @ np.linalg.inv(frames.insert_to_tip)
    if not np.allclose(tip_to_gripper, expected, atol=1e-4):
        problems.append(f"{where}: {name}: its pose is not the kinematics' at jaw {jaw}")
        return problems
    insert_to_gripper = tip_to_gripper @ frames.insert_to_tip
    gripper_to_insert = np.linalg.inv(insert_to_gripper)
    part_to_gripper = np.asarray(part["part_to_gripper"], float)
    vertices = trimesh.transform_points(part_mesh.vertices, gripper_to_insert @ part_to_gripper)
    placed = trimesh.Trimesh(vertices, part_mesh.faces, process=False)
    lo, hi = local.bounds
    closing = np.array([0.0, 0.0, 1.0])  # opening the jaws moves the part along +z_I
    descent = insert_to_gripper[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    reach = float(np.linalg.norm(hi - lo)) + float(np.ptp(vertices, axis=0).max())
    phases = [
        ("at the grasp", np.zeros((1, 3))),
        ("closing", np.outer(np.linspace(0, pre - jaw, samples), closing)),
        ("descent", (pre - jaw) * closing + np.outer(np.linspace(0, reach, 3 * samples), descent)),
    ]
    offsets = np.vstack([o for _phase, o in phases])
    # Surface samples of both solids (seeded, by area, with the vertices): a sample of one
    # inside the other deeper than the contact tolerance is a collision; touching is not.
    # Only the part's faces that some offset brings near the insert are sampled.
    near_lo, near_hi = lo - 1.0 - offsets.max(axis=0), hi + 1.0 - offsets.min(axis=0)
    points = _samples(placed, near_lo, near_hi, edge)
    ins_points = _samples(local, lo - 1.0, hi + 1.0, edge)
    p_lo, p_hi = placed.bounds
    # All offsets at once: one winding-number query per solid.
    into_insert = _entered(local, points, offsets, lo, hi, tolerance)
    into_part = _entered(placed, ins_points, -offsets, p_lo, p_hi, tolerance)
    start = 0
    for phase, phase_offsets in phases:
        stop = start + len(phase_offsets)
        if into_insert[start:stop].any() or into_part[start:stop].any():
            problems.append(f"{where}: {name} enters the insert {phase}")
        start = stop
    # The stored contacts lie on both surfaces.
    for contact in served.get("contacts", []):
        point = trimesh.transform_points(
            np.asarray(contact["point"], float)[None], gripper_to_insert
        )
        on_part, on_insert = ig.surface_distance(placed, point), ig.surface_distance(local, point)
        if on_part[0] > 1e-3 or on_insert[0] > tolerance:
            problems.append(f"{where}: {name}: a contact does not lie on both surfaces")
            break
    return problems


MAX_CHECK_SAMPLES = 20_000
"""Most surface samples the re-check draws from one solid."""


def _samples(mesh: trimesh.Trimesh, lo, hi, edge: float) -> np.ndarray:
    """Seeded area-weighted samples (one per ``edge^2``) and vertices of faces in a box.

    Of a mesh finer than the samples, as many of its vertices as samples (seeded).
    """
    triangles = mesh.triangles
    keep = np.all((triangles.max(axis=1) >= lo) & (triangles.min(axis=1) <= hi), axis=1)
    if not keep.any():
        return np.zeros((0, 3))
    sub = mesh.submesh([np.flatnonzero(keep)], append=True)
    assert isinstance(sub, trimesh.Trimesh)
    count = int(min(MAX_CHECK_SAMPLES, max(1, np.ceil(sub.area / edge**2))))
    points, _faces = trimesh.sample.sample_surface(sub, count, seed=0)
    vertices = np.asarray(sub.vertices)
    if len(vertices) > count:  # a fine mesh: as many of its vertices as samples
        vertices = vertices[np.random.default_rng(0).choice(len(vertices), count, replace=False)]
    return np.vstack([points, vertices])


def _entered(solid: trimesh.Trimesh, points, offsets, lo, hi, tolerance: float) -> np.ndarray:
    """Which offsets move any point inside a solid deeper than the tolerance, (m,) bool."""
    moved = points[None, :, :] + offsets[:, None, :]
    near = np.all((moved > lo) & (moved < hi), axis=2)
    out = np.zeros(len(offsets), dtype=bool)
    if not near.any():
        return out
    which, index = np.nonzero(near)
    candidates = moved[which, index]
    inner = ig.inside(solid, candidates)
    if not inner.any():
        return out
    deep = ig.surface_distance(solid, candidates[inner]) > tolerance
    out[np.unique(which[inner][deep])] = True
    return out
