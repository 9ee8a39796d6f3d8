"""Run mypy on the package as it is imported: ``fingerplan`` with ``model/``, ``geometry/``...

The source tree maps ``fingerplan.model`` to ``model/`` and so on (``package-dir`` in
pyproject.toml), which mypy cannot follow; so a tree of symbolic links with the installed
layout is built under ``build/typecheck`` and checked, and the paths mypy reports are
written back as the source tree's. Settings are in ``[tool.mypy]`` of pyproject.toml.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TREE = ROOT / "build" / "typecheck"
SUBPACKAGES = ("model", "geometry", "solvers", "physics")


def build_tree() -> Path:
    """Link the package into ``build/typecheck/fingerplan``; return that folder."""
    shutil.rmtree(TREE, ignore_errors=True)
    package = TREE / "fingerplan"
    package.mkdir(parents=True)
    for entry in (ROOT / "fingerplan").iterdir():
        if entry.name != "__pycache__":
            (package / entry.name).symlink_to(entry)
    for name in SUBPACKAGES:
        if (ROOT / name).is_dir():
            (package / name).symlink_to(ROOT / name)
    return package


def main() -> int:
    """Type-check the package; return mypy's exit status."""
    from mypy import api

    package = build_tree()
    stdout, stderr, status = api.run(
        ["--config-file", str(ROOT / "pyproject.toml"), str(package.relative_to(ROOT))]
    )
    prefix = str(package.relative_to(ROOT)) + "/"
    for name in SUBPACKAGES:
        stdout = stdout.replace(f"{prefix}{name}/", f"{name}/")
    sys.stdout.write(stdout.replace(prefix, "fingerplan/"))
    sys.stderr.write(stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
