"""Setup times, stock and cost of a plan: in plan.json, and re-checked without the optimiser."""

import copy

import pytest

from fingerplan.check import check_plan
from fingerplan.model import Configuration, load_kit
from fingerplan.model.catalog import catalog_dir
from fingerplan.model.setup import SetupTimes
from fingerplan.stock import stock_of

PAPER = (catalog_dir() / "wbk-paper.toml").read_text()


@pytest.mark.slow
def test_setup_times_follow_the_cheaper_order_and_are_checked(two_plan):
    plan = two_plan
    assert len(plan.configurations) == 2
    first, second = (c.configuration.sequence for c in plan.configurations)
    times = SetupTimes(plan.kit, plan.kit.setup)
    forward, back = times.changeover(first, second), times.changeover(second, first)
    # The order is the one of least setup time, and its time is what the table gives.
    assert forward.seconds <= back.seconds
    assert plan.setup.seconds == pytest.approx(forward.seconds)
    assert plan.configurations[1].setup.changeover.seconds == pytest.approx(forward.seconds)
    assert plan.configurations[0].setup.changeover is None
    data = plan.to_dict()
    assert data["setup"]["order"] == "exact"
    assert data["setup"]["table"]["blocks"]["R10B"] == 11.5
    assert check_plan(data) == []
    # Wrong seconds, a table that is not the kit file's, the other order: each is found.
    wrong = copy.deepcopy(data)
    wrong["configurations"][1]["setup"]["changeover"]["time"] += 1.0
    assert any("takes" in p for p in check_plan(wrong))
    edited = copy.deepcopy(data)
    edited["setup"]["table"]["blocks"]["R10B"] = 20.0
    problems = check_plan(edited)
    assert any("differs from its file" in p for p in problems)
    if back.seconds > forward.seconds:
        swapped = copy.deepcopy(data)
        a, b = swapped["configurations"]
        swapped["configurations"] = [b, a]
        assert any("least setup time" in p or "changeover" in p for p in check_plan(swapped))


@pytest.mark.slow
def test_a_setup_file_given_instead_of_the_kits(small_family, quick, small_plan, tmp_path):
    from fingerplan.family import plan_family

    own = tmp_path / "slow-fitter.toml"
    own.write_text(
        PAPER[PAPER.index("[setup]") :].replace("R20B = { tmu = 18.6", "R20B = { tmu = 40.0")
    )
    plan = plan_family(small_family, "schunk-egl-90", "wbk-paper", quick, setup=own)
    assert [c.configuration.label for c in plan.configurations] == [
        c.configuration.label for c in small_plan.configurations
    ]
    base = small_plan.configurations[0].setup.build
    slow = plan.configurations[0].setup.build
    mounts = base.operations["mount_module"]
    assert slow.tmu == pytest.approx(base.tmu + mounts * (40.0 - 18.6))
    data = plan.to_dict()
    assert data["setup"]["table"]["file"] == str(own)
    assert check_plan(data) == []


def test_the_setup_front_is_asked_for(small_plan):
    # Plans solve it only when asked (plan --setup-front, and the demo): it takes time.
    assert small_plan.setup_front is None and "setup_front" not in small_plan.to_dict()
    assert small_plan.setup is not None and small_plan.stock is not None


def test_stock_is_the_most_any_configuration_uses(paper_kit):
    configs = [
        Configuration(paper_kit, ("C_1", "C_3", "B_2")),
        Configuration(paper_kit, ("B_1", "C_4", "B_1")),
    ]
    stock = {item.module: item for item in stock_of(paper_kit, configs).items}
    # The left finger mirrors C_3 as C_4: one configuration uses C_3 right and C_4 left,
    # the other C_4 right and C_3 left. Each finger needs a C_3 in one of them, but never
    # both at once: one piece serves both configurations.
    assert (stock["C_3"].right, stock["C_3"].left, stock["C_3"].total) == (1, 1, 1)
    assert (stock["B_1"].right, stock["B_1"].total) == (2, 4)
    assert stock["B_1"].enough and stock["A"].total == 2 and "B_3" not in stock
    assert stock_of(paper_kit, configs).cost is None


def test_cost_from_the_kits_prices_is_checked(small_plan, tmp_path):
    text = PAPER.replace('name = "wbk-paper"', 'name = "priced"\ncurrency = "EUR"', 1)
    text = text.replace('[base]\nname = "A"\n', '[base]\nname = "A"\nprice = 80.0\n')
    text = text.replace('[tip]\nname = "D"\n', '[tip]\nname = "D"\nprice = 45.5\n')
    path = tmp_path / "priced.toml"
    path.write_text(text)
    kit = load_kit(path)
    stock = stock_of(kit, [c.configuration for c in small_plan.configurations])
    used = {item.module for item in stock.items}
    expected = sum({"A": 80.0, "D": 45.5}[m] * 2 for m in used & {"A", "D"})
    assert stock.cost == pytest.approx(expected) and stock.currency == "EUR"
    assert set(stock.unpriced) == used - {"A", "D"}
    data = small_plan.to_dict()
    assert check_plan(data) == []
    data["kit"]["file"] = str(path)
    data["stock"]["cost"] = expected
    data["stock"]["currency"] = "EUR"
    for entry in data["stock"]["modules"]:
        entry["price"] = kit.prices.get(entry["module"])
    assert check_plan(data) == []
    data["stock"]["cost"] = expected + 1.0
    assert any("costs" in p for p in check_plan(data))
    data["stock"]["modules"][0]["total"] += 1
    assert any("stock of" in p for p in check_plan(data))


@pytest.mark.slow
def test_the_front_of_utility_against_setup_time(two_plan):
    front = two_plan.setup_front.points
    assert front and any(p.plan for p in front)
    mine = next(p for p in front if p.plan)
    assert mine.setup_seconds == pytest.approx(two_plan.setup.seconds)
    assert mine.utility == pytest.approx(two_plan.objective.utility)
    seconds = [p.setup_seconds for p in front]
    scores = [(p.gripped, p.utility) for p in front]
    assert seconds == sorted(seconds) and scores == sorted(scores)
    assert len(set(seconds)) == len(seconds)
    # Less setup never grips more: the plan's point is the best within its setup time.
    data = two_plan.to_dict()
    assert check_plan(data) == []
    wrong = copy.deepcopy(data)
    wrong["setup_front"]["points"][-1]["setup_time"] += 3.0
    assert any("setup front point" in p for p in check_plan(wrong))
    unordered = copy.deepcopy(data)
    unordered["setup_front"]["points"].reverse()
    if len(front) > 1:
        assert any("not ordered" in p for p in check_plan(unordered))
