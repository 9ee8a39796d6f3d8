"""Benchmark: a part from its file to ranked grasps (load, pose, grasps, epsilon, holding, rank).

Runs over the workpiece spectrum, the real meshes in tests/data/meshes and larger meshes made
by subdividing some of them (about 14k to 62k faces), the real CAD parts in tests/data/real
and generated gears, cones, mugs, scans and assemblies (a scanned mug of about 44k faces
among them). Prints JSON: per part its faces, the whole grasp stage's wall time and process
CPU time (each the best over the repeats) and its steps, the grasps found and holding, and
whether the depth-map contact search ran; over every grasp the median and 90th percentile
milliseconds of the epsilon bracket and of the holding check (after the conic program's
first compilation); and the machine's load average before and after.
Targets on a 2-core machine: <= 1 s per part at 20k faces, <= 3 s at 50k; epsilon <= 10 ms
and holding <= 5 ms median per grasp. ``contact`` is the depth-map search's mode: "auto"
(as plans run it: when the fast path finds no grasp that holds) or "always" (on every part).

    python experiments/bench_grasps.py [repeats] [auto|always]
"""

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from bench_candidates import MESHES, REAL, large_meshes
from machine import machine

from fingerplan.configurations import configurations
from fingerplan.geometry import shapes
from fingerplan.geometry.spectrum import write_spectrum
from fingerplan.model import Settings, load_gripper, load_kit
from fingerplan.pipeline import as_task, grasp_stage, width_range
from fingerplan.solvers.epsilon import epsilon_bracket
from fingerplan.solvers.holding import holding_check

GRIPPER, KIT = load_gripper("schunk-egl-90"), load_kit("wbk-paper")
WIDTHS = width_range(configurations(KIT, GRIPPER).valid, GRIPPER)


CAD = Path(__file__).resolve().parents[1] / "tests" / "data" / "real"


def generated(directory):
    """Write the generated parts as OBJ files (full precision); yield ``(name, path)``."""
    parts = dict(shapes.generated_parts(seed=0))
    mug = shapes.mug()
    vertices, faces = trimesh.remesh.subdivide_to_size(mug.vertices, mug.faces, 6.0)
    parts["scanned-mug-44k"] = shapes._jitter(trimesh.Trimesh(vertices, faces), 0.05, 0)
    for name, mesh in parts.items():
        path = directory / f"{name}.obj"
        mesh.export(path, digits=15)
        yield name, path


def bench(name, path, units, repeats, per_grasp, contact="auto"):
    settings = Settings(units=units)
    best, best_cpu, result = None, None, None
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        result = grasp_stage(
            as_task(path), GRIPPER, KIT.tip.pad_size, WIDTHS, settings, contact=contact
        )
        took, used = time.perf_counter() - start, time.process_time() - cpu
        best = took if best is None else min(best, took)
        best_cpu = used if best_cpu is None else min(best_cpu, used)
    if result.status == "ok":
        com = result.center_of_mass_rest
        for ranked in result.grasps:
            c = ranked.grasp.contacts(settings.mu)
            t0 = time.perf_counter()
            epsilon_bracket(c.points, c.normals, c.mu, com, result.torque_scale, c.torsional_mu)
            t1 = time.perf_counter()
            holding_check(len(c), c.soft).check(
                c.points, c.normals, c.mu, com, result.mass, GRIPPER.force_max, c.torsional_mu
            )
            t2 = time.perf_counter()
            per_grasp["epsilon"].append((t1 - t0) * 1000)
            per_grasp["holding"].append((t2 - t1) * 1000)
    faces = len(result.faces) if result.faces is not None else 0
    return {
        "part": name,
        "faces": faces,
        "seconds": round(best, 4),
        "cpu_seconds": round(best_cpu, 4),
        "steps_seconds": {k: round(v, 4) for k, v in result.seconds.items()},
        "status": result.status,
        "grasps_found": result.counts.get("found", 0),
        "grasps_hold": result.counts.get("hold", 0),
        "ranked": len(result.grasps),
        "depth_grasps": sum(r.grasp.method == "depth" for r in result.grasps),
        "reason": result.reason,
    }


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    contact = sys.argv[2] if len(sys.argv) > 2 else "auto"
    per_grasp = {"epsilon": [], "holding": []}
    rows = []
    before = machine()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "generated").mkdir()
        for path in write_spectrum(tmp / "spectrum"):
            rows.append(bench(path.stem, path, "mm", repeats, per_grasp, contact))
        for file, units in REAL.items():
            rows.append(bench(file, MESHES / file, units, repeats, per_grasp, contact))
        for name, path, units in large_meshes(tmp):
            rows.append(bench(name, path, units, repeats, per_grasp, contact))
        for path in sorted(CAD.glob("*.*")):
            if path.suffix in (".stl", ".obj"):
                rows.append(bench(path.stem, path, "mm", repeats, per_grasp, contact))
        for name, path in generated(tmp / "generated"):
            rows.append(bench(name, path, "mm", repeats, per_grasp, contact))

    def stats(values):
        return {
            "median_ms": round(statistics.median(values), 3),
            "p90_ms": round(float(np.percentile(values, 90)), 3),
            "n": len(values),
        }

    at_20k = [r["seconds"] for r in rows if r["faces"] <= 20_500]
    at_50k = [r["seconds"] for r in rows if 20_500 < r["faces"] <= 65_000]
    cpu_20k = [r["cpu_seconds"] for r in rows if r["faces"] <= 20_500]
    cpu_50k = [r["cpu_seconds"] for r in rows if 20_500 < r["faces"] <= 65_000]
    print(
        json.dumps(
            {
                "benchmark": "grasps",
                "machine": before,
                "repeats": repeats,
                "contact": contact,
                "results": rows,
                "per_grasp": {k: stats(v) for k, v in per_grasp.items()},
                "max_seconds_up_to_20k_faces": max(at_20k),
                "max_seconds_20k_to_62k_faces": max(at_50k) if at_50k else None,
                "max_cpu_seconds_up_to_20k_faces": max(cpu_20k),
                "max_cpu_seconds_20k_to_62k_faces": max(cpu_50k) if cpu_50k else None,
                "machine_after": machine(),
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
