"""Fuzzing the catalog loader: every TOML file ends in a record or a CatalogError.

Every key of every built-in kit and gripper file (and every element of their lists) is
given values of the wrong type and of huge or non-finite size, or is deleted; the files
are also replaced by random text and bytes.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import sys
from pathlib import Path

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from fingerplan.model import CatalogError, Gripper, Kit, load_gripper, load_kit
from fingerplan.model.catalog import catalog_dir

from .harness import fuzz_settings, outcome

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FILES = sorted(catalog_dir().glob("*.toml"))
DOCS = {path.stem: tomllib.loads(path.read_text()) for path in FILES}


def _paths(value, prefix=()):
    """Every key path (and list index) in a parsed TOML document."""
    out = []
    if isinstance(value, dict):
        for key, item in value.items():
            out.append((*prefix, key))
            out.extend(_paths(item, (*prefix, key)))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out.append((*prefix, i))
            out.extend(_paths(item, (*prefix, i)))
    return out


KEY_PATHS = sorted(((name, path) for name, doc in DOCS.items() for path in _paths(doc)), key=repr)

# -- a small TOML writer for the test documents -----------------------------------------------


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (dt.datetime, dt.date, dt.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _key(k) -> str:
    return json.dumps(str(k), ensure_ascii=False)


def dumps(doc: dict, prefix=()) -> str:
    """Write a document with tables as ``[a.b]`` headers and everything else inline."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append("")
            lines.append("[" + ".".join(_key(p) for p in (*prefix, k)) + "]")
            lines.append(dumps(v, (*prefix, k)))
    return "\n".join(lines)


def test_writer_round_trips_the_catalog():
    for doc in DOCS.values():
        assert tomllib.loads(dumps(doc)) == doc


# -- values ---------------------------------------------------------------------------------

HUGE = st.sampled_from(
    [
        1e308,
        -1e308,
        math.inf,
        -math.inf,
        math.nan,
        5e-324,
        0,
        -1,
        0.0,
        -0.0,
        2**63 - 1,
        -(2**63),
        10**30,
        1e16,
        65,
        1_000_000,
    ]
)
SCALARS = st.one_of(
    HUGE,
    st.booleans(),
    st.integers(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.datetimes(min_value=dt.datetime(1, 1, 1)),
    st.dates(),
    st.times(),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=8),
        st.dictionaries(st.text(min_size=1, max_size=8), inner, max_size=4),
    ),
    max_leaves=12,
)
DELETE = object()


def _set(doc, path, value):
    target = doc
    for key in path[:-1]:
        target = target[key]
    if value is DELETE:
        del target[path[-1]]
    else:
        target[path[-1]] = value


def _deep(value):
    if isinstance(value, dict):
        return {k: _deep(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep(v) for v in value]
    return value


def _load(path: Path, name: str):
    loader = load_kit if "modules" in DOCS[name] else load_gripper
    result = loader(path)
    assert isinstance(result, (Kit, Gripper))
    return result


def _check(kind, text: str | bytes, name: str, tmp: Path):
    path = tmp / f"{name}.toml"
    if isinstance(text, str):
        text = text.encode("utf-8", "surrogatepass")
    path.write_bytes(text)
    result = outcome(kind, _load, path, name)
    if isinstance(result, CatalogError):
        assert result.where and str(path) in result.where, result.where
    return result


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    return tmp_path_factory.mktemp("catalog-fuzz")


WRONG = [DELETE, "text", True, [], {}, math.nan, 1e308, -1, [[1, 2], [3]], dt.datetime(2024, 1, 1)]
"""Each key in turn gets each of these: deleted, a string, a bool, an empty list and table,
NaN, a huge float, a negative int, a ragged nested list, a datetime."""


# Every 8th key path in the fast loop, all of them with the slow tests.
@pytest.mark.parametrize(
    "name, path",
    [
        p if k % 8 == 0 else pytest.param(*p, marks=pytest.mark.slow)
        for k, p in enumerate(KEY_PATHS)
    ],
    ids=lambda x: ".".join(map(str, x)),
)
def test_every_key_with_each_wrong_value(name, path, tmp):
    for value in WRONG:
        doc = _deep(DOCS[name])
        _set(doc, path, value)
        _check("catalog: every key", dumps(doc), name, tmp)


@pytest.mark.slow
@fuzz_settings(400)
@given(
    edits=st.lists(
        st.tuples(st.sampled_from(KEY_PATHS), st.one_of(VALUES, st.just(DELETE))),
        min_size=1,
        max_size=3,
    )
)
@example(edits=[(("schunk-egl-90", ("projection", "curve", 0, 0)), math.nan)])
@example(edits=[(("wbk-paper", ("modules", "C_1", "output_rotation", 0, 1)), 1e308)])
@example(edits=[(("wbk-paper", ("modules", "C_1", "output_rotation", 0, 1)), math.nan)])
@example(edits=[(("wbk-paper", ("modules", "C_1", "output_rotation", 0, 1)), 90.0000001)])
@example(edits=[(("wbk-paper", ("modules", "B_1", "count")), 2**63 - 1)])
def test_random_edits(edits, tmp):
    name = edits[0][0][0]
    doc = _deep(DOCS[name])
    for (file, path), value in edits:
        if file != name:
            continue
        try:
            _set(doc, path, value)
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit removed or replaced the parent
    _check("catalog: random edits", dumps(doc), name, tmp)


@pytest.mark.slow
@fuzz_settings(150)
@given(text=st.text(max_size=600), name=st.sampled_from(sorted(DOCS)))
def test_random_text(text, name, tmp):
    _check("catalog: random text", text, name, tmp)


@fuzz_settings(100)
@given(data=st.binary(max_size=600), name=st.sampled_from(sorted(DOCS)))
@example(data=b"\xff\xfe", name="wbk-paper")
def test_random_bytes(data, name, tmp):
    _check("catalog: random bytes", data, name, tmp)


@pytest.mark.slow
@fuzz_settings(150)
@given(
    name=st.sampled_from(sorted(DOCS)),
    cut=st.integers(0, 4000),
    junk=st.text(max_size=20),
)
def test_truncated_and_spliced_files(name, cut, junk, tmp):
    text = (catalog_dir() / f"{name}.toml").read_text()
    cut = cut % (len(text) + 1)
    _check("catalog: truncated", text[:cut] + junk + text[cut:][: len(junk)], name, tmp)
