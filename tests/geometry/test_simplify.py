import time

import numpy as np
import pytest
import trimesh

from fingerplan.geometry.grasps import find_grasps
from fingerplan.geometry.mesh import PartError, load_part
from fingerplan.geometry.pose import stable_pose
from fingerplan.geometry.simplify import hausdorff_distance, merge_exact, simplify
from fingerplan.model import InputError, Settings
from fingerplan.pipeline import PartTask, grasp_stage

STL_RECORD = np.dtype([("normal", "<f4", 3), ("triangle", "<f4", (3, 3)), ("attribute", "<u2")])


def stl_bytes(triangles: np.ndarray) -> bytes:
    """Binary STL of triangles (m, 3, 3), without facet normals (as many exporters write)."""
    records = np.zeros(len(triangles), STL_RECORD)
    records["triangle"] = triangles
    return b"\0" * 80 + np.uint32(len(triangles)).tobytes() + records.tobytes()


def grid_box(n: int, size=(40.0, 30.0, 20.0)) -> np.ndarray:
    """Triangles (12 n^2, 3, 3) of a box with each face split into an n x n grid."""
    half = np.asarray(size) / 2
    t = np.linspace(-1.0, 1.0, n + 1)
    u, v = np.meshgrid(t, t, indexing="ij")
    out = []
    for axis in range(3):
        a, b = (k for k in range(3) if k != axis)
        for sign in (-1.0, 1.0):
            grid = np.zeros((n + 1, n + 1, 3))
            grid[..., axis], grid[..., a], grid[..., b] = sign, u, v
            grid *= half
            p00, p10 = grid[:-1, :-1].reshape(-1, 3), grid[1:, :-1].reshape(-1, 3)
            p01, p11 = grid[:-1, 1:].reshape(-1, 3), grid[1:, 1:].reshape(-1, 3)
            tri = np.concatenate([np.stack([p00, p10, p11], 1), np.stack([p00, p11, p01], 1)])
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            inward = normal[:, axis] * sign < 0
            tri[inward] = tri[inward][:, ::-1]
            out.append(tri)
    return np.concatenate(out)


def uv_sphere(n: int, radius: float) -> np.ndarray:
    """Triangles (about 4 n^2, 3, 3) of a sphere: n latitude bands, 2 n longitudes."""
    theta = np.linspace(0.0, np.pi, n + 1)
    phi = np.linspace(0.0, 2 * np.pi, 2 * n + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    grid = radius * np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
    grid[0], grid[-1] = grid[0, 0], grid[-1, 0]  # the poles are one point each
    grid[:, -1] = grid[:, 0]  # and the seam closes exactly
    p00, p10 = grid[:-1, :-1].reshape(-1, 3), grid[1:, :-1].reshape(-1, 3)
    p01, p11 = grid[:-1, 1:].reshape(-1, 3), grid[1:, 1:].reshape(-1, 3)
    tri = np.concatenate([np.stack([p00, p10, p11], 1), np.stack([p00, p11, p01], 1)])
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return tri[area > 0]


def test_merge_exact_matches_trimesh():
    mesh = trimesh.creation.icosphere(subdivisions=3)
    triangles = mesh.triangles
    vertices, faces = merge_exact(
        triangles.reshape(-1, 3), np.arange(3 * len(mesh.faces)).reshape(-1, 3)
    )
    assert len(vertices) == len(mesh.vertices)
    np.testing.assert_array_equal(vertices[faces], triangles)


def test_merge_exact_joins_negative_zero():
    vertices = np.array([[0.0, 1.0, 2.0], [-0.0, 1.0, 2.0], [3.0, 4.0, 5.0]])
    merged, faces = merge_exact(vertices, np.array([[0, 1, 2]]))
    assert len(merged) == 2 and faces.tolist() == [[0, 0, 1]]


@pytest.mark.slow
def test_hausdorff_of_a_scaled_sphere_is_the_offset():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=20.0)
    grown = sphere.copy()
    grown.apply_scale(1.01)
    distance, points = hausdorff_distance(
        sphere.vertices, sphere.faces, grown.vertices, grown.faces
    )
    assert points > 0
    assert distance == pytest.approx(0.2, rel=0.02)


def test_simplify_keeps_flat_faces_exactly():
    triangles = grid_box(20)
    vertices, faces = merge_exact(
        triangles.reshape(-1, 3), np.arange(3 * len(triangles)).reshape(-1, 3)
    )
    result = simplify(vertices, faces, 500)
    assert len(result.faces) <= 500
    assert result.hausdorff < 1e-9
    assert trimesh.Trimesh(result.vertices, result.faces).volume == pytest.approx(24000.0)


@pytest.mark.slow
def test_small_limit_simplifies_and_plans(egl90):
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=15.0)  # 5120 faces
    data = mesh.export(file_type="stl")
    part = load_part(data, file_type="stl", max_faces=1000)
    assert len(part.mesh.faces) <= 1000 and part.original_faces == 5120
    assert 0 < part.simplification_error < 0.2
    assert any("Hausdorff" in r for r in part.repairs)
    assert any("Hausdorff" in w for w in part.warnings)
    stage = grasp_stage(
        PartTask("ball", data, "stl"),
        egl90,
        (24.0, 24.0),
        (0.0, 200.0),
        Settings(max_faces=1000, top_grasps=2),
    )
    assert stage.status == "ok" and len(stage.faces) <= 1000
    assert any("Hausdorff" in w for w in stage.warnings)


@pytest.mark.slow
def test_two_million_face_box_is_simplified_and_keeps_its_grasps():
    triangles = grid_box(410)  # 2,017,200 faces, a 100 MB binary STL
    data = stl_bytes(triangles)
    start = time.perf_counter()
    part = load_part(data, file_type="stl")
    seconds = time.perf_counter() - start
    assert part.original_faces == 2_017_200
    assert len(part.mesh.faces) <= 200_000
    assert part.simplification_error < 1e-9  # quadric collapse keeps flat faces flat
    assert part.volume == pytest.approx(24000.0)
    assert seconds < 120
    box = load_part(stl_bytes(trimesh.creation.box((40.0, 30.0, 20.0)).triangles), file_type="stl")
    found = [find_grasps(p, stable_pose(p), min_pad_bottom=1.0) for p in (part, box)]
    assert len(found[0].grasps) == len(found[1].grasps) > 0
    for big, small in zip(*(sorted(f.grasps, key=lambda g: g.width) for f in found), strict=True):
        assert big.width == pytest.approx(small.width, rel=1e-9)
        np.testing.assert_allclose(big.contact_area, small.contact_area, rtol=1e-6)


@pytest.mark.slow
def test_million_face_sphere_states_its_error():
    radius = 20.0
    triangles = uv_sphere(500, radius)  # 998,000 faces
    part = load_part(stl_bytes(triangles), file_type="stl", max_faces=50_000)
    assert part.original_faces == len(triangles) and len(part.mesh.faces) <= 50_000
    error = part.simplification_error
    # independent of the loader's measure: the simplified surface against the exact sphere,
    # less the dense tessellation's own chord error
    chord = radius * (1 - np.cos(np.pi / 500))  # at most 0.0004 mm
    mesh = part.mesh
    off_sphere = max(
        np.abs(np.linalg.norm(mesh.vertices, axis=1) - radius).max(),
        np.abs(np.linalg.norm(mesh.triangles_center, axis=1) - radius).max(),
    )
    assert off_sphere - chord <= error + 1e-6
    assert error < 0.05
    assert part.volume == pytest.approx(4 / 3 * np.pi * radius**3, rel=1e-3)


def test_refused_above_the_load_limit_before_reading(tmp_path):
    path = tmp_path / "huge.stl"
    count = 6_000_000
    with open(path, "wb") as handle:  # a sparse 300 MB file: header and size say 6 M faces
        handle.write(b"\0" * 80 + np.uint32(count).tobytes())
        handle.truncate(84 + 50 * count)
    start = time.perf_counter()
    with pytest.raises(PartError) as error:
        load_part(path)
    assert time.perf_counter() - start < 1.0
    assert error.value.reason == "too_large" and "6,000,000 faces" in str(error.value)


@pytest.mark.parametrize(
    "data, file_type",
    [
        (b"\0" * 80 + np.uint32(2**32 - 1).tobytes(), "stl"),
        (
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
            b"property float y\nproperty float z\nelement face 4000000000\n"
            b"property list uchar int vertex_indices\nend_header\n",
            "ply",
        ),
        (b"OFF\n3 9000000000 0\n0 0 0\n1 0 0\n0 1 0\n", "off"),
        (b"OFF\n3 1" + b"0" * 400 + b" 0\n0 0 0\n1 0 0\n0 1 0\n", "off"),
    ],
    ids=["stl-count", "ply-header", "off-header", "off-header-beyond-float"],
)
def test_huge_declared_counts_are_refused_or_unreadable(data, file_type):
    with pytest.raises(PartError) as error:
        load_part(data, file_type=file_type)
    assert error.value.reason in ("too_large", "unreadable")


def test_limits_count_text_formats():
    box = trimesh.creation.box((10.0, 10.0, 10.0))
    for file_type in ("obj", "off", "ply"):
        data = box.export(file_type=file_type)
        data = data.encode() if isinstance(data, str) else data
        with pytest.raises(PartError) as error:
            load_part(data, file_type=file_type, max_load_faces=8)
        assert error.value.reason == "too_large", file_type
    ascii_stl = trimesh.exchange.stl.export_stl_ascii(box).encode()
    with pytest.raises(PartError) as error:
        load_part(ascii_stl, file_type="stl", max_load_faces=8)
    assert error.value.reason == "too_large"


def test_bad_limits_are_settings_errors():
    data = trimesh.creation.box((10.0, 10.0, 10.0)).export(file_type="stl")
    with pytest.raises(PartError) as error:
        load_part(data, file_type="stl", max_faces=0)
    assert error.value.reason == "bad_setting"
    with pytest.raises(InputError):
        Settings(max_load_faces=-1)
