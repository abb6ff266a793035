"""Contact dynamics: collision (momentum, restitution), Coulomb stick/slip on a wall, and the
solver tolerance's contract at a wall."""

import math

import numpy as np
import pytest

from taichi_ice import (
    Friction,
    FrictionParams,
    IceParams,
    IceTank,
    SolverParams,
    TankParams,
    WaterParams,
)

from .conftest import NO_DRAG, hand_field, square

#: fixed-point quantum of the impulse reductions is 2**-40 N s; a few per step
MOMENTUM_RTOL = 1e-9
#: 10 Jacobi passes leave < 0.1 % of the velocity error (mass splitting, see kernels.py)
RESTITUTION_TOL = 0.01


@pytest.mark.parametrize("tol", [0.0, 2e-3], ids=["exact", "tolerance"])
@pytest.mark.parametrize("e", [0.0, 0.5, 0.9])
def test_head_on_collision_momentum_and_restitution(e, tol):
    """Two squares meet head on at 1 m/s. Momentum is conserved to the fixed-point quantum;
    the rebound speed is e times the approach speed, to the Jacobi passes' error and, with
    ``solver.tolerance``, that velocity tolerance more (a contact whose velocity error is
    below it keeps its impulses): the tolerance may leave an error of up to ``tol`` (m/s),
    never an error of a different kind (momentum stays exact)."""
    f = hand_field([square(0.5), square(0.4)], [[3.0, -2.5], [3.6, -2.5]])
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=e),
                   water=WaterParams(**NO_DRAG), solver=SolverParams(tolerance=tol))
    v0 = np.array([[0.5, 0.0], [-0.5, 0.0]])
    tank.set_floe_velocity(v0)
    snap = tank.snapshot()
    m = snap["mass"]
    p0 = (m[:, None] * v0).sum(0)
    tank.advance(1.0)
    snap = tank.snapshot()
    v = snap["velocity_t"]
    p1 = (m[:, None] * v).sum(0)
    assert np.allclose(p1, p0, rtol=0, atol=MOMENTUM_RTOL * np.abs(m[:, None] * v0).sum())
    rel_after = v[1, 0] - v[0, 0]
    assert rel_after == pytest.approx(e * 1.0, abs=RESTITUTION_TOL + tol)
    assert np.all(np.abs(snap["omega"]) < 1e-6)
    tank.close()


MU_S, MU_D = 0.5, 0.3
#: sticking: the floe creeps by less than this speed (m/s) after 1 s
STICK_SPEED_TOL = 1e-6
#: sliding acceleration vs Coulomb's law, relative
SLIDE_RTOL = 0.01


@pytest.mark.parametrize("ratio", [0.5, 0.9, 1.5, 3.0])
def test_wall_stick_slip(ratio):
    """A floe pressed on the y = 0 wall by F_n, pulled along it by F_t = ratio mu_s F_n."""
    side = 0.5
    f = hand_field([square(side)], [[5.0, -side / 2]])
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=0.0),
                   water=WaterParams(**NO_DRAG),
                   friction=FrictionParams(ice_wall=Friction(MU_S, MU_D)))
    fn = 10.0
    ft = ratio * MU_S * fn
    tank.set_floe_force([[ft, fn]])
    tank.advance(0.2)  # settle the contact
    v_a = tank.snapshot()["velocity_t"][0, 0]
    tank.advance(1.0)
    snap = tank.snapshot()
    v_b = snap["velocity_t"][0, 0]
    m = snap["mass"][0]
    if ratio < 1.0:
        assert abs(v_b) < STICK_SPEED_TOL
    else:
        a_coulomb = (ft - MU_D * fn) / m
        assert (v_b - v_a) / 1.0 == pytest.approx(a_coulomb, rel=SLIDE_RTOL)
    # it stays on the wall: no penetration beyond the slop, no lift-off
    assert abs(snap["position_t"][0, 1] + side / 2) < 2e-3
    tank.close()


#: the velocity tolerance of the test below (m/s), well above the Jacobi passes' own error
WALL_TOL = 2e-3
#: what 10 Jacobi passes leave of a wall impact's normal velocity, relative to the impact
#: speed (the floe leaves at 0.6 % of it: the manifold's two points and the 3-D coupling of
#: the pitch converge geometrically, not in one pass)
WALL_JACOBI_RTOL = 0.01


@pytest.mark.parametrize("v0", [0.05, 3e-3, 5e-4], ids=["fast", "slow", "below-tolerance"])
def test_wall_impact_within_the_solver_tolerance(v0):
    """A floe drifts onto the y = 0 wall at ``v0`` (no restitution, no drag) with
    ``solver.tolerance = WALL_TOL``. What the tolerance promises: each contact's velocity
    error stays below it, of either sign. Faster than the tolerance, the floe is stopped to
    within it: it may leave the wall at up to ``tol`` (the passes that would remove the first
    pass's overshoot change less than that, so the contact keeps its impulses), so a slow
    impact can rebound although ``e = 0``. Slower than the tolerance, the contact's first
    update would change its impulse by less than ``tol`` times its effective mass, so it
    keeps its zero impulse and the floe keeps its speed into the wall; only the split
    impulse (which moves the pose, never the velocity) holds it, at a penetration of at most
    ``slop + (tol + v0) dt / beta`` (the split row acts once its target ``beta (pen - slop) /
    dt`` exceeds the tolerance). The exact solve (tolerance 0) stops it to the passes' own
    error."""
    side = 0.5
    f = hand_field([square(side)], [[5.0, -side / 2 - 0.001]])  # 1 mm from the wall
    tol = WALL_TOL
    runs = {}
    for t in (0.0, tol):
        solver = SolverParams(tolerance=t)
        tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=0.0),
                       water=WaterParams(**NO_DRAG), solver=solver)
        tank.set_floe_velocity([[0.0, v0]])
        tank.advance(3.0)  # the gap closes within 2 s at the slowest speed
        snap = tank.snapshot()
        runs[t] = (snap["velocity_t"][0, 1], snap["position_t"][0, 1] + side / 2)
        tank.close()
    v_exact, _ = runs[0.0]
    v_tol, y_tol = runs[tol]
    assert abs(v_exact) < WALL_JACOBI_RTOL * v0
    if v0 > tol:
        assert abs(v_tol) <= tol
        assert abs(v_tol) > 2 * abs(v_exact)  # the tolerance did act (else: untested)
        # it left the wall or rests on it: never further in than the slop
        assert y_tol <= solver.slop
    else:
        assert v_tol == pytest.approx(v0, rel=1e-9)  # kept: below the tolerance
        bound = solver.slop + (tol + v0) * solver.dt / solver.position_correction
        assert 0.0 < y_tol <= bound  # in contact, held by the split impulse


#: the speculative contact's free flight is exact: no impulse at all while the gap is open
FREE_FLIGHT_ATOL = 1e-12
#: m/s; the closing speed of the two tests below, below the restitution threshold
V_CLOSE = 0.002
#: m; where a slow floe comes to rest: a gap within the slop counts as touching (as a
#: penetration within it goes uncorrected), so the floe stops within one step's travel
#: (V_CLOSE times the default 0.01 s = 0.02 mm) of entering the slop
REST_STEP_ATOL = V_CLOSE * SolverParams().dt + 1e-9


def _closest_approach(tank, gap_of, duration):
    """The smallest gap (m) over ``duration`` s, sampled every step, and the last state."""
    gmin = math.inf
    for _ in range(int(round(duration / tank.solver.dt))):
        tank.advance(tank.solver.dt)
        snap = tank.snapshot()
        gmin = min(gmin, gap_of(snap))
    return gmin, snap


@pytest.mark.parametrize("margin", [0.002, 0.005, 0.02])
def test_a_gap_inside_the_margin_closes(margin):
    """A floe 0.75 margin from the y = 0 wall drifts onto it at 2 mm/s, slower than the
    restitution threshold, without drag. Inside the margin the wall contact is speculative:
    it may stop the floe only where the gap would close within the step. So the floe flies
    freely (its velocity exact, its position ``y0 + v0 t``) until its gap is within the slop,
    where it stops (to the passes' error), whatever the margin. The solver did otherwise
    until the twenty-fourth round: every gap inside the margin counted as touching, so the
    floe stopped at once, where it entered the margin, and every floe stood off its
    neighbours by up to the margin (docs/performance-log.md, "A twenty-fourth round")."""
    side = 0.5
    gap0 = 0.75 * margin
    v0 = V_CLOSE
    f = hand_field([square(side)], [[5.0, -side / 2 - gap0]])
    solver = SolverParams(contact_margin=margin)
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=0.0),
                   water=WaterParams(**NO_DRAG), solver=solver)
    tank.set_floe_velocity([[0.0, v0]])
    t_free = round(0.5 * gap0 / v0 / solver.dt) * solver.dt  # half the way to the wall
    tank.advance(t_free)
    snap = tank.snapshot()
    assert snap["velocity_t"][0, 1] == pytest.approx(v0, abs=FREE_FLIGHT_ATOL)
    y = snap["position_t"][0, 1]
    assert y == pytest.approx(-side / 2 - gap0 + v0 * t_free, abs=FREE_FLIGHT_ATOL)
    gmin, snap = _closest_approach(tank, lambda sn: -side / 2 - sn["position_t"][0, 1],
                                   gap0 / v0)  # to the slop and a little beyond
    assert solver.slop - REST_STEP_ATOL <= gmin <= solver.slop
    assert abs(snap["velocity_t"][0, 1]) < WALL_JACOBI_RTOL * v0
    tank.close()


@pytest.mark.parametrize("margin", [0.002, 0.02])
def test_two_floes_meet_across_the_margin(margin):
    """Two equal squares 0.75 margin apart close at 2 mm/s (1 mm/s each, below the
    restitution threshold, e = 0, no drag). They fly freely until their gap is within the
    slop (every velocity exact), then stop together: a perfectly plastic impact of equal
    masses conserves the momentum (zero) and leaves both at rest."""
    side = 0.4
    gap0 = 0.75 * margin
    f = hand_field([square(side), square(side)], [[3.0, -2.5], [3.0 + side + gap0, -2.5]])
    solver = SolverParams(contact_margin=margin)
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=0.0),
                   water=WaterParams(**NO_DRAG), solver=solver)
    v0 = np.array([[0.5 * V_CLOSE, 0.0], [-0.5 * V_CLOSE, 0.0]])
    tank.set_floe_velocity(v0)
    t_free = round(0.5 * gap0 / V_CLOSE / solver.dt) * solver.dt
    tank.advance(t_free)
    snap = tank.snapshot()
    assert np.allclose(snap["velocity_t"], v0, rtol=0, atol=FREE_FLIGHT_ATOL)
    gmin, snap = _closest_approach(
        tank, lambda sn: sn["position_t"][1, 0] - sn["position_t"][0, 0] - side,
        gap0 / V_CLOSE)
    assert solver.slop - REST_STEP_ATOL <= gmin <= solver.slop
    assert np.all(np.abs(snap["velocity_t"]) < WALL_JACOBI_RTOL * 0.5 * V_CLOSE)
    tank.close()
