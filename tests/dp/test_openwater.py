"""Closed loop of the whole control application on the control plant model (open water)."""

import dataclasses

import numpy as np
import pytest

from dp import (
    ControlApplication,
    ControlPlantModel,
    DriftParams,
    KalmanObserver,
    KalmanObserverParams,
    NonlinearPID,
    NullspaceAllocator,
    PassiveObserver,
    PassiveObserverParams,
    PIDParams,
    ReferenceFilter,
    SensorParams,
    Sensors,
    ThrusterDynamics,
    make_drift,
    simulate_openwater,
    summarize,
)
from dp.frames import eta_n_from_t, wrap_angle
from dp.openwater import SUMMARY_KEYS

DT = 0.05


def make_app(vessel, thruster_params, setpoint, drift=None, extra=(), sensors=None, suite=1):
    return ControlApplication(
        vessel=vessel,
        sensors=Sensors(sensors if sensors is not None else SensorParams(seed=3)),
        observer=PassiveObserver(vessel, PassiveObserverParams(suite=suite)),
        extra_observers=list(extra),
        reference=ReferenceFilter(),
        controller=NonlinearPID(vessel),
        allocator=NullspaceAllocator(thruster_params),
        thrusters=ThrusterDynamics(thruster_params),
        drift=make_drift(drift if drift is not None else DriftParams(kind="none")),
        setpoint_n=np.asarray(setpoint, dtype=float),
    )


@pytest.mark.parametrize("suite", [1, 2])
def test_setpoint_change_without_overshoot(vessel, thruster_params, suite):
    """New setpoint 2.24 m and 10 deg away.

    Bounds: position overshoot along the step < 2 % of the step (observed ~0.5 %), cross-
    track deviation < 2 cm; heading overshoot < 15 % of the 10 deg step (observed ~11 %: eq.
    (25) feeds forward M nu_d_dot only, not D nu_d, and yaw damping D = 3205 N m s is large
    against Kp = 400 N m, so the integral charges during the turn). Settles within 1 cm.
    """
    sp = np.array([2.0, 1.0, np.radians(10.0)])
    app = make_app(vessel, thruster_params, sp, suite=suite)
    log, summary = simulate_openwater(app, ControlPlantModel(vessel), 250.0, DT)
    d = sp[:2] / np.linalg.norm(sp[:2])
    along = log["eta_n"][:, :2] @ d
    cross = log["eta_n"][:, :2] @ np.array([-d[1], d[0]])
    step = np.linalg.norm(sp[:2])
    assert along.max() - step < 0.02 * step
    assert np.abs(cross).max() < 0.02
    assert log["eta_n"][:, 2].max() - sp[2] < 0.15 * sp[2]
    assert np.hypot(*(log["eta_n"][-1, :2] - sp[:2])) < 0.01
    assert np.all(log["thrust"] <= thruster_params.max_thrust * (1 + 1e-12))
    assert set(summary) == set(SUMMARY_KEYS)


def test_holds_position_against_constant_bias(vessel, thruster_params):
    """Bias [30 N, -20 N, 50 N m] in {n} from t = 0: the integral action removes the offset.

    The slowest closed-loop pole is ~ -0.037 1/s (a 27 s time constant), so after 200 s the
    offset has decayed by e^-7; what is left is the noise response (a few mm). Bound:
    2 cm and 0.1 deg after 200 s.
    """
    bias = np.array([30.0, -20.0, 50.0])
    app = make_app(vessel, thruster_params, np.zeros(3))
    log, _ = simulate_openwater(app, ControlPlantModel(vessel, bias_n=bias), 300.0, DT)
    s = summarize(log, t_start=200.0)
    assert s["max_pos_err_n"] < 0.02
    assert s["max_heading_err_deg"] < 0.1
    # the observer's bias estimate holds the disturbance (1 N / 3 N m, see test_observers)
    np.testing.assert_allclose(log["xhat"][-200:, 6:].mean(axis=0), bias, atol=3.0)
    # Q includes the bias error (true bias known in open water) and never decreases
    assert np.all(np.diff(log["Q"]) >= 0)


def replay_observer(obs, log, period):
    """Run an observer on a log's measurements and commanded thrust, as the application does:
    reset to the true start (zero bias), then update(y_k, tau_alloc_{k-1}, period)."""
    x0 = np.concatenate([log["eta_n"][0], log["nu_b"][0], np.zeros(3)])
    obs.reset(x0)
    out = np.empty((len(log["t"]), 9))
    tau_prev = np.zeros(3)
    for k in range(len(log["t"])):
        out[k] = obs.update(log["y"][k], tau_prev, 0.0 if k == 0 else period)
        tau_prev = log["tau_alloc_b"][k]
    return out


def test_frames_and_extra_observers(vessel, thruster_params):
    """Elliptic drift: eta_n = eta_t - eta_id holds; extra observers do not act on the vessel."""
    drift = DriftParams()
    app1 = make_app(vessel, thruster_params, [0.5, 0.0, 0.0], drift=drift)
    extra = [
        PassiveObserver(vessel, PassiveObserverParams(suite=2)),
        KalmanObserver(vessel, KalmanObserverParams(suite=2)),
    ]
    app2 = make_app(vessel, thruster_params, [0.5, 0.0, 0.0], drift=drift, extra=extra)
    log1, _ = simulate_openwater(app1, ControlPlantModel(vessel), 60.0, DT)
    log2, s2 = simulate_openwater(app2, ControlPlantModel(vessel), 60.0, DT)
    np.testing.assert_array_equal(log1["eta_n"], log2["eta_n"])  # same seed, same loop
    assert log2["xhat_extra"].shape == (len(log2["t"]), 2, 9)
    assert log2["Q_extra"].shape == (len(log2["t"]), 2)
    eta_n = eta_n_from_t(log2["eta_t"], log2["eta_id_t"])
    np.testing.assert_allclose(eta_n, log2["eta_n"], atol=1e-12)
    # the drift of {n} is eq. (5) with eta_e = [a sin(alpha t), b (cos(alpha t) - 1), 0],
    # alpha = v_i / a (closed form written here): 11.9 m along x_t in 60 s
    t = log2["t"]
    al = drift.max_speed / drift.a
    closed = np.asarray(drift.eta0_t) + np.column_stack(
        [drift.a * np.sin(al * t), drift.b * (np.cos(al * t) - 1.0), np.zeros_like(t)])
    np.testing.assert_allclose(log2["eta_id_t"], closed, atol=1e-12)
    assert log2["eta_id_t"][-1, 0] - drift.eta0_t[0] > 11.0
    # extra observers track too
    err = log2["xhat_extra"][-1, :, :2] - log2["eta_n"][-1, :2]
    assert np.all(np.abs(err) < 0.02)
    # and each is the observer it claims to be: replaying the logged measurements and the
    # commanded thrust through a fresh suite-2 passive observer reproduces extra #0, while a
    # suite-1 one does not
    for suite, same in ((2, True), (1, False)):
        obs = PassiveObserver(vessel, PassiveObserverParams(suite=suite))
        xh = replay_observer(obs, log2, DT)
        dev = np.abs(xh - log2["xhat_extra"][:, 0]).max()
        assert (dev < 1e-9) if same else (dev > 1e-4), (suite, dev)


def test_dropout_in_the_loop(vessel, thruster_params):
    """10 s of total measurement loss while holding against a bias.

    The controller acts on the dead-reckoned estimate; the vessel drifts from where it was by
    less than 2 cm (estimate errors integrate as in test_observers), then recovers.
    """
    sens = SensorParams(seed=4, dropouts=((200.0, 210.0),))
    app = make_app(vessel, thruster_params, np.zeros(3), sensors=sens)
    plant = ControlPlantModel(vessel, bias_n=(10.0, 5.0, 0.0))
    log, _ = simulate_openwater(app, plant, 240.0, DT)
    t = log["t"]
    drop = (t >= 200.0) & (t < 210.0)
    assert np.all(np.isnan(log["y"][drop]))
    assert np.all(np.isfinite(log["tau_b"]))
    dist = np.hypot(log["eta_n"][:, 0], log["eta_n"][:, 1])
    before = dist[(t >= 190.0) & (t < 200.0)].max()
    assert dist[t >= 200.0].max() - before < 0.02
    assert dist[-1] < 0.02


def test_update_interface(vessel, thruster_params):
    app = make_app(vessel, thruster_params, np.zeros(3), drift=DriftParams())
    eta_t0 = np.array([10.5, -4.5, 0.0])
    app.reset(0.0, eta_t0, np.zeros(3))
    out = app.update(0.0, eta_t0, np.array([0.2, 0.0, 0.0]), DT)
    for name, shape in [
        ("tau_b", (3,)),
        ("tau_cmd_b", (3,)),
        ("tau_alloc_b", (3,)),
        ("thrust", (6,)),
        ("azimuth", (6,)),
        ("eta_id_t", (3,)),
        ("eta_n", (3,)),
        ("nu_b", (3,)),
        ("y", (6,)),
        ("xhat", (9,)),
        ("xhat_extra", (0, 9)),
        ("eta_d", (3,)),
        ("nu_d", (3,)),
        ("nu_d_dot", (3,)),
        ("Q_extra", (0,)),
    ]:
        assert np.shape(getattr(out, name)) == shape, name
    # at t0 the vessel is at the origin of {n} and moves with the ice: nu_b = 0
    np.testing.assert_allclose(out.eta_n, 0.0, atol=1e-12)
    np.testing.assert_allclose(out.nu_b, 0.0, atol=1e-12)
    assert 0.0 <= out.thrust_utilization <= 1.0
    with pytest.raises(ValueError, match="backwards"):
        app.update(-1.0, eta_t0, np.zeros(3), DT)
    assert abs(wrap_angle(out.eta_d[2])) < 1e-12


@pytest.mark.parametrize("produced", [True, False], ids=["observer_produced", "commanded"])
def test_measured_wind_is_fed_forward(vessel, thruster_params, produced):
    """A measured step wind is cancelled by tau_FF = -tau_wind (eq. 25).

    With feedforward only the 0.5 s thruster lag lets the wind act: an impulse of about
    |wind| T = 25 N s, a 1 cm/s kick on 2535 kg, so the excursion stays below 2 cm when the
    observer is fed the produced thrust (observed 1.5 cm). Fed the commanded thrust (the
    default, as on a real vessel) the observer does not see that impulse: it goes into the
    bias estimate, which then unwinds over the observer's slow bias modes, so the bound is
    5 cm (observed 3.4 cm). Without feedforward the PID has to build up the force from the
    position error (several times more excursion) in both cases."""
    wind = np.array([40.0, -30.0, 60.0])

    def wind_b(t):
        return wind if t >= 20.0 else np.zeros(3)

    results = {}
    for ff in (True, False):
        app = make_app(vessel, thruster_params, np.zeros(3))
        app.observer_uses_produced_thrust = produced
        app.controller = NonlinearPID(vessel, dataclasses.replace(PIDParams(), feedforward=ff))
        app.wind_b = wind_b
        plant = ControlPlantModel(vessel, wind_b=wind_b)
        log, _ = simulate_openwater(app, plant, 80.0, DT)
        results[ff] = np.hypot(log["eta_n"][:, 0], log["eta_n"][:, 1]).max()
    assert results[True] < (0.02 if produced else 0.05)
    assert results[False] > 3.0 * results[True]


def test_reset_from_tank_uses_relative_velocity(vessel, thruster_params):
    """A vessel at rest in {t} with {n} drifting at 0.2 m/s moves at -0.2 m/s relative to {n}."""
    app = make_app(vessel, thruster_params, np.zeros(3), drift=DriftParams())
    eta_t0 = np.array([10.5, -4.5, 0.0])
    app.reset_from_tank(0.0, eta_t0, np.zeros(3))
    np.testing.assert_allclose(app.observer.xhat[3:6], [-0.2, 0.0, 0.0], atol=1e-12)
    out = app.update(0.0, eta_t0, np.zeros(3), DT)
    np.testing.assert_allclose(out.nu_b, [-0.2, 0.0, 0.0], atol=1e-12)
