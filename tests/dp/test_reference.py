"""Third-order reference filter: linear response, saturations, no overshoot."""

import numpy as np
import pytest
from scipy import signal

from dp import ReferenceFilter, ReferenceFilterParams
from dp.frames import wrap_angle


def test_small_step_matches_third_order_transfer_function():
    p = ReferenceFilterParams()
    ref = ReferenceFilter(p, max_step=0.005)
    ref.reset(np.zeros(3))
    r = np.array([0.01, 0.01, 0.001])  # small: no saturation
    dt, n = 0.05, 1200
    out = np.array([ref.update(r, dt).eta_d for _ in range(n)])
    t = dt * np.arange(1, n + 1)
    w, z = p.natural_frequency[0], p.relative_damping[0]
    sys = signal.lti([w**3], np.polymul([1, w], [1, 2 * z * w, w**2]))
    _, expected = signal.step(sys, T=np.concatenate([[0.0], t]))  # lsim starts at T[0]
    expected = expected[1:]
    # semi-implicit Euler at 5 ms: error O(omega h) ~ 0.1 % of the step
    np.testing.assert_allclose(out[:, 0], r[0] * expected, atol=2e-3 * r[0])


def test_large_step_respects_limits_without_overshoot():
    p = ReferenceFilterParams()
    ref = ReferenceFilter(p)
    ref.reset(np.zeros(3))
    r = np.array([5.0, -3.0, np.radians(60)])
    outs = [ref.update(r, 0.05) for _ in range(4000)]
    eta = np.array([o.eta_d for o in outs])
    v = np.array([o.eta_d_dot for o in outs])
    a = np.array([o.eta_d_ddot for o in outs])
    assert np.all(np.abs(v) <= p.max_velocity + 1e-12)
    assert np.all(np.abs(a) <= p.max_acceleration + 1e-12)
    assert np.max(np.abs(v[:, 0])) == pytest.approx(p.max_velocity[0])  # limit reached
    # zeta = 1: no overshoot beyond round-off
    assert eta[:, 0].max() <= r[0] + 1e-9
    assert eta[:, 1].min() >= r[1] - 1e-9
    assert eta[:, 2].max() <= r[2] + 1e-9
    np.testing.assert_allclose(eta[-1], r, atol=1e-4)


def _saturated_filter_ode(p, r, t):
    """The continuous filter of the module docstring, with both saturations, by solve_ivp.

    ``r_f' = omega (r - r_f)``, ``a = sat_amax(omega^2 (r_f - eta) - 2 zeta omega v)``,
    ``v' = a`` except at the velocity limit pushing outwards (``v' = 0``), ``eta' = v``.
    """
    from scipy.integrate import solve_ivp

    out = np.empty((3, len(t)))
    for i in range(3):
        w, z = p.natural_frequency[i], p.relative_damping[i]
        vmax, amax = p.max_velocity[i], p.max_acceleration[i]

        def f(_t, x, i=i, w=w, z=z, vmax=vmax, amax=amax):
            rf, e, v = x
            a = min(max(w * w * (rf - e) - 2 * z * w * v, -amax), amax)
            if abs(v) >= vmax and a * v > 0:
                a = 0.0
            return [w * (r[i] - rf), v, a]

        sol = solve_ivp(f, (0.0, t[-1]), [0.0, 0.0, 0.0], t_eval=t, max_step=0.01,
                        rtol=1e-9, atol=1e-12)
        out[i] = sol.y[1]
    return out.T


def test_large_step_converges_to_the_saturated_ode():
    """The discrete recursion against the continuous saturated filter (an ODE solver): the
    error is first order in the internal step (measured 0.19-0.36 % of the step at 50 ms)."""
    p = ReferenceFilterParams()
    r = np.array([5.0, -3.0, np.radians(60)])
    t = 0.05 * np.arange(1, 4001)
    ode = _saturated_filter_ode(p, r, t)
    err = {}
    for h in (0.05, 0.01):
        ref = ReferenceFilter(p, max_step=h)
        ref.reset(np.zeros(3))
        eta = np.array([ref.update(r, 0.05).eta_d for _ in range(len(t))])
        err[h] = np.abs(eta - ode).max(axis=0)
    assert np.all(err[0.05] < 5e-3 * np.abs(r))  # 0.5 % of the step at 50 ms
    assert np.all(err[0.05] / err[0.01] > 4.0)  # first order: 5x smaller step, ~5x error


def test_heading_goes_the_short_way():
    ref = ReferenceFilter()
    ref.reset(np.array([0.0, 0.0, np.radians(170)]))
    target = np.array([0.0, 0.0, np.radians(-170)])
    psi = np.array([ref.update(target, 0.05).eta_d[2] for _ in range(3000)])
    # passes through 180 deg, never through 0
    assert np.all(np.abs(psi) > np.radians(165))
    assert abs(wrap_angle(psi[-1] - target[2])) < 1e-4


def test_body_frame_outputs():
    ref = ReferenceFilter()
    ref.reset(np.array([0.0, 0.0, np.pi / 2]), eta_d_dot0=[0.05, 0.0, 0.0])
    o = ref.output()
    # moving along +x of {n} while heading +90 deg: a sway-to-port motion, v = -0.05
    np.testing.assert_allclose(o.nu_d, [0.0, -0.05, 0.0], atol=1e-12)
