"""Build the simulation objects of a scenario: hull, ice field, ice tank and control application.

This is the only place where scenario sections are mapped onto the parameter objects of
``taichi_ice`` and ``dp``; both packages stay unaware of the scenario format and of each other.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from icetank.scenario import Scenario, ScenarioError, resolve_path

# --------------------------------------------------------------------------------------------
# Poses at the start of a run
# --------------------------------------------------------------------------------------------


def towing_heading(oblique_angle_deg: float) -> float:
    """Vessel heading [rad] in {t} for a towing run along +x_t at oblique angle psi_r [deg].

    The carriage tows along +x_t. With ``psi = pi - psi_r`` the ice, which moves at ``-v`` relative
    to the vessel, meets it straight on the bow for ``psi_r = 180`` deg, and ``180 - psi_r``
    degrees off the bow otherwise (Table 3: 170 deg -> 10 deg). Frames are z up (y to port):
    for ``psi_r < 180`` the bow is turned to port of the towing direction, the ice comes from
    the starboard bow and pushes the vessel to port (Y > 0, N > 0;
    ``tests/icetank/test_towing_heading.py``).
    """
    return float(np.deg2rad(180.0 - oblique_angle_deg))


def initial_pose_t(sc: Scenario) -> np.ndarray:
    """Initial vessel pose ``eta_t`` [m, m, rad] in {t} for the scenario's mode."""
    if sc.run.mode == "towing" or sc.run.mode == "free_running":
        return np.array([sc.run.start_x, -0.5 * sc.tank.width, towing_heading(sc.run.heading_deg)])
    # DP: the vessel starts on its setpoint in {n}, and {n} starts at eta0_t (eq. 5, t = 0)
    e0 = np.asarray(sc.drift.eta0_t, dtype=float)
    sp = np.array([*sc.control.setpoint, np.deg2rad(sc.control.heading_setpoint_deg)])
    return e0 + sp


# --------------------------------------------------------------------------------------------
# Plant (taichi_ice)
# --------------------------------------------------------------------------------------------


def build_hull(sc: Scenario):
    """The vessel's hull: the parametric Arctic drillship or a hull file."""
    from taichi_ice.hull import drillship_hull, load_hull

    v = sc.vessel
    if v.hull == "ads":
        return drillship_hull(
            length=v.length, beam=v.beam, draught=v.draught, stem_angle_deg=v.stem_angle_deg,
            frame_angle_deg=v.frame_angle_deg, block_coefficient=v.block_coefficient,
        )
    path = resolve_path(v.hull, sc.path)
    try:
        return load_hull(path)
    except (OSError, ValueError) as e:
        raise ScenarioError([f"{sc.path or '<scenario>'}: vessel.hull: {e}"]) from None


def build_field(sc: Scenario, hull=None, eta_t0: np.ndarray | None = None):
    """Generate the scenario's ice field with a clear zone around the vessel.

    Returns ``(field, hull, eta_t0)``.
    """
    from shapely.geometry import Polygon

    from taichi_ice.field import FloeSizeDistribution, generate_ice_field

    if hull is None:
        hull = build_hull(sc)
    if eta_t0 is None:
        eta_t0 = initial_pose_t(sc)
    poly = np.asarray(hull.polygon_t(eta_t0))
    check_vessel_in_tank(sc, poly)
    zone = Polygon(poly).buffer(sc.ice.clear_zone, join_style=2) if sc.ice.clear_zone > 0 \
        else Polygon(poly)
    zone_xy = np.asarray(zone.exterior.coords)[:-1]
    fs = sc.ice.floe_size
    fsd = FloeSizeDistribution(distribution=fs.distribution, mean=fs.mean, std=fs.std,
                               min=fs.min, max=fs.max)
    where = sc.path or "<scenario>"
    if sc.ice.concentration <= 0.0:
        # open water: an empty field (a calm-water resistance run; the ice load is zero)
        from taichi_ice.field import IceField

        mv = int(sc.ice.max_vertices)
        return IceField(vertices=np.zeros((0, mv, 2)), n_vertices=np.zeros(0, np.int32),
                        position_t=np.zeros((0, 2)), angle=np.zeros(0), area=np.zeros(0),
                        thickness=sc.ice.thickness, tank_length=sc.tank.length,
                        tank_width=sc.tank.width, target_concentration=0.0,
                        seed=sc.ice.seed), hull, eta_t0
    try:
        field = generate_ice_field(
            sc.tank.length, sc.tank.width, sc.ice.concentration, sc.ice.thickness, fsd,
            sc.ice.seed, clear_zones=[zone_xy], max_vertices=sc.ice.max_vertices,
        )
    except ValueError as e:
        raise ScenarioError([f"{where}: ice: cannot generate the field: {e}"]) from None
    return field, hull, eta_t0


def check_vessel_in_tank(sc: Scenario, poly_t: np.ndarray) -> None:
    """The vessel's waterline at the start must lie inside the basin."""
    x, y = poly_t[:, 0], poly_t[:, 1]
    if x.min() < 0 or x.max() > sc.tank.length or y.min() < -sc.tank.width or y.max() > 0:
        raise ScenarioError([
            f"{sc.path or '<scenario>'}: the vessel's start pose puts the hull outside the tank "
            f"(hull x in [{x.min():.2f}, {x.max():.2f}], y in [{y.min():.2f}, {y.max():.2f}]; "
            f"tank x in [0, {sc.tank.length}], y in [-{sc.tank.width}, 0]): check run.start_x, "
            "drift.eta0_t, control.setpoint and tank.*"
        ])


def init_taichi(sc: Scenario) -> None:
    """Initialise Taichi for the scenario's backend and precision (once per process)."""
    from taichi_ice.runtime import init

    try:
        init(arch=sc.solver.arch, precision=sc.solver.precision)
    except (RuntimeError, ValueError) as e:
        raise ScenarioError([f"{sc.path or '<scenario>'}: solver.arch / solver.precision: {e}"]) \
            from None


def tank_params(sc: Scenario) -> dict:
    """Keyword arguments of :class:`taichi_ice.IceTank` other than field and hull."""
    from taichi_ice import params as tic

    f = sc.friction
    return dict(
        tank=tic.TankParams(length=sc.tank.length, width=sc.tank.width, depth=sc.tank.depth),
        ice=tic.IceParams(
            density=sc.ice.density, thickness=sc.ice.thickness,
            flexural_strength=sc.ice.flexural_strength,
            compressive_strength=sc.ice.compressive_strength,
            elastic_modulus=sc.ice.elastic_modulus, poisson_ratio=sc.ice.poisson_ratio,
            restitution=sc.ice.restitution, min_floe_area=sc.ice.min_floe_area,
            max_aspect_ratio=sc.ice.max_aspect_ratio,
        ),
        friction=tic.FrictionParams(
            ice_ice=tic.Friction(f.ice_ice.static, f.ice_ice.dynamic),
            ice_wall=tic.Friction(f.ice_wall.static, f.ice_wall.dynamic),
            ice_vessel=tic.Friction(f.ice_vessel.static, f.ice_vessel.dynamic),
        ),
        water=tic.WaterParams(
            density=sc.water.density, linear_form_drag=sc.water.linear_form_drag,
            angular_form_drag=sc.water.angular_form_drag, skin_friction=sc.water.skin_friction,
            current=tuple(sc.water.current), gravity=sc.water.gravity,
            vertical_drag=sc.water.vertical_drag,
            heave_damping_ratio=sc.water.heave_damping_ratio,
            tilt_damping_ratio=sc.water.tilt_damping_ratio,
        ),
        vessel=tic.VesselParams(mass=tuple(sc.vessel.mass), damping=tuple(sc.vessel.damping)),
        solver=tic.SolverParams(dt=sc.solver.dt, iterations=sc.solver.iterations,
                                tolerance=sc.solver.tolerance, scheme=sc.solver.scheme,
                                capacity_factor=sc.solver.capacity_factor,
                                cpu_parallel=sc.solver.cpu_parallel,
                                cpu_pipeline=sc.solver.cpu_pipeline,
                                cpu_pipeline_auto=sc.solver.cpu_pipeline_auto,
                                vertical=sc.solver.vertical,
                                contact_margin=sc.solver.contact_margin,
                                breaking_load_time=sc.solver.breaking_load_time,
                                max_tilt_deg=sc.solver.max_tilt_deg,
                                arch=sc.solver.arch, precision=sc.solver.precision),
    )


def build_tank(sc: Scenario, field, hull):
    """The ice tank of the scenario (Taichi must be initialised: :func:`init_taichi`)."""
    from taichi_ice.tank import IceTank

    return IceTank(field, hull, **tank_params(sc))


# --------------------------------------------------------------------------------------------
# Control application (dp)
# --------------------------------------------------------------------------------------------


def _params(cls, section, **extra):
    names = {f.name for f in dataclasses.fields(cls)}
    kw = {k: getattr(section, k) for k in names if hasattr(section, k)}
    kw.update(extra)
    return cls(**kw)


def make_observer(sc: Scenario, suite: int, kind: str):
    """One observer object (passive or Kalman) for a sensor suite."""
    from dp import params as P
    from dp.observers import KalmanObserver, PassiveObserver

    vessel = _params(P.VesselModel, sc.vessel)
    if kind == "passive":
        return PassiveObserver(vessel, _params(P.PassiveObserverParams, sc.observer, suite=suite))
    sens = _params(P.SensorParams, sc.sensors)
    return KalmanObserver(vessel, _params(P.KalmanObserverParams, sc.kalman, suite=suite), sens)


def build_control_app(sc: Scenario, drift: bool = True):
    """The control application of the scenario (sensors ... thrusters, drift generator)."""
    from dp import params as P
    from dp.allocation import make_allocator
    from dp.application import ControlApplication
    from dp.controller import NonlinearPID
    from dp.drift import make_drift
    from dp.reference import ReferenceFilter
    from dp.sensors import Sensors
    from dp.thrusters import ThrusterDynamics

    vessel = _params(P.VesselModel, sc.vessel)
    thr = _params(P.ThrusterParams, sc.thrusters)
    drift_p = _params(P.DriftParams, sc.drift, kind=sc.drift.kind if drift else "none")
    wind = np.asarray(sc.disturbance.wind_b, dtype=float)
    return ControlApplication(
        vessel=vessel,
        sensors=Sensors(_params(P.SensorParams, sc.sensors)),
        observer=make_observer(sc, sc.control.suite, sc.control.observer),
        extra_observers=[make_observer(sc, o.suite, o.observer)
                         for o in sc.control.extra_observers],
        reference=ReferenceFilter(_params(P.ReferenceFilterParams, sc.reference_filter)),
        controller=NonlinearPID(vessel, _params(P.PIDParams, sc.pid)),
        allocator=make_allocator(thr, _params(P.AllocationParams, sc.allocation)),
        thrusters=ThrusterDynamics(thr),
        drift=make_drift(drift_p),
        setpoint_n=np.array([*sc.control.setpoint,
                             math.radians(sc.control.heading_setpoint_deg)]),
        wind_b=None if not np.any(wind) else (lambda t, w=wind: w),
        failure=make_failure(sc),
    )


def make_failure(sc: Scenario):
    """The scenario's thruster failure (``thrusters.failed`` / ``failed_group``), or None."""
    from dp.failures import ThrusterFailure
    from icetank.scenario import failed_thrusters

    idx = failed_thrusters(sc)
    if not idx:
        return None
    return ThrusterFailure(failed=idx, fail_at=sc.thrusters.fail_at,
                           name=sc.thrusters.failed_group)
