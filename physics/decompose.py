"""Collision geometry of a part: convex pieces (CoACD), cached per part file and settings.

A physics engine collides convex shapes; a part mesh (mm, file frame) becomes a list of
convex hulls ``(k_i, 3)`` of vertices in mm. A part whose convex hull is within
:data:`CONVEX_TOL` of its own volume is taken as one hull (spheres, cylinders, prisms: exact
and free); any other part goes through CoACD (Wei et al. 2022, approximate convex
decomposition with collision-aware concavity), seeded, so the same file and settings give
the same pieces. The result is cached on disk under the sha256 of the part file's content
(or of the mesh's arrays), the units and the decomposition settings, so each part file is
decomposed once.

The decomposition's **volume error** is the volume of the union of the pieces (computed
exactly with manifold3d, so that overlapping pieces are not counted twice) relative to the
part's volume, minus one: positive where the pieces bulge past the part (they fill
concavities), negative where they leave some of it out.
"""

from __future__ import annotations

import hashlib
import io
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fingerplan.model import FingerplanError

__all__ = [
    "CONVEX_TOL",
    "Decomposition",
    "DecompositionError",
    "DecompositionSettings",
    "cache_dir",
    "clip_hulls",
    "decompose",
]

log = logging.getLogger(__name__)

CONVEX_TOL = 0.005
"""A part whose convex hull exceeds its volume by at most this share is one convex piece."""

_CACHE_VERSION = 1


class DecompositionError(FingerplanError):
    """A part's convex decomposition failed or gave no usable piece."""


@dataclass(frozen=True, eq=False, slots=True)
class DecompositionSettings:
    """CoACD's settings (see ``coacd.run_coacd``).

    Attributes
    ----------
    threshold : float
        Concavity threshold, as a share of the part's size (CoACD: 0.01-1; smaller gives
        more, tighter pieces).
    max_hulls : int
        At most this many pieces (-1: no limit).
    resolution : int
        Sampling resolution of CoACD's concavity metric.
    max_hull_vertices : int
        Vertices per piece at most.
    seed : int
    """

    threshold: float = 0.05
    max_hulls: int = 24
    resolution: int = 2000
    max_hull_vertices: int = 128
    seed: int = 0

    def __post_init__(self):
        if not (np.isfinite(self.threshold) and 0 < self.threshold <= 1):
            raise ValueError(f"threshold must lie in (0, 1], got {self.threshold!r}")
        if self.max_hulls == 0 or self.max_hulls < -1:
            raise ValueError(f"max_hulls must be positive or -1, got {self.max_hulls!r}")

    def key(self) -> str:
        """Return the settings as a string for cache keys."""
        return (
            f"t{self.threshold:g}-h{self.max_hulls}-r{self.resolution}"
            f"-v{self.max_hull_vertices}-s{self.seed}"
        )

    def to_dict(self) -> dict:
        """Return the settings for plan.json."""
        return {
            "method": "coacd",
            "threshold": self.threshold,
            "max_hulls": self.max_hulls,
            "resolution": self.resolution,
            "max_hull_vertices": self.max_hull_vertices,
            "seed": self.seed,
        }


@dataclass(frozen=True, eq=False, slots=True)
class Decomposition:
    """Convex pieces of a part.

    Attributes
    ----------
    hulls : tuple of (k_i, 3) float
        Vertices of each convex piece, mm, in the part file's frame (read-only).
    method : str
        ``"convex"`` (the part is convex: its hull) or ``"coacd"``.
    volume_error : float
        Volume of the union of the pieces over the part's volume, minus 1.
    seconds : float
        Time the decomposition took when it was computed (a cached one keeps it).
    cached : bool
        Whether it came from the cache.
    key : str
        The cache key (content hash, units and settings).
    """

    hulls: tuple
    method: str
    volume_error: float
    seconds: float
    cached: bool
    key: str

    def __post_init__(self):
        hulls = []
        for h in self.hulls:
            a = np.array(h, dtype=float).reshape(-1, 3)
            a.setflags(write=False)
            hulls.append(a)
        object.__setattr__(self, "hulls", tuple(hulls))

    def to_dict(self) -> dict:
        """Return the summary for plan.json."""
        return {
            "method": self.method,
            "pieces": len(self.hulls),
            "volume_error": round(float(self.volume_error), 6),
            "seconds": round(float(self.seconds), 3),
            "cached": self.cached,
        }


def cache_dir() -> Path:
    """Return the decomposition cache folder.

    ``$FINGERPLAN_CACHE/decompositions`` if set, else ``$XDG_CACHE_HOME/fingerplan/...``
    (default ``~/.cache/fingerplan/decompositions``).
    """
    root = os.environ.get("FINGERPLAN_CACHE")
    if root:
        return Path(root) / "decompositions"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(xdg) / "fingerplan" / "decompositions"


def _mesh_hash(vertices: np.ndarray, faces: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def _union_volume(hulls) -> float:
    import manifold3d

    pieces = [manifold3d.Manifold.hull_points(np.asarray(h, dtype=np.float64)) for h in hulls]
    if len(pieces) == 1:
        return float(pieces[0].volume())
    return float(manifold3d.Manifold.batch_boolean(pieces, manifold3d.OpType.Add).volume())


def _reduce(points: np.ndarray, limit: int) -> np.ndarray:
    """Return the hull vertices of ``points``, at most ``limit`` of them.

    A hull with more vertices is thinned by farthest-point sampling over its vertices,
    which keeps the extremes (the supporting points a collision query needs).
    """
    import trimesh

    hull = trimesh.convex.convex_hull(points)
    vertices = np.asarray(hull.vertices, dtype=float)
    if len(vertices) <= limit:
        return vertices
    chosen = [int(np.argmax(np.linalg.norm(vertices - vertices.mean(0), axis=1)))]
    distance = np.linalg.norm(vertices - vertices[chosen[0]], axis=1)
    for _ in range(limit - 1):
        k = int(np.argmax(distance))
        chosen.append(k)
        distance = np.minimum(distance, np.linalg.norm(vertices - vertices[k], axis=1))
    return vertices[np.sort(chosen)]


def decompose(
    mesh,
    settings: DecompositionSettings | None = None,
    *,
    content_hash: str | None = None,
    units: str = "mm",
    cache: bool | Path = True,
    where: str | None = None,
) -> Decomposition:
    """Decompose a part mesh into convex pieces, from the cache when it has them.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The part, watertight, mm, file frame.
    settings : DecompositionSettings, optional
    content_hash : str, optional
        sha256 of the part file's bytes; default: a hash of the mesh's arrays.
    units : str
        The units the file was read in (part of the cache key).
    cache : bool or Path
        False: neither read nor write the cache; True: :func:`cache_dir`; a path: that
        folder.
    where : str, optional
        Name of the part, for error messages.

    Returns
    -------
    Decomposition

    Raises
    ------
    DecompositionError
        When CoACD fails or returns no piece with volume.
    """
    settings = settings or DecompositionSettings()
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    digest = content_hash or _mesh_hash(vertices, faces)
    key = f"v{_CACHE_VERSION}-{digest}-{units}-{settings.key()}"
    folder = None if cache is False else (cache_dir() if cache is True else Path(cache))
    if folder is not None:
        found = _read_cache(folder / f"{key}.npz", key)
        if found is not None:
            return found
    start = time.perf_counter()
    volume = float(mesh.volume)
    if not (np.isfinite(volume) and volume > 0):
        raise DecompositionError("the part has no volume to decompose", where)
    hull_volume = float(mesh.convex_hull.volume)
    if hull_volume <= volume * (1 + CONVEX_TOL):
        hulls = [_reduce(vertices, settings.max_hull_vertices)]
        method = "convex"
    else:
        hulls = _coacd(vertices, faces, settings, where)
        method = "coacd"
    try:
        union = _union_volume(hulls)
    except Exception as error:  # noqa: BLE001 - manifold3d's errors are not ours
        raise DecompositionError(
            f"the convex pieces do not form a solid ({error})", where
        ) from None
    if not union > 0:
        raise DecompositionError("the convex pieces have no volume", where)
    result = Decomposition(
        tuple(hulls), method, union / volume - 1.0, time.perf_counter() - start, False, key
    )
    if folder is not None:
        _write_cache(folder / f"{key}.npz", result)
    return result


def _coacd(vertices, faces, settings, where) -> list:
    try:
        import coacd
    except ImportError:  # pragma: no cover - a declared dependency
        raise DecompositionError(
            "CoACD is not installed; install it with: pip install coacd", where
        ) from None
    coacd.set_log_level("error")
    try:
        pieces = coacd.run_coacd(
            coacd.Mesh(vertices, faces),
            threshold=settings.threshold,
            max_convex_hull=settings.max_hulls,
            resolution=settings.resolution,
            max_ch_vertex=settings.max_hull_vertices,
            seed=settings.seed,
        )
    except Exception as error:  # noqa: BLE001 - CoACD raises plain RuntimeErrors
        raise DecompositionError(f"CoACD failed: {error}", where) from None
    hulls = []
    for piece_vertices, _piece_faces in pieces:
        points = np.asarray(piece_vertices, dtype=float)
        if len(points) < 4 or np.linalg.matrix_rank(points - points.mean(0), tol=1e-6) < 3:
            continue  # a flat or degenerate piece holds no volume
        hulls.append(_reduce(points, settings.max_hull_vertices))
    if not hulls:
        raise DecompositionError("CoACD returned no convex piece with volume", where)
    return hulls


def _read_cache(path: Path, key: str) -> Decomposition | None:
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != key:
                return None
            counts = data["counts"]
            points = data["points"]
            hulls = np.split(points, np.cumsum(counts)[:-1])
            return Decomposition(
                tuple(hulls),
                str(data["method"]),
                float(data["volume_error"]),
                float(data["seconds"]),
                True,
                key,
            )
    except (OSError, ValueError, KeyError) as error:
        log.warning("ignoring unreadable decomposition cache %s: %s", path, error)
        return None


def _write_cache(path: Path, result: Decomposition) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        buffer = io.BytesIO()
        np.savez(
            buffer,
            key=np.array(result.key),
            method=np.array(result.method),
            volume_error=np.array(result.volume_error),
            seconds=np.array(result.seconds),
            counts=np.array([len(h) for h in result.hulls], dtype=np.int64),
            points=np.concatenate(result.hulls),
        )
        # Written to a temporary name and renamed: a reader never sees half a file.
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(buffer.getvalue())
        tmp.replace(path)
    except OSError as error:
        log.warning("cannot write the decomposition cache %s: %s", path, error)


CLIP_TOL = 0.25
"""A convex piece that bulges at most this far (mm) past a contact plane is cut back to it."""


def _clip(points: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Return the vertices of ``hull(points) ∩ {x : normal . (x - point) >= 0}``."""
    from scipy.spatial import ConvexHull

    side = (points - point) @ normal
    hull = ConvexHull(points)
    keep = [points[side >= 0]]
    edges = set()
    for simplex in hull.simplices:
        for a, b in ((0, 1), (1, 2), (2, 0)):
            i, j = sorted((int(simplex[a]), int(simplex[b])))
            edges.add((i, j))
    crossing = [(i, j) for i, j in edges if (side[i] < 0 <= side[j]) or (side[j] < 0 <= side[i])]
    if crossing:
        i, j = np.array(crossing).T
        t = side[i] / (side[i] - side[j])
        keep.append(points[i] + t[:, None] * (points[j] - points[i]))
    return np.concatenate(keep)


def clip_hulls(hulls, planes, vertices, tol: float = CLIP_TOL) -> list:
    """Cut convex pieces back to contact planes they bulge past by a little.

    A decomposition's pieces are convex hulls of parts of the mesh; where a piece spans a
    concave corner its faces tilt, and a face the pads grip can end up a few hundredths of
    a millimetre proud of the part's real face. A flat pad then touches that piece at one
    corner instead of over the contact polygon, and the grasp loses its resistance to
    torque. Each piece that reaches past a contact plane by at most ``tol`` is
    intersected with the plane's inner half-space, provided no vertex of the part itself
    within the piece's bounding box lies past the plane (so no real material is cut).

    Parameters
    ----------
    hulls : sequence of (k, 3) float
        Convex pieces, mm.
    planes : (p, 2, 3) float
        ``(point, normal)`` of each contact plane, normals into the part, same frame.
    vertices : (n, 3) float
        The part's mesh vertices, same frame.
    tol : float
        mm.

    Returns
    -------
    list of (k', 3) float
    """
    vertices = np.asarray(vertices, dtype=float)
    out = []
    for hull in hulls:
        points = np.asarray(hull, dtype=float)
        for point, normal in np.asarray(planes, dtype=float).reshape(-1, 2, 3):
            normal = normal / np.linalg.norm(normal)
            depth = -float(((points - point) @ normal).min())
            if not 1e-9 < depth <= tol:
                continue
            lo, hi = points.min(0) - 1e-6, points.max(0) + 1e-6
            near = vertices[np.all((vertices >= lo) & (vertices <= hi), axis=1)]
            if len(near) and float(((near - point) @ normal).min()) < -1e-6:
                continue  # the part itself reaches past the plane here
            clipped = _clip(points, point, normal)
            if len(clipped) >= 4 and np.linalg.matrix_rank(clipped - clipped.mean(0)) == 3:
                points = clipped
        out.append(points)
    return out
