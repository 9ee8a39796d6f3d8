import math

import pytest

from fingerplan.physics.cases import simulate_part, standard_cases
from fingerplan.physics.cell import read_cell
from fingerplan.physics.records import CaseResult, robustness
from fingerplan.physics.settings import PhysicsSettings, Thresholds


def test_standard_cases(cube_plan):
    cell = read_cell(cube_plan, "cube30")
    cases, offsets = standard_cases(cell)
    names = [c.name for c in cases]
    assert names == ["nominal", "required", "friction", "y+1", "y-1", "z+1", "z-1", "rx+2",
                     "rx-2"]  # fmt: skip
    by = {c.name: c for c in cases}
    assert by["nominal"].force == cell.force_max == 600.0
    assert by["required"].force == cell.required_force
    assert by["friction"].mu == pytest.approx(cell.mu / 2)
    assert offsets["z-1"] == (0.0, -1.0, 0.0) and offsets["rx+2"] == (0.0, 0.0, 2.0)
    with pytest.raises(ValueError, match="unknown cases"):
        standard_cases(cell, ("shaking",))


def _case(name, verdict):
    return CaseResult(name, {}, verdict, "")


def test_robustness_is_the_largest_error_every_case_held_under():
    offsets = {"y+0.5": (0.5, 0, 0), "y-0.5": (-0.5, 0, 0), "z+1": (0, 1, 0), "z-1": (0, -1, 0),
               "rx+1": (0, 0, 1), "rx-1": (0, 0, -1), "rx+2": (0, 0, 2)}  # fmt: skip
    cases = [_case("y+0.5", "holds"), _case("y-0.5", "holds"), _case("z+1", "holds"),
             _case("z-1", "drops"), _case("rx+1", "holds"), _case("rx-1", "holds"),
             _case("rx+2", "slips")]  # fmt: skip
    out = robustness(cases, offsets)
    assert out["position_mm"] == 0.5  # 1 mm failed once
    assert out["rotation_deg"] == 1.0
    assert "z-1" not in out["held"] and len(out["tested"]) == 7


def test_verdict_thresholds():
    t = Thresholds(slip_mm=0.5, slip_deg=2.0, drop_mm=5.0, rest_mm_s=5.0)
    assert t.verdict(0.1, 0.5, True, 0.2) == "holds"
    assert t.verdict(0.1, 0.5, True, 8.0) == "slips"  # still sliding under the load
    assert t.verdict(0.1, 0.5, True) == "slips"  # a speed must be measured
    assert t.verdict(0.6, 0.5, True, 0.2) == "slips"
    assert t.verdict(0.1, 3.0, True, 0.2) == "slips"
    assert t.verdict(6.0, 0.0, True, 0.0) == "drops"
    assert t.verdict(0.1, 0.0, False, 0.0) == "drops"
    assert t.verdict(math.nan, 0.0, True, 0.0) == "drops"
    with pytest.raises(ValueError):
        Thresholds(slip_mm=-1)
    with pytest.raises(ValueError):
        Thresholds(rest_mm_s=0.0)
    with pytest.raises(ValueError, match="two time steps"):
        PhysicsSettings(timestep=0.001, solref=(0.001, 1.0))


def test_thresholds_of_a_record_from_before_speeds_were_measured():
    # Such a record was judged by its displacement alone.
    old = Thresholds.from_dict({"slip_mm": 0.5, "slip_deg": 2.0, "drop_mm": 5.0})
    assert old.rest_mm_s is None and "rest_mm_s" not in old.to_dict()
    assert old.verdict(0.1, 0.5, True) == "holds" and old.verdict(0.6, 0.5, True) == "slips"
    new = Thresholds()
    assert Thresholds.from_dict(new.to_dict()).rest_mm_s == new.rest_mm_s == 5.0
    with pytest.raises(ValueError, match="unknown thresholds"):
        Thresholds.from_dict({"slip": 1.0})


def test_a_blow_up_is_unstable_with_its_reason(cube_plan, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT here
    # 1e15 N is past what MuJoCo accepts as a control: it warns, and the case says so.
    sim = simulate_part(cube_plan, "cube30", ("nominal",), force=1e15)
    (case,) = sim.cases
    assert case.verdict == "unstable"
    assert "BADCTRL" in case.reason
    assert sim.verdict == "unstable"
    # A part faster than the limit is an energy blow-up.
    fast = simulate_part(cube_plan, "cube30", ("nominal",),
                         settings=PhysicsSettings(max_part_speed=1.0))  # fmt: skip
    assert fast.verdict == "unstable" and "blow-up" in fast.cases[0].reason


def test_a_part_that_cannot_be_simulated_is_failed_with_its_reason(cube_plan):
    cube_plan["parts"][0]["file"] = "/nonexistent/cube30.stl"
    sim = simulate_part(cube_plan, "cube30")
    assert sim.status == "failed" and sim.verdict == "failed"
    assert "file_missing" in sim.reason
    data = sim.to_dict()
    assert data["status"] == "failed" and data["engine"]["name"] == "mujoco"


def test_simulation_record_for_plan_json(cube_plan):
    sim = simulate_part(cube_plan, "cube30", ("nominal", "friction"))
    data = sim.to_dict()
    assert data["verdict"] == "holds" and data["status"] == "simulated"
    assert set(data["cases"]) == {"nominal", "friction"}
    nominal = data["cases"]["nominal"]
    assert nominal["force"] == 600.0 and nominal["verdict"] == "holds"
    assert nominal["slip_mm"] < 0.5 and nominal["pads_touch"]
    assert data["timestep"] == PhysicsSettings().timestep
    assert data["decomposition"]["method"] == "convex"
    assert data["file_sha256"] and data["seconds"] > 0
    import json

    json.dumps(data)  # plain JSON


def test_settings_of_a_record_from_before_the_collider_tolerance():
    # Such a record was simulated at MuJoCo's default tolerance; one with the bed keeps it.
    old = PhysicsSettings.from_dict({"pad_bed": "winkler"})
    assert old.ccd_tolerance == 1e-6 and old.pad_bed == "winkler"
    assert PhysicsSettings.from_dict({}).pad_bed == "rigid"
    new = PhysicsSettings()
    assert PhysicsSettings.from_dict(new.to_dict()).ccd_tolerance == new.ccd_tolerance == 1e-10
