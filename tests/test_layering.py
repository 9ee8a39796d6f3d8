"""The packages import one way: model <- geometry <- solvers (and physics) <- fingerplan.

``physics/`` (``fingerplan.physics``, MuJoCo) is a peer of ``solvers/``: it may import model
and geometry and is imported only by the front door. Third-party back ends stay where they
belong: FCL in ``geometry/collision.py``, OR-Tools and cvxpy in ``solvers/``, MuJoCo in
``physics/``.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

LAYERS = {"model": 0, "geometry": 1, "solvers": 2, "physics": 2, "front": 3}
"""A module may import a package of a lower layer, or its own package."""

BACKENDS = {
    "fcl": ("geometry/collision.py",),
    "ortools": ("solvers/",),
    "cvxpy": ("solvers/",),
    "mujoco": ("physics/",),
}


def _package(dotted: str) -> str:
    parts = dotted.split(".")
    if parts[0] != "fingerplan":
        return ""
    if len(parts) > 1 and parts[1] in LAYERS:
        return parts[1]
    return "front"


def _sources():
    for folder in ("model", "geometry", "solvers", "physics", "fingerplan"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            yield ("front" if folder == "fingerplan" else folder), path


def _imports(path: Path, package: str, root: Path = ROOT):
    """Yield (absolute module name, line) of every import in a file, relative ones resolved."""
    base = ["fingerplan"] + ([] if package == "front" else [package])
    relative = path.relative_to(root / ("fingerplan" if package == "front" else package))
    here = base + list(relative.parent.parts)
    tree = ast.parse(path.read_text(), str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                stem = here[: len(here) - (node.level - 1)]
                module = ".".join(stem + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            yield module, node.lineno
            for alias in node.names:  # "from fingerplan import geometry" names a package
                yield f"{module}.{alias.name}", node.lineno


SOURCES = list(_sources())
IDS = [str(p.relative_to(ROOT)) for _, p in SOURCES]


def test_every_package_is_seen():
    seen = {package for package, _ in SOURCES}
    assert {"model", "geometry", "solvers", "front"} <= seen
    assert len(SOURCES) > 40


def _against_the_layers(path: Path, package: str, root: Path = ROOT) -> list:
    wrong: dict = {}
    for module, line in _imports(path, package, root):
        target = _package(module)
        if target and target != package and LAYERS[target] >= LAYERS[package]:
            wrong.setdefault(line, f"{path.relative_to(root)}:{line} imports {module} ({target})")
    return list(wrong.values())


@pytest.mark.parametrize(("package", "path"), SOURCES, ids=IDS)
def test_imports_point_one_way(package, path):
    wrong = _against_the_layers(path, package)
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize(("package", "path"), SOURCES, ids=IDS)
def test_back_ends_stay_in_their_modules(package, path):
    rel = str(path.relative_to(ROOT))
    for module, line in _imports(path, package):
        top = module.split(".")[0]
        if top in BACKENDS:
            assert rel.startswith(BACKENDS[top]), f"{rel}:{line} imports {module}"


def test_the_rule_catches_wrong_imports(tmp_path):
    (tmp_path / "model").mkdir()
    (tmp_path / "solvers").mkdir()
    bad = tmp_path / "model" / "bad.py"
    bad.write_text("from fingerplan.geometry.mesh import load_part\nfrom .. import plan\n")
    peer = tmp_path / "solvers" / "peer.py"
    peer.write_text("def f():\n    from fingerplan.physics import simulate\n")
    fine = tmp_path / "solvers" / "fine.py"
    fine.write_text("from fingerplan.model import Settings\nfrom .cover import solve_cover\n")
    assert len(_against_the_layers(bad, "model", tmp_path)) == 2
    assert len(_against_the_layers(peer, "solvers", tmp_path)) == 1
    assert _against_the_layers(fine, "solvers", tmp_path) == []
