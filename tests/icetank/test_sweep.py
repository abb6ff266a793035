"""``icetank sweep``: spec validation, case keys, the summary dataset, Dask against serial."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from icetank.cli import main
from icetank.scenario import ScenarioError
from icetank.sweep import (
    TIMING_KEYS,
    Engine,
    build_summary,
    execute_case,
    make_case,
    make_cases,
    parse_sweep,
    run_sweep,
)

from .conftest import DATA, SMALL_TOW

CASE1 = str(DATA / "case1.toml")
EXP = str(DATA / "exp4100.toml")


def _spec_text(scenario=EXP, command="tow", seeds="[1, 2]", fixed=None, grid=None):
    fixed = fixed if fixed is not None else {"run.duration": 4.0}
    grid = grid if grid is not None else {"ice.thickness": "[0.02, 0.03]"}
    lines = [f'scenario = "{scenario}"', f'command = "{command}"', f"seeds = {seeds}",
             "set = { " + ", ".join(f'"{k}" = {v}' for k, v in fixed.items()) + " }", "[grid]"]
    lines += [f'"{k}" = {v}' for k, v in grid.items()]
    return "\n".join(lines) + "\n"


# ---- validation -----------------------------------------------------------------------------


def test_spec_errors_name_file_key_and_range(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("seedz = 3\n" + _spec_text(command="towing"))
    with pytest.raises(ScenarioError) as e:
        parse_sweep(p.read_text(), str(p))
    text = str(e.value)
    assert f"{p}: command: value 'towing' is not allowed" in text
    assert "seedz: unknown key; did you mean 'seeds'?" in text
    # a grid value out of range: the sweep file, the grid key, the scenario key and its range
    p.write_text(_spec_text(grid={"ice.concentration": "[0.5, 0.99]"}))
    with pytest.raises(ScenarioError) as e:
        parse_sweep(p.read_text(), str(p))
    text = str(e.value)
    assert f"{p}: grid.'ice.concentration' = 0.99" in text
    assert "ice.concentration: value 0.99 is out of range: allowed [0, 0.95]" in text


def test_spec_scenario_path_relative_to_the_sweep_file(tmp_path):
    (tmp_path / "sc.toml").write_text(Path(EXP).read_text())
    spec = parse_sweep(_spec_text(scenario="sc.toml"), str(tmp_path / "sweep.toml"))
    assert Path(spec.scenario) == tmp_path / "sc.toml"
    with pytest.raises(ScenarioError, match=r"scenario: scenario file 'nope.toml' not found"):
        parse_sweep(_spec_text(scenario="nope.toml"), str(tmp_path / "sweep.toml"))
    with pytest.raises(ScenarioError, match="also in 'set'"):
        parse_sweep(_spec_text(fixed={"ice.thickness": 0.02}), str(tmp_path / "s.toml"))


def test_without_seeds_the_scenario_seed_is_the_one_seed():
    spec = parse_sweep(f'scenario = "{EXP}"\ncommand = "tow"\n[grid]\n"run.speed" = [0.02]\n')
    assert spec.seeds == (4100,)  # exp4100.toml's ice.seed
    with pytest.raises(ScenarioError, match="seed_key: 'ice.nope' is not a scenario key"):
        parse_sweep(f'scenario = "{EXP}"\ncommand = "tow"\nseed_key = "ice.nope"\n')


def test_shipped_example_sweep_is_valid():
    from icetank.sweep import load_sweep

    p = DATA.parent / "sweeps" / "towing_example.toml"
    spec = load_sweep(p)
    assert Path(spec.scenario).resolve() == (DATA / "exp4100.toml").resolve()
    assert len(make_cases(spec)) == 2 * 2 * 2


@pytest.mark.parametrize("name,scenario,n_cases,varied", [
    # the studies made at 0.01 s and 2 mm set them, since case2.toml ships 0.025 s and 5 mm
    ("case2_tolerance_seeds.toml", "case2.toml", 2 * 6,
     {"solver.tolerance": {0.0, 1e-4}, "solver.dt": {0.01}, "solver.contact_margin": {0.002}}),
    ("case2_dt_seeds.toml", "case2.toml", 2 * 5,
     {"solver.dt": {0.01, 0.025}, "solver.contact_margin": {0.002}}),
    ("case2_dt_margin_seeds.toml", "case2.toml", 2 * 8,
     {"solver.dt": {0.025, 0.01}, "solver.contact_margin": {0.005}}),
    ("case2_dt_fine_seeds.toml", "case2.toml", 2 * 5,
     {"solver.dt": {0.005}, "solver.contact_margin": {0.002, 0.001}}),
    ("case2_margin_seeds.toml", "case2.toml", 2 * 5,
     {"solver.dt": {0.01}, "solver.contact_margin": {0.002, 0.005}}),
    ("case2_coarse_step_seeds.toml", "case2.toml", 20,
     {"solver.dt": {0.025}, "solver.contact_margin": {0.005}}),
    ("case2_fine_step_seeds.toml", "case2.toml", 20,
     {"solver.dt": {0.01}, "solver.contact_margin": {0.002}}),
    ("case2_half_step_seeds.toml", "case2.toml", 2 * 8,
     {"solver.dt": {0.005}, "solver.contact_margin": {0.002, 0.001}}),
    ("case1_coarse_step_seeds.toml", "case1.toml", 10,
     {"solver.dt": {0.025}, "solver.contact_margin": {0.005}}),
    ("case1_fine_step_seeds.toml", "case1.toml", 10,
     {"solver.dt": {0.01}, "solver.contact_margin": {0.002}}),
    ("case1_wide_margin_seeds.toml", "case1.toml", 10,
     {"solver.dt": {0.01}, "solver.contact_margin": {0.005}}),
    ("case1_half_step_seeds.toml", "case1.toml", 10,
     {"solver.dt": {0.005}, "solver.contact_margin": {0.002}}),
    ("exp4100_half_step_margin_seeds.toml", "exp4100.toml", 2 * 10,
     {"solver.dt": {0.005}, "solver.contact_margin": {0.001, 0.002},
      "ice.concentration": {0.9}, "run.speed": {0.1}}),
])
def test_shipped_study_sweeps_are_valid(name, scenario, n_cases, varied):
    """The seed studies (docs/performance-log.md) load, resolve to the shipped scenario and set
    what they say in every case; every case's scenario validates (a dt the control period is no
    multiple of would not)."""
    from icetank.scenario import load_scenario
    from icetank.sweep import load_sweep

    spec = load_sweep(DATA.parent / "sweeps" / name)
    assert Path(spec.scenario).resolve() == (DATA / scenario).resolve()
    cases = make_cases(spec)
    assert len(cases) == n_cases
    values = {k: set() for k in varied}
    for c in cases:
        sc = load_scenario(spec.scenario, list(c.overrides))
        for k in varied:
            section, key = k.split(".")
            values[k].add(getattr(getattr(sc, section), key))
    assert values == varied


def test_case_key_is_a_hash_of_the_resolved_scenario():
    """Two spellings of the same scenario share a key; any changed value changes it."""
    a = make_case("tow", EXP, ["run.duration=4.0", "ice.seed=2"])
    b = make_case("tow", EXP, ["ice.seed=2", "run.duration=4", "ice.thickness=0.0287"])
    c = make_case("tow", EXP, ["run.duration=4.0", "ice.seed=3"])
    d = make_case("dp", EXP, ["run.duration=4.0", "ice.seed=2"])
    assert a.key == b.key
    assert len({a.key, c.key, d.key}) == 3


def test_cases_cover_the_grid_times_the_seeds_in_order():
    spec = parse_sweep(_spec_text(grid={"ice.thickness": "[0.02, 0.03, 0.04]",
                                        "run.speed": "[0.1, 0.2]"}), "<sweep>")
    cases = make_cases(spec)
    assert len(cases) == 3 * 2 * 2
    assert [c.index for c in cases[:3]] == [(0, 0, 0), (0, 0, 1), (0, 1, 0)]
    last = cases[-1]
    assert last.index == (2, 1, 1)
    assert "ice.thickness=0.04" in last.overrides and "ice.seed=2" in last.overrides
    assert len({c.key for c in cases}) == len(cases)


def test_summary_dataset_places_each_record_at_its_index():
    spec = parse_sweep(_spec_text(grid={"ice.thickness": "[0.02, 0.03]"}), "<sweep>")
    cases = make_cases(spec)
    recs = {
        cases[0].key: {"status": "complete", "summary": {"x": 1.5, "v": [1.0, 2.0, 3.0]}},
        cases[3].key: {"status": "complete", "summary": {"x": -2.0, "v": [4.0, 5.0, 6.0]}},
        cases[1].key: {"status": "failed", "message": "boom", "summary": {}},
    }
    ds = build_summary(spec, cases, recs)
    assert ds["x"].dims == ("ice.thickness", "seed")
    assert ds["x"].values[0, 0] == 1.5 and ds["x"].values[1, 1] == -2.0
    assert math.isnan(ds["x"].values[0, 1]) and math.isnan(ds["x"].values[1, 0])
    assert ds["v"].sel({"ice.thickness": 0.03, "seed": 2, "dof": "yaw"}).item() == 6.0
    assert ds["status"].values.tolist() == [["complete", "failed"], ["not_run", "complete"]]
    assert ds["message"].values[0, 1] == "boom"
    assert "ice.thickness" in ds.attrs["sweep_toml"]


# ---- running (open water: no Taichi, fast) ---------------------------------------------------


def test_serial_engine_skips_done_cases_and_records_failures(tmp_path, monkeypatch):
    """In-process engine: a second call skips; a failing case is recorded, the others run."""
    biases = "[[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]"
    spec = parse_sweep(_spec_text(scenario=CASE1, command="openwater", seeds="[3]",
                                  fixed={"run.duration": 2.0},
                                  grid={"disturbance.bias_n": biases}), "<sweep>")
    res, status = run_sweep(spec, tmp_path, workers=0, progress=False)
    assert status == "complete" and (res["cases"], res["done"], res["skipped"]) == (2, 2, 0)
    res2, _ = run_sweep(spec, tmp_path, workers=0, progress=False)
    assert (res2["done"], res2["skipped"], res2["failed"]) == (0, 2, 0)

    import icetank.openwater as ow

    real = ow.run_openwater

    def flaky(sc, **kw):
        if sc.disturbance.bias_n[1] == 7.0:
            raise RuntimeError("made to fail")
        return real(sc, **kw)

    monkeypatch.setattr(ow, "run_openwater", flaky)
    spec3 = parse_sweep(_spec_text(
        scenario=CASE1, command="openwater", seeds="[3]", fixed={"run.duration": 2.0},
        grid={"disturbance.bias_n": "[[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 7.0, 0.0], "
                                    "[0.0, 2.0, 0.0]]"}), "<sweep>")
    res3, status3 = run_sweep(spec3, tmp_path, workers=0, progress=False)
    assert status3 == "failed"
    assert (res3["cases"], res3["done"], res3["skipped"], res3["failed"]) == (4, 1, 2, 1)
    import xarray as xr

    ds = xr.open_dataset(res3["summary"])
    assert ds["status"].values[:, 0].tolist() == ["complete", "complete", "failed", "complete"]
    assert ds["message"].values[2, 0] == "RuntimeError: made to fail"
    assert np.isnan(ds["rms_pos_err_n"].values[2, 0])
    assert np.isfinite(ds["rms_pos_err_n"].values[[0, 1, 3], 0]).all()


def test_ctrl_c_keeps_the_finished_cases_and_writes_the_summary(tmp_path, monkeypatch):
    """Ctrl-C during the third of four cases: two are kept, the summary says which ran, and
    the next call runs only the two that did not finish."""
    import icetank.openwater as ow

    real = ow.run_openwater
    calls = []

    def interrupt_third(sc, **kw):
        calls.append(sc.disturbance.bias_n)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(sc, **kw)

    monkeypatch.setattr(ow, "run_openwater", interrupt_third)
    grid = {"disturbance.bias_n": "[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], "
                                  "[3.0, 0.0, 0.0]]"}
    spec = parse_sweep(_spec_text(scenario=CASE1, command="openwater", seeds="[3]",
                                  fixed={"run.duration": 2.0}, grid=grid), "<sweep>")
    res, status = run_sweep(spec, tmp_path, workers=0, progress=False)
    assert status == "interrupted"
    assert (res["done"], res["failed"], res["not_run"]) == (2, 0, 2)
    import xarray as xr

    ds = xr.open_dataset(res["summary"]).load()
    assert ds["status"].values[:, 0].tolist() == ["complete", "complete", "not_run", "not_run"]
    monkeypatch.setattr(ow, "run_openwater", real)
    res2, status2 = run_sweep(spec, tmp_path, workers=0, progress=False)
    assert status2 == "complete" and (res2["done"], res2["skipped"]) == (2, 2)


def test_cli_bad_sweep_exits_2_naming_the_file(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(_spec_text(seeds="[1, 1]"))
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    assert f"{p}: seeds: value [1, 1] repeats a seed" in capsys.readouterr().err


# ---- Dask against serial (Taichi towing runs) --------------------------------------------------


@pytest.mark.slow
def test_dask_sweep_equals_serial_bit_for_bit_skips_and_records_failures(tmp_path, capsys):
    """2 x 2 grid x 2 seeds on a LocalCluster of 2 workers; then the same cases serially here.

    Every summary entry except the timings (``TIMING_KEYS``: wall-clock figures) must be equal
    bit for bit: a case is a pure function of its resolved scenario, whatever process runs it.
    """
    fixed = {"run.duration": 3.0, "run.snapshot_interval": 1.0}
    fixed.update({s.split("=")[0]: s.split("=")[1] for s in SMALL_TOW
                  if not s.startswith("run.snapshot")})
    spec_path = tmp_path / "sweep.toml"
    spec_path.write_text(_spec_text(fixed=fixed, seeds="[1, 2]", grid={
        "ice.thickness": "[0.02, 0.03]", "run.speed": "[0.3, 0.4]"}))
    out = tmp_path / "out"
    assert main(["sweep", str(spec_path), "--out", str(out), "--workers", "2", "--json",
                 "--no-progress"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (res["cases"], res["done"], res["skipped"], res["failed"]) == (8, 8, 0, 0)
    import xarray as xr

    ds = xr.open_dataset(out / "summary.nc").load()
    spec = parse_sweep(spec_path.read_text(), str(spec_path))
    n_loaded = 0
    for c in make_cases(spec):
        rec = execute_case(c.command, c.scenario_toml, c.scenario, c.overrides, c.key)
        assert rec["status"] == "complete", rec["message"]
        point = ds.isel(dict(zip(ds["status"].dims, c.index)))
        for k, v in rec["summary"].items():
            if k in TIMING_KEYS:
                continue
            np.testing.assert_array_equal(point[k].values, np.asarray(v, dtype=float), err_msg=k)
        # the results file the worker wrote is the serial one too (same time series)
        run = xr.open_dataset(out / str(point["results_file"].values)).load()
        serial_nc = tmp_path / f"serial_{c.key}.nc"  # one name per case: xarray caches files
        serial_nc.write_bytes(rec["results"])
        serial = xr.open_dataset(serial_nc).load()
        np.testing.assert_array_equal(run["tau_ice_b"].values, serial["tau_ice_b"].values)
        n_loaded += bool(np.abs(run["tau_ice_b"].values).max() > 0)
    assert n_loaded >= 4  # the comparison is not between empty loads: the hull met the ice

    # a second call skips every case
    assert main(["sweep", str(spec_path), "--out", str(out), "--workers", "2", "--json",
                 "--no-progress"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (res["done"], res["skipped"], res["failed"]) == (0, 8, 0)

    # a case made to fail (towing past the tank end) is recorded; the new ones still finish
    spec_path.write_text(_spec_text(fixed=fixed, seeds="[1, 2]", grid={
        "ice.thickness": "[0.02, 0.03]", "run.speed": "[0.3, 0.4, 9.0]"}))
    assert main(["sweep", str(spec_path), "--out", str(out), "--workers", "2", "--json",
                 "--no-progress"]) == 1
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (res["cases"], res["done"], res["skipped"], res["failed"]) == (12, 0, 8, 4)
    ds = xr.open_dataset(out / "summary.nc").load()
    st = ds["status"].sel({"run.speed": 9.0}).values
    assert (st == "failed").all()
    assert "past the tank end" in str(ds["message"].sel({"run.speed": 9.0}).values[0, 0])
    assert (ds["status"].sel({"run.speed": [0.3, 0.4]}).values == "complete").all()


def test_engine_rejects_negative_workers(tmp_path):
    with pytest.raises(ScenarioError, match="--workers must be >= 0"):
        Engine(tmp_path, workers=-1)


def _cpu_threads_variable():
    import os

    return os.environ.get("ICETANK_CPU_THREADS")


def test_local_workers_share_the_cores(tmp_path):
    """Each worker of the engine's own LocalCluster gets its share of the cores for Taichi
    (``ICETANK_CPU_THREADS = cores // workers``, at least 1): two workers on two cores run one
    thread each, so the pipelined step (two spinning threads) never runs four threads on two
    cores."""
    import os

    eng = Engine(tmp_path, workers=2)
    try:
        got = eng.client().run(_cpu_threads_variable)
    finally:
        eng.close()
    assert sorted(got.values()) == [str(max(1, (os.cpu_count() or 1) // 2))] * 2


@pytest.mark.slow
def test_ctrl_c_on_a_local_cluster_cancels_cleanly(tmp_path):
    """SIGINT to the whole process group (what Ctrl-C in a terminal sends) once the first case
    has finished: exit status 130, the finished cases kept and listed in summary.nc, the rest
    cancelled, and no worker process left behind."""
    import glob
    import os
    import signal
    import subprocess
    import sys
    import time

    from .conftest import ROOT

    # cases long enough (a few seconds each once the kernels are in Taichi's cache) that the
    # signal always lands while cases are still queued
    fixed = {s.split("=")[0]: s.split("=")[1] for s in SMALL_TOW
             if not s.startswith("run.snapshot") and not s.startswith("run.duration")}
    fixed.update({"tank.length": 40.0, "run.duration": 300.0,  # 30 m at 0.1 m/s
                  "run.snapshot_interval": 0.0})
    spec_path = tmp_path / "sweep.toml"
    spec_path.write_text(_spec_text(fixed=fixed, seeds="[1, 2]", grid={
        "ice.thickness": "[0.02, 0.03]", "run.speed": "[0.05, 0.1]"}))
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "icetank.cli", "sweep", str(spec_path),
                          "--out", str(out), "--workers", "2", "--json", "--no-progress"],
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True,  # default SIGINT even from a background job
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while not glob.glob(str(out / "runs" / "*.json")) and time.time() - t0 < 240:
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGINT)
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stderr[-3000:]
    res = json.loads(stdout.strip().splitlines()[-1])
    assert res["status"] == "interrupted" and res["done"] >= 1 and res["not_run"] >= 1, res
    assert res["done"] + res["failed"] + res["not_run"] == 8
    assert "Traceback" not in stderr, stderr[-3000:]
    import xarray as xr

    ds = xr.open_dataset(out / "summary.nc").load()
    st = ds["status"].values.ravel().tolist()
    assert st.count("complete") == res["done"] and st.count("not_run") == res["not_run"]
    left = True
    for _ in range(100):  # the session's processes (workers, nannies) are all gone within 10 s
        try:
            os.killpg(p.pid, 0)
        except ProcessLookupError:
            left = False
            break
        time.sleep(0.1)
    assert not left
