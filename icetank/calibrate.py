"""Calibration of scenario coefficients to a user's towing-test data (``icetank calibrate``).

The paper found its drag coefficients "by trial and error" (Section 2.3). Here the named scenario
keys are fitted by bounded nonlinear least squares (``scipy.optimize.least_squares``, trust-region
reflective) to the mean ice loads of a towing-test CSV (format below), with the model's mean
loads averaged over S ice seeds. The same S seeds are used at every trial point (common random
numbers), so the objective changes only through the coefficients and is smooth enough for finite
differences. Every towing run of a trial point (rows x seeds, and for the Jacobian one set per
fitted key) is dispatched in parallel through :func:`run_batch`, which hands them to the sweep
engine (:mod:`icetank.sweep`, Dask).

The towing CSV (model scale, SI; one row per towing test; ``#`` lines are comments)::

    experiment,speed,heading_deg,X_mean,Y_mean,N_mean[,concentration,thickness,X_std,Y_std,N_std]

- ``experiment``: a label;
- ``speed`` [m/s]: towing speed v_r (0, 10]; ``heading_deg`` [deg]: oblique angle psi_r
  [-360, 360] (180: ice straight on the bow);
- ``X_mean, Y_mean`` [N], ``N_mean`` [N m]: the mean ice load ON the vessel in {b} about its
  reference point, the sign convention of ``tau_ice_b`` (resistance is a negative ``X_mean``);
  open-water loads already subtracted;
- optional ``concentration`` [0, 0.95] and ``thickness`` [m] (0, 1] override the scenario's ice
  for that row; optional ``X_std, Y_std, N_std`` (standard deviations of the measured load
  signal) are drawn as error bars; an empty cell means "not given".

Everything else (tank, floe sizes, strengths, duration) comes from the scenario.

The residual of row j, component c is ``(model_jc - data_jc) / scale_c`` with ``scale_c`` the
root mean square of the data's component c over all rows (so surge, sway and yaw weigh alike
whatever their units); components whose data are all zero are left out. Two uncertainty
estimates come from the finite-difference Jacobian J at the optimum: ``stderr``, the usual
linearised one, ``cov = s^2 (J^T J)^-1`` with ``s^2 = SSE / (m - p)`` (m residuals, p keys),
which reflects the misfit; and ``stderr_seeds``, the spread the fitted value would have with
other ice seeds, ``A Sigma A^T`` with ``A = (J^T J)^-1 J^T`` and ``Sigma`` the squared standard
errors of the seed means (needs S >= 2). Neither covers model-form error, nor the roughness of the
objective between trial points (contacts switch as the coefficient changes).
"""

from __future__ import annotations

import csv
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from icetank.scenario import Scenario, ScenarioError, load_scenario, scenario_to_dict

__all__ = [
    "DEFAULT_FIT_KEYS",
    "TowingRow",
    "FitKey",
    "read_towing_csv",
    "write_towing_csv",
    "parse_fit_keys",
    "run_batch",
    "close_clients",
    "model_means",
    "synthesize_rows",
    "calibrate",
    "CalibrationResult",
    "write_calibration",
    "plot_model_vs_data",
]

DEFAULT_FIT_KEYS = ("water.linear_form_drag", "water.angular_form_drag", "water.skin_friction")
"""The coefficients the paper found by trial and error (Table 1)."""

REQUIRED = ("experiment", "speed", "heading_deg", "X_mean", "Y_mean", "N_mean")
OPTIONAL = ("concentration", "thickness", "X_std", "Y_std", "N_std")
COMPONENTS = ("X", "Y", "N")
UNITS = ("N", "N", "N m")
_RANGES = {"speed": (0.0, 10.0, True), "heading_deg": (-360.0, 360.0, False),
           "concentration": (0.0, 0.95, False), "thickness": (0.0, 1.0, True)}
"""column -> (lo, hi, lo open): the scenario's ranges of run.speed, run.heading_deg,
ice.concentration and ice.thickness."""


@dataclass(frozen=True)
class TowingRow:
    """One towing test of the CSV (model scale, SI; loads ON the vessel in {b})."""

    experiment: str
    speed: float
    heading_deg: float
    mean: tuple[float, float, float]
    std: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    concentration: float | None = None
    thickness: float | None = None

    def overrides(self) -> list[str]:
        """The scenario overrides that make this row's towing test."""
        o = [f"run.speed={self.speed!r}", f"run.heading_deg={self.heading_deg!r}"]
        if self.concentration is not None:
            o.append(f"ice.concentration={self.concentration!r}")
        if self.thickness is not None:
            o.append(f"ice.thickness={self.thickness!r}")
        return o


def read_towing_csv(path: str | Path) -> list[TowingRow]:
    """Read and validate a towing CSV; raises :class:`ScenarioError` naming file, row, column."""
    path = Path(path)
    if not path.exists():
        raise ScenarioError([f"{path}: no such towing data file"])
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines()
                 if ln.strip() and not ln.lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError([f"{path}: cannot read the file: {e}"]) from None
    reader = csv.DictReader(lines, skipinitialspace=True)
    cols = [c.strip() for c in (reader.fieldnames or [])]
    probs = []
    missing = [c for c in REQUIRED if c not in cols]
    unknown = [c for c in cols if c not in REQUIRED + OPTIONAL]
    if missing:
        probs.append(f"{path}: missing column(s) {', '.join(missing)} (required: "
                     f"{', '.join(REQUIRED)}; optional: {', '.join(OPTIONAL)})")
    if unknown:
        probs.append(f"{path}: unknown column(s) {', '.join(unknown)} (allowed: "
                     f"{', '.join(REQUIRED + OPTIONAL)})")
    if probs:
        raise ScenarioError(probs)
    rows = []
    for n, raw in enumerate(reader, start=1):
        rec = {k.strip(): (v or "").strip() for k, v in raw.items() if k is not None}
        where = f"{path}: row {n} ({rec.get('experiment', '?')})"
        vals = {}
        for c in REQUIRED[1:] + OPTIONAL:
            s = rec.get(c, "")
            if s == "":
                if c in REQUIRED:
                    probs.append(f"{where}: column {c} is empty")
                vals[c] = None
                continue
            try:
                x = float(s)
            except ValueError:
                probs.append(f"{where}: column {c} = {s!r} is not a number")
                vals[c] = None
                continue
            if not math.isfinite(x):
                probs.append(f"{where}: column {c} = {s!r} must be finite")
            elif c in _RANGES:
                lo, hi, lo_open = _RANGES[c]
                if x > hi or x < lo or (lo_open and x == lo):
                    probs.append(f"{where}: column {c} = {x:g} is out of range "
                                 f"{'(' if lo_open else '['}{lo:g}, {hi:g}]")
            elif c.endswith("_std") and x < 0:
                probs.append(f"{where}: column {c} = {x:g} must be >= 0")
            vals[c] = x
        if not rec.get("experiment"):
            probs.append(f"{where}: column experiment is empty")
        rows.append(TowingRow(
            experiment=rec.get("experiment", ""), speed=vals["speed"] or 0.0,
            heading_deg=vals["heading_deg"] if vals["heading_deg"] is not None else 0.0,
            mean=tuple(vals[f"{c}_mean"] or 0.0 for c in COMPONENTS),
            std=tuple(vals[f"{c}_std"] if vals[f"{c}_std"] is not None else math.nan
                      for c in COMPONENTS),
            concentration=vals["concentration"], thickness=vals["thickness"]))
    if not rows and not probs:
        probs.append(f"{path}: no data rows")
    if probs:
        raise ScenarioError(probs)
    return rows


def write_towing_csv(path: str | Path, rows: list[TowingRow], comment: str = "") -> Path:
    """Write rows in the towing CSV format (optional columns written when any row has them)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = list(REQUIRED)
    if any(r.concentration is not None for r in rows):
        cols.append("concentration")
    if any(r.thickness is not None for r in rows):
        cols.append("thickness")
    if any(np.isfinite(r.std).any() for r in rows):
        cols += ["X_std", "Y_std", "N_std"]

    def fmt(x):
        return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.6g}"

    with path.open("w", encoding="utf-8", newline="") as f:
        for line in comment.splitlines():
            f.write(f"# {line}\n")
        w = csv.writer(f, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            d = {"experiment": r.experiment, "speed": r.speed, "heading_deg": r.heading_deg,
                 "concentration": r.concentration, "thickness": r.thickness}
            for i, c in enumerate(COMPONENTS):
                d[f"{c}_mean"] = r.mean[i]
                d[f"{c}_std"] = r.std[i]
            w.writerow([d[c] if c == "experiment" else fmt(d[c]) for c in cols])
    return path


@dataclass(frozen=True)
class FitKey:
    """A fitted scenario key with its start value and bounds."""

    key: str
    x0: float
    lo: float
    hi: float


def _key_value(sc: Scenario, key: str):
    d = scenario_to_dict(sc)
    for part in key.split("."):
        if not isinstance(d, dict) or part not in d:
            return None
        d = d[part]
    if isinstance(d, dict) and set(d) == {"static", "dynamic"} and d["static"] == d["dynamic"]:
        d = d["dynamic"]  # a friction pair fitted as one coefficient
    return d


def _key_range(key: str) -> tuple[float | None, float | None]:
    import dataclasses

    from icetank import scenario as S

    cls = S.Scenario
    parts = key.split(".")
    for i, part in enumerate(parts):
        fmap = {f.name: f for f in dataclasses.fields(cls)}
        if part not in fmap:
            return None, None
        f = fmap[part]
        if i == len(parts) - 1:
            return f.metadata.get("lo"), f.metadata.get("hi")
        t = S._type_of(cls, f)
        if not S._is_dataclass_type(t):
            return None, None
        cls = t
    return None, None


def parse_fit_keys(sc: Scenario, specs: list[str] | None, source: str = "--fit") -> list[FitKey]:
    """``KEY`` or ``KEY=LO:HI`` -> :class:`FitKey` (start: the scenario's value).

    Default bounds: the key's allowed range narrowed to [x0 / 10, 10 x0] (x0 > 0).
    """
    specs = list(specs or DEFAULT_FIT_KEYS)
    out, probs = [], []
    for s in specs:
        key, _, rng = s.partition("=")
        key = key.strip()
        x0 = _key_value(sc, key)
        if x0 is None or isinstance(x0, (bool, str, list, tuple, dict)):
            probs.append(f"{source} {s}: {key!r} is not a scalar number in the scenario "
                         f"(e.g. {', '.join(DEFAULT_FIT_KEYS)}; icetank validate --keys lists "
                         "them)")
            continue
        x0 = float(x0)
        klo, khi = _key_range(key)
        klo = -math.inf if klo is None else float(klo)
        khi = math.inf if khi is None else float(khi)
        if rng:
            try:
                lo, hi = (float(v) for v in rng.split(":"))
            except ValueError:
                probs.append(f"{source} {s}: bounds must be LO:HI numbers (got {rng!r})")
                continue
        else:
            lo, hi = (x0 / 10.0, x0 * 10.0) if x0 > 0 else (klo, khi)
            lo, hi = max(lo, klo), min(hi, khi)
        if not (klo <= lo < hi <= khi) or not (math.isfinite(lo) and math.isfinite(hi)):
            probs.append(f"{source} {s}: bounds [{lo:g}, {hi:g}] must be finite, lo < hi, "
                         f"inside the key's range [{klo:g}, {khi:g}]")
            continue
        if not lo <= x0 <= hi:
            probs.append(f"{source} {s}: the start value {key} = {x0:g} lies outside the "
                         f"bounds [{lo:g}, {hi:g}]")
            continue
        out.append(FitKey(key, x0, lo, hi))
    if len({k.key for k in out}) != len(out):
        probs.append(f"{source}: a key is named twice")
    if probs:
        raise ScenarioError(probs)
    return out


# --------------------------------------------------------------------------------------------
# Running the towing tests
# --------------------------------------------------------------------------------------------


_ENGINES: dict = {}


def _engine(work_dir: str | Path | None, scheduler: str | None, n_workers: int | None):
    """The sweep engine for this work folder and cluster (kept open between trial points)."""
    import tempfile

    from icetank.sweep import Engine

    key = (str(work_dir) if work_dir else None, scheduler, n_workers)
    if key not in _ENGINES:
        d = Path(work_dir) if work_dir else Path(tempfile.mkdtemp(prefix="icetank-calibrate-"))
        _ENGINES[key] = Engine(d, workers=n_workers, scheduler=scheduler, progress=False)
    return _ENGINES[key]


def close_clients() -> None:
    """Close the sweep engines (and their Dask clients and local clusters) opened here."""
    for eng in list(_ENGINES.values()):
        eng.close()
    _ENGINES.clear()


def run_batch(tasks: list[tuple[str, tuple[str, ...]]], scheduler: str | None = None,
              n_workers: int | None = None, work_dir: str | Path | None = None
              ) -> list[list[float]]:
    """Run towing tasks ``(scenario_path, overrides)`` in parallel; their mean loads, in order.

    The runs go through the sweep engine (:class:`icetank.sweep.Engine`): on the Dask cluster at
    ``scheduler``, else on a LocalCluster of ``n_workers`` processes (default one per core);
    ``scheduler="serial"`` runs them here one after the other. Each case's record and results
    file are kept under ``work_dir/runs`` (a temporary folder by default), so a second
    calibration with the same folder skips the runs already made.
    """
    from icetank.sweep import make_case

    if scheduler == "serial":
        scheduler, n_workers = None, 0
    eng = _engine(work_dir, scheduler, n_workers)
    cases = [make_case("tow", p, tuple(o) + ("run.snapshot_interval=0.0",)) for p, o in tasks]
    records, _counts = eng.run(cases, desc="towing runs")
    out = []
    for c in cases:
        rec = records.get(c.key, {})
        m = rec.get("summary", {}).get("mean_tau_ice_b") if rec.get("status") == "complete" \
            else None
        out.append([float(v) for v in m] if m is not None else [math.nan] * 3)
    return out


def model_means(sc: Scenario, rows: list[TowingRow], seeds: list[int],
                values: dict[str, float] | None = None, scheduler: str | None = None,
                n_workers: int | None = None, work_dir: str | Path | None = None) -> np.ndarray:
    """Model mean loads per row and seed at the given key values: array (rows, seeds, 3)."""
    extra = [f"{k}={v!r}" for k, v in (values or {}).items()]
    tasks = [(sc.path, tuple(sc.overrides) + tuple(r.overrides()) + (f"ice.seed={s}",)
              + tuple(extra)) for r in rows for s in seeds]
    out = run_batch(tasks, scheduler, n_workers, work_dir=work_dir)
    return np.asarray(out, dtype=float).reshape(len(rows), len(seeds), 3)


def synthesize_rows(sc: Scenario, rows: list[TowingRow], seeds: list[int],
                    values: dict[str, float] | None = None, scheduler: str | None = None,
                    n_workers: int | None = None, work_dir: str | Path | None = None
                    ) -> list[TowingRow]:
    """Towing data made by the model itself (seed-mean loads at ``values``), for
    identifiability tests and the shipped example CSV; the rows' own loads are replaced."""
    import dataclasses

    m = model_means(sc, rows, seeds, values, scheduler, n_workers, work_dir).mean(1)
    return [dataclasses.replace(r, mean=tuple(float(v) for v in m[j]))
            for j, r in enumerate(rows)]


# --------------------------------------------------------------------------------------------
# The fit
# --------------------------------------------------------------------------------------------


@dataclass
class CalibrationResult:
    """Fitted values, their standard errors, the residuals and the model at start and optimum."""

    keys: list[FitKey]
    x: np.ndarray
    stderr: np.ndarray
    stderr_seeds: np.ndarray
    rows: list[TowingRow]
    seeds: list[int]
    components: list[int]
    scale: np.ndarray
    model_start: np.ndarray  # (rows, seeds, 3)
    model_fit: np.ndarray  # (rows, seeds, 3)
    cost_start: float
    cost: float
    nfev: int
    runs: int
    message: str
    history: list = field(default_factory=list)

    @property
    def values(self) -> dict[str, float]:
        return {k.key: float(v) for k, v in zip(self.keys, self.x)}

    def residuals(self) -> np.ndarray:
        """Model (seed mean) minus data per row and component, N / N m: (rows, 3)."""
        data = np.array([r.mean for r in self.rows])
        return self.model_fit.mean(1) - data

    def summary(self) -> dict:
        res = self.residuals()
        return {
            "fitted": {k.key: {"value": float(v), "stderr": float(e),
                               "stderr_seeds": float(es), "start": k.x0,
                               "bounds": [k.lo, k.hi]}
                       for k, v, e, es in zip(self.keys, self.x, self.stderr,
                                              self.stderr_seeds)},
            "seeds": list(self.seeds),
            "components": [COMPONENTS[c] for c in self.components],
            "scale": {COMPONENTS[c]: float(self.scale[c]) for c in self.components},
            "cost_start": self.cost_start, "cost": self.cost, "nfev": self.nfev,
            "runs": self.runs, "message": self.message,
            "residuals": [
                {"experiment": r.experiment, "speed": r.speed, "heading_deg": r.heading_deg,
                 **{f"{c}_data": r.mean[i] for i, c in enumerate(COMPONENTS)},
                 **{f"{c}_model": float(self.model_fit[j, :, i].mean())
                    for i, c in enumerate(COMPONENTS)},
                 **{f"{c}_model_seed_std": float(self.model_fit[j, :, i].std())
                    for i, c in enumerate(COMPONENTS)},
                 **{f"{c}_residual": float(res[j, i]) for i, c in enumerate(COMPONENTS)}}
                for j, r in enumerate(self.rows)],
        }


def calibrate(sc: Scenario, rows: list[TowingRow], keys: list[FitKey], seeds: list[int],
              scheduler: str | None = None, n_workers: int | None = None,
              rel_step: float = 0.05, xtol: float = 1e-3, max_nfev: int = 30,
              log=None, work_dir: str | Path | None = None) -> CalibrationResult:
    """Fit ``keys`` to ``rows`` by bounded least squares over the seed-averaged mean loads.

    Parameters
    ----------
    rel_step : float
        Finite-difference step of the Jacobian relative to the bound width (a step much smaller
        than the seed noise would differentiate noise).
    xtol : float
        Stop when a step changes the keys by less than this, relative.
    max_nfev : int
        Most objective evaluations (each is rows x seeds towing runs).
    work_dir : path or None
        The sweep engine's folder (records and results of every run; reused on a rerun).
    """
    from scipy.optimize import least_squares

    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    data = np.array([r.mean for r in rows], dtype=float)
    rms = np.sqrt((data**2).mean(0))
    comps = [c for c in range(3) if rms[c] > 0]
    if not comps:
        raise ScenarioError(["towing data: every mean load is zero; nothing to fit"])
    scale = np.where(rms > 0, rms, 1.0)
    lo = np.array([k.lo for k in keys])
    hi = np.array([k.hi for k in keys])
    cache: dict[tuple, np.ndarray] = {}
    runs = [0]
    history = []

    def evaluate(points: list[np.ndarray]) -> list[np.ndarray]:
        todo = [p for p in points if tuple(np.round(p, 12)) not in cache]
        todo = list({tuple(np.round(p, 12)): p for p in todo}.values())
        if todo:
            tasks = []
            for p in todo:
                vals = {k.key: float(v) for k, v in zip(keys, p)}
                extra = tuple(f"{k}={v!r}" for k, v in vals.items())
                tasks += [(sc.path, tuple(sc.overrides) + tuple(r.overrides())
                           + (f"ice.seed={s}",) + extra) for r in rows for s in seeds]
            out = np.asarray(run_batch(tasks, scheduler, n_workers, work_dir=work_dir),
                             dtype=float)
            runs[0] += len(tasks)
            out = out.reshape(len(todo), len(rows), len(seeds), 3)
            for p, m in zip(todo, out):
                if not np.all(np.isfinite(m)):
                    at = dict(zip([k.key for k in keys], p.tolist()))
                    raise RuntimeError(f"calibrate: a towing run did not complete at {at}")
                cache[tuple(np.round(p, 12))] = m
                history.append((p.copy(), m.mean(1)))
        return [cache[tuple(np.round(p, 12))] for p in points]

    def resid(m: np.ndarray) -> np.ndarray:
        return ((m.mean(1) - data) / scale)[:, comps].ravel()

    def fun(x):
        r = resid(evaluate([x])[0])
        log(f"  {', '.join(f'{k.key}={v:.5g}' for k, v in zip(keys, x))}: "
            f"cost {0.5 * float(r @ r):.5g}")
        return r

    def steps(x):
        h = rel_step * (hi - lo)
        # step inward at an upper bound
        return np.where(x + h <= hi, h, -h)

    def jac(x):
        h = steps(x)
        pts = [x] + [x + np.eye(len(x))[i] * h[i] for i in range(len(x))]
        ms = evaluate(pts)
        r0 = resid(ms[0])
        return np.column_stack([(resid(m) - r0) / h[i] for i, m in enumerate(ms[1:])])

    x0 = np.array([k.x0 for k in keys])
    log(f"calibrate: {len(keys)} key(s), {len(rows)} rows x {len(seeds)} seeds = "
        f"{len(rows) * len(seeds)} towing runs per trial point")
    r_start = fun(x0)
    sol = least_squares(fun, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale=hi - lo,
                        xtol=xtol, ftol=1e-6, gtol=1e-8, max_nfev=max_nfev)
    J = jac(sol.x)
    m = len(sol.fun)
    p = len(sol.x)
    sse = float(sol.fun @ sol.fun)
    s2 = sse / (m - p) if m > p else math.nan
    m_fit = evaluate([sol.x])[0]
    # seed noise of each residual: the standard error of the seed mean, scaled like the residual
    sig = (m_fit.std(1, ddof=1) / math.sqrt(len(seeds)) if len(seeds) > 1
           else np.full((len(rows), 3), math.nan)) / scale
    sig = sig[:, comps].ravel()
    try:
        JtJ_inv = np.linalg.inv(J.T @ J)
        stderr = np.sqrt(np.clip(np.diag(s2 * JtJ_inv), 0.0, None))
        A = JtJ_inv @ J.T  # the linearised map from residual perturbations to key changes
        stderr_seeds = np.sqrt(np.clip(np.diag(A @ np.diag(sig**2) @ A.T), 0.0, None))
    except np.linalg.LinAlgError:
        stderr = np.full(p, math.inf)  # a key the data do not constrain
        stderr_seeds = np.full(p, math.inf)
    return CalibrationResult(
        keys=keys, x=sol.x, stderr=stderr, stderr_seeds=stderr_seeds, rows=rows,
        seeds=list(seeds), components=comps,
        scale=scale, model_start=evaluate([x0])[0], model_fit=m_fit,
        cost_start=0.5 * float(r_start @ r_start), cost=float(sol.cost), nfev=int(sol.nfev),
        runs=runs[0], message=str(sol.message), history=history)


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------


def plot_model_vs_data(rows: list[TowingRow], model: dict[str, np.ndarray],
                       path: str | Path | None = None, empirical: np.ndarray | None = None,
                       empirical_label: str = "empirical", title: str = "",
                       data_label: str = "data", linthresh: float | None = None):
    """One panel per load component: data (with std bars when given), model curves, empirical.

    Parameters
    ----------
    rows : list of TowingRow
        The data (plotted as points with the ``*_std`` as error bars).
    model : dict
        label -> array (rows, seeds, 3) or (rows, 3) of model mean loads [N, N, N m]; with
        seeds, the bars are the seed-to-seed spread.
    empirical : (rows, 3) array or None
        An empirical estimate per row (NaN where it has none).
    linthresh : float or None
        With a value, a symmetric-log y axis, linear within +-linthresh (N, N m): for series of
        very different magnitude.
    """
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg",
                                                "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{r.experiment}\n{r.speed:g}\n{r.heading_deg:g}" for r in rows]
    x = np.arange(len(rows))
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.6), constrained_layout=True)
    data = np.array([r.mean for r in rows]) if rows else None
    std = np.array([r.std for r in rows]) if rows else None
    n_series = len(model) + 1 + (empirical is not None)
    w = 0.8 / n_series
    for i, ax in enumerate(axs):
        k = 0
        if data is not None and np.isfinite(data[:, i]).any():
            yerr = std[:, i] if np.isfinite(std[:, i]).any() else None
            ax.errorbar(x + (k - (n_series - 1) / 2) * w, data[:, i], yerr=yerr, fmt="ko",
                        ms=5, capsize=3, label=data_label)
        k += 1
        for j, (lab, m) in enumerate(model.items()):
            m = np.asarray(m, dtype=float)
            mean = m.mean(1)[:, i] if m.ndim == 3 else m[:, i]
            err = m.std(1)[:, i] if m.ndim == 3 and m.shape[1] > 1 else None
            ax.errorbar(x + (k - (n_series - 1) / 2) * w, mean, yerr=err, fmt="s", ms=5,
                        capsize=3, color=f"C{j}", label=lab)
            k += 1
        if empirical is not None:
            ax.plot(x + (k - (n_series - 1) / 2) * w, np.asarray(empirical)[:, i], "^",
                    color="C3", ms=6, label=empirical_label)
        ax.axhline(0.0, color="0.6", lw=0.6)
        if linthresh:
            ax.set_yscale("symlog", linthresh=linthresh)
        ax.margins(y=0.08)
        ax.set_xticks(x)
        ax.set_xticklabels(labels, fontsize=7)
        ax.set_xlabel("experiment / speed [m/s] / oblique angle [deg]", fontsize=8)
        ax.set_ylabel(f"mean ice load {COMPONENTS[i]} on the vessel in {{b}} [{UNITS[i]}]")
        ax.grid(alpha=0.3)
    handles, names = axs[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=len(names), fontsize=8)
    if title:
        fig.suptitle(title)
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path
    return fig


def write_calibration(sc: Scenario, result: CalibrationResult, out: str | Path) -> dict:
    """Write ``out`` (the calibrated scenario TOML), ``out.json`` (fitted values, standard
    errors, residuals per row) and ``out.png`` (model against data); returns the summary."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cal = load_scenario(sc.path, list(sc.overrides) + [f"{k}={v!r}"
                                                       for k, v in result.values.items()])
    lines = [f"# Calibrated by icetank calibrate from {sc.path}"
             + (f" with {' '.join(sc.overrides)}" if sc.overrides else "")]
    for k, e, es in zip(result.keys, result.stderr, result.stderr_seeds):
        lines.append(f"#   {k.key} = {result.values[k.key]:.6g} +- {e:.2g} (misfit), +- "
                     f"{es:.2g} (seeds) (start {k.x0:g}, bounds [{k.lo:g}, {k.hi:g}])")
    lines.append(f"#   {len(result.rows)} towing rows x seeds {result.seeds}; cost "
                 f"{result.cost_start:.4g} -> {result.cost:.4g}")
    out.write_text("\n".join(lines) + "\n" + cal.to_toml(), encoding="utf-8")
    summary = result.summary()
    summary["scenario"] = str(out)
    jpath = out.with_suffix(".json")
    jpath.write_text(json.dumps(summary, indent=1), encoding="utf-8")
    fig = plot_model_vs_data(
        result.rows, {"model at the start (bars: seed spread)": result.model_start,
                      "model calibrated (bars: seed spread)": result.model_fit},
        out.with_suffix(".png"),
        title="calibration: " + ", ".join(f"{k} = {v:.4g}" for k, v in result.values.items()))
    summary["results"] = str(jpath)
    summary["figure"] = str(fig)
    return summary
