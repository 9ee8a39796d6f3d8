"""Seeded parts where the holding check is tested hardest: the weight levers about the grasp.

Four kinds, ``count`` of each (default 3), their dimensions drawn from a seeded RNG:

* ``bushing``: a flanged bushing (shaft with a through bore, a flange at one end): gripped
  on its shaft, the heavy flange off the contact line;
* ``keyed``: a shaft with a key along part of its length (a box on its side), lying or
  standing as its pose gives;
* ``offset``: a plate with a heavy round boss near one end, so that the centre of mass
  lies far from the middle of any grasp;
* ``hollow``: a heavy open box with a thick bottom (the spectrum's trays are a tenth of
  their size thick; these are thicker and up to 1 kg), its centre of mass low.

Round parts have 96 segments. Every mesh is in mm, watertight, standing on z = 0. Built
with trimesh and manifold3d (booleans), so the same seed always gives the same files.

Usage as a module: ``generated_parts(count=3, seed=0) -> {name: trimesh.Trimesh}`` and
``write_generated(directory, count, seed) -> [Path]``.
"""

from __future__ import annotations

from pathlib import Path

import manifold3d as m3
import numpy as np
import trimesh

KINDS = ("bushing", "keyed", "offset", "hollow")
SECTIONS = 96


def _mesh(solid: m3.Manifold) -> trimesh.Trimesh:
    out = solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    mesh.merge_vertices()
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0, 2]])
    return mesh


def _cylinder(radius: float, height: float, z0: float = 0.0) -> m3.Manifold:
    return m3.Manifold.cylinder(height, radius, radius, SECTIONS).translate((0.0, 0.0, z0))


def _box(size, centre) -> m3.Manifold:
    return m3.Manifold.cube(tuple(size), True).translate(tuple(centre))


def bushing(rng) -> trimesh.Trimesh:
    """A flanged bushing: shaft r x L with a bore, flange R x t on top."""
    r = rng.uniform(6.0, 14.0)
    length = rng.uniform(2.0, 3.5) * r
    flange, thick = rng.uniform(1.7, 2.6) * r, rng.uniform(0.4, 0.8) * r
    bore = rng.uniform(0.3, 0.55) * r
    solid = _cylinder(r, length) + _cylinder(flange, thick, length)
    solid = solid - _cylinder(bore, length + thick + 2.0, -1.0)
    return _mesh(solid)


def keyed(rng) -> trimesh.Trimesh:
    """A shaft r x L with a key (width 0.5 r, height 0.35 r) along part of its length."""
    r = rng.uniform(6.0, 15.0)
    length = rng.uniform(4.0, 7.0) * r
    key_length = rng.uniform(0.3, 0.6) * length
    key_z = rng.uniform(0.0, length - key_length)
    width, height = 0.5 * r, 0.35 * r
    centre = (r + height / 2 - 0.1 * r, 0.0, key_z + key_length / 2)
    key = _box((height + 0.2 * r, width, key_length), centre)
    return _mesh(_cylinder(r, length) + key)


def offset(rng) -> trimesh.Trimesh:
    """A plate a x b x t with a round boss of radius rb and height hb near one end."""
    a, b = rng.uniform(50.0, 90.0), rng.uniform(18.0, 35.0)
    t = rng.uniform(4.0, 8.0)
    rb = rng.uniform(0.3, 0.45) * b
    hb = rng.uniform(1.5, 4.0) * t
    boss = _cylinder(rb, hb, t - 0.01).translate((a / 2 - rb - 2.0, 0.0, 0.0))
    return _mesh(_box((a, b, t), (0.0, 0.0, t / 2)) + boss)


def hollow(rng) -> trimesh.Trimesh:
    """A heavy open box: outer a x b x h, walls w and a bottom f > w thick."""
    a = rng.uniform(70.0, 95.0)
    b = rng.uniform(0.6, 0.9) * a
    h = rng.uniform(0.5, 0.8) * a
    w = rng.uniform(0.08, 0.12) * a
    f = rng.uniform(2.0, 3.5) * w
    outer = _box((a, b, h), (0.0, 0.0, h / 2))
    inner = _box((a - 2 * w, b - 2 * w, h), (0.0, 0.0, f + h / 2))
    return _mesh(outer - inner)


_BUILD = {"bushing": bushing, "keyed": keyed, "offset": offset, "hollow": hollow}


def generated_parts(count: int = 3, seed: int = 0) -> dict:
    """Return ``count`` parts of each kind, ``{"bushing-1": mesh, ...}``, seeded."""
    rng = np.random.default_rng(seed)
    out = {}
    for kind in KINDS:
        for i in range(count):
            mesh = _BUILD[kind](rng)
            name = f"{kind}-{i + 1}"
            mesh.metadata["name"] = name
            out[name] = mesh
    return out


def write_generated(directory, count: int = 3, seed: int = 0) -> list:
    """Write the generated parts as binary STL files ``<kind>-<i>.stl``; return the paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, mesh in generated_parts(count, seed).items():
        path = directory / f"{name}.stl"
        mesh.export(path, file_type="stl")
        paths.append(path)
    return paths
