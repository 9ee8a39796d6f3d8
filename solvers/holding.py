"""Holding check of a grasp: a conic program over exact friction cones (cvxpy + Clarabel).

Works on contact arrays (see :mod:`fingerplan.solvers.contacts`): points and inward normals
``(m, 3)`` in mm, friction ``mu (m,)``, soft-finger torsion ``torsional_mu (m,)`` in mm and
the centre of mass ``(3,)`` in mm, plus the part's mass in kg.

Force optimisation (Boyd and Wegbreit 2007). Contact ``i`` carries a normal force ``f_n``,
a tangential force ``f_t = (f_1, f_2)`` and, for a soft contact, a moment ``tau`` about its
normal, with ``||f_t|| <= mu f_n`` and ``|tau| <= torsional_mu f_n`` (second-order cones;
the soft-finger model of Murray, Li and Sastry). The grasp map ``G`` sends the stacked
contact forces ``x`` to the wrench on the part about its centre of mass. For each load
case ``w`` the least total normal force that resists it is::

    F(w) = min { sum f_n : G x = -w, x in the cones }.

By homogeneity of the cones ``F(w) = ||w|| / t*`` with::

    t* = max { t : G x = -t w / ||w||, sum f_n <= 1, x in the cones },

which is always feasible (``x = 0, t = 0``) and bounded; ``t* = 0`` means the grasp cannot
resist ``w`` at any force. The load cases are the part's weight times a safety factor with
gravity along each of ``+x, -x, +y, -y, +z, -z`` of the contacts' frame, each plus the
d'Alembert force of a given acceleration ``a`` of the part: ``w_d = safety m (g e_d - a)``
(no moment: both act at the centre of mass).

Force closure (Murray, Li and Sastry, Prop. 5.4): ``G`` has rank 6 and an internal force
lies strictly inside the cones, tested by::

    s* = max { s : G x = 0, sum f_n <= 1, mu f_n - ||f_t|| >= s,
                   (torsional_mu f_n - |tau|) mu / torsional_mu >= s }

with ``s* > 1e-6`` (the margin is in newtons per newton of total normal force).

The six load cases and the closure test are independent blocks of ONE conic program
(maximising the sum of the ``t`` and ``s`` maximises each), built once per maximum contact
count ``M`` with every grasp-dependent number a ``cp.Parameter`` (DPP), so cvxpy compiles it
once and every later grasp only updates parameter values. Unused contact slots get zero
grasp-map columns and no margin. A grasp without soft contacts is solved by a program
without the moments ``tau`` and their bounds (``torsion=False``): a third fewer cones, the
same optimum.

Gripping force. For a parallel gripper the pads press along the jaw axis, so the total
normal force is the sum of the two jaw forces, which is how gripper datasheets state the
gripping force (SCHUNK: the arithmetic sum of the individual jaw forces; a rating given
per jaw must be doubled before it is passed as ``max_force_N``). The grasp needs
``required_force = max_d F(w_d)`` of gripping force, i.e. ``required_force / 2`` per jaw, and
holds when it is force closure and ``required_force <= max_force_N``. A gripper that squeezes
harder than required still holds: a force-closure grasp absorbs the excess as internal
force.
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

from .contacts import ContactSet, wrench_basis

__all__ = [
    "DIRECTIONS",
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

CLOSURE_TOL = TOLERANCES.closure
"""Least internal-force margin (N per N of total normal force) that counts as closure."""

_BLOCKS = 7  # six load cases and the force-closure test
# t* below this (wrench per N of normal force): the load is not resisted
_RESIST_TOL = TOLERANCES.resist
_MARGIN_CAP = 10.0  # bounds s when no contact limits it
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

    def __post_init__(self):
        for name in ("direction_forces", "contact_forces"):
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)


@dataclass(frozen=True, eq=False, slots=True)
class HoldingProblem:
    """The holding program for up to ``max_contacts`` contacts, unsolved.

    Grasp data enter through two parameters (fewer parameters, less cvxpy work per solve).

    Attributes
    ----------
    max_contacts : int
        Contact slots M.
    torsion : bool
        Whether contacts may carry a moment about their normal (soft contacts).
    problem : cp.Problem
        The DPP problem.
    wrenches : cp.Parameter (6, cM + 6)
        ``[G | W]``: the grasp map, columns the wrenches of unit normal forces, unit ``t1``
        forces, unit ``t2`` forces and (with torsion) unit moments about the normals (N mm,
        divided by a length) of the M slots, then the six unit load wrenches; ``c`` is 4
        with torsion, else 3.
    cones : cp.Parameter (M, 28), nonneg
        Per slot and block (7 columns each): ``mu``; ``torsional_mu`` (mm); the weight of
        the closure margin ``s`` in the friction cone (1 for a used slot in the closure
        block, else 0); its weight in the torsion bound (``torsional_mu / mu`` there, so
        the test reads ``(torsional_mu f_n - |tau|) mu / torsional_mu >= s``).
    forces : cp.Variable (cM, 7)
        Per block the stacked ``f_n, f_1, f_2`` and (with torsion) ``tau`` of the slots.
    resisted : cp.Variable (6,)
        ``t`` per load case: wrench resisted per newton of total normal force.
    closure : cp.Variable ()
        ``s``, the internal-force margin.
    """

    max_contacts: int
    torsion: bool
    problem: cp.Problem
    wrenches: cp.Parameter
    cones: cp.Parameter
    forces: cp.Variable
    resisted: cp.Variable
    closure: cp.Variable


def build_holding_problem(max_contacts: int, torsion: bool = True) -> HoldingProblem:
    """Build the holding program for up to ``max_contacts`` contacts.

    .. math::

        max   sum_d t_d + s        over forces x_b (b = 1..7), t (6,), s
        s.t.  G x_d + t_d w_d = 0                       d = 1..6  (load cases, |w_d| = 1)
              G x_7 = 0                                           (internal force)
              ||f_t,i|| <= mu_i f_n,i - s m_i            every block and contact
              |tau_i|  <= tm_i f_n,i - s k_i
              f_n >= 0,  sum_i f_n,i <= 1,  s <= 10

    for blocks ``b = 1..7`` (six load cases, then the closure test), ``m`` and ``k`` non-zero
    only in block 7.

    Parameters
    ----------
    max_contacts : int
        Contact slots M; a grasp with fewer contacts leaves slots unused.
    torsion : bool
        With the moments ``tau`` of soft contacts; without, ``tau = 0`` is left out of the
        program rather than bounded.

    Returns
    -------
    HoldingProblem
    """
    if max_contacts < 1:
        raise InputError(f"max_contacts must be at least 1, got {max_contacts!r}")
    m, k, c = max_contacts, _BLOCKS, _components(torsion)
    wrenches = cp.Parameter((6, c * m + 6), name="wrenches")
    cones = cp.Parameter((m, 4 * k), nonneg=True, name="cones")
    grasp_map, loads = wrenches[:, : c * m], wrenches[:, c * m :]
    friction, torsional = cones[:, :k], cones[:, k : 2 * k]
    margin, torsion_margin = cones[:, 2 * k : 3 * k], cones[:, 3 * k :]
    forces = cp.Variable((c * m, k), name="forces")
    resisted = cp.Variable(6, name="resisted")
    closure = cp.Variable(name="closure")
    normal, tangent_1, tangent_2 = forces[:m], forces[m : 2 * m], forces[2 * m : 3 * m]
    constraints = [
        # Each load case is balanced by the contact forces, scaled by t.
        grasp_map @ forces[:, :6] + loads @ cp.diag(resisted) == 0,
        # The closure block is an internal force.
        grasp_map @ forces[:, 6] == 0,
        # Coulomb cones (with the closure margin in block 7).
        cp.SOC(
            cp.vec(cp.multiply(friction, normal) - closure * margin, order="F"),
            cp.vstack([cp.vec(tangent_1, order="F"), cp.vec(tangent_2, order="F")]),
            axis=0,
        ),
        # Contacts push; at most unit total normal force per block.
        normal >= 0,
        cp.sum(normal, axis=0) <= 1,
        closure <= _MARGIN_CAP,
    ]
    if torsion:
        # Torsion bounds of soft contacts (tau = 0 where torsional_mu = 0).
        twist = forces[3 * m :]
        constraints.append(
            cp.SOC(
                cp.vec(cp.multiply(torsional, normal) - closure * torsion_margin, order="F"),
                cp.reshape(cp.vec(twist, order="F"), (1, k * m), order="F"),
                axis=0,
            )
        )
    problem = cp.Problem(cp.Maximize(cp.sum(resisted) + closure), constraints)
    return HoldingProblem(
        max_contacts=m,
        torsion=torsion,
        problem=problem,
        wrenches=wrenches,
        cones=cones,
        forces=forces,
        resisted=resisted,
        closure=closure,
    )


def _components(torsion: bool) -> int:
    """Force components per contact: ``f_n, f_1, f_2`` and, with torsion, ``tau``."""
    return 4 if torsion else 3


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

    Returns
    -------
    residual : float
        ``||G x + w||`` (N and N mm together).
    violation : float
        Largest excess over the cones: ``max(||f_t|| - mu f_n, |tau| - torsional_mu f_n,
        -f_n)``, in N or N mm; ``<= 0`` when all forces are admissible.
    """
    contacts = ContactSet(points, normals, mu, center_of_mass, torsional_mu)
    forces = np.asarray(forces, dtype=float)
    basis = wrench_basis(contacts, 1.0)  # (m, 4, 6), moments in N mm
    total = np.einsum("mk,mkd->d", forces, basis)
    residual = float(np.linalg.norm(total + np.asarray(wrench, dtype=float)))
    fn = forces[:, 0]
    excess = np.concatenate(
        (
            np.hypot(forces[:, 1], forces[:, 2]) - contacts.mu * fn,
            np.abs(forces[:, 3]) - contacts.torsional_mu * fn,
            -fn,
        )
    )
    return residual, float(excess.max())


class HoldingCheck:
    """The holding check, its conic program compiled once and re-solved for every grasp.

    Parameters
    ----------
    max_contacts : int
        Most contacts of a grasp; fewer leave slots unused (masked).
    torsion : bool
        Whether grasps may have soft contacts (``torsional_mu > 0``); a check without
        torsion solves a smaller program and refuses soft contacts.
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
        self, max_contacts: int = 8, *, torsion: bool = True, solver_options: dict | None = None
    ):
        self.program = build_holding_problem(max_contacts, torsion)
        # A fresh Clarabel solver per check: cvxpy's default (warm_start) updates the
        # previous grasp's solver in place, whose result then depends, in its last digits,
        # on the grasps checked before -- and so on which worker checked what.
        self.solver_options = {"warm_start": False, **(solver_options or {})}
        self.solves = 0

    @property
    def max_contacts(self) -> int:
        """Contact slots of the compiled program."""
        return self.program.max_contacts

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
            If the contacts or the load are invalid or there are more contacts than slots.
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
        loads = load_wrenches(mass_kg, safety, acceleration, gravity)
        magnitude = np.linalg.norm(loads, axis=0)

        length = max(1.0, float(np.linalg.norm(contacts.lever_arms, axis=1).max()))
        basis = wrench_basis(contacts, length)  # (m, 4, 6)
        rank = self._rank(contacts, basis)
        self._set_parameters(contacts, basis, loads, magnitude)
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
        return self._read_back(contacts, rank, magnitude, max_force_N, _ACCEPTED[status], start)

    @staticmethod
    def _rank(contacts: ContactSet, basis: np.ndarray) -> int:
        """Rank of the grasp map restricted to the force components a contact can carry."""
        columns = [basis[:, 0]]
        columns.append(basis[contacts.mu > 0, 1])
        columns.append(basis[contacts.mu > 0, 2])
        columns.append(basis[contacts.torsional_mu > 0, 3])
        grasp_map = np.concatenate(columns).T
        singular = np.linalg.svd(grasp_map, compute_uv=False)
        return int(np.sum(singular > TOLERANCES.rank * singular[0]))

    def _set_parameters(self, contacts, basis, loads, magnitude) -> None:
        program, m, slots, k = self.program, contacts.count, self.max_contacts, _BLOCKS
        c = _components(program.torsion)
        wrenches = np.zeros((6, c * slots + 6))
        for component in range(c):
            wrenches[:, component * slots : component * slots + m] = basis[:, component].T
        # A load case without load (an acceleration cancelling gravity) keeps a unit
        # direction so that t stays bounded; its force is 0 whatever t comes out.
        unit = wrenches[:, c * slots :]
        unit[:, magnitude > 0] = loads[:, magnitude > 0] / magnitude[magnitude > 0]
        unit[0, magnitude == 0] = 1.0
        program.wrenches.value = wrenches
        cones = np.zeros((slots, 4 * k))
        # Unused slots: zero columns, and friction 1 so their cone keeps f_n >= ||f_t||.
        cones[:, :k] = 1.0
        cones[:m, :k] = contacts.mu[:, None]
        cones[:m, k : 2 * k] = contacts.torsional_mu[:, None]
        cones[:m, 3 * k - 1] = 1.0
        soft = (contacts.torsional_mu > 0) & (contacts.mu > 0)
        cones[:m, 4 * k - 1][soft] = contacts.torsional_mu[soft] / contacts.mu[soft]
        program.cones.value = cones

    def _read_back(self, contacts, rank, magnitude, max_force_N, status, start) -> HoldResult:
        program, m, slots = self.program, contacts.count, self.max_contacts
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
            c = _components(program.torsion)
            forces[:, :c] = column.reshape(c, slots)[:, :m].T * required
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
        )

    @staticmethod
    def _failure(status: str, reason: str, m: int, start: float) -> HoldResult:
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


def holding_check(max_contacts: int = 8, torsion: bool = True) -> HoldingCheck:
    """Return the shared :class:`HoldingCheck` with at least ``max_contacts`` slots.

    Instances are cached by slot count (2, 4, 8, 16, ...) and ``torsion``, so each program
    is built and compiled once per process, and a grasp is solved by the smallest program
    that takes it (a check without torsion refuses soft contacts). A check re-uses one
    cvxpy problem, so it is not thread-safe: threads should build their own
    :class:`HoldingCheck`.
    """
    return _shared_check(_slots_for(max_contacts), bool(torsion))


@functools.cache
def _shared_check(slots: int, torsion: bool) -> HoldingCheck:
    return HoldingCheck(slots, torsion=torsion)
