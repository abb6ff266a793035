"""Open-water simulation of the whole control stack on the control plant model.

:func:`simulate_openwater` closes the loop of a :class:`ControlApplication` around a
:class:`ControlPlantModel` (eqs. 18-20, RK4). The plant lives in {n} (treated as inertial, as
in the paper); the tank-frame motion handed to the application is
``eta_t = eta_n + eta_id(t)``, ``eta_t_dot = R(psi) nu + eta_id_dot(t)`` from the application's
own drift generator, so the same application runs unchanged in the ice tank.

:func:`summarize` turns a log (this one or the platform's closed loop, which must provide the
keys ``t``, ``eta_n``, ``setpoint_n``, ``thrust_utilization`` and ``Q``) into the summary.
"""

from __future__ import annotations

import numpy as np

from .application import ControlApplication
from .frames import eta_t_dot_from_nu_b, eta_t_from_n, wrap_angle
from .plant import ControlPlantModel

__all__ = ["simulate_openwater", "summarize", "allocate_log"]

SUMMARY_KEYS = (
    "rms_pos_err_n",
    "max_pos_err_n",
    "rms_heading_err_deg",
    "max_heading_err_deg",
    "mean_thrust_utilization",
    "Q_final",
    "saturated_fraction",
)


def allocate_log(n: int, k_extra: int) -> dict[str, np.ndarray]:
    """Preallocated log arrays for ``n`` control steps and ``k_extra`` extra observers."""
    shapes = {
        "t": (),
        "eta_t": (3,),
        "eta_t_dot": (3,),
        "eta_n": (3,),
        "nu_b": (3,),
        "eta_id_t": (3,),
        "setpoint_n": (3,),
        "y": (6,),
        "xhat": (9,),
        "xhat_extra": (k_extra, 9),
        "eta_d": (3,),
        "nu_d": (3,),
        "nu_d_dot": (3,),
        "tau_b": (3,),
        "tau_cmd_b": (3,),
        "tau_alloc_b": (3,),
        "tau_wind_b": (3,),
        "thrust": (6,),
        "azimuth": (6,),
        "Q": (),
        "Q_extra": (k_extra,),
        "thrust_utilization": (),
    }
    log = {key: np.full((n, *s), np.nan) for key, s in shapes.items()}
    log["saturated"] = np.zeros(n, dtype=bool)
    return log


_FROM_OUT = (
    "eta_n",
    "nu_b",
    "eta_id_t",
    "y",
    "xhat",
    "xhat_extra",
    "eta_d",
    "nu_d",
    "nu_d_dot",
    "tau_b",
    "tau_cmd_b",
    "tau_alloc_b",
    "tau_wind_b",
    "thrust",
    "azimuth",
    "Q",
    "Q_extra",
    "thrust_utilization",
    "saturated",
)


def simulate_openwater(
    app: ControlApplication,
    plant: ControlPlantModel,
    duration: float,
    dt_control: float,
    dt_plant: float | None = None,
    progress: bool = False,
    use_true_bias: bool = True,
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Run the control application on the control plant model in open water.

    Both are reset first: the plant to its initial state, the application at t = 0 with the
    plant's initial pose (mapped to {t} through the drift) and velocity.

    Parameters
    ----------
    app : ControlApplication
    plant : ControlPlantModel
        Holds the bias ``b`` in {n}, the wind and the initial state.
    duration : float
        Simulated time, s.
    dt_control : float
        Control period, s; ``tau_b`` is held over each period.
    dt_plant : float or None
        RK4 step of the plant, s (rounded so that it divides ``dt_control``); None: one step
        per control period.
    progress : bool
        Show a tqdm progress bar.
    use_true_bias : bool
        Give the application the plant's bias so Q(t) includes the bias error (open water:
        the truth is known). Restored afterwards.

    Returns
    -------
    log : dict of numpy arrays
        One row per control step (keys of :func:`allocate_log`).
    summary : dict
        :func:`summarize` of the log.
    """
    if not dt_control > 0 or not duration > 0:
        raise ValueError("duration and dt_control must be > 0")
    n = int(round(duration / dt_control))
    substeps = 1 if dt_plant is None else max(1, int(round(dt_control / dt_plant)))
    plant.reset()
    k_extra = len(app.extra_observers)
    log = allocate_log(n, k_extra)
    saved_b = app.b_true_n
    if use_true_bias:
        app.b_true_n = plant.bias_n.copy()
    d0 = app.drift.evaluate(0.0)
    app.reset(0.0, eta_t_from_n(plant.eta_n, d0.eta_id), plant.nu_b)
    bar = None
    if progress:
        import sys
        import time

        from tqdm import tqdm

        bar = tqdm(total=round(n * dt_control, 3), desc="open water", unit="s", file=sys.stderr,
                   bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s sim [{elapsed}<{remaining}"
                              "{postfix}]")
        wall0 = time.perf_counter()
        every = max(1, int(round(1.0 / dt_control)))  # refresh once per simulated second
    try:
        for k in range(n):
            if bar is not None and k % every == 0 and k:
                wall = time.perf_counter() - wall0
                bar.update(round(every * dt_control, 3))
                bar.set_postfix(rtf=f"{k * dt_control / wall:.1f}", refresh=False)
            t = k * dt_control
            d = app.drift.update(t)
            eta_n, nu_b = plant.eta_n, plant.nu_b
            eta_t = eta_t_from_n(eta_n, d.eta_id)
            eta_t_dot = eta_t_dot_from_nu_b(nu_b, d.eta_id_dot, eta_n[2])
            out = app.update(t, eta_t, eta_t_dot, dt_control)
            log["t"][k] = t
            log["eta_t"][k] = eta_t
            log["eta_t_dot"][k] = eta_t_dot
            log["setpoint_n"][k] = app.setpoint_n
            for key in _FROM_OUT:
                log[key][k] = getattr(out, key)
            plant.step(out.tau_b, dt_control, substeps)
    finally:
        app.b_true_n = saved_b
        if bar is not None:
            bar.update(max(0.0, round(bar.total - bar.n, 3)))
            bar.close()
    return log, summarize(log)


def summarize(log: dict[str, np.ndarray], t_start: float = 0.0) -> dict[str, float]:
    """Station-keeping summary of a log.

    Parameters
    ----------
    log : dict
        Needs ``t`` (n,), ``eta_n`` (n, 3), ``setpoint_n`` (n, 3) or (3,),
        ``thrust_utilization`` (n,) and ``Q`` (n,).
    t_start : float
        Only samples with ``t >= t_start`` (s) enter the position/heading/thrust statistics
        (e.g. to skip a start-up transient). ``Q_final`` is always the last value.

    Returns
    -------
    dict
        ``rms_pos_err_n``, ``max_pos_err_n``: horizontal distance from the setpoint in {n}
        (m); ``rms_heading_err_deg``, ``max_heading_err_deg`` (deg, wrapped error);
        ``mean_thrust_utilization`` (mean over time of mean_i |f_i|/f_max_i, 0..1);
        ``Q_final`` (eq. 30 at the end); ``saturated_fraction`` (fraction of the samples
        where the allocation could not produce the commanded load; NaN without a
        ``saturated`` entry).
    """
    t = np.asarray(log["t"], dtype=float)
    sel = t >= t_start
    eta = np.asarray(log["eta_n"], dtype=float)[sel]
    sp = np.broadcast_to(np.asarray(log["setpoint_n"], dtype=float), log["eta_n"].shape)[sel]
    dist = np.hypot(eta[:, 0] - sp[:, 0], eta[:, 1] - sp[:, 1])
    dpsi = np.degrees(np.abs(wrap_angle(eta[:, 2] - sp[:, 2])))
    util = np.asarray(log["thrust_utilization"], dtype=float)[sel]
    Q = np.asarray(log["Q"], dtype=float)
    return {
        "rms_pos_err_n": float(np.sqrt(np.mean(dist**2))),
        "max_pos_err_n": float(np.max(dist)),
        "rms_heading_err_deg": float(np.sqrt(np.mean(dpsi**2))),
        "max_heading_err_deg": float(np.max(dpsi)),
        "mean_thrust_utilization": float(np.mean(util)),
        "Q_final": float(Q[-1]),
        # fraction of the samples (after t_start) where the allocation saturated
        "saturated_fraction": float(np.mean(np.asarray(log["saturated"], float)[sel]))
        if "saturated" in log else float("nan"),
    }
