"""Polygon inertia and rotational water drag of a floe against closed forms.

Both through the public API: the inertia from the spin-up under a known torque with the water
drag off (``omega(t) = N t / I_z``), the rotational drag from the spin-down of a square floe,
whose drag integrals are computed here independently of :mod:`taichi_ice.model`.
"""

import math

import numpy as np
import pytest
from scipy.integrate import dblquad

from taichi_ice import IceParams, IceTank, TankParams, WaterParams

from .conftest import NO_DRAG, hand_field, square

#: a constant torque adds dt N / I per step: exact up to round-off
SPIN_RTOL = 1e-9


def polygon(vertices, n_pad=8):
    v = np.asarray(vertices, float)
    v = v - polygon_centroid(v)
    return np.vstack([v, np.repeat(v[-1:], n_pad - len(v), axis=0)])


def polygon_centroid(v):
    x, y = v[:, 0], v[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = cr.sum() / 2
    return np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6 * a)


CASES = {
    # name: (local vertices, area, polar second moment about the centroid per unit area)
    "rectangle 0.8x0.3": ([[0, 0], [0.8, 0], [0.8, 0.3], [0, 0.3]], 0.24,
                          (0.8**2 + 0.3**2) / 12),
    # right triangle with legs a, b: J/A = (a^2 + b^2) / 18 about the centroid
    "right triangle 0.6x0.4": ([[0, 0], [0.6, 0], [0, 0.4]], 0.12, (0.36 + 0.16) / 18),
    # regular hexagon of circumradius R: J/A = 5 R^2 / 12
    "hexagon R=0.3": ([[0.3 * math.cos(k * math.pi / 3), 0.3 * math.sin(k * math.pi / 3)]
                       for k in range(6)], 1.5 * math.sqrt(3) * 0.09, 5 * 0.09 / 12),
}


@pytest.mark.parametrize("name", list(CASES))
def test_polygon_inertia_from_spin_up(name):
    verts, area, j_per_area = CASES[name]
    ice = IceParams()
    f = hand_field([polygon(verts)], [[3.0, -2.5]])
    f.n_vertices[:] = len(verts)
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=ice, water=WaterParams(**NO_DRAG))
    torque, T = 0.01, 1.0  # N m, s
    tank.set_floe_force([[0.0, 0.0]], torque=[torque])
    tank.advance(T)
    snap = tank.snapshot()
    tank.close()
    m = ice.density * f.thickness * area
    assert snap["mass"][0] == pytest.approx(m, rel=1e-12)
    inertia = m * j_per_area
    assert snap["omega"][0] == pytest.approx(torque * T / inertia, rel=SPIN_RTOL)
    np.testing.assert_allclose(snap["velocity_t"][0], 0.0, atol=1e-12)  # a pure couple


def test_square_spin_down_follows_closed_form():
    """omega(t) = omega0 / (1 + k_rot omega0 t / I) with k_rot from the square's integrals.

    k_rot = 1/2 rho_w (C_ang draft sum_edges int |s|^3 ds + C_skin int_A r^3 dA): each edge of
    a square of side a gives int_{-a/2}^{a/2} |s|^3 ds = a^4 / 32, so the side faces give
    a^4 / 8; the bottom integral is a^5 times int over the unit square of r^3 (numerically).
    """
    side, w0, T = 0.5, 1.0, 5.0
    water, ice = WaterParams(), IceParams()
    f = hand_field([square(side)], [[3.0, -2.5]])
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=ice, water=water)
    tank.set_floe_velocity([[0.0, 0.0]], omega=[w0])
    tank.advance(T)
    snap = tank.snapshot()
    tank.close()
    draft = f.thickness * ice.density / water.density
    g_form = side**4 / 8
    unit, _ = dblquad(lambda y, x: (x * x + y * y) ** 1.5, -0.5, 0.5, -0.5, 0.5,
                      epsabs=1e-13, epsrel=1e-12)
    g_skin = unit * side**5
    k_rot = 0.5 * water.density * (water.angular_form_drag * draft * g_form
                                   + water.skin_friction * g_skin)
    m = ice.density * f.thickness * side**2
    inertia = m * side**2 / 6
    w_exact = w0 / (1.0 + k_rot * w0 * T / inertia)
    # the per-step update w <- w / (1 + k |w| dt / I) composes exactly: round-off only
    assert snap["omega"][0] == pytest.approx(w_exact, rel=1e-9)
    assert w_exact < 0.9 * w0  # the drag is large enough here for the test to mean something
    np.testing.assert_allclose(snap["velocity_t"][0], 0.0, atol=1e-12)
