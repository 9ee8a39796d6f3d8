"""Benchmark: simulating planned grasps in MuJoCo (time per case, plan on 2 workers, shares).

Plans the paper's 35-part spectrum with the SCHUNK EGL 90 and the real parts of
``tests/data/real/`` (else ``../shared/parts/real/``), then simulates every gripped part through the
standard cases (nominal force, required force, half friction, six placement errors):

* the time per part per case (target <= 2 s on 2 cores) and the decomposition time, from a
  cold decomposition cache, one worker;
* the spectrum's whole plan on 2 worker processes through ``fingerplan.executors`` with a
  warm cache (target <= 60 s);
* the share of grasps that hold at the gripper's force, at the plan's required force and at
  half the friction; the robustness to placement errors;
* the same within a planning run, ``Settings(simulate="verify")`` on ``processes:2``: the
  seconds of the final plan's simulation (``timings.simulate_plan``), and with
  ``simulate="reject"`` the seconds of the lazy verifier (``timings.simulation``), its
  candidates cut and what the plan then grips;
* per part, the simulated threshold force over ``required_force`` under the plan's own load
  cases (safety times the weight along +-x, +-y, +-z), by bisection to 2 %
  (``--thresholds``).

    python experiments/bench_simulate.py [--quick] [--repeat N] [--thresholds]

``--quick`` takes 8 spectrum parts and leaves out the real parts and the planning runs.
Timings on 2 workers are the best of ``--repeat`` runs (default 3), each run's seconds and
the 1-minute load average before it listed beside. Prints JSON. The machine is shared:
timings vary with its load (the ``machine`` entries record the load average at the start
and at the end).
"""

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from machine import machine

from fingerplan.executors import make_executor
from fingerplan.family import plan_family
from fingerplan.geometry.spectrum import write_spectrum
from fingerplan.model import Settings
from fingerplan.physics.cases import threshold_force
from fingerplan.simulate import simulate_plan

REAL = Path(__file__).resolve().parents[1] / "tests" / "data" / "real"
if not REAL.is_dir():
    REAL = Path(__file__).resolve().parents[2] / "shared" / "parts" / "real"
if not REAL.is_dir():
    REAL = Path("/work/shared/parts/real")


def plan_of(files, folder: Path, name: str) -> dict:
    plan = plan_family(files, "schunk-egl-90", "wbk-paper", Settings(time_limit=30))
    data = json.loads(plan.to_json())
    (folder / f"{name}.json").write_text(plan.to_json())
    return data


def shares(records) -> dict:
    out = {}
    for case in ("nominal", "required", "friction"):
        ran = [r.case(case) for r in records.values() if r.status == "simulated"]
        held = sum(c.holds for c in ran)
        out[case] = {"held": held, "of": len(ran), "share": round(held / len(ran), 3) if ran
                     else None}  # fmt: skip
    return out


def verdicts(records) -> dict:
    out = {}
    for r in records.values():
        for c in r.cases:
            out.setdefault(c.name, {}).setdefault(c.verdict, 0)
            out[c.name][c.verdict] += 1
    return out


def _threshold(plan, name):
    return threshold_force(plan, name, loads="claim", rel_tol=0.02).to_dict()


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def planned(files, label: str, repeat: int, cache: Path) -> dict:
    """Plan with ``simulate`` verify (best of ``repeat``) and reject, on 2 workers."""
    os.environ["FINGERPLAN_CACHE"] = str(cache)
    out: dict = {"plan": label}
    for mode, runs in (("verify", repeat), ("reject", 1)):
        seen = []
        plan = None
        for _ in range(runs):
            load = _load()
            settings = Settings(time_limit=30, simulate=mode)
            plan = plan_family(files, "schunk-egl-90", "wbk-paper", settings,
                               executor="processes:2")  # fmt: skip
            t = plan.timings
            seen.append({
                "load_average": load,
                "simulate_plan": round(t["simulate_plan"], 1),
                "verifier": round(t["simulation"], 1) if "simulation" in t else None,
                "total": round(t["total"], 1),
            })  # fmt: skip
        assert plan is not None
        records = {p.name: p.simulation for p in plan.parts if p.simulation is not None}
        cut: dict = {}
        for p in plan.parts:
            for code, n in p.reasons.get("simulation", {}).items():
                cut[code] = cut.get(code, 0) + n
        out[mode] = {
            "best_simulate_plan_seconds": min(r["simulate_plan"] for r in seen),
            "runs": seen,
            "gripped": plan.gripped,
            "of": len(plan.parts),
            "oracle_calls": plan.solver.oracle_calls,
            "cuts": plan.solver.cuts,
            "cut_by_simulation_in_missed_parts": cut,
            "shares": shares(records),
        }
        if mode == "reject":
            out[mode]["best_verifier_seconds"] = min(r["verifier"] for r in seen)
    return out


def run(plan: dict, label: str, quick: bool, cold_cache: Path, repeat: int = 3,
        thresholds: bool = False) -> dict:  # fmt: skip
    os.environ["FINGERPLAN_CACHE"] = str(cold_cache)
    gripped = [p["name"] for p in plan["parts"] if p["status"] == "gripped"]
    if quick:
        gripped = gripped[::4]
    start = time.perf_counter()
    records = simulate_plan(plan, gripped, executor="local")
    cold = time.perf_counter() - start
    case_seconds = [c.seconds for r in records.values() for c in r.cases]
    decomposition = [r.decomposition.get("seconds", 0.0) for r in records.values()]
    out = {
        "plan": label,
        "parts": len(plan["parts"]),
        "gripped": len(gripped),
        "cases_per_part": max((len(r.cases) for r in records.values()), default=0),
        "seconds_per_case": {
            "median": round(statistics.median(case_seconds), 3),
            "p90": round(sorted(case_seconds)[int(0.9 * (len(case_seconds) - 1))], 3),
            "max": round(max(case_seconds), 3),
        },
        "decomposition_seconds": {
            "total": round(sum(decomposition), 2),
            "max": round(max(decomposition), 2),
        },  # fmt: skip
        "one_worker_cold_seconds": round(cold, 1),
        "shares": shares(records),
        "verdicts": verdicts(records),
        "robustness": {
            name: [r.robustness.get("position_mm"), r.robustness.get("rotation_deg")]
            for name, r in records.items()
        },
        "failed": {n: r.reason for n, r in records.items() if r.status == "failed"},
    }
    with make_executor("processes:2") as ex:
        ex.map(len, [[0]] * 4)  # start both workers
        runs = []
        for _ in range(repeat):
            load = _load()
            start = time.perf_counter()
            again = simulate_plan(plan, gripped, executor=ex)
            runs.append({"seconds": round(time.perf_counter() - start, 1), "load_average": load})
        out["two_workers_warm_seconds"] = min(r["seconds"] for r in runs)
        out["two_workers_runs"] = runs
        same = all(
            [c.verdict for c in records[n].cases] == [c.verdict for c in again[n].cases]
            for n in records
        )
        out["two_workers_same_verdicts"] = same
        if thresholds and not quick:
            import functools

            start = time.perf_counter()
            found = ex.map(functools.partial(_threshold, plan), gripped)
            out["thresholds_seconds"] = round(time.perf_counter() - start, 1)
            ratios = {
                n: o.value["ratio"] if o.ok else o.error.splitlines()[0]
                for n, o in zip(gripped, found, strict=True)
            }
            out["threshold_over_required"] = ratios
            numbers = [v for v in ratios.values() if isinstance(v, float)]
            if numbers:
                out["threshold_ratio_summary"] = {
                    "median": round(statistics.median(numbers), 3),
                    "min": round(min(numbers), 3),
                    "max": round(max(numbers), 3),
                    "within_10_percent": sum(abs(v - 1) <= 0.1 for v in numbers),
                    "of": len(numbers),
                }
    return out


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--thresholds", action="store_true")
    args = parser.parse_args()
    results = []
    start = machine()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        spectrum = write_spectrum(folder / "spectrum")
        results.append(run(plan_of(spectrum, folder, "spectrum"), "spectrum, EGL 90", args.quick,
                           folder / "cache", args.repeat, args.thresholds))  # fmt: skip
        real = sorted(p for p in REAL.glob("*") if p.suffix.lower() in (".stl", ".obj"))
        if real and not args.quick:
            results.append(run(plan_of(real, folder, "real"), "real parts, EGL 90", False,
                               folder / "cache", args.repeat, args.thresholds))  # fmt: skip
        if not args.quick:
            results.append(planned(spectrum, "spectrum, EGL 90, plan --simulate",
                                   args.repeat, folder / "cache"))  # fmt: skip
    json.dump({"machine": start, "machine_at_end": machine(), "results": results}, sys.stdout,
              indent=1)  # fmt: skip
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
