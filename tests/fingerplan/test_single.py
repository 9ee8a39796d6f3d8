import numpy as np
import pytest
import trimesh

from fingerplan.check import check_plan
from fingerplan.configurations import configurations
from fingerplan.family import plan_family
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.model import Settings, load_gripper, load_kit
from fingerplan.model.utility import ScoreRanges
from fingerplan.pipeline import candidate_stage
from fingerplan.single import find_part_grasps, plan_part
from fingerplan.verify import CandidatePool, VerifierChain

SETTINGS = Settings(time_limit=20)


def _straight(chains):
    """Rows of chains whose modules are all straight (B) or none."""
    names = chains.sequences.kit.names
    return [
        i
        for i in range(len(chains))
        if all(
            names[m].startswith("B")
            for m in chains.sequences.modules[i, : chains.sequences.lengths[i]]
        )
    ]


def test_mushroom_cap_catches_straight_fingers():
    # A mushroom standing on its stem end, cap on top: gripping the stem, straight fingers
    # meet the overhanging cap on their way to it.
    mushroom = spectrum_part("mushroom", 5)
    gripper, kit = load_gripper("schunk-egl-90"), load_kit("wbk-paper")
    chains = configurations(kit, gripper).valid
    grasps = find_part_grasps(mushroom, gripper, kit, SETTINGS, pose=np.eye(4))
    assert grasps.pose.given and grasps.status == "ok"
    cap = mushroom.extents[0]
    stem = [g for g in range(len(grasps.grasps)) if grasps.grasps[g].grasp.width < 0.75 * cap]
    assert stem, "the stem must offer a grasp"
    cand = candidate_stage(grasps, chains, gripper, ScoreRanges.of(gripper, kit), SETTINGS)
    verifiers = VerifierChain(CandidatePool([grasps], [cand], chains, gripper, SETTINGS))
    straight = set(_straight(chains))
    rows = [
        r
        for r in range(len(cand))
        if cand.variants[cand.variant[r]].index in stem and cand.config[r] in straight
    ]
    assert rows, "straight fingers reach the stem's width"
    for r in rows:
        ok = verifiers.check(0, int(cand.variant[r]), [int(cand.config[r])])
        assert not ok[0]
        reason = verifiers.reason(0, int(cand.variant[r]), int(cand.config[r]))
        assert reason in ("descent", "closing")


def test_flat_part_only_fingers_ending_in_the_tip_clear_the_table(data_dir):
    # With two of each angled module some fingers reach past their own fingertip; for a thin
    # plate on the table only those whose tip is their lowest point can touch its edges.
    kit = load_kit(data_dir / "wbk-double-angles.toml")
    plate = trimesh.creation.box((60, 40, 10))
    result = plan_part(plate, "schunk-egl-90", kit, SETTINGS)
    assert result.ranked
    chains = configurations(kit, "schunk-egl-90").valid
    depth = chains.reach - chains.pad_center[:, 2]
    assert all(depth[r.chain] <= 12.5 for r in result.ranked)
    assert result.refused_dependent["table"] > 0
    assert (depth > 12.5 + 10).any()


def test_too_wide_without_x_projection_is_gripped_with_one():
    block = trimesh.creation.box((150, 150, 30))
    result = plan_part(block, "schunk-egl-90", "wbk-paper", SETTINGS)
    assert result.ranked, result.part.reason
    chains = configurations("wbk-paper", "schunk-egl-90").valid
    for r in result.ranked:
        assert chains.pad_center[r.chain, 0] > 0  # every one projects outwards along x
    assert result.refused_dependent["too_wide"] > 0


def test_ranking_reports_table2_counts_and_reasons():
    result = plan_part(spectrum_part("flat", 3), "schunk-egl-90", "wbk-table2", SETTINGS)
    table = result.table()
    assert table["total_configurations"] == 5189
    assert table["permitted_configurations"] == len(
        configurations("wbk-table2", "schunk-egl-90").valid
    )
    assert 0 < table["gripping_configurations"] <= table["permitted_configurations"]
    refused = sum(result.refused_dependent.values())
    assert refused + table["gripping_configurations"] == table["permitted_configurations"]
    assert sum(result.refused_independent.values()) == 5189 - table["permitted_configurations"]
    utilities = [r.utility for r in result.ranked]
    assert utilities == sorted(utilities, reverse=True)
    assert [r.rank for r in result.ranked] == list(range(1, len(result.ranked) + 1))


@pytest.mark.parametrize(("seed", "part"), [(1, "block"), (2, "mushroom"), (3, "hollow")])
def test_verdicts_invariant_under_a_rigid_transform_of_the_file(seed, part):
    rng = np.random.default_rng(seed)
    if part == "block":
        part = trimesh.creation.box((44, 31, 23))
    else:
        # The tray's wall pinches put module faces flush with its walls: touching there
        # must not depend on where the part lay in its file.
        part = spectrum_part(part, 6 if part == "mushroom" else 5)
    moved = part.copy()
    moved.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
    moved.apply_translation(rng.uniform(-200, 200, 3))
    a = plan_part(part, "schunk-egl-90", "wbk-paper", SETTINGS)
    b = plan_part(moved, "schunk-egl-90", "wbk-paper", SETTINGS)
    assert [r.configuration.label for r in a.ranked] == [r.configuration.label for r in b.ranked]
    assert np.allclose([r.utility for r in a.ranked], [r.utility for r in b.ranked])
    assert a.refused_dependent == b.refused_dependent


def test_chosen_configuration_passes_an_independent_recheck(tmp_path):
    path = tmp_path / "mushroom-6.stl"
    spectrum_part("mushroom", 6).export(path)
    plan = plan_family([path], "schunk-egl-90", "wbk-paper", SETTINGS)
    assert plan.gripped == 1
    # check_plan reloads the file and tests pads, table and every box with trimesh.
    assert check_plan(plan) == []
    part = plan.to_dict()["parts"][0]
    boxes = np.array([b["box"] for b in part["boxes"]["right"] + part["boxes"]["left"]])
    assert boxes[:, 5].max() <= part["table_z"] - SETTINGS.table_clearance + 1e-6


def test_part_nothing_grips_says_why():
    tiny = trimesh.creation.box((0.8, 0.8, 0.8))
    result = plan_part(tiny, "schunk-egl-90", "wbk-paper", SETTINGS)
    assert not result.ranked
    assert result.part.reason
