"""Write a plan's files: plan.json, report.html, a GLB scene and PNG renders per configuration.

Every file is written to a temporary name beside its target and renamed into place, so an
interrupted run never leaves a half-written plan or report.
"""

from __future__ import annotations

import logging
import os
import tempfile
from dataclasses import replace
from pathlib import Path

from fingerplan.model import InputError

__all__ = [
    "atomic_write",
    "render_configuration",
    "render_inserts",
    "simulation_figures",
    "write_insert_stls",
    "write_outputs",
]

log = logging.getLogger(__name__)


def atomic_write(path, data) -> Path:
    """Write text or bytes to ``path`` through a temporary file and a rename.

    Raises
    ------
    InputError
        If the directory cannot be written.
    """
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(handle, "wb") as out:
                out.write(payload)
            # mkstemp makes the file private; give it the permissions of any new file.
            os.chmod(tmp, 0o666 & ~_umask())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as error:
        raise InputError(f"cannot write the file: {error.strerror}", str(path)) from None
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def render_configuration(plan, config_id: str, views=("front", "iso")) -> tuple[dict, bytes]:
    """Render one configuration gripping its first part.

    Returns
    -------
    renders : dict
        ``{view: PNG bytes}``.
    glb : bytes
        The scene as a binary glTF file.
    """
    from fingerplan.geometry.scene import scene_triangles
    from fingerplan.report.render import render_png

    scene = plan.scene(config_id)
    triangles, colors = scene_triangles(scene)
    config = plan.configuration(config_id)
    title = f"{config.id}: {config.configuration.label}"
    renders = {view: render_png(triangles, colors, view, title=title) for view in views}
    return renders, scene.export(file_type="glb")


def write_insert_stls(plan, directory) -> list:
    """Write one STL per fingertip insert of a plan (its ``file``, in the fingertip's frame).

    Returns
    -------
    list of Path
    """
    if plan.inserts is None:
        return []
    directory = Path(directory)
    return [
        atomic_write(directory / insert.file, insert.mesh.export(file_type="stl"))
        for insert in plan.inserts.inserts
    ]


INSERT_COLOR = (0.25, 0.65, 0.45, 1.0)
PART_COLOR = (0.96, 0.59, 0.16, 1.0)
RENDER_STEP = 0.5
"""Raster step of the insert surfaces drawn in the report, mm (the STL keeps its own)."""


def _render_surface(insert, tip_to_gripper):
    """Return the insert's face and block on a coarse raster, in G (triangles)."""
    import numpy as np
    import trimesh

    from fingerplan.geometry import heightfield as hf

    local = insert.mesh.copy()
    local.apply_transform(np.linalg.inv(insert.insert_to_tip))  # into I
    lo, hi = local.bounds
    grid = hf.raster(lo, hi, RENDER_STEP, 96)
    # The top seen from +z: the lowest point of the mesh turned upside down.
    flipped = local.vertices * [1.0, 1.0, -1.0]
    depth, _face = hf.depth_map(flipped, local.faces[:, ::-1], grid)
    top = np.where(np.isfinite(depth), -depth, lo[2] + 1e-3)
    vertices, faces = hf.heightfield_mesh(np.maximum(top, lo[2] + 1e-3), grid, bottom=lo[2])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.apply_transform(np.asarray(tip_to_gripper) @ insert.insert_to_tip)
    return mesh.triangles


def render_inserts(plan, view: str = "iso") -> dict:
    """Render each insert pair of a plan with the first part it serves, at that part's grasp.

    Returns
    -------
    dict
        ``{pair: PNG bytes}``.
    """
    import numpy as np
    import trimesh

    from fingerplan.geometry.scene import G_TO_VIEW
    from fingerplan.report.render import render_png

    if plan.inserts is None:
        return {}
    pairs: dict = {}
    for insert in plan.inserts.inserts:
        pairs.setdefault(insert.pair, []).append(insert)
    out = {}
    for pair, inserts in pairs.items():
        name = inserts[0].served[0].part
        view_data = plan.scenes.get(name)
        triangles, colors = [], []
        for insert in inserts:
            served = next(s for s in insert.served if s.part == name)
            tri = _render_surface(insert, served.tip_to_gripper)
            triangles.append(tri)
            colors.append(np.tile(INSERT_COLOR, (len(tri), 1)))
        if view_data is not None:
            tri = view_data["vertices"][view_data["faces"]]
            triangles.append(tri)
            colors.append(np.tile(PART_COLOR, (len(tri), 1)))
        # The configuration renders' y-up view, the gripper on top.
        tri = trimesh.transform_points(np.concatenate(triangles).reshape(-1, 3), G_TO_VIEW)
        tri = tri.reshape(-1, 3, 3)
        title = f"{pair}: " + ", ".join(inserts[0].parts)
        out[pair] = render_png(tri, np.concatenate(colors), view, title=title)
    return out


PLOTTED = ("nominal", "required", "friction")
"""The cases drawn in a slip plot."""


def simulation_figures(plan, frames: bool = True) -> dict:
    """Pictures of a plan's simulated grasps (``Settings.simulate``).

    Per configuration, its worst part's slip over time (the cases of :data:`PLOTTED`);
    and, with ``frames``, a strip
    of frames of the plan's worst grasp rendered offscreen (EGL or OSMesa), or the reason
    it could not be.

    Parameters
    ----------
    plan : Plan
    frames : bool

    Returns
    -------
    dict
        ``{"slip": {configuration id: {"part": name, "png": bytes}}, "frames": {"part":
        name, "png": bytes, "backend": str, "verdict": str} or {"part": name, "error":
        str}}``; empty when no part was simulated.
    """
    import tempfile

    from fingerplan.simulate import worst_part, worst_parts

    worst = worst_parts(plan)
    if not worst:
        return {}
    records = {p.name: p.simulation for p in plan.parts if p.simulation is not None}
    out: dict = {"slip": {}}
    with tempfile.TemporaryDirectory() as tmp:
        try:
            from fingerplan.physics.render import slip_plot

            for config, name in worst.items():
                record = records[name]
                if not any(c.trace is not None for c in record.cases):
                    continue
                png = Path(tmp) / f"slip-{config}.png"
                # The force and friction cases; the placement errors' lie on the nominal's.
                shown = replace(record, cases=tuple(c for c in record.cases if c.name in PLOTTED))
                slip_plot(shown, png, title=f"{config}: {name}, slip over time")
                out["slip"][config] = {"part": name, "png": png.read_bytes()}
        except ImportError as error:
            log.warning("slip plots skipped (%s); install fingerplan[viz]", error)
        name = worst_part(plan)
        if frames and name is not None and records[name].status == "simulated":
            out["frames"] = _frame_strip(plan, name, Path(tmp) / "frames.png")
    return out


def _frame_strip(plan, name: str, path: Path) -> dict:
    """Render a part's grasp as a frame strip; the PNG, or the reason there is none."""
    from fingerplan.model import FingerplanError
    from fingerplan.physics.render import frame_strip

    part = next(p for p in plan.parts if p.name == name)
    mesh = None
    if not Path(part.source or "").is_file():
        # A part given in memory: its mesh from the plan's scene, back in its file frame.
        import numpy as np
        import trimesh

        scene, move = plan.scenes[name], np.asarray(part.grip.part_to_gripper)
        vertices = (np.asarray(scene["vertices"]) - move[:3, 3]) @ move[:3, :3]
        mesh = trimesh.Trimesh(vertices, scene["faces"], process=False)
    try:
        done = frame_strip(plan.to_dict(timings=False), name, path, mesh=mesh)
    except FingerplanError as error:
        return {"part": name, "error": error.message}
    return {"part": name, "png": path.read_bytes(), "backend": done["backend"],
            "verdict": done["verdict"]}  # fmt: skip


def write_outputs(
    plans, out_dir, *, stem="plan", renders=True, report_title=None, pdf=False
) -> dict:
    """Write plan JSON files, the report, the assembly sheets and, with ``renders``, scenes.

    Parameters
    ----------
    plans : Plan or list of Plan
    out_dir : path
    stem : str
        ``plan.json`` for one plan; ``plan-<gripper>.json`` for several.
    renders : bool
        Draw the configurations and the assembly steps, and put a 3-D viewer of each
        configuration's scene in the report (needs matplotlib, the ``viz`` extra); for a
        plan whose grasps were simulated, also a frame strip of its worst grasp (needs
        offscreen OpenGL). The slip plots of simulated plans are drawn either way.
    report_title : str, optional
    pdf : bool
        Also print the assembly sheets to ``assembly.pdf`` with headless Chromium.

    Returns
    -------
    dict
        ``{"plans": [...], "report": path, "assembly": path, "assembly_pdf": path or None,
        "scenes": [...], "images": [...], "stls": [...]}`` (one STL per fingertip insert, when
        the plan has inserts).
    """
    from fingerplan.assembly import assembly_html
    from fingerplan.plan import plan_json
    from fingerplan.report.html import report_html

    plans = plans if isinstance(plans, (list, tuple)) else [plans]
    out_dir = Path(out_dir)
    written: dict = {"plans": [], "scenes": [], "images": [], "stls": [], "assembly_pdf": None}
    all_renders, all_scenes, dicts, all_figures = [], [], [], []
    drawn = renders
    for plan in plans:
        suffix = "" if len(plans) == 1 else f"-{plan.gripper.name}"
        data = plan.to_dict()
        written["plans"].append(atomic_write(out_dir / f"{stem}{suffix}.json", plan_json(data)))
        pictures, scenes = {}, {}
        if drawn:
            for config in plan.configurations:
                try:
                    views, glb = render_configuration(plan, config.id)
                except ImportError as error:
                    log.warning("renders skipped (%s); install fingerplan[viz]", error)
                    drawn = False
                    break
                pictures[config.id] = views
                scenes[config.id] = glb
                base = f"{config.id}{suffix}"
                written["scenes"].append(atomic_write(out_dir / f"{base}.glb", glb))
                written["images"].append(atomic_write(out_dir / f"{base}.png", views["iso"]))
        written["stls"] += write_insert_stls(plan, out_dir)
        if renders and plan.inserts is not None:
            try:
                for pair, png in render_inserts(plan).items():
                    pictures[f"insert:{pair}"] = {"iso": png}
                    written["images"].append(
                        atomic_write(out_dir / f"insert-{pair}{suffix}.png", png)
                    )
            except ImportError as error:
                log.warning("insert renders skipped (%s); install fingerplan[viz]", error)
        all_renders.append(pictures)
        all_scenes.append(scenes)
        dicts.append(data)
        figures = simulation_figures(plan, frames=renders)
        for config, figure in figures.get("slip", {}).items():
            target = out_dir / f"slip-{config}{suffix}.png"
            written["images"].append(atomic_write(target, figure["png"]))
        if "png" in figures.get("frames", {}):
            target = out_dir / f"frames{suffix}.png"
            written["images"].append(atomic_write(target, figures["frames"]["png"]))
        all_figures.append(figures)
    page = report_html(
        dicts, all_renders, title=report_title, scenes=all_scenes, figures=all_figures
    )
    written["report"] = atomic_write(out_dir / "report.html", page)
    title = f"{report_title or 'fingerplan'}: assembly sheets"
    sheets = assembly_html(plans, pictures=drawn, title=title)
    written["assembly"] = atomic_write(out_dir / "assembly.html", sheets)
    if pdf:
        from fingerplan.report.pdf import print_pdf

        written["assembly_pdf"] = print_pdf(written["assembly"], out_dir / "assembly.pdf")
    return written
