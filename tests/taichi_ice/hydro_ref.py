"""Independent numpy references for the floe hydrostatics (tests only).

The solver integrates the clipped prism's faces exactly (divergence theorem). This reference
integrates the submerged *thickness* over the floe's plan instead: in the floe's own frame
(u, v along the plate, w across it) a point is under water where ``z_c + a u + b v + c w < 0``
(``(a, b, c)`` the third row of the rotation), so the submerged thickness at ``(u, v)`` is
``clamp((-z_c - a u - b v) / c + h/2, 0, h)`` and ``V = int_A thickness du dv`` (a rigid
rotation keeps volumes). The plan integral is a midpoint rule on a fine grid.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.path import Path


def tilt_matrix(th) -> np.ndarray:
    a = math.hypot(th[0], th[1])
    if a == 0.0:
        return np.eye(3)
    k = np.array([th[0] / a, th[1] / a, 0.0])
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def immersed(verts_local, nv, psi, zc, th, h, n=600):
    """Immersed volume (m^3), centre of buoyancy relative to the centroid ({t} axes, m) and
    ``int z dV`` (m^4, absolute z) of a tilted prism; midpoint rule on an n x n grid."""
    v = np.asarray(verts_local, float)[:nv]
    R = tilt_matrix(th)
    c, s = math.cos(psi), math.sin(psi)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    Q = R @ Rz  # floe frame -> {t}
    lo, hi = v.min(0), v.max(0)
    us = lo[0] + (np.arange(n) + 0.5) * (hi[0] - lo[0]) / n
    vs = lo[1] + (np.arange(n) + 0.5) * (hi[1] - lo[1]) / n
    U, V = np.meshgrid(us, vs, indexing="ij")
    pts = np.column_stack([U.ravel(), V.ravel()])
    inside = Path(v).contains_points(pts)
    dA = (hi[0] - lo[0]) * (hi[1] - lo[1]) / n**2
    u, w_ = pts[inside, 0], pts[inside, 1]
    a, b, cc = Q[2, 0], Q[2, 1], Q[2, 2]
    # submerged part of the column at (u, v): w from -h/2 to w_top (clamped)
    w_top = np.clip((-zc - a * u - b * w_) / cc, -h / 2, h / 2)
    thick = w_top + h / 2
    vol = thick.sum() * dA
    wm = 0.5 * (w_top - h / 2)  # mid of the submerged column, along w
    # column centroid in {t}, relative to the floe centroid
    P = Q @ np.vstack([u, w_, wm])
    cb = (P * thick).sum(1) * dA / max(vol, 1e-300)
    # int z dV: z is linear along the column, so its mean is the value at wm
    zint = ((P[2] + zc) * thick).sum() * dA
    return vol, cb, zint


def hydrostatics(verts_local, nv, psi, zc, th, h, rho_w, rho_i, area, g=9.81, n=600):
    """(F_z, M_x, M_y, V): net vertical force (buoyancy - weight, N) and the buoyancy moment
    about the centroid (N m) from :func:`immersed`."""
    vol, cb, _ = immersed(verts_local, nv, psi, zc, th, h, n)
    fb = rho_w * g * vol
    return fb - rho_i * g * area * h, cb[1] * fb, -cb[0] * fb, vol


def potential_energy(verts_local, nv, psi, zc, th, h, rho_w, mass, zc_eq, g=9.81, n=300):
    """Hydrostatic potential energy (J) relative to the equilibrium pose:
    ``U = m g z_G - rho_w g int_sub z dV`` (the displaced water lifted to the surface)."""
    _, _, zint = immersed(verts_local, nv, psi, zc, th, h, n)
    _, _, z0 = immersed(verts_local, nv, 0.0, zc_eq, (0.0, 0.0), h, n)
    return mass * g * (zc - zc_eq) - rho_w * g * (zint - z0)
