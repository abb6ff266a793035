"""Parameter sweeps on Dask: ``icetank sweep SPEC.toml --out DIR``.

A sweep file names a scenario, the command to run (``tow``, ``openwater`` or ``dp``), fixed
overrides, a grid of overrides (any scenario keys, each with a list of values) and a list of
seeds. Every case (one point of the grid times one seed) is one task on ``dask.distributed``:
by default a :class:`distributed.LocalCluster` of worker processes with one thread each (one per
core), or an existing cluster given by its scheduler address.

::

    scenario = "data/dypic/exp4100.toml"   # relative to the sweep file or the working directory
    command = "tow"
    seeds = [1, 2]                         # ice seeds (sensor seeds for openwater)
    set = { "run.duration" = 20.0 }        # fixed overrides
    [grid]                                 # one dimension of summary.nc per key
    "ice.concentration" = [0.55, 0.8]
    "run.speed" = [0.023, 0.047]

Layout of ``DIR``::

    DIR/runs/<key>.nc     the case's results file (as the single command writes it)
    DIR/runs/<key>.json   the case record: status, message, summary, overrides, wall time
    DIR/summary.nc        every case's summary, one dimension per grid key plus ``seed``

``<key>`` is a hash of the command and the *resolved* scenario (every key, defaults included),
so a second call with the same spec (or another spec that reaches the same scenario) skips the
cases already done. A case that fails is recorded with its message and does not stop the others
(it is tried again on the next call). The worker sends the results file back to the client,
which writes it at once: finished cases are never lost, and the workers need no shared file
system (a Kubernetes cluster works as well as one started by dask-jobqueue on an HPC system).

The same case run serially (:func:`execute_case` in this process) gives the same summary bit for
bit: a case is a pure function of its resolved scenario.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import difflib
import hashlib
import itertools
import json
import os
import signal
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from icetank.scenario import ScenarioError, _toml_value, load_scenario, parse_scenario

__all__ = [
    "COMMANDS",
    "SweepSpec",
    "Case",
    "load_sweep",
    "parse_sweep",
    "make_cases",
    "case_key",
    "execute_case",
    "Engine",
    "run_sweep",
    "build_summary",
]

COMMANDS = ("tow", "openwater", "dp")
#: the scenario key that ``seeds`` sets, per command (overridable with ``seed_key``)
DEFAULT_SEED_KEY = {"tow": "ice.seed", "dp": "ice.seed", "openwater": "sensors.seed"}
_SPEC_KEYS = ("scenario", "command", "seeds", "seed_key", "set", "grid")
#: summary entries that are timings, not results (excluded from bit-for-bit comparisons)
TIMING_KEYS = ("realtime_factor", "wall_s",
               "wall_plant_s", "wall_control_s", "wall_other_s",
               # how many checkpoints fit the wall-time share, and which step kernel the
               # chooser (solver.cpu_pipeline_auto) ran, depend on the wall clock
               "checkpoints", "wall_checkpoint_s", "pipelined_launches",
               "one_thread_launches")


# --------------------------------------------------------------------------------------------
# The sweep file
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file.

    Attributes
    ----------
    path : str
        The sweep file ("" when built in code).
    scenario : str
        The scenario file, resolved (relative to the sweep file's folder, else the working
        directory).
    command : str
        ``tow``, ``openwater`` or ``dp``.
    seeds : tuple of int
        Values of ``seed_key``, one dimension ``seed`` of the summary.
    seed_key : str
        The scenario key the seeds set (default ``ice.seed``; ``sensors.seed`` for openwater).
    fixed : tuple of (key, value)
        Overrides applied to every case.
    grid : tuple of (key, tuple of values)
        One dimension of the summary per key, in file order.
    """

    path: str
    scenario: str
    command: str
    seeds: tuple[int, ...]
    seed_key: str
    fixed: tuple[tuple[str, Any], ...] = ()
    grid: tuple[tuple[str, tuple], ...] = ()

    def to_toml(self) -> str:
        """The resolved sweep file (scenario path resolved, every key stated)."""
        lines = [
            f"scenario = {_toml_value(self.scenario)}",
            f"command = {_toml_value(self.command)}",
            f"seeds = {_toml_value(list(self.seeds))}",
            f"seed_key = {_toml_value(self.seed_key)}",
            "set = { " + ", ".join(f"{_toml_value(k)} = {_toml_value(_plain(v))}"
                                   for k, v in self.fixed) + " }",
            "",
            "[grid]",
        ]
        lines += [f"{_toml_value(k)} = {_toml_value(_plain(list(v)))}" for k, v in self.grid]
        return "\n".join(lines) + "\n"


def _plain(v):
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    return v


def override_text(key: str, value: Any) -> str:
    """``key=value`` in the ``--set`` syntax (value written as TOML)."""
    return f"{key}={_toml_value(_plain(value))}"


def parse_sweep(text: str, source: str = "<sweep>", extra_set: list[str] | tuple = ()
                ) -> SweepSpec:
    """Parse and validate sweep TOML text; every problem names the file and the key.

    ``extra_set`` are ``key=value`` overrides (``icetank sweep --set``) added to ``set``.
    """
    from icetank.scenario import parse_override

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([f"{source}: TOML syntax error: {e}"]) from None
    probs: list[str] = []

    def bad(key, msg):
        probs.append(f"{source}: {key}: {msg}")

    for k in data:
        if k not in _SPEC_KEYS:
            near = difflib.get_close_matches(k, _SPEC_KEYS, n=1, cutoff=0.5)
            hint = f"; did you mean '{near[0]}'?" if near else ""
            bad(k, f"unknown key{hint} (valid keys: {', '.join(_SPEC_KEYS)})")
    command = data.get("command")
    if command not in COMMANDS:
        bad("command", f"value {command!r} is not allowed: one of "
                       + ", ".join(repr(c) for c in COMMANDS))
        command = None
    scen = data.get("scenario")
    scen_path = ""
    if not isinstance(scen, str) or not scen:
        bad("scenario", f"value {scen!r}: expected the path of a scenario file (a string)")
    else:
        base = Path(source).parent if source not in ("<sweep>", "") else Path(".")
        cands = [Path(scen)] if Path(scen).is_absolute() else [base / scen, Path(scen)]
        found = [c for c in cands if c.is_file()]
        if not found:
            bad("scenario", f"scenario file {scen!r} not found (looked for "
                            + " and ".join(repr(str(c)) for c in cands) + ")")
        else:
            scen_path = str(found[0])
    seeds = data.get("seeds")  # None: the scenario's own seed, one case per grid point
    if seeds is None:
        pass
    elif not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in seeds):
        bad("seeds", f"value {seeds!r}: expected a non-empty array of integers in "
                     "[0, 9223372036854775807]")
        seeds = [1]
    elif len(set(seeds)) != len(seeds):
        bad("seeds", f"value {seeds!r} repeats a seed: each seed must appear once")
    seed_key = data.get("seed_key", DEFAULT_SEED_KEY.get(command or "tow"))
    if not isinstance(seed_key, str) or seed_key.count(".") < 1:
        bad("seed_key", f"value {seed_key!r}: expected a scenario key such as 'ice.seed'")
        seed_key = "ice.seed"
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        bad("set", f"value {fixed!r}: expected a table of scenario key = value")
        fixed = {}
    fixed = dict(fixed)
    for ov in extra_set:
        parts, value = parse_override(ov)
        fixed[".".join(parts)] = value
    grid = data.get("grid", {})
    if not isinstance(grid, dict):
        bad("grid", f"value {grid!r}: expected a table of scenario key = [values]")
        grid = {}
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            bad(f"grid.{k!r}", f"value {v!r}: expected a non-empty array of values")
        if k in fixed:
            bad(f"grid.{k!r}", "the key is also in 'set': give it in one place only")
        if k == seed_key:
            bad(f"grid.{k!r}", "the key is the seed key: list its values in 'seeds'")
        if k.count(".") < 1:
            bad(f"grid.{k!r}", "expected a scenario key section.key, e.g. 'ice.concentration'")
    for k in fixed:
        if k.count(".") < 1:
            bad(f"set.{k!r}", "expected a scenario key section.key, e.g. 'run.duration'")
    if probs:
        raise ScenarioError(probs)
    if seeds is None:
        seeds = [_scenario_value(scen_path, [override_text(k, _freeze(v))
                                             for k, v in fixed.items()], seed_key, source)]
    spec = SweepSpec(
        path=source if source != "<sweep>" else "", scenario=scen_path, command=command,
        seeds=tuple(int(s) for s in seeds), seed_key=seed_key,
        fixed=tuple((k, _freeze(v)) for k, v in fixed.items()),
        grid=tuple((k, tuple(_freeze(x) for x in v)) for k, v in grid.items()),
    )
    _validate_values(spec)
    return spec


def _scenario_value(path: str, overrides: list[str], key: str, source: str):
    """The value of a dotted scenario key (e.g. ``ice.seed``) in the resolved scenario."""
    obj = load_scenario(path, overrides)
    for part in key.split("."):
        if not hasattr(obj, part):
            raise ScenarioError([f"{source}: seed_key: {key!r} is not a scenario key"])
        obj = getattr(obj, part)
    if isinstance(obj, bool) or not isinstance(obj, int):
        raise ScenarioError([f"{source}: seed_key: {key!r} is not an integer key"])
    return obj


def _freeze(v):
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    if isinstance(v, dict):
        raise ScenarioError([f"sweep value {v!r}: tables are not supported as override values"])
    return v


def load_sweep(path: str | Path, extra_set: list[str] | tuple = ()) -> SweepSpec:
    """Load and validate a sweep file (see :func:`parse_sweep`)."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError([f"{p}: no such sweep file"])
    return parse_sweep(p.read_text(encoding="utf-8"), str(p), extra_set)


def _validate_values(spec: SweepSpec) -> None:
    """Each grid value (and the fixed overrides) on its own must give a valid scenario."""
    fixed = [override_text(k, v) for k, v in spec.fixed]
    probs: list[str] = []

    def check(extra: list[str], where: str) -> None:
        try:
            load_scenario(spec.scenario, fixed + extra)
        except ScenarioError as e:
            probs.extend(f"{spec.path or '<sweep>'}: {where}: {p}" for p in e.problems)

    check([override_text(spec.seed_key, spec.seeds[0])], "set / seeds")
    if probs:
        raise ScenarioError(probs)
    for k, values in spec.grid:
        for v in values:
            check([override_text(k, v)], f"grid.{k!r} = {_toml_value(_plain(v))}")
    for s in spec.seeds[1:]:
        check([override_text(spec.seed_key, s)], f"seeds = {s}")
    if probs:
        raise ScenarioError(probs)


# --------------------------------------------------------------------------------------------
# Cases
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One run: the command, the scenario file, its overrides and the resolved scenario.

    ``index`` places the case in the summary (grid indices, then the seed index); ``key`` is
    :func:`case_key` of the command and the resolved scenario.
    """

    command: str
    scenario: str
    overrides: tuple[str, ...]
    scenario_toml: str
    key: str
    index: tuple[int, ...] = ()
    label: str = ""


def case_key(command: str, scenario_toml: str) -> str:
    """Hash (16 hex digits of SHA-256) of the command and the resolved scenario text."""
    h = hashlib.sha256(f"icetank-case-v1\ncommand = {command}\n{scenario_toml}".encode())
    return h.hexdigest()[:16]


def make_case(command: str, scenario: str, overrides: list[str] | tuple[str, ...],
              index: tuple[int, ...] = (), label: str = "") -> Case:
    """Resolve a scenario with overrides into a :class:`Case` (raises ScenarioError)."""
    sc = load_scenario(scenario, list(overrides))
    text = sc.to_toml()
    return Case(command, str(scenario), tuple(overrides), text, case_key(command, text),
                tuple(index), label)


def make_cases(spec: SweepSpec) -> list[Case]:
    """Every case of the sweep: the grid's product times the seeds, in C order."""
    fixed = [override_text(k, v) for k, v in spec.fixed]
    keys = [k for k, _ in spec.grid]
    axes = [range(len(v)) for _, v in spec.grid] + [range(len(spec.seeds))]
    cases = []
    for idx in itertools.product(*axes):
        ovs = [override_text(k, spec.grid[j][1][i]) for j, (k, i) in enumerate(zip(keys, idx))]
        ovs.append(override_text(spec.seed_key, spec.seeds[idx[-1]]))
        label = ", ".join(ovs)
        cases.append(make_case(spec.command, spec.scenario, fixed + ovs, idx, label))
    return cases


def execute_case(command: str, scenario_toml: str, source: str, overrides: tuple[str, ...],
                 key: str = "") -> dict:
    """Run one case in this process; never raises for a failing run.

    Returns the case record: ``status`` (``complete``, ``failed`` or ``interrupted``),
    ``message``,
    ``summary`` (the command's summary without its ``out`` entry), ``wall_s``, ``worker`` and
    ``results`` (the bytes of the results file, or None).
    """
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"key": key, "command": command, "status": "failed", "message": "",
                           "summary": {}, "results": None, "worker": _worker_name()}
    tmp = tempfile.mkdtemp(prefix="icetank-case-")
    out = os.path.join(tmp, "case.nc")
    try:
        sc = parse_scenario(scenario_toml, source)
        sc = dataclasses.replace(sc, overrides=tuple(overrides))
        summary, status = _run_command(command, sc, out)
        summary = {k: v for k, v in summary.items() if k not in ("out", "figure")}
        rec["summary"] = _plain_summary(summary)
        # "interrupted": Ctrl-C / SIGTERM reached the run (serial engine, or a worker being
        # stopped): not a result, and not a failure of the case either
        rec["status"] = {"complete": "complete", "interrupted": "interrupted"}.get(status,
                                                                                  "failed")
        rec["message"] = str(summary.get("message", ""))
    except ScenarioError as e:
        rec["message"] = "invalid input: " + "; ".join(e.problems)
    except Exception as e:  # a failing case is recorded, never raised
        rec["message"] = f"{type(e).__name__}: {e}"
    finally:
        if os.path.exists(out):
            with open(out, "rb") as f:
                rec["results"] = f.read()
            os.remove(out)
        os.rmdir(tmp)
    rec["wall_s"] = time.perf_counter() - t0
    return rec


@contextlib.contextmanager
def _sigint_ignored():
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: nothing to shield
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _run_command(command: str, sc, out: str):
    """Run one command with xarray's file locks local to this process.

    On a Dask worker xarray would otherwise guard each netCDF write with a lock held by the
    scheduler (its default when a distributed client is about): a round trip per checkpoint,
    and a traceback when the cluster closes during a write (Ctrl-C). The results file is
    private to this case, so a process-local lock is enough.
    """
    try:
        import dask

        local = dask.config.set(scheduler="synchronous")
    except ImportError:  # pragma: no cover - dask is a dependency
        local = contextlib.nullcontext()
    with local:
        if command == "tow":
            from icetank.towing import run_towing

            return run_towing(sc, out=out, progress=False)
        if command == "dp":
            from icetank.closed_loop import run_dp

            return run_dp(sc, out=out, progress=False)
        if command == "openwater":
            from icetank.openwater import run_openwater

            return run_openwater(sc, out=out, progress=False)
    raise ValueError(f"unknown command {command!r}: one of {', '.join(COMMANDS)}")


def _release_taichi() -> None:
    """On a worker before shutdown: end Taichi's runtime (it saves its kernel cache then, so
    the next sweep's workers compile less; killed workers would not)."""
    if "taichi" in sys.modules:
        import taichi as ti

        ti.reset()


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def _plain_summary(summary: dict) -> dict:
    out = {}
    for k, v in summary.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        out[str(k)] = v
    return out


# --------------------------------------------------------------------------------------------
# The engine: skip finished cases, run the rest on Dask (or in this process), keep every result
# --------------------------------------------------------------------------------------------


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class Engine:
    """Runs cases, skipping those already done under ``out_dir/runs``.

    Parameters
    ----------
    out_dir : path
        The sweep folder; records and results files go to ``out_dir/runs``.
    workers : int or None
        Worker processes of the LocalCluster (default: one per core). 0: run the cases one
        after another in this process, without Dask.
    scheduler : str or None
        Address of an existing Dask scheduler (``tcp://host:8786``); overrides ``workers``.
    progress : bool
        A progress bar on standard error that counts cases.
    """

    def __init__(self, out_dir: str | Path, workers: int | None = None,
                 scheduler: str | None = None, progress: bool = True):
        self.out_dir = Path(out_dir)
        self.runs = self.out_dir / "runs"
        self.runs.mkdir(parents=True, exist_ok=True)
        if workers is not None and workers < 0:
            raise ScenarioError([f"sweep: --workers must be >= 0 (got {workers})"])
        self.workers = workers
        self.scheduler = scheduler
        self.progress = progress
        self._client = None
        self._cluster = None
        self.interrupted = False

    # ---- Dask
    def client(self):
        """The Dask client, started on first use."""
        if self._client is None:
            from distributed import Client, LocalCluster

            if self.scheduler:
                try:
                    self._client = Client(self.scheduler, timeout="30s")
                except (OSError, TimeoutError) as e:
                    raise ScenarioError([f"--scheduler {self.scheduler!r}: cannot connect to "
                                         f"the Dask scheduler: {e}"]) from None
            else:
                n = self.workers or os.cpu_count() or 1
                # The worker processes start with SIGINT ignored (inherited), so that Ctrl-C in
                # the terminal reaches only this process, which cancels the cases and closes
                # the cluster cleanly (instead of every worker dying with a traceback).
                # Each worker's Taichi gets its share of the cores: the pipelined step
                # (solver.cpu_pipeline) spins on two threads, and two such workers per core
                # would wait for each other's time slices
                share = max(1, (os.cpu_count() or 1) // n)
                with _sigint_ignored():
                    self._cluster = LocalCluster(n_workers=n, threads_per_worker=1,
                                                 processes=True, dashboard_address=None,
                                                 env={"ICETANK_CPU_THREADS": str(share)})
                self._client = Client(self._cluster)
        return self._client

    def close(self) -> None:
        if self._client is not None:
            if self._cluster is not None:  # our own workers: let Taichi finish first
                try:
                    self._client.run(_release_taichi)
                except Exception:  # noqa: BLE001 - best effort at shutdown
                    pass
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- records
    def record_path(self, key: str) -> Path:
        return self.runs / f"{key}.json"

    def results_path(self, key: str) -> Path:
        return self.runs / f"{key}.nc"

    def load_record(self, key: str) -> dict | None:
        p = self.record_path(key)
        if not p.is_file():
            return None
        try:
            return json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            return None

    def _store(self, case: Case, rec: dict) -> dict:
        data = rec.pop("results", None)
        if data is not None:
            _write_atomic(self.results_path(case.key), data)
            rec["results_file"] = str(Path("runs") / f"{case.key}.nc")
        else:
            rec["results_file"] = ""
        rec.update(key=case.key, scenario=case.scenario, overrides=list(case.overrides),
                   label=case.label,
                   finished=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))
        _write_atomic(self.record_path(case.key), json.dumps(rec, indent=1).encode())
        return rec

    # ---- running
    def run(self, cases: list[Case], desc: str = "cases") -> tuple[dict[str, dict], dict]:
        """Run the cases not done yet; returns ``(records by key, counts)``.

        ``counts`` has ``cases``, ``done`` (finished in this call), ``skipped`` (finished
        before), ``failed`` and ``not_run`` (cancelled by Ctrl-C). Ctrl-C (or SIGTERM) cancels
        the remaining cases and returns what finished, with ``self.interrupted`` set.
        """
        from tqdm import tqdm

        from icetank.runner import sigterm_as_interrupt

        unique: dict[str, Case] = {}
        for c in cases:
            unique.setdefault(c.key, c)
        records: dict[str, dict] = {}
        todo = []
        for key, c in unique.items():
            rec = self.load_record(key)
            if rec is not None and rec.get("status") == "complete" \
                    and self.results_path(key).is_file():
                rec["skipped"] = True
                records[key] = rec
            else:
                todo.append(c)
        counts = dict(cases=len(unique), done=0, skipped=len(records), failed=0, not_run=0)
        bar = tqdm(total=len(unique), initial=len(records), desc=desc, unit="case",
                   file=sys.stderr, disable=not self.progress, dynamic_ncols=True)

        def finish(case: Case, rec: dict) -> None:
            if rec["status"] == "interrupted":  # not a result: the case runs again next time
                raise KeyboardInterrupt
            rec = self._store(case, rec)
            records[case.key] = rec
            if rec["status"] == "complete":
                counts["done"] += 1
            else:
                counts["failed"] += 1
                bar.write(f"icetank sweep: case {case.key} ({case.label}) failed: "
                          f"{rec['message']}", file=sys.stderr)
            bar.update(1)
            bar.set_postfix(failed=counts["failed"], refresh=False)

        futures = {}
        with sigterm_as_interrupt():
            try:
                if todo and self.workers == 0 and not self.scheduler:
                    for c in todo:
                        finish(c, execute_case(c.command, c.scenario_toml, c.scenario,
                                               c.overrides, c.key))
                elif todo:
                    from distributed import as_completed

                    client = self.client()
                    for c in todo:
                        fut = client.submit(execute_case, c.command, c.scenario_toml, c.scenario,
                                            c.overrides, c.key, key=f"icetank-case-{c.key}",
                                            pure=False, retries=0)
                        futures[fut] = c
                    for fut in as_completed(list(futures)):
                        c = futures.pop(fut)
                        try:
                            rec = fut.result()
                        except Exception as e:  # the worker died, the task was lost ...
                            rec = {"status": "failed", "message": f"{type(e).__name__}: {e}",
                                   "summary": {}, "results": None, "wall_s": float("nan")}
                        if rec["status"] == "interrupted":  # the worker was stopped
                            rec["status"] = "failed"
                        finish(c, rec)
            except KeyboardInterrupt:
                self.interrupted = True
                for fut in list(futures):
                    fut.cancel()
                counts["not_run"] = len(unique) - len(records)
                bar.write("icetank sweep: interrupted; cancelled "
                          f"{counts['not_run']} case(s), kept {len(records)}", file=sys.stderr)
        bar.close()
        return records, counts


# --------------------------------------------------------------------------------------------
# The summary dataset
# --------------------------------------------------------------------------------------------


def _coord_values(values: tuple) -> tuple[np.ndarray, bool]:
    """Coordinate values of a grid key: the values themselves if scalars, else TOML text."""
    if all(isinstance(v, bool) for v in values):
        return np.array([int(v) for v in values]), True
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.array(values), True
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=object), True
    return np.array([_toml_value(_plain(v)) for v in values], dtype=object), False


def build_summary(spec: SweepSpec, cases: list[Case], records: dict[str, dict]):
    """The sweep's summary as an xarray Dataset (one dimension per grid key plus ``seed``).

    Numeric summary entries become float variables (NaN where a case has no result); vector
    entries get a trailing dimension (``dof`` for 3-vectors). ``status``, ``message``,
    ``case_key`` and ``results_file`` are string variables over the same dimensions.
    """
    import xarray as xr

    from icetank import __version__

    dims = [k for k, _ in spec.grid] + ["seed"]
    shape = tuple(len(v) for _, v in spec.grid) + (len(spec.seeds),)
    coords = {}
    for k, values in spec.grid:
        cv, _ = _coord_values(values)
        coords[k] = (k, cv, {"long_name": f"scenario key {k}"})
    coords["seed"] = ("seed", np.array(spec.seeds, dtype=np.int64),
                      {"long_name": f"scenario key {spec.seed_key}"})
    status = np.full(shape, "not_run", dtype=object)
    message = np.full(shape, "", dtype=object)
    keys = np.full(shape, "", dtype=object)
    files = np.full(shape, "", dtype=object)
    numeric: dict[str, dict] = {}
    for c in cases:
        keys[c.index] = c.key
        rec = records.get(c.key)
        if rec is None:
            continue
        status[c.index] = rec.get("status", "failed")
        message[c.index] = rec.get("message", "")
        files[c.index] = rec.get("results_file", "")
        if rec.get("status") != "complete":
            continue
        for name, v in rec.get("summary", {}).items():
            if isinstance(v, bool) or name in ("status", "message"):
                continue
            if isinstance(v, (int, float)):
                numeric.setdefault(name, {})[c.index] = float(v)
            elif isinstance(v, list) and v and all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
                numeric.setdefault(name, {})[c.index] = [float(x) for x in v]
    data_vars = {}
    for name, vals in numeric.items():
        lengths = {len(x) if isinstance(x, list) else 0 for x in vals.values()}
        if len(lengths) != 1:
            continue  # inconsistent shapes across cases: not tabulated
        n = lengths.pop()
        if n == 0:
            arr = np.full(shape, np.nan)
            vdims = dims
        else:
            arr = np.full(shape + (n,), np.nan)
            vdims = dims + (["dof"] if n == 3 else [f"{name}_dim"])
        for idx, x in vals.items():
            arr[idx] = x
        data_vars[name] = (vdims, arr, {"long_name": f"summary entry {name}"})
    data_vars["status"] = (dims, status.astype(str), {"long_name": "complete, failed or not_run"})
    data_vars["message"] = (dims, message.astype(str), {"long_name": "failure message"})
    data_vars["case_key"] = (dims, keys.astype(str),
                             {"long_name": "hash of the command and the resolved scenario"})
    data_vars["results_file"] = (dims, files.astype(str),
                                 {"long_name": "results file, relative to the sweep folder"})
    ds = xr.Dataset(data_vars, coords=coords)
    if "dof" in ds.dims:
        ds = ds.assign_coords(dof=["surge", "sway", "yaw"])
    ds.attrs.update(
        title="icetank sweep summary",
        software=f"icetank {__version__}",
        created=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        sweep_toml=spec.to_toml(),
        sweep_path=spec.path,
        scenario_path=spec.scenario,
        command=spec.command,
        seed_key=spec.seed_key,
    )
    return ds


def write_summary(ds, path: Path) -> Path:
    from icetank.results import write_netcdf

    return write_netcdf(ds, path)


def run_sweep(spec: SweepSpec, out_dir: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True) -> tuple[dict, str]:
    """``icetank sweep``: run every case, write ``summary.nc``; returns ``(result, status)``.

    ``result`` has ``cases``, ``done``, ``skipped``, ``failed``, ``not_run``, ``summary`` (the
    path of summary.nc) and ``wall_s``; ``status`` is ``complete``, ``failed`` (some case
    failed) or ``interrupted``.
    """
    t0 = time.perf_counter()
    cases = make_cases(spec)
    out_dir = Path(out_dir)
    with Engine(out_dir, workers=workers, scheduler=scheduler, progress=progress) as eng:
        records, counts = eng.run(cases, desc=f"sweep {Path(spec.path or 'spec').stem}")
        interrupted = eng.interrupted
    ds = build_summary(spec, cases, records)
    path = write_summary(ds, out_dir / "summary.nc")
    result = dict(counts, summary=str(path), wall_s=time.perf_counter() - t0)
    status = "interrupted" if interrupted else ("failed" if counts["failed"] else "complete")
    if status != "complete":
        result["status"] = status
    return result, status

