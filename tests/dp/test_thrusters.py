"""Thruster dynamics: first-order lag of eq. (8) and azimuth rate limit."""

import dataclasses

import numpy as np
import pytest

from dp import ThrusterDynamics, ThrusterParams

ROUND_OFF = 1e-12


def test_lag_step_response_is_one_minus_exp(thruster_params):
    tc = np.array([0.3, 0.4, 0.5, 0.6, 0.7, 0.8])
    th = ThrusterDynamics(dataclasses.replace(thruster_params, time_constant=tc))
    u = np.tile([10.0, 5.0], 6)
    dt = 0.05
    for k in range(1, 41):
        th.update(u, dt)
        expected = (1 - np.exp(-k * dt / tc))[:, None] * u.reshape(6, 2)
        # the lag is discretised exactly for a held command: agreement to round-off
        np.testing.assert_allclose(th.u.reshape(6, 2), expected, atol=ROUND_OFF * 10)


def test_output_is_the_mean_load_over_the_step(thruster_params):
    """tau over one step vs the exact mean of the lagged load, by quadrature of the ODE's
    solution, with the moment arms written out per thruster (not through T)."""
    from scipy.integrate import quad

    th = ThrusterDynamics(thruster_params)
    rng = np.random.default_rng(3)
    f0 = rng.uniform(-10, 10, 12)
    u = rng.uniform(-15, 15, 12)
    th.reset(f0)
    h, Tc = 0.05, thruster_params.time_constant[0]
    tau = th.update(u, h)

    def f(t):  # solution of Tc f' = u - f from f0, per component
        return u + (f0 - u) * np.exp(-t / Tc)

    x, y = np.asarray(thruster_params.x), np.asarray(thruster_params.y)
    exact = np.zeros(3)
    for i in range(6):
        fx = quad(lambda t, i=i: f(t)[2 * i], 0, h)[0] / h
        fy = quad(lambda t, i=i: f(t)[2 * i + 1], 0, h)[0] / h
        exact += [fx, fy, x[i] * fy - y[i] * fx]
    # trapezoid error of a mean: h^2 / 12 max|f''| = h^2 / 12 |u - f0| / Tc^2 per component,
    # summed over the thrusters (with their arms for N)
    d = np.abs(u - f0).reshape(6, 2)
    bound_f = h**2 / 12 / Tc**2 * d
    bound = np.array([bound_f[:, 0].sum(), bound_f[:, 1].sum(),
                      (np.abs(x) * bound_f[:, 1] + np.abs(y) * bound_f[:, 0]).sum()])
    assert np.all(np.abs(tau - exact) <= bound)
    assert np.all(np.abs(tau - exact) <= 2e-3 * np.abs(exact).max())  # 0.2 %


def test_azimuth_rate_limit(thruster_params):
    rate_deg = 30.0
    th = ThrusterDynamics(dataclasses.replace(thruster_params, azimuth_rate_limit_deg=rate_deg))
    th.reset(np.tile([20.0, 0.0], 6))  # all pointing forward at 20 N
    u = np.tile([-20.0, 0.0], 6)  # reverse
    dt = 0.05
    prev = th.azimuth
    for _ in range(200):
        th.update(u, dt)
        step = np.abs(np.angle(np.exp(1j * (th.azimuth - prev))))
        assert np.all(step <= np.radians(rate_deg) * dt + 1e-12)
        assert np.all(th.thrust <= 20.0 + 1e-12)
        prev = th.azimuth
    # after 10 s (a 180 deg turn takes 6 s) the reversal is complete up to the lag
    np.testing.assert_allclose(np.abs(th.azimuth), np.pi, atol=1e-9)
    np.testing.assert_allclose(th.thrust, 20.0, rtol=1e-3)


def test_no_rate_limit_is_linear_eq8(thruster_params):
    th = ThrusterDynamics(thruster_params)
    th.reset(np.tile([20.0, 0.0], 6))
    th.update(np.tile([-20.0, 0.0], 6), 0.5)  # one time constant
    # eq. (8) per component: f = u + (f0 - u) e^-1
    np.testing.assert_allclose(th.u[0], -20.0 + 40.0 * np.exp(-1.0), atol=1e-12)


def test_params_validation():
    with pytest.raises(ValueError, match="ThrusterParams.time_constant"):
        ThrusterParams(time_constant=(0.5, 0.5, 0.5, 0.5, 0.5, 0.0))
    with pytest.raises(ValueError, match="ThrusterParams.max_thrust"):
        ThrusterParams(max_thrust=(22, 22, 22, 45, 45))
