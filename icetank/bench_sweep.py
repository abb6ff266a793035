"""Sweep throughput benchmark: N equal cases one after another vs on a LocalCluster.

Run ``python -m icetank.bench_sweep [--cases 8] [--workers 2] [--repeat 3] [--duration 60]``.
The cases are towing runs of experiment 4100 (1 753 floes) that differ only in the ice seed,
so they cost the same. Both sides are warm: the serial side runs in this process after a
warm-up case, and every worker of the cluster runs a warm-up case before the timing (Taichi
compiles its kernels once per process). It prints the wall time of each side per repeat, the
medians and the ratio serial / parallel; ``--json`` adds one JSON line. Cold figures (cluster
start and kernel compilation included) are printed too.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from icetank.sweep import Engine, execute_case, make_case

SCENARIO = Path(__file__).resolve().parents[1] / "data" / "dypic" / "exp4100.toml"


def _cases(n: int, duration: float, rep: int):
    # a different seed block per repeat, so that no repeat can reuse another's results
    return [make_case("tow", str(SCENARIO), [f"run.duration={duration!r}",
                                             "run.snapshot_interval=0.0",
                                             f"ice.seed={1000 * rep + i + 1}"])
            for i in range(n)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m icetank.bench_sweep", description=__doc__)
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=60.0, help="simulated s per case")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    root = Path(tempfile.mkdtemp(prefix="icetank-bench-sweep-"))
    warm = make_case("tow", str(SCENARIO), ["run.duration=1.0", "run.snapshot_interval=0.0"])
    serial_s, parallel_s, client_cpu = [], [], []
    try:
        t0 = time.perf_counter()
        execute_case(warm.command, warm.scenario_toml, warm.scenario, warm.overrides)
        cold_serial_warmup = time.perf_counter() - t0
        t0 = time.perf_counter()
        eng = Engine(root / "parallel", workers=a.workers, progress=False)
        client = eng.client()
        client.run(execute_case, warm.command, warm.scenario_toml, warm.scenario,
                   warm.overrides)
        cold_cluster = time.perf_counter() - t0
        print(f"cold: in-process warm-up case {cold_serial_warmup:.1f} s; cluster start + "
              f"warm-up on {a.workers} workers {cold_cluster:.1f} s", flush=True)
        try:
            for rep in range(a.repeat):
                cases = _cases(a.cases, a.duration, rep)
                t0 = time.perf_counter()
                _, counts = Engine(root / f"serial{rep}", workers=0, progress=False).run(cases)
                serial_s.append(time.perf_counter() - t0)
                assert counts["done"] == a.cases, counts
                eng_r = Engine(root / f"parallel{rep}", progress=False)
                eng_r._client = client  # the warm cluster
                t0, c0 = time.perf_counter(), time.process_time()
                _, counts = eng_r.run(cases)
                parallel_s.append(time.perf_counter() - t0)
                client_cpu.append(time.process_time() - c0)
                assert counts["done"] == a.cases, counts
                print(f"repeat {rep + 1}: serial {serial_s[-1]:.1f} s, {a.workers} workers "
                      f"{parallel_s[-1]:.1f} s, ratio {serial_s[-1] / parallel_s[-1]:.2f} "
                      f"(client + scheduler CPU during the parallel run {client_cpu[-1]:.1f} s)",
                      flush=True)
        finally:
            eng.close()
    finally:
        shutil.rmtree(root, ignore_errors=True)
    ms, mp = statistics.median(serial_s), statistics.median(parallel_s)
    ratios = [s / p for s, p in zip(serial_s, parallel_s)]
    print(f"{a.cases} cases x {a.duration:g} s: serial median {ms:.1f} s, {a.workers} workers "
          f"median {mp:.1f} s; ratio of medians {ms / mp:.2f} (per-repeat ratios "
          + ", ".join(f"{r:.2f}" for r in ratios) + ")", flush=True)
    if a.json:
        print(json.dumps(dict(cases=a.cases, workers=a.workers, serial_s=serial_s,
                              parallel_s=parallel_s, client_cpu_s=client_cpu,
                              ratio_of_medians=ms / mp,
                              median_ratio=statistics.median(ratios),
                              cold_cluster_s=cold_cluster)))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
