"""Loading part meshes: units, safe repairs, refusal of what cannot hold a volume, mass.

A part file (STL, OBJ, PLY, OFF, GLB and whatever else trimesh reads) or its bytes becomes a
:class:`Part`: one watertight, outward-oriented triangle mesh in millimetres in the file's
own coordinates (the **file frame**), with its mass properties. Every repair made on the way
is listed in ``Part.repairs``; everything that stops a mesh from being a solid raises
:class:`PartError` with a short ``reason`` code, never another exception type.

Sizes are capped (:mod:`fingerplan.geometry.simplify`): a mesh with more than ``max_faces``
faces is simplified for the geometry checks, with the measured Hausdorff distance to the
original in ``Part.repairs``; one with more than ``max_load_faces`` is refused before its
file is parsed, as far as the format tells the count up front (binary STL headers, PLY and
OFF headers, OBJ and ASCII STL keywords).
"""

from __future__ import annotations

import io
import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from fingerplan.model import InputError
from fingerplan.model.settings import UNITS_TO_MM

from .simplify import BYTES_PER_FACE, MAX_FACES, MAX_LOAD_FACES, merge_exact, simplify

__all__ = ["UNITS", "PartError", "Part", "load_part", "winding_numbers"]

log = logging.getLogger(__name__)

UNITS = UNITS_TO_MM
"""Millimetres per file unit, for the units a part file may be given in."""

UNIT_NAMES = {"mm": "millimetres", "cm": "centimetres", "m": "metres", "in": "inches"}

PLAUSIBLE_SIZE_MM = (5.9, 2000.0)
"""A part whose largest extent falls outside this range gets a units warning: smaller than
the smallest workpiece of the paper's spectrum (6 mm), or larger than any gripper's reach."""

SUGGEST_SIZE_MM = (10.0, 1000.0)
"""Units that would bring the largest extent into this range are suggested."""

MM3_PER_CM3 = 1000.0
KG_PER_G = 1e-3

REASONS = (
    "empty",
    "no_triangles",
    "not_a_mesh",
    "non_finite",
    "no_volume",
    "several_bodies",
    "unreadable",
    "unsupported",
    "bad_setting",
    "no_stable_pose",
    "too_large",
)
"""Codes of :attr:`PartError.reason`."""


class PartError(InputError):
    """A part file or mesh cannot be used as a solid part.

    Parameters
    ----------
    reason : str
        Short code, one of :data:`REASONS` (``"empty"``, ``"no_volume"``...).
    message : str
        What is wrong and what to do about it.
    where : str, optional
        The file or part name.
    """

    def __init__(self, reason: str, message: str, where: str | None = None):
        self.reason = reason
        super().__init__(message, where)


@dataclass(frozen=True, eq=False, slots=True)
class Part:
    """A solid part: a repaired, watertight mesh in millimetres with its mass properties.

    Attributes
    ----------
    name : str
        The part's name (the file's stem unless given).
    source : str
        The file path, ``"<bytes>"`` or ``"<mesh>"``.
    mesh : trimesh.Trimesh
        Watertight, consistently wound, outward-oriented, in mm, in the file frame. Internal
        cavities are inward-facing shells. Its arrays are read-only: copy it to modify it.
    units : str
        The unit the file was read in (``"mm"``, ``"cm"``, ``"m"``, ``"in"``).
    scale : float
        Millimetres per file unit.
    density : float
        g/cm^3.
    mass : float
        kg.
    center_of_mass : (3,) float
        mm, file frame.
    repairs : tuple of str
        One sentence per repair made.
    warnings : tuple of str
        Doubts about the input (units, size) that did not stop loading.
    original_faces : int
        Faces of the file's mesh; more than ``len(mesh.faces)`` when it was simplified.
    simplification_error : float
        Measured Hausdorff distance of ``mesh`` to the file's surface, mm (0: not
        simplified). The mass properties are those of ``mesh``.
    """

    name: str
    source: str
    mesh: trimesh.Trimesh
    units: str
    scale: float
    density: float
    mass: float
    center_of_mass: np.ndarray
    repairs: tuple = ()
    warnings: tuple = ()
    original_faces: int = 0
    simplification_error: float = 0.0

    def __post_init__(self):
        com = np.array(self.center_of_mass, dtype=float).reshape(3)
        com.setflags(write=False)
        object.__setattr__(self, "center_of_mass", com)

    @property
    def volume(self) -> float:
        """Volume, mm^3."""
        return float(self.mesh.volume)

    @property
    def extents(self) -> np.ndarray:
        """Axis-aligned extents (3,) in the file frame, mm."""
        return self.mesh.extents

    @property
    def max_radius(self) -> float:
        """Largest distance from the centre of mass to a vertex, mm (the torque scale)."""
        return float(np.linalg.norm(self.mesh.vertices - self.center_of_mass, axis=1).max())


def load_part(
    source,
    *,
    name: str | None = None,
    units: str = "mm",
    density: float = 2.7,
    file_type: str | None = None,
    max_faces: int = MAX_FACES,
    max_load_faces: int = MAX_LOAD_FACES,
) -> Part:
    """Load a part file (or its bytes), repair it safely and compute its mass.

    Parameters
    ----------
    source : str, Path, bytes or trimesh.Trimesh
        A file path, the file's content (then ``file_type`` is needed) or a mesh.
    name : str, optional
        Defaults to the file's stem (``"<bytes>"`` or ``"mesh"`` otherwise).
    units : {"mm", "cm", "m", "in"}
        The unit of the file's coordinates; the part is scaled to mm.
    density : float
        g/cm^3; the default is aluminium.
    file_type : str, optional
        ``"stl"``, ``"obj"``, ``"ply"``, ``"off"``, ``"glb"``...; defaults to the file's
        extension.
    max_faces : int
        A mesh with more faces is simplified to this many for the geometry checks.
    max_load_faces : int
        A mesh with more faces is refused (memory: about
        :data:`~fingerplan.geometry.simplify.BYTES_PER_FACE` bytes per face to load).

    Returns
    -------
    Part

    Raises
    ------
    PartError
        With ``reason`` ``"empty"`` (no content), ``"no_triangles"``, ``"not_a_mesh"``,
        ``"non_finite"`` (NaN or infinite coordinates), ``"no_volume"`` (open, a triangle
        soup, or zero volume after repair), ``"several_bodies"``, ``"unreadable"`` (missing
        or corrupt file), ``"unsupported"`` (a format trimesh cannot read),
        ``"too_large"`` (more than ``max_load_faces`` faces, or a simplification that
        does not stay a closed surface) or ``"bad_setting"`` (unknown units, non-positive
        density, face limits).
    """
    label = _label(source, name)
    if units not in UNITS:
        raise PartError(
            "bad_setting", f"unknown units {units!r}; use one of {', '.join(UNITS)}", label
        )
    if not (np.isfinite(density) and density > 0):
        raise PartError("bad_setting", f"density must be positive g/cm^3, got {density!r}", label)
    for key, value in (("max_faces", max_faces), ("max_load_faces", max_load_faces)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 4:
            raise PartError("bad_setting", f"{key} must be an integer >= 4, got {value!r}", label)
    vertices, faces, file_normals = _read(source, file_type, label, max_load_faces)
    scale = UNITS[units]
    vertices = vertices * scale
    repairs = []
    original_faces = len(faces)
    error = 0.0
    if original_faces > max_faces:
        _check_normals(_face_normals(vertices, faces), file_normals, repairs)
        file_normals = None
        vertices, faces, error = _simplified(vertices, faces, max_faces, repairs, label)
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    del vertices, faces
    mesh = _repair(mesh, file_normals, repairs, label)
    mesh = _one_solid(mesh, repairs, label)
    for array in (mesh.vertices, mesh.faces):
        array.flags.writeable = False
    volume = float(mesh.volume)
    mass = volume / MM3_PER_CM3 * density * KG_PER_G
    warnings = _unit_warnings(mesh.extents, units, label)
    warnings += [r for r in repairs if r.startswith("simplified")]
    for text in warnings:
        log.warning("%s: %s", label, text)
    return Part(
        name=label,
        source=_source(source),
        mesh=mesh,
        units=units,
        scale=scale,
        density=float(density),
        mass=mass,
        center_of_mass=mesh.center_mass,
        repairs=tuple(repairs),
        warnings=tuple(warnings),
        original_faces=original_faces,
        simplification_error=error,
    )


def _source(source) -> str:
    if isinstance(source, (str, Path)):
        return str(source)
    return "<mesh>" if isinstance(source, trimesh.Trimesh) else "<bytes>"


def _label(source, name) -> str:
    if name:
        return name
    if isinstance(source, (str, Path)):
        return Path(source).stem
    if isinstance(source, trimesh.Trimesh):
        return "mesh"
    return "<bytes>"


# -- reading ------------------------------------------------------------------------------


def _read(source, file_type, label, max_load_faces=MAX_LOAD_FACES):
    """Return ``(vertices (n, 3), faces (m, 3), file_normals (m, 3) or None)``."""
    if isinstance(source, trimesh.Trimesh):
        return np.asarray(source.vertices, float), np.asarray(source.faces, np.int64), None
    if isinstance(source, (bytes, bytearray, memoryview)):
        data = bytes(source)
        if not file_type:
            raise PartError("bad_setting", "bytes need a file_type such as 'stl'", label)
    elif isinstance(source, (str, Path)):
        path = Path(source)
        if isinstance(source, str) and ("\n" in source or len(source) > 4096):
            raise PartError(
                "bad_setting", "a str is a file path; pass a file's content as bytes", label
            )
        if not path.is_file():
            raise PartError("unreadable", f"no such file: {path}", label)
        file_type = file_type or path.suffix.lstrip(".")
        try:
            _check_file_size(path, file_type, max_load_faces, label)
            data = path.read_bytes()
        except OSError as error:
            raise PartError("unreadable", f"cannot read {path}: {error}", label) from None
    else:
        raise PartError(
            "bad_setting", f"expected a path, bytes or a mesh, got {type(source).__name__}", label
        )
    file_type = (file_type or "").lower()
    if not data.strip():
        raise PartError("empty", "the file is empty (no content at all)", label)
    if file_type not in trimesh.available_formats():
        raise PartError(
            "unsupported",
            f"cannot read {file_type!r} files; use STL, OBJ, PLY, OFF or GLB",
            label,
        )
    looks_right = _looks_like(data, file_type)
    kind = file_type.upper()
    declared = _declared_faces(data, file_type)
    if declared > max_load_faces:
        raise _too_many(declared, max_load_faces, label)
    if file_type == "stl" and len(data) >= 84 and data[:5].lower() != b"solid":
        declared = int(np.frombuffer(data[80:84], "<u4")[0])
        if 0 < declared and len(data) < 84 + 50 * declared:
            raise PartError(
                "unreadable",
                f"not a complete binary STL: its header declares {declared} facets, the "
                f"file holds {(len(data) - 84) // 50}",
                label,
            )
    if file_type == "stl" and _stl_facet_count(data) == 0:
        if looks_right:
            raise PartError("no_triangles", "the STL file holds no triangles", label)
        raise PartError("not_a_mesh", "the content is not a mesh in STL format", label)
    file_normals = None
    try:
        if file_type == "stl" and _is_binary_stl(data):
            records = np.frombuffer(data, _STL_RECORD, offset=84)
            vertices = records["triangle"].reshape(-1, 3).astype(np.float64)
            faces = np.arange(len(vertices), dtype=np.int64).reshape(-1, 3)
            file_normals = records["normal"].astype(np.float64)
        elif file_type == "stl":
            kwargs = trimesh.exchange.stl.load_stl(io.BytesIO(data))
            vertices = np.asarray(kwargs["vertices"], float).reshape(-1, 3)
            faces = np.asarray(kwargs["faces"], np.int64).reshape(-1, 3)
            file_normals = kwargs.get("face_normals")
        else:
            loaded = trimesh.load(
                io.BytesIO(data), file_type=file_type, force="mesh", process=False
            )
            vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), float)
            faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), np.int64)
        # a parser may hand back ragged or flat arrays on bad input (``v nan`` in an OBJ)
        vertices = vertices.reshape(-1, 3)
        faces = faces.reshape(-1, 3)
    except Exception as error:  # trimesh raises many types on bad input: map them all
        if looks_right:
            raise PartError(
                "unreadable", f"the {kind} file is corrupt ({type(error).__name__}: {error})", label
            ) from None
        raise PartError(
            "not_a_mesh", f"the content is not a mesh in {kind} format", label
        ) from None
    if len(faces) == 0:
        if looks_right or len(vertices):
            raise PartError(
                "no_triangles",
                f"the {kind} file holds no triangles"
                + (f" ({len(vertices)} vertices only)" if len(vertices) else ""),
                label,
            )
        raise PartError("not_a_mesh", f"the content is not a mesh in {kind} format", label)
    if len(faces) > max_load_faces:
        raise _too_many(len(faces), max_load_faces, label)
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise PartError("unreadable", "faces refer to vertices that do not exist", label)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        used = np.isin(np.flatnonzero(bad), faces)
        raise PartError(
            "non_finite",
            f"{int(bad.sum())} vertices have NaN or infinite coordinates "
            f"({int(used.sum())} of them used by faces); fix the export",
            label,
        )
    if file_normals is not None:
        file_normals = np.asarray(file_normals, float).reshape(-1, 3)
        if file_normals.shape != faces.shape or not np.isfinite(file_normals).all():
            file_normals = None
    return vertices, faces, file_normals


MAX_FILE_BYTES_PER_FACE = 300
"""A file larger than this many bytes per allowed face is refused unread."""

_STL_RECORD = np.dtype([("normal", "<f4", 3), ("triangle", "<f4", (3, 3)), ("attribute", "<u2")])


def _is_binary_stl(data: bytes) -> bool:
    """Whether the size of ``data`` is exactly that of the binary STL its header declares."""
    return len(data) >= 84 and len(data) == 84 + 50 * int(np.frombuffer(data[80:84], "<u4")[0])


def _check_file_size(path: Path, file_type: str, max_load_faces: int, label: str):
    """Refuse a file before reading it when its size or binary STL header says it is too big."""
    size = path.stat().st_size
    if file_type.lower() == "stl" and size >= 84:
        with open(path, "rb") as handle:
            head = handle.read(84)
        declared = int(np.frombuffer(head[80:84], "<u4")[0])
        if size == 84 + 50 * declared and declared > max_load_faces:
            raise _too_many(declared, max_load_faces, label)
    # an ASCII STL, the most verbose format, takes about 250 bytes per face
    if size > MAX_FILE_BYTES_PER_FACE * max_load_faces:
        raise PartError(
            "too_large",
            f"the file is {size / 1e6:.0f} MB, more than a mesh of {max_load_faces:,} faces "
            "takes; simplify it in CAD or raise max_load_faces",
            label,
        )


def _declared_faces(data: bytes, file_type: str) -> int:
    """Faces a file says it holds before it is parsed (0 where the format does not say).

    Cheap: the binary STL header, the PLY and OFF headers, or the count of ``facet`` and
    ``f`` keywords in ASCII STL and OBJ.
    """
    if file_type == "stl":
        if _is_binary_stl(data):
            return int(np.frombuffer(data[80:84], "<u4")[0])
        return data.count(b"endfacet")
    if file_type == "obj":
        return data.count(b"\nf ") + data.count(b"\nf\t") + int(data.startswith((b"f ", b"f\t")))
    if file_type == "ply":
        end = data.find(b"end_header")
        header = data[: end if end >= 0 else 4096]
        faces = re.findall(rb"element\s+face\s+(\d+)", header)
        vertices = re.findall(rb"element\s+vertex\s+(\d+)", header)
        # a closed mesh has about half as many vertices as faces: allow three times as many
        return max([int(n) for n in faces] + [int(n) // 3 for n in vertices] + [0])
    if file_type == "off":
        match = re.match(rb"\s*[cn]?off\s+(\d+)\s+(\d+)", data[:4096].lower())
        return max(int(match.group(2)), int(match.group(1)) // 3) if match else 0
    return 0


def _too_many(faces: int, limit: int, label: str) -> PartError:
    # A header may declare any count (10**400 faces overflows a float): integers only.
    if faces > 10**12:
        count, memory = "more than 10^12", f"more than {BYTES_PER_FACE} TB"
    else:
        tenths = faces * BYTES_PER_FACE // 10**8
        count, memory = f"{faces:,}", f"about {tenths // 10}.{tenths % 10} GB"
    return PartError(
        "too_large",
        f"the mesh has {count} faces, more than the {limit:,} that can be loaded ({memory} "
        "of memory); simplify it in CAD or raise max_load_faces",
        label,
    )


def _stl_facet_count(data: bytes) -> int | None:
    """Facets in an STL file: the binary count, or ``facet`` keywords in ASCII."""
    if _is_binary_stl(data):
        return int(np.frombuffer(data[80:84], "<u4")[0])
    return len(re.findall(rb"(?im)^\s*facet\b", data))


def _looks_like(data: bytes, file_type: str) -> bool:
    """Whether ``data`` carries the signature of ``file_type`` (to tell corrupt from garbage)."""
    head = data[:512].lstrip().lower()
    if file_type == "stl":
        return _is_binary_stl(data) or head.startswith(b"solid")
    if file_type == "obj":
        lines = [line.strip() for line in data[:4096].splitlines()]
        keys = {b"v", b"vt", b"vn", b"f", b"o", b"g", b"s", b"usemtl", b"mtllib", b"l"}
        body = [line.split()[0] for line in lines if line and not line.startswith(b"#")]
        return bool(body) and all(key in keys for key in body[:20])
    if file_type == "ply":
        return head.startswith(b"ply")
    if file_type == "off":
        return head.startswith((b"off", b"coff", b"noff"))
    if file_type in ("glb", "gltf"):
        return data[:4] == b"glTF" or head.startswith(b"{")
    return True


# -- repairs ------------------------------------------------------------------------------


def _repair(mesh: trimesh.Trimesh, file_normals, repairs: list, label: str) -> trimesh.Trimesh:
    """Make the safe repairs, listing each in ``repairs``; refuse what holds no volume."""
    n_faces = len(mesh.faces)
    _check_normals(mesh.face_normals, file_normals, repairs)
    n_vertices = len(mesh.vertices)
    mesh.merge_vertices()
    if len(mesh.vertices) < n_vertices:
        repairs.append(f"merged duplicate vertices: {n_vertices} -> {len(mesh.vertices)} vertices")
    faces = mesh.faces
    collapsed = (
        (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    )
    if collapsed.any():
        mesh.update_faces(~collapsed)
        repairs.append(f"removed {int(collapsed.sum())} faces with a repeated vertex")
    unique = mesh.unique_faces()
    if not unique.all():
        mesh.update_faces(unique)
        repairs.append(f"removed {int((~unique).sum())} duplicate faces")
    zero_area = mesh.area_faces <= 1e-12 * max(float(mesh.scale), 1.0) ** 2
    if zero_area.any() and len(mesh.faces) > zero_area.sum():
        trial = mesh.copy()
        trial.update_faces(~zero_area)
        if trial.is_watertight or not mesh.is_watertight:
            mesh = trial
            repairs.append(f"removed {int(zero_area.sum())} faces of zero area")
    n_unused = len(mesh.vertices) - len(np.unique(mesh.faces))
    if n_unused:
        mesh.remove_unreferenced_vertices()
        repairs.append(f"removed {n_unused} vertices no face uses")
    if len(mesh.faces) == 0:
        raise PartError("no_volume", f"all {n_faces} triangles are degenerate", label)
    if not mesh.is_watertight and _is_soup(mesh):
        raise PartError("no_volume", _why_open(mesh), label)
    if not mesh.is_watertight:
        before = len(mesh.faces)
        trimesh.repair.fill_holes(mesh)
        if len(mesh.faces) > before and mesh.is_watertight:
            repairs.append(f"filled small holes with {len(mesh.faces) - before} faces")
    if not mesh.is_watertight:
        raise PartError("no_volume", _why_open(mesh), label)
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        repairs.append("made the winding of the faces consistent")
        if not mesh.is_winding_consistent:
            raise PartError(
                "no_volume",
                "the surface is not orientable (its faces cannot be wound consistently)",
                label,
            )
    return mesh


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Return unit normals (m, 3) of the faces from their winding (zero if degenerate)."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(cross, axis=1)
    return cross / np.where(length > 0, length, 1.0)[:, None]


def _check_normals(computed: np.ndarray, file_normals, repairs: list):
    """Note where the file's facet normals disagree with the winding (they are recomputed)."""
    if file_normals is not None:
        zero = np.linalg.norm(file_normals, axis=1) < 0.5
        flipped = ~zero & ((file_normals * computed).sum(axis=1) < 0)
        if zero.any() or flipped.any():
            parts = []
            if zero.any():
                parts.append(f"missing (zero) on {int(zero.sum())} faces")
            if flipped.any():
                parts.append(f"disagreeing with the winding on {int(flipped.sum())} faces")
            repairs.append(
                "recomputed face normals from the winding: the file's normals were "
                + " and ".join(parts)
            )


def _simplified(vertices, faces, max_faces: int, repairs: list, label: str):
    """Merge duplicate corners and simplify to ``max_faces``: ``(vertices, faces, error)``."""
    n_faces = len(faces)
    vertices, faces = merge_exact(vertices, faces)
    collapsed = (
        (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    )
    faces = faces[~collapsed]
    if len(faces) <= max_faces:
        return vertices, faces, 0.0
    result = simplify(vertices, faces, max_faces)
    closed = (
        len(result.faces) > 0
        and trimesh.Trimesh(
            result.vertices, result.faces, process=False, validate=False
        ).is_watertight
    )
    if not closed or not np.isfinite(result.hausdorff):
        raise PartError(
            "too_large",
            f"the mesh has {n_faces:,} faces, more than {max_faces:,}, and simplifying it did "
            "not give a closed surface; simplify it in CAD",
            label,
        )
    repairs.append(
        f"simplified for the geometry checks from {n_faces:,} to {len(result.faces):,} faces: "
        f"Hausdorff distance to the original {result.hausdorff:.3g} mm (measured at "
        f"{result.samples:,} surface points)"
    )
    return result.vertices, result.faces, float(result.hausdorff)


def _pieces(mesh: trimesh.Trimesh) -> int:
    n_faces = len(mesh.faces)
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=n_faces)
    return int(labels.max()) + 1 if n_faces else 0


def _is_soup(mesh: trimesh.Trimesh) -> bool:
    """Whether most triangles share no edge with any other (a triangle soup)."""
    return len(mesh.faces) > 3 and _pieces(mesh) >= 0.5 * len(mesh.faces)


def _why_open(mesh: trimesh.Trimesh) -> str:
    counts = np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique))
    open_edges = int((counts == 1).sum())
    over_shared = int((counts > 2).sum())
    n_faces = len(mesh.faces)
    n_pieces = _pieces(mesh)
    if _is_soup(mesh):
        return (
            f"triangle soup: {n_faces} triangles in {n_pieces} unconnected pieces enclose no "
            "volume; export the part as a closed solid"
        )
    text = f"not watertight after repair: {open_edges} open edges"
    if over_shared:
        text += f" and {over_shared} edges shared by more than two faces"
    return text + "; close the surface in CAD and export it again"


# -- bodies and cavities ------------------------------------------------------------------


def winding_numbers(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Generalised winding numbers of points with respect to a closed triangle surface.

    Parameters
    ----------
    points : (p, 3) float
    triangles : (t, 3, 3) float
        Triangle corners.

    Returns
    -------
    (p,) float
        About +1 inside an outward-wound closed surface, -1 inside an inward-wound one, 0
        outside (van Oosterom and Strackee's solid angle, summed and divided by 4 pi).
    """
    points = np.asarray(points, float).reshape(-1, 3)
    out = np.zeros(len(points))
    for i, p in enumerate(points):
        a, b, c = (triangles[:, k] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        div = (
            la * lb * lc
            + np.einsum("ij,ij->i", a, b) * lc
            + np.einsum("ij,ij->i", a, c) * lb
            + np.einsum("ij,ij->i", b, c) * la
        )
        out[i] = 2.0 * np.arctan2(det, div).sum() / (4.0 * np.pi)
    return out


def _one_solid(mesh: trimesh.Trimesh, repairs: list, label: str) -> trimesh.Trimesh:
    """Orient every shell outward (cavities inward) and refuse several separate bodies."""
    n_faces = len(mesh.faces)
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=n_faces)
    n_shells = int(labels.max()) + 1
    triangles = mesh.triangles
    signed = np.einsum("ij,ij->i", triangles[:, 0], np.cross(triangles[:, 1], triangles[:, 2]))
    shell_volume = np.bincount(labels, weights=signed / 6.0, minlength=n_shells)
    depth = np.zeros(n_shells, dtype=int)
    if n_shells > 1:
        lo = np.full((n_shells, 3), np.inf)
        hi = np.full((n_shells, 3), -np.inf)
        corner_shell = np.repeat(labels, 3)
        np.minimum.at(lo, corner_shell, triangles.reshape(-1, 3))
        np.maximum.at(hi, corner_shell, triangles.reshape(-1, 3))
        first_corner = np.zeros(n_shells, dtype=int)
        first_corner[labels[::-1]] = np.arange(n_faces)[::-1]
        probes = triangles[first_corner, 0]
        for j in range(n_shells):
            inside_box = np.all((lo >= lo[j]) & (hi <= hi[j]), axis=1)
            inside_box[j] = False
            candidates = np.flatnonzero(inside_box)
            if len(candidates) == 0:
                continue
            winding = winding_numbers(probes[candidates], triangles[labels == j])
            depth[candidates[np.abs(winding) > 0.5]] += 1
    size = float(np.linalg.norm(mesh.extents))
    flat = np.abs(shell_volume) <= 1e-9 * max(size, 1e-3) ** 3
    if flat.any():
        raise PartError(
            "no_volume",
            f"{int(flat.sum())} of {n_shells} closed shells enclose no volume (flat or folded "
            "onto themselves)",
            label,
        )
    solid = depth % 2 == 0
    flip = (solid & (shell_volume < 0)) | (~solid & (shell_volume > 0))
    if flip.any():
        faces = mesh.faces.copy()
        flip_face = flip[labels]
        faces[flip_face] = faces[flip_face][:, ::-1]
        mesh = trimesh.Trimesh(mesh.vertices, faces, process=False, validate=False)
        if n_shells == 1:
            repairs.append("inverted the faces: the normals pointed into the part")
        else:
            repairs.append(f"reoriented {int(flip.sum())} of {n_shells} shells")
    n_bodies = int(solid.sum())
    if n_bodies > 1:
        raise PartError(
            "several_bodies",
            f"the mesh holds {n_bodies} separate bodies"
            + (f" (and {n_shells - n_bodies} internal cavities)" if n_shells > n_bodies else "")
            + "; load each body as its own part",
            label,
        )
    volume = float(np.abs(shell_volume[solid]).sum() - np.abs(shell_volume[~solid]).sum())
    if not volume > 1e-9 * max(size, 1e-3) ** 3:
        raise PartError(
            "no_volume",
            f"the closed surface encloses no volume ({volume:.3g} mm^3): it is flat or "
            "folded onto itself",
            label,
        )
    if n_shells > 1:
        repairs.append(f"kept {n_shells - 1} internal cavities as part of the body")
    return mesh


# -- units --------------------------------------------------------------------------------


def _unit_warnings(extents: np.ndarray, units: str, label: str) -> list:
    size = float(np.max(extents))
    low, high = PLAUSIBLE_SIZE_MM
    if low <= size <= high:
        return []
    in_file = size / UNITS[units]
    fits = []
    for unit in ("in", "m", "cm", "mm"):
        scale = UNITS[unit]
        if unit != units and SUGGEST_SIZE_MM[0] <= in_file * scale <= SUGGEST_SIZE_MM[1]:
            fits.append(f"{UNIT_NAMES[unit]} ({in_file * scale:.4g} mm, units={unit!r})")
    what = "small" if size < low else "large"
    text = f"the part is {size:.4g} mm across, {what} for a gripped part"
    if fits:
        text += f"; if the file is in {' or '.join(fits)}, give its units"
    return [text]
