"""The cell of one planned grasp, read from plan.json: gripper, fingers, pads, part, table.

Everything is in the gripper frame G of plan.json (origin at the centre of the jaw guide's
top face, x along the jaws with the right jaw at +x, z from the housing towards the
fingertips), in mm, N and kg, at the grasp: ``part_to_gripper`` carries the part file's
coordinates into G, ``boxes`` are every module of both fingers with the right jaw at
``jaw_x``, the table is the plane ``z = table_z`` (the part rests on it from below, at
``z <= table_z``). The pads are the fingertip's pad rectangles (the kit gives their size;
the kinematics their place), flat boxes in G.

The part file is read again (its sha256 compared with ``file_sha256`` where the plan
records one) and its mass compared with the plan's, so a part changed since planning is
refused, not simulated.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fingerplan.model import Configuration, FingerplanError, InputError, SequenceSet, load_kit
from fingerplan.model.constants import GRAVITY

from .primitives import grasp_primitives

__all__ = [
    "NOT_MODELLED",
    "Cell",
    "CellError",
    "contact_planes",
    "file_sha256",
    "mesh_inertia",
    "read_cell",
    "read_part",
]

NOT_MODELLED = ("inside_grip", "insert_grasp")
"""Grasps the simulator does not model (its jaws close onto flat pads): their records fail
with these codes by design, not because the part or its file is at fault."""

MASS_TOL = 1e-3
"""Relative difference between the part file's mass and the plan's beyond which the file is
taken to have changed since planning."""


class CellError(InputError):
    """A plan's part cannot be simulated as the plan states it (missing or changed file...).

    Attributes
    ----------
    reason : str
        Short code: ``"not_gripped"``, ``"bad_entry"``, ``"inside_grip"``, ``"insert_grasp"``,
        ``"file_missing"``, ``"file_changed"``, ``"unreadable"``, ``"kit"``.
    """

    def __init__(self, reason: str, message: str, where: str | None = None):
        super().__init__(message, where)
        self.reason = reason


def _frozen(value, shape=None) -> np.ndarray:
    array = np.array(value, dtype=float)
    if shape is not None:
        array = array.reshape(shape)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, slots=True)
class Cell:
    """One gripped part of a plan with its gripper, fingers and table (mm, N, kg, in G).

    Attributes
    ----------
    name, file : str
    file_sha256 : str
        Of the part file as read now.
    vertices : (n, 3) float
        The part mesh in its file frame, mm.
    faces : (f, 3) int
    part_to_gripper : (4, 4) float
        File frame -> G at the grasp.
    mass : float
        kg.
    center_of_mass : (3,) float
        File frame, mm.
    inertia : (3, 3) float
        About the centre of mass, file axes, kg mm^2.
    jaw_x, pre_jaw_x, jaw_closed_x, jaw_open_x : float
        Right jaw at the grasp, at the pre-grasp opening, closed and open, mm (the left
        jaw is at minus these).
    table_z : float
    right_boxes, left_boxes : (s, 6) float
        Module boxes ``(xmin, xmax, ymin, ymax, zmin, zmax)`` at the grasp, mm.
    right_modules, left_modules : tuple of str
    pad_boxes : (2, 6) float
        Right and left pad rectangles as flat boxes at the grasp.
    housing : (6,) float
    force_max, required_force : float
        Gripping force (the sum of the two jaw forces), N.
    mu : float
        Coulomb friction of the plan.
    torsional_mu : float
        Soft-contact torsion coefficient of the plan's contacts, mm (0: none).
    safety : float
        Factor on the weight of the plan's load cases.
    kind : str
        The grasp's contact kind (``"flat"``, ``"line"``, ``"point"``).
    contact_planes : (p, 2, 3) float
        ``(point, normal)`` of the grasp's contacts (one per distinct normal), file frame,
        normals into the part.
    contact_points, contact_normals : (m, 3) float
        The grasp's contacts (flat patch corners, line ends or points) and their normals
        into the part, file frame.
    configuration : str
    units : str
        Units the part file was read in.
    body : int or None
        Which separate body of the file the part is (a split file), None: the whole file.
    primitives : tuple of Primitive
        The fitted spheres and cylinders the contacts of a line or point grasp lie on
        (:mod:`.primitives`), file frame; empty for flat grasps.
    """

    name: str
    file: str
    file_sha256: str
    vertices: np.ndarray
    faces: np.ndarray
    part_to_gripper: np.ndarray
    mass: float
    center_of_mass: np.ndarray
    inertia: np.ndarray
    jaw_x: float
    pre_jaw_x: float
    jaw_closed_x: float
    jaw_open_x: float
    table_z: float
    right_boxes: np.ndarray
    left_boxes: np.ndarray
    right_modules: tuple
    left_modules: tuple
    pad_boxes: np.ndarray
    housing: np.ndarray
    force_max: float
    required_force: float
    mu: float
    torsional_mu: float
    safety: float
    kind: str
    contact_planes: np.ndarray
    configuration: str
    units: str = "mm"
    body: int | None = None
    primitives: tuple = ()
    contact_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    contact_normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self):
        for name, shape in (
            ("vertices", (-1, 3)),
            ("part_to_gripper", (4, 4)),
            ("center_of_mass", (3,)),
            ("inertia", (3, 3)),
            ("right_boxes", (-1, 6)),
            ("left_boxes", (-1, 6)),
            ("pad_boxes", (2, 6)),
            ("housing", (6,)),
            ("contact_planes", (-1, 2, 3)),
            ("contact_points", (-1, 3)),
            ("contact_normals", (-1, 3)),
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name), shape))
        faces = np.array(self.faces, dtype=np.int64).reshape(-1, 3)
        faces.setflags(write=False)
        object.__setattr__(self, "faces", faces)

    @property
    def weight(self) -> float:
        """The part's weight, N."""
        return self.mass * GRAVITY

    def vertices_in_gripper(self) -> np.ndarray:
        """Return the part's vertices in G at the grasp, (n, 3) mm."""
        r, t = self.part_to_gripper[:3, :3], self.part_to_gripper[:3, 3]
        return self.vertices @ r.T + t


def mesh_inertia(mesh, mass: float) -> np.ndarray:
    """Return a solid mesh's inertia about its centre of mass at a mass, (3, 3) kg mm^2.

    trimesh gives it for unit density (mm^5); times mass / volume gives kg mm^2.
    """
    return np.asarray(mesh.moment_inertia, dtype=float) * (mass / float(mesh.volume))


def file_sha256(path) -> str:
    """Return the sha256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _planes(contacts) -> np.ndarray:
    """One ``(point, normal)`` per distinct contact normal of plan.json's contacts."""
    return contact_planes([c["point"] for c in contacts], [c["normal"] for c in contacts])


def contact_planes(points, normals) -> np.ndarray:
    """Return one ``(point, normal)`` per distinct contact plane of a grasp's contacts.

    Parameters
    ----------
    points, normals : (n, 3) float
        The contacts, normals into the part (any frame, mm).

    Returns
    -------
    (p, 2, 3) float
        Unit normals.
    """
    planes: list[tuple[np.ndarray, np.ndarray]] = []
    for point, normal in zip(
        np.asarray(points, dtype=float).reshape(-1, 3),
        np.asarray(normals, dtype=float).reshape(-1, 3),
        strict=True,
    ):
        normal = normal / np.linalg.norm(normal)
        if not any(abs(normal @ n - 1) < 1e-9 and abs(normal @ (point - p)) < 1e-6
                   for p, n in planes):  # fmt: skip
            planes.append((point, normal))
    return np.array(planes, dtype=float).reshape(-1, 2, 3)


def _inside_grip(grasp: dict, part_to_gripper: np.ndarray) -> bool:
    """Return whether a grasp is an inside grip (its pads pressing outwards).

    The right pad's contact normal (into the part) then points along +x in G.
    """
    try:
        normal = np.asarray(grasp["normals"], dtype=float).reshape(2, 3)[0]
    except (KeyError, TypeError, ValueError):
        return False
    return bool((part_to_gripper[:3, :3] @ normal)[0] > 0)


def _entry(plan: dict, part) -> dict:
    if isinstance(part, dict):
        return part
    for entry in plan.get("parts", []):
        if entry.get("name") == part:
            return entry
    raise CellError("bad_entry", f"the plan has no part {part!r}", "plan.json")


def _pad_boxes(kit, right_modules, jaw_x, where) -> np.ndarray:
    from fingerplan.geometry.kinematics import forward_kinematics, mirror_x

    modules = tuple(right_modules)
    if len(modules) < 2 or modules[0] != kit.base.name or modules[-1] != kit.tip.name:
        raise CellError(
            "bad_entry",
            f"the right finger must run from {kit.base.name} to {kit.tip.name}, got "
            f"{list(modules)}",
            where,
        )
    try:
        config = Configuration(kit, modules[1:-1])
    except FingerplanError as error:
        raise CellError("kit", f"not a configuration of the kit: {error.message}", where) from None
    chain = forward_kinematics(SequenceSet.from_configurations(kit, [config]))
    pad = np.array(chain.pad_box[0], dtype=float)
    pad[:2] += jaw_x
    return np.stack([pad, mirror_x(pad)])


def _kit(plan: dict, where: str):
    entry = plan.get("kit", {})
    for source in (entry.get("file"), entry.get("name")):
        if source:
            try:
                return load_kit(source)
            except FingerplanError:
                continue
    raise CellError("kit", "the plan's kit can be found neither at its file nor by name", where)


def read_cell(plan: dict, part, *, kit=None, meshes=None) -> Cell:
    """Read one gripped part of a plan, and its part file, into a :class:`Cell`.

    Parameters
    ----------
    plan : dict
        plan.json as a dict (its ``gripper``, ``settings`` and ``kit`` are used).
    part : str or dict
        The part's name, or its entry of ``plan["parts"]``.
    kit : Kit, optional
        The plan's kit (default: loaded from the plan's kit file or name).
    meshes : dict, optional
        ``{name: trimesh.Trimesh}`` in the file frame, mm, instead of reading the files
        (then no hash is compared).

    Returns
    -------
    Cell

    Raises
    ------
    CellError
        The part is not gripped, its entry lacks a field, its file is missing or changed
        (sha256 or mass), or the kit cannot be loaded.
    """
    entry = _entry(plan, part)
    name = str(entry.get("name", "?"))
    where = f"part {name}"
    if entry.get("status") != "gripped":
        raise CellError("not_gripped", f"not gripped ({entry.get('status')})", where)
    settings = plan.get("settings", {})
    gripper = plan.get("gripper", {})
    units = settings.get("units", "mm")
    try:
        grasp = entry["grasp"]
        part_to_gripper = np.asarray(entry["part_to_gripper"], dtype=float).reshape(4, 4)
        jaw_x, pre = float(entry["jaw_x"]), float(entry["pre_grasp_jaw_x"])
        table_z = float(entry["table_z"])
        boxes = {
            s: np.asarray([b["box"] for b in entry["boxes"][s]], float) for s in ("right", "left")
        }
        modules = {s: tuple(b["module"] for b in entry["boxes"][s]) for s in ("right", "left")}
        mass = float(entry["mass"])
        com = np.asarray(entry["center_of_mass"], dtype=float).reshape(3)
        closed = float(gripper["jaw_closed_x"])
        stroke = float(gripper["stroke"])
        force_max = float(gripper["force_max"])
        housing = np.asarray(gripper["housing"], dtype=float).reshape(6)
        required = float(grasp["required_force"])
        mu = float(settings.get("mu", grasp["contacts"][0]["mu"]))
        torsion = max((float(c.get("torsional_mu", 0.0)) for c in grasp["contacts"]), default=0.0)
        planes = _planes(grasp["contacts"])
        points = np.asarray([c["point"] for c in grasp["contacts"]], dtype=float).reshape(-1, 3)
        normals = np.asarray([c["normal"] for c in grasp["contacts"]], dtype=float).reshape(-1, 3)
    except (KeyError, TypeError, ValueError, IndexError) as error:
        raise CellError("bad_entry", f"plan.json lacks or garbles {error}", where) from None
    if not np.all(np.isfinite(part_to_gripper)) or mass <= 0 or not np.isfinite(required):
        raise CellError("bad_entry", "non-finite transform, mass or required force", where)
    if grasp.get("kind") == "insert":
        raise CellError(
            "insert_grasp",
            "a grasp in fingertip inserts is not simulated: the model's fingertips are the "
            "kit's flat pads",
            where,
        )
    if _inside_grip(grasp, part_to_gripper):
        raise CellError(
            "inside_grip",
            "an inside grip (pads pressing outwards) is not simulated: the model closes the "
            "jaws onto the part",
            where,
        )
    kit = kit or _kit(plan, where)
    pads = _pad_boxes(kit, modules["right"], jaw_x, where)
    path = str(entry.get("file") or "")
    if meshes is not None and name in meshes:
        mesh = meshes[name]
        digest = ""
    else:
        mesh, digest = read_part(path, entry.get("file_sha256"), settings, where, entry.get("body"))
    volume = float(mesh.volume)
    plan_density = float(settings.get("density", 2.7))
    mass_now = volume * plan_density * 1e-6
    if abs(mass_now - mass) > MASS_TOL * mass:
        raise CellError(
            "file_changed",
            f"the part file's mass ({mass_now:.6g} kg) differs from the plan's ({mass:.6g} kg): "
            "it changed since planning; plan it again",
            where,
        )
    inertia = mesh_inertia(mesh, mass)
    kind = str(grasp.get("kind", ""))
    primitives = grasp_primitives(mesh.vertices, mesh.faces, points, kind)
    return Cell(
        name=name,
        file=path,
        file_sha256=digest,
        vertices=np.asarray(mesh.vertices, dtype=float),
        faces=np.asarray(mesh.faces, dtype=np.int64),
        part_to_gripper=part_to_gripper,
        mass=mass,
        center_of_mass=com,
        inertia=inertia,
        jaw_x=jaw_x,
        pre_jaw_x=pre,
        jaw_closed_x=closed,
        jaw_open_x=closed + stroke,
        table_z=table_z,
        right_boxes=boxes["right"],
        left_boxes=boxes["left"],
        right_modules=modules["right"],
        left_modules=modules["left"],
        pad_boxes=pads,
        housing=housing,
        force_max=force_max,
        required_force=required,
        mu=mu,
        torsional_mu=torsion,
        safety=float(settings.get("safety", 2.0)),
        kind=kind,
        contact_planes=planes,
        configuration=str(entry.get("configuration", "")),
        units=units,
        body=entry.get("body"),
        primitives=primitives,
        contact_points=points,
        contact_normals=normals,
    )


def read_part(
    path: str, recorded: str | None, settings: dict, where: str = "", body: int | None = None
):
    """Read a part file as a plan's settings read it; compare its sha256 with the recorded.

    Parameters
    ----------
    path : str
    recorded : str or None
        The sha256 the plan records for it (None or ``""``: not compared).
    settings : dict
        plan.json's ``settings`` (units, density, face limits).
    where : str
        For messages.
    body : int, optional
        Which separate body of the file the part is (a ``--split`` part's ``body``); None:
        the whole file.

    Returns
    -------
    mesh : trimesh.Trimesh
        File frame, mm.
    digest : str
        The file's sha256.

    Raises
    ------
    CellError
        ``file_missing``, ``file_changed`` or ``unreadable``.
    """
    from fingerplan.geometry.mesh import load_body

    if not path:
        raise CellError("file_missing", "the plan names no part file", where)
    if not Path(path).is_file():
        raise CellError("file_missing", f"the part file {path} is missing", where)
    digest = file_sha256(path)
    if recorded and recorded != digest:
        raise CellError(
            "file_changed",
            f"the part file {path} changed since planning (sha256 differs); plan it again",
            where,
        )
    try:
        part = load_body(
            path,
            body,
            units=settings.get("units", "mm"),
            density=float(settings.get("density", 2.7)),
            max_faces=int(settings.get("max_faces", 200_000)),
            max_load_faces=int(settings.get("max_load_faces", 5_000_000)),
        )
    except FingerplanError as error:
        raise CellError(
            "unreadable", f"the part file cannot be read: {error.message}", where
        ) from None
    return part.mesh, digest
