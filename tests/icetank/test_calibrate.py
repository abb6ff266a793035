"""``icetank calibrate``: the towing CSV, the fitted keys, the fit itself and identifiability."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import icetank.calibrate as cal
from icetank.calibrate import (
    TowingRow,
    calibrate,
    parse_fit_keys,
    read_towing_csv,
    synthesize_rows,
    write_towing_csv,
)
from icetank.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[2]
EXP4100 = ROOT / "data" / "dypic" / "exp4100.toml"

GOOD = """# a comment
experiment,speed,heading_deg,X_mean,Y_mean,N_mean,concentration,X_std
4100,0.047,170,-2.5,0.4,1.2,0.817,0.7
5100, 0.023, 180, -1.0, 0.0, 0.0, ,
"""


def test_read_csv_with_optional_columns(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text(GOOD)
    rows = read_towing_csv(p)
    assert [r.experiment for r in rows] == ["4100", "5100"]
    assert rows[0].mean == (-2.5, 0.4, 1.2) and rows[0].concentration == 0.817
    assert rows[0].std[0] == 0.7 and math.isnan(rows[0].std[1])
    assert rows[1].concentration is None and rows[1].thickness is None
    assert rows[0].overrides() == ["run.speed=0.047", "run.heading_deg=170.0",
                                   "ice.concentration=0.817"]


def test_csv_round_trip(tmp_path):
    rows = [TowingRow("a", 0.03, 175.0, (-1.5, 0.25, -0.125), thickness=0.03),
            TowingRow("b", 0.05, 180.0, (-2.0, 0.0, 0.0), std=(0.5, 0.1, 0.2))]
    back = read_towing_csv(write_towing_csv(tmp_path / "r.csv", rows, comment="made here"))
    assert [(r.experiment, r.speed, r.heading_deg, r.mean) for r in back] == \
        [(r.experiment, r.speed, r.heading_deg, r.mean) for r in rows]
    assert back[0].thickness == 0.03 and back[1].thickness is None
    assert back[1].std == (0.5, 0.1, 0.2)


@pytest.mark.parametrize("text, needle", [
    ("experiment,speed,X_mean,Y_mean,N_mean\na,0.1,1,2,3\n", "missing column(s) heading_deg"),
    ("experiment,speed,heading_deg,X_mean,Y_mean,N_mean,colour\na,0.1,180,1,2,3,red\n",
     "unknown column(s) colour"),
    ("experiment,speed,heading_deg,X_mean,Y_mean,N_mean\na,0.1,180,1,2,3\nb,12,180,1,2,3\n",
     "row 2 (b): column speed = 12 is out of range (0, 10]"),
    ("experiment,speed,heading_deg,X_mean,Y_mean,N_mean,concentration\na,0.1,180,1,2,3,1.2\n",
     "row 1 (a): column concentration = 1.2 is out of range [0, 0.95]"),
    ("experiment,speed,heading_deg,X_mean,Y_mean,N_mean\na,0.1,180,one,2,3\n",
     "column X_mean = 'one' is not a number"),
    ("experiment,speed,heading_deg,X_mean,Y_mean,N_mean\n", "no data rows"),
])
def test_bad_csv_names_file_row_column_and_range(tmp_path, text, needle):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ScenarioError) as e:
        read_towing_csv(p)
    msg = "\n".join(e.value.problems)
    assert needle in msg and str(p) in msg


def test_fit_keys_defaults_bounds_and_errors():
    sc = load_scenario(EXP4100)
    keys = parse_fit_keys(sc, None)
    assert [k.key for k in keys] == list(cal.DEFAULT_FIT_KEYS)
    lin = keys[0]
    assert (lin.x0, lin.lo, lin.hi) == (0.4, pytest.approx(0.04), pytest.approx(4.0))
    (k,) = parse_fit_keys(sc, ["friction.ice_vessel=0.05:0.3"])
    assert (k.x0, k.lo, k.hi) == (0.0976, 0.05, 0.3)
    for bad, needle in [(["water.drag"], "not a scalar number"),
                        (["water.linear_form_drag=1:2"], "outside the bounds"),
                        (["water.linear_form_drag=-1:2"], "inside the key's range [0, 100]"),
                        (["water.linear_form_drag=a:b"], "LO:HI")]:
        with pytest.raises(ScenarioError, match=None) as e:
            parse_fit_keys(sc, bad)
        assert needle in "\n".join(e.value.problems), (bad, e.value.problems)


# An analytic stand-in for the ice tank, swapped in at the run_batch seam: the mean load grows
# with the drag coefficient and the speed; each seed adds a fixed offset (common random numbers).
def _fake_batch(tasks, scheduler=None, n_workers=None, work_dir=None):
    out = []
    for _path, ovr in tasks:
        d = dict(o.split("=", 1) for o in ovr)
        c = float(d.get("water.linear_form_drag", 0.4))
        f = float(d.get("friction.ice_vessel", 0.0976))
        v = float(d["run.speed"])
        seed = int(d["ice.seed"])
        noise = 0.01 * ((seed * 7919) % 13 - 6)
        out.append([-(1.0 + 2.0 * c) * v * 10 + noise, 3.0 * f * v + noise, 0.5 * c + noise])
    return out


def test_fit_recovers_analytic_coefficients(monkeypatch):
    monkeypatch.setattr(cal, "run_batch", _fake_batch)
    sc = load_scenario(EXP4100)
    spec = [TowingRow(str(i), v, 180.0, (0, 0, 0)) for i, v in enumerate((0.02, 0.035, 0.05))]
    seeds = [1, 2, 3]
    truth = {"water.linear_form_drag": 0.8, "friction.ice_vessel": 0.15}
    rows = synthesize_rows(sc, spec, seeds, truth)
    keys = parse_fit_keys(sc, ["water.linear_form_drag", "friction.ice_vessel"])
    res = calibrate(sc, rows, keys, seeds, log=lambda m: None)
    # the stand-in is linear in the keys and the seed offsets cancel at the truth: the optimiser
    # lands on it to its step tolerance (xtol 1e-3 relative to the bound width)
    assert res.values["water.linear_form_drag"] == pytest.approx(0.8, abs=4e-3)
    assert res.values["friction.ice_vessel"] == pytest.approx(0.15, abs=4e-3)
    assert res.cost < 1e-6 * res.cost_start
    assert np.all(np.abs(res.residuals()) < 1e-3)
    s = res.summary()
    assert set(s["fitted"]) == set(truth) and len(s["residuals"]) == 3
    # seed noise: the stand-in's seed offsets over seeds 1, 2, 3 are -0.04, -0.02, 0 (std 0.02);
    # propagated, they give a finite, positive spread of each key
    assert np.all(np.isfinite(res.stderr_seeds)) and np.all(res.stderr_seeds > 0)


@pytest.mark.slow
def test_identifiability_through_the_cli(tmp_path):
    """Towing data made by the model itself at linear_form_drag = 0.8 (Table 1: 0.4), written to
    the CSV format; `icetank calibrate` from the default recovers it. Runs on a dask
    LocalCluster of two worker processes."""
    small = ["tank.length=20.0", "tank.width=8.0", "ice.concentration=0.7",
             "ice.floe_size.mean=0.5", "ice.floe_size.min=0.3", "ice.floe_size.max=0.8",
             "ice.floe_size.std=0.1", "run.start_x=5.0", "run.snapshot_interval=0.0",
             "run.duration=20.0", "ice.clear_zone=0.02"]
    sc = load_scenario(EXP4100, small)
    # two oblique tows (170 deg: all three components load), one at a lower concentration; at
    # 0.07-0.1 m/s (2 m of towing in 20 s) the floes' water drag, which the coefficient scales,
    # is a clear part of the load (0.4 -> 0.8: +16 to +20 % on every component, both seeds);
    # at 0.047 m/s the 20 s load is mostly the momentum given to the floes and the seeds'
    # scatter (+-15 %) hides the coefficient
    spec = [TowingRow("B", 0.1, 170.0, (0, 0, 0)),
            TowingRow("C", 0.07, 170.0, (0, 0, 0), concentration=0.6)]
    seeds = [4100, 4101]
    rows = synthesize_rows(sc, spec, seeds, {"water.linear_form_drag": 0.8}, scheduler="serial")
    csv = write_towing_csv(tmp_path / "made.csv", rows, comment="model-made at 0.8")
    out = tmp_path / "cal.toml"
    args = [sys.executable, "-m", "icetank.cli", "calibrate", str(EXP4100), "--data", str(csv),
            "--fit", "water.linear_form_drag", "--seeds", "2", "--workers", "2",
            "--out", str(out), "--json"]
    for o in small:
        args += ["--set", o]
    r = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads(r.stdout.strip().splitlines()[-1])
    fit = s["fitted"]["water.linear_form_drag"]
    # Tolerance 0.04 (5 %): the mean ice load changes by only ~3 % of its value between 0.4 and
    # 0.8 in these 20 s runs, and the seed-averaged objective wiggles on a scale of ~0.01 in the
    # coefficient (contacts switch as floes drift differently); 0.805 was measured
    assert fit["value"] == pytest.approx(0.8, abs=0.04), s
    assert s["cost"] < 0.05 * s["cost_start"]
    assert out.exists() and out.with_suffix(".png").exists() and out.with_suffix(".json").exists()
    back = load_scenario(out)  # the calibrated scenario is valid and carries the fitted value
    assert back.water.linear_form_drag == pytest.approx(fit["value"])
