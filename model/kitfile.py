"""A kit as a TOML file (the format :func:`~fingerplan.model.load_kit` reads), and its prices.

:func:`kit_toml` writes a kit record back to the catalog format, every length exactly (a
float's shortest repr reads back to the same float), so ``load_kit`` of the text gives the
same kit. The format is small and fixed (tables of numbers and strings), so it is written
here directly rather than through a TOML-writing library.

:func:`kit_prices` returns a kit's optional prices (of its modules, base and tip) and
currency.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np

from .errors import CatalogError
from .records import Kit, Module
from .rotations import rotation_from_steps

__all__ = ["kit_toml", "kit_prices", "rotation_steps"]

_STEPS = [(axis, angle) for axis in "xyz" for angle in (90, 180, -90)]


def rotation_steps(rotation: np.ndarray) -> list:
    """Return the shortest list of ``[axis, degrees]`` steps giving an axis rotation.

    Parameters
    ----------
    rotation : (3, 3) int
        One of the 24 axis rotations.

    Returns
    -------
    list of [str, int]
        ``[]`` for the identity; at most three steps.
    """
    target = np.asarray(rotation, dtype=np.int64)
    for n in range(4):
        for steps in itertools.product(_STEPS, repeat=n):
            if np.array_equal(rotation_from_steps([list(s) for s in steps], "rotation"), target):
                return [[axis, angle] for axis, angle in steps]
    raise CatalogError("not an axis rotation", "output_rotation")


def _text(value: str) -> str:
    # A JSON string of ASCII text is a TOML basic string (the same escapes).
    return json.dumps(value, ensure_ascii=True)


def _number(value: float) -> str:
    value = float(value)
    if not math.isfinite(value):
        raise CatalogError(f"a kit file holds finite numbers, got {value!r}", "kit")
    return repr(value)


def _vector(values) -> str:
    return "[" + ", ".join(_number(v) for v in np.asarray(values, dtype=float).ravel()) + "]"


def _module_lines(module: Module, price: float | None) -> list:
    lines = []
    if module.kind != "base":
        lines.append(f"kind = {_text(module.kind)}")
    lines.append(f"box = {_vector(module.box)}")
    lines.append(f"output_position = {_vector(module.output_position)}")
    steps = rotation_steps(module.output_rotation)
    lines.append("output_rotation = [" + ", ".join(f'["{a}", {d}]' for a, d in steps) + "]")
    if price is not None:
        lines.append(f"price = {_number(price)}")
    if module.source:
        lines.append(f"source = {_text(module.source)}")
    return lines


def kit_toml(kit: Kit, prices: dict | None = None, currency: str = "", header: str = "") -> str:
    """Write a kit in the catalog's TOML format.

    Parameters
    ----------
    kit : Kit
    prices : dict, optional
        ``{module name: price}`` (base and tip included where known), written as each
        module's ``price``; ``currency`` is then written too. Default the kit's own.
    currency : str
        Default the kit's own.
    header : str
        Comment lines at the top (without ``#``).

    Returns
    -------
    str
        TOML text that :func:`~fingerplan.model.load_kit` reads back to the same kit.
    """
    if prices is None:
        prices, currency = kit_prices(kit)
    prices = dict(prices)
    out = [f"# {line}".rstrip() for line in header.splitlines()]
    if out:
        out.append("")
    out.append(f"name = {_text(kit.name)}")
    if kit.description:
        out.append(f"description = {_text(kit.description)}")
    if kit.source:
        out.append(f"source = {_text(kit.source)}")
    if prices:
        out.append(f"currency = {_text(currency)}")
    out += ["", "[base]", f"name = {_text(kit.base.name)}"]
    out += _module_lines(kit.base, prices.get(kit.base.name))
    tip = kit.tip
    out += ["", "[tip]", f"name = {_text(tip.name)}", f"box = {_vector(tip.box)}"]
    out.append(f"pad_center = {_vector(tip.pad_center)}")
    out.append("pad_normal = [" + ", ".join(str(int(v)) for v in tip.pad_normal) + "]")
    out.append(f"pad_size = {_vector(tip.pad_size)}")
    if tip.name in prices:
        out.append(f"price = {_number(prices[tip.name])}")
    if tip.source:
        out.append(f"source = {_text(tip.source)}")
    insert = getattr(tip, "insert", None)
    if insert is not None:
        out += ["", "[tip.insert]", f"size = {_vector(insert.size)}"]
        holes = [
            f"{{ center = {_vector(row[:2])}, diameter = {_number(row[2])}, "
            f"depth = {_number(row[3])} }}"
            for row in np.asarray(insert.keepouts, dtype=float).reshape(-1, 4)
        ]
        out.append("keepouts = [" + ", ".join(holes) + "]")
        for key in ("min_wall", "clearance", "density"):
            out.append(f"{key} = {_number(getattr(insert, key))}")
        if insert.assumed:
            out.append("assumed = [" + ", ".join(_text(a) for a in insert.assumed) + "]")
        if insert.source:
            out.append(f"source = {_text(insert.source)}")
    for module, count in zip(kit.modules, kit.counts.tolist(), strict=True):
        out += ["", f"[modules.{_text(module.name)}]"]
        out += _module_lines(module, prices.get(module.name))
        if module.mirror != module.name:
            out.append(f"mirror = {_text(module.mirror)}")
        out.append(f"count = {int(count)}")
    setup = getattr(kit, "setup", None)
    if setup is not None:
        out += _setup_lines(setup)
    return "\n".join(out) + "\n"


def kit_prices(kit: Kit) -> tuple[dict, str]:
    """Return a kit's prices ``{name: price}`` and currency (``({}, "")`` without prices)."""
    prices = dict(getattr(kit, "prices", None) or {})
    return prices, str(getattr(kit, "currency", "")) if prices else ""


def _setup_lines(setup) -> list:
    out = ["", "[setup]"]
    if setup.source:
        out.append(f"source = {_text(setup.source)}")
    if setup.assumed:
        out.append("assumed = [" + ", ".join(_text(a) for a in setup.assumed) + "]")
    if setup.turnable:
        groups = ", ".join("[" + ", ".join(_text(m) for m in g) + "]" for g in setup.turnable)
        out.append(f"turnable = [{groups}]")
    out.append(f"bolt_side = {_text(setup.bolt_side)}")
    out += ["", "[setup.blocks]"]
    for code, tmu in setup.blocks.items():
        motion = setup.motions.get(code, "")
        if motion:
            out.append(f"{_text(code)} = {{ tmu = {_number(tmu)}, motion = {_text(motion)} }}")
        else:
            out.append(f"{_text(code)} = {_number(tmu)}")
    out += ["", "[setup.operations]"]
    for name, codes in setup.operations.items():
        out.append(f"{_text(name)} = [" + ", ".join(_text(c) for c in codes) + "]")
    return out
