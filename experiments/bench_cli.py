"""How fast the command line answers: ``fingerplan --help`` and light commands, as JSON.

Target: ``fingerplan --help`` in under 0.3 s. Each command runs as a fresh process (the
installed entry point beside this Python), several times; the median and the best are
reported, with how long the bare interpreter takes to start for comparison, and whether
numpy was loaded (it should not be for ``--help``).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

from machine import machine

RUNS = 9
BIN = Path(sys.executable).parent


def timed(command: list, runs: int = RUNS) -> dict:
    seconds = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        seconds.append(time.perf_counter() - start)
    return {
        "median_s": round(statistics.median(seconds), 4),
        "best_s": round(min(seconds), 4),
        "runs": runs,
    }


def loads_numpy(code: str) -> bool:
    probe = f"import sys; {code}; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True)
    return out.stdout.strip() == "True"


def main() -> None:
    fingerplan = str(BIN / "fingerplan")
    help_code = (
        "import contextlib, io; from fingerplan.cli import main; "
        "f = io.StringIO(); c = contextlib.redirect_stdout(f); c.__enter__(); main(['--help'])"
    )
    results = {
        "python_startup": timed([sys.executable, "-c", "pass"]),
        "fingerplan_help": timed([fingerplan, "--help"]),
        "fingerplan_plan_help": timed([fingerplan, "plan", "--help"]),
        "fingerplan_catalog": timed([fingerplan, "catalog", "--json"], runs=5),
        "import_fingerplan": timed([sys.executable, "-c", "import fingerplan"]),
        "help_loads_numpy": loads_numpy(help_code),
        "import_loads_numpy": loads_numpy("import fingerplan"),
    }
    print(
        json.dumps(
            {
                "benchmark": "cli",
                "target": {"fingerplan_help_s": 0.3},
                "results": results,
                "machine": machine(),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
