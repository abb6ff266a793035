"""The closed loop in the ice tank with no ice on the vessel against dp.simulate_openwater.

Same scenario, gains, seeds, setpoints and start; the open-water plant is the tank's vessel
model (M, D and the Coriolis-centripetal term) integrated by RK4. With the application run at
t = 0, P, 2P, ... in both and tau_b applied in {b} over the period after each call, the two
runs may differ only by the tank's first-order vessel integrator: the difference must be
small and halve with the tank's time step. A wrong period timing (a dead first period), a
frame slip of tau_b or of the start velocity would leave a difference that does not shrink.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dp import params as P
from dp.frames import wrap_angle
from dp.openwater import simulate_openwater
from dp.plant import rk4_step
from icetank.build import build_control_app
from icetank.closed_loop import ClosedLoop
from icetank.scenario import load_scenario

from .conftest import DATA

NO_ICE = [
    "tank.length=24.0", "tank.width=10.0", "ice.concentration=0.01", "ice.clear_zone=3.0",
    "ice.floe_size.mean=0.5", "ice.floe_size.min=0.3", "ice.floe_size.max=0.8",
    "ice.floe_size.std=0.1", 'drift.kind="none"', "drift.eta0_t=[12.0,-5.0,0.0]",
    "run.duration=30.0", "run.snapshot_interval=0.0",
]
SP_NEW = np.array([0.3, -0.2, math.radians(5.0)])  # setpoint step in {n}, m, m, rad
DURATION = 30.0


class RigidBodyPlant:
    """eta_dot = R nu, M nu_dot + C(nu) nu + D nu = tau (the tank's vessel model), RK4."""

    def __init__(self, vessel, eta_n0):
        self.M = np.asarray(vessel.mass, float)
        self.D = np.asarray(vessel.damping, float)
        self.eta_n0 = np.asarray(eta_n0, float)
        self.bias_n = np.zeros(3)
        self.reset()

    def reset(self):
        self._x = np.concatenate([self.eta_n0, np.zeros(3)])

    @property
    def eta_n(self):
        return self._x[:3].copy()

    @property
    def nu_b(self):
        return self._x[3:].copy()

    def step(self, tau_b, dt, substeps=1):
        M, D = self.M, self.D
        tau = np.asarray(tau_b, float)

        def f(x):
            c, s = math.cos(x[2]), math.sin(x[2])
            u, v, r = x[3:]
            cor = np.array([-M[1] * r * v, M[0] * r * u, (M[1] - M[0]) * u * v])
            return np.concatenate([[c * u - s * v, s * u + c * v, r],
                                   (tau - cor - D * x[3:]) / M])

        h = dt / substeps
        for _ in range(substeps):
            self._x = rk4_step(f, self._x, h)


def _tank_run(dt):
    sc = load_scenario(DATA / "case1.toml", [*NO_ICE, f"solver.dt={dt}"])
    loop = ClosedLoop(sc)
    try:
        loop.app.set_setpoint(SP_NEW)
        eta_n, ice = [], []
        n = int(round(DURATION / sc.control.period))
        for _ in range(n):
            res, out = loop.step()
            eta_n.append(out.eta_n)
            ice.append(res.tau_ice_b)
    finally:
        loop.close()
    return sc, np.array(eta_n), np.array(ice)


def _openwater_run(sc):
    app = build_control_app(sc, drift=False)
    app.set_setpoint(SP_NEW)
    vessel = P.VesselModel(mass=tuple(sc.vessel.mass), damping=tuple(sc.vessel.damping))
    sp0 = np.array([*sc.control.setpoint, math.radians(sc.control.heading_setpoint_deg)])
    plant = RigidBodyPlant(vessel, sp0)
    log, _ = simulate_openwater(app, plant, DURATION + sc.control.period, sc.control.period,
                                dt_plant=sc.solver.dt, use_true_bias=False)
    return log["eta_n"][1:]  # t = P, 2P, ...: the times the tank reports


@pytest.mark.slow
def test_closed_loop_without_ice_is_the_openwater_simulation():
    diffs = {}
    for dt in (0.01, 0.005):
        sc, eta_tank, ice = _tank_run(dt)
        assert np.all(ice == 0.0)  # no floe touched the vessel: a pure open-water run
        eta_ow = _openwater_run(sc)
        d = eta_tank - eta_ow
        d[:, 2] = wrap_angle(d[:, 2])
        diffs[dt] = d
        # the run did move: 0.36 m and 5 deg towards the new setpoint
        assert np.hypot(*(eta_tank[-1, :2] - eta_tank[0, :2])) > 0.2
        assert eta_tank[-1, 2] - eta_tank[0, 2] > math.radians(3.0)
    pos = {dt: np.hypot(diffs[dt][:, 0], diffs[dt][:, 1]).max() for dt in diffs}
    yaw = {dt: np.abs(diffs[dt][:, 2]).max() for dt in diffs}
    # first-order integrator error of the tank's vessel (see tests/taichi_ice/
    # test_vessel_motion.py): ~1e-5 m per second of run at these speeds; 1 mm is a 30x margin
    assert pos[0.01] < 1e-3
    assert yaw[0.01] < 1e-4  # rad
    assert 1.6 < pos[0.01] / pos[0.005] < 2.4  # and it halves with dt: nothing else is left
    assert 1.6 < yaw[0.01] / yaw[0.005] < 2.4
