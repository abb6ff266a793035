"""Thruster failures: allocation over the remaining thrusters (closed-form cases), the trip."""

import numpy as np
import pytest

from dp import (
    AllocationParams,
    NullspaceAllocator,
    PseudoInverseAllocator,
    ThrusterParams,
    thrust_configuration_matrix,
)
from dp.failures import FailureSchedule, ThrusterFailure
from dp.frames import DOF
from dp.thrusters import ThrusterDynamics

THR = ThrusterParams()
F_MAX = np.asarray(THR.max_thrust)
T = thrust_configuration_matrix(THR.x, THR.y)
# Round-off of a 3x12 pseudo-inverse solve with forces up to ~400 N: ~1e-12 relative.
EXACT = 1e-9


def _avail(*failed):
    a = np.ones(6, bool)
    a[list(failed)] = False
    return a


@pytest.mark.parametrize("cls", [NullspaceAllocator, PseudoInverseAllocator])
@pytest.mark.parametrize("failed", [(3,), (0, 4), (2, 5)])
def test_remaining_thrusters_meet_a_feasible_load_exactly(cls, failed):
    """Closed form: the weighted minimum-norm solution on the remaining columns of T."""
    al = cls(THR)
    al.set_available(_avail(*failed))
    tau = np.array([30.0, -20.0, 15.0])
    res = al.allocate(tau)
    assert not res.saturated
    np.testing.assert_allclose(res.tau_achieved, tau, rtol=0, atol=EXACT * 100)
    assert np.all(res.thrust[list(failed)] == 0.0)
    # reference: minimise u^T W u over the working components only (W = 1/f_max^2)
    keep = np.repeat(_avail(*failed), 2)
    w = np.repeat(1.0 / F_MAX**2, 2)[keep]
    Tr = T[:, keep]
    ur = (Tr / w) .T @ np.linalg.solve((Tr / w) @ Tr.T, tau)
    np.testing.assert_allclose(res.u[keep], ur, rtol=0, atol=1e-9)


def test_infeasible_surge_saturates_at_the_remaining_capacity():
    """Fail T4 (45 N): full-ahead surge capacity drops from 201 N to 156 N exactly.

    The remaining thrusters sit symmetrically about the centre line (y = +-0.316, 0, +-0.19),
    so with all of them full ahead the yaw moment is zero: the higher-priority yaw (0) is met
    and surge reaches 22*3 + 45*2 = 156 N, the whole capacity left.
    """
    al = NullspaceAllocator(THR, AllocationParams(priority=("yaw", "surge", "sway")))
    res = al.allocate([300.0, 0.0, 0.0])
    assert res.tau_achieved[DOF.SURGE] == pytest.approx(201.0, abs=1e-6)
    al.set_available(_avail(3))
    res = al.allocate([300.0, 0.0, 0.0])
    assert res.saturated
    np.testing.assert_allclose(res.tau_achieved, [156.0, 0.0, 0.0], atol=1e-6)
    assert res.thrust[3] == 0.0
    np.testing.assert_allclose(res.thrust[_avail(3)], F_MAX[_avail(3)], rtol=1e-9)


def test_infeasible_load_saturates_in_the_stated_priority_order():
    """Surge 300 N and sway 20 N after losing T4: the lower of the two in priority degrades.

    yaw > surge > sway: surge takes every remaining thruster full ahead (156 N, closed form as
    above) and sway gets nothing. yaw > sway > surge: sway is met exactly and surge loses.
    """
    tau = [300.0, 20.0, 0.0]
    al = NullspaceAllocator(THR, AllocationParams(priority=("yaw", "surge", "sway")))
    al.set_available(_avail(3))
    r1 = al.allocate(tau)
    np.testing.assert_allclose(r1.tau_achieved, [156.0, 0.0, 0.0], atol=1e-6)
    al = NullspaceAllocator(THR, AllocationParams(priority=("yaw", "sway", "surge")))
    al.set_available(_avail(3))
    r2 = al.allocate(tau)
    assert r2.saturated
    assert r2.tau_achieved[DOF.YAW] == pytest.approx(0.0, abs=1e-7)
    assert r2.tau_achieved[DOF.SWAY] == pytest.approx(20.0, abs=1e-7)
    assert 100.0 < r2.tau_achieved[DOF.SURGE] < 156.0 - 1e-3
    assert np.all(r2.thrust <= F_MAX * (1 + 1e-9)) and r2.thrust[3] == 0.0


def test_intact_again_after_set_available_all():
    al = NullspaceAllocator(THR)
    ref = al.allocate([50.0, 10.0, -5.0])
    al.set_available(_avail(1, 3))
    al.set_available(np.ones(6, bool))
    np.testing.assert_array_equal(al.allocate([50.0, 10.0, -5.0]).u, ref.u)


def test_failure_trips_the_thrusters_at_fail_at():
    """Before fail_at nothing changes; from the first step at or after it the failed thrusters
    give exactly zero (a trip, not the 0.5 s lag) and the others carry the load."""
    al = NullspaceAllocator(THR)
    th = ThrusterDynamics(THR)
    sched = FailureSchedule(ThrusterFailure(failed=(0, 4), fail_at=1.0))
    sched.reset(al)
    tau = np.array([40.0, 5.0, 3.0])
    t = 0.0
    while t < 0.999:
        assert not sched.update(t, al, th)
        th.update(al.allocate(tau).u, 0.05)
        t += 0.05
    assert th.thrust[0] > 1.0 and th.thrust[4] > 1.0
    assert sched.update(1.0, al, th)
    assert th.thrust[0] == 0.0 and th.thrust[4] == 0.0
    for _ in range(100):
        th.update(al.allocate(tau).u, 0.05)
        assert th.thrust[0] == 0.0 and th.thrust[4] == 0.0
    # after 5 s (10 time constants) the produced load is the command, exp(-10) ~ 5e-5 off
    np.testing.assert_allclose(th.tau_b, tau, rtol=1e-4)


def test_failure_validation():
    with pytest.raises(ValueError, match="distinct indices"):
        ThrusterFailure(failed=(1, 1))
    with pytest.raises(ValueError, match="only 6 thrusters"):
        ThrusterFailure(failed=(6,)).available(6)
