import numpy as np
import pytest

from fingerplan.api import configurations
from fingerplan.geometry.checks import RULES, check_chains
from fingerplan.geometry.kinematics import forward_kinematics
from fingerplan.model import Configuration, SequenceSet, enumerate_sequences

from .test_kinematics import _reference


def _check(kit, gripper, *names):
    seqs = SequenceSet.from_configurations(kit, [Configuration(kit, names)])
    return check_chains(forward_kinematics(seqs), gripper, all_rules=True)


def test_straight_finger_is_valid(paper_kit, egl90):
    assert _check(paper_kit, egl90, "B_1").reasons(0) == []


def test_pad_facing_up_is_refused(paper_kit, egl90):
    assert "pad_normal" in _check(paper_kit, egl90, "C_1", "B_1").reasons(0)


def test_too_long_finger(paper_kit, egl90):
    reasons = _check(paper_kit, egl90, "B_3", "B_2", "B_2", "B_1").reasons(0)
    assert "finger_length" in reasons


def test_projection_limit(paper_kit, egl90):
    # Z = 15 + 63 + 40 + 18 = 136 with lever 12.5 -> limit 156 sqrt(1 - 12.5/107) = 146.6: ok.
    assert _check(paper_kit, egl90, "B_3", "B_2").reasons(0) == []
    # + B_1: Z = 161 < 165 (length ok) but above the projection limit.
    assert _check(paper_kit, egl90, "B_3", "B_2", "B_1").reasons(0) == ["projection"]


def test_inward_cantilever_crosses_the_centre(paper_kit, egl90):
    # C_2 turns inwards (-x) and C_1 back up: the pads cross the yz-plane even at full opening.
    assert _check(paper_kit, egl90, "C_2", "B_1", "C_1").reasons(0) == ["fingers_touch"]


def _open_overlap(a, b):
    return all(max(a[2 * k], b[2 * k]) < min(a[2 * k + 1], b[2 * k + 1]) - 1e-9 for k in range(3))


def _scalar_rules(kit, gripper, names):
    """Every rule of paper 4.4.1 for one configuration, written out plainly."""
    boxes, pad, normal, direction = _reference(kit, names)
    jaw = gripper.jaw_open_x
    shifted = boxes + np.array([jaw, jaw, 0, 0, 0, 0])
    left = np.stack([-shifted[:, 1], -shifted[:, 0], *shifted[:, 2:].T], axis=1)
    broken = set()
    if not np.allclose(normal, [-1, 0, 0]):
        broken.add("pad_normal")
    if np.allclose(direction, [0, 0, -1]):
        broken.add("tip_direction")
    if pad[2] > gripper.max_finger_length:
        broken.add("finger_length")
    lever = np.hypot(pad[0], pad[1])
    if (
        lever > gripper.projection_a
        or pad[2] > gripper.projection_b * np.sqrt(1 - lever / gripper.projection_a) + 1e-9
    ):
        broken.add("projection")
    if boxes[:, 4].min() < 0:
        broken.add("below_base")
    for box in shifted:
        swept = box.copy()
        swept[0] -= gripper.stroke
        if _open_overlap(swept, gripper.housing):
            broken.add("housing")
    n = len(boxes)
    if any(_open_overlap(boxes[i], boxes[j]) for i in range(n) for j in range(i + 2, n)):
        broken.add("self_overlap")
    px = pad[0] + jaw
    half = 12.0
    space = [-px, px, pad[1] - half, pad[1] + half, pad[2] - half, pad[2] + half]
    if any(_open_overlap(b, space) for b in shifted[:-1]):
        broken.add("gripping_space")
    if px <= 0 or any(_open_overlap(r, lf) for r in shifted for lf in left):
        broken.add("fingers_touch")
    return broken


@pytest.mark.slow
def test_vectorised_rules_match_scalar_rules(data_dir, egl90):
    from fingerplan.model import load_kit

    kit = load_kit(data_dir / "wbk-double-angles.toml")
    seqs = enumerate_sequences(kit)
    rows = np.random.default_rng(11).choice(len(seqs), 1500, replace=False)
    ch = forward_kinematics(seqs.subset(rows))
    full = check_chains(ch, egl90, all_rules=True)
    seen = set()
    for i in range(len(rows)):
        names = ch.sequences.configuration(i).sequence
        expected = _scalar_rules(kit, egl90, names)
        if "pad_normal" in expected:
            # The pad box of a pad facing another way is not the square above; skip that rule.
            expected.discard("gripping_space")
            got = set(full.reasons(i)) - {"gripping_space"}
        else:
            got = set(full.reasons(i))
        assert got == expected, names
        seen |= got
    # This kit turns back on itself: the rarer rules really fire.
    assert {"below_base", "housing", "tip_direction", "fingers_touch"} <= seen


def test_chain_that_loops_back_overlaps_itself(data_dir, egl90):
    from fingerplan.model import load_kit

    kit = load_kit(data_dir / "wbk-double-angles.toml")
    names = ("B_2", "C_3", "C_3", "C_2", "C_4", "C_1", "C_1", "B_1", "C_4")
    assert "self_overlap" in _check(kit, egl90, *names).reasons(0)
    assert "self_overlap" in _scalar_rules(kit, egl90, names)


def test_first_rule_mode_agrees_with_all_rules(paper_kit, egl90):
    seqs = enumerate_sequences(paper_kit)
    rows = np.random.default_rng(1).choice(len(seqs), 20000, replace=False)
    ch = forward_kinematics(seqs.subset(rows))
    fast = check_chains(ch, egl90)
    full = check_chains(ch, egl90, all_rules=True)
    assert np.array_equal(fast.first, full.first)
    # The first broken rule is the lowest set bit.
    lowest = np.zeros(len(ch), dtype=int)
    for k in reversed(range(len(RULES))):
        lowest[(full.broken >> k) & 1 == 1] = k + 1
    assert np.array_equal(lowest, full.first)


@pytest.mark.slow
def test_valid_configurations_pass_an_independent_recheck(paper_kit, egl90):
    result = configurations(paper_kit, egl90)
    v = result.valid
    assert len(v) == result.summary()["valid"] > 0
    assert sum(result.summary()["rejected"].values()) + len(v) == 253_534
    assert set(result.summary()["rejected"]) == set(RULES)
    jaw_open = egl90.jaw_open_x
    for i in range(len(v)):
        n = v.tip_slot[i] + 1
        boxes = v.boxes[i, :n]
        assert (v.pad_normal[i] == [-1, 0, 0]).all()
        assert boxes[:, 4].min() >= 0
        x, y, z = v.pad_center[i]
        assert z <= egl90.max_finger_length
        lever = np.hypot(x, y)
        assert z <= egl90.projection_b * np.sqrt(1 - lever / egl90.projection_a) + 1e-9
        # Non-adjacent modules do not overlap.
        for a in range(n):
            for b in range(a + 2, n):
                inter = np.minimum(boxes[a, 1::2], boxes[b, 1::2]) - np.maximum(
                    boxes[a, ::2], boxes[b, ::2]
                )
                assert (inter <= 1e-9).any()
        # At full opening everything of the right finger stays at x > 0, pads apart.
        assert x + jaw_open > 0


def test_paper_kit_figures(paper_kit, egl90):
    # The kit's geometry (model/catalog/wbk-paper.toml) with the EGL 90: about 127 of the
    # paper's 253,534 sequences pass, most fail on the pad normal, and the pad's x-offset
    # from the jaw spans about -52 to +78 mm.
    result = configurations(paper_kit, egl90)
    counts = result.summary()["rejected"]
    assert 100 <= len(result.valid) <= 160
    assert max(counts, key=counts.get) == "pad_normal"
    x = result.valid.pad_center[:, 0]
    assert -55 <= x.min() <= -50 and 75 <= x.max() <= 80
