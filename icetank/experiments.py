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
