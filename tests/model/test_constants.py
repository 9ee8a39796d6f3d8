"""The one tolerance record: every field documented, no float slack left inline."""

import ast
import dataclasses
from pathlib import Path

import pytest

from fingerplan.model.constants import GRAVITY, TOLERANCES, Tolerances

ROOT = Path(__file__).resolve().parents[2]


def test_every_tolerance_is_documented():
    doc = Tolerances.__doc__
    for field in dataclasses.fields(Tolerances):
        assert f"    {field.name} : float\n" in doc, field.name
        assert isinstance(getattr(TOLERANCES, field.name), float)


def _slacks(tree):
    """Yield (line, value) of small float literals where a slack goes: in a comparison, as a
    default argument, or as a tolerance keyword."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            places = [node.left, *node.comparators]
        elif isinstance(node, (ast.FunctionDef, ast.Lambda)):
            places = node.args.defaults + [d for d in node.args.kw_defaults if d is not None]
        elif isinstance(node, ast.keyword) and node.arg in ("atol", "rtol", "tol", "eps"):
            places = [node.value]
        else:
            continue
        for place in places:
            for leaf in ast.walk(place):
                if isinstance(leaf, ast.Constant) and isinstance(leaf.value, float):
                    if 0 < abs(leaf.value) <= 1e-6:
                        yield leaf.lineno, leaf.value


@pytest.mark.parametrize("package", ["geometry"])
def test_no_float_slack_is_inline(package):
    found = [
        f"{path.relative_to(ROOT)}:{line}: {value!r}"
        for path in sorted((ROOT / package).rglob("*.py"))
        for line, value in _slacks(ast.parse(path.read_text()))
    ]
    assert found == []


def test_gravity_in_mm_is_the_one_constant():
    from fingerplan.physics.settings import G_MM

    assert G_MM == GRAVITY * 1000.0 == 9810.0
