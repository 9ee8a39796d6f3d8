"""Planned grasps to simulate: a 30 mm aluminium cube and a small family, with their plans.

The decomposition cache of every test lives in a temporary folder (``FINGERPLAN_CACHE``).
"""

import copy
import json

import pytest
import trimesh

from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.model import Settings


@pytest.fixture(scope="session", autouse=True)
def decomposition_cache(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cache")
    mp = pytest.MonkeyPatch()
    mp.setenv("FINGERPLAN_CACHE", str(folder))
    yield folder
    mp.undo()


def _plan(paths):
    from fingerplan.family import plan_family

    plan = plan_family(paths, "schunk-egl-90", "wbk-paper", Settings(time_limit=20, top_grasps=6))
    return json.loads(plan.to_json())


@pytest.fixture(scope="session")
def cube_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cube")
    path = folder / "cube30.stl"
    trimesh.creation.box([30.0, 30.0, 30.0]).export(path)
    return [path]


@pytest.fixture(scope="session")
def cube_plan_data(cube_files):
    """plan.json (a dict) of a 30 mm aluminium cube with the EGL 90 and wbk-paper."""
    return _plan(cube_files)


@pytest.fixture
def cube_plan(cube_plan_data):
    return copy.deepcopy(cube_plan_data)


@pytest.fixture(scope="session")
def family_files(tmp_path_factory):
    """A flat part, a cylinder and a hollow part of the paper's spectrum (non-convex)."""
    folder = tmp_path_factory.mktemp("family")
    paths = []
    for family, size in (("flat", 5), ("cylindrical", 3), ("hollow", 3)):
        path = folder / f"{family}-{size}.stl"
        spectrum_part(family, size).export(path)
        paths.append(path)
    return paths


@pytest.fixture(scope="session")
def family_plan_data(family_files):
    return _plan(family_files)


@pytest.fixture
def family_plan(family_plan_data):
    return copy.deepcopy(family_plan_data)
