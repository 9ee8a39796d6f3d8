"""Holding cases with known answers: torque about the jaw axis.

The jaw axis is x, the pads are the planes ``x = +-w/2``, their contacts lie in the pad
plane ``(y, z)``. ``W = safety m g`` is the load of one load case, ``mu`` the friction and
``F`` the gripping force (sum of the two jaw forces). Assumptions shared by every case:

* rigid part, rigid pads held parallel by their jaws; the contacts give way along their
  normals, all alike (equal stiffness per contact point), so a rigid motion of the part
  changes the normal forces affinely over each pad, with opposite gradients on the two
  pads (:func:`~fingerplan.solvers.contacts.pad_distribution`). The two contacts of the
  two pads at the same place of the pad plane therefore always carry ``2 sigma`` together:
  for a moment about the jaw axis the normal force per place is fixed, ``F / places``;
* Coulomb friction per contact and, where the contact has torsion, one elliptic budget
  ``(f_t / mu)^2 + (tau / mu_t)^2 <= f_n^2``; loads at the centre of mass, quasi-static.

**Line on two generators, centre of mass off the line's middle** (a cylinder, a shaft
gripped away from its heavy end, a flange). Ends at ``z = -L/2, L/2``, centre of mass at
``z = e``; gravity along y. Each end carries ``F / 2`` (both pads), the friction ``T`` at
the top and ``B`` at the bottom must give the force and no moment about the centre of
mass: ``T + B = W``, ``(L/2 - e) T = (L/2 + e) (-B)`` hence ``T = W (1/2 + e/L)``, ``B = W
(1/2 - e/L)``, and with ``|T|, |B| <= mu F / 2``::

    F_rigid = (W / mu) (1 + 2 |e| / L).

A free normal force per contact puts ``|T| / mu`` on one end and ``|B| / mu`` on the
other: ``F_free = (W / mu) max(1, 2 |e| / L)``, so the free model is low by a factor
``1 + 2|e|/L`` (up to 2) while the centre of mass lies over the line, ``1 + L / (2|e|)``
beyond it. With torsion ``mu_t`` at the ends the threshold is the least ``F`` for which
``(W, 0)`` (force, moment) lies in the sum of the two ends' ellipses: by support
functions, ``F = max_u 2 W u_1 / sum_j ||A_j^T u||`` with ``A_j = [[mu, 0], [-(z_j - e)
mu, mu_t]]``, a one-dimensional maximisation.

A uniform pressure along the whole line (no lumping at its ends; the friction field a
rotation about a pivot on the line) gives instead::

    F_uniform = (W / mu) (sqrt(1 + (2 e / L)^2) + 2 |e| / L)

(pure moment about the middle ``mu F L / 4``, half the ends' ``mu F L / 2``). The check
works with the line's ends -- the contacts a rigid pad and MuJoCo's box-on-mesh collision
see -- and approaches ``F_uniform`` when the line is sampled densely.

**Two point contacts** (a sphere) with the centre of mass a height ``h`` below the
contact line, gravity along y: the moment ``W h`` about the jaw axis is resisted by
torsion alone, each contact carrying ``F / 2``, ``W / 2`` and ``W h / 2``::

    F_elliptic = W sqrt(1 / mu^2 + h^2 / mu_t^2),   F_separate = W max(1 / mu, h / mu_t),

with ``mu_t = (3 pi / 16) mu a`` for a Hertzian pressure disc of radius ``a``. The
soft-contact radius ``a`` is an assumption; a Hertzian patch of the pad's material has
``a = (3 f_n R / (4 E*))^(1/3)``, which grows with the force, so ``F`` is a fixed point.

**Flat grasp far from the centre of mass**: a square patch, corners ``(+-b, +-b)`` on both
pads, the centre of mass at ``(d, 0)`` beside it, gravity along z: the moment ``W d``
about the jaw axis. The four places each carry ``F / 4``; by support functions
``F = max_u 4 W u_z / (mu sum_j ||B_j^T u||)`` over unit ``u`` in (force y, force z,
moment) space, ``B_j`` mapping a unit friction force at corner ``j`` to its wrench about
the centre of mass.
"""

import math

import numpy as np
import pytest
import trimesh
from scipy.optimize import brentq, minimize, minimize_scalar

from fingerplan.geometry.grasps import HERTZ_TORSION_FACTOR, LINE_SAMPLES, find_grasps
from fingerplan.geometry.mesh import load_part
from fingerplan.geometry.pose import pose_from_matrix
from fingerplan.model import InputError, Settings, load_gripper
from fingerplan.quality import grasp_quality
from fingerplan.solvers.holding import HoldingCheck, check_forces, load_wrenches

G = 9.81
MU = 0.3
MASS = 0.5
SAFETY = 2.0
W = SAFETY * MASS * G


def _line(length, half_width=10.0, samples=None):
    """Contacts of two parallel line contacts along z: the ends, or ``samples`` midpoints."""
    if samples is None:
        z = np.array([-length / 2, length / 2])
    else:
        z = ((np.arange(samples) + 0.5) / samples - 0.5) * length
    points = np.array([[x, 0.0, s] for x in (half_width, -half_width) for s in z])
    normals = np.array([[-np.sign(x), 0.0, 0.0] for x, _, _ in points])
    return points, normals


def _check(points, inward, com, torsional_mu=None, **model):
    check = HoldingCheck(len(points), torsion=torsional_mu is not None, **model)
    return check.check(points, inward, MU, com, MASS, 1e5, torsional_mu, safety=SAFETY)


def _support_threshold(blocks, load, plane=None):
    """Least F with ``load`` in ``F * sum_j B_j(unit disc)``: max over unit u of u.load / h(u).

    ``h(u) = sum_j ||B_j^T u||`` is the support function of the sum of the ellipses. With
    ``plane`` (two orthonormal vectors) u is searched on that great circle (where a
    symmetry of the case puts the optimum), then polished over the whole sphere.
    """

    def ratio(u):
        u = np.asarray(u, float) / np.linalg.norm(u)
        return -(u @ load) / sum(np.linalg.norm(b.T @ u) for b in blocks)

    a, b = plane
    best = minimize_scalar(
        lambda t: ratio(math.cos(t) * a + math.sin(t) * b),
        bounds=(-math.pi, math.pi),
        method="bounded",
        options={"xatol": 1e-12},
    )
    start = math.cos(best.x) * a + math.sin(best.x) * b
    polish = minimize(ratio, start, method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-15})
    return -min(best.fun, polish.fun)


@pytest.mark.parametrize("e_over_l", [0.0, 0.1, 0.25, 0.5, 1.0, 2.0])
def test_line_with_the_center_of_mass_off_its_middle(e_over_l):
    length = 20.0
    e = e_over_l * length
    points, normals = _line(length)
    com = np.array([0.0, 0.0, e])
    rigid = _check(points, normals, com)
    free = _check(points, normals, com, normals="free", cone="separate")
    assert rigid.status == free.status == "optimal"
    expect_rigid = W / MU * (1 + 2 * e / length)
    expect_free = W / MU * max(1.0, 2 * e / length)
    assert rigid.required_force == pytest.approx(expect_rigid, rel=1e-5)
    assert free.required_force == pytest.approx(expect_free, rel=1e-5)
    # The moment is about the jaw axis: gravity along y decides (or z, along the line,
    # when the centre of mass is over the middle).
    assert rigid.direction_forces[2] == pytest.approx(expect_rigid, rel=1e-5)
    # Both ends together carry the same normal force at the top as at the bottom.
    forces = rigid.contact_forces
    top, bottom = forces[points[:, 2] > 0, 0].sum(), forces[points[:, 2] < 0, 0].sum()
    assert top == pytest.approx(bottom, rel=1e-5)
    wrench = load_wrenches(MASS, SAFETY)[:, rigid.worst_direction]
    side = (points[:, 0] < 0).astype(int)
    residual, violation = check_forces(points, normals, MU, com, forces, wrench, side=side)
    assert residual < 1e-5 * W and violation < 1e-5 * W


@pytest.mark.parametrize("e_over_l", [0.25, 0.75, 1.5])
def test_line_with_torsion_at_its_ends_matches_the_support_function_bound(e_over_l):
    length, torsion = 12.0, 1.5  # a short line: its ends' torsion counts
    e = e_over_l * length
    points, normals = _line(length)
    result = _check(points, normals, np.array([0.0, 0.0, e]), torsional_mu=torsion)
    ends = [np.array([[MU, 0.0], [-(z - e) * MU, torsion]]) / 2 for z in (length / 2, -length / 2)]
    bound = _support_threshold(ends, np.array([W, 0.0]), (np.eye(2)[0], np.eye(2)[1]))
    assert result.direction_forces[2] == pytest.approx(bound, rel=1e-5)
    # torsion helps, within the ends' shared budget
    assert bound < W / MU * (1 + 2 * e / length)


@pytest.mark.parametrize("e_over_l", [0.25, 0.5, 1.0])
def test_a_densely_sampled_line_approaches_uniform_pressure(e_over_l):
    length = 20.0
    e = e_over_l * length
    points, normals = _line(length, samples=8)
    result = _check(points, normals, np.array([0.0, 0.0, e]))
    uniform = W / MU * (math.sqrt(1 + (2 * e / length) ** 2) + 2 * e / length)
    ends = W / MU * (1 + 2 * e / length)
    # Lumped at 8 midpoints per pad: an inner approximation, within 1.5 % above.
    assert uniform * (1 - 1e-6) <= result.required_force <= 1.015 * uniform
    # The line's ends alone need less: the real line resists a moment only half as well.
    assert ends < uniform


def _flanged_bushing():
    """Shaft r 6 mm x 30 mm standing on its end, flange r 20 mm x 20 mm on top (mm)."""
    profile = [(0, 0), (6, 0), (6, 30), (20, 30), (20, 50), (0, 50)]
    mesh = trimesh.creation.revolve(np.array(profile, float), sections=48)
    mesh.merge_vertices()
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _line_places_threshold(z, e):
    """Least F for places at ``z`` along a line, F / len(z) each, no torsion, gravity
    across the line with the centre of mass at ``e``: support functions in (force,
    moment about the centre of mass) space."""
    blocks = [np.array([[MU], [-(zj - e) * MU]]) / len(z) for zj in z]
    return _support_threshold(blocks, np.array([W, 0.0]), (np.eye(2)[0], np.eye(2)[1]))


def test_flanged_part_gripped_below_its_flange():
    part = load_part(_flanged_bushing(), name="bushing")
    pose = pose_from_matrix(part, np.eye(4))
    search = find_grasps(part, pose, (24.0, 24.0), min_pad_bottom=1.0)
    shaft = next(g for g in search.grasps if g.kind == "line" and g.width < 13)
    ends = np.vstack(shaft.patches)[:, 2]
    low, high = ends.min(), ends.max()
    com = pose.to_rest(part.center_of_mass[None])[0]
    length, e = high - low, com[2] - (low + high) / 2
    assert e > length / 2  # the heavy flange lies above the contact line
    gripper = load_gripper("schunk-egl-90")
    weight = SAFETY * part.mass * G
    scale = weight / W  # the helpers' load is W
    settings = Settings(torsional_mu=0.0)
    quality = grasp_quality(shaft, com, part.max_radius, part.mass, gripper, settings)
    # The pads' beds press the line's 8 pieces alike, each at its midpoint.
    z = ((np.arange(LINE_SAMPLES) + 0.5) / LINE_SAMPLES - 0.5) * length
    assert quality.required_force == pytest.approx(scale * _line_places_threshold(z, e), rel=1e-5)
    uniform = weight / MU * (math.sqrt(1 + (2 * e / length) ** 2) + 2 * e / length)
    assert uniform * (1 - 1e-6) <= quality.required_force <= 1.015 * uniform
    # Lumped at its two ends the line would need (W / mu)(1 + 2e / L), and with free normal
    # forces per contact (W / mu) 2e / L: both hold the moment better than any real line.
    contacts = shaft.contacts(MU, 0.0)
    lumped = HoldingCheck(4, torsion=False).check(
        contacts.points, contacts.normals, MU, com, part.mass, 1e4
    )
    assert lumped.required_force == pytest.approx(weight / MU * (1 + 2 * e / length), rel=1e-4)
    free = HoldingCheck(4, torsion=False, normals="free", cone="separate").check(
        contacts.points, contacts.normals, MU, com, part.mass, 1e4
    )
    assert free.required_force == pytest.approx(weight / MU * 2 * e / length, rel=1e-4)
    assert free.required_force < lumped.required_force < quality.required_force


@pytest.mark.parametrize("h", [0.0, 0.2, 1.0, 5.0])
def test_two_points_resist_a_moment_about_the_jaw_axis_by_torsion_alone(h):
    radius, contact_radius = 15.0, 1.0
    torsion = HERTZ_TORSION_FACTOR * MU * contact_radius
    points = np.array([[radius, 0.0, 0.0], [-radius, 0.0, 0.0]])
    normals = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    com = np.array([0.0, 0.0, -h])
    elliptic = _check(points, normals, com, torsional_mu=torsion)
    separate = _check(points, normals, com, torsional_mu=torsion, cone="separate")
    assert elliptic.direction_forces[2] == pytest.approx(
        W * math.sqrt(1 / MU**2 + (h / torsion) ** 2), rel=1e-5
    )
    assert separate.direction_forces[2] == pytest.approx(W * max(1 / MU, h / torsion), rel=1e-5)
    assert elliptic.required_force >= separate.required_force * (1 - 1e-6)


def _hertz_radius(normal_force, radius, modulus, poisson):
    """Contact radius (mm) of a rigid sphere (radius mm) on a pad (modulus N/mm^2)."""
    effective = modulus / (1 - poisson**2)
    return (3 * normal_force * radius / (4 * effective)) ** (1 / 3)


@pytest.mark.parametrize(
    ("material", "modulus", "poisson"),
    [("aluminium", 70e3 / 2, 0.33), ("polyurethane", 20.0, 0.49)],
)
def test_torsion_of_a_hertzian_patch_of_the_pads_material(material, modulus, poisson):
    # aluminium on aluminium: E* = E / (2 (1 - nu^2)); a soft pad on a rigid part: E / (1 - nu^2)
    radius, h = 12.0, 0.5
    points = np.array([[radius, 0.0, 0.0], [-radius, 0.0, 0.0]])
    normals = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    com = np.array([0.0, 0.0, -h])

    def torsion(force):
        return HERTZ_TORSION_FACTOR * MU * _hertz_radius(force / 2, radius, modulus, poisson)

    # F = W sqrt(1 / mu^2 + h^2 / mu_t(F)^2): the fixed point, by bracketing
    force = brentq(lambda f: f - W * math.sqrt(1 / MU**2 + (h / torsion(f)) ** 2), W, 1e7)
    result = _check(points, normals, com, torsional_mu=torsion(force))
    assert result.required_force == pytest.approx(force, rel=1e-5)
    soft = _check(points, normals, com, torsional_mu=HERTZ_TORSION_FACTOR * MU * 1.0)
    patch = _hertz_radius(force / 2, radius, modulus, poisson)
    if material == "aluminium":
        # a metal pad's patch is a fraction of the 1 mm soft radius even at the force it
        # takes (0.24 mm at 120 N): the moment needs almost three times the force
        assert patch < 0.3 and force > 2.5 * soft.required_force
    else:
        # an elastomer pad flattens to more than the soft radius (1.8 mm at 36 N)
        assert patch > 1.0 and force < soft.required_force


def test_flat_grasp_far_from_the_center_of_mass():
    half, b, d = 5.0, 12.0, 60.0
    corners = [(y, z) for y in (-b, b) for z in (-b, b)]
    points = np.array([[x, y, z] for x in (half, -half) for y, z in corners])
    normals = np.array([[-np.sign(x), 0.0, 0.0] for x, _, _ in points])
    com = np.array([0.0, d, 0.0])
    rigid = _check(points, normals, com)
    free = _check(points, normals, com, normals="free", cone="separate")
    # Each of the four places carries F / 4; unit friction at (y, z) about the centre of
    # mass: (f_y, f_z) -> (f_y, f_z, (y - d) f_z - z f_y).
    blocks = [MU / 4 * np.array([[1.0, 0.0], [0.0, 1.0], [-z, y - d]]) for y, z in corners]
    # mirroring z and reversing the load leaves the case unchanged: the optimal u has no
    # y component
    plane = (np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    bound = _support_threshold(blocks, np.array([0.0, W, 0.0]), plane)
    assert rigid.direction_forces[4] == pytest.approx(bound, rel=1e-4)
    assert rigid.direction_forces[5] == pytest.approx(bound, rel=1e-4)
    # Far beyond the pad the moment decides: many times W / mu, and more than the free
    # normal forces let the corners pretend.
    assert rigid.required_force > 3 * W / MU
    assert free.required_force < rigid.required_force / 1.05


def test_contacts_press_by_their_share_of_the_bed():
    # Two places along a line, one standing for three times the length of the other: each
    # contact presses with its share times an affine law, the two pads' gradients opposite.
    points, normals = _line(10.0)
    weight = np.array([0.75, 0.25, 0.75, 0.25])
    side = (points[:, 0] < 0).astype(int)
    com = np.array([0.0, 0.0, 2.5])  # the stiffness-weighted middle of the line
    result = HoldingCheck(4, torsion=False).check(
        points, normals, MU, com, MASS, 1e5, side=side, weight=weight, safety=SAFETY
    )
    # gravity along the line: pure sliding, F = W / mu
    assert result.direction_forces[4] == pytest.approx(W / MU, rel=1e-5)
    per_share = result.contact_forces[:, 0] / weight
    assert per_share[0] - per_share[1] == pytest.approx(per_share[3] - per_share[2], abs=1e-6)
    wrench = load_wrenches(MASS, SAFETY)[:, result.worst_direction]
    residual, violation = check_forces(
        points, normals, MU, com, result.contact_forces, wrench, side=side, weight=weight
    )
    assert residual < 1e-5 * W and violation < 1e-5 * W
    # the same forces are no rigid pads' without their shares
    _, unweighted = check_forces(points, normals, MU, com, result.contact_forces, wrench, side=side)
    assert unweighted > 1e-3 * W
    with pytest.raises(InputError, match="weight"):
        HoldingCheck(4, torsion=False).check(
            points, normals, MU, com, MASS, 1e5, side=side, weight=np.array([1.0, 0, 1, 1])
        )
