"""The vessel in the tank beyond straight surge: sway, yaw, the Coriolis-centripetal term
(r != 0) and the current on the hull, against an independent ODE solution.

All through the public API (``IceTank.reset_vessel`` / ``advance``), so the tests survive a
rewrite of the solver. The reference is the 3-DOF model of the plant written out here,

    eta_dot = R(psi) nu,   M nu_dot + C(nu) nu + D (nu - nu_c) = tau,
    C(nu) nu = [-m22 r v, m11 r u, (m22 - m11) u v],   nu_c = R(psi)^T v_current,

about the origin of {b} (the CG, see ``taichi_ice/hull.py``), integrated by scipy's adaptive
Runge-Kutta to 1e-11.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from taichi_ice import IceTank, SolverParams, TankParams, VesselParams, WaterParams
from taichi_ice.hull import drillship_hull

from .conftest import hand_field, square

D = np.array([75.0, 100.0, 3205.0])
M_RB = np.array([2535.0, 2535.0, 8485.0])
#: a mass matrix with unequal surge and sway entries (as with added mass), so that the
#: Coriolis-centripetal term does not cancel against the turning of the body frame
M_ADDED = np.array([3000.0, 4200.0, 9500.0])
T_RUN = 20.0  # s


def reference(M, tau, eta0, nu0, T, current=(0.0, 0.0)):
    """The 3-DOF model above, solved to 1e-11 (independent of the tank's integrator)."""
    def f(_t, x):
        psi = x[2]
        u, v, r = x[3:]
        c, s = math.cos(psi), math.sin(psi)
        uc = c * current[0] + s * current[1]
        vc = -s * current[0] + c * current[1]
        cor = np.array([-M[1] * r * v, M[0] * r * u, (M[1] - M[0]) * u * v])
        nu_dot = (tau - cor - D * np.array([u - uc, v - vc, r])) / M
        return [c * u - s * v, s * u + c * v, r, *nu_dot]

    sol = solve_ivp(f, (0.0, T), [*eta0, *nu0], method="DOP853", rtol=1e-11, atol=1e-12)
    return sol.y[:, -1]


def run_tank(M, dt, tau, eta0, nu0, T, current=(0.0, 0.0)):
    f = hand_field([square(0.3)], [[73.0, -17.0]])  # one floe, far from the vessel
    tank = IceTank(f, drillship_hull(), tank=TankParams(75.0, 18.0),
                   vessel=VesselParams(tuple(M), tuple(D)), solver=SolverParams(dt=dt),
                   water=WaterParams(current=tuple(current)))
    tank.reset_vessel(eta0, nu0, mode="free_running", tau_b=tau)
    res = tank.advance(T)
    tank.close()
    return np.concatenate([res.eta_t, res.nu_b]), res


@pytest.mark.parametrize("M", [M_RB, M_ADDED], ids=["rigid_body", "unequal_m11_m22"])
def test_turning_vessel_matches_ode_and_converges_first_order(M):
    """Surge, sway and yaw together with r up to 0.05 rad/s (a 30 deg turn in 20 s)."""
    tau = np.array([5.0, 3.0, 20.0])
    eta0, nu0 = [20.0, -9.0, 0.3], [0.2, 0.05, 0.05]
    ref = reference(M, tau, eta0, nu0, T_RUN)
    err = {}
    for dt in (0.01, 0.005):
        x, _ = run_tank(M, dt, tau, eta0, nu0, T_RUN)
        e = x - ref
        e[2] = math.remainder(e[2], 2 * math.pi)
        err[dt] = e
    pos = {dt: float(np.hypot(*err[dt][:2])) for dt in err}
    # the tank integrates the vessel to first order (implicit damping, then the pose with the
    # new velocity): the error halves with dt. Counting the Coriolis term twice (the velocity
    # is kept in {t}, so the turning of {b} is already in it) gave 0.47 m here at both steps.
    POS_TOL = 1e-3  # m after 20 s at dt = 0.01 s (measured 2.2e-4 m and 3.1e-4 m)
    assert pos[0.01] < POS_TOL
    assert 1.7 < pos[0.01] / pos[0.005] < 2.3  # first-order convergence to the ODE
    NU_TOL = np.array([5e-5, 5e-5, 5e-6])  # m/s, m/s, rad/s at dt = 0.01 s
    assert np.all(np.abs(err[0.01][3:]) < NU_TOL)
    assert abs(err[0.01][2]) < 1e-4  # rad (measured 4e-5 with m11 != m22, 9e-7 without)


def test_current_on_the_hull():
    """At rest in a current with no thrust, nu relaxes to nu_c = R^T v_c (closed form)."""
    cur = (0.05, -0.03)
    psi = 0.4
    x, res = run_tank(M_RB, 0.01, np.zeros(3), [20.0, -9.0, psi], [0.0, 0.0, 0.0], T_RUN,
                      current=cur)
    c, s = math.cos(psi), math.sin(psi)
    nu_c = np.array([c * cur[0] + s * cur[1], -s * cur[0] + c * cur[1], 0.0])
    a = D / M_RB
    exact = nu_c * (1.0 - np.exp(-a * T_RUN))
    # implicit Euler on a linear decay: |(1 + a h)^-k - exp(-a k h)| <= a h / (2 e) relative;
    # x1.5 for safety
    tol = 1.5 * a * 0.01 / (2 * math.e) * np.abs(nu_c) + 1e-12
    assert np.all(np.abs(x[3:] - exact) <= tol)
    # the hydrodynamic load is -D (nu - nu_c): it pushes the vessel along with the current
    assert np.all(np.sign(res.tau_hydro_b[:2]) == np.sign(nu_c[:2]))
    # and the ODE (with the current in the damping) agrees on the pose
    ref = reference(M_RB, np.zeros(3), [20.0, -9.0, psi], [0.0, 0.0, 0.0], T_RUN, cur)
    assert float(np.hypot(*(x[:2] - ref[:2]))) < 1e-3  # m, first-order pose as above


def test_current_on_a_floe():
    """A floe at rest in a current is carried with it: v = c - c / (1 + k |c| t / m)."""
    from taichi_ice import IceParams

    side = 0.5
    cur = np.array([0.03, 0.04])  # |c| = 0.05 m/s, at 53 deg to the x axis
    water = WaterParams(current=tuple(cur))
    ice = IceParams()
    f = hand_field([square(side)], [[5.0, -2.5]])
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=ice, water=water)
    T = 10.0
    tank.advance(T)
    snap = tank.snapshot()
    tank.close()
    m = snap["mass"][0]
    draft = f.thickness * ice.density / water.density
    # width of the square across the flow: side (|e_x| + |e_y|) with e = (-0.8, 0.6)
    w_perp = side * (0.8 + 0.6)
    k = 0.5 * water.density * (water.linear_form_drag * draft * w_perp
                               + water.skin_friction * side * side)
    c = float(np.hypot(*cur))
    v_exact = cur - cur / (1.0 + k * c * T / m)
    # v_r(t) = v_r0 / (1 + k |v_r0| t / m) is composed exactly step by step (the direction
    # of v_r stays that of the current): only round-off remains
    np.testing.assert_allclose(snap["velocity_t"][0], v_exact, rtol=1e-9)
    assert abs(snap["omega"][0]) < 1e-12
