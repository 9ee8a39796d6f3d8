import json

import pytest

from fingerplan.executors import make_executor
from fingerplan.family import plan_family
from fingerplan.pipeline import part_stage

from .test_family import _diff


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_plan(small_family, quick, small_plan):
    on_dask = plan_family(
        small_family, "schunk-egl-90", "wbk-paper", quick, executor="dask-local:2"
    )
    a = json.loads(small_plan.to_json(timings=False))
    b = json.loads(on_dask.to_json(timings=False))
    assert _diff(a, b) == []


def test_process_pool_gives_the_same_plan(small_family, quick, small_plan):
    on_processes = plan_family(
        small_family, "schunk-egl-90", "wbk-paper", quick, executor="processes:2"
    )
    assert (
        _diff(
            json.loads(small_plan.to_json(timings=False)),
            json.loads(on_processes.to_json(timings=False)),
        )
        == []
    )


def boom(task):
    raise RuntimeError(f"cannot handle {task}")


@pytest.mark.slow
def test_a_task_that_raises_is_reported_not_fatal():
    with make_executor("dask-local:2") as ex:
        out = ex.map(boom, ["a", "b"])
    assert [o.ok for o in out] == [False, False]
    assert all("cannot handle" in o.error and o.attempts == 2 for o in out)


def test_worker_failure_fails_only_that_part(small_family, quick, monkeypatch):
    import fingerplan.pipeline as pipeline

    calls = {"n": 0}
    real = part_stage

    def flaky(task, **kwargs):
        if task.name == small_family[1].stem:
            raise MemoryError("worker ran out of memory")
        calls["n"] += 1
        return real(task, **kwargs)

    monkeypatch.setattr(pipeline, "part_stage", flaky)
    plan = plan_family(small_family[:3], "schunk-egl-90", "wbk-paper", quick)
    status = {p.name: (p.status, p.reason) for p in plan.parts}
    assert status[small_family[1].stem][0] == "failed"
    assert "memory" in status[small_family[1].stem][1]
    assert status[small_family[0].stem][0] == status[small_family[2].stem][0] == "gripped"
