import numpy as np
import pytest

from fingerplan.cli import main
from fingerplan.model import CatalogError, list_catalog, load_gripper, load_kit
from fingerplan.model.catalog import catalog_dir


def test_builtin_catalog_lists_both_kits_and_grippers():
    found = list_catalog()
    assert {"wbk-paper", "wbk-table2"} <= set(found["kits"])
    assert {"schunk-egl-90", "schunk-egi-80"} <= set(found["grippers"])
    assert found["grippers"]["schunk-egi-80"]["assumed"], "EGI 80 must say its values are assumed"
    assert not found["grippers"]["schunk-egl-90"].get("assumed")


def test_paper_kit_values(paper_kit):
    assert paper_kit.names == ("B_1", "B_2", "B_3", "C_1", "C_2", "C_3", "C_4")
    assert paper_kit.counts.tolist() == [2, 2, 1, 1, 1, 1, 1]
    lengths = [paper_kit.modules[paper_kit.index(n)].length for n in ("B_1", "B_2", "B_3")]
    # R5 series: successive lengths grow by about 1.585.
    assert lengths == [25, 40, 63]
    assert np.allclose(np.diff(np.log(lengths)), np.log(1.585), atol=0.05)
    c3 = paper_kit.modules[paper_kit.index("C_3")]
    # Paper eq. 6: p = (0, -y/2, z - y/2) for the rotation about x.
    assert c3.output_position.tolist() == [0, -12.5, 27.5]
    assert c3.mirror == "C_4"
    assert paper_kit.tip.pad_size.tolist() == [24, 24]


def test_egl90_values(egl90):
    assert egl90.stroke == 42.5
    assert (egl90.force_min, egl90.force_max) == (50, 600)
    assert egl90.max_finger_length == 165
    assert egl90.housing.tolist() == [-56, 56, -45, 45, -108, 0]
    assert egl90.jaw_open_x == pytest.approx(55.5)


def test_projection_equation_fits_datasheet_curve(egl90):
    # Paper eq. 11 with the catalog's a = 107, b = 156 (model/catalog/schunk-egl-90.toml)
    # fits the EGL 90 datasheet's projection curve within 3 mm.
    y, z = egl90.projection_curve.T
    assert len(y) == 7
    assert np.max(np.abs(egl90.projection_limit(y) - z)) <= 3.0


def test_path_to_own_file_works(tmp_path):
    own = tmp_path / "my-kit.toml"
    own.write_text((catalog_dir() / "wbk-table2.toml").read_text().replace("wbk-table2", "mine"))
    assert load_kit(str(own)).name == "mine"
    grip = tmp_path / "my-gripper.toml"
    grip.write_text((catalog_dir() / "schunk-egl-90.toml").read_text())
    assert load_gripper(grip).stroke == 42.5


BASE = (catalog_dir() / "wbk-table2.toml").read_text()


@pytest.mark.parametrize(
    ("edit", "key", "expected"),
    [
        (
            lambda s: s.replace("output_position = [0.0, 0.0, 15.0]\n", "", 1),
            "base.output_position",
            "missing",
        ),
        (lambda s: s.replace("count = 4", 'count = "four"'), "modules.B_2.count", "integer"),
        (lambda s: s + "\n[counts]\nB_9 = 2\n", "counts.B_9", "unknown module"),
        (
            lambda s: s.replace("size = [25.0, 25.0, 40.0]", "size = [25.0, 25.0, -40.0]", 1),
            "modules.B_2.size",
            "positive",
        ),
        (
            lambda s: s.replace('[["y", 90]]', '[["y", 45]]'),
            "modules.C_1.output_rotation",
            "multiple of 90",
        ),
        (lambda s: s.replace("pad_normal = [-1, 0, 0]\n", ""), "tip.pad_normal", "pad"),
        (
            lambda s: s.replace("count = 4", "count = 99999999999"),
            "modules.B_2.count",
            "integer from 0",
        ),
        (lambda s: s.replace("[base]", "[base\n"), "", "not valid TOML"),
    ],
)
def test_bad_kit_files_name_file_key_and_expectation(tmp_path, capsys, edit, key, expected):
    path = tmp_path / "bad.toml"
    path.write_text(edit(BASE))
    with pytest.raises(CatalogError) as info:
        load_kit(path)
    text = str(info.value)
    assert str(path) in text and key in text and expected in text
    # The command line says the same in one line, exit code 2, no traceback.
    assert main(["configs", "--kit", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and key in err


def test_bad_gripper_file(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text(
        (catalog_dir() / "schunk-egl-90.toml").read_text().replace("a = 107.0", 'a = "wide"')
    )
    with pytest.raises(CatalogError, match=r"projection\.a.*number"):
        load_gripper(path)


def test_unknown_name_lists_known():
    with pytest.raises(CatalogError, match="wbk-paper"):
        load_kit("no-such-kit")


# -- the fingertip's insert blank -------------------------------------------------------------


def test_wbk_paper_declares_an_insert_with_assumed_values():
    from fingerplan.model import load_kit

    spec = load_kit("wbk-paper").tip.insert
    assert spec is not None
    assert list(spec.size[:2]) == list(load_kit("wbk-paper").tip.pad_size)
    assert spec.thickness > spec.min_wall + spec.clearance
    assert set(spec.assumed) >= {"min_wall", "clearance", "density"}
    assert spec.keepouts.shape == (2, 4)


@pytest.mark.parametrize(
    "edit, key",
    [
        ("size = [24.0, 24.0, -8.0]", "tip.insert.size"),
        ("size = [24.0, 24.0]", "tip.insert.size"),
        ("min_wall = 9.9", "tip.insert"),
        ("density = 0", "tip.insert.density"),
        ("clearance = -0.1", "tip.insert.clearance"),
        ("keepouts = 3", "tip.insert.keepouts"),
        ("keepouts = [{ center = [11.5, 0.0], diameter = 2.5, depth = 4.0 }]", "tip.insert"),
        ("keepouts = [{ center = [0.0, 0.0], diameter = 2.5, depth = 40.0 }]", "tip.insert"),
        ("keepouts = [{ centre = [0.0, 0.0], diameter = 2.5, depth = 4.0 }]", "keepouts[0]"),
        ("colour = 3", "tip.insert.colour"),
    ],
)
def test_bad_insert_values_are_refused_with_file_and_key(edit, key, tmp_path):
    from fingerplan.model import CatalogError, load_kit
    from fingerplan.model.catalog import catalog_dir

    text = (catalog_dir() / "wbk-paper.toml").read_text()
    name = edit.split(" = ")[0]
    lines = text.split("\n")
    start = lines.index("[tip.insert]")
    end = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("assumed"))
    body = "\n".join(lines[start + 1 : end])
    import re

    if re.search(rf"^{name} = ", body, re.M):
        body = re.sub(rf"^{name} = (\[\n(.|\n)*?\n\]|.*)$", edit, body, count=1, flags=re.M)
    else:
        body = body + "\n" + edit
    path = tmp_path / "kit.toml"
    path.write_text("\n".join([*lines[: start + 1], body, *lines[end:]]))
    with pytest.raises(CatalogError) as info:
        load_kit(path)
    assert str(path) in str(info.value)
    assert key in str(info.value)
