"""The MuJoCo model of one grasp, built with ``mujoco.MjSpec`` from a :class:`~.cell.Cell`.

Bodies (MuJoCo works in metres; the world frame is the plan's gripper frame G at the nominal
grasp, so gravity points along +z)::

    world
    |- gripper      static, at the placement error's inverse (identity when nominal):
    |  |              the housing box
    |  |- jaw_right slide joint along the gripper's +x, the right finger's module boxes
    |  '- jaw_left  slide joint along -x, the left finger's boxes; coupled to jaw_right
    |- table        slide joint along the gripper's z, moved kinematically
    '- part         free joint: the convex pieces, the plan's mass, centre of mass and
                    the mesh's inertia

Each jaw's joint coordinate is its opening beyond the grasp (0 at ``jaw_x``), driven by a
force actuator with half the gripping force; an equality constraint keeps the two openings
equal. Names: geoms ``part/<i>``, ``right/<slot>/<module>``, ``left/...``, ``housing``,
``table``. :class:`CellModel` says which geom is what, and where the pads are.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .cell import Cell
from .decompose import clip_hulls
from .primitives import inside
from .settings import G_MM, PhysicsSettings

__all__ = [
    "LOADS",
    "M_PER_MM",
    "Case",
    "CellModel",
    "build_spec",
    "build_model",
    "placement_offset",
]

M_PER_MM = 1e-3

LOADS = ("shake", "claim", "gravity")
"""Load profiles after the lift (see :class:`Case`)."""

TABLE_MASS = 100.0  # kg: the table is moved kinematically; its mass only weights the solve
TABLE_HALF = (0.3, 0.3, 0.005)  # m
PAD_DEPTH = 1.0  # mm: the pad geom reaches this far from the face into its module

ROLE_OTHER, ROLE_PART, ROLE_RIGHT, ROLE_LEFT, ROLE_TABLE, ROLE_HOUSING, ROLE_PAD = range(7)

_INTEGRATORS = {
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
}
# Collision bits: everything collides as MuJoCo's default (type 1, affinity 1); the tiles of
# a pad's bed (type 2, affinity 0) collide only with the part (affinity 1 | 2), not with
# each other, their finger or the table.
_TILE_TYPE, _TILE_AFFINITY, _PART_AFFINITY = 2, 0, 3
_BED_IMPEDANCE = 0.9  # the beds' springs: MuJoCo's impedance d of their joint equalities

_CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}


@dataclass(frozen=True, eq=False, slots=True)
class Case:
    """One simulated variant of a grasp.

    Attributes
    ----------
    name : str
        ``"nominal"``, ``"required"``, ``"friction"``, ``"y+1"``...
    force : float
        Gripping force, the sum of the two jaw forces, N.
    mu : float
        Friction coefficient of every contact.
    offset : (3,) float
        Placement error of the part relative to the gripper: ``dy``, ``dz`` (mm) and a
        rotation about x (degrees) about the pads' centre.
    loads : str
        ``"shake"``: gravity, then +-``extra_g`` along x, y and z in turn; ``"claim"``:
        the plan's load cases, ``safety`` times the weight along +-x, +-y, +-z in turn;
        ``"gravity"``: gravity alone after the lift.
    """

    name: str
    force: float
    mu: float
    offset: tuple = (0.0, 0.0, 0.0)
    loads: str = "shake"

    def __post_init__(self):
        if not (np.isfinite(self.force) and self.force > 0):
            raise ValueError(f"case {self.name}: force must be positive, got {self.force!r}")
        if not (np.isfinite(self.mu) and self.mu > 0):
            raise ValueError(f"case {self.name}: mu must be positive, got {self.mu!r}")
        if self.loads not in LOADS:
            raise ValueError(f"case {self.name}: loads must be one of {', '.join(LOADS)}")
        object.__setattr__(self, "offset", tuple(float(v) for v in self.offset))

    def to_dict(self) -> dict:
        """Return the case's definition for plan.json."""
        return {
            "force": round(float(self.force), 6),
            "mu": round(float(self.mu), 6),
            "offset": {"y_mm": self.offset[0], "z_mm": self.offset[1], "rx_deg": self.offset[2]},
            "loads": self.loads,
        }


@dataclass(frozen=True, eq=False, slots=True)
class CellModel:
    """A compiled grasp model and what its parts are.

    Attributes
    ----------
    spec : mujoco.MjSpec
    model : mujoco.MjModel
    case : Case
    part_body, gripper_body : int
    part_qpos, part_qvel : int
        Addresses of the part's free joint.
    jaw_qpos, jaw_qvel : (2,) int
        Right and left jaw joints.
    table_qpos, table_qvel : int
    roles : (ngeom,) int
        ``ROLE_*`` of every geom.
    pad_geoms : (2,) tuple of int arrays
        The right and left pad's geoms (its rigid box and the tiles of its bed).
    pre_opening : float
        Jaw opening at the pre-grasp, m.
    descent : float
        How far the table starts below its grasp position, m.
    gripper_pose : (4, 4) float
        Gripper body in the world, m.
    """

    spec: object
    model: object
    case: Case
    part_body: int
    gripper_body: int
    part_qpos: int
    part_qvel: int
    jaw_qpos: np.ndarray
    jaw_qvel: np.ndarray
    table_qpos: int
    table_qvel: int
    roles: np.ndarray
    pad_geoms: tuple
    pre_opening: float
    descent: float
    gripper_pose: np.ndarray

    def geom_label(self, geom: int) -> str:
        """Return a geom's name (``"right/2/B_2"``, ``"table"``...)."""
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom {geom}"


def placement_offset(cell: Cell, offset) -> np.ndarray:
    """Return the placement error as a transform of the part in G, (4, 4) mm.

    A rotation ``rx`` (degrees) about the x axis through the pads' centre, then a
    translation ``(0, dy, dz)``.
    """
    dy, dz, rx = (float(v) for v in offset)
    centre = cell.pad_boxes.reshape(2, 3, 2).mean(axis=(0, 2))
    centre[0] = 0.0
    angle = np.radians(rx)
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = centre - rot @ centre + np.array([0.0, dy, dz])
    return out


def _quat(rotation) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return q


def _box_geom(body, name, box_mm, settings, friction, rgba, offset_x=0.0):
    box = np.asarray(box_mm, dtype=float) * M_PER_MM
    lo, hi = box[::2], box[1::2]
    centre = (lo + hi) / 2
    centre[0] += offset_x
    return body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=(hi - lo) / 2,
        pos=centre,
        friction=friction,
        condim=settings.condim,
        solref=settings.solref,
        solimp=settings.solimp,
        rgba=rgba,
        density=0.0,
    )


def build_spec(
    cell: Cell,
    hulls,
    case: Case,
    settings: PhysicsSettings | None = None,
    inset_mm: float = 0.1,
) -> tuple[mujoco.MjSpec, dict]:
    """Build the grasp's model specification (uncompiled).

    Parameters
    ----------
    cell : Cell
    hulls : sequence of (k, 3) float
        Convex pieces of the part, file frame, mm (see :mod:`.decompose`).
    case : Case
    settings : PhysicsSettings, optional
    inset_mm : float
        Module faces are set back by this (the plan's ``contact_tolerance``), mm.

    Returns
    -------
    spec : mujoco.MjSpec
    info : dict
        ``pre_opening`` m, ``descent`` m, ``gripper_pose`` (4, 4) m.
    """
    settings = settings or PhysicsSettings()
    hulls = clip_hulls(hulls, cell.contact_planes, cell.vertices)
    # The grasped surface as the primitive the plan fitted to it; the pieces inside it only
    # add the tessellation's facets (see .primitives).
    hulls = [h for h in hulls if not any(inside(p, h) for p in cell.primitives)]
    spec = mujoco.MjSpec()
    spec.modelname = f"fingerplan-{cell.name}"
    opt = spec.option
    opt.timestep = settings.timestep
    opt.gravity = [0.0, 0.0, G_MM * M_PER_MM]
    opt.cone = _CONES[settings.cone]
    opt.impratio = settings.impratio
    opt.noslip_iterations = settings.noslip_iterations
    opt.iterations = settings.iterations
    opt.tolerance = settings.tolerance
    opt.ccd_tolerance = settings.ccd_tolerance
    opt.integrator = _INTEGRATORS[settings.integrator]
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    # A NaN must reach us (and be reported), not be reset silently.
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    torsion = max(cell.torsional_mu, settings.torsion_floor) * M_PER_MM
    friction = [case.mu, torsion, 1e-5]

    # The placement error E moves the part relative to the gripper. The world is the part's
    # and the table's nominal frame (G at the plan's grasp, gravity along +z); the gripper
    # sits at E's inverse, so the part is at E @ part_to_gripper relative to it.
    error = placement_offset(cell, case.offset)
    gripper_pose = _scaled(np.linalg.inv(error))
    world = spec.worldbody
    # Lights on the camera's side (+y), from above (-z is up).
    world.add_light(name="key", pos=[0.15, 0.3, -0.3], dir=[-0.4, -0.8, 0.6], diffuse=[0.7] * 3)
    world.add_light(name="fill", pos=[-0.2, 0.2, -0.1], dir=[0.5, -0.7, 0.2], diffuse=[0.3] * 3)
    gripper = world.add_body(
        name="gripper", pos=gripper_pose[:3, 3], quat=_quat(gripper_pose[:3, :3])
    )
    _box_geom(gripper, "housing", cell.housing, settings, friction, [0.25, 0.4, 0.7, 1])

    half_force = case.force / 2.0
    jaw_mass = half_force / (settings.jaw_acceleration * M_PER_MM)
    damping = half_force / (settings.closing_speed * M_PER_MM)
    low = (cell.jaw_closed_x - cell.jaw_x) * M_PER_MM
    high = (cell.jaw_open_x - cell.jaw_x) * M_PER_MM
    for side, axis, boxes, modules in (
        ("right", 1.0, cell.right_boxes, cell.right_modules),
        ("left", -1.0, cell.left_boxes, cell.left_modules),
    ):
        jaw = gripper.add_body(name=f"jaw_{side}")
        jaw.explicitinertial = True
        jaw.mass = jaw_mass
        jaw.inertia = [jaw_mass * 1e-4] * 3
        jaw.add_joint(
            name=f"jaw_{side}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[axis, 0.0, 0.0],
            range=[low, high],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=damping,
        )
        for k, (box, module) in enumerate(zip(boxes, modules, strict=True)):
            # Module faces are set back by the planner's contact tolerance, as the planner
            # sets them back: a face flush with the pad touches the part only through it.
            inset = np.asarray(box, dtype=float).copy()
            inset[::2] += inset_mm
            inset[1::2] -= inset_mm
            _box_geom(jaw, f"{side}/{k}/{module}", inset, settings, friction, [0.6, 0.6, 0.62, 1])
        # The pad: the fingertip's pad rectangle, reaching from the face into the module.
        pad = np.asarray(cell.pad_boxes[0 if side == "right" else 1], dtype=float).copy()
        tiles = pad_bed(cell, side, settings) if settings.pad_bed == "winkler" else []
        # Behind a bed the rigid pad is set back: it only meets a part that left the bed.
        back = settings.bed_gap * axis if tiles else 0.0
        if side == "right":
            pad[0] += back
            pad[1] = pad[0] + PAD_DEPTH
        else:
            pad[1] += back
            pad[0] = pad[1] - PAD_DEPTH
        _box_geom(jaw, f"{side}/pad", pad, settings, friction, [0.85, 0.25, 0.2, 1])
        _add_bed(spec, jaw, side, axis, tiles, settings, friction, half_force)
        spec.add_actuator(
            name=f"jaw_{side}",
            target=f"jaw_{side}",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gainprm=[1.0] + [0.0] * 9,
            ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )
    spec.add_equality(
        name="jaws_synchronous",
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1="jaw_left",
        name2="jaw_right",
        data=[0.0, 1.0] + [0.0] * (mujoco.mjNEQDATA - 2),  # left = 0 + 1 * right
        solref=[2 * settings.timestep, 1.0],
    )
    spec.add_exclude(bodyname1="gripper", bodyname2="jaw_right")
    spec.add_exclude(bodyname1="gripper", bodyname2="jaw_left")

    # The part and the table, at the grasp; both start the descent lower by `descent`.
    points = np.concatenate(
        [np.asarray(h, dtype=float) for h in hulls]
        + [_surface_points(p, cell.part_to_gripper[:3, :3]) for p in cell.primitives]
    )
    in_world = points @ cell.part_to_gripper[:3, :3].T + cell.part_to_gripper[:3, 3]
    in_gripper = in_world @ error[:3, :3].T + error[:3, 3]
    # The table is the plan's, or lower where the pieces bulge past the mesh.
    table_z = max(cell.table_z, float(in_world[:, 2].max()))
    reach = max(float(cell.right_boxes[:, 5].max()), float(cell.left_boxes[:, 5].max()))
    descent = max(0.0, reach - float(in_gripper[:, 2].min()) + settings.descent_clearance)
    lift_axis = gripper_pose[:3, 2]

    table = world.add_body(name="table", pos=[0.0, 0.0, table_z * M_PER_MM])
    table.explicitinertial = True
    table.mass = TABLE_MASS
    table.inertia = [TABLE_MASS * 0.01] * 3
    table.add_joint(name="table", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=lift_axis)
    table.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=TABLE_HALF,
        pos=[0.0, 0.0, TABLE_HALF[2]],
        friction=friction,
        condim=settings.condim,
        solref=settings.solref,
        solimp=settings.solimp,
        rgba=[0.75, 0.72, 0.65, 1],
    )

    part_to_world = _scaled(cell.part_to_gripper)
    part = world.add_body(name="part", pos=part_to_world[:3, 3], quat=_quat(part_to_world[:3, :3]))
    part.add_freejoint(name="part")
    part.explicitinertial = True
    part.mass = cell.mass
    part.ipos = cell.center_of_mass * M_PER_MM
    inertia = cell.inertia * M_PER_MM**2
    part.fullinertia = [
        inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]
    ]  # fmt: skip
    # Every collision geom of the part: its contact settings, massless (the body has the
    # plan's mass and the mesh's inertia).
    surface = {
        "conaffinity": _PART_AFFINITY,
        "friction": friction,
        "condim": settings.condim,
        "solref": settings.solref,
        "solimp": settings.solimp,
        "rgba": [0.95, 0.6, 0.2, 1],
        "density": 0.0,
    }
    for i, hull in enumerate(hulls):
        spec.add_mesh(name=f"part_{i}", uservert=(np.asarray(hull, float) * M_PER_MM).ravel())
        part.add_geom(
            name=f"part/{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"part_{i}", **surface
        )
    for i, primitive in enumerate(cell.primitives):
        shape = {
            "type": mujoco.mjtGeom.mjGEOM_SPHERE,
            "size": [primitive.radius * M_PER_MM, 0.0, 0.0],
        }
        if primitive.kind == "cylinder":
            shape = {
                "type": mujoco.mjtGeom.mjGEOM_CYLINDER,
                "size": [primitive.radius * M_PER_MM, primitive.half_length * M_PER_MM, 0.0],
                "quat": _quat(_z_to(primitive.axis)),
            }
        part.add_geom(
            name=f"part/{primitive.kind}{i}", pos=primitive.center * M_PER_MM, **surface, **shape
        )
    world.add_camera(
        name="side",
        pos=[0.0, -0.28, -0.02],
        xyaxes=[1, 0, 0, 0, 0, -1],
    )
    info = {
        "pre_opening": (cell.pre_jaw_x - cell.jaw_x) * M_PER_MM,
        "descent": descent * M_PER_MM,
        "gripper_pose": gripper_pose,
    }
    return spec, info


def pad_bed(cell: Cell, side: str, settings: PhysicsSettings) -> list:
    """Return the tiles of one pad's elastic bed along a line contact.

    A pad pressing a line is a rigid plate on a uniform elastic layer (a Winkler
    foundation): the pressure along the line is proportional to how far the part presses
    in there, so it follows the part's rigid motion, and the squeeze is shared along the
    line by its length -- not by MuJoCo's solver, whose soft friction cones give a contact
    at its friction limit more normal force than its penetration does: a rigid box on a
    line's two end contacts, or on a smooth cylinder, holds with less force than any
    elastic pad could (down to the value of a free normal force per contact). The bed is
    ``bed_strips`` tiles across the line, equal pieces of it, equally stiff, each
    touching it at one point, its piece's midpoint (the holding check's samples).

    Flat and point grasps keep the rigid pad: a point has one contact, nothing to share,
    and the rigid box's contacts at a patch's corners are the holding check's, a stiff
    pad that can tip onto any edge of its contact.

    Parameters
    ----------
    cell : Cell
    side : {"right", "left"}
    settings : PhysicsSettings

    Returns
    -------
    list of dict
        ``centre`` (3,) the tile's face centre in G (mm), ``rotation`` (3, 3) its frame in
        G (x along the jaw axis, y along the line), ``half`` (2,) its half sizes along its
        y and z (mm), and ``share`` of the bed's stiffness.
    """
    if cell.kind != "line" or not len(cell.contact_points):
        return []
    r, t = cell.part_to_gripper[:3, :3], cell.part_to_gripper[:3, 3]
    points = cell.contact_points @ r.T + t
    normals = cell.contact_normals @ r.T
    # Contacts of the right pad push towards -x (into the part), the left pad's towards +x.
    mine = points[(normals[:, 0] < 0) == (side == "right")]
    if len(mine) < 2:
        return []
    face = float(mine[:, 0].mean())
    a, b = mine[0, 1:], mine[-1, 1:]
    length = float(np.linalg.norm(b - a))
    if length < 1e-6:
        return []
    d = (b - a) / length
    e = np.array([-d[1], d[0]])
    pad = cell.pad_boxes[0 if side == "right" else 1]
    extent = abs(e[0]) * (pad[3] - pad[2]) + abs(e[1]) * (pad[5] - pad[4])
    across = min(0.5 * extent, LINE_BED_HALF_WIDTH)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, d[0], e[0]], [0.0, d[1], e[1]]])
    n = settings.bed_strips
    return [
        {
            "centre": np.array([face, *(a + (k + 0.5) / n * (b - a))]),
            "rotation": rotation,
            "half": np.array([0.5 * length / n, across]),
            "share": 1.0 / n,
        }
        for k in range(n)
    ]


LINE_BED_HALF_WIDTH = 3.0
"""Half the width of a line's bed across the line, mm (the rigid pad lies beyond it)."""


def _add_bed(spec, jaw, side, axis, tiles, settings, friction, half_force) -> None:
    """Add a pad's bed to its jaw: one body per tile, held at the pad's face by a spring.

    Each tile slides along the jaw axis and is held at the face by a soft joint
    equality, MuJoCo's own implicit spring (stable at any stiffness), critically damped
    with the contacts' time constant. Its force stiffness is the impedance's ``d^2 / (1 -
    d)`` times the tile's mass over the time constant squared, so the tiles' masses are
    set in proportion to their share of the bed's stiffness, ``half_force /
    bed_deflection``: at rest every tile presses with its share of the stiffness times its
    deflection, whatever the contacts' solver does. Gravity is compensated, so a load
    along the jaw axis does not push the tiles along their springs.
    """
    if not tiles:
        return
    stiffness = half_force / (settings.bed_deflection * M_PER_MM)
    tc = settings.solref[0]
    # A spring of stiffness k on a mass m: m = k (1 - d) tc^2 / d^2 (dmax = d, damping 1).
    d = _BED_IMPEDANCE
    for k, tile in enumerate(tiles):
        mass = stiffness * tile["share"] * (1 - d) * tc**2 / d**2
        body = jaw.add_body(
            name=f"{side}/tile{k}",
            pos=tile["centre"] * M_PER_MM,
            quat=_quat(tile["rotation"]),
        )
        body.explicitinertial = True
        body.mass = mass
        body.inertia = [mass * 1e-6] * 3
        body.gravcomp = 1.0
        body.add_joint(
            name=f"{side}/tile{k}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[axis, 0.0, 0.0]
        )
        spec.add_equality(
            name=f"{side}/bed{k}",
            type=mujoco.mjtEq.mjEQ_JOINT,
            name1=f"{side}/tile{k}",
            data=[0.0] * mujoco.mjNEQDATA,
            solref=[tc, 1.0],
            solimp=[d, d, 0.001, 0.5, 2.0],
        )
        half = tile["half"] * M_PER_MM
        crown = settings.bed_crown * M_PER_MM
        body.add_geom(
            name=f"{side}/pad/{k}",
            type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
            size=[crown, half[0], half[1]],
            pos=[axis * crown, 0.0, 0.0],
            friction=friction,
            condim=settings.condim,
            solref=settings.solref,
            solimp=settings.solimp,
            contype=_TILE_TYPE,
            conaffinity=_TILE_AFFINITY,
            rgba=[0.85, 0.35, 0.25, 1],
            density=0.0,
        )


def _z_to(axis) -> np.ndarray:
    """Return a rotation (3, 3) taking the z axis to the unit vector ``axis``."""
    axis = np.asarray(axis, dtype=float)
    other = np.eye(3)[int(np.argmin(np.abs(axis)))]
    x = np.cross(other, axis)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(axis, x), axis])


def _surface_points(primitive, rotation, count: int = 720) -> np.ndarray:
    """Points on a primitive's surface (mm, file frame), for its extent in the gripper frame.

    A cylinder's two rim circles (``count`` points, within 4e-5 of its radius of its support
    point in any direction); a sphere's support points along the gripper frame's axes, whose
    directions in the file frame are the rows of ``rotation`` (file -> G).
    """
    c, r = primitive.center, primitive.radius
    if primitive.kind == "cylinder":
        frame = _z_to(primitive.axis)
        angle = np.linspace(0.0, 2 * np.pi, count // 2, endpoint=False)
        ring = np.column_stack([r * np.cos(angle), r * np.sin(angle), np.zeros_like(angle)])
        h = np.array([0.0, 0.0, primitive.half_length])
        return np.concatenate([ring + h, ring - h]) @ frame.T + c
    axes = np.asarray(rotation, dtype=float)
    return np.concatenate([axes, -axes]) * r + c


def _scaled(transform) -> np.ndarray:
    out = np.array(transform, dtype=float)
    out[:3, 3] *= M_PER_MM
    return out


def build_model(
    cell: Cell, hulls, case: Case, settings: PhysicsSettings | None = None
) -> CellModel:
    """Build and compile the grasp's model.

    Raises
    ------
    ValueError
        When MuJoCo refuses to compile it (the message says why).
    """
    spec, info = build_spec(cell, hulls, case, settings)
    try:
        model = spec.compile()
    except Exception as error:  # noqa: BLE001 - MuJoCo raises ValueError or its own types
        raise ValueError(f"MuJoCo cannot compile the grasp model: {error}") from None
    roles = np.full(model.ngeom, ROLE_OTHER, dtype=np.int8)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith("part/"):
            roles[g] = ROLE_PART
        elif name in ("right/pad", "left/pad") or name.startswith(("right/pad/", "left/pad/")):
            roles[g] = ROLE_PAD
        elif name.startswith("right/"):
            roles[g] = ROLE_RIGHT
        elif name.startswith("left/"):
            roles[g] = ROLE_LEFT
        elif name == "table":
            roles[g] = ROLE_TABLE
        elif name == "housing":
            roles[g] = ROLE_HOUSING
    names = [
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)
    ]
    pads = tuple(
        np.array([g for g, n in enumerate(names) if n == f"{s}/pad" or n.startswith(f"{s}/pad/")])
        for s in ("right", "left")
    )
    joint = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in
             ("part", "jaw_right", "jaw_left", "table")}  # fmt: skip
    return CellModel(
        spec=spec,
        model=model,
        case=case,
        part_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "part"),
        gripper_body=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "gripper"),
        part_qpos=int(model.jnt_qposadr[joint["part"]]),
        part_qvel=int(model.jnt_dofadr[joint["part"]]),
        jaw_qpos=np.array([model.jnt_qposadr[joint[n]] for n in ("jaw_right", "jaw_left")]),
        jaw_qvel=np.array([model.jnt_dofadr[joint[n]] for n in ("jaw_right", "jaw_left")]),
        table_qpos=int(model.jnt_qposadr[joint["table"]]),
        table_qvel=int(model.jnt_dofadr[joint["table"]]),
        roles=roles,
        pad_geoms=pads,
        pre_opening=float(info["pre_opening"]),
        descent=float(info["descent"]),
        gripper_pose=info["gripper_pose"],
    )
