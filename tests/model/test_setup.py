"""Setup times from MTM blocks: the kit's table, changeovers checked by hand and by a stack."""

import numpy as np
import pytest

from fingerplan.model import CatalogError, load_kit
from fingerplan.model.catalog import catalog_dir, key_line, load_setup
from fingerplan.model.sequences import enumerate_sequences
from fingerplan.model.setup import OPERATIONS, TMU_SECONDS, SetupTimes, turn_quarters

PAPER = (catalog_dir() / "wbk-paper.toml").read_text()


@pytest.fixture(scope="module")
def times(paper_kit):
    return SetupTimes(paper_kit, paper_kit.setup)


def test_the_paper_kit_states_every_operation_in_mtm_blocks(paper_kit):
    table = paper_kit.setup
    assert set(table.operations) == set(OPERATIONS)
    assert {"operations", "turnable", "bolt_side"} <= set(table.assumed)
    assert "MTM-1" in table.source
    # Values of the MTM-1 data card: reach 10 in case B, grasp 1A, apply pressure A,
    # position 2 non-symmetric, release 1, turn 90 degrees small.
    card = {"R10B": 11.5, "G1A": 2.0, "APA": 10.6, "P2NS": 21.0, "RL1": 2.0, "T90S": 5.4}
    assert {k: table.blocks[k] for k in card} == card
    # Loosening a bolt: reach to the key, grasp, move to the bolt, key into the socket,
    # break it loose, quarter turn, withdraw, key back, release.
    expected = 11.5 + 2.0 + 13.5 + 19.7 + 10.6 + 5.4 + 4.0 + 12.2 + 2.0
    assert table.tmu("loosen_bolt") == pytest.approx(expected)
    assert table.seconds("loosen_bolt") == pytest.approx(expected * 0.036)
    assert TMU_SECONDS == 0.036


def _op(table, name):
    return table.tmu(name)


def test_lifting_the_top_to_put_modules_under_it(paper_kit, times):
    # A-B_2-D to A-C_1-C_2-C_4-B_2-D: B_2 with the tip comes off as one piece, the three
    # angled modules go on, the piece goes back: per finger 1 loosen, 1 remove, 4 mounts
    # and 4 tightenings.
    change = times.changeover(("B_2",), ("C_1", "C_2", "C_4", "B_2"))
    assert change.operations == {
        "loosen_bolt": 2,
        "remove_module": 2,
        "mount_module": 8,
        "tighten_bolt": 8,
    }
    t = paper_kit.setup
    per_finger = (
        _op(t, "loosen_bolt")
        + _op(t, "remove_module")
        + 4 * (_op(t, "mount_module") + _op(t, "tighten_bolt"))
    )
    assert change.tmu == pytest.approx(2 * per_finger)
    assert change.seconds == pytest.approx(2 * per_finger * 0.036)
    lifted = [s for s in change.steps if s.operation == "remove_module"]
    assert [(s.finger, s.module, s.carried) for s in lifted] == [
        ("right", "B_2", ("D",)),
        ("left", "B_2", ("D",)),
    ]
    # Back is quicker: modules come off faster than they go on.
    back = times.changeover(("C_1", "C_2", "C_4", "B_2"), ("B_2",))
    assert back.seconds < change.seconds


def test_angled_modules_are_turned_with_what_is_on_them(times):
    # C_1 -> C_3 is a quarter turn, on the left finger C_1 -> C_4 (the mirror of C_3).
    change = times.changeover(("B_1", "C_1", "B_2"), ("B_1", "C_3", "B_2"))
    assert change.operations == {"loosen_bolt": 2, "turn_module": 2, "tighten_bolt": 2}
    turns = [s for s in change.steps if s.operation == "turn_module"]
    assert [(s.finger, s.module, s.becomes, s.carried) for s in turns] == [
        ("right", "C_1", "C_3", ("B_2", "D")),
        ("left", "C_1", "C_4", ("B_2", "D")),
    ]
    assert times.changeover(("C_1",), ("C_2",)).operations["turn_module_half"] == 2


def test_turns_are_geometry(paper_kit):
    by = {m.name: m for m in paper_kit.modules}
    assert turn_quarters(by["C_1"], by["C_2"]) == 2
    assert turn_quarters(by["C_1"], by["C_3"]) in (1, 3)
    assert turn_quarters(by["B_1"], by["C_1"]) is None


def test_build_mounts_and_tightens_every_module(paper_kit, times):
    build = times.build(("B_2",))
    t = paper_kit.setup
    assert build.operations == {"mount_module": 4, "tighten_bolt": 4}
    assert build.tmu == pytest.approx(4 * (_op(t, "mount_module") + _op(t, "tighten_bolt")))
    assert times.changeover(("B_2",), ("B_2",)).seconds == 0.0


def _run(steps, kit, finger, start, mirror):
    """Carry out a finger's steps on a stack; return its modules, tight, nothing aside."""
    names = (lambda s: tuple(mirror[m] for m in s)) if finger == "left" else tuple
    stack = [kit.base.name, *names(start), kit.tip.name]
    loose: set = set()
    aside: list = []
    for step in steps:
        if step.finger != finger:
            continue
        op = step.operation
        if op == "loosen_bolt":
            at = [k for k in range(1, len(stack)) if stack[k - 1 : k + 1] == [step.on, step.module]]
            assert at and at[-1] not in loose, (step, stack)
            loose.add(at[-1])
        elif op == "remove_module":
            k = len(stack) - 1 - len(step.carried)
            assert stack[k] == step.module and tuple(stack[k + 1 :]) == step.carried
            assert k in loose, "a module came off a tight joint"
            piece = stack[k:]
            del stack[k:]
            loose.discard(k)
            if step.carried:
                aside.append(tuple(piece))
        elif op == "mount_module":
            assert stack[-1] == step.on
            if step.carried:
                piece = (step.module, *step.carried)
                aside.remove(piece)
                # A piece may be set back turned: its bottom module then becomes another.
                stack.extend((step.becomes or step.module, *step.carried))
            else:
                stack.append(step.module)
            loose.add(len(stack) - 1 - len(step.carried))
        elif op == "tighten_bolt":
            k = len(stack) - 1
            while stack[k] != step.module or k not in loose:
                k -= 1
            loose.remove(k)
        elif op in ("turn_module", "turn_module_half"):
            k = len(stack) - 1 - len(step.carried)
            assert stack[k] == step.module and k in loose
            assert tuple(stack[k + 1 :]) == step.carried
            stack[k] = step.becomes
        else:
            raise AssertionError(op)
    assert not loose and not aside
    return tuple(stack)


def test_every_changeover_of_random_pairs_is_carried_out(paper_kit, times):
    sequences = enumerate_sequences(paper_kit, max_length=5)
    rng = np.random.default_rng(7)
    mirror = {m.name: m.mirror for m in paper_kit.modules}
    tip, base = paper_kit.tip.name, paper_kit.base.name
    picks = rng.choice(len(sequences), size=(150, 2))
    for i, j in picks:
        a = sequences.configuration(int(i)).sequence
        b = sequences.configuration(int(j)).sequence
        change = times.changeover(a, b)
        for finger in ("right", "left"):
            expected = (base, *(b if finger == "right" else [mirror[m] for m in b]), tip)
            assert _run(change.steps, paper_kit, finger, a, mirror) == expected
        # Never slower than taking everything off and building b up again.
        rebuild = times.build(b).tmu + sum(
            2 * (paper_kit.setup.tmu("loosen_bolt") + paper_kit.setup.tmu("remove_module"))
            for _ in (*a, tip)
        )
        assert change.tmu <= rebuild + 1e-9
        counts = {op: sum(s.operation == op for s in change.steps) for op in OPERATIONS}
        assert {k: v for k, v in counts.items() if v} == change.operations


def test_a_setup_file_overrides_the_kit(tmp_path, paper_kit):
    own = tmp_path / "fitter.toml"
    own.write_text(
        PAPER[PAPER.index("[setup]") :].replace("R20B = { tmu = 18.6", "R20B = { tmu = 30")
    )
    table = load_setup(own)
    assert table.blocks["R20B"] == 30 and table.path == str(own)
    quick = SetupTimes(paper_kit, paper_kit.setup).build(("B_2",))
    slow = SetupTimes(paper_kit, table).build(("B_2",))
    assert slow.tmu == pytest.approx(quick.tmu + 4 * (30 - 18.6))


def _kit_file(tmp_path, text):
    path = tmp_path / "kit.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("edit", "key", "message"),
    [
        (
            lambda s: s.replace('mount_module = ["R20B"', 'mount_module = ["R25B"'),
            "setup.operations.mount_module",
            "block 'R25B' is not in [setup.blocks]",
        ),
        (
            lambda s: s.replace("R4B = { tmu = 6.4,", 'R4B = { tmu = "six",'),
            "setup.blocks.R4B.tmu",
            "a number",
        ),
        (
            lambda s: s.replace(
                'turn_module_half = ["R4B", "G1A", "D2E", "T180S", "P2NS", "RL1"]\n', ""
            ),
            "setup.operations.turn_module_half",
            "missing",
        ),
        (
            lambda s: s.replace(
                'turnable = [["C_1", "C_2", "C_3", "C_4"]]', 'turnable = [["C_1", "B_1"]]'
            ),
            "setup.turnable",
            "not C_1 turned",
        ),
        (
            lambda s: s.replace("count = 2\n", 'count = 2\nprice = "ten"\n', 1),
            "modules.B_1.price",
            "a number",
        ),
        (
            lambda s: s.replace("count = 2\n", "count = 2\nprice = 12.5\n", 1),
            "currency",
            "currency",
        ),
    ],
)
def test_bad_setup_and_prices_name_file_line_and_key(tmp_path, edit, key, message):
    text = edit(PAPER)
    assert text != PAPER
    path = _kit_file(tmp_path, text)
    with pytest.raises(CatalogError) as error:
        load_kit(path)
    text_of = str(error.value)
    assert str(path) in text_of and f"'{key}'" in text_of and message in text_of, text_of
    line = key_line(path, key)
    if line is not None:
        assert f"line {line}" in text_of


def test_key_line_finds_tables_and_inline_keys(tmp_path):
    path = _kit_file(tmp_path, PAPER)
    lines = PAPER.splitlines()
    found = key_line(path, "setup.blocks.R10B.tmu")
    assert lines[found - 1].startswith("R10B = ")
    assert lines[key_line(path, "modules.C_3.mirror") - 1] == 'mirror = "C_4"'
    # A missing key points at its table.
    assert lines[key_line(path, "modules.C_3.price") - 1] == "[modules.C_3]"


def test_prices_and_currency_are_read(tmp_path):
    text = PAPER.replace('name = "wbk-paper"', 'name = "priced"\ncurrency = "EUR"', 1)
    text = text.replace("count = 2\n", "count = 2\nprice = 12.5\n", 1)
    kit = load_kit(_kit_file(tmp_path, text))
    assert kit.currency == "EUR" and kit.prices == {"B_1": 12.5}


def test_the_quick_time_is_the_changeovers_time(paper_kit, times):
    sequences = enumerate_sequences(paper_kit, max_length=6)
    rng = np.random.default_rng(11)
    for i, j in rng.choice(len(sequences), size=(300, 2)):
        a = sequences.configuration(int(i)).sequence
        b = sequences.configuration(int(j)).sequence
        assert times.units(a, b) == times.changeover(a, b).units


def test_a_lifted_piece_goes_back_turned(times):
    # C_3 -> B_3-C_4: lift C_3 with the tip, mount B_3, set the piece back turned into C_4.
    change = times.changeover(("C_3",), ("B_3", "C_4"))
    right = [s for s in change.steps if s.finger == "right"]
    assert [(s.operation, s.module, s.becomes) for s in right] == [
        ("loosen_bolt", "C_3", ""),
        ("remove_module", "C_3", ""),
        ("mount_module", "B_3", ""),
        ("tighten_bolt", "B_3", ""),
        ("mount_module", "C_3", "C_4"),
        ("tighten_bolt", "C_4", ""),
    ]


def test_going_through_another_configuration_is_never_quicker(paper_kit, times):
    # A rebuild through an intermediate configuration is a series of the same operations,
    # so the direct one must not take longer (the changeover is the least over its moves).
    sequences = enumerate_sequences(paper_kit, max_length=4)
    rng = np.random.default_rng(5)
    worse = 0
    for i, j, k in rng.choice(len(sequences), size=(400, 3)):
        a, b, c = (sequences.configuration(int(x)).sequence for x in (i, j, k))
        if times.units(a, c) > times.units(a, b) + times.units(b, c):
            worse += 1
    assert worse == 0
