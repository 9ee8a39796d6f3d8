"""A keyed shaft gripped on its shaft, its key just past the fingertips' ends.

The shaft's fitted cylinder and a convex piece reaching past it (the key's root) overlap at
the tiles of the pads' beds. At MuJoCo's default collider tolerance (1e-6 m, coarser than
the tiles' 0.1-5 um penetration) some tile contacts came out reversed, pulling the part
into the pad, and the pinch of a reversed and a true contact held the shaft at a few percent
of its required force. A grasp holds by the friction of the pads' faces alone.
"""

import json

import manifold3d as m3
import numpy as np
import pytest
import trimesh

from fingerplan.model import Settings
from fingerplan.physics.cases import simulate_part
from fingerplan.physics.settings import PhysicsSettings


def _keyed_shaft(radius=7.58, length=49.95, key_from=8.05, key_to=31.15) -> trimesh.Trimesh:
    """A shaft with a key (0.5 r wide, standing 0.35 r proud) along part of its length."""
    shaft = m3.Manifold.cylinder(length, radius, radius, 96)
    width, height = 0.5 * radius, 0.35 * radius
    key = m3.Manifold.cube((height + 0.2 * radius, width, key_to - key_from), True).translate(
        (radius + height / 2 - 0.1 * radius, 0.0, 0.5 * (key_from + key_to))
    )
    out = (shaft + key).to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    mesh.merge_vertices()
    return mesh


@pytest.fixture(scope="module")
def keyed_plan(tmp_path_factory):
    from fingerplan.family import plan_family

    path = tmp_path_factory.mktemp("keyed") / "keyed.stl"
    _keyed_shaft().export(path)
    plan = plan_family([path], "schunk-egl-90", "wbk-paper", Settings(time_limit=20))
    data = json.loads(plan.to_json())
    entry = data["parts"][0]
    assert entry["status"] == "gripped" and entry["grasp"]["kind"] == "line"
    return data


def _required_case(plan, settings=None):
    entry = plan["parts"][0]
    sim = simulate_part(plan, entry["name"], ("required",), settings=settings)
    (case,) = sim.cases
    return case


@pytest.mark.slow
def test_the_required_force_holds_by_the_pads_faces_alone(keyed_plan):
    case = _required_case(keyed_plan)
    assert case.verdict == "holds"
    assert not [c for c in case.other_contacts if "reversed" in c["with"]]


@pytest.mark.slow
def test_half_the_required_force_does_not_hold(keyed_plan):
    plan = json.loads(json.dumps(keyed_plan))
    entry = plan["parts"][0]
    entry["grasp"]["required_force"] *= 0.5
    assert _required_case(plan).verdict != "holds"
    # At MuJoCo's default tolerance the reversed contacts held it.
    coarse = _required_case(plan, PhysicsSettings(ccd_tolerance=1e-6))
    assert any("reversed" in c["with"] for c in coarse.other_contacts)
