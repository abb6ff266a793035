"""The closed loop (Algorithm 1) on a small ice field: frames, physics, partial results."""

from __future__ import annotations

import numpy as np
import pytest

from icetank.closed_loop import ClosedLoop, run_dp
from icetank.results import read_results
from icetank.scenario import load_scenario

from .conftest import DATA, SMALL_DP


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    sc = load_scenario(DATA / "case1.toml", SMALL_DP)
    out = tmp_path_factory.mktemp("dp") / "small.nc"
    summary, status = run_dp(sc, out=str(out), progress=False)
    return sc, summary, status, read_results(out)


def test_run_completes_with_summary(small_run):
    sc, summary, status, ds = small_run
    assert status == "complete" and ds.attrs["status"] == "complete"
    for k in ("rms_pos_err_n", "max_pos_err_n", "rms_heading_err_deg", "max_heading_err_deg",
              "mean_thrust_utilization", "Q_final", "realtime_factor"):
        assert np.isfinite(summary[k]), k
    assert ds.attrs["stopped_at_s"] == pytest.approx(sc.run.duration)
    assert len(ds["time"]) == round(sc.run.duration / sc.control.period)


def test_frames_eq3_and_body_velocity(small_run):
    """eta_n = eta_t - eta_id (eq. 3) and nu_b = R(psi)^T (eta_t_dot - eta_id_dot), logged."""
    _, _, _, ds = small_run
    eta_t, eta_id, eta_n = (ds[k].values for k in ("eta_t", "eta_id_t", "eta_n"))
    d = eta_t - eta_id
    d[:, 2] = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(eta_n, d, atol=1e-12)  # round-off of one subtraction
    sc = load_scenario(DATA / "case1.toml", SMALL_DP)
    v_id = sc.drift.max_speed  # linear drift along +x_t
    psi = eta_n[:, 2]
    dv = ds["eta_t_dot"].values[:, :2] - np.array([v_id, 0.0])
    u = np.cos(psi) * dv[:, 0] + np.sin(psi) * dv[:, 1]
    v = -np.sin(psi) * dv[:, 0] + np.cos(psi) * dv[:, 1]
    np.testing.assert_allclose(ds["nu_b"].values[:, 0], u, atol=1e-12)
    np.testing.assert_allclose(ds["nu_b"].values[:, 1], v, atol=1e-12)


def test_vessel_tracks_the_drifting_frame(small_run):
    """The vessel moves 1.2 m through the tank with {n} and stays near its setpoint.

    Bound: 0.25 m (model scale, 7.5 m full scale) over a 12 s start in 50 % ice with the
    Table 6 gains; the reference filter starts at rest, so the lag at 0.1 m/s drift is the
    dominant part of the error.
    """
    _, summary, _, ds = small_run
    x = ds["eta_t"].values[:, 0]
    assert x[-1] - x[0] == pytest.approx(1.2, abs=0.3)
    assert summary["max_pos_err_n"] < 0.25
    assert summary["max_heading_err_deg"] < 5.0


def test_no_floe_inside_the_hull(small_run):
    """No floe centroid lies inside the hull waterline at any snapshot (no tunnelling)."""
    from matplotlib.path import Path as MPath

    from icetank.build import build_hull

    _, _, _, ds = small_run
    sc = load_scenario(DATA / "case1.toml", SMALL_DP)
    hull = build_hull(sc)
    times = ds["time"].values
    for k, ts in enumerate(ds["snapshot_time"].values):
        i = int(np.argmin(np.abs(times - ts)))
        eta = ds["eta_t"].values[max(i - 1, 0)] if ts > 0 else np.array(sc.drift.eta0_t)
        poly = MPath(hull.polygon_t(eta))
        n = int(ds["snapshot_floe_count"].values[k])
        pos = ds["floe_position_t"].values[k, :n].astype(float)
        assert not poly.contains_points(pos).any()


def test_interrupt_keeps_partial_results(tmp_path, monkeypatch):
    sc = load_scenario(DATA / "case1.toml", SMALL_DP + ["run.duration=2.0"])
    loop = ClosedLoop(sc)
    calls = {"n": 0}
    real = loop.tank.advance

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] == 15:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(loop.tank, "advance", flaky)
    ds, summary, status = loop.run(progress=False)
    assert status == "interrupted" and ds.attrs["status"] == "interrupted"
    assert len(ds["time"]) == 14
    assert ds.attrs["stopped_at_s"] == pytest.approx(14 * sc.control.period)
    assert "interrupted" in ds.attrs["message"]


def test_solver_failure_keeps_partial_results(tmp_path, monkeypatch):
    from taichi_ice.runtime import SolverDivergedError

    sc = load_scenario(DATA / "case1.toml", SMALL_DP + ["run.duration=1.0"])
    loop = ClosedLoop(sc)
    real = loop.tank.advance
    calls = {"n": 0}

    def diverging(*a, **k):
        calls["n"] += 1
        if calls["n"] == 6:
            raise SolverDivergedError("velocity is NaN", t=0.3)
        return real(*a, **k)

    monkeypatch.setattr(loop.tank, "advance", diverging)
    ds, summary, status = loop.run(progress=False)
    assert status == "failed" and summary["status"] == "failed"
    assert len(ds["time"]) == 5
    assert "SolverDivergedError" in ds.attrs["message"]


def test_same_scenario_same_result():
    """Same scenario and seeds on the same backend: bit-identical closed-loop signals (users
    compare controllers on the same ice)."""
    sc = load_scenario(DATA / "case1.toml", SMALL_DP + ["run.duration=1.5"])
    runs = []
    for _ in range(2):
        loop = ClosedLoop(sc)
        try:
            ds, _, _ = loop.run(progress=False)
        finally:
            loop.close()
        runs.append(ds)
    for k in ("eta_t", "tau_ice_b", "tau_b", "xhat", "floe_position_t"):
        np.testing.assert_array_equal(runs[0][k].values, runs[1][k].values)


def test_a_continued_run_shows_its_own_progress(capsys):
    """``run`` called again on the same loop continues from where the first run stopped: the
    progress bar counts that run's simulated time (it once crashed at its last update, past
    its total, and lost the run) and the real-time factor is that run's."""
    sc = load_scenario(DATA / "case1.toml", SMALL_DP + ["run.duration=1.0"])
    loop = ClosedLoop(sc)
    try:
        loop.run(progress=False)
        t1 = loop.t
        ds, summary, status = loop.run(duration=1.0, progress=True)
    finally:
        loop.close()
    assert status == "complete"
    assert ds["time"].values[0] == pytest.approx(t1 + sc.control.period)
    assert ds["time"].values[-1] == pytest.approx(t1 + 1.0)
    # simulated seconds of this run per wall second of this run
    assert summary["realtime_factor"] == pytest.approx(1.0 / summary["wall_s"], rel=1e-6)
    assert "1.0/1.0 s sim" in capsys.readouterr().err
    # the wall time split is this run's too: the plant, the control application and the rest
    # (whatever is left, so the three add up to the wall time up to rounding), each counting
    # this run's periods only (the loop's totals also hold the first run's)
    split = [summary[k] for k in ("wall_plant_s", "wall_control_s", "wall_other_s")]
    assert all(x >= 0.0 for x in split)
    assert sum(split) == pytest.approx(summary["wall_s"], rel=1e-9)
    assert 0.0 < summary["wall_plant_s"] <= summary["wall_s"]
    assert 0.0 < summary["wall_control_s"] <= summary["wall_s"]
    assert loop.wall_plant > summary["wall_plant_s"]
    assert loop.wall_control > summary["wall_control_s"]


def test_a_run_with_the_pipeline_choice_reports_its_launches_and_result():
    """With ``solver.cpu_pipeline_auto`` the summary (and the results file's attributes)
    says how many launches went to each step kernel; every period is one launch, and the
    results are those of the one-thread run bit for bit."""
    import taichi_ice

    if taichi_ice.runtime.cpu_threads() < 2:
        pytest.skip("the pipelined step needs two threads in Taichi's pool")
    base = SMALL_DP + ["run.duration=2.5"]
    runs = {}
    for auto in (False, True):
        extra = ["solver.cpu_pipeline=true", "solver.cpu_pipeline_auto=true"] if auto else []
        loop = ClosedLoop(load_scenario(DATA / "case1.toml", base + extra))
        try:
            runs[auto] = loop.run(progress=False)
        finally:
            loop.close()
    (ds0, sum0, _), (ds1, sum1, _) = runs[False], runs[True]
    assert "pipelined_launches" not in sum0
    n_periods = ds1.sizes["time"]
    assert sum1["pipelined_launches"] + sum1["one_thread_launches"] == n_periods == 50
    # the first check runs the one-thread kernel: after at most 40 + 3 pipelined launches
    # (settling, timed), at least one untimed and 3 timed ones
    assert sum1["one_thread_launches"] >= 4
    assert ds1.attrs["summary_pipelined_launches"] == sum1["pipelined_launches"]
    for k in ds0.data_vars:
        if ds0[k].dtype.kind == "f":
            assert np.array_equal(ds0[k].values, ds1[k].values, equal_nan=True), k


def test_drift_path_leaving_the_tank_is_a_clear_error():
    from icetank.scenario import ScenarioError

    sc = load_scenario(DATA / "case1.toml", ["tank.length=50.0"])  # ellipse reaches x = 55.5
    with pytest.raises(ScenarioError, match=r"drift.*out of the tank.*drift\.a"):
        ClosedLoop(sc)
