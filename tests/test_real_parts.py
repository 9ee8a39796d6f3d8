"""Real part files exported by other projects' CAD tools (tests/data/real, licences there).

Every one is either gripped (grasps found that hold, and configurations of the paper's kit
that grip it) or refused with the reason a person would give: the 1.6 mm washer is too thin
to pick off the table, the M3 set screw too small.
"""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from fingerplan.geometry.mesh import load_part
from fingerplan.single import plan_part

REAL = Path(__file__).parent / "data" / "real"
FILES = sorted(p.name for p in REAL.iterdir() if p.suffix in (".stl", ".obj"))
REFUSED = {"o2ac_washer.stl": "too_thin", "o2ac_set_screw_m3.stl": "too_small"}


def test_all_eleven_files_are_here_with_their_licences():
    assert len(FILES) == 11
    notice = (REAL / "README.md").read_text()
    assert "MIT License" in notice and "BSD 3-Clause License" in notice
    assert all(name in notice for name in FILES)


@pytest.fixture(scope="module")
def plans():
    return {name: plan_part(REAL / name, "schunk-egl-90", "wbk-paper") for name in FILES}


@pytest.mark.slow
@pytest.mark.parametrize("name", FILES)
def test_every_part_is_gripped_or_refused_for_a_reason(plans, name):
    plan = plans[name]
    if name in REFUSED:
        assert plan.part.status == "no_grasp" and plan.part.reason_code == REFUSED[name]
        assert plan.part.reason.startswith(("too thin", "too small"))
        assert not plan.ranked
        return
    assert plan.part.status == "ok", plan.part.reason
    assert plan.part.grasps and all(g.quality.holds for g in plan.part.grasps)
    assert plan.ranked, plan.refused_dependent


@pytest.mark.parametrize(
    ("name", "shells"), [("o2ac_bearing_housing.stl", 5), ("o2ac_gear_mbga30.stl", 3)]
)
def test_sub_assemblies_load_as_one_part(name, shells):
    part = load_part(REAL / name)
    assert part.mesh.is_watertight and part.mesh.is_winding_consistent
    joined = [r for r in part.repairs if r.startswith("joined")]
    assert joined and joined[0].startswith(f"joined {shells} shells")
    # the union: no more than the shells' volumes together, overlap counted once
    raw = trimesh.load(REAL / name, force="mesh")
    pieces = raw.split(only_watertight=True)
    assert len(pieces) == shells
    total = sum(abs(p.volume) for p in pieces)
    assert max(abs(p.volume) for p in pieces) < part.volume <= total + 1e-6
    assert part.volume == pytest.approx(total, rel=1e-3)


@pytest.mark.parametrize(
    ("name", "closed"), [("isaac_nut_m12.obj", 108), ("o2ac_idler_pulley.stl", 3)]
)
def test_open_seams_are_stitched(name, closed):
    part = load_part(REAL / name)
    assert part.mesh.is_watertight
    stitched = [r for r in part.repairs if r.startswith("stitched")]
    assert stitched and f"closed {closed} of {closed} open edges" in stitched[0]


@pytest.mark.slow
def test_gear_motor_is_gripped_by_its_can(plans):
    plan = plans["o2ac_gearmotor.stl"]
    assert plan.ranked
    # the 37 mm can, not the 12 mm boss
    assert plan.best.variant.grasp.width == pytest.approx(36.8, abs=0.1)
    widths = {round(g.grasp.width) for g in plan.part.grasps}
    assert 37 in widths and 12 in widths
    assert np.isfinite(plan.best.utility)
