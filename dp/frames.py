"""Reference frames and transforms of Sec. 2.1 of Kjerstad & Skjetne.

Frames
------
{t}
    Tank-fixed frame; non-rotating, fixed to the basin boundaries.
{n}
    Positioning frame; non-rotating (axes parallel to {t}), its origin follows the ice
    drift trajectory ``eta_id_t`` (the pose of {n} in {t}, Sec. 2.4). Treated as inertial
    (as in the paper). The DP vessel tracks a fixed pose in {n}.
{b}
    Body frame fixed to the vessel, origin at the centre of gravity (where ``M`` of eq. 28 is
    diagonal): x forward, y to port, z up. The same right-handed, z-up convention holds in
    {t} and {n} (x along the basin, y across it, tank y in [-width, 0]), in the hull files
    and in Table 5 (thrusters 1 and 5, "Port", at y > 0). A positive heading or yaw rate
    turns the bow to port (counter-clockwise seen from above), a positive yaw moment ``N``
    does the same. The matrices are the SNAME ones; only the axes' names differ from the
    z-down convention (x north, y east), which mirrors the picture but not the algebra.

All poses are ``eta = [x, y, psi]`` (m, m, rad); body velocities ``nu = [u, v, r]``
(m/s, m/s, rad/s). The yaw component of ``eta_id_t`` is zero for the drift generators of
this package; if it is not, it is treated as a heading offset exactly as eq. (3) reads.

Every function broadcasts over leading axes: ``psi`` of shape ``(...)`` pairs with vectors of
shape ``(..., 3)``.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

__all__ = [
    "DOF",
    "wrap_angle",
    "R_nb",
    "R_bn",
    "vec_b_to_n",
    "vec_n_to_b",
    "eta_n_from_t",
    "eta_t_from_n",
    "nu_b_from_t",
    "eta_t_dot_from_nu_b",
]


class DOF(IntEnum):
    """Index of a degree of freedom in a 3-DOF vector (eta, nu or tau)."""

    SURGE = 0
    SWAY = 1
    YAW = 2


TWO_PI = 2.0 * np.pi


def wrap_angle(angle):
    """Wrap an angle to the interval (-pi, pi].

    Parameters
    ----------
    angle : float or array_like
        Angle(s) in rad.

    Returns
    -------
    float or numpy.ndarray
        Wrapped angle(s) in rad, in (-pi, pi]. A Python float in gives a float out.
    """
    if isinstance(angle, float | int):  # fast scalar path (also np.float64)
        return angle - TWO_PI * math.ceil((angle - math.pi) / TWO_PI)
    a = np.asarray(angle, dtype=float)
    out = a - TWO_PI * np.ceil((a - np.pi) / TWO_PI)
    if out.ndim == 0:
        return float(out)
    return out


def R_nb(psi):
    """Rotation matrix mapping body-frame {b} vectors to {n} (eq. 4), ``R(psi)``.

    Parameters
    ----------
    psi : float or array_like, shape (...)
        Heading in rad.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        ``R(psi) = [[c, -s, 0], [s, c, 0], [0, 0, 1]]``.
    """
    psi = np.asarray(psi, dtype=float)
    c = np.cos(psi)
    s = np.sin(psi)
    R = np.zeros(psi.shape + (3, 3))
    R[..., 0, 0] = c
    R[..., 0, 1] = -s
    R[..., 1, 0] = s
    R[..., 1, 1] = c
    R[..., 2, 2] = 1.0
    return R


def R_bn(psi):
    """Rotation matrix mapping {n} vectors to the body frame {b}: ``R(psi)^T``.

    Parameters
    ----------
    psi : float or array_like, shape (...)
        Heading in rad.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
    """
    return np.swapaxes(R_nb(psi), -1, -2)


def _rot(psi, v, sign: float) -> np.ndarray:
    """Rotate the planar part of ``v`` (..., 3) by ``sign * psi``; third entry unchanged."""
    if isinstance(psi, float | int) and isinstance(v, np.ndarray) and v.shape == (3,):
        c = math.cos(psi)
        s = sign * math.sin(psi)
        x, y, z = v.tolist()
        return np.array([c * x - s * y, s * x + c * y, z])
    psi = np.asarray(psi, dtype=float)
    v = np.asarray(v, dtype=float)
    c = np.cos(psi)
    s = sign * np.sin(psi)
    out = np.empty(np.broadcast_shapes(psi.shape + (3,), v.shape))
    out[..., 0] = c * v[..., 0] - s * v[..., 1]
    out[..., 1] = s * v[..., 0] + c * v[..., 1]
    out[..., 2] = v[..., 2]
    return out


def vec_b_to_n(psi, v_b) -> np.ndarray:
    """Express a 3-DOF body vector in {n}: ``R(psi) v_b``.

    Parameters
    ----------
    psi : float or array_like, shape (...)
        Heading in rad.
    v_b : array_like, shape (..., 3)
        Vector in {b} (e.g. ``nu_b`` in m/s, m/s, rad/s, or ``tau_b`` in N, N, N m).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        The same vector in {n} axes.
    """
    return _rot(psi, v_b, 1.0)


def vec_n_to_b(psi, v_n) -> np.ndarray:
    """Express a 3-DOF {n} vector in body axes: ``R(psi)^T v_n``.

    Parameters
    ----------
    psi : float or array_like, shape (...)
        Heading in rad.
    v_n : array_like, shape (..., 3)
        Vector in {n}.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        The same vector in {b} axes.
    """
    return _rot(psi, v_n, -1.0)


def eta_n_from_t(eta_t, eta_id_t) -> np.ndarray:
    """Pose in {n} from pose in {t}, eq. (3): ``eta_n = eta_t - eta_id_t`` (yaw wrapped).

    Parameters
    ----------
    eta_t : array_like, shape (..., 3)
        Vessel pose in {t} (m, m, rad).
    eta_id_t : array_like, shape (..., 3)
        Pose of the origin of {n} in {t} (m, m, rad).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Vessel pose in {n} (m, m, rad), heading in (-pi, pi].
    """
    out = np.asarray(eta_t, dtype=float) - np.asarray(eta_id_t, dtype=float)
    if out.ndim == 1:
        out[2] = wrap_angle(float(out[2]))
    else:
        out[..., 2] = wrap_angle(out[..., 2])
    return out


def eta_t_from_n(eta_n, eta_id_t) -> np.ndarray:
    """Inverse of :func:`eta_n_from_t`: ``eta_t = eta_n + eta_id_t`` (yaw wrapped).

    Parameters
    ----------
    eta_n : array_like, shape (..., 3)
        Vessel pose in {n} (m, m, rad).
    eta_id_t : array_like, shape (..., 3)
        Pose of {n} in {t}.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Vessel pose in {t}.
    """
    out = np.asarray(eta_n, dtype=float) + np.asarray(eta_id_t, dtype=float)
    if out.ndim == 1:
        out[2] = wrap_angle(float(out[2]))
    else:
        out[..., 2] = wrap_angle(out[..., 2])
    return out


def nu_b_from_t(eta_t_dot, eta_id_dot_t, psi_n) -> np.ndarray:
    """Body-axes velocity relative to {n}: ``nu_b = R(psi)^T (eta_t_dot - eta_id_dot_t)``.

    Parameters
    ----------
    eta_t_dot : array_like, shape (..., 3)
        Time derivative of the vessel pose in {t} (m/s, m/s, rad/s).
    eta_id_dot_t : array_like, shape (..., 3)
        Velocity of {n} in {t} (m/s, m/s, rad/s).
    psi_n : float or array_like, shape (...)
        Vessel heading in {n} (rad); equal to the heading in {t} when {n} does not rotate.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``nu_b`` (m/s, m/s, rad/s), the velocity relative to {n} in {b} axes.
    """
    rel = np.asarray(eta_t_dot, dtype=float) - np.asarray(eta_id_dot_t, dtype=float)
    return vec_n_to_b(psi_n, rel)


def eta_t_dot_from_nu_b(nu_b, eta_id_dot_t, psi_n) -> np.ndarray:
    """Inverse of :func:`nu_b_from_t`: ``eta_t_dot = R(psi) nu_b + eta_id_dot_t``.

    Parameters
    ----------
    nu_b : array_like, shape (..., 3)
        Velocity relative to {n} in {b} axes (m/s, m/s, rad/s).
    eta_id_dot_t : array_like, shape (..., 3)
        Velocity of {n} in {t}.
    psi_n : float or array_like, shape (...)
        Vessel heading in {n} (rad).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Time derivative of the pose in {t} (m/s, m/s, rad/s).
    """
    return vec_b_to_n(psi_n, nu_b) + np.asarray(eta_id_dot_t, dtype=float)
