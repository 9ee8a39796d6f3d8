"""Frozen domain records: modules, fingertips, kits, grippers and configurations.

All lengths are millimetres, forces newtons, times seconds. Arrays held by records are
read-only. A module's geometry is given in its own frame A (paper Fig. 12): origin at the
centre of the input interface, z out of the interface in the build direction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .errors import CatalogError
from .rotations import rotation_index

if TYPE_CHECKING:  # pragma: no cover
    from .setup import SetupTable

__all__ = ["Module", "InsertSpec", "Fingertip", "Kit", "Gripper", "Configuration"]


def _frozen(values, shape, name, where, dtype=float) -> np.ndarray:
    array = np.array(values, dtype=dtype)
    if array.shape != shape:
        raise CatalogError(f"{name} must have shape {shape}, got {array.shape}", where)
    if dtype is float and not np.all(np.isfinite(array)):
        raise CatalogError(f"{name} must be finite, got {values!r}", where)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False, slots=True)
class Module:
    """One module of a kit: an envelope box and an output interface.

    Parameters
    ----------
    name : str
        Unique within its kit (``"B_1"``).
    kind : str
        ``"base"``, ``"straight"``, ``"angled"`` or any label a kit uses.
    box : (6,) float
        Envelope ``(xmin, xmax, ymin, ymax, zmin, zmax)`` in frame A, mm.
    output_position : (3,) float
        Position ``p`` of the output interface in frame A, mm.
    output_rotation : (3, 3) int
        Orientation ``R`` of the output interface in frame A, a multiple of 90 degrees.
    mirror : str
        The module that is this one reflected in the xz-plane of A (itself for symmetric
        modules). The left finger uses the mirror of every module of the right finger.
    source : str
        Where the values come from.
    """

    name: str
    kind: str
    box: np.ndarray
    output_position: np.ndarray
    output_rotation: np.ndarray
    mirror: str = ""
    source: str = ""

    def __post_init__(self):
        where = f"module {self.name}"
        object.__setattr__(self, "box", _frozen(self.box, (6,), "box", where))
        object.__setattr__(
            self, "output_position", _frozen(self.output_position, (3,), "output_position", where)
        )
        rotation = _frozen(self.output_rotation, (3, 3), "output_rotation", where, np.int64)
        try:
            rotation_index(rotation)
        except KeyError:
            raise CatalogError("output_rotation is not an axis rotation", where) from None
        object.__setattr__(self, "output_rotation", rotation)
        b = self.box
        if not (b[0] < b[1] and b[2] < b[3] and b[4] < b[5]):
            raise CatalogError(f"box must have min < max on every axis, got {b.tolist()}", where)
        if not self.mirror:
            object.__setattr__(self, "mirror", self.name)

    @property
    def length(self) -> float:
        """Extent of the envelope along z of frame A, mm."""
        return float(self.box[5] - self.box[4])


@dataclass(frozen=True, eq=False, slots=True)
class InsertSpec:
    """The exchangeable insert a fingertip carries on its pad face, as a blank to be shaped.

    The blank is a block mounted on the pad face: ``size[0]`` and ``size[1]`` along the two
    pad axes (:attr:`Fingertip.pad_axes`, in x, y, z order, centred on the pad centre) and
    ``size[2]`` out of the pad face along its normal, towards the part. Its fastening holes
    are keep-out volumes: cylinders along the normal, drilled from the mounting face.

    Parameters
    ----------
    size : (3,) float
        Extent along the first and second pad axis and the thickness, mm.
    keepouts : (k, 4) float
        One row per fastening hole: ``(a, b, diameter, depth)``, its axis at ``(a, b)`` on
        the pad face relative to the pad centre along the two pad axes, its depth from the
        mounting face, mm.
    min_wall : float
        Least material between the shaped surface and the mounting face or a hole, mm.
    clearance : float
        Printing clearance: the part's imprint is grown by this much, mm.
    density : float
        Of the printed material, g/cm^3.
    assumed : tuple of str
        Keys whose values are assumed rather than taken from a source.
    source : str
    """

    size: np.ndarray
    keepouts: np.ndarray
    min_wall: float
    clearance: float
    density: float
    assumed: tuple = ()
    source: str = ""

    def __post_init__(self):
        where = "insert"
        size = _frozen(self.size, (3,), "size", where)
        if np.any(size <= 0):
            raise CatalogError(f"size must be positive, got {size.tolist()}", where)
        object.__setattr__(self, "size", size)
        holes = np.array(self.keepouts, dtype=float).reshape(-1, 4)
        holes = _frozen(holes, (len(holes), 4), "keepouts", where)
        for i, (a, b, diameter, depth) in enumerate(holes):
            if diameter <= 0 or not 0 < depth <= size[2]:
                raise CatalogError(
                    f"keepout {i} must have a positive diameter and a depth in (0, "
                    f"{size[2]:g}], got diameter {diameter:g}, depth {depth:g}",
                    where,
                )
            if abs(a) + diameter / 2 > size[0] / 2 or abs(b) + diameter / 2 > size[1] / 2:
                raise CatalogError(
                    f"keepout {i} must lie inside the block's face, got its axis at "
                    f"({a:g}, {b:g}) with diameter {diameter:g}",
                    where,
                )
        object.__setattr__(self, "keepouts", holes)
        for key in ("min_wall", "clearance", "density"):
            value = getattr(self, key)
            if isinstance(value, bool) or not np.isfinite(value) or value < 0:
                raise CatalogError(f"{key} must be a finite number >= 0, got {value!r}", where)
            object.__setattr__(self, key, float(value))
        if self.density <= 0:
            raise CatalogError(f"density must be positive, got {self.density!r}", where)
        if not self.min_wall + self.clearance < size[2]:
            raise CatalogError(
                f"min_wall + clearance must be less than the thickness {size[2]:g}, got "
                f"{self.min_wall:g} + {self.clearance:g}",
                where,
            )
        object.__setattr__(self, "assumed", tuple(self.assumed))

    @property
    def thickness(self) -> float:
        """Extent out of the pad face, mm."""
        return float(self.size[2])

    @property
    def volume(self) -> float:
        """Volume of the unshaped block, mm^3."""
        return float(np.prod(self.size))


@dataclass(frozen=True, eq=False, slots=True)
class Fingertip:
    """The last module of a finger, carrying the active pad.

    Parameters
    ----------
    name : str
    box : (6,) float
        Envelope in frame A, mm.
    pad_center : (3,) float
        Centre of the pad in frame A, mm.
    pad_normal : (3,) int
        Outward unit normal of the pad in frame A, along an axis (``(-1, 0, 0)``).
    pad_size : (2,) float
        Pad extent along the two A axes orthogonal to the normal, in x, y, z order, mm.
    source : str
    insert : InsertSpec or None
        The exchangeable insert the pad face can carry, if the kit declares one.
    """

    name: str
    box: np.ndarray
    pad_center: np.ndarray
    pad_normal: np.ndarray
    pad_size: np.ndarray
    source: str = ""
    insert: InsertSpec | None = None

    def __post_init__(self):
        where = f"fingertip {self.name}"
        object.__setattr__(self, "box", _frozen(self.box, (6,), "box", where))
        object.__setattr__(self, "pad_center", _frozen(self.pad_center, (3,), "pad_center", where))
        normal = np.array(self.pad_normal, dtype=float)
        if normal.shape != (3,) or sorted(np.abs(normal).tolist()) != [0.0, 0.0, 1.0]:
            raise CatalogError(
                f"pad_normal must be a unit vector along an axis, got {self.pad_normal!r}", where
            )
        object.__setattr__(self, "pad_normal", _frozen(normal, (3,), "pad_normal", where, np.int64))
        size = _frozen(self.pad_size, (2,), "pad_size", where)
        if np.any(size <= 0):
            raise CatalogError(f"pad_size must be positive, got {size.tolist()}", where)
        object.__setattr__(self, "pad_size", size)
        b = self.box
        if not (b[0] < b[1] and b[2] < b[3] and b[4] < b[5]):
            raise CatalogError(f"box must have min < max on every axis, got {b.tolist()}", where)
        if self.insert is not None and not isinstance(self.insert, InsertSpec):
            raise CatalogError("insert must be an InsertSpec", where)

    @property
    def pad_axes(self) -> np.ndarray:
        """The two unit axes (2, 3) of frame A spanning the pad, in x, y, z order."""
        axes = [np.eye(3, dtype=np.int64)[i] for i in range(3) if self.pad_normal[i] == 0]
        return np.stack(axes)

    @property
    def output_position(self) -> np.ndarray:
        """A fingertip has no output; kinematics treats it as ending the chain."""
        return np.zeros(3)

    @property
    def output_rotation(self) -> np.ndarray:
        """Identity: nothing is mounted on a fingertip."""
        return np.eye(3, dtype=np.int64)


@dataclass(frozen=True, eq=False, slots=True)
class Kit:
    """A construction kit: base, fingertip and the modules between them, with counts.

    Parameters
    ----------
    name : str
    base : Module
        Fixed first module of every finger (gripper-specific adapter).
    tip : Fingertip
        Fixed last module of every finger.
    modules : tuple of Module
        The modules that may appear between base and tip, in catalog order.
    counts : (T,) int
        How many of each module one finger may use (the physical kit holds two sets).
    description, source : str
    path : str
        The file the kit was read from, or ``""``.
    setup : SetupTable or None
        MTM times of the manual operations of a changeover (the ``[setup]`` table).
    prices : mapping
        Price of one piece of a module, the base or the tip, by name (those the file gives).
    currency : str
        Of the prices.
    """

    name: str
    base: Module
    tip: Fingertip
    modules: tuple
    counts: np.ndarray
    description: str = ""
    source: str = ""
    path: str = ""
    # Shop floor: setup times, prices.
    setup: SetupTable | None = None
    prices: Mapping[str, float] = field(default_factory=dict)
    currency: str = ""
    _index: dict = field(default=None, repr=False)

    def __post_init__(self):
        where = f"kit {self.name}"
        object.__setattr__(self, "modules", tuple(self.modules))
        counts = _frozen(self.counts, (len(self.modules),), "counts", where, np.int64)
        if np.any(counts < 0):
            raise CatalogError("module counts must be >= 0", where)
        object.__setattr__(self, "counts", counts)
        names = [m.name for m in self.modules]
        if len(set(names)) != len(names):
            raise CatalogError(f"module names must be unique, got {names}", where)
        reserved = {self.base.name, self.tip.name} & set(names)
        if reserved:
            raise CatalogError(f"{sorted(reserved)} is the base or the tip, not a module", where)
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(names)})
        for m in self.modules:
            if m.mirror not in self._index:
                raise CatalogError(f"mirror {m.mirror!r} is not a module of the kit", where)
            if self.modules[self._index[m.mirror]].mirror != m.name:
                raise CatalogError(
                    f"mirror of {m.name} is {m.mirror}, but mirror of {m.mirror} is not {m.name}",
                    where,
                )
        self._check_shop_floor(where)

    def _check_shop_floor(self, where: str) -> None:
        """Check the prices and the setup table's modules against the kit."""
        pieces = {self.base.name, self.tip.name, *self._index}
        prices = dict(self.prices)
        for name, price in prices.items():
            if name not in pieces:
                raise CatalogError(f"a price for {name!r}, which is not in the kit", where)
            if isinstance(price, bool) or not isinstance(price, (int, float)):
                raise CatalogError(f"price of {name} must be a number, got {price!r}", where)
            if not (math.isfinite(price) and price >= 0):
                raise CatalogError(f"price of {name} must be a number >= 0, got {price!r}", where)
        object.__setattr__(self, "prices", {n: float(p) for n, p in prices.items()})
        if self.setup is not None:
            from .setup import check_turnable

            check_turnable(self, self.setup.turnable)

    @property
    def names(self) -> tuple:
        """Names of the modules between base and tip, in catalog order."""
        return tuple(m.name for m in self.modules)

    @property
    def mirror_index(self) -> np.ndarray:
        """``mirror_index[t]`` is the index of the mirror of module ``t``."""
        return np.array([self._index[m.mirror] for m in self.modules], dtype=np.int64)

    @property
    def usable_counts(self) -> np.ndarray:
        """Counts one right finger may use so that its mirrored left finger fits the kit too.

        The left finger uses the mirror of each module of the right finger, so a module
        can be used at most as often as both it and its mirror are available.
        """
        return np.minimum(self.counts, self.counts[self.mirror_index])

    @property
    def max_modules(self) -> int:
        """Largest number of modules between base and tip on one finger."""
        return int(self.usable_counts.sum())

    def index(self, name: str) -> int:
        """Return the index of a module by name.

        Raises
        ------
        CatalogError
            If the kit has no module of that name.
        """
        try:
            return self._index[name]
        except KeyError:
            raise CatalogError(
                f"unknown module {name!r}; the kit has {', '.join(self.names)}", f"kit {self.name}"
            ) from None


@dataclass(frozen=True, eq=False, slots=True)
class Gripper:
    """A two-finger parallel gripper, in its frame G (paper Fig. 13).

    Parameters
    ----------
    name : str
    stroke : float
        Travel per jaw, mm.
    jaw_closed_x : float
        x of the right jaw's interface centre when closed, mm; open is ``+ stroke``.
    force_min, force_max : float
        Gripping force range, N.
    max_finger_length : float
        Largest allowed z of the pad centre, mm.
    projection_a, projection_b : float
        Parameters of the projection limit (paper eq. 10-12), mm.
    max_moments_Nm : (3,) float
        Permissible static moments Mx, My, Mz on a jaw, N m.
    housing : (6,) float
        Box of the housing in G, ``(xmin, xmax, ymin, ymax, zmin, zmax)``, mm.
    closing_time : float
        Time for a full stroke, s.
    assumed : tuple of str
        Keys whose values are assumed rather than taken from a datasheet.
    projection_curve : (k, 2) float
        Datasheet points (Y, Z_max) of the projection limit, mm, if known.
    """

    name: str
    stroke: float
    jaw_closed_x: float
    force_min: float
    force_max: float
    max_finger_length: float
    projection_a: float
    projection_b: float
    max_moments_Nm: np.ndarray
    housing: np.ndarray
    closing_time: float
    assumed: tuple = ()
    projection_curve: np.ndarray = None
    description: str = ""
    source: str = ""
    path: str = ""

    def __post_init__(self):
        where = f"gripper {self.name}"
        for key in (
            "stroke",
            "force_max",
            "max_finger_length",
            "projection_a",
            "projection_b",
            "closing_time",
        ):
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                raise CatalogError(f"{key} must be a positive number, got {value!r}", where)
        if not (0 <= self.force_min <= self.force_max):
            raise CatalogError("gripping force must satisfy 0 <= min <= max", where)
        object.__setattr__(
            self, "max_moments_Nm", _frozen(self.max_moments_Nm, (3,), "max_moments_Nm", where)
        )
        object.__setattr__(self, "housing", _frozen(self.housing, (6,), "housing", where))
        curve = np.zeros((0, 2)) if self.projection_curve is None else self.projection_curve
        curve = np.array(curve, dtype=float).reshape(-1, 2)
        curve.setflags(write=False)
        object.__setattr__(self, "projection_curve", curve)
        object.__setattr__(self, "assumed", tuple(self.assumed))

    @property
    def jaw_open_x(self) -> float:
        """X of the right jaw at full opening, mm."""
        return self.jaw_closed_x + self.stroke

    @property
    def jaw_speed(self) -> float:
        """Average jaw speed over a full stroke, mm/s."""
        return self.stroke / self.closing_time

    def projection_limit(self, lever: np.ndarray) -> np.ndarray:
        """Largest allowed pad z for a lever arm ``sqrt(X^2 + Y^2)`` (paper eq. 11-12).

        Parameters
        ----------
        lever : (n,) float
            Horizontal distance of the pad centre from the jaw, mm.

        Returns
        -------
        (n,) float
            ``b * sqrt(1 - lever / a)``, and ``-inf`` where ``lever > a``.
        """
        ratio = 1.0 - np.asarray(lever, dtype=float) / self.projection_a
        with np.errstate(invalid="ignore"):
            limit = self.projection_b * np.sqrt(np.where(ratio >= 0, ratio, np.nan))
        return np.where(ratio >= 0, limit, -np.inf)


@dataclass(frozen=True, eq=False, slots=True)
class Configuration:
    """A finger configuration: the modules of the right finger between base and tip.

    The left finger is the mirror image (every module replaced by its mirror) mounted on
    the left jaw, so the two pads face each other.

    Parameters
    ----------
    kit : Kit
    sequence : tuple of str
        Module names from the base outwards, base and tip excluded.
    """

    kit: Kit
    sequence: tuple

    def __post_init__(self):
        object.__setattr__(self, "sequence", tuple(self.sequence))
        used = np.zeros(len(self.kit.modules), dtype=np.int64)
        for name in self.sequence:
            used[self.kit.index(name)] += 1
        over = np.flatnonzero(used > self.kit.usable_counts)
        if over.size:
            names = ", ".join(self.kit.names[i] for i in over)
            raise CatalogError(f"uses more {names} than the kit holds", f"configuration {self}")

    @property
    def indices(self) -> np.ndarray:
        """Module indices of the right finger, (n,) int."""
        return np.array([self.kit.index(n) for n in self.sequence], dtype=np.int64)

    @property
    def left_sequence(self) -> tuple:
        """Module names of the left finger: the mirror of each right-finger module."""
        return tuple(self.kit.modules[self.kit.index(n)].mirror for n in self.sequence)

    @property
    def right_modules(self) -> tuple:
        """Every module of the right finger in mounting order, base and tip included."""
        return (self.kit.base.name, *self.sequence, self.kit.tip.name)

    @property
    def left_modules(self) -> tuple:
        """Every module of the left finger in mounting order, base and tip included."""
        return (self.kit.base.name, *self.left_sequence, self.kit.tip.name)

    @property
    def label(self) -> str:
        """The right finger as ``A-B_1-C_1-D``."""
        return "-".join(self.right_modules)

    def __str__(self) -> str:
        return self.label
