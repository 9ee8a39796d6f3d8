import pytest
import trimesh

from fingerplan.physics.cell import CellError, file_sha256, read_cell


def test_cell_reads_the_plans_numbers(cube_plan):
    cell = read_cell(cube_plan, "cube30")
    part = cube_plan["parts"][0]
    assert cell.mass == pytest.approx(0.0729)  # 27 cm^3 of aluminium
    assert cell.jaw_x == part["jaw_x"] and cell.table_z == part["table_z"]
    assert cell.right_modules == tuple(b["module"] for b in part["boxes"]["right"])
    # The part rests on the table in G and the pads face each other along x.
    assert cell.vertices_in_gripper()[:, 2].max() == pytest.approx(cell.table_z, abs=1e-6)
    assert cell.pad_boxes[0, 0] == pytest.approx(-cell.pad_boxes[1, 0])
    # A solid cube's inertia about its centre: m a^2 / 6.
    assert cell.inertia[0, 0] == pytest.approx(0.0729 * 30.0**2 / 6, rel=1e-6)
    assert cell.file_sha256 == file_sha256(part["file"])
    assert len(cell.contact_planes) == 2


def test_a_missing_part_file_is_refused(cube_plan):
    cube_plan["parts"][0]["file"] = "/nonexistent/cube30.stl"
    with pytest.raises(CellError, match="missing") as error:
        read_cell(cube_plan, "cube30")
    assert error.value.reason == "file_missing"


def test_a_changed_part_file_is_refused_by_its_hash(cube_plan, tmp_path):
    path = tmp_path / "cube30.stl"
    trimesh.creation.box([30.0, 30.0, 30.0]).export(path)
    cube_plan["parts"][0]["file"] = str(path)
    cube_plan["parts"][0]["file_sha256"] = file_sha256(path)
    read_cell(cube_plan, "cube30")  # the same content: fine
    cube_plan["parts"][0]["file_sha256"] = "0" * 64
    with pytest.raises(CellError, match="changed since planning") as error:
        read_cell(cube_plan, "cube30")
    assert error.value.reason == "file_changed"


def test_a_changed_part_file_is_refused_by_its_mass_without_a_hash(cube_plan, tmp_path):
    path = tmp_path / "cube30.stl"
    trimesh.creation.box([30.0, 30.0, 31.0]).export(path)
    cube_plan["parts"][0]["file"] = str(path)
    cube_plan["parts"][0].pop("file_sha256", None)
    with pytest.raises(CellError, match="mass") as error:
        read_cell(cube_plan, "cube30")
    assert error.value.reason == "file_changed"


def test_only_gripped_parts_are_cells(cube_plan):
    cube_plan["parts"][0]["status"] = "ungrippable"
    with pytest.raises(CellError) as error:
        read_cell(cube_plan, "cube30")
    assert error.value.reason == "not_gripped"
    with pytest.raises(CellError, match="no part"):
        read_cell(cube_plan, "sphere")


def test_a_grasp_in_fingertip_inserts_is_not_simulated(cube_plan):
    from fingerplan.physics.cases import simulate_part
    from fingerplan.simulate import failed_parts

    cube_plan["parts"][0]["grasp"]["kind"] = "insert"
    with pytest.raises(CellError, match="fingertip inserts is not simulated") as error:
        read_cell(cube_plan, "cube30")
    assert error.value.reason == "insert_grasp"
    # Its record says so, and it is no failure of the part (no exit 1 for it) ...
    record = simulate_part(cube_plan, "cube30")
    assert record.status == "failed" and record.reason.startswith("insert_grasp:")
    assert failed_parts({"cube30": record}) == []
    # ... as a missing part file is.
    cube_plan["parts"][0]["grasp"]["kind"] = "flat"
    cube_plan["parts"][0]["file"] = "/nonexistent/cube30.stl"
    missing = simulate_part(cube_plan, "cube30")
    assert failed_parts({"cube30": missing}) == ["cube30"]
