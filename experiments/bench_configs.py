"""Benchmark: enumerate every module sequence, compute kinematics and check, per kit.

Prints JSON: per kit and gripper the number of sequences and valid ones, the best and
median wall time over repeats of the whole step and of its three stages, and the peak
memory the step allocates (tracemalloc, which numpy reports to) and the process's peak RSS.
"""

import json
import resource
import statistics
import sys
import time
import tracemalloc

from machine import machine

from fingerplan.geometry.checks import check_chains
from fingerplan.geometry.kinematics import forward_kinematics, module_tables
from fingerplan.model import enumerate_sequences, load_gripper, load_kit


def run_once(kit, gripper):
    t0 = time.perf_counter()
    seqs = enumerate_sequences(kit)
    t1 = time.perf_counter()
    chains = forward_kinematics(seqs, module_tables(kit))
    t2 = time.perf_counter()
    result = check_chains(chains, gripper)
    t3 = time.perf_counter()
    return len(seqs), int(result.valid.sum()), (t1 - t0, t2 - t1, t3 - t2, t3 - t0)


def bench(kit_name, gripper_name, repeats):
    kit, gripper = load_kit(kit_name), load_gripper(gripper_name)
    run_once(kit, gripper)  # warm up imports and caches
    times = []
    for _ in range(repeats):
        n, valid, t = run_once(kit, gripper)
        times.append(t)
    tracemalloc.start()
    run_once(kit, gripper)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    total = [t[3] for t in times]
    return {
        "kit": kit_name,
        "gripper": gripper_name,
        "sequences": n,
        "valid": valid,
        "seconds_best": round(min(total), 4),
        "seconds_median": round(statistics.median(total), 4),
        "stages_best_seconds": {
            "enumerate": round(min(t[0] for t in times), 4),
            "kinematics": round(min(t[1] for t in times), 4),
            "checks": round(min(t[2] for t in times), 4),
        },
        "peak_traced_mb": round(peak / 2**20, 1),
    }


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    rows = [
        bench(k, g, repeats)
        for k in ("wbk-paper", "wbk-table2")
        for g in ("schunk-egl-90", "schunk-egi-80")
    ]
    print(
        json.dumps(
            {
                "benchmark": "configs",
                "machine": machine(),
                "repeats": repeats,
                "results": rows,
                "process_peak_rss_mb": round(
                    resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1
                ),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
