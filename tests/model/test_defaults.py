import dataclasses

import numpy as np

from fingerplan.cli import build_parser
from fingerplan.model import DEFAULT_GRIPPER, DEFAULT_KIT, Settings, load_gripper, load_kit
from fingerplan.model.utility import ScoreRanges
from fingerplan.solvers.cover import CoverSettings
from fingerplan.solvers.cover_sequences import SequenceCoverSettings
from fingerplan.solvers.settings import cover_settings, sequence_cover_settings

DEFAULTS = Settings()


def test_cli_defaults_are_the_settings_defaults():
    parser = build_parser()
    args = parser.parse_args(["plan", "a.stl"])
    assert (args.gripper, args.kit) == (DEFAULT_GRIPPER, DEFAULT_KIT)
    for option, name in (
        ("units", "units"),
        ("density", "density"),
        ("mu", "mu"),
        ("safety", "safety"),
        ("part_clearance", "part_clearance"),
        ("soft_contact_radius", "soft_contact_radius"),
        ("torsional_mu", "torsional_mu"),
        ("top", "top_grasps"),
        ("max_configs", "max_configs"),
        ("time_limit", "time_limit"),
        ("workers", "workers"),
        ("seed", "seed"),
    ):
        assert getattr(args, option) == getattr(DEFAULTS, name), option
    for command in (["grasps", "a.stl"], ["configs"], ["demo"], ["whatif", "a.stl"]):
        args = parser.parse_args(command)
        assert args.kit == DEFAULT_KIT and getattr(args, "gripper", DEFAULT_GRIPPER) == (
            DEFAULT_GRIPPER
        )
    for command in (["grasps", "a.stl"], ["whatif", "a.stl"]):
        args = parser.parse_args(command)
        for option in ("part_clearance", "soft_contact_radius", "torsional_mu"):
            assert getattr(args, option) == getattr(DEFAULTS, option), (command[0], option)


def test_cli_settings_without_options_are_the_defaults():
    from fingerplan.cli import _settings

    resolved = _settings(build_parser().parse_args(["plan", "a.stl"]))
    assert resolved.to_dict() == DEFAULTS.to_dict()


def test_cover_settings_derive_from_the_settings():
    # The standalone defaults of the cover agree with the run's settings.
    derived = cover_settings(DEFAULTS)
    standalone = CoverSettings()
    for f in dataclasses.fields(CoverSettings):
        assert getattr(derived, f.name) == getattr(standalone, f.name), f.name
    changed = cover_settings(DEFAULTS.replace(time_limit=7.0, workers=1, seed=3, max_configs=2))
    assert (changed.time_limit, changed.workers, changed.seed, changed.max_configs) == (7, 1, 3, 2)


def test_sequence_cover_settings_derive_from_the_settings():
    ranges = ScoreRanges.of(load_gripper(DEFAULT_GRIPPER), load_kit(DEFAULT_KIT))
    limit = DEFAULTS.time_limit
    derived = sequence_cover_settings(DEFAULTS, slots=2, ranges=ranges, time_limit=limit)
    standalone = SequenceCoverSettings(2, DEFAULTS.weights.vector(), ranges)
    for f in dataclasses.fields(SequenceCoverSettings):
        a, b = getattr(derived, f.name), getattr(standalone, f.name)
        assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, f.name
