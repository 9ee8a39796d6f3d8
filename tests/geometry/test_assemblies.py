"""Parts of several shells (sub-assemblies, print plates) and parts with open seams."""

import numpy as np
import pytest
import trimesh

from fingerplan.geometry import shapes
from fingerplan.geometry.mesh import (
    GAP_TOLERANCE,
    MAX_REPAIR_VOLUME_FRACTION,
    PartError,
    load_part,
    load_parts,
)


def _stl(mesh) -> bytes:
    return mesh.export(file_type="stl")


def _lifted_lid(size: float, lift: float) -> trimesh.Trimesh:
    """A cube whose top face has its own corners, ``lift`` mm above the walls' top edges."""
    box = trimesh.creation.box((size,) * 3)
    top = box.face_normals[:, 2] > 0.5
    lid = box.vertices.copy()
    lid[:, 2] += lift
    faces = box.faces.copy()
    faces[top] += len(box.vertices)
    return trimesh.Trimesh(np.vstack([box.vertices, lid]), faces, process=False)


def _lifted_cap(radius: float, lift: float) -> trimesh.Trimesh:
    """A 48-sided cylinder whose top cap has its own corners, ``lift`` mm above the wall."""
    cylinder = trimesh.creation.cylinder(radius=radius, height=2 * radius, sections=48)
    top = cylinder.face_normals[:, 2] > 0.5
    cap = cylinder.vertices.copy()
    cap[:, 2] += lift
    faces = cylinder.faces.copy()
    faces[top] += len(cylinder.vertices)
    return trimesh.Trimesh(np.vstack([cylinder.vertices, cap]), faces, process=False)


def _t_junction_box() -> trimesh.Trimesh:
    """A 10 mm cube whose top is cut at the midpoint of one of its edges; the wall is not."""
    box = trimesh.creation.box((10.0, 10.0, 10.0))
    vertices = np.vstack([box.vertices, [[0.0, -5.0, 5.0]]])  # midpoint of the top's -y edge
    mid = len(box.vertices)
    top = np.flatnonzero(box.face_normals[:, 2] > 0.5)
    corner = {tuple(np.round(v, 6)): i for i, v in enumerate(box.vertices)}
    a, b, c, d = (corner[p] for p in [(-5, -5, 5), (5, -5, 5), (5, 5, 5), (-5, 5, 5)])
    fan = [[a, mid, d], [mid, b, c], [mid, c, d]]
    faces = np.vstack([np.delete(box.faces, top, axis=0), fan])
    return trimesh.Trimesh(vertices, faces, process=False)


# -- open seams ---------------------------------------------------------------------------


def test_t_junction_seam_is_stitched():
    mesh = _t_junction_box()
    assert not mesh.is_watertight
    part = load_part(_stl(mesh), file_type="stl", name="t")
    assert part.mesh.is_watertight
    assert part.volume == pytest.approx(1000.0)
    stitched = [r for r in part.repairs if r.startswith("stitched")]
    assert stitched and "closed 3 of 3 open edges" in stitched[0]
    assert "1 edges split at T-junctions" in stitched[0]


def test_seam_of_corners_a_hair_apart_is_snapped():
    part = load_part(_lifted_lid(20.0, 0.04), name="lid")
    assert part.volume == pytest.approx(8000.0)
    assert any("closed 8 of 8 open edges" in r and "snapped" in r for r in part.repairs)


def test_gap_wider_than_the_tolerance_stays_open():
    part = load_part(_lifted_cap(10.0, 0.5 * GAP_TOLERANCE), name="cap")
    assert any("closed 96 of 96 open edges" in r for r in part.repairs)
    with pytest.raises(PartError) as error:
        load_part(_lifted_cap(10.0, 4 * GAP_TOLERANCE), name="cap")
    assert error.value.reason == "no_volume"
    assert "96 open edges" in str(error.value)


def test_seam_repair_that_changes_the_volume_is_refused():
    # on a 2 mm cube, closing a 0.04 mm gap under the lid adds 2 % of the volume
    with pytest.raises(PartError) as error:
        load_part(_lifted_lid(2.0, 0.04), name="small")
    assert error.value.reason == "unsafe_repair"
    assert error.value.where == "small"
    assert f"more than {100 * MAX_REPAIR_VOLUME_FRACTION:g} %" in str(error.value)


def test_gap_tolerance_zero_turns_stitching_off():
    with pytest.raises(PartError) as error:
        load_part(_t_junction_box(), gap_tolerance=0.0)
    assert error.value.reason == "no_volume"
    with pytest.raises(PartError) as error:
        load_part(_t_junction_box(), gap_tolerance=-1.0)
    assert error.value.reason == "bad_setting"


# -- several shells -----------------------------------------------------------------------


def test_ring_pressed_into_a_bore_is_one_part():
    mesh = shapes.bearing_in_housing()
    housing, ring = mesh.split(only_watertight=True)
    part = load_part(_stl(mesh), file_type="stl", name="housing")
    assert part.mesh.is_watertight and len(part.mesh.split(only_watertight=True)) == 1
    # touching shells: nothing overlaps, the volumes add up; both are centred on z = 10
    assert part.volume == pytest.approx(housing.volume + ring.volume, rel=1e-6)
    np.testing.assert_allclose(part.center_of_mass, [0.0, 0.0, 10.0], atol=1e-6)
    assert any(r.startswith("joined 2 shells") for r in part.repairs)


def test_overlapping_pin_counts_the_overlap_once():
    mesh = shapes.pin_through_block()
    block, pin = sorted(mesh.split(only_watertight=True), key=lambda m: -m.volume)
    part = load_part(mesh)
    # the pin's 32-gon section passes through the 30 mm block: that much volume is shared
    section = pin.volume / 40.0
    assert part.volume == pytest.approx(block.volume + pin.volume - 30.0 * section, rel=1e-9)
    assert part.mass == pytest.approx(part.volume * 2.7e-6)
    joined = next(r for r in part.repairs if r.startswith("joined"))
    assert f"{30.0 * section:.3g} mm^3 of overlap" in joined


def test_insert_filling_a_cavity_is_joined():
    # an overmoulded insert: the body's cavity and the insert's surface coincide
    outer = trimesh.creation.box((20.0, 20.0, 20.0))
    cavity = trimesh.creation.box((8.0, 8.0, 8.0))
    cavity.invert()
    insert = trimesh.creation.box((8.0, 8.0, 8.0))
    part = load_part(trimesh.util.concatenate([outer, cavity, insert]))
    assert part.volume == pytest.approx(8000.0)


def test_two_parts_on_one_plate_are_refused_with_the_gap_and_a_hint():
    with pytest.raises(PartError) as error:
        load_part(_stl(shapes.plate_of_two(gap=5.0)), file_type="stl", name="plate")
    assert error.value.reason == "several_bodies"
    text = str(error.value)
    assert "2 separate bodies" in text and "5 mm apart" in text and "--split" in text


def test_split_plans_each_body_as_its_own_part():
    parts = load_parts(_stl(shapes.plate_of_two(gap=5.0)), file_type="stl", name="plate")
    assert [p.name for p in parts] == ["plate#1", "plate#2"]
    block, cylinder = parts
    assert block.volume == pytest.approx(30 * 20 * 15)
    np.testing.assert_allclose(block.center_of_mass, [-17.5, 0.0, 7.5], atol=1e-6)
    np.testing.assert_allclose(cylinder.center_of_mass, [12.5, 0.0, 12.5], atol=1e-6)
    assert all(p.mesh.is_watertight for p in parts)
    # one body: the plain name, and load_part gives the same part
    (single,) = load_parts(trimesh.creation.box((10, 10, 10)), name="box")
    assert single.name == "box" and single.volume == pytest.approx(1000.0)


def test_ball_loose_in_a_hollow_shell_is_two_bodies():
    with pytest.raises(PartError) as error:
        load_part(shapes.ball_in_shell(gap=2.0))
    assert error.value.reason == "several_bodies"
    assert "1 internal cavities" in str(error.value)
    shell, ball = load_parts(shapes.ball_in_shell(gap=2.0), name="rattle")
    assert any("cavit" in r for r in shell.repairs)
    assert ball.volume < shell.volume
    np.testing.assert_allclose(ball.center_of_mass, [0.0, 0.0, 20.0], atol=1e-6)


def test_shells_closer_than_the_tolerance_touch():
    close = shapes.plate_of_two(gap=0.5 * GAP_TOLERANCE)
    part = load_part(close)
    assert part.volume == pytest.approx(sum(m.volume for m in close.split()), rel=1e-9)
    with pytest.raises(PartError):
        load_part(close, gap_tolerance=0.1 * GAP_TOLERANCE)


def test_too_many_shells_are_refused_before_any_boolean():
    cubes = [
        trimesh.creation.box((1.0, 1.0, 1.0)).apply_translation(
            [2.0 * (i % 40), 2.0 * (i // 40), 0]
        )
        for i in range(1001)
    ]
    with pytest.raises(PartError) as error:
        load_part(trimesh.util.concatenate(cubes), name="swarm")
    assert error.value.reason == "too_many_shells"
    assert "1,001 closed shells" in str(error.value) and "1,000" in str(error.value)
    with pytest.raises(PartError) as error:
        load_part(shapes.plate_of_two(), max_shells=1)
    assert error.value.reason == "too_many_shells"
    with pytest.raises(PartError) as error:
        load_part(shapes.plate_of_two(), max_shells=0)
    assert error.value.reason == "bad_setting"
