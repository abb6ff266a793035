"""The third dimension: hydrostatics, vertical motions, the 3-D hull, rafting.

Closed forms: the heave and pitch periods of a free floe, the equilibrium draught, a floe
pushed down a flare by a hull against a wall (horizontal force = net buoyancy x
cot(slope - friction angle)), a floe held under the hull bottom by (rho_w - rho_i) g V. A
differential test checks the solver's exact immersed volume against an independent numpy
integration (:mod:`.hydro_ref`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from taichi_ice import (
    FrictionParams,
    IceParams,
    IceTank,
    SolverParams,
    TankParams,
    WaterParams,
)
from taichi_ice.hull import HullGeometry, edge_normals_from_slopes
from taichi_ice.solver.hydro import PLAN_MIN_NZ, k_hydrostatics, k_immersed_both_ways

from .conftest import hand_field, square
from .hydro_ref import hydrostatics, potential_energy

H = 0.0287
RHO_W, RHO_I, G = 1000.0, 900.0, 9.81
DRAFT = H * RHO_I / RHO_W
Z_EQ = H / 2 - DRAFT
#: undamped vertical motions (the closed forms have no damping)
UNDAMPED = WaterParams(heave_damping_ratio=0.0, tilt_damping_ratio=0.0, vertical_drag=0.0)


def box_hull(half_length=1.0, half_beam=1.0, slope_deg=45.0, draught=0.4):
    """A box-shaped hull whose four sides all slope ``slope_deg`` from the vertical."""
    v = np.array([[-half_length, -half_beam], [half_length, -half_beam],
                  [half_length, half_beam], [-half_length, half_beam]])
    n3 = edge_normals_from_slopes(v, np.full(4, math.radians(slope_deg)))
    return HullGeometry("box", v, n3, draught)


def one_floe_tank(side=0.5, water=UNDAMPED, solver=None, hull=None, pos=(5.0, -5.0),
                  tank=(10.0, 10.0), **kw):
    f = hand_field([square(side)], [pos])
    return IceTank(f, hull, tank=TankParams(*tank), water=water,
                   solver=solver or SolverParams(), **kw)


def zero_crossing_period(x, dt):
    """Mean period (s) from the upward zero crossings of a sampled signal (linear
    interpolation between samples)."""
    x = np.asarray(x)
    i = np.nonzero((x[:-1] < 0) & (x[1:] >= 0))[0]
    t = (i + x[i] / (x[i] - x[i + 1])) * dt
    return float(np.mean(np.diff(t)))


# ---- equilibrium ---------------------------------------------------------------------------
def test_floes_at_rest_float_exactly_at_equilibrium_and_stay_still():
    polys = [square(0.5), square(0.4), square(0.3)]
    f = hand_field(polys, [[2.0, -2.0], [4.0, -2.0], [6.0, -2.0]], angles=[0.0, 0.3, 1.0])
    tank = IceTank(f, None, tank=TankParams(8.0, 4.0))
    tank.advance(1.0)
    sn = tank.snapshot()
    # exactly: the level closed form is zero at z = 0, so nothing ever moves
    assert np.all(sn["heave"] == 0.0) and np.all(sn["roll"] == 0.0)
    assert np.all(sn["pitch"] == 0.0) and np.all(sn["heave_rate"] == 0.0)
    # the still-floe shortcut applies (pose bit-for-bit unchanged)
    assert np.all(tank.s.still.to_numpy()[:3] == 1)
    # and the state is the hydrostatic equilibrium: net force and moments zero, and the
    # immersed volume (independent integration) is m / rho_w
    for k in range(3):
        fz, mx, my, vol = hydrostatics(f.vertices[k], 4, f.angle[k], Z_EQ, (0.0, 0.0), H,
                                       RHO_W, RHO_I, sn["area"][k], n=400)
        # midpoint rule on 400 x 400 cells: the volume is exact up to the polygon's
        # rasterisation of the rotated squares, < 1e-3 relative
        assert vol == pytest.approx(sn["mass"][k] / RHO_W, rel=1e-3)
    tank.close()


def test_disturbed_floe_settles_to_its_draught_and_sleeps():
    tank = one_floe_tank(water=WaterParams())  # default damping
    tank.set_floe_vertical(heave=[0.004], tilt=[[0.05, -0.03]])
    tank.advance(20.0)
    sn = tank.snapshot()
    # damping ratio 0.2 at ~20 rad/s decays e^{-4 t}: after 20 s the floe is within the
    # sleep tolerance (1e-7) and put back exactly at rest
    assert sn["heave"][0] == 0.0 and sn["roll"][0] == 0.0 and sn["pitch"][0] == 0.0
    assert sn["heave_rate"][0] == 0.0
    tank.close()


# ---- hydrostatics: differential test against the numpy reference ---------------------------
def random_floe(rng, r_lo, r_hi):
    """A convex polygon of 3-8 vertices jittered from regular (radii in [r_lo, r_hi]: no
    slivers), about its centroid, padded to 8 rows by repeating its last vertex."""
    from scipy.spatial import ConvexHull

    from taichi_ice.model import polygon_properties

    m = int(rng.integers(3, 9))
    ang = (np.arange(m) + rng.uniform(-0.3, 0.3, m)) * 2 * np.pi / m
    r = rng.uniform(r_lo, r_hi, m)
    p = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    hv = p[ConvexHull(p).vertices]
    nv = len(hv)
    _, c, _ = polygon_properties(hv[None], np.array([nv]))
    hv = hv - c[0]
    return np.vstack([hv, np.repeat(hv[-1:], 8 - nv, 0)])


def test_exact_immersed_volume_matches_independent_integration():
    rng = np.random.default_rng(3)
    n = 12
    polys, pos = [], []
    for k in range(n):
        # convex polygons of 3-8 vertices, jittered from regular (no slivers: the
        # reference's grid resolves them)
        polys.append(random_floe(rng, 0.2, 0.35))
        pos.append([1.0 + k, -1.0])
    f = hand_field(polys, pos, angles=rng.uniform(-3, 3, n))
    f.n_vertices = np.array([len(np.unique(p, axis=0)) for p in polys], dtype=np.int32)
    tank = IceTank(f, None, tank=TankParams(float(n + 2), 2.0))
    heave = rng.uniform(-1.5 * H, 1.5 * H, n)
    tilt = rng.uniform(-0.8, 0.8, (n, 2))  # up to ~65 deg: far from small angles
    tank.set_floe_vertical(heave=heave, tilt=tilt)
    out = np.zeros((tank.capacity, 4))
    k_hydrostatics(tank.m, tank.s, out)
    sn = tank.snapshot()
    for k in range(n):
        ref = hydrostatics(sn["vertices_local"][k], int(sn["n_vertices"][k]), sn["angle"][k],
                           Z_EQ + heave[k], tilt[k], H, RHO_W, RHO_I, sn["area"][k], n=700)
        W = RHO_I * G * sn["area"][k] * H
        # the reference's midpoint rule on 700 x 700 cells: < 0.3 % of the weight on the
        # force, < 0.3 % of weight x radius on the moments
        rad = float(np.abs(sn["vertices_local"][k]).max())
        assert out[k, 3] == pytest.approx(ref[3], abs=3e-3 * sn["area"][k] * H)
        assert out[k, 0] == pytest.approx(ref[0], abs=3e-3 * W)
        assert out[k, 1] == pytest.approx(ref[1], abs=3e-3 * W * rad)
        assert out[k, 2] == pytest.approx(ref[2], abs=3e-3 * W * rad)
    tank.close()


def test_plan_integral_equals_the_face_integrals():
    """The solver's two exact immersed-volume integrals, differentially: the plan integral
    (the clipped plan's moments, used while the plate tilts less than 60 degrees) against
    the clipped prism's face integrals, on poses that cover every way the water line can
    cut a floe: all sides cut, the top awash on one side, the bottom out on the other,
    both, wholly under and wholly out of the water, and level. Both are exact, so they
    agree to rounding: 1e-12 of the floe's volume
    (times its radius for the first moments), about 1e4 times the double precision of
    sums of some 100 terms of that size."""
    rng = np.random.default_rng(11)
    polys, pos, heave, tilt = [], [], [], []
    cases = [(0.0, (0.0, 0.0)), (0.5 * H, (0.0, 0.0)), (-2.0 * H, (0.0, 0.0)),
             (2.0 * H, (0.0, 0.0))]
    cases += [(rng.uniform(-1.2 * H, 1.2 * H), tuple(rng.uniform(-0.25, 0.25, 2)))
              for _ in range(24)]
    cases += [(rng.uniform(-3 * H, 3 * H), tuple(rng.uniform(-1.0, 1.0, 2)))
              for _ in range(12)]
    for k, (z, th) in enumerate(cases):
        polys.append(random_floe(rng, 0.15, 0.6))
        pos.append([1.0 + 1.5 * k, -1.0])
        heave.append(z)
        tilt.append(th)
    n = len(cases)
    f = hand_field(polys, pos, angles=rng.uniform(-3, 3, n))
    f.n_vertices = np.array([len(np.unique(p, axis=0)) for p in polys], dtype=np.int32)
    tank = IceTank(f, None, tank=TankParams(1.5 * n + 2.0, 2.0))
    tank.set_floe_vertical(heave=np.array(heave), tilt=np.array(tilt))
    out = np.zeros((tank.capacity, 8))
    k_immersed_both_ways(tank.m, tank.s, out)
    sn = tank.snapshot()
    seen = set()
    for k in range(n):
        vol = sn["area"][k] * H
        rad = float(np.hypot(*sn["vertices_local"][k].T).max())
        face, plan = out[k, :4], out[k, 4:]
        scale = np.array([vol, vol * rad, vol * rad, vol * (rad + H)])
        assert np.all(np.abs(plan - face) <= 1e-12 * scale), (k, face, plan)
        frac = face[0] / vol
        seen.add("out" if frac == 0.0 else "under" if frac == pytest.approx(1.0, abs=1e-15)
                 else "cut")
    assert seen == {"out", "under", "cut"}
    # the level floe at equilibrium: exactly its draught's volume (both ways)
    assert out[0, 4] == pytest.approx(sn["area"][0] * DRAFT, rel=1e-14)
    # the steep poses reach past the plan integral's range: the solver uses the faces there
    steep = [k for k, (_, th) in enumerate(cases) if math.cos(math.hypot(*th)) < PLAN_MIN_NZ]
    assert steep
    tank.close()


# ---- natural periods -----------------------------------------------------------------------
def test_heave_natural_period():
    dt = 0.002
    tank = one_floe_tank(solver=SolverParams(dt=dt))
    tank.set_floe_vertical(heave=[0.001])
    z = []
    for _ in range(1000):
        tank.advance(dt)
        z.append(tank.snapshot()["heave"][0])
    T0 = 2 * math.pi * math.sqrt(RHO_I * H / (RHO_W * G))  # m / (rho_w g A) = rho_i h / rho_w g
    # symplectic Euler lengthens the period by ~(w dt)^2 / 24 ~ 2e-5; sampling error of the
    # zero crossings < 1e-3
    assert zero_crossing_period(z, dt) == pytest.approx(T0, rel=2e-3)
    # undamped and exactly harmonic while the floe stays partly immersed: no amplitude loss
    assert max(z[-200:]) == pytest.approx(0.001, rel=2e-2)
    tank.close()


def test_pitch_natural_period():
    dt = 0.002
    L = 0.5
    tank = one_floe_tank(side=L, solver=SolverParams(dt=dt))
    tank.set_floe_vertical(tilt=[[0.0, 0.01]])
    th = []
    for _ in range(1000):
        tank.advance(dt)
        th.append(tank.snapshot()["pitch"][0])
    m = RHO_I * H * L * L
    inertia = m * L * L / 12 + m * H * H / 12
    # small-angle restoring stiffness of a prism: rho_w g (J_wp - V BG), BG = (h - d) / 2
    c55 = RHO_W * G * (L**4 / 12 - L * L * DRAFT * (H - DRAFT) / 2)
    T0 = 2 * math.pi * math.sqrt(inertia / c55)
    assert zero_crossing_period(th, dt) == pytest.approx(T0, rel=3e-3)
    tank.close()


# ---- the flare: pushed down against a wall ---------------------------------------------------
@pytest.mark.parametrize("slope_deg", [45.0, 30.0])
def test_floe_pushed_down_a_flare_force_closed_form(slope_deg):
    """A hull with a flared side pushes a floe against the frictionless tank end wall: the
    floe cannot move away horizontally, so the side pushes it down. In quasi-static
    equilibrium the floe's net buoyancy B (from its actual immersed volume) is carried by the
    hull face's normal force N and friction mu N (the floe slides down the face):
    ``B = N (sin z - mu cos z)``, and the wall takes the horizontal part, which is the load on
    the hull: ``X = -N (cos z + mu sin z) = -B cot(z - phi)``, ``tan phi = mu``."""
    mu = 0.0976
    L, side = 10.0, 0.4
    hull = box_hull(slope_deg=slope_deg)
    # the hull's +x face at the waterline is 1.0 m ahead of its reference point
    x_floe = L - side / 2
    f = hand_field([square(side)], [[x_floe, -2.0]])
    fr = FrictionParams(ice_ice=(0.2, 0.2), ice_wall=(0.0, 0.0), ice_vessel=(mu, mu))
    tank = IceTank(f, hull, tank=TankParams(L, 4.0), water=UNDAMPED, friction=fr,
                   ice=IceParams(flexural_strength=1e12))
    U = 0.002
    x0 = L - side - 1.0 - 0.001
    tank.reset_vessel([x0, -2.0, 0.0], [U, 0.0, 0.0], mode="towing")
    checked = 0
    for _ in range(30):
        r = tank.advance(0.5, towing_velocity_t=[U, 0.0, 0.0])
        sn = tank.snapshot()
        fz, _, _, _ = hydrostatics(sn["vertices_local"][0], 4, sn["angle"][0],
                                   Z_EQ + sn["heave"][0],
                                   (sn["roll"][0], sn["pitch"][0]), H, RHO_W, RHO_I,
                                   sn["area"][0], n=500)
        if r.t >= 3.0 and fz > 0.5:  # past the first contact's transient, well pushed down
            zeta = math.radians(slope_deg)
            expect = -fz / math.tan(zeta - math.atan(mu))
            # quasi-static: the floe's inertia at U = 2 mm/s and the period-mean of a 0.5 s
            # window in which B grows ~2 %: 5 % of the load
            assert r.tau_ice_b[0] == pytest.approx(expect, rel=0.05)
            checked += 1
    assert checked >= 5
    assert r.max_hull_penetration < 2e-3  # slop + the speculative margin
    tank.close()


def test_floe_under_the_hull_is_held_against_the_bottom():
    D = 0.4
    hull = box_hull(half_length=1.5, half_beam=1.5, slope_deg=30.0, draught=D)
    f = hand_field([square(0.5)], [[5.0, -5.0]])
    tank = IceTank(f, hull, tank=TankParams(10.0, 10.0), ice=IceParams(flexural_strength=1e12))
    tank.reset_vessel([5.0, -5.0, 0.0], [0.0, 0.0, 0.0], mode="towing")
    # the floe's top just under the bottom plane
    tank.set_floe_vertical(heave=[-D - H / 2 - Z_EQ - 0.002])
    r = None
    for _ in range(20):
        r = tank.advance(0.5, towing_velocity_t=[0.0, 0.0, 0.0])
    V = 0.5 * 0.5 * H
    # the net buoyancy of the fully submerged floe presses on the bottom: on the hull, up
    assert r.vertical_load_b[0] == pytest.approx((RHO_W - RHO_I) * G * V, rel=1e-3)
    assert r.ice_area_under_hull == pytest.approx(0.25, rel=1e-9)
    sn = tank.snapshot()
    top = Z_EQ + sn["heave"][0] + H / 2
    assert abs(top + D) < 2e-3 and abs(sn["roll"][0]) < 1e-6 and abs(sn["pitch"][0]) < 1e-6
    assert r.tau_ice_b == pytest.approx(np.zeros(3), abs=1e-9)  # no planar load at rest
    tank.close()


# ---- floe-floe in 3-D ----------------------------------------------------------------------
def test_submerged_floe_passes_under_a_surface_floe():
    f = hand_field([square(0.4), square(0.4)], [[2.0, -1.0], [2.2, -1.0]])
    tank = IceTank(f, None, tank=TankParams(4.0, 2.0), water=WaterParams())
    tank.set_floe_vertical(heave=[-0.2, 0.0])  # floe 0 held 0.2 m down (rising)
    tank.advance(0.01)
    c = tank.contacts()
    assert not np.any((c["a"] == 0) & (c["b"] == 1))  # overlapping in plan, not in 3-D
    tank.close()


def test_rafting_a_floe_pushed_under_another():
    """A floe whose top lies at the other's bottom is pushed sideways under it: it slides
    under (face contact, vertical normal), and ends held up against the other's bottom."""
    # floe 1 rests against the tank's end wall (x = 4), floe 0 is driven at 0.1 m/s under it
    f = hand_field([square(0.4), square(0.4)], [[3.4, -1.0], [3.8, -1.0]])
    tank = IceTank(f, None, tank=TankParams(4.0, 2.0), water=WaterParams(),
                   ice=IceParams(flexural_strength=1e12))
    tank.set_floe_vertical(heave=[-H - 0.001, 0.0])
    for _ in range(60):  # 3 s at 0.1 m/s: 0.3 m of travel, floe 0 would end 0.1 m behind 1
        tank.set_floe_velocity(np.array([[0.1, 0.0], tank.snapshot()["velocity_t"][1]]))
        tank.advance(0.05)
    sn = tank.snapshot()
    dx = sn["position_t"][1, 0] - sn["position_t"][0, 0]
    assert dx < 0.15  # floe 0 went on under floe 1 (it started 0.4 m behind, edge to edge)
    # the plates' mid-planes (tilted) at the middle of the overlap, one plate apart there
    from taichi_ice.tank import _plane_gradient

    x_mid = 0.5 * ((sn["position_t"][1, 0] - 0.2) + (sn["position_t"][0, 0] + 0.2))
    zm = [Z_EQ + sn["heave"][k] + _plane_gradient((sn["roll"][k], sn["pitch"][k]))[0]
          * (x_mid - sn["position_t"][k, 0]) for k in range(2)]
    gap = (zm[1] - H / 2) - (zm[0] + H / 2)
    # vertically apart, within the contact margin (2 mm) and the slop (0.5 mm) plus the
    # plates' flex-free rigid-corner approximation (the contact points are on the edges)
    assert -3e-3 < gap < 3e-3
    assert sn["heave"][0] < -H / 2  # floe 0 is still down, under floe 1
    tank.close()


# ---- energy ----------------------------------------------------------------------------------
def test_no_energy_gain_in_a_closed_tank():
    rng = np.random.default_rng(5)
    n = 16
    pos = np.column_stack([0.5 + 0.6 * (np.arange(n) % 4), -0.5 - 0.6 * (np.arange(n) // 4)])
    f = hand_field([square(0.45)] * n, pos)
    tank = IceTank(f, None, tank=TankParams(2.5, 2.5),
                   water=WaterParams(linear_form_drag=0.0, angular_form_drag=0.0,
                                     skin_friction=0.0, heave_damping_ratio=0.0,
                                     tilt_damping_ratio=0.0, vertical_drag=0.0),
                   ice=IceParams(flexural_strength=1e12, restitution=0.0))
    tank.set_floe_velocity(rng.normal(0, 0.2, (n, 2)), rng.normal(0, 0.5, n))
    tank.set_floe_vertical(heave=rng.uniform(-0.004, 0.004, n),
                           tilt=rng.uniform(-0.04, 0.04, (n, 2)))

    def energy():
        sn = tank.snapshot()
        ke = tank.kinetic_energy()
        pe = sum(potential_energy(sn["vertices_local"][k], 4, sn["angle"][k],
                                  Z_EQ + sn["heave"][k], (sn["roll"][k], sn["pitch"][k]), H,
                                  RHO_W, sn["mass"][k], Z_EQ, n=120) for k in range(n))
        return ke + pe

    e0 = energy()
    es = []
    for _ in range(10):
        tank.advance(0.2)
        es.append(energy())
    # symplectic Euler keeps a modified energy: the true one oscillates by ~(w dt)^2 / 8 of
    # the vertical energy (0.5 %); the PE quadrature on 120 x 120 cells adds < 0.5 %
    assert max(es) <= e0 * 1.01
    assert es[-1] < e0  # the contacts dissipate
    tank.close()


# ---- the planar limit, and the hull volume ----------------------------------------------------
def _packed_tow(hull, vertical=True, seconds=2.0, speed=0.3):
    from taichi_ice.bench import remove_overlapping_floes
    from taichi_ice.field import FloeSizeDistribution, generate_ice_field

    f = generate_ice_field(14.0, 5.0, 0.8, H, FloeSizeDistribution("uniform", 0.4, 0.04, 0.2,
                                                                   0.6), 3)
    eta = np.array([3.8, -2.5, 0.0])
    f = remove_overlapping_floes(f, hull.vertices_b + eta[:2], margin=0.01)
    tank = IceTank(f, hull, tank=TankParams(14.0, 5.0), ice=IceParams(flexural_strength=1e12),
                   solver=SolverParams(vertical=vertical))
    tank.reset_vessel(eta, [speed, 0.0, 0.0], mode="towing")
    res = [tank.advance(0.5) for _ in range(int(round(seconds / 0.5)))]
    snap = tank.snapshot()
    tank.close()
    return res, snap


def test_planar_limit_wall_sided_hull_is_the_planar_solver():
    """With a wall-sided hull and level floes nothing ever leaves the plane: heave, tilt and
    the vertical load stay exactly zero (the top and bottom corner contacts of a floe on a
    vertical face carry equal impulses, whose tilting moments cancel in the fixed-point sums),
    and the load is that of the solver locked to the plane (``solver.vertical = false``). The
    two are not bit-identical: the free floe's tilt mobility enters the contacts' effective
    masses, so 10 Jacobi passes share the impulses differently in a chaotic packed field; the
    mean surge load agrees within PLANAR_RTOL."""
    from taichi_ice.hull import drillship_hull

    #: measured 3.5 % on this 2 s tow; a chaotic granular run is not reproducible closer when
    #: the iteration changes
    PLANAR_RTOL = 0.15
    hull = drillship_hull(stem_angle_deg=90.0, frame_angle_deg=0.0)
    assert np.abs(hull.edge_normal_3d[:, 2]).max() < 1e-15  # cos(90 deg) round-off
    r3, s3 = _packed_tow(hull, vertical=True)
    r2, s2 = _packed_tow(hull, vertical=False)
    x3 = np.mean([r.tau_ice_b[0] for r in r3])
    x2 = np.mean([r.tau_ice_b[0] for r in r2])
    assert x2 < -1.0  # the hull did push ice
    assert x3 == pytest.approx(x2, rel=PLANAR_RTOL)
    assert np.all(s3["heave"] == 0.0) and np.all(s3["roll"] == 0.0) and np.all(s3["pitch"] == 0.0)
    # no vertical force; the horizontal ice load acts at the floes' mid-plane, Z_EQ below the
    # waterline (the reference point's height): roll M_x = -Z_EQ Y, pitch M_y = Z_EQ X
    for r in r3:
        F = np.abs(r.tau_ice_b).max() + 1e-12
        assert abs(r.vertical_load_b[0]) < 1e-9 * F
        assert r.vertical_load_b[1] == pytest.approx(-Z_EQ * r.tau_ice_b[1], abs=1e-9 * F)
        assert r.vertical_load_b[2] == pytest.approx(Z_EQ * r.tau_ice_b[0], abs=1e-9 * F)


def test_flared_hull_pushes_ice_down_without_entering_the_hull():
    """The flared drillship towed fast through packed ice: floes are pushed down (an upward
    vertical load on the hull, floes below their draught), and none penetrates the hull volume
    by more than HULL_PEN_TOL."""
    from taichi_ice.hull import drillship_hull

    #: m: the split impulse leaves up to the slop (0.5 mm) and removes 20 % of the rest per
    #: step; at 0.3 m/s the hull advances 3 mm per step into a floe: 5 mm bounds it
    HULL_PEN_TOL = 5e-3
    res, snap = _packed_tow(drillship_hull(), seconds=3.0)
    assert max(r.max_hull_penetration for r in res) < HULL_PEN_TOL
    assert np.mean([r.vertical_load_b[0] for r in res]) > 0.0
    assert snap["heave"].min() < -5e-3  # some floe was pushed 5 mm or more down


def _hull_ring_run(skip_still):
    """One step of 160 small floes scattered round the drillship's waterline (offsets -0.1 ..
    +0.3 m along the face normals), a quarter of them under the hull near its bottom (half of
    those under its bottom corners), all at random heave and tilt: the contacts of that step
    (with each hull contact's kind, from its feature key: a prism corner on a face, a floe
    edge on a corner line, a bottom corner on the floe's top) and the snapshot after it."""
    import taichi_ice.kernels as K
    from taichi_ice.hull import drillship_hull
    from taichi_ice.tank import hull_corners

    hull = drillship_hull()
    eta = np.array([6.0, -3.0, 0.3])
    c, s = math.cos(eta[2]), math.sin(eta[2])
    wl = hull.vertices_b @ np.array([[c, s], [-s, c]]) + eta[:2]
    kh = len(wl)
    bc_b = hull.vertices_b - hull.draught * hull_corners(hull.vertices_b, hull.edge_normal_3d)
    bc = bc_b @ np.array([[c, s], [-s, c]]) + eta[:2]
    rng = np.random.default_rng(5)
    n = 160
    pos = np.zeros((n, 2))
    heave = np.zeros(n)
    for i in range(n):
        k = int(rng.integers(kh))
        e = wl[(k + 1) % kh] - wl[k]
        out = np.array([e[1], -e[0]]) / np.hypot(*e)
        p = wl[k] + rng.uniform() * e
        if i % 8 == 0:  # under a bottom corner of the hull, its top at the bottom (-0.4 m)
            pos[i] = bc[k] + rng.uniform(-0.1, 0.1, 2)
            heave[i] = -hull.draught - Z_EQ - H / 2 + rng.uniform(-0.02, 0.005)
        elif i % 4 == 0:  # under the hull near its bottom, inside the waterline
            pos[i] = p - rng.uniform(0.0, 0.5) * out
            heave[i] = -hull.draught - Z_EQ - H / 2 + rng.uniform(-0.02, 0.005)
        else:
            pos[i] = p + rng.uniform(-0.1, 0.3) * out
            heave[i] = rng.uniform(-0.05, 0.01)
    side = rng.uniform(0.12, 0.25, n)
    f = hand_field([square(a) for a in side], pos, angles=rng.uniform(0, np.pi, n))
    tank = IceTank(f, hull, tank=TankParams(14.0, 6.0), solver=SolverParams())
    tank.m.gi[K.SKIP_STILL] = skip_still
    tank.reset_vessel(eta, [0.2, 0.0, 0.0], mode="towing")
    tilt = rng.uniform(-1.0, 1.0, (n, 2)) * math.radians(3.0)
    tank.set_floe_vertical(heave=heave, tilt=tilt)
    tank.advance(tank.solver.dt)
    con = tank.contacts()
    # each hull contact's kind (narrowphase.hull_contacts: key ((H + 2) 2048 + q) 2; candidates
    # q: 2 nv prism corners, then 2 nv kh edge-on-corner-line, then kh bottom corners)
    a, idx = tank._record_index()
    Hh = tank.s.hull_index
    on_hull = tank.s.cb.to_numpy()[idx] == Hh
    q = tank.s.ck.to_numpy()[idx][on_hull] // 2 - (Hh + 2) * 2048
    n1 = 2 * tank.m.nv.to_numpy()[a[on_hull]]
    n2 = n1 + n1 * kh
    kinds = dict(corner=int(np.sum(q < n1)), edge=int(np.sum((q >= n1) & (q < n2))),
                 bottom=int(np.sum(q >= n2)))
    snap = tank.snapshot()
    tank.close()
    return con, kinds, snap


def test_hull_contact_filter_is_exact():
    """The hull contact search skips the candidates of corner lines and bottom corners that
    cannot reach the floe (a bound from the floe's radius and thickness). Differential test
    against the search of every candidate (exact shortcuts off): floes scattered round the
    flared hull and under it give contacts of all three kinds, and the step's contacts (the
    same points, normals, separations and impulses) and the poses after it are the same bit
    for bit."""
    c1, k1, s1 = _hull_ring_run(1)
    c0, k0, s0 = _hull_ring_run(0)
    assert k1 == k0
    assert k1["corner"] > 100 and k1["edge"] > 20 and k1["bottom"] > 5, k1
    for k in c1:
        assert np.array_equal(c1[k], c0[k]), k
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s0[k]), k


def test_hull_near_answers_as_the_full_search():
    """The narrow phase's first hull test stops at the first face that rules a floe out
    (narrowphase.hull_near, faces in the order of the model's hull_ord). Differential test
    against the full search over every face (hull_distance): 4 000 points round and under
    the flared drillship (a rotated, moved hull), at radii drawn at random and at radii that
    put the test on its boundary (r = phi - h - margin, to the last bit either side). The
    two answers must agree exactly, and for every point that passes, the face returned must
    attain phi exactly. Every face is visited only once in the order (a permutation)."""
    import taichi_ice.kernels as K
    from taichi_ice.hull import drillship_hull
    from taichi_ice.solver.narrowphase import k_hull_near_both_ways

    hull = drillship_hull()
    kh = len(hull.vertices_b)
    f = hand_field([square(0.2)], np.array([[2.0, -2.0]]))
    tank = IceTank(f, hull, tank=TankParams(14.0, 6.0), solver=SolverParams())
    order = tank.m.hull_ord.to_numpy()
    assert sorted(order[:kh].tolist()) == list(range(kh))
    tank.reset_vessel([7.0, -3.0, 0.7], [0.0, 0.0, 0.0], mode="towing")
    tank.advance(tank.solver.dt)  # places the hull's faces in {t}
    rng = np.random.default_rng(11)
    n = 4000
    p = np.column_stack([rng.uniform(2.0, 12.0, n), rng.uniform(-5.5, -0.5, n),
                         rng.uniform(-0.6, 0.1, n)])
    r = rng.uniform(0.0, 0.8, n)
    h = float(tank.m.prm[K.THICK])
    margin = float(tank.m.prm[K.MARGIN])
    out = np.zeros((n, 4))
    k_hull_near_both_ways(tank.m, tank.s, p, r, h, margin, out)
    assert np.array_equal(out[:, 0], out[:, 1])
    assert 0.1 * n < out[:, 0].sum() < 0.9 * n, out[:, 0].sum()
    passed = out[:, 0] == 1.0
    assert np.array_equal(out[passed, 3], out[passed, 2])
    # on the boundary: r = phi with the margin set to -h, so that the full search's test
    # holds with equality, (phi - phi) - h == -h, and each face's term d <= phi gives
    # (d - phi) - h <= -h, with equality at a face attaining phi; then r one ulp either side
    phi = out[:, 2].copy()
    for rr in (phi, np.nextafter(phi, np.inf), np.nextafter(phi, -np.inf)):
        ob = np.zeros((n, 4))
        k_hull_near_both_ways(tank.m, tank.s, p, rr, h, -h, ob)
        assert np.array_equal(ob[:, 0], ob[:, 1])
    k_hull_near_both_ways(tank.m, tank.s, p, phi, h, -h, ob)
    assert ob[:, 0].all()  # every point passes with equality
    assert np.array_equal(ob[:, 3], phi)
