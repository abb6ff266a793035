"""Nonlinear PID of eqs. (24)-(26): closed-loop poles, step response, feedforward, windup."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from dp import ControlPlantModel, NonlinearPID, PIDParams, pid_closed_loop_poles

DT = 0.01  # s; fine control period so the sampled loop approximates the continuous one


def test_poles_are_eigenvalues_of_the_closed_loop_state_matrix(vessel):
    """Poles vs the eigenvalues of the closed loop written from the equations of motion.

    Per DOF, state ``[z, e, e_dot]`` (z the integral of e): ``z' = e``, ``e' = e_dot``,
    ``M e_dot' = -D e_dot - Kp e - Kd e_dot - Ki z``; no polynomial is formed here.
    """
    p = PIDParams()
    poles = pid_closed_loop_poles(vessel, p)
    for i in range(3):
        m, d = vessel.mass[i], vessel.damping[i]
        A = np.array([[0.0, 1.0, 0.0],
                      [0.0, 0.0, 1.0],
                      [-p.Ki[i] / m, -p.Kp[i] / m, -(d + p.Kd[i]) / m]])
        eig = np.sort_complex(np.linalg.eigvals(A))
        np.testing.assert_allclose(np.sort_complex(poles[i]), eig, atol=1e-9)
    assert np.all(poles.real < 0)  # Table 6 gains: stable closed loop in every DOF
    # dominant complex pair in surge (our computation from Table 6): omega_n ~ 0.254 rad/s,
    # zeta ~ 0.76; the integral pole at ~ -0.037 1/s
    pair = poles[0][np.abs(poles[0].imag) > 0][0]
    assert abs(pair) == pytest.approx(0.2544, abs=2e-3)
    assert -pair.real / abs(pair) == pytest.approx(0.762, abs=5e-3)


@pytest.mark.parametrize("dof", [0, 1, 2])
def test_bandwidth_is_where_a_tracked_sinusoid_falls_to_minus_3_db(vessel, dof):
    """Drive the PID + plant (the code, sampled at 10 ms) with a sinusoidal setpoint at the
    computed bandwidth: the steady-state amplitude ratio must be 1/sqrt(2)."""
    from dp import pid_bandwidth_hz

    p = dataclasses.replace(PIDParams(), feedforward=False)
    fb = pid_bandwidth_hz(vessel, p)[dof]
    w = 2 * np.pi * fb
    amp = 0.05 if dof < 2 else np.radians(1.0)  # small: the yaw loop stays linear
    pid = NonlinearPID(vessel, p)
    plant = ControlPlantModel(vessel)
    dt = DT
    n_per = int(round(1.0 / fb / dt))
    n = 12 * n_per  # the slow integral pole (about 0.006 Hz) decays over the first periods
    z3 = np.zeros(3)
    out = np.empty(n)
    for k in range(n):
        t = k * dt
        eta_d = z3.copy()
        nu_d = z3.copy()
        eta_d[dof] = amp * np.sin(w * t)
        nu_d[dof] = amp * w * np.cos(w * t)
        tau = pid.update(plant.eta_n, plant.nu_b, eta_d, nu_d, z3, dt)
        plant.step(tau, dt)
        out[k] = plant.eta_n[dof]
    tail = out[-4 * n_per:]
    t_tail = dt * np.arange(n - 4 * n_per + 1, n + 1)
    # least-squares sine fit at the drive frequency (removes the leftover slow transient)
    X = np.column_stack([np.sin(w * t_tail), np.cos(w * t_tail), np.ones_like(t_tail),
                         t_tail])
    c, *_ = np.linalg.lstsq(X, tail, rcond=None)
    ratio = np.hypot(c[0], c[1]) / amp
    # sampled control (zero-order hold of 10 ms against periods of 11-56 s) and the fit: 1 %
    assert ratio == pytest.approx(2**-0.5, rel=0.01)


def test_bandwidth_figures_vs_paper(vessel):
    """Table 6 with eqs. (28)-(29) give about 0.09, 0.09, 0.02 Hz, not the paper's
    f_b = [1.83, 1.83, 1.45] Hz; the discrepancy is recorded in data/dypic/assumptions.toml."""
    from dp import pid_bandwidth_hz

    fb = pid_bandwidth_hz(vessel, PIDParams())
    np.testing.assert_allclose(fb, [0.0878, 0.0866, 0.0177], atol=5e-4)
    assert np.all(fb < np.array([1.83, 1.83, 1.45]) / 10)


@pytest.mark.parametrize("dof", [0, 1, 2])
def test_step_response_matches_analytic_closed_loop(vessel, dof):
    """PID on the true state vs the continuous closed loop built from the designed poles."""
    p = dataclasses.replace(PIDParams(), feedforward=False)
    pid = NonlinearPID(vessel, p)
    e0 = np.zeros(3)
    e0[dof] = 0.1 if dof < 2 else np.radians(3.0)
    plant = ControlPlantModel(vessel, eta_n0=e0)
    n = int(120.0 / DT)
    sim = np.empty(n)
    z3 = np.zeros(3)
    for k in range(n):
        sim[k] = plant.eta_n[dof]
        tau = pid.update(plant.eta_n, plant.nu_b, z3, z3, z3, DT)
        plant.step(tau, DT)
    # analytic: state [int e, e, e_dot] with the companion matrix of the pole polynomial
    poles = pid_closed_loop_poles(vessel, p)[dof]
    c = np.real(np.poly(poles))  # monic: s^3 + c1 s^2 + c2 s + c3
    A = np.array([[0, 1, 0], [0, 0, 1], [-c[3], -c[2], -c[1]]])
    x0 = np.array([0.0, e0[dof], 0.0])
    t = np.arange(n) * DT
    ana = np.array([(scipy.linalg.expm(A * tk) @ x0)[1] for tk in t[::100]])
    # sampled PID (rectangle-rule integral, zero-order hold): deviation O(dt) ~ 1 % of e0
    np.testing.assert_allclose(sim[::100], ana, atol=0.01 * e0[dof])


def test_feedforward_only_when_errors_vanish(vessel):
    pid = NonlinearPID(vessel)
    nu_d_dot = np.array([0.01, -0.02, 0.001])
    wind = np.array([3.0, -4.0, 5.0])
    z3 = np.zeros(3)
    tau = pid.update(z3, z3, z3, z3, nu_d_dot, 0.05, wind)
    np.testing.assert_allclose(tau, vessel.mass * nu_d_dot - wind, atol=1e-12)
    off = NonlinearPID(vessel, dataclasses.replace(PIDParams(), feedforward=False))
    np.testing.assert_allclose(off.update(z3, z3, z3, z3, nu_d_dot, 0.05, wind), 0.0)


def test_proportional_acts_in_body_frame(vessel):
    pid = NonlinearPID(vessel, dataclasses.replace(PIDParams(), Ki=(0, 0, 0)))
    z3 = np.zeros(3)
    # vessel heading 90 deg, 1 m north of the setpoint: surge error in {b} is +1 m
    tau = pid.update(np.array([1.0, 0.0, np.pi / 2]), z3, [0, 0, np.pi / 2], z3, z3, 0.05)
    np.testing.assert_allclose(tau, [0.0, 200.0, 0.0], atol=1e-9)


def test_anti_windup_clamp_and_conditional_integration(vessel):
    p = dataclasses.replace(PIDParams(), anti_windup=True, integral_limit=(10.0, 10.0, 20.0))
    pid = NonlinearPID(vessel, p)
    z3 = np.zeros(3)
    eta = np.array([1.0, 1.0, 0.1])
    for _ in range(1000):
        pid.update(eta, z3, z3, z3, z3, 0.05)
    np.testing.assert_allclose(np.abs(p.Ki * pid.integral_n), [10.0, 10.0, 20.0], rtol=1e-12)
    before = pid.integral_n
    pid.reset(before * 0.5)
    pid.update(eta, z3, z3, z3, z3, 0.05, saturated=True)
    np.testing.assert_allclose(pid.integral_n, before * 0.5)  # frozen while saturated
    # default (paper): no anti-windup, the integral grows without bound
    plain = NonlinearPID(vessel)
    for _ in range(1000):
        plain.update(eta, z3, z3, z3, z3, 0.05, saturated=True)
    np.testing.assert_allclose(plain.integral_n, eta * 50.0, rtol=1e-9)
