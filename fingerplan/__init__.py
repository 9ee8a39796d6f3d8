"""fingerplan: configure two-finger gripper fingers from a modular construction kit.

The front door for notebooks::

    import fingerplan as fp
    plan = fp.plan_family(parts, "schunk-egl-90", "wbk-paper")
    plan                      # an HTML table in Jupyter
    plan.scene("K1")          # a trimesh Scene
    plan.to_json()            # plan.json

The names are imported on first use (a module ``__getattr__``): ``import fingerplan`` and
the command line's ``--help`` load neither numpy nor the planner.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:  # pragma: no cover
    from fingerplan.api import configurations, find_part_grasps, plan_family, plan_part
    from fingerplan.model import Settings, Weights, list_catalog, load_gripper, load_kit

_WHERE = {
    "configurations": "fingerplan.api",
    "find_part_grasps": "fingerplan.api",
    "plan_family": "fingerplan.api",
    "plan_part": "fingerplan.api",
    "Settings": "fingerplan.model",
    "Weights": "fingerplan.model",
    "list_catalog": "fingerplan.model",
    "load_gripper": "fingerplan.model",
    "load_kit": "fingerplan.model",
}

__all__ = [
    "Settings",
    "Weights",
    "configurations",
    "find_part_grasps",
    "list_catalog",
    "load_gripper",
    "load_kit",
    "plan_family",
    "plan_part",
]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list:
    return sorted(set(globals()) | set(_WHERE))
