"""Empirical ice load for Figure 5: Lindqvist (1989) level-ice resistance times concentration.

The paper's Figure 5 compares with the pack-ice formula of Woolgar and Colbourne (2010), which the
paper does not write out. The team's stand-in is Lindqvist's level-ice resistance, scaled by the
ice concentration c. The formula, its source and its terms are in
:mod:`taichi_ice.resistance` (one copy in the code base); this module applies it to a scenario:
the hull's waterline entrance angle is read off the hull polygon
(:func:`taichi_ice.resistance.entrance_angle`), the resistance is put on the vessel against its
velocity through the water in {b}, so an oblique tow gets a sway component, and no yaw moment
(NaN: the formula has none).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["managed_ice_resistance", "empirical_towing_load_b"]


def managed_ice_resistance(sc, speed: float | None = None, concentration: float | None = None,
                           thickness: float | None = None, term: str = "total") -> float:
    """The stand-in for managed ice: concentration x Lindqvist level-ice resistance [N].

    The hull, ice and friction come from the scenario ``sc``; ``speed``, ``concentration`` and
    ``thickness`` default to ``run.speed``, ``ice.concentration`` and ``ice.thickness``;
    ``term`` picks ``"total"`` or one of ``"crushing"``, ``"bending"``, ``"submersion"``.
    """
    import dataclasses

    from icetank.experiments import lindqvist_for

    c = sc.ice.concentration if concentration is None else concentration
    if thickness is not None:
        sc = sc.replace(ice=dataclasses.replace(sc.ice, thickness=thickness))
    r = lindqvist_for(sc, sc.run.speed if speed is None else speed)
    return c * getattr(r, term)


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
