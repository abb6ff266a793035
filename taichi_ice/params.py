"""Frozen, validated parameter dataclasses of the ice tank (names = the scenario TOML keys).

Every dataclass checks its values on construction and raises ``ValueError`` naming the field and
its allowed range, so a bad value never reaches a kernel. SI units throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["TankParams", "IceParams", "Friction", "FrictionParams", "WaterParams",
           "VesselParams", "SolverParams"]


def _check(name: str, value: float, lo: float | None = None, hi: float | None = None, *,
           lo_open: bool = False, hi_open: bool = False) -> None:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}={value!r}: must be finite")
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
    if bad_lo or bad_hi:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        rng = f"{lb}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{rb}"
        raise ValueError(f"{name}={value!r}: allowed range {rng}")


@dataclass(frozen=True)
class TankParams:
    """Basin size. {t}: x in [0, length], y in [-width, 0].

    Attributes: length (m, > 0), width (m, > 0), depth (m, > 0; informative only: the
    water is a plane).
    """

    length: float
    width: float
    depth: float = 2.5

    def __post_init__(self):
        _check("tank.length", self.length, 0.0, lo_open=True)
        _check("tank.width", self.width, 0.0, lo_open=True)
        _check("tank.depth", self.depth, 0.0, lo_open=True)


@dataclass(frozen=True)
class IceParams:
    """Ice material.

    Attributes
    ----------
    density : kg/m^3, (0, water density)
    flexural_strength : Pa, > 0 (>= 1e11 switches breaking off in practice)
    compressive_strength : Pa, > 0 (crushing cap, see :mod:`taichi_ice.kernels`)
    elastic_modulus : Pa, > 0
    poisson_ratio : [0, 0.5)
    restitution : [0, 1]
    min_floe_area : m^2, >= 0 (a split giving a smaller piece is rejected)
    max_aspect_ratio : >= 1 (a split giving a more elongated piece is rejected)
    thickness : m, > 0, or None to take it from the IceField
    """

    density: float = 900.0
    flexural_strength: float = 60.8e3
    compressive_strength: float = 92.0e3
    elastic_modulus: float = 10.0e6
    poisson_ratio: float = 0.3
    restitution: float = 0.1
    min_floe_area: float = 0.01
    max_aspect_ratio: float = 5.0
    thickness: float | None = None

    def __post_init__(self):
        _check("ice.density", self.density, 0.0, lo_open=True)
        _check("ice.flexural_strength", self.flexural_strength, 0.0, lo_open=True)
        _check("ice.compressive_strength", self.compressive_strength, 0.0, lo_open=True)
        _check("ice.elastic_modulus", self.elastic_modulus, 0.0, lo_open=True)
        _check("ice.poisson_ratio", self.poisson_ratio, 0.0, 0.5, hi_open=True)
        _check("ice.restitution", self.restitution, 0.0, 1.0)
        _check("ice.min_floe_area", self.min_floe_area, 0.0)
        _check("ice.max_aspect_ratio", self.max_aspect_ratio, 1.0)
        if self.thickness is not None:
            _check("ice.thickness", self.thickness, 0.0, lo_open=True)


@dataclass(frozen=True)
class Friction:
    """Coulomb friction of one pair type: ``static`` (sticking threshold) and ``dynamic``
    (sliding) coefficients, both in [0, 10], dynamic <= static."""

    static: float
    dynamic: float

    def __post_init__(self):
        _check("friction.static", self.static, 0.0, 10.0)
        _check("friction.dynamic", self.dynamic, 0.0, 10.0)
        if self.dynamic > self.static:
            raise ValueError(f"friction.dynamic={self.dynamic} must be <= "
                             f"friction.static={self.static}")


@dataclass(frozen=True)
class FrictionParams:
    """Friction per pair type (paper Table 1)."""

    ice_ice: Friction = field(default_factory=lambda: Friction(0.2, 0.2))
    ice_wall: Friction = field(default_factory=lambda: Friction(0.2, 0.2))
    ice_vessel: Friction = field(default_factory=lambda: Friction(0.0976, 0.0976))

    def __post_init__(self):
        for n in ("ice_ice", "ice_wall", "ice_vessel"):
            f = getattr(self, n)
            if isinstance(f, (tuple, list)):
                object.__setattr__(self, n, Friction(*f))
            elif isinstance(f, dict):
                object.__setattr__(self, n, Friction(**f))
            elif not isinstance(f, Friction):
                raise ValueError(f"friction.{n}={f!r}: expected Friction(static, dynamic)")


@dataclass(frozen=True)
class WaterParams:
    """Water (paper Table 1).

    Attributes
    ----------
    density : kg/m^3, > 0
    linear_form_drag, angular_form_drag, skin_friction : dimensionless, [0, 100]
    current : (2,) m/s in {t}, uniform current (|current| <= 10)
    gravity : m/s^2, (0, 100]
    vertical_drag : dimensionless, [0, 100]; quadratic drag coefficient of a floe's plan area
        moving vertically (default 1.17, a circular disk normal to the flow, Hoerner 1965)
    heave_damping_ratio, tilt_damping_ratio : fraction of critical, [0, 2]; linear damping of
        heave and of roll/pitch standing in for wave radiation (default 0.2; an assumption,
        see :mod:`taichi_ice.solver.hydro` and data/dypic/assumptions.toml)
    """

    density: float = 1000.0
    linear_form_drag: float = 0.4
    angular_form_drag: float = 0.6
    skin_friction: float = 0.01
    current: tuple = (0.0, 0.0)
    gravity: float = 9.81
    vertical_drag: float = 1.17
    heave_damping_ratio: float = 0.2
    tilt_damping_ratio: float = 0.2

    def __post_init__(self):
        _check("water.density", self.density, 0.0, lo_open=True)
        _check("water.linear_form_drag", self.linear_form_drag, 0.0, 100.0)
        _check("water.angular_form_drag", self.angular_form_drag, 0.0, 100.0)
        _check("water.skin_friction", self.skin_friction, 0.0, 100.0)
        _check("water.gravity", self.gravity, 0.0, 100.0, lo_open=True)
        _check("water.vertical_drag", self.vertical_drag, 0.0, 100.0)
        _check("water.heave_damping_ratio", self.heave_damping_ratio, 0.0, 2.0)
        _check("water.tilt_damping_ratio", self.tilt_damping_ratio, 0.0, 2.0)
        c = np.asarray(self.current, dtype=float).reshape(-1)
        if c.shape != (2,) or not np.all(np.isfinite(c)) or np.hypot(*c) > 10.0:
            raise ValueError(f"water.current={self.current!r}: expected 2 finite values, "
                             "|current| <= 10 m/s")
        object.__setattr__(self, "current", (float(c[0]), float(c[1])))


@dataclass(frozen=True)
class VesselParams:
    """Vessel rigid-body model (eqs. 28-29): ``M = diag(mass)``, ``D = diag(damping)``.

    Attributes: mass (3,) [kg, kg, kg m^2], > 0; damping (3,) [kg/s, kg/s, kg m^2/s], >= 0.
    """

    mass: tuple = (2535.0, 2535.0, 8485.0)
    damping: tuple = (75.0, 100.0, 3205.0)

    def __post_init__(self):
        m = np.asarray(self.mass, dtype=float).reshape(-1)
        d = np.asarray(self.damping, dtype=float).reshape(-1)
        if m.shape != (3,):
            raise ValueError(f"vessel.mass={self.mass!r}: expected 3 values")
        if d.shape != (3,):
            raise ValueError(f"vessel.damping={self.damping!r}: expected 3 values")
        for k in range(3):
            _check(f"vessel.mass[{k}]", m[k], 0.0, lo_open=True)
            _check(f"vessel.damping[{k}]", d[k], 0.0)
        object.__setattr__(self, "mass", tuple(float(x) for x in m))
        object.__setattr__(self, "damping", tuple(float(x) for x in d))


#: the contact solve's schemes (``solver.scheme``)
SOLVER_SCHEMES = ("jacobi", "gauss-seidel")


@dataclass(frozen=True)
class SolverParams:
    """Contact solver settings.

    Attributes
    ----------
    dt : s, (0, 0.1]; the fixed step
    iterations : velocity-solver passes per step, [1, 200] (compile-time constant)
    tolerance : m/s, [0, 0.01]; the contact solve's velocity tolerance. 0 (default): every
        pass updates every contact exactly. Above 0, a floe-floe or floe-wall contact whose
        every row would change its impulse by at most ``tolerance`` times the row's
        effective mass keeps its impulses for that pass (unless its normal impulse would
        drop to zero), so that converged contacts go quiet and the exact skips pass them by
        (:func:`taichi_ice.solver.contact.update_unit`). Each such contact's velocity error
        may then stay up to ``tolerance``, of either sign. The vessel's contacts are always
        solved exactly. Measured in Case 2 over ten sensor seeds (docs/performance-log.md, "An
        eighth round"): 1e-4 leaves the DP errors alone and lowers the mean sway ice load by
        about 4 % (two standard errors)
    scheme : the contact solve's passes, ``"jacobi"`` (default) or ``"gauss-seidel"``.
        Jacobi: every contact of a pass sees the bodies as the previous pass left them, with
        each body's mass split among its contacts; it runs on every path (threaded CPU, GPU)
        with the same results. Gauss-Seidel (projected Gauss-Seidel): every contact sees the
        updates of the contacts before it in the pass, with the bodies' full masses; it
        converges in fewer passes (docs/performance-log.md, "A fifteenth round": in Case 2's
        packed field 5 Gauss-Seidel passes leave less error in the hull load than 10 Jacobi
        ones) and runs on the one-thread and pipelined CPU paths only (bit-identical between
        them); ``cpu_parallel`` and the GPU refuse it
    capacity_factor : floe capacity = ceil(capacity_factor * N0), [1, 16]
    max_contacts_per_floe : contact slots owned by one floe, [4, 128]
    contact_margin : m, [0, 1]; speculative contact distance: bodies closer than this get a
        contact, which lets them close the gap within the step and no further
    neighbor_skin : m, (0, 1]; extra radius of the neighbour lists (rebuilt when a floe has
        moved skin / 2)
    max_pairs_per_floe : neighbour-list slots per floe, [4, 256]
    slop : m, [0, 1]; penetration left uncorrected by the split impulse; a gap within it
        counts as touching (the contact may not approach), so floes rest within +-slop
    position_correction : [0, 1]; fraction of the penetration removed per step (split impulse)
    restitution_threshold : m/s, >= 0; slower impacts do not bounce
    max_speed : m/s, > 0; a faster floe or vessel raises SolverDivergedError
    breaking : bool; enable flexural failure (it is also off when flexural_strength is huge)
    max_splits_per_step : [0, 4096]; flagged floes processed per step
    cpu_parallel : bool; on the CPU, run every phase as a parallel loop on Taichi's thread
        pool (``iters + 5`` loops and 4 launches per step). Default False: one thread runs
        whole control periods in one launch (:func:`taichi_ice.kernels.k_advance_serial`),
        which on the 2-core reference machine was faster on the benchmark scene at every size
        from 1k to 64k floes (1.5 to 5 times; only a fully active 64k field ran 1.4 times
        faster threaded). Results are bit-identical either way. Ignored on the GPU (always
        parallel).
    cpu_pipeline : bool; on the CPU, split the one-thread step between two threads as a
        pipeline (:func:`taichi_ice.kernels.k_advance_duo`: one thread walks the grid, the
        other integrates, and both solve the Jacobi passes' blocks as they become ready).
        Bit-identical results. Needs Taichi's thread pool to have two threads or more
        (``taichi_ice.init(cpu_threads=...)``); with one, the one-thread step runs.
        Ignored with ``cpu_parallel`` and on the GPU
    cpu_pipeline_auto : bool; with ``cpu_pipeline``, time both paths now and then while the
        run goes and run the faster one (:class:`taichi_ice.pathchoice.PathChooser`: every
        200 to 1 600 launches, the other path settled for 0.5 s and timed 3 times against the
        chosen path's last 3 launches). The results are the same bit for bit; the
        one-thread kernel is compiled too (minutes, once). For machines whose second core
        may be busy, and for fields whose grid walk is most of the step
    vertical : bool; floes move in heave, roll and pitch with hydrostatics (default True).
        False locks them to the plane (the planar solver: hull contacts act through their
        horizontal part only; for comparisons)
    breaking_load_time : s, (0, 10]; the averaging time of the bending load that breaks a
        floe (:mod:`taichi_ice.solver.fracture`; default 0.05 s)
    max_tilt_deg : deg, [10, 89]; a floe's tilt stops there (floes do not turn over)
    arch, precision : informative (the runtime is fixed by :func:`taichi_ice.init`); arch
        "gpu" refuses scheme "gauss-seidel"
    """

    dt: float = 0.01
    iterations: int = 10
    tolerance: float = 0.0
    scheme: str = "jacobi"
    capacity_factor: float = 2.0
    max_contacts_per_floe: int = 32
    contact_margin: float = 0.002
    neighbor_skin: float = 0.03
    max_pairs_per_floe: int = 24
    slop: float = 0.0005
    position_correction: float = 0.2
    restitution_threshold: float = 0.005
    max_speed: float = 50.0
    breaking: bool = True
    max_splits_per_step: int = 64
    cpu_parallel: bool = False
    cpu_pipeline: bool = False
    cpu_pipeline_auto: bool = False
    vertical: bool = True
    breaking_load_time: float = 0.05
    max_tilt_deg: float = 80.0
    arch: str = "cpu"
    precision: str = "f64"

    def __post_init__(self):
        _check("solver.dt", self.dt, 0.0, 0.1, lo_open=True)
        if int(self.iterations) != self.iterations:
            raise ValueError(f"solver.iterations={self.iterations!r}: must be an integer")
        _check("solver.iterations", self.iterations, 1, 200)
        _check("solver.tolerance", self.tolerance, 0.0, 0.01)
        if self.scheme not in SOLVER_SCHEMES:
            raise ValueError(f"solver.scheme={self.scheme!r}: allowed "
                             + " or ".join(repr(s) for s in SOLVER_SCHEMES))
        _check("solver.capacity_factor", self.capacity_factor, 1.0, 16.0)
        _check("solver.max_contacts_per_floe", self.max_contacts_per_floe, 4, 128)
        _check("solver.contact_margin", self.contact_margin, 0.0, 1.0)
        _check("solver.slop", self.slop, 0.0, 1.0)
        _check("solver.neighbor_skin", self.neighbor_skin, 0.0, 1.0, lo_open=True)
        _check("solver.max_pairs_per_floe", self.max_pairs_per_floe, 4, 256)
        _check("solver.position_correction", self.position_correction, 0.0, 1.0)
        _check("solver.restitution_threshold", self.restitution_threshold, 0.0)
        _check("solver.max_speed", self.max_speed, 0.0, lo_open=True)
        _check("solver.max_splits_per_step", self.max_splits_per_step, 0, 4096)
        if not isinstance(self.cpu_parallel, (bool, np.bool_)):
            raise ValueError(f"solver.cpu_parallel={self.cpu_parallel!r}: must be true or "
                             "false")
        object.__setattr__(self, "cpu_parallel", bool(self.cpu_parallel))
        if self.scheme == "gauss-seidel" and self.cpu_parallel:
            raise ValueError("solver.scheme='gauss-seidel' with solver.cpu_parallel=true: the "
                             "Gauss-Seidel passes need the one-thread or pipelined CPU path "
                             "(set cpu_parallel = false, or scheme = 'jacobi')")
        if not isinstance(self.cpu_pipeline, (bool, np.bool_)):
            raise ValueError(f"solver.cpu_pipeline={self.cpu_pipeline!r}: must be true or "
                             "false")
        object.__setattr__(self, "cpu_pipeline", bool(self.cpu_pipeline))
        if not isinstance(self.cpu_pipeline_auto, (bool, np.bool_)):
            raise ValueError(f"solver.cpu_pipeline_auto={self.cpu_pipeline_auto!r}: must be "
                             "true or false")
        object.__setattr__(self, "cpu_pipeline_auto", bool(self.cpu_pipeline_auto))
        if not isinstance(self.vertical, (bool, np.bool_)):
            raise ValueError(f"solver.vertical={self.vertical!r}: must be true or false")
        object.__setattr__(self, "vertical", bool(self.vertical))
        _check("solver.breaking_load_time", self.breaking_load_time, 0.0, 10.0, lo_open=True)
        _check("solver.max_tilt_deg", self.max_tilt_deg, 10.0, 89.0)
        if self.arch not in ("cpu", "gpu"):
            raise ValueError(f"solver.arch={self.arch!r}: allowed 'cpu' or 'gpu'")
        if self.scheme == "gauss-seidel" and self.arch == "gpu":
            raise ValueError("solver.scheme='gauss-seidel' with solver.arch='gpu': the "
                             "Gauss-Seidel passes need the one-thread or pipelined CPU path "
                             "(scheme = 'jacobi' runs on the GPU)")
        if self.precision not in ("f64", "f32"):
            raise ValueError(f"solver.precision={self.precision!r}: allowed 'f64' or 'f32'")
        object.__setattr__(self, "iterations", int(self.iterations))
        object.__setattr__(self, "max_contacts_per_floe", int(self.max_contacts_per_floe))
        object.__setattr__(self, "max_pairs_per_floe", int(self.max_pairs_per_floe))
