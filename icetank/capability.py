"""DP capability in drifting managed ice: ``icetank capability SCENARIO --out DIR``.

For each of K directions of the ice drift relative to the bow, the largest constant drift speed
at which the vessel keeps station is found by bisection, intact and after a named thruster
failure, for several ice seeds. This is the capability plot of DNV-ST-0111 with the ice drift
as the environment.

How a direction is made in a long, narrow tank: the drift is always along the tank (a linear
drift of {n} along +x_t at the trial speed, so the vessel moves through the ice field and the
ice comes from +x_t), and the vessel's heading setpoint is rotated instead. The direction
``beta`` is where the ice comes *from*, measured from the bow, positive towards starboard
(+y_b): 0 deg is ice on the bow, 90 deg ice on the starboard beam, 180 deg ice from astern.
The heading setpoint is then ``psi = -beta``.

Station keeping at a trial speed means, after the settling time: the largest horizontal
position error in {n} at most ``max_pos_err`` (default 0.1 m, model scale), the largest heading
error at most ``max_heading_err_deg`` (default 3 deg), and the allocation saturated in at most
``max_saturated_fraction`` of the samples (default 0.05). The bisection starts from
``[0, speed_max]`` and keeps ``lo`` (the largest speed that passed; 0 if none did) and ``hi``
(the smallest that failed): the capability is ``lo``, within ``speed_max / 2**iterations``.

Every trial is a case of the sweep engine (:mod:`icetank.sweep`): the trials of a bisection
round run in parallel on Dask, and a second call with the same settings reuses every trial.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from icetank.scenario import ScenarioError, load_scenario
from icetank.sweep import Engine, make_case

__all__ = ["CapabilityConfig", "run_capability", "run_capability_cli", "plot_capability",
           "evaluate_trial", "trial_overrides"]

KNOT = 1852.0 / 3600.0  # m/s


@dataclass(frozen=True)
class CapabilityConfig:
    """Settings of a capability computation (model scale, SI; angles in degrees).

    Attributes
    ----------
    directions_deg : tuple of float
        Ice drift directions relative to the bow (where the ice comes from, towards starboard).
    seeds : tuple of int
        Ice-field seeds (``ice.seed``); each gives its own bisection (the seed spread).
    duration, settle : float
        Length of each trial run and the settling time excluded from the criteria, s.
    max_pos_err : float
        Position error limit after settling, m.
    max_heading_err_deg : float
        Heading error limit after settling, deg.
    max_saturated_fraction : float
        Largest fraction of samples (after settling) with saturated thrust.
    speed_max : float
        Upper end of the bisection, m/s.
    iterations : int
        Bisection steps (resolution ``speed_max / 2**iterations``).
    failure : str
        Failure group (``thrusters.failure_groups``) of the failed curve ("" for none).
    overrides : tuple of str
        Extra scenario overrides for every trial.
    """

    directions_deg: tuple[float, ...] = tuple(float(d) for d in range(0, 360, 45))
    seeds: tuple[int, ...] = (1, 2, 3)
    duration: float = 150.0
    settle: float = 60.0
    max_pos_err: float = 0.1
    max_heading_err_deg: float = 3.0
    max_saturated_fraction: float = 0.05
    speed_max: float = 0.4
    iterations: int = 5
    failure: str = ""
    overrides: tuple[str, ...] = field(default_factory=tuple)

    def check(self, where: str = "capability") -> None:
        probs = []
        if not self.directions_deg:
            probs.append(f"{where}: --directions must be >= 1")
        if not self.seeds:
            probs.append(f"{where}: --seeds must be >= 1")
        if not self.duration > 0:
            probs.append(f"{where}: --duration must be > 0 s (got {self.duration})")
        if not 0 <= self.settle < self.duration:
            probs.append(f"{where}: --settle must be in [0, duration) = [0, {self.duration}) s "
                         f"(got {self.settle})")
        for name in ("max_pos_err", "max_heading_err_deg", "speed_max"):
            if not getattr(self, name) > 0:
                probs.append(f"{where}: --{name.replace('_', '-')} must be > 0 "
                             f"(got {getattr(self, name)})")
        if not 0 <= self.max_saturated_fraction <= 1:
            probs.append(f"{where}: --max-saturated-fraction must be in [0, 1] "
                         f"(got {self.max_saturated_fraction})")
        if not 1 <= self.iterations <= 20:
            probs.append(f"{where}: --iterations must be in [1, 20] (got {self.iterations})")
        if probs:
            raise ScenarioError(probs)


# The settling time is long because the vessel moves through still water at the drift speed:
# the water damping D v is a load the PID integral takes up over about 50 s (Table 6 gains),
# and the criteria are about holding position in the ice once that transient is over.
QUICK = dict(directions=4, seeds=1, duration=90.0, settle=50.0, iterations=3)
FULL = dict(directions=8, seeds=3, duration=150.0, settle=60.0, iterations=5)


def trial_overrides(sc, cfg: CapabilityConfig, direction_deg: float, speed: float, seed: int,
                    failed: bool) -> list[str]:
    """The scenario overrides of one trial (see the module docstring for the geometry)."""
    x0 = float(sc.drift.eta0_t[0])
    speed = float(speed)
    ov = list(cfg.overrides) + [
        'drift.kind="linear"', "drift.direction_deg=0.0", f"drift.max_speed={speed!r}",
        f"drift.eta0_t=[{x0!r}, {-0.5 * sc.tank.width!r}, 0.0]",
        "control.setpoint=[0.0, 0.0]",
        f"control.heading_setpoint_deg={_wrap180(-direction_deg)!r}",
        f"ice.seed={int(seed)}", f"run.duration={cfg.duration!r}", 'run.mode="dp"',
        "run.snapshot_interval=0.0", "run.checkpoint_interval=0.0",
        "control.extra_observers=[]",
    ]
    if failed:
        ov += [f'thrusters.failed_group="{cfg.failure}"', "thrusters.fail_at=0.0"]
    return ov


def _wrap180(a: float) -> float:
    return float((a + 180.0) % 360.0 - 180.0)


def evaluate_trial(path: str | Path, cfg: CapabilityConfig) -> dict:
    """The station-keeping criteria of one trial's results file (after the settling time)."""
    from icetank.results import read_results

    ds = read_results(path)
    t = ds["time"].values
    sel = t >= cfg.settle - 1e-9
    eta = ds["eta_n"].values[sel]
    sp = ds["setpoint_n"].values[sel]
    pos = float(np.max(np.hypot(eta[:, 0] - sp[:, 0], eta[:, 1] - sp[:, 1])))
    dpsi = (eta[:, 2] - sp[:, 2] + np.pi) % (2 * np.pi) - np.pi
    head = float(np.degrees(np.max(np.abs(dpsi))))
    sat = float(np.mean(ds["saturated"].values[sel]))
    complete = ds.attrs.get("status") == "complete"
    ok = complete and pos <= cfg.max_pos_err and head <= cfg.max_heading_err_deg \
        and sat <= cfg.max_saturated_fraction
    return dict(max_pos_err=pos, max_heading_err_deg=head, saturated_fraction=sat, ok=bool(ok))


def _check_track(sc, cfg: CapabilityConfig) -> None:
    """The fastest trial must keep the vessel inside the tank for the whole run."""
    from icetank.build import build_hull

    hull = build_hull(sc)
    r = float(np.hypot(*np.asarray(hull.vertices_b).T).max())
    x0 = float(sc.drift.eta0_t[0])
    x_end = x0 + cfg.speed_max * cfg.duration
    where = sc.path or "<scenario>"
    probs = []
    if x_end + r > sc.tank.length:
        probs.append(f"{where}: capability: at --speed-max {cfg.speed_max} m/s for --duration "
                     f"{cfg.duration} s from drift.eta0_t x = {x0} m the vessel reaches x = "
                     f"{x_end:.1f} m, past tank.length = {sc.tank.length} m (hull radius "
                     f"{r:.2f} m): lower --speed-max or --duration, or lengthen the tank")
    if r > 0.5 * sc.tank.width:
        probs.append(f"{where}: capability: the hull (radius {r:.2f} m) does not turn in "
                     f"tank.width = {sc.tank.width} m")
    if probs:
        raise ScenarioError(probs)


def run_capability(scenario: str, out_dir: str | Path, cfg: CapabilityConfig,
                   workers: int | None = None, scheduler: str | None = None,
                   progress: bool = True, plot: bool = True) -> tuple[dict, str]:
    """Bisect the capability for every direction, seed and curve; write capability.nc/.png.

    Returns ``(result, status)``: ``result`` has ``directions_deg``, ``max_drift_speed``
    (intact, the smallest over the seeds, m/s model scale, one per direction),
    ``max_drift_speed_failed`` (if a failure group is given), their full-scale values in
    knots, ``trials``, ``failed_runs``, ``capability`` and ``figure`` (paths), ``wall_s``.
    """
    t0 = time.perf_counter()
    cfg.check()
    sc = load_scenario(scenario, list(cfg.overrides))
    curves = ["intact"]
    if cfg.failure:
        names = [g.name for g in sc.thrusters.failure_groups]
        if cfg.failure not in names:
            raise ScenarioError([f"{sc.path}: --failure {cfg.failure!r} is not a failure group "
                                 "of thrusters.failure_groups: one of "
                                 + (", ".join(repr(n) for n in names) or "(none defined)")])
        curves.append("failed")
    _check_track(sc, cfg)
    K, S, C, n_it = len(cfg.directions_deg), len(cfg.seeds), len(curves), cfg.iterations
    lo = np.zeros((C, K, S))
    hi = np.full((C, K, S), cfg.speed_max)
    trial_speed = np.full((C, K, S, n_it), np.nan)
    trial_ok = np.zeros((C, K, S, n_it), np.int8)
    trial_pos = np.full((C, K, S, n_it), np.nan)
    trial_head = np.full((C, K, S, n_it), np.nan)
    trial_sat = np.full((C, K, S, n_it), np.nan)
    failed_runs = 0
    status = "complete"
    out_dir = Path(out_dir)
    with Engine(out_dir, workers=workers, scheduler=scheduler, progress=progress) as eng:
        for it in range(n_it):
            cases = {}
            for c, k, s in np.ndindex(C, K, S):
                v = float(0.5 * (lo[c, k, s] + hi[c, k, s]))
                trial_speed[c, k, s, it] = v
                ov = trial_overrides(sc, cfg, cfg.directions_deg[k], v, cfg.seeds[s],
                                     curves[c] == "failed")
                cases[(c, k, s)] = make_case("dp", scenario, ov, label=(
                    f"{curves[c]} {cfg.directions_deg[k]:g} deg seed {cfg.seeds[s]} "
                    f"v={v:.4f}"))
            records, _ = eng.run(list(cases.values()),
                                 desc=f"capability {it + 1}/{n_it}")
            if eng.interrupted:
                status = "interrupted"
                break
            for (c, k, s), case in cases.items():
                rec = records.get(case.key)
                if rec is not None and rec.get("status") == "complete":
                    ev = evaluate_trial(eng.results_path(case.key), cfg)
                else:
                    failed_runs += 1
                    ev = dict(ok=False, max_pos_err=np.nan, max_heading_err_deg=np.nan,
                              saturated_fraction=np.nan)
                trial_ok[c, k, s, it] = ev["ok"]
                trial_pos[c, k, s, it] = ev["max_pos_err"]
                trial_head[c, k, s, it] = ev["max_heading_err_deg"]
                trial_sat[c, k, s, it] = ev["saturated_fraction"]
                v = trial_speed[c, k, s, it]
                if ev["ok"]:
                    lo[c, k, s] = v
                else:
                    hi[c, k, s] = v
    ds = _dataset(sc, cfg, curves, lo, hi, trial_speed, trial_ok, trial_pos, trial_head,
                  trial_sat, status)
    from icetank.results import write_netcdf

    nc = write_netcdf(ds, out_dir / "capability.nc")
    result = {
        "directions_deg": list(cfg.directions_deg),
        "max_drift_speed": lo[0].min(axis=1).tolist(),
        "max_drift_speed_kn_full_scale": (_full(lo[0].min(axis=1)) / KNOT).tolist(),
    }
    if "failed" in curves:
        result["failure"] = cfg.failure
        result["max_drift_speed_failed"] = lo[1].min(axis=1).tolist()
        result["max_drift_speed_failed_kn_full_scale"] = (
            _full(lo[1].min(axis=1)) / KNOT).tolist()
    result.update(resolution=cfg.speed_max / 2**cfg.iterations, seeds=list(cfg.seeds),
                  trials=int(C * K * S * n_it), failed_runs=failed_runs, capability=str(nc))
    if plot:
        result["figure"] = str(plot_capability(ds, out_dir / "capability.png"))
    result["wall_s"] = time.perf_counter() - t0
    if status != "complete":
        result["status"] = status
    return result, status


def _full(v):
    from icetank.froude import to_full_scale

    return np.asarray(to_full_scale(np.asarray(v, float), "velocity"))


def _dataset(sc, cfg, curves, lo, hi, speed, ok, pos, head, sat, status):
    import xarray as xr

    from icetank import __version__
    from icetank.froude import LAMBDA

    dims3 = ("curve", "direction", "seed")
    dims4 = dims3 + ("iteration",)
    vmin = lo.min(axis=2)
    ds = xr.Dataset(
        {
            "max_drift_speed": (dims3, lo, {"units": "m/s", "long_name": "largest drift "
                                "speed kept (bisection lower bound), model scale"}),
            "first_lost_speed": (dims3, hi, {"units": "m/s", "long_name": "smallest drift "
                                 "speed lost (bisection upper bound), model scale"}),
            "capability": (("curve", "direction"), vmin, {
                "units": "m/s", "long_name": "capability: smallest max_drift_speed over the "
                "seeds, model scale"}),
            "capability_seed_max": (("curve", "direction"), lo.max(axis=2), {
                "units": "m/s", "long_name": "largest max_drift_speed over the seeds"}),
            "capability_full_scale": (("curve", "direction"), _full(vmin), {
                "units": "m/s", "long_name": f"capability at full scale (Froude, 1:{LAMBDA:g})"}),
            "capability_full_scale_kn": (("curve", "direction"), _full(vmin) / KNOT, {
                "units": "kn", "long_name": "capability at full scale in knots"}),
            "trial_speed": (dims4, speed, {"units": "m/s", "long_name": "drift speed tried"}),
            "trial_kept": (dims4, ok, {"units": "-", "long_name": "1: station kept"}),
            "trial_max_pos_err": (dims4, pos, {"units": "m", "frame": "n",
                                               "long_name": "max position error after settling"}),
            "trial_max_heading_err_deg": (dims4, head, {"units": "deg",
                                                        "long_name": "max heading error"}),
            "trial_saturated_fraction": (dims4, sat, {"units": "-",
                                                      "long_name": "saturated thrust fraction"}),
        },
        coords={
            "curve": ("curve", curves),
            "direction": ("direction", np.asarray(cfg.directions_deg, float), {
                "units": "deg", "long_name": "where the ice drift comes from, relative to the "
                "bow, positive to starboard"}),
            "seed": ("seed", np.asarray(cfg.seeds, np.int64), {"long_name": "ice.seed"}),
            "iteration": ("iteration", np.arange(cfg.iterations)),
        },
    )
    ds.attrs.update(
        title="icetank DP capability in drifting ice", software=f"icetank {__version__}",
        status=status, scenario_toml=sc.to_toml(), scenario_path=sc.path,
        scenario_overrides=" ".join(cfg.overrides), failure_group=cfg.failure,
        failed_thrusters=str(next((list(g.thrusters) for g in sc.thrusters.failure_groups
                                   if g.name == cfg.failure), [])),
        max_pos_err_m=cfg.max_pos_err, max_heading_err_deg=cfg.max_heading_err_deg,
        max_saturated_fraction=cfg.max_saturated_fraction, settle_s=cfg.settle,
        duration_s=cfg.duration, speed_max_m_s=cfg.speed_max, iterations=cfg.iterations,
        resolution_m_s=cfg.speed_max / 2**cfg.iterations, froude_scale=LAMBDA,
    )
    return ds


def plot_capability(ds, path: str | Path) -> Path:
    """The polar capability plot: direction around (bow up, starboard right), speed out.

    Solid: intact, dashed: after the failure; the line is the smallest capability over the
    seeds, the shaded band reaches the largest. The radial axis is labelled at model scale
    (m/s) and full scale (knots, Froude).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from icetank.froude import LAMBDA

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(7.2, 7.2))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)  # clockwise: starboard on the right
    th = np.radians(ds["direction"].values)
    order = np.argsort(th)
    th = np.append(th[order], th[order][0] + 2 * np.pi)
    styles = {"intact": ("C0", "-"), "failed": ("C3", "--")}
    for curve in ds["curve"].values.tolist():
        lo = ds["capability"].sel(curve=curve).values[order]
        hi = ds["capability_seed_max"].sel(curve=curve).values[order]
        lo, hi = np.append(lo, lo[0]), np.append(hi, hi[0])
        col, ls = styles.get(curve, ("k", ":"))
        label = curve if curve == "intact" else \
            f"after failure '{ds.attrs.get('failure_group', '')}' " \
            f"(thrusters {ds.attrs.get('failed_thrusters', '')}, 0 = T1)"
        ax.plot(th, lo, ls, color=col, lw=2, marker="o", label=label)
        if ds.sizes["seed"] > 1:
            ax.fill_between(th, lo, hi, color=col, alpha=0.2, lw=0)
    vmax = float(ds.attrs.get("speed_max_m_s", np.nanmax(ds["capability_seed_max"].values)))
    ax.set_rlim(0, vmax)
    ticks = np.linspace(0, vmax, 5)[1:]
    ax.set_rticks(ticks)
    ax.set_yticklabels([f"{v:.2g} m/s\n{v * math.sqrt(LAMBDA) / KNOT:.2g} kn" for v in ticks],
                       fontsize=8)
    ax.set_rlabel_position(112.5)
    ax.set_xticks(np.radians(np.arange(0, 360, 45)))
    ax.set_xticklabels(["0 bow", "45", "90 stbd", "135", "180 stern", "225", "270 port",
                        "315"])
    seeds = ds.sizes["seed"]
    ax.set_title(
        f"DP capability in drifting ice: {ds.attrs.get('scenario_path', '')}\n"
        f"largest drift speed kept (model scale m/s / full scale kn, 1:{LAMBDA:g}); "
        f"{seeds} seed{'s' if seeds > 1 else ''}"
        + (" (band: seed spread)" if seeds > 1 else "")
        + f"\nlimits after {ds.attrs['settle_s']:g} s: position {ds.attrs['max_pos_err_m']:g} m, "
        f"heading {ds.attrs['max_heading_err_deg']:g} deg, saturation "
        f"{ds.attrs['max_saturated_fraction']:g}; resolution {ds.attrs['resolution_m_s']:.3g} m/s",
        fontsize=9)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.16), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run_capability_cli(args) -> tuple[dict, str]:
    """``icetank capability``: options (``--quick`` defaults) to :func:`run_capability`."""
    base = QUICK if args.quick else FULL
    k = args.directions if args.directions is not None else base["directions"]
    n_seeds = args.seeds if args.seeds is not None else base["seeds"]
    if k < 1 or n_seeds < 1:
        raise ScenarioError([f"capability: --directions and --seeds must be >= 1 (got {k}, "
                             f"{n_seeds})"])
    sc = load_scenario(args.scenario, list(args.overrides))
    failure = args.failure if args.failure is not None else sc.thrusters.worst_case_failure
    if failure == "none":
        failure = ""
    cfg = CapabilityConfig(
        directions_deg=tuple(360.0 * i / k for i in range(k)),
        seeds=tuple(int(sc.ice.seed) + i for i in range(n_seeds)),
        duration=args.duration if args.duration is not None else base["duration"],
        settle=args.settle if args.settle is not None else base["settle"],
        iterations=args.iterations if args.iterations is not None else base["iterations"],
        failure=failure, overrides=tuple(args.overrides),
    )
    for opt, name in (("max_pos_err", "max_pos_err"),
                      ("max_heading_err_deg", "max_heading_err_deg"),
                      ("max_saturated_fraction", "max_saturated_fraction"),
                      ("speed_max", "speed_max")):
        v = getattr(args, opt, None)
        if v is not None:
            cfg = replace(cfg, **{name: v})
    if args.quick and not any(o.replace(" ", "").startswith("tank.length=")
                              for o in args.overrides):
        # quick: a tank just long enough for the fastest trial (fewer floes to simulate)
        from icetank.build import build_hull

        r = float(np.hypot(*np.asarray(build_hull(sc).vertices_b).T).max())
        need = float(sc.drift.eta0_t[0]) + cfg.speed_max * cfg.duration + r + 2.0
        if need < sc.tank.length:
            cfg = replace(cfg, overrides=cfg.overrides + (f"tank.length={math.ceil(need)!r}.0",))
    return run_capability(args.scenario, args.out, cfg, workers=args.workers,
                          scheduler=args.scheduler, progress=not args.no_progress)
