"""Render triangles to PNG with matplotlib (headless): flat shading, painter's order.

Good enough for the handful of boxes and one part a configuration shows; no OpenGL or
display is needed, so renders work on servers and in CI.
"""

from __future__ import annotations

import io

import numpy as np

__all__ = ["VIEWS", "render_png", "view_from"]

VIEWS = {
    # (elevation, azimuth) in degrees of matplotlib's 3-D camera, for a y-up scene.
    "front": (0.0, -90.0),
    "iso": (25.0, -55.0),
}


def view_from(direction) -> tuple[float, float]:
    """Return the (elevation, azimuth) of a camera looking from ``direction`` (gripper frame G).

    The renders show G turned so that the gripper is on top: matplotlib's x, y, z are G's
    x, -y and -z.
    """
    d = np.asarray(direction, float)
    x, y, z = d[0], -d[1], -d[2]
    elevation = np.degrees(np.arctan2(z, np.hypot(x, y)))
    azimuth = np.degrees(np.arctan2(y, x))
    return float(elevation), float(azimuth)


def render_png(
    triangles: np.ndarray,
    colors: np.ndarray,
    view: str | tuple = "iso",
    size=(640, 480),
    title=None,
) -> bytes:
    """Draw triangles and return PNG bytes.

    Parameters
    ----------
    triangles : (n, 3, 3) float
        Vertices in a y-up frame, mm.
    colors : (n, 4) float
        RGBA 0..1 per triangle.
    view : {"front", "iso"} or (float, float)
        A named view, or the camera's (elevation, azimuth) in degrees.
    size : (int, int)
        Pixels.
    title : str, optional
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    tri = np.asarray(triangles, float)
    col = np.asarray(colors, float).copy()
    # Matplotlib's z is up: show the scene's y (up) as z.
    tri = tri[..., [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    light = np.array([0.4, -0.7, 0.6])
    light /= np.linalg.norm(light)
    shade = 0.45 + 0.55 * np.abs(normals @ light)
    col[:, :3] *= shade[:, None]

    dpi = 100
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    elev, azim = VIEWS[view] if isinstance(view, str) else view
    ax.view_init(elev=elev, azim=azim)
    if view == "front":
        ax.set_proj_type("ortho")
    collection = Poly3DCollection(tri, facecolors=col, edgecolors=(0, 0, 0, 0.08), linewidths=0.2)
    ax.add_collection3d(collection)
    lo, hi = tri.reshape(-1, 3).min(0), tri.reshape(-1, 3).max(0)
    center, half = (lo + hi) / 2, max((hi - lo).max() / 2, 1.0)
    ax.set_xlim(center[0] - half, center[0] + half)
    ax.set_ylim(center[1] - half, center[1] + half)
    ax.set_zlim(center[2] - half, center[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_axis_off()
    fig.subplots_adjust(0, 0, 1, 1)
    if title:
        # On the figure, not the axes: the axes fill the figure, so an axes title would
        # sit above its top edge and be cut off.
        fig.text(0.5, 0.985, title, ha="center", va="top", fontsize=9)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    plt.close(fig)
    return buffer.getvalue()
