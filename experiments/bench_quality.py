"""Benchmark: certified epsilon bracket and conic holding check per grasp.

Grasp families (all seeded):

* ``box``: two rectangular pads on opposite faces of a box of random size, 4 polygon
  corners per pad (8 contacts), random centre of mass offset and friction;
* ``line``: two line contacts (2 contacts per pad) with soft-finger torsion;
* ``point``: two point contacts with torsion;
* ``random``: 8 contacts at random points of a sphere with inward normals, random friction
  (no pads: checked with free normal forces).

Prints JSON: per family and over all grasps the median and p90 wall time (ms) of
``epsilon_bracket`` and ``HoldingCheck.check`` (and the process CPU time, which a busy
machine does not inflate), the holding program's compile time (its first check), the share
of brackets converged within 2 % and the share of force-closure grasps.

Usage: ``python experiments/bench_quality.py [grasps_per_family] [seed]``.
"""

import json
import statistics
import sys
import time

import numpy as np
from machine import machine

from fingerplan.solvers.epsilon import epsilon_bracket
from fingerplan.solvers.holding import holding_check


def box_grasp(rng):
    half = rng.uniform(8.0, 40.0, 3)
    pad = rng.uniform(0.2, 1.0, 2) * np.minimum(half[1:], 12.0)  # pad half-extents in y, z
    centre = rng.uniform(-1, 1, 2) * (half[1:] - pad)
    corners = [
        (side * half[0], centre[0] + sy * pad[0], centre[1] + sz * pad[1])
        for side in (1, -1)
        for sy in (-1, 1)
        for sz in (-1, 1)
    ]
    points = np.array(corners)
    normals = np.zeros_like(points)
    normals[:, 0] = -np.sign(points[:, 0])
    com = rng.normal(scale=0.05, size=3) * half
    return points, normals, rng.uniform(0.2, 0.6), com, np.linalg.norm(half), None


def line_grasp(rng):
    radius, length = rng.uniform(5.0, 40.0), rng.uniform(10.0, 60.0)
    half = rng.uniform(0.2, 0.5) * min(length, 24.0)
    points = np.array(
        [[radius, 0, -half], [radius, 0, half], [-radius, 0, -half], [-radius, 0, half]]
    )
    normals = -np.sign(points[:, :1]) * np.array([[1.0, 0, 0]])
    com = rng.normal(scale=1.0, size=3)
    r = np.hypot(radius, length / 2)
    return points, normals, rng.uniform(0.2, 0.6), com, r, rng.uniform(0.5, 2.0)


def point_grasp(rng):
    radius = rng.uniform(3.0, 48.0)
    points = np.array([[radius, 0, 0], [-radius, 0, 0]])
    normals = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    return points, normals, rng.uniform(0.2, 0.6), np.zeros(3), radius, rng.uniform(0.2, 1.0)


def random_grasp(rng):
    direction = rng.normal(size=(8, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = rng.uniform(10.0, 50.0)
    com = rng.normal(scale=0.05 * radius, size=3)
    return radius * direction, -direction, rng.uniform(0.2, 0.8, 8), com, radius, None


FAMILIES = {"box": box_grasp, "line": line_grasp, "point": point_grasp, "random": random_grasp}


def timed(function, *args, **kwargs):
    wall, cpu = time.perf_counter(), time.process_time()
    result = function(*args, **kwargs)
    return result, time.perf_counter() - wall, time.process_time() - cpu


def summary(values):
    ms = sorted(1e3 * v for v in values)
    return {
        "median": round(statistics.median(ms), 3),
        "p90": round(float(np.percentile(ms, 90)), 3),
    }


def main():
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    rng = np.random.default_rng(seed)
    grasps = [(name, make(rng)) for name, make in FAMILIES.items() for _ in range(count)]

    def check_for(points, torsion, name):
        # The shared check the pipeline uses: the smallest program that takes the grasp;
        # random contacts are no pads, so their normal forces are free.
        soft = torsion is not None and bool(np.any(torsion))
        return holding_check(len(points), soft, normals="free" if name == "random" else "rigid-pad")

    points, normals, mu, com, _, torsion = grasps[0][1]
    first, compile_seconds, _ = timed(
        check_for(points, torsion, grasps[0][0]).check,
        points,
        normals,
        mu,
        com,
        0.5,
        600.0,
        torsion,
    )
    for name in FAMILIES:  # compile every program used before timing
        points, normals, mu, com, _, torsion = next(g for n, g in grasps if n == name)
        check_for(points, torsion, name).check(points, normals, mu, com, 0.5, 600.0, torsion)

    rows = {
        name: {"eps": [], "eps_cpu": [], "hold": [], "hold_cpu": [], "conv": [], "fc": []}
        for name in FAMILIES
    }
    for name, (points, normals, mu, com, r, torsion) in grasps:
        bracket, wall, cpu = timed(epsilon_bracket, points, normals, mu, com, r, torsion)
        held, hold_wall, hold_cpu = timed(
            check_for(points, torsion, name).check, points, normals, mu, com, 0.5, 600.0, torsion
        )
        row = rows[name]
        row["eps"].append(wall)
        row["eps_cpu"].append(cpu)
        row["hold"].append(hold_wall)
        row["hold_cpu"].append(hold_cpu)
        row["conv"].append(bracket.converged)
        row["fc"].append(held.force_closure)

    def report(selected):
        merged = {key: [v for row in selected for v in row[key]] for key in selected[0]}
        return {
            "grasps": len(merged["eps"]),
            "epsilon_ms": summary(merged["eps"]),
            "epsilon_cpu_ms": summary(merged["eps_cpu"]),
            "holding_ms": summary(merged["hold"]),
            "holding_cpu_ms": summary(merged["hold_cpu"]),
            "converged_share": round(float(np.mean(merged["conv"])), 3),
            "force_closure_share": round(float(np.mean(merged["fc"])), 3),
        }

    print(
        json.dumps(
            {
                "benchmark": "quality",
                "machine": machine(),
                "settings": {"grasps_per_family": count, "seed": seed, "rtol": 0.02},
                "holding_compile_ms": round(1e3 * compile_seconds, 1),
                "holding_first_status": first.status,
                "families": {name: report([row]) for name, row in rows.items()},
                "all": report(list(rows.values())),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
