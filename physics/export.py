"""Export a planned configuration: the gripper with its fingers as MJCF, URDF or GLB.

One configuration of a plan (``K1``...) with its module sequence, optionally with one of the
parts it grips at its grasp, for a user's own simulator or robot stack. Frames: the gripper
frame G of plan.json (x along the jaws, right jaw at +x, z towards the fingertips), in
metres for MJCF and URDF and millimetres for GLB (as plan.json).

* **MJCF** (built with ``mujoco.MjSpec``, written by ``spec.to_xml()``): a ``gripper``
  body with the housing box; ``jaw_right`` and ``jaw_left`` on slide joints whose
  coordinate is the jaw's opening beyond the closed position (0 .. stroke), kept equal by an
  equality constraint, each driven by a force actuator limited to half the gripping force;
  every module a box geom of the jaw body. With a part: a free body with the part's convex
  pieces (inline mesh vertices), its mass and inertia, at its grasp, and keyframes ``open``
  and ``grasp``.
* **URDF**: ``base_link`` (the housing), prismatic joints ``jaw_right`` and ``jaw_left``
  (the left mimics the right) with the stroke as limits and half the gripping force as
  effort, and every module a link on a fixed joint with its box geometry and the inertia
  of a solid box of ``module_density``. With a part: a ``part`` link on a fixed joint at its
  grasp with its mesh (``part.stl`` beside the URDF).
* **GLB**: the trimesh scene of :func:`fingerplan.geometry.scene.configuration_scene`.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from fingerplan.model import FingerplanError, InputError
from fingerplan.model.constants import GRAVITY

__all__ = ["FORMATS", "ExportError", "Configured", "configured", "export", "gripper_spec"]

FORMATS = ("mjcf", "urdf", "glb")

M_PER_MM = 1e-3
KG_PER_MM3_PER_G_CM3 = 1e-6  # mass in kg of one mm^3 at 1 g/cm^3


class ExportError(InputError):
    """The plan's configuration or part cannot be exported."""


@dataclass(frozen=True, eq=False, slots=True)
class Configured:
    """One configuration of a plan with everything an export needs (mm, N, in G).

    Attributes
    ----------
    id : str
    right_modules, left_modules : tuple of str
    right_boxes, left_boxes : (s, 6) float
        Module boxes with the right jaw at x = 0 (the left jaw mirrored), mm.
    tip_slot : int
    jaw_closed_x, stroke : float
        mm.
    force_max : float
        Gripping force (sum of both jaws), N.
    max_speed : float
        Jaw speed, mm/s.
    housing : (6,) float
    gripper : str
    part : dict or None
        The plan's part entry, if one is exported with it.
    """

    id: str
    right_modules: tuple
    left_modules: tuple
    right_boxes: np.ndarray
    left_boxes: np.ndarray
    tip_slot: int
    jaw_closed_x: float
    stroke: float
    force_max: float
    max_speed: float
    housing: np.ndarray
    gripper: str
    part: dict | None = None

    @property
    def jaw_open_x(self) -> float:
        """Right jaw when fully open, mm."""
        return self.jaw_closed_x + self.stroke


def _record(plan: dict, key: str, load):
    entry = plan.get(key, {})
    for source in (entry.get("file"), entry.get("name")):
        if source:
            try:
                return load(source)
            except FingerplanError:
                continue
    raise ExportError(f"the plan's {key} can be found neither at its file nor by name", key)


def configured(plan: dict, config_id: str, part: str | None = None) -> Configured:
    """Read one configuration (and optionally a part it grips) from a plan.

    Raises
    ------
    ExportError
        For an unknown configuration, a part it does not grip, or a kit that cannot be
        loaded.
    """
    from fingerplan.geometry.kinematics import finger_boxes, forward_kinematics, mirror_x
    from fingerplan.model import Configuration, SequenceSet, load_gripper, load_kit

    configs = {c["id"]: c for c in plan.get("configurations", [])}
    if config_id not in configs:
        known = ", ".join(configs) or "none"
        raise ExportError(f"no configuration {config_id!r}; the plan has {known}", "--config")
    config = configs[config_id]
    kit = _record(plan, "kit", load_kit)
    try:
        gripper = _record(plan, "gripper", load_gripper)
        max_speed = float(gripper.jaw_speed)
    except ExportError:
        gripper, max_speed = None, 0.0
    g = plan.get("gripper", {})
    try:
        chain = forward_kinematics(
            SequenceSet.from_configurations(kit, [Configuration(kit, tuple(config["right"][1:-1]))])
        )
    except (FingerplanError, KeyError, IndexError) as error:
        raise ExportError(f"configuration {config_id} is not one of the kit's: {error}") from None
    tip = int(chain.tip_slot[0])
    right = finger_boxes(chain, 0.0)[0][: tip + 1]
    entry = None
    if part is not None:
        entries = {p["name"]: p for p in plan.get("parts", [])}
        if part not in entries or entries[part].get("configuration") != config_id:
            grips = ", ".join(config.get("parts", [])) or "no part"
            raise ExportError(f"{config_id} does not grip {part!r}; it grips {grips}", "--part")
        entry = entries[part]
    return Configured(
        id=config_id,
        right_modules=tuple(config["right"]),
        left_modules=tuple(config["left"]),
        right_boxes=right,
        left_boxes=mirror_x(right),
        tip_slot=tip,
        jaw_closed_x=float(g.get("jaw_closed_x", getattr(gripper, "jaw_closed_x", 0.0))),
        stroke=float(g.get("stroke", getattr(gripper, "stroke", 0.0))),
        force_max=float(g.get("force_max", getattr(gripper, "force_max", 0.0))),
        max_speed=max_speed,
        housing=np.asarray(g.get("housing", getattr(gripper, "housing", np.zeros(6))), float),
        gripper=str(g.get("name", "gripper")),
        part=entry,
    )


def _box_inertia(size_m, mass) -> np.ndarray:
    x, y, z = size_m
    return mass / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])


def _part_mesh(plan: dict, entry: dict):
    """Return the part entry's cell: mesh (file frame, mm), mass, inertia, grasp pose."""
    from .cell import CellError, read_cell

    try:
        cell = read_cell(plan, entry)
    except CellError as error:
        raise ExportError(error.message, f"part {entry.get('name')}") from None
    return cell


def gripper_spec(
    cfg: Configured,
    plan: dict | None = None,
    *,
    module_density: float = 2.7,
    housing_mass: float | None = None,
) -> mujoco.MjSpec:
    """Build the MJCF model of a configuration (and its part) with ``mujoco.MjSpec``.

    Parameters
    ----------
    cfg : Configured
    plan : dict, optional
        Needed when ``cfg.part`` is set (to read the part file).
    module_density : float
        g/cm^3 of the module boxes (solid) for their mass and inertia.
    housing_mass : float, optional
        kg; default: the housing box at 1.3 g/cm^3 (about a servo-electric gripper's).

    Returns
    -------
    mujoco.MjSpec
    """
    spec = mujoco.MjSpec()
    spec.modelname = f"{cfg.gripper}-{cfg.id}"
    spec.compiler.degree = False
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = 10
    spec.option.gravity = [0.0, 0.0, GRAVITY]  # G's z points from the housing to the fingertips
    world = spec.worldbody
    world.add_light(name="key", pos=[0.15, -0.3, -0.3], dir=[-0.4, 0.8, 0.6])
    base = world.add_body(name="gripper")
    housing = np.asarray(cfg.housing, float) * M_PER_MM
    size = housing[1::2] - housing[::2]
    hmass = housing_mass if housing_mass is not None else float(np.prod(size)) * 1.3e3
    base.add_geom(
        name="housing",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=size / 2,
        pos=(housing[1::2] + housing[::2]) / 2,
        mass=hmass,
        rgba=[0.25, 0.4, 0.7, 1],
    )
    half = cfg.force_max / 2.0
    closed = cfg.jaw_closed_x * M_PER_MM
    for side, sign, boxes, modules in (
        ("right", 1.0, cfg.right_boxes, cfg.right_modules),
        ("left", -1.0, cfg.left_boxes, cfg.left_modules),
    ):
        jaw = base.add_body(name=f"jaw_{side}", pos=[sign * closed, 0.0, 0.0])
        jaw.add_joint(
            name=f"jaw_{side}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[sign, 0.0, 0.0],
            range=[0.0, cfg.stroke * M_PER_MM],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=half / max(cfg.max_speed * M_PER_MM, 1e-3),
            armature=0.1,
        )
        for k, (box, module) in enumerate(zip(boxes, modules, strict=True)):
            b = np.asarray(box, float) * M_PER_MM
            lo, hi = b[::2], b[1::2]
            volume_mm3 = float(np.prod(hi - lo)) / M_PER_MM**3
            jaw.add_geom(
                name=f"{side}/{k}/{module}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=(hi - lo) / 2,
                pos=(lo + hi) / 2,
                mass=volume_mm3 * module_density * KG_PER_MM3_PER_G_CM3,
                rgba=[0.85, 0.25, 0.2, 1] if k == cfg.tip_slot else [0.6, 0.6, 0.62, 1],
            )
        spec.add_actuator(
            name=f"jaw_{side}",
            target=f"jaw_{side}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gainprm=[1.0] + [0.0] * 9,
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            ctrlrange=[-half, half],
        )
    spec.add_equality(
        name="jaws_synchronous",
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1="jaw_left",
        name2="jaw_right",
        data=[0.0, 1.0] + [0.0] * (mujoco.mjNEQDATA - 2),
    )
    spec.add_exclude(bodyname1="gripper", bodyname2="jaw_right")
    spec.add_exclude(bodyname1="gripper", bodyname2="jaw_left")
    open_q = [cfg.stroke * M_PER_MM] * 2
    if cfg.part is not None:
        if plan is None:
            raise ExportError("exporting a part needs the plan", "--part")
        _add_part(spec, world, plan, cfg.part)
        grasp = (float(cfg.part["jaw_x"]) - cfg.jaw_closed_x) * M_PER_MM
        model = spec.compile()
        qpos = np.array(model.qpos0)  # the part's free joint at its grasp pose
        qpos[:2] = open_q
        spec.add_key(name="open", qpos=qpos.tolist())
        qpos = qpos.copy()
        qpos[:2] = [grasp, grasp]
        spec.add_key(name="grasp", qpos=qpos.tolist())
    else:
        spec.add_key(name="open", qpos=open_q)
    return spec


def _add_part(spec, world, plan, entry):
    import trimesh

    from .decompose import decompose

    cell = _part_mesh(plan, entry)
    pieces = decompose(
        trimesh.Trimesh(cell.vertices, cell.faces, process=False),
        content_hash=cell.file_sha256 or None,
        units=cell.units,
    )
    pose = np.array(cell.part_to_gripper, float)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pose[:3, :3]).reshape(9))
    body = world.add_body(name="part", pos=pose[:3, 3] * M_PER_MM, quat=quat)
    body.add_freejoint(name="part")
    body.explicitinertial = True
    body.mass = cell.mass
    body.ipos = cell.center_of_mass * M_PER_MM
    i = cell.inertia * M_PER_MM**2
    body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    for k, hull in enumerate(pieces.hulls):
        spec.add_mesh(name=f"part_{k}", uservert=(np.asarray(hull) * M_PER_MM).ravel())
        body.add_geom(
            name=f"part/{k}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=f"part_{k}",
            rgba=[0.95, 0.6, 0.2, 1],
        )


def _origin(parent, xyz, rpy=(0.0, 0.0, 0.0)):
    ET.SubElement(
        parent,
        "origin",
        xyz=" ".join(f"{v:.9g}" for v in xyz),
        rpy=" ".join(f"{v:.9g}" for v in rpy),
    )


def _inertial(link, mass, diag, xyz=(0.0, 0.0, 0.0), full=None):
    inertial = ET.SubElement(link, "inertial")
    _origin(inertial, xyz)
    ET.SubElement(inertial, "mass", value=f"{mass:.9g}")
    if full is None:
        full = np.diag(diag)
    ET.SubElement(
        inertial,
        "inertia",
        ixx=f"{full[0, 0]:.9g}",
        ixy=f"{full[0, 1]:.9g}",
        ixz=f"{full[0, 2]:.9g}",
        iyy=f"{full[1, 1]:.9g}",
        iyz=f"{full[1, 2]:.9g}",
        izz=f"{full[2, 2]:.9g}",
    )


def _box_link(robot, name, centre_m, size_m, mass, colour):
    link = ET.SubElement(robot, "link", name=name)
    _inertial(link, mass, _box_inertia(size_m, mass))
    for tag in ("visual", "collision"):
        element = ET.SubElement(link, tag)
        _origin(element, (0.0, 0.0, 0.0))
        geometry = ET.SubElement(element, "geometry")
        ET.SubElement(geometry, "box", size=" ".join(f"{v:.9g}" for v in size_m))
        if tag == "visual":
            material = ET.SubElement(element, "material", name=colour[0])
            ET.SubElement(material, "color", rgba=" ".join(f"{v:g}" for v in colour[1]))
    return link


def _rpy(rotation) -> tuple:
    """Roll, pitch, yaw (URDF's fixed-axis x-y-z) of a rotation matrix."""
    r = np.asarray(rotation, float)
    pitch = float(np.arcsin(-np.clip(r[2, 0], -1.0, 1.0)))
    if abs(r[2, 0]) < 1 - 1e-9:
        roll = float(np.arctan2(r[2, 1], r[2, 2]))
        yaw = float(np.arctan2(r[1, 0], r[0, 0]))
    else:  # gimbal lock: put it all in yaw
        roll = 0.0
        yaw = float(np.arctan2(-r[0, 1], r[1, 1]))
    return roll, pitch, yaw


def urdf_tree(
    cfg: Configured,
    plan: dict | None = None,
    *,
    module_density: float = 2.7,
    housing_mass: float | None = None,
    mesh_file: str = "part.stl",
) -> ET.ElementTree:
    """Build the URDF of a configuration (and its part at its grasp).

    Returns
    -------
    xml.etree.ElementTree.ElementTree
    """
    robot = ET.Element("robot", name=f"{cfg.gripper}-{cfg.id}")
    housing = np.asarray(cfg.housing, float) * M_PER_MM
    size = housing[1::2] - housing[::2]
    hmass = housing_mass if housing_mass is not None else float(np.prod(size)) * 1.3e3
    base = ET.SubElement(robot, "link", name="base_link")
    _inertial(base, hmass, _box_inertia(size, hmass), xyz=(housing[1::2] + housing[::2]) / 2)
    for tag in ("visual", "collision"):
        element = ET.SubElement(base, tag)
        _origin(element, (housing[1::2] + housing[::2]) / 2)
        geometry = ET.SubElement(element, "geometry")
        ET.SubElement(geometry, "box", size=" ".join(f"{v:.9g}" for v in size))
    closed = cfg.jaw_closed_x * M_PER_MM
    half = cfg.force_max / 2.0
    speed = max(cfg.max_speed * M_PER_MM, 1e-3)
    for side, sign, boxes, modules in (
        ("right", 1.0, cfg.right_boxes, cfg.right_modules),
        ("left", -1.0, cfg.left_boxes, cfg.left_modules),
    ):
        jaw = ET.SubElement(robot, "link", name=f"jaw_{side}")
        _inertial(jaw, 1e-3, [1e-7] * 3)
        joint = ET.SubElement(robot, "joint", name=f"jaw_{side}", type="prismatic")
        ET.SubElement(joint, "parent", link="base_link")
        ET.SubElement(joint, "child", link=f"jaw_{side}")
        _origin(joint, (sign * closed, 0.0, 0.0))
        ET.SubElement(joint, "axis", xyz=f"{sign:g} 0 0")
        ET.SubElement(
            joint,
            "limit",
            lower="0",
            upper=f"{cfg.stroke * M_PER_MM:.9g}",
            effort=f"{half:.9g}",
            velocity=f"{speed:.9g}",
        )
        if side == "left":
            ET.SubElement(joint, "mimic", joint="jaw_right", multiplier="1", offset="0")
        for k, (box, module) in enumerate(zip(boxes, modules, strict=True)):
            b = np.asarray(box, float) * M_PER_MM
            lo, hi = b[::2], b[1::2]
            volume_mm3 = float(np.prod(hi - lo)) / M_PER_MM**3
            mass = volume_mm3 * module_density * KG_PER_MM3_PER_G_CM3
            name = f"{side}_{k}_{module}"
            tip = k == cfg.tip_slot
            colour = ("tip", (0.85, 0.25, 0.2, 1)) if tip else ("module", (0.6, 0.6, 0.62, 1))
            _box_link(robot, name, (lo + hi) / 2, hi - lo, mass, colour)
            fixed = ET.SubElement(robot, "joint", name=f"{name}_mount", type="fixed")
            ET.SubElement(fixed, "parent", link=f"jaw_{side}")
            ET.SubElement(fixed, "child", link=name)
            _origin(fixed, (lo + hi) / 2)
    if cfg.part is not None:
        if plan is None:
            raise ExportError("exporting a part needs the plan", "--part")
        cell = _part_mesh(plan, cfg.part)
        link = ET.SubElement(robot, "link", name="part")
        _inertial(
            link,
            cell.mass,
            None,
            xyz=cell.center_of_mass * M_PER_MM,
            full=cell.inertia * M_PER_MM**2,
        )
        for tag in ("visual", "collision"):
            element = ET.SubElement(link, tag)
            _origin(element, (0.0, 0.0, 0.0))
            geometry = ET.SubElement(element, "geometry")
            ET.SubElement(geometry, "mesh", filename=mesh_file, scale="0.001 0.001 0.001")
        fixed = ET.SubElement(robot, "joint", name="part_at_grasp", type="fixed")
        ET.SubElement(fixed, "parent", link="base_link")
        ET.SubElement(fixed, "child", link="part")
        pose = np.asarray(cell.part_to_gripper, float)
        _origin(fixed, pose[:3, 3] * M_PER_MM, _rpy(pose[:3, :3]))
    ET.indent(robot)
    return ET.ElementTree(robot)


def export(
    plan: dict,
    config_id: str,
    fmt: str,
    out_dir,
    *,
    part: str | None = None,
    module_density: float = 2.7,
) -> list:
    """Write a configuration (and optionally a part at its grasp) in a format.

    Parameters
    ----------
    plan : dict
    config_id : str
    fmt : {"mjcf", "urdf", "glb"}
    out_dir : str or Path
    part : str, optional
        A part the configuration grips, placed at its grasp.
    module_density : float
        g/cm^3, for the modules' mass and inertia.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ExportError
    """
    if fmt not in FORMATS:
        raise ExportError(f"unknown format {fmt!r}; use {', '.join(FORMATS)}", "--format")
    cfg = configured(plan, config_id, part)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{cfg.gripper}-{cfg.id}" + (f"-{part}" if part else "")
    written = []
    if fmt == "mjcf":
        spec = gripper_spec(cfg, plan, module_density=module_density)
        path = out / f"{stem}.xml"
        path.write_text(spec.to_xml())
        written.append(path)
    elif fmt == "urdf":
        mesh_file = f"{stem}-part.stl"
        tree = urdf_tree(cfg, plan, module_density=module_density, mesh_file=mesh_file)
        path = out / f"{stem}.urdf"
        tree.write(path, encoding="unicode", xml_declaration=True)
        written.append(path)
        if cfg.part is not None:
            import trimesh

            cell = _part_mesh(plan, cfg.part)
            trimesh.Trimesh(cell.vertices, cell.faces, process=False).export(out / mesh_file)
            written.append(out / mesh_file)
    else:
        written.append(_glb(plan, cfg, out / f"{stem}.glb"))
    meta = out / f"{stem}.json"
    meta.write_text(
        json.dumps(
            {
                "configuration": cfg.id,
                "gripper": cfg.gripper,
                "right": list(cfg.right_modules),
                "left": list(cfg.left_modules),
                "part": part,
                "format": fmt,
                "frame": "gripper frame G of plan.json; MJCF and URDF in m, GLB in mm",
                "joints": "jaw_right, jaw_left: opening beyond the closed jaw, 0 .. stroke",
                "files": [p.name for p in written],
            },
            indent=1,
        )
        + "\n"
    )
    return [*written, meta]


def _glb(plan, cfg: Configured, path: Path) -> Path:
    from fingerplan.geometry.scene import configuration_scene

    jaw = float(cfg.part["jaw_x"]) if cfg.part is not None else cfg.jaw_open_x
    right = np.asarray(cfg.right_boxes, float).copy()
    right[:, :2] += jaw
    left = np.asarray(cfg.left_boxes, float).copy()
    left[:, :2] -= jaw
    vertices = faces = table = None
    if cfg.part is not None:
        cell = _part_mesh(plan, cfg.part)
        vertices, faces, table = cell.vertices_in_gripper(), cell.faces, cell.table_z
    scene = configuration_scene(
        right, left, cfg.tip_slot, cfg.housing, vertices, faces, table, labels=cfg.right_modules
    )
    path.write_bytes(scene.export(file_type="glb"))
    return path
