import numpy as np
import pytest
import trimesh

from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.physics.decompose import (
    DecompositionError,
    DecompositionSettings,
    clip_hulls,
    decompose,
)


def test_convex_part_is_its_own_hull(tmp_path):
    box = trimesh.creation.box([30.0, 20.0, 10.0])
    result = decompose(box, cache=tmp_path)
    assert result.method == "convex"
    assert len(result.hulls) == 1
    assert abs(result.volume_error) < 1e-9
    assert not result.cached


@pytest.mark.slow
def test_concave_part_gives_pieces_with_a_small_volume_error(tmp_path):
    hollow = spectrum_part("hollow", 3)
    assert hollow.convex_hull.volume > 1.5 * hollow.volume  # truly non-convex
    result = decompose(hollow, cache=tmp_path)
    assert result.method == "coacd"
    assert len(result.hulls) > 1
    # The union of the pieces (measured with manifold3d) is the part within 5 %.
    assert abs(result.volume_error) < 0.05
    # The pieces fill the part: points inside it are inside some piece.
    inside = trimesh.sample.volume_mesh(hollow, 400, seed=0)
    covered = np.zeros(len(inside), bool)
    for hull in result.hulls:
        covered |= trimesh.convex.convex_hull(hull).contains(inside)
    assert covered.mean() > 0.97


@pytest.mark.slow
def test_the_cache_returns_the_same_pieces(tmp_path):
    hollow = spectrum_part("hollow", 2)
    first = decompose(hollow, content_hash="abc", cache=tmp_path)
    again = decompose(hollow, content_hash="abc", cache=tmp_path)
    assert again.cached and not first.cached
    assert len(again.hulls) == len(first.hulls)
    for a, b in zip(first.hulls, again.hulls, strict=True):
        np.testing.assert_array_equal(a, b)
    # Other settings are another entry.
    other = decompose(hollow, DecompositionSettings(threshold=0.1), content_hash="abc",
                      cache=tmp_path)  # fmt: skip
    assert not other.cached


def test_unusable_pieces_are_a_decomposition_error(tmp_path):
    # Three vertices per piece hold no volume: refused, with the part named.
    settings = DecompositionSettings(max_hull_vertices=3)
    with pytest.raises(DecompositionError, match="part X"):
        decompose(trimesh.creation.box([10.0, 10.0, 10.0]), settings, cache=False, where="part X")


def test_settings_are_checked():
    with pytest.raises(ValueError, match="threshold"):
        DecompositionSettings(threshold=0.0)
    with pytest.raises(ValueError, match="max_hulls"):
        DecompositionSettings(max_hulls=0)


def test_pieces_bulging_past_a_contact_plane_are_cut_back():
    # A unit cube's piece with one corner 0.05 mm proud of the face x = 10.
    points = trimesh.creation.box([10.0, 10.0, 10.0]).vertices + 5.0
    points[np.argmax(points @ [1, 1, 1])] += [0.05, 0, 0]
    part = trimesh.creation.box([10.0, 10.0, 10.0]).vertices + 5.0
    plane = np.array([[[10.0, 5.0, 5.0], [-1.0, 0.0, 0.0]]])  # normal into the part
    (clipped,) = clip_hulls([points], plane, part)
    assert clipped[:, 0].max() == pytest.approx(10.0)
    # Not cut where the part itself reaches past the plane.
    longer = part.copy()
    longer[longer[:, 0] > 9, 0] = 10.03  # within the piece, past the plane
    (kept,) = clip_hulls([points], plane, longer)
    assert kept[:, 0].max() == pytest.approx(10.05)
