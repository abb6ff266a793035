"""Frozen, validated parameter dataclasses of the DP control application.

Field names are the TOML keys of the scenario files (mapped 1:1 by the platform). Vectors of
length 3 are per DOF ``[surge, sway, yaw]`` in SI units with yaw entries in rad (rad/s, N m);
only fields with a ``_deg`` suffix are in degrees and they are converted where they are used.

Array fields accept any sequence and are stored as read-only ``float`` numpy arrays (a copy:
the caller's array is never aliased). Invalid values raise ``ValueError`` naming the class,
the field and the allowed range. The dataclasses compare by identity (``eq=False``) because
they hold arrays; use :func:`dataclasses.replace` to derive a modified copy.

Sources: Table 5 (thrusters), Table 6 (gains), eqs. (28)-(29) (M, D) and Sec. 4.2 (sensor
noise, drift ellipse) of Kjerstad & Skjetne.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .frames import DOF

__all__ = [
    "VesselModel",
    "PassiveObserverParams",
    "KalmanObserverParams",
    "ReferenceFilterParams",
    "PIDParams",
    "AllocationParams",
    "ThrusterParams",
    "SensorParams",
    "DriftParams",
    "ObserverCostParams",
]

ArrayLike = Sequence[float] | np.ndarray


def _vector(
    obj: object,
    name: str,
    n: int,
    *,
    lo: float | None = None,
    lo_open: bool = False,
    hi: float | None = None,
) -> np.ndarray:
    """Validate ``obj.name`` as a finite float vector of length ``n`` within bounds.

    Stores a read-only copy back on the (frozen) dataclass and returns it.
    """
    cls = type(obj).__name__
    value = getattr(obj, name)
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{cls}.{name} must be a sequence of {n} numbers, got {value!r}") from exc
    if arr.shape != (n,):
        raise ValueError(f"{cls}.{name} must have length {n}, got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{cls}.{name} must be finite, got {arr.tolist()}")
    if lo is not None:
        bad = arr <= lo if lo_open else arr < lo
        if np.any(bad):
            rng = f"> {lo}" if lo_open else f">= {lo}"
            raise ValueError(f"{cls}.{name} entries must be {rng}, got {arr.tolist()}")
    if hi is not None and np.any(arr > hi):
        raise ValueError(f"{cls}.{name} entries must be <= {hi}, got {arr.tolist()}")
    arr.setflags(write=False)
    object.__setattr__(obj, name, arr)
    return arr


def _scalar(
    obj: object,
    name: str,
    *,
    lo: float | None = None,
    lo_open: bool = False,
    hi: float | None = None,
) -> float:
    cls = type(obj).__name__
    value = getattr(obj, name)
    if isinstance(value, bool):
        raise ValueError(f"{cls}.{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{cls}.{name} must be a number, got {value!r}") from exc
    if not math.isfinite(x):
        raise ValueError(f"{cls}.{name} must be finite, got {x}")
    if lo is not None and (x <= lo if lo_open else x < lo):
        rng = f"> {lo}" if lo_open else f">= {lo}"
        raise ValueError(f"{cls}.{name} must be {rng}, got {x}")
    if hi is not None and x > hi:
        raise ValueError(f"{cls}.{name} must be <= {hi}, got {x}")
    object.__setattr__(obj, name, x)
    return x


def _bool(obj: object, name: str) -> bool:
    value = getattr(obj, name)
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{type(obj).__name__}.{name} must be true or false, got {value!r}")
    object.__setattr__(obj, name, bool(value))
    return bool(value)


def _suite(obj: object) -> int:
    value = obj.suite  # type: ignore[attr-defined]
    if isinstance(value, bool) or value not in (1, 2):
        raise ValueError(
            f"{type(obj).__name__}.suite must be 1 (position and heading) or 2 (plus body "
            f"velocity and yaw rate), got {value!r}"
        )
    object.__setattr__(obj, "suite", int(value))
    return int(value)


@dataclass(frozen=True, eq=False)
class VesselModel:
    """Control plant model matrices of eqs. (18)-(20), (28)-(29).

    Attributes
    ----------
    mass : (3,) array
        Diagonal of the inertia matrix M: kg, kg, kg m^2. Default eq. (28) (rigid body only;
        the paper's ice tank has no added mass).
    damping : (3,) array
        Diagonal of the linear damping matrix D: N s/m, N s/m, N m s/rad. Default eq. (29).
    """

    mass: ArrayLike = (2535.0, 2535.0, 8485.0)
    damping: ArrayLike = (75.0, 100.0, 3205.0)

    def __post_init__(self) -> None:
        _vector(self, "mass", 3, lo=0.0, lo_open=True)
        _vector(self, "damping", 3, lo=0.0)

    @property
    def M(self) -> np.ndarray:
        """Inertia matrix M, (3, 3)."""
        return np.diag(self.mass)

    @property
    def D(self) -> np.ndarray:
        """Damping matrix D, (3, 3)."""
        return np.diag(self.damping)

    @property
    def M_inv_diag(self) -> np.ndarray:
        """Diagonal of M^-1, (3,)."""
        return 1.0 / np.asarray(self.mass)


@dataclass(frozen=True, eq=False)
class PassiveObserverParams:
    """Gains of the passive nonlinear observer, eqs. (22)-(23); defaults Table 6.

    Units follow the "force" reading documented in :class:`dp.observers.PassiveObserver`:
    the nu-row gains (K2, K5) act on ``M nu_hat_dot``.

    Attributes
    ----------
    K1 : (3,) array
        Position/heading injection into ``eta_hat_dot``; 1/s.
    K2 : (3,) array
        Position/heading injection into ``M nu_hat_dot`` (through ``R^T``); N/m, N/m, N m/rad.
    K3 : (3,) array
        Position/heading injection into ``b_hat_dot``; N/(m s), N/(m s), N m/(rad s).
    K4 : (3,) array
        Velocity injection into ``eta_hat_dot`` (through ``R``); dimensionless. Suite 2 only.
    K5 : (3,) array
        Velocity injection into ``M nu_hat_dot``; N s/m, N s/m, N m s/rad. Suite 2 only.
    K6 : (3,) array
        Velocity injection into ``b_hat_dot`` (through ``R``); N/m, N/m, N m/rad. Suite 2 only.
    suite : int
        1: position and heading measured; 2: also body velocity and yaw rate.
    """

    K1: ArrayLike = (4.0, 4.0, 4.0)
    K2: ArrayLike = (1000.0, 1500.0, 5000.0)
    K3: ArrayLike = (30.0, 60.0, 500.0)
    K4: ArrayLike = (1.0, 1.0, 1.0)
    K5: ArrayLike = (1000.0, 1500.0, 5000.0)
    K6: ArrayLike = (400.0, 750.0, 4000.0)
    suite: int = 1

    def __post_init__(self) -> None:
        for name in ("K1", "K2", "K3", "K4", "K5", "K6"):
            _vector(self, name, 3, lo=0.0)
        _suite(self)


@dataclass(frozen=True, eq=False)
class KalmanObserverParams:
    """Tuning of the Kalman-filter observer (:class:`dp.observers.KalmanObserver`).

    All noise entries are standard deviations (square roots of continuous-time white-noise
    spectral densities) along the BODY axes [surge, sway, yaw]; the filter rotates them into
    {n} for the eta and b states. Measurement noise is taken from :class:`SensorParams`.

    Attributes
    ----------
    suite : int
        1: position and heading; 2: plus body velocity and yaw rate.
    process_noise_nu : (3,) array
        Force noise ``w2`` of eq. (20): N/sqrt(Hz), N/sqrt(Hz), N m/sqrt(Hz).
    process_noise_b : (3,) array
        Bias random walk ``w1`` of eq. (19): N/sqrt(s), N/sqrt(s), N m/sqrt(s).
    process_noise_eta : (3,) array
        Small kinematic noise on eq. (18): (m/s)/sqrt(Hz), (m/s)/sqrt(Hz), (rad/s)/sqrt(Hz).
    initial_covariance : (9,) array
        Initial STANDARD DEVIATIONS of [eta, nu, b] (m, m, rad, m/s, m/s, rad/s, N, N, N m);
        the initial covariance is ``diag(initial_covariance**2)``.
    """

    suite: int = 1
    process_noise_nu: ArrayLike = (5.0, 5.0, 20.0)
    process_noise_b: ArrayLike = (2.0, 2.0, 10.0)
    process_noise_eta: ArrayLike = (1e-3, 1e-3, 1e-4)
    initial_covariance: ArrayLike = (0.1, 0.1, 0.02, 0.05, 0.05, 0.01, 50.0, 50.0, 200.0)

    def __post_init__(self) -> None:
        _suite(self)
        _vector(self, "process_noise_nu", 3, lo=0.0)
        _vector(self, "process_noise_b", 3, lo=0.0)
        _vector(self, "process_noise_eta", 3, lo=0.0)
        _vector(self, "initial_covariance", 9, lo=0.0, lo_open=True)


@dataclass(frozen=True, eq=False)
class ReferenceFilterParams:
    """Third-order reference filter for the setpoint (Sec. 3.2.2), per {n} axis x, y, psi.

    Defaults are chosen for the 1:30 model (total thrust 201 N, M = 2535 kg): a step is
    reached at most at 0.1 m/s and 0.02 m/s^2 (about 50 N of feedforward), heading at
    0.05 rad/s (2.9 deg/s) and 0.01 rad/s^2 (85 N m).

    Attributes
    ----------
    natural_frequency : (3,) array
        rad/s, > 0.
    relative_damping : (3,) array
        Dimensionless, > 0.
    max_velocity : (3,) array
        m/s, m/s, rad/s, > 0 (saturation inside the filter).
    max_acceleration : (3,) array
        m/s^2, m/s^2, rad/s^2, > 0 (saturation inside the filter).
    """

    natural_frequency: ArrayLike = (0.2, 0.2, 0.2)
    relative_damping: ArrayLike = (1.0, 1.0, 1.0)
    max_velocity: ArrayLike = (0.1, 0.1, 0.05)
    max_acceleration: ArrayLike = (0.02, 0.02, 0.01)

    def __post_init__(self) -> None:
        _vector(self, "natural_frequency", 3, lo=0.0, lo_open=True)
        _vector(self, "relative_damping", 3, lo=0.0, lo_open=True)
        _vector(self, "max_velocity", 3, lo=0.0, lo_open=True)
        _vector(self, "max_acceleration", 3, lo=0.0, lo_open=True)


@dataclass(frozen=True, eq=False)
class PIDParams:
    """Nonlinear PID with feedforward, eqs. (24)-(26); gains Table 6.

    Attributes
    ----------
    Kp : (3,) array
        N/m, N/m, N m/rad.
    Kd : (3,) array
        N s/m, N s/m, N m s/rad.
    Ki : (3,) array
        N/(m s), N/(m s), N m/(rad s).
    anti_windup : bool
        False (default, as in the paper): plain integrator. True: the integral action
        ``Ki * int(eta_tilde)`` is clamped to ``integral_limit`` and integration is frozen
        while the allocation reports saturation (conditional integration).
    integral_limit : (3,) array
        Bound on the magnitude of the integral action, in FORCE units N, N, N m (used only
        with ``anti_windup``). Default: the 201 N total thrust and 500 N m.
    feedforward : bool
        Include ``tau_FF = M nu_d_dot - tau_wind`` (eq. 25). Default True.
    """

    Kp: ArrayLike = (200.0, 200.0, 400.0)
    Kd: ArrayLike = (1000.0, 1000.0, 3000.0)
    Ki: ArrayLike = (6.0, 6.0, 14.0)
    anti_windup: bool = False
    integral_limit: ArrayLike = (201.0, 201.0, 500.0)
    feedforward: bool = True

    def __post_init__(self) -> None:
        _vector(self, "Kp", 3, lo=0.0)
        _vector(self, "Kd", 3, lo=0.0)
        _vector(self, "Ki", 3, lo=0.0)
        _bool(self, "anti_windup")
        _vector(self, "integral_limit", 3, lo=0.0, lo_open=True)
        _bool(self, "feedforward")


_DOF_NAMES = {"surge": DOF.SURGE, "sway": DOF.SWAY, "yaw": DOF.YAW}


@dataclass(frozen=True, eq=False)
class AllocationParams:
    """Thrust allocation settings (Sec. 3.2.3).

    Attributes
    ----------
    method : str
        ``"nullspace"`` (recursive nullspace allocation with strict priorities, Skjetne and
        Kjerstad 2013) or ``"pseudoinverse"`` (baseline). This is a configuration key only:
        :func:`dp.allocation.make_allocator` picks the class from it.
    priority : tuple of str
        Order of the DOFs, highest priority first; a permutation of "surge", "sway", "yaw".
        Default ("yaw", "surge", "sway").
    weights : (6,) or (12,) array or None
        Positive weights of the quadratic thrust cost ``u^T W u`` (per thruster, or per
        extended force component [fx1, fy1, fx2, ...]). None (default): capacity weighting
        ``1 / max_thrust_i^2``, which loads each thruster in proportion to its rating.
    uniform_scaling : bool
        Saturation rule of the pseudo-inverse baseline: True (default) scales the whole
        solution so the most loaded thruster is at its maximum (keeps the direction of tau);
        False clips each saturated thruster's magnitude on its own.
    """

    method: str = "nullspace"
    priority: tuple[str, ...] = ("yaw", "surge", "sway")
    weights: ArrayLike | None = None
    uniform_scaling: bool = True

    def __post_init__(self) -> None:
        if self.method not in ("nullspace", "pseudoinverse"):
            raise ValueError(
                f"AllocationParams.method must be 'nullspace' or 'pseudoinverse', got "
                f"{self.method!r}"
            )
        prio = tuple(str(p).lower() for p in self.priority)
        if sorted(prio) != sorted(_DOF_NAMES):
            raise ValueError(
                "AllocationParams.priority must be a permutation of ('surge', 'sway', 'yaw'), "
                f"got {self.priority!r}"
            )
        object.__setattr__(self, "priority", prio)
        if self.weights is not None:
            w = np.array(self.weights, dtype=float).reshape(-1)
            if w.shape not in ((6,), (12,)) or not np.all(np.isfinite(w)) or np.any(w <= 0):
                raise ValueError(
                    "AllocationParams.weights must be None or 6 (per thruster) or 12 (per force "
                    f"component) finite numbers > 0, got {self.weights!r}"
                )
            w.setflags(write=False)
            object.__setattr__(self, "weights", w)
        _bool(self, "uniform_scaling")

    @property
    def priority_dofs(self) -> tuple[DOF, ...]:
        """The priority order as :class:`dp.frames.DOF` members."""
        return tuple(_DOF_NAMES[p] for p in self.priority)


@dataclass(frozen=True, eq=False)
class ThrusterParams:
    """Azimuth thruster arrangement (Table 5) and actuator dynamics (eq. 8).

    Positions are in {b} (m) about the vessel's reference point, the centre of gravity
    (see :mod:`dp.frames`: x forward, y to port, z up, as Table 5 labels +y "Port"); Table 5
    is read as given about that point.

    Attributes
    ----------
    x : (6,) array
        m, default Table 5 (mm -> m).
    y : (6,) array
        m, default Table 5.
    max_thrust : (6,) array
        N, > 0; default [22, 22, 22, 45, 45, 45] (total 201 N, Table 4).
    time_constant : (6,) array
        First-order lag time constants of eq. (8), s, > 0. The paper gives none; 0.5 s is
        chosen for the model-scale thrusters (about 2.7 s full scale by Froude scaling),
        much faster than the closed-loop DP dynamics (periods of tens of seconds).
    azimuth_rate_limit_deg : float
        Maximum azimuth turning rate, deg/s (converted to rad/s where used); 0 = no limit
        (the default here: eq. 8 alone; the platform's scenarios set 66 deg/s, see
        data/dypic/assumptions.toml).
    thrust_ramp_time : float
        Time to go from zero to full thrust at the thrust rate limit, s: the magnitude of
        thruster i changes by at most ``max_thrust_i / thrust_ramp_time`` per second; 0 = no
        limit (the default here; the scenarios set 1.8 s).
    """

    x: ArrayLike = (2.272, 2.644, 2.272, -3.102, -2.664, -2.664)
    y: ArrayLike = (0.316, 0.0, -0.316, 0.0, 0.190, -0.190)
    max_thrust: ArrayLike = (22.0, 22.0, 22.0, 45.0, 45.0, 45.0)
    time_constant: ArrayLike = (0.5, 0.5, 0.5, 0.5, 0.5, 0.5)
    azimuth_rate_limit_deg: float = 0.0
    thrust_ramp_time: float = 0.0

    def __post_init__(self) -> None:
        _vector(self, "x", 6)
        _vector(self, "y", 6)
        _vector(self, "max_thrust", 6, lo=0.0, lo_open=True)
        _vector(self, "time_constant", 6, lo=0.0, lo_open=True)
        _scalar(self, "azimuth_rate_limit_deg", lo=0.0)
        _scalar(self, "thrust_ramp_time", lo=0.0)

    @property
    def azimuth_rate_limit(self) -> float:
        """Azimuth rate limit in rad/s (0 = none)."""
        return math.radians(self.azimuth_rate_limit_deg)

    @property
    def thrust_rate_limit(self) -> np.ndarray:
        """Thrust magnitude rate limit per thruster, N/s (inf = none), shape (6,)."""
        f = np.asarray(self.max_thrust, dtype=float)
        if self.thrust_ramp_time <= 0.0:
            return np.full(f.shape, np.inf)
        return f / self.thrust_ramp_time


_DROPOUT_CHANNELS = {
    "all": (0, 1, 2, 3, 4, 5),
    "pose": (0, 1, 2),
    "position": (0, 1),
    "heading": (2,),
    "velocity": (3, 4),
    "yaw_rate": (5,),
    "rates": (3, 4, 5),
}


@dataclass(frozen=True, eq=False)
class SensorParams:
    """Sensor models (Sec. 2.4 and 4.2): white noise, sample-and-hold, dropouts.

    Measurement vector ``y = [x_n, y_n, psi_n, u_b, v_b, r_b]``.

    Attributes
    ----------
    position_std : float
        m, default 0.01.
    velocity_std : float
        m/s, default 0.01.
    heading_std_deg : float
        deg, default 0.1.
    yaw_rate_std_deg : float
        deg/s, default 0.1.
    sample_rate : float
        Hz; 0 (default) samples at every call. Between samples the last value is held.
    dropouts : tuple
        Intervals ``(t_start, t_end)`` in s during which all channels are invalid (NaN), or
        ``(t_start, t_end, group)`` with group one of "all", "pose", "position", "heading",
        "velocity", "yaw_rate", "rates". Intervals are closed at the start, open at the end.
    seed : int
        Seed of the numpy Generator.
    """

    position_std: float = 0.01
    velocity_std: float = 0.01
    heading_std_deg: float = 0.1
    yaw_rate_std_deg: float = 0.1
    sample_rate: float = 0.0
    dropouts: tuple = ()
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("position_std", "velocity_std", "heading_std_deg", "yaw_rate_std_deg"):
            _scalar(self, name, lo=0.0)
        _scalar(self, "sample_rate", lo=0.0)
        parsed = []
        for i, d in enumerate(self.dropouts):
            d = tuple(d)
            if len(d) not in (2, 3):
                raise ValueError(
                    f"SensorParams.dropouts[{i}] must be (t_start, t_end) or (t_start, t_end, "
                    f"group), got {d!r}"
                )
            t0, t1 = float(d[0]), float(d[1])
            if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
                raise ValueError(
                    f"SensorParams.dropouts[{i}] needs finite t_end > t_start, got {d!r}"
                )
            group = d[2] if len(d) == 3 else "all"
            if group not in _DROPOUT_CHANNELS:
                raise ValueError(
                    f"SensorParams.dropouts[{i}] group must be one of "
                    f"{sorted(_DROPOUT_CHANNELS)}, got {group!r}"
                )
            parsed.append((t0, t1, group))
        object.__setattr__(self, "dropouts", tuple(parsed))
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"SensorParams.seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def std(self) -> np.ndarray:
        """Noise standard deviations of the six channels in SI (m, m, rad, m/s, m/s, rad/s)."""
        h = math.radians(self.heading_std_deg)
        r = math.radians(self.yaw_rate_std_deg)
        p, v = self.position_std, self.velocity_std
        return np.array([p, p, h, v, v, r])

    @staticmethod
    def dropout_channels(group: str) -> tuple[int, ...]:
        """Channel indices of a dropout group name."""
        return _DROPOUT_CHANNELS[group]


@dataclass(frozen=True, eq=False)
class DriftParams:
    """Ice drift generator (Sec. 2.4, eqs. 5-7), motion of {n} in {t}.

    Attributes
    ----------
    kind : str
        "elliptic" (half ellipse, eqs. 5-7), "linear" (constant velocity) or "none"
        (``eta_id`` fixed at ``eta0_t``). A configuration key: :func:`dp.drift.make_drift`
        picks the class.
    a : float
        Ellipse semi-axis along x of {t}, m, > 0; default 45.
    b : float
        Ellipse semi-axis along y of {t}, m, >= 0; default 4.5.
    max_speed : float
        v_i, m/s, >= 0 (elliptic: speed at the start and end; linear: the drift speed);
        default 0.2.
    eta0_t : (3,) array
        Initial pose of {n} in {t}, m, m, rad; default [10.5, -4.5, 0].
    direction_deg : float
        Direction of the linear drift in {t}, deg from the x axis (linear only).
    """

    kind: str = "elliptic"
    a: float = 45.0
    b: float = 4.5
    max_speed: float = 0.2
    eta0_t: ArrayLike = (10.5, -4.5, 0.0)
    direction_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("elliptic", "linear", "none"):
            raise ValueError(
                f"DriftParams.kind must be 'elliptic', 'linear' or 'none', got {self.kind!r}"
            )
        _scalar(self, "a", lo=0.0, lo_open=True)
        _scalar(self, "b", lo=0.0)
        _scalar(self, "max_speed", lo=0.0)
        _vector(self, "eta0_t", 3)
        _scalar(self, "direction_deg")


@dataclass(frozen=True, eq=False)
class ObserverCostParams:
    """Normalisation of the observer cost Q(t) of eq. (30): ``W = diag(1 / scale**2)``.

    Each scale is the error regarded as "one unit" of estimation error, so every state
    contributes 1 per second when its error equals its scale.

    Attributes
    ----------
    scale : (9,) array
        [eta: 1 m, 1 m, 1 deg; nu: 0.1 m/s, 0.1 m/s, 1 deg/s; b: 100 N, 100 N, 500 N m]
        in SI (the degree entries are stored in rad). The bias scales are about half the
        thrust capacity in each DOF.
    """

    scale: ArrayLike = (
        1.0,
        1.0,
        math.radians(1.0),
        0.1,
        0.1,
        math.radians(1.0),
        100.0,
        100.0,
        500.0,
    )

    def __post_init__(self) -> None:
        _vector(self, "scale", 9, lo=0.0, lo_open=True)

    @property
    def W_diag(self) -> np.ndarray:
        """Diagonal of W, (9,)."""
        return 1.0 / np.asarray(self.scale) ** 2
