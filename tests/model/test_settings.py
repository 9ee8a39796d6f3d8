"""Settings of the fingertip inserts: validated, and left out of plans that have none."""

from __future__ import annotations

import pytest

from fingerplan.model import InputError, Settings


def test_insert_settings_are_validated():
    assert Settings().inserts == "never"
    assert Settings(inserts="where-needed", insert_margin=0.3).insert_margin == 0.3
    with pytest.raises(InputError, match="inserts must be one of never, where-needed, always"):
        Settings(inserts="sometimes")
    for bad in (0, -0.1, 1.5, True, "half"):
        with pytest.raises(InputError, match="insert_margin"):
            Settings(insert_margin=bad)


def test_plans_without_inserts_keep_their_settings_as_before():
    plain = Settings().to_dict()
    assert "inserts" not in plain and "insert_margin" not in plain
    asked = Settings(inserts="always").to_dict()
    assert asked["inserts"] == "always" and asked["insert_margin"] == 0.5
    # Read back from a plan: the same settings.
    assert Settings(**asked).to_dict() == asked
