"""Benchmark: kit design on the paper's 35-part spectrum (EGL 90, starting kit wbk-paper).

The design space: the straight modules at the standard lengths 15, 25, 40, 63 and 100 mm,
the angled modules C_1..C_4 (C_3 and C_4 one count), each 0..4 per finger; base and
fingertip of wbk-paper. Prints JSON: when the optimum was proven (seconds from the start,
the starting kit's plan included), the whole run (fronts and the designed kit's own plan
included), the designed kit against wbk-paper (parts, configurations, utility, cost), the
fronts, the solver's figures and the machine's load before and after (the machine is
shared). Target: proven optimal within 5 minutes.

    python experiments/bench_kit_design.py [--lengths 15,25,40,63,100] [--max-count 4]
"""

import argparse
import json
import os
import time

from machine import machine

from fingerplan.design_space import Bounds
from fingerplan.geometry.spectrum import spectrum
from fingerplan.kitdesign import design_kit
from fingerplan.model import Settings


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--lengths", default="15,25,40,63,100")
    ap.add_argument("--max-count", default="4")
    ap.add_argument("--time-limit", type=float, default=300.0)
    ap.add_argument("--executor", default="local")
    args = ap.parse_args()
    before = [round(x, 2) for x in os.getloadavg()]
    start = time.perf_counter()
    design = design_kit(
        list(spectrum().values()),
        "schunk-egl-90",
        "wbk-paper",
        Bounds(max_count=args.max_count, lengths=args.lengths),
        Settings(time_limit=args.time_limit),
        executor=args.executor,
    )
    took = time.perf_counter() - start
    data = design.to_dict()
    seconds = data["seconds"]
    print(
        json.dumps(
            {
                "benchmark": "kit_design",
                "machine": machine(load_average_before=before),
                "family": "spectrum (35 parts)",
                "gripper": "schunk-egl-90",
                "starting_kit": "wbk-paper",
                "space": {
                    "lengths": data["space"]["lengths"],
                    "max_count": args.max_count,
                    "designs": data["space"]["designs"],
                },
                "status": data["status"],
                "seconds_to_proven_optimum": round(seconds["to_optimum"], 2),
                "seconds_total": round(took, 2),
                "seconds": seconds,
                "designed": data["design"],
                "wbk_paper": data["starting_kit"],
                "comparison": data["comparison"],
                "bounds": data["bounds"],
                "fronts": data["fronts"],
                "stages": data["stages"],
                "solver": data["solver"],
                "notes": data["notes"],
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
