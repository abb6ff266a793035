"""Flexural failure at the sloped hull and the crushing cap."""

import math

import numpy as np
import pytest

from taichi_ice import Friction, FrictionParams, IceParams, IceTank, TankParams, WaterParams
from taichi_ice.breaking import bending_capacity
from taichi_ice.hull import HullGeometry, edge_normals_from_slopes

from .conftest import NO_DRAG, hand_field, square

#: the break must happen within 5 % above the analytic capacity (the load grows < 1 %/step)
BREAK_RTOL = 0.05
CONSERVE_RTOL = 1e-9
MU_V = 0.0976
SLOPE = math.radians(45.0)


def box_hull():
    v = np.array([[-1.0, -0.5], [1.0, -0.5], [1.0, 0.5], [-1.0, 0.5]])
    slopes = np.array([0.0, SLOPE, 0.0, 0.0])  # the +x face (edge 1) is flared at 45 deg
    return HullGeometry("box", v, edge_normals_from_slopes(v, slopes), 0.3)


#: Pa: weak model ice, so that the 2 m floe pushed by the hull reaches its capacity (37 N) before
#: it has tilted as far as the wall lets it (it can take about 50 N on its buoyancy)
SIGMA_WEAK = 15.0e3


def pushed_floe_tank(flexural_strength=SIGMA_WEAK, side=2.0, dt=0.01, speed=0.01):
    """A floe of ``side`` resting against the tank's end wall (x = 10 m) while the hull's
    flared +x face advances into it at ``speed``: the floe cannot escape horizontally, so the
    face pushes its edge down against the buoyancy of the rest of it (a plate on the water's
    elastic foundation), which is what bends it."""
    from taichi_ice import SolverParams

    L = 10.0
    f = hand_field([square(side)], [[L - side / 2, -2.5]])
    # a crack one breaking length (~0.24 m) from the 2 m edge cuts a strip of aspect ~8
    ice = IceParams(flexural_strength=flexural_strength, restitution=0.0, max_aspect_ratio=12.0)
    tank = IceTank(f, box_hull(), tank=TankParams(L, 5.0), ice=ice,
                   water=WaterParams(**NO_DRAG),
                   friction=FrictionParams(ice_vessel=Friction(MU_V, MU_V),
                                           ice_wall=Friction(0.0, 0.0)),
                   solver=SolverParams(dt=dt))
    # the +x face's waterline 1 mm short of the floe
    tank.reset_vessel([L - side - 1.0 - 0.001, -2.5, 0.0], [speed, 0.0, 0.0], mode="towing")
    return tank, ice, f


def floe_capacity(ice, f, side):
    """Closed-form capacity: the wedge capacity with the finite-floe factor for the floe's
    equivalent diameter (taichi_ice.breaking), as the tank sets it per floe."""
    d = round(math.sqrt(4.0 * side * side / math.pi), 3)
    return bending_capacity(ice.flexural_strength, f.thickness, ice.elastic_modulus,
                            ice.poisson_ratio, 1000.0, floe_length=d)


def push_until_flagged(tank, speed=0.01, t_max=60.0):
    """Advance one step at a time until a floe is flagged; returns the time (s) or None."""
    dt = tank.solver.dt
    for _ in range(int(round(t_max / dt))):
        tank.advance(dt, towing_velocity_t=[speed, 0.0, 0.0])
        if tank.pending_breaks():
            return tank.t
    return None


def _momenta(snap):
    m = snap["mass"]
    v = snap["velocity_t"]
    x = snap["position_t"]
    p = (m[:, None] * v).sum(0)
    from taichi_ice.model import polygon_properties

    _, _, j = polygon_properties(snap["vertices_local"], snap["n_vertices"])
    inertia = j * m / snap["area"]
    L = (inertia * snap["omega"] + m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])).sum()
    return p, L


def test_floe_breaks_at_bending_capacity_and_conserves():
    side = 2.0
    tank, ice, f = pushed_floe_tank(side=side)
    tank.auto_break = False
    cap = floe_capacity(ice, f, side)
    t_break = push_until_flagged(tank)
    assert t_break is not None
    fb = float(tank.s.fbend.to_numpy()[0])
    # the averaged bending load (a force: the hull's side-face contact force on the floe,
    # averaged over 0.05 s) crosses the capacity; while the hull pushes at 1 cm/s it grows
    # by < 1 % of the capacity per step, so the flag comes within 5 % above it
    assert cap <= -fb <= cap * (1 + BREAK_RTOL)
    pre = tank.snapshot()
    assert tank.process_breaks() == 1
    post = tank.snapshot()
    assert post["area"].shape[0] == 2
    assert post["area"].sum() == pytest.approx(pre["area"].sum(), rel=CONSERVE_RTOL)
    assert post["mass"].sum() == pytest.approx(pre["mass"].sum(), rel=CONSERVE_RTOL)
    p0, L0 = _momenta(pre)
    p1, L1 = _momenta(post)
    scale = np.abs(pre["mass"] * pre["velocity_t"][:, 0]).sum() + 1e-12
    assert np.allclose(p1, p0, atol=CONSERVE_RTOL * scale + 1e-12)
    assert L1 == pytest.approx(L0, abs=1e-9 + CONSERVE_RTOL * abs(L0))
    ev = tank.break_events[-1]
    assert ev.status == "split" and -ev.vertical_load >= cap
    assert ev.capacity == pytest.approx(cap, rel=1e-12)
    # both pieces keep the parent's tilt (they sit on its mid-plane)
    assert np.allclose(post["pitch"], pre["pitch"][0]) and pre["pitch"][0] != 0.0
    tank.close()


def test_break_load_is_a_force_not_an_impulse():
    """Halving dt must not change when, or under what load, the floe breaks: the bending load
    is an averaged force, not a contact impulse divided by dt (which grows as 1/dt in an
    impact)."""
    out = []
    for dt in (0.01, 0.005):
        tank, ice, f = pushed_floe_tank(dt=dt)
        tank.auto_break = False
        t = push_until_flagged(tank)
        out.append((t, -float(tank.s.fbend.to_numpy()[0])))
        tank.close()
    (t1, f1), (t2, f2) = out
    # the time resolution is one step (1 % of ~1 s of loading) and the load's own growth
    # per step (< 1 %): 5 %
    assert t2 == pytest.approx(t1, rel=0.05)
    assert f2 == pytest.approx(f1, rel=0.05)


def test_small_floe_submerges_instead_of_breaking():
    """A floe too small to carry its bending capacity on its buoyancy is pushed down and under
    the hull instead: the load it can take is at most its net buoyancy when submerged,
    ``(rho_w - rho_i) g V`` plus what tilting it about the wall edge needs."""
    side = 0.6
    tank, ice, f = pushed_floe_tank(side=side)
    cap = floe_capacity(ice, f, side)
    fmax = 0.0
    for _ in range(60):
        tank.advance(0.5, towing_velocity_t=[0.01, 0.0, 0.0])
        fmax = max(fmax, -float(tank.s.fbend.to_numpy()[0]))
    assert not tank.break_events
    full = 100.0 * 9.81 * side * side * f.thickness  # net buoyancy when fully submerged
    assert fmax < 0.5 * cap and fmax < 4.0 * full
    assert tank.snapshot()["heave"][0] < -0.5 * f.thickness  # it went down
    tank.close()


def test_huge_flexural_strength_never_breaks():
    """The same push that breaks the 2 m floe of weak ice (first test) does not break it when
    breaking is off (flexural strength 1e12 Pa), although the load passes that capacity."""
    side = 2.0
    tank, ice, f = pushed_floe_tank(flexural_strength=1e12, side=side)
    cap_default = floe_capacity(IceParams(flexural_strength=SIGMA_WEAK), f, side)
    fmax = 0.0
    for _ in range(40):
        r = tank.advance(0.25, towing_velocity_t=[0.01, 0.0, 0.0])
        assert r.splits == 0
        fmax = max(fmax, -float(tank.s.fbend.to_numpy()[0]))
    assert fmax > cap_default  # the check was reached, and would have broken it
    assert tank.n_floes == 1 and not tank.break_events
    tank.close()


def test_crushing_cap_holds_in_packed_towing():
    from taichi_ice.bench import remove_overlapping_floes
    from taichi_ice.field import FloeSizeDistribution, generate_ice_field
    from taichi_ice.hull import drillship_hull

    f = generate_ice_field(14.0, 5.0, 0.8, 0.0287,
                           FloeSizeDistribution("uniform", 0.4, 0.04, 0.2, 0.6), 5)
    hull = drillship_hull()
    eta = np.array([3.8, -2.5, 0.0])
    f = remove_overlapping_floes(f, hull.vertices_b + eta[:2], margin=0.01)
    sigma_c = 20e3
    ice = IceParams(compressive_strength=sigma_c, flexural_strength=1e12)
    tank = IceTank(f, hull, tank=TankParams(14.0, 5.0), ice=ice)
    tank.reset_vessel(eta, [0.5, 0.0, 0.0], mode="towing")
    crush = 0
    for _ in range(6):
        r = tank.advance(0.5)
        assert r.max_crush_ratio <= 1.0 + 1e-9
        assert r.splits == 0
        crush += r.crush_events
    assert crush > 0  # the cap was active, so the check is not vacuous
    c = tank.contacts()
    assert np.all(c["impulse_n"] <= c["cap"] * (1 + 1e-12))
    # the hull's contacts are point contacts: the cap is the formula sigma_c h l dt with the
    # crushed width l = max(2 x penetration, h)
    hb = c["b"] == tank.capacity
    assert hb.sum() > 0
    h, dt = f.thickness, tank.solver.dt
    ell = np.maximum(2.0 * np.maximum(-c["separation"][hb], 0.0), h)
    assert np.allclose(c["cap"][hb], sigma_c * h * ell * dt, rtol=1e-12)
    tank.close()
