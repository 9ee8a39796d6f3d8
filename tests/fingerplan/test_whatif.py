import json

import pytest

from fingerplan.model import InputError, load_kit
from fingerplan.model.sequences import count_sequences
from fingerplan.whatif import KitChange, apply_changes, what_if


def test_parse_and_apply_changes(paper_kit):
    kit = apply_changes(paper_kit, ["remove:C_3", "add:B_4=B_3,length=100,count=2", "count:B_1=+1"])
    counts = dict(zip(kit.names, kit.counts.tolist(), strict=True))
    # Removing C_3 removes its mirror C_4 from use too: the left finger needs it.
    assert counts["C_3"] == 0 and kit.usable_counts[kit.index("C_4")] == 0
    assert counts["B_4"] == 2 and kit.modules[kit.index("B_4")].length == 100
    assert counts["B_1"] == 3
    assert count_sequences(kit) > 0
    # Counts of a mirror pair change together.
    both = apply_changes(paper_kit, ["count:C_3=2"])
    assert both.counts[both.index("C_4")] == 2
    assert KitChange.parse({"add": "B_5", "like": "B_1"}).label == "add:B_5=B_1"


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ("grow:B_1", "expected add"),
        ("remove:X_9", "unknown module"),
        ("count:B_1=many", "integer"),
        ("length:C_1=50", "only straight"),
        ("add:B_1=B_2", "already has"),
        ("add:C_9=C_3", "mirror"),
        ("length:B_1=-3", "positive"),
    ],
)
def test_bad_changes_are_clear_errors(paper_kit, change, words):
    with pytest.raises(InputError, match=words):
        apply_changes(paper_kit, [change])


@pytest.mark.slow
def test_what_if_reports_against_the_base(small_family, quick):
    result = what_if(
        small_family[:3],
        "schunk-egl-90",
        "wbk-paper",
        ["remove:C_3", ["remove:B_1", "remove:B_2"]],
        quick,
    )
    data = result.to_dict()
    assert data["base"]["kit"] == "base" and len(data["variants"]) == 2
    base = data["base"]
    for v in data["variants"]:
        assert v["delta"]["gripped"] == v["gripped"] - base["gripped"]
        assert v["sequences"] < base["sequences"]
    assert set(data["ranking"]) == {v["kit"] for v in data["variants"]}


@pytest.mark.slow
def test_default_candidates_rank_one_more_of_each_module(small_family, quick):
    result = what_if(small_family[:2], "schunk-egl-90", "wbk-table2", settings=quick)
    kit = load_kit("wbk-table2")
    # One candidate per module, mirror pairs once.
    assert len(result.variants) == len(kit.modules) - 1
    keys = [v.key() for v in result.ranking]
    assert keys == sorted(keys, reverse=True)


@pytest.mark.slow
def test_a_sweep_on_worker_processes_gives_the_serial_results(small_family, quick):
    # Each variant's whole plan is one task: on two worker processes (one CP-SAT thread
    # each) the study must say exactly what the serial one in this process says.
    changes = ["remove:C_3", "count:B_1=+1", ["remove:C_1", "remove:C_2"]]
    parts = small_family[:3]
    serial = what_if(parts, "schunk-egl-90", "wbk-paper", changes, quick, keep_plans=True)
    spread = what_if(
        parts,
        "schunk-egl-90",
        "wbk-paper",
        changes,
        quick,
        executor="processes:2",
        keep_plans=True,
    )
    a, b = serial.to_dict(), spread.to_dict()
    for data in (a, b):  # timings aside
        data.pop("seconds")
        for entry in (data["base"], *data["variants"]):
            entry.pop("configurations_seconds")
    assert a == b
    assert all(v.summary["status"] == "OPTIMAL" for v in (serial.base, *serial.variants))
    # The plans themselves as plan.json, timings and the CP-SAT thread count aside.
    for x, y in zip((serial.base, *serial.variants), (spread.base, *spread.variants), strict=True):
        px, py = (json.loads(v.plan.to_json(timings=False)) for v in (x, y))
        px["settings"].pop("workers"), py["settings"].pop("workers")
        assert px == py


def _priced(tmp_path):
    from fingerplan.model.catalog import catalog_dir

    text = (catalog_dir() / "wbk-paper.toml").read_text()
    text = text.replace('name = "wbk-paper"', 'name = "priced"\ncurrency = "EUR"', 1)
    prices = {"B_1": 30.0, "B_2": 34.0, "B_3": 41.0, "C_1": 55.0, "C_2": 55.0}
    for module, price in prices.items():
        head = f"[modules.{module}]\n"
        text = text.replace(head, f"{head}price = {price}\n")
    text = text.replace('[base]\nname = "A"\n', '[base]\nname = "A"\nprice = 80.0\n')
    path = tmp_path / "priced.toml"
    path.write_text(text)
    return path


def test_variants_keep_the_kits_prices_and_setup_table(tmp_path):
    kit = load_kit(_priced(tmp_path))
    variant = apply_changes(kit, ["add:B_4=B_3,length=80", "remove:C_3"])
    assert variant.prices["B_4"] == kit.prices["B_3"] == 41.0
    assert variant.currency == "EUR" and variant.setup is kit.setup


def _cost_by_hand(kit, labels):
    """Most pieces any configuration uses (both fingers), times the price, summed."""
    mirror = {m.name: m.mirror for m in kit.modules}
    most = {}
    for label in labels:
        right = label.split("-")
        left = [mirror.get(m, m) for m in right]
        for m in set(right + left):
            most[m] = max(most.get(m, 0), right.count(m) + left.count(m))
    return sum(n * kit.prices[m] for m, n in most.items() if m in kit.prices)


@pytest.mark.slow
def test_a_variant_reports_its_cost_difference(two_family, tmp_path):
    from fingerplan.model import Settings

    kit = load_kit(_priced(tmp_path))
    result = what_if(two_family, "schunk-egl-90", kit, ["remove:B_1"], Settings(time_limit=10))
    data = result.to_dict()
    base, (variant,) = data["base"], data["variants"]
    assert base["currency"] == variant["currency"] == "EUR"
    assert base["cost"] == pytest.approx(_cost_by_hand(kit, base["plan"]))
    changed = apply_changes(kit, ["remove:B_1"])
    assert variant["cost"] == pytest.approx(_cost_by_hand(changed, variant["plan"]))
    assert variant["delta"]["cost"] == pytest.approx(variant["cost"] - base["cost"])
    assert "B_1" not in "-".join(variant["plan"])
