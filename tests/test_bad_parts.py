"""Bad real-world input in a family: each part fails with one clear message, the rest is planned.

A shell count above the limit, a seam repair that would change the volume by more than a
small fraction, a pose number out of range: the loader and the pose refuse them with their
own reason codes, and the family plan goes on with the other parts.
"""

import numpy as np
import pytest
import trimesh

from fingerplan.family import plan_family
from fingerplan.model import Settings
from fingerplan.model.status import PartStatus
from fingerplan.pipeline import PartTask


def _stl(mesh) -> bytes:
    return mesh.export(file_type="stl")


def _swarm() -> trimesh.Trimesh:
    cubes = [
        trimesh.creation.box((1.0, 1.0, 1.0)).apply_translation(
            [2.0 * (i % 40), 2.0 * (i // 40), 0]
        )
        for i in range(1001)
    ]
    return trimesh.util.concatenate(cubes)


def _gapped_lid() -> trimesh.Trimesh:
    # a 2 mm cube whose top sits 0.04 mm above its walls: closing it adds 2 % of the volume
    box = trimesh.creation.box((2.0, 2.0, 2.0))
    top = box.face_normals[:, 2] > 0.5
    lid = box.vertices.copy()
    lid[:, 2] += 0.04
    faces = box.faces.copy()
    faces[top] += len(box.vertices)
    return trimesh.Trimesh(np.vstack([box.vertices, lid]), faces, process=False)


@pytest.mark.slow
def test_bad_parts_fail_alone_and_the_family_is_planned():
    good = PartTask("block", _stl(trimesh.creation.box((40.0, 30.0, 20.0))), "stl")
    parts = [
        good,
        PartTask("swarm", _stl(_swarm()), "stl"),
        PartTask("gapped", _stl(_gapped_lid()), "stl"),
        PartTask("block-pose-9", good.data, "stl", pose_index=9),
        PartTask("block-pose-2", good.data, "stl", pose_index=2),
    ]
    plan = plan_family(parts, "schunk-egl-90", "wbk-paper", Settings(time_limit=20.0))
    outcome = {p.name: p for p in plan.parts}
    assert outcome["block"].status == PartStatus.GRIPPED
    assert outcome["block-pose-2"].status == PartStatus.GRIPPED
    for name, words in (
        ("swarm", "1,001 closed shells"),
        ("gapped", "would change the volume by"),
        ("block-pose-9", "there is no pose 9: the part has 6 stable poses"),
    ):
        assert outcome[name].status == PartStatus.FAILED, name
        assert words in outcome[name].reason, outcome[name].reason
    assert plan.gripped == 2
