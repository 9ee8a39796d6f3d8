"""The typed records a plan is made of: parts, grips, configurations, objective, solver report.

A planning run returns a :class:`Plan`; everything in it is a frozen record with numbers in
mm, N, kg and s (arrays read-only). Nothing here is JSON: :mod:`fingerplan.plan` alone turns
these records into ``plan.json``, and rounds there.

An optional result that a later step adds to a part, a configuration or the plan (a
simulation verdict, fingertip inserts, setup times, stock and cost) is one more field with
default ``None`` on :class:`PartOutcome`, :class:`PlannedConfiguration` or :class:`Plan`,
its serialiser registered in :mod:`fingerplan.plan` and its check in
:mod:`fingerplan.check` (see ``docs/architecture.md``).
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from fingerplan.geometry.grasps import Contacts, Grasp
from fingerplan.geometry.kinematics import Chains, finger_boxes
from fingerplan.model import Configuration, Gripper, Kit, PartStatus, PlanStatus, Settings
from fingerplan.model.setup import Changeover, SetupTable
from fingerplan.model.utility import CRITERIA, Weights
from fingerplan.quality import GraspQuality

if TYPE_CHECKING:  # the records of physics, without importing MuJoCo with every plan
    from fingerplan.physics.records import PartSimulation

__all__ = [
    "PlacedGrasp",
    "Pad",
    "ModuleBox",
    "UtilityScores",
    "Grip",
    "PartOutcome",
    "PlannedConfiguration",
    "Objective",
    "StageReport",
    "SequenceModelReport",
    "SolverReport",
    "ParetoPoint",
    "ServedPart",
    "Insert",
    "InsertOutcome",
    "InsertDesign",
    "DesignPoint",
    "DesignReport",
    "Plan",
    "ConfigurationSetup",
    "PlanSetup",
    "StockItem",
    "Stock",
    "ScheduleRow",
    "ScheduleChangeover",
    "Schedule",
    "SetupFrontPoint",
    "SetupFront",
]


def _read_only(values, dtype=float) -> np.ndarray:
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


class _JsonFields:
    """Read access by plan.json key (``record["gap"]``, ``record.get("model")``).

    For code written against the plan's former dicts; the values are those plan.json holds.
    """

    __slots__ = ()

    def _json(self) -> dict:
        from fingerplan.plan import record_json

        return record_json(self)

    def __getitem__(self, key: str):
        return self._json()[key]

    def get(self, key: str, default=None):
        """Return the plan.json value of ``key``, or ``default``."""
        return self._json().get(key, default)


def _transform(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.asarray(points) @ matrix[:3, :3].T + matrix[:3, 3]


@dataclass(frozen=True, eq=False, slots=True)
class PlacedGrasp:
    """A grasp in the part file's own coordinates (mm), with its quality.

    Attributes
    ----------
    kind : {"flat", "line", "point", "insert"}
    points, normals : (2, 3) float
        Grasp points and the surface normals there (into the part), file frame.
    width : float
        Between the contact planes, mm.
    slide : float
        How far the pad was slid up from the grasp's own pad centre, mm (0 as found).
    contacts : Contacts
        The point contacts, file frame.
    torque_scale : float
        Largest distance from the centre of mass to the part, mm (torques are over it).
    quality : GraspQuality
        Epsilon bracket and holding check.
    method : {"region", "depth"}
        Found from flat regions and fitted primitives, or from the part's depth maps.
    inside : bool
        An inside grip: the pads face outwards and the jaws open to grip.
    bare_pads : mapping or None
        An insert grasp (kind ``"insert"``) only: where the bare pads would touch the
        part's extremes (``jaw_x``, ``pre_grasp_jaw_x``, mm), from which the insert grasp
        is placed, at ``height`` mm above the table with the grasp axis turned ``angle``
        degrees from the resting frame's x; ``points`` are those extremes.
    """

    kind: str
    points: np.ndarray
    normals: np.ndarray
    width: float
    slide: float
    contacts: Contacts
    torque_scale: float
    quality: GraspQuality
    method: str = "region"
    inside: bool = False
    bare_pads: Mapping[str, float] | None = None

    @classmethod
    def of(
        cls,
        grasp: Grasp,
        quality: GraspQuality,
        rest_to_file: np.ndarray,
        torque_scale: float,
        slide: float = 0.0,
    ) -> PlacedGrasp:
        """Carry a grasp found in the resting frame into the file frame."""
        rotation = rest_to_file[:3, :3]
        c = quality.contacts
        contacts = Contacts(
            points=_transform(rest_to_file, c.points),
            normals=np.asarray(c.normals) @ rotation.T,
            mu=c.mu,
            torsional_mu=c.torsional_mu,
            side=c.side,
        )
        return cls(
            kind=grasp.kind,
            points=_read_only(_transform(rest_to_file, grasp.points)),
            normals=_read_only(np.asarray(grasp.normals) @ rotation.T),
            width=float(grasp.width),
            slide=float(slide),
            contacts=contacts,
            torque_scale=float(torque_scale),
            quality=quality,
            method=str(grasp.method),
            inside=bool(grasp.inside),
        )


@dataclass(frozen=True, eq=False, slots=True)
class Pad:
    """A fingertip's active pad at the grasp, gripper frame G (mm)."""

    finger: str
    """``"right"`` or ``"left"``."""
    center: np.ndarray
    """(3,) float."""
    normal: tuple
    """Unit, axis-aligned, towards the other finger (away from it for an inside grip)."""


@dataclass(frozen=True, eq=False, slots=True)
class ModuleBox:
    """One module's envelope at the grasp, ``(xmin, xmax, ymin, ymax, zmin, zmax)`` in G, mm."""

    module: str
    box: np.ndarray


@dataclass(frozen=True, eq=False, slots=True)
class UtilityScores:
    """A part's utility in its configuration (paper Table 1).

    Attributes
    ----------
    scores : mapping
        Criterion (in :data:`~fingerplan.model.utility.CRITERIA` order) -> level 1..5.
    total : float
        Weighted sum.
    """

    scores: Mapping[str, int]
    total: float

    @classmethod
    def of(cls, levels, weights: Weights) -> UtilityScores:
        """Score a vector of levels in criteria order with the weights."""
        values = [int(v) for v in levels]
        total = float(weights.total(np.array(values)))
        return cls(dict(zip(CRITERIA, values, strict=True)), total)


@dataclass(frozen=True, eq=False, slots=True)
class Grip:
    """How a gripped part is held: everything plan.json says about it beyond its status.

    Attributes
    ----------
    mass : float
        kg.
    center_of_mass : (3,) float
        File frame, mm.
    pose : (4, 4) float
        File -> resting frame (the part on the table).
    grasp : PlacedGrasp
    part_to_gripper : (4, 4) float
        File (mm) -> gripper frame G at the grasp.
    jaw_x, pre_grasp_jaw_x : float
        Right jaw at the grasp and at the pre-grasp opening, mm.
    table_z : float
        The table plane in G, mm.
    pads : tuple of two Pad
        Right, then left.
    right, left : tuple of ModuleBox
        Every module of each finger at the grasp, in mounting order.
    utility : UtilityScores
    """

    mass: float
    center_of_mass: np.ndarray
    pose: np.ndarray
    grasp: PlacedGrasp
    part_to_gripper: np.ndarray
    jaw_x: float
    pre_grasp_jaw_x: float
    table_z: float
    pads: tuple
    right: tuple
    left: tuple
    utility: UtilityScores


@dataclass(frozen=True, eq=False, slots=True)
class StablePose:
    """Which stable resting pose a gripped part is presented in, when it was chosen.

    Attributes
    ----------
    index : int
        Its place among the part's stable poses, 0 the most stable (``stable_poses``).
    tilt_angle_deg : float
        Its tilt angle, degrees.
    probability : float
        Its quasi-static probability (trimesh's model).
    among : int
        How many of the part's most stable poses the plan chose among (1: given by number).
    """

    index: int
    tilt_angle_deg: float
    probability: float
    among: int


@dataclass(frozen=True, eq=False, slots=True)
class PartOutcome:
    """What the plan does with one part.

    Attributes
    ----------
    name, source : str
    status : PartStatus
        Gripped, ungrippable (loaded, but no configuration grips it) or failed (the input
        could not be used).
    reason : str
        Why it is not gripped, in one line.
    reasons : dict
        Refusals counted by step (``grasps``, ``configurations``, and each verifier's
        step, ``motion`` for collisions) and reason code.
    configuration : str or None
        Id of the configuration that grips it.
    warnings : tuple of str
    grip : Grip or None
        How it is held, for a gripped part.
    body : int or None
        Which separate body of its file the part is (``--split``), 0 first; None: the
        whole file.
    stable_pose : StablePose or None
        The stable pose it is presented in, when chosen among several or given by number.
    file_sha256 : str or None
        sha256 of the part's bytes as read (of the file, or of the bytes an in-memory part
        travelled as); ``""`` when they could not be read, None when not recorded.
    simulation : PartSimulation or None
        Its grasp simulated in MuJoCo (``Settings.simulate``), for a gripped part.
    """

    name: str
    source: str
    status: PartStatus
    reason: str = ""
    reasons: Mapping[str, Any] = field(default_factory=dict)
    configuration: str | None = None
    warnings: tuple = ()
    grip: Grip | None = None
    body: int | None = None
    stable_pose: StablePose | None = None
    file_sha256: str | None = None
    simulation: PartSimulation | None = None

    @property
    def data(self) -> dict:
        """The plan.json fields of a gripped part beyond name, status and reasons."""
        from fingerplan.plan import grip_json

        return {} if self.grip is None else grip_json(self.grip)

    def to_dict(self) -> dict:
        """Return the part's entry of ``plan.json``."""
        from fingerplan.plan import part_json

        return part_json(self)


@dataclass(frozen=True, eq=False, slots=True)
class PlannedConfiguration:
    """One configuration of the plan and the parts it serves.

    Attributes
    ----------
    id : str
        ``K1``, ``K2``... in setup order.
    configuration : Configuration
    chain : int
        Index into the plan's chains.
    parts : tuple of str
    changes_from_previous : int or None
        Module mountings and removals from the configuration before (None for the first).
    pad_offset : (3,) float
        The right pad's centre relative to the jaw, mm.
    setup : ConfigurationSetup or None
        Its setup times, where the kit has a setup table.
    """

    id: str
    configuration: Configuration
    chain: int
    parts: tuple
    changes_from_previous: int | None
    pad_offset: np.ndarray | None = None
    setup: ConfigurationSetup | None = None

    def to_dict(self, chains: Chains | None = None) -> dict:
        """Return the configuration's entry of ``plan.json``."""
        from fingerplan.plan import configuration_json

        return configuration_json(self, chains)


@dataclass(frozen=True, eq=False, slots=True)
class Objective(_JsonFields):
    """The plan's objective values (utility on the paper's 1..5 scale, summed over parts).

    Attributes
    ----------
    gripped, configurations : int
    utility : float
    mean_utility : float or None
        Per gripped part.
    module_changes : int
        Over the setup order.
    bound : float or None
        Proven upper bound on the utility at this number of configurations (None where
        parts were added to the pad cover with inserts: that step is not bounded).
    gap : float or None
        ``(bound - utility) / bound``.
    """

    gripped: int
    configurations: int
    utility: float
    mean_utility: float | None
    module_changes: int
    bound: float | None
    gap: float | None


_STAGE_KEYS = ("stage", "status", "objective", "bound", "iterations", "seconds")


@dataclass(frozen=True, eq=False, slots=True)
class StageReport(_JsonFields):
    """One solve stage of the cover: its status, objective, bound, solves and seconds.

    ``extra`` keeps any further number the solver reports, so that it reaches plan.json.
    """

    stage: str
    status: PlanStatus
    objective: float | None
    bound: float | None
    iterations: int
    seconds: float
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, record: Mapping) -> StageReport:
        """Read the solver's stage record."""
        return cls(
            stage=record["stage"],
            status=PlanStatus(record["status"]),
            objective=record.get("objective"),
            bound=record.get("bound"),
            iterations=record.get("iterations", 0),
            seconds=record.get("seconds", 0.0),
            extra={k: v for k, v in record.items() if k not in _STAGE_KEYS},
        )


@dataclass(frozen=True, eq=False, slots=True)
class SequenceModelReport(_JsonFields):
    """How the sequence model went (kits beyond enumeration).

    Attributes
    ----------
    status : PlanStatus or None
        Of the K-slot solve (None when it did not run).
    slots : int
        K.
    greedy_configurations : int
        Configurations of the greedy pass that sized K.
    iterations, cuts : int or None
        Solves and no-goods of the K-slot model.
    oracle_calls : int
        Exact verdicts asked for.
    utility, bound : float or None
        The K-slot model's own utility and bound.
    variables, constraints : int or None
        Model size.
    pool : int
        Distinct sequences proposed, over which the final selection is exact.
    """

    status: PlanStatus | None
    slots: int
    greedy_configurations: int
    iterations: int | None
    cuts: int | None
    oracle_calls: int
    utility: float | None
    bound: float | None
    variables: int | None
    constraints: int | None
    pool: int


@dataclass(frozen=True, eq=False, slots=True)
class SolverReport(_JsonFields):
    """How the plan was found.

    Attributes
    ----------
    stages : tuple of StageReport
    oracle_calls, cuts : int
        Verdicts asked of the verifiers, and candidates cut by them.
    candidates : int
        Cover candidates (part, grasp variant, configuration).
    sequences : int
        Configurations the candidates could use.
    sequence_model : SequenceModelReport or None
        Set when the configurations were decided by the sequence model.
    """

    stages: tuple
    oracle_calls: int
    cuts: int
    candidates: int
    sequences: int
    sequence_model: SequenceModelReport | None = None

    @property
    def model(self) -> str:
        """``"sequence"`` or ``"enumerate"``: how the configurations were found."""
        return "enumerate" if self.sequence_model is None else "sequence"


@dataclass(frozen=True, eq=False, slots=True)
class ParetoPoint(_JsonFields):
    """The best plan with at most ``configurations`` configurations.

    ``used``, ``gripped`` and ``utility`` are None for a point left unsolved; ``extra``
    keeps any further number the solver reports.
    """

    configurations: int
    status: PlanStatus
    used: int | None = None
    gripped: int | None = None
    utility: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def of(cls, record: Mapping) -> ParetoPoint:
        """Read the solver's Pareto record."""
        known = ("configurations", "status", "used", "gripped", "utility")
        return cls(
            configurations=record["configurations"],
            status=PlanStatus(record["status"]),
            used=record.get("used"),
            gripped=record.get("gripped"),
            utility=record.get("utility"),
            extra={k: v for k, v in record.items() if k not in known},
        )


@dataclass(frozen=True, eq=False, slots=True)
class ServedPart:
    """How one finger's insert holds one part it serves.

    Attributes
    ----------
    part : str
    tip_to_gripper : (4, 4) float
        The fingertip's frame A in G at the part's insert grasp (the STL's pose).
    insert_to_gripper : (4, 4) float
        The insert frame I in G there.
    jaw_x, pre_grasp_jaw_x : float
        The right jaw at the insert grasp and at its pre-grasp opening, mm.
    depth : float
        How deep the part sits in each insert, mm.
    contact_area : float
        On this finger's insert, mm^2.
    contact_points, contact_normals : (k, 3) float
        The contacts rated on this finger (normals into the part), in G.
    quality : GraspQuality
        Of the insert grasp (both fingers' contacts).
    """

    part: str
    tip_to_gripper: np.ndarray
    insert_to_gripper: np.ndarray
    jaw_x: float
    pre_grasp_jaw_x: float
    depth: float
    contact_area: float
    contact_points: np.ndarray
    contact_normals: np.ndarray
    quality: GraspQuality


@dataclass(frozen=True, eq=False, slots=True)
class Insert:
    """One finger's insert of a configuration, serving one or more parts.

    Attributes
    ----------
    id : str
        ``"K1-1-right"``: configuration, pair number, finger.
    pair : str
        ``"K1-1"``; the right and left insert of a pair serve the same parts.
    configuration : str
    finger : {"right", "left"}
    mesh : trimesh.Trimesh
        Watertight, in the fingertip's frame A, mm.
    volume : float
        mm^3.
    mass : float
        kg.
    insert_to_tip : (4, 4) float
        The insert frame I in A.
    parts : tuple of str
    served : tuple of ServedPart
    file : str
        The STL's name, once written.
    """

    id: str
    pair: str
    configuration: str
    finger: str
    mesh: Any
    volume: float
    mass: float
    insert_to_tip: np.ndarray
    parts: tuple
    served: tuple
    file: str = ""


@dataclass(frozen=True, eq=False, slots=True)
class InsertOutcome:
    """Whether a gripped part is held by an insert or keeps its pads, and why.

    Attributes
    ----------
    status : {"insert", "pads"}
    configuration : str
    pair : str or None
        The insert pair that holds it.
    reason : str
        Why it keeps its pads (no insert could be made, or it was not asked for).
    """

    status: str
    configuration: str
    pair: str | None
    reason: str


@dataclass(frozen=True, eq=False, slots=True)
class InsertDesign:
    """The fingertip inserts of a plan, and the parts that keep their pads.

    Attributes
    ----------
    inserts : tuple of Insert
    parts : Mapping of str to InsertOutcome
        Every part the inserts were designed for.
    groups : Mapping of str to dict
        ``{configuration: {"pairs": n, "proven": bool}}``: insert pairs per configuration,
        and whether that count is proven the least.
    seconds : float
    """

    inserts: tuple
    parts: Mapping[str, InsertOutcome]
    groups: Mapping[str, dict]
    seconds: float

    @property
    def pairs(self) -> int:
        """Insert pairs over all configurations."""
        return sum(int(g["pairs"]) for g in self.groups.values())


@dataclass(frozen=True, eq=False, slots=True)
class DesignPoint:
    """A kit of a design space and what its plan achieves.

    Attributes
    ----------
    counts : dict
        Count per finger of each module type of the space (0 where the kit has none).
    cost : float
        One finger set, base and tip included where priced (the kit holds two sets).
    gripped, configurations : int
    utility : float
        Summed over the gripped parts (1..5 each), as the planner scores the kit.
    status : PlanStatus
        ``OPTIMAL`` when this point is proven over the space (for a front: given its
        constraint), ``FEASIBLE`` when verified but not proven.
    front : str
        ``""`` for the design itself, else the front (``cost_configurations``,
        ``cost_utility``) the point is on.
    limit : int or float or None
        The point's constraint: at most this many configurations, or at most this cost.
    configuration_labels : tuple of str
        The configurations of its plan.
    """

    counts: Mapping[str, int]
    cost: float
    gripped: int
    configurations: int
    utility: float
    status: PlanStatus
    front: str = ""
    limit: float | None = None
    configuration_labels: tuple = ()


@dataclass(frozen=True, eq=False, slots=True)
class DesignReport:
    """What kit design found: the designed kit, over which space, proven how far.

    Attributes
    ----------
    status : PlanStatus
        ``OPTIMAL``: no kit of the space is better (every stage proven, the optimum within
        the enumerated cost, gripped and configurations at their bounds); ``FEASIBLE``:
        verified, not proven (``notes`` say why, ``bounds`` how far it may be off).
    space : dict
        The design space (:meth:`~fingerplan.design_space.DesignSpace.to_dict`).
    design : DesignPoint
        The designed kit, as the design model found it.
    start : DesignPoint
        The starting kit, planned as it is.
    bounds : dict
        ``gripped_at_most``, ``configurations_at_least`` (relaxations over the whole
        space), ``exact_up_to_cost`` (every kit of at most this cost is modelled exactly).
    objective : str
        ``lexicographic`` or the weights.
    fronts : tuple of DesignPoint
    stages : tuple of dict
        Per stage: name, status, value, bound, iterations, seconds.
    solver : dict
        Universe size, candidates, oracle calls, cuts, spans refined.
    notes : tuple of str
    currency : str
    seconds : dict
    """

    status: PlanStatus
    space: Mapping[str, Any]
    design: DesignPoint
    start: DesignPoint
    bounds: Mapping[str, Any]
    objective: str
    fronts: tuple = ()
    stages: tuple = ()
    solver: Mapping[str, Any] = field(default_factory=dict)
    notes: tuple = ()
    currency: str = ""
    seconds: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False, slots=True)
class Plan:
    """A family plan: configurations, what each part uses, and how it was found.

    Attributes
    ----------
    kit, gripper, settings
    chains : Chains
        The configurations the plan's configurations index.
    configurations : tuple of PlannedConfiguration
        In setup order.
    parts : tuple of PartOutcome
        In input order.
    status : PlanStatus
        ``OPTIMAL`` only when every stage was proven.
    objective : Objective
    solver : SolverReport
    pareto : tuple of ParetoPoint
    timings : dict
        Seconds per step.
    interrupted : bool
        True when the run was stopped early and this is the best plan found so far.
    scenes : dict
        Data to draw each gripped part in its configuration (see :meth:`scene`).
    inserts : InsertDesign or None
        The fingertip inserts designed for the plan's parts (``--inserts``).
    setup : PlanSetup or None
        Setup times over the setup order, where the kit has a setup table.
    setup_front : SetupFront or None
        Best utility against setup time.
    stock : Stock or None
        The modules to hold for the plan's configurations, and their cost.
    schedule : Schedule or None
        A production schedule's changeovers and times.
    design : DesignReport or None
        For the plan of a designed kit: the design it comes from (``fingerplan
        kit-design``).
    """

    kit: Kit
    gripper: Gripper
    settings: Settings
    chains: Chains
    configurations: tuple
    parts: tuple
    status: PlanStatus
    objective: Objective
    solver: SolverReport
    pareto: tuple
    timings: Mapping[str, float]
    interrupted: bool = False
    scenes: Mapping[str, Any] = field(default_factory=dict)
    inserts: InsertDesign | None = None
    # Shop floor: optional results (see the records at the end of this module).
    setup: PlanSetup | None = None
    setup_front: SetupFront | None = None
    stock: Stock | None = None
    schedule: Schedule | None = None
    design: DesignReport | None = None

    @property
    def gripped(self) -> int:
        """Number of parts gripped."""
        return sum(p.status == PartStatus.GRIPPED for p in self.parts)

    def configuration(self, config_id: str) -> PlannedConfiguration:
        """Return a configuration by id (``"K1"``...)."""
        for c in self.configurations:
            if c.id == config_id:
                return c
        known = ", ".join(c.id for c in self.configurations) or "none"
        raise KeyError(f"no configuration {config_id!r}; the plan has {known}")

    def to_dict(self, timings: bool = True) -> dict:
        """Return the plan as the JSON-ready dict of ``plan.json``.

        Parameters
        ----------
        timings : bool
            Include wall times (leave out to compare plans byte for byte).
        """
        from fingerplan.plan import plan_dict

        return plan_dict(self, timings)

    def to_json(self, timings: bool = True) -> str:
        """Return ``plan.json`` as text (sorted keys, stable across runs)."""
        from fingerplan.plan import plan_json

        return plan_json(self.to_dict(timings))

    def summary(self) -> dict:
        """Return the counts of a one-line summary."""
        return {
            "parts": len(self.parts),
            "gripped": self.gripped,
            "configurations": len(self.configurations),
            "utility": round(self.objective.utility, 6),
            "status": self.status,
        }

    def scene(self, config_id: str | None = None, part: str | None = None):
        """Return a trimesh Scene of a configuration gripping one of its parts.

        Parameters
        ----------
        config_id : str, optional
            Default: the first configuration.
        part : str, optional
            Name of a part it serves; default: the largest.
        """
        from fingerplan.geometry.scene import configuration_scene

        if not self.configurations:
            raise KeyError("the plan has no configuration")
        config = self.configuration(config_id or self.configurations[0].id)
        names = list(config.parts)
        if part is not None and part not in names:
            raise KeyError(f"{config.id} does not grip {part!r}; it grips {', '.join(names)}")
        if part is None and names:
            # The largest part it grips shows the configuration best.
            def size(n):
                view = self.scenes.get(n)
                return 0.0 if view is None else float(np.ptp(view["vertices"], axis=0).max())

            part = max(names, key=size)
        view = self.scenes.get(part) if part is not None else None
        one = self.chains.subset([config.chain])
        jaw = view["jaw_x"] if view else self.gripper.jaw_open_x
        right = finger_boxes(one, jaw)[0]
        left = finger_boxes(one, jaw, "left")[0]
        labels = [*config.configuration.right_modules, *[""] * len(right)]
        return configuration_scene(
            right,
            left,
            int(one.tip_slot[0]),
            self.gripper.housing,
            None if view is None else view["vertices"],
            None if view is None else view["faces"],
            None if view is None else view["table_z"],
            labels=labels,
        )

    def _repr_html_(self) -> str:
        rows = []
        for c in self.configurations:
            rows.append(
                f"<tr><td>{html.escape(c.id)}</td><td><code>"
                f"{html.escape(c.configuration.label)}</code></td>"
                f"<td>{html.escape(', '.join(c.parts))}</td></tr>"
            )
        missed = [p for p in self.parts if p.status != PartStatus.GRIPPED]
        for p in missed:
            rows.append(
                f"<tr><td>&ndash;</td><td><i>{html.escape(str(p.status))}</i></td>"
                f"<td>{html.escape(p.name)}: {html.escape(p.reason)}</td></tr>"
            )
        s = self.summary()
        head = (
            f"<p><b>fingerplan plan</b>: {s['gripped']}/{s['parts']} parts gripped with "
            f"{s['configurations']} configuration(s) on {html.escape(self.gripper.name)} "
            f"(kit {html.escape(self.kit.name)}), total utility {s['utility']}, "
            f"{html.escape(str(s['status']))}</p>"
        )
        return (
            head
            + "<table><thead><tr><th>id</th><th>right finger</th><th>parts</th></tr></thead>"
            + "<tbody>"
            + "".join(rows)
            + "</tbody></table>"
        )

    def __repr__(self) -> str:
        s = self.summary()
        return (
            f"Plan({s['gripped']}/{s['parts']} parts gripped, {s['configurations']} "
            f"configurations, utility {s['utility']}, {s['status']})"
        )


# -- shop floor: setup times, stock and cost, schedules ---------------------------------------


@dataclass(frozen=True, eq=False, slots=True)
class ConfigurationSetup:
    """A configuration's setup: built on the bare adapters, and changed over to.

    Attributes
    ----------
    build : Changeover
        Every module of both fingers mounted on the gripper adapters.
    changeover : Changeover or None
        From the configuration before it in the setup order (None for the first).
    previous : str or None
        The id of that configuration.
    """

    build: Changeover
    changeover: Changeover | None = None
    previous: str | None = None


@dataclass(frozen=True, eq=False, slots=True)
class PlanSetup:
    """Setup time of a plan over its setup order.

    Attributes
    ----------
    table : SetupTable
        The MTM blocks and operations the times come from.
    seconds, tmu : float
        Every changeover along the setup order, summed.
    changeovers : int
    exact : bool
        The setup order is proven least (Held-Karp) rather than greedy.
    """

    table: SetupTable
    seconds: float
    tmu: float
    changeovers: int
    exact: bool


@dataclass(frozen=True, eq=False, slots=True)
class StockItem:
    """How many pieces of one module the plan needs (the most any one configuration uses).

    Attributes
    ----------
    module : str
        A module, the base or the tip.
    right, left : int
        On each finger.
    total : int
        On both fingers of one configuration together.
    kit : int
        The kit's count per finger.
    price : float or None
        Of one piece, where the kit gives it.
    """

    module: str
    right: int
    left: int
    total: int
    kit: int
    price: float | None = None

    @property
    def enough(self) -> bool:
        """Whether the kit's count covers each finger."""
        return self.right <= self.kit and self.left <= self.kit


@dataclass(frozen=True, eq=False, slots=True)
class Stock:
    """The modules to hold for every configuration of a plan, and what they cost.

    Attributes
    ----------
    items : tuple of StockItem
        The base, the modules in catalog order, the tip (those the plan uses).
    currency : str
    cost : float or None
        Sum of ``total * price`` over the items with a price; None where the kit has none.
    unpriced : tuple of str
        Items without a price, when the kit prices others.
    """

    items: tuple
    currency: str = ""
    cost: float | None = None
    unpriced: tuple = ()


@dataclass(frozen=True, eq=False, slots=True)
class ScheduleRow:
    """One lot of a production schedule.

    Attributes
    ----------
    part : str
    lot : int
        Pieces.
    line : int
        Its line in the schedule file.
    configuration : str or None
        The plan's configuration that grips the part (None: not gripped, skipped).
    cycle_seconds : float or None
        The jaw's closing time per piece: the gripper's closing time scaled by the travel
        from the pre-grasp opening to the grasp over the stroke.
    """

    part: str
    lot: int
    line: int
    configuration: str | None = None
    cycle_seconds: float | None = None


@dataclass(frozen=True, eq=False, slots=True)
class ScheduleChangeover:
    """A changeover a schedule needs: before row ``row``, from one configuration to another."""

    row: int
    source: str
    target: str
    changeover: Changeover


@dataclass(frozen=True, eq=False, slots=True)
class Schedule:
    """A production schedule run with the plan's configurations.

    Attributes
    ----------
    file : str
    ordered : bool
        Produced in the file's order (else reordered for the least setup time).
    rows : tuple of ScheduleRow
        In production order (not gripped parts included, with no configuration).
    changeovers : tuple of ScheduleChangeover
    first : str or None
        The configuration set up first.
    build_seconds : float
        Building it on the bare adapters.
    setup_seconds : float
        Every changeover, summed.
    gripping_seconds : float
        ``lot * cycle_seconds`` summed over the rows gripped.
    exact : bool
        For a reordered schedule: its order is proven least (Held-Karp).
    """

    file: str
    ordered: bool
    rows: tuple
    changeovers: tuple
    first: str | None
    build_seconds: float
    setup_seconds: float
    gripping_seconds: float
    exact: bool = True


@dataclass(frozen=True, eq=False, slots=True)
class SetupFrontPoint:
    """A plan on the front of utility against setup time.

    Attributes
    ----------
    setup_seconds : float
        Its changeovers over its best setup order.
    gripped : int
    utility : float
    configurations : tuple of tuple of str
        Its configurations' right fingers, base to tip, in setup order.
    status : PlanStatus
        OPTIMAL where the solver proved no plan with at most this setup time is better.
    plan : bool
        This point is the plan itself.
    """

    setup_seconds: float
    gripped: int
    utility: float
    configurations: tuple
    status: PlanStatus
    plan: bool = False


@dataclass(frozen=True, eq=False, slots=True)
class SetupFront:
    """The front of utility against setup time.

    Attributes
    ----------
    points : tuple of SetupFrontPoint
        By rising setup time.
    complete : bool
        Every point proven and none left out (down to a plan without changeovers, or no
        plan quicker); False when a time limit cut it short.
    """

    points: tuple
    complete: bool
