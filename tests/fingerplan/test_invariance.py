"""Seeded property tests: a rigid motion or a re-triangulation of the part files changes
neither the grasps of a part nor the family plan.

The files are OBJ with 12 decimals: binary STL and PLY store float32, whose rounding of
coordinates a metre from the origin (6e-5 mm) alone moves a width by more than 1e-6.
"""

import json
from functools import cache

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from shapely.geometry import Polygon

from fingerplan.family import plan_family
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.model import Settings, load_gripper
from fingerplan.pipeline import PartTask, grasp_stage

GRIPPER = load_gripper("schunk-egl-90")
SETTINGS = Settings(time_limit=30.0)


def family() -> dict:
    """Four parts of different kinds: a box, an L-shaped bracket, a shaft and a plate."""
    bracket = trimesh.creation.extrude_polygon(
        Polygon([(0, 0), (40, 0), (40, 10), (12, 10), (12, 30), (0, 30)]), 20.0
    )
    return {
        "box": trimesh.creation.box((30.0, 20.0, 15.0)),
        "bracket": bracket,
        "shaft": spectrum_part("cylindrical", 4),
        "plate": spectrum_part("flat", 5),
    }


PARTS = family()


def rigid(seed: int) -> np.ndarray:
    """A random rigid transform (4, 4): any rotation, a translation up to 1 m."""
    rng = np.random.default_rng(seed)
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    matrix[:3, 3] = rng.uniform(-1000.0, 1000.0, 3)
    return matrix


def obj(mesh: trimesh.Trimesh) -> bytes:
    return trimesh.exchange.obj.export_obj(mesh, digits=12, include_normals=False).encode()


def moved(mesh: trimesh.Trimesh, seed: int) -> bytes:
    return obj(mesh.copy().apply_transform(rigid(seed)))


def retriangulated(mesh: trimesh.Trimesh) -> bytes:
    vertices, faces = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
    return obj(trimesh.Trimesh(vertices, faces, process=False))


@cache
def grasps_of(name: str, data: bytes) -> list:
    """(kind, width, contact area, epsilon lower, epsilon upper) per grasp of a part, sorted."""
    task = PartTask(name, data, "obj")
    result = grasp_stage(task, GRIPPER, (24.0, 24.0), (0.0, 200.0), SETTINGS)
    assert result.status == "ok", result.reason
    return sorted(
        (
            r.grasp.kind,
            round(r.grasp.width, 4),
            r.grasp.width,
            float(r.grasp.contact_area.sum()),
            r.quality.epsilon_lower,
            r.quality.epsilon_upper,
        )
        for r in result.grasps
    )


def assert_same_grasps(a: list, b: list):
    """Same count and kinds, widths within 1e-6 and contact areas within 1e-5 (relative),
    epsilon brackets that overlap and whose ends agree within the wider bracket's width.

    Both brackets are certified, so the true epsilon lies in both; their ends depend on the
    friction pyramid's orientation in each contact's tangent plane, which the frame sets.
    """
    assert len(a) == len(b), (a, b)
    for x, y in zip(a, b, strict=True):
        assert x[0] == y[0]
        assert x[2] == pytest.approx(y[2], rel=1e-6)
        assert x[3] == pytest.approx(y[3], rel=1e-5, abs=1e-6)
        assert x[4] <= y[5] + 1e-12 and y[4] <= x[5] + 1e-12
        width = max(x[5] - x[4], y[5] - y[4]) + 1e-9
        assert abs(x[4] - y[4]) <= width and abs(x[5] - y[5]) <= width


@pytest.mark.slow
@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), name=st.sampled_from(sorted(PARTS)))
def test_rigid_motion_keeps_the_grasps(seed, name):
    mesh = PARTS[name]
    original = grasps_of(name, obj(mesh))
    assert_same_grasps(grasps_of(name, moved(mesh, seed)), original)


@pytest.mark.parametrize("name", sorted(PARTS))
def test_retriangulation_keeps_the_grasps(name):
    mesh = PARTS[name]
    original = grasps_of(name, obj(mesh))
    assert_same_grasps(grasps_of(name, retriangulated(mesh)), original)


def plan_summary(parts: dict, settings: Settings = SETTINGS) -> dict:
    """What a plan decides, without the file-frame coordinates a rigid motion changes."""
    items = [(name, data, "obj") for name, data in parts.items()]
    plan = plan_family(items, GRIPPER, "wbk-paper", settings)
    record = json.loads(plan.to_json(timings=False))
    assert all(p["warnings"] == [] for p in record["parts"]), record["parts"]
    return {
        "status": record["status"],
        "objective": {k: record["objective"][k] for k in ("gripped", "configurations", "utility")},
        "configurations": [
            (c["id"], tuple(c["right"]), tuple(c["left"]), tuple(c["parts"]))
            for c in record["configurations"]
        ],
        "parts": [
            (
                p["name"],
                p["status"],
                p["configuration"],
                round(p["grasp"]["width"], 5) if p["status"] == "gripped" else None,
            )
            for p in record["parts"]
        ],
    }


@pytest.fixture(scope="module")
def reference_plan():
    return plan_summary({name: obj(mesh) for name, mesh in PARTS.items()})


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_rigid_motion_keeps_the_plan(reference_plan, seed):
    parts = {name: moved(mesh, seed + k) for k, (name, mesh) in enumerate(PARTS.items())}
    assert plan_summary(parts) == reference_plan
    assert reference_plan["objective"]["gripped"] == len(PARTS)


@pytest.mark.slow
def test_retriangulation_keeps_the_plan(reference_plan):
    parts = {name: retriangulated(mesh) for name, mesh in PARTS.items()}
    assert plan_summary(parts) == reference_plan


@pytest.mark.slow
@pytest.mark.parametrize("units, scale", [("in", 25.4), ("m", 1000.0)])
def test_units_keep_the_plan(reference_plan, units, scale):
    parts = {name: obj(mesh.copy().apply_scale(1.0 / scale)) for name, mesh in PARTS.items()}
    assert plan_summary(parts, SETTINGS.replace(units=units)) == reference_plan
