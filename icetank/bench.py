"""``icetank bench``: the solver benchmark on the standard scene, optionally beside the peer.

The standard scene (``taichi_ice.bench``): the 75 m x 18 m basin, 80 % concentration, N floes,
ice-ice friction 0.2, the drillship waterline towed through the ice at 0.2 m/s. The real-time
factor is simulated seconds per wall second after a warm-up that excludes compilation.

``--peer`` also runs the pymunk (Chipmunk2D) version of the same scene, the team's peer script
``shared/bench/peer_pymunk.py`` (found beside the checkout, or at ``$ICETANK_PEER_SCRIPT``), in
a subprocess, and reports the ratio of the two real-time factors measured in the same run.
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def find_peer_script() -> Path | None:
    env = os.environ.get("ICETANK_PEER_SCRIPT")
    cands = [Path(env)] if env else []
    cands += [ROOT.parent / "shared" / "bench" / "peer_pymunk.py",
              ROOT / "shared" / "bench" / "peer_pymunk.py"]
    for c in cands:
        if c.is_file():
            return c
    return None


def run_peer(n_floes: int, seconds: float, stir: float = 0.0) -> dict:
    """Run the pymunk peer on the same scene, stirred the same way (``stir`` m/s: every
    floe's velocity components normal with that standard deviation, yaw rate with standard
    deviation ``stir / radius``); its figures parsed from its output line."""
    script = find_peer_script()
    if script is None:
        return {"error": "peer script not found (set ICETANK_PEER_SCRIPT)"}
    code = (f"import runpy, sys; sys.argv=['peer', '{n_floes}']; "
            f"m = runpy.run_path({str(script)!r}); "
            f"m['main']({int(n_floes)}, {float(seconds)!r}, stir={float(stir)!r})")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if p.returncode != 0:
        return {"error": p.stderr.strip().splitlines()[-1] if p.stderr else "peer failed"}
    out = {}
    for k, v in re.findall(r"(\w+)=([0-9.eE+-]+)", p.stdout):
        out[k] = float(v)
    return out


def _scheme(args) -> str:
    """``--scheme`` (the contact solve's passes; absent from older callers' namespaces)."""
    return getattr(args, "scheme", None) or "jacobi"


def _pipeline(args):
    """``--pipeline`` / ``--no-pipeline`` pin the step kernel; without either, ``"auto"``:
    the timed run on both kernels from the same warmed field, the faster one's figures
    reported (:func:`taichi_ice.bench.run_bench`)."""
    pipe = getattr(args, "pipeline", None)
    return "auto" if pipe is None else bool(pipe)


def _opt_text(out: dict) -> str:
    """``/kernels fast`` where the kernels had Taichi's fast compile (``ICETANK_KERNEL_OPT``)."""
    return f"/kernels {out['kernel_opt']}" if out.get("kernel_opt", "full") != "full" else ""


def _both_text(both: dict) -> str:
    return (f"one thread {both['serial']:.0f}, pipelined {both['pipelined']:.0f} ns per "
            "floe-step")


def run_bench_cli(args) -> dict:
    """Timed runs (no profiling), then one short profiled run for the split by phase."""
    from taichi_ice.bench import run_bench
    from taichi_ice.runtime import init

    precision = args.precision or "f64"
    init(arch=args.arch, precision=precision)
    par = bool(getattr(args, "cpu_parallel", False))
    pipe = _pipeline(args)
    runs = [run_bench(args.floes, args.seconds, dt=args.dt, arch=args.arch,
                      precision=precision, iterations=args.iterations, cpu_parallel=par,
                      stir=args.stir, tolerance=args.tolerance, pipeline=pipe,
                      scheme=_scheme(args))
            for _ in range(max(1, args.repeat))]
    rtfs = [r["realtime_factor"] for r in runs]
    out = dict(runs[0])
    out["realtime_factor"] = statistics.median(rtfs)
    out["ns_per_floe_step"] = statistics.median(r["ns_per_floe_step"] for r in runs)
    out["realtime_factor_runs"] = rtfs
    prof = run_bench(args.floes, min(args.seconds, 1.0), dt=args.dt, arch=args.arch,
                     precision=precision, iterations=args.iterations, profile=True,
                     cpu_parallel=par, stir=args.stir, tolerance=args.tolerance,
                     pipeline=pipe, scheme=_scheme(args))
    out["phase_ms_per_step"] = prof["phase_ms_per_step"]
    out["profiled_realtime_factor"] = prof["realtime_factor"]
    if args.peer:
        peer = run_peer(args.floes, args.seconds, args.stir)
        out["peer_pymunk"] = peer
        if "realtime_factor" in peer and peer["realtime_factor"] > 0:
            out["ratio_to_peer"] = out["realtime_factor"] / peer["realtime_factor"]
    return out


def format_bench(out: dict) -> str:
    """The human-readable lines of ``icetank bench``."""
    stir = f" stirred at {out['stir']:g} m/s," if out.get("stir") else ""
    tol = f", tolerance={out['tolerance']:g} m/s" if out.get("tolerance") else ""
    tol += f", {out['scheme']}" if out.get("scheme", "jacobi") != "jacobi" else ""
    lines = [f"realtime_factor={out['realtime_factor']:.3f} floes={out['floes']}",
             f"dt={out['dt']} s, iterations={out['iterations']}{tol}, {out['execution']}/"
             f"{out['precision']}{_opt_text(out)},{stir}"
             f" {out['ns_per_floe_step']:.0f} ns per floe-step (median of "
             f"{len(out['realtime_factor_runs'])})"]
    both = out.get("path_ns_per_floe_step") or {}
    if both:
        lines.append(f"step kernel: {out['execution']}, the faster of the two over the same "
                     f"timed run, from the same field ({_both_text(both)}; the first repeat)")
    ph = out.get("phase_ms_per_step") or {}
    if ph:
        tot = sum(ph.values())
        lines.append("time per step by phase (profiled run, ti.sync between phases):")
        for k, v in ph.items():
            lines.append(f"  {k:12s} {v:8.3f} ms  ({100 * v / tot:4.1f} %)")
    if "peer_pymunk" in out:
        p = out["peer_pymunk"]
        if "realtime_factor" in p:
            pst = f", stirred at {p['stir']:g} m/s" if p.get("stir") else ""
            lines.append(f"peer pymunk: realtime_factor={p['realtime_factor']:.3f} "
                         f"floes={int(p.get('floes', 0))}{pst}; ratio icetank/pymunk = "
                         f"{out.get('ratio_to_peer', float('nan')):.2f}")
        else:
            lines.append(f"peer pymunk: {p.get('error')}")
    return "\n".join(lines)


def run_sweep_cli(args, sizes: list[int]) -> dict:
    """Cost per floe-step across field sizes: for each N the median of ``--repeat`` timed runs
    (no profiling), all in this one process, plus the spread max/min of the medians."""
    from taichi_ice.bench import run_bench
    from taichi_ice.runtime import init

    precision = args.precision or "f64"
    init(arch=args.arch, precision=precision)
    par = bool(getattr(args, "cpu_parallel", False))
    pipe = _pipeline(args)
    rows = []
    for n in sizes:
        runs = [run_bench(n, args.seconds, dt=args.dt, arch=args.arch, precision=precision,
                          iterations=args.iterations, cpu_parallel=par, stir=args.stir,
                          tolerance=args.tolerance, pipeline=pipe, scheme=_scheme(args))
                for _ in range(max(1, args.repeat))]
        rows.append(dict(floes=runs[0]["floes"], requested=n,
                         realtime_factor=statistics.median(r["realtime_factor"] for r in runs),
                         ns_per_floe_step=statistics.median(r["ns_per_floe_step"]
                                                            for r in runs),
                         contacts_per_floe=statistics.median(r["contacts_per_floe"]
                                                             for r in runs),
                         execution=runs[0]["execution"], runs=len(runs),
                         path_ns_per_floe_step=runs[0]["path_ns_per_floe_step"]))
    c = [r["ns_per_floe_step"] for r in rows]
    ex = {r["execution"] for r in rows}
    return dict(sweep=rows, spread=max(c) / min(c), growth=c[-1] / c[0], dt=args.dt,
                iterations=args.iterations, tolerance=args.tolerance,
                scheme=_scheme(args), precision=precision, kernel_opt=runs[0]["kernel_opt"],
                execution=ex.pop() if len(ex) == 1 else "per size", stir=args.stir)


def format_sweep(out: dict) -> str:
    stir = f", stirred at {out['stir']} m/s" if out.get("stir") else ""
    stir += f", tolerance={out['tolerance']:g} m/s" if out.get("tolerance") else ""
    stir += f", {out['scheme']}" if out.get("scheme", "jacobi") != "jacobi" else ""
    lines = [f"cost per floe-step, {out['execution']}/{out['precision']}{_opt_text(out)}, "
             f"dt={out['dt']} s, "
             f"iterations={out['iterations']}{stir} (median of {out['sweep'][0]['runs']} "
             "each):"]
    for r in out["sweep"]:
        both = r.get("path_ns_per_floe_step") or {}
        how = f" {r['execution']} (of {_both_text(both)})" if both else ""
        lines.append(f"  floes={r['floes']:7d} realtime_factor={r['realtime_factor']:8.3f} "
                     f"ns_per_floe_step={r['ns_per_floe_step']:6.0f} "
                     f"contacts_per_floe={r['contacts_per_floe']:.2f}{how}")
    lines.append(f"spread (max/min ns per floe-step) = {out['spread']:.2f}; growth from "
                 f"{out['sweep'][0]['floes']} to {out['sweep'][-1]['floes']} floes = "
                 f"{out['growth']:.2f}x")
    return "\n".join(lines)
