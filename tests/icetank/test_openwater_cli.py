"""`icetank openwater`: the whole stack on the control plant model, both suites, both observers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from icetank.build import make_observer
from icetank.cli import main
from icetank.results import read_results
from icetank.scenario import parse_scenario
from tests.dp.test_openwater import replay_observer

from .conftest import DATA

KEYS = ("rms_pos_err_n", "max_pos_err_n", "rms_heading_err_deg", "max_heading_err_deg",
        "mean_thrust_utilization", "Q_final")


@pytest.mark.parametrize("observer", ["passive", "kalman"])
@pytest.mark.parametrize("suite", [1, 2])
def test_holds_station_against_bias(tmp_path, capsys, suite, observer):
    """Against a 20 N / 10 N / 5 N m bias with the paper's noise the vessel stays within
    0.5 m (model scale; the bias alone would push it 20 N / 75 N s/m ... without control) and
    the bias estimate ends within 3 N of the truth (noise-driven spread of the estimate)."""
    out = tmp_path / "ow.nc"
    rc = main(["openwater", str(DATA / "case1.toml"), "--suite", str(suite), "--observer",
               observer, "--duration", "300", "--json", "--no-progress", "--out", str(out),
               "--set", "disturbance.bias_n=[20.0,10.0,5.0]"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(KEYS) <= set(d)
    assert d["max_pos_err_n"] < 0.5 and d["max_heading_err_deg"] < 2.0
    ds = read_results(out)
    b = ds["xhat"].values[-400:, 6:8].mean(0)
    np.testing.assert_allclose(b, [20.0, 10.0], atol=3.0)
    # the chosen suite and observer took effect: replaying the file's measurements and
    # commanded thrust through that observer reproduces the controlling estimate, and through
    # the other kind (or the other suite) it does not
    sc = parse_scenario(ds.attrs["scenario_toml"])
    assert (sc.control.suite, sc.control.observer) == (suite, observer)
    log = {k: ds[k].values for k in ("y", "tau_alloc_b", "eta_n", "nu_b")}
    log["t"] = ds["time"].values
    other = {"passive": "kalman", "kalman": "passive"}[observer]
    for s_, kind, same in ((suite, observer, True), (suite, other, False),
                           (3 - suite, observer, False)):
        xh = replay_observer(make_observer(sc, s_, kind), log, sc.control.period)
        dev = np.abs(xh - ds["xhat"].values).max()
        assert (dev < 1e-9) if same else (dev > 1e-4), (s_, kind, dev)


def test_setpoint_change(tmp_path, capsys):
    """A 2 m x 1 m setpoint change is reached (within 5 cm after 300 s) without overshoot
    beyond 5 % of the step along the path (the reference filter shapes it)."""
    out = tmp_path / "sp.nc"
    rc = main(["openwater", str(DATA / "case1.toml"), "--suite", "2", "--duration", "300",
               "--json", "--no-progress", "--out", str(out),
               "--set", "control.setpoint=[2.0,1.0]"])
    assert rc == 0
    ds = read_results(out)
    eta = ds["eta_n"].values
    goal = np.array([2.0, 1.0])
    assert np.hypot(*(eta[-1, :2] - goal)) < 0.05
    along = eta[:, :2] @ goal / np.linalg.norm(goal)
    assert along.max() < np.linalg.norm(goal) * 1.05
