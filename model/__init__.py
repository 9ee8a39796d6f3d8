"""Domain records and the catalog of kits and grippers (``fingerplan.model``).

The names below are imported on first use (a module ``__getattr__``), so that importing a
light part of the package, such as the command line's parser, does not load numpy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from .catalog import DEFAULT_GRIPPER, DEFAULT_KIT, list_catalog, load_gripper, load_kit
    from .constants import GRAVITY, TOLERANCES, Tolerances
    from .errors import CatalogError, FingerplanError, InputError, SolverError
    from .records import Configuration, Fingertip, Gripper, InsertSpec, Kit, Module
    from .sequences import EMPTY, SequenceSet, count_sequences, enumerate_sequences
    from .settings import Settings
    from .status import GraspStatus, PartStatus, PlanStatus
    from .utility import Weights

_WHERE = {
    "DEFAULT_GRIPPER": "catalog",
    "DEFAULT_KIT": "catalog",
    "list_catalog": "catalog",
    "load_gripper": "catalog",
    "load_kit": "catalog",
    "GRAVITY": "constants",
    "TOLERANCES": "constants",
    "Tolerances": "constants",
    "CatalogError": "errors",
    "FingerplanError": "errors",
    "InputError": "errors",
    "SolverError": "errors",
    "Configuration": "records",
    "Fingertip": "records",
    "Gripper": "records",
    "InsertSpec": "records",
    "Kit": "records",
    "Module": "records",
    "EMPTY": "sequences",
    "SequenceSet": "sequences",
    "count_sequences": "sequences",
    "enumerate_sequences": "sequences",
    "Settings": "settings",
    "GraspStatus": "status",
    "PartStatus": "status",
    "PlanStatus": "status",
    "Weights": "utility",
}

__all__ = [
    "CatalogError",
    "Configuration",
    "DEFAULT_GRIPPER",
    "DEFAULT_KIT",
    "EMPTY",
    "FingerplanError",
    "Fingertip",
    "GRAVITY",
    "GraspStatus",
    "Gripper",
    "InputError",
    "InsertSpec",
    "Kit",
    "Module",
    "PartStatus",
    "PlanStatus",
    "SequenceSet",
    "Settings",
    "SolverError",
    "TOLERANCES",
    "Tolerances",
    "Weights",
    "count_sequences",
    "enumerate_sequences",
    "list_catalog",
    "load_gripper",
    "load_kit",
]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list:
    return sorted(set(globals()) | set(_WHERE))
