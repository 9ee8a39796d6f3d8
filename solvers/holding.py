"""Holding check of a grasp: a conic program over friction cones (cvxpy + Clarabel).

Works on contact arrays (see :mod:`fingerplan.solvers.contacts`): points and inward normals
``(m, 3)`` in mm, friction ``mu (m,)``, soft-finger torsion ``torsional_mu (m,)`` in mm,
the pad of each contact ``side (m,)`` and the centre of mass ``(3,)`` in mm, plus the
part's mass in kg.

Force optimisation (Boyd and Wegbreit 2007). Contact ``i`` carries a normal force ``f_n``,
a tangential force ``f_t = (f_1, f_2)`` and a moment ``tau`` about its normal. The grasp
map ``G`` sends the stacked contact forces ``x`` to the wrench on the part about its centre
of mass. For each load case ``w`` the least total normal force that resists it is::

    F(w) = min { sum f_n : G x = -w, x admissible }.

The contact model (``HOLDING_MODEL``, the default; both choices can be changed):

* **Normal forces of rigid pads** (``normals="rigid-pad"``). The contacts of a parallel
  grasp belong to two pads, each a rigid plate pressed by one jaw. Its contacts' normal
  forces are not free: the part and the pads are rigid and the contacts give way alike, so
  the forces follow the part's rigid motion (:func:`~fingerplan.solvers.contacts.
  pad_distribution`)::

      f_n,i = sigma_k + s_k g . q_i   >= 0        (contact i on pad k, s_0 = 1, s_1 = -1)

  one level per pad and one in-plane gradient, opposite on the two pads. A pad can press
  one end of a line harder only if the other pad presses the other end harder, so for a
  moment about the jaw axis the two ends of a line always carry the same total: the
  program can no longer put the whole squeeze on the end that resists best, which a free
  normal force per contact (``normals="free"``, any ``f_n >= 0``) allowed.
* **One friction budget for sliding and twisting** (``cone="elliptic"``)::

      (f_1 / mu)^2 + (f_2 / mu)^2 + (tau / torsional_mu)^2 <= f_n^2

  the elliptic approximation of a contact patch's limit surface (Howe and Cutkosky 1996;
  MuJoCo's elliptic cone with ``condim = 4``): a patch that twists at its limit can slide
  no more. ``cone="separate"`` bounds them independently, ``||f_t|| <= mu f_n`` and
  ``|tau| <= torsional_mu f_n`` (the soft-finger model of Murray, Li and Sastry), which lets
  a contact use its full friction twice.

The program works on normalised friction components ``f'_j = f_j / mu`` and ``tau' = tau /
torsional_mu`` (``mu`` and ``torsional_mu`` go into the grasp map), so every cone is the
same, ``||(f'_1, f'_2, tau')|| <= f_n``, with no parameter in it. By homogeneity of the
cones ``F(w) = ||w|| / t*`` with::

    t* = max { t : G x = -t w / ||w||, sum f_n <= 1, x admissible },

which is always feasible (``x = 0, t = 0``) and bounded; ``t* = 0`` means the grasp cannot
resist ``w`` at any force. The load cases are the part's weight times a safety factor with
gravity along each of ``+x, -x, +y, -y, +z, -z`` of the contacts' frame, each plus the
d'Alembert force of a given acceleration ``a`` of the part: ``w_d = safety m (g e_d - a)``
(no moment: both act at the centre of mass).

Force closure (Murray, Li and Sastry, Prop. 5.4): ``G`` has rank 6 over the force
components the contacts can carry and an internal force lies strictly inside the cones,
tested by::

    s* = max { s : G x = 0, sum f_n <= 1, x admissible, mu (f_n - ||f'||) >= s }

(``||f'||`` the cone's norm; with separate cones both bounds) with ``s* > 1e-6``, in
newtons per newton of total normal force.

The six load cases and the closure test are independent blocks of ONE conic program
(maximising the sum of the ``t`` and ``s`` maximises each), built once per slot count and
model with every grasp-dependent number a ``cp.Parameter`` (DPP), so cvxpy compiles it
once and every later grasp only updates parameter values. Unused contact slots get zero
grasp-map columns and no normal force. A grasp without soft contacts is solved by a
program without the moments ``tau`` (``torsion=False``): smaller cones, the same optimum.

Gripping force. For a parallel gripper the pads press along the jaw axis, so the total
normal force is the sum of the two jaw forces, which is how gripper datasheets state the
gripping force (SCHUNK: the arithmetic sum of the individual jaw forces; a rating given
per jaw must be doubled before it is passed as ``max_force_N``). The grasp needs
``required_force = max_d F(w_d)`` of gripping force, i.e. ``required_force / 2`` per jaw, and
holds when it is force closure and ``required_force <= max_force_N``. A gripper that squeezes
harder than required still holds: a force-closure grasp absorbs the excess as internal
force.

Which contacts a grasp presses is the caller's choice. The planner passes the pads'
elastic beds, sampled (:meth:`fingerplan.geometry.grasps.Grasp.holding_contacts`: a line
at the midpoints of 8 equal pieces, each weighted by its share, ``weight``), so that a
line's squeeze acts where a rigid pad on a uniform elastic layer puts it (its two ends
alone would lever a moment better than any real contact); a flat patch is pressed at the
corners of its contact polygon, onto any edge of which a stiff pad can tip.

Checked against closed forms (``tests/solvers/test_holding_cases.py``: a line with the
centre of mass off its middle or beyond its end, lumped at its ends or sampled, a flanged
part, two points resisting a moment by torsion alone, a flat grasp far from the centre of
mass, at its corners or on its bed, cells pressing by their area) and against MuJoCo
(:mod:`fingerplan.physics`, whose pads press through beds of tiles at the same samples;
``experiments/bench_holding.py``).
"""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from fingerplan.model import InputError
from fingerplan.model.constants import GRAVITY, TOLERANCES

from .contacts import ContactSet, pad_distribution, pad_sides, wrench_basis

__all__ = [
    "CONE_MODELS",
    "DIRECTIONS",
    "HOLDING_MODEL",
    "NORMAL_MODELS",
    "HoldResult",
    "HoldingCheck",
    "HoldingProblem",
    "build_holding_problem",
    "check_forces",
    "holding_check",
    "load_wrenches",
]

logger = logging.getLogger(__name__)

DIRECTIONS = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Gravity directions of the six load cases, in the frame the contacts are given in."""

NORMAL_MODELS = ("rigid-pad", "free")
"""How the normal forces of the contacts may be distributed (see the module docstring)."""

CONE_MODELS = ("elliptic", "separate")
"""How sliding and twisting share a contact's friction (see the module docstring)."""

HOLDING_MODEL = ("rigid-pad", "elliptic")
"""The default model: normal forces of rigid pads, one elliptic friction budget."""

CLOSURE_TOL = TOLERANCES.closure
"""Least internal-force margin (N per N of total normal force) that counts as closure."""

PAD_COLUMNS = 4
"""Normal-force unknowns of two rigid pads: a level per pad and an in-plane gradient."""

_BLOCKS = 7  # six load cases and the force-closure test
# t* below this (wrench per N of normal force): the load is not resisted
_RESIST_TOL = TOLERANCES.resist
_MARGIN_CAP = 10.0  # bounds s when no contact limits it
# Bounds the pad gradient (per unit of the scaled basis, against a total normal force of 1)
# where the contacts do not spread and the gradient changes nothing; never active otherwise.
_GRADIENT_CAP = 1e3
_ACCEPTED = {cp.OPTIMAL: "optimal", cp.OPTIMAL_INACCURATE: "optimal_inaccurate"}
_FAILED = {
    cp.INFEASIBLE: "infeasible",
    cp.INFEASIBLE_INACCURATE: "infeasible_inaccurate",
    cp.UNBOUNDED: "unbounded",
    cp.UNBOUNDED_INACCURATE: "unbounded_inaccurate",
    cp.USER_LIMIT: "iteration_limit",
}


@dataclass(frozen=True, eq=False, slots=True)
class HoldResult:
    """Whether a grasp holds the part, and with how much gripping force.

    Attributes
    ----------
    holds : bool
        Force closure, every load case resisted and ``required_force <= max_force_N``.
    force_closure : bool
        Grasp map of rank 6 and an internal force strictly inside the cones.
    closure_margin : float
        ``s*`` of the closure test, N per N of total normal force (0 if none).
    required_force : float
        Least gripping force (sum of the jaw forces) that resists every load case, N;
        ``inf`` if some load case cannot be resisted.
    direction_forces : (6,) float
        Least total normal force per load case, N, in the order of :data:`DIRECTIONS`.
    status : str
        ``"optimal"``, ``"optimal_inaccurate"`` (accepted, flagged), ``"infeasible"``,
        ``"unbounded"``, ``"iteration_limit"``, their ``_inaccurate`` forms, or
        ``"solver_error"``.
    reason : str
        Why the grasp does not hold, in words; ``""`` when it holds.
    seconds : float
        Wall time of the check.
    contact_forces : (m, 4) float
        Contact forces of the worst load case at the required force: ``f_n, f_1, f_2`` in N
        along the normal and :func:`~fingerplan.solvers.contacts.tangent_basis` tangents,
        and ``tau`` in N mm; zeros when no load case is resisted.
    worst_direction : int
        Index into :data:`DIRECTIONS` of the load case needing the most force.
    model : str
        ``"<normals>/<cone>"``, e.g. ``"rigid-pad/elliptic"``.
    """

    holds: bool
    force_closure: bool
    closure_margin: float
    required_force: float
    direction_forces: np.ndarray
    status: str
    reason: str
    seconds: float
    contact_forces: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    worst_direction: int = 0
    model: str = "/".join(HOLDING_MODEL)

    def __post_init__(self):
        for name in ("direction_forces", "contact_forces"):
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)


@dataclass(frozen=True, eq=False, slots=True)
class HoldingProblem:
    """The holding program for up to ``max_contacts`` contacts, unsolved.

    Attributes
    ----------
    max_contacts : int
        Contact slots M.
    torsion : bool
        Whether contacts may carry a moment about their normal (soft contacts).
    normals : str
        ``"rigid-pad"`` or ``"free"`` (see :data:`NORMAL_MODELS`).
    cone : str
        ``"elliptic"`` or ``"separate"`` (see :data:`CONE_MODELS`).
    problem : cp.Problem
        The DPP problem.
    wrenches : cp.Parameter (6, n + cM + 6)
        ``[G | W]``: the grasp map, then the six unit load wrenches. Its columns are the
        wrenches (N and N mm divided by a length) of the normal-force unknowns (``n = 4``
        for rigid pads: :func:`~fingerplan.solvers.contacts.pad_distribution` mapped
        through the normals; ``n = M`` unit normal forces when free), of the normalised
        friction components ``f'_1 = f_1 / mu`` and ``f'_2`` of the M slots and (with
        torsion) of ``tau' = tau / torsional_mu``; ``c`` is 3 with torsion, else 2.
    distribution : cp.Parameter (M, 4) or None
        Rigid pads: the slots' normal forces per unknown (zero rows for unused slots).
    margin : cp.Parameter (M,), nonneg
        Weight of the closure margin ``s`` in each slot's cone: ``1 / mu`` for a used slot
        (1 if ``mu = 0``), 0 for an unused one.
    forces : cp.Variable (n + cM, 7)
        Per block the normal-force unknowns, then the stacked ``f'_1, f'_2`` and ``tau'``.
    resisted : cp.Variable (6,)
        ``t`` per load case: wrench resisted per newton of total normal force.
    closure : cp.Variable ()
        ``s``, the internal-force margin.
    """

    max_contacts: int
    torsion: bool
    normals: str
    cone: str
    problem: cp.Problem
    wrenches: cp.Parameter
    distribution: cp.Parameter | None
    margin: cp.Parameter
    forces: cp.Variable
    resisted: cp.Variable
    closure: cp.Variable

    @property
    def normal_unknowns(self) -> int:
        """Normal-force unknowns per block: 4 for rigid pads, one per slot when free."""
        return PAD_COLUMNS if self.normals == "rigid-pad" else self.max_contacts


def _check_model(normals: str, cone: str) -> None:
    if normals not in NORMAL_MODELS:
        raise InputError(f"normals must be one of {', '.join(NORMAL_MODELS)}, got {normals!r}")
    if cone not in CONE_MODELS:
        raise InputError(f"cone must be one of {', '.join(CONE_MODELS)}, got {cone!r}")


def build_holding_problem(
    max_contacts: int,
    torsion: bool = True,
    *,
    normals: str = HOLDING_MODEL[0],
    cone: str = HOLDING_MODEL[1],
) -> HoldingProblem:
    """Build the holding program for up to ``max_contacts`` contacts.

    .. math::

        max   sum_d t_d + s        over forces x_b (b = 1..7), t (6,), s
        s.t.  G x_d + t_d w_d = 0                       d = 1..6  (load cases, |w_d| = 1)
              G x_7 = 0                                           (internal force)
              f_n = D z  (rigid pads)  or  f_n free
              ||(f'_1, f'_2, tau')_i|| <= f_n,i - s m_i     every block and contact
              f_n >= 0,  sum_i f_n,i <= 1,  s <= 10

    for blocks ``b = 1..7`` (six load cases, then the closure test), ``m`` non-zero only in
    block 7; with ``cone="separate"`` the cone is split into ``||(f'_1, f'_2)|| <= f_n - s m``
    and ``|tau'| <= f_n - s m``.

    Parameters
    ----------
    max_contacts : int
        Contact slots M; a grasp with fewer contacts leaves slots unused.
    torsion : bool
        With the moments ``tau`` of soft contacts; without, ``tau = 0`` is left out of the
        program rather than bounded.
    normals : {"rigid-pad", "free"}
        How normal forces may be distributed over the contacts.
    cone : {"elliptic", "separate"}
        How sliding and twisting share the friction.

    Returns
    -------
    HoldingProblem
    """
    if max_contacts < 1:
        raise InputError(f"max_contacts must be at least 1, got {max_contacts!r}")
    _check_model(normals, cone)
    m, k = max_contacts, _BLOCKS
    rigid = normals == "rigid-pad"
    n = PAD_COLUMNS if rigid else m
    c = _friction_components(torsion)
    wrenches = cp.Parameter((6, n + c * m + 6), name="wrenches")
    # Rigid pads: the slots' normal forces per unknown, and in the last row their sum.
    distribution = cp.Parameter((m + 1, PAD_COLUMNS), name="distribution") if rigid else None
    margin = cp.Parameter(m, nonneg=True, name="margin")
    grasp_map, loads = wrenches[:, : n + c * m], wrenches[:, n + c * m :]
    forces = cp.Variable((n + c * m, k), name="forces")
    resisted = cp.Variable(6, name="resisted")
    closure = cp.Variable(name="closure")
    unknowns = forces[:n]
    normal = distribution[:m] @ unknowns if rigid else unknowns
    total = distribution[m] @ unknowns if rigid else cp.sum(unknowns, axis=0)
    friction = [forces[n + j * m : n + (j + 1) * m] for j in range(c)]
    # The closure margin s enters block 7 only.
    bound = cp.hstack(
        [normal[:, :6], cp.reshape(normal[:, 6] - closure * margin, (m, 1), order="F")]
    )
    bound = cp.vec(bound, order="F")
    constraints = [
        # Each load case is balanced by the contact forces, scaled by t.
        grasp_map @ forces[:, :6] + loads @ cp.diag(resisted) == 0,
        # The closure block is an internal force.
        grasp_map @ forces[:, 6] == 0,
        # At most unit total normal force per block. (Contacts push: f_n >= 0 follows from
        # the cones, f_n >= ||f'|| in blocks 1-6 and f_n >= s m with s* >= 0 in block 7.)
        total <= 1,
        closure <= _MARGIN_CAP,
    ]
    if rigid:
        # Where the contacts do not spread, the gradient is idle: keep it bounded.
        constraints.append(cp.norm(cp.vec(unknowns[2:], order="F")) <= _GRADIENT_CAP)
    stacked = [cp.vec(f, order="F") for f in friction]
    if cone == "elliptic" or not torsion:
        # One budget: (f1 / mu)^2 + (f2 / mu)^2 + (tau / torsional_mu)^2 <= f_n^2.
        constraints.append(cp.SOC(bound, cp.vstack(stacked), axis=0))
    else:
        # Sliding and twisting bounded one by one.
        constraints.append(cp.SOC(bound, cp.vstack(stacked[:2]), axis=0))
        constraints.append(cp.SOC(bound, cp.reshape(stacked[2], (1, k * m), order="F"), axis=0))
    problem = cp.Problem(cp.Maximize(cp.sum(resisted) + closure), constraints)
    return HoldingProblem(
        max_contacts=m,
        torsion=torsion,
        normals=normals,
        cone=cone,
        problem=problem,
        wrenches=wrenches,
        distribution=distribution,
        margin=margin,
        forces=forces,
        resisted=resisted,
        closure=closure,
    )


def _friction_components(torsion: bool) -> int:
    """Friction components per contact: ``f'_1, f'_2`` and, with torsion, ``tau'``."""
    return 3 if torsion else 2


def load_wrenches(
    mass_kg: float, safety: float, acceleration=None, gravity: float = GRAVITY
) -> np.ndarray:
    """Return the six load wrenches ``(6, 6)`` (one per column), forces in N, no moment.

    Column ``d`` is ``safety * mass_kg * (gravity * e_d - acceleration)`` with ``e_d`` the
    gravity direction :data:`DIRECTIONS` ``[d]`` and ``acceleration`` in m/s^2.
    """
    a = np.zeros(3) if acceleration is None else np.asarray(acceleration, dtype=float)
    loads = np.zeros((6, 6))
    for d in range(6):
        direction = np.zeros(3)
        direction[d // 2] = 1.0 if d % 2 == 0 else -1.0
        loads[:3, d] = safety * mass_kg * (gravity * direction - a)
    return loads


def check_forces(
    points,
    normals,
    mu,
    center_of_mass,
    forces,
    wrench,
    torsional_mu=None,
    *,
    cone: str = HOLDING_MODEL[1],
    side=None,
    weight=None,
) -> tuple[float, float]:
    """Check contact forces against a load without a solver.

    Parameters
    ----------
    points, normals, mu, center_of_mass, torsional_mu
        The contacts, as for :meth:`HoldingCheck.check`.
    forces : (m, 4) float
        ``f_n, f_1, f_2`` (N) and ``tau`` (N mm) per contact, as in
        :attr:`HoldResult.contact_forces`.
    wrench : (6,) float
        The load, force in N and moment about the centre of mass in N mm.
    cone : {"elliptic", "separate"}
        The friction cone the forces must lie in.
    side : (m,) int, optional
        The pad of each contact: the normal forces must then also be ones two rigid pads
        can produce (:func:`~fingerplan.solvers.contacts.pad_distribution`).
    weight : (m,) float, optional
        With ``side``: each contact's share of its pad's bed.

    Returns
    -------
    residual : float
        ``||G x + w||`` (N and N mm together).
    violation : float
        Largest excess over the cones -- ``sqrt((||f_t|| / mu)^2 + (tau / torsional_mu)^2)
        - f_n`` (elliptic) or ``max(||f_t|| - mu f_n, |tau| - torsional_mu f_n)``
        (separate), ``-f_n`` -- and, with ``side``, the distance of the normal forces from
        the rigid pads' ones, in N or N mm; ``<= 0`` when all forces are admissible.
    """
    _check_model(HOLDING_MODEL[0], cone)
    contacts = ContactSet(points, normals, mu, center_of_mass, torsional_mu)
    forces = np.asarray(forces, dtype=float)
    basis = wrench_basis(contacts, 1.0)  # (m, 4, 6), moments in N mm
    total = np.einsum("mk,mkd->d", forces, basis)
    residual = float(np.linalg.norm(total + np.asarray(wrench, dtype=float)))
    fn, slide, twist = forces[:, 0], np.hypot(forces[:, 1], forces[:, 2]), np.abs(forces[:, 3])
    if cone == "elliptic":
        scaled = np.hypot(_ratio(slide, contacts.mu), _ratio(twist, contacts.torsional_mu))
        excess = [scaled - fn]
    else:
        excess = [slide - contacts.mu * fn, twist - contacts.torsional_mu * fn]
    excess.append(-fn)
    if side is not None:
        basis_n = pad_distribution(contacts, side, weight)
        level, *_ = np.linalg.lstsq(basis_n, fn, rcond=None)
        excess.append(np.abs(basis_n @ level - fn))
    return residual, float(np.concatenate(excess).max())


def _ratio(value: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``value / limit``, with ``x / 0`` infinite for ``x > 0`` and 0 for ``x = 0``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(
            limit > 0, value / np.where(limit > 0, limit, 1.0), np.where(value > 0, np.inf, 0.0)
        )


class HoldingCheck:
    """The holding check, its conic program compiled once and re-solved for every grasp.

    Parameters
    ----------
    max_contacts : int
        Most contacts of a grasp; fewer leave slots unused (masked).
    torsion : bool
        Whether grasps may have soft contacts (``torsional_mu > 0``); a check without
        torsion solves a smaller program and refuses soft contacts.
    normals : {"rigid-pad", "free"}
        Normal forces of two rigid pads (the contacts' ``side``, or two opposite groups of
        normals), or free per contact (any contact set).
    cone : {"elliptic", "separate"}
        How sliding and twisting share a contact's friction.
    solver_options : dict, optional
        Clarabel settings passed to ``problem.solve`` (e.g. ``{"max_iter": 100}``).

    Attributes
    ----------
    program : HoldingProblem
        The DPP program; ``program.problem`` is the same object for every check.
    solves : int
        Checks run so far.
    """

    def __init__(
        self,
        max_contacts: int = 8,
        *,
        torsion: bool = True,
        normals: str = HOLDING_MODEL[0],
        cone: str = HOLDING_MODEL[1],
        solver_options: dict | None = None,
    ):
        self.program = build_holding_problem(max_contacts, torsion, normals=normals, cone=cone)
        # A fresh Clarabel solver per check: cvxpy's default (warm_start) updates the
        # previous grasp's solver in place, whose result then depends, in its last digits,
        # on the grasps checked before -- and so on which worker checked what.
        self.solver_options = {"warm_start": False, **(solver_options or {})}
        self.solves = 0

    @property
    def max_contacts(self) -> int:
        """Contact slots of the compiled program."""
        return self.program.max_contacts

    @property
    def model(self) -> str:
        """``"<normals>/<cone>"``."""
        return f"{self.program.normals}/{self.program.cone}"

    def check(
        self,
        points,
        normals,
        mu,
        center_of_mass,
        mass_kg: float,
        max_force_N: float,
        torsional_mu=None,
        *,
        side=None,
        weight=None,
        safety: float = 2.0,
        acceleration=None,
        gravity: float = GRAVITY,
    ) -> HoldResult:
        """Decide whether a grasp holds the part against its load cases.

        Parameters
        ----------
        points : (m, 3) float
            Contact points, mm.
        normals : (m, 3) float
            Unit normals pointing into the part.
        mu : float or (m,) float
            Coulomb friction coefficients.
        center_of_mass : (3,) float
            Centre of mass, mm.
        mass_kg : float
            Mass of the part, kg.
        max_force_N : float
            The gripper's largest gripping force (sum of its jaw forces), N.
        torsional_mu : float or (m,) float, optional
            Soft-finger torsion coefficients, mm; ``None`` for point contacts.
        side : (m,) int, optional
            The pad (0 or 1) of each contact, for rigid pads; by default the contacts
            whose normal points along the first one's are pad 0, the others pad 1.
        weight : (m,) float, optional
            Rigid pads: each contact's share of its pad's elastic bed (its stiffness);
            default all alike (see :func:`~fingerplan.solvers.contacts.pad_distribution`).
        safety : float
            Factor on the loads.
        acceleration : (3,) float, optional
            Acceleration of the part, m/s^2, in the contacts' frame.
        gravity : float
            m/s^2.

        Returns
        -------
        HoldResult
            Solver failures become a result with their status and ``holds = False``.

        Raises
        ------
        InputError
            If the contacts or the load are invalid, there are more contacts than slots, or
            (rigid pads) the contacts are not two opposite pads.
        """
        start = time.perf_counter()
        contacts = ContactSet(points, normals, mu, center_of_mass, torsional_mu)
        m, slots = contacts.count, self.max_contacts
        if m > slots:
            raise InputError(
                f"{m} contacts exceed the {slots} slots of this check; "
                f"use holding_check({m}) or HoldingCheck(max_contacts={m})"
            )
        if not self.program.torsion and np.any(contacts.torsional_mu > 0):
            raise InputError(
                "soft contacts (torsional_mu > 0) need a check with torsion: "
                "HoldingCheck(torsion=True) or holding_check(m, torsion=True)"
            )
        for name, value in (("mass_kg", mass_kg), ("max_force_N", max_force_N)):
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(safety) and safety > 0):
            raise InputError(f"safety must be positive, got {safety!r}")
        if acceleration is not None:
            acceleration = np.asarray(acceleration, dtype=float)
            if acceleration.shape != (3,) or not np.all(np.isfinite(acceleration)):
                raise InputError(f"acceleration must be a finite (3,) vector, got {acceleration}")
        distribution = None
        if self.program.normals == "rigid-pad":
            side = pad_sides(contacts.normals) if side is None else side
            distribution = pad_distribution(contacts, side, weight)
        loads = load_wrenches(mass_kg, safety, acceleration, gravity)
        magnitude = np.linalg.norm(loads, axis=0)

        length = max(1.0, float(np.linalg.norm(contacts.lever_arms, axis=1).max()))
        basis = wrench_basis(contacts, length)  # (m, 4, 6)
        rank = self._rank(contacts, basis, distribution)
        self._set_parameters(contacts, basis, distribution, loads, magnitude)
        self.solves += 1
        try:
            self.program.problem.solve(solver=cp.CLARABEL, **self.solver_options)
            status = self.program.problem.status
        except cp.error.SolverError as error:
            logger.debug("holding program: solver error %s", error)
            return self._failure("solver_error", f"the conic solver failed: {error}", m, start)
        if status not in _ACCEPTED:
            name = _FAILED.get(status, "solver_error")
            logger.debug("holding program: status %s", status)
            return self._failure(name, _FAILURE_REASON.get(name, str(status)), m, start)
        return self._read_back(
            contacts, distribution, rank, magnitude, max_force_N, _ACCEPTED[status], start
        )

    @staticmethod
    def _rank(contacts: ContactSet, basis: np.ndarray, distribution) -> int:
        """Rank of the grasp map restricted to the force components the contacts carry."""
        normal = basis[:, 0].T if distribution is None else basis[:, 0].T @ distribution
        columns = [
            normal,
            basis[contacts.mu > 0, 1].T,
            basis[contacts.mu > 0, 2].T,
            basis[contacts.torsional_mu > 0, 3].T,
        ]
        grasp_map = np.concatenate(columns, axis=1)
        singular = np.linalg.svd(grasp_map, compute_uv=False)
        return int(np.sum(singular > TOLERANCES.rank * singular[0]))

    def _set_parameters(self, contacts, basis, distribution, loads, magnitude) -> None:
        program, m, slots = self.program, contacts.count, self.max_contacts
        n, c = program.normal_unknowns, _friction_components(program.torsion)
        wrenches = np.zeros((6, n + c * slots + 6))
        if distribution is None:
            wrenches[:, :m] = basis[:, 0].T
        else:
            wrenches[:, :n] = basis[:, 0].T @ distribution
            padded = np.zeros((slots + 1, PAD_COLUMNS))
            padded[:m] = distribution
            padded[slots] = distribution.sum(axis=0)
            program.distribution.value = padded
        scales = (contacts.mu, contacts.mu, contacts.torsional_mu)
        for j in range(c):
            column = n + j * slots
            wrenches[:, column : column + m] = basis[:, 1 + j].T * scales[j]
        # A load case without load (an acceleration cancelling gravity) keeps a unit
        # direction so that t stays bounded; its force is 0 whatever t comes out.
        unit = wrenches[:, n + c * slots :]
        unit[:, magnitude > 0] = loads[:, magnitude > 0] / magnitude[magnitude > 0]
        unit[0, magnitude == 0] = 1.0
        program.wrenches.value = wrenches
        # The margin s counts in newtons: mu (f_n - ||f'||) >= s.
        margin = np.zeros(slots)
        margin[:m] = 1.0 / np.where(contacts.mu > 0, contacts.mu, 1.0)
        program.margin.value = margin

    def _read_back(
        self, contacts, distribution, rank, magnitude, max_force_N, status, start
    ) -> HoldResult:
        program, m, slots = self.program, contacts.count, self.max_contacts
        n, c = program.normal_unknowns, _friction_components(program.torsion)
        resisted = np.asarray(program.resisted.value, dtype=float)
        margin = max(0.0, float(program.closure.value))
        with np.errstate(divide="ignore"):
            direction_forces = np.where(
                magnitude == 0,
                0.0,
                np.where(resisted > _RESIST_TOL, magnitude / np.maximum(resisted, 1e-300), np.inf),
            )
        worst = int(np.argmax(direction_forces))
        required = float(direction_forces[worst])
        forces = np.zeros((m, 4))
        if math.isfinite(required) and magnitude[worst] > 0:
            column = np.asarray(program.forces.value[:, worst], dtype=float)
            unknowns = column[:n]
            forces[:, 0] = unknowns[:m] if distribution is None else distribution @ unknowns
            scales = (contacts.mu, contacts.mu, contacts.torsional_mu)
            for j in range(c):
                forces[:, 1 + j] = column[n + j * slots : n + j * slots + m] * scales[j]
            forces *= required
        closure = rank == 6 and margin > CLOSURE_TOL
        reasons = []
        if rank < 6:
            reasons.append(
                f"not force closure: the contact forces span only {rank} of 6 wrench dimensions"
            )
        elif not closure:
            reasons.append("not force closure: no internal force lies strictly inside the cones")
        blocked = [DIRECTIONS[d] for d in range(6) if not math.isfinite(direction_forces[d])]
        if blocked:
            reasons.append(f"cannot resist the load with gravity along {', '.join(blocked)}")
        elif required > max_force_N:
            reasons.append(
                f"needs {required:.1f} N of gripping force (gravity along "
                f"{DIRECTIONS[worst]}), the gripper gives at most {max_force_N:.1f} N"
            )
        if status != "optimal":
            reasons.append("solver result inaccurate")
        holds = closure and not blocked and required <= max_force_N
        return HoldResult(
            holds=bool(holds),
            force_closure=bool(closure),
            closure_margin=margin,
            required_force=required,
            direction_forces=direction_forces,
            status=status,
            reason="; ".join(reasons) if not holds or status != "optimal" else "",
            seconds=time.perf_counter() - start,
            contact_forces=forces,
            worst_direction=worst,
            model=self.model,
        )

    def _failure(self, status: str, reason: str, m: int, start: float) -> HoldResult:
        return HoldResult(
            holds=False,
            force_closure=False,
            closure_margin=0.0,
            required_force=math.inf,
            direction_forces=np.full(6, math.inf),
            status=status,
            reason=reason,
            seconds=time.perf_counter() - start,
            contact_forces=np.zeros((m, 4)),
            model=self.model,
        )


_FAILURE_REASON = {
    "infeasible": "the solver reported the program infeasible, which zero forces rule out: "
    "numerical failure",
    "infeasible_inaccurate": "the solver found the program nearly infeasible, which zero "
    "forces rule out: numerical failure",
    "unbounded": "the solver reported the program unbounded, which the unit normal-force "
    "budget rules out: numerical failure",
    "unbounded_inaccurate": "the solver found the program nearly unbounded: numerical failure",
    "iteration_limit": "the solver stopped at its iteration limit",
}


def _slots_for(count: int) -> int:
    """Slot count of the shared check for a contact count: 2, 4, 8, 16, ..."""
    return max(2, 1 << (count - 1).bit_length())


def holding_check(
    max_contacts: int = 8,
    torsion: bool = True,
    *,
    normals: str = HOLDING_MODEL[0],
    cone: str = HOLDING_MODEL[1],
) -> HoldingCheck:
    """Return the shared :class:`HoldingCheck` with at least ``max_contacts`` slots.

    Instances are cached by slot count (2, 4, 8, 16, ...), ``torsion`` and model, so each
    program is built and compiled once per process, and a grasp is solved by the smallest
    program that takes it (a check without torsion refuses soft contacts). A check re-uses
    one cvxpy problem, so it is not thread-safe: threads should build their own
    :class:`HoldingCheck`.
    """
    _check_model(normals, cone)
    return _shared_check(_slots_for(max_contacts), bool(torsion), normals, cone)


@functools.cache
def _shared_check(slots: int, torsion: bool, normals: str, cone: str) -> HoldingCheck:
    return HoldingCheck(slots, torsion=torsion, normals=normals, cone=cone)
