"""Lindqvist's (1989) level-ice resistance of a ship, the reference curve of the towing study
(pure numpy; no Taichi).

Source: Lindqvist, G., 1989, "A straightforward method for calculation of ice resistance of
ships", Proc. 10th Int. Conf. on Port and Ocean Engineering under Arctic Conditions (POAC'89),
Luleå, vol. 2, pp. 722-735; written out again in Riska, K., 2011, "Ship-ice interaction in ship
design: theory and practice", in *Encyclopedia of Life Support Systems* (EOLSS), eqs. for
``R_c, R_b, R_s``. With the stem angle ``phi`` (buttock angle at the stem, from the horizontal),
the waterline entrance angle ``alpha`` and the normal angle ``psi = atan(tan phi / sin alpha)``:

* crushing: ``R_c = 0.5 sigma_b h^2 (tan phi + mu cos phi / cos psi)
  / (1 - mu sin phi / cos psi)``
* bending: ``R_b = 27/64 sigma_b B h^1.5 / sqrt(E / (12 (1 - nu^2) g rho_w))
  (tan psi + mu cos phi) / (cos psi sin alpha) (1 + 1 / cos psi)``
* submersion: ``R_s = (rho_w - rho_i) g h B (T (B + T) / (B + 2 T) + mu (0.7 L - T / tan phi
  - B / (4 tan alpha) + T cos phi cos psi sqrt(1 / sin^2 phi + 1 / tan^2 alpha)))``
* speed: ``R = (R_c + R_b) (1 + 1.4 v / sqrt(g h)) + R_s (1 + 9.4 v / sqrt(g L))``.

``sigma_b`` is the flexural strength, ``mu`` the ice-hull friction, ``L, B, T`` the waterline
length, beam and draught. The formula is for *level* ice; the towing study multiplies it by the
concentration as a stand-in for the managed-ice formula of the paper's Figure 5 (Woolgar and
Colbourne 2010), whose text we do not have. In broken ice the floes need not be broken by
bending, so the submersion term times the concentration is the closer comparison for the part
of the load that buoyancy drives; :func:`lindqvist_resistance` returns every term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LindqvistResistance", "lindqvist_resistance", "entrance_angle"]


@dataclass(frozen=True)
class LindqvistResistance:
    """Terms of Lindqvist's level-ice resistance (N) and the angles used (rad)."""

    crushing: float
    bending: float
    submersion: float
    total: float
    stem_angle: float
    entrance_angle: float
    normal_angle: float


def entrance_angle(vertices_b, beam: float | None = None) -> float:
    """Waterline entrance angle (rad) of a hull polygon: the angle of the bow waterline to
    the centreline where the half-breadth is ``B/4`` (port side; the polygon is symmetric)."""
    v = np.asarray(vertices_b, dtype=float)
    b = (v[:, 1].max() - v[:, 1].min()) if beam is None else beam
    y_q = 0.25 * b
    best = None
    for k in range(len(v)):
        p, q = v[k], v[(k + 1) % len(v)]
        if p[0] <= 0 and q[0] <= 0:
            continue  # aft half
        lo, hi = sorted((p[1], q[1]))
        if lo <= y_q <= hi and hi > lo and min(p[1], q[1]) >= 0.0:
            d = q - p
            ang = math.atan2(abs(d[1]), abs(d[0]))
            if best is None or max(p[0], q[0]) > best[0]:
                best = (max(p[0], q[0]), ang)
    if best is None:
        raise ValueError("entrance_angle: the polygon has no bow edge at B/4")
    return best[1]


def lindqvist_resistance(*, speed: float, thickness: float, flexural_strength: float,
                         length: float, beam: float, draught: float, stem_angle: float,
                         entrance_angle: float, friction: float, elastic_modulus: float = 10e6,
                         poisson_ratio: float = 0.3, rho_w: float = 1000.0,
                         rho_i: float = 900.0, g: float = 9.81) -> LindqvistResistance:
    """Lindqvist (1989) level-ice resistance, N (see the module docstring). Angles in rad."""
    for name, val in (("speed", speed), ("thickness", thickness),
                      ("flexural_strength", flexural_strength), ("length", length),
                      ("beam", beam), ("draught", draught)):
        if not (math.isfinite(val) and val >= 0):
            raise ValueError(f"lindqvist_resistance: {name}={val} must be >= 0")
    phi, alpha, mu = stem_angle, entrance_angle, friction
    if not (0 < phi < math.pi / 2 and 0 < alpha < math.pi / 2):
        raise ValueError("lindqvist_resistance: stem_angle and entrance_angle must be in "
                         "(0, pi/2) rad")
    h, B, T, L = thickness, beam, draught, length
    psi = math.atan(math.tan(phi) / math.sin(alpha))
    cpsi = math.cos(psi)
    r_c = 0.5 * flexural_strength * h**2 * (math.tan(phi) + mu * math.cos(phi) / cpsi) / (
        1.0 - mu * math.sin(phi) / cpsi)
    r_b = (27.0 / 64.0 * flexural_strength * B * h**1.5
           / math.sqrt(elastic_modulus / (12.0 * (1.0 - poisson_ratio**2) * g * rho_w))
           * (math.tan(psi) + mu * math.cos(phi)) / (cpsi * math.sin(alpha))
           * (1.0 + 1.0 / cpsi))
    r_s = (rho_w - rho_i) * g * h * B * (
        T * (B + T) / (B + 2.0 * T)
        + mu * (0.7 * L - T / math.tan(phi) - B / (4.0 * math.tan(alpha))
                + T * math.cos(phi) * cpsi
                * math.sqrt(1.0 / math.sin(phi)**2 + 1.0 / math.tan(alpha)**2)))
    total = (r_c + r_b) * (1.0 + 1.4 * speed / math.sqrt(g * h)) + r_s * (
        1.0 + 9.4 * speed / math.sqrt(g * L))
    return LindqvistResistance(r_c, r_b, r_s, total, phi, alpha, psi)
