"""Scenario files: TOML, validated on load into typed, frozen configuration objects.

A scenario is one TOML file with the sections below. Every key has a default (the paper's value
where the paper gives one), so a file only has to state what differs; the shipped files under
``data/`` state every value they depend on, with its source.

Errors are collected, not raised one at a time: :func:`load_scenario` raises one
:class:`ScenarioError` whose message lists every problem, each naming the file, the key, the value
and the allowed range (or the nearest valid name for an unknown key).

Units are SI (model scale) unless the key name says otherwise (``_deg``). Per-DOF vectors are
``[surge, sway, yaw]``; their yaw entries are in radians (rad, rad/s, N m), as in Table 6.

Example
-------
>>> sc = load_scenario("data/dypic/exp4100.toml", overrides=["run.speed=0.023"])
>>> sc.ice.concentration
0.817
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "ScenarioError",
    "Scenario",
    "load_scenario",
    "parse_scenario",
    "parse_override",
    "scenario_to_dict",
    "scenario_to_toml",
]


class ScenarioError(ValueError):
    """A scenario file (or an override) is invalid. ``problems`` lists every message."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


# --------------------------------------------------------------------------------------------
# Field specification helpers
# --------------------------------------------------------------------------------------------


def spec(
    default: Any,
    unit: str = "-",
    doc: str = "",
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    choices: tuple | None = None,
    length: int | None = None,
) -> Any:
    """A dataclass field carrying its unit, documentation and allowed range."""
    meta = dict(
        unit=unit, doc=doc, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open, choices=choices,
        length=length,
    )
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for vector defaults")
    return field(default=default, metadata=meta)


def _range_text(m: dict) -> str:
    if m.get("choices"):
        return "one of " + ", ".join(repr(c) for c in m["choices"])
    lo, hi = m.get("lo"), m.get("hi")
    if lo is None and hi is None:
        return "any value"
    left = "(" if m.get("lo_open") else "["
    right = ")" if m.get("hi_open") else "]"
    los = "-inf" if lo is None else f"{lo:g}"
    his = "inf" if hi is None else f"{hi:g}"
    if lo is None:
        left = "("
    if hi is None:
        right = ")"
    return f"{left}{los}, {his}{right}"


def _in_range(x: float, m: dict) -> bool:
    lo, hi = m.get("lo"), m.get("hi")
    if not math.isfinite(x):
        return False
    if lo is not None and (x < lo or (m.get("lo_open") and x == lo)):
        return False
    if hi is not None and (x > hi or (m.get("hi_open") and x == hi)):
        return False
    return True


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Meta:
    """Free-text description of the scenario."""

    name: str = spec("scenario", doc="short name, used for output file names")
    description: str = spec("", doc="what the scenario reproduces")
    source: str = spec("", doc="provenance (paper table, figure)")


@dataclass(frozen=True)
class Tank:
    """The basin. Tank frame {t}: x in [0, length], y in [-width, 0]."""

    length: float = spec(75.0, "m", "basin length", lo=0.0, lo_open=True, hi=1000.0)
    width: float = spec(18.0, "m", "basin width", lo=0.0, lo_open=True, hi=1000.0)
    depth: float = spec(2.5, "m", "water depth", lo=0.0, lo_open=True, hi=100.0)


@dataclass(frozen=True)
class FloeSize:
    """Floe size distribution of the equivalent-circle diameter d = sqrt(4 A / pi)."""

    distribution: str = spec(
        "lognormal", doc="size distribution", choices=("constant", "uniform", "lognormal")
    )
    mean: float = spec(0.6, "m", "mean equivalent diameter", lo=0.0, lo_open=True, hi=100.0)
    std: float = spec(0.25, "m", "standard deviation (lognormal)", lo=0.0, hi=100.0)
    min: float = spec(0.25, "m", "smallest floe", lo=0.0, lo_open=True, hi=100.0)
    max: float = spec(1.5, "m", "largest floe", lo=0.0, lo_open=True, hi=100.0)


@dataclass(frozen=True)
class Ice:
    """The managed ice cover and its material (Tables 2-3)."""

    concentration: float = spec(0.817, "-", "area fraction covered by ice", lo=0.0, hi=0.95)
    thickness: float = spec(0.0287, "m", "ice thickness h", lo=0.0, lo_open=True, hi=10.0)
    density: float = spec(900.0, "kg/m^3", "ice density", lo=0.0, lo_open=True, hi=2000.0)
    flexural_strength: float = spec(
        60.8e3, "Pa", "flexural strength sigma_f (1e12 switches breaking off)", lo=0.0,
        lo_open=True,
    )
    compressive_strength: float = spec(
        92e3, "Pa", "compressive strength sigma_c (crushing cap)", lo=0.0, lo_open=True
    )
    elastic_modulus: float = spec(10e6, "Pa", "elastic modulus E", lo=0.0, lo_open=True)
    poisson_ratio: float = spec(0.3, "-", "Poisson's ratio", lo=0.0, hi=0.5, hi_open=True)
    restitution: float = spec(0.1, "-", "coefficient of restitution", lo=0.0, hi=1.0)
    seed: int = spec(1, "-", "seed of the ice-field generator", lo=0, hi=2**63 - 1)
    clear_zone: float = spec(
        0.5, "m", "margin around the vessel's waterline kept free of ice at start", lo=0.0,
        hi=100.0,
    )
    max_vertices: int = spec(8, "-", "most vertices per floe polygon", lo=3, hi=16)
    min_floe_area: float = spec(
        0.01, "m^2", "breaking never makes a piece smaller than this", lo=0.0, lo_open=True
    )
    max_aspect_ratio: float = spec(
        5.0, "-", "breaking never makes a piece more elongated than this", lo=1.0
    )
    floe_size: FloeSize = field(default_factory=FloeSize)


@dataclass(frozen=True)
class Friction:
    """Coulomb friction of one pair type: static (sticking) and dynamic (sliding)."""

    static: float = spec(0.2, "-", "static friction coefficient", lo=0.0, hi=10.0)
    dynamic: float = spec(0.2, "-", "dynamic friction coefficient", lo=0.0, hi=10.0)


@dataclass(frozen=True)
class FrictionSection:
    """Friction per pair type (Table 1). Each key is a number or {static, dynamic}."""

    ice_ice: Friction = field(default_factory=lambda: Friction(0.2, 0.2))
    ice_wall: Friction = field(default_factory=lambda: Friction(0.2, 0.2))
    ice_vessel: Friction = field(default_factory=lambda: Friction(0.0976, 0.0976))


@dataclass(frozen=True)
class Water:
    """Water density, drag on the floes (Table 1) and a uniform current."""

    density: float = spec(1000.0, "kg/m^3", "water density", lo=0.0, lo_open=True, hi=2000.0)
    linear_form_drag: float = spec(0.4, "-", "linear form drag coefficient", lo=0.0, hi=100.0)
    angular_form_drag: float = spec(0.6, "-", "angular form drag coefficient", lo=0.0, hi=100.0)
    skin_friction: float = spec(0.01, "-", "skin friction coefficient", lo=0.0, hi=10.0)
    current: tuple[float, float] = spec(
        (0.0, 0.0), "m/s", "uniform current in {t}", lo=-10.0, hi=10.0, length=2
    )
    gravity: float = spec(9.81, "m/s^2", "acceleration of gravity", lo=0.0, lo_open=True,
                          hi=100.0)
    vertical_drag: float = spec(
        1.17, "-", "quadratic drag coefficient of a floe moving vertically (disk normal to the "
        "flow, Hoerner 1965)", lo=0.0, hi=100.0)
    heave_damping_ratio: float = spec(
        0.2, "-", "linear heave damping of a floe, fraction of critical (assumed; stands in for "
        "wave radiation)", lo=0.0, hi=2.0)
    tilt_damping_ratio: float = spec(
        0.2, "-", "linear roll/pitch damping of a floe, fraction of critical (assumed)", lo=0.0,
        hi=2.0)


@dataclass(frozen=True)
class Vessel:
    """The vessel: hull (parametric Arctic drillship, Table 4, or a hull file) and M, D."""

    hull: str = spec("ads", doc="'ads' (parametric drillship) or a hull file path")
    length: float = spec(6.67, "m", "waterline length", lo=0.0, lo_open=True, hi=500.0)
    beam: float = spec(1.37, "m", "beam", lo=0.0, lo_open=True, hi=100.0)
    draught: float = spec(0.4, "m", "draught", lo=0.0, lo_open=True, hi=50.0)
    stem_angle_deg: float = spec(45.0, "deg", "stem angle at the waterline", lo=5.0, hi=90.0)
    frame_angle_deg: float = spec(
        45.0, "deg", "frame angle at midship (from vertical)", lo=0.0, hi=85.0
    )
    block_coefficient: float = spec(0.75, "-", "block coefficient", lo=0.3, hi=1.0)
    mass: tuple[float, float, float] = spec(
        (2535.0, 2535.0, 8485.0), "kg, kg, kg m^2", "diagonal of M (eq. 28)", lo=0.0,
        lo_open=True, length=3,
    )
    damping: tuple[float, float, float] = spec(
        (75.0, 100.0, 3205.0), "N s/m, N s/m, N m s", "diagonal of D (eq. 29)", lo=0.0, length=3
    )


@dataclass(frozen=True)
class Solver:
    """Time step and solver settings of the ice tank."""

    dt: float = spec(0.01, "s", "time step", lo=0.0, lo_open=True, hi=0.1)
    iterations: int = spec(10, "-", "contact solver iterations per step", lo=1, hi=200)
    tolerance: float = spec(
        0.0, "m/s", "contact solver velocity tolerance: a floe-floe or floe-wall contact whose "
        "velocity error is below it keeps its impulses for the pass (0: exact; the vessel's "
        "contacts are always exact)", lo=0.0, hi=0.01)
    scheme: str = spec(
        "jacobi", doc="the contact solve's passes: 'jacobi' (mass splitting; every path, GPU "
        "included) or 'gauss-seidel' (projected Gauss-Seidel: fewer passes for the same "
        "accuracy; the one-thread and pipelined CPU paths only)",
        choices=("jacobi", "gauss-seidel"))
    arch: str = spec("cpu", doc="Taichi backend", choices=("cpu", "gpu"))
    precision: str = spec("f64", doc="floating-point precision", choices=("f32", "f64"))
    capacity_factor: float = spec(
        2.0, "-", "floe capacity / initial floes (room for breaking)", lo=1.0, hi=100.0
    )
    cpu_parallel: bool = spec(
        False, doc="CPU only: one parallel loop per solver phase on all cores instead of whole "
        "control periods on one thread (slower on the 2-core reference machine except for very "
        "large fields where every floe moves; the results are bit-identical)")
    cpu_pipeline: bool = spec(
        False, doc="CPU only: the one-thread step split between two threads as a pipeline "
        "(one walks the grid, the other integrates, both solve the contact passes); "
        "bit-identical results, about 1.3-1.5 times faster on the 2-core reference machine; "
        "needs two free cores (ICETANK_CPU_THREADS or taichi_ice.init's cpu_threads >= 2), "
        "else the one-thread step runs")
    cpu_pipeline_auto: bool = spec(
        False, doc="with cpu_pipeline: time the pipelined and the one-thread step now and then "
        "during the run and use the faster (same results bit for bit; compiles both kernels); "
        "for machines whose second core may be busy")
    vertical: bool = spec(
        True, doc="floes move in heave, roll and pitch with hydrostatics (false: locked to the "
        "plane, the planar solver, for comparisons)")
    contact_margin: float = spec(
        0.002, "m", "speculative contact distance: bodies closer than this get a contact that "
        "lets them close the gap within the step and no further; it should cover the closing "
        "distance of one step (the default is 0.2 m/s, the case studies' largest ice drift, "
        "times the default 0.01 s); keep it at 2 mm or more with a finer step (1 mm at 0.005 s "
        "gave outlying late loads in Case 2, docs/performance-log.md, 'A twenty-seventh "
        "round'). Until the twenty-fourth round every gap inside it counted as touching and "
        "the ice loads moved "
        "with it (docs/performance-log.md, 'A twenty-fourth round')",
        lo=0.0, hi=0.05)
    breaking_load_time: float = spec(
        0.05, "s", "averaging time of the bending load that breaks a floe", lo=0.0,
        lo_open=True, hi=10.0)
    max_tilt_deg: float = spec(80.0, "deg", "largest tilt of a floe (floes do not turn over)",
                               lo=10.0, hi=89.0)


@dataclass(frozen=True)
class Run:
    """What to run: mode, duration and the mode's inputs."""

    mode: str = spec("towing", doc="simulation mode", choices=("towing", "free_running", "dp"))
    duration: float = spec(60.0, "s", "simulated duration", lo=0.0, lo_open=True, hi=1e6)
    speed: float = spec(0.047, "m/s", "towing speed v_r in {t}", lo=0.0, hi=10.0)
    heading_deg: float = spec(
        180.0, "deg", "oblique angle psi_r (180: the ice meets the bow straight on)",
        lo=-360.0, hi=360.0,
    )
    start_x: float = spec(8.0, "m", "towing start: vessel x in {t}", lo=0.0, hi=1000.0)
    force: tuple[float, float, float] = spec(
        (0.0, 0.0, 0.0), "N, N, N m", "free running body force and moment", lo=-1e7, hi=1e7,
        length=3,
    )
    snapshot_interval: float = spec(
        5.0, "s", "ice-field snapshots every this many seconds (0: none)", lo=0.0, hi=1e6
    )
    output_interval: float = spec(
        0.0, "s", "time-series sample interval (0: every control period / 0.1 s)", lo=0.0,
        hi=1e3,
    )
    checkpoint_interval: float = spec(
        10.0, "s", "rewrite the results file every this many simulated seconds while running "
        "(a killed run loses at most this much, see checkpoint_wall_share; 0: only at the "
        "end)", lo=0.0, hi=1e6,
    )
    checkpoint_wall_share: float = spec(
        0.01, "-", "the most of the wall time checkpoints may take: a due checkpoint waits "
        "until the wall time since the last one is that one's cost divided by this (a killed "
        "run then loses at most that many wall seconds; 1: every checkpoint_interval)",
        lo=0.0, lo_open=True, hi=1.0,
    )


@dataclass(frozen=True)
class ExtraObserver:
    """An observer that runs beside the controlling one without acting on the vessel."""

    suite: int = spec(2, "-", "sensor suite", choices=(1, 2))
    observer: str = spec("passive", doc="observer kind", choices=("passive", "kalman"))


@dataclass(frozen=True)
class Control:
    """The control application: period, sensor suite and observer, setpoint in {n}."""

    period: float = spec(0.05, "s", "control period (a multiple of solver.dt)", lo=0.0,
                         lo_open=True, hi=10.0)
    suite: int = spec(1, "-", "sensor suite of the controlling observer", choices=(1, 2))
    observer: str = spec(
        "passive", doc="controlling observer", choices=("passive", "kalman")
    )
    extra_observers: tuple[ExtraObserver, ...] = field(default_factory=tuple)
    setpoint: tuple[float, float] = spec(
        (0.0, 0.0), "m", "position setpoint in {n}", lo=-1e4, hi=1e4, length=2
    )
    heading_setpoint_deg: float = spec(0.0, "deg", "heading setpoint", lo=-360.0, hi=360.0)


_GAIN = dict(lo=0.0, hi=1e7, length=3)


@dataclass(frozen=True)
class Observer:
    """Passive nonlinear observer gains (Table 6), diagonal, [surge, sway, yaw]."""

    K1: tuple[float, float, float] = spec((4.0, 4.0, 4.0), "1/s", "eta injection", **_GAIN)
    K2: tuple[float, float, float] = spec(
        (1000.0, 1500.0, 5000.0), "N/m", "nu injection (force units)", **_GAIN
    )
    K3: tuple[float, float, float] = spec((30.0, 60.0, 500.0), "N/(m s)", "bias injection",
                                          **_GAIN)
    K4: tuple[float, float, float] = spec((1.0, 1.0, 1.0), "-", "eta injection of nu error",
                                          **_GAIN)
    K5: tuple[float, float, float] = spec(
        (1000.0, 1500.0, 5000.0), "N s/m", "nu injection of nu error", **_GAIN
    )
    K6: tuple[float, float, float] = spec(
        (400.0, 750.0, 4000.0), "N/m", "bias injection of nu error", **_GAIN
    )


@dataclass(frozen=True)
class Kalman:
    """Kalman-filter alternative: process noise std devs and initial covariance."""

    process_noise_eta: tuple[float, float, float] = spec(
        (1e-3, 1e-3, 1e-4), "m/sqrt(s), rad/sqrt(s)", "eta process noise std", **_GAIN
    )
    process_noise_nu: tuple[float, float, float] = spec(
        (5.0, 5.0, 20.0), "N/sqrt(s)", "nu process noise std (force)", **_GAIN
    )
    process_noise_b: tuple[float, float, float] = spec(
        (5.0, 5.0, 20.0), "N/sqrt(s)", "bias process noise std", **_GAIN
    )
    initial_covariance: tuple[float, ...] = spec(
        (1.0, 1.0, 0.1, 0.1, 0.1, 0.01, 100.0, 100.0, 1000.0), "SI^2",
        "initial covariance diagonal", lo=0.0, hi=1e12, length=9,
    )


@dataclass(frozen=True)
class ReferenceFilter:
    """Third-order reference filter for the setpoint."""

    natural_frequency: tuple[float, float, float] = spec(
        (0.2, 0.2, 0.2), "rad/s", "natural frequency", lo=0.0, lo_open=True, hi=100.0, length=3
    )
    relative_damping: tuple[float, float, float] = spec(
        (1.0, 1.0, 1.0), "-", "relative damping", lo=0.0, lo_open=True, hi=100.0, length=3
    )
    max_velocity: tuple[float, float, float] = spec(
        (0.2, 0.2, 0.05), "m/s, m/s, rad/s", "velocity limit", lo=0.0, lo_open=True, length=3
    )
    max_acceleration: tuple[float, float, float] = spec(
        (0.05, 0.05, 0.02), "m/s^2, m/s^2, rad/s^2", "acceleration limit", lo=0.0,
        lo_open=True, length=3,
    )


@dataclass(frozen=True)
class PID:
    """Nonlinear PID with feedforward (eqs. 24-26), gains of Table 6."""

    Kp: tuple[float, float, float] = spec((200.0, 200.0, 400.0), "N/m, N/m, N m/rad", "P",
                                          **_GAIN)
    Kd: tuple[float, float, float] = spec((1000.0, 1000.0, 3000.0), "N s/m", "D", **_GAIN)
    Ki: tuple[float, float, float] = spec((6.0, 6.0, 14.0), "N/(m s)", "I", **_GAIN)
    anti_windup: bool = spec(False, doc="clamp the integral (off in the paper)")
    integral_limit: tuple[float, float, float] = spec(
        (100.0, 100.0, 50.0), "N, N, N m", "integral action limit with anti-windup", **_GAIN
    )
    feedforward: bool = spec(True, doc="desired-motion feedforward M nu_d_dot")


@dataclass(frozen=True)
class Allocation:
    """Thrust allocation."""

    method: str = spec(
        "nullspace", doc="recursive nullspace (Skjetne and Kjerstad 2013) or pseudo-inverse",
        choices=("nullspace", "pseudoinverse"),
    )
    priority: tuple[str, str, str] = spec(
        ("yaw", "surge", "sway"), doc="priority order, highest first",
        choices=("surge", "sway", "yaw"), length=3,
    )


@dataclass(frozen=True)
class FailureGroup:
    """A named set of thrusters that fail together (one switchboard, one engine room)."""

    name: str = spec("", doc="group name, e.g. 'bus_a'")
    thrusters: tuple[int, ...] = spec((), "-", "thruster indices (0-based: 0 is T1)", lo=0,
                                      hi=63)
    description: str = spec("", doc="what fails (free text)")


@dataclass(frozen=True)
class Thrusters:
    """The six azimuth thrusters of Table 5 (positions in {b}, m) and their failures."""

    x: tuple[float, ...] = spec(
        (2.272, 2.644, 2.272, -3.102, -2.664, -2.664), "m", "x in {b}", lo=-500.0, hi=500.0
    )
    y: tuple[float, ...] = spec(
        (0.316, 0.0, -0.316, 0.0, 0.190, -0.190), "m", "y in {b}", lo=-500.0, hi=500.0
    )
    max_thrust: tuple[float, ...] = spec(
        (22.0, 22.0, 22.0, 45.0, 45.0, 45.0), "N", "maximum thrust", lo=0.0, lo_open=True,
        hi=1e7,
    )
    time_constant: tuple[float, ...] = spec(
        (0.5, 0.5, 0.5, 0.5, 0.5, 0.5), "s", "first-order lag (eq. 8)", lo=0.0, hi=100.0
    )
    azimuth_rate_limit_deg: float = spec(
        66.0, "deg/s", "azimuth turning rate limit (0: none; data/dypic/assumptions.toml)",
        lo=0.0, hi=1e4
    )
    thrust_ramp_time: float = spec(
        1.8, "s", "zero to full thrust at the thrust rate limit (0: none; assumptions.toml)",
        lo=0.0, hi=1e3
    )
    failed: tuple[int, ...] = spec(
        (), "-", "indices of thrusters that fail at fail_at (0-based: 0 is T1)", lo=0, hi=63
    )
    fail_at: float = spec(0.0, "s", "time of the thruster failure", lo=0.0, hi=1e6)
    failed_group: str = spec("", doc="a failure group (by name) that fails at fail_at too")
    failure_groups: tuple[FailureGroup, ...] = field(default_factory=tuple, metadata=dict(
        unit="-", doc="named thruster groups that fail together: [{ name = \"bus_a\", "
        "thrusters = [0, 4], description = \"...\" }, ...]"))
    worst_case_failure: str = spec(
        "", doc="the failure group `icetank capability` uses for its failed curve")


@dataclass(frozen=True)
class Sensors:
    """Sensor noise (Section 4.2), sampling and dropouts."""

    position_std: float = spec(0.01, "m", "position noise std", lo=0.0, hi=100.0)
    velocity_std: float = spec(0.01, "m/s", "velocity noise std", lo=0.0, hi=100.0)
    heading_std_deg: float = spec(0.1, "deg", "heading noise std", lo=0.0, hi=180.0)
    yaw_rate_std_deg: float = spec(0.1, "deg/s", "yaw rate noise std", lo=0.0, hi=180.0)
    sample_rate: float = spec(0.0, "Hz", "sample rate (0: every control period)", lo=0.0,
                              hi=1e4)
    dropouts: tuple[tuple[float, float], ...] = spec(
        (), "s", "intervals [t_start, t_end] without measurements", lo=0.0, hi=1e7
    )
    seed: int = spec(7, "-", "noise seed", lo=0, hi=2**63 - 1)


@dataclass(frozen=True)
class Drift:
    """Ice drift generator (eqs. 5-7): motion of {n} in {t}."""

    kind: str = spec("elliptic", doc="drift trajectory", choices=("elliptic", "linear", "none"))
    a: float = spec(45.0, "m", "ellipse semi-axis along x", lo=0.0, lo_open=True, hi=1e5)
    b: float = spec(4.5, "m", "ellipse semi-axis along y", lo=0.0, hi=1e5)
    max_speed: float = spec(0.2, "m/s", "maximum drift speed v_i", lo=0.0, hi=10.0)
    eta0_t: tuple[float, float, float] = spec(
        (10.5, -4.5, 0.0), "m, m, rad", "initial pose of {n} in {t}", lo=-1e5, hi=1e5, length=3
    )
    direction_deg: float = spec(0.0, "deg", "linear drift direction in {t}", lo=-360.0,
                                hi=360.0)


@dataclass(frozen=True)
class Disturbance:
    """Additional physics: a constant bias in {n} (open water) and a wind load in {b}."""

    bias_n: tuple[float, float, float] = spec(
        (0.0, 0.0, 0.0), "N, N, N m", "constant bias b in {n} (eq. 20)", lo=-1e7, hi=1e7,
        length=3,
    )
    wind_b: tuple[float, float, float] = spec(
        (0.0, 0.0, 0.0), "N, N, N m", "constant wind load in {b}", lo=-1e7, hi=1e7, length=3
    )


@dataclass(frozen=True)
class Scenario:
    """A whole scenario. ``path`` and ``text`` record where it came from."""

    meta: Meta = field(default_factory=Meta)
    tank: Tank = field(default_factory=Tank)
    ice: Ice = field(default_factory=Ice)
    friction: FrictionSection = field(default_factory=FrictionSection)
    water: Water = field(default_factory=Water)
    vessel: Vessel = field(default_factory=Vessel)
    solver: Solver = field(default_factory=Solver)
    run: Run = field(default_factory=Run)
    control: Control = field(default_factory=Control)
    observer: Observer = field(default_factory=Observer)
    kalman: Kalman = field(default_factory=Kalman)
    reference_filter: ReferenceFilter = field(default_factory=ReferenceFilter)
    pid: PID = field(default_factory=PID)
    allocation: Allocation = field(default_factory=Allocation)
    thrusters: Thrusters = field(default_factory=Thrusters)
    sensors: Sensors = field(default_factory=Sensors)
    drift: Drift = field(default_factory=Drift)
    disturbance: Disturbance = field(default_factory=Disturbance)
    path: str = field(default="", metadata=dict(internal=True))
    overrides: tuple[str, ...] = field(default=(), metadata=dict(internal=True))

    def replace(self, **sections: Any) -> Scenario:
        """A copy with whole sections replaced (``sc.replace(run=dataclasses.replace(...))``)."""
        return dataclasses.replace(self, **sections)

    def to_toml(self) -> str:
        """The resolved scenario as TOML text (every key, defaults included)."""
        return scenario_to_toml(self)


# --------------------------------------------------------------------------------------------
# Parsing and validation
# --------------------------------------------------------------------------------------------


class _Problems:
    def __init__(self, source: str):
        self.source = source
        self.items: list[str] = []

    def add(self, key: str, msg: str) -> None:
        self.items.append(f"{self.source}: {key}: {msg}")


def _fields(cls) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if not f.metadata.get("internal")]


def _type_of(cls, f: dataclasses.Field):
    hints = typing.get_type_hints(cls)
    return hints[f.name]


def _is_dataclass_type(t) -> bool:
    return isinstance(t, type) and dataclasses.is_dataclass(t)


def _check_unknown(keys, cls, where: str, probs: _Problems) -> list[str]:
    valid = [f.name for f in _fields(cls)]
    bad = []
    for k in keys:
        if k not in valid:
            near = difflib.get_close_matches(k, valid, n=1, cutoff=0.5)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            what = "section" if not where else "key"
            inside = f"keys of [{where.rstrip('.')}]" if where else "sections"
            probs.add(f"{where}{k}", f"unknown {what}{hint} (valid {inside}: {', '.join(valid)})")
            bad.append(k)
    return bad


def _fmt(v: Any) -> str:
    return repr(v)


def _scalar(value: Any, typ, m: dict, key: str, probs: _Problems):
    """Coerce and check one scalar. Returns the value or None on error."""
    if typ is bool:
        if not isinstance(value, bool):
            probs.add(key, f"value {_fmt(value)} has the wrong type: expected true or false")
            return None
        return value
    if typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            probs.add(key, f"value {_fmt(value)} has the wrong type: expected an integer")
            return None
    elif typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            probs.add(key, f"value {_fmt(value)} has the wrong type: expected a number")
            return None
        value = float(value)
    elif typ is str:
        if not isinstance(value, str):
            probs.add(key, f"value {_fmt(value)} has the wrong type: expected a string")
            return None
    choices = m.get("choices")
    if choices is not None:
        if value not in choices:
            probs.add(key, f"value {_fmt(value)} is not allowed: {_range_text(m)}")
            return None
        return value
    if typ in (int, float) and not _in_range(float(value), m):
        unit = m.get("unit", "-")
        u = "" if unit in ("-", "") else f" {unit}"
        probs.add(key, f"value {_fmt(value)} is out of range: allowed {_range_text(m)}{u}")
        return None
    return value


def _convert(value: Any, typ, m: dict, key: str, probs: _Problems, source_dir: Path | None):
    origin = typing.get_origin(typ)
    if _is_dataclass_type(typ):
        if typ is Friction and isinstance(value, (int, float)) and not isinstance(value, bool):
            value = {"static": value, "dynamic": value}
        if not isinstance(value, dict):
            probs.add(key, f"value {_fmt(value)} has the wrong type: expected a table")
            return None
        return _build(typ, value, key + ".", probs, source_dir)
    if origin is tuple:
        args = typing.get_args(typ)
        if not isinstance(value, (list, tuple)):
            probs.add(key, f"value {_fmt(value)} has the wrong type: expected an array")
            return None
        variadic = len(args) == 2 and args[1] is Ellipsis
        elem_types = [args[0]] * len(value) if variadic else list(args)
        n = m.get("length")
        if n is None and not variadic:
            n = len(args)
        if n is not None and len(value) != n:
            probs.add(key, f"value {_fmt(value)} must have {n} elements, not {len(value)}")
            return None
        out = []
        ok = True
        for i, (v, t) in enumerate(zip(value, elem_types, strict=False)):
            r = _convert(v, t, m, f"{key}[{i}]", probs, source_dir)
            ok &= r is not None
            out.append(r)
        return tuple(out) if ok else None
    if isinstance(typ, types.UnionType):
        raise TypeError("unions are not used in the schema")
    return _scalar(value, typ, m, key, probs)


def _build(cls, table: dict, where: str, probs: _Problems, source_dir: Path | None):
    bad = _check_unknown(table.keys(), cls, where, probs)
    kwargs = {}
    ok = True
    for f in _fields(cls):
        if f.name not in table or f.name in bad:
            continue
        typ = _type_of(cls, f)
        r = _convert(table[f.name], typ, f.metadata, f"{where}{f.name}", probs, source_dir)
        if r is None:
            ok = False
        else:
            kwargs[f.name] = r
    if not ok:
        return None
    return cls(**kwargs)


def _cross_checks(sc: Scenario, probs: _Problems) -> None:
    """Checks that involve several keys."""
    fs = sc.ice.floe_size
    if not (fs.min <= fs.mean <= fs.max):
        probs.add(
            "ice.floe_size",
            f"min <= mean <= max must hold; got min={fs.min}, mean={fs.mean}, max={fs.max}",
        )
    if sc.ice.density >= sc.water.density:
        probs.add(
            "ice.density",
            f"value {sc.ice.density} must be below water.density = {sc.water.density} "
            "(the ice must float)",
        )
    for name in ("ice_ice", "ice_wall", "ice_vessel"):
        fr = getattr(sc.friction, name)
        if fr.dynamic > fr.static:
            probs.add(
                f"friction.{name}",
                f"dynamic coefficient {fr.dynamic} exceeds static {fr.static}: allowed "
                "0 <= dynamic <= static",
            )
    if sc.solver.scheme == "gauss-seidel":
        for key, bad, shown in (("solver.cpu_parallel", sc.solver.cpu_parallel, "true"),
                                ("solver.arch", sc.solver.arch == "gpu", "'gpu'")):
            if bad:
                probs.add(key, f"value {shown} does not go "
                          "with solver.scheme = 'gauss-seidel', which needs the one-thread or "
                          "pipelined CPU path (allowed: cpu_parallel = false and arch = "
                          "'cpu', or scheme = 'jacobi')")
    n_steps = sc.control.period / sc.solver.dt
    if abs(n_steps - round(n_steps)) > 1e-6 or round(n_steps) < 1:
        probs.add(
            "control.period",
            f"value {sc.control.period} must be a positive whole multiple of solver.dt = "
            f"{sc.solver.dt}",
        )
    th = sc.thrusters
    lens = {k: len(getattr(th, k)) for k in ("x", "y", "max_thrust", "time_constant")}
    if len(set(lens.values())) != 1:
        probs.add(
            "thrusters",
            "x, y, max_thrust and time_constant must have the same length; got "
            + ", ".join(f"{k}={v}" for k, v in lens.items()),
        )
    _check_failures(sc, probs)
    if len(set(sc.allocation.priority)) != 3:
        probs.add(
            "allocation.priority",
            f"value {list(sc.allocation.priority)} must name surge, sway and yaw once each",
        )
    for i, iv in enumerate(sc.sensors.dropouts):
        if iv[1] < iv[0]:
            probs.add(f"sensors.dropouts[{i}]", f"interval {list(iv)} must have start <= end")
    if sc.vessel.hull != "ads" and sc.path:
        hp = resolve_path(sc.vessel.hull, sc.path)
        if not hp.exists():
            probs.add("vessel.hull", f"hull file {str(hp)!r} does not exist (or use 'ads')")


def _check_failures(sc: Scenario, probs: _Problems) -> None:
    """Thruster indices within the arrangement; group names unique and known."""
    th = sc.thrusters
    n = len(th.x)
    for key, idx in [("thrusters.failed", th.failed)] + [
            (f"thrusters.failure_groups[{i}].thrusters", g.thrusters)
            for i, g in enumerate(th.failure_groups)]:
        bad = [i for i in idx if i >= n]
        if bad or len(set(idx)) != len(idx):
            probs.add(key, f"value {list(idx)} must list distinct thruster indices in "
                           f"[0, {n - 1}] (0 is T1; {n} thrusters)")
    names = [g.name for g in th.failure_groups]
    for i, g in enumerate(th.failure_groups):
        if not g.name or names.count(g.name) > 1:
            probs.add(f"thrusters.failure_groups[{i}].name",
                      f"value {g.name!r}: each group needs a unique, non-empty name")
        if not g.thrusters:
            probs.add(f"thrusters.failure_groups[{i}].thrusters", "lists no thruster")
    for key in ("failed_group", "worst_case_failure"):
        v = getattr(th, key)
        if v and v not in names:
            probs.add(f"thrusters.{key}", f"value {v!r} is not a failure group: one of "
                      + (", ".join(repr(x) for x in names) or "(none defined in "
                         "thrusters.failure_groups)"))


def failed_thrusters(sc: Scenario) -> tuple[int, ...]:
    """The thrusters that fail at ``thrusters.fail_at``: ``failed`` and ``failed_group``'s."""
    th = sc.thrusters
    idx = set(th.failed)
    for g in th.failure_groups:
        if g.name == th.failed_group:
            idx |= set(g.thrusters)
    return tuple(sorted(idx))


def resolve_path(p: str, scenario_path: str | Path) -> Path:
    """Resolve a path given in a scenario relative to the scenario file's folder."""
    q = Path(p)
    if q.is_absolute() or not scenario_path:
        return q
    cand = Path(scenario_path).parent / q
    return cand if cand.exists() or not q.exists() else q


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse ``section.key=value`` (value in TOML syntax, bare words taken as strings)."""
    if "=" not in text:
        raise ScenarioError([f"--set {text!r}: expected section.key=value"])
    key, raw = text.split("=", 1)
    key = key.strip()
    parts = [p for p in key.split(".") if p]
    if len(parts) < 2:
        raise ScenarioError([f"--set {text!r}: the key must be section.key, e.g. run.duration"])
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return parts, value


def _apply_overrides(data: dict, overrides: list[str]) -> None:
    for ov in overrides:
        parts, value = parse_override(ov)
        d = data
        for p in parts[:-1]:
            nxt = d.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ScenarioError([f"--set {ov!r}: {p} is not a table"])
            d = nxt
        d[parts[-1]] = value


def parse_scenario(
    text: str, source: str = "<string>", overrides: list[str] | tuple[str, ...] = ()
) -> Scenario:
    """Parse and validate scenario TOML text. Raises :class:`ScenarioError`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([f"{source}: TOML syntax error: {e}"]) from None
    _apply_overrides(data, list(overrides))
    probs = _Problems(source)
    sc = _build(Scenario, data, "", probs, None)
    if sc is not None:
        sc = dataclasses.replace(sc, path=source if source != "<string>" else "",
                                 overrides=tuple(overrides))
        _cross_checks(sc, probs)
    if probs.items:
        raise ScenarioError(probs.items)
    return sc


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load and validate a scenario file. Raises :class:`ScenarioError` naming file and key."""
    p = Path(path)
    if not p.exists():
        raise ScenarioError([f"{p}: no such scenario file"])
    if p.is_dir():
        raise ScenarioError([f"{p}: is a folder, not a scenario file"])
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError([f"{p}: cannot read the file: {e}"]) from None
    return parse_scenario(text, str(p), overrides)


# --------------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------------


def _plain(v: Any) -> Any:
    if dataclasses.is_dataclass(v):
        return {f.name: _plain(getattr(v, f.name)) for f in _fields(type(v))}
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


def scenario_to_dict(sc: Scenario) -> dict:
    """The resolved scenario as nested plain dicts and lists."""
    return _plain(sc)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        if v and isinstance(v[0], dict):
            return "[" + ", ".join(
                "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in d.items()) + " }"
                for d in v
            ) + "]"
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def scenario_to_toml(sc: Scenario) -> str:
    """Serialise a scenario to TOML that :func:`parse_scenario` reads back to an equal object."""
    d = scenario_to_dict(sc)
    lines: list[str] = []

    def emit(table: dict, name: str) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in table.items() if isinstance(v, dict)}
        lines.append(f"[{name}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        lines.append("")
        for k, v in subs.items():
            emit(v, f"{name}.{k}")

    for sec, table in d.items():
        emit(table, sec)
    return "\n".join(lines)


def describe_keys() -> str:
    """A reference of every section and key with unit, default and allowed range."""
    out = []

    def walk(cls, prefix):
        for f in _fields(cls):
            t = _type_of(cls, f)
            if _is_dataclass_type(t):
                walk(t, f"{prefix}{f.name}.")
                continue
            m = f.metadata
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            out.append(
                f"{prefix}{f.name} = {_plain(default)!r}  [{m.get('unit', '-')}] "
                f"{m.get('doc', '')} (allowed: {_range_text(m)})"
            )

    walk(Scenario, "")
    return "\n".join(out)
