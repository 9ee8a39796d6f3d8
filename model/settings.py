"""Run settings: every tunable of a planning run in one frozen record.

Command-line flags override the defaults; the resolved settings are saved with every result
so any result can be reproduced.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from .errors import InputError
from .utility import DEFAULT_WEIGHTS, Weights

__all__ = ["DESIGN_TIME_LIMIT", "GRIPS", "INSERT_MODES", "SIMULATE", "Settings", "UNITS_TO_MM"]

UNITS_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4}

INSERT_MODES = ("never", "where-needed", "always")
"""When a plan gets fingertip inserts shaped to its parts (``Settings.inserts``)."""

GRIPS = ("outside", "inside", "both")
"""Grips a run may plan: outside (the paper's), inside (pads facing outwards), or both."""

SIMULATE = ("off", "verify", "reject")
"""What a plan does with physics: nothing; simulate the final plan's grasps; also cut the
candidates whose nominal simulation does not hold."""

DESIGN_TIME_LIMIT = 300.0
"""Seconds for a whole kit design (``fingerplan kit-design``), unless given."""


@dataclass(frozen=True, eq=False, slots=True)
class Settings:
    """Settings of a planning run (mm, N, kg, s).

    Attributes
    ----------
    units : str
        Unit of the part files: mm, cm, m or in.
    density : float
        g/cm^3, for the mass from the volume (aluminium by default).
    mu : float
        Coulomb friction between pad and part.
    safety : float
        Factor on the part's weight the grasp must resist in every direction.
    top_grasps : int
        Grasps kept per part after ranking.
    pre_grasp_margin : float
        Clearance of the pads from the part at the pre-grasp opening, mm.
    table_clearance : float
        Gap between the fingertip and the table at the grasp, mm.
    housing_clearance : float
        Gap between the part's top and the gripper housing, mm.
    contact_tolerance : float
        Depth by which the pads may touch the part's surface without counting as a
        collision (tessellation noise), mm; a pad touches the part wherever the part's
        surface comes within it of the pad's plane.
    grip : str
        ``"outside"`` (pads pressing inwards on the part, the paper's grasps), ``"inside"``
        (pads pressing outwards between inner walls, jaws opening to grip) or ``"both"``.
    poses : int
        The family cover chooses, per part, among this many of its most stable resting
        poses (1: the most stable, as the paper).
    part_clearance : float
        Gap every finger face other than the pads keeps to the part, at the grasp and
        through the descent and the closing, mm: no grasp may rest on a fingertip's end
        face or side.
    soft_contact_radius : float
        Radius of the patch a pad flattens onto a line or point contact, mm; it sets those
        contacts' torsional friction ``(3 pi / 16) mu a`` (a Hertzian disc). The default,
        0.25 mm, is the Hertzian patch of a hard pad on an aluminium part at about 100 N
        (0.24 mm for aluminium on aluminium, less at smaller forces); an elastomer pad
        flattens to 1 mm or more. How much a point resists twisting is the least certain
        number of the holding check, so the default errs towards less torsion: more force.
    torsional_mu : float or None
        Torsional friction of line and point contacts, mm (largest moment about the
        normal per newton of normal force); ``None``: from ``soft_contact_radius``.
    weights : Weights
        Utility weights.
    max_configs : int or None
        Upper bound on the number of configurations of a family plan.
    time_limit : float
        Seconds for the family optimiser.
    workers : int
        CP-SAT search workers.
    seed : int
        Seed of every random choice, the solver's included.
    max_faces : int
        A part mesh with more faces is simplified to this many for the geometry checks
        (the measured error is reported with the part's repairs).
    max_load_faces : int
        A part mesh with more faces is refused before it is parsed (memory cap).
    inserts : {"never", "where-needed", "always"}
        Fingertip inserts shaped to the parts: never (the pads alone, as in the paper),
        where the pads hold a part weakly (see ``insert_margin``), or for every
        configuration's parts.
    insert_margin : float
        With ``where-needed``, a part gets an insert when its pad grasp needs more than this
        share of the gripper's largest force.
    simulate : {"off", "verify", "reject"}
        ``verify``: every gripped part of the final plan is simulated in MuJoCo through the
        standard cases (its ``simulation`` in plan.json and the report); ``reject``: also
        a lazy verifier cuts every candidate whose nominal simulation slips or drops, so
        the plan holds only grasps that hold; ``off``: neither (plan.json's ``settings``
        then leaves the key out, as before it existed).
    """

    units: str = "mm"
    density: float = 2.7
    mu: float = 0.3
    safety: float = 2.0
    top_grasps: int = 10
    pre_grasp_margin: float = 5.0
    table_clearance: float = 1.0
    housing_clearance: float = 1.0
    contact_tolerance: float = 0.1
    grip: str = "outside"
    poses: int = 1
    part_clearance: float = 0.5
    soft_contact_radius: float = 0.25
    torsional_mu: float | None = None
    weights: Weights = field(default_factory=lambda: Weights(dict(DEFAULT_WEIGHTS)))
    max_configs: int | None = None
    time_limit: float = 60.0
    workers: int = 2
    seed: int = 0
    max_faces: int = 200_000
    max_load_faces: int = 5_000_000
    inserts: str = "never"
    insert_margin: float = 0.5
    simulate: str = "off"

    def __post_init__(self):
        if self.units not in UNITS_TO_MM:
            raise InputError(
                f"units must be one of {', '.join(UNITS_TO_MM)}, got {self.units!r}", "units"
            )
        for name in (
            "density",
            "mu",
            "safety",
            "pre_grasp_margin",
            "table_clearance",
            "housing_clearance",
            "part_clearance",
            "soft_contact_radius",
            "time_limit",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"{name} must be a number, got {value!r}", name)
            positive = name in ("density", "time_limit")
            if not math.isfinite(value) or value < 0 or (value == 0 and positive):
                kind = "positive" if positive else "non-negative"
                raise InputError(f"{name} must be a finite {kind} number, got {value!r}", name)
        if (
            isinstance(self.contact_tolerance, bool)
            or not isinstance(self.contact_tolerance, (int, float))
            or self.contact_tolerance < 0
            or not math.isfinite(self.contact_tolerance)
        ):
            raise InputError("contact_tolerance must be >= 0", "contact_tolerance")
        if self.grip not in GRIPS:
            raise InputError(f"grip must be one of {', '.join(GRIPS)}, got {self.grip!r}", "grip")
        if self.torsional_mu is not None and (
            isinstance(self.torsional_mu, bool)
            or not isinstance(self.torsional_mu, (int, float))
            or not math.isfinite(self.torsional_mu)
            or self.torsional_mu < 0
        ):
            raise InputError(
                "torsional_mu must be a finite number >= 0 (mm), or None to derive it from "
                f"soft_contact_radius, got {self.torsional_mu!r}",
                "torsional_mu",
            )
        for name, low in (
            ("top_grasps", 1),
            ("poses", 1),
            ("workers", 1),
            ("seed", 0),
            ("max_faces", 4),
            ("max_load_faces", 4),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise InputError(f"{name} must be an integer >= {low}, got {value!r}", name)
        if self.max_configs is not None and (
            not isinstance(self.max_configs, int) or self.max_configs < 1
        ):
            raise InputError(
                f"max_configs must be an integer >= 1, got {self.max_configs!r}", "max_configs"
            )
        if self.inserts not in INSERT_MODES:
            raise InputError(
                f"inserts must be one of {', '.join(INSERT_MODES)}, got {self.inserts!r}",
                "inserts",
            )
        margin = self.insert_margin
        if (
            isinstance(margin, bool)
            or not isinstance(margin, (int, float))
            or not (0 < margin <= 1)
        ):
            raise InputError(
                f"insert_margin must be a number in (0, 1], got {margin!r}", "insert_margin"
            )
        if not isinstance(self.weights, Weights):
            object.__setattr__(self, "weights", Weights(self.weights))
        if self.simulate not in SIMULATE:
            raise InputError(
                f"simulate must be one of {', '.join(SIMULATE)}, got {self.simulate!r}",
                "simulate",
            )

    @property
    def scale(self) -> float:
        """Factor from the part files' unit to mm."""
        return UNITS_TO_MM[self.units]

    def replace(self, **changes) -> Settings:
        """Return a copy with some settings changed (validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """Return the settings as a JSON-ready dict.

        Without inserts (``inserts="never"``) the insert settings are left out, so is
        ``poses`` at 1, and without simulation (``simulate="off"``) ``simulate``, so that
        such a plan's settings read as they did before these settings existed.
        """
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["weights"] = dict(self.weights.values)
        if self.inserts == "never":
            del out["inserts"], out["insert_margin"]
        if self.poses == 1:
            del out["poses"]
        if self.simulate == "off":
            del out["simulate"]  # plans without physics read as they always have
        return out
