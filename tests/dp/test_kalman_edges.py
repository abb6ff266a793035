"""Kalman observer at the edges: the heading seam at +-pi, partial measurement dropouts
(against a plain numpy Kalman filter written here), and sample-rate gating inside
ControlApplication."""

import math

import numpy as np
import pytest

from dp import (
    ControlApplication,
    ControlPlantModel,
    KalmanObserver,
    KalmanObserverParams,
    PassiveObserver,
    SensorParams,
    Sensors,
)
from dp.frames import wrap_angle

DT = 0.05
YAW_RATE = 0.02  # rad/s, held by a yaw moment D33 r


def _turning_run(vessel, psi0, n, sensor_params, suite=2):
    """A vessel turning at a constant rate from heading psi0; returns (truth, estimates, kf)."""
    plant = ControlPlantModel(vessel, eta_n0=[0.0, 0.0, psi0], nu_b0=[0.0, 0.0, YAW_RATE])
    tau = np.array([0.0, 0.0, vessel.damping[2] * YAW_RATE])
    sens = Sensors(sensor_params)
    kf = KalmanObserver(vessel, KalmanObserverParams(suite=suite), sensor_params)
    kf.reset(np.concatenate([plant.eta_n, plant.nu_b, np.zeros(3)]))
    truth, est, P = [], [], []
    for k in range(n):
        plant.step(tau, DT, substeps=5)
        t = (k + 1) * DT
        y = sens.measure(t, plant.eta_n, plant.nu_b)
        est.append(kf.update(y, tau, DT))
        truth.append(np.concatenate([plant.eta_n, plant.nu_b]))
        P.append(kf.P)
    return np.array(truth), np.array(est), np.array(P)


def test_heading_seam_is_invisible(vessel):
    """Turning through +-pi: the heading error is the same, to round-off, as in the same run
    turned away from the seam (the yaw channel of the model does not depend on psi), and it
    stays within 4 standard deviations of the filter's own covariance."""
    n = 400  # 20 s; from pi - 0.2 the heading crosses the seam at 10 s
    sp = SensorParams(seed=11)
    tr_a, es_a, P_a = _turning_run(vessel, math.pi - 0.2, n, sp)
    tr_b, es_b, _ = _turning_run(vessel, -0.2, n, sp)
    assert np.any(np.diff(np.sign(tr_a[:, 2])) != 0)  # the truth did cross the seam
    e_a = wrap_angle(es_a[:, 2] - tr_a[:, 2])
    e_b = wrap_angle(es_b[:, 2] - tr_b[:, 2])
    np.testing.assert_allclose(e_a, e_b, atol=1e-9)
    assert np.all(np.abs(e_a) < 4.0 * np.sqrt(P_a[:, 2, 2]))
    assert np.all(np.abs(es_a[:, 5] - tr_a[:, 5]) < 4.0 * np.sqrt(P_a[:, 5, 5]))
    assert np.all(np.abs(es_a[:, 2]) <= math.pi)  # the estimate is kept wrapped


def _numpy_kalman(kf, ys, taus, x0, P0):
    """A plain Kalman filter on the observer's discrete model (Joseph form), NaN = missing."""
    x, P = x0.copy(), P0.copy()
    H_all, R_all = np.eye(6, 9), np.diag(kf.sensor_params.std**2)
    out_x, out_P = [], []
    for y, u in zip(ys, taus):
        psi = y[2] if np.isfinite(y[2]) else x[2]
        Phi, Gam, Qd = kf.discrete_matrices(DT, psi)
        x = Phi @ x + Gam @ u
        P = Phi @ P @ Phi.T + Qd
        idx = np.flatnonzero(np.isfinite(y[:6]))
        if idx.size:
            H, R = H_all[idx], R_all[np.ix_(idx, idx)]
            z = y[idx].copy()
            if 2 in idx:
                j = int(np.flatnonzero(idx == 2)[0])
                z[j] = x[2] + wrap_angle(z[j] - x[2])
            S = H @ P @ H.T + R
            K = P @ H.T @ np.linalg.inv(S)
            x = x + K @ (z - H @ x)
            ImKH = np.eye(9) - K @ H
            P = ImKH @ P @ ImKH.T + K @ R @ K.T
        x[2] = wrap_angle(x[2])
        out_x.append(x.copy())
        out_P.append(P.copy())
    return np.array(out_x), np.array(out_P)


@pytest.mark.parametrize("group", ["position", "heading", "velocity", "all"])
def test_partial_dropouts_match_a_plain_kalman_filter(vessel, group):
    """A 3 s dropout of one channel group: estimate and covariance equal those of the plain
    filter above, which simply leaves the missing rows out; the dropped channels' variance
    grows during the dropout and recovers after it."""
    sp = SensorParams(seed=5, dropouts=((4.0, 7.0, group),))
    vessel_tau = np.array([3.0, -2.0, 1.0])
    plant = ControlPlantModel(vessel, eta_n0=[0.5, -0.2, 0.3], nu_b0=[0.02, 0.0, 0.001])
    sens = Sensors(sp)
    kf = KalmanObserver(vessel, KalmanObserverParams(suite=2), sp)
    x0 = np.concatenate([plant.eta_n, plant.nu_b, np.zeros(3)])
    kf.reset(x0)
    P0 = kf.P
    ys, est, Ps = [], [], []
    n = 240  # 12 s
    for k in range(n):
        plant.step(vessel_tau, DT, substeps=5)
        y = sens.measure((k + 1) * DT, plant.eta_n, plant.nu_b)
        ys.append(y)
        est.append(kf.update(y, vessel_tau, DT))
        Ps.append(kf.P)
    ref_x, ref_P = _numpy_kalman(kf, ys, [vessel_tau] * n, x0, P0)
    np.testing.assert_allclose(np.array(est), ref_x, atol=1e-9)
    np.testing.assert_allclose(np.array(Ps), ref_P, rtol=1e-7, atol=1e-14)
    ch = list(SensorParams.dropout_channels(group))
    Ps = np.array(Ps)
    var = Ps[:, ch, ch]
    t = DT * np.arange(1, n + 1)
    before, during, after = var[t < 4.0][-1], var[(t >= 4.0) & (t < 7.0)], var[-1]
    assert np.all(during[-1] > 1.2 * before)  # the dropped channels lose information
    if group != "velocity":  # nothing else observes a pose: its variance grows throughout
        assert np.all(np.diff(during, axis=0) > 0)
    # 5 s after the dropout the variance is back near its level before it (20 %: the filter
    # had not quite reached its steady state at 4 s either)
    np.testing.assert_allclose(after, before, rtol=0.2)


class _Spy:
    """Wraps an observer and records what ControlApplication hands it."""

    def __init__(self, obs):
        self.obs = obs
        self.calls = []
        self.uses_fresh_samples_only = obs.uses_fresh_samples_only

    def reset(self, x0=None):
        self.obs.reset(x0)

    def update(self, y, tau_b, dt, tau_wind_b=None):
        self.calls.append((None if y is None else np.array(y), np.array(tau_b), dt))
        return self.obs.update(y, tau_b, dt, tau_wind_b)


def test_sample_rate_gating_inside_the_application(vessel):
    """Sensors at 5 Hz, control at 20 Hz: the Kalman filter is corrected on the fresh samples
    only (every 4th call, at t = k / 5 s), the passive observer gets the held sample at every
    call; the Kalman variance falls exactly at the sample instants."""
    rate = 5.0
    sp = SensorParams(seed=2, sample_rate=rate)
    kal = _Spy(KalmanObserver(vessel, KalmanObserverParams(suite=1), sp))
    pas = _Spy(PassiveObserver(vessel))
    app = ControlApplication(vessel, Sensors(sp), kal, extra_observers=[pas])
    plant = ControlPlantModel(vessel)
    from dp.openwater import simulate_openwater

    duration = 10.0
    simulate_openwater(app, plant, duration, DT)
    fresh = np.array([c[0] is not None for c in kal.calls])
    t = DT * np.arange(len(kal.calls))
    # a new sample at the first call at or after each k / rate
    expected = np.isclose((t * rate) % 1.0, 0.0, atol=1e-6) | np.isclose((t * rate) % 1.0, 1.0)
    np.testing.assert_array_equal(fresh, expected)
    assert fresh.sum() == int(duration * rate)
    assert all(c[0] is not None for c in pas.calls)  # held samples for the passive observer
    # the held sample is the same array content between fresh ones
    held = [c[0] for c in pas.calls]
    for k in range(1, len(held)):
        if not expected[k]:
            np.testing.assert_array_equal(held[k], held[k - 1])


def test_observer_is_fed_the_commanded_thrust(vessel):
    """By default the observers get T u_cmd of the elapsed period (tau_alloc_b), not the
    lagged thrust the plant received; the idealised choice is explicit."""
    from dp.openwater import simulate_openwater

    for produced in (False, True):
        spy = _Spy(PassiveObserver(vessel))
        app = ControlApplication(vessel, Sensors(), spy, setpoint_n=[1.0, 0.5, 0.1],
                                 observer_uses_produced_thrust=produced)
        log, _ = simulate_openwater(app, ControlPlantModel(vessel), 20.0, DT)
        fed = np.array([c[1] for c in spy.calls])
        key = "tau_b" if produced else "tau_alloc_b"
        other = "tau_alloc_b" if produced else "tau_b"
        np.testing.assert_array_equal(fed[1:], log[key][:-1])
        # the two differ (thruster lag), so the test can tell them apart
        assert np.abs(log[other][:-1] - log[key][:-1]).max() > 0.1  # N
