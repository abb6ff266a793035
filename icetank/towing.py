"""Towing tests (Table 3): the carriage tows the vessel through the ice at v_r, oblique angle psi_r.

The load the carriage applies is measured as a six-component scale would; the ice load on the hull
``tau_ice_b`` (the load ON the vessel, in {b}, about its reference point) is what the paper's
Figure 5 compares with the experiments.
"""

from __future__ import annotations

import numpy as np

from dp.frames import vec_n_to_b
from icetank.build import build_field, build_hull, build_tank, init_taichi, initial_pose_t
from icetank.results import (
    HULL_3D_SIGNALS,
    Checkpointer,
    SignalLog,
    SnapshotLog,
    hull_3d_values,
    make_dataset,
    write_netcdf,
)
from icetank.runner import Progress, default_out, sigterm_as_interrupt
from icetank.scenario import Scenario

__all__ = ["run_towing", "build_field", "towing_summary"]


def towing_summary(tau_ice_b: np.ndarray, floes_start: int, floes_end: int, splits: int,
                   realtime_factor: float) -> dict:
    """Summary statistics of a towing run (the keys of ``icetank tow --json``)."""
    x = np.asarray(tau_ice_b, dtype=float).reshape(-1, 3)
    if len(x) == 0:
        nan3 = [float("nan")] * 3
        mean, std, mx = nan3, nan3, nan3
    else:
        mean, std, mx = x.mean(0).tolist(), x.std(0).tolist(), np.abs(x).max(0).tolist()
    return {
        "mean_tau_ice_b": mean,
        "std_tau_ice_b": std,
        "max_abs_tau_ice_b": mx,
        "floes_start": int(floes_start),
        "floes_end": int(floes_end),
        "splits": int(splits),
        "realtime_factor": float(realtime_factor),
    }


def run_towing(sc: Scenario, out: str | None = None, progress: bool = True,
               write: bool = True) -> tuple[dict, str]:
    """Run a towing test; returns ``(summary, status)`` and writes the results file.

    ``status`` is ``"complete"``, ``"interrupted"`` (Ctrl-C / SIGTERM) or ``"failed"`` (solver
    failure); in the last two cases the file holds the part that was computed.
    """
    if sc.run.mode != "towing":
        sc = sc.replace(run=__import__("dataclasses").replace(sc.run, mode="towing"))
    init_taichi(sc)
    hull = build_hull(sc)
    eta_t0 = initial_pose_t(sc)
    r = float(np.hypot(*np.asarray(hull.vertices_b).T).max())
    x_end = eta_t0[0] + sc.run.speed * sc.run.duration
    if x_end + r > sc.tank.length:
        from icetank.scenario import ScenarioError

        raise ScenarioError([
            f"{sc.path or '<scenario>'}: run: towing at run.speed = {sc.run.speed} m/s for "
            f"run.duration = {sc.run.duration} s from run.start_x = {sc.run.start_x} m ends at x = "
            f"{x_end:.2f} m, past the tank end at tank.length = {sc.tank.length} m (hull radius "
            f"{r:.2f} m): shorten the run or lengthen the tank"])
    field, hull, eta_t0 = build_field(sc, hull, eta_t0)
    tank = build_tank(sc, field, hull)
    v_t = np.array([sc.run.speed, 0.0, 0.0])  # carriage velocity in {t}: along +x_t
    nu_b0 = vec_n_to_b(eta_t0[2], v_t)  # carriage velocity in {b}
    tank.reset_vessel(eta_t0, nu_b0, mode="towing")

    period = sc.run.output_interval or 0.05
    n_steps_per = max(1, round(period / sc.solver.dt))
    period = n_steps_per * sc.solver.dt
    n = int(round(sc.run.duration / period))
    log = SignalLog(n)
    log.declare("eta_t", (3,), "m, m, rad", "t", "vessel pose in the tank")
    log.declare("tau_ice_b", (3,), "N, N, N m", "b", "ice load on the vessel (period mean)")
    log.declare("tau_hydro_b", (3,), "N, N, N m", "b", "hydrodynamic load on the vessel")
    log.declare("tau_carriage_b", (3,), "N, N, N m", "b", "load the carriage applies")
    log.declare("floe_count", (), "-", "", "live floes")
    log.declare("splits", (), "-", "", "floe splits in the period")
    for name, (shape, units, frame, long_name) in HULL_3D_SIGNALS.items():
        log.declare(name, shape, units, frame, long_name)
    snaps = SnapshotLog()
    next_snap = 0.0
    floes_start = field.n_floes
    splits = 0
    status, message, t = "complete", "", 0.0
    bar = Progress(n * period, progress, desc=f"tow {sc.meta.name}")
    out_path = (out or default_out(sc, "tow")) if write else None
    ckpt = Checkpointer(out_path, sc.run.checkpoint_interval, sc.run.checkpoint_wall_share)

    def partial():
        return make_dataset(log, sc, status="running", stopped_at=t, snapshots=snaps,
                            mode="towing", towing_speed_m_s=sc.run.speed,
                            oblique_angle_deg=sc.run.heading_deg)

    with sigterm_as_interrupt():
        try:
            for _ in range(n):
                if sc.run.snapshot_interval > 0 and t >= next_snap - 1e-9:
                    snaps.add(t, tank.snapshot())
                    next_snap += sc.run.snapshot_interval
                res = tank.advance(period, towing_velocity_t=v_t)
                t = res.t
                splits += int(res.splits)
                log.append(t, eta_t=res.eta_t, tau_ice_b=res.tau_ice_b,
                           tau_hydro_b=res.tau_hydro_b, tau_carriage_b=res.tau_carriage_b,
                           floe_count=res.n_floes, splits=res.splits, **hull_3d_values(res))
                bar.update(t, X_ice=f"{res.tau_ice_b[0]:.2f}N")
                ckpt.maybe_write(t, partial)
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted by the user at t = {t:.2f} s"
        except Exception as e:  # solver failure: keep what was computed
            status, message = "failed", f"{type(e).__name__} at t = {t:.2f} s: {e}"
    bar.close()
    tank.close()
    rtf = t / bar.wall if bar.wall > 0 else float("nan")
    arrays = log.arrays()
    floes_end = int(arrays["floe_count"][-1]) if log.n else floes_start
    summary = towing_summary(arrays["tau_ice_b"], floes_start, floes_end, splits, rtf)
    summary.update(ckpt.summary())  # the results-file checkpoints written meanwhile
    if status != "complete":
        summary["status"] = status
        summary["message"] = message
    if write:
        ds = make_dataset(log, sc, status=status, stopped_at=t, message=message,
                          snapshots=snaps, summary=summary, mode="towing",
                          towing_speed_m_s=sc.run.speed, oblique_angle_deg=sc.run.heading_deg)
        path = write_netcdf(ds, out_path)
        summary["out"] = str(path)
    return summary, status
