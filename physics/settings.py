"""Settings of a grasp simulation: the contact model, the motion, and the verdict's thresholds.

Lengths in mm, times in s, accelerations in mm/s^2 unless a name says otherwise (MuJoCo's own
parameters, ``solref`` and ``solimp``, keep MuJoCo's units: s and m). Why each value:

* **Elliptic cones, condim 4** (``cone``, ``condim``): the friction cone
  ``||f_t|| <= mu f_n`` exactly as the holding program states it, plus torsional friction
  about the contact normal sharing the same budget (``(f_t / mu)^2 + (tau / mu_t)^2 <=
  f_n^2``), which a point or line contact of a real pad has and the holding program's soft
  contacts model. No rolling friction (condim 6): a rigid pad resists no rolling.
* **noslip** (``noslip_iterations``): MuJoCo's contacts are soft, and so is its friction:
  without the noslip post-processing a part held well inside its friction cone still creeps
  at a speed proportional to the load. The noslip pass solves the friction forces again
  without that softness, so a part that holds does not creep and one that slips does.
* **impratio** 1: with noslip the friction needs no extra stiffness.
* **solref** ``(0.001 s, 1)`` and **solimp** ``(0.9999, 0.9999, ...)``: a contact time
  constant of two time steps (the stability limit), critically damped, at MuJoCo's
  stiffest impedance from first touch. MuJoCo scales a contact's softness by the inverse
  mass it moves, so a squeeze that is huge for the part's mass (600 N on a 0.2 g part)
  sinks the pads into it: with MuJoCo's default impedance (0.9 .. 0.95) a 6 mm sphere sank
  3 mm; with these settings the spectrum's lightest parts sink at most 0.05 mm at 600 N and
  the others less than 0.01 mm.
* **ccd_tolerance** 1e-10 m: MuJoCo's convex collider (GJK/EPA, for every pair but the
  analytic ones: meshes, cylinders and the beds' ellipsoids) resolves a penetration only to
  this tolerance, by default 1e-6 m. The tiles of a pad's bed are 0.04 mm thick and press
  0.1 to 5 um into the part; at 1 um the collider gave some of their contacts the normal of
  the tile's far side, pulling the part into the pad. Where two of the part's geoms
  overlap at a tile (a fitted cylinder and a convex piece reaching past it, as a keyed
  shaft's), a reversed contact on one and a true one on the other pinch the tile between
  them with forces many times the gripping force, whose friction held the keyed shafts at
  1.5 to 8 % of their required force. At 1e-10 m no contact of the beds is reversed there
  and the keyed shafts' thresholds are within 1.5 % of it.
* **Time step** 0.5 ms, implicit-in-velocity integration (``implicitfast``), Newton solver.
* **Validation** (``tests/physics/test_validation.py``), a 30 mm aluminium cube gripped at
  its faces: it holds at 100 N and drops at 0.1 N (mu 0.3), and the threshold gripping
  force under its weight W found by bisection is W / mu within the bisection's 0.5 % at
  mu 0.3 and 0.6 and 2 % at mu 0.15; under the plan's load cases (twice the weight along
  +-x, +-y, +-z) it is the plan's ``required_force`` within 0.5 %. The same threshold at a
  0.25 ms time step; 4.8 % high without noslip (creep), 1.6 % high with pyramidal cones.
* **Jaws**: each jaw is force-driven with half the gripping force (the gripping force is the
  sum of the jaw forces, as in :mod:`fingerplan.solvers.holding`) and coupled to the other
  by an equality constraint (parallel grippers move their jaws synchronously), so the sum of
  the two pads' normal forces is the gripping force, as in the holding program. The jaw's
  inertia (drive and finger) is ``F / 2 / jaw_acceleration`` and its damping
  ``F / 2 / closing_speed``, so that every force closes at the same speed: the closing
  dynamics do not depend on the force being tested.
* **Thresholds**: a part **holds** when, after the jaws have closed, it moves less than
  ``slip_mm`` and turns less than ``slip_deg`` relative to the fingertips through the lift,
  every acceleration and the hold, and both pads still touch it; it **drops** when it moves
  more than ``drop_mm`` or a pad loses it; in between it **slips**.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from fingerplan.geometry.grasps import LINE_SAMPLES
from fingerplan.model.constants import GRAVITY

__all__ = ["PAD_BEDS", "PhysicsSettings", "Thresholds"]

PAD_BEDS = ("winkler", "rigid")
"""How a pad presses on the part (see :class:`PhysicsSettings`)."""

LEGACY = {"pad_bed": "rigid", "ccd_tolerance": 1e-6}
"""Settings a record written before they existed was simulated with (each on its own)."""

G_MM = GRAVITY * 1000.0
"""Standard gravity, mm/s^2 (:data:`~fingerplan.model.constants.GRAVITY` in mm)."""


@dataclass(frozen=True, eq=False, slots=True)
class Thresholds:
    """When a simulated grasp holds, slips or drops.

    A grasp fails by sliding on: under a load it cannot carry the part keeps moving, and
    the nearer the load is to the limit the slower. A part that settles -- a pad's bed
    giving, the part turning a little until its contacts carry the load -- comes to rest
    and holds. So a part **holds** when, at the end of every sustained load and of the
    hold, no point of its grasp (contact points and centre of mass) moves faster than
    ``rest_mm_s`` relative to the fingertips, it moved at most ``slip_mm`` and turned at most
    ``slip_deg`` since the jaws closed, and both pads still touch it; it **drops** when it
    moved more than ``drop_mm`` or a pad lost it; in between it **slips**. A part short of
    its threshold by a share ``s`` of the load slides at about ``s * 2 m/s`` at the end of
    the dwell, so 5 mm/s is a quarter of a percent of the load.

    Attributes
    ----------
    slip_mm : float
        Largest translation of the part relative to the fingertips that still holds, mm.
    slip_deg : float
        Largest rotation that still holds, degrees.
    drop_mm : float
        A translation beyond this (or a pad losing contact) is a drop, mm.
    rest_mm_s : float or None
        Fastest a held part may still move at the end of a load, mm/s; ``None``: the
        speed is not judged (records from before it was measured, whose limits were 0.5 mm
        and 2 degrees).
    """

    slip_mm: float = 2.0
    slip_deg: float = 5.0
    drop_mm: float = 5.0
    rest_mm_s: float | None = 5.0

    def __post_init__(self):
        for name in ("slip_mm", "slip_deg", "drop_mm", "rest_mm_s"):
            value = getattr(self, name)
            if name == "rest_mm_s" and value is None:
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.drop_mm < self.slip_mm:
            raise ValueError("drop_mm must be at least slip_mm")

    @classmethod
    def from_dict(cls, data: dict) -> Thresholds:
        """Return the thresholds of a record (:meth:`to_dict`); unknown keys are refused.

        A record without ``rest_mm_s`` was judged by displacement alone.
        """
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown thresholds {sorted(unknown)}")
        return cls(**{"rest_mm_s": None, **data})

    def verdict(
        self, slip_mm: float, slip_deg: float, pads_touch: bool, rest_mm_s: float | None = None
    ) -> str:
        """Return ``"holds"``, ``"slips"`` or ``"drops"`` for measured slip and contact.

        ``rest_mm_s`` is the fastest the part still moved at the end of a load (required
        unless the thresholds judge no speed; NaN when it was not measured).
        """
        if not (math.isfinite(slip_mm) and math.isfinite(slip_deg)):
            return "drops"
        if slip_mm > self.drop_mm or not pads_touch:
            return "drops"
        if slip_mm > self.slip_mm or slip_deg > self.slip_deg:
            return "slips"
        if self.rest_mm_s is not None:
            if rest_mm_s is None or not math.isfinite(rest_mm_s) or rest_mm_s > self.rest_mm_s:
                return "slips"
        return "holds"

    def to_dict(self) -> dict:
        """Return the thresholds for plan.json."""
        out = asdict(self)
        if self.rest_mm_s is None:
            del out["rest_mm_s"]
        return out


@dataclass(frozen=True, eq=False, slots=True)
class PhysicsSettings:
    """Contact model and motion of a grasp simulation (see the module docstring for why).

    Attributes
    ----------
    timestep : float
        s.
    cone : str
        ``"elliptic"`` or ``"pyramidal"``.
    condim : int
        3 (sliding), 4 (and torsion) or 6 (and rolling).
    solref : (2,) float
        MuJoCo's contact time constant (s) and damping ratio.
    solimp : (5,) float
        MuJoCo's impedance ``dmin, dmax, width (m), midpoint, power``.
    impratio : float
    noslip_iterations : int
    iterations : int
        Newton iterations per step at most.
    tolerance : float
    integrator : str
        ``"implicitfast"``, ``"implicit"`` or ``"euler"``.
    closing_speed : float
        Free closing speed of each jaw, mm/s.
    jaw_acceleration : float
        Acceleration of a free jaw under its force, mm/s^2 (sets the jaw's inertia).
    descent_clearance : float
        The part starts this far below the fingertips, mm.
    descent_acceleration : float
        Peak acceleration of the descent, mm/s^2 (below g, so the part stays on the table).
    lift : float
        How far the table drops away after closing, mm.
    extra_g : float
        The extra acceleration of the shake phases, in g.
    ramp, dwell : float
        Each acceleration rises over ``ramp``, stays ``dwell`` and falls over ``ramp``, s.
    settle, hold : float
        Rest before the descent and hold at the end, s.
    max_close_time : float
        Closing ends when the jaws stop, or after this, s.
    max_part_speed : float
        A part faster than this, mm/s, means the simulation went unstable.
    torsion_floor : float
        Torsional friction of contacts the plan gives none (flat contacts, whose patch
        resists torsion through its several contact points), mm.
    pad_bed : str
        ``"winkler"``: the pads of line grasps are rigid plates on a uniform elastic
        layer, modelled as tiles on springs (see :func:`.model.pad_bed`); ``"rigid"``: one
        rigid box per pad, whose contacts share the squeeze as MuJoCo's solver decides
        (the model of simulations recorded before the bed existed).
    bed_strips : int
        Tiles along a line contact (the holding check's samples of a line,
        :data:`fingerplan.geometry.grasps.LINE_SAMPLES`).
    bed_deflection : float
        How far a pad's bed gives under half the case's gripping force, mm.
    bed_gap : float
        The rigid pad behind a bed is set back by this from its face, mm.
    bed_crown : float
        Each tile is a flat ellipsoid this thick, its pole on the pad's face, so that it
        touches the line at one point, its piece's midpoint, mm.
    ccd_tolerance : float
        Tolerance of MuJoCo's convex collision detection, m (MuJoCo's own parameter and
        unit; its default, 1e-6, is the model of records written before this setting).
    """

    timestep: float = 0.0005
    cone: str = "elliptic"
    condim: int = 4
    solref: tuple = (0.001, 1.0)
    solimp: tuple = (0.9999, 0.9999, 0.001, 0.5, 2.0)
    impratio: float = 1.0
    noslip_iterations: int = 10
    iterations: int = 100
    tolerance: float = 1e-10
    integrator: str = "implicitfast"
    closing_speed: float = 100.0
    jaw_acceleration: float = 20_000.0
    descent_clearance: float = 2.0
    descent_acceleration: float = 5_000.0
    lift: float = 10.0
    extra_g: float = 1.0
    ramp: float = 0.03
    dwell: float = 0.08
    settle: float = 0.03
    hold: float = 0.12
    max_close_time: float = 1.0
    max_part_speed: float = 20_000.0
    torsion_floor: float = 0.01
    pad_bed: str = "winkler"
    bed_strips: int = LINE_SAMPLES
    bed_deflection: float = 0.01
    bed_gap: float = 0.05
    bed_crown: float = 0.02
    ccd_tolerance: float = 1e-10

    def __post_init__(self):
        positive = (
            "timestep", "impratio", "tolerance", "closing_speed", "jaw_acceleration",
            "descent_acceleration", "lift", "ramp", "dwell", "settle", "hold",
            "max_close_time", "max_part_speed", "torsion_floor", "bed_deflection", "bed_gap",
            "bed_crown", "ccd_tolerance",
        )  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        if self.condim not in (3, 4, 6):
            raise ValueError(f"condim must be 3, 4 or 6, got {self.condim!r}")
        if self.pad_bed not in PAD_BEDS:
            raise ValueError(f"pad_bed must be one of {', '.join(PAD_BEDS)}, got {self.pad_bed!r}")
        strips = self.bed_strips
        if not (isinstance(strips, int) and not isinstance(strips, bool) and strips >= 1):
            raise ValueError(f"bed_strips must be a positive integer, got {strips!r}")
        if self.integrator not in ("implicitfast", "implicit", "euler"):
            raise ValueError(f"unknown integrator {self.integrator!r}")
        if self.solref[0] < 2 * self.timestep:
            raise ValueError("solref's time constant must be at least two time steps")
        if self.extra_g < 0 or self.descent_clearance < 0 or self.noslip_iterations < 0:
            raise ValueError("extra_g, descent_clearance and noslip_iterations must be >= 0")
        object.__setattr__(self, "solref", tuple(float(v) for v in self.solref))
        object.__setattr__(self, "solimp", tuple(float(v) for v in self.solimp))

    def to_dict(self) -> dict:
        """Return the settings for plan.json."""
        out = asdict(self)
        out["solref"] = list(self.solref)
        out["solimp"] = list(self.solimp)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> PhysicsSettings:
        """Return settings from :meth:`to_dict`'s output (unknown keys are refused)."""
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown physics settings {sorted(unknown)}")
        # A record from before a setting existed was simulated with its LEGACY value (before
        # the pads' elastic bed, rigid pads; before ccd_tolerance, MuJoCo's default).
        values = {**LEGACY, **data}
        for key in ("solref", "solimp"):
            if key in values:
                values[key] = tuple(values[key])
        return cls(**values)
