"""Read kits and grippers from TOML files: the built-in catalog or a user's own file.

A name (``"wbk-paper"``) is looked up in ``model/catalog/``; anything that looks like a path
(it ends in ``.toml`` or names an existing file) is read from there. Every error names the
file, the key and what was expected.
"""

from __future__ import annotations

import math
import re
import sys
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import CatalogError
from .records import Fingertip, Gripper, InsertSpec, Kit, Module
from .rotations import rotation_from_steps
from .setup import BOLT_SIDES, OPERATIONS, SetupTable

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "DEFAULT_GRIPPER",
    "DEFAULT_KIT",
    "DEMO_GRIPPERS",
    "load_kit",
    "load_gripper",
    "load_setup",
    "list_catalog",
    "catalog_dir",
]

DEFAULT_KIT = "wbk-paper"
"""The kit used when none is given (the paper's construction kit)."""

DEFAULT_GRIPPER = "schunk-egl-90"
"""The gripper used when none is given."""

DEMO_GRIPPERS = ("schunk-egl-90", "schunk-egi-80")
"""The grippers ``fingerplan demo`` plans the paper's workpiece spectrum with."""

MAX_LENGTH_MM = 10_000.0
MAX_COUNT = 64


def catalog_dir() -> Path:
    """Return the directory of the built-in catalog files."""
    return Path(str(resources.files("fingerplan.model") / "catalog"))


class _Table:
    """A TOML table with typed, error-naming accessors."""

    def __init__(self, data: dict, path: str, prefix: str = ""):
        self.data = data
        self.path = path
        self.prefix = prefix

    def _key(self, key: str) -> str:
        return f"{self.prefix}{key}"

    def _fail(self, key: str, expected: str, got=None):
        detail = "" if got is None else f", got {got!r}"
        raise CatalogError(
            f"key '{self._key(key)}': expected {expected}{detail}",
            key_where(self.path, self._key(key)),
        )

    def has(self, key: str) -> bool:
        return key in self.data

    def table(self, key: str) -> _Table:
        if key not in self.data:
            self._fail(key, "a table, but it is missing")
        value = self.data[key]
        if not isinstance(value, dict):
            self._fail(key, "a table", value)
        return _Table(value, self.path, f"{self._key(key)}.")

    def string(self, key: str, default: str | None = None) -> str:
        if key not in self.data:
            if default is not None:
                return default
            self._fail(key, "a string, but it is missing")
        value = self.data[key]
        if not isinstance(value, str):
            self._fail(key, "a string", value)
        return value

    def number(self, key: str, positive=False, nonnegative=False, default=None) -> float:
        if key not in self.data:
            if default is not None:
                return float(default)
            self._fail(key, "a number, but it is missing")
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self._fail(key, "a number", value)
        value = float(value)
        if not math.isfinite(value) or abs(value) > MAX_LENGTH_MM * 100:
            self._fail(key, "a finite number of reasonable size", value)
        if positive and value <= 0:
            self._fail(key, "a positive number", value)
        if nonnegative and value < 0:
            self._fail(key, "a number >= 0", value)
        return value

    def integer(self, key: str, low: int, high: int, default: int | None = None) -> int:
        if key not in self.data:
            if default is not None:
                return default
            self._fail(key, "an integer, but it is missing")
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int):
            self._fail(key, f"an integer from {low} to {high}", value)
        if not low <= value <= high:
            self._fail(key, f"an integer from {low} to {high}", value)
        return value

    def vector(self, key: str, n: int, positive=False, default=None) -> np.ndarray:
        if key not in self.data:
            if default is not None:
                return np.array(default, dtype=float)
            self._fail(key, f"a list of {n} numbers, but it is missing")
        value = self.data[key]
        if (
            not isinstance(value, list)
            or len(value) != n
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
        ):
            self._fail(key, f"a list of {n} numbers", value)
        array = np.array(value, dtype=float)
        if not np.all(np.isfinite(array)) or np.any(np.abs(array) > MAX_LENGTH_MM):
            self._fail(key, f"finite numbers within +-{MAX_LENGTH_MM:g} mm", value)
        if positive and np.any(array <= 0):
            self._fail(key, f"a list of {n} positive numbers", value)
        return array

    def points(self, key: str) -> np.ndarray:
        value = self.data.get(key, [])
        ok = isinstance(value, list) and all(
            isinstance(p, list)
            and len(p) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in p)
            for p in value
        )
        if not ok:
            self._fail(key, "a list of [Y, Z] number pairs", value)
        return np.array(value, dtype=float).reshape(-1, 2)

    def rotation(self, key: str) -> np.ndarray:
        value = self.data.get(key, [])
        return rotation_from_steps(value, f"{self.path}: key '{self._key(key)}'")

    def box(self) -> np.ndarray:
        """Envelope from ``box = [xmin, xmax, ...]`` or ``size = [x, y, z]``."""
        if self.has("box"):
            box = self.vector("box", 6)
            if not (box[0] < box[1] and box[2] < box[3] and box[4] < box[5]):
                expected = "[xmin, xmax, ymin, ymax, zmin, zmax] with min < max"
                self._fail("box", expected, box.tolist())
            return box
        size = self.vector("size", 3, positive=True)
        return np.array([-size[0] / 2, size[0] / 2, -size[1] / 2, size[1] / 2, 0.0, size[2]])


_BARE = r"[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*'"
_KEY = re.compile(rf"^((?:{_BARE})(?:\s*\.\s*(?:{_BARE}))*)\s*=")
_HEADER = re.compile(r"^\[\[?\s*([^\]]+?)\s*\]\]?")


def _key_parts(text: str) -> list:
    parts = re.findall(_BARE, text)
    return [p[1:-1] if p[:1] in "\"'" else p for p in parts]


def key_line(path, key: str) -> int | None:
    """Return the line (1-based) of a TOML file where a dotted key is set, or None.

    For a key that is not set (a missing key), the line of the nearest table or key above
    it in the path. A plain line scan: tables as ``[a.b]`` headers, keys as ``k = ...``
    (dotted and quoted keys too); list indices in ``key`` (``keepouts[0]``) are ignored.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    want = _key_parts(re.sub(r"\[\d+\]", "", key))
    table: list = []
    best, line = 0, None
    for number, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        header = _HEADER.match(stripped)
        if header:
            table = _key_parts(header.group(1))
            here = table
        else:
            match = _KEY.match(stripped)
            if not match:
                continue
            here = table + _key_parts(match.group(1))
        if len(here) > best and want[: len(here)] == here:
            best, line = len(here), number
    return line


def key_where(path, key: str) -> str:
    """Return ``"FILE, line N"`` for a key of a TOML file (just ``FILE`` if not found)."""
    line = key_line(path, key)
    return str(path) if line is None else f"{path}, line {line}"


def _read(path: Path) -> dict:
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as error:
        raise CatalogError(f"not valid TOML: {error}", str(path)) from None
    except UnicodeDecodeError:
        raise CatalogError("not valid TOML: the file is not UTF-8 text", str(path)) from None
    except OSError as error:
        raise CatalogError(f"cannot read the file: {error.strerror}", str(path)) from None


def _resolve(name_or_path, kind: str) -> Path:
    text = str(name_or_path)
    candidate = Path(text).expanduser()
    if text.endswith(".toml") or candidate.is_file() or "/" in text or "\\" in text:
        if not candidate.is_file():
            raise CatalogError(f"no {kind} file at this path", text)
        return candidate
    builtin = catalog_dir() / f"{text}.toml"
    if not builtin.is_file():
        known = ", ".join(sorted(list_catalog()[f"{kind}s"]))
        raise CatalogError(
            f"unknown {kind} {text!r}; built in are {known}, or give the path of a .toml file",
            text,
        )
    return builtin


def _kind_of(data: dict) -> str:
    return "kit" if "modules" in data or "tip" in data else "gripper"


def load_kit(name_or_path) -> Kit:
    """Load a kit from the catalog by name, or from a TOML file.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in name such as ``"wbk-paper"`` or the path of a ``.toml`` file.

    Returns
    -------
    Kit

    Raises
    ------
    CatalogError
        Naming the file, the key and what was expected.
    """
    if isinstance(name_or_path, Kit):
        return name_or_path
    path = _resolve(name_or_path, "kit")
    data = _read(path)
    root = _Table(data, str(path))
    if _kind_of(data) != "kit":
        raise CatalogError("this file describes a gripper, not a kit", str(path))
    name = root.string("name", default=path.stem)
    base_t = root.table("base")
    base = Module(
        name=base_t.string("name", default="A"),
        kind="base",
        box=base_t.box(),
        output_position=base_t.vector("output_position", 3),
        output_rotation=base_t.rotation("output_rotation"),
        source=base_t.string("source", default=""),
    )
    tip_t = root.table("tip")
    for key in ("pad_center", "pad_normal", "pad_size"):
        if not tip_t.has(key):
            raise CatalogError(
                f"key 'tip.{key}': expected the fingertip's pad, but it is missing", str(path)
            )
    normal = tip_t.vector("pad_normal", 3)
    if sorted(np.abs(normal).tolist()) != [0.0, 0.0, 1.0]:
        raise CatalogError(
            f"key 'tip.pad_normal': expected a unit vector along an axis, got {normal.tolist()}",
            str(path),
        )
    tip = Fingertip(
        name=tip_t.string("name", default="D"),
        box=tip_t.box(),
        pad_center=tip_t.vector("pad_center", 3),
        pad_normal=normal,
        pad_size=tip_t.vector("pad_size", 2, positive=True),
        source=tip_t.string("source", default=""),
        insert=_insert(tip_t.table("insert"), str(path)) if tip_t.has("insert") else None,
    )
    modules_t = root.table("modules")
    modules, counts = [], []
    for module_name in modules_t.data:
        m = modules_t.table(module_name)
        modules.append(
            Module(
                name=module_name,
                kind=m.string("kind", default="module"),
                box=m.box(),
                output_position=m.vector("output_position", 3),
                output_rotation=m.rotation("output_rotation"),
                mirror=m.string("mirror", default=module_name),
                source=m.string("source", default=""),
            )
        )
        counts.append(m.integer("count", 0, MAX_COUNT, default=1))
    if not modules:
        raise CatalogError("key 'modules': expected at least one module", str(path))
    names = [m.name for m in modules]
    if root.has("counts"):
        counts_t = root.table("counts")
        for module_name in counts_t.data:
            if module_name not in names:
                raise CatalogError(
                    f"key 'counts.{module_name}': unknown module; the kit has {', '.join(names)}",
                    str(path),
                )
            counts[names.index(module_name)] = counts_t.integer(module_name, 0, MAX_COUNT)
    for m in modules:
        if m.mirror not in names:
            raise CatalogError(
                f"key 'modules.{m.name}.mirror': unknown module {m.mirror!r}", str(path)
            )
    prices, currency = _prices(root, base_t, tip_t, modules_t)
    setup = _setup(root.table("setup")) if root.has("setup") else None
    try:
        return Kit(
            name=name,
            base=base,
            tip=tip,
            modules=tuple(modules),
            counts=np.array(counts),
            description=root.string("description", default=""),
            source=root.string("source", default=""),
            path=str(path),
            setup=setup,
            prices=prices,
            currency=currency,
        )
    except CatalogError as error:
        if error.where == "setup":
            raise CatalogError(
                f"key 'setup.turnable': {error.message}", key_where(path, "setup.turnable")
            ) from None
        raise CatalogError(error.message, f"{path} ({error.where})") from None


def _insert(table: _Table, path: str) -> InsertSpec:
    """Read a fingertip's ``[tip.insert]`` table."""
    size = table.vector("size", 3, positive=True)
    holes = table.data.get("keepouts", [])
    if not isinstance(holes, list):
        table._fail("keepouts", "a list of tables {center = [a, b], diameter, depth}", holes)
    rows = []
    for i, hole in enumerate(holes):
        if not isinstance(hole, dict):
            table._fail(f"keepouts[{i}]", "a table {center = [a, b], diameter, depth}", hole)
        entry = _Table(hole, path, f"{table.prefix}keepouts[{i}].")
        unknown = sorted(set(hole) - {"center", "diameter", "depth"})
        if unknown:
            entry._fail(unknown[0], "only center, diameter and depth")
        center = entry.vector("center", 2)
        rows.append(
            [*center, entry.number("diameter", positive=True), entry.number("depth", positive=True)]
        )
    assumed = table.data.get("assumed", [])
    if not isinstance(assumed, list) or not all(isinstance(a, str) for a in assumed):
        table._fail("assumed", "a list of key names", assumed)
    known = {"size", "keepouts", "min_wall", "clearance", "density", "assumed", "source"}
    unknown = sorted(set(table.data) - known)
    if unknown:
        table._fail(unknown[0], f"one of {', '.join(sorted(known))}")
    if set(assumed) - known:
        table._fail("assumed", f"names of this table's keys, {', '.join(sorted(known))}", assumed)
    try:
        return InsertSpec(
            size=size,
            keepouts=np.array(rows, dtype=float).reshape(-1, 4),
            min_wall=table.number("min_wall", nonnegative=True),
            clearance=table.number("clearance", nonnegative=True),
            density=table.number("density", positive=True),
            assumed=tuple(assumed),
            source=table.string("source", default=""),
        )
    except CatalogError as error:
        raise CatalogError(f"key '{table.prefix[:-1]}': {error.message}", path) from None
# -- shop floor: prices and setup times -------------------------------------------------------


def _prices(root: _Table, base: _Table, tip: _Table, modules: _Table) -> tuple[dict, str]:
    """Read the optional ``price`` of the base, the tip and each module, and ``currency``."""
    prices = {}
    for table, name in (
        (base, base.string("name", default="A")),
        (tip, tip.string("name", default="D")),
        *((modules.table(n), n) for n in modules.data),
    ):
        if table.has("price"):
            prices[name] = table.number("price", nonnegative=True)
    currency = root.string("currency", default="")
    if prices and not currency:
        root._fail("currency", 'the currency of the prices (e.g. "EUR"), but it is missing')
    return prices, currency


_SETUP_KEYS = ("source", "assumed", "blocks", "operations", "turnable", "bolt_side")


def _setup(table: _Table) -> SetupTable:
    """Read a ``[setup]`` table: MTM blocks and the operations made of them."""
    for key in table.data:
        if key not in _SETUP_KEYS:
            table._fail(key, f"one of {', '.join(_SETUP_KEYS)}")
    blocks_t = table.table("blocks")
    blocks, motions = {}, {}
    for code in blocks_t.data:
        if isinstance(blocks_t.data[code], dict):
            entry = blocks_t.table(code)
            for key in entry.data:
                if key not in ("tmu", "motion"):
                    entry._fail(key, "tmu or motion")
            blocks[code] = entry.number("tmu", nonnegative=True)
            motions[code] = entry.string("motion", default="")
        else:
            blocks[code] = blocks_t.number(code, nonnegative=True)
    if not blocks:
        table._fail("blocks", "at least one MTM block with its TMU value")
    ops_t = table.table("operations")
    operations = {}
    for name, what in OPERATIONS.items():
        if not ops_t.has(name):
            ops_t._fail(name, f"the MTM blocks of '{what}' (a list of codes), but it is missing")
    for name, codes in ops_t.data.items():
        if name not in OPERATIONS:
            ops_t._fail(name, f"one of {', '.join(OPERATIONS)}")
        if not isinstance(codes, list) or not codes or not all(isinstance(c, str) for c in codes):
            ops_t._fail(name, "a list of MTM block codes", codes)
        for code in codes:
            if code not in blocks:
                key = ops_t._key(name)
                raise CatalogError(
                    f"key '{key}': block {code!r} is not in [setup.blocks] "
                    f"(it has {', '.join(blocks)})",
                    key_where(table.path, key),
                )
        operations[name] = tuple(codes)
    turnable = table.data.get("turnable", [])
    if not isinstance(turnable, list) or not all(
        isinstance(g, list) and len(g) >= 2 and all(isinstance(m, str) for m in g)
        for g in turnable
    ):
        table._fail("turnable", "a list of groups (lists of two or more module names)", turnable)
    side = table.string("bolt_side", default="+y")
    if side not in BOLT_SIDES:
        table._fail("bolt_side", f"one of {', '.join(BOLT_SIDES)}", side)
    assumed = table.data.get("assumed", [])
    if not isinstance(assumed, list) or not all(a in _SETUP_KEYS for a in assumed):
        table._fail("assumed", f"a list of this table's keys ({', '.join(_SETUP_KEYS)})", assumed)
    return SetupTable(
        blocks=blocks,
        operations=operations,
        motions=motions,
        turnable=tuple(tuple(g) for g in turnable),
        bolt_side=side,
        source=table.string("source", default=""),
        assumed=tuple(assumed),
        path=table.path,
    )


def load_setup(path) -> SetupTable:
    """Load a setup table from a TOML file with a ``[setup]`` table (a kit file, or its own).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    SetupTable

    Raises
    ------
    CatalogError
        Naming the file, the line and the key.
    """
    if isinstance(path, SetupTable):
        return path
    file = Path(str(path)).expanduser()
    if not file.is_file():
        raise CatalogError("no setup file at this path", str(path))
    root = _Table(_read(file), str(file))
    return _setup(root.table("setup"))


def load_gripper(name_or_path) -> Gripper:
    """Load a gripper from the catalog by name, or from a TOML file.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in name such as ``"schunk-egl-90"`` or the path of a ``.toml`` file.

    Returns
    -------
    Gripper

    Raises
    ------
    CatalogError
        Naming the file, the key and what was expected.
    """
    if isinstance(name_or_path, Gripper):
        return name_or_path
    path = _resolve(name_or_path, "gripper")
    data = _read(path)
    root = _Table(data, str(path))
    if _kind_of(data) != "gripper":
        raise CatalogError("this file describes a kit, not a gripper", str(path))
    force = root.vector("gripping_force", 2)
    if not 0 <= force[0] <= force[1] or force[1] <= 0:
        raise CatalogError(
            f"key 'gripping_force': expected [min, max] with 0 <= min <= max, got {force.tolist()}",
            str(path),
        )
    projection = root.table("projection")
    housing_t = root.table("housing")
    if housing_t.has("box"):
        housing = housing_t.vector("box", 6)
    else:
        x, y, z = housing_t.vector("size", 3, positive=True)
        top = housing_t.number("top_z", default=0.0)
        housing = np.array([-x / 2, x / 2, -y / 2, y / 2, top - z, top])
    assumed = data.get("assumed", [])
    if not isinstance(assumed, list) or not all(isinstance(a, str) for a in assumed):
        raise CatalogError(
            f"key 'assumed': expected a list of key names, got {assumed!r}", str(path)
        )
    try:
        return Gripper(
            name=root.string("name", default=path.stem),
            stroke=root.number("stroke_per_jaw", positive=True),
            jaw_closed_x=root.number("jaw_closed_x", nonnegative=True),
            force_min=float(force[0]),
            force_max=float(force[1]),
            max_finger_length=root.number("max_finger_length", positive=True),
            projection_a=projection.number("a", positive=True),
            projection_b=projection.number("b", positive=True),
            max_moments_Nm=root.vector("max_moments_Nm", 3, positive=True),
            housing=housing,
            closing_time=root.number("closing_time", positive=True),
            assumed=tuple(assumed),
            projection_curve=projection.points("curve"),
            description=root.string("description", default=""),
            source=root.string("source", default=""),
            path=str(path),
        )
    except CatalogError as error:
        raise CatalogError(error.message, f"{path} ({error.where})") from None


def list_catalog() -> dict:
    """Return the built-in kits and grippers as ``{"kits": {...}, "grippers": {...}}``.

    Each entry maps a name to its description, source and file.
    """
    found = {"kits": {}, "grippers": {}}
    for path in sorted(catalog_dir().glob("*.toml")):
        data = _read(path)
        kind = _kind_of(data)
        entry = {
            "description": data.get("description", ""),
            "source": data.get("source", ""),
            "file": str(path),
        }
        if kind == "gripper" and data.get("assumed"):
            entry["assumed"] = list(data["assumed"])
        found[f"{kind}s"][data.get("name", path.stem)] = entry
    return found
