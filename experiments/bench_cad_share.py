"""The share of real and generated part files that ``fingerplan plan`` grips, before and after.

End to end through the command line, as a new user runs it: one family plan per set (the
eleven real CAD files of tests/data/real; the generated gears, cones, mugs, scans and
assemblies of ``fingerplan.geometry.shapes``), kit wbk-paper, gripper schunk-egl-90, every
other setting its default. *Before* is the project at a commit before the CAD work (default
a5ab084), taken from git and run from a temporary folder with the same libraries; *after*
is this checkout, with its defaults, with ``--split`` (each body of a file its own part) and
with ``--split --poses 3`` (the plan chooses among each part's three most stable poses).
Prints JSON: per version and set, the parts gripped of the parts planned, the files whose
every part is gripped, the exit code and seconds, and per part its status and reason.

    python experiments/bench_cad_share.py [--before COMMIT] [--time-limit S]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from machine import machine

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "tests" / "data" / "real"
PACKAGES = ("model", "geometry", "solvers", "physics")
RUN = "import sys; from fingerplan.cli import main; sys.exit(main(sys.argv[1:]))"


def generated(folder: Path) -> list:
    """Write the generated parts (and a plate of two, a ball loose in a shell) as OBJ files."""
    from fingerplan.geometry import shapes

    parts = dict(shapes.generated_parts(seed=0))
    parts["plate-of-two"] = shapes.plate_of_two()
    parts["ball-in-shell"] = shapes.ball_in_shell()
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, mesh in parts.items():
        path = folder / f"{name}.obj"
        mesh.export(path, digits=15)
        paths.append(path)
    return paths


def checkout(commit: str, folder: Path) -> Path:
    """Lay the project at ``commit`` out as an importable ``fingerplan`` package; its path."""
    folder.mkdir(parents=True, exist_ok=True)
    archive = folder / "source.tar"
    with archive.open("wb") as handle:
        subprocess.run(["git", "-C", str(ROOT), "archive", commit], stdout=handle, check=True)
    tree = folder / "tree"
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    src = folder / "src"
    shutil.copytree(tree / "fingerplan", src / "fingerplan")
    for name in PACKAGES:
        if (tree / name).is_dir():
            shutil.copytree(tree / name, src / "fingerplan" / name)
    return src


def plan(files, out: Path, options, pythonpath, time_limit: float) -> dict:
    """Run ``fingerplan plan`` on files; return its exit code, seconds and plan.json."""
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    argv = [sys.executable, "-c", RUN, "plan", *map(str, files), "--json", str(out)]
    argv += ["--time-limit", str(time_limit), *options]
    start = time.perf_counter()
    done = subprocess.run(argv, env=env, cwd=out.parent, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    data = json.loads(out.read_text()) if out.is_file() else {"parts": []}
    return {"exit": done.returncode, "seconds": round(seconds, 1), "plan": data, "err": done.stderr}


def summary(files, run: dict) -> dict:
    parts = run["plan"]["parts"]
    gripped = [p for p in parts if p["status"] == "gripped"]
    stems = [Path(f).stem for f in files]
    whole = [
        s
        for s in stems
        if any(p["name"].split("#")[0] == s for p in parts)
        and all(p["status"] == "gripped" for p in parts if p["name"].split("#")[0] == s)
    ]
    return {
        "files": len(stems),
        "files_gripped": len(whole),
        "parts": len(parts),
        "gripped": len(gripped),
        "share": round(len(gripped) / len(parts), 3) if parts else None,
        "exit": run["exit"],
        "seconds": run["seconds"],
        "error": run["err"].strip().splitlines()[-1] if run["exit"] == 2 and run["err"] else "",
        "per_part": {
            p["name"]: {"status": p["status"], "reason": p["reason"][:160]} for p in parts
        },
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="a5ab084", help="commit before the CAD work")
    parser.add_argument("--time-limit", type=float, default=30.0)
    args = parser.parse_args(argv)
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        sets = {
            "real": sorted(p for p in REAL.iterdir() if p.suffix in (".stl", ".obj")),
            "generated": generated(tmp / "generated"),
        }
        old = checkout(args.before, tmp / "before")
        versions = {
            f"before ({args.before})": (old, []),
            "after": (None, []),
            "after --split": (None, ["--split"]),
            "after --split --poses 3": (None, ["--split", "--poses", "3"]),
        }
        for version, (pythonpath, options) in versions.items():
            for name, files in sets.items():
                out = tmp / f"{version.split()[0]}-{len(options)}-{name}" / "plan.json"
                out.parent.mkdir(parents=True)
                run = plan(files, out, options, pythonpath, args.time_limit)
                results.setdefault(version, {})[name] = summary(files, run)
    print(
        json.dumps(
            {
                "benchmark": "cad_share",
                "machine": machine(),
                "kit": "wbk-paper",
                "gripper": "schunk-egl-90",
                "results": results,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
