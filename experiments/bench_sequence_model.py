"""Benchmark: the CP-SAT sequence model against the enumeration path.

Prints JSON: per kit the build time and model size (variables, constraints) for 1 and 3
slots; the time to enumerate every valid sequence of wbk-paper with the model (one
worker; default search and search in position order) against enumeration + kinematics +
check_chains; and for a kit of 16 modules per finger (beyond enumeration) the time to the
first feasible sequence for a few goals, with default CP-SAT parameters and with
SOLVER_PARAMETERS (probing and inprocessing off), over several seeds: wall time and
CP-SAT's deterministic time, which does not depend on the machine's load.

Usage: python experiments/bench_sequence_model.py [seeds] [time_limit_s]
"""

import json
import statistics
import sys
import time
from pathlib import Path

import ortools
from machine import machine
from ortools.sat.python import cp_model

from fingerplan.geometry.checks import check_chains
from fingerplan.geometry.kinematics import forward_kinematics
from fingerplan.model import (
    SequenceSet,
    count_sequences,
    enumerate_sequences,
    load_gripper,
    load_kit,
)
from fingerplan.solvers.sequence_model import (
    LENGTH_UNITS_PER_MM,
    SOLVER_PARAMETERS,
    build_sequence_model,
)

LARGE_KIT = Path(__file__).resolve().parents[1] / "tests" / "data" / "wbk-large.toml"


def build_row(kit, gripper, slots):
    t0 = time.perf_counter()
    sm = build_sequence_model(kit, gripper, slots)
    seconds = time.perf_counter() - t0
    return {
        "kit": kit.name,
        "slots": slots,
        "positions": sm.length,
        "sequences_per_slot": count_sequences(kit),
        "build_seconds": round(seconds, 4),
        **sm.size(),
    }


class _Count(cp_model.CpSolverSolutionCallback):
    def __init__(self, sm):
        super().__init__()
        self.sm, self.found = sm, set()

    def on_solution_callback(self):
        self.found.add(self.sm.decode(self)[0])


def enumerate_with_model(kit, gripper, ordered, params):
    t0 = time.perf_counter()
    sm = build_sequence_model(kit, gripper, all_used=True)
    solver = cp_model.CpSolver()
    solver.parameters.enumerate_all_solutions = True
    solver.parameters.num_workers = 1
    if ordered:
        modules = [sm.module[0, i] for i in range(sm.length)]
        sm.model.add_decision_strategy(modules, cp_model.CHOOSE_FIRST, cp_model.SELECT_MIN_VALUE)
        solver.parameters.search_branching = cp_model.FIXED_SEARCH
        solver.parameters.linearization_level = 0
    for key, value in params.items():
        setattr(solver.parameters, key, value)
    count = _Count(sm)
    status = solver.solve(sm.model, count)
    return count.found, time.perf_counter() - t0, solver.status_name(status)


def enumerate_with_checks(kit, gripper):
    t0 = time.perf_counter()
    seqs = enumerate_sequences(kit)
    chains = forward_kinematics(seqs)
    valid = check_chains(chains, gripper).valid
    found = {seqs.configuration(int(i)).sequence for i in valid.nonzero()[0]}
    return found, time.perf_counter() - t0


def enumeration_rows(gripper):
    kit = load_kit("wbk-paper")
    truth, seconds = enumerate_with_checks(kit, gripper)
    rows = {"kit": kit.name, "gripper": gripper.name, "valid": len(truth)}
    rows["enumeration_path_seconds"] = round(seconds, 3)
    for label, ordered, params in (
        ("model_default_search", False, {}),
        ("model_ordered_search", True, {}),
        ("model_ordered_search_recommended", True, SOLVER_PARAMETERS),
    ):
        found, seconds, status = enumerate_with_model(kit, gripper, ordered, params)
        assert found == truth, label
        rows[f"{label}_seconds"] = round(seconds, 3)
        rows[f"{label}_status"] = status
    return rows


GOALS = {
    "any_valid": lambda sm: None,
    "pad_x_60_70_abs_y_25": lambda sm: (
        sm.model.add(sm.pad_x[0] >= 60 * LENGTH_UNITS_PER_MM),
        sm.model.add(sm.pad_x[0] <= 70 * LENGTH_UNITS_PER_MM),
        sm.model.add(sm.abs_pad_y[0] >= 25 * LENGTH_UNITS_PER_MM),
    ),
    "pad_x_below_-20": lambda sm: sm.model.add(sm.pad_x[0] <= -20 * LENGTH_UNITS_PER_MM),
    "at_least_12_modules": lambda sm: sm.model.add(sm.n_modules[0] >= 12),
}


def first_feasible(kit, gripper, goal, params, seed, time_limit):
    t0 = time.perf_counter()
    sm = build_sequence_model(kit, gripper, all_used=True)
    GOALS[goal](sm)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 2
    solver.parameters.random_seed = seed
    solver.parameters.max_time_in_seconds = time_limit
    solver.parameters.stop_after_first_solution = True
    for key, value in params.items():
        setattr(solver.parameters, key, value)
    status = solver.solve(sm.model)
    seconds = time.perf_counter() - t0
    dtime = solver.response_proto.deterministic_time
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return seconds, dtime, None
    (sequence,) = sm.decode(solver)
    chains = forward_kinematics(SequenceSet.from_configurations(kit, [sequence]))
    assert check_chains(chains, gripper).valid[0], sequence
    return seconds, dtime, sequence


def large_kit_rows(gripper, seeds, time_limit):
    kit = load_kit(LARGE_KIT)
    rows = []
    for goal in GOALS:
        for label, params in (("default", {}), ("recommended", SOLVER_PARAMETERS)):
            times, dtimes, found = [], [], []
            for seed in range(seeds):
                seconds, dtime, sequence = first_feasible(
                    kit, gripper, goal, params, seed, time_limit
                )
                times.append(seconds)
                dtimes.append(dtime)
                found.append(sequence is not None)
            rows.append(
                {
                    "goal": goal,
                    "parameters": label,
                    "found": f"{sum(found)}/{seeds}",
                    "seconds_median": round(statistics.median(times), 2),
                    "seconds_max": round(max(times), 2),
                    "deterministic_median": round(statistics.median(dtimes), 2),
                }
            )
    return {
        "kit": kit.name,
        "modules_per_finger": kit.max_modules,
        "sequences": count_sequences(kit),
        "time_limit_s": time_limit,
        "results": rows,
    }


def main():
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    time_limit = float(sys.argv[2]) if len(sys.argv) > 2 else 30.0
    gripper = load_gripper("schunk-egl-90")
    kits = [load_kit("wbk-paper"), load_kit(LARGE_KIT)]
    result = {
        "benchmark": "sequence_model",
        "machine": machine(ortools=ortools.__version__),
        "build": [build_row(kit, gripper, slots) for kit in kits for slots in (1, 3)],
        "enumeration": enumeration_rows(gripper),
        "large_kit_first_feasible": large_kit_rows(gripper, seeds, time_limit),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
