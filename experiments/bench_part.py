"""Benchmark: one part from its file to its ranked configurations (kit wbk-paper).

For the workpiece spectrum, the real meshes in tests/data/meshes and meshes of up to 20k
faces, times ``plan_part``: grasps, the 253,534 sequences' object-independent checks, and the
object-dependent checks with FCL of every (grasp, configuration) candidate. Prints JSON per
part (faces, seconds per step, permitted and gripping configurations) and the maximum. Target
on a 2-core machine: <= 2 s per part up to 20k faces (the paper: 21-39 s per part with a
5,189-configuration kit).

    python experiments/bench_part.py [gripper]
"""

import json
import sys
import tempfile
import time
from pathlib import Path

from bench_candidates import MESHES, REAL, large_meshes
from machine import machine

from fingerplan.configurations import configurations
from fingerplan.geometry.spectrum import write_spectrum
from fingerplan.model import Settings
from fingerplan.single import plan_part


def bench(name, path, units, gripper):
    start = time.perf_counter()
    result = plan_part(path, gripper, "wbk-paper", Settings(units=units))
    took = time.perf_counter() - start
    t = result.table()
    faces = len(result.part.faces) if result.part.faces is not None else 0
    return {
        "part": name,
        "faces": faces,
        "seconds": round(took, 4),
        "grasps_seconds": t["grasp_point_determination_seconds"],
        "configurations_seconds": t["configurations_seconds"],
        "checks_seconds": t["checks_seconds"],
        "permitted": t["permitted_configurations"],
        "gripping": t["gripping_configurations"],
        "best": result.best.configuration.label if result.best else None,
    }


def main():
    gripper = sys.argv[1] if len(sys.argv) > 1 else "schunk-egl-90"
    configurations("wbk-paper", gripper)  # warm up imports
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for path in write_spectrum(tmp / "spectrum"):
            rows.append(bench(path.stem, path, "mm", gripper))
        for file, units in REAL.items():
            rows.append(bench(file, MESHES / file, units, gripper))
        for name, path, units in large_meshes(tmp):
            rows.append(bench(name, path, units, gripper))
    small = [r for r in rows if r["faces"] <= 20_500]
    print(
        json.dumps(
            {
                "benchmark": "part",
                "gripper": gripper,
                "kit": "wbk-paper",
                "machine": machine(),
                "results": rows,
                "max_seconds_up_to_20k_faces": max(r["seconds"] for r in small),
                "slowest_up_to_20k_faces": max(small, key=lambda r: r["seconds"])["part"],
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
