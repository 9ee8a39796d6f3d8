"""Benchmark: the per-part stage and a what-if sweep on 1 and 2 local workers.

The per-part stage (load, pose, grasps, quality, cheap configuration checks) of the 35-part
spectrum and of a 200-part family (the spectrum plus seeded random variants) runs on local
worker processes and on a 2-worker Dask LocalCluster; a what-if sweep of 8 kit variants of
wbk-paper on the spectrum runs with 1 and 2 worker processes (each variant's whole plan one
task) and once in this process, as does the same sweep with the one variant beyond
enumeration (a time-limited sequence-model plan, which bounds any sweep's wall time) made
enumerable. Prints JSON with wall times, speed-ups and the time per
part as the family grows, and the load average before and after each section (the machine
is shared). Targets on a 2-core machine: the 200-part stage and the sweep >= 1.7x faster
with 2 worker processes than with 1. Each is timed three times, interleaved, and the best
time of each executor is compared.

    python experiments/bench_scale.py [--only stage|sweep]
"""

import argparse
import json
import os
import statistics
import time

from bench_family import family_of
from machine import machine

from fingerplan.configurations import configurations
from fingerplan.executors import make_executor
from fingerplan.family import part_stage_for
from fingerplan.model import Settings, load_gripper, load_kit
from fingerplan.pipeline import as_task
from fingerplan.whatif import what_if

GRIPPER, KIT = load_gripper("schunk-egl-90"), load_kit("wbk-paper")
SETTINGS = Settings(time_limit=20)


def stage_seconds(parts, executor) -> float:
    chains = configurations(KIT, GRIPPER).valid
    fn = part_stage_for(GRIPPER, KIT, chains, SETTINGS)
    tasks = [as_task(p, i) for i, p in enumerate(parts)]
    with make_executor(executor) as ex:
        ex.map(fn, tasks[: 4 * ex.workers])  # start every worker and warm its imports
        start = time.perf_counter()
        out = ex.map(fn, tasks)
        took = time.perf_counter() - start
    assert all(o.ok for o in out), [o.error for o in out if not o.ok][:1]
    return took


VARIANTS = [
    "remove:C_3",
    "remove:C_1",
    "remove:B_3",
    "count:B_1=+1",
    "count:B_2=+1",
    "add:B_4=B_3,length=100",
    "length:B_3=80",
    ["remove:C_1", "remove:C_2"],
]


ENUMERABLE_VARIANTS = [
    *VARIANTS[:5],
    ["add:B_4=B_3,length=100", "remove:B_1"],
    *VARIANTS[6:],
]
"""The same sweep with every variant within enumeration, so every plan is proven optimal.

``add:B_4=B_3,length=100`` makes a kit of 10 modules per finger, beyond enumeration: it is
planned through the sequence model, which runs to its time limit, and a sweep can never be
faster than its longest time-limited variant. Here B_1 goes out as B_4 comes in.
"""

REPEATS = 3


def stage_rows() -> list:
    rows = {}
    for n in (35, 200):
        parts = family_of(n)
        executors = ["processes:1", "processes:2", "dask-local:2"] + (["local"] if n == 35 else [])
        # Interleaved repeats, best of each: a noisy neighbour on a shared machine slows
        # single runs by 20-40 %, and not the same runs for every executor.
        runs = {ex: [] for ex in executors}
        for _ in range(REPEATS):
            for ex in executors:
                runs[ex].append(stage_seconds(parts, ex))
        best = {ex: min(times) for ex, times in runs.items()}
        one, two, dask_two = best["processes:1"], best["processes:2"], best["dask-local:2"]
        rows[n] = {
            "parts": n,
            "repeats": REPEATS,
            "local_seconds": round(best["local"], 2) if "local" in best else None,
            "processes_1_seconds": round(one, 2),
            "processes_2_seconds": round(two, 2),
            "dask_local_2_seconds": round(dask_two, 2),
            "speedup_processes": round(one / two, 2),
            "speedup_dask": round(one / dask_two, 2),
            "speedup_processes_median_runs": round(
                statistics.median(runs["processes:1"]) / statistics.median(runs["processes:2"]), 2
            ),
            "seconds_per_part_1_worker": round(one / n, 4),
            "all_runs_seconds": {ex: [round(t, 2) for t in times] for ex, times in runs.items()},
        }
    return list(rows.values())


def _warm(_):
    """Import what a variant's plan needs and plan a tiny one (a worker's first task)."""
    from fingerplan.planner import Problem

    Problem.build(GRIPPER, "wbk-table2", SETTINGS)
    return True


def sweep_seconds(parts, executor, variants) -> tuple:
    # Workers are started and warmed first, as for the per-part stage: the sweep is timed,
    # not the start of the pool.
    with make_executor(executor) as ex:
        if not ex.backend.inline:
            ex.map(_warm, range(4 * ex.workers))
        start = time.perf_counter()
        result = what_if(parts, GRIPPER, KIT, variants, SETTINGS, executor=ex)
        took = time.perf_counter() - start
    data = result.to_dict()
    for entry in (data["base"], *data["variants"]):
        entry.pop("configurations_seconds", None)
    data.pop("seconds")
    return took, data


def sweep_rows(variants) -> dict:
    parts = family_of(35)
    executors = ["processes:1", "processes:2"]
    runs = {ex: [] for ex in executors}
    answers = {}
    for _ in range(REPEATS):
        for ex in executors:
            took, data = sweep_seconds(parts, ex, variants)
            runs[ex].append(took)
            answers.setdefault(ex, []).append(data)
    local, local_data = sweep_seconds(parts, "local", variants)
    best = {ex: min(times) for ex, times in runs.items()}
    one, two = best["processes:1"], best["processes:2"]
    entries = [local_data["base"], *local_data["variants"]]
    # Plans proven optimal do not depend on where or on how many threads they were solved.
    proven = [e["kit"] for e in entries if e["status"] == "OPTIMAL"]
    same = all(
        {e["kit"]: e for e in (d["base"], *d["variants"])}[k]
        == {e["kit"]: e for e in entries}[k]
        for runs_of in answers.values()
        for d in runs_of
        for k in proven
    )
    return {
        "variants": len(variants),
        "parts": len(parts),
        "repeats": REPEATS,
        "processes_1_seconds": round(one, 2),
        "processes_2_seconds": round(two, 2),
        "local_seconds_once": round(local, 2),
        "speedup_processes": round(one / two, 2),
        "speedup_processes_median_runs": round(
            statistics.median(runs["processes:1"]) / statistics.median(runs["processes:2"]), 2
        ),
        "all_runs_seconds": {ex: [round(t, 2) for t in times] for ex, times in runs.items()},
        "statuses": {e["kit"]: e["status"] for e in entries},
        "proven_variants_identical_to_local": same,
        "ranking": local_data["ranking"],
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", choices=["stage", "sweep"], default=None)
    args = ap.parse_args()
    out = {"benchmark": "scale", "machine": machine()}
    if args.only in (None, "stage"):
        before = [round(x, 2) for x in os.getloadavg()]
        out["per_part_stage"] = stage_rows()
        out["per_part_stage_load_average_before"] = before
    if args.only in (None, "sweep"):
        before = [round(x, 2) for x in os.getloadavg()]
        out["what_if_8_variants"] = sweep_rows(VARIANTS)
        out["what_if_load_average_before"] = before
        before = [round(x, 2) for x in os.getloadavg()]
        out["what_if_8_enumerable_variants"] = sweep_rows(ENUMERABLE_VARIANTS)
        out["what_if_enumerable_load_average_before"] = before
    out["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
