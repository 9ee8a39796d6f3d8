import json

import numpy as np
import pytest

from fingerplan.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_catalog_json(capsys):
    code, out, _ = _run(capsys, "catalog", "--json")
    assert code == 0 and "wbk-paper" in json.loads(out)["kits"]


def test_configs_json(capsys):
    code, out, _ = _run(capsys, "configs", "--kit", "wbk-table2", "--json")
    data = json.loads(out)
    assert code == 0
    assert set(data) == {"kit", "gripper", "sequences", "valid", "rejected", "seconds"}
    assert data["sequences"] == 5189
    assert sum(data["rejected"].values()) + data["valid"] == 5189


def test_grasps_json(capsys, small_family):
    code, out, _ = _run(capsys, "grasps", str(small_family[1]), "--top", "3", "--json")
    data = json.loads(out)
    assert code == 0 and data["status"] == "ok"
    for key in ("resting_pose", "mass", "center_of_mass", "warnings", "grasps"):
        assert key in data
    g = data["grasps"][0]
    for key in ("points", "normals", "width", "contacts", "torque_scale", "epsilon", "holds"):
        assert key in g
    assert g["epsilon"]["lower"] <= g["epsilon"]["upper"]
    assert len(data["grasps"]) <= 3


def test_grasps_with_a_given_pose(capsys, small_family):
    # The mushroom standing on its stem end, as drawn, instead of its stable pose on the cap.
    code, out, _ = _run(
        capsys, "grasps", str(small_family[3]), "--pose", json.dumps(np.eye(4).tolist()), "--json"
    )
    data = json.loads(out)
    assert code == 0 and np.allclose(np.array(data["resting_pose"])[:3, :3], np.eye(3))
    code, _, err = _run(capsys, "grasps", str(small_family[3]), "--pose", "[[1, 2]]")
    assert code == 2 and "4 x 4" in err


def test_grasps_of_a_bad_file_is_one_line(capsys, tmp_path):
    bad = tmp_path / "bad.stl"
    bad.write_text("solid nothing\nendsolid nothing\n")
    code, out, err = _run(capsys, "grasps", str(bad))
    assert code == 1 and "Traceback" not in out + err
    assert "bad" in out


def test_plan_json_to_stdout(capsys, small_family):
    code, out, err = _run(
        capsys, "plan", *map(str, small_family[:2]), "--json", "-", "--time-limit", "10"
    )
    plan = json.loads(out)
    assert code == 0
    assert [p["status"] for p in plan["parts"]] == ["gripped", "gripped"]
    assert err == ""


@pytest.mark.slow
def test_plan_out_dir_writes_report(capsys, small_family, tmp_path):
    code, out, _ = _run(
        capsys,
        "plan",
        str(small_family[0]),
        "--out",
        str(tmp_path),
        "--no-render",
        "--time-limit",
        "10",
    )
    assert code == 0
    assert (tmp_path / "plan.json").is_file() and (tmp_path / "report.html").is_file()
    assert not list(tmp_path.glob(".*.tmp"))  # nothing half-written left behind


def test_check_command(capsys, small_family, tmp_path):
    assert (
        main(
            ["plan", str(small_family[0]), "--json", str(tmp_path / "p.json"), "--time-limit", "10"]
        )
        == 0
    )
    capsys.readouterr()
    code, out, _ = _run(capsys, "check", str(tmp_path / "p.json"), "--json")
    assert code == 0 and json.loads(out)["sound"] is True
    data = json.loads((tmp_path / "p.json").read_text())
    data["parts"][0]["jaw_x"] = 999.0
    (tmp_path / "bad.json").write_text(json.dumps(data))
    code, out, _ = _run(capsys, "check", str(tmp_path / "bad.json"))
    assert code == 1 and "outside the stroke" in out


def test_plan_with_a_failed_part_exits_1(capsys, small_family, tmp_path):
    junk = tmp_path / "junk.obj"
    junk.write_bytes(b"\x00\x01garbage")
    code, out, err = _run(
        capsys, "plan", str(small_family[0]), str(junk), "--json", "-", "--time-limit", "10"
    )
    assert code == 1
    parts = {p["name"]: p for p in json.loads(out)["parts"]}
    assert parts["junk"]["status"] == "failed" and parts["junk"]["reason"]
    assert parts[small_family[0].stem]["status"] == "gripped"


def test_missing_file_fails_alone(capsys, small_family):
    code, out, _ = _run(capsys, "plan", "MISSING.stl", str(small_family[0]), "--json", "-")
    parts = {p["name"]: p for p in json.loads(out)["parts"]}
    assert code == 1 and "cannot read" in parts["MISSING"]["reason"]
    assert parts[small_family[0].stem]["status"] == "gripped"


def test_plan_rank(capsys, small_family):
    code, out, _ = _run(capsys, "plan", str(small_family[3]), "--rank", "--json", "-", "--top", "3")
    data = json.loads(out)
    assert code == 0 and len(data["ranked"]) == 3 and data["ranked"][0]["rank"] == 1
    assert data["table"]["total_configurations"] == 253534


@pytest.mark.parametrize(
    "argv",
    [
        ["plan"],
        ["plan", "x.stl", "--time-limit", "soon"],
        ["plan", "x.stl", "--units", "furlong"],
        ["frobnicate"],
    ],
)
def test_usage_errors_exit_2(capsys, argv):
    code, out, err = _run(capsys, *argv)
    assert code == 2 and "Traceback" not in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["plan", "MISSING.stl", "--weights", "finger_length=0.9"], "sum to 1"),
        (["plan", "MISSING.stl", "--kit", "no-such-kit"], "unknown kit"),
        (["whatif", "MISSING.stl", "--change", "grow:B_1"], "expected add"),
    ],
)
def test_input_errors_are_one_clear_line(capsys, argv, words):
    code, out, err = _run(capsys, *argv)
    assert code == 2 and words in err and err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["plan", "MISSING.stl", "--soft-contact-radius", "-1"], "soft_contact_radius"),
        (["plan", "MISSING.stl", "--torsional-mu", "nan"], "torsional_mu"),
        (["plan", "MISSING.stl", "--part-clearance", "-0.5"], "part_clearance"),
        (["grasps", "MISSING.stl", "--soft-contact-radius", "inf"], "soft_contact_radius"),
        (["whatif", "MISSING.stl", "--torsional-mu", "-0.1"], "torsional_mu"),
        (["grasps", "MISSING.stl", "--part-clearance", "wide"], "--part-clearance"),
    ],
)
def test_refused_holding_and_clearance_values_exit_2(capsys, argv, words):
    code, out, err = _run(capsys, *argv)
    assert code == 2 and words in err and err.count("\n") == 1 and "Traceback" not in err


def test_grasps_json_states_the_holding_model_of_its_options(capsys, small_family):
    part = str(small_family[1])
    _, out, _ = _run(capsys, "grasps", part, "--top", "1", "--json")
    default = json.loads(out)
    assert default["holding_model"]["soft_contact_radius"] == 0.25
    code, out, _ = _run(capsys, "grasps", part, "--top", "1", "--json", "--torsional-mu", "0.05")
    data = json.loads(out)
    model = data["holding_model"]
    assert code == 0 and model["torsional_mu"] == 0.05 and model["torsional_mu_from"] == "setting"
    assert model["line_samples"] == 8 and model["force_floor"] == 50.0
    for contact in data["grasps"][0]["contacts"]:
        assert contact.get("torsional_mu", 0.05) == 0.05


def test_debug_shows_the_traceback(capsys):
    with pytest.raises(Exception, match="unknown kit"):
        main(["--debug", "configs", "--kit", "no-such-kit"])


def test_whatif_json(capsys, small_family):
    code, out, _ = _run(
        capsys,
        "whatif",
        str(small_family[0]),
        "--change",
        "remove:C_3",
        "--json",
        "--time-limit",
        "10",
    )
    data = json.loads(out)
    assert code == 0 and data["variants"][0]["kit"] == "remove:C_3"


@pytest.mark.slow
def test_demo(capsys, tmp_path):
    code, out, _ = _run(capsys, "demo", "--out", str(tmp_path), "--no-render", "--time-limit", "10")
    assert code == 0
    assert (tmp_path / "report.html").is_file()
    assert len(list((tmp_path / "spectrum").glob("*.stl"))) == 35
    assert {p.name for p in tmp_path.glob("plan-*.json")} == {
        "plan-schunk-egl-90.json",
        "plan-schunk-egi-80.json",
    }
