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

**Open seams.** Real exports often leave seams open: the two sides of a seam carry the same
edge cut differently (a T-junction: a long edge on one side, several short ones on the other)
or vertices a hair apart. Open edges are stitched before anything else: open-edge corners
within ``gap_tolerance`` of each other are snapped together, and an open edge with open-edge
corners lying on it is split at them, so that both sides pair up; holes of three or four edges
that remain are filled. A repair that would change the volume by more than
:data:`MAX_REPAIR_VOLUME_FRACTION` is refused (``"unsafe_repair"``): that is a gap, not a seam.

**Several shells.** Closed shells that touch, interpenetrate or nest (within
``gap_tolerance``) are one rigid part, a pressed-in sub-assembly: its mesh is their union
(manifold3d booleans), so volume, mass and centre of mass count any overlap once, collisions
see all of them and the grasp search sees the outer surface only. A shell wholly inside the
material of another one is a cavity (as the file's winding says, or turned so). Bodies further
apart than the tolerance are separate parts: :func:`load_part` refuses them, naming the count
and the gap, and :func:`load_parts` returns each as its own part (``name#1``, ``name#2``...).
"""

from __future__ import annotations

import io
import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from fingerplan.model import InputError
from fingerplan.model.constants import TOLERANCES
from fingerplan.model.settings import UNITS_TO_MM

from .simplify import BYTES_PER_FACE, MAX_FACES, MAX_LOAD_FACES, merge_exact, simplify

__all__ = [
    "UNITS",
    "GAP_TOLERANCE",
    "MAX_SHELLS",
    "MAX_REPAIR_VOLUME_FRACTION",
    "PartError",
    "Part",
    "load_part",
    "load_parts",
    "load_body",
    "winding_numbers",
]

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

GAP_TOLERANCE = 0.05
"""Shells closer than this (mm) touch, and seam corners closer than this are one corner: a
pressed fit is drawn with no gap, and a seam's two sides of one curve differ by far less.
It is a model parameter of reading a mesh (the ``gap_tolerance`` keyword of the loaders), not
a float slack; it is not a planning setting because ``fingerplan check`` re-reads a plan's
parts with the settings plan.json records, and a part must be read the same way every time."""

MAX_SHELLS = 1000
"""A mesh with more closed shells than this is refused (a point cloud of tiny shells, a
whole assembly in one file): each shell costs booleans and containment tests."""

MAX_REPAIR_VOLUME_FRACTION = 0.01
"""Stitching seams and filling small holes may change the volume by at most this fraction."""

PROBES_PER_SHELL = 16
"""Vertices of a shell whose winding numbers decide whether it lies inside another shell."""

PROBE_STEP_REL = 1e-3
"""A probe lies this fraction of its shell's bounding-box diagonal inside the shell, off
the face it starts from."""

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
    "too_many_shells",
    "unsafe_repair",
    "bad_pose",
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
    gap_tolerance: float = GAP_TOLERANCE,
    max_shells: int = MAX_SHELLS,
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
    gap_tolerance : float
        Shells closer than this are one rigid part, and open-edge corners closer than this
        are stitched together, mm (after scaling to mm).
    max_shells : int
        A mesh with more closed shells is refused.

    Returns
    -------
    Part

    Raises
    ------
    PartError
        With ``reason`` ``"empty"`` (no content), ``"no_triangles"``, ``"not_a_mesh"``,
        ``"non_finite"`` (NaN or infinite coordinates), ``"no_volume"`` (open, a triangle
        soup, or zero volume after repair), ``"several_bodies"`` (bodies further apart than
        ``gap_tolerance``: use :func:`load_parts`), ``"too_many_shells"``,
        ``"unsafe_repair"`` (closing the seams would change the volume by more than
        :data:`MAX_REPAIR_VOLUME_FRACTION`), ``"unreadable"`` (missing or corrupt file),
        ``"unsupported"`` (a format trimesh cannot read), ``"too_large"`` (more than
        ``max_load_faces`` faces, or a simplification that does not stay a closed surface)
        or ``"bad_setting"`` (unknown units, non-positive density, face limits,
        tolerance).
    """
    return _load(
        source,
        name,
        units,
        density,
        file_type,
        max_faces,
        max_load_faces,
        gap_tolerance,
        max_shells,
        split=False,
    )[0]


def load_parts(
    source,
    *,
    name: str | None = None,
    units: str = "mm",
    density: float = 2.7,
    file_type: str | None = None,
    max_faces: int = MAX_FACES,
    max_load_faces: int = MAX_LOAD_FACES,
    gap_tolerance: float = GAP_TOLERANCE,
    max_shells: int = MAX_SHELLS,
    split: bool = True,
) -> tuple:
    """Load a part file that may hold several separate parts (one print plate, say).

    Parameters are those of :func:`load_part`, and:

    Parameters
    ----------
    split : bool
        Return each body further than ``gap_tolerance`` from the others as its own part;
        with False this is :func:`load_part` (a file of several bodies is refused).

    Returns
    -------
    tuple of Part
        In the order of each body's first face in the file. With more than one body, each
        is named ``name#1``, ``name#2``, ...; a single body keeps the plain name.

    Raises
    ------
    PartError
        As :func:`load_part`, except ``"several_bodies"`` when ``split`` is True.
    """
    return _load(
        source,
        name,
        units,
        density,
        file_type,
        max_faces,
        max_load_faces,
        gap_tolerance,
        max_shells,
        split=bool(split),
    )


def load_body(source, body: int | None = None, **options) -> Part:
    """Load a whole part file (``body`` None) or one of its separate bodies (0 first).

    ``options`` are those of :func:`load_part`. This is how a plan's part is read back: a
    part of a split file names its ``body``.

    Raises
    ------
    PartError
        As :func:`load_parts`, and ``"bad_setting"`` when the file has no such body.
    """
    if body is None:
        return load_part(source, **options)
    bodies = load_parts(source, **options)
    if isinstance(body, bool) or not isinstance(body, int) or not 0 <= body < len(bodies):
        raise PartError(
            "bad_setting",
            f"there is no body {body!r}: the file holds {len(bodies)}, numbered from 0",
            _label(source, options.get("name")),
        )
    return bodies[body]


def _load(
    source,
    name,
    units,
    density,
    file_type,
    max_faces,
    max_load_faces,
    gap_tolerance,
    max_shells,
    split,
) -> tuple:
    label = _label(source, name)
    if units not in UNITS:
        raise PartError(
            "bad_setting", f"unknown units {units!r}; use one of {', '.join(UNITS)}", label
        )
    if not (np.isfinite(density) and density > 0):
        raise PartError("bad_setting", f"density must be positive g/cm^3, got {density!r}", label)
    for key, value, low in (
        ("max_faces", max_faces, 4),
        ("max_load_faces", max_load_faces, 4),
        ("max_shells", max_shells, 1),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise PartError(
                "bad_setting", f"{key} must be an integer >= {low}, got {value!r}", label
            )
    if (
        isinstance(gap_tolerance, bool)
        or not isinstance(gap_tolerance, (int, float))
        or not (np.isfinite(gap_tolerance) and gap_tolerance >= 0)
    ):
        raise PartError(
            "bad_setting", f"gap_tolerance must be a length >= 0 mm, got {gap_tolerance!r}", label
        )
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
    mesh = _repair(mesh, file_normals, repairs, label, float(gap_tolerance))
    bodies = _solids(mesh, repairs, label, float(gap_tolerance), max_shells, split)
    parts = []
    for k, (body, body_repairs) in enumerate(bodies):
        part_name = f"{label}#{k + 1}" if len(bodies) > 1 else label
        parts.append(
            _part(
                body,
                part_name,
                source,
                units,
                scale,
                density,
                repairs + body_repairs,
                original_faces,
                error,
            )
        )
    return tuple(parts)


def _part(mesh, label, source, units, scale, density, repairs, original_faces, error) -> Part:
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


def _repair(
    mesh: trimesh.Trimesh, file_normals, repairs: list, label: str, gap_tolerance: float = 0.0
) -> trimesh.Trimesh:
    """Make the safe repairs, listing each in ``repairs``; refuse what holds no volume."""
    n_faces = len(mesh.faces)
    _check_normals(mesh.face_normals, file_normals, repairs)
    n_vertices = len(mesh.vertices)
    mesh.merge_vertices()
    if len(mesh.vertices) < n_vertices:
        repairs.append(f"merged duplicate vertices: {n_vertices} -> {len(mesh.vertices)} vertices")
    mesh = _drop_degenerate(mesh, repairs)
    if len(mesh.faces) == 0:
        raise PartError("no_volume", f"all {n_faces} triangles are degenerate", label)
    if not mesh.is_watertight and _is_soup(mesh):
        raise PartError("no_volume", _why_open(mesh), label)
    change = 0.0
    stitched = 0
    if not mesh.is_watertight and gap_tolerance > 0:
        mesh, change, stitched = _stitch(mesh, gap_tolerance, repairs)
    filled = np.zeros((0, 3), np.int64)
    if not mesh.is_watertight:
        before = len(mesh.faces)
        trimesh.repair.fill_holes(mesh)
        if len(mesh.faces) > before and mesh.is_watertight:
            repairs.append(f"filled small holes with {len(mesh.faces) - before} faces")
            filled = np.arange(before, len(mesh.faces))
    if not mesh.is_watertight:
        text = _why_open(mesh)
        if stitched:
            text = text.replace(
                "open edges", f"open edges left (of {stitched + _open_edges(mesh)})", 1
            )
        raise PartError("no_volume", text, label)
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        repairs.append("made the winding of the faces consistent")
        if not mesh.is_winding_consistent:
            raise PartError(
                "no_volume",
                "the surface is not orientable (its faces cannot be wound consistently)",
                label,
            )
    if stitched or len(filled):
        change += _fill_volume(mesh, filled)
        volume = abs(float(mesh.volume))
        if change > MAX_REPAIR_VOLUME_FRACTION * volume:
            percent = 100 * change / max(volume, TOLERANCES.tiny)
            raise PartError(
                "unsafe_repair",
                f"closing the open edges would change the volume by {percent:.2g} % (more "
                f"than {100 * MAX_REPAIR_VOLUME_FRACTION:g} %): the surface has gaps, not "
                "seams; close it in CAD and export it again",
                label,
            )
    return mesh


def _drop_degenerate(mesh: trimesh.Trimesh, repairs: list) -> trimesh.Trimesh:
    """Remove faces with a repeated vertex, duplicates, zero-area faces and unused vertices."""
    faces = mesh.faces
    collapsed = (
        (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])
    )
    if collapsed.any():
        mesh.update_faces(~collapsed)
        repairs.append(f"removed {int(collapsed.sum())} faces with a repeated vertex")
    mesh = _drop_duplicates(mesh, repairs)
    zero_area = mesh.area_faces <= TOLERANCES.zero_area * max(float(mesh.scale), 1.0) ** 2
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
    return mesh


def _drop_duplicates(mesh: trimesh.Trimesh, repairs: list) -> trimesh.Trimesh:
    """Remove duplicate faces; a face and its reverse where two shells touch both go.

    Two solids drawn touching over shared triangles (halves of a split body, an insert
    filling a cavity) carry each shared triangle twice, wound opposite ways: removing both
    leaves the surface of their union. That is done only when it leaves the surface closed;
    otherwise one copy of each duplicate stays.
    """
    faces = np.asarray(mesh.faces)
    key = np.sort(faces, axis=1)
    _, first, inverse, counts = np.unique(
        key, axis=0, return_index=True, return_inverse=True, return_counts=True
    )
    inverse = inverse.reshape(-1)
    if (counts == 1).all():
        return mesh
    keep_one = np.zeros(len(faces), bool)
    keep_one[first] = True
    # orientation of each face relative to its sorted corners: the cyclic order after the
    # smallest corner
    smallest = np.argmin(faces, axis=1)
    rows = np.arange(len(faces))
    after = faces[rows, (smallest + 1) % 3] < faces[rows, (smallest + 2) % 3]
    ups = np.bincount(inverse, weights=after, minlength=len(counts))
    opposite = (counts == 2) & (ups == 1)
    if opposite.any():
        trial = mesh.copy()
        trial.update_faces(keep_one & ~opposite[inverse])
        one = mesh.copy()
        one.update_faces(keep_one)
        if trial.is_watertight or not one.is_watertight:
            repairs.append(
                f"removed {int(opposite.sum())} pairs of coincident faces wound opposite ways "
                "(where two shells touch)"
            )
            extra = int((~keep_one).sum()) - int(opposite.sum())
            if extra:
                repairs.append(f"removed {extra} duplicate faces")
            return trial
    mesh.update_faces(keep_one)
    repairs.append(f"removed {int((~keep_one).sum())} duplicate faces")
    return mesh


def _open_edges(mesh: trimesh.Trimesh) -> int:
    counts = np.bincount(mesh.edges_unique_inverse, minlength=len(mesh.edges_unique))
    return int((counts == 1).sum())


def _cone_volumes(triangles: np.ndarray, apex: np.ndarray) -> np.ndarray:
    """Signed volumes (k,) of the tetrahedra from ``apex`` (k, 3) to ``triangles`` (k, 3, 3)."""
    a, b, c = (triangles[:, i] - apex for i in range(3))
    return np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0


STITCH_PASSES = 8
"""Rounds of T-junction splitting (a face with T-junctions on two edges takes two)."""


def _stitch(mesh: trimesh.Trimesh, tol: float, repairs: list):
    """Close open seams: snap open-edge corners together, split open edges at T-junctions.

    Returns ``(mesh, volume change mm^3, open edges closed)``. Only corners of open edges
    move, by at most ``tol``; the volume change is what the faces sweep as their corners move
    (first order) plus the slivers the T-junction splits add.
    """
    open_before = _open_edges(mesh)
    vertices = np.array(mesh.vertices, dtype=float)
    faces = np.array(mesh.faces, dtype=np.int64)
    change = 0.0
    n_snapped = 0
    # corners of open edges closer than tol become one corner
    corners = np.unique(_boundary_edges(faces)[0])
    pairs = cKDTree(vertices[corners]).query_pairs(tol, output_type="ndarray")
    if len(pairs):
        n = len(corners)
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, group = connected_components(graph, directed=False)
        first = np.full(group.max() + 1, n)
        np.minimum.at(first, group, np.arange(n))
        target = np.arange(len(vertices))
        target[corners] = corners[first[group]]
        new = target[faces]
        changed = np.any(new != faces, axis=1)
        n_snapped = int((target != np.arange(len(vertices))).sum())
        before = vertices[faces[changed]]
        after = vertices[new[changed]]
        # first order: each face sweeps its area along the mean move of its corners
        area_normal = np.cross(before[:, 1] - before[:, 0], before[:, 2] - before[:, 0]) / 2
        swept = np.einsum("ij,ij->i", area_normal, (after - before).mean(axis=1))
        change += float(np.abs(swept).sum())
        faces = new
        keep = (
            (faces[:, 0] != faces[:, 1])
            & (faces[:, 1] != faces[:, 2])
            & (faces[:, 2] != faces[:, 0])
        )
        faces = faces[keep]
        _, first_face = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
        faces = faces[np.sort(first_face)]
    n_split = 0
    for _ in range(STITCH_PASSES):
        faces, split, moved = _split_t_junctions(vertices, faces, tol)
        if not split:
            break
        n_split += split
        change += moved
    if n_snapped == 0 and n_split == 0:
        return mesh, 0.0, 0
    stitched = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    stitched.remove_unreferenced_vertices()
    closed = open_before - _open_edges(stitched)
    if closed <= 0:
        return mesh, 0.0, 0
    how = []
    if n_snapped:
        how.append(f"{n_snapped} corners snapped together")
    if n_split:
        how.append(f"{n_split} edges split at T-junctions")
    repairs.append(
        f"stitched open seams within {tol:g} mm: closed {closed} of {open_before} open edges "
        f"({', '.join(how)})"
    )
    return stitched, change, closed


def _boundary_edges(faces: np.ndarray):
    """Open edges as ``(edges (m, 2) in face order, face (m,), corner (m,))``."""
    edges = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    key = np.sort(edges, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    once = np.flatnonzero(counts[inverse.reshape(-1)] == 1)
    return edges[once], once // 3, once % 3


def _split_t_junctions(vertices: np.ndarray, faces: np.ndarray, tol: float):
    """Split open edges at open-edge corners lying on them (one edge per face per call).

    Returns ``(faces, edges split, volume change bound)``.
    """
    edges, face, corner = _boundary_edges(faces)
    if len(edges) == 0:
        return faces, 0, 0.0
    corners = np.unique(edges)
    start, end = vertices[edges[:, 0]], vertices[edges[:, 1]]
    length = np.linalg.norm(end - start, axis=1)
    tree = cKDTree(vertices[corners])
    near = tree.query_ball_point((start + end) / 2, length / 2 + tol)
    counts = np.array([len(n) for n in near])
    if counts.sum() == 0:
        return faces, 0, 0.0
    edge_of = np.repeat(np.arange(len(edges)), counts)
    point = corners[np.concatenate([np.asarray(n, dtype=np.int64) for n in near])]
    third = faces[face[edge_of], (corner[edge_of] + 2) % 3]
    ok = (point != edges[edge_of, 0]) & (point != edges[edge_of, 1]) & (point != third)
    edge_of, point = edge_of[ok], point[ok]
    d = end[edge_of] - start[edge_of]
    t = np.einsum("ij,ij->i", vertices[point] - start[edge_of], d) / np.maximum(
        length[edge_of] ** 2, TOLERANCES.tiny
    )
    off = np.linalg.norm(vertices[point] - start[edge_of] - t[:, None] * d, axis=1)
    margin = tol / np.maximum(length[edge_of], TOLERANCES.tiny)
    ok = (off <= tol) & (t > margin) & (t < 1 - margin)
    edge_of, point, t = edge_of[ok], point[ok], t[ok]
    if len(edge_of) == 0:
        return faces, 0, 0.0
    # one edge per face in this call: the first open edge of the face that has T-junctions
    edge_ids = np.unique(edge_of)
    _, first = np.unique(face[edge_ids], return_index=True)
    chosen = np.zeros(len(edges), bool)
    chosen[edge_ids[first]] = True
    pick = chosen[edge_of]
    edge_of, point, t = edge_of[pick], point[pick], t[pick]
    order = np.lexsort((t, edge_of))
    edge_of, point = edge_of[order], point[order]
    new_faces = []
    change = 0.0
    split_faces = []
    for e in np.unique(edge_of):
        inside = point[edge_of == e]
        a, b = edges[e]
        c = faces[face[e], (corner[e] + 2) % 3]
        chain = np.concatenate([[a], inside, [b]])
        fan = np.stack([chain[:-1], chain[1:], np.full(len(chain) - 1, c)], axis=1)
        new_faces.append(fan)
        split_faces.append(face[e])
        apex = vertices[faces[face[e]]].mean(axis=0)[None]
        change += abs(
            float(_cone_volumes(vertices[fan], apex).sum())
            - float(_cone_volumes(vertices[faces[face[e]]][None], apex)[0])
        )
    keep = np.ones(len(faces), bool)
    keep[split_faces] = False
    faces = np.vstack([faces[keep], *new_faces])
    return faces, len(split_faces), change


def _fill_volume(mesh: trimesh.Trimesh, filled: np.ndarray) -> float:
    """Volume bound (mm^3) of the faces that filled holes: each hole's cap against a cone.

    A planar cap adds nothing beyond the cone from its own corners' centroid; a warped one
    adds the volume between the two.
    """
    if len(filled) == 0:
        return 0.0
    faces = mesh.faces[filled]
    n = len(faces)
    edges = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    key = np.sort(edges, axis=1)
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    owner = np.repeat(np.arange(n), 3)
    order = np.argsort(inverse, kind="stable")
    same = inverse[order][1:] == inverse[order][:-1]
    links = np.stack([owner[order][:-1][same], owner[order][1:][same]], axis=1)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    _, hole = connected_components(graph, directed=False)
    total = 0.0
    triangles = np.asarray(mesh.vertices)[faces]
    for h in range(hole.max() + 1):
        tri = triangles[hole == h]
        apex = tri.reshape(-1, 3).mean(axis=0)[None]
        total += abs(float(_cone_volumes(tri, apex).sum()))
    return total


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


def _solids(
    mesh: trimesh.Trimesh,
    repairs: list,
    label: str,
    tol: float = GAP_TOLERANCE,
    max_shells: int = MAX_SHELLS,
    split: bool = False,
) -> list:
    """Orient every shell outward (cavities inward) and join the shells into rigid bodies.

    Returns a list of ``(mesh, repairs of that body)``: one entry, unless ``split`` and the
    mesh holds bodies further apart than ``tol``.
    """
    n_faces = len(mesh.faces)
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=n_faces)
    n_shells = int(labels.max()) + 1
    if n_shells > max_shells:
        raise PartError(
            "too_many_shells",
            f"the mesh holds {n_shells:,} closed shells, more than the {max_shells:,} one part "
            "may have; export the part alone, or fewer bodies per file",
            label,
        )
    triangles = mesh.triangles
    signed = np.einsum("ij,ij->i", triangles[:, 0], np.cross(triangles[:, 1], triangles[:, 2]))
    shell_volume = np.bincount(labels, weights=signed / 6.0, minlength=n_shells)
    size = float(np.linalg.norm(mesh.extents))
    flat = np.abs(shell_volume) <= TOLERANCES.zero_volume * max(size, 1e-3) ** 3
    if flat.any():
        raise PartError(
            "no_volume",
            f"{int(flat.sum())} of {n_shells} closed shells enclose no volume (flat or folded "
            "onto themselves)",
            label,
        )
    inside = _containment(mesh, labels, n_shells, shell_volume) if n_shells > 1 else {}
    depth = np.zeros(n_shells, dtype=int)
    for i, containers in inside.items():
        depth[i] = len(containers)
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
    # a body is a solid shell with the cavities directly inside it
    body = np.arange(n_shells)
    for i in np.flatnonzero(~solid):
        parents = [j for j in inside.get(i, ()) if depth[j] == depth[i] - 1]
        body[i] = parents[0] if parents else i
    bodies = np.flatnonzero(solid)
    volume = float(np.abs(shell_volume[solid]).sum() - np.abs(shell_volume[~solid]).sum())
    if not volume > TOLERANCES.zero_volume * max(size, 1e-3) ** 3:
        raise PartError(
            "no_volume",
            f"the closed surface encloses no volume ({volume:.3g} mm^3): it is flat or "
            "folded onto itself",
            label,
        )
    n_cavities = n_shells - len(bodies)
    if len(bodies) == 1:
        if n_shells > 1:
            repairs.append(f"kept {n_shells - 1} internal cavities as part of the body")
        return [(mesh, [])]
    return _join_bodies(mesh, labels, body, bodies, n_cavities, tol, label, split)


def _containment(
    mesh: trimesh.Trimesh, labels: np.ndarray, n_shells: int, shell_volume: np.ndarray
) -> dict:
    """Which shells each shell lies wholly inside: ``{shell: [containing shells]}``.

    A shell's region is inside another's when its bounding box is, and the winding numbers
    with respect to the other of up to :data:`PROBES_PER_SHELL` points just inside the
    shell (face centres moved a thousandth of its size inwards) are all about one. A shell
    that touches another from outside, or passes through it, is not inside it; one that
    fills another's cavity exactly is.
    """
    triangles = mesh.triangles
    lo = np.full((n_shells, 3), np.inf)
    hi = np.full((n_shells, 3), -np.inf)
    corner_shell = np.repeat(labels, 3)
    np.minimum.at(lo, corner_shell, triangles.reshape(-1, 3))
    np.maximum.at(hi, corner_shell, triangles.reshape(-1, 3))
    order = np.argsort(labels, kind="stable")
    starts = np.searchsorted(labels[order], np.arange(n_shells + 1))
    normals = np.asarray(mesh.face_normals)
    centres = triangles.mean(axis=1)
    probes = []
    for j in range(n_shells):
        faces = order[starts[j] : starts[j + 1]]
        faces = faces[np.round(np.linspace(0, len(faces) - 1, PROBES_PER_SHELL)).astype(int)]
        inward = -np.sign(shell_volume[j]) * normals[faces]
        step = PROBE_STEP_REL * float(np.linalg.norm(hi[j] - lo[j]))
        probes.append(centres[faces] + step * inward)
    inside = {}
    for j in range(n_shells):
        within = np.all((lo >= lo[j]) & (hi <= hi[j]), axis=1)
        within[j] = False
        candidates = np.flatnonzero(within)
        if len(candidates) == 0:
            continue
        shell_triangles = triangles[order[starts[j] : starts[j + 1]]]
        for i in candidates:
            winding = np.abs(winding_numbers(probes[i], shell_triangles))
            if winding.min() > 0.5:
                inside.setdefault(int(i), []).append(j)
    return inside


def _body_manifold(vertices: np.ndarray, faces: np.ndarray):
    """Return a manifold3d solid of one body's faces (None when manifold3d refuses it)."""
    import manifold3d

    used, local = np.unique(faces, return_inverse=True)
    try:
        solid = manifold3d.Manifold(
            manifold3d.Mesh64(
                vert_properties=np.ascontiguousarray(vertices[used], dtype=np.float64),
                tri_verts=np.ascontiguousarray(local.reshape(-1, 3), dtype=np.uint64),
            )
        )
    except Exception:  # manifold3d raises on malformed input: that body is refused below
        return None
    if solid.status() != manifold3d.Error.NoError or solid.is_empty():
        return None
    return solid


def _join_bodies(mesh, labels, body, bodies, n_cavities, tol, label, split) -> list:
    """Join bodies within ``tol`` of each other into one rigid part each (their union)."""
    import manifold3d

    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces)
    face_body = body[labels]
    solids, boxes, first_face = [], [], []
    for b in bodies:
        mine = faces[face_body == b]
        solid = _body_manifold(vertices, mine)
        if solid is None:
            raise PartError(
                "no_volume",
                f"one of the {len(bodies)} bodies is not a closed manifold solid that can be "
                "joined to the others",
                label,
            )
        solids.append(solid)
        corners = vertices[np.unique(mine)]
        boxes.append((corners.min(axis=0), corners.max(axis=0)))
        first_face.append(int(np.flatnonzero(face_body == b)[0]))
    n = len(bodies)
    lo = np.array([box[0] for box in boxes])
    hi = np.array([box[1] for box in boxes])
    links = []
    for i in range(n):
        for j in range(i + 1, n):
            if np.any(lo[i] > hi[j] + tol) or np.any(lo[j] > hi[i] + tol):
                continue
            if solids[i].min_gap(solids[j], 2 * tol + TOLERANCES.length) <= tol:
                links.append((i, j))
    links = np.array(links, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    n_groups, group = connected_components(graph, directed=False)
    # groups in the order of their first face in the file
    first = np.full(n_groups, np.iinfo(np.int64).max)
    np.minimum.at(first, group, np.array(first_face))
    rank = np.argsort(np.argsort(first))
    group = rank[group]
    if n_groups > 1 and not split:
        gap = _smallest_gap(solids, group, lo, hi)
        raise PartError(
            "several_bodies",
            f"the mesh holds {n_groups} separate bodies"
            + (f" (and {n_cavities} internal cavities)" if n_cavities else "")
            + f", the nearest two {gap:.3g} mm apart (more than the {tol:g} mm within which "
            "shells are one part); plan each body as its own part with --split "
            "(load_parts, split=True)",
            label,
        )
    out = []
    for g in range(n_groups):
        members = np.flatnonzero(group == g)
        if len(members) == 1:
            mine = face_body == bodies[members[0]]
            part = trimesh.Trimesh(vertices, faces[mine], process=False, validate=False)
            part.remove_unreferenced_vertices()
            notes = []
            cavities = len(np.unique(labels[mine])) - 1
            if cavities:
                notes.append(f"kept {cavities} internal cavities as part of the body")
            out.append((part, notes))
            continue
        union = manifold3d.Manifold.batch_boolean(
            [solids[k] for k in members], manifold3d.OpType.Add
        )
        joined = _from_manifold(union)
        if joined is None:
            raise PartError(
                "no_volume",
                f"the union of {len(members)} touching shells is not a closed solid",
                label,
            )
        overlap = sum(solids[k].volume() for k in members) - union.volume()
        shells = int(sum(len(np.unique(labels[face_body == bodies[k]])) for k in members))
        notes = [
            f"joined {shells} shells that touch, overlap or nest (within {tol:g} mm) into one "
            f"rigid part, their union ({max(overlap, 0.0):.3g} mm^3 of overlap counted once)"
        ]
        out.append((joined, notes))
    return out


def _from_manifold(solid):
    """Return a trimesh of a manifold3d solid (None when it is not a closed solid)."""
    out = solid.to_mesh64()
    vertices = np.asarray(out.vert_properties, dtype=float)[:, :3]
    faces = np.asarray(out.tri_verts, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return None
    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    if not mesh.is_watertight:
        mesh.merge_vertices()
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        return None
    return mesh


def _smallest_gap(solids, group, lo, hi) -> float:
    """Distance between the nearest two groups of bodies, mm."""
    n = len(solids)
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            if group[i] != group[j]:
                apart = np.maximum(0.0, np.maximum(lo[i] - hi[j], lo[j] - hi[i]))
                pairs.append((float(np.linalg.norm(apart)), i, j))
    pairs.sort()
    best = np.inf
    for bound, i, j in pairs[:8]:
        if bound >= best:
            break
        search = max(2 * bound, 1.0) + float(np.linalg.norm(hi[i] - lo[i]))
        best = min(best, solids[i].min_gap(solids[j], search))
    return float(best)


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
