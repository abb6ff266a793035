"""The paper's experiments as library calls, for the notebooks and the figure pipeline.

Each function runs (or reuses, when a results file made from the identical resolved scenario
already exists) the runs of one figure and returns their datasets.
"""

from __future__ import annotations

from pathlib import Path

from icetank.results import read_results, write_netcdf
from icetank.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "dypic"

CASE_RUNS = {
    "case1_suite1": ("case1.toml", []),
    "case2_suite1": ("case2.toml", []),
    "case2_suite2": ("case2_suite2.toml", []),
}
"""The three runs of Figure 10: name -> (scenario file, overrides)."""

QUICK_DP = ["run.duration=8.0", "run.snapshot_interval=1.0"]
"""Quick configuration of the case study (CI): the first 8 s of each run, snapshots every second
(for the animation)."""

TOW_SPEEDS = (0.023, 0.047)
EXPERIMENTS = ("4100", "4200", "5100", "5200")
QUICK_TOW = ["tank.length=24.0", "run.duration=10.0", "run.snapshot_interval=0.0",
             "ice.clear_zone=0.02"]
"""Quick configuration of the towing series (CI): a shorter basin, 10 s, and a 2 cm clear zone
so that the hull meets the ice within the first second even at 0.023 m/s."""


def _cached(path: Path, sc: Scenario):
    if not path.exists():
        return None
    try:
        ds = read_results(path)
    except Exception:
        return None
    if ds.attrs.get("scenario_toml") == sc.to_toml() and ds.attrs.get("status") == "complete":
        return ds
    return None


def run_case_study(out_dir: str | Path, quick: bool = False, progress: bool = True,
                   names: tuple[str, ...] | None = None) -> dict:
    """Run (or reuse) the case-study runs; returns ``{name: (dataset, summary)}``."""
    from icetank.closed_loop import ClosedLoop

    out_dir = Path(out_dir)
    res = {}
    for name, (fname, ovr) in CASE_RUNS.items():
        if names and name not in names:
            continue
        sc = load_scenario(DATA / fname, ovr + (QUICK_DP if quick else []))
        path = out_dir / f"{name}{'_quick' if quick else ''}.nc"
        ds = _cached(path, sc)
        if ds is None:
            loop = ClosedLoop(sc)
            try:
                ds, summary, status = loop.run(progress=progress)
            finally:
                loop.close()
            write_netcdf(ds, path)
            ds = read_results(path)
        summary = {k[len("summary_"):]: v for k, v in ds.attrs.items()
                   if k.startswith("summary_")}
        res[name] = (ds, summary)
    return res


def run_towing_series(out_dir: str | Path, quick: bool = False, progress: bool = True,
                      experiments=EXPERIMENTS, speeds=TOW_SPEEDS) -> list[dict]:
    """Towing runs of Table 3 (every experiment at both speeds); one summary row per run."""
    from icetank.towing import run_towing

    out_dir = Path(out_dir)
    rows = []
    for e in experiments:
        for v in speeds:
            ovr = [f"run.speed={v}"] + (QUICK_TOW if quick else [])
            sc = load_scenario(DATA / f"exp{e}.toml", ovr)
            path = out_dir / f"exp{e}_v{v}{'_quick' if quick else ''}.nc"
            ds = _cached(path, sc)
            if ds is None:
                summary, status = run_towing(sc, out=str(path), progress=progress)
                ds = read_results(path)
            s = {k[len("summary_"):]: v for k, v in ds.attrs.items() if k.startswith("summary_")}
            rows.append(dict(experiment=e, speed=v, concentration=sc.ice.concentration,
                             oblique_angle_deg=sc.run.heading_deg, thickness=sc.ice.thickness,
                             **s))
    return rows


TOW_SEEDS = 3
"""Ice seeds per towing case in the full study (the spread over seeds is plotted)."""
TOW_STEADY_TRAVEL = 10.0
"""m of towing after the bow has fully entered the ice, over which the mean is taken."""


def bow_entry_distance(sc: Scenario, hull=None) -> float:
    """Travel (m) after which the bow has fully entered the ice: the clear zone ahead of the
    hull plus the length of the bow entrance (from the stem to the shoulder, where the
    waterline first reaches 99 % of the half-beam)."""
    import numpy as np

    from icetank.build import build_hull

    hull = hull or build_hull(sc)
    v = np.asarray(hull.vertices_b)
    half = 0.5 * (v[:, 1].max() - v[:, 1].min())
    x_fp = v[:, 0].max()
    x_sh = v[np.abs(v[:, 1]) >= 0.99 * half, 0].max()
    return float(sc.ice.clear_zone + (x_fp - x_sh))


def lindqvist_for(sc: Scenario, speed: float, hull=None):
    """Lindqvist's (1989) level-ice resistance (:mod:`taichi_ice.resistance`) of the scenario's
    hull in its ice at ``speed`` (m/s)."""
    import math

    from icetank.build import build_hull
    from taichi_ice.resistance import entrance_angle, lindqvist_resistance

    hull = hull or build_hull(sc)
    v = sc.vessel
    return lindqvist_resistance(
        speed=speed, thickness=sc.ice.thickness, flexural_strength=sc.ice.flexural_strength,
        length=v.length, beam=v.beam, draught=v.draught,
        stem_angle=math.radians(v.stem_angle_deg), entrance_angle=entrance_angle(hull.vertices_b),
        friction=sc.friction.ice_vessel.dynamic, elastic_modulus=sc.ice.elastic_modulus,
        poisson_ratio=sc.ice.poisson_ratio, rho_w=sc.water.density, rho_i=sc.ice.density,
        g=sc.water.gravity)


def steady_mean(ds, speed: float, entry: float):
    """Mean of ``tau_ice_b`` (and of the vertical load) over the samples after the vessel has
    travelled ``entry`` m; returns ``(mean_tau (3,), mean_vertical (3,), n_samples)``."""
    import numpy as np

    x = ds["eta_t"].values[:, 0]
    sel = (x - x[0] + speed * float(ds["time"].values[0])) >= entry
    tau = ds["tau_ice_b"].values[sel]
    vert = ds["vertical_load_b"].values[sel] if "vertical_load_b" in ds else np.full((1, 3), np.nan)
    return tau.mean(0), vert.mean(0), int(sel.sum())


def run_towing_study(out_dir: str | Path, quick: bool = False, progress: bool = True,
                     experiments=EXPERIMENTS, speeds=TOW_SPEEDS, seeds: int | None = None,
                     steady_travel: float = TOW_STEADY_TRAVEL) -> list[dict]:
    """The towing study of notebook 02 (paper Figure 5): every Table 3 experiment at both
    speeds over ``seeds`` ice seeds, towed until ``steady_travel`` m past the bow's full entry
    into the ice, the mean taken over that part only. One row per run, with Lindqvist's
    level-ice terms for the same hull, ice and speed."""
    from icetank.build import build_hull
    from icetank.towing import run_towing

    out_dir = Path(out_dir)
    seeds = (2 if quick else TOW_SEEDS) if seeds is None else int(seeds)
    rows = []
    for e in experiments:
        base = load_scenario(DATA / f"exp{e}.toml")
        hull = build_hull(base)
        for v in speeds:
            for k in range(seeds):
                seed = base.ice.seed + k
                if quick:
                    ovr = [f"run.speed={v}", f"ice.seed={seed}"] + QUICK_TOW
                    sc = load_scenario(DATA / f"exp{e}.toml", ovr)
                    entry = 0.0
                else:
                    entry = bow_entry_distance(base, hull)
                    dur = round((entry + steady_travel) / v, 1)
                    ovr = [f"run.speed={v}", f"ice.seed={seed}", f"run.duration={dur}",
                           "run.snapshot_interval=0.0"]
                    sc = load_scenario(DATA / f"exp{e}.toml", ovr)
                path = out_dir / f"exp{e}_v{v}_s{seed}{'_quick' if quick else ''}.nc"
                ds = _cached(path, sc)
                if ds is None:
                    run_towing(sc, out=str(path), progress=progress)
                    ds = read_results(path)
                tau, vert, n = steady_mean(ds, v, entry)
                s = {k2[len("summary_"):]: v2 for k2, v2 in ds.attrs.items()
                     if k2.startswith("summary_")}
                lq = lindqvist_for(sc, v, hull)
                rows.append(dict(
                    experiment=e, speed=v, seed=seed, concentration=sc.ice.concentration,
                    oblique_angle_deg=sc.run.heading_deg, thickness=sc.ice.thickness,
                    steady_tau_ice_b=tau, steady_vertical_load_b=vert, steady_samples=n,
                    entry_distance=entry, splits=int(s.get("splits", 0)),
                    floes_start=int(s.get("floes_start", 0)),
                    floes_end=int(s.get("floes_end", 0)),
                    lindqvist_total=lq.total, lindqvist_submersion=lq.submersion,
                    lindqvist_crushing=lq.crushing, lindqvist_bending=lq.bending))
    return rows
