"""The command line reads well: quick help, and tables that keep every name whole."""

import subprocess
import sys

from fingerplan.cli import main
from fingerplan.model import list_catalog


def test_help_loads_neither_numpy_nor_the_planner():
    probe = (
        "import contextlib, io, sys\n"
        "from fingerplan.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
        "    code = main(['--help'])\n"
        "assert code == 0 and 'plan' in out.getvalue(), out.getvalue()\n"
        "heavy = [m for m in ('numpy', 'fingerplan.planner', 'ortools') if m in sys.modules]\n"
        "print(heavy)\n"
    )
    run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "[]"


def test_the_package_still_answers_by_name():
    import fingerplan as fp

    assert callable(fp.plan_family) and fp.Settings().time_limit > 0
    assert "plan_family" in dir(fp)


def test_piped_tables_are_not_cut(capsys):
    assert main(["catalog"]) == 0
    out = capsys.readouterr().out
    for entry in list_catalog()["kits"].values():
        # The whole description, on one line, however long.
        assert entry["description"] in out
    assert "…" not in out
    assert max(len(line) for line in out.splitlines()) > 80


def test_subcommand_help_still_lists_its_options(capsys):
    assert main(["plan", "--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--setup", "--schedule", "--reorder", "--pdf", "--setup-front", "--kit"):
        assert option in out
