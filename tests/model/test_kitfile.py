import numpy as np
import pytest

from fingerplan.model import load_kit
from fingerplan.model.kitfile import kit_prices, kit_toml, rotation_steps
from fingerplan.model.rotations import ROTATIONS, rotation_from_steps


def _same_kit(a, b):
    assert (a.name, a.names, a.description, a.source) == (b.name, b.names, b.description, b.source)
    assert np.array_equal(a.counts, b.counts)
    for x, y in zip((a.base, *a.modules), (b.base, *b.modules), strict=True):
        assert x.name == y.name and x.kind == y.kind and x.mirror == y.mirror
        assert np.array_equal(x.box, y.box) and np.array_equal(x.output_position, y.output_position)
        assert np.array_equal(x.output_rotation, y.output_rotation)
    for key in ("box", "pad_center", "pad_normal", "pad_size"):
        assert np.array_equal(getattr(a.tip, key), getattr(b.tip, key))
    if a.tip.insert is None:
        assert b.tip.insert is None
    else:
        for key in ("size", "keepouts"):
            assert np.array_equal(getattr(a.tip.insert, key), getattr(b.tip.insert, key))
        for key in ("min_wall", "clearance", "density", "assumed", "source"):
            assert getattr(a.tip.insert, key) == getattr(b.tip.insert, key)


@pytest.mark.parametrize("name", ["wbk-paper", "wbk-table2", "wbk-large", "wbk-double-angles"])
def test_a_written_kit_loads_back_the_same(name, data_dir, tmp_path):
    in_tests = data_dir / f"{name}.toml"
    kit = load_kit(in_tests if in_tests.is_file() else name)
    path = tmp_path / "kit.toml"
    path.write_text(kit_toml(kit, header="a designed kit\nsecond line"))
    _same_kit(kit, load_kit(path))
    assert path.read_text().startswith("# a designed kit\n# second line\n")


def test_every_axis_rotation_is_written_as_steps():
    for rotation in ROTATIONS:
        steps = rotation_steps(rotation)
        assert len(steps) <= 3
        assert np.array_equal(rotation_from_steps(steps, "test"), rotation)


def test_prices_and_the_setup_table_are_written_back(paper_kit, tmp_path):
    text = kit_toml(paper_kit, prices={"B_1": 12.5, "C_1": 40.0, "A": 3.0}, currency="EUR")
    path = tmp_path / "priced.toml"
    path.write_text(text)
    kit = load_kit(path)
    assert kit_prices(kit) == ({"B_1": 12.5, "C_1": 40.0, "A": 3.0}, "EUR")
    # The kit's own prices and setup table by default.
    again = tmp_path / "again.toml"
    again.write_text(kit_toml(kit))
    back = load_kit(again)
    assert kit_prices(back) == kit_prices(kit)
    assert paper_kit.setup is not None
    setup, other = paper_kit.setup, back.setup
    assert dict(other.blocks) == dict(setup.blocks)
    assert dict(other.operations) == dict(setup.operations)
    assert (other.turnable, other.bolt_side) == (setup.turnable, setup.bolt_side)
    assert dict(other.motions) == dict(setup.motions)
