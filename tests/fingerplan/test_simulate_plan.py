"""Simulation within a planning run: ``Settings.simulate``, the simulation verifier, and
``file_sha256`` per part."""

import hashlib
import json
from pathlib import Path

import pytest
import trimesh

from fingerplan.check import check_plan
from fingerplan.cli import build_parser, main
from fingerplan.family import plan_family
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.model import InputError, Settings
from fingerplan.physics.cases import simulate_part
from fingerplan.physics.check import check_simulation

WEAK = Path(__file__).parents[1] / "data" / "weak-gripper.toml"
"""The EGL 90 with 0.014 N of gripping force. Planned with ``safety=1`` (:data:`LEAN`), the
holding check grips a 0.3 g sphere with it (0.0099 N resists its weight in every
direction), and the simulation, whose nominal case shakes the part with 1 g beyond
gravity, sees it drop; a 0.18 g plate, needing less, holds in both."""

LEAN = {"safety": 1.0}
"""Settings that claim only the part's weight, not twice it."""


@pytest.fixture(autouse=True)
def cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("FINGERPLAN_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def _files(folder, names):
    paths = []
    for name in names:
        family, size = name.rsplit("-", 1)
        path = folder / f"{name}.stl"
        spectrum_part(family, int(size)).export(path)
        paths.append(path)
    return paths


def test_simulate_is_a_setting_that_off_leaves_out_of_plan_json():
    assert Settings().simulate == "off" and "simulate" not in Settings().to_dict()
    assert Settings(simulate="reject").to_dict()["simulate"] == "reject"
    with pytest.raises(InputError, match="simulate must be one of off, verify, reject"):
        Settings(simulate="yes")


def test_plan_takes_simulate_on_the_command_line(capsys):
    parser = build_parser()
    assert parser.parse_args(["plan", "a.stl"]).simulate == Settings().simulate
    assert parser.parse_args(["plan", "a.stl", "--simulate", "reject"]).simulate == "reject"
    assert main(["plan", "a.stl", "--simulate", "maybe"]) == 2
    assert "invalid choice: 'maybe'" in capsys.readouterr().err


def test_every_part_records_the_sha256_of_its_file(small_family, small_plan):
    data = small_plan.to_dict()
    for path, part in zip(small_family, data["parts"], strict=True):
        assert part["file_sha256"] == hashlib.sha256(Path(path).read_bytes()).hexdigest()
    assert check_plan(data) == []
    data["parts"][0]["file_sha256"] = "0" * 64
    data["parts"][1]["file_sha256"] = "not a hash"
    problems = check_plan(data)
    assert any("changed since planning" in p for p in problems), problems
    assert any("file_sha256 is not a sha256" in p for p in problems), problems


def test_parts_in_memory_record_the_bytes_that_travelled(tmp_path):
    box = trimesh.creation.box((30.0, 20.0, 15.0))
    box.metadata["name"] = "box"
    plate = spectrum_part("flat", 3).export(file_type="stl")
    parts = [box, ("plate", plate), tmp_path / "missing.stl"]
    plan = plan_family(parts, "schunk-egl-90", "wbk-paper", Settings(time_limit=10))
    travelled = box.export(file_type="obj", digits=15, include_normals=False).encode()
    hashes = [p.file_sha256 for p in plan.parts]
    assert hashes[:2] == [hashlib.sha256(b).hexdigest() for b in (travelled, plate)]
    data = plan.to_dict()
    assert data["parts"][2]["status"] == "failed" and data["parts"][2]["file_sha256"] is None
    assert check_plan(data) == []


def test_a_part_file_changed_after_planning_fails_its_simulation_only(tmp_path):
    from fingerplan.simulate import simulate_planned

    paths = _files(tmp_path, ["flat-3", "cylindrical-4"])
    plan = plan_family(paths, "schunk-egl-90", "wbk-paper", Settings(time_limit=10))
    spectrum_part("cylindrical", 5).export(paths[1])  # another part under the same name
    simulated = simulate_planned(plan, cases=("nominal",))
    first, second = (p.simulation for p in simulated.parts)
    assert first.verdict == "holds"
    assert second.status == "failed" and "file_changed" in second.reason
    data = simulated.to_dict()
    assert data["parts"][1]["simulation"]["verdict"] == "failed"
    # The changed file is the check's finding too; the simulations themselves are sound.
    problems = check_plan(data)
    assert problems and all("part cylindrical-4" in p for p in problems), problems


@pytest.mark.slow
def test_plan_simulate_verify_writes_checkable_simulations_and_the_report(tmp_path, capsys):
    paths = _files(tmp_path, ["flat-3", "cylindrical-4"])
    out = tmp_path / "out"
    code = main(["plan", *map(str, paths), "--simulate", "verify", "--out", str(out),
                 "--time-limit", "10", "--no-render"])  # fmt: skip
    assert code == 0
    assert "simulated at the gripper's force (600 N): 2 holds" in capsys.readouterr().out
    data = json.loads((out / "plan.json").read_text())
    assert data["settings"]["simulate"] == "verify"
    for part in data["parts"]:
        sim = part["simulation"]
        assert sim["status"] == "simulated" and len(sim["cases"]) == 9
        assert sim["file_sha256"] == part["file_sha256"]
        assert sim["robustness"]["position_mm"] is not None
    assert check_plan(data) == []
    assert main(["check", str(out / "plan.json")]) == 0
    # What the plan records is what anyone gets again from plan.json and the part files,
    # to the last digit plan.json keeps (at the required force a grasp is on the edge of
    # holding, where a rounding decides it).
    name = data["parts"][1]["name"]
    again = simulate_part(data, name)
    recorded = data["parts"][1]["simulation"]["cases"]
    for case in again.cases:
        assert case.verdict == recorded[case.name]["verdict"], case.name
        assert case.slip_mm == pytest.approx(recorded[case.name]["slip_mm"], abs=1e-6)
    assert check_simulation(data["parts"][0], data, rerun=True) == []
    page = (out / "report.html").read_text()
    assert "<h2 id='simulation-0'>Simulation</h2>" in page
    assert (out / "slip-K1.png").is_file()
    assert not (out / "frames.png").exists()  # --no-render: no frames either


@pytest.mark.slow
def test_reject_cuts_every_grasp_that_slips_in_simulation(tmp_path):
    paths = _files(tmp_path, ["flat-1", "spherical-1"])
    verified = plan_family(
        paths, WEAK, "wbk-paper", Settings(time_limit=10, simulate="verify", **LEAN)
    )
    flat, sphere = verified.parts
    assert flat.simulation.verdict == "holds"
    assert sphere.status == "gripped" and sphere.simulation.verdict in ("slips", "drops")
    data = verified.to_dict()
    assert check_plan(data) == []
    data["settings"]["simulate"] = "reject"  # what reject promises, this plan does not keep
    assert any("simulate is reject, yet its grasp" in p for p in check_plan(data))

    rejected = plan_family(
        paths, WEAK, "wbk-paper", Settings(time_limit=10, simulate="reject", **LEAN)
    )
    flat, sphere = rejected.parts
    assert flat.status == "gripped" and flat.simulation.verdict == "holds"
    assert sphere.status == "ungrippable" and sphere.simulation is None
    assert "refused when verified" in sphere.reason
    cut = sphere.reasons["simulation"]
    assert sum(cut.values()) > 0 and set(cut) <= {"slips_in_simulation", "drops_in_simulation"}
    assert rejected.solver.cuts >= sum(cut.values())
    assert rejected.timings["simulation"] > 0
    assert check_plan(rejected.to_dict()) == []


@pytest.mark.slow
def test_the_verifier_gives_the_same_verdicts_on_worker_processes(tmp_path):
    import numpy as np

    from fingerplan.planner import Problem, prepare
    from fingerplan.verify import CandidatePool, SimulationVerifier

    paths = _files(tmp_path, ["flat-1", "spherical-1"])
    problem = Problem.build(WEAK, "wbk-paper", Settings(simulate="reject", **LEAN))
    prepared = prepare(problem, paths)
    groups = []
    for p, cand in enumerate(prepared.candidates):
        rows = np.flatnonzero(cand.variant == cand.variant[0])[:5]
        groups.append((p, int(cand.variant[0]), cand.config[rows]))
    answers = {}
    for executor in ("local", "processes:2"):
        pool = CandidatePool(prepared.stages, prepared.candidates, problem.chains,
                             problem.gripper, problem.settings, executor)  # fmt: skip
        answers[executor] = SimulationVerifier(pool).check_many(groups)
    assert answers["local"] == answers["processes:2"]
    assert all(code == "" for code in answers["local"][0])  # the plate holds
    assert all(code for code in answers["local"][1])  # the sphere does not
