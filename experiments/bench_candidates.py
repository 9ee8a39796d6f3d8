"""Benchmark: load, stable pose and grasp candidates per part.

Runs over the workpiece spectrum (35 parts), the real meshes in tests/data/meshes (in their
right units) and large meshes made by subdividing some of them (about 14k to 56k faces), each
written to and loaded from an STL file. Prints JSON: per part its faces, the best wall time
over repeats of each stage (load, surfaces, pose, grasps) and of all four, and the number of
grasps. The whole grasp pipeline (these stages plus epsilon and ranking) should stay within
1 s per part at 20k faces and 3 s at 50k on a 2-core machine.

    python experiments/bench_candidates.py [repeats]
"""

import json
import sys
import tempfile
import time
from pathlib import Path

import trimesh
from machine import machine

from fingerplan.geometry.grasps import find_grasps
from fingerplan.geometry.mesh import load_part
from fingerplan.geometry.pose import stable_pose
from fingerplan.geometry.spectrum import write_spectrum
from fingerplan.geometry.surfaces import surface_regions

MESHES = Path(__file__).resolve().parents[1] / "tests" / "data" / "meshes"
REAL = {
    "angle_block.STL": "in",
    "featuretype.STL": "in",
    "idler_riser.STL": "in",
    "octagonal_pocket.stl": "m",
    "plate_holes.STL": "mm",
    "round.stl": "mm",
    "busted.STL": "mm",
}
LARGE = {  # name: (source, units, subdivisions)
    "featuretype-x4": ("featuretype.STL", "in", 1),
    "sphere-20k": (None, "mm", 5),
    "idler_riser-x16": ("idler_riser.STL", "in", 2),
    "busted-x16": ("busted.STL", "mm", 2),
    "featuretype-x16": ("featuretype.STL", "in", 2),
}


def run_once(path, units):
    t0 = time.perf_counter()
    part = load_part(path, units=units)
    t1 = time.perf_counter()
    surfaces = surface_regions(part)
    t2 = time.perf_counter()
    pose = stable_pose(part)
    t3 = time.perf_counter()
    search = find_grasps(part, pose, surfaces=surfaces)
    t4 = time.perf_counter()
    return part, search, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0)


def bench(name, path, units, repeats):
    times = []
    for _ in range(repeats):
        part, search, t = run_once(path, units)
        times.append(t)
    best = [min(t[k] for t in times) for k in range(5)]
    return {
        "part": name,
        "faces": len(part.mesh.faces),
        "seconds": round(best[4], 4),
        "stages_seconds": {
            stage: round(value, 4)
            for stage, value in zip(("load", "surfaces", "pose", "grasps"), best, strict=False)
        },
        "grasps": len(search),
        "kinds": sorted({g.kind for g in search.grasps}),
        "why": search.why() if not len(search) else "",
    }


def large_meshes(directory):
    for name, (source, units, times) in LARGE.items():
        if source is None:
            mesh = trimesh.creation.icosphere(subdivisions=times, radius=30.0)
        else:
            mesh = trimesh.load(MESHES / source, force="mesh")
            for _ in range(times):
                mesh = mesh.subdivide()
        path = directory / f"{name}.stl"
        mesh.export(path)
        yield name, path, units


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run_once(MESHES / "angle_block.STL", "in")  # warm up imports and caches
        for path in write_spectrum(tmp / "spectrum"):
            rows.append(bench(path.stem, path, "mm", repeats))
        for file, units in REAL.items():
            rows.append(bench(file, MESHES / file, units, repeats))
        for name, path, units in large_meshes(tmp):
            rows.append(bench(name, path, units, repeats))
    print(
        json.dumps(
            {
                "benchmark": "candidates",
                "machine": machine(),
                "repeats": repeats,
                "results": rows,
                "slowest": max(rows, key=lambda r: r["seconds"])["part"],
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
