"""The closed-loop DP platform (paper Section 2.4, Figure 3, Algorithm 1).

::

    initialize; read configuration files;
    while not at end of simulation do
        Data = Step NIT(Actuation);          # the ice tank advances one control period
        Actuation = Step App. Module(Data);  # sensors, drift, observer(s), reference, PID,
        save results;                        # allocation, thruster dynamics
    end

The ice tank reports the vessel in {t}; the control application moves the positioning frame {n}
along the drift trajectory (ice drift is made by moving {n}, not the floes), transforms the motion
to {n} and {b} (eq. 3), adds sensor noise and returns the thrust load for the next period.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from dp.frames import vec_n_to_b
from icetank.build import (
    build_control_app,
    build_field,
    build_hull,
    build_tank,
    init_taichi,
    initial_pose_t,
)
from icetank.openwater import declare_signals, log_control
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
from taichi_ice.pathchoice import PIPELINED, SERIAL

__all__ = ["ClosedLoop", "run_dp", "dp_summary"]

PLANT_SIGNALS = {
    "tau_ice_b": ((3,), "N, N, N m", "b", "ice load on the vessel (period mean)"),
    "tau_ice_b_max": ((3,), "N, N, N m", "b", "largest |per-step ice load| in the period"),
    "tau_hydro_b": ((3,), "N, N, N m", "b", "hydrodynamic (open-water damping) load"),
    "floe_count": ((), "-", "", "live floes"),
    "splits": ((), "-", "", "floe splits in the period"),
    "crush_events": ((), "-", "", "contact-steps at the crushing cap in the period"),
    "max_penetration": ((), "m", "", "largest contact penetration in the period"),
    "kinetic_energy_ice": ((), "J", "", "kinetic energy of the ice"),
    **HULL_3D_SIGNALS,
}


def dp_summary(log_arrays: dict, realtime_factor: float, t_start: float = 0.0) -> dict:
    """The summary of ``icetank dp --json`` from the logged arrays."""
    from dp.openwater import summarize

    s = summarize(log_arrays, t_start=t_start)
    s["realtime_factor"] = float(realtime_factor)
    return s


class ClosedLoop:
    """The ice tank in DP mode and the control application, stepped in turn.

    Parameters
    ----------
    sc : Scenario
        Needs ``run.mode = "dp"`` semantics: the vessel starts on its setpoint in {n}, which
        starts at ``drift.eta0_t`` in {t}.
    """

    def __init__(self, sc: Scenario):
        if sc.run.mode != "dp":
            sc = sc.replace(run=dataclasses.replace(sc.run, mode="dp"))
        self.sc = sc
        init_taichi(sc)
        self.hull = build_hull(sc)
        self.eta_t0 = initial_pose_t(sc)
        self.app = build_control_app(sc)
        self._check_track_in_tank()  # before the costly field and tank
        self.field, self.hull, _ = build_field(sc, self.hull, self.eta_t0)
        self.tank = build_tank(sc, self.field, self.hull)
        self.period = sc.control.period
        self.t = 0.0
        #: wall-clock seconds spent so far in the plant (the ice tank's ``advance``) and in the
        #: control application (``update``): the run summary's ``wall_plant_s`` and
        #: ``wall_control_s`` are this run's share of them
        self.wall_plant = 0.0
        self.wall_control = 0.0
        # The vessel starts on its setpoint at rest relative to {n}: it already moves with the
        # drift (as when station keeping is established before the run starts), so the run is
        # not dominated by a start-up transient. In {b}: nu_t = R(psi)^T eta_id_dot(0).
        d0 = self.app.drift.update(0.0)
        nu_tank_b0 = vec_n_to_b(self.eta_t0[2], d0.eta_id_dot)  # {t} and {n} are parallel
        self.tank.reset_vessel(self.eta_t0, nu_tank_b0, mode="dp")
        self.app.reset(0.0, self.eta_t0, np.zeros(3))
        # "initialize" of Algorithm 1: the first actuation comes from the measurement at t = 0,
        # so the application runs at t = 0, P, 2P, ... and each output is applied over the
        # period that follows it, exactly as in dp.simulate_openwater (no dead first period)
        eta_t_dot0 = np.asarray(d0.eta_id_dot, dtype=float)  # at rest relative to {n}
        self.tau_b = self.app.update(0.0, self.eta_t0, eta_t_dot0, self.period).tau_b

    def _check_track_in_tank(self) -> None:
        """The setpoint's path through the tank (drift of {n}) must keep the hull inside it."""
        from icetank.scenario import ScenarioError

        sc = self.sc
        t = np.linspace(0.0, sc.run.duration, 400)
        eta_id = np.array([self.app.drift.evaluate(ti).eta_id for ti in t])
        sp = self.app.setpoint_n
        r = float(np.hypot(*np.asarray(self.hull.vertices_b).T).max())
        x = eta_id[:, 0] + sp[0]
        y = eta_id[:, 1] + sp[1]
        if x.min() - r < 0 or x.max() + r > sc.tank.length or y.min() - r < -sc.tank.width \
                or y.max() + r > 0:
            k = int(np.argmax((x + r > sc.tank.length) | (x - r < 0) | (y + r > 0)
                              | (y - r < -sc.tank.width)))
            raise ScenarioError([
                f"{sc.path or '<scenario>'}: drift: the positioning frame's path takes the vessel "
                f"out of the tank at t = {t[k]:.0f} s (setpoint at x = {x[k]:.2f}, y = {y[k]:.2f} "
                f"m in {{t}}, hull radius {r:.2f} m; tank x in [0, {sc.tank.length}], y in "
                f"[-{sc.tank.width}, 0]): check drift.a, drift.b, drift.eta0_t, run.duration and "
                "tank.length / tank.width"])

    def close(self) -> None:
        """Give the tank's Taichi fields back to the pool (the next tank reuses them)."""
        self.tank.close()

    def step(self):
        """One control period: returns ``(plant_result, control_output)``."""
        t0 = time.perf_counter()
        res = self.tank.advance(self.period, tau_b=self.tau_b)  # Data = Step NIT(Actuation)
        t1 = time.perf_counter()
        self.t = res.t
        out = self.app.update(res.t, res.eta_t, res.eta_t_dot, self.period)  # Step App(Data)
        self.wall_plant += t1 - t0
        self.wall_control += time.perf_counter() - t1
        self.tau_b = out.tau_b
        return res, out

    def run(self, duration: float | None = None, progress: bool = True,
            snapshot_interval: float | None = None, checkpoint: str | None = None):
        """Run for ``duration`` (default ``run.duration``); returns ``(dataset, summary, status)``.

        Ctrl-C (or SIGTERM) and solver failures stop the loop; the returned dataset then holds
        what was computed, with ``status`` and ``stopped_at_s`` attributes. ``checkpoint``: a
        results file rewritten every ``run.checkpoint_interval`` simulated seconds meanwhile
        (status ``running``), so that a killed process leaves the run up to then.
        """
        sc = self.sc
        duration = sc.run.duration if duration is None else duration
        snap_dt = sc.run.snapshot_interval if snapshot_interval is None else snapshot_interval
        n = int(round(duration / self.period))
        k_extra = len(self.app.extra_observers)
        log = SignalLog(n)
        declare_signals(log, k_extra)
        for name, (shape, units, frame, long_name) in PLANT_SIGNALS.items():
            log.declare(name, shape, units, frame, long_name)
        snaps = SnapshotLog()
        next_snap = 0.0
        status, message = "complete", ""
        t_start = self.t
        bar = Progress(n * self.period, progress, desc=f"dp {sc.meta.name}", t_start=t_start)
        t_wall0 = time.perf_counter()
        plant0, control0 = self.wall_plant, self.wall_control
        ckpt = Checkpointer(checkpoint, sc.run.checkpoint_interval,
                             sc.run.checkpoint_wall_share)

        def partial():
            return make_dataset(log, sc, status="running", stopped_at=self.t, snapshots=snaps,
                                mode="dp", control_period_s=self.period,
                                controlling_suite=sc.control.suite,
                                controlling_observer=sc.control.observer)

        with sigterm_as_interrupt():
            try:
                for _ in range(n):
                    if snap_dt > 0 and self.t >= next_snap - 1e-9:
                        snaps.add(self.t, self.tank.snapshot())
                        next_snap += snap_dt
                    res, out = self.step()
                    log_control(
                        log, res.t, out, eta_t=res.eta_t, eta_t_dot=res.eta_t_dot,
                        setpoint_n=self.app.setpoint_n, tau_ice_b=res.tau_ice_b,
                        tau_ice_b_max=res.tau_ice_b_max, tau_hydro_b=res.tau_hydro_b,
                        floe_count=res.n_floes, splits=res.splits,
                        crush_events=res.crush_events, max_penetration=res.max_penetration,
                        kinetic_energy_ice=res.kinetic_energy_ice, **hull_3d_values(res),
                    )
                    err = math.hypot(out.eta_n[0] - self.app.setpoint_n[0],
                                     out.eta_n[1] - self.app.setpoint_n[1])
                    bar.update(res.t, pos_err=f"{err:.3f}m", floes=res.n_floes)
                    ckpt.maybe_write(res.t, partial)
            except KeyboardInterrupt:
                status, message = "interrupted", f"interrupted by the user at t = {self.t:.2f} s"
            except Exception as e:  # solver failure: keep what was computed
                status = "failed"
                message = f"{type(e).__name__} at t = {self.t:.2f} s: {e}"
        bar.close()
        t_stop = self.t
        if status == "interrupted":
            # Ctrl-C can land between the tank's step and its logging: the run stopped at the
            # last sample it logged, which is what the results file holds
            t_stop = float(log.time[log.n - 1]) if log.n else 0.0
            message = f"interrupted by the user at t = {t_stop:.2f} s"
        wall = time.perf_counter() - t_wall0
        rtf = (self.t - t_start) / wall if wall > 0 else float("nan")
        arrays = log.arrays()
        arrays["t"] = log.time[: log.n]
        if log.n:
            summary = dp_summary(arrays, rtf)
        else:
            summary = {"realtime_factor": rtf}
        summary["wall_s"] = wall
        # where the wall time went: the plant's periods, the control application, and the
        # rest (logging, checkpoints, snapshots, progress)
        summary["wall_plant_s"] = self.wall_plant - plant0
        summary["wall_control_s"] = self.wall_control - control0
        summary["wall_other_s"] = max(wall - summary["wall_plant_s"] - summary["wall_control_s"],
                                      0.0)
        # the results-file checkpoints written meanwhile and their wall time (part of the
        # rest; run.checkpoint_wall_share)
        summary.update(ckpt.summary())
        summary["floes_start"] = int(self.field.n_floes)
        summary["floes_end"] = int(arrays["floe_count"][-1]) if log.n else summary["floes_start"]
        summary["splits"] = int(np.nansum(arrays["splits"])) if log.n else 0
        ch = self.tank.path_chooser
        if ch is not None:
            # solver.cpu_pipeline_auto: how many launches went to each step kernel
            summary["pipelined_launches"] = int(ch.launches[PIPELINED])
            summary["one_thread_launches"] = int(ch.launches[SERIAL])
        if status != "complete":
            summary["status"] = status
            summary["message"] = message
        if snap_dt > 0 and status == "complete":
            snaps.add(self.t, self.tank.snapshot())
        ds = make_dataset(log, sc, status=status, stopped_at=t_stop, message=message,
                          snapshots=snaps, summary=summary, mode="dp",
                          control_period_s=self.period, controlling_suite=sc.control.suite,
                          controlling_observer=sc.control.observer,
                          extra_observers=", ".join(f"suite {o.suite} {o.observer}"
                                                    for o in sc.control.extra_observers))
        return ds, summary, status


def run_dp(sc: Scenario, out: str | None = None, plot: str | None = None,
           progress: bool = True) -> tuple[dict, str]:
    """``icetank dp``: run, write the results file (also on failure) and optionally a figure."""
    loop = ClosedLoop(sc)
    path = out or default_out(sc, f"dp_suite{sc.control.suite}")
    try:
        ds, summary, status = loop.run(progress=progress, checkpoint=path)
    finally:
        loop.close()
    path = write_netcdf(ds, path)
    summary["out"] = str(path)
    if plot:
        from icetank.plotting import plot_dp_run

        summary["figure"] = str(plot_dp_run(ds, plot))
    return summary, status
