"""The ``icetank`` command-line interface.

Every command that takes a scenario accepts repeated ``--set section.key=value`` overrides.
``--json`` prints one JSON object as the last line of standard output; progress bars and logs go
to standard error. Bad input exits with status 2 and a message naming the file, the key, the value
and the allowed range.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from icetank.scenario import Scenario, ScenarioError, describe_keys, load_scenario

EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _jsonable(obj):
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        np = None
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if np is not None and isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if np is not None and isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _print_summary(summary: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(_jsonable(summary)), flush=True)
        return
    for k, v in summary.items():
        if isinstance(v, float):
            print(f"{k:>28s} = {v:.6g}")
        elif isinstance(v, (list, tuple)):
            vals = ", ".join(f"{x:.6g}" if isinstance(x, float) else str(x) for x in v)
            print(f"{k:>28s} = [{vals}]")
        else:
            print(f"{k:>28s} = {v}")


def _scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
        help="override a scenario value (repeatable), e.g. --set run.duration=30",
    )
    p.add_argument("--json", action="store_true", help="print one JSON summary as the last line")


def _sweep_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="sweep folder (runs/, summary.nc)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="LocalCluster worker processes (default: one per core; 0: run the "
                        "cases one after another in this process, without Dask)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="extra fixed override (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON summary as the last line")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _load(args, extra: list[str] | None = None) -> Scenario:
    return load_scenario(args.scenario, list(args.overrides) + list(extra or []))


# --------------------------------------------------------------------------------------------
# Commands
# --------------------------------------------------------------------------------------------


def cmd_validate(args) -> int:
    if args.keys:
        print(describe_keys())
        return EXIT_OK
    if not args.scenario:
        raise ScenarioError(["validate: give a scenario file (or --keys for the key reference)"])
    sc = _load(args)
    if args.json:
        from icetank.scenario import scenario_to_dict

        print(json.dumps({"valid": True, "path": sc.path, "scenario": scenario_to_dict(sc)}))
    else:
        print(f"# {sc.path}: valid. Resolved scenario (defaults included):")
        print(sc.to_toml())
    return EXIT_OK


def cmd_field(args) -> int:
    from icetank.towing import build_field

    sc = _load(args, [f"ice.seed={args.seed}"] if args.seed is not None else None)
    field, hull, eta_t = build_field(sc)
    rep = field.report()
    out = Path(args.plot) if args.plot else Path("results") / f"{sc.meta.name}_field.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from taichi_ice.field import plot_field

    fig, (ax, axh) = plt.subplots(
        2, 1, figsize=(12, 6), gridspec_kw=dict(height_ratios=[3, 1]), constrained_layout=True
    )
    plot_field(field, ax=ax, hull_polygon_t=hull.polygon_t(eta_t))
    ax.set_title(
        f"{sc.meta.name}: {rep['n_floes']} floes, concentration {rep['concentration']:.3f} "
        f"(target {sc.ice.concentration:.3f})"
    )
    edges, counts = rep["size_histogram"]["edges"], rep["size_histogram"]["counts"]
    axh.bar(edges[:-1], counts, width=[b - a for a, b in zip(edges[:-1], edges[1:])],
            align="edge", edgecolor="k")
    axh.set_xlabel("equivalent floe diameter [m]")
    axh.set_ylabel("floes")
    fig.savefig(out, dpi=120)
    _log(f"wrote {out}")
    rep = dict(rep, figure=str(out))
    _print_summary(rep, args.json)
    return EXIT_OK


def _floe_counts(text: str, what: str) -> list[int]:
    """A comma-separated list of floe counts >= 10 (``what``: the command and option, for the
    error)."""
    try:
        sizes = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        sizes = []
    if not sizes or min(sizes) < 10:
        raise ScenarioError([f"{what} must be a comma-separated list of floe counts >= 10 "
                             f"(got {text!r})"])
    return sizes


def cmd_bench(args) -> int:
    from icetank.bench import format_bench, run_bench_cli

    if not args.stir >= 0:
        raise ScenarioError([f"bench: --stir must be >= 0 m/s (got {args.stir})"])
    if args.floes < 10 or not args.seconds > 0 or not args.dt > 0:
        raise ScenarioError([f"bench: --floes must be >= 10 (got {args.floes}), --seconds and "
                             f"--dt > 0 (got {args.seconds}, {args.dt})"])
    from taichi_ice import SolverParams

    try:  # the solver's own checks, before any kernel runs
        SolverParams(dt=args.dt, iterations=args.iterations, tolerance=args.tolerance,
                     scheme=args.scheme, cpu_parallel=bool(args.cpu_parallel), arch=args.arch)
    except ValueError as e:
        raise ScenarioError([f"bench: {e} (--dt, --iterations, --tolerance, --scheme, "
                             "--cpu-parallel, --arch)"]) from None
    if args.repeat < 1:
        raise ScenarioError([f"bench: --repeat must be >= 1 (got {args.repeat})"])
    if args.equal_work and not (args.sweep and args.stir > 0):
        raise ScenarioError(["bench: --equal-work runs each --sweep size as a scaled copy of "
                             "the first (the --stir speed, contact margin and slop with the "
                             "floe length): give both --sweep and --stir > 0"])
    if args.equal_work and args.peer:
        raise ScenarioError(["bench: --equal-work scales our contact margin and slop with the "
                             "floe length, which the peer's scene cannot follow: run --peer "
                             "without --equal-work"])
    if args.sweep:
        from icetank.bench import format_sweep, run_sweep_cli

        sizes = _floe_counts(args.sweep, "bench: --sweep")
        summary = run_sweep_cli(args, sizes)
        print(format_sweep(summary), flush=True)
        if args.json:
            _print_summary(summary, True)
        return EXIT_OK
    summary = run_bench_cli(args)
    print(format_bench(summary), flush=True)
    if args.json:
        _print_summary(summary, True)
    return EXIT_OK


def cmd_compile(args) -> int:
    from icetank.compile import format_jobs, plan_jobs, run_jobs

    floes = _floe_counts(args.floes, "compile: --floes") if args.floes else []
    if not args.scenarios and not floes:
        raise ScenarioError(["compile: give a scenario file, or --floes for the benchmark "
                             "scene"])
    if args.jobs is not None and args.jobs < 1:
        raise ScenarioError([f"compile: --jobs must be >= 1 (got {args.jobs})"])
    if args.threads is not None and args.threads < 1:
        raise ScenarioError([f"compile: --threads must be >= 1 (got {args.threads})"])
    jobs = plan_jobs(args.scenarios, args.overrides, floes, precision=args.precision,
                     threads=args.threads)
    out = run_jobs(jobs, n_jobs=args.jobs, threads=args.threads)
    print(format_jobs(out), flush=True)
    if args.json:
        _print_summary(out, True)
    return EXIT_OK if out["failed"] == 0 else EXIT_RUN_FAILED


def cmd_count(args) -> int:
    from icetank.count import CountError, format_counts, run_counts

    sizes = _floe_counts(args.floes, "count: --floes")
    if args.steps < 1:
        raise ScenarioError([f"count: --steps must be >= 1 (got {args.steps})"])
    if not args.settle >= 0.0:
        raise ScenarioError([f"count: --settle must be >= 0 s (got {args.settle})"])
    if not args.stir >= 0.0:
        raise ScenarioError([f"count: --stir must be >= 0 m/s (got {args.stir})"])
    if args.equal_work and not args.stir > 0.0:
        raise ScenarioError(["count: --equal-work scales the --stir speed with the floe "
                             "length: give --stir > 0"])
    ll = args.ll_mb
    if not (1 <= ll <= 1024 and ll & (ll - 1) == 0):
        raise ScenarioError([f"count: --ll-mb must be a power of two from 1 to 1024 "
                             f"(callgrind's cache model; got {ll})"])
    try:
        out = run_counts(sizes, stir=args.stir, equal_work=args.equal_work,
                         settle_s=args.settle, steps=args.steps, ll_bytes=ll << 20,
                         kernel_opt=args.kernels, keep_dir=args.keep)
    except CountError as e:
        print(f"icetank count: {e}", file=sys.stderr)
        return EXIT_RUN_FAILED
    print(format_counts(out), flush=True)
    if args.json:
        _print_summary(out, True)
    return EXIT_OK if all(r["same_scene"] for r in out["counts"]) else EXIT_RUN_FAILED


_STATUS_CODE = {"complete": EXIT_OK, "interrupted": EXIT_INTERRUPTED}


def _status_code(status: str) -> int:
    return _STATUS_CODE.get(status, EXIT_RUN_FAILED)


def _option_overrides(args, mapping: dict[str, str]) -> list[str]:
    """``--set`` style overrides from the command's own options (``option -> key``)."""
    extra = []
    for opt, key in mapping.items():
        val = getattr(args, opt, None)
        if val is not None:
            extra.append(f"{key}={val!r}" if not isinstance(val, str) else f'{key}="{val}"')
    return extra


def cmd_tow(args) -> int:
    from icetank.towing import run_towing

    sc = _load(args, _option_overrides(args, {
        "speed": "run.speed", "heading_deg": "run.heading_deg", "duration": "run.duration",
        "seed": "ice.seed", "snapshot_interval": "run.snapshot_interval"}))
    summary, status = run_towing(sc, out=args.out, progress=not args.no_progress)
    _print_summary(summary, args.json)
    return _status_code(status)


def _control_extra(args) -> list[str]:
    return _option_overrides(args, {
        "suite": "control.suite", "observer": "control.observer", "duration": "run.duration",
        "seed": "sensors.seed"})


def cmd_openwater(args) -> int:
    from icetank.openwater import run_openwater

    sc = _load(args, _control_extra(args))
    summary, status = run_openwater(sc, out=args.out, progress=not args.no_progress)
    _print_summary(summary, args.json)
    return _status_code(status)


def cmd_dp(args) -> int:
    from icetank.closed_loop import run_dp

    extra = _control_extra(args)
    if args.ice_seed is not None:
        extra.append(f"ice.seed={args.ice_seed}")
    if args.snapshot_interval is not None:
        extra.append(f"run.snapshot_interval={args.snapshot_interval!r}")
    sc = _load(args, extra)
    summary, status = run_dp(sc, out=args.out, plot=args.plot, progress=not args.no_progress)
    _print_summary(summary, args.json)
    return _status_code(status)


def cmd_calibrate(args) -> int:
    from icetank.calibrate import (
        calibrate,
        close_clients,
        parse_fit_keys,
        read_towing_csv,
        write_calibration,
    )

    sc = _load(args)
    if args.seeds < 1 or args.seeds > 1000:
        raise ScenarioError([f"calibrate: --seeds must be in [1, 1000] (got {args.seeds})"])
    if args.workers is not None and args.workers < 0:
        raise ScenarioError([f"calibrate: --workers must be >= 0 (got {args.workers})"])
    if args.max_evals < 1:
        raise ScenarioError([f"calibrate: --max-evals must be >= 1 (got {args.max_evals})"])
    rows = read_towing_csv(args.data)
    keys = parse_fit_keys(sc, args.fit)
    seeds = [int(sc.ice.seed) + k for k in range(args.seeds)]
    out = Path(args.out or Path("results") / f"{sc.meta.name}_calibrated.toml")
    work = out.with_name(out.stem + "_runs")
    try:
        result = calibrate(sc, rows, keys, seeds, scheduler=args.scheduler,
                           n_workers=args.workers, max_nfev=args.max_evals, work_dir=work)
    except RuntimeError as e:  # a towing run failed: its record is under work/runs
        _log(f"icetank calibrate: {e} (records under {work / 'runs'})")
        return EXIT_RUN_FAILED
    finally:
        close_clients()
    summary = write_calibration(sc, result, out)
    for k, d in summary["fitted"].items():
        _log(f"{k} = {d['value']:.6g} +- {d['stderr']:.2g} (misfit) +- "
             f"{d['stderr_seeds']:.2g} (seeds) (start {d['start']:g})")
    _log(f"wrote {summary['scenario']}, {summary['results']}, {summary['figure']}")
    if args.json:
        _print_summary(summary, True)
    else:
        flat = {f"{k}": d["value"] for k, d in summary["fitted"].items()}
        flat.update({f"{k}_stderr": d["stderr"] for k, d in summary["fitted"].items()})
        flat.update({f"{k}_stderr_seeds": d["stderr_seeds"]
                     for k, d in summary["fitted"].items()})
        flat.update(cost_start=summary["cost_start"], cost=summary["cost"],
                    runs=summary["runs"], scenario=summary["scenario"])
        _print_summary(flat, False)
    return EXIT_OK


def cmd_animate(args) -> int:
    from icetank.animate import animate_results

    summary = animate_results(args.results, args.out, fps=args.fps, every=args.every,
                              progress=not args.json)
    _log(f"wrote {summary['out']} ({summary['frames']} frames, {summary['writer']})")
    summary.pop("snapshot_times")
    _print_summary(summary, args.json)
    return EXIT_OK

def cmd_sweep(args) -> int:
    from icetank.sweep import load_sweep, run_sweep

    spec = load_sweep(args.spec, args.overrides)
    result, status = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler,
                               progress=not args.no_progress)
    _print_summary(result, args.json)
    return _status_code(status)


def cmd_capability(args) -> int:
    from icetank.capability import run_capability_cli

    result, status = run_capability_cli(args)
    _print_summary(result, args.json)
    return _status_code(status)


def cmd_figures(args) -> int:
    from icetank.figures import run_notebooks

    summary = run_notebooks(quick=args.quick, names=args.notebook, timeout=args.timeout)
    _print_summary(summary, args.json)
    return EXIT_OK if summary.get("failed", 0) == 0 else EXIT_RUN_FAILED


# --------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="icetank",
        description="Numerical ice tank and DP development platform (after Kjerstad & Skjetne).",
    )
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="validate a scenario and print it resolved")
    p.add_argument("scenario", nargs="?", help="scenario TOML file")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override a scenario value (repeatable)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON line")
    p.add_argument("--keys", action="store_true", help="list every key with unit and range")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("field", help="generate the scenario's ice field, report and draw it")
    _scenario_args(p)
    p.add_argument("--seed", type=int, help="ice-field seed (ice.seed)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="figure file (default results/NAME_field.png)")
    p.set_defaults(func=cmd_field)

    p = sub.add_parser("bench", help="benchmark the ice tank on the standard scene")
    p.add_argument("--floes", type=int, default=16000, help="number of floes (default 16000)")
    p.add_argument("--seconds", type=float, default=5.0, help="simulated seconds (default 5)")
    p.add_argument("--dt", type=float, default=0.01, help="time step [s] (default 0.01)")
    p.add_argument("--arch", choices=("cpu", "gpu"), default="cpu")
    p.add_argument("--precision", choices=("f32", "f64"), default=None,
                   help="floating-point precision (default: the solver's benchmark default)")
    p.add_argument("--iterations", type=int, default=10, help="contact iterations (default 10)")
    p.add_argument("--tolerance", type=float, default=0.0, metavar="M_S",
                   help="contact solver velocity tolerance (solver.tolerance, m/s, [0, 0.01]; "
                        "default 0: exact)")
    p.add_argument("--scheme", choices=("jacobi", "gauss-seidel"), default="jacobi",
                   help="the contact solve's passes (solver.scheme; default jacobi); "
                        "gauss-seidel: the one-thread or pipelined CPU path only")
    p.add_argument("--repeat", type=int, default=1,
                   help="timed repetitions (>= 1); the median is shown. With --peer each "
                        "repeat runs the peer after ours; with --sweep each repeat is a round "
                        "over every size in turn")
    p.add_argument("--peer", action="store_true",
                   help="also run the pymunk peer scene (needs pymunk) and print the ratio; "
                        "with --sweep, at every size after ours, with the peer's growth")
    p.add_argument("--cpu-parallel", action="store_true",
                   help="CPU: one parallel loop per phase on Taichi's thread pool instead of "
                        "whole periods on one thread (solver.cpu_parallel)")
    p.add_argument("--pipeline", action=argparse.BooleanOptionalAction, default=None,
                   help="CPU: the step on two threads as a pipeline (solver.cpu_pipeline); "
                        "--no-pipeline: on one thread; default: the timed run on both, from "
                        "the same warmed field, and the faster one reported")
    p.add_argument("--stir", type=float, default=0.0, metavar="M_S",
                   help="give every floe a random velocity of this scale first (m/s), so the "
                        "whole field moves (default 0: the field rests ahead of the hull)")
    p.add_argument("--sweep", metavar="N1,N2,...",
                   help="cost per floe-step at each floe count (e.g. 1000,4000,16000,64000) "
                        "instead of one benchmark")
    p.add_argument("--equal-work", action="store_true",
                   help="with --sweep and --stir: make each size a scaled copy of the first "
                        "(the stirring speed, solver.contact_margin and solver.slop times "
                        "sqrt(N1 / N), with the floe length), so that every field does the same "
                        "work per floe and the growth measures the solver, not the scene")
    p.add_argument("--json", action="store_true", help="print one JSON summary as the last line")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("count", help="the bench step's instructions and simulated cache "
                                     "misses per floe-step, counted with callgrind (needs "
                                     "valgrind and a C compiler)")
    p.add_argument("--floes", required=True, metavar="N1,N2,...",
                   help="floe counts of the bench scene; the growth is from the first to the "
                        "last")
    p.add_argument("--stir", type=float, default=0.05, metavar="V",
                   help="stirring speed, m/s (default 0.05, the moving-field bench; 0: at rest)")
    p.add_argument("--equal-work", action="store_true",
                   help="each size a scaled copy of the first, as icetank bench --equal-work")
    p.add_argument("--settle", type=float, default=1.2, metavar="S",
                   help="simulated seconds run natively before the count (default 1.2: the "
                        "bench's warm-up and its 1 s window)")
    p.add_argument("--steps", type=int, default=10, metavar="K",
                   help="steps counted (default 10: the neighbour lists are rebuilt on some "
                        "steps only), after one step that warms the caches")
    p.add_argument("--ll-mb", type=int, default=32, metavar="MB",
                   help="simulated last-level cache, MB, 16-way (default 32: the reference "
                        "machine's L3)")
    p.add_argument("--kernels", choices=("fast", "full"), default="fast",
                   help="ICETANK_KERNEL_OPT of the counted kernels (default fast: compiled in "
                        "seconds, the same results)")
    p.add_argument("--keep", metavar="DIR", help="keep the callgrind dumps in DIR")
    p.add_argument("--json", action="store_true", help="print one JSON summary as the last line")
    p.set_defaults(func=cmd_count)

    p = sub.add_parser("compile", help="compile the kernels of scenarios or bench sizes ahead "
                                       "of a run, several processes at once")
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO",
                   help="scenario TOML files whose runs to compile for")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="SECTION.KEY=VALUE",
                   help="override a value in every scenario (repeatable)")
    p.add_argument("--floes", metavar="N1,N2,...",
                   help="also the benchmark scene at these floe counts (icetank bench --floes "
                        "N, --sweep)")
    p.add_argument("--precision", choices=("f32", "f64"), default="f64",
                   help="the benchmark scene's precision (default f64; a scenario names its "
                        "own)")
    p.add_argument("--jobs", type=int, metavar="N",
                   help="compile processes at a time (default: one per core)")
    p.add_argument("--threads", type=int, metavar="N",
                   help="compile for runs with N CPU threads (ICETANK_CPU_THREADS; a Dask "
                        "sweep gives each worker cores / workers); default this machine's")
    p.add_argument("--json", action="store_true", help="print one JSON summary as the last line")
    p.set_defaults(func=cmd_compile)

    p = sub.add_parser("tow", help="towing test: the carriage tows the vessel through the ice")
    _scenario_args(p)
    p.add_argument("--speed", type=float, metavar="M_S", help="towing speed v_r [m/s]")
    p.add_argument("--heading-deg", type=float, metavar="DEG",
                   help="oblique angle psi_r [deg] (180: ice straight on the bow)")
    p.add_argument("--duration", type=float, metavar="S", help="simulated duration [s]")
    p.add_argument("--seed", type=int, help="ice-field seed (ice.seed)")
    p.add_argument("--out", metavar="FILE.nc", help="results file (default results/NAME_tow.nc)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--snapshot-interval", type=float, metavar="S",
                   help="ice-field snapshots every S seconds (run.snapshot_interval; e.g. 0.5 "
                        "for an animation)")
    p.set_defaults(func=cmd_tow)

    for name, helptext, func in (
        ("openwater", "the DP stack on the control plant model (no ice tank)", cmd_openwater),
        ("dp", "closed-loop DP in managed ice (paper Algorithm 1)", cmd_dp),
    ):
        p = sub.add_parser(name, help=helptext)
        _scenario_args(p)
        p.add_argument("--suite", type=int, choices=(1, 2), help="sensor suite of the controller")
        p.add_argument("--observer", choices=("passive", "kalman"), help="controlling observer")
        p.add_argument("--duration", type=float, metavar="S", help="simulated duration [s]")
        p.add_argument("--seed", type=int, help="sensor-noise seed (sensors.seed)")
        p.add_argument("--out", metavar="FILE.nc", help="results file")
        p.add_argument("--no-progress", action="store_true", help="no progress bar")
        if name == "dp":
            p.add_argument("--snapshot-interval", type=float, metavar="S",
                           help="ice-field snapshots every S seconds (run.snapshot_interval; "
                                "e.g. 0.5 for an animation)")
            p.add_argument("--ice-seed", type=int, help="ice-field seed (ice.seed)")
            p.add_argument("--plot", metavar="FILE.png", help="also draw the run's main figure")
        p.set_defaults(func=func)

    p = sub.add_parser("calibrate", help="fit scenario keys to towing-test data (a CSV)")
    _scenario_args(p)
    p.add_argument("--data", required=True, metavar="TOWING.csv",
                   help="towing data, one row per test (format: README, icetank.calibrate)")
    p.add_argument("--fit", action="append", default=None, metavar="KEY[=LO:HI]",
                   help="a scenario key to fit, with optional bounds (repeatable; default the "
                        "Table 1 drag coefficients water.linear_form_drag, "
                        "water.angular_form_drag, water.skin_friction)")
    p.add_argument("--seeds", type=int, default=2, metavar="S",
                   help="ice seeds per row: ice.seed, ice.seed + 1, ... (default 2); the same "
                        "at every trial point")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="dask.distributed scheduler to run on (default: a local cluster)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local cluster worker processes (default: one per core; 0: no Dask, "
                        "in this process)")
    p.add_argument("--max-evals", type=int, default=30,
                   help="most trial points of the optimiser (default 30)")
    p.add_argument("--out", metavar="FILE.toml",
                   help="calibrated scenario (default results/NAME_calibrated.toml); FILE.json "
                        "and FILE.png are written beside it, every towing run under "
                        "FILE_runs/ (reused by a second call)")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("animate", help="draw a results file's ice snapshots as MP4 or GIF")
    p.add_argument("results", help="results file (.nc) of icetank tow / dp")
    p.add_argument("--out", required=True, metavar="FILE.mp4|FILE.gif",
                   help="animation file; MP4 needs ffmpeg, GIF only Pillow")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    p.add_argument("--every", type=int, default=1, metavar="K",
                   help="draw every K-th snapshot (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON summary as the last line")
    p.set_defaults(func=cmd_animate)

    p = sub.add_parser("sweep", help="run a sweep file's cases on Dask; write DIR/summary.nc")
    p.add_argument("spec", help="sweep TOML file (scenario, command, seeds, set, grid)")
    _sweep_args(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("capability", help="DP capability plot in drifting ice (bisection)")
    _scenario_args(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--directions", type=int, metavar="K",
                   help="number of drift directions relative to the bow (default 8; quick 4)")
    p.add_argument("--seeds", type=int, metavar="S", help="ice seeds per point (default 3)")
    p.add_argument("--failure", metavar="GROUP",
                   help="thruster failure group (thrusters.failure_groups) for the failed "
                        "curve (default thrusters.worst_case_failure; 'none': intact only)")
    p.add_argument("--max-pos-err", type=float, metavar="M",
                   help="position error limit after settling, m model scale (default 0.1)")
    p.add_argument("--max-heading-err-deg", type=float, metavar="DEG",
                   help="heading error limit after settling (default 3)")
    p.add_argument("--max-saturated-fraction", type=float, metavar="F",
                   help="largest fraction of time with saturated thrust (default 0.05)")
    p.add_argument("--settle", type=float, metavar="S", help="settling time [s] (default 30)")
    p.add_argument("--duration", type=float, metavar="S", help="run length [s] (default 120)")
    p.add_argument("--speed-max", type=float, metavar="M_S",
                   help="upper end of the bisection, m/s model scale (default 0.4)")
    p.add_argument("--iterations", type=int, metavar="N", help="bisection steps (default 5)")
    p.add_argument("--quick", action="store_true",
                   help="a short configuration (a few minutes on 2 cores)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="LocalCluster worker processes (default: one per core; 0: no Dask)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use an existing Dask scheduler")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_capability)

    p = sub.add_parser("figures", help="execute the notebooks headless (the figure pipeline)")
    p.add_argument("--quick", action="store_true", help="short configurations (as CI runs them)")
    p.add_argument("--notebook", action="append", default=None, help="only this notebook")
    p.add_argument("--timeout", type=int, default=3600, help="per-notebook timeout [s]")
    p.add_argument("--json", action="store_true", help="print one JSON summary as the last line")
    p.set_defaults(func=cmd_figures)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ScenarioError as e:
        _log("icetank: invalid input:")
        for line in e.problems:
            _log(f"  {line}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _log("icetank: interrupted")
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
