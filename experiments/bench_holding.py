"""Benchmark: the holding check's required force against the physical threshold, per part.

The 35-part spectrum and the seeded parts of ``generated_parts.py`` (flanged bushings, keyed
shafts, offset plates, heavy trays; 3 of each by default) are planned, each set as one
family, with the EGL 90 and kit wbk-paper; for every gripped part
the grasp the plan uses is taken and its required force compared with

* ``before``: the same contacts under the former model (a free normal force per contact,
  torsion bounded on its own: ``normals="free", cone="separate"``);
* ``closed_form``: the threshold of the same contacts derived without the conic program,
  where the grasp allows it (both pads' contacts at the same places of the pad plane, the
  centre of mass in the plane midway between the pads): each place carries an equal share
  of the gripping force, and for each load in the pad plane the least force is
  ``max_u u.w / sum_j ||B_j^T u||`` over unit ``u`` in (force, force, moment about the jaw
  axis) space -- the support functions of the places' friction ellipses (sliding and
  twisting in one budget). Loads along the jaw axis need ``W`` and never decide here;
* ``uniform_line``: for a line contact, the threshold if the pressure were uniform along
  the whole line instead of carried by its two ends (no torsion): ``(W / mu)
  (sqrt(1 + (2e/L)^2) + 2|e|/L)``, ``e`` the centre of mass's offset along the line;
* ``simulated``: the MuJoCo threshold of the plan's load cases (``fingerplan.physics``,
  ``threshold_force(plan, part, loads="claim")``), when that package is installed.

Prints JSON: per part the mass, grasp kind, the forces (N) and the ratios
``closed_form / required`` and ``simulated / required``, then their extremes over the
parts of more than 1 g.

Usage: ``python experiments/bench_holding.py [--set spectrum|generated|both] [--count N]
[--no-simulate] [--plan-out PLAN.json] [--parts DIR]`` (``--plan-out`` writes
``PLAN-spectrum.json`` and ``PLAN-generated.json``; ``--parts`` keeps the part files there,
so the plans can be simulated again later).
"""

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np
from generated_parts import write_generated
from machine import machine
from scipy.optimize import minimize

from fingerplan.family import plan_family
from fingerplan.geometry.spectrum import write_spectrum
from fingerplan.model import Settings
from fingerplan.solvers.holding import holding_check, load_wrenches

GRIPPER, KIT = "schunk-egl-90", "wbk-paper"
EZ = np.array([0.0, 0.0, 1.0])


def rest_contacts(part: dict):
    """Contacts, normals, mu, torsion and centre of mass of a plan part, resting frame."""
    pose = np.asarray(part["pose"], float)
    rotation, shift = pose[:3, :3], pose[:3, 3]
    contacts = part["grasp"]["contacts"]
    points = np.array([c["point"] for c in contacts]) @ rotation.T + shift
    normals = np.array([c["normal"] for c in contacts]) @ rotation.T
    mu = np.array([c["mu"] for c in contacts])
    torsion = np.array([c.get("torsional_mu", 0.0) for c in contacts])
    com = rotation @ np.asarray(part["center_of_mass"], float) + shift
    return points, normals, mu, torsion, com


def before_force(points, normals, mu, torsion, com, mass, safety) -> float:
    soft = bool(np.any(torsion > 0))
    check = holding_check(len(points), soft, normals="free", cone="separate")
    return check.check(points, normals, mu, com, mass, 1e9, torsion, safety=safety).required_force


def _places(points, normals, com):
    """Common places of both pads in the pad plane (u, z), or None if the pads differ."""
    axis = normals[0] - normals[normals @ normals[0] < 0].mean(axis=0)
    axis /= np.linalg.norm(axis)
    u = np.cross(EZ, axis)
    if np.linalg.norm(u) < 0.5:
        return None
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    side = normals @ normals[0] > 0
    middle = 0.5 * ((points[side] @ axis).mean() + (points[~side] @ axis).mean())
    scale = max(1.0, float(np.abs(points - com).max()))
    if abs(com @ axis - middle) > 1e-3 * scale:
        return None
    planar = np.column_stack([points @ u, points @ v]) - [com @ u, com @ v]
    ours, theirs = planar[side], planar[~side]
    if len(ours) != len(theirs):
        return None
    matched = [np.argmin(np.linalg.norm(theirs - p, axis=1)) for p in ours]
    if np.max(np.linalg.norm(theirs[matched] - ours, axis=1)) > 1e-6 * scale:
        return None
    return ours, axis, u, v


def closed_form(points, normals, mu, torsion, com, mass, safety, starts=24, seed=0):
    """Least gripping force of the in-plane load cases by support functions, or None."""
    found = _places(points, normals, com)
    if found is None:
        return None
    places, axis, u, v = found
    n = len(places)
    m, tm = float(mu[0]), float(torsion[0])
    # place j: friction (f_u, f_v) and torsion in one ellipse, F / n of normal force
    blocks = [
        np.array([[m, 0.0, 0.0], [0.0, m, 0.0], [-q[1] * m, q[0] * m, tm]]) / n for q in places
    ]
    rng = np.random.default_rng(seed)
    worst = 0.0
    for load in load_wrenches(mass, safety).T:
        force = load[:3]
        if abs(force @ axis) > 1e-9 * np.linalg.norm(force):
            worst = max(worst, abs(force @ axis))  # along the jaw axis: one pad presses
            continue
        target = np.array([force @ u, force @ v, 0.0])

        def ratio(x, target=target):
            x = x / np.linalg.norm(x)
            return -(x @ target) / sum(np.linalg.norm(b.T @ x) for b in blocks)

        best = min(
            minimize(ratio, rng.normal(size=3), method="Nelder-Mead",
                     options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 4000}).fun
            for _ in range(starts)
        )  # fmt: skip
        worst = max(worst, -best)
    return worst


def uniform_line(part, points, normals, com, mass, safety) -> float | None:
    """Threshold of a uniformly pressed line (no torsion), or None for other grasps."""
    if part["grasp"]["kind"] != "line":
        return None
    side = normals @ normals[0] > 0
    ends = points[side]
    direction = ends[1] - ends[0]
    length = float(np.linalg.norm(direction))
    direction /= length
    offset = (com - ends.mean(axis=0)) @ direction
    weight = safety * mass * 9.81
    mu = float(part["grasp"]["contacts"][0]["mu"])
    ratio = 2 * abs(offset) / length
    return weight / mu * (math.sqrt(1 + ratio**2) + ratio)


def simulated(plan: dict, name: str):
    """The simulated threshold (N), None without the simulator, or the error in words."""
    try:
        from fingerplan.physics.cases import threshold_force
    except ImportError:
        return None
    try:
        return threshold_force(plan, name, loads="claim").force
    except Exception as error:  # noqa: BLE001 - one part's failure is reported, not raised
        return f"{type(error).__name__}: {error}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-simulate", action="store_true")
    ap.add_argument("--plan-out", help="write the plan's JSON here")
    ap.add_argument("--parts", help="write the part files here (kept)")
    ap.add_argument(
        "--set",
        choices=("spectrum", "generated", "both"),
        default="both",
        help="the paper's 35-part spectrum, the seeded parts of generated_parts.py, or both",
    )
    ap.add_argument("--count", type=int, default=3, help="generated parts of each kind")
    args = ap.parse_args()
    settings = Settings(time_limit=60.0)
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(args.parts or scratch)
        families = {}
        if args.set in ("spectrum", "both"):
            families["spectrum"] = write_spectrum(root / "spectrum")
        if args.set in ("generated", "both"):
            families["generated"] = write_generated(root / "generated", args.count, seed=0)
        rows, plans, plan_seconds = [], {}, {}
        for family, files in families.items():
            start = time.perf_counter()
            plan = plan_family(files, GRIPPER, KIT, settings).to_dict(timings=False)
            plan_seconds[family] = round(time.perf_counter() - start, 1)
            plans[family] = plan
            if args.plan_out:
                out = Path(args.plan_out)
                out.with_name(f"{out.stem}-{family}{out.suffix}").write_text(json.dumps(plan))
            rows += family_rows(plan, family, settings, not args.no_simulate)

    def extremes(key, kinds=None):
        values = [
            r[key]
            for r in rows
            if key in r and r["mass_g"] > 1.0 and (kinds is None or r["kind"] in kinds)
        ]
        return {"min": min(values), "max": max(values), "parts": len(values)} if values else None

    print(
        json.dumps(
            {
                "benchmark": "holding",
                "machine": machine(),
                "gripper": GRIPPER,
                "kit": KIT,
                "holding_model": next(iter(plans.values()))["holding_model"],
                "plans": {
                    family: {
                        "gripped": plan["objective"]["gripped"],
                        "parts": len(plan["parts"]),
                        "configurations": plan["objective"]["configurations"],
                        "utility": plan["objective"]["utility"],
                        "seconds": plan_seconds[family],
                    }
                    for family, plan in plans.items()
                },
                "parts": rows,
                "over_1_g": {
                    "closed_form_over_required": extremes("closed_form_over_required"),
                    "simulated_over_required": extremes("simulated_over_required"),
                    "simulated_over_required_flat": extremes("simulated_over_required", {"flat"}),
                },
            },
            indent=2,
        )
    )


def family_rows(plan: dict, family: str, settings: Settings, simulate: bool) -> list:
    """The benchmark's rows of one planned family: per part its forces and ratios."""
    rows = []
    for part in plan["parts"]:
        row = {"family": family, "part": part["name"], "mass_g": round(1e3 * part["mass"], 3)}
        if part["status"] != "gripped":
            rows.append({**row, "status": part["status"], "reason": part.get("reason")})
            continue
        grasp = part["grasp"]
        points, normals, mu, torsion, com = rest_contacts(part)
        mass, safety = part["mass"], settings.safety
        after = grasp["required_force"]
        row.update(
            status="gripped",
            configuration=part["configuration"],
            kind=grasp["kind"],
            required_force=after,
            gripping_force=grasp["gripping_force"],
            before=round(before_force(points, normals, mu, torsion, com, mass, safety), 6),
        )
        exact = closed_form(points, normals, mu, torsion, com, mass, safety)
        if exact is not None:
            row["closed_form"] = round(exact, 6)
            row["closed_form_over_required"] = round(exact / after, 4)
        line = uniform_line(part, points, normals, com, mass, safety)
        if line is not None:
            row["uniform_line"] = round(line, 6)
        if simulate:
            force = simulated(plan, part["name"])
            if isinstance(force, str):
                row["simulation_error"] = force
            elif force is not None:
                row["simulated"] = round(force, 6)
                row["simulated_over_required"] = round(force / after, 4)
        rows.append(row)
    return rows


if __name__ == "__main__":
    main()
