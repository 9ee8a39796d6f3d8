"""Assembly sheets: how a fitter builds each configuration, finger by finger, step by step.

Each step mounts one module on the one below it (the adapter on the gripper's jaw first,
the fingertip last) and says, in the words a fitter uses, which way it points (down towards
the part, inwards to the other finger, outwards, to the front or the back), where the next
module goes on it, and on which side its locking bolt is; a picture shows the chain built so
far with this step's module highlighted, an arrow to where the next module goes and the
bolt marked (the paper's Fig. 18: the sequence readable, the mounting orientation visible).
Directions are those of the gripper as drawn: gripper on top, the front (+y) towards the
viewer of the front view.

The sheets are one HTML page that prints to A4 (each finger on its own page) and, through
headless Chromium, a PDF.
"""

from __future__ import annotations

import base64
import html
import logging
from dataclasses import dataclass

import numpy as np

from fingerplan.geometry.kinematics import finger_boxes, forward_kinematics
from fingerplan.model import SequenceSet
from fingerplan.model.rotations import ROTATIONS

__all__ = [
    "AssemblyStep",
    "assembly_steps",
    "direction_words",
    "step_picture",
    "assembly_html",
    "BOLT_VECTORS",
]

log = logging.getLogger(__name__)

BOLT_VECTORS = {
    "+x": (1, 0, 0),
    "-x": (-1, 0, 0),
    "+y": (0, 1, 0),
    "-y": (0, -1, 0),
}
"""The side of a module's input interface its locking bolt is on, as a vector in frame A."""

_TURN_LEFT = np.diag([-1, -1, 1])
"""The left jaw is the right one turned 180 degrees about z."""


@dataclass(frozen=True, eq=False, slots=True)
class AssemblyStep:
    """One module mounted on one finger.

    Attributes
    ----------
    number : int
        From 1 (the adapter on the jaw).
    finger : {"right", "left"}
    module : str
    kind : str
        ``base``, ``straight``, ``angled``, ``tip`` or the kit's own label.
    on : str
        What it is mounted on (the jaw, for the adapter).
    direction : (3,) int
        Its build direction in G: from its input interface into the module (frame A's z).
    output : (3,) int
        Where the next module goes on it (its output interface's z in G); for the
        fingertip, the direction its pad faces.
    bolt : (3,) int
        The side of its input interface its locking bolt is on, in G.
    bolt_point : (3,) float
        That point on its envelope, in G at the open jaw, mm.
    output_point : (3,) float
        Its output interface (the pad's centre for the fingertip), G, mm.
    rows : (k, 6) float
        The boxes of the modules mounted so far, in G at the open jaw, base first.
    text : str
        The step in words.
    """

    number: int
    finger: str
    module: str
    kind: str
    on: str
    direction: np.ndarray
    output: np.ndarray
    bolt: np.ndarray
    bolt_point: np.ndarray
    output_point: np.ndarray
    rows: np.ndarray
    text: str


def direction_words(vector, finger: str) -> str:
    """Say an axis direction of the gripper frame as a fitter does, for one finger."""
    v = np.asarray(vector, float)
    axis = int(np.argmax(np.abs(v)))
    sign = 1 if v[axis] > 0 else -1
    if axis == 2:
        return "down, towards the part" if sign > 0 else "up, towards the gripper"
    if axis == 1:
        return "to the front" if sign > 0 else "to the back"
    outward = sign > 0 if finger == "right" else sign < 0
    return "outwards, away from the other finger" if outward else "inwards, to the other finger"


def _side_words(vector, finger: str) -> str:
    words = direction_words(vector, finger)
    return {
        "down, towards the part": "on the underside, facing the part",
        "up, towards the gripper": "on the top, facing the gripper",
        "to the front": "on the front",
        "to the back": "at the back",
        "outwards, away from the other finger": "on the outer side",
        "inwards, to the other finger": "on the inner side, facing the other finger",
    }[words]


def assembly_steps(kit, configuration, finger: str, jaw_x: float, bolt_side: str = "+y"):
    """Return the steps that build one finger of a configuration.

    Parameters
    ----------
    kit : Kit
    configuration : Configuration
    finger : {"right", "left"}
    jaw_x : float
        Where the right jaw is drawn (the left at ``-jaw_x``), mm.
    bolt_side : str
        The side of each module's input interface its locking bolt is on (frame A).

    Returns
    -------
    list of AssemblyStep
    """
    names = configuration.sequence if finger == "right" else configuration.left_sequence
    chains = forward_kinematics(SequenceSet.from_configurations(kit, [names]))
    boxes = finger_boxes(chains, jaw_x)[0]
    modules = [kit.base, *(kit.modules[kit.index(n)] for n in names), kit.tip]
    turn = np.eye(3, dtype=np.int64) if finger == "right" else _TURN_LEFT
    if finger == "left":
        # The left finger: the mirrored modules on the left jaw, turned 180 degrees about z.
        boxes = boxes.copy()
        boxes[:, [0, 1, 2, 3]] = -boxes[:, [1, 0, 3, 2]]
    origins = chains.origins[0] + np.array([jaw_x, 0.0, 0.0])
    if finger == "left":
        origins = origins @ turn.T
    bolt_a = np.array(BOLT_VECTORS[bolt_side])
    steps = []
    for k, module in enumerate(modules):
        frame = turn @ ROTATIONS[int(chains.orientations[0, k])]
        direction = frame[:, 2]
        if k == len(modules) - 1:
            output = frame @ kit.tip.pad_normal
            output_point = origins[k] + frame @ kit.tip.pad_center
        else:
            output = frame @ module.output_rotation[:, 2]
            output_point = origins[k] + frame @ module.output_position
        bolt = frame @ bolt_a
        box = boxes[k]
        # The bolt sits on the face of the input interface, a fifth up the module's length.
        lo, hi = box[::2], box[1::2]
        length = float(module.box[5] - module.box[4])
        point = origins[k] + direction * 0.2 * min(length, 25.0)
        face = np.where(bolt > 0, hi, np.where(bolt < 0, lo, point))
        bolt_point = np.where(bolt != 0, face, point)
        kind = "base" if k == 0 else ("tip" if k == len(modules) - 1 else module.kind)
        on = f"the {finger} jaw" if k == 0 else modules[k - 1].name
        text = _step_text(k + 1, module.name, kind, on, direction, output, bolt, finger, module)
        steps.append(
            AssemblyStep(
                number=k + 1,
                finger=finger,
                module=module.name,
                kind=kind,
                on=on,
                direction=direction.astype(np.int64),
                output=np.asarray(output).astype(np.int64),
                bolt=bolt.astype(np.int64),
                bolt_point=bolt_point,
                output_point=output_point,
                rows=boxes[: k + 1].copy(),
                text=text,
            )
        )
    return steps


def _step_text(number, name, kind, on, direction, output, bolt, finger, module) -> str:
    towards = direction_words(direction, finger)
    where = _side_words(bolt, finger)
    if kind == "base":
        return (
            f"Fasten the adapter {name} to {on}, pointing {towards} (it stays on the jaw "
            "from one configuration to the next)."
        )
    elif kind == "tip":
        head = (
            f"Set the fingertip {name} on {on}, pointing {towards}; its pad faces "
            f"{direction_words(output, finger).split(',')[0]}."
        )
    elif np.array_equal(output, direction):
        length = float(module.box[5] - module.box[4])
        head = f"Set {name} ({kind}, {length:g} mm) on {on}, pointing {towards}."
    else:
        head = (
            f"Set {name} ({kind}) on {on}, pointing {towards}; turn it so that its output, "
            f"where the next module goes, faces {direction_words(output, finger)}."
        )
    return f"{head} Lock its bolt {where}."


def _camera(step: AssemblyStep) -> np.ndarray:
    """Return where to look from: the bolt's side, a little from outside, front and above."""
    outward = np.array([1.0 if step.finger == "right" else -1.0, 0.0, 0.0])
    d = 2.0 * step.bolt + 0.7 * outward + 0.7 * np.array([0, 1.0, 0]) + 0.8 * np.array([0, 0, -1.0])
    if np.linalg.norm(d) < 1e-9:
        d = outward + np.array([0, 1.0, -1.0])
    return d


def step_picture(step: AssemblyStep, jaw_box=None, size=(360, 300)) -> bytes:
    """Render one step: the chain so far, this step's module yellow, its output and bolt."""
    from fingerplan.geometry.scene import assembly_scene, scene_triangles
    from fingerplan.report.render import render_png, view_from

    tip_row = step.number - 1 if step.kind == "tip" else -1
    scene = assembly_scene(
        step.rows,
        new_row=step.number - 1,
        tip_row=tip_row,
        arrow=(step.output_point, step.output),
        bolt=None if step.kind == "base" else (step.bolt_point, step.bolt),
        jaw=jaw_box,
    )
    triangles, colors = scene_triangles(scene)
    camera = _camera(step)
    seen = "from the front" if camera[1] > 0 else "from the back"
    title = f"{step.finger} finger, step {step.number}: {step.module} (seen {seen})"
    return render_png(triangles, colors, view_from(_camera(step)), size=size, title=title)


def _jaw_box(finger: str, jaw_x: float) -> np.ndarray:
    """Return a block standing for the jaw the adapter sits on, just above it in G."""
    box = np.array([jaw_x - 15.0, jaw_x + 15.0, -20.0, 20.0, -12.0, 0.0])
    if finger == "left":
        box[[0, 1]] = -box[[1, 0]]
    return box


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;color:#222;
margin:1.5rem auto;max-width:980px;padding:0 1rem;line-height:1.35}
h1{font-size:1.45rem;margin:.2rem 0}h2{font-size:1.2rem;margin:1.2rem 0 .3rem;
border-bottom:2px solid #ddd}h3{font-size:1.05rem;margin:.6rem 0 .2rem}
.finger{margin:1rem 0 2rem}
.steps{display:grid;grid-template-columns:1fr 1fr;gap:.6rem 1rem}
.step{border:1px solid #ccc;border-radius:6px;padding:.4rem .6rem;break-inside:avoid;
page-break-inside:avoid}
.step img{width:100%;height:auto;display:block}
.step img{max-width:100%;margin:0 auto}
.step p{margin:.3rem 0}.num{font-weight:700;font-size:1.1rem;margin-right:.3rem}
table{border-collapse:collapse;margin:.4rem 0}td,th{border:1px solid #ccc;padding:.15rem .45rem;
text-align:left}th{background:#f3f3f3}
.legend span{display:inline-block;padding:0 .45rem;margin-right:.35rem;border-radius:3px;
color:#fff}
.muted{color:#666}
ol.change li{margin:.1rem 0}
@page{size:A4 portrait;margin:12mm}
@media print{
body{margin:0;max-width:none;padding:0;font-size:10pt}
.finger{break-before:page;page-break-before:always;margin:0}
.finger:first-of-type{break-before:auto;page-break-before:auto}
.steps{gap:3mm 5mm}.step{padding:2mm 3mm}
.step img{width:auto;max-height:62mm}
a{color:inherit;text-decoration:none}
}
"""


def _image(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _change_text(step: dict) -> str:
    op, module = step["operation"], step["module"]
    carried = step.get("carried") or []
    piece = f"{module} (with {'-'.join(carried)} on it, as one piece)" if carried else module
    on = step.get("on", "")
    return {
        "loosen_bolt": f"Loosen the locking bolt of {module} on {on}.",
        "tighten_bolt": f"Tighten the locking bolt of {module} on {on}.",
        "remove_module": f"Take {piece} off {on} and put it down.",
        "mount_module": f"Set {piece} on {on}.",
        "turn_module": f"Lift {piece} off {on}, turn it a quarter turn into "
        f"{step.get('becomes', '')}, set it back.",
        "turn_module_half": f"Lift {piece} off {on}, turn it a half turn into "
        f"{step.get('becomes', '')}, set it back.",
        "change_insert": f"Change the insert of {module}.",
    }.get(op, f"{op} {module}")


def assembly_html(plans, pictures=True, title: str | None = None) -> str:
    """Return the assembly sheets of one or more plans as one printable HTML page.

    Parameters
    ----------
    plans : Plan or list of Plan
    pictures : bool
        Draw a picture per step (needs matplotlib).
    title : str, optional
    """
    from fingerplan.plan import changeover_json

    plans = plans if isinstance(plans, (list, tuple)) else [plans]
    title = title or "fingerplan assembly sheets"
    out = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        "<p class='legend'>Pictures: <span style='background:#f5c81e;color:#222'>this step's "
        "module</span><span style='background:#afafb4;color:#222'>mounted before</span>"
        "<span style='background:#d22828'>fingertip</span><span style='background:#1e963c'>"
        "arrow: where the next module goes (the pad, on the fingertip)</span>"
        "<span style='background:#191919'>locking bolt</span>"
        "<span style='background:#3c6ec8'>jaw</span>. The gripper is on top; the front is "
        "the side towards the viewer of the front view.</p>",
    ]
    for plan in plans:
        bolt_side = plan.kit.setup.bolt_side if plan.kit.setup is not None else "+y"
        jaw = plan.gripper.jaw_open_x
        for config in plan.configurations:
            label = config.configuration.label
            for finger in ("right", "left"):
                steps = assembly_steps(plan.kit, config.configuration, finger, jaw, bolt_side)
                modules = (
                    config.configuration.right_modules
                    if finger == "right"
                    else config.configuration.left_modules
                )
                out.append("<section class='finger'>")
                out.append(
                    f"<h2>{html.escape(plan.gripper.name)} {html.escape(config.id)}, {finger} "
                    f"finger: <code>{html.escape('-'.join(modules))}</code></h2>"
                )
                parts = ", ".join(config.parts)
                build = ""
                if config.setup is not None:
                    build = f" Building both fingers takes {config.setup.build.seconds:.0f} s."
                out.append(
                    f"<p class='muted'>Configuration {html.escape(label)} grips "
                    f"{html.escape(parts)}.{build} Mount the modules in this order, from the "
                    "jaw outwards.</p>"
                )
                out.append("<div class='steps'>")
                for step in steps:
                    out.append("<div class='step'>")
                    if pictures:
                        png = step_picture(step, _jaw_box(finger, jaw))
                        out.append(_image(png, f"{config.id} {finger} step {step.number}"))
                    out.append(
                        f"<p><span class='num'>{step.number}.</span>{html.escape(step.text)}</p>"
                    )
                    out.append("</div>")
                out.append("</div></section>")
            if config.setup is not None and config.setup.changeover is not None:
                change = changeover_json(config.setup.changeover)
                out.append("<section class='finger'>")
                out.append(
                    f"<h2>{html.escape(plan.gripper.name)} changeover {config.setup.previous} "
                    f"&rarr; {config.id} ({change['time']:.0f} s)</h2>"
                )
                for finger in ("right", "left"):
                    items = [s for s in change["steps"] if s["finger"] == finger]
                    out.append(f"<h3>{finger} finger</h3><ol class='change'>")
                    out.extend(f"<li>{html.escape(_change_text(s))}</li>" for s in items)
                    out.append("</ol>")
                out.append("</section>")
    out.append("</body></html>")
    return "\n".join(out)
