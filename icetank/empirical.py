"""Empirical ice resistance for Figure 5: Lindqvist (1989) level-ice resistance times concentration.

The paper's Figure 5 compares with the pack-ice formula of Woolgar and Colbourne (2010), which the
paper does not write out. The team's stand-in is the level-ice resistance of

    Lindqvist, G. (1989). A straightforward method for calculation of ice resistance of ships.
    Proc. 10th Int. Conf. on Port and Ocean Engineering under Arctic Conditions (POAC), Lulea,
    pp. 722-735,

scaled by the ice concentration c (a managed-ice field of concentration c as level ice with a
fraction c of its area). With h the ice thickness, sigma_b its flexural strength, E its elastic
modulus, nu its Poisson ratio, mu the ice-hull friction, B, T, L the beam, draught and length,
phi the stem angle, alpha the waterline entrance angle and psi = atan(tan(phi) / sin(alpha)) the
angle of the hull normal at the stem:

    crushing    R_c = 0.5 sigma_b h^2 (tan(phi) + mu cos(phi) / cos(psi))
                      / (1 - mu sin(phi) / cos(psi))
    bending     R_b = 27/64 sigma_b B h^1.5 / sqrt(E / (12 (1 - nu^2) g rho_w))
                      (tan(psi) + mu cos(phi) / (sin(alpha) cos(psi))) (1 + 1 / cos(psi))
    submersion  R_s = (rho_w - rho_i) g h B (T (B + T) / (B + 2 T)
                      + mu (0.7 L - T / tan(phi) - B / (4 tan(alpha))
                            + T cos(phi) cos(psi) sqrt(1 / sin(phi)^2 + 1 / tan(alpha)^2)))
    total       R   = (R_c + R_b) (1 + 1.4 v / sqrt(g h)) + R_s (1 + 9.4 v / sqrt(g L))

The entrance angle follows from the stem and frame angles (beta, Table 4) through
``tan(beta) = tan(alpha) / sin(phi)``. The formula gives a resistance only (a force against the
motion); here it is put on the vessel against its velocity through the water in {b}, so an
oblique tow gets a sway component, and no yaw moment (NaN: the formula has none).

Lives in ``icetank/`` until the ice-solver's own copy lands; then one of the two should go.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["G", "lindqvist_resistance", "managed_ice_resistance", "empirical_towing_load_b"]

G = 9.81
"""Gravitational acceleration [m/s^2]."""


def lindqvist_resistance(*, h: float, v: float, sigma_b: float, E: float, nu: float, mu: float,
                         B: float, T: float, L: float, stem_angle_deg: float,
                         entrance_angle_deg: float, rho_w: float = 1000.0,
                         rho_i: float = 900.0, g: float = G) -> dict:
    """Lindqvist (1989) level-ice resistance and its terms, N.

    Parameters
    ----------
    h : ice thickness [m]; v : speed [m/s]; sigma_b : flexural strength [Pa];
    E : elastic modulus [Pa]; nu : Poisson ratio [-]; mu : ice-hull friction [-];
    B, T, L : beam, draught, length [m]; stem_angle_deg, entrance_angle_deg : phi, alpha [deg];
    rho_w, rho_i : water and ice density [kg/m^3]; g [m/s^2].

    Returns
    -------
    dict
        ``crushing``, ``bending``, ``submersion`` (the static terms R_c, R_b, R_s) and
        ``total`` (with the speed factors), N.
    """
    phi = math.radians(stem_angle_deg)
    alpha = math.radians(entrance_angle_deg)
    psi = math.atan(math.tan(phi) / math.sin(alpha))
    rc = 0.5 * sigma_b * h**2 * (math.tan(phi) + mu * math.cos(phi) / math.cos(psi)) \
        / (1.0 - mu * math.sin(phi) / math.cos(psi))
    rb = 27.0 / 64.0 * sigma_b * B * h**1.5 / math.sqrt(E / (12.0 * (1.0 - nu**2) * g * rho_w)) \
        * (math.tan(psi) + mu * math.cos(phi) / (math.sin(alpha) * math.cos(psi))) \
        * (1.0 + 1.0 / math.cos(psi))
    rs = (rho_w - rho_i) * g * h * B * (
        T * (B + T) / (B + 2.0 * T)
        + mu * (0.7 * L - T / math.tan(phi) - B / (4.0 * math.tan(alpha))
                + T * math.cos(phi) * math.cos(psi)
                * math.sqrt(1.0 / math.sin(phi) ** 2 + 1.0 / math.tan(alpha) ** 2)))
    total = (rc + rb) * (1.0 + 1.4 * v / math.sqrt(g * h)) + rs * (1.0 + 9.4 * v / math.sqrt(g * L))
    return {"crushing": rc, "bending": rb, "submersion": rs, "total": total}


def managed_ice_resistance(sc, speed: float | None = None, concentration: float | None = None,
                           thickness: float | None = None) -> float:
    """The stand-in for managed ice: concentration x Lindqvist level-ice resistance [N].

    The hull, ice and friction come from the scenario ``sc``; ``speed``, ``concentration`` and
    ``thickness`` default to ``run.speed``, ``ice.concentration`` and ``ice.thickness``.
    """
    v = sc.vessel
    c = sc.ice.concentration if concentration is None else concentration
    h = sc.ice.thickness if thickness is None else thickness
    mu = sc.friction.ice_vessel
    mu = float(getattr(mu, "dynamic", mu))
    phi = math.radians(v.stem_angle_deg)
    alpha = math.degrees(math.atan(math.tan(math.radians(v.frame_angle_deg)) * math.sin(phi)))
    r = lindqvist_resistance(
        h=h, v=sc.run.speed if speed is None else speed, sigma_b=sc.ice.flexural_strength,
        E=sc.ice.elastic_modulus, nu=sc.ice.poisson_ratio, mu=mu, B=v.beam, T=v.draught,
        L=v.length, stem_angle_deg=v.stem_angle_deg, entrance_angle_deg=alpha,
        rho_w=sc.water.density, rho_i=sc.ice.density)
    return c * r["total"]


def empirical_towing_load_b(sc, speed: float, heading_deg: float,
                            concentration: float | None = None,
                            thickness: float | None = None) -> np.ndarray:
    """The empirical ice load ON the vessel in {b} for a tow at oblique angle ``heading_deg``:
    ``[X, Y, N]`` [N, N, N m], the resistance against the vessel's velocity, N = NaN."""
    from icetank.build import towing_heading

    psi = towing_heading(heading_deg)
    r = managed_ice_resistance(sc, speed, concentration, thickness)
    # velocity along +x_t, in {b}: R(psi)^T [1, 0] = [cos psi, -sin psi]
    return np.array([-r * math.cos(psi), r * math.sin(psi), math.nan])
