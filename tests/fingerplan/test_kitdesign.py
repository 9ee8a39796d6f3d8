"""Kit design against brute force, through the command line, and checked from plan.json.

The brute force plans every count vector of a small design space with the planner itself
(each kit's own grasps, enumeration and utility scale) and takes the lexicographic best:
most parts, fewest configurations, least cost, most utility, then the counts smallest in
the space's order. Kit design must find that kit and those values.
"""

import itertools
import json

import numpy as np
import pytest

from fingerplan.check import check_plan
from fingerplan.cli import main
from fingerplan.design_space import Bounds, DesignSpace
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.kitdesign import design_kit
from fingerplan.model import Settings, load_kit
from fingerplan.planner import Cover, Problem, plan, prepare

SETTINGS = Settings(time_limit=60, top_grasps=6)

FAMILIES = {
    # Small and large parts need two configurations; which angled modules, and how many
    # straight ones, is what the design decides.
    "two sizes": (
        [("spherical", 1), ("spherical", 7), ("flat", 7), ("mushroom", 6), ("cylindrical", 7)],
        Bounds(max_count="B_1=1,B_2=1,B_3=0,C_1=1,C_2=1,C_3=1"),
    ),
    "standard lengths": (
        [("spherical", 2), ("hollow", 6), ("flat", 5), ("mushroom", 7)],
        Bounds(max_count="1,C_3=0,C_2=0", lengths="15,25,40"),
    ),
}


def _parts(spec):
    parts = []
    for family, size in spec:
        mesh = spectrum_part(family, size)
        mesh.metadata["name"] = f"{family}-{size}"
        parts.append(mesh)
    return parts


def _brute_force(parts, space: DesignSpace):
    best = None
    for counts in itertools.product(
        *(range(lo, hi + 1) for lo, hi in zip(space.low, space.high, strict=True))
    ):
        counts = np.array(counts)
        problem = Problem.build("schunk-egl-90", space.kit(counts), SETTINGS)
        result = plan(problem, prepare(problem, parts), Cover(pareto=False))
        assert result.status == "OPTIMAL"
        rank = 0
        for g in range(len(space.groups)):
            rank = rank * int(space.high[g] - space.low[g] + 1) + int(counts[g] - space.low[g])
        key = (
            result.gripped,
            -len(result.configurations),
            -space.cost(counts),
            round(result.objective.utility, 6),
            -rank,
        )
        if best is None or key > best[0]:
            best = (key, counts)
    return best


@pytest.mark.slow
@pytest.mark.parametrize("name", list(FAMILIES))
def test_kit_design_finds_the_brute_force_optimum(name):
    spec, bounds = FAMILIES[name]
    parts = _parts(spec)
    design = design_kit(parts, "schunk-egl-90", "wbk-paper", bounds, SETTINGS, fronts=False)
    space = DesignSpace.build(load_kit("wbk-paper"), bounds)
    (gripped, configs, cost, utility, _), counts = _brute_force(parts, space)
    found = design.report.design
    assert design.status == "OPTIMAL"
    assert (found.gripped, found.configurations) == (gripped, -configs)
    assert found.cost == pytest.approx(-cost) and found.utility == pytest.approx(utility)
    assert found.counts == dict(zip(space.names, space.module_counts(counts).tolist(), strict=True))
    # The designed kit's own plan says the same.
    assert design.plan.gripped == gripped and len(design.plan.configurations) == -configs


@pytest.mark.slow
def test_a_designed_kit_planned_again_grips_what_the_design_said(tmp_path, capsys):
    spec, _ = FAMILIES["two sizes"]
    files = []
    for mesh in _parts(spec):
        path = tmp_path / f"{mesh.metadata['name']}.stl"
        mesh.export(path)
        files.append(str(path))
    out = tmp_path / "design"
    code = main(
        [
            "kit-design",
            *files,
            "--from",
            "wbk-paper",
            "--max-count",
            "1",
            "--lengths",
            "25,40",
            "--top",
            "6",
            "--time-limit",
            "120",
            "--out",
            str(out),
            "--no-render",
            "--json",
            str(tmp_path / "design.json"),
        ]
    )
    capsys.readouterr()
    assert code == 0
    said = json.loads((tmp_path / "design.json").read_text())
    assert said == json.loads((out / "design.json").read_text())
    assert said["status"] == "OPTIMAL"
    # The kit file loads as a kit, and the planner, given it, grips what kit-design said.
    kit = load_kit(out / "kit.toml")
    held = {n: c for n, c in zip(kit.names, kit.counts.tolist(), strict=True) if c}
    assert held == {n: c for n, c in said["design"]["counts"].items() if c}
    code = main(["plan", *files, "--kit", str(out / "kit.toml"), "--top", "6", "--json", "-"])
    planned = json.loads(capsys.readouterr().out)
    assert code == 0
    assert planned["objective"]["gripped"] == said["design"]["gripped"]
    assert planned["objective"]["configurations"] == said["design"]["configurations"]
    assert planned["objective"]["utility"] == pytest.approx(said["design"]["utility"], abs=1e-6)
    assert [c["right"] for c in planned["configurations"]] == [
        label.split("-") for label in said["design"]["plan"]
    ]
    # plan.json of the design carries the design and checks without the optimiser.
    written = json.loads((out / "plan.json").read_text())
    assert written["design"]["design"] == said["design"]
    assert check_plan(out / "plan.json") == []
    assert main(["check", str(out / "plan.json")]) == 0
    # A claim that does not match the plan is caught.
    written["design"]["design"]["gripped"] += 1
    written["design"]["design"]["cost"] += 1
    problems = check_plan(written)
    assert any("claims gripped" in p for p in problems)
    assert any("the prices give" in p for p in problems)


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (["--max-count", "-1"], "cannot be negative"),
        (["--max-count", "1", "--min-count", "2"], "below its minimum"),
        (["--lengths", "X_9=15,25"], "unknown module 'X_9'"),
        (["--lengths", "C_1=15"], "not a straight module"),
        (["--max-count", "four"], "whole number"),
        (["--lengths", "15,abc"], "must be a number"),
        (["--max-count", "C_3=1,C_4=2"], "mirrors"),
        (["--min-count", "Q=1"], "unknown module 'Q'"),
        (["--objective", "speed=1"], "unknown term"),
        (["--grip", "inside"], "kit design plans outside grips only"),
    ],
)
def test_bad_bounds_are_one_line_and_exit_2(capsys, options, words):
    code = main(["kit-design", "MISSING.stl", *options])
    out, err = capsys.readouterr()
    assert code == 2 and words in err and err.count("\n") == 1 and "Traceback" not in err
