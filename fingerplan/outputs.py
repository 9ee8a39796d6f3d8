"""Write a plan's files: plan.json, report.html, a GLB scene and PNG renders per configuration.

Every file is written to a temporary name beside its target and renamed into place, so an
interrupted run never leaves a half-written plan or report.
"""

from __future__ import annotations

import logging
import os
import tempfile
from pathlib import Path

from fingerplan.model import InputError

__all__ = ["atomic_write", "render_configuration", "write_outputs"]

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


def write_outputs(plans, out_dir, *, stem="plan", renders=True, report_title=None) -> dict:
    """Write plan JSON files, the report and, with ``renders``, GLB scenes and PNGs.

    Parameters
    ----------
    plans : Plan or list of Plan
    out_dir : path
    stem : str
        ``plan.json`` for one plan; ``plan-<gripper>.json`` for several.
    renders : bool
        Draw the configurations (needs matplotlib, the ``viz`` extra).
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
    all_renders, dicts = [], []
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
    page = report_html(dicts, all_renders, title=report_title)
    written["report"] = atomic_write(out_dir / "report.html", page)
    return written
