import os

import pytest

from fingerplan.executors import _chunks, make_executor, parse_executor
from fingerplan.model import InputError

DASK = pytest.param("dask-local:2", marks=pytest.mark.slow)
"""Dask starts a cluster per test: 5 to 15 s each."""


def square_or_fail(x):
    if x == 3:
        raise ValueError("three is bad")
    return x * x


def die_once(path):
    # The first attempt kills its worker process outright; the retry succeeds.
    if not os.path.exists(path):
        open(path, "w").close()
        os._exit(13)
    return "survived"


@pytest.mark.parametrize("spec", ["local", "processes:2", DASK])
def test_failures_are_reported_not_fatal(spec):
    with make_executor(spec) as ex:
        out = ex.map(square_or_fail, range(6))
    assert [o.ok for o in out] == [True, True, True, False, True, True]
    assert [o.value for o in out if o.ok] == [0, 1, 4, 16, 25]
    assert "three is bad" in out[3].error and out[3].attempts == 2


@pytest.mark.parametrize("spec", ["processes:2", DASK])
def test_lost_worker_is_retried(spec, tmp_path):
    with make_executor(spec) as ex:
        out = ex.map(die_once, [str(tmp_path / "marker")])
    assert out[0].ok and out[0].value == "survived" and out[0].attempts == 2


def blas_threads(_):
    from threadpoolctl import threadpool_info

    return {pool["internal_api"]: pool["num_threads"] for pool in threadpool_info()}


@pytest.mark.parametrize("spec", ["processes:2", DASK])
def test_workers_run_blas_on_one_thread(spec):
    import numpy  # noqa: F401 - loads OpenBLAS here and so in forked workers

    with make_executor(spec) as ex:
        out = ex.map(blas_threads, range(4))
    pools = [o.value for o in out]
    assert all(o.ok for o in out) and all(pools)
    assert all(threads == 1 for pool in pools for threads in pool.values()), pools


@pytest.mark.parametrize("count, workers", [(1, 1), (7, 2), (35, 2), (200, 2), (1000, 8)])
def test_chunks_cover_every_item_once_and_shrink(count, workers):
    chunks = _chunks(count, workers)
    assert [i for chunk in chunks for i in chunk] == list(range(count))
    sizes = [len(chunk) for chunk in chunks]
    assert max(sizes) <= 8 and sizes[-1] == 1
    assert sizes == sorted(sizes, reverse=True)


def test_parse_executor():
    assert parse_executor("local") == ("local", None)
    assert parse_executor("processes:3") == ("processes", 3)
    assert parse_executor("dask://10.0.0.1:8786") == ("dask", "tcp://10.0.0.1:8786")
    for bad in ("threads", "processes:0", "dask://nohost", "dask-local:x"):
        with pytest.raises(InputError):
            parse_executor(bad)
