"""``icetank bench``: the solver benchmark on the standard scene, optionally beside the peer.

The standard scene (``taichi_ice.bench``): the 75 m x 18 m basin, 80 % concentration, N floes,
ice-ice friction 0.2, the drillship waterline towed through the ice at 0.2 m/s. The real-time
factor is simulated seconds per wall second after a warm-up that excludes compilation.

``--peer`` also runs the pymunk (Chipmunk2D) version of the same scene, the team's peer script
``shared/bench/peer_pymunk.py`` (found beside the checkout, or at ``$ICETANK_PEER_SCRIPT``), in
a subprocess, and reports the ratio of the two real-time factors measured in the same run.
With ``--sweep`` it runs the peer at every size right after ours and prints the peer's own
growth of the cost per floe-step beside ours: how a mature engine's cost grows on the same
scene.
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
    if all(out.get(k, 0) > 0 for k in ("floes", "sim_s", "dt", "wall_s")):
        # the peer's cost per floe-step, from its wall time and its own step count (it steps
        # int(T / dt) times), not from its 3-digit floe_steps_per_s
        steps = int(out["sim_s"] / out["dt"])
        if steps > 0:
            out["ns_per_floe_step"] = out["wall_s"] * 1e9 / (out["floes"] * steps)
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


def _bench_kw(args, precision: str) -> dict:
    """The keyword arguments of :func:`taichi_ice.bench.run_bench` that the CLI's options
    give, bar the floe count, the stirring speed and profiling."""
    return dict(seconds=args.seconds, dt=args.dt, arch=args.arch, precision=precision,
                iterations=args.iterations, cpu_parallel=bool(getattr(args, "cpu_parallel",
                                                                      False)),
                tolerance=args.tolerance, pipeline=_pipeline(args), scheme=_scheme(args))


def run_bench_cli(args) -> dict:
    """Timed runs (no profiling), then one short profiled run for the split by phase. With
    ``--peer`` each of the ``--repeat`` timed runs is followed by a run of the peer, so that a
    slow spell of the machine falls on both; the ratio is that of the two medians, and the
    ratio of each pair is kept too."""
    from taichi_ice.bench import run_bench
    from taichi_ice.runtime import init

    precision = args.precision or "f64"
    init(arch=args.arch, precision=precision)
    kw = _bench_kw(args, precision)
    runs, peers = [], []
    for _ in range(max(1, args.repeat)):
        runs.append(run_bench(args.floes, stir=args.stir, **kw))
        if args.peer:
            peers.append(run_peer(args.floes, args.seconds, args.stir))
    rtfs = [r["realtime_factor"] for r in runs]
    out = dict(runs[0])
    out["realtime_factor"] = statistics.median(rtfs)
    out["ns_per_floe_step"] = statistics.median(r["ns_per_floe_step"] for r in runs)
    out["realtime_factor_runs"] = rtfs
    prof = run_bench(args.floes, stir=args.stir, profile=True,
                     **dict(kw, seconds=min(args.seconds, 1.0)))
    out["phase_ms_per_step"] = prof["phase_ms_per_step"]
    out["profiled_realtime_factor"] = prof["realtime_factor"]
    if args.peer:
        out.update(peer_summary(rtfs, peers))
    return out


def peer_summary(rtfs: list[float], peers: list[dict]) -> dict:
    """The peer's figures beside ours (``rtfs``: our real-time factor in each repeat,
    ``peers``: the peer run that followed each). ``peer_pymunk``: the first peer run's
    figures with the median of the real-time factors of those that succeeded;
    ``ratio_to_peer``: our median over the peer's median; ``ratio_to_peer_runs``: each
    repeat's ratio (None where the peer failed)."""
    good = [p for p in peers if p.get("realtime_factor", 0) > 0]
    if not good:
        return dict(peer_pymunk=peers[0] if peers else {"error": "peer not run"})
    ok = [p["realtime_factor"] for p in good]
    out = dict(peer_pymunk=dict(good[0], realtime_factor=statistics.median(ok)),
               peer_realtime_factor_runs=[p.get("realtime_factor") for p in peers])
    out["ratio_to_peer"] = statistics.median(rtfs) / statistics.median(ok)
    out["ratio_to_peer_runs"] = [r / p["realtime_factor"] if p.get("realtime_factor", 0) > 0
                                 else None for r, p in zip(rtfs, peers)]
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
            prs = out.get("peer_realtime_factor_runs") or []
            med = f" (median of {len(prs)})" if len(prs) > 1 else ""
            lines.append(f"peer pymunk: realtime_factor={p['realtime_factor']:.3f}{med} "
                         f"floes={int(p.get('floes', 0))}{pst}; ratio icetank/pymunk = "
                         f"{out.get('ratio_to_peer', float('nan')):.2f}")
            pairs = out.get("ratio_to_peer_runs") or []
            if len(pairs) > 1:
                lines.append("ratio in each repeat (our run, then the peer's): " + " / ".join(
                    "failed" if x is None else f"{x:.2f}" for x in pairs))
        else:
            lines.append(f"peer pymunk: {p.get('error')}")
    return "\n".join(lines)


def _one_execution(executions, mixed: str = "per run") -> str:
    """The step kernel of a set of runs: the one they share, or ``mixed``."""
    kinds = set(executions)
    return kinds.pop() if len(kinds) == 1 else mixed


def run_sweep_cli(args, sizes: list[int]) -> dict:
    """Cost per floe-step across field sizes, all in this one process: ``--repeat`` rounds,
    each timing every size once in the order given, so that a slow spell of the machine
    falls on every size alike. Each size's figure is the median over the rounds; the growth
    is the last size's median over the first's, and each round's own growth is kept too
    (``growth_runs``), with the spread max/min of the medians. With ``--peer`` the peer
    scene runs right after each of ours, at the same size and stirring speed; each row then
    has ``peer_pymunk`` (:func:`_peer_row`) and the summary the peer's growth
    (:func:`_peer_growth`)."""
    from taichi_ice.bench import run_bench, similar_scene
    from taichi_ice.runtime import init

    precision = args.precision or "f64"
    init(arch=args.arch, precision=precision)
    kw = _bench_kw(args, precision)
    equal = bool(getattr(args, "equal_work", False))
    scenes = [similar_scene(n, sizes[0], args.stir) if equal else (args.stir, {})
              for n in sizes]
    rounds = max(1, args.repeat)
    peer = bool(getattr(args, "peer", False))
    runs: list[list[dict]] = [[] for _ in sizes]
    peers: list[list[dict]] = [[] for _ in sizes]
    for _ in range(rounds):
        for k, (n, (stir, solver_kw)) in enumerate(zip(sizes, scenes)):
            runs[k].append(run_bench(n, stir=stir, solver_kw=solver_kw, **kw))
            if peer:  # right after ours, so that a slow spell falls on both
                peers[k].append(run_peer(n, args.seconds, stir))
    rows = []
    for n, (stir, solver_kw), rs, ps in zip(sizes, scenes, runs, peers):
        ns = [r["ns_per_floe_step"] for r in rs]
        exs = [r["execution"] for r in rs]
        rows.append(dict(floes=rs[0]["floes"], requested=n, stir=stir, solver=solver_kw,
                         realtime_factor=statistics.median(r["realtime_factor"] for r in rs),
                         ns_per_floe_step=statistics.median(ns),
                         ns_per_floe_step_runs=ns,
                         contacts_per_floe=statistics.median(r["contacts_per_floe"]
                                                             for r in rs),
                         execution=_one_execution(exs), runs=len(rs), executions=exs,
                         path_ns_per_floe_step=rs[0]["path_ns_per_floe_step"]))
        if peer:
            rows[-1]["peer_pymunk"] = _peer_row(rs, ps)
    c = [r["ns_per_floe_step"] for r in rows]
    growth_runs = [b["ns_per_floe_step"] / a["ns_per_floe_step"]
                   for a, b in zip(runs[0], runs[-1])]
    extra = {}
    if peer:
        extra = _peer_growth(rows, peers)
    return dict(sweep=rows, spread=max(c) / min(c), growth=c[-1] / c[0],
                growth_runs=growth_runs, **extra, dt=args.dt,
                iterations=args.iterations, tolerance=args.tolerance,
                scheme=_scheme(args), precision=precision, kernel_opt=runs[0][0]["kernel_opt"],
                execution=_one_execution((e for r in rows for e in r["executions"]),
                                         "per size"), stir=args.stir,
                equal_work=equal)


def _peer_row(rs: list[dict], ps: list[dict]) -> dict:
    """The peer's figures at one sweep size (``rs``: our runs, ``ps``: the peer's run after
    each): its median real-time factor and ``ratio_to_peer`` as :func:`peer_summary` gives
    them, the median of its cost per floe-step over the runs that succeeded and each run's
    cost (None where it failed); ``error`` where no run succeeded."""
    s = peer_summary([r["realtime_factor"] for r in rs], ps)
    ns = [p["ns_per_floe_step"] for p in ps if p.get("ns_per_floe_step", 0) > 0]
    if "ratio_to_peer" not in s or not ns:
        return {"error": s["peer_pymunk"].get("error", "peer gave no timing")}
    return dict(floes=int(s["peer_pymunk"]["floes"]),
                realtime_factor=s["peer_pymunk"]["realtime_factor"],
                ns_per_floe_step=statistics.median(ns),
                ns_per_floe_step_runs=[p.get("ns_per_floe_step") for p in ps],
                ratio_to_peer=s["ratio_to_peer"])


def _peer_growth(rows: list[dict], peers: list[list[dict]]) -> dict:
    """The peer's growth over the sweep: its last size's median cost per floe-step over its
    first's (None where either failed), and each round's own (None for a round where
    either run failed)."""
    first, last = rows[0]["peer_pymunk"], rows[-1]["peer_pymunk"]
    if "error" in first or "error" in last:
        return dict(peer_growth=None, peer_growth_runs=[])
    per = [b["ns_per_floe_step"] / a["ns_per_floe_step"]
           if a.get("ns_per_floe_step", 0) > 0 and b.get("ns_per_floe_step", 0) > 0 else None
           for a, b in zip(peers[0], peers[-1])]
    return dict(peer_growth=last["ns_per_floe_step"] / first["ns_per_floe_step"],
                peer_growth_runs=per)


def format_sweep(out: dict) -> str:
    """The human-readable lines of ``icetank bench --sweep``."""
    equal = out.get("equal_work", False)
    stir = ""
    if out.get("stir"):
        stir = (f", stirred at {out['stir']} m/s, the speed, contact margin and slop scaled "
                "with the floe length (equal work)" if equal else f", stirred at {out['stir']} m/s")
    stir += f", tolerance={out['tolerance']:g} m/s" if out.get("tolerance") else ""
    stir += f", {out['scheme']}" if out.get("scheme", "jacobi") != "jacobi" else ""
    n_runs = out["sweep"][0]["runs"]
    how_many = (f"median of {n_runs} rounds, each timing every size in turn" if n_runs > 1
                else "one run each")
    lines = [f"cost per floe-step, {out['execution']}/{out['precision']}{_opt_text(out)}, "
             f"dt={out['dt']} s, iterations={out['iterations']}{stir} ({how_many}):"]
    for r in out["sweep"]:
        both = r.get("path_ns_per_floe_step") or {}
        if n_runs > 1:
            ns = r["ns_per_floe_step_runs"]
            how = f" [{min(ns):.0f}-{max(ns):.0f}] {r['execution']}"
        elif both:
            how = f" {r['execution']} (of {_both_text(both)})"
        else:
            how = ""
        at = (f" stir={r['stir']:.4f} margin={1e3 * r['solver']['contact_margin']:.3f}mm"
              if equal else "")
        lines.append(f"  floes={r['floes']:7d}{at} realtime_factor={r['realtime_factor']:8.3f} "
                     f"ns_per_floe_step={r['ns_per_floe_step']:6.0f} "
                     f"contacts_per_floe={r['contacts_per_floe']:.2f}{how}")
        pr = r.get("peer_pymunk")
        if pr is not None and "error" in pr:
            lines.append(f"    peer pymunk: {pr['error']}")
        elif pr is not None:
            pns = [x for x in pr["ns_per_floe_step_runs"] if x is not None]
            rng = f" [{min(pns):.0f}-{max(pns):.0f}]" if len(pr["ns_per_floe_step_runs"]) > 1 else ""
            fail = pr["ns_per_floe_step_runs"].count(None)
            rng += f" ({fail} failed)" if fail else ""
            lines.append(f"    peer pymunk floes={pr['floes']:7d} realtime_factor="
                         f"{pr['realtime_factor']:8.3f} ns_per_floe_step="
                         f"{pr['ns_per_floe_step']:6.0f}{rng}; ratio icetank/pymunk = "
                         f"{pr['ratio_to_peer']:.2f}")
    lines.append(f"spread (max/min ns per floe-step) = {out['spread']:.2f}; growth from "
                 f"{out['sweep'][0]['floes']} to {out['sweep'][-1]['floes']} floes = "
                 f"{out['growth']:.2f}x")
    g = out.get("growth_runs") or []
    if len(g) > 1:
        lines.append("growth in each round: " + " / ".join(f"{x:.2f}x" for x in g)
                     + f" (median {statistics.median(g):.2f}x)")
    if "peer_growth" in out:
        pg = out["peer_growth"]
        if pg is None:
            lines.append("peer pymunk's growth: not measured (a peer run failed)")
        else:
            rows = out["sweep"]
            lines.append(f"peer pymunk's growth from {rows[0]['peer_pymunk']['floes']} to "
                         f"{rows[-1]['peer_pymunk']['floes']} floes = {pg:.2f}x (the same scene "
                         "in Chipmunk2D, one core)")
            per = out.get("peer_growth_runs") or []
            if len(per) > 1:
                lines.append("peer's growth in each round: " + " / ".join(
                    "failed" if x is None else f"{x:.2f}x" for x in per))
    return "\n".join(lines)
