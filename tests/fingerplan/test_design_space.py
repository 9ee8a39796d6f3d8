import numpy as np
import pytest

from fingerplan.configurations import configurations
from fingerplan.design_space import Bounds, DesignSpace, parse_counts, parse_lengths, universe
from fingerplan.model import InputError
from fingerplan.model.kitfile import kit_toml


def _names(space, chains):
    seqs = chains.sequences
    return {
        tuple(space.names[t] for t in row[:n])
        for row, n in zip(seqs.modules.tolist(), seqs.lengths.tolist(), strict=True)
    }


def test_the_standard_lengths_replace_the_straight_modules(paper_kit):
    space = DesignSpace.build(paper_kit, Bounds(max_count=3, lengths="15,25,40,63,100"))
    # Lengths the kit has keep their module; new ones are copies of the first straight one.
    assert space.names == ("B_15mm", "B_1", "B_2", "B_3", "B_100mm", "C_1", "C_2", "C_3", "C_4")
    assert [m.length for m in space.modules[:5]] == [15.0, 25.0, 40.0, 63.0, 100.0]
    new = space.modules[0]
    assert new.output_position[2] == 15.0
    assert np.array_equal(new.box[:4], paper_kit.modules[0].box[:4])
    # C_3 and C_4 are mirrors: one count.
    assert space.groups[-1] == (7, 8) and len(space.groups) == 8
    assert space.high.tolist() == [3] * 8 and space.low.tolist() == [0] * 8
    assert not space.priced and space.cost(space.high) == 3 * 9


def test_named_bounds_and_a_template(paper_kit):
    space = DesignSpace.build(
        paper_kit, Bounds(max_count="2,C_1=1,C_3=1", min_count="C_2=1", lengths="B_1=25,30")
    )
    assert space.names[:2] == ("B_1", "B_30mm") and "B_2" not in space.names[:2]
    bounds = dict(zip((space.names[g[0]] for g in space.groups), space.high.tolist(), strict=True))
    assert bounds["C_1"] == 1 and bounds["C_3"] == 1 and bounds["B_1"] == 2
    assert space.low[[space.names[g[0]] for g in space.groups].index("C_2")] == 1
    # B_2 and B_3 are not standard lengths here, so they left the space.
    assert "B_2" not in space.names and "B_3" not in space.names


@pytest.mark.parametrize(
    ("bounds", "words"),
    [
        (Bounds(max_count="-1"), "cannot be negative"),
        (Bounds(max_count="four"), "whole number"),
        (Bounds(max_count="1", min_count="2"), "below its minimum"),
        (Bounds(max_count="B_1=1", min_count="B_1=2"), "below its minimum"),
        (Bounds(lengths="X_9=15,25"), "unknown module 'X_9'"),
        (Bounds(lengths="C_1=15,25"), "not a straight module"),
        (Bounds(lengths="15,abc"), "must be a number"),
        (Bounds(lengths="15,-3"), "positive"),
        (Bounds(lengths="25,25"), "twice"),
        (Bounds(max_count="Q_1=2"), "unknown module 'Q_1'"),
        (Bounds(max_count="C_3=1,C_4=2"), "mirrors"),
        (Bounds(max_count="999"), "at most"),
        (Bounds(prices="B_1=cheap"), "must be a number"),
    ],
)
def test_bad_bounds_are_one_clear_error(paper_kit, bounds, words):
    with pytest.raises(InputError, match=words):
        DesignSpace.build(paper_kit, bounds)


def test_parsers():
    assert parse_counts("3,B_1=2", "--max-count") == (3, {"B_1": 2})
    assert parse_counts(None, "--max-count") == (None, {})
    assert parse_lengths("B_1=15, 25") == ("B_1", (15.0, 25.0))
    assert parse_lengths("15,25") == (None, (15.0, 25.0))


@pytest.mark.parametrize("name", ["wbk-paper", "wbk-table2"])
def test_the_universe_of_a_kit_is_its_valid_configurations(name, egl90):
    # With the kit's own counts as bounds and no cost limit, the pruned enumeration keeps
    # exactly the sequences the enumeration path finds valid.
    from fingerplan.model import load_kit

    kit = load_kit(name)
    bounds = ",".join(f"{n}={c}" for n, c in zip(kit.names, kit.counts.tolist(), strict=True))
    space = DesignSpace.build(kit, Bounds(max_count=bounds))
    u = universe(space, egl90, 10**9)
    valid = configurations(kit, egl90).valid
    seqs = valid.sequences
    expected = {
        tuple(kit.names[t] for t in row[:n])
        for row, n in zip(seqs.modules.tolist(), seqs.lengths.tolist(), strict=True)
    }
    assert _names(space, u.chains) == expected


def test_a_budget_keeps_exactly_the_sequences_within_it(paper_kit, egl90):
    space = DesignSpace.build(paper_kit, Bounds(max_count=1, lengths="15,25,40"))
    everything = universe(space, egl90, 10**9)
    some = universe(space, egl90, 3)
    # Cost without prices: the counts a sequence needs (a mirror pair counts both).
    within = everything.need @ space.sizes() <= 3
    kept = everything.chains.subset(np.flatnonzero(within))
    assert _names(space, some.chains) == _names(space, kept)
    assert len(some) < len(everything)


def test_prices_and_assumed_prices(paper_kit, tmp_path):
    prices = {"B_1": 10.0, "B_2": 16.0, "B_3": 25.0, "C_1": 30.0, "C_2": 30.0, "C_3": 35.0}
    prices["C_4"] = 35.0
    path = tmp_path / "priced.toml"
    path.write_text(kit_toml(paper_kit, prices=prices, currency="EUR"))
    from fingerplan.model import load_kit

    space = DesignSpace.build(load_kit(path), Bounds(lengths="25,32.5"))
    assert space.currency == "EUR" and space.assumed_prices == ("B_32p5mm",)
    # Linear in length through the priced straight modules: 10 at 25 mm, 16 at 40 mm.
    assert space.prices[space.names.index("B_32p5mm")] == pytest.approx(13.0)
    assert space.price_scale() == 1
    half = tmp_path / "half.toml"
    half.write_text(kit_toml(paper_kit, prices={"B_1": 1.0}, currency="EUR"))
    with pytest.raises(InputError, match="B_2 has no price"):
        DesignSpace.build(load_kit(half))
    # ... unless the user gives the rest.
    rest = ",".join(f"{n}=2" for n in paper_kit.names if n != "B_1")
    assert DesignSpace.build(load_kit(half), Bounds(prices=rest)).prices.tolist()[:2] == [1, 2]
