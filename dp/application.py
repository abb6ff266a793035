"""The control application (CA) of Sec. 2.4: sensors -> observer(s) -> reference filter ->
PID -> allocation -> thruster dynamics, plus the ice drift generator.

One :meth:`ControlApplication.update` is one "Step App. Module (Data)" of Algorithm 1: it
takes the true vessel motion in the tank frame {t} and returns the thrust load ``tau_b`` to
apply to the vessel, held constant, over the next control period.

Timing convention. At a call at time ``t_k`` the observers are propagated from the previous
call ``t_{k-1}`` to ``t_k`` with the load that was applied over that interval (the previous
``tau_b``) and corrected with the measurement taken at ``t_k``; the reference filter and the
PID integral are advanced over the same interval ``t_k - t_{k-1}`` (zero at the first call
after :meth:`reset`). The thruster model is then advanced over the coming period ``dt`` and
its mean output over that period is returned.

Thrust fed to the observers. A real DP observer does not know the thrust the propellers
produced; it gets the commanded thrust (or an estimate from thruster feedback). By default
(``observer_uses_produced_thrust=False``) the observers are therefore propagated with the
COMMANDED load of the elapsed period, ``T u_cmd`` after allocation (``tau_alloc_b``, which the
rate limits keep reachable); the thruster lag and any difference between command and thrust
are then model error that the bias estimate absorbs. ``True`` feeds the produced load
(``tau_b``, the plant's input): an idealised observer, kept for comparison.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .allocation import NullspaceAllocator
from .controller import NonlinearPID
from .drift import EllipticDrift, LinearDrift, NoDrift
from .failures import FailureSchedule, ThrusterFailure
from .frames import eta_n_from_t, nu_b_from_t, vec_b_to_n
from .observers import KalmanObserver, ObserverCost, PassiveObserver
from .params import ObserverCostParams, VesselModel
from .reference import ReferenceFilter
from .sensors import Sensors
from .thrusters import ThrusterDynamics

__all__ = ["ControlApplication", "ControlOutput"]

Observer = PassiveObserver | KalmanObserver
Drift = EllipticDrift | LinearDrift | NoDrift


@dataclass(frozen=True)
class ControlOutput:
    """Signals of one control step (fresh arrays; frames and units in the comments)."""

    t: float  #: s
    tau_b: np.ndarray  #: (3,) produced thrust load to apply next period, N, N, N m, {b}
    tau_cmd_b: np.ndarray  #: (3,) PID output, {b}
    tau_alloc_b: np.ndarray  #: (3,) T u after saturation (allocation achievable), {b}
    thrust: np.ndarray  #: (6,) commanded thrust magnitudes, N
    azimuth: np.ndarray  #: (6,) commanded azimuths, rad
    eta_id_t: np.ndarray  #: (3,) pose of {n} in {t}, m, m, rad
    eta_n: np.ndarray  #: (3,) true vessel pose in {n}
    nu_b: np.ndarray  #: (3,) true velocity relative to {n}, {b}
    y: np.ndarray  #: (6,) measurement [eta_n, nu_b], NaN where dropped
    xhat: np.ndarray  #: (9,) controlling observer estimate [eta_n, nu_b, b_n]
    xhat_extra: np.ndarray  #: (k, 9) extra observers' estimates
    eta_d: np.ndarray  #: (3,) reference pose, {n}
    nu_d: np.ndarray  #: (3,) reference velocity, {b}
    nu_d_dot: np.ndarray  #: (3,) reference acceleration, {b}
    Q: float  #: eq. (30) cost of the controlling observer
    Q_extra: np.ndarray  #: (k,) costs of the extra observers
    thrust_utilization: float  #: mean_i |f_i| / f_max_i of the commanded thrust
    saturated: bool  #: allocation could not produce tau_cmd_b
    tau_wind_b: np.ndarray  #: (3,) wind load used in the feedforward, {b}


class ControlApplication:
    """Composition of the DP control application; see the module docstring.

    Parameters
    ----------
    vessel : VesselModel
        M and D (used by the components it was built with; kept for reference).
    sensors : Sensors
    observer : PassiveObserver or KalmanObserver
        The observer whose estimate the controller uses.
    extra_observers : sequence of observers
        Run on the same measurements (each with its own suite) without acting on the vessel.
    reference : ReferenceFilter
    controller : NonlinearPID
    allocator : NullspaceAllocator or PseudoInverseAllocator
    thrusters : ThrusterDynamics
    drift : EllipticDrift, LinearDrift or NoDrift
    setpoint_n : (3,) array_like
        Pose to hold in {n} (m, m, rad); change with :meth:`set_setpoint`.
    wind_b : callable or None
        ``wind_b(t) -> (3,)`` measured wind load in {b} (N, N, N m) for the feedforward.
    cost_params : ObserverCostParams or None
        Normalisation W of Q(t) (eq. 30).
    b_true_n : (3,) array_like or None
        True bias in {n} for Q (known in open water); None (in ice): Q uses eta and nu only.
    observer_uses_produced_thrust : bool
        Feed the observers the produced thrust load instead of the commanded one (default
        False: commanded, as on a real vessel; see the module docstring).
    failure : ThrusterFailure or None
        Thrusters that stop at ``failure.fail_at`` (s); the allocation then uses the others.
    """

    def __init__(
        self,
        vessel: VesselModel,
        sensors: Sensors,
        observer: Observer,
        extra_observers: Sequence[Observer] = (),
        reference: ReferenceFilter | None = None,
        controller: NonlinearPID | None = None,
        allocator=None,
        thrusters: ThrusterDynamics | None = None,
        drift: Drift | None = None,
        setpoint_n=(0.0, 0.0, 0.0),
        wind_b: Callable[[float], np.ndarray] | None = None,
        cost_params: ObserverCostParams | None = None,
        b_true_n=None,
        observer_uses_produced_thrust: bool = False,
        failure: ThrusterFailure | None = None,
    ) -> None:
        self.vessel = vessel
        self.sensors = sensors
        self.observer = observer
        self.extra_observers = list(extra_observers)
        self.reference = reference if reference is not None else ReferenceFilter()
        self.controller = controller if controller is not None else NonlinearPID(vessel)
        self.thrusters = thrusters if thrusters is not None else ThrusterDynamics()
        self.allocator = (
            allocator if allocator is not None else NullspaceAllocator(self.thrusters.params)
        )
        self.drift = drift if drift is not None else NoDrift()
        self.setpoint_n = np.array(setpoint_n, dtype=float).reshape(3)
        self.wind_b = wind_b
        self.cost = ObserverCost(cost_params)
        self.costs_extra = [ObserverCost(cost_params) for _ in self.extra_observers]
        self.b_true_n = None if b_true_n is None else np.array(b_true_n, float).reshape(3)
        self.observer_uses_produced_thrust = bool(observer_uses_produced_thrust)
        self._inv_f_max = 1.0 / np.asarray(self.allocator.f_max, dtype=float)
        self._zero3 = np.zeros(3)
        self.failure = None if failure is None else FailureSchedule(failure)
        self.reset(0.0, np.asarray(self.drift.params.eta0_t, float), np.zeros(3))

    @property
    def observers(self) -> list[Observer]:
        """Controlling observer first, then the extras."""
        return [self.observer, *self.extra_observers]

    def set_setpoint(self, setpoint_n) -> None:
        """New pose to hold in {n} (m, m, rad); the reference filter moves there smoothly."""
        self.setpoint_n = np.array(setpoint_n, dtype=float).reshape(3)

    def reset(self, t0: float, eta_t0, nu_b0, b0_n=None) -> None:
        """Start at time ``t0`` (s) with the vessel at ``eta_t0`` ({t}) moving at ``nu_b0``.

        The observers start at the true initial pose and velocity with bias ``b0_n`` (default
        0); the reference filter starts at the initial pose and velocity; thrusters at rest.
        """
        self.t_prev = float(t0)
        self.drift.reset(t0)
        d = self.drift.update(t0)
        eta_n0 = eta_n_from_t(np.asarray(eta_t0, float), d.eta_id)
        nu0 = np.array(nu_b0, dtype=float).reshape(3)
        b0 = np.zeros(3) if b0_n is None else np.array(b0_n, float).reshape(3)
        x0 = np.concatenate([eta_n0, nu0, b0])
        for obs in self.observers:
            obs.reset(x0)
        self.sensors.reset(t0)
        self.reference.reset(eta_n0, vec_b_to_n(eta_n0[2], nu0))
        self.controller.reset()
        self.allocator.reset()
        self.thrusters.reset()
        self.cost.reset()
        for c in self.costs_extra:
            c.reset()
        self._tau_applied = np.zeros(3)
        self._tau_commanded = np.zeros(3)
        self._saturated = False
        if self.failure is not None:
            self.failure.reset(self.allocator)

    def reset_from_tank(self, t0: float, eta_t0, eta_t_dot0, b0_n=None) -> None:
        """:meth:`reset` from the tank-frame motion: ``nu_b0 = R^T (eta_t_dot0 - eta_id_dot)``.

        Use this when the vessel starts at rest in {t} while {n} already drifts: its
        velocity relative to {n} is then ``-R^T eta_id_dot``, not zero.
        """
        d = self.drift.evaluate(0.0)
        eta_n0 = eta_n_from_t(np.asarray(eta_t0, float), d.eta_id)
        nu_b0 = nu_b_from_t(np.asarray(eta_t_dot0, float), d.eta_id_dot, eta_n0[2])
        self.reset(t0, eta_t0, nu_b0, b0_n)

    def update(self, t: float, eta_t, eta_t_dot, dt: float) -> ControlOutput:
        """One control step at time ``t`` (s).

        Parameters
        ----------
        t : float
            Current time, s (non-decreasing).
        eta_t : (3,) array_like
            True vessel pose in {t} (m, m, rad).
        eta_t_dot : (3,) array_like
            Its time derivative in {t} (m/s, m/s, rad/s).
        dt : float
            Control period, s: the time over which the returned ``tau_b`` will be applied.
        """
        h = float(t) - self.t_prev
        if h < -1e-12:
            raise ValueError(f"time went backwards: t={t} < previous {self.t_prev}")
        h = max(h, 0.0)
        self.t_prev = float(t)
        d = self.drift.update(t)
        eta_n = eta_n_from_t(np.asarray(eta_t, float), d.eta_id)
        nu_b = nu_b_from_t(np.asarray(eta_t_dot, float), d.eta_id_dot, eta_n[2])
        y = self.sensors.measure(t, eta_n, nu_b)
        y_fresh = y if self.sensors.new_sample else None
        wind = None if self.wind_b is None else np.asarray(self.wind_b(t), float).reshape(3)
        # load over the elapsed period as the observers know it (module docstring)
        tau_prev = self._tau_applied if self.observer_uses_produced_thrust \
            else self._tau_commanded
        xs = []
        for obs in self.observers:
            yy = y_fresh if getattr(obs, "uses_fresh_samples_only", False) else y
            xs.append(obs.update(yy, tau_prev, h, wind))
        xhat = xs[0]
        ref = self.reference.update(self.setpoint_n, h)
        if self.failure is not None:
            self.failure.update(t, self.allocator, self.thrusters)
        tau_cmd = self.controller.update(
            xhat[:3], xhat[3:6], ref.eta_d, ref.nu_d, ref.nu_d_dot, h, wind, self._saturated
        )
        alloc = self.allocator.allocate(tau_cmd, dt)
        tau_b = self.thrusters.update(alloc.u, dt)
        self._tau_applied = tau_b
        self._tau_commanded = alloc.tau_achieved
        self._saturated = alloc.saturated
        Q = self.cost.update(xhat, eta_n, nu_b, h, self.b_true_n)
        k = len(self.extra_observers)
        if k:
            Q_extra = np.array(
                [
                    c.update(x, eta_n, nu_b, h, self.b_true_n)
                    for c, x in zip(self.costs_extra, xs[1:])
                ]
            )
            xhat_extra = np.array(xs[1:])
        else:
            Q_extra, xhat_extra = np.empty(0), np.empty((0, 9))
        return ControlOutput(
            t=float(t),
            tau_b=tau_b,
            tau_cmd_b=tau_cmd,
            tau_alloc_b=alloc.tau_achieved,
            thrust=alloc.thrust,
            azimuth=alloc.azimuth,
            eta_id_t=d.eta_id,
            eta_n=eta_n,
            nu_b=nu_b,
            y=y,
            xhat=xhat,
            xhat_extra=xhat_extra,
            eta_d=ref.eta_d,
            nu_d=ref.nu_d,
            nu_d_dot=ref.nu_d_dot,
            Q=Q,
            Q_extra=Q_extra,
            thrust_utilization=float((alloc.thrust * self._inv_f_max).mean()),
            saturated=alloc.saturated,
            tau_wind_b=self._zero3.copy() if wind is None else wind,
        )
