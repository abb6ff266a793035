"""Nonlinear PID with feedforward, eqs. (24)-(26).

.. code-block:: text

    tau      = tau_FF + tau_FB                                              (24)
    tau_FF   = M nu_d_dot - tau_wind                                        (25)
    tau_FB   = -Kp R^T eta_tilde - Kd nu_tilde - Ki R^T int_0^t eta_tilde dt (26)

with ``eta_tilde = eta_hat - eta_d`` in {n} (heading error wrapped), ``nu_tilde = nu_hat -
nu_d`` in {b}, ``R = R(psi_hat)``.

Sign of the wind feedforward: eq. (20) has ``+ tau_wind`` on the right-hand side, so the
thrusters must produce ``-tau_wind`` to cancel it, as eq. (25) reads.
"""

from __future__ import annotations

import numpy as np

from .frames import vec_n_to_b, wrap_angle
from .params import PIDParams, VesselModel

__all__ = ["NonlinearPID", "pid_closed_loop_poles", "pid_bandwidth_hz"]


def pid_closed_loop_poles(vessel: VesselModel, params: PIDParams | None = None) -> np.ndarray:
    """Poles of the linearised closed loop per DOF (psi = 0, perfect state), shape (3, 3).

    Per DOF, ``M e'' + D e' = -Kp e - Kd e' - Ki int e`` gives the characteristic polynomial
    ``M s^3 + (D + Kd) s^2 + Kp s + Ki``. Row i holds the three roots for DOF i.
    """
    p = params if params is not None else PIDParams()
    out = np.empty((3, 3), dtype=complex)
    for i in range(3):
        coeffs = [vessel.mass[i], vessel.damping[i] + p.Kd[i], p.Kp[i], p.Ki[i]]
        out[i] = np.sort_complex(np.roots(coeffs))
    return out


def pid_bandwidth_hz(vessel: VesselModel, params: PIDParams | None = None) -> np.ndarray:
    """-3 dB bandwidth of the linearised position loop per DOF, Hz, shape (3,).

    Per DOF the setpoint-to-position transfer function of eq. (26) on ``M s^2 + D s`` (psi = 0,
    perfect state, ``nu_d = eta_d_dot`` from the reference filter, no feedforward) is

        T(s) = (Kd s^2 + Kp s + Ki) / (M s^3 + (D + Kd) s^2 + Kp s + Ki),

    and the bandwidth is the lowest frequency at which ``|T(j omega)|`` falls below
    ``1 / sqrt(2)``. With Table 6 and eqs. (28)-(29): 0.088, 0.087 and 0.018 Hz, where the
    paper states f_b = [1.83, 1.83, 1.45] Hz (see data/dypic/assumptions.toml).
    """
    from scipy.optimize import brentq

    p = params if params is not None else PIDParams()
    out = np.empty(3)
    for i in range(3):
        num = [p.Kd[i], p.Kp[i], p.Ki[i]]
        den = [vessel.mass[i], vessel.damping[i] + p.Kd[i], p.Kp[i], p.Ki[i]]

        def g(w, num=num, den=den):
            return abs(np.polyval(num, 1j * w) / np.polyval(den, 1j * w)) - 2.0**-0.5

        grid = np.logspace(-4, 3, 2000)
        vals = np.array([g(w) for w in grid])
        k = int(np.flatnonzero((vals[:-1] >= 0) & (vals[1:] < 0))[0])
        out[i] = brentq(g, grid[k], grid[k + 1], xtol=1e-12) / (2.0 * np.pi)
    return out


class NonlinearPID:
    """Nonlinear PID with desired-motion and wind feedforward; see the module docstring.

    The integral state ``z = int eta_tilde dt`` (in {n}; m s, m s, rad s) is advanced with
    the backward rectangle rule (the current error is included before tau is formed).

    Anti-windup (``params.anti_windup``; off by default as in the paper):

    * conditional integration: the integral is frozen while the caller reports that the
      allocation saturated (``saturated=True``);
    * clamp: ``|Ki_i z_i| <= integral_limit_i`` (N, N, N m).

    Parameters
    ----------
    vessel : VesselModel
        M for the feedforward.
    params : PIDParams
    """

    def __init__(self, vessel: VesselModel, params: PIDParams | None = None) -> None:
        self.vessel = vessel
        self.params = params if params is not None else PIDParams()
        p = self.params
        self._M = np.asarray(vessel.mass)
        self._Kp = np.asarray(p.Kp)
        self._Kd = np.asarray(p.Kd)
        self._Ki = np.asarray(p.Ki)
        with np.errstate(divide="ignore"):
            self._zmax = np.where(self._Ki > 0, np.asarray(p.integral_limit) / self._Ki, np.inf)
        self._z = np.zeros(3)

    def reset(self, integral_n=None) -> None:
        """Set the integral state (3,) in {n} (m s, m s, rad s); zeros when None."""
        self._z = np.zeros(3) if integral_n is None else np.array(integral_n, float).reshape(3)

    @property
    def integral_n(self) -> np.ndarray:
        """Integral of the pose error in {n}, a copy."""
        return self._z.copy()

    def update(
        self,
        eta_hat_n,
        nu_hat_b,
        eta_d_n,
        nu_d_b,
        nu_d_dot_b,
        dt: float,
        tau_wind_b=None,
        saturated: bool = False,
    ) -> np.ndarray:
        """Commanded generalised force ``tau`` in {b} (N, N, N m).

        Parameters
        ----------
        eta_hat_n : (3,)
            Estimated pose in {n} (m, m, rad).
        nu_hat_b : (3,)
            Estimated velocity in {b} (m/s, m/s, rad/s).
        eta_d_n, nu_d_b, nu_d_dot_b : (3,)
            Reference pose ({n}), velocity and acceleration ({b}).
        dt : float
            Time since the previous call, s (integration step of the integral action).
        tau_wind_b : (3,) or None
            Measured wind load in {b} (N, N, N m).
        saturated : bool
            The allocation saturated at the previous step (used only with anti-windup).
        """
        eta_hat = np.asarray(eta_hat_n, dtype=float)
        e = eta_hat - np.asarray(eta_d_n, dtype=float)
        e[2] = wrap_angle(e[2])
        nu_e = np.asarray(nu_hat_b, dtype=float) - np.asarray(nu_d_b, dtype=float)
        p = self.params
        if not (p.anti_windup and saturated):
            self._z = self._z + dt * e
        if p.anti_windup:
            self._z = np.clip(self._z, -self._zmax, self._zmax)
        psi = eta_hat[2]
        tau = -self._Kp * vec_n_to_b(psi, e) - self._Kd * nu_e - self._Ki * vec_n_to_b(psi, self._z)
        if p.feedforward:
            tau = tau + self._M * np.asarray(nu_d_dot_b, dtype=float)
            if tau_wind_b is not None:
                tau = tau - np.asarray(tau_wind_b, dtype=float)
        return tau
