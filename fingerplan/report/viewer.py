"""The report's interactive 3-D viewer: three.js, embedded in the page, offline.

three.js (0.170.0, MIT, shipped with the package in ``report/three/`` with its licence) and
the viewer (``report/viewer.js``) go into the page as ``data:`` module URLs behind an import
map, and each configuration's GLB scene as base64 text: a report opened from disk (a
``file://`` page may load no module beside it) or mailed needs nothing else, and fetches
nothing.
"""

from __future__ import annotations

import base64
import html
import json
from functools import cache
from importlib import resources

__all__ = ["THREE_VERSION", "viewer_head", "viewer_block", "viewer_script"]

THREE_VERSION = "0.170.0"

_MODULES = {
    "three": "three.module.min.js",
    "three/addons/loaders/GLTFLoader.js": "GLTFLoader.js",
    "three/addons/controls/OrbitControls.js": "OrbitControls.js",
    "three/addons/utils/BufferGeometryUtils.js": "BufferGeometryUtils.js",
}

_RELATIVE = (
    "from '../utils/BufferGeometryUtils.js'",
    "from 'three/addons/utils/BufferGeometryUtils.js'",
)
"""GLTFLoader's one relative import, pointed at its import-map name (a data URL has no
folder to be relative to)."""


def _asset(name: str) -> str:
    return (resources.files("fingerplan.report") / name).read_text(encoding="utf-8")


def _data_url(source: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(source.encode()).decode("ascii")


@cache
def import_map() -> dict:
    """Return the import map of three.js's modules as data URLs."""
    imports = {}
    for name, file in _MODULES.items():
        source = _asset(f"three/{file}")
        if file == "GLTFLoader.js":
            if _RELATIVE[0] not in source:
                raise RuntimeError("GLTFLoader.js no longer imports BufferGeometryUtils so")
            source = source.replace(*_RELATIVE)
        imports[name] = _data_url(source)
    return {"imports": imports}


def viewer_head() -> str:
    """Return the ``<head>`` part: the import map and the viewer's style."""
    return (
        "<script type='importmap'>" + json.dumps(import_map()) + "</script>"
        "<style>.viewer{margin:.6rem 0;border:1px solid #eee}.viewer canvas{display:block;"
        "width:100%;cursor:grab}.viewer p{margin:.2rem .4rem;color:#666;font-size:.9rem}"
        "@media print{.viewer{display:none}}</style>"
    )


def viewer_script() -> str:
    """Return the viewer itself, one module script for the whole page."""
    return "<script type='module'>" + _asset("viewer.js") + "</script>"


def viewer_block(scene_id: str, glb: bytes, label: str) -> str:
    """Return a viewer of one GLB scene: its canvas and the scene as base64."""
    data = base64.b64encode(glb).decode("ascii")
    safe = html.escape(scene_id)
    return (
        f"<div class='viewer' data-scene='{safe}'>"
        f"<canvas aria-label='{html.escape(label)}'></canvas>"
        "<p>3-D: drag to turn, scroll to zoom, right-drag to move.</p></div>"
        f"<script type='application/octet-stream' id='{safe}'>{data}</script>"
    )
