"""The obstacle a pad must keep off: staged placement, cached projection, the cache budget."""

import numpy as np

from fingerplan.geometry.grasps import (
    CLEAR_STAGES,
    _ByteCache,
    _clear_windows,
    _Context,
    _Obstacle,
    _window_sums,
)
from fingerplan.geometry.mesh import load_part
from fingerplan.geometry.pose import stable_pose


def _triangles(rng, count, size, lo=(0.0, 0.0), hi=(30.0, 20.0)):
    corners = rng.uniform(lo, hi, size=(count, 1, 2))
    return corners + rng.normal(scale=size, size=(count, 3, 2))


def test_staged_windows_equal_the_whole_raster():
    rng = np.random.default_rng(7)
    origin, cell, shape, window = np.array([-2.0, -3.0]), 0.5, (64, 46), (12, 10)
    covered = _window_sums(np.ones(shape, np.int64), window)
    clear_seen = blocked_seen = 0
    for trial in range(40):
        # a few large triangles and many small ones: fewer and more than the first stages
        count = int(rng.integers(1, 3 * CLEAR_STAGES[-1]))
        uz = np.concatenate(
            [_triangles(rng, 3, 8.0), _triangles(rng, count, rng.uniform(0.2, 2.0))]
        )
        obstacle = _Obstacle(uz)
        ok = covered > 0
        if trial % 3 == 0:
            ok &= rng.random(ok.shape) < 0.3
        margin = 0.75 * cell + (0.3 if trial % 2 else 0.0)
        whole = obstacle.raster(origin, cell, shape, margin).astype(np.int64)
        expected = ok & (_window_sums(whole, window) == 0)
        found = _clear_windows(obstacle, origin, cell, shape, margin, window, ok)
        np.testing.assert_array_equal(found, expected)
        clear_seen += expected.any()
        blocked_seen += not expected.any()
    assert clear_seen and blocked_seen  # both outcomes were exercised


def test_cached_obstacle_equals_a_fresh_one(data_dir):
    part = load_part(data_dir / "real" / "o2ac_bearing_housing.stl")
    pose = stable_pose(part)
    ctx = _Context(part, pose, np.array([24.0, 24.0]), (0.0, 90.0), 10.0, None)
    axis = np.array([0.6, 0.8, 0.0])
    rng = np.random.default_rng(3)
    n = len(ctx.faces)
    for _ in range(3):  # overlapping face sets: the later ones partly from the cache
        faces = rng.random(n) < 0.4
        cached = ctx._obstacle(axis, faces)
        uz = ctx.uz(ctx.triangles[faces], axis)
        fresh = _Obstacle(uz[_Obstacle.large(uz, ctx.tol)])
        for name in _Obstacle.FIELDS:
            np.testing.assert_array_equal(getattr(cached, name), getattr(fresh, name))
    # faces seen edge-on (the horizontal ones) only: no obstacle
    flat = ~_Obstacle.large(ctx.uz(ctx.triangles, axis), ctx.tol)
    assert flat.any() and ctx._obstacle(axis, flat) is None


def test_byte_cache_drops_the_oldest_beyond_its_budget():
    cache = _ByteCache(100)
    cache.put("a", 1, 40)
    cache.put("b", 2, 40)
    cache.put("c", 3, 40)  # a goes
    assert cache.get("a") is None and cache.get("b") == 2 and cache.get("c") == 3
    cache.put("d", 4, 500)  # alone over the budget: it stays, the rest go
    assert cache.get("d") == 4 and cache.get("b") is None and cache.get("c") is None
