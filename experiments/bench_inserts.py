"""Benchmark: a part's own insert pair designed at one grasp, up to 20k faces.

For seeded cones, heavy balls, bevel gears and flat blocks (the generators of
tests/geometry/test_inserts.py) at several mesh sizes, and the real spur gear of
tests/data/real gripped across its teeth: the best wall time over repeats of
``design_part_insert`` (imprints of both fingers, the shaped surfaces, contact patches,
epsilon bracket and holding check), of its imprints alone, and of building the two
inserts' watertight solids for their STL files (done only for the inserts a plan keeps).
Target on a 2-core machine: <= 2 s per part up to 20k faces. Then a family planned with
``--inserts where-needed`` whose generated cones and bevel gears the pads cannot grip: how
many get an insert grasp, and the search's seconds per part. Prints JSON.

    python experiments/bench_inserts.py [repeats]
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
import trimesh
from machine import machine

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.geometry.test_inserts import _insert, ball, bevel_gear, block, cone  # noqa: E402

REAL_GEAR = Path(__file__).resolve().parents[1] / "tests/data/real/o2ac_gear_mbga30.stl"


def real_gear():
    """The real spur gear lying on its face (axis along z), and the height to grip it at."""
    mesh = trimesh.load_mesh(REAL_GEAR)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    mesh.apply_translation(-mesh.bounds.mean(axis=0) + [0.0, 0.0, mesh.extents[2] / 2])
    return mesh, float(mesh.extents[2] / 2), 7.85


def sized(kind: str, faces: int):
    """A part of about ``faces`` faces, and the height to grip it at."""
    if kind == "cone":
        mesh = cone(0)
        sections = max(16, faces // 2)
        radius = float(mesh.extents[1] / 2)
        length = float(mesh.extents[0])
        mesh = trimesh.creation.cone(radius, length, sections=sections)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        mesh.apply_translation([-length / 2, 0.0, radius + 1.0])
        return mesh, radius + 1.0, 2.7
    if kind == "ball":
        mesh, density = ball(3)
        level = int(np.clip(round(np.log(faces / 20) / np.log(4)), 1, 6))
        radius = float(mesh.extents[2] / 2)
        mesh = trimesh.creation.icosphere(subdivisions=level, radius=radius)
        mesh.apply_translation([0.0, 0.0, radius])
        return mesh, radius, density
    if kind == "gear":
        mesh = bevel_gear(7)
    else:
        mesh = block(5)
    while len(mesh.faces) * 4 <= faces:
        vertices, faces_ = trimesh.remesh.subdivide(mesh.vertices, mesh.faces)
        mesh = trimesh.Trimesh(vertices, faces_)
    height = 13.5 if kind == "gear" else float(mesh.bounds[1, 2]) / 2
    return mesh, height, 2.7


def _row(kind, mesh, height, density, repeats):
    best, best_imprints, best_solids, result = np.inf, np.inf, np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result, *_ = _insert(mesh, height, density=density)
        best = min(best, time.perf_counter() - start)
        if result.imprints is not None:
            best_imprints = min(best_imprints, result.imprints.seconds)
        if result.inserts:
            start = time.perf_counter()
            for shaped in result.inserts:
                shaped.mesh  # noqa: B018 (builds the solid)
            best_solids = min(best_solids, time.perf_counter() - start)
    return {
        "part": kind,
        "faces": len(mesh.faces),
        "seconds_best": round(best, 3),
        "imprints_seconds_best": round(best_imprints, 3) if np.isfinite(best_imprints) else None,
        "stl_solids_seconds_best": round(best_solids, 3) if np.isfinite(best_solids) else None,
        "ok": result.ok,
        "reason": result.reason,
        "holds": bool(result.quality.holds) if result.quality else False,
        "contact_area": [round(float(a), 1) for a in result.contact_area],
        "insert_faces": [len(s.mesh.faces) for s in result.inserts],
    }


def planned_family(root: Path) -> dict:
    """Plan a family whose pads leave parts ungripped, with ``--inserts where-needed``.

    A block the pads hold, and generated parts they cannot: cones standing on their small
    end (file pose) and bevel gears standing on their teeth's wide end. Returns how many of
    the pad-ungrippable parts got an insert grasp and the seconds the search took per part.
    """
    from fingerplan.check import check_plan
    from fingerplan.family import plan_family
    from fingerplan.geometry import shapes
    from fingerplan.model import DEFAULT_GRIPPER, DEFAULT_KIT, Settings
    from fingerplan.outputs import write_insert_stls

    meshes = {"block": (trimesh.creation.box([40.0, 34.0, 28.0]), None)}
    for k, (bottom, top, height) in enumerate([(11.0, 15.0, 30.0), (9.0, 14.0, 26.0)]):
        meshes[f"cone-{k}"] = (shapes.cone(radius=bottom, top_radius=top, height=height), np.eye(4))
    for k, (teeth, width) in enumerate([(18, 16.0), (16, 18.0)]):
        gear = shapes.bevel_gear(teeth=teeth, module=2.5, width=width, taper=0.6, hub=0.0)
        meshes[f"bevel-gear-{k}"] = (gear, None)
    root.mkdir(parents=True, exist_ok=True)
    files, poses = [], []
    for name, (mesh, pose) in meshes.items():
        mesh.export(root / f"{name}.stl")
        files.append(str(root / f"{name}.stl"))
        poses.append(pose)
    kw = dict(gripper=DEFAULT_GRIPPER, kit=DEFAULT_KIT, poses=poses)
    never = plan_family(files, **kw)
    ungripped = [p.name for p in never.parts if p.status != "gripped"]
    start = time.perf_counter()
    plan = plan_family(files, settings=Settings(inserts="where-needed"), **kw)
    wall = time.perf_counter() - start
    by_insert = [p.name for p in plan.parts if p.grip is not None and p.grip.grasp.kind == "insert"]
    (root / "plan.json").write_text(plan.to_json())
    write_insert_stls(plan, root)
    return {
        "parts": len(files),
        "pad_ungrippable": len(ungripped),
        "gripped_by_inserts": len(set(by_insert) & set(ungripped)),
        "insert_pairs": plan.inserts.pairs if plan.inserts else 0,
        "configurations": len(plan.configurations),
        "insert_grasp_seconds_per_part": round(
            plan.timings.get("insert_grasps", 0.0) / max(1, len(ungripped)), 3
        ),
        "plan_seconds": round(wall, 3),
        "check_problems": len(check_plan(root / "plan.json")),
    }


def main(repeats: int = 3) -> None:
    rows = []
    cases = [
        (kind, sized(kind, n))
        for kind in ("cone", "ball", "gear", "block")
        for n in (1_000, 5_000, 20_000)
    ]
    cases.append(("real gear (o2ac_gear_mbga30)", real_gear()))
    for kind, (mesh, height, density) in cases:
        rows.append(_row(kind, mesh, height, density, repeats))
        print(json.dumps(rows[-1]), file=sys.stderr)
    worst = max(r["seconds_best"] for r in rows if r["faces"] <= 21_000)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        family = planned_family(Path(tmp) / "family")
    print(
        json.dumps(
            {
                "benchmark": "inserts",
                "machine": machine(repeats=repeats, note="2 shared cores, best of repeats"),
                "target_seconds_per_part": 2.0,
                "worst_seconds_up_to_20k_faces": worst,
                "parts": rows,
                "pad_ungrippable_family": family,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
