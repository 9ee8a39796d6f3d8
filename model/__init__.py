"""Domain records and the catalog of kits and grippers (``fingerplan.model``)."""

from .catalog import DEFAULT_GRIPPER, DEFAULT_KIT, list_catalog, load_gripper, load_kit
from .constants import GRAVITY, TOLERANCES, Tolerances
from .errors import CatalogError, FingerplanError, InputError, SolverError
from .records import Configuration, Fingertip, Gripper, InsertSpec, Kit, Module
from .sequences import EMPTY, SequenceSet, count_sequences, enumerate_sequences
from .settings import Settings
from .status import GraspStatus, PartStatus, PlanStatus
from .utility import Weights

__all__ = [
    "CatalogError",
    "DEFAULT_GRIPPER",
    "DEFAULT_KIT",
    "GRAVITY",
    "GraspStatus",
    "PartStatus",
    "PlanStatus",
    "TOLERANCES",
    "Tolerances",
    "Configuration",
    "EMPTY",
    "FingerplanError",
    "Fingertip",
    "Gripper",
    "InputError",
    "InsertSpec",
    "Kit",
    "Module",
    "SequenceSet",
    "Settings",
    "SolverError",
    "Weights",
    "count_sequences",
    "enumerate_sequences",
    "list_catalog",
    "load_gripper",
    "load_kit",
]
