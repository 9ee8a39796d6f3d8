"""The sequence model: K right-finger module sequences as CP-SAT variables, geometry exact.

Each slot k holds one module sequence: base and fingertip fixed, modules in positions
0..n-1 between them, empty positions trailing. Its frame orientations (24 axis rotations)
follow position by position from a table, its interfaces, module boxes and pad centre are
exact integer sums in units of 0.01 mm, and the object-independent rules of
:mod:`fingerplan.geometry.checks` are constraints on those integers, with exactly the
semantics of :func:`~fingerplan.geometry.checks.check_chains`: the model accepts a
sequence if and only if ``check_chains`` does.

The model is only built here; callers add their own variables, constraints and objective
to the same ``CpModel`` (part assignments, no-good cuts from the collision oracle,
utility) and solve it, preferably with :data:`SOLVER_PARAMETERS`. An unused slot
(``used[k]`` false) holds the empty sequence and no rule binds it, so an objective can
count used slots; ``SequenceModel.sequence_literal`` and ``add_forbid`` state and cut
"slot k holds exactly this sequence".

Each rule's constraints are one function registered with :func:`constraints` under the
rule's code, beside the float rule registered with ``geometry.checks.rule``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
from ortools.sat.python import cp_model

from fingerplan.geometry.checks import RULES, TOL
from fingerplan.geometry.kinematics import ModuleTables, forward_kinematics, module_tables
from fingerplan.model import CatalogError, Gripper, Kit, SequenceSet
from fingerplan.model.constants import TOLERANCES

__all__ = [
    "LENGTH_UNITS_PER_MM",
    "RULE_CONSTRAINTS",
    "SOLVER_PARAMETERS",
    "SequenceModel",
    "build_sequence_model",
    "lattice_units",
    "projection_table",
    "to_length_units",
]

LENGTH_UNITS_PER_MM = 100
"""Integer length unit of the model: 0.01 mm."""

SOLVER_PARAMETERS = {"cp_model_probing_level": 0, "use_sat_inprocessing": False}
"""CP-SAT parameters that suit this model (measured in experiments/bench_sequence_model.py).

With CP-SAT's defaults, probing in presolve and search spends about 6 deterministic
seconds on a 16-position slot before the search starts, even when any sequence will do;
without probing and inprocessing the first solution takes about 0.1. Set them with
``setattr(solver.parameters, key, value)``.
"""

_ON_LATTICE = TOLERANCES.lattice
"""Largest distance, in length units, of a scaled value from an integer that counts as on it."""

_AXES = "xyz"
_COORDS = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")


def to_length_units(values, what: str, where: str) -> np.ndarray:
    """Convert millimetres to exact integer length units (0.01 mm).

    Parameters
    ----------
    values : array_like of float
        Lengths, mm.
    what : str
        Names the values in the error message (``"module B_1 box"``).
    where : str
        The kit or gripper they belong to.

    Returns
    -------
    int64 array of the same shape

    Raises
    ------
    CatalogError
        If a value is not a multiple of 0.01 mm, so the model could not be exact.
    """
    array = np.asarray(values, dtype=float)
    scaled = array * LENGTH_UNITS_PER_MM
    rounded = np.rint(scaled)
    off = np.abs(scaled - rounded) > _ON_LATTICE
    if np.any(off):
        bad = array[off].ravel()[0]
        raise CatalogError(
            f"{what}: {bad!r} mm is not a multiple of {1 / LENGTH_UNITS_PER_MM} mm, so the "
            "sequence model cannot represent it exactly; round it in the catalog file",
            where,
        )
    return rounded.astype(np.int64)


def lattice_units(kit: Kit) -> int:
    """Return the lattice step, in length units, of every pad position the kit can reach.

    A pad centre is the base's output plus rotated module steps plus the rotated pad
    offset; rotations only permute and negate coordinates, so each coordinate is a
    multiple of the gcd of all those numbers (50 units, 0.5 mm, for the wbk kits).

    Raises
    ------
    CatalogError
        If a length is not a multiple of 0.01 mm.
    """
    where = f"kit {kit.name}"
    numbers = [to_length_units(kit.base.output_position, "base output_position", where)]
    for module in kit.modules:
        where_m = f"module {module.name} output_position"
        numbers.append(to_length_units(module.output_position, where_m, where))
    numbers.append(to_length_units(kit.tip.pad_center, "fingertip pad_center", where))
    return max(math.gcd(*(abs(int(v)) for v in np.concatenate(numbers))), 1)


def projection_table(gripper: Gripper, lattice: int) -> tuple:
    r"""Tabulate the projection limit (paper eq. 12) exactly on a lattice.

    With X, Y, Z the pad centre relative to the jaw and the lattice ``X = g x`` (g =
    ``lattice`` length units, likewise y, z), the rule ``Z <= b sqrt(1 - sqrt(X^2 + Y^2)
    / a)`` (nothing allowed where the lever exceeds a) holds exactly when

    .. math::

        z g \le b \quad\text{and}\quad x^2 + y^2 \le T(\max(z, 0)), \qquad
        T(w) = \Big\lfloor \big(\tfrac{a}{g}\big)^2
               \big(1 - \big(\tfrac{w g}{b}\big)^2\big)^2 \Big\rfloor .

    Proof: for Z <= 0 the rule is ``r <= a`` (r the lever), which is T(0). For Z > 0 both
    sides are >= 0, so squaring is exact: ``(Z/b)^2 <= 1 - r/a``, that is ``r <= R :=
    a (1 - (Z/b)^2)``. This needs ``R >= 0``, i.e. ``Z <= b``, and then squares again
    exactly to ``r^2 <= R^2``; ``r <= a`` follows. ``x^2 + y^2`` is an integer, so
    comparing it with ``(R/g)^2`` or with the floor of that is the same. a and b enter as
    the exact rationals of their float values, so every T(w) is exact. That the float rule
    of ``check_chains`` (with its tolerance) agrees with this one at every lattice point is
    checked exhaustively in the tests.

    Parameters
    ----------
    gripper : Gripper
    lattice : int
        Lattice step g, length units.

    Returns
    -------
    table : tuple of int
        ``table[w]`` is T(w) for ``w = 0..w_max`` and ``-1`` at ``w_max + 1``, so looking
        up ``min(max(z, 0), w_max + 1)`` also encodes ``z g <= b``.
    w_max : int
        Largest z with ``z g <= b``.
    """
    g = Fraction(lattice, LENGTH_UNITS_PER_MM)
    a = Fraction(gripper.projection_a) / g
    b = Fraction(gripper.projection_b) / g
    w_max = math.floor(b)
    table = [math.floor((a * (1 - Fraction(w) ** 2 / b**2)) ** 2) for w in range(w_max + 1)]
    return (*table, -1), w_max


@dataclass(frozen=True, eq=False, slots=True)
class _Data:
    """A kit's kinematics tables and a gripper's numbers, in length units."""

    n: int  # positions per slot
    usable: list  # module indices with a usable count > 0
    codes: list  # usable + [empty code]
    empty: int
    reach: list  # reach[i]: orientations position i can have
    step: np.ndarray  # (24, C, 3)
    box: np.ndarray  # (24, C, 6), zero for the empty code
    turn: np.ndarray  # (24, C)
    tip_box: np.ndarray  # (24, 6)
    pad_center: np.ndarray  # (24, 3)
    pad_extent: np.ndarray  # (24, 3)
    normal_ok: np.ndarray  # (24,) bool: the pad faces -x
    direction_ok: np.ndarray  # (24,) bool: the tip does not point -z
    base_box: tuple  # (6,) int, jaw at x = 0
    base_step: tuple  # (3,) int
    base_turn: int
    jaw_closed: int
    jaw_open: int
    housing: tuple  # (6,) int
    z_limit: int  # largest pad z check_chains accepts
    lattice: int
    limit_table: tuple
    w_max: int
    origin_bound: list  # origin_bound[i]: |interface coordinate| at position i
    pad_bound: int


def _data(kit: Kit, gripper: Gripper, tables: ModuleTables, max_length) -> _Data:
    where = f"kit {kit.name}"
    # Convert the catalog numbers themselves first, so an error names the module and key.
    for module in (kit.base, *kit.modules):
        to_length_units(module.box, f"module {module.name} box", where)
        to_length_units(module.output_position, f"module {module.name} output_position", where)
    to_length_units(kit.tip.box, f"fingertip {kit.tip.name} box", where)
    to_length_units(kit.tip.pad_center, f"fingertip {kit.tip.name} pad_center", where)
    to_length_units(kit.tip.pad_size / 2, f"fingertip {kit.tip.name} half pad_size", where)
    n = kit.max_modules if max_length is None else min(int(max_length), kit.max_modules)
    usable = [t for t in range(len(kit.modules)) if kit.usable_counts[t] > 0]
    codes = [*usable, tables.empty_code]
    step = to_length_units(tables.step, "module step", where)
    turn = tables.turn.astype(np.int64)
    base = tables.base_code
    base_box = tuple(to_length_units(tables.box[0, base], "base box", where).tolist())
    base_step = tuple(step[0, base].tolist())
    base_turn = int(turn[0, base])
    reach = [[base_turn]]
    for _ in range(n):
        nxt = set(reach[-1])  # an empty position keeps the frame
        nxt.update(int(turn[o, t]) for o in reach[-1] for t in usable)
        reach.append(sorted(nxt))
    step_bound = int(np.abs(step[:, codes]).max())
    origin_bound = [max(abs(v) for v in base_step) + i * step_bound for i in range(n + 1)]
    pad_center = to_length_units(tables.pad_center, "pad centre", where)
    box = to_length_units(np.nan_to_num(tables.box, nan=0.0), "module box", where)
    tip_box = to_length_units(tables.box[:, tables.tip_code], "tip box", where)
    pad_extent = to_length_units(tables.pad_extent, "pad extent", where)
    normal_ok = np.all(tables.pad_normal == (-1, 0, 0), axis=1)
    direction_ok = tables.tip_direction[:, 2] != -1

    where = f"gripper {gripper.name}"
    jaw_closed = int(to_length_units(gripper.jaw_closed_x, "jaw_closed_x", where))
    jaw_open = jaw_closed + int(to_length_units(gripper.stroke, "stroke", where))
    # check_chains refuses a pad z > max_finger_length + TOL in floats; z is on the lattice.
    z_limit = math.floor(Fraction(gripper.max_finger_length + TOL) * LENGTH_UNITS_PER_MM)
    lattice = lattice_units(kit)
    limit_table, w_max = projection_table(gripper, lattice)
    return _Data(
        n=n,
        usable=usable,
        codes=codes,
        empty=tables.empty_code,
        reach=reach,
        step=step,
        box=box,
        turn=turn,
        tip_box=tip_box,
        pad_center=pad_center,
        pad_extent=pad_extent,
        normal_ok=normal_ok,
        direction_ok=direction_ok,
        base_box=base_box,
        base_step=base_step,
        base_turn=base_turn,
        jaw_closed=jaw_closed,
        jaw_open=jaw_open,
        housing=tuple(to_length_units(gripper.housing, "housing", where).tolist()),
        z_limit=z_limit,
        lattice=lattice,
        limit_table=limit_table,
        w_max=w_max,
        origin_bound=origin_bound,
        pad_bound=origin_bound[n] + int(np.abs(pad_center).max()),
    )


class _Literals:
    """Booleans that hold exactly when ``expr >= 0``, made once per name.

    Reified in both directions, so every solution fixes them and enumerating the
    solutions of a one-slot model enumerates sequences, each once. A constant expression
    gives a Python bool.
    """

    def __init__(self, model: cp_model.CpModel):
        self.model = model
        self.made = {}

    def at_least_zero(self, name: str, expr):
        if isinstance(expr, int):
            return expr >= 0
        if name not in self.made:
            literal = self.model.new_bool_var(name)
            self.model.add(expr >= 0).only_enforce_if(literal)
            self.model.add(expr <= -1).only_enforce_if(~literal)
            self.made[name] = literal
        return self.made[name]

    def apart(self, a, b, axis: int, tag: str) -> list:
        """Return literals "a below b" and "b below a" along an axis (touching is apart)."""
        lo, hi = 2 * axis, 2 * axis + 1
        return [
            self.at_least_zero(f"apart_{tag}_{_AXES[axis]}_lo", b[lo] - a[hi]),
            self.at_least_zero(f"apart_{tag}_{_AXES[axis]}_hi", a[lo] - b[hi]),
        ]

    def require_one(self, literals, enforce) -> None:
        """Add ``enforce => OR(literals)``, folding constant literals."""
        if any(lit is True for lit in literals):
            return
        kept = [lit for lit in literals if lit is not False]
        self.model.add_bool_or(kept).only_enforce_if(enforce)


@dataclass(frozen=True, eq=False, slots=True)
class SequenceModel:
    """K module sequences in a CP-SAT model, with their exact geometry.

    Slot k is a right finger: base, modules at positions ``i = 0..n-1`` (empties
    trailing), fingertip. Lengths are integers in length units
    (:data:`LENGTH_UNITS_PER_MM` per mm), in the gripper frame G with the right jaw at
    x = 0 (add the jaw position for G itself).

    Attributes
    ----------
    model : cp_model.CpModel
    kit, gripper
    slots : int
        K.
    length : int
        n, positions per slot.
    empty_code : int
        Value of ``module[k, i]`` at an empty position (the kinematics tables' empty code).
    module : dict (k, i) -> IntVar
        Index into ``kit.modules`` of the module at position i, or ``empty_code``.
    is_module : dict (k, i, t) -> BoolVar
        ``module[k, i] == t``, for every module t the kit holds for one finger.
    present : dict (k, i) -> BoolVar
        Position i holds a module.
    used : dict k -> BoolVar
        Slot k is used. An unused slot holds the empty sequence and no rule binds it.
    n_modules : dict k -> IntVar
        Number of modules between base and tip.
    orientation : dict (k, i) -> IntVar
        Index into ``ROTATIONS`` of frame A at position i; ``i = n`` is the fingertip.
    origin : dict (k, i, d) -> IntVar
        Coordinate d (0, 1, 2 for x, y, z) of the input interface of position i;
        ``i = n`` is the fingertip's.
    box : dict (k, i, c) -> linear expression
        Coordinate c (xmin, xmax, ymin, ymax, zmin, zmax) of the box of the module at
        position i (meaningless where the position is empty).
    tip_box : dict (k, c) -> linear expression
    base_box : tuple of 6 int
    pad_x, pad_y, pad_z : dict k -> IntVar
        Pad centre relative to the jaw.
    abs_pad_y : dict k -> IntVar
        ``|pad_y[k]|``, the projection criterion of the utility.
    lattice : int
        Every pad coordinate is a multiple of this many length units.
    """

    model: cp_model.CpModel
    kit: Kit
    gripper: Gripper
    slots: int
    length: int
    empty_code: int
    module: dict
    is_module: dict
    present: dict
    used: dict
    n_modules: dict
    orientation: dict
    origin: dict
    box: dict
    tip_box: dict
    base_box: tuple
    pad_x: dict
    pad_y: dict
    pad_z: dict
    abs_pad_y: dict
    lattice: int
    _never: object = None
    _hinted: dict = field(default_factory=dict)
    _holds: dict = field(default_factory=dict)

    def sequence_literal(self, k: int, sequence) -> list:
        """Return the literals whose conjunction means "slot k holds exactly this sequence".

        Parameters
        ----------
        k : int
        sequence : sequence of str
            Module names from the base outwards, base and tip excluded.

        Returns
        -------
        list of literals
            ``is_module[k, i, t_i]`` per module and, for a sequence shorter than n,
            ``not present[k, len(sequence)]`` (later positions are empty then). A sequence
            the slot cannot hold (longer than n, or more of a module than one finger may
            use) gives a single literal that is always false.

        Raises
        ------
        CatalogError
            If a name is not a module of the kit.
        """
        codes = [self.kit.index(name) for name in sequence]
        usable = self.kit.usable_counts
        if len(codes) > self.length or any(codes.count(t) > usable[t] for t in set(codes)):
            return [self._never]
        literals = [self.is_module[k, i, t] for i, t in enumerate(codes)]
        if len(codes) < self.length:
            literals.append(~self.present[k, len(codes)])
        return literals

    def holds(self, k: int, sequence):
        """Return one literal that is true exactly when slot k holds this sequence.

        The literal and its two defining constraints are added on first request; asking
        again returns the same literal.
        """
        key = (k, tuple(sequence))
        if key not in self._holds:
            literals = self.sequence_literal(k, sequence)
            holds = self.model.new_bool_var(f"holds_{k}_{'-'.join(sequence) or 'empty'}")
            self.model.add_bool_and(literals).only_enforce_if(holds)
            self.model.add_bool_or([~lit for lit in literals]).only_enforce_if(~holds)
            self._holds[key] = holds
        return self._holds[key]

    def add_forbid(self, k: int, sequence, enforce=None):
        """Forbid slot k to hold this sequence (a no-good cut), optionally only if ``enforce``.

        Parameters
        ----------
        k : int
        sequence : sequence of str
        enforce : literal or list of literals, optional
            The cut binds only when all of them hold.

        Returns
        -------
        cp_model.Constraint
        """
        literals = self.sequence_literal(k, sequence)
        constraint = self.model.add_bool_or([~lit for lit in literals])
        if enforce is not None:
            constraint.only_enforce_if(enforce)
        return constraint

    def hint(self, k: int, sequence) -> None:
        """Hint that slot k holds this sequence, replacing an earlier hint for slot k.

        Hints the slot's use, its modules, orientations, interfaces and pad, computed with
        the float kinematics; hints on other variables of the model are kept.

        Raises
        ------
        CatalogError
            If a name is unknown or the slot cannot hold the sequence.
        """
        sequence = tuple(sequence)
        if self.sequence_literal(k, sequence)[0] is self._never:
            raise CatalogError(
                f"slot {k} cannot hold {'-'.join(sequence)}: too long or beyond the kit's counts",
                f"kit {self.kit.name}",
            )
        chain = forward_kinematics(SequenceSet.from_configurations(self.kit, [sequence]))
        codes = [self.kit.index(name) for name in sequence]
        values = {self.used[k]: 1, self.n_modules[k]: len(codes)}
        for i in range(self.length):
            code = codes[i] if i < len(codes) else self.empty_code
            values[self.module[k, i]] = code
            values[self.present[k, i]] = int(i < len(codes))
            for t in self.kit.usable_counts.nonzero()[0].tolist():
                values[self.is_module[k, i, t]] = int(t == code)
        for i in range(self.length + 1):
            slot = min(i, len(codes)) + 1  # empty positions share the fingertip's frame
            values[self.orientation[k, i]] = int(chain.orientations[0, slot])
            for d in range(3):
                units = round(chain.origins[0, slot, d] * LENGTH_UNITS_PER_MM)
                values[self.origin[k, i, d]] = units
        pad = [round(v * LENGTH_UNITS_PER_MM) for v in chain.pad_center[0].tolist()]
        values.update({self.pad_x[k]: pad[0], self.pad_y[k]: pad[1], self.pad_z[k]: pad[2]})
        values[self.abs_pad_y[k]] = abs(pad[1])

        hint = self.model.proto.solution_hint
        replaced = {var.index for var in self._hinted.get(k, ())}
        kept = [(i, v) for i, v in zip(hint.vars, hint.values, strict=True) if i not in replaced]
        self.model.clear_hints()
        for index, value in kept:
            self.model.add_hint(self.model.get_int_var_from_proto_index(index), value)
        for var, value in values.items():
            self.model.add_hint(var, value)
        self._hinted[k] = tuple(values)

    def clear_hints(self) -> None:
        """Remove every hint of the model (those of :meth:`hint` and any other)."""
        self.model.clear_hints()
        self._hinted.clear()

    def decode(self, solver) -> list:
        """Return the sequence of every slot in a solution, as tuples of module names.

        Parameters
        ----------
        solver : cp_model.CpSolver or cp_model.CpSolverSolutionCallback
            After a solve that found a solution, or inside a solution callback.

        Returns
        -------
        list of tuple of str
            One per slot; an unused slot reads as the empty sequence ``()``.

        Raises
        ------
        ValueError
            If the solver holds no solution.
        """
        if isinstance(solver, cp_model.CpSolver):
            status = solver.response_proto.status
            if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
                name = solver.status_name(status)
                raise ValueError(f"the solver holds no solution (status {name})")
        names = self.kit.names
        return [
            tuple(
                names[solver.value(self.module[k, i])]
                for i in range(self.length)
                if solver.boolean_value(self.present[k, i])
            )
            for k in range(self.slots)
        ]

    def pad_position(self, solver, k: int) -> np.ndarray:
        """Return slot k's pad centre relative to the jaw in a solution, (3,) float mm."""
        units = [solver.value(v[k]) for v in (self.pad_x, self.pad_y, self.pad_z)]
        return np.array(units, dtype=float) / LENGTH_UNITS_PER_MM

    def size(self) -> dict:
        """Return the numbers of variables and constraints of the whole CpModel."""
        proto = self.model.proto
        return {"variables": len(proto.variables), "constraints": len(proto.constraints)}


class _Variables:
    """Every variable of the model while it is built, in dicts keyed by index tuples."""

    def __init__(self):
        for name in (
            "module",
            "is_module",
            "present",
            "used",
            "n_modules",
            "orientation",
            "origin",
            "step",
            "offset",
            "box",
            "tip_offset",
            "tip_box",
            "pad_offset",
            "pad_extent",
            "normal_ok",
            "direction_ok",
            "pad_x",
            "pad_y",
            "pad_z",
            "abs_pad_y",
        ):
            setattr(self, name, {})


def build_sequence_model(
    kit: Kit,
    gripper: Gripper,
    slots: int = 1,
    *,
    model: cp_model.CpModel | None = None,
    max_length: int | None = None,
    all_used: bool = False,
    symmetry_breaking: bool = False,
    rules=RULES,
) -> SequenceModel:
    r"""Add K finger module sequences and the object-independent rules to a CP-SAT model.

    For slot k and position i, with module :math:`m_{k,i}` (or empty) in orientation
    :math:`o_{k,i}` and input interface :math:`t_{k,i}` (length units, jaw at x = 0):

    .. math::

        & o_{k,0} = o_\text{base}, \quad t_{k,0} = p_\text{base} \\
        & (o_{k,i},\, m_{k,i},\, o_{k,i+1},\, s_{k,i},\, h_{k,i}) \in \mathcal{T}_i,
          \quad t_{k,i+1} = t_{k,i} + s_{k,i} \\
        & H_{k,i} = t_{k,i} + h_{k,i}, \quad
          \text{pad}_k = t_{k,n} + c(o_{k,n}) \\
        & \textstyle\sum_i [m_{k,i} = t] \le \text{usable}_t, \quad
          \text{present}_{k,i+1} \Rightarrow \text{present}_{k,i} \\
        & \text{used}_k \Rightarrow \text{every rule of check\_chains}, \quad
          \lnot\,\text{used}_k \Rightarrow \text{slot } k \text{ is empty}

    where the table :math:`\mathcal{T}_i` lists, per reachable orientation and module,
    the next orientation, the step s and the box offsets h (:func:`module_tables` in
    length units). No objective is set.

    Parameters
    ----------
    kit : Kit
    gripper : Gripper
    slots : int
        K, the number of sequences.
    model : cp_model.CpModel, optional
        Add to this model (a new one by default). Variable names start with their dict's
        name, so build at most one sequence model per CpModel.
    max_length : int, optional
        Positions per slot, n; default (and at most) ``kit.max_modules``.
    all_used : bool
        Fix every ``used[k]`` to true (to enumerate the valid sequences).
    symmetry_breaking : bool
        Order interchangeable slots: used slots first, and the module codes of used
        slots strictly increasing lexicographically. Off by default.
    rules : collection of str
        The rules of :data:`~fingerplan.geometry.checks.RULES` to impose (all by
        default); with a subset the model accepts the sequences that break none of them.

    Returns
    -------
    SequenceModel

    Raises
    ------
    CatalogError
        If a length of the kit, or the gripper's jaw positions or housing, is not a
        multiple of 0.01 mm, so the model could not be exact.
    ValueError
        If ``slots < 1``, ``max_length < 0`` or a rule is unknown.
    """
    rules = frozenset(rules)
    if not rules <= set(RULES):
        unknown = ", ".join(sorted(rules - set(RULES)))
        raise ValueError(f"unknown rules {unknown}; the rules are {', '.join(RULES)}")
    missing = rules - set(RULE_CONSTRAINTS)
    if missing:
        raise ValueError(f"rules without constraints in the sequence model: {sorted(missing)}")
    if slots < 1:
        raise ValueError(f"slots must be >= 1, got {slots}")
    if max_length is not None and max_length < 0:
        raise ValueError(f"max_length must be >= 0, got {max_length}")

    # Data.
    model = cp_model.CpModel() if model is None else model
    data = _data(kit, gripper, module_tables(kit), max_length)

    # Variables.
    v = _Variables()
    for k in range(slots):
        _add_slot_variables(model, data, v, k)
    never = model.new_bool_var("never")
    model.add(never == 0)

    # Constraints.
    literals = _Literals(model)
    for k in range(slots):
        _add_sequence(model, kit, data, v, k, all_used)
        _add_kinematics(model, data, v, k)
        _add_rules(model, literals, data, v, k, rules)
    if symmetry_breaking:
        # Used slots come first, and used slots hold lexicographically increasing sequences.
        for k in range(slots - 1):
            model.add_implication(v.used[k + 1], v.used[k])
            left = [v.module[k, i] for i in range(data.n)]
            right = [v.module[k + 1, i] for i in range(data.n)]
            _add_lex_less(model, left, right, v.used[k + 1], f"{k}")

    return SequenceModel(
        model=model,
        kit=kit,
        gripper=gripper,
        slots=slots,
        length=data.n,
        empty_code=data.empty,
        module=v.module,
        is_module=v.is_module,
        present=v.present,
        used=v.used,
        n_modules=v.n_modules,
        orientation=v.orientation,
        origin=v.origin,
        box=v.box,
        tip_box=v.tip_box,
        base_box=data.base_box,
        pad_x=v.pad_x,
        pad_y=v.pad_y,
        pad_z=v.pad_z,
        abs_pad_y=v.abs_pad_y,
        lattice=data.lattice,
        _never=never,
    )


def _domain(values) -> cp_model.Domain:
    return cp_model.Domain.from_values(sorted({int(x) for x in np.ravel(values)}))


def _add_slot_variables(model: cp_model.CpModel, data: _Data, v: _Variables, k: int) -> None:
    n, codes = data.n, data.codes
    v.used[k] = model.new_bool_var(f"used_{k}")
    v.n_modules[k] = model.new_int_var(0, n, f"n_modules_{k}")
    for i in range(n):
        v.module[k, i] = model.new_int_var_from_domain(_domain(codes), f"module_{k}_{i}")
        v.present[k, i] = model.new_bool_var(f"present_{k}_{i}")
        for t in data.usable:
            v.is_module[k, i, t] = model.new_bool_var(f"is_module_{k}_{i}_{t}")
        rows = np.ix_(data.reach[i], codes)
        for d in range(3):
            domain = _domain(data.step[rows][..., d])
            v.step[k, i, d] = model.new_int_var_from_domain(domain, f"step_{k}_{i}_{_AXES[d]}")
        for c in range(6):
            domain = _domain(data.box[rows][..., c])
            v.offset[k, i, c] = model.new_int_var_from_domain(
                domain, f"offset_{k}_{i}_{_COORDS[c]}"
            )
    for i in range(n + 1):
        v.orientation[k, i] = model.new_int_var_from_domain(
            _domain(data.reach[i]), f"orientation_{k}_{i}"
        )
        bound = data.origin_bound[i]
        for d in range(3):
            v.origin[k, i, d] = model.new_int_var(-bound, bound, f"origin_{k}_{i}_{_AXES[d]}")
    tips = data.reach[n]
    for c in range(6):
        domain = _domain(data.tip_box[tips, c])
        v.tip_offset[k, c] = model.new_int_var_from_domain(domain, f"tip_offset_{k}_{_COORDS[c]}")
    for d in range(3):
        domain = _domain(data.pad_center[tips, d])
        v.pad_offset[k, d] = model.new_int_var_from_domain(domain, f"pad_offset_{k}_{_AXES[d]}")
        domain = _domain(data.pad_extent[tips, d])
        v.pad_extent[k, d] = model.new_int_var_from_domain(domain, f"pad_extent_{k}_{_AXES[d]}")
    v.normal_ok[k] = model.new_bool_var(f"normal_ok_{k}")
    v.direction_ok[k] = model.new_bool_var(f"direction_ok_{k}")
    bound = data.pad_bound
    v.pad_x[k] = model.new_int_var(-bound, bound, f"pad_x_{k}")
    v.pad_y[k] = model.new_int_var(-bound, bound, f"pad_y_{k}")
    v.pad_z[k] = model.new_int_var(-bound, bound, f"pad_z_{k}")
    v.abs_pad_y[k] = model.new_int_var(0, bound, f"abs_pad_y_{k}")
    for i in range(n):
        for c in range(6):
            v.box[k, i, c] = v.origin[k, i, c // 2] + v.offset[k, i, c]
    for c in range(6):
        v.tip_box[k, c] = v.origin[k, n, c // 2] + v.tip_offset[k, c]


def _add_sequence(model, kit: Kit, data: _Data, v: _Variables, k: int, all_used: bool) -> None:
    n = data.n
    # Each position holds exactly one module or is empty, and module[k, i] says which.
    for i in range(n):
        model.add_exactly_one([*(v.is_module[k, i, t] for t in data.usable), ~v.present[k, i]])
        for t in data.usable:
            model.add(v.module[k, i] == t).only_enforce_if(v.is_module[k, i, t])
            model.add(v.module[k, i] != t).only_enforce_if(~v.is_module[k, i, t])
        model.add(v.module[k, i] == data.empty).only_enforce_if(~v.present[k, i])

    # Empty positions only trail the sequence.
    for i in range(n - 1):
        model.add_implication(v.present[k, i + 1], v.present[k, i])
    model.add(v.n_modules[k] == sum(v.present[k, i] for i in range(n)))

    # A finger uses no more of a module than the kit holds of it and of its mirror.
    for t in data.usable:
        used_t = sum(v.is_module[k, i, t] for i in range(n))
        model.add(used_t <= int(kit.usable_counts[t]))

    # An unused slot holds the empty sequence.
    if all_used:
        model.add(v.used[k] == 1)
    if n:
        model.add_implication(~v.used[k], ~v.present[k, 0])


def _add_kinematics(model, data: _Data, v: _Variables, k: int) -> None:
    n = data.n
    # The base fixes the first frame and interface.
    model.add(v.orientation[k, 0] == data.base_turn)
    for d in range(3):
        model.add(v.origin[k, 0, d] == data.base_step[d])

    # Each module turns the frame, steps the interface and occupies its box as the
    # kinematics table says for its orientation; an empty position keeps frame and
    # interface. One row per reachable orientation and module.
    for i in range(n):
        rows = [
            (o, t, int(data.turn[o, t]), *data.step[o, t].tolist(), *data.box[o, t].tolist())
            for o in data.reach[i]
            for t in data.codes
        ]
        columns = [v.orientation[k, i], v.module[k, i], v.orientation[k, i + 1]]
        columns += [v.step[k, i, d] for d in range(3)]
        columns += [v.offset[k, i, c] for c in range(6)]
        model.add_allowed_assignments(columns, rows)
        for d in range(3):
            model.add(v.origin[k, i + 1, d] == v.origin[k, i, d] + v.step[k, i, d])

    # The fingertip sits on the last interface; its orientation gives its box, its pad
    # centre and half extent, whether the pad faces -x and whether the tip points -z.
    rows = [
        (
            o,
            *data.tip_box[o].tolist(),
            *data.pad_center[o].tolist(),
            *data.pad_extent[o].tolist(),
            int(data.normal_ok[o]),
            int(data.direction_ok[o]),
        )
        for o in data.reach[n]
    ]
    columns = [v.orientation[k, n]]
    columns += [v.tip_offset[k, c] for c in range(6)]
    columns += [v.pad_offset[k, d] for d in range(3)]
    columns += [v.pad_extent[k, d] for d in range(3)]
    columns += [v.normal_ok[k], v.direction_ok[k]]
    model.add_allowed_assignments(columns, rows)
    for d, pad in enumerate((v.pad_x[k], v.pad_y[k], v.pad_z[k])):
        model.add(pad == v.origin[k, n, d] + v.pad_offset[k, d])
    model.add_abs_equality(v.abs_pad_y[k], v.pad_y[k])


@dataclass(eq=False, slots=True)
class _Slot:
    """What a rule's constraints are stated on: slot k of the model being built."""

    model: cp_model.CpModel
    literals: _Literals
    data: _Data
    v: _Variables
    k: int
    used: object
    pad_x: object
    pad_y: object
    pad_z: object
    chain: list
    """The chain's boxes: ``(name, six coordinates, literal under which it exists)``."""


RuleConstraints = Callable[[_Slot], None]
"""Adds one rule's constraints for one slot, binding when the slot is used."""

RULE_CONSTRAINTS: dict[str, RuleConstraints] = {}
"""Reason code of :data:`~fingerplan.geometry.checks.RULES` -> its constraints."""


def constraints(code: str) -> Callable[[RuleConstraints], RuleConstraints]:
    """Register the constraints of the float rule ``code`` of ``geometry.checks``."""

    def register(add: RuleConstraints) -> RuleConstraints:
        if code not in RULES:
            raise ValueError(f"{code!r} is not a rule of geometry.checks; register it there first")
        RULE_CONSTRAINTS[code] = add
        return add

    return register


def _add_rules(
    model, literals: _Literals, data: _Data, v: _Variables, k: int, rules: frozenset
) -> None:
    """Add the chosen rules of check_chains for slot k, binding when the slot is used."""
    n, used = data.n, v.used[k]
    # The chain's boxes: base, modules, tip, each with the literal under which it exists.
    chain = [("base", data.base_box, used)]
    for i in range(n):
        chain.append((f"m{i}", [v.box[k, i, c] for c in range(6)], v.present[k, i]))
    chain.append(("tip", [v.tip_box[k, c] for c in range(6)], used))
    slot = _Slot(model, literals, data, v, k, used, v.pad_x[k], v.pad_y[k], v.pad_z[k], chain)
    for code in RULES:  # in the order check_chains tests them
        if code in rules:
            RULE_CONSTRAINTS[code](slot)


@constraints("pad_normal")
def _pad_normal(s: _Slot) -> None:
    """Require the right pad to face -x."""
    s.model.add_implication(s.used, s.v.normal_ok[s.k])


@constraints("tip_direction")
def _tip_direction(s: _Slot) -> None:
    """Require the fingertip not to point -z."""
    s.model.add_implication(s.used, s.v.direction_ok[s.k])


@constraints("finger_length")
def _finger_length(s: _Slot) -> None:
    """Keep the pad centre no higher than the maximum finger length."""
    s.model.add(s.pad_z <= s.data.z_limit).only_enforce_if(s.used)


@constraints("projection")
def _projection(s: _Slot) -> None:
    """Eq. 12, exact on the pad lattice (see projection_table).

    x^2 + y^2 <= T[min(max(z, 0), w_max + 1)], with T[w_max + 1] = -1.
    """
    model, data, k = s.model, s.data, s.k
    q_bound = data.pad_bound // data.lattice
    q = [model.new_int_var(-q_bound, q_bound, f"pad_q_{k}_{a}") for a in _AXES]
    for d, pad in enumerate((s.pad_x, s.pad_y, s.pad_z)):
        model.add(pad == data.lattice * q[d])
    squares = [model.new_int_var(0, q_bound**2, f"pad_q2_{k}_{a}") for a in "xy"]
    for d in range(2):
        model.add_multiplication_equality(squares[d], [q[d], q[d]])
    height = model.new_int_var(0, q_bound, f"pad_height_{k}")
    model.add_max_equality(height, [q[2], 0])
    row = model.new_int_var(0, data.w_max + 1, f"projection_row_{k}")
    model.add_min_equality(row, [height, data.w_max + 1])
    lever_limit = model.new_int_var(-1, max(data.limit_table), f"lever_limit_{k}")
    model.add_element(row, list(data.limit_table), lever_limit)
    model.add(squares[0] + squares[1] <= lever_limit).only_enforce_if(s.used)


@constraints("below_base")
def _below_base(s: _Slot) -> None:
    """Keep every box above z = 0."""
    literals = s.literals
    for name, h, exists in s.chain:
        literals.require_one([literals.at_least_zero(f"above_{s.k}_{name}", h[4])], exists)


@constraints("housing")
def _housing(s: _Slot) -> None:
    """Keep every box, swept from the closed to the open jaw, out of the housing.

    Touching is allowed.
    """
    data, literals, k = s.data, s.literals, s.k
    hx0, hx1, hy0, hy1, hz0, hz1 = data.housing
    for name, h, exists in s.chain:
        gaps = (
            h[0] + data.jaw_closed - hx1,
            hx0 - (h[1] + data.jaw_open),
            h[2] - hy1,
            hy0 - h[3],
            h[4] - hz1,
            hz0 - h[5],
        )
        apart = [
            literals.at_least_zero(f"housing_{k}_{name}_{c}", gap) for c, gap in enumerate(gaps)
        ]
        literals.require_one(apart, exists)


@constraints("self_overlap")
def _self_overlap(s: _Slot) -> None:
    """Keep boxes of chain members that are not neighbours apart (touching is allowed).

    A member exists only if every earlier one does, so a pair binds when its later member
    exists; the tip neighbours the last module, so it pairs with chain member a when
    position a (the member after a) holds a module.
    """
    chain, literals, k = s.chain, s.literals, s.k
    for a in range(len(chain)):
        for b in range(a + 2, len(chain)):
            name_a, h_a, _ = chain[a]
            name_b, h_b, exists = chain[b]
            if name_b == "tip":
                exists = s.v.present[k, a]
            tag = f"{k}_{name_a}_{name_b}"
            apart = [lit for axis in range(3) for lit in literals.apart(h_a, h_b, axis, tag)]
            literals.require_one(apart, exists)


@constraints("gripping_space")
def _gripping_space(s: _Slot) -> None:
    """Keep every box but the fingertip's out of the space between the pads at full opening.

    The space is x in [-X, X] with X the pad centre's x in G, y and z the pad's extent
    (the box check_chains tests, whichever way the pad faces).
    """
    jaw, literals, k = s.data.jaw_open, s.literals, s.k
    pad_x, pad_y, pad_z = s.pad_x, s.pad_y, s.pad_z
    ext_y, ext_z = s.v.pad_extent[k, 1], s.v.pad_extent[k, 2]
    for name, h, exists in s.chain[:-1]:
        gaps = (
            h[0] - pad_x,
            -(h[1] + jaw) - (pad_x + jaw),
            h[2] - (pad_y + ext_y),
            (pad_y - ext_y) - h[3],
            h[4] - (pad_z + ext_z),
            (pad_z - ext_z) - h[5],
        )
        apart = [
            literals.at_least_zero(f"space_{k}_{name}_{c}", gap) for c, gap in enumerate(gaps)
        ]
        literals.require_one(apart, exists)


@constraints("fingers_touch")
def _fingers_touch(s: _Slot) -> None:
    """Keep the pads from crossing (X > 0) and the fingers apart at full opening.

    The left finger is the right one mirrored x -> -x, so right box a (x in G: a0 < a1)
    meets the mirror [-b1, -b0] of right box b exactly when a0 < -b0 and -b1 < a1, i.e.
    a0 + b0 < 0 < a1 + b1, and a and b overlap in y and z. That is symmetric in a and b,
    so each unordered pair is tested once; a = b means box a straddles x = 0.
    """
    jaw, literals, chain, k = s.data.jaw_open, s.literals, s.chain, s.k
    s.model.add(s.pad_x + jaw >= 1).only_enforce_if(s.used)
    for a in range(len(chain)):
        for b in range(a, len(chain)):
            name_a, h_a, exists_a = chain[a]
            name_b, h_b, exists_b = chain[b]
            exists = exists_a if name_b == "tip" else exists_b
            tag = f"{k}_{name_a}_{name_b}"
            apart = [
                literals.at_least_zero(f"mirror_{tag}_lo", h_a[0] + h_b[0] + 2 * jaw),
                literals.at_least_zero(f"mirror_{tag}_hi", -(h_a[1] + h_b[1] + 2 * jaw)),
            ]
            if a != b:
                apart += [lit for axis in (1, 2) for lit in literals.apart(h_a, h_b, axis, tag)]
            literals.require_one(apart, exists)


def _add_lex_less(model, left, right, enforce, tag: str) -> None:
    """Add ``enforce => left <lex right`` (strictly) for two equally long lists of IntVars."""
    equal_so_far = None  # literal: the prefixes before position i are equal
    for i, (a, b) in enumerate(zip(left, right, strict=True)):
        same = model.new_bool_var(f"lex_same_{tag}_{i}")
        model.add(a == b).only_enforce_if(same)
        model.add(a != b).only_enforce_if(~same)
        if equal_so_far is None:
            model.add(a <= b).only_enforce_if(enforce)
            equal_so_far = same
            continue
        model.add(a <= b).only_enforce_if([enforce, equal_so_far])
        equal = model.new_bool_var(f"lex_equal_{tag}_{i}")
        model.add_bool_and([equal_so_far, same]).only_enforce_if(equal)
        model.add_bool_or([~equal_so_far, ~same]).only_enforce_if(~equal)
        equal_so_far = equal
    if equal_so_far is None:
        model.add_bool_or([]).only_enforce_if(enforce)  # no positions: never strictly less
    else:
        model.add_implication(enforce, ~equal_so_far)
