"""Thruster dynamics: first-order lag of eq. (8) per thruster, optional azimuth rate limit.

State per thruster i: the produced force vector ``f_i = (fx_i, fy_i)`` (N, in {b}) and the
azimuth ``alpha_i`` (rad). One update over ``dt`` with the commanded extended thrust ``u``:

1. first-order lag, exact for a command held over the step:
   ``f_lag = u_i + (f_i - u_i) exp(-dt / T_i)``. Without a rate limit ``f_i <- f_lag``,
   which is eq. (8) applied per force component (``tau = T f``, so with equal time constants
   ``tau_dot = -A_t^-1 (tau - T u)`` exactly);
2. with a rate limit ``omega_max`` (rad/s): the azimuth turns towards the commanded angle
   ``atan2(u_i)`` by at most ``omega_max dt`` (shortest way), and the thruster produces only
   the component of ``f_lag`` along its actual azimuth, ``max(0, f_lag . e_alpha)`` (a
   propeller cannot push sideways; a reversal passes through zero thrust while the pod
   turns);
3. with a thrust rate limit ``fdot_max_i = max_thrust_i / thrust_ramp_time`` (N/s): the
   produced magnitude changes by at most ``fdot_max_i dt`` per update (direction kept).

Output ``tau_b``: the mean load over the step, approximated by the trapezoid
``T (f_old + f_new) / 2`` (second-order accurate; for T = 0.5 s and dt = 0.05 s it differs
from the exact mean of the exponential by 0.08 % of the step change). This is the load the
platform applies, held constant, over the coming control period.
"""

from __future__ import annotations

import numpy as np

from .allocation import thrust_configuration_matrix
from .frames import wrap_angle
from .params import ThrusterParams

__all__ = ["ThrusterDynamics"]


class ThrusterDynamics:
    """First-order thruster lag with optional azimuth rate limit; see the module docstring.

    Parameters
    ----------
    params : ThrusterParams
        Positions (for T), time constants, azimuth rate limit.
    """

    def __init__(self, params: ThrusterParams | None = None) -> None:
        self.params = params if params is not None else ThrusterParams()
        self.T = thrust_configuration_matrix(self.params.x, self.params.y)
        self._tc = np.asarray(self.params.time_constant, dtype=float)
        self._rate = self.params.azimuth_rate_limit
        self._fdot = self.params.thrust_rate_limit
        self.reset()

    def reset(self, u0=None, azimuth0=None) -> None:
        """Set the produced extended thrust (12,) (default 0) and azimuths (6,) (default 0)."""
        n = self._tc.shape[0]
        self._f = np.zeros((n, 2)) if u0 is None else np.array(u0, float).reshape(n, 2)
        if azimuth0 is not None:
            self._alpha = np.array(azimuth0, float).reshape(n)
        else:
            self._alpha = np.arctan2(self._f[:, 1], self._f[:, 0])

    @property
    def u(self) -> np.ndarray:
        """Produced extended thrust (12,), N, a copy."""
        return self._f.reshape(-1).copy()

    @property
    def thrust(self) -> np.ndarray:
        """Produced thrust magnitudes (6,), N."""
        return np.hypot(self._f[:, 0], self._f[:, 1])

    @property
    def azimuth(self) -> np.ndarray:
        """Actual azimuth angles (6,), rad."""
        return self._alpha.copy()

    @property
    def tau_b(self) -> np.ndarray:
        """Instantaneous produced load ``T f`` (3,) in {b} (N, N, N m)."""
        return self.T @ self._f.reshape(-1)

    def update(self, u_cmd, dt: float) -> np.ndarray:
        """Advance by ``dt`` s with command ``u_cmd`` (12,); return the mean ``tau_b`` (3,)."""
        if dt < 0:
            raise ValueError(f"dt must be >= 0, got {dt}")
        n = self._tc.shape[0]
        cmd = np.asarray(u_cmd, dtype=float).reshape(n, 2)
        f_old = self._f
        k = np.exp(-dt / self._tc)[:, None]
        f_lag = cmd + (f_old - cmd) * k
        if self._rate > 0.0:
            cmag = np.hypot(cmd[:, 0], cmd[:, 1])
            target = np.where(cmag > 1e-12, np.arctan2(cmd[:, 1], cmd[:, 0]), self._alpha)
            step = np.clip(wrap_angle(target - self._alpha), -self._rate * dt, self._rate * dt)
            alpha = wrap_angle(self._alpha + step)
            c, s = np.cos(alpha), np.sin(alpha)
            along = np.maximum(f_lag[:, 0] * c + f_lag[:, 1] * s, 0.0)
            f_new = np.stack([along * c, along * s], axis=1)
        else:
            mag = np.hypot(f_lag[:, 0], f_lag[:, 1])
            alpha = np.where(mag > 1e-12, np.arctan2(f_lag[:, 1], f_lag[:, 0]), self._alpha)
            f_new = f_lag
        if np.isfinite(self._fdot).any():
            m_old = np.hypot(f_old[:, 0], f_old[:, 1])
            m_new = np.hypot(f_new[:, 0], f_new[:, 1])
            m_lim = np.clip(m_new, m_old - self._fdot * dt, m_old + self._fdot * dt)
            k = np.where(m_new > 1e-12, m_lim / np.maximum(m_new, 1e-300), 0.0)
            f_new = f_new * k[:, None]
        self._f = f_new
        self._alpha = np.asarray(alpha, dtype=float)
        return self.T @ (0.5 * (f_old + f_new)).reshape(-1)
