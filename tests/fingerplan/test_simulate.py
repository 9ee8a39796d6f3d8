"""``fingerplan simulate`` and ``fingerplan export``, and the front door's simulate_plan."""

import json
import shutil

import pytest

from fingerplan.check import check_plan
from fingerplan.cli import main
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.model import Settings
from fingerplan.simulate import simulate_plan


@pytest.fixture(autouse=True)
def cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("FINGERPLAN_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


@pytest.fixture(scope="module")
def two_parts(tmp_path_factory):
    from fingerplan.family import plan_family

    folder = tmp_path_factory.mktemp("two")
    paths = []
    for family, size in (("flat", 5), ("cylindrical", 4)):
        path = folder / f"{family}-{size}.stl"
        spectrum_part(family, size).export(path)
        paths.append(path)
    plan = plan_family(paths, "schunk-egl-90", "wbk-paper", Settings(time_limit=20))
    path = folder / "plan.json"
    path.write_text(plan.to_json())
    return path


def test_simulate_writes_the_plan_with_a_simulation_per_part(two_parts, tmp_path, capsys):
    out = tmp_path / "simulated.json"
    code = main(["simulate", str(two_parts), "--cases", "nominal,friction", "--out", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    for part in data["parts"]:
        sim = part["simulation"]
        assert sim["verdict"] == "holds"
        assert set(sim["cases"]) == {"nominal", "friction"}
        assert sim["engine"]["name"] == "mujoco"
    assert check_plan(data) == []
    text = capsys.readouterr().out
    assert "simulated 2 part(s): 2 holds" in text


def test_a_missing_part_file_fails_that_part_only(two_parts, tmp_path):
    data = json.loads(two_parts.read_text())
    moved = tmp_path / "flat-5.stl"
    shutil.copy(data["parts"][0]["file"], moved)
    data["parts"][1]["file"] = str(tmp_path / "gone.stl")
    data["parts"][0]["file"] = str(moved)
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(data))
    code = main(["simulate", str(plan), "--cases", "nominal"])
    assert code == 1
    written = json.loads(plan.read_text())  # written in place
    first, second = (p["simulation"] for p in written["parts"])
    assert first["verdict"] == "holds"
    assert second["status"] == "failed" and "missing" in second["reason"]
    assert check_plan(written) == []


def test_simulate_only_some_parts(two_parts, tmp_path):
    out = tmp_path / "one.json"
    name = json.loads(two_parts.read_text())["parts"][1]["name"]
    assert main(["simulate", str(two_parts), "--parts", name, "--cases", "nominal",
                 "--out", str(out)]) == 0  # fmt: skip
    parts = json.loads(out.read_text())["parts"]
    assert "simulation" not in parts[0] and parts[1]["simulation"]["verdict"] == "holds"


def test_simulate_refuses_what_is_not_a_plan(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["simulate", str(bad)]) == 2
    assert "not a plan.json" in capsys.readouterr().err
    assert main(["simulate", str(tmp_path / "none.json")]) == 2


def test_export_writes_each_format(two_parts, tmp_path, capsys):
    name = json.loads(two_parts.read_text())["parts"][0]["name"]
    for fmt in ("mjcf", "urdf", "glb"):
        out = tmp_path / fmt
        assert main(["export", str(two_parts), "--config", "K1", "--format", fmt,
                     "--out", str(out), "--part", name]) == 0  # fmt: skip
        assert any(out.iterdir())
    assert main(["export", str(two_parts), "--config", "K7", "--format", "mjcf",
                 "--out", str(tmp_path)]) == 2  # fmt: skip
    assert "no configuration 'K7'" in capsys.readouterr().err


@pytest.mark.slow
def test_processes_give_the_same_verdicts_as_local(two_parts):
    plan = json.loads(two_parts.read_text())
    local = simulate_plan(plan, cases=("nominal", "required"))
    spread = simulate_plan(plan, cases=("nominal", "required"), executor="processes:2")
    assert list(local) == list(spread)
    for name in local:
        a, b = local[name], spread[name]
        assert [c.verdict for c in a.cases] == [c.verdict for c in b.cases]
        # MuJoCo is deterministic: the same slips to the last digit.
        assert [c.slip_mm for c in a.cases] == [c.slip_mm for c in b.cases]
