import json
import signal
import subprocess
import sys
import time

import pytest

from fingerplan.check import check_plan
from fingerplan.geometry.spectrum import random_family, write_spectrum


@pytest.mark.slow
def test_ctrl_c_writes_the_best_plan_so_far(tmp_path):
    # 200 parts: the per-part stage runs long enough to be interrupted (the optimiser
    # proves the whole front in a second or two, too short to aim at).
    files = write_spectrum(tmp_path / "parts")
    for name, mesh in random_family(165, 7).items():
        files.append(tmp_path / "parts" / f"{name}.stl")
        mesh.export(files[-1], file_type="stl")
    out = tmp_path / "out"
    run = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fingerplan.cli",
            "plan",
            *map(str, files),
            "--out",
            str(out),
            "--no-render",
            "--time-limit",
            "300",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(6)  # the parts are being prepared
    run.send_signal(signal.SIGINT)
    stdout, stderr = run.communicate(timeout=120)
    assert run.returncode == 1, stderr
    assert "Traceback" not in stderr
    plan = json.loads((out / "plan.json").read_text())
    assert plan["interrupted"] is True
    assert "gap" in plan["objective"]
    assert len(plan["parts"]) == len(files)
    assert check_plan(plan) == []
    assert (out / "report.html").is_file()
    assert not list(out.glob(".*.tmp"))
