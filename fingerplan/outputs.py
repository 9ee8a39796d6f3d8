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

__all__ = ["atomic_write", "render_configuration", "simulation_figures", "write_outputs"]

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


def write_outputs(plans, out_dir, *, stem="plan", renders=True, report_title=None) -> dict:
    """Write plan JSON files, the report and, with ``renders``, GLB scenes and PNGs.

    Parameters
    ----------
    plans : Plan or list of Plan
    out_dir : path
    stem : str
        ``plan.json`` for one plan; ``plan-<gripper>.json`` for several.
    renders : bool
        Draw the configurations (needs matplotlib, the ``viz`` extra) and, for a plan
        whose grasps were simulated, a frame strip of its worst grasp (needs offscreen
        OpenGL); the slip plots of simulated plans are drawn either way.
    report_title : str, optional

    Returns
    -------
    dict
        ``{"plans": [...], "report": path, "scenes": [...], "images": [...]}``.
    """
    from fingerplan.plan import plan_json
    from fingerplan.report.html import report_html

    plans = plans if isinstance(plans, (list, tuple)) else [plans]
    out_dir = Path(out_dir)
    written: dict = {"plans": [], "scenes": [], "images": []}
    all_renders, dicts, all_figures = [], [], []
    for plan in plans:
        suffix = "" if len(plans) == 1 else f"-{plan.gripper.name}"
        data = plan.to_dict()
        written["plans"].append(atomic_write(out_dir / f"{stem}{suffix}.json", plan_json(data)))
        pictures = {}
        if renders:
            for config in plan.configurations:
                try:
                    views, glb = render_configuration(plan, config.id)
                except ImportError as error:
                    log.warning("renders skipped (%s); install fingerplan[viz]", error)
                    break
                pictures[config.id] = views
                base = f"{config.id}{suffix}"
                written["scenes"].append(atomic_write(out_dir / f"{base}.glb", glb))
                written["images"].append(atomic_write(out_dir / f"{base}.png", views["iso"]))
        all_renders.append(pictures)
        dicts.append(data)
        figures = simulation_figures(plan, frames=renders)
        for config, figure in figures.get("slip", {}).items():
            target = out_dir / f"slip-{config}{suffix}.png"
            written["images"].append(atomic_write(target, figure["png"]))
        if "png" in figures.get("frames", {}):
            target = out_dir / f"frames{suffix}.png"
            written["images"].append(atomic_write(target, figures["frames"]["png"]))
        all_figures.append(figures)
    page = report_html(dicts, all_renders, title=report_title, figures=all_figures)
    written["report"] = atomic_write(out_dir / "report.html", page)
    return written
