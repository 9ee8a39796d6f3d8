"""Insert grasps for the parts flat pads cannot hold, on the plan's own configurations.

A part that ends its pad stages ungripped (no pad grasp, none that holds within the
gripper's force, or none a configuration of the plan reaches) may still be held by
fingertip inserts shaped to it (``settings.inserts`` ``where-needed`` or ``always``). After
the pad cover, each such part is tried on the plan's configurations, in setup order, so it
costs no further configuration:

1. **Where the jaws meet it.** The part keeps its resting pose. For grasp axes along the
   resting frame's x and y (:data:`SLICE_ANGLES_DEG`) and a few heights
   (:func:`slice_heights`: the centre of mass's first, then heights spread over the part
   from the lowest the fingertip and the blank clear the table), the bare pads are placed
   on the part's extremes within the blank's reach of that height
   (:func:`~fingerplan.inserts.slice_grasp`).
2. **The finger modules.** The insert grasp stands the jaws ``t - d`` further open than the
   bare pads (``t`` the blank's thickness, ``d`` the depth the part sits in it). The
   configuration is placed at that jaw with the pads' own object-dependent checks
   (:func:`~fingerplan.geometry.placement.place_part`: stroke, table without sliding the
   part, housing, the fingers meeting, the jaw moments, and FCL sweeps of every module
   during the descent at the insert's pre-grasp opening and the closing); the blank, on
   both fingers, must keep the table clearance too.
3. **The inserts.** :func:`~fingerplan.inserts.design_part_insert` shapes the part's own
   insert pair there, measures its contact patches and checks that the gripper holds the
   part on them (epsilon bracket and conic holding check).

Of the configurations that hold the part, the one where it scores the highest utility is
taken (its configuration's criteria at the insert grasp: finger length and cycle time from
that placement, the configuration's modules and projection, and the flexibility of the
configuration with the part added, which also lifts its other parts' flexibility). The
assignment is greedy, part by part in input order; the insert pairs per configuration are
then the fewest that serve all its insert parts (:func:`~fingerplan.inserts.design_inserts`).
A part that no configuration holds with inserts stays ungripped, its reason saying why.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np
import trimesh

from fingerplan.geometry import inserts as ig
from fingerplan.geometry.grasps import Contacts
from fingerplan.geometry.kinematics import Chains, finger_boxes, mirror_x
from fingerplan.geometry.placement import PLACEMENT_RULES, PLACEMENT_TEXT, GraspFrame
from fingerplan.inserts import PartInsert
from fingerplan.model import PartStatus, Settings
from fingerplan.model.utility import CRITERIA, ScoreRanges, flexibility_levels
from fingerplan.pipeline import place
from fingerplan.results import (
    Grip,
    ModuleBox,
    Pad,
    PlacedGrasp,
    Plan,
    UtilityScores,
)

__all__ = [
    "SLICE_HEIGHTS",
    "SLICE_ANGLES_DEG",
    "InsertGrip",
    "slice_heights",
    "insert_grip",
    "insert_grips",
    "with_insert_grips",
    "with_pair_quality",
    "check_insert_grasp",
    "lowest_height",
    "file_mesh",
]

log = logging.getLogger(__name__)

SLICE_HEIGHTS = 5
"""Grasp heights tried per grasp axis and configuration."""

SLICE_ANGLES_DEG = (0.0, 90.0)
"""Grasp axes tried: the resting frame's x turned by these angles about the vertical."""

_FLEX = CRITERIA.index("flexibility")


@dataclass(frozen=True, eq=False, slots=True)
class InsertGrip:
    """A part held by inserts on one configuration of a plan.

    Attributes
    ----------
    config : str
        The configuration's id.
    chain : int
        Its row in the plan's chains.
    design : PartInsert
        The part's own insert pair, its grasp and quality.
    rest_to_gripper : (4, 4) float
        Resting frame -> G at the insert grasp.
    height, angle : float
        Grasp height above the table, mm, and the grasp axis's turn about the vertical, deg.
    slice_jaw_x, slice_pre_grasp_jaw_x : float
        Where the bare pads would touch the part's extremes, and their pre-grasp opening, mm
        (the insert grasp is placed from these).
    width : float
        The part's width between its extremes along the grasp axis there, mm.
    table_z : float
        The table plane in G, mm.
    scores : (6,) int
        Utility levels in criteria order (flexibility set for the configuration with it).
    seconds : float
    """

    config: str
    chain: int
    design: PartInsert
    rest_to_gripper: np.ndarray
    height: float
    angle: float
    slice_jaw_x: float
    slice_pre_grasp_jaw_x: float
    width: float
    table_z: float
    scores: np.ndarray
    seconds: float


def _in_file_frame(contacts: Contacts, rest_to_file: np.ndarray) -> Contacts:
    """Return contacts given in the resting frame in the part file's frame."""
    return replace(
        contacts,
        points=trimesh.transform_points(contacts.points, rest_to_file),
        normals=np.asarray(contacts.normals) @ rest_to_file[:3, :3].T,
    )


def _turn(angle_deg: float) -> np.ndarray:
    return trimesh.transformations.rotation_matrix(np.radians(angle_deg), [0.0, 0.0, 1.0])


def lowest_height(chains: Chains, frames: ig.InsertFrames, spec, settings: Settings) -> float:
    """Return the lowest grasp height at which the fingertip and the blank clear the table, mm.

    With the part not slid up the pads: the table lies ``height`` below the pad centre.
    """
    pad_z = float(chains.pad_center[0, 2])
    corners = ig.blank_corners(spec)
    blank_z = max(
        float(trimesh.transform_points(corners, pose)[:, 2].max())
        for pose in frames.insert_to_gripper(0.0)
    )
    return max(float(chains.reach[0]), blank_z) - pad_z + settings.table_clearance


def slice_heights(top: float, center: float, lowest: float, count: int = SLICE_HEIGHTS) -> list:
    """Heights to try an insert grasp at: the centre of mass's first, then spread, mm.

    Parameters
    ----------
    top : float
        The part's height above the table.
    center : float
        Its centre of mass's height.
    lowest : float
        The lowest height the fingers clear the table at (:func:`lowest_height`).
    count : int

    Returns
    -------
    list of float
        Within ``[lowest, top)``, nearest the centre of mass first; empty if none is.
    """
    if lowest >= top:
        return []
    first = float(np.clip(center, lowest, top - 1e-3))
    spread = np.linspace(lowest, top, count + 1)[:-1] + (top - lowest) / (2 * count)
    out = [first]
    for h in sorted(spread, key=lambda h: abs(h - first)):
        if all(abs(h - o) > 0.5 for o in out):
            out.append(float(h))
    return out[:count]


def _place(one: Chains, vertices, faces, grasp, jaw, pre, com, mass, gripper, settings):
    """Run the pads' object-dependent checks on a configuration with its jaw at ``jaw``."""
    pad = one.pad_center[0]
    width = 2.0 * (jaw + pad[0])
    points = np.array(
        [
            [grasp["center"][0] + 0.5, grasp["center"][1], grasp["height"]],
            [grasp["center"][0] - 0.5, grasp["center"][1], grasp["height"]],
        ]
    )
    frame = GraspFrame.build(vertices, faces, points, [1.0, 0.0, 0.0], width, com, mass)
    # The open fingers stand at the insert grasp's pre-grasp opening.
    frame = replace(frame, half_extent=float(pre + pad[0] - settings.pre_grasp_margin))
    return place(
        one,
        frame,
        gripper,
        settings,
        collide=True,
        slide_ok=lambda slides: np.zeros(len(slides), dtype=bool),
    )


def _refusal(placed) -> str:
    code = int(placed.reason[0])
    return PLACEMENT_TEXT[PLACEMENT_RULES[code - 1]] if code else ""


def insert_grip(
    stage,
    config,
    chains: Chains,
    kit,
    gripper,
    settings: Settings,
    ranges: ScoreRanges,
    flex: int,
    file_mesh: trimesh.Trimesh,
):
    """Find an insert grasp of a part on one configuration.

    Parameters
    ----------
    stage : PartGrasps
        The part's stage (resting pose, mesh in the resting frame, mass).
    config : PlannedConfiguration
    chains : Chains
        The plan's chains.
    kit, gripper : records
    settings : Settings
    ranges : ScoreRanges
    flex : int
        The flexibility level of the configuration with the part added.
    file_mesh : trimesh.Trimesh
        The part in its file's coordinates, mm.

    Returns
    -------
    InsertGrip, or why there is none (str)
    """
    from fingerplan.inserts import configuration_frames, design_part_insert, slice_grasp

    start = time.perf_counter()
    spec = kit.tip.insert
    one = chains.subset([config.chain])
    frames = configuration_frames(kit, config.configuration.right_modules)
    reach = float(np.max(spec.size[:2])) / 2
    com_rest = stage.center_of_mass_rest
    lowest = lowest_height(one, frames, spec, settings)
    top = float(stage.vertices[:, 2].max())
    heights = slice_heights(top, float(com_rest[2]), lowest)
    if not heights:
        return f"the part is lower than the {lowest:.1f} mm its inserts need above the table"
    why = "no grasp height was tried"
    pad = one.pad_center[0]
    for angle in SLICE_ANGLES_DEG:
        turn = _turn(angle)
        vertices = trimesh.transform_points(stage.vertices, turn)
        com = trimesh.transform_points(com_rest[None], turn)[0]
        mesh_rest = trimesh.Trimesh(vertices, stage.faces, process=False)
        for height in heights:
            grasp = slice_grasp(
                mesh_rest, height, one, gripper, reach, margin=settings.pre_grasp_margin
            )
            if isinstance(grasp, str):
                why = grasp
                continue
            # The grasp centre in the turned resting frame: it sits on the pads' centre line.
            gripper_to_rest = np.linalg.inv(grasp["part_to_gripper"])
            center = trimesh.transform_points([[0.0, pad[1], pad[2]]], gripper_to_rest)[0]
            where = {"center": center, "height": height}
            deepest = grasp["jaw_x"] + spec.thickness - ig.max_depth(spec, grasp["width"])
            placed = _place(
                one,
                vertices,
                stage.faces,
                where,
                deepest,
                grasp["pre_grasp_jaw_x"],
                com,
                stage.mass,
                gripper,
                settings,
            )
            if placed.reason[0] and PLACEMENT_RULES[placed.reason[0] - 1] not in (
                "descent",
                "closing",
            ):
                why = _refusal(placed)
                continue
            rest_to_gripper = grasp["part_to_gripper"] @ turn
            part_to_gripper = rest_to_gripper @ stage.pose.part_to_rest
            design = design_part_insert(
                stage.name,
                file_mesh,
                part_to_gripper,
                stage.pose.part_to_rest,
                grasp["jaw_x"],
                grasp["pre_grasp_jaw_x"],
                grasp["width"],
                frames,
                kit,
                gripper,
                settings,
                mass=stage.mass,
                center_of_mass=com_rest,
                torque_scale=stage.torque_scale,
            )
            if not design.ok or design.grasp is None or design.quality is None:
                why = design.reason
                continue
            jaw, pre = design.grasp.jaw_x, design.grasp.pre_grasp_jaw_x
            placed = _place(
                one, vertices, stage.faces, where, jaw, pre, com, stage.mass, gripper, settings
            )
            if not placed.ok[0]:
                why = _refusal(placed)
                continue
            table_z = float(placed.table_z[0])
            if not _blank_clears_table(design, spec, table_z, settings):
                why = "an insert would reach the table"
                continue
            try:
                for shaped in design.inserts:
                    shaped.mesh  # noqa: B018 (builds the printable solid)
            except ValueError as error:
                why = f"an insert cannot be built: {error}"
                continue
            scores = ranges.scores(
                placed.length_deviation[0],
                1.0,
                one.module_count[0],
                pre - jaw,
                pad[1],
                design.quality.epsilon_lower,
                design.quality.required_force,
            ).reshape(-1)
            scores[_FLEX] = flex
            return InsertGrip(
                config=config.id,
                chain=int(config.chain),
                design=design,
                rest_to_gripper=rest_to_gripper,
                height=float(height),
                angle=float(angle),
                slice_jaw_x=float(grasp["jaw_x"]),
                slice_pre_grasp_jaw_x=float(grasp["pre_grasp_jaw_x"]),
                width=float(grasp["width"]),
                table_z=table_z,
                scores=scores,
                seconds=time.perf_counter() - start,
            )
    return why


def _blank_clears_table(design, spec, table_z: float, settings: Settings) -> bool:
    corners = ig.blank_corners(spec)
    highest = max(
        float(trimesh.transform_points(corners, pose)[:, 2].max())
        for pose in design.grasp.insert_to_gripper
    )
    return highest <= table_z - settings.table_clearance + 1e-9


def _grip(stage, found: InsertGrip, chains: Chains, gripper, settings: Settings):
    """Return the record of how the inserts hold the part, and its scene."""
    design = found.design
    assert design.grasp is not None and design.quality is not None, "a found insert grasp"
    one = chains.subset([found.chain])
    jaw = design.grasp.jaw_x
    right = finger_boxes(one, jaw)[0][: int(one.tip_slot[0]) + 1]
    left = mirror_x(right)
    config = chains.sequences.configuration(found.chain)
    pad = one.pad_center[0]
    rest_to_file = stage.pose.rest_to_part
    gripper_to_rest = np.linalg.inv(found.rest_to_gripper)
    # The grasp points: where the bare pads would touch the part (the slice's extremes).
    bare = found.slice_jaw_x + pad[0]
    points_g = np.array([[bare, pad[1], pad[2]], [-bare, pad[1], pad[2]]])
    points_rest = trimesh.transform_points(points_g, gripper_to_rest)
    normals_rest = np.array([[-1.0, 0, 0], [1.0, 0, 0]]) @ gripper_to_rest[:3, :3].T
    quality = replace(design.quality, force_floor=float(gripper.force_min))
    contacts = _in_file_frame(quality.contacts, rest_to_file)
    grasp = PlacedGrasp(
        kind="insert",
        points=trimesh.transform_points(points_rest, rest_to_file),
        normals=normals_rest @ rest_to_file[:3, :3].T,
        width=found.width,
        slide=0.0,
        contacts=contacts,
        torque_scale=float(stage.torque_scale),
        quality=quality,
        bare_pads={
            "jaw_x": found.slice_jaw_x,
            "pre_grasp_jaw_x": found.slice_pre_grasp_jaw_x,
            "height": found.height,
            "angle": found.angle,
        },
    )
    grip = Grip(
        mass=stage.mass,
        center_of_mass=stage.center_of_mass,
        pose=stage.pose.part_to_rest,
        grasp=grasp,
        part_to_gripper=found.rest_to_gripper @ stage.pose.part_to_rest,
        jaw_x=jaw,
        pre_grasp_jaw_x=design.grasp.pre_grasp_jaw_x,
        table_z=found.table_z,
        pads=(
            Pad("right", np.array([jaw + pad[0], pad[1], pad[2]]), (-1, 0, 0)),
            Pad("left", np.array([-(jaw + pad[0]), pad[1], pad[2]]), (1, 0, 0)),
        ),
        right=tuple(ModuleBox(m, b) for m, b in zip(config.right_modules, right, strict=True)),
        left=tuple(ModuleBox(m, b) for m, b in zip(config.left_modules, left, strict=True)),
        utility=UtilityScores.of(found.scores, settings.weights),
    )
    scene = {
        "vertices": trimesh.transform_points(stage.vertices, found.rest_to_gripper),
        "faces": stage.faces,
        "jaw_x": jaw,
        "table_z": found.table_z,
    }
    return grip, scene


def insert_grips(plan: Plan, stages) -> tuple[dict, dict, dict]:
    """Find insert grasps for the plan's ungripped parts on its configurations.

    Parameters
    ----------
    plan : Plan
        The pad cover.
    stages : sequence of PartGrasps
        The parts' stages, in the plan's part order.

    Returns
    -------
    chosen : dict
        ``{name: InsertGrip}`` of the parts an insert grasp holds (greedy, in part order).
    tried : dict
        ``{name: reason}`` of the parts tried that none holds.
    seconds : dict
        ``{name: seconds}`` spent per part tried.
    """
    chosen: dict = {}
    tried: dict = {}
    seconds: dict = {}
    if not plan.configurations or plan.kit.tip.insert is None:
        return chosen, tried, seconds
    ranges = ScoreRanges.of(plan.gripper, plan.kit, plan.settings.mu)
    levels = flexibility_levels(len(plan.parts))
    counts = {c.id: len(c.parts) for c in plan.configurations}
    for p, part in enumerate(plan.parts):
        stage = stages[p] if p < len(stages) else None
        if (
            part.status != PartStatus.UNGRIPPABLE
            or stage is None
            or stage.name != part.name
            or stage.pose is None
            or stage.vertices is None
        ):
            continue
        t = time.perf_counter()
        mesh = file_mesh(stage)
        best, reasons = None, []
        for config in plan.configurations:
            flex = int(levels[counts[config.id] + 1])
            found = insert_grip(
                stage,
                config,
                plan.chains,
                plan.kit,
                plan.gripper,
                plan.settings,
                ranges,
                flex,
                mesh,
            )
            if isinstance(found, str):
                reasons.append(f"{config.id}: {found}")
                continue
            total = UtilityScores.of(found.scores, plan.settings.weights).total
            if best is None or total > best[0] + 1e-12:
                best = (total, found)
        seconds[part.name] = time.perf_counter() - t
        if best is None:
            tried[part.name] = "; ".join(reasons)
            continue
        chosen[part.name] = best[1]
        counts[best[1].config] += 1
    return chosen, tried, seconds


def file_mesh(stage) -> trimesh.Trimesh:
    """Return a stage's mesh in its file's coordinates, mm."""
    vertices = trimesh.transform_points(stage.vertices, stage.pose.rest_to_part)
    return trimesh.Trimesh(vertices, stage.faces, process=False)


def with_insert_grips(plan: Plan, stages, chosen: dict, tried: dict) -> Plan:
    """Return the plan with the chosen parts gripped by inserts, the others' reasons told.

    The chosen parts are gripped (grasp kind ``"insert"``) and listed by their
    configuration; the flexibility of the configurations that gained parts, and so their
    other parts' utility, and the objective follow. With parts added, the plan's status stays
    the pad cover's and its utility bound is left out (the insert assignment is greedy).
    """
    if not chosen and not tried:
        return plan
    weights = plan.settings.weights
    served = {c.id: list(c.parts) for c in plan.configurations}
    for name, found in chosen.items():
        served[found.config].append(name)
    levels = flexibility_levels(len(plan.parts))
    changed = {
        cid for cid, names in served.items() if len(names) != len(plan.configuration(cid).parts)
    }
    parts, scenes = [], dict(plan.scenes)
    delta = 0.0
    for p, part in enumerate(plan.parts):
        if part.name in chosen:
            found = chosen[part.name]
            grip, scene = _grip(stages[p], found, plan.chains, plan.gripper, plan.settings)
            flex = int(levels[len(served[found.config])])
            scores = np.array(list(grip.utility.scores.values()))
            scores[_FLEX] = flex
            grip = replace(grip, utility=UtilityScores.of(scores, weights))
            scenes[part.name] = scene
            delta += grip.utility.total
            parts.append(
                replace(
                    part,
                    status=PartStatus.GRIPPED,
                    reason="",
                    reasons={},
                    configuration=found.config,
                    grip=grip,
                )
            )
        elif part.name in tried:
            parts.append(replace(part, reason=f"{part.reason}; with inserts: {tried[part.name]}"))
        elif part.grip is not None and part.configuration in changed:
            scores = np.array(list(part.grip.utility.scores.values()))
            scores[_FLEX] = int(levels[len(served[part.configuration])])
            utility = UtilityScores.of(scores, weights)
            delta += utility.total - part.grip.utility.total
            parts.append(replace(part, grip=replace(part.grip, utility=utility)))
        else:
            parts.append(part)
    if not chosen:
        return replace(plan, parts=tuple(parts))
    configurations = tuple(replace(c, parts=tuple(served[c.id])) for c in plan.configurations)
    gripped = plan.objective.gripped + len(chosen)
    total = plan.objective.utility + delta
    objective = replace(
        plan.objective,
        gripped=gripped,
        utility=total,
        mean_utility=total / gripped,
        bound=None,
        gap=None,
    )
    # The status stays the pad cover's (its stages are what was proven); the insert
    # grasps added after it are greedy, and the utility bound no longer applies.
    return replace(
        plan,
        parts=tuple(parts),
        configurations=configurations,
        objective=objective,
        scenes=scenes,
    )


# -- checks ---------------------------------------------------------------------------------


def check_insert_grasp(part: dict, data: dict, kit, pad, settings: Settings) -> list:
    """Re-check a part gripped by inserts only, from plan.json (without the designer).

    The grasp points sit where the bare pads touch the part at ``bare_pads``; the insert
    grasp's jaw stands the blank's thickness less a depth the wall allows further open;
    an insert pair of its configuration serves it at that jaw, and the part's contacts are
    the ones that pair states; the blank stays off the table; and the part's contacts hold
    it at its stated gripping force (the insert holding model, recomputed: the part's
    weight times the safety factor in every axis direction of its resting frame) with an
    epsilon bracket that meets the stated one. The insert solids and the motion against
    them are :func:`~fingerplan.inserts.check_inserts`'s.

    Parameters
    ----------
    part : dict
        The part's plan.json entry (grasp kind ``"insert"``).
    data : dict
        The whole plan.json.
    kit : Kit
    pad : (3,) float
        The right pad's centre relative to the jaw, mm (the configuration's kinematics).
    settings : Settings

    Returns
    -------
    list of str
    """
    from fingerplan.inserts import insert_quality

    where = f"part {part['name']}"
    problems = []
    spec = kit.tip.insert
    grasp = part["grasp"]
    bare = grasp.get("bare_pads")
    if spec is None:
        return [f"{where}: gripped by inserts, but the kit declares no insert blank"]
    if not isinstance(bare, dict):
        return [f"{where}: an insert grasp without its bare_pads"]
    transform = np.asarray(part["part_to_gripper"], float)
    points = trimesh.transform_points(np.asarray(grasp["points"], float), transform)
    x = float(bare["jaw_x"]) + pad[0]
    expect = np.array([[x, pad[1], pad[2]], [-x, pad[1], pad[2]]])
    if not np.allclose(points, expect, atol=1e-3):
        problems.append(f"{where}: the grasp points are not where the bare pads touch")
    jaw = float(part["jaw_x"])
    depth = float(bare["jaw_x"]) + spec.thickness - jaw
    if not -1e-6 <= depth <= ig.max_depth(spec, float(grasp["width"])) + 1e-6:
        problems.append(f"{where}: it would sit {depth:.3f} mm deep in the inserts")
    outcome = next((o for o in data.get("insert_parts", []) if o["part"] == part["name"]), None)
    if outcome is None or outcome.get("status") != "insert":
        return problems + [f"{where}: gripped by inserts, but no insert pair serves it"]
    served = [
        (entry, s)
        for entry in data.get("inserts", [])
        if entry.get("pair") == outcome.get("pair")
        for s in entry.get("served", [])
        if s.get("part") == part["name"]
    ]
    fingers = sorted(entry.get("finger") for entry, _s in served)
    if fingers != ["left", "right"]:
        return problems + [f"{where}: its insert pair {outcome.get('pair')} is not two inserts"]
    stated = []
    table = float(part["table_z"])
    corners = ig.blank_corners(spec)
    for entry, s in served:
        if entry.get("configuration") != part.get("configuration"):
            problems.append(f"{where}: its insert belongs to another configuration")
        if (
            abs(float(s["jaw_x"]) - jaw) > 1e-6
            or abs(float(s["pre_grasp_jaw_x"]) - float(part["pre_grasp_jaw_x"])) > 1e-6
        ):
            problems.append(f"{where}: its insert grasp stands at another jaw than it")
        pose = np.asarray(s["tip_to_gripper"], float) @ np.asarray(entry["insert_to_tip"], float)
        if (
            trimesh.transform_points(corners, pose)[:, 2].max()
            > table - settings.table_clearance + 1e-6
        ):
            problems.append(f"{where}: the {entry['finger']} insert reaches the table")
        stated += [(c["point"], c["normal"]) for c in s.get("contacts", [])]
    contacts = grasp.get("contacts", [])
    gripper_to_file = np.linalg.inv(transform)
    mine = np.array([c["point"] for c in contacts], float).reshape(-1, 3)
    theirs = trimesh.transform_points(
        np.array([p for p, _n in stated], float).reshape(-1, 3), gripper_to_file
    )
    if len(mine) != len(theirs) or not _same_points(mine, theirs):
        return problems + [f"{where}: its contacts are not the ones its inserts state"]
    rest = np.asarray(part["pose"], float)
    normals = np.array([c["normal"] for c in contacts], float) @ rest[:3, :3].T
    mu = np.array([float(c.get("mu", 0.0)) for c in contacts])
    torsion = np.array([float(c.get("torsional_mu", 0.0)) for c in contacts])
    sides = _sides(mine, transform)
    rated = Contacts(trimesh.transform_points(mine, rest), normals, mu, torsion, sides)
    com = trimesh.transform_points(np.asarray(part["center_of_mass"], float)[None], rest)[0]
    force = grasp.get("gripping_force")
    if force is None:
        return problems + [f"{where}: gripped by inserts without a gripping force"]
    quality = insert_quality(
        rated,
        com,
        float(grasp["torque_scale"]),
        float(part["mass"]),
        float(force) * (1 + 1e-6) + 1e-6,
        settings,
    )
    if not quality.holds:
        problems.append(
            f"{where}: its insert contacts do not hold it at the stated {force} N: "
            f"{quality.reason or 'no force closure'}"
        )
    lower, upper = grasp["epsilon"]["lower"], grasp["epsilon"]["upper"]
    if quality.epsilon_upper < lower - 1e-6 or quality.epsilon_lower > upper + 1e-6:
        problems.append(
            f"{where}: its epsilon bracket [{lower}, {upper}] is not the contacts' "
            f"[{quality.epsilon_lower:.6g}, {quality.epsilon_upper:.6g}]"
        )
    return problems


def _same_points(a: np.ndarray, b: np.ndarray, tol: float = 1e-4) -> bool:
    from scipy.spatial import cKDTree

    distance, _index = cKDTree(b).query(a)
    back, _index = cKDTree(a).query(b)
    return bool(distance.max(initial=0.0) <= tol and back.max(initial=0.0) <= tol)


def _sides(points_file: np.ndarray, part_to_gripper: np.ndarray) -> np.ndarray:
    """Return the finger (0 right, 1 left) of each contact: the side of the jaw axis it lies on."""
    x = trimesh.transform_points(points_file, part_to_gripper)[:, 0]
    return (x < 0).astype(np.int64)


def with_pair_quality(plan: Plan, design) -> Plan:
    """Return the plan with each insert-only part's grasp rated on its final insert pair.

    A part sharing a pair keeps part of its own contact (the shared surface is the lowest of
    its parts'); its grasp in plan.json is the one measured on the pair it is served by.
    """
    served = {s.part: s.quality for insert in design.inserts for s in insert.served}
    ranges = ScoreRanges.of(plan.gripper, plan.kit, plan.settings.mu)
    parts, delta = [], 0.0
    for part in plan.parts:
        grip = part.grip
        if grip is None or grip.grasp.kind != "insert" or part.name not in served:
            parts.append(part)
            continue
        quality = replace(served[part.name], force_floor=float(plan.gripper.force_min))
        rest_to_file = np.linalg.inv(grip.pose)
        contacts = _in_file_frame(quality.contacts, rest_to_file)
        grasp = replace(grip.grasp, contacts=contacts, quality=quality)
        utility = grip.utility
        if "grasp_quality" in CRITERIA:  # its level follows the grasp rated on the pair
            scores = np.array(list(utility.scores.values()))
            scores[CRITERIA.index("grasp_quality")] = int(
                ranges.quality(quality.epsilon_lower, quality.required_force)
            )
            utility = UtilityScores.of(scores, plan.settings.weights)
            delta += utility.total - grip.utility.total
        parts.append(replace(part, grip=replace(grip, grasp=grasp, utility=utility)))
    objective = plan.objective
    if delta:
        total = objective.utility + delta
        objective = replace(objective, utility=total, mean_utility=total / objective.gripped)
    return replace(plan, parts=tuple(parts), objective=objective)
