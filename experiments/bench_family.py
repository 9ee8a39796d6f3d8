"""Benchmark: family plans with kit wbk-paper, end to end (grasps included).

1. The 35-part workpiece spectrum with each gripper: is the cover proven optimal, every
   Pareto point with it, in how long. With ``--compare``, the same through the sequence
   model, and whether it finds the same optimum.
2. Families of 25, 50, 100 and 200 parts (the spectrum plus seeded random variants) with the
   EGL 90: wall time per step, the optimiser's status and gap, and the process's peak memory.

Each run is repeated ``--repeat`` times and the fastest reported (with every run's seconds:
the machine is shared, so timings vary). Prints JSON. Targets on a 2-core machine: the
spectrum with either gripper, every stage and Pareto point proven, in <= 3 s of cover
(``timings.cover``: the optimiser and the collision checks it asks for) and <= 5 s end to
end; 200 parts proven in <= 30 s; peak memory <= 4 GB.

    python experiments/bench_family.py [--sizes 25,50,100,200] [--time-limit S] [--repeat N]
"""

import argparse
import json
import resource
import time

from machine import machine

from fingerplan.family import plan_family
from fingerplan.geometry.spectrum import random_family, spectrum
from fingerplan.model import Settings


def family_of(n: int, seed: int = 7) -> list:
    parts = list(spectrum().values())
    if n <= len(parts):
        return parts[:n]
    return parts + list(random_family(n - len(parts), seed).values())


def run(parts, gripper, time_limit, model="enumerate", repeat=1) -> dict:
    """Plan ``repeat`` times; return the fastest run's figures and every run's seconds."""
    runs = []
    for _ in range(repeat):
        start = time.perf_counter()
        plan = plan_family(
            parts, gripper, "wbk-paper", Settings(time_limit=time_limit), model=model
        )
        runs.append((time.perf_counter() - start, plan))
    took, plan = min(runs, key=lambda r: r[0])
    stages = plan.solver["stages"]
    statuses = [s["status"] for s in stages] + [p["status"] for p in plan.pareto]
    return {
        "parts": len(parts),
        "gripper": gripper,
        "seconds": round(took, 2),
        "runs": [round(t, 2) for t, _ in runs],
        "cover_seconds": round(plan.timings.get("cover", 0.0), 3),
        "timings": {k: round(v, 3) for k, v in plan.timings.items()},
        "status": plan.status,
        "proven": plan.status == "OPTIMAL" and all(s == "OPTIMAL" for s in statuses),
        "stages": {s["stage"]: s["status"] for s in stages},
        "main_stages_seconds": round(sum(s["seconds"] for s in stages), 2),
        "gripped": plan.gripped,
        "configurations": len(plan.configurations),
        "utility": plan.objective["utility"],
        "bound": plan.objective["bound"],
        "gap": plan.objective["gap"],
        "candidates": plan.solver["candidates"],
        "oracle_calls": plan.solver["oracle_calls"],
        "cuts": plan.solver["cuts"],
        "pareto": [
            (p["configurations"], p.get("gripped"), p.get("utility"), p["status"])
            for p in plan.pareto
        ],
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "model": plan.solver.get("model", "enumerate"),
        "sequence_model": plan.solver.get("sequence_model"),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="25,50,100,200")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--skip-spectrum", action="store_true")
    ap.add_argument("--repeat", type=int, default=1, help="runs per row; the fastest is kept")
    ap.add_argument(
        "--compare", action="store_true", help="also plan the spectrum through the sequence model"
    )
    args = ap.parse_args()
    rows = []
    if not args.skip_spectrum:
        for gripper in ("schunk-egl-90", "schunk-egi-80"):
            rows.append(
                run(list(spectrum().values()), gripper, args.time_limit, repeat=args.repeat)
            )
    compare = []
    if args.compare:
        for gripper in ("schunk-egl-90", "schunk-egi-80"):
            by_model = run(list(spectrum().values()), gripper, 4 * args.time_limit, "sequence")
            by_columns = next((r for r in rows if r["gripper"] == gripper), None)
            if by_columns:
                by_model["same_optimum_as_enumeration"] = all(
                    by_model[k] == by_columns[k] for k in ("gripped", "configurations", "utility")
                )
            compare.append(by_model)
    scaling = []
    for n in (int(x) for x in args.sizes.split(",") if x):
        limit = max(args.time_limit, 60.0 * n / 50)
        scaling.append(run(family_of(n), "schunk-egl-90", limit, repeat=args.repeat))
    print(
        json.dumps(
            {
                "benchmark": "family",
                "kit": "wbk-paper",
                "machine": machine(repeat=args.repeat),
                "spectrum": rows,
                "sequence_model_on_the_spectrum": compare,
                "scaling": scaling,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
