"""Numerical ice tank: Taichi discrete-element solver for managed sea ice (the process plant).

Public API::

    import taichi_ice
    taichi_ice.init(arch="cpu", precision="f64")     # once per process, never at import
    tank = taichi_ice.IceTank(field, hull, tank=taichi_ice.TankParams(75, 18), ...)
    tank.reset_vessel(eta_t, nu_b, mode="towing" | "free_running" | "dp")
    res = tank.advance(duration, tau_b=..., towing_velocity_t=...)
"""

from .breaking import bending_capacity, breaking_distance, split_floe
from .field import FloeSizeDistribution, IceField, generate_ice_field, standard_bench_field
from .hull import HullGeometry, drillship_hull, load_hull
from .params import (
    Friction,
    FrictionParams,
    IceParams,
    SolverParams,
    TankParams,
    VesselParams,
    WaterParams,
)
from .runtime import GPUUnavailableError, SolverDivergedError, init, is_initialized
from .tank import VESSEL_MODES, AdvanceResult, BreakEvent, IceTank

__all__ = [
    "init", "is_initialized", "SolverDivergedError", "GPUUnavailableError",
    "IceTank", "AdvanceResult", "BreakEvent", "VESSEL_MODES",
    "TankParams", "IceParams", "Friction", "FrictionParams", "WaterParams", "VesselParams",
    "SolverParams",
    "FloeSizeDistribution", "IceField", "generate_ice_field", "standard_bench_field",
    "HullGeometry", "drillship_hull", "load_hull",
    "bending_capacity", "breaking_distance", "split_floe",
]

