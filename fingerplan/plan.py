"""Family plans: the record a planning run returns, and ``plan.json``, which anyone can re-check.

``plan.json`` carries, per part, its status and reason, its configuration, the grasp (points,
normals, width, contacts, epsilon bracket) in the file's own coordinates, the transform
``part_to_gripper`` from the file (mm) to the gripper frame G at the grasp, the jaw position,
the table plane, the pads and every module box of both fingers in G; per configuration its
module sequence and the parts it serves; and the optimiser's status, bound and timings.
"""

from __future__ import annotations

import copy
import html
import json
from dataclasses import dataclass, field

import numpy as np

from fingerplan import __version__
from fingerplan.geometry.kinematics import Chains, finger_boxes
from fingerplan.model import Configuration, Gripper, Kit, Settings
from fingerplan.model.utility import CRITERIA
from fingerplan.quality import holding_model

__all__ = ["SCHEMA", "PartOutcome", "PlannedConfiguration", "Plan", "plan_json"]

SCHEMA = 1

FRAMES = {
    "gripper": (
        "G: origin at the centre of the jaw guide's top face; x along the jaws (right jaw at "
        "+x), z from the housing towards the fingertips, y = z x x; the housing is at z <= 0"
    ),
    "file": "the part file's own coordinates, scaled to mm",
    "rest": "the part resting on its support face: table at z = 0, +z up",
}


def rounded(value, digits=6):
    """Return numbers (any shape) rounded for plan.json, as lists without negative zeros."""
    array = np.round(np.asarray(value, dtype=float), digits) + 0.0  # no negative zeros
    return array.tolist()


@dataclass(frozen=True, eq=False, slots=True)
class PartOutcome:
    """What the plan does with one part.

    Attributes
    ----------
    name, source : str
    status : str
        ``"gripped"``, ``"ungrippable"`` (loaded, but no configuration grips it) or
        ``"failed"`` (the input could not be used).
    reason : str
        Why it is not gripped, in words.
    reasons : dict
        Refusals counted by rule (grasp search and configuration checks).
    configuration : str or None
        Id of the configuration that grips it.
    data : dict
        The JSON fields of a gripped part (grasp, transforms, pads, boxes, utility).
    """

    name: str
    source: str
    status: str
    reason: str = ""
    reasons: dict = field(default_factory=dict)
    configuration: str | None = None
    warnings: tuple = ()
    data: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Return the part's entry of ``plan.json``."""
        out = {
            "name": self.name,
            "file": self.source,
            "status": self.status,
            "reason": self.reason,
            "reasons": dict(self.reasons),
            "configuration": self.configuration,
            "warnings": list(self.warnings),
        }
        out.update(copy.deepcopy(self.data))
        return out


def plan_json(data: dict) -> str:
    """Return the ``plan.json`` text of a plan's dict (sorted keys, stable across runs)."""
    return json.dumps(data, indent=1, sort_keys=True) + "\n"


@dataclass(frozen=True, eq=False, slots=True)
class PlannedConfiguration:
    """One configuration of the plan and the parts it serves."""

    id: str
    configuration: Configuration
    chain: int
    parts: tuple
    changes_from_previous: int | None

    def to_dict(self, chains: Chains) -> dict:
        """Return the configuration's entry of ``plan.json``."""
        pad = chains.pad_center[self.chain]
        return {
            "id": self.id,
            "right": list(self.configuration.right_modules),
            "left": list(self.configuration.left_modules),
            "modules": len(self.configuration.right_modules),
            "pad_offset": rounded(pad),
            "parts": list(self.parts),
            "changes_from_previous": self.changes_from_previous,
        }


@dataclass(frozen=True, eq=False, slots=True)
class Plan:
    """A family plan: configurations, what each part uses, and how it was found.

    Attributes
    ----------
    kit, gripper, settings
    chains : Chains
        The configurations valid for the gripper (the plan's configurations index them).
    configurations : tuple of PlannedConfiguration
        In setup order.
    parts : tuple of PartOutcome
        In input order.
    status : str
        The optimiser's status (see :class:`~fingerplan.solvers.cover.CoverResult`).
    objective : dict
        gripped, configurations, utility, module changes, bound, gap.
    solver : dict
        Stages, oracle calls and cuts.
    pareto : list of dict
    timings : dict
        Seconds per step.
    interrupted : bool
        True when the run was stopped early and this is the best plan found so far.
    scenes : dict
        Data to draw each configuration (see :meth:`scene`).
    """

    kit: Kit
    gripper: Gripper
    settings: Settings
    chains: Chains
    configurations: tuple
    parts: tuple
    status: str
    objective: dict
    solver: dict
    pareto: list
    timings: dict
    interrupted: bool = False
    scenes: dict = field(default_factory=dict)

    @property
    def gripped(self) -> int:
        """Number of parts gripped."""
        return sum(p.status == "gripped" for p in self.parts)

    def configuration(self, config_id: str) -> PlannedConfiguration:
        """Return a configuration by id (``"K1"``...)."""
        for c in self.configurations:
            if c.id == config_id:
                return c
        known = ", ".join(c.id for c in self.configurations) or "none"
        raise KeyError(f"no configuration {config_id!r}; the plan has {known}")

    def to_dict(self, timings: bool = True) -> dict:
        """Return the plan as the JSON-ready dict of ``plan.json``.

        Parameters
        ----------
        timings : bool
            Include wall times (leave out to compare plans byte for byte).
        """
        kit, g = self.kit, self.gripper
        out = {
            "fingerplan": __version__,
            "schema": SCHEMA,
            "units": {"length": "mm", "force": "N", "mass": "kg", "time": "s"},
            "frames": FRAMES,
            "kit": {
                "name": kit.name,
                "file": kit.path,
                "counts": {n: int(c) for n, c in zip(kit.names, kit.counts, strict=True)},
                "mirrors": {m.name: m.mirror for m in kit.modules},
            },
            "gripper": {
                "name": g.name,
                "file": g.path,
                "stroke": g.stroke,
                "jaw_closed_x": g.jaw_closed_x,
                "force_min": g.force_min,
                "force_max": g.force_max,
                "max_finger_length": g.max_finger_length,
                "projection": {"a": g.projection_a, "b": g.projection_b},
                "housing": rounded(g.housing),
                "assumed": list(g.assumed),
            },
            "settings": self.settings.to_dict(),
            "holding_model": holding_model(self.settings, g),
            "status": self.status,
            "interrupted": self.interrupted,
            "objective": self.objective,
            "solver": self.solver if timings else _without_seconds(self.solver),
            "pareto": self.pareto,
            "configurations": [c.to_dict(self.chains) for c in self.configurations],
            "parts": [p.to_dict() for p in self.parts],
        }
        if timings:
            out["timings"] = {k: round(float(v), 4) for k, v in self.timings.items()}
        return out

    def to_json(self, timings: bool = True) -> str:
        """Return ``plan.json`` as text (sorted keys, stable across runs)."""
        return plan_json(self.to_dict(timings))

    def summary(self) -> dict:
        """Return the counts of a one-line summary."""
        return {
            "parts": len(self.parts),
            "gripped": self.gripped,
            "configurations": len(self.configurations),
            "utility": self.objective.get("utility"),
            "status": self.status,
        }

    def scene(self, config_id: str | None = None, part: str | None = None):
        """Return a trimesh Scene of a configuration gripping one of its parts.

        Parameters
        ----------
        config_id : str, optional
            Default: the first configuration.
        part : str, optional
            Name of a part it serves; default: the largest.
        """
        from fingerplan.geometry.scene import configuration_scene

        if not self.configurations:
            raise KeyError("the plan has no configuration")
        config = self.configuration(config_id or self.configurations[0].id)
        names = list(config.parts)
        if part is not None and part not in names:
            raise KeyError(f"{config.id} does not grip {part!r}; it grips {', '.join(names)}")
        if part is None and names:
            # The largest part it grips shows the configuration best.
            def size(n):
                view = self.scenes.get(n)
                return 0.0 if view is None else float(np.ptp(view["vertices"], axis=0).max())

            part = max(names, key=size)
        view = self.scenes.get(part)
        one = self.chains.subset([config.chain])
        jaw = view["jaw_x"] if view else self.gripper.jaw_open_x
        right = finger_boxes(one, jaw)[0]
        left = finger_boxes(one, jaw, "left")[0]
        labels = [*config.configuration.right_modules, *[""] * len(right)]
        return configuration_scene(
            right,
            left,
            int(one.tip_slot[0]),
            self.gripper.housing,
            None if view is None else view["vertices"],
            None if view is None else view["faces"],
            None if view is None else view["table_z"],
            labels=labels,
        )

    def _repr_html_(self) -> str:
        rows = []
        for c in self.configurations:
            rows.append(
                f"<tr><td>{html.escape(c.id)}</td><td><code>"
                f"{html.escape(c.configuration.label)}</code></td>"
                f"<td>{html.escape(', '.join(c.parts))}</td></tr>"
            )
        missed = [p for p in self.parts if p.status != "gripped"]
        for p in missed:
            rows.append(
                f"<tr><td>&ndash;</td><td><i>{html.escape(p.status)}</i></td>"
                f"<td>{html.escape(p.name)}: {html.escape(p.reason)}</td></tr>"
            )
        s = self.summary()
        head = (
            f"<p><b>fingerplan plan</b>: {s['gripped']}/{s['parts']} parts gripped with "
            f"{s['configurations']} configuration(s) on {html.escape(self.gripper.name)} "
            f"(kit {html.escape(self.kit.name)}), total utility {s['utility']}, "
            f"{html.escape(s['status'])}</p>"
        )
        return (
            head
            + "<table><thead><tr><th>id</th><th>right finger</th><th>parts</th></tr></thead>"
            + "<tbody>"
            + "".join(rows)
            + "</tbody></table>"
        )

    def __repr__(self) -> str:
        s = self.summary()
        return (
            f"Plan({s['gripped']}/{s['parts']} parts gripped, {s['configurations']} "
            f"configurations, utility {s['utility']}, {s['status']})"
        )


def _without_seconds(solver: dict) -> dict:
    out = dict(solver)
    out["stages"] = [
        {k: v for k, v in stage.items() if k != "seconds"} for stage in solver.get("stages", [])
    ]
    out.pop("seconds", None)
    return out


def utility_dict(scores, weights) -> dict:
    """Return the scores of one part in one configuration and their weighted total."""
    scores = [int(v) for v in scores]
    return {
        "scores": dict(zip(CRITERIA, scores, strict=True)),
        "total": round(float(weights.total(np.array(scores))), 6),
    }
