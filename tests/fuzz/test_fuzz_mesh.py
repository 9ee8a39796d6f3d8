"""Fuzzing the part loader: every input ends in a Part or a PartError, never anything else.

Inputs: random bytes in every format; binary STL with corrupted headers, triangle counts
(more, fewer, 0, 2^32 - 1) and bodies; ASCII STL with bad numbers; OBJ, PLY and OFF garbage
and corrupted exports. Cases that once failed are kept in ``tests/data/fuzz`` and as
``@example``s.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import example, given
from hypothesis import strategies as st

from fingerplan.geometry.mesh import Part, PartError, load_part, load_parts
from fingerplan.geometry.pose import pick_pose, stable_poses
from fingerplan.model import Settings, load_gripper
from fingerplan.pipeline import PartTask, grasp_stage

from .harness import fuzz_settings, outcome

# trimesh's parsers warn when they cast NaN or huge numbers; the outcome is what is tested
pytestmark = pytest.mark.filterwarnings("ignore::RuntimeWarning")

FORMATS = ("stl", "obj", "ply", "off", "glb")
REGRESSIONS = Path(__file__).parents[1] / "data" / "fuzz" / "meshes"


def _load(data: bytes, file_type: str):
    result = load_part(data, file_type=file_type)
    if isinstance(result, Part):
        assert result.mesh.is_watertight and result.volume > 0
        assert np.isfinite(result.mesh.vertices).all()
    return result


def _check(kind: str, data: bytes, file_type: str):
    result = outcome(kind, _load, data, file_type)
    assert isinstance(result, (Part, PartError)), type(result)
    return result


def _box_stl() -> bytes:
    return trimesh.creation.box((10.0, 20.0, 30.0)).export(file_type="stl")


def _exports():
    box = trimesh.creation.box((10.0, 20.0, 30.0))
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=8.0)
    out = {}
    for file_type in ("stl", "obj", "ply", "off", "glb"):
        for name, mesh in (("box", box), ("sphere", sphere)):
            data = mesh.export(file_type=file_type)
            out[(name, file_type)] = data.encode() if isinstance(data, str) else data
    out[("box", "stl_ascii")] = trimesh.exchange.stl.export_stl_ascii(box).encode()
    out[("box", "ply_ascii")] = trimesh.exchange.ply.export_ply(box, encoding="ascii")
    return out


EXPORTS = _exports()


# -- random bytes ---------------------------------------------------------------------------


@fuzz_settings(300)
@given(data=st.binary(max_size=4096), file_type=st.sampled_from(FORMATS))
@example(data=b"\x00" * 84, file_type="stl")
@example(data=b"ply\n", file_type="ply")
@example(data=b"OFF\n", file_type="off")
@example(data=b"glTF", file_type="glb")
@example(data=b"f 1 2 3\n", file_type="obj")
def test_random_bytes(data, file_type):
    _check("random bytes", data, file_type)


@fuzz_settings(100)
@given(text=st.text(max_size=2000), file_type=st.sampled_from(FORMATS))
def test_random_text(text, file_type):
    _check("random text", text.encode("utf-8", "surrogatepass"), file_type)


# -- binary STL -----------------------------------------------------------------------------

COUNTS = st.one_of(
    st.sampled_from([0, 1, 11, 12, 13, 2**31 - 1, 2**31, 2**32 - 1]),
    st.integers(0, 2**32 - 1),
)


@fuzz_settings(150)
@given(count=COUNTS, keep=st.integers(0, 12 * 50 + 200))
@example(count=2**32 - 1, keep=600)
@example(count=13, keep=600)
@example(count=11, keep=600)
@example(count=12, keep=650)
def test_binary_stl_triangle_count(count, keep):
    body = _box_stl()[84:]
    data = b"\x00" * 80 + struct.pack("<I", count) + (body + b"\x01" * 200)[:keep]
    _check("binary STL count", data, "stl")


@fuzz_settings(150)
@given(header=st.binary(min_size=80, max_size=80), solid=st.booleans())
def test_binary_stl_header(header, solid):
    if solid:
        header = b"solid " + header[6:]
    data = header + _box_stl()[80:]
    result = _check("binary STL header", data, "stl")
    assert isinstance(result, Part), result  # the header carries no geometry


@pytest.mark.slow
@fuzz_settings(200)
@given(
    source=st.sampled_from(sorted(EXPORTS)),
    edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=8),
    cut=st.one_of(st.none(), st.integers(0, 10**6)),
)
def test_corrupted_exports(source, edits, cut):
    data = bytearray(EXPORTS[source])
    for position, value in edits:
        data[position % len(data)] = value
    if cut is not None:
        data = data[: cut % (len(data) + 1)]
    file_type = source[1].split("_")[0]
    _check(f"corrupted {file_type.upper()}", bytes(data), file_type)


@fuzz_settings(60)
@given(
    floats=st.lists(
        st.floats(width=32, allow_nan=True, allow_infinity=True), min_size=9, max_size=9
    ),
    face=st.integers(0, 11),
)
def test_binary_stl_bad_floats(floats, face):
    record = bytearray(_box_stl())
    offset = 84 + 50 * face + 12
    record[offset : offset + 36] = struct.pack("<9f", *floats)
    _check("binary STL floats", bytes(record), "stl")


# -- ASCII STL ------------------------------------------------------------------------------

BAD_NUMBERS = st.sampled_from(
    [
        "nan",
        "-nan",
        "inf",
        "-inf",
        "1e400",
        "-1e400",
        "1e-400",
        "abc",
        "",
        "1.2.3",
        "0x10",
        "9" * 400,
        "1e",
        "--1",
        "NaN",
        "Infinity",
        "1,5",
        "١٢",
    ]
)
NUMBERS = st.one_of(
    BAD_NUMBERS,
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**30), 10**30).map(str),
)


@st.composite
def ascii_stl(draw):
    box = trimesh.creation.box((10.0, 20.0, 30.0))
    lines = ["solid fuzz"]
    for triangle, normal in zip(box.triangles, box.face_normals, strict=True):
        lines.append("facet normal " + " ".join(f"{x:.6g}" for x in normal))
        lines.append("outer loop")
        lines.extend("vertex " + " ".join(f"{x:.6g}" for x in corner) for corner in triangle)
        lines.append("endloop")
        lines.append("endfacet")
    lines.append("endsolid fuzz")
    for _ in range(draw(st.integers(1, 6))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["number", "drop", "duplicate", "append"]))
        words = lines[i].split()
        if action == "number" and words:
            j = draw(st.integers(0, len(words) - 1))
            words[j] = draw(NUMBERS)
            lines[i] = " ".join(words)
        elif action == "drop":
            del lines[i]
        elif action == "duplicate":
            lines.insert(i, lines[i])
        else:
            lines[i] += " " + draw(NUMBERS)
    return ("\n".join(lines) + "\n").encode("utf-8")


@pytest.mark.slow
@fuzz_settings(250)
@given(data=ascii_stl())
def test_ascii_stl_bad_numbers(data):
    _check("ASCII STL", data, "stl")


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf", "1e400", "abc", "", "1.2.3", "9" * 400])
def test_ascii_stl_each_bad_number_in_a_vertex(bad):
    text = (
        "solid x\nfacet normal 0 0 1\nouter loop\n"
        f"vertex {bad} 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
        "endloop\nendfacet\nendsolid x\n"
    ).encode()
    result = _check("ASCII STL", text, "stl")
    assert isinstance(result, PartError)


# -- OBJ, PLY, OFF --------------------------------------------------------------------------

INDICES = st.one_of(
    st.integers(-20, 20).map(str),
    st.sampled_from(["0", "-1", "99999999999", "1/2/3", "1//1", "a", "1.5", "", "2" * 40]),
)


@st.composite
def obj_text(draw):
    lines = []
    for _ in range(draw(st.integers(0, 12))):
        kind = draw(st.sampled_from(["v", "f", "vn", "vt", "o", "g", "l", "s", "#", "junk"]))
        if kind in ("v", "vn", "vt"):
            n = draw(st.integers(0, 5))
            lines.append(kind + " " + " ".join(draw(NUMBERS) for _ in range(n)))
        elif kind in ("f", "l"):
            n = draw(st.integers(0, 6))
            lines.append(kind + " " + " ".join(draw(INDICES) for _ in range(n)))
        else:
            lines.append(kind + " " + draw(st.text(max_size=10)))
    return "\n".join(lines).encode("utf-8", "surrogatepass")


@pytest.mark.slow
@fuzz_settings(200)
@given(data=obj_text())
@example(data=b"v nan\nf 0")  # once a ValueError from a ragged vertex array
@example(data=b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999\n")
@example(data=b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9\n")
@example(data=b"v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
@example(data=b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n")
def test_obj_garbage(data):
    _check("OBJ", data, "obj")


PLY_COUNTS = st.one_of(
    st.sampled_from([0, 1, 3, 8, 12, 13, 2**31 - 1, 2**32, 2**63, -1]), st.integers(-5, 50)
)
PLY_TYPES = st.sampled_from(
    ["float", "double", "int", "uchar", "char", "short", "uint", "float32", "int8", "bogus"]
)


@st.composite
def ply_file(draw):
    encoding = draw(st.sampled_from(["ascii", "binary_little_endian", "binary_big_endian"]))
    n_vertex, n_face = draw(PLY_COUNTS), draw(PLY_COUNTS)
    vtype = draw(PLY_TYPES)
    count_type, index_type = draw(PLY_TYPES), draw(PLY_TYPES)
    header = (
        f"ply\nformat {encoding} 1.0\nelement vertex {n_vertex}\n"
        f"property {vtype} x\nproperty {vtype} y\nproperty {vtype} z\n"
        f"element face {n_face}\nproperty list {count_type} {index_type} vertex_indices\n"
        "end_header\n"
    ).encode()
    if encoding == "ascii":
        rows = [" ".join(draw(NUMBERS) for _ in range(3)) for _ in range(draw(st.integers(0, 8)))]
        rows += [
            "3 " + " ".join(draw(INDICES) for _ in range(3)) for _ in range(draw(st.integers(0, 8)))
        ]
        body = ("\n".join(rows) + "\n").encode("utf-8", "surrogatepass")
    else:
        body = draw(st.binary(max_size=600))
    return header + body


@fuzz_settings(200)
@given(data=ply_file())
@example(
    data=b"ply\nformat binary_little_endian 1.0\nelement vertex 2147483647\n"
    b"property float x\nproperty float y\nproperty float z\nelement face 0\n"
    b"property list uchar int vertex_indices\nend_header\n" + b"\x00" * 64
)
@example(
    data=b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    b"property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
    b"end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"
)
def test_ply_garbage(data):
    _check("PLY", data, "ply")


@st.composite
def off_file(draw):
    counts = " ".join(str(draw(PLY_COUNTS)) for _ in range(draw(st.integers(0, 3))))
    rows = [" ".join(draw(NUMBERS) for _ in range(3)) for _ in range(draw(st.integers(0, 8)))]
    rows += [
        draw(st.sampled_from(["3", "4", "0", "-1", "99"]))
        + " "
        + " ".join(draw(INDICES) for _ in range(3))
        for _ in range(draw(st.integers(0, 8)))
    ]
    return ("OFF\n" + counts + "\n" + "\n".join(rows) + "\n").encode("utf-8", "surrogatepass")


@pytest.mark.slow
@fuzz_settings(150)
@given(data=off_file())
def test_off_garbage(data):
    _check("OFF", data, "off")


# -- what passes the loader must not break the per-part stage ---------------------------------


@fuzz_settings(25)
@given(
    edits=st.lists(
        st.tuples(st.integers(0, 11), st.integers(0, 8), st.floats(-30.0, 30.0)),
        min_size=1,
        max_size=3,
    )
)
def test_loaded_corrupt_parts_give_a_stage_result(edits):
    data = bytearray(_box_stl())
    for face, coordinate, value in edits:
        offset = 84 + 50 * face + 12 + 4 * coordinate
        data[offset : offset + 4] = struct.pack("<f", value)
    task = PartTask("fuzzed", bytes(data), "stl")
    result = outcome(
        "stage on corrupted STL",
        grasp_stage,
        task,
        GRIPPER,
        (24.0, 24.0),
        (0.0, 200.0),
        Settings(top_grasps=2),
    )
    assert result.status in ("ok", "failed", "no_grasp")
    if result.status == "failed":
        assert result.reason


GRIPPER = load_gripper("schunk-egl-90")


# -- several shells, open seams, every stable pose --------------------------------------------


@fuzz_settings(60)
@given(
    boxes=st.lists(
        st.tuples(
            st.floats(0.5, 30.0),
            st.floats(0.5, 30.0),
            st.floats(0.5, 30.0),
            st.floats(-20.0, 20.0),
            st.floats(-20.0, 20.0),
            st.floats(-20.0, 20.0),
        ),
        min_size=1,
        max_size=5,
    ),
    drop=st.lists(st.integers(0, 59), max_size=3),
    nudge=st.floats(0.0, 0.2),
    split=st.booleans(),
)
def test_random_assemblies_and_seams(boxes, drop, nudge, split):
    # boxes touching, overlapping, nested or apart; faces removed, corners nudged apart
    meshes = [
        trimesh.creation.box((x, y, z)).apply_translation([u, v, w]) for x, y, z, u, v, w in boxes
    ]
    mesh = trimesh.util.concatenate(meshes)
    faces = np.delete(mesh.faces, [d % len(mesh.faces) for d in drop], axis=0)
    vertices = mesh.vertices.copy()
    vertices[: len(vertices) // 3] += nudge
    raw = trimesh.Trimesh(vertices, faces, process=False)
    result = outcome("assemblies and seams", load_parts, raw, split=split)
    if not isinstance(result, PartError):
        for part in result:
            assert part.mesh.is_watertight and part.volume > 0
            poses = outcome("assemblies: poses", stable_poses, part)
            if not isinstance(poses, PartError):
                assert poses and poses[0].index == 0
                error = outcome("assemblies: pose out of range", pick_pose, part, len(poses), poses)
                assert isinstance(error, PartError) and error.reason == "bad_pose"


# -- regressions ----------------------------------------------------------------------------


def _regressions():
    return sorted(REGRESSIONS.glob("*")) if REGRESSIONS.is_dir() else []


@pytest.mark.parametrize("path", _regressions(), ids=lambda p: p.name)
def test_regression_cases(path):
    # the file name ends in the format: case-name.stl, case-name.ply, ...
    _check("regressions", path.read_bytes(), path.suffix.lstrip("."))
