"""`icetank tow` on a small basin: the JSON contract and physical checks on its results."""

from __future__ import annotations

import json

import numpy as np
import pytest

from icetank.cli import main
from icetank.results import read_results
from icetank.scenario import load_scenario

from .conftest import DATA, SMALL_TOW


@pytest.fixture(scope="module")
def tow(tmp_path_factory):
    out = tmp_path_factory.mktemp("tow") / "tow.nc"
    args = ["tow", str(DATA / "exp4100.toml"), "--speed", "0.2", "--heading-deg", "180",
            "--duration", "8", "--json", "--no-progress", "--out", str(out)]
    for s in SMALL_TOW:
        args += ["--set", s]
    return args, out


def test_tow_json_and_results(tow, capsys):
    args, out = tow
    assert main(args) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    d = json.loads(last)
    for k in ("mean_tau_ice_b", "std_tau_ice_b", "max_abs_tau_ice_b"):
        assert len(d[k]) == 3 and all(np.isfinite(d[k]))
    assert d["floes_end"] >= d["floes_start"] > 100  # breaking only adds floes
    assert d["realtime_factor"] > 0
    ds = read_results(out)
    assert ds.attrs["status"] == "complete"
    # the carriage moved the vessel 0.2 m/s * 8 s = 1.6 m along +x_t, heading 0 (psi_r = 180)
    x = ds["eta_t"].values[:, 0]
    assert x[-1] - 5.0 == pytest.approx(1.6, abs=1e-6)
    np.testing.assert_allclose(ds["eta_t"].values[:, 2], 0.0, atol=1e-12)
    # the ice resists the motion: the mean surge ice load on the vessel is negative (astern)
    assert d["mean_tau_ice_b"][0] < 0
    # its size: the momentum flux of the ice the hull sweeps aside, rho_i h c B v^2 (the
    # floes are brought to about the vessel's speed): 0.85 N here. Friction, breaking and
    # accumulation add to it, pushing aside at an angle takes from it: a factor 3 either way
    # (measured 0.82 N).
    sc = load_scenario(DATA / "exp4100.toml", SMALL_TOW)
    flux = sc.ice.density * sc.ice.thickness * sc.ice.concentration * sc.vessel.beam * 0.2**2
    assert flux / 3 < -d["mean_tau_ice_b"][0] < 3 * flux
    # the statistics printed are those of the logged period means
    x = ds["tau_ice_b"].values
    np.testing.assert_allclose(d["mean_tau_ice_b"], x.mean(0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d["std_tau_ice_b"], x.std(0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d["max_abs_tau_ice_b"], np.abs(x).max(0), rtol=1e-12)
    # ice loads are intermittent contact loads: the spread exceeds the mean in every DOF
    # (measured std/|mean| = 4, 8, 6) and the peaks stand several std above it (7-8 std)
    std, mean, peak = (np.asarray(d[k]) for k in ("std_tau_ice_b", "mean_tau_ice_b",
                                                    "max_abs_tau_ice_b"))
    assert np.all(std > np.abs(mean))
    assert np.all(peak > 3 * std)
    # head-on (psi_r = 180 deg) the sway load has no preferred side: |mean| < std / 2
    assert abs(mean[1]) < 0.5 * std[1]
    # snapshots every 2 s, floe counts recorded
    assert ds.sizes["snapshot"] >= 4
    assert int(ds["floe_count"].values[-1]) == d["floes_end"]


def test_tow_bad_override_exits_2(capsys):
    rc = main(["tow", str(DATA / "exp4100.toml"), "--speed", "-1", "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "run.speed" in err and "-1" in err


def test_tow_past_the_tank_end_is_a_clear_error(capsys):
    rc = main(["tow", str(DATA / "exp4100.toml"), "--speed", "1.0", "--duration", "100",
               "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "run.speed" in err and "tank.length" in err
