"""`icetank compile`: which kernel paths it compiles, its input errors, and that a later run
finds every kernel it needs in Taichi's cache (the differential check: no new cache file)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from icetank.cli import main
from icetank.compile import plan_jobs

from .conftest import DATA, SMALL_TOW


@pytest.mark.parametrize("sets, threads, paths", [
    ([], 2, ["pipelined", "serial"]),  # case2: cpu_pipeline with the chooser (both kernels)
    (["solver.cpu_pipeline_auto=false"], 2, ["pipelined"]),
    (["solver.cpu_pipeline=false"], 2, ["serial"]),
    (["solver.cpu_parallel=true", "solver.cpu_pipeline=false", 'solver.scheme="jacobi"'], 2,
     ["threaded"]),
    ([], 1, ["serial"]),  # one thread: the pipelined step falls back to the one-thread one
])
def test_a_scenario_gets_the_kernel_paths_its_solver_launches(sets, threads, paths):
    jobs = plan_jobs([str(DATA / "case2.toml")], sets, [], threads=threads)
    assert [j.path for j in jobs] == paths
    assert {j.command for j in jobs} == {"dp"}
    assert all(j.overrides == tuple(sets) for j in jobs)


def test_a_towing_scenario_and_bench_sizes():
    jobs = plan_jobs([str(DATA / "exp4100.toml")], [], [500, 2000], threads=2)
    assert [(j.label, j.path) for j in jobs] == [
        (str(DATA / "exp4100.toml"), "serial"),  # the towing scenarios run one thread
        ("bench --floes 500", "pipelined"), ("bench --floes 500", "serial"),
        ("bench --floes 2000", "pipelined"), ("bench --floes 2000", "serial")]
    assert jobs[0].command == "tow"


@pytest.mark.parametrize("argv, text", [
    (["compile"], "give a scenario file, or --floes"),
    (["compile", "--floes", "5"], "--floes must be a comma-separated list"),
    (["compile", "--floes", "100,x"], "--floes must be a comma-separated list"),
    (["compile", "--floes", "100", "--jobs", "0"], "--jobs must be >= 1 (got 0)"),
    (["compile", "--floes", "100", "--threads", "0"], "--threads must be >= 1 (got 0)"),
])
def test_bad_input_is_a_clear_error(argv, text, capsys):
    assert main(argv) == 2
    assert text in capsys.readouterr().err


def test_a_bad_scenario_key_is_named_before_any_job(capsys):
    argv = ["compile", str(DATA / "case2.toml"), "--set", "solver.dt=5"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "solver.dt" in err and "0.1" in err


def _cache_files(path) -> set[str]:
    return {f for f in os.listdir(path) if f.endswith(".tic")} if os.path.isdir(path) else set()


@pytest.mark.slow
def test_a_run_after_compile_finds_all_its_kernels(tmp_path):
    """``icetank compile`` for a small towing scenario and a small bench, each path in a
    process of its own; then the towing run and the bench (both step kernels, the put-back,
    the profiled run) in new processes, on the same (empty at the start) kernel cache. Every
    kernel they launch must come from the cache: they add no kernel file to it. Counted as
    files, since Taichi names each cached kernel by its key."""
    cache = tmp_path / "cache"
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    env.setdefault("ICETANK_KERNEL_OPT", "fast")
    tow = [a for s in SMALL_TOW + ["run.duration=1.0"] for a in ("--set", s)]
    scen = str(DATA / "exp4100.toml")
    cli = [sys.executable, "-m", "icetank.cli"]

    def run(*args):
        r = subprocess.run(cli + list(args), env=env, capture_output=True, text=True,
                           timeout=900)
        assert r.returncode == 0, r.stderr[-3000:]
        return r.stdout

    out = run("compile", scen, *tow, "--floes", "300", "--jobs", "2", "--json")
    d = json.loads(out.strip().splitlines()[-1])
    assert d["failed"] == 0 and len(d["rows"]) == 1 + 2
    before = _cache_files(cache)
    assert len(before) > 20  # the jobs did compile (and Taichi did write its cache)
    run("tow", scen, *tow, "--no-progress", "--out", str(tmp_path / "tow.nc"))
    run("bench", "--floes", "300", "--seconds", "0.2", "--stir", "0.05")
    assert _cache_files(cache) - before == set()


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


@pytest.mark.slow
def test_ctrl_c_stops_the_jobs_at_once(tmp_path):
    """SIGINT while the jobs compile stops them at once: the command exits with status 130,
    no job process is left, and no job finished (an empty cache stays empty: Taichi writes
    its cache when a process ends, and a stopped job never ends its compile). Sent to the
    command's own process only (``kill -INT``): the jobs ignore SIGINT, so that a terminal's
    Ctrl-C, which reaches the whole process group, gives no traceback per job, and the
    command must stop them itself (before that it waited for their compiles to end: this
    test then failed with the jobs' kernels in the cache). Sent as soon as both job
    processes run, well before a job can end (15 s or more from an empty cache)."""
    import signal
    import time

    cache = tmp_path / "cache"
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    env.setdefault("ICETANK_KERNEL_OPT", "fast")
    p = subprocess.Popen([sys.executable, "-m", "icetank.cli", "compile", "--floes", "300",
                          "--jobs", "2"], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while len(_children(p.pid)) < 2 and time.time() - t0 < 60 and p.poll() is None:
        time.sleep(0.1)
    kids = _children(p.pid)
    assert len(kids) >= 2, "the job processes did not start"
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err[-2000:]
    assert "interrupted" in err
    assert "Traceback" not in err
    for k in kids:
        assert not os.path.exists(f"/proc/{k}") or open(f"/proc/{k}/stat").read().split()[2] == "Z"
    assert _cache_files(cache) == set()
