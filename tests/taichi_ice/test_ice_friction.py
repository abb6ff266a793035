"""Ice-ice Coulomb friction: stick and slip between two floes (as the wall test does).

Floe B (3.0 x 0.5 m, long enough that A never reaches its end) lies against the y = 0 wall,
held there by a wall friction far above what is asked of it; floe A (0.5 m square) below it
is pressed up against B by F_n and pulled along x by F_t = ratio mu_s F_n. A must stick for
ratio < 1 and slide with Coulomb's acceleration (F_t - mu_d F_n) / m_A above it, B staying
put in both cases.

Finding: the default 10 Jacobi passes hold the stick with a margin only. At 0.9 mu_s A sticks
to 1e-13 m/s; at 0.99 mu_s it slides (0.36 m/s after 1.2 s), where 50 passes hold it. (With a
lighter B, 1.0 m long, 10 passes let A slide even at 0.9 mu_s; 20 held it.) The near-limit
case is kept as a strict xfail at the default so that it flips when the solver converges
faster. The Gauss-Seidel passes (``solver.scheme``) hold it with the default 10
(tests/taichi_ice/test_gauss_seidel.py).
"""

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

MU_S, MU_D = 0.5, 0.3
#: the wall holds B with mu = 3 > the largest F_t / F_n asked here (1.5)
MU_WALL = 3.0
#: sticking: A creeps by less than this speed (m/s) after 1 s
STICK_SPEED_TOL = 1e-6
#: B under a sliding A: the Jacobi residual of 10 passes lets it creep at ~1e-6 m/s
B_CREEP_TOL = 1e-5
#: sliding acceleration vs Coulomb's law, relative (10 Jacobi passes on a two-floe stack)
SLIDE_RTOL = 0.02


def rectangle(a, b, n_pad=8):
    v = np.array([[-a / 2, -b / 2], [a / 2, -b / 2], [a / 2, b / 2], [-a / 2, b / 2]])
    return np.vstack([v, np.repeat(v[-1:], n_pad - 4, axis=0)])


#: Jacobi passes that hold the stack at 0.99 mu_s (see the module docstring)
CONVERGED_ITERATIONS = 50


def stack_run(ratio, iterations, scheme="jacobi"):
    f = hand_field([square(0.5), rectangle(3.0, 0.5)], [[4.0, -0.75], [5.0, -0.25]])
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=0.0),
                   water=WaterParams(**NO_DRAG),
                   friction=FrictionParams(ice_ice=Friction(MU_S, MU_D),
                                           ice_wall=Friction(MU_WALL, MU_WALL)),
                   solver=SolverParams(iterations=iterations, scheme=scheme))
    fn = 10.0
    ft = ratio * MU_S * fn
    tank.set_floe_force([[ft, fn], [0.0, 0.0]])
    tank.advance(0.2)  # settle the contacts
    v_a = tank.snapshot()["velocity_t"][0, 0]
    tank.advance(1.0)
    snap = tank.snapshot()
    tank.close()
    return snap, v_a, ft, fn


@pytest.mark.parametrize("ratio", [0.5, 0.9, 1.2, 2.0])
def test_floe_on_floe_stick_slip(ratio):
    snap, v_a, ft, fn = stack_run(ratio, SolverParams().iterations)
    v = snap["velocity_t"]
    m_a = snap["mass"][0]
    assert abs(v[1, 0]) < B_CREEP_TOL  # B is held by the wall
    if ratio < 1.0:
        assert abs(v[0, 0]) < STICK_SPEED_TOL
    else:
        a_coulomb = (ft - MU_D * fn) / m_a
        assert (v[0, 0] - v_a) / 1.0 == pytest.approx(a_coulomb, rel=SLIDE_RTOL)
    # A stays pressed on B: no lasting penetration beyond the slop, no lift-off
    assert abs(snap["position_t"][0, 1] + 0.75) < 3e-3
    assert np.all(np.abs(snap["omega"]) < 1e-3)


def test_floe_on_floe_sticks_near_the_limit_with_more_passes():
    snap, *_ = stack_run(0.99, CONVERGED_ITERATIONS)
    assert np.all(np.abs(snap["velocity_t"][:, 0]) < STICK_SPEED_TOL)


@pytest.mark.xfail(strict=True, reason="10 Jacobi passes do not hold a two-floe stack at "
                   "0.99 mu_s (see the module docstring)")
def test_floe_on_floe_sticks_near_the_limit_at_default_iterations():
    snap, *_ = stack_run(0.99, SolverParams().iterations)
    assert np.all(np.abs(snap["velocity_t"][:, 0]) < STICK_SPEED_TOL)
