"""Thrust allocation for the six azimuth thrusters (Sec. 3.2.3, eq. 27).

Extended thrust formulation: each azimuth thruster i at ``(x_i, y_i)`` in {b} contributes two
force components ``(fx_i, fy_i)``; ``u = [fx_1, fy_1, ..., fx_6, fy_6]`` (12,) and
``tau = T u`` with column pairs ``[1, 0, -y_i]`` and ``[0, 1, x_i]`` (X, Y, N in {b}).
Thrust magnitude ``f_i = hypot(fx_i, fy_i) <= max_thrust_i`` and azimuth
``alpha_i = atan2(fy_i, fx_i)`` (rad, from the x_b axis towards y_b).

Weighting: with ``W = diag(w)`` the unconstrained solution minimises ``u^T W u``: in the
variables ``v = W^(1/2) u`` it is the plain minimum-norm solution ``v = T_w^+ tau`` with
``T_w = T W^(-1/2)``; all projections below work in ``v``.

:class:`NullspaceAllocator` implements the recursive nullspace allocation with strict
prioritisation after Skjetne and Kjerstad (2013) (our reading, written from the
description: priority levels solved in order with generalised pseudo-inverses, each
lower level hidden in the nullspace of the higher ones, saturated thrusters removed level
by level). :class:`PseudoInverseAllocator` is the plain weighted pseudo-inverse baseline
with saturation by uniform scaling or per-thruster clipping.

Rate limits (``ThrusterParams.azimuth_rate_limit_deg`` and ``thrust_ramp_time``): when
``allocate`` is given the control period ``dt``, each thruster's command is made reachable
from the previous command within ``dt``: its azimuth turns towards the optimal one by at most
``omega_max dt``, the command keeps only its component along that azimuth (``max(0, f cos
delta)``: no sideways thrust), and its magnitude changes by at most ``fdot_max_i dt``. The
result reports ``tau_achieved = T u`` and ``saturated`` for what is left; without ``dt`` (or
without limits) nothing changes.

:func:`make_allocator` maps the ``AllocationParams.method`` config key to a class; the
classes themselves take no string switch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .frames import wrap_angle
from .params import AllocationParams, ThrusterParams

__all__ = [
    "thrust_configuration_matrix",
    "AllocationResult",
    "NullspaceAllocator",
    "PseudoInverseAllocator",
    "make_allocator",
]


def thrust_configuration_matrix(x, y) -> np.ndarray:
    """Extended thrust configuration matrix ``T`` (3, 2n) for azimuths at ``(x_i, y_i)`` (m).

    Columns ``2i`` and ``2i+1`` map ``fx_i`` and ``fy_i`` (N, in {b}) to ``[X, Y, N]``.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    y = np.asarray(y, dtype=float).reshape(-1)
    n = x.shape[0]
    T = np.zeros((3, 2 * n))
    T[0, 0::2] = 1.0
    T[1, 1::2] = 1.0
    T[2, 0::2] = -y
    T[2, 1::2] = x
    return T


@dataclass(frozen=True)
class AllocationResult:
    """Output of an allocator (fresh arrays)."""

    u: np.ndarray  #: (12,) extended thrust [fx1, fy1, ...], N in {b}
    thrust: np.ndarray  #: (6,) thrust magnitudes, N (never above max_thrust)
    azimuth: np.ndarray  #: (6,) azimuth angles, rad in (-pi, pi]
    tau_achieved: np.ndarray  #: (3,) T u after saturation, N, N, N m in {b}
    at_limit: np.ndarray  #: (6,) bool, thruster at its maximum
    saturated: bool  #: the commanded tau is beyond the (available) thrusters' magnitudes
    #: the rate limits kept this period's command from reaching the allocated one (a
    #: transient shortfall: the thrusters get there, given time; not counted as saturation)
    rate_limited: bool = False


class _AllocatorBase:
    """Shared geometry, weights and output formatting."""

    #: relative tolerance on |f_i| <= f_max_i and on "tau reproduced"
    rtol = 1e-9

    def __init__(self, thrusters: ThrusterParams, params: AllocationParams | None = None):
        self.thrusters = thrusters
        self.params = params if params is not None else AllocationParams()
        self.T = thrust_configuration_matrix(thrusters.x, thrusters.y)
        self.f_max = np.asarray(thrusters.max_thrust, dtype=float).copy()
        w = self.params.weights
        if w is None:
            w12 = np.repeat(1.0 / self.f_max**2, 2)
        else:
            w = np.asarray(w, dtype=float)
            w12 = np.repeat(w, 2) if w.shape == (6,) else w.copy()
        self.weights = w12
        self._S = 1.0 / np.sqrt(w12)  # u = S * v
        self._Tw = self.T * self._S  # T W^-1/2
        self._Tw_pinv = np.linalg.pinv(self._Tw)  # (12, 3)
        self._Wpinv = self._S[:, None] * self._Tw_pinv  # precomputed weighted inverse
        self._alpha = np.zeros(self.f_max.shape[0])
        self._f_prev = np.zeros(self.f_max.shape[0])
        self._az_rate = float(thrusters.azimuth_rate_limit)
        self._f_rate = np.asarray(thrusters.thrust_rate_limit, dtype=float)
        self._avail = np.ones(self.f_max.shape[0], bool)  # thruster failures: set_available
        self._f_lim = self.f_max * (1.0 - 1e-9)
        self._f_tol = self.f_max * (1.0 + self.rtol)
        self._f2_list = (self.f_max**2).tolist()

    def reset(self) -> None:
        """Forget the previous command (azimuth memory and magnitudes: back to zero)."""
        self._alpha = np.zeros(self.f_max.shape[0])
        self._f_prev = np.zeros(self.f_max.shape[0])

    @property
    def has_rate_limits(self) -> bool:
        """Whether an azimuth or thrust rate limit is set."""
        return self._az_rate > 0.0 or bool(np.isfinite(self._f_rate).any())

    def _limit_rates(self, u: np.ndarray, dt: float):
        """The command made reachable from the previous one in ``dt`` s (module docstring).

        Returns ``(u, f, alpha)`` with the limited azimuths (also for idle thrusters)."""
        f = np.sqrt(u[0::2] ** 2 + u[1::2] ** 2)
        a_opt = np.where(f > 1e-9, np.arctan2(u[1::2], u[0::2]), self._alpha)
        if self._az_rate > 0.0:
            step = np.clip(wrap_angle(a_opt - self._alpha), -self._az_rate * dt,
                           self._az_rate * dt)
            alpha = wrap_angle(self._alpha + step)
            f = np.maximum(f * np.cos(wrap_angle(a_opt - alpha)), 0.0)
        else:
            alpha = a_opt
        f = np.clip(f, self._f_prev - self._f_rate * dt, self._f_prev + self._f_rate * dt)
        f = np.clip(f, 0.0, self.f_max)
        out = np.empty_like(u)
        out[0::2] = f * np.cos(alpha)
        out[1::2] = f * np.sin(alpha)
        return out, f, np.asarray(alpha, dtype=float)

    def set_available(self, available) -> None:
        """Allocate over the available thrusters only (thruster failures).

        ``available`` (6,) bool: False takes thruster i out (its thrust is then always 0). The
        weighted generalised inverse is rebuilt on the remaining columns of ``T``, so the
        remaining thrusters meet a feasible load exactly (weighted minimum norm among them);
        the nullspace allocator starts with the failed thrusters frozen at zero, so an
        infeasible load saturates in the stated priority order and ``saturated`` reports it.
        """
        avail = np.asarray(available, dtype=bool).reshape(self.f_max.shape)
        self._avail = avail.copy()
        s = 1.0 / np.sqrt(self.weights) * np.repeat(avail, 2)
        self._S = s
        self._Tw = self.T * s
        self._Tw_pinv = np.linalg.pinv(self._Tw)
        self._Wpinv = s[:, None] * self._Tw_pinv

    @property
    def available(self) -> np.ndarray:
        """(6,) bool: thrusters not failed (a copy)."""
        return self._avail.copy()

    @property
    def pseudo_inverse(self) -> np.ndarray:
        """Weighted generalised inverse ``W^-1 T^T (T W^-1 T^T)^-1`` (12, 3)."""
        return self._Wpinv.copy()

    def _finish(self, u: np.ndarray, tau: np.ndarray, f: np.ndarray | None = None,
                dt: float | None = None):
        """Rate limits (with ``dt``), round-off guard, azimuths, achieved tau; ``f`` =
        magnitudes if already known."""
        if f is None:
            f = np.sqrt(u[0::2] ** 2 + u[1::2] ** 2)
        if (f > self.f_max).any():  # round-off guard: never above the maximum
            k = np.minimum(self.f_max / np.maximum(f, 1e-300), 1.0)
            u = u * np.repeat(k, 2)
            f = np.minimum(f, self.f_max)
        scale = max(1.0, float(np.abs(tau).max()))
        saturated = bool(np.abs(self.T @ u - tau).max() > 1e-7 * scale)
        rate_limited = False
        if dt is not None and dt > 0.0 and self.has_rate_limits:
            u_alloc = u
            u, f, alpha_lim = self._limit_rates(u, dt)
            rate_limited = bool(np.abs(self.T @ (u - u_alloc)).max() > 1e-7 * scale)
            if not self._avail.all():  # a failed thruster stops at once, whatever its rate
                u = u * np.repeat(self._avail, 2)
                f = np.where(self._avail, f, 0.0)
        else:
            alpha_lim = self._alpha
        alpha = np.arctan2(u[1::2], u[0::2])
        off = f <= 1e-9
        if off.any():  # keep the last (or the rate-limited) azimuth of idle thrusters
            alpha[off] = alpha_lim[off]
        self._alpha = alpha
        self._f_prev = f.copy()
        tau_a = self.T @ u
        return AllocationResult(
            u=u,
            thrust=f,
            azimuth=alpha.copy(),
            tau_achieved=tau_a,
            at_limit=f >= self._f_lim,
            saturated=saturated,
            rate_limited=rate_limited,
        )

    def _magnitudes(self, u: np.ndarray) -> np.ndarray:
        return np.sqrt(u[0::2] ** 2 + u[1::2] ** 2)


class PseudoInverseAllocator(_AllocatorBase):
    """Weighted pseudo-inverse allocation ``u = W^-1 T^T (T W^-1 T^T)^-1 tau`` + saturation.

    Saturation (``AllocationParams.uniform_scaling``): True scales the whole ``u`` by
    ``min_i(f_max_i / f_i)`` when any thruster exceeds its maximum (the direction of tau is
    kept, all DOFs shrink together); False clips each offending thruster's magnitude.

    Parameters
    ----------
    thrusters : ThrusterParams
    params : AllocationParams
    """

    def allocate(self, tau_b, dt: float | None = None) -> AllocationResult:
        """Allocate the commanded ``tau_b`` (3,) (N, N, N m, in {b}); ``dt`` (s, the control
        period) applies the rate limits (module docstring)."""
        tau = np.asarray(tau_b, dtype=float).reshape(3)
        u = self._Wpinv @ tau
        f = self._magnitudes(u)
        if (f > self.f_max).any():
            ratio = self.f_max / np.maximum(f, 1e-300)
            if self.params.uniform_scaling:
                k = float(ratio.min())
                u, f = u * k, f * k
            else:
                k = np.minimum(ratio, 1.0)
                u, f = u * np.repeat(k, 2), f * k
        return self._finish(u, tau, f, dt)


class NullspaceAllocator(_AllocatorBase):
    """Recursive nullspace-based allocation with strict prioritisation.

    Algorithm (in the weighted variables ``v``; ``a_j`` the row of ``T_w`` of priority j):

    1. If the unconstrained weighted pseudo-inverse solution is within all limits, use it:
       when nothing saturates the recursive solution below provably equals it (each step
       lies in the row space of ``T_w``, and the minimum-norm solution of ``T_w v = tau`` is
       the unique such solution), so the shortcut changes nothing but the cost.
    2. Otherwise start from ``v = 0`` and, for each priority level j in order, repeat:
       residual ``r = tau_j - a_j v``; projector ``N`` onto the directions that change
       neither a frozen thruster nor any higher-priority row (``N = P - P A^T (A P A^T)^+
       A P``, P the free-component selector, A the rows already solved); minimum-norm
       step ``dv = N a_j (a_j N a_j)^-1 r`` (the generalised pseudo-inverse of ``a_j N``).
       Take the largest fraction ``s <= 1`` of ``dv`` that keeps every thruster within its
       circle ``|f_i| <= f_max_i``; if ``s < 1`` freeze the thruster(s) that reached their
       maximum (removed from this and all lower levels) and repeat; stop when the level is
       met (``s = 1``) or no authority is left in its direction.

    Higher levels are therefore met exactly whenever they are feasible on their own, and a
    lower level never changes a higher one; the lowest level degrades first. The result is
    within limits by construction (a final round-off guard clips by at most 1e-9).

    Parameters
    ----------
    thrusters : ThrusterParams
    params : AllocationParams
        ``priority`` and ``weights`` are used.
    """

    def __init__(self, thrusters: ThrusterParams, params: AllocationParams | None = None):
        super().__init__(thrusters, params)
        self._levels = [int(d) for d in self.params.priority_dofs]

    def _project(self, a: np.ndarray, solved: list[int], free: np.ndarray) -> np.ndarray:
        """``N a``: ``a`` restricted to the free components, orthogonal to the solved rows.

        Equivalent to ``(P - P A^T (A P A^T)^+ A P) a`` with P the free-component selector
        and A the rows already solved; computed by Gram-Schmidt on the (at most two) rows.
        """
        d = np.where(free, a, 0.0)
        basis: list[np.ndarray] = []
        for j in solved:
            q = np.where(free, self._Tw[j], 0.0)
            for b in basis:
                q = q - (q @ b) * b
            nq = float(q @ q)
            if nq > 1e-24:
                basis.append(q / np.sqrt(nq))
        for b in basis:
            d = d - (d @ b) * b
        return d

    def _max_fraction(self, u: np.ndarray, du: np.ndarray, free_thr: np.ndarray):
        """Largest s in [0, 1] keeping free thrusters in their circles, and who binds.

        Per thruster solve ``|p + s q| = f_max`` for its positive root (scalar loop over the
        six thrusters: cheaper than numpy on arrays this small).
        """
        ul, dl, fl = u.tolist(), du.tolist(), self._f2_list
        roots = []
        for i, free in enumerate(free_thr.tolist()):
            if not free:
                continue
            qx, qy = dl[2 * i], dl[2 * i + 1]
            qq = qx * qx + qy * qy
            if qq <= 1e-300:
                continue
            px, py = ul[2 * i], ul[2 * i + 1]
            pq = px * qx + py * qy
            disc = max(pq * pq - qq * (px * px + py * py - fl[i]), 0.0)
            roots.append((max((-pq + math.sqrt(disc)) / qq, 0.0), i))
        s_min = min((r for r, _ in roots), default=math.inf)
        hit = np.zeros(free_thr.shape, bool)
        if s_min >= 1.0:
            return 1.0, hit
        for r, i in roots:
            if r <= s_min + 1e-12:
                hit[i] = True
        return s_min, hit

    def allocate(self, tau_b, dt: float | None = None) -> AllocationResult:
        """Allocate the commanded ``tau_b`` (3,) (N, N, N m, in {b}); ``dt`` (s, the control
        period) applies the rate limits (module docstring)."""
        tau = np.asarray(tau_b, dtype=float).reshape(3)
        u0 = self._Wpinv @ tau
        f0 = self._magnitudes(u0)
        if (f0 <= self._f_tol).all():
            return self._finish(u0, tau, f0, dt)
        Tw, S = self._Tw, self._S
        n_thr = self.f_max.shape[0]
        v = np.zeros(2 * n_thr)
        free_thr = self._avail.copy()  # failed thrusters stay frozen at zero
        solved: list[int] = []
        for j in self._levels:
            a = Tw[j]
            for _ in range(n_thr + 1):
                r = tau[j] - float(a @ v)
                if abs(r) <= 1e-12 * max(1.0, abs(tau[j])):
                    break
                d = self._project(a, solved, np.repeat(free_thr, 2))
                g = float(d @ d)  # = a . N a, N the orthogonal projector
                if g <= 1e-12 * float(a @ a):
                    break  # no authority left in this direction
                dv = d * (r / g)
                s, hit = self._max_fraction(S * v, S * dv, free_thr)
                v = v + s * dv
                if s >= 1.0:
                    break
                free_thr &= ~hit
                if not np.any(free_thr):
                    break
            solved.append(j)
        return self._finish(S * v, tau, dt=dt)


def make_allocator(
    thrusters: ThrusterParams, params: AllocationParams | None = None
) -> NullspaceAllocator | PseudoInverseAllocator:
    """Build the allocator named by ``params.method`` (the one config-level string switch)."""
    params = params if params is not None else AllocationParams()
    cls = {"nullspace": NullspaceAllocator, "pseudoinverse": PseudoInverseAllocator}[params.method]
    return cls(thrusters, params)
