"""The design space of a kit: which module types, how many of each, at what cost.

A :class:`DesignSpace` is made from a starting kit and the user's bounds:

- the **module types**: the starting kit's straight modules replaced, if lengths are
  given, by one straight module per standard length (a copy of the template module with
  that length; a module of the kit that already has the length keeps its name, price and
  source), and every other module (angled ones) as it is in the kit; base and fingertip
  as in the kit;
- a **count per group** between a lower and an upper bound, per finger: a group is a
  module, or a module and its mirror (the left finger uses the mirror of every module of
  the right one, so the two are held in equal number);
- the **cost** of a design: the sum of price x count over the modules of one finger set
  (the kit holds two), the base's and the tip's prices added where they are priced;
  without prices, the number of modules per finger.

A *design* is a count vector; :meth:`DesignSpace.kit` is the kit it stands for.
:func:`universe` enumerates the valid sequences (those the gripper accepts, regardless of
the part) of every design of cost at most a budget: the sequences whose cheapest design
costs no more than the budget.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fingerplan.geometry.checks import TOL, check_chains
from fingerplan.geometry.kinematics import (
    Chains,
    boxes_overlap,
    forward_kinematics,
    mirror_x,
    module_tables,
)
from fingerplan.model import EMPTY, Gripper, InputError, Kit, Module, SequenceSet
from fingerplan.model.catalog import MAX_COUNT
from fingerplan.model.kitfile import kit_prices

__all__ = [
    "Bounds",
    "DesignSpace",
    "Universe",
    "named_values",
    "parse_counts",
    "parse_lengths",
    "parse_prices",
    "universe",
    "DEFAULT_MAX_COUNT",
]

DEFAULT_MAX_COUNT = 4
"""Upper bound of every module's count per finger unless the user gives one."""

PRICE_DECIMALS = 6
"""Prices are exact to this many decimals (the cost is optimised in integer units)."""


def _integer(text: str, where: str) -> int:
    text = text.strip()
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"expected a whole number, got {text!r}", where) from None
    if value < 0:
        raise InputError(f"a count cannot be negative, got {value}", where)
    if value > MAX_COUNT:
        raise InputError(f"a count is at most {MAX_COUNT}, got {value}", where)
    return value


def parse_counts(text, option: str) -> tuple:
    """Read a count bound: ``N`` for every module, ``M=N`` for one, joined with commas.

    Returns
    -------
    (int or None, dict)
        The bound for every module not named, and ``{module: bound}``.

    Raises
    ------
    InputError
        For a count that is not a whole number, is negative or is given twice.
    """
    if text is None:
        return None, {}
    if isinstance(text, int) and not isinstance(text, bool):
        return _integer(str(text), option), {}
    default, named = None, {}
    for item in (s.strip() for s in str(text).split(",")):
        if not item:
            continue
        name, sep, value = item.partition("=")
        if not sep:
            if default is not None:
                raise InputError(f"two bounds for every module: {text!r}", option)
            default = _integer(item, option)
            continue
        name = name.strip()
        if not name:
            raise InputError(f"expected MODULE=N, got {item!r}", option)
        if name in named:
            raise InputError(f"{name} is given twice", option)
        named[name] = _integer(value, f"{option} {name}")
    return default, named


def parse_lengths(text) -> tuple:
    """Read standard lengths: ``L,L,...`` or ``MODULE=L,L,...`` (MODULE the template).

    Returns
    -------
    (str or None, tuple of float)
        The template module (None: the kit's first straight module) and the lengths, mm.

    Raises
    ------
    InputError
        For a length that is not a positive number, or one listed twice.
    """
    if text is None:
        return None, ()
    if not isinstance(text, str):
        values, template = list(text), None
    else:
        template, sep, rest = text.partition("=")
        if not sep:
            template, rest = None, text
        else:
            template = template.strip() or None
        values = [v.strip() for v in rest.split(",") if v.strip()]
    lengths = []
    for raw in values:
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise InputError(f"a length must be a number (mm), got {raw!r}", "--lengths") from None
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"a length must be positive, got {raw!r}", "--lengths")
        if value in lengths:
            raise InputError(f"{value:g} mm is listed twice", "--lengths")
        lengths.append(value)
    if not lengths:
        raise InputError("expected at least one length, e.g. 15,25,40,63,100", "--lengths")
    return template, tuple(lengths)


def named_values(text, form: str, option: str) -> list:
    """Read ``NAME=VALUE,...`` (or a dict) into ``(name, value)`` pairs, values unread.

    Raises
    ------
    InputError
        For an item without ``=``: "expected ``form``", naming ``option``.
    """
    if isinstance(text, dict):
        return list(text.items())
    items = []
    for item in (s.strip() for s in str(text).split(",")):
        if not item:
            continue
        name, sep, value = item.partition("=")
        if not sep:
            raise InputError(f"expected {form}, got {item!r}", option)
        items.append((name.strip(), value.strip()))
    return items


def parse_prices(text) -> dict:
    """Read ``MODULE=PRICE,...`` (prices of modules the kit file does not price)."""
    if not text:
        return {}
    out = {}
    for name, value in named_values(text, "MODULE=PRICE", "--prices"):
        try:
            price = float(value)
        except (TypeError, ValueError):
            raise InputError(
                f"the price of {name} must be a number, got {value!r}", "--prices"
            ) from None
        if not (math.isfinite(price) and price >= 0):
            raise InputError(f"the price of {name} must be >= 0, got {value!r}", "--prices")
        out[name] = price
    return out


@dataclass(frozen=True, eq=False, slots=True)
class Bounds:
    """What the user bounds: counts per finger and the standard lengths.

    Attributes
    ----------
    max_count, min_count : int or str or None
        ``N`` for every module, or text ``"N,M=N,..."`` (see :func:`parse_counts`);
        default :data:`DEFAULT_MAX_COUNT` and 0.
    lengths : str or sequence of float or None
        Standard lengths of the straight modules (see :func:`parse_lengths`); None keeps
        the kit's straight modules.
    prices : str or dict or None
        Prices of modules the kit does not price (see :func:`parse_prices`).
    """

    max_count: object = DEFAULT_MAX_COUNT
    min_count: object = 0
    lengths: object = None
    prices: object = None


def _is_straight(module: Module) -> bool:
    return module.kind == "straight" and np.array_equal(module.output_rotation, np.eye(3))


def _same_section(a: Module, b: Module) -> bool:
    return bool(
        np.array_equal(a.box[:4], b.box[:4])
        and a.box[4] == b.box[4]
        and np.array_equal(a.output_position[:2], b.output_position[:2])
    )


def _length_name(prefix: str, length: float, taken: set) -> str:
    text = f"{length:g}".replace(".", "p").replace("-", "m")
    name = f"{prefix}_{text}mm"
    k = 2
    while name in taken:
        name, k = f"{prefix}_{text}mm_{k}", k + 1
    return name


def _resized(module: Module, length: float, name: str) -> Module:
    box = module.box.copy()
    box[5] = box[4] + length
    source = f"{module.source}; " if module.source else ""
    return Module(
        name,
        module.kind,
        box,
        np.array([*module.output_position[:2], box[4] + length]),
        module.output_rotation,
        mirror=name,
        source=f"{source}{module.name} at the standard length {length:g} mm",
    )


def _scale_of(prices) -> int:
    """Smallest power of ten that makes every price an integer (within PRICE_DECIMALS)."""
    for k in range(PRICE_DECIMALS + 1):
        scale = 10**k
        if all(abs(p * scale - round(p * scale)) <= 1e-9 * max(1.0, p * scale) for p in prices):
            return scale
    raise InputError(
        f"prices must have at most {PRICE_DECIMALS} decimals", "--prices or the kit's prices"
    )


@dataclass(frozen=True, eq=False, slots=True)
class DesignSpace:
    """The kits a design may be: module types, bounds per group, prices.

    Attributes
    ----------
    start : Kit
        The starting kit.
    modules : tuple of Module
        Every module type of the space.
    groups : tuple of tuple of int
        Indices into ``modules`` sharing one count (a module and its mirror).
    low, high : (G,) int
        Bounds on each group's count, per finger.
    prices : (T,) float
        Price of each module type (1 for every module without prices).
    base_price : float
        Price of the base and the tip together (0 without prices).
    currency : str
        ``"modules"`` without prices.
    assumed_prices : tuple of str
        Modules whose price was interpolated from the kit's straight modules.
    lengths : tuple of float
        The standard lengths (empty: the kit's straight modules as they are).
    template : str
        The straight module the standard lengths copy ("" without lengths).
    """

    start: Kit
    modules: tuple
    groups: tuple
    low: np.ndarray
    high: np.ndarray
    prices: np.ndarray
    base_price: float
    currency: str
    assumed_prices: tuple = ()
    lengths: tuple = ()
    template: str = ""

    @classmethod
    def build(cls, kit: Kit, bounds: Bounds | None = None) -> DesignSpace:
        """Make the space from a starting kit and bounds.

        Raises
        ------
        InputError
            For a bound that is negative, not a whole number, below the lower bound, given
            differently for a module and its mirror, or for a module not in the space; a
            template in ``lengths`` that is not a straight module of the kit.
        """
        bounds = bounds or Bounds()
        template_name, lengths = parse_lengths(bounds.lengths)
        modules = list(kit.modules)
        source_of: dict = {}
        template = ""
        if lengths:
            straight = [m for m in modules if _is_straight(m)]
            if template_name is None:
                if not straight:
                    raise InputError(
                        "the kit has no straight module to make the standard lengths from",
                        "--lengths",
                    )
                base = straight[0]
            else:
                names = [m.name for m in modules]
                if template_name not in names:
                    raise InputError(
                        f"unknown module {template_name!r}; the kit's straight modules are "
                        + ", ".join(m.name for m in straight),
                        "--lengths",
                    )
                base = modules[names.index(template_name)]
                if not _is_straight(base):
                    raise InputError(
                        f"{base.name} is {base.kind}, not a straight module; the straight "
                        "modules are " + ", ".join(m.name for m in straight),
                        "--lengths",
                    )
            template = base.name
            family = [m for m in straight if _same_section(m, base)]
            by_length = {round(m.length, 9): m for m in family}
            taken = {m.name for m in modules} | {kit.base.name, kit.tip.name}
            prefix = base.name.split("_")[0] or base.name
            made = []
            for length in sorted(lengths):
                own = by_length.get(round(length, 9))
                if own is not None and np.isclose(own.output_position[2], own.box[4] + length):
                    made.append(own)
                    continue
                name = _length_name(prefix, length, taken)
                taken.add(name)
                made.append(_resized(base, length, name))
                source_of[name] = base.name
            others = [m for m in modules if m not in family]
            modules = made + others
        names = [m.name for m in modules]
        index = {n: i for i, n in enumerate(names)}
        groups: list = []
        seen: set = set()
        for i, m in enumerate(modules):
            if i in seen:
                continue
            j = index[m.mirror]
            group = (i,) if j == i else (min(i, j), max(i, j))
            seen.update(group)
            groups.append(group)
        max_default, max_named = parse_counts(bounds.max_count, "--max-count")
        min_default, min_named = parse_counts(bounds.min_count, "--min-count")
        max_default = DEFAULT_MAX_COUNT if max_default is None else max_default
        min_default = 0 if min_default is None else min_default
        for option, named in (("--max-count", max_named), ("--min-count", min_named)):
            for name in named:
                if name not in index:
                    raise InputError(
                        f"unknown module {name!r}; the design space has {', '.join(names)}",
                        option,
                    )
        low: list = []
        high: list = []
        for group in groups:
            members = [names[i] for i in group]
            for option, named, default, out in (
                ("--max-count", max_named, max_default, high),
                ("--min-count", min_named, min_default, low),
            ):
                given = {named[n] for n in members if n in named}
                if len(given) > 1:
                    raise InputError(
                        f"{' and '.join(members)} are mirrors and share one count; "
                        f"give them one bound, not {sorted(given)}",
                        option,
                    )
                out.append(given.pop() if given else default)
            if low[-1] > high[-1]:
                raise InputError(
                    f"the maximum count of {'/'.join(members)} ({high[-1]}) is below its "
                    f"minimum ({low[-1]})",
                    "--max-count / --min-count",
                )
        prices, base_price, currency, assumed = _prices(kit, modules, source_of, bounds.prices)
        return cls(
            start=kit,
            modules=tuple(modules),
            groups=tuple(groups),
            low=np.array(low, dtype=np.int64),
            high=np.array(high, dtype=np.int64),
            prices=prices,
            base_price=base_price,
            currency=currency,
            assumed_prices=assumed,
            lengths=tuple(sorted(lengths)),
            template=template,
        )

    @property
    def names(self) -> tuple:
        """Module type names."""
        return tuple(m.name for m in self.modules)

    @property
    def priced(self) -> bool:
        """Whether the cost is in money (the kit or the user gave prices)."""
        return self.currency != "modules"

    def group_of(self) -> np.ndarray:
        """(T,) int: the group of each module type."""
        out = np.zeros(len(self.modules), dtype=np.int64)
        for g, members in enumerate(self.groups):
            out[list(members)] = g
        return out

    def module_counts(self, counts) -> np.ndarray:
        """(T,) int counts per module type of a design given per group."""
        return np.asarray(counts, dtype=np.int64)[self.group_of()]

    def group_prices(self) -> np.ndarray:
        """(G,) float: price of one count of each group (a mirror pair: both modules)."""
        return np.array([sum(self.prices[i] for i in g) for g in self.groups])

    def price_scale(self) -> int:
        """Power of ten turning every price into an integer."""
        return _scale_of([*self.prices.tolist(), self.base_price])

    def cost(self, counts) -> float:
        """Cost of a design (counts per group): one finger set, base and tip included."""
        return float(np.dot(self.group_prices(), counts) + self.base_price)

    def sizes(self) -> np.ndarray:
        """(G,) int: modules per finger one count of each group adds."""
        return np.array([len(g) for g in self.groups], dtype=np.int64)

    def kit(self, counts, name: str = "", description: str = "", keep_zero: bool = False) -> Kit:
        """Return the kit of a design (counts per group).

        Parameters
        ----------
        counts : (G,) int
        name, description : str
        keep_zero : bool
            Keep module types with count 0 (default: only those the design holds, or the
            first type at count 0 if it holds none, since a kit lists at least one).
        """
        per_module = self.module_counts(counts)
        keep = [i for i in range(len(self.modules)) if keep_zero or per_module[i] > 0]
        if not keep:
            keep = [0]
            if self.modules[0].mirror != self.modules[0].name:
                keep.append(self.names.index(self.modules[0].mirror))
        start = self.start
        modules = tuple(self.modules[i] for i in keep)
        names = {m.name for m in modules}
        prices = {}
        if self.priced:
            prices = {self.names[i]: float(self.prices[i]) for i in keep}
            own = dict(start.prices)
            for piece in (start.base.name, start.tip.name):
                if piece in own:
                    prices[piece] = float(own[piece])
        setup = start.setup
        if setup is not None:
            # Turnable groups name only the modules this kit holds (two or more of them).
            groups = tuple(
                kept
                for kept in (tuple(m for m in g if m in names) for g in setup.turnable)
                if len(kept) >= 2
            )
            setup = replace(setup, turnable=groups)
        return Kit(
            name=name or f"{start.name}-designed",
            base=start.base,
            tip=start.tip,
            modules=modules,
            counts=per_module[keep],
            description=description or start.description,
            source=start.source,
            setup=setup,
            prices=prices,
            currency=self.currency if prices else "",
        )

    def envelope(self) -> Kit:
        """Return the kit with every group at its upper bound (it holds every design's)."""
        return self.kit(self.high, name=f"{self.start.name}-space", keep_zero=True)

    def counts_of(self, kit: Kit) -> np.ndarray | None:
        """Return a kit's counts per group if the kit is a design of this space, else None.

        A module the kit holds must be a type of the space with the same geometry.
        """
        counts = np.zeros(len(self.groups), dtype=np.int64)
        group = self.group_of()
        names = self.names
        for module, count in zip(kit.modules, kit.usable_counts.tolist(), strict=True):
            if count == 0:
                continue
            if module.name not in names:
                return None
            own = self.modules[names.index(module.name)]
            if not (
                np.array_equal(own.box, module.box)
                and np.array_equal(own.output_position, module.output_position)
                and np.array_equal(own.output_rotation, module.output_rotation)
            ):
                return None
            g = group[names.index(module.name)]
            counts[g] = max(counts[g], count)
        return counts

    def need_of(self, configurations) -> np.ndarray | None:
        """Return the least counts per group that build every configuration (None: cannot)."""
        counts = np.zeros(len(self.groups), dtype=np.int64)
        names = self.names
        group = self.group_of()
        for config in configurations:
            used: dict = {}
            for name in config.sequence:
                if name not in names:
                    return None
                used[name] = used.get(name, 0) + 1
            for name, n in used.items():
                g = group[names.index(name)]
                counts[g] = max(counts[g], n)
        return np.maximum(counts, self.low)

    def to_dict(self) -> dict:
        """Return the space as a JSON-ready dict (what the design optimum is proven over)."""
        names = self.names
        return {
            "starting_kit": self.start.name,
            "base": self.start.base.name,
            "tip": self.start.tip.name,
            "lengths": list(self.lengths),
            "length_template": self.template or None,
            "modules": [
                {
                    "name": m.name,
                    "kind": m.kind,
                    "length": m.length,
                    "mirror": m.mirror,
                    "price": float(self.prices[i]),
                }
                for i, m in enumerate(self.modules)
            ],
            "groups": [
                {
                    "modules": [names[i] for i in g],
                    "min": int(self.low[k]),
                    "max": int(self.high[k]),
                }
                for k, g in enumerate(self.groups)
            ],
            "designs": int(np.prod(self.high - self.low + 1)),
            "currency": self.currency,
            "base_and_tip_price": self.base_price,
            "assumed_prices": list(self.assumed_prices),
        }


def _prices(kit: Kit, modules, source_of: dict, given) -> tuple:
    """Prices per module type, base and tip, the currency, and the assumed ones."""
    known, currency = kit_prices(kit)
    extra = parse_prices(given)
    names = [m.name for m in modules]
    allowed = set(names) | {kit.base.name, kit.tip.name}
    for name in extra:
        if name not in allowed:
            raise InputError(
                f"unknown module {name!r}; the design space has {', '.join(names)}", "--prices"
            )
    known = {**known, **extra}
    if not known:
        return np.ones(len(modules)), 0.0, "modules", ()
    if not currency:
        currency = "units"
    assumed = []
    prices = []
    for m in modules:
        if m.name in known:
            prices.append(known[m.name])
            continue
        like = source_of.get(m.name)
        estimate = _interpolated(kit, modules, known, m) if like else None
        if estimate is None:
            raise InputError(
                f"{m.name} has no price while other modules have one; give it with "
                f"--prices {m.name}=P",
                "prices",
            )
        prices.append(estimate)
        assumed.append(m.name)
    base_price = float(known.get(kit.base.name, 0.0) + known.get(kit.tip.name, 0.0))
    return np.array(prices, dtype=float), base_price, currency, tuple(assumed)


def _interpolated(kit: Kit, modules, known: dict, module: Module) -> float | None:
    """Price of a new straight length: linear in length through the priced ones like it."""
    points = sorted(
        {
            (float(m.length), float(known[m.name]))
            for m in (*kit.modules, *modules)
            if m.name in known and _is_straight(m) and _same_section(m, module)
        }
    )
    if not points:
        return None
    if len(points) == 1:
        return points[0][1]
    x = float(module.length)
    (x0, y0), (x1, y1) = points[0], points[1]
    for a, b in zip(points, points[1:], strict=False):
        (x0, y0), (x1, y1) = a, b
        if x <= b[0]:
            break
    value = y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return round(max(0.0, value), 2)


@dataclass(frozen=True, eq=False, slots=True)
class Universe:
    """The valid sequences of every design of cost at most a budget.

    Attributes
    ----------
    chains : Chains
        Kinematics of the valid sequences, over :meth:`DesignSpace.envelope`.
    need : (S, G) int
        Counts per group each sequence needs.
    budget : int
        Scaled cost bound (see :meth:`DesignSpace.price_scale`).
    enumerated : int
        Sequences checked (after pruning prefixes that break a rule for good).
    """

    chains: Chains
    need: np.ndarray
    budget: int
    enumerated: int

    def __len__(self) -> int:
        return len(self.chains)


def universe(space: DesignSpace, gripper: Gripper, budget: int, limit: int = 4_000_000):
    """Enumerate the valid sequences whose cheapest design costs at most ``budget``.

    Sequences grow one module at a time from the base. A prefix is dropped when its
    cheapest design already costs more than the budget, or when one of its module boxes
    breaks a rule no later module can mend: below the base plane, in the housing, two
    non-adjacent boxes overlapping, or a box meeting the other finger's mirror image at
    full opening (the rules ``below_base``, ``housing``, ``self_overlap`` and
    ``fingers_touch`` of :func:`~fingerplan.geometry.checks.check_chains`, with the same
    arithmetic and tolerances). Every sequence kept is then checked by ``check_chains``
    itself.

    Parameters
    ----------
    space : DesignSpace
    gripper : Gripper
    budget : int
        Scaled cost (units of ``1 / space.price_scale()``), base and tip included.
    limit : int
        Most prefixes kept at once; beyond it the enumeration is refused.

    Returns
    -------
    Universe

    Raises
    ------
    InputError
        If more than ``limit`` prefixes would be kept.
    """
    kit = space.envelope()
    tables = module_tables(kit)
    scale = space.price_scale()
    g_price = np.rint(space.group_prices() * scale).astype(np.int64)
    base_cost = int(round(space.base_price * scale))
    low = space.low
    T, G = len(space.modules), len(space.groups)
    usable = kit.usable_counts.astype(np.int64)
    jc, jo, stroke = gripper.jaw_closed_x, gripper.jaw_open_x, gripper.stroke
    housing = gripper.housing

    def cost_of(need):
        return base_cost + (np.maximum(need, low[None, :]) * g_price[None, :]).sum(axis=1)

    # Layer 0: the empty sequence (base, then tip).
    base = tables.base_code
    orient = np.array([int(tables.turn[0, base])], dtype=np.intp)
    origin = np.zeros((1, 3)) + tables.step[0, base]
    boxes = (tables.box[0, base] + np.zeros((1, 3))[..., [0, 0, 1, 1, 2, 2]])[:, None, :]
    seqs = np.zeros((1, 0), dtype=np.int8)
    used = np.zeros((1, T), dtype=np.int64)
    kept = [seqs]
    total = 1
    if cost_of(np.zeros((1, G), dtype=np.int64))[0] > budget:
        kept = []
    while kept and seqs.shape[0]:
        parent, module = np.nonzero(used < usable[None, :])
        if parent.size == 0:
            break
        new_used = used[parent].copy()
        new_used[np.arange(parent.size), module] += 1
        need = np.zeros((parent.size, G), dtype=np.int64)
        for g, members in enumerate(space.groups):
            need[:, g] = new_used[:, list(members)].max(axis=1)
        ok = cost_of(need) <= budget
        o = orient[parent]
        b = tables.box[o, module] + origin[parent][:, [0, 0, 1, 1, 2, 2]]
        ok &= ~(b[:, 4] < -TOL)
        swept = b.copy()
        swept[:, 0] += jc
        swept[:, 1] += jc
        swept[:, 1] += stroke
        ok &= ~boxes_overlap(swept, housing)
        prefix = boxes[parent]
        if prefix.shape[1] >= 2:
            ok &= ~np.any(boxes_overlap(prefix[:, :-1], b[:, None, :]), axis=1)
        right_new = b.copy()
        right_new[:, 0] += jo
        right_new[:, 1] += jo
        right_old = prefix.copy()
        right_old[..., 0] += jo
        right_old[..., 1] += jo
        ok &= ~boxes_overlap(right_new, mirror_x(right_new))
        ok &= ~np.any(boxes_overlap(right_new[:, None, :], mirror_x(right_old)), axis=1)
        ok &= ~np.any(boxes_overlap(right_old, mirror_x(right_new)[:, None, :]), axis=1)
        parent, module, b = parent[ok], module[ok], b[ok]
        if parent.size + total > limit:
            raise InputError(
                f"the design space has more than {limit:,} sequences within the cost "
                f"{budget / scale:g}; narrow the bounds (--max-count, --lengths)",
                "kit-design",
            )
        seqs = np.concatenate([seqs[parent], module[:, None].astype(np.int8)], axis=1)
        boxes = np.concatenate([boxes[parent], b[:, None, :]], axis=1)
        o = orient[parent]
        origin = origin[parent] + tables.step[o, module]
        orient = tables.turn[o, module].astype(np.intp)
        used = new_used[ok]
        total += parent.size
        kept.append(seqs)
    width = max((s.shape[1] for s in kept), default=0)
    rows = sum(len(s) for s in kept)
    modules = np.full((rows, width), EMPTY, dtype=np.int8)
    lengths = np.zeros(rows, dtype=np.int8)
    r = 0
    for s in kept:
        modules[r : r + len(s), : s.shape[1]] = s
        lengths[r : r + len(s)] = s.shape[1]
        r += len(s)
    sequences = SequenceSet(kit, modules, lengths)
    chains = forward_kinematics(sequences, tables)
    valid = check_chains(chains, gripper).valid
    chains = chains.subset(np.flatnonzero(valid))
    need = _needs(space, chains.sequences)
    return Universe(chains, need, int(budget), rows)


def _needs(space: DesignSpace, sequences: SequenceSet) -> np.ndarray:
    """(S, G) counts per group each sequence needs."""
    T = len(space.modules)
    per_module = np.zeros((len(sequences), T), dtype=np.int64)
    rows = np.repeat(np.arange(len(sequences)), sequences.modules.shape[1])
    codes = sequences.modules.ravel().astype(np.int64)
    present = codes >= 0
    np.add.at(per_module, (rows[present], codes[present]), 1)
    need = np.zeros((len(sequences), len(space.groups)), dtype=np.int64)
    for g, members in enumerate(space.groups):
        need[:, g] = per_module[:, list(members)].max(axis=1)
    return need
