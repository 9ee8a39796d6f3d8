"""Running one simulated case of a grasp: the phases, the measurements and the verdict.

Phases (all times from :class:`~.settings.PhysicsSettings`):

1. ``settle``: the part rests on the table below the open fingers;
2. ``descent``: the table (and the part on it) rises to the grasp along the gripper's z
   axis, a minimum-jerk motion with a peak acceleration below g (relative motion: the
   gripper descending onto the part), the jaws held at the pre-grasp opening;
3. ``closing``: the jaws close under half the gripping force each until they stop; the
   part's pose relative to the fingertips then is the reference of every slip;
4. ``lift``: the table drops away by ``lift`` mm;
5. ``+x``, ``-x``, ``+y``, ``-y``, ``+z``, ``-z``: the gripper accelerates by ``extra_g``
   along each axis in turn (rise, dwell, fall). In the gripper's frame an acceleration
   ``a`` is exactly a change of gravity to ``g - a`` on every body, which is how it is
   applied: the gripper stays put and the load on the part, the jaws and the coupling is
   what the acceleration gives. With ``loads="claim"`` the phases instead replace gravity
   by ``safety`` times it along each of the six directions (the load cases the plan's
   ``required_force`` is computed for);
6. ``hold``: gravity alone.

Measured every 4 ms: the part's translation (centre of mass, mm) and rotation (degrees)
relative to the fingertips since closing, per phase; every contact of the part with
anything but the pads' faces (a pad's edge or end face counts as another contact, labelled
``(edge)``, and so does a pad contact whose normal pulls the part into the pad, labelled
``(reversed)``; the table only from the end of the lift on), and every contact of the
fingers with the table, each with its phases and largest normal force; whether both pads
still touch the part at the end. A NaN state, a MuJoCo warning or a part faster than
``max_part_speed`` ends the case as ``unstable``.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from .cell import Cell
from .model import (
    M_PER_MM,
    ROLE_LEFT,
    ROLE_PAD,
    ROLE_PART,
    ROLE_RIGHT,
    ROLE_TABLE,
    Case,
    CellModel,
    build_model,
)
from .records import CaseResult, Trace
from .settings import G_MM, PhysicsSettings, Thresholds

__all__ = ["PHASES", "run_case"]

SAMPLE_SECONDS = 0.004
"""Measurements are taken this often."""

STOP_SPEED = 1e-3
"""The jaws have stopped closing below this speed (m/s) ..."""

STOP_SECONDS = 0.01
"""... held this long."""

_AXES = {"+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "+z": (2, 1.0),
         "-z": (2, -1.0)}  # fmt: skip
_FINGER = (ROLE_PAD, ROLE_RIGHT, ROLE_LEFT)
_FACE_COS = math.cos(math.radians(45.0))  # a pad contact within 45 deg of the pad normal
PHASES = ("settle", "descent", "closing", "lift", *_AXES, "hold")

_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


def _min_jerk(tau: float) -> tuple[float, float]:
    """Position and d/dtau of the minimum-jerk profile from 0 to 1, tau in [0, 1]."""
    tau = min(max(tau, 0.0), 1.0)
    return (
        tau**3 * (10 - 15 * tau + 6 * tau**2),
        30 * tau**2 * (1 - tau) ** 2,
    )


def _min_jerk_time(distance_m: float, acceleration_m: float) -> float:
    # The minimum-jerk profile's peak acceleration is 10 / sqrt(3) * distance / T^2.
    return max(0.02, math.sqrt(10 / math.sqrt(3) * distance_m / acceleration_m))


def _envelope(t: float, ramp: float, dwell: float) -> float:
    """0 -> 1 -> 0 with raised-cosine ramps."""
    if t <= 0 or t >= 2 * ramp + dwell:
        return 0.0
    if t < ramp:
        return 0.5 * (1 - math.cos(math.pi * t / ramp))
    if t <= ramp + dwell:
        return 1.0
    return 0.5 * (1 - math.cos(math.pi * (2 * ramp + dwell - t) / ramp))


class _Unstable(Exception):
    pass


def _rotation_angle_deg(r: np.ndarray) -> float:
    c = (np.trace(r) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


class _Run:
    """The mutable state of one case's simulation (a helper of :func:`run_case`)."""

    def __init__(self, cm: CellModel, cell: Cell, settings: PhysicsSettings, observer):
        self.cm, self.cell, self.settings, self.observer = cm, cell, settings, observer
        self.m = cm.model
        self.d = mujoco.MjData(self.m)
        self.g = G_MM * M_PER_MM
        self.half_force = cm.case.force / 2.0
        self.every = max(1, round(SAMPLE_SECONDS / settings.timestep))
        self.max_speed = settings.max_part_speed * M_PER_MM
        self.grip_rot = cm.gripper_pose[:3, :3]
        self.grip_pos = cm.gripper_pose[:3, 3]
        self.ref = None  # (com in gripper frame, rotation in gripper frame)
        self.times: list[float] = []
        self.slips: list[float] = []
        self.turns: list[float] = []
        self.phase_of: list[int] = []
        self.phase = 0
        self.steps = 0
        self.others: dict[str, dict] = {}
        self.rest: dict[str, tuple[float, float]] = {}
        self.points = np.asarray(cell.contact_points, dtype=float).reshape(-1, 3) * M_PER_MM
        self.fingers: dict[str, dict] = {}
        self.is_finger = np.isin(cm.roles, _FINGER)
        self.pads_touch = (False, False)
        self.table_q = cm.descent
        self.table_v = 0.0
        self.jaws_held = True
        self.axis = cm.gripper_pose[:3, 2]
        self.force = np.zeros(6)
        d = self.d
        # Start: jaws at the pre-grasp opening, the table and the part lowered by `descent`.
        d.qpos[cm.jaw_qpos] = cm.pre_opening
        d.qpos[cm.table_qpos] = cm.descent
        d.qpos[cm.part_qpos : cm.part_qpos + 3] += self.axis * cm.descent
        mujoco.mj_forward(self.m, d)

    # -- one step ---------------------------------------------------------------------------

    def step(self, gravity):
        m, d, cm = self.m, self.d, self.cm
        m.opt.gravity[:] = gravity
        d.qpos[cm.table_qpos] = self.table_q
        d.qvel[cm.table_qvel] = self.table_v
        if self.jaws_held:
            d.qpos[cm.jaw_qpos] = cm.pre_opening
            d.qvel[cm.jaw_qvel] = 0.0
            d.ctrl[:] = 0.0
        else:
            d.ctrl[:] = -self.half_force
        mujoco.mj_step(m, d)
        self.steps += 1
        v = d.qvel[cm.part_qvel : cm.part_qvel + 3]
        speed = math.sqrt(float(v @ v))
        if not math.isfinite(speed) or (
            self.steps % self.every == 0
            and not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())
        ):
            raise _Unstable(f"the state became NaN at t = {d.time:.3f} s ({PHASES[self.phase]})")
        if speed > self.max_speed:
            raise _Unstable(
                f"the part reached {speed:.3g} m/s at t = {d.time:.3f} s "
                f"({PHASES[self.phase]}): energy blow-up"
            )
        if self.steps % self.every == 0:
            warned = self.warnings()
            if warned:
                raise _Unstable(f"{warned} at t = {d.time:.3f} s")
            self.sample()

    def warnings(self) -> str:
        for w in _WARNINGS:
            if self.d.warning[int(w)].number > 0:
                return f"MuJoCo warned {mujoco.mjtWarning(w).name} ({PHASES[self.phase]})"
        return ""

    # -- measurements -----------------------------------------------------------------------

    def part_in_gripper(self):
        d, cm = self.d, self.cm
        com = self.grip_rot.T @ (d.xipos[cm.part_body] - self.grip_pos)
        rot = self.grip_rot.T @ d.xmat[cm.part_body].reshape(3, 3)
        return com, rot

    def note(self, store: dict, label: str, contact: int):
        """Record a contact under ``label``: the phase and the largest normal force."""
        mujoco.mj_contactForce(self.m, self.d, contact, self.force)
        entry = store.setdefault(label, {"with": label, "phases": [], "max_force": 0.0})
        name = PHASES[self.phase]
        if name not in entry["phases"]:
            entry["phases"].append(name)
        entry["max_force"] = max(entry["max_force"], abs(float(self.force[0])))

    def note_rest(self):
        """Record how fast the part still moves relative to the gripper.

        The fastest of its centre of mass and the grasp's contact points (where it would
        slide along the pads), mm/s, and its angular speed, deg/s. The gripper is at rest
        in the world, so the world velocities are the relative ones.
        """
        d, cm = self.d, self.cm
        # The free joint's velocity: linear (world, of the body frame's origin) and angular
        # (body frame); a point p of the part moves at v + w x (p - origin).
        qvel = d.qvel[cm.part_qvel : cm.part_qvel + 6]
        rot = d.xmat[cm.part_body].reshape(3, 3)
        origin = d.xpos[cm.part_body]
        omega = rot @ qvel[3:]
        points = np.vstack([d.xipos[cm.part_body], origin + self.points @ rot.T])
        velocity = qvel[:3] + np.cross(omega, points - origin)
        self.rest[PHASES[self.phase]] = (
            float(np.linalg.norm(velocity, axis=1).max()) / M_PER_MM,
            math.degrees(float(np.linalg.norm(omega))),
        )

    def set_reference(self):
        self.ref = self.part_in_gripper()

    def slip(self) -> tuple[float, float]:
        if self.ref is None:
            return 0.0, 0.0
        com, rot = self.part_in_gripper()
        moved = float(np.linalg.norm(com - self.ref[0])) / M_PER_MM
        return moved, _rotation_angle_deg(self.ref[1].T @ rot)

    def sample(self):
        d, cm = self.d, self.cm
        moved, turned = self.slip()
        self.times.append(d.time)
        self.slips.append(moved)
        self.turns.append(turned)
        self.phase_of.append(self.phase)
        after_lift = self.phase > PHASES.index("lift")
        touching = [False, False]
        if d.ncon:
            contacts = d.contact
            geoms = np.asarray(contacts.geom)
            roles = self.cm.roles[geoms]
            part = roles == ROLE_PART
            involved = part.any(axis=1)
            other = np.where(part[:, 0], geoms[:, 1], geoms[:, 0])
            other_role = self.cm.roles[other]
            # Only a contact across a pad's face, pushing the part away from the pad, is the
            # pad gripping; one on its edge or end face is the fingertip running into the
            # part, and one pulling the part into the pad is no contact a real pad has.
            # MuJoCo's normal points from geom1 to geom2: turned to point into the part, it
            # is along -x at the right pad, +x at the left.
            normal = np.asarray(contacts.frame)[:, :3] * np.where(part[:, 1], 1.0, -1.0)[:, None]
            inward = np.where(np.isin(other, cm.pad_geoms[0]), -1.0, 1.0)
            facing = inward * (normal @ self.grip_rot[:, 0])
            across = facing >= _FACE_COS
            on_pad = involved & (other_role == ROLE_PAD) & across
            for side in (0, 1):
                touching[side] = bool(np.any(on_pad & np.isin(other, cm.pad_geoms[side])))
            quiet = on_pad | (involved & (other_role == ROLE_TABLE) & (not after_lift))
            fingers = (
                ~involved & np.isin(roles, _FINGER).any(axis=1) & (roles == ROLE_TABLE).any(axis=1)
            )
            for i in np.flatnonzero((involved & ~quiet) | fingers):
                if involved[i]:
                    label = cm.geom_label(int(other[i]))
                    if other_role[i] == ROLE_PAD:
                        label += " (reversed)" if facing[i] <= -_FACE_COS else " (edge)"
                    self.note(self.others, label, int(i))
                else:
                    g1, g2 = (int(g) for g in geoms[i])
                    finger = g1 if self.cm.roles[g1] in _FINGER else g2
                    self.note(self.fingers, cm.geom_label(finger) + " on the table", int(i))
        self.pads_touch = tuple(touching)
        if self.observer is not None:
            self.observer(d.time, PHASES[self.phase], self.m, d)


def _result(run: _Run, case: Case, verdict: str, reason: str, start: float, trace: bool):
    slips = np.asarray(run.slips)
    turns = np.asarray(run.turns)
    phase = np.asarray(run.phase_of, dtype=int)
    after = phase > PHASES.index("closing")
    phases = {}
    for k in np.unique(phase[after]) if after.any() else []:
        sel = phase == k
        phases[PHASES[k]] = (float(slips[sel].max()), float(turns[sel].max()))
    measured = after.any()
    out = CaseResult(
        name=case.name,
        case=case.to_dict(),
        verdict=verdict,
        reason=reason,
        slip_mm=float(slips[after].max()) if measured else float("nan"),
        slip_deg=float(turns[after].max()) if measured else float("nan"),
        final_slip_mm=float(slips[-1]) if measured else float("nan"),
        final_slip_deg=float(turns[-1]) if measured else float("nan"),
        phases=phases,
        pads_touch=bool(all(run.pads_touch)),
        other_contacts=tuple(
            {**c, "max_force": round(c["max_force"], 6)} for c in run.others.values()
        ),
        finger_contacts=tuple(
            {**c, "max_force": round(c["max_force"], 6)} for c in run.fingers.values()
        ),
        rest=dict(run.rest),
        steps=run.steps,
        simulated_seconds=float(run.d.time),
        seconds=time.perf_counter() - start,
        trace=Trace(
            np.asarray(run.times), np.asarray(run.slips), np.asarray(run.turns), phase, PHASES
        )
        if trace
        else None,  # fmt: skip
    )
    return out


def judge(
    slip_mm: float,
    slip_deg: float,
    pads_touch: bool,
    thresholds: Thresholds,
    rest_mm_s: float = float("nan"),
):
    """Return the verdict and its reason for measured slip, speed and pad contact."""
    verdict = thresholds.verdict(slip_mm, slip_deg, pads_touch, rest_mm_s)
    t = thresholds
    moving = (
        "" if t.rest_mm_s is None else f", still moving {rest_mm_s:.3g} mm/s (at rest: <= "
        f"{t.rest_mm_s:g})"
    )
    if verdict == "holds":
        reason = (
            f"slip {slip_mm:.3g} mm <= {t.slip_mm:g} mm and {slip_deg:.3g} deg <= "
            f"{t.slip_deg:g} deg{moving}, both pads touching"
        )
    elif verdict == "slips":
        reason = (
            f"slip {slip_mm:.3g} mm, {slip_deg:.3g} deg{moving}: beyond {t.slip_mm:g} mm / "
            f"{t.slip_deg:g} deg or not at rest, within {t.drop_mm:g} mm, both pads touching"
        )
    elif not pads_touch:
        reason = f"a pad lost the part (slip {slip_mm:.3g} mm)"
    else:
        reason = f"slip {slip_mm:.3g} mm beyond {t.drop_mm:g} mm"
    return verdict, reason


def run_case(
    cell: Cell,
    hulls,
    case: Case,
    settings: PhysicsSettings | None = None,
    thresholds: Thresholds | None = None,
    *,
    trace: bool = False,
    observer=None,
) -> CaseResult:
    """Simulate one case of a grasp through every phase and judge it.

    Parameters
    ----------
    cell : Cell
    hulls : sequence of (k, 3) float
        The part's convex pieces, file frame, mm.
    case : Case
    settings : PhysicsSettings, optional
    thresholds : Thresholds, optional
    trace : bool
        Keep the slip over time (:class:`~.records.Trace`).
    observer : callable, optional
        ``observer(time, phase, model, data)`` at every measurement (for rendering).

    Returns
    -------
    CaseResult
        ``unstable`` when the state went NaN or blew up, ``failed`` when the model cannot
        be built; else the measured verdict.
    """
    settings = settings or PhysicsSettings()
    thresholds = thresholds or Thresholds()
    start = time.perf_counter()
    try:
        cm = build_model(cell, hulls, case, settings)
    except ValueError as error:
        return CaseResult(case.name, case.to_dict(), "failed", str(error),
                          seconds=time.perf_counter() - start)  # fmt: skip
    run = _Run(cm, cell, settings, observer)
    try:
        _phases(run, case, cell, settings)
    except _Unstable as why:
        return _result(run, case, "unstable", str(why), start, trace)
    warned = run.warnings()
    if warned:
        return _result(run, case, "unstable", warned, start, trace)
    slips = np.asarray(run.slips)[np.asarray(run.phase_of) > PHASES.index("closing")]
    turns = np.asarray(run.turns)[np.asarray(run.phase_of) > PHASES.index("closing")]
    slip_mm = float(slips.max()) if len(slips) else float("nan")
    slip_deg = float(turns.max()) if len(turns) else float("nan")
    rest = max((v[0] for v in run.rest.values()), default=float("nan"))
    verdict, reason = judge(slip_mm, slip_deg, all(run.pads_touch), thresholds, rest)
    return _result(run, case, verdict, reason, start, trace)


def _phases(run: _Run, case: Case, cell: Cell, settings: PhysicsSettings) -> None:
    dt = settings.timestep
    g = run.g
    down = np.array([0.0, 0.0, g])

    def hold_for(seconds, gravity=down):
        for _ in range(max(1, round(seconds / dt))):
            run.step(gravity)

    # 1. settle on the table.
    run.phase = PHASES.index("settle")
    hold_for(settings.settle)
    # 2. descent: the table with the part rises to the grasp.
    run.phase = PHASES.index("descent")
    distance = run.cm.descent
    if distance > 0:
        duration = _min_jerk_time(distance, settings.descent_acceleration * M_PER_MM)
        n = max(1, round(duration / dt))
        for k in range(1, n + 1):
            s, ds = _min_jerk(k / n)
            run.table_q = distance * (1 - s)
            run.table_v = -distance * ds / duration
            run.step(down)
    run.table_q, run.table_v = 0.0, 0.0
    # 3. closing under the gripping force, until the jaws stop.
    run.phase = PHASES.index("closing")
    run.jaws_held = False
    travel = max(0.0, run.cm.pre_opening)
    least = travel / (settings.closing_speed * M_PER_MM)
    still, t = 0.0, 0.0
    while t < settings.max_close_time:
        run.step(down)
        t += dt
        speed = abs(float(run.d.qvel[run.cm.jaw_qvel[0]]))
        still = still + dt if speed < STOP_SPEED else 0.0
        if t >= least and still >= STOP_SECONDS:
            break
    run.sample()
    run.set_reference()
    # 4. lift: the table drops away.
    run.phase = PHASES.index("lift")
    lift = settings.lift * M_PER_MM
    duration = _min_jerk_time(lift, settings.descent_acceleration * M_PER_MM)
    n = max(1, round(duration / dt))
    for k in range(1, n + 1):
        s, ds = _min_jerk(k / n)
        run.table_q = lift * s
        run.table_v = lift * ds / duration
        run.step(down)
    run.table_v = 0.0
    hold_for(settings.ramp)
    # 5. accelerations (or the plan's load cases), one direction at a time.
    span = 2 * settings.ramp + settings.dwell
    for name, (axis, sign) in _AXES.items() if case.loads != "gravity" else ():
        run.phase = PHASES.index(name)
        direction = np.zeros(3)
        direction[axis] = sign
        n = max(1, round(span / dt))
        rest_at = round((settings.ramp + settings.dwell) / dt)
        for k in range(1, n + 1):
            if k == rest_at:
                run.note_rest()
            e = _envelope(k * dt, settings.ramp, settings.dwell)
            if case.loads == "shake":
                gravity = down - settings.extra_g * g * e * direction
            else:
                gravity = (1 - e) * down + e * cell.safety * g * direction
            run.step(gravity)
    # 6. hold under gravity.
    run.phase = PHASES.index("hold")
    hold_for(settings.hold)
    run.sample()
    run.note_rest()
