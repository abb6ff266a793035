"""Azimuth and thrust rate limits: the allocator's commands are reachable, the thruster model
obeys the same limits, and the application passes its control period to the allocator."""

import dataclasses

import numpy as np
import pytest

from dp import (
    NullspaceAllocator,
    PseudoInverseAllocator,
    ThrusterDynamics,
    ThrusterParams,
)
from dp.frames import wrap_angle

RATE_DEG = 66.0  # deg/s, the scenarios' assumed value
RAMP = 1.8  # s from zero to full thrust
DT = 0.05
#: limits hold to round-off
EPS = 1e-9


def limited(**kw):
    return dataclasses.replace(ThrusterParams(), azimuth_rate_limit_deg=RATE_DEG,
                               thrust_ramp_time=RAMP, **kw)


def _rates(results):
    az = np.array([r.azimuth for r in results])
    f = np.array([r.thrust for r in results])
    return np.abs(wrap_angle(np.diff(az, axis=0))), np.abs(np.diff(f, axis=0))


@pytest.mark.parametrize("cls", [NullspaceAllocator, PseudoInverseAllocator])
def test_allocator_commands_respect_the_rate_limits(cls):
    """A command that reverses surge and swings sway every 2 s: unlimited, the optimal
    azimuths jump by up to 180 deg between periods; limited, no step exceeds the rates."""
    tp = limited()
    alloc = cls(tp)
    free = cls(ThrusterParams())
    taus = [np.array([60.0 * np.sign(np.sin(np.pi * k * DT / 2)), 30.0 * np.cos(k * DT), 5.0])
            for k in range(400)]
    res = [alloc.allocate(t, DT) for t in taus]
    ref = [free.allocate(t, DT) for t in taus]
    d_az, d_f = _rates(res)
    assert np.all(d_az <= np.radians(RATE_DEG) * DT + EPS)
    assert np.all(d_f <= tp.thrust_rate_limit * DT + EPS)
    assert np.all(np.array([r.thrust for r in res]) <= tp.max_thrust + EPS)
    # the limits bind: the unlimited allocation jumps further, and the limited one reports
    # that it did not produce tau (rate-limited, not saturated: 60 N is within the thrusters'
    # magnitudes, as the unlimited allocation shows)
    d_az_free, _ = _rates(ref)
    assert d_az_free.max() > 3 * np.radians(RATE_DEG) * DT
    assert any(r.rate_limited for r in res)
    assert not any(r.saturated for r in ref)
    for r, q in zip(res, ref):
        assert r.rate_limited == (np.abs(r.tau_achieved - q.tau_achieved).max() > 1e-6)
    # what it reports is what it commands
    for r in res:
        np.testing.assert_allclose(r.tau_achieved, alloc.T @ r.u, atol=1e-12)


def test_reachable_commands_are_unchanged():
    """A slowly varying command is reachable: the limited allocation equals the plain one."""
    alloc = NullspaceAllocator(limited())
    free = NullspaceAllocator(ThrusterParams())
    # start both from the same previous command
    tau0 = np.array([20.0, 5.0, 3.0])
    for _ in range(200):  # ramp up within the thrust rate
        alloc.allocate(tau0, DT)
    for k in range(100):
        tau = tau0 + np.array([0.5, -0.3, 0.2]) * np.sin(0.2 * k * DT)
        a, b = alloc.allocate(tau, DT), free.allocate(tau)
        np.testing.assert_allclose(a.u, b.u, atol=1e-12)
        assert not a.saturated and not a.rate_limited
    # without dt (the allocation unit tests) nothing is limited
    np.testing.assert_allclose(alloc.allocate(-tau0).u, free.allocate(-tau0).u, atol=1e-12)


def test_thruster_model_obeys_the_thrust_rate():
    th = ThrusterDynamics(dataclasses.replace(ThrusterParams(), thrust_ramp_time=RAMP))
    u = np.tile([40.0, 0.0], 6)  # above the bow thrusters' rating on purpose: a big step
    prev = th.thrust
    for _ in range(100):
        th.update(u, DT)
        assert np.all(th.thrust - prev <= th.params.thrust_rate_limit * DT + EPS)
        prev = th.thrust
    # the first-order lag alone would reach 1 - exp(-0.1) of the step in the first period:
    th2 = ThrusterDynamics(ThrusterParams())
    th2.update(u, DT)
    assert th2.thrust[0] > ThrusterParams().max_thrust[0] / RAMP * DT  # so the limit bound


def test_application_hands_its_period_to_the_allocator(vessel):
    """Inside ControlApplication the commanded azimuths turn at most 66 deg/s."""
    from dp import ControlApplication, ControlPlantModel, PassiveObserver, Sensors
    from dp.openwater import simulate_openwater

    tp = limited()
    app = ControlApplication(vessel, Sensors(), PassiveObserver(vessel),
                             allocator=NullspaceAllocator(tp), thrusters=ThrusterDynamics(tp),
                             setpoint_n=[1.0, -1.0, np.radians(20.0)])
    plant = ControlPlantModel(vessel, bias_n=[-30.0, 20.0, 10.0])
    log, _ = simulate_openwater(app, plant, 30.0, DT)
    d_az = np.abs(wrap_angle(np.diff(log["azimuth"], axis=0)))
    d_f = np.abs(np.diff(log["thrust"], axis=0))
    assert np.all(d_az <= np.radians(RATE_DEG) * DT + EPS)
    assert np.all(d_f <= tp.thrust_rate_limit * DT + EPS)
