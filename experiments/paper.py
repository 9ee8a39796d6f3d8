"""The paper's figures beside ours (Friedmann et al., sections 4.3.1 and 4.5, Tables 1 and 2).

Reproduces
- the combinatorial diversity of section 4.3.1: 362,880 ordered draws of the nine modules
  (eq. 1 with k = 11) and 253,534 distinct sequences of kit ``wbk-paper``, and the 5,189
  sequences of kit ``wbk-table2``;
- Table 1: the weighted totals 4.25, 4.60, 3.90 and the ranking from the paper's scores, and
  the module-count scores 3, 4, 2 from the module counts its text gives (6, 5, 8);
- Table 2: for four parts, the grasp point determination time, the total number of
  configurations and their time, the configurations that grip the part and their time, and
  the total time, with ``fp.plan_part(...).table()``.

The paper's Schmalz part 2 is not available; the spectrum part ``hollow-4`` (an open box,
23.9 mm square) stands in for it. Run::

    .venv/bin/python experiments/paper.py            # readable tables
    .venv/bin/python experiments/paper.py --json     # the same as JSON
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np

import fingerplan as fp
from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.model import count_sequences, enumerate_sequences
from fingerplan.model.utility import DEFAULT_WEIGHTS, PAPER_CRITERIA, ScoreRanges, level

PAPER_HARDWARE = "Lenovo Thinkpad T14, Intel Core i7-1165G7, 16 GB RAM, Microsoft Windows 10"

PAPER_COMBINATIONS = {
    # Section 4.3.1. The text prints the first as "k=11,362,880": k = 11 modules per finger
    # (A, the nine free modules, D) give 9! = 362,880 ordered draws by eq. (1).
    "ordered draws of the nine modules, eq. (1), k = 11": 362_880,
    "distinct sequences, kit wbk-paper": 253_534,
    "distinct sequences, kit wbk-table2 (Table 2)": 5_189,
}

PAPER_TABLE1 = {
    "weights": [0.30, 0.30, 0.05, 0.05, 0.30],
    # Scores per criterion (finger length, flexibility, modules, cycle time, projection).
    "scores": [[4, 5, 3, 4, 4], [4, 5, 4, 4, 5], [4, 5, 2, 4, 3]],
    "partial": [
        [1.20, 1.50, 0.15, 0.20, 1.20],
        [1.20, 1.50, 0.20, 0.20, 1.50],
        [1.20, 1.50, 0.10, 0.20, 0.90],
    ],
    "totals": [4.25, 4.60, 3.90],
    "ranking": [2, 1, 3],
    # Section 4.5: "each finger consists of six modules", "five modules", "eight modules".
    "modules_per_finger": [6, 5, 8],
}

PAPER_TABLE2 = [
    # (our part, gripper, paper's name, grasp s, total, total s, permitted, permitted s, total s)
    ("flat-1", "schunk-egi-80", "Flat part 1", 13.70, 5189, 7.33, 62, 0.17, 21.20),
    ("mushroom-5", "schunk-egi-80", "Mushroom part 5", 23.44, 5189, 15.74, 83, 0.12, 39.30),
    ("flat-3", "schunk-egl-90", "Flat part 3", 15.54, 5189, 6.78, 4, 0.08, 22.40),
    ("hollow-4", "schunk-egl-90", "Schmalz part 2", 18.45, 5189, 6.81, 12, 0.06, 25.32),
]
STAND_IN = (
    "Schmalz part 2 is not available: spectrum part hollow-4 (an open box, 23.9 mm square, "
    "17.9 mm high) stands in for it"
)
TABLE2_KIT = "wbk-table2"


def combinations() -> list:
    """Count the sequences of both kits, in closed form and by enumeration."""
    rows = []
    paper = list(PAPER_COMBINATIONS.items())
    kit = fp.load_kit("wbk-paper")
    free = int(sum(kit.usable_counts))
    k = free + 2
    draws = math.factorial(free) // math.factorial(free - (k - 2))
    rows.append({"figure": paper[0][0], "paper": paper[0][1], "ours": draws, "seconds": 0.0})
    for (figure, value), name in zip(paper[1:], ("wbk-paper", "wbk-table2"), strict=True):
        kit = fp.load_kit(name)
        start = time.perf_counter()
        closed = count_sequences(kit)
        enumerated = len(enumerate_sequences(kit))
        seconds = time.perf_counter() - start
        assert closed == enumerated, (name, closed, enumerated)
        rows.append({"figure": figure, "paper": value, "ours": enumerated, "seconds": seconds})
    return rows


def table1() -> dict:
    """Score Table 1 with our weights and levels."""
    weights = fp.Weights(dict(DEFAULT_WEIGHTS))
    # The paper scores its five criteria; grasp quality, ours, weighs 0 in its weights.
    scores = np.array(PAPER_TABLE1["scores"])
    vector = np.array([weights.values[c] for c in PAPER_CRITERIA])
    partial = scores * vector
    totals = weights.total(scores)
    ranking = (np.argsort(np.argsort(-totals, kind="stable"), kind="stable") + 1).tolist()
    ranges = ScoreRanges.of(fp.load_gripper("schunk-egl-90"), fp.load_kit("wbk-paper"))
    modules = PAPER_TABLE1["modules_per_finger"]
    return {
        "criteria": list(PAPER_CRITERIA),
        "weights": {"paper": PAPER_TABLE1["weights"], "ours": vector.tolist()},
        "partial": {"paper": PAPER_TABLE1["partial"], "ours": np.round(partial, 4).tolist()},
        "totals": {"paper": PAPER_TABLE1["totals"], "ours": np.round(totals, 4).tolist()},
        "ranking": {"paper": PAPER_TABLE1["ranking"], "ours": ranking},
        "module_levels": {
            "modules_per_finger": modules,
            "range": list(ranges.modules),
            "paper": [row[PAPER_CRITERIA.index("modules")] for row in PAPER_TABLE1["scores"]],
            "ours": level(modules, *ranges.modules).tolist(),
        },
    }


def table2(settings: fp.Settings | None = None) -> list:
    """Plan each Table 2 part with its gripper and kit wbk-table2; paper's row beside ours."""
    rows = []
    for part, gripper, name, *paper in PAPER_TABLE2:
        family, size = part.rsplit("-", 1)
        result = fp.plan_part(spectrum_part(family, int(size)), gripper, TABLE2_KIT, settings)
        ours = result.table()
        rows.append(
            {
                "workpiece": name,
                "part": part,
                "gripper": gripper,
                "kit": TABLE2_KIT,
                "paper": dict(
                    zip(
                        (
                            "grasp_point_determination_seconds",
                            "total_configurations",
                            "configurations_seconds",
                            "permitted_configurations",
                            "permitted_seconds",
                            "total_seconds",
                        ),
                        paper,
                        strict=True,
                    )
                ),
                "ours": {
                    "grasp_point_determination_seconds": ours["grasp_point_determination_seconds"],
                    "total_configurations": ours["total_configurations"],
                    "configurations_seconds": ours["configurations_seconds"],
                    "gripper_permitted_configurations": ours["permitted_configurations"],
                    "permitted_configurations": ours["gripping_configurations"],
                    "permitted_seconds": ours["checks_seconds"],
                    "total_seconds": ours["total_seconds"],
                    "best": result.best.configuration.label if result.best else None,
                    "best_utility": round(result.best.utility, 4) if result.best else None,
                },
            }
        )
    return rows


def machine() -> dict:
    """Describe this computer and Python next to the paper's hardware note."""
    model = platform.processor() or platform.machine()
    memory = None
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        model = names[0] if names else model
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    memory = round(int(line.split()[1]) / 1024**2, 1)
    except OSError:
        pass
    return {
        "paper": PAPER_HARDWARE,
        "cpu": model,
        "cpu_count": os.cpu_count(),
        "memory_gb": memory,
        "os": platform.platform(),
        "python": platform.python_version(),
        "fingerplan": fp.__version__,
    }


def reproduce(settings: fp.Settings | None = None) -> dict:
    """Compute every figure; return the paper's and ours side by side."""
    return {
        "combinations": combinations(),
        "table1": table1(),
        "table2": table2(settings),
        "table2_notes": [
            STAND_IN,
            "paper 'permitted' varies by part, so it is set beside the configurations that "
            "grip the part; 'permitted by the gripper' is our object-independent count",
            "times are one run each in one process; the first includes one-off set-up",
        ],
        "machine": machine(),
    }


def _grid(headers, rows) -> str:
    cells = [[str(c) for c in row] for row in [headers, *rows]]
    widths = [max(len(row[i]) for row in cells) for i in range(len(headers))]
    lines = []
    for n, row in enumerate(cells):
        first, *rest = row
        lines.append(
            "  ".join(
                [
                    first.ljust(widths[0]),
                    *(c.rjust(w) for c, w in zip(rest, widths[1:], strict=True)),
                ]
            )
        )
        if n == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _s(seconds) -> str:
    return f"{seconds:.2f} s"


def format_text(result: dict) -> str:
    """Return the figures as plain-text tables, the paper's beside ours."""
    out = ["Combinatorial diversity (section 4.3.1)", ""]
    out.append(
        _grid(
            ["figure", "paper", "ours"],
            [[r["figure"], f"{r['paper']:,}", f"{r['ours']:,}"] for r in result["combinations"]],
        )
    )
    t1 = result["table1"]
    out += ["", "Table 1: utility analysis (paper's scores, our weights and sums)", ""]
    rows = []
    for i, criterion in enumerate(t1["criteria"]):
        row = [criterion, f"{t1['weights']['ours'][i]:.2f}"]
        for c in range(3):
            paper_p, ours_p = t1["partial"]["paper"][c][i], t1["partial"]["ours"][c][i]
            row.append(f"{paper_p:.2f} / {ours_p:.2f}")
        rows.append(row)
    rows.append(
        ["total utility", ""]
        + [
            f"{p:.2f} / {o:.2f}"
            for p, o in zip(t1["totals"]["paper"], t1["totals"]["ours"], strict=True)
        ]
    )
    rows.append(
        ["ranking", ""]
        + [f"{p} / {o}" for p, o in zip(t1["ranking"]["paper"], t1["ranking"]["ours"], strict=True)]
    )
    levels = t1["module_levels"]
    rows.append(
        [f"modules per finger -> score ({levels['range'][0]:g}..{levels['range'][1]:g})", ""]
        + [
            f"{m}: {p} / {o}"
            for m, p, o in zip(
                levels["modules_per_finger"], levels["paper"], levels["ours"], strict=True
            )
        ]
    )
    out.append(
        _grid(
            ["criterion (paper / ours)", "weight", "config 1", "config 2", "config 3"],
            rows,
        )
    )
    out += ["", f"Table 2: counts and times, kit {TABLE2_KIT} (paper / ours)", ""]
    t2 = result["table2"]

    def pair(key, fmt):
        return [f"{fmt(r['paper'][key])} / {fmt(r['ours'][key])}" for r in t2]

    count = "{:,}".format
    rows = [
        ["gripper", *(r["gripper"] for r in t2)],
        ["grasp point determination time", *pair("grasp_point_determination_seconds", _s)],
        ["total no. of configurations", *pair("total_configurations", count)],
        ["  time", *pair("configurations_seconds", _s)],
        [
            "permitted by the gripper (ours)",
            *(f"- / {r['ours']['gripper_permitted_configurations']}" for r in t2),
        ],
        ["permitted no. (gripping the part)", *pair("permitted_configurations", count)],
        ["  time", *pair("permitted_seconds", _s)],
        ["total time", *pair("total_seconds", _s)],
        [
            "best configuration (ours)",
            *(
                f"{r['ours']['best']} ({r['ours']['best_utility']:.2f})"
                if r["ours"]["best"]
                else "none"
                for r in t2
            ),
        ],
    ]
    header = ["workpiece", *(f"{r['workpiece']} ({r['part']})" for r in t2)]
    out.append(_grid(header, rows))
    out += [""] + [f"Note: {note}." for note in result["table2_notes"]]
    m = result["machine"]
    out += [
        "",
        f"Paper's hardware: {m['paper']}.",
        f"This machine: {m['cpu']}, {m['cpu_count']} CPUs, {m['memory_gb']} GB RAM, {m['os']}, "
        f"Python {m['python']}, fingerplan {m['fingerplan']}.",
    ]
    return "\n".join(out)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON instead of tables")
    parser.add_argument("--out", metavar="FILE", help="also write the JSON to FILE")
    args = parser.parse_args(argv)
    result = reproduce()
    text = json.dumps(result, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    print(text if args.json else format_text(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
