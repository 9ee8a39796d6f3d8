"""Pictures of a simulated grasp: a frame strip rendered offscreen, and slip over time.

**Frame strip.** MuJoCo's renderer needs an OpenGL context; without a display it gets one
from EGL (Mesa's software rasteriser or a GPU driver) or OSMesa. MuJoCo picks its backend
from ``MUJOCO_GL`` once, when it is imported, so each attempt runs in a fresh Python process
(which also keeps a crashing GL driver away from the caller): the backend in ``MUJOCO_GL`` if
set, then ``egl``, then ``osmesa``. When none works, :class:`RenderUnavailable` says what was
tried and what the machine needs. On Debian: ``libegl1 libegl-mesa0 libgl1-mesa-dri
libgbm1`` for EGL, ``libosmesa6`` for OSMesa (``make test`` installs them when missing).

**Slip plot.** The part's translation relative to the fingertips over time for each case
that kept its trace, on a log scale, with the phases shaded and the thresholds drawn
(matplotlib, Agg backend).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from fingerplan.model import FingerplanError

__all__ = ["GL_BACKENDS", "GL_PACKAGES", "RenderUnavailable", "frame_strip", "slip_plot"]

GL_BACKENDS = ("egl", "osmesa")
"""Headless OpenGL backends tried, in order (after ``MUJOCO_GL`` when it is set)."""

GL_PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1",
    "osmesa": "libosmesa6",
}
"""Debian packages each backend needs."""

MOMENTS = (
    ("descent", "above the part"),
    ("closing", "at the grasp"),
    ("lift", "closed"),
    ("+x", "lifted"),
    ("-z", "shaken"),
    (None, "held"),
)
"""Frames: the state when each phase begins (None: the end), and its caption."""


class RenderUnavailable(FingerplanError):
    """No headless OpenGL backend works on this machine."""


def frame_strip(
    plan: dict,
    part: str,
    path,
    *,
    force: float | None = None,
    width: int = 320,
    height: int = 240,
    backends=None,
    timeout: float = 300.0,
    mesh=None,
) -> dict:
    """Render one grasp's nominal case as a strip of frames into a PNG.

    Parameters
    ----------
    plan : dict
        plan.json as a dict.
    part : str
        A gripped part's name.
    path : str or Path
        The PNG to write.
    force : float, optional
        Gripping force, N (default: the gripper's).
    width, height : int
        Pixels per frame.
    backends : sequence of str, optional
        GL backends to try (default: ``MUJOCO_GL`` if set, then :data:`GL_BACKENDS`).
    timeout : float
        Seconds per attempt.
    mesh : trimesh.Trimesh, optional
        The part in its file frame, mm, instead of reading its file (a part that was
        given in memory).

    Returns
    -------
    dict
        ``path``, ``backend``, ``frames`` (captions) and ``verdict``.

    Raises
    ------
    RenderUnavailable
        When no backend could render (the message lists each backend's error and the
        packages it needs).
    """
    path = Path(path)
    if backends is None:
        first = os.environ.get("MUJOCO_GL", "").strip().lower()
        backends = tuple(dict.fromkeys([b for b in (first, *GL_BACKENDS) if b]))
    errors = []
    with tempfile.TemporaryDirectory() as tmp:
        job = Path(tmp) / "job.json"
        mesh_file = None
        if mesh is not None:
            mesh_file = Path(tmp) / "mesh.npz"
            np.savez(mesh_file, vertices=np.asarray(mesh.vertices, dtype=float),
                     faces=np.asarray(mesh.faces, dtype=np.int64))  # fmt: skip
        job.write_text(
            json.dumps(
                {
                    "plan": plan,
                    "part": part,
                    "force": force,
                    "width": width,
                    "height": height,
                    "out": str(path),
                    "mesh": None if mesh_file is None else str(mesh_file),
                }
            )
        )
        for backend in backends:
            env = dict(os.environ, MUJOCO_GL=backend)
            if backend == "egl":
                env.setdefault("EGL_PLATFORM", "surfaceless")
            if backend == "osmesa":
                env["PYOPENGL_PLATFORM"] = "osmesa"
            try:
                done = subprocess.run(
                    [sys.executable, "-m", "fingerplan.physics.render", str(job)],
                    env=env,
                    capture_output=True,
                    text=True,
                    timeout=timeout,
                )
            except subprocess.TimeoutExpired:
                errors.append(f"{backend}: no frame within {timeout:g} s")
                continue
            if done.returncode == 0 and path.is_file():
                result = json.loads(done.stdout.strip().splitlines()[-1])
                result["backend"] = backend
                return result
            lines = (done.stderr or done.stdout or "").strip().splitlines()
            errors.append(f"{backend}: {lines[-1] if lines else f'exit {done.returncode}'}")
    needs = "; ".join(f"{b}: {GL_PACKAGES[b]}" for b in backends if b in GL_PACKAGES)
    raise RenderUnavailable(
        "no headless OpenGL backend works here ("
        + "; ".join(errors)
        + f"). Install the Debian packages ({needs}) or set MUJOCO_GL to a working backend",
        f"part {part}",
    )


def _render(job_file: str) -> None:
    """Run a frame-strip job in this process (MUJOCO_GL already chosen)."""
    import mujoco
    import trimesh
    from PIL import Image, ImageDraw

    from .cases import standard_cases
    from .cell import read_cell
    from .decompose import decompose
    from .run import run_case

    job = json.loads(Path(job_file).read_text())
    plan, width, height = job["plan"], int(job["width"]), int(job["height"])
    meshes = None
    if job.get("mesh"):
        with np.load(job["mesh"]) as data:
            given = trimesh.Trimesh(data["vertices"], data["faces"], process=False)
        meshes = {job["part"]: given}
    cell = read_cell(plan, job["part"], meshes=meshes)

    pieces = decompose(
        trimesh.Trimesh(cell.vertices, cell.faces, process=False),
        content_hash=cell.file_sha256 or None,
        units=cell.units,
    )
    (case,), _ = standard_cases(cell, ("nominal",), force=job.get("force"))
    state: dict[str, Any] = {"renderer": None, "phase": None, "frames": []}
    wanted = {p: caption for p, caption in MOMENTS if p is not None}

    def shoot(model, data, caption):
        if state["renderer"] is None:
            _aim(model, cell)
            model.vis.headlight.ambient = [0.35] * 3
            model.vis.headlight.diffuse = [0.55] * 3
            state["renderer"] = mujoco.Renderer(model, height, width)
        mujoco.mj_camlight(model, data)  # the camera just moved; the state did not
        state["renderer"].update_scene(data, camera="side")
        state["frames"].append((caption, state["renderer"].render().copy()))

    def observer(t, phase, model, data):
        if phase != state["phase"]:
            state["phase"] = phase
            if phase in wanted:
                shoot(model, data, wanted[phase])
        state["last"] = (model, data)

    result = run_case(cell, pieces.hulls, case, observer=observer)
    if "last" in state:
        last_model, last_data = state["last"]
        shoot(last_model, last_data, MOMENTS[-1][1])
    if not state["frames"]:
        raise RuntimeError(f"no frame captured ({result.verdict}: {result.reason})")
    band = 18
    strip = Image.new("RGB", (width * len(state["frames"]), height + band), "white")
    draw = ImageDraw.Draw(strip)
    for k, (caption, pixels) in enumerate(state["frames"]):
        strip.paste(Image.fromarray(pixels), (k * width, band))
        draw.text((k * width + 4, 3), caption, fill=(0, 0, 0))
    out = Path(job["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    strip.save(out)
    summary = {
        "path": str(out),
        "frames": [c for c, _ in state["frames"]],
        "verdict": result.verdict,
    }
    sys.stdout.write(json.dumps(summary) + "\n")


def _aim(model, cell) -> None:
    """Point the side camera at the fingers and the part (looking along -y, up = -z)."""
    v = cell.vertices_in_gripper()
    boxes = np.concatenate([cell.right_boxes, cell.left_boxes])
    lo = np.minimum(v.min(0), boxes[:, ::2].min(0)) * 1e-3
    hi = np.maximum(v.max(0), boxes[:, 1::2].max(0)) * 1e-3
    lo[2] = min(lo[2], -0.01)  # show the housing's face
    hi[2] = hi[2] + 0.012  # and the table below the part
    centre = (lo + hi) / 2
    half = (hi - lo) / 2
    fov = np.radians(float(model.cam_fovy[0]) / 2)
    # Fit the taller of height and width (4:3) into the field of view, with a margin.
    distance = 1.15 * max(half[2], half[0] * 0.75) / np.tan(fov) + half[1]
    cam = model.camera("side").id
    model.cam_pos[cam] = [centre[0], centre[1] + distance, centre[2]]


def slip_plot(simulation, path, *, title: str | None = None) -> Path:
    """Plot the part's slip over time of every case that kept its trace.

    Parameters
    ----------
    simulation : PartSimulation
        Simulated with ``trace=True``.
    path : str or Path
        The PNG to write.
    title : str, optional

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        When no case kept its trace.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traced = [c for c in simulation.cases if c.trace is not None and len(c.trace.time)]
    if not traced:
        raise ValueError("no case kept its trace: simulate with trace=True")
    thresholds = simulation.thresholds
    fig, ax = plt.subplots(figsize=(8, 3.6), dpi=110)
    floor = 1e-4
    first = traced[0].trace
    closing = first.phases.index("closing")
    bounds = {}
    for k, name in enumerate(first.phases):
        sel = first.phase == k
        if sel.any():
            bounds[name] = (float(first.time[sel][0]), float(first.time[sel][-1]))
    for k, (name, (a, b)) in enumerate(bounds.items()):
        if first.phases.index(name) <= closing:
            continue
        ax.axvspan(a, b, color="0.93" if k % 2 else "0.86", lw=0)
        ax.text((a + b) / 2, 1.0, name, transform=ax.get_xaxis_transform(), ha="center",
                va="bottom", fontsize=7)  # fmt: skip
    for c in traced:
        t = c.trace
        after = t.phase > closing
        label = f"{c.name} ({c.case['force']:.3g} N, mu {c.case['mu']:.3g}): {c.verdict}"
        ax.semilogy(t.time[after], np.maximum(t.slip_mm[after], floor), lw=1.2, label=label)
    for key, style in (("slip_mm", "--"), ("drop_mm", ":")):
        if key in thresholds:
            ax.axhline(thresholds[key], color="k", ls=style, lw=0.8)
            ax.text(ax.get_xlim()[0], thresholds[key], f" {key} {thresholds[key]:g}", va="bottom",
                    fontsize=7)  # fmt: skip
    ax.set_xlabel("time, s")
    ax.set_ylabel("slip relative to the fingertips, mm")
    ax.set_ylim(floor, max(100.0, ax.get_ylim()[1]))
    ax.legend(fontsize=7, loc="center right", framealpha=0.9)
    ax.set_title(title or f"{simulation.name}: {simulation.verdict}", fontsize=9, pad=14)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


if __name__ == "__main__":  # pragma: no cover - run by frame_strip in a fresh process
    _render(sys.argv[1])
