"""``icetank compile``: the solver's kernels compiled ahead of a run, several at once.

Taichi compiles a kernel the first time a process launches it and keeps it in its offline
cache (``~/.cache/taichi``), where later processes with the same settings find it. With the
default kernels (``ICETANK_KERNEL_OPT=full``) each step kernel takes 6 to 9 minutes on the
2-core reference machine, and a run that uses two of them (``solver.cpu_pipeline_auto``:
the pipelined and the one-thread step; the bench: both) compiles them one after the other,
on one core. Compiling is one thread's work, so this command runs every *kernel path* of
every target in a process of its own, ``jobs`` at a time, for a few steps; a later run of
the same targets then loads its kernels from the cache.

A *target* is a scenario file (with ``--set`` overrides: the field's floe count, the tank and
the hull decide the field shapes, and so the kernels) or a floe count of the benchmark scene
(``icetank bench --floes N``). The kernels a run finds are those compiled with the same
kernel mode, precision and CPU thread count (all three are in Taichi's cache key), so the
jobs run with this process's environment, or with ``threads`` threads
(``ICETANK_CPU_THREADS``), the count a Dask sweep gives each of its workers.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import time
from dataclasses import dataclass

__all__ = ["Job", "plan_jobs", "run_jobs", "format_jobs", "PATHS"]

#: the kernel paths a job can pin: the one-thread step, the pipelined step (two threads),
#: one parallel loop per phase (``solver.cpu_parallel``), the GPU
PATHS = ("serial", "pipelined", "threaded", "gpu")
#: simulated time of a job (s): a few steps, enough for every kernel of the first control
#: periods (construction, step, vessel and hull loads, snapshot, checkpoint)
JOB_SECONDS = 0.2

_PIN = {
    "serial": ("solver.cpu_pipeline=false", "solver.cpu_pipeline_auto=false",
               "solver.cpu_parallel=false"),
    "pipelined": ("solver.cpu_pipeline=true", "solver.cpu_pipeline_auto=false",
                  "solver.cpu_parallel=false"),
    "threaded": (),
    "gpu": (),
}


@dataclass(frozen=True)
class Job:
    """One kernel path of one target, compiled in a process of its own."""

    target: str  # the scenario file, or "bench" for the benchmark scene
    path: str  # one of PATHS
    command: str = ""  # "dp" or "tow" (scenario targets)
    overrides: tuple[str, ...] = ()  # the user's --set overrides (scenario targets)
    floes: int = 0  # benchmark targets
    precision: str = "f64"  # benchmark targets (a scenario names its own)

    @property
    def label(self) -> str:
        return f"bench --floes {self.floes}" if self.target == "bench" else self.target


def _paths(arch: str, cpu_parallel: bool, pipeline: bool, auto: bool, threads: int) -> list:
    if arch == "gpu":
        return ["gpu"]
    if cpu_parallel:
        return ["threaded"]
    if pipeline and threads >= 2:
        return ["pipelined", "serial"] if auto else ["pipelined"]
    return ["serial"]


def plan_jobs(scenarios: list[str], overrides: list[str], floes: list[int],
              precision: str = "f64", threads: int | None = None) -> list[Job]:
    """The jobs for the targets: per scenario the kernel paths its solver settings launch
    (both steps with ``solver.cpu_pipeline_auto``), per benchmark floe count the two steps
    that ``icetank bench`` times (one-thread and pipelined; one thread only with fewer than
    two threads). Raises :class:`icetank.scenario.ScenarioError` for a bad scenario."""
    from icetank.scenario import ScenarioError, load_scenario

    nthreads = int(threads) if threads else _threads_here()
    jobs: list[Job] = []
    for path in scenarios:
        sc = load_scenario(path, list(overrides))
        if sc.run.mode == "dp":
            command = "dp"
        elif sc.run.mode in ("towing", "free_running"):
            command = "tow"
        else:  # pragma: no cover - the scenario's own validation allows no other mode
            raise ScenarioError([f"{path}: run.mode={sc.run.mode!r} has no ice-tank kernels"])
        s = sc.solver
        for p in _paths(s.arch, s.cpu_parallel, s.cpu_pipeline, s.cpu_pipeline_auto, nthreads):
            jobs.append(Job(str(path), p, command, tuple(overrides)))
    for n in floes:
        for p in _paths("cpu", False, True, True, nthreads):
            jobs.append(Job("bench", p, floes=int(n), precision=precision))
    return jobs


def _threads_here() -> int:
    """The thread count a run started from here gets (``ICETANK_CPU_THREADS``, else all
    cores, as :func:`taichi_ice.runtime.init` decides)."""
    from icetank.scenario import ScenarioError
    from taichi_ice.runtime import env_cpu_threads

    try:
        return env_cpu_threads() or os.cpu_count() or 1
    except ValueError as e:
        raise ScenarioError([f"compile: {e}"]) from None


def _child_env(env: dict) -> None:
    import signal

    # Ctrl-C reaches the whole process group: the parent stops the jobs (no traceback each)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.update(env)


def _run_job(job: Job) -> dict:
    """Run one job in this (fresh) process; never raises."""
    t0 = time.perf_counter()
    row = dict(target=job.label, path=job.path, status="failed", message="", execution="")
    try:
        if job.target == "bench":
            from taichi_ice.bench import compile_bench_kernels

            ex = compile_bench_kernels(job.floes, job.path, job.precision, JOB_SECONDS)
            row.update(status="complete", execution=ex)
        else:
            from icetank.scenario import load_scenario
            from icetank.sweep import execute_case

            pins = list(_PIN[job.path]) + [f"run.duration={JOB_SECONDS!r}"]
            sc = load_scenario(job.target, list(job.overrides) + pins)
            rec = execute_case(job.command, sc.to_toml(), str(job.target),
                               tuple(job.overrides) + tuple(pins))
            row.update(status=rec["status"], message=rec["message"])
        import taichi_ice.runtime as rt

        row["kernel_opt"] = rt.kernel_opt() if rt.is_initialized() else ""
        row["threads"] = rt.cpu_threads() if rt.is_initialized() else 0
    except Exception as e:  # recorded, not raised: the other jobs go on
        row["message"] = f"{type(e).__name__}: {e}"
    row["wall_s"] = time.perf_counter() - t0
    return row


def run_jobs(jobs: list[Job], n_jobs: int | None = None, threads: int | None = None) -> dict:
    """Run the jobs, ``n_jobs`` at a time (default: one per core), each in a new process.

    Returns dict(rows=[...] in the order of ``jobs``: target, path, status, message,
    wall_s, kernel_opt, threads), wall_s (the whole), jobs (processes at a time). Ctrl-C
    (KeyboardInterrupt) stops the running jobs at once and is raised again; the kernels of
    the jobs that finished are in the cache, those of a stopped job are not (Taichi writes
    its cache when a process ends)."""
    n = min(max(1, int(n_jobs or os.cpu_count() or 1)), max(1, len(jobs)))
    env = {} if threads is None else {"ICETANK_CPU_THREADS": str(int(threads))}
    ctx = multiprocessing.get_context("spawn")
    t0 = time.perf_counter()
    rows: list[dict] = [{} for _ in jobs]
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=n, mp_context=ctx,
                                                  initializer=_child_env, initargs=(env,),
                                                  max_tasks_per_child=1)
    try:
        futs = {pool.submit(_run_job, j): i for i, j in enumerate(jobs)}
        for f in concurrent.futures.as_completed(futs):
            i = futs[f]
            try:
                rows[i] = f.result()
            except Exception as e:  # the process died (killed, out of memory)
                rows[i] = dict(target=jobs[i].label, path=jobs[i].path, status="failed",
                               message=f"{type(e).__name__}: {e}", wall_s=float("nan"))
    except BaseException:  # Ctrl-C: stop the jobs now, not after their compiles
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.terminate()
        for p in procs:
            p.join(5)
        raise
    pool.shutdown(wait=True)
    return dict(rows=rows, wall_s=time.perf_counter() - t0, jobs=n,
                failed=sum(r.get("status") != "complete" for r in rows))


def _minutes(s: float) -> str:
    if s != s:  # nan
        return "-"
    m, sec = divmod(int(round(s)), 60)
    return f"{m} min {sec:02d} s" if m else f"{sec} s"


def format_jobs(out: dict) -> str:
    rows = out["rows"]
    opt = next((r.get("kernel_opt") for r in rows if r.get("kernel_opt")), "")
    thr = next((r.get("threads") for r in rows if r.get("threads")), 0)
    head = (f"compiled {len(rows)} kernel path(s) in {_minutes(out['wall_s'])}, "
            f"{out['jobs']} at a time")
    if opt:
        head += f" (kernel_opt={opt}, {thr} CPU thread(s): later runs with the same find them)"
    lines = [head + ":"]
    w = max([len(r["target"]) for r in rows] + [6])
    for r in rows:
        msg = "" if r.get("status") == "complete" else f"  {r.get('status')}: {r.get('message')}"
        lines.append(f"  {r['target']:<{w}s}  {r['path']:<9s}  {_minutes(r['wall_s'])}{msg}")
    return "\n".join(lines)
