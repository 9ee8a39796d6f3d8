"""Generated parts beyond the paper's spectrum: gears, cones, a mug, a scan, sub-assemblies.

Every generator returns a watertight :class:`trimesh.Trimesh` in mm (or, for files meant to
be repaired or split, a mesh of several shells), standing on z = 0 with its axis along z
where it has one. Randomness (scan noise) comes from ``np.random.default_rng(seed)``.

``spur_gear`` / ``helical_gear`` / ``bevel_gear``
    Teeth with round tips (a circular arc, no flat land) and straight flanks, a bore. A
    helical gear twists the profile along its width; a bevel gear shrinks it (conical teeth:
    its only parallel faces are the bore's) and stands on a hub, or flat on its teeth's
    wide ends.
``cone``
    A truncated cone (a full one with ``top_radius=0``).
``mug``
    A cup on a foot ring: the ring's rounded rim is all that touches the table, the bottom
    inside it is recessed; with a handle, optionally with scan noise.
``scanned_brick``
    A foam-like block with a domed top; every vertex moved by seeded noise, the bottom
    rougher than the rest (what a scan of a block lying on a table gives).
``plate_of_two`` / ``bearing_in_housing`` / ``pin_through_block`` / ``ball_in_shell``
    Several shells in one mesh: two parts apart on one print plate; a ring pressed into a
    bore (touching); a pin passing through a block (overlapping); a ball loose inside a
    hollow shell (apart).
"""

from __future__ import annotations

import numpy as np
import trimesh
from shapely.geometry import Polygon

from fingerplan.model.constants import TOLERANCES

__all__ = [
    "gear_profile",
    "spur_gear",
    "helical_gear",
    "bevel_gear",
    "cone",
    "mug",
    "scanned_brick",
    "plate_of_two",
    "bearing_in_housing",
    "pin_through_block",
    "ball_in_shell",
    "generated_parts",
]


def gear_profile(
    teeth: int = 20, module: float = 2.0, tip_radius_factor: float = 0.35, arc_points: int = 7
) -> np.ndarray:
    """Return the outline (n, 2) of a gear with round tooth tips, counter-clockwise, mm.

    Tip circle ``m (z + 2) / 2``, root circle ``m (z - 2.5) / 2``; each tooth's tip is a
    circular arc of radius ``tip_radius_factor * m`` centred so that it meets the tip circle,
    its flanks straight lines down to the root circle, the gaps between teeth root-circle
    arcs.
    """
    if teeth < 6:
        raise ValueError(f"a gear needs at least 6 teeth, got {teeth}")
    r_tip = module * (teeth + 2) / 2
    r_root = module * (teeth - 2.5) / 2
    rho = tip_radius_factor * module
    pitch = 2 * np.pi / teeth
    half_tip = 0.22 * pitch  # half the angle the tooth's tip arc spans about the gear axis
    half_root = 0.30 * pitch  # half the tooth's angle at the root
    points = []
    for k in range(teeth):
        c = k * pitch
        # root of the leading flank, the tip arc, root of the trailing flank
        points.append(_polar(r_root, c - half_root))
        centre = _polar(r_tip - rho, c)
        start = np.arctan2(*(_polar(r_tip - rho * 0.6, c - half_tip) - centre)[::-1])
        end = np.arctan2(*(_polar(r_tip - rho * 0.6, c + half_tip) - centre)[::-1])
        if end < start:
            end += 2 * np.pi
        for angle in np.linspace(start, end, arc_points):
            points.append(centre + rho * np.array([np.cos(angle), np.sin(angle)]))
        points.append(_polar(r_root, c + half_root))
        for angle in np.linspace(c + half_root, c + pitch - half_root, 4)[1:-1]:
            points.append(_polar(r_root, angle))
    outline = np.array(points)
    if Polygon(outline).area < 0:
        outline = outline[::-1]
    return outline


def _polar(radius: float, angle: float) -> np.ndarray:
    return radius * np.array([np.cos(angle), np.sin(angle)])


def _circle(radius: float, n: int = 48) -> np.ndarray:
    angle = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)


def _loft(outline, hole, heights, twists=None, scales=None) -> trimesh.Trimesh:
    """Stack copies of a 2-D outline (with an optional hole) into a closed solid.

    Layer ``k`` is the outline rotated by ``twists[k]`` rad and scaled by ``scales[k]`` at
    height ``heights[k]``; the hole keeps its size (a bore stays a cylinder). Both caps share
    one triangulation (earcut).
    """
    outline = np.asarray(outline, float)
    heights = np.asarray(heights, float)
    n_layers = len(heights)
    twists = np.zeros(n_layers) if twists is None else np.asarray(twists, float)
    scales = np.ones(n_layers) if scales is None else np.asarray(scales, float)
    rings = [outline] + ([np.asarray(hole, float)[::-1]] if hole is not None else [])
    sizes = [len(r) for r in rings]
    offsets = np.cumsum([0] + sizes)
    per_layer = offsets[-1]
    layers = []
    for h, t, s in zip(heights, twists, scales, strict=True):
        c, si = np.cos(t), np.sin(t)
        rotation = np.array([[c, -si], [si, c]])
        layer = [outline @ rotation.T * s]
        if hole is not None:
            layer.append(rings[1])
        flat = np.vstack(layer)
        layers.append(np.column_stack([flat, np.full(len(flat), h)]))
    vertices = np.vstack(layers)
    faces = []
    for k in range(n_layers - 1):
        for r, size in enumerate(sizes):
            i = np.arange(size)
            j = (i + 1) % size
            a = k * per_layer + offsets[r] + i
            b = k * per_layer + offsets[r] + j
            a2, b2 = a + per_layer, b + per_layer
            faces.append(np.stack([a, b, b2], axis=1))
            faces.append(np.stack([a, b2, a2], axis=1))
    polygon = Polygon(outline, [rings[1][::-1]] if hole is not None else [])
    cap_vertices, cap_faces = trimesh.creation.triangulate_polygon(polygon, engine="earcut")
    flat0 = np.vstack(rings)
    lookup = {tuple(np.round(p, 9)): i for i, p in enumerate(flat0)}
    index = np.array([lookup[tuple(np.round(p, 9))] for p in cap_vertices])
    cap = index[cap_faces]
    # bottom cap faces down, top cap up (the top layer is the outline turned and scaled:
    # the same connectivity)
    faces.append(cap[:, ::-1])
    faces.append(cap + (n_layers - 1) * per_layer)
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def spur_gear(
    teeth: int = 20, module: float = 2.0, width: float = 10.0, bore: float = 8.0
) -> trimesh.Trimesh:
    """Return a spur gear with round tooth tips, lying on a face (axis z), mm."""
    hole = _circle(bore / 2) if bore > 0 else None
    return _loft(gear_profile(teeth, module), hole, [0.0, width])


def helical_gear(
    teeth: int = 20,
    module: float = 2.0,
    width: float = 12.0,
    helix_deg: float = 20.0,
    bore: float = 8.0,
    layers: int = 12,
) -> trimesh.Trimesh:
    """Return a helical gear: the spur profile twisted along z by the helix angle, mm."""
    r_pitch = module * teeth / 2
    twist = width * np.tan(np.radians(helix_deg)) / r_pitch
    heights = np.linspace(0.0, width, layers + 1)
    hole = _circle(bore / 2) if bore > 0 else None
    return _loft(gear_profile(teeth, module), hole, heights, twists=heights / width * twist)


def bevel_gear(
    teeth: int = 24,
    module: float = 2.5,
    width: float = 12.0,
    taper: float = 0.6,
    bore: float = 10.0,
    hub: float = 8.0,
) -> trimesh.Trimesh:
    """Return a bevel gear: the profile shrinking to ``taper`` of its size at the top, mm.

    With ``hub > 0`` it stands on a hub of that height (half the root diameter across), as
    bevel gears are made: the teeth's wide ends are then clear of the table. With
    ``hub=0`` its teeth start at the table.
    """
    hole = _circle(bore / 2) if bore > 0 else None
    heights = np.linspace(0.0, width, 7)
    scales = 1.0 - (1.0 - taper) * heights / width
    gear = _loft(gear_profile(teeth, module), hole, heights + hub, scales=scales)
    if hub <= 0:
        return gear
    import manifold3d

    r_root = module * (teeth - 2.5) / 2
    collar = _loft(_circle(r_root / 2, 48), hole, [0.0, hub + 1.0])
    union = manifold3d.Manifold.batch_boolean(
        [_manifold(gear), _manifold(collar)], manifold3d.OpType.Add
    )
    out = union.to_mesh64()
    return trimesh.Trimesh(
        np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts), process=True
    )


def cone(
    radius: float = 25.0, top_radius: float = 10.0, height: float = 40.0, sections: int = 64
) -> trimesh.Trimesh:
    """Return a truncated cone standing on its large end (``top_radius=0``: a full cone)."""
    if top_radius <= 0:
        return trimesh.creation.cone(radius, height, sections=sections)
    return _loft(_circle(radius, sections), None, [0.0, height], scales=[1.0, top_radius / radius])


def mug(
    radius: float = 40.0,
    height: float = 95.0,
    wall: float = 4.0,
    ring_radius: float = 34.0,
    handle: bool = True,
    noise: float = 0.0,
    seed: int = 0,
) -> trimesh.Trimesh:
    """Return a mug standing on a foot ring whose rounded rim alone touches the table, mm.

    The bottom inside the ring is recessed by 2 mm and the outer wall starts 3 mm above the
    table, so the convex hull's bottom face touches the part only along the ring. ``noise``
    moves every vertex by that standard deviation (mm), as a scan would.
    """
    rim = 1.5  # radius of the foot ring's rounded rim
    profile = [(0.0, 2.0)]
    profile.append((ring_radius - rim, 2.0))
    for angle in np.linspace(np.pi, 2 * np.pi, 9)[1:-1]:
        profile.append((ring_radius + rim * np.cos(angle), rim + rim * np.sin(angle)))
    profile.append((ring_radius + rim, 1.5))
    profile.append((radius, 3.0))
    profile.append((radius, height - wall / 2))
    for angle in np.linspace(0, np.pi, 7)[1:-1]:
        centre = np.array([radius - wall / 2, height - wall / 2])
        profile.append(tuple(centre + wall / 2 * np.array([np.cos(angle), np.sin(angle)])))
    profile.append((radius - wall, height - wall / 2))
    profile.append((radius - wall, 2.0 + wall))
    profile.append((0.0, 2.0 + wall))
    body = trimesh.creation.revolve(np.array(profile)[::-1], sections=64)
    if body.volume < 0:
        body.invert()
    if handle:
        import manifold3d

        arc = [
            (radius - wall / 2 + 22 * np.sin(a), 0.0, height / 2 + 28 * np.cos(a))
            for a in np.linspace(0.25, np.pi - 0.25, 24)
        ]
        # both ends run straight into the middle of the wall, so the handle joins the body
        path = [(radius - wall / 2, 0.0, arc[0][2])] + arc + [(radius - wall / 2, 0.0, arc[-1][2])]
        grip = _tube(np.array(path), 5.0)
        union = manifold3d.Manifold.batch_boolean(
            [_manifold(body), _manifold(grip)], manifold3d.OpType.Add
        )
        out = union.to_mesh64()
        body = trimesh.Trimesh(
            np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts), process=True
        )
    if noise > 0:
        body = _jitter(body, noise, seed)
    return body


def _manifold(mesh: trimesh.Trimesh):
    import manifold3d

    return manifold3d.Manifold(
        manifold3d.Mesh64(
            vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float64),
            tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint64),
        )
    )


def _tube(path: np.ndarray, radius: float, sections: int = 16) -> trimesh.Trimesh:
    """Return a closed tube of circular section along a polyline (n, 3), capped at the ends."""
    tangents = np.gradient(path, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1)[:, None]
    side = np.array([0.0, 1.0, 0.0])
    angle = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    rings = []
    for p, t in zip(path, tangents, strict=True):
        normal = np.cross(side, t)
        normal /= np.linalg.norm(normal)
        binormal = np.cross(t, normal)
        circle = np.outer(np.cos(angle), normal) + np.outer(np.sin(angle), binormal)
        rings.append(p + radius * circle)
    vertices = np.vstack(rings + [path[:1], path[-1:]])
    n, s = len(path), sections
    faces = []
    for k in range(n - 1):
        i = np.arange(s)
        j = (i + 1) % s
        a, b = k * s + i, k * s + j
        faces.append(np.stack([a, b, b + s], axis=1))
        faces.append(np.stack([a, b + s, a + s], axis=1))
    start, end = n * s, n * s + 1
    i = np.arange(s)
    j = (i + 1) % s
    faces.append(np.stack([np.full(s, start), j, i], axis=1))
    faces.append(np.stack([np.full(s, end), (n - 1) * s + i, (n - 1) * s + j], axis=1))
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _jitter(mesh: trimesh.Trimesh, sigma: float, seed: int, bottom_sigma: float | None = None):
    """Move every vertex along its normal by seeded Gaussian noise (mm)."""
    rng = np.random.default_rng(seed)
    mesh = mesh.copy()
    normals = mesh.vertex_normals
    amount = rng.normal(0.0, sigma, len(mesh.vertices))
    if bottom_sigma is not None:
        low = mesh.vertices[:, 2] <= mesh.bounds[0, 2] + TOLERANCES.length
        amount[low] = rng.normal(0.0, bottom_sigma, int(low.sum()))
    mesh.vertices = mesh.vertices + normals * amount[:, None]
    return mesh


def scanned_brick(
    size=(60.0, 40.0, 25.0),
    cell: float = 3.0,
    dome: float = 4.0,
    noise: float = 0.08,
    bottom_noise: float = 0.2,
    seed: int = 0,
) -> trimesh.Trimesh:
    """Return a scanned foam block: a domed brick finely meshed, every vertex moved by noise.

    The bottom (z = 0 before the noise) gets ``bottom_noise``, the rest ``noise`` (standard
    deviations along the vertex normals, mm); the top bulges by ``dome`` mm at its centre.
    """
    x, y, z = (float(v) for v in size)
    box = trimesh.creation.box((x, y, z))
    box.apply_translation([0.0, 0.0, z / 2])
    vertices, faces = trimesh.remesh.subdivide_to_size(box.vertices, box.faces, cell)
    mesh = trimesh.Trimesh(vertices, faces)
    vertices = mesh.vertices.copy()
    top = vertices[:, 2] > TOLERANCES.length
    shape = (1 - (2 * vertices[:, 0] / x) ** 2) * (1 - (2 * vertices[:, 1] / y) ** 2)
    vertices[top, 2] += dome * shape[top] * (vertices[top, 2] / z) ** 2
    mesh = trimesh.Trimesh(vertices, mesh.faces, process=False)
    rng = np.random.default_rng(seed)
    low = mesh.vertices[:, 2] <= TOLERANCES.length
    amount = rng.normal(0.0, noise, len(mesh.vertices))
    amount[low] = rng.normal(0.0, bottom_noise, int(low.sum()))
    moved = mesh.vertices + mesh.vertex_normals * amount[:, None]
    return trimesh.Trimesh(moved, mesh.faces, process=False)


def plate_of_two(gap: float = 5.0) -> trimesh.Trimesh:
    """Return two parts side by side on one print plate, ``gap`` mm apart: a block, a cylinder."""
    block = trimesh.creation.box((30.0, 20.0, 15.0))
    block.apply_translation([-15.0 - gap / 2, 0.0, 7.5])
    cylinder = trimesh.creation.cylinder(radius=10.0, height=25.0, sections=48)
    cylinder.apply_translation([10.0 + gap / 2, 0.0, 12.5])
    return _joined([block, cylinder])


def bearing_in_housing(sections: int = 64) -> trimesh.Trimesh:
    """Return a bearing ring pressed into a housing's bore: two shells touching on the bore."""
    housing = _loft(_square(50.0), _circle(15.0, sections), [0.0, 20.0])
    ring = _loft(_circle(15.0, sections), _circle(8.0, sections), [4.0, 16.0])
    return _joined([housing, ring])


def _square(side: float) -> np.ndarray:
    h = side / 2
    return np.array([[-h, -h], [h, -h], [h, h], [-h, h]])


def pin_through_block() -> trimesh.Trimesh:
    """Return a pin passing through a block: two shells overlapping (a 6 mm pin, 40 long)."""
    block = trimesh.creation.box((30.0, 30.0, 20.0))
    block.apply_translation([0.0, 0.0, 10.0])
    pin = trimesh.creation.cylinder(radius=3.0, height=40.0, sections=32)
    pin.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    pin.apply_translation([0.0, 0.0, 10.0])
    return _joined([block, pin])


def ball_in_shell(gap: float = 2.0) -> trimesh.Trimesh:
    """Return a ball loose inside a hollow shell (``gap`` mm all round): two bodies apart."""
    outer = trimesh.creation.icosphere(subdivisions=3, radius=20.0)
    cavity = trimesh.creation.icosphere(subdivisions=3, radius=16.0)
    cavity.invert()
    ball = trimesh.creation.icosphere(subdivisions=3, radius=16.0 - gap)
    mesh = _joined([outer, cavity, ball])
    mesh.apply_translation([0.0, 0.0, 20.0])
    return mesh


def _joined(meshes) -> trimesh.Trimesh:
    """Return the meshes as one mesh of several shells (nothing merged)."""
    out = trimesh.util.concatenate(meshes)
    assert isinstance(out, trimesh.Trimesh)
    return out


def generated_parts(seed: int = 0) -> dict:
    """Return the generated parts by name (watertight ones and the assemblies), mm."""
    return {
        "spur-gear-20": spur_gear(20),
        "spur-gear-15": spur_gear(15, module=2.5, width=12.0),
        "helical-gear-20": helical_gear(20),
        "bevel-gear-24": bevel_gear(24),
        "bevel-gear-flat-back": bevel_gear(24, hub=0.0),
        "cone": cone(),
        "full-cone": cone(top_radius=0.0),
        "mug": mug(),
        "scanned-mug": mug(noise=0.05, seed=seed),
        "scanned-brick": scanned_brick(seed=seed),
        "bearing-in-housing": bearing_in_housing(),
        "pin-through-block": pin_through_block(),
    }
