"""``icetank count``: the step's instructions and simulated cache misses per floe-step,
counted with callgrind instead of timed.

The 2-core reference machine's speed scatters by up to 2x between minutes, so a timed A/B of
a few per cent, or a growth from 4 000 to 64 000 floes, needs many interleaved rounds. A
count does not scatter: it is a property of the step's inputs. For each floe count this
command builds the bench scene (:func:`taichi_ice.bench.bench_scene`, the one-thread step
kernel), stirs it, advances ``settle_s`` natively, and then, under ``valgrind
--tool=callgrind --cache-sim=yes``, counts ``steps`` steps: one step with the
instrumentation on warms the simulated caches (they start empty), the counts are zeroed,
and the next ``steps`` steps are counted and dumped. The switches are callgrind's client
requests, compiled into a three-function C library at the first use (it needs a C compiler
and ``valgrind/callgrind.h``, Debian's ``valgrind`` package).

Every size also runs once natively first: that compiles (or loads) its kernels outside
valgrind, where compiling is fast, and gives the scene's contact statistics to check the
counted run against. The counted field is not the native one bit for bit: valgrind (3.19)
hides AVX-512 from the programs it runs, so numpy takes other SIMD paths and the field
differs in the last bits from its construction on, and code that picks its instructions by
the CPU (LLVM's JIT of the kernels, where it targets the host) runs its variant without
AVX-512. The two runs are then two realisations of one scene, and ``same_scene`` checks
that the counted run's contact points per floe are within :data:`SAME_SCENE_REL` of the
native run's.

Events per floe-step (callgrind's names): ``Ir`` instructions, ``Dr``/``Dw`` data reads and
writes, ``D1mr``/``D1mw`` first-level data misses, ``DLmr``/``DLmw`` last-level misses (lines
read from memory, 64 B each). The simulated last level defaults to 32 MB, 16-way (the
reference machine's L3); the first level to 32 kB, 8-way. The docs/performance-log.md
section "A thirty-first round" used these counts first.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

__all__ = ["EVENTS", "CountError", "parse_totals", "per_floe_step", "run_counts",
           "format_counts"]

#: callgrind's events with ``--cache-sim=yes``, in its order
EVENTS = ("Ir", "Dr", "Dw", "I1mr", "D1mr", "D1mw", "ILmr", "DLmr", "DLmw")
LINE_BYTES = 64
#: the counted run's contact points per floe against the native run's. The two fields differ
#: in the last bits only (measured at 1 000 and 2 000 floes after 1.2 s: the same contact
#: points and units per floe, to every digit printed); 10 % says the counted run is the
#: bench's scene, not some other state
SAME_SCENE_REL = 0.10
_HELPER_C = """#include <valgrind/callgrind.h>
void icetank_cg_start(void) { CALLGRIND_START_INSTRUMENTATION; }
void icetank_cg_zero(void) { CALLGRIND_ZERO_STATS; }
void icetank_cg_stop(void) { CALLGRIND_STOP_INSTRUMENTATION; CALLGRIND_DUMP_STATS; }
"""
_TAG = "ICETANK_COUNT "


class CountError(RuntimeError):
    """The counting tools are missing, or a counted run failed (the message says which)."""


def parse_totals(path: str) -> dict:
    """The event totals of one callgrind dump: its ``events:`` line names them, its
    ``totals:`` (or, failing that, ``summary:``) line gives them."""
    names, totals, summary = None, None, None
    with open(path) as f:
        for line in f:
            if line.startswith("events:"):
                names = line.split()[1:]
            elif line.startswith("totals:"):
                totals = [int(x) for x in line.split()[1:]]
            elif line.startswith("summary:"):
                summary = [int(x) for x in line.split()[1:]]
    vals = totals if totals is not None else summary
    if names is None or vals is None:
        raise CountError(f"{path}: not a callgrind dump (no events: or totals: line)")
    vals = vals + [0] * (len(names) - len(vals))  # callgrind leaves trailing zeros out
    return dict(zip(names, vals))


def per_floe_step(totals: dict, floes: int, steps: int) -> dict:
    """Each event per floe-step, and ``bytes_from_memory``: the last-level misses, read and
    write, times the 64-byte line."""
    fs = floes * steps
    out = {e: totals.get(e, 0) / fs for e in EVENTS}
    out["bytes_from_memory"] = (out["DLmr"] + out["DLmw"]) * LINE_BYTES
    return out


def _field_digest(tank) -> str:
    """A hash of the floes' positions, headings and velocities: equal digests mean equal
    fields bit for bit."""
    s, nf = tank.s, tank.n_floes
    h = hashlib.sha256()
    for f in (s.x, s.psi, s.v, s.w):
        h.update(f.to_numpy()[:nf].tobytes())
    return h.hexdigest()[:16]


def _worker(n: int, stir: float, solver_kw: dict, settle_s: float, steps: int,
            helper: str | None) -> dict:
    """The counted run, inside its own process (natively when ``helper`` is None)."""
    import ctypes

    from taichi_ice import runtime
    from taichi_ice.bench import bench_scene, stir_field
    from taichi_ice.solver.layout import N_UNITS

    runtime.init("cpu", "f64")
    tank = bench_scene(n, pipeline=False, solver_kw=solver_kw)
    dt = tank.solver.dt
    if stir > 0.0:
        stir_field(tank, stir, 0)
    tank.advance(settle_s)
    tank.advance(dt)  # one more step outside: nothing is loaded lazily inside the count
    lib = ctypes.CDLL(helper) if helper else None
    if lib:
        lib.icetank_cg_start()
    tank.advance(dt)  # counted but not kept: the simulated caches start empty
    if lib:
        lib.icetank_cg_zero()
    tank.advance(steps * dt)
    if lib:
        lib.icetank_cg_stop()
    nf = tank.n_floes
    out = dict(floes=nf, units=int(tank.s.si[N_UNITS]),
               contacts_per_floe=float(tank.s.cn.to_numpy()[:nf].mean()) if nf else 0.0,
               digest=_field_digest(tank), kernel_opt=runtime.kernel_opt())
    tank.close()
    return out


def _tools() -> tuple[str, str]:
    vg = shutil.which("valgrind")
    cc = shutil.which("cc") or shutil.which("gcc")
    missing = [what for what, p in (("valgrind", vg), ("a C compiler (cc or gcc)", cc)) if not p]
    if missing:
        raise CountError("icetank count needs " + " and ".join(missing) + " on PATH "
                         "(Debian: apt install valgrind gcc)")
    return vg, cc


def _build_helper(cc: str, where: str) -> str:
    src, lib = os.path.join(where, "cg_helper.c"), os.path.join(where, "cg_helper.so")
    with open(src, "w") as f:
        f.write(_HELPER_C)
    p = subprocess.run([cc, "-O1", "-shared", "-fPIC", "-o", lib, src], capture_output=True,
                       text=True)
    if p.returncode != 0:
        raise CountError("icetank count: could not build its callgrind helper (it needs "
                         "valgrind/callgrind.h, Debian's valgrind package): "
                         + p.stderr.strip()[-400:])
    return lib


def _run_worker(args: list[str], env: dict, what: str) -> dict:
    p = subprocess.run(args, capture_output=True, text=True, env=env)
    for line in p.stdout.splitlines():
        if line.startswith(_TAG):
            return json.loads(line[len(_TAG):])
    raise CountError(f"icetank count: the {what} run failed (exit {p.returncode}): "
                     + (p.stderr.strip() or p.stdout.strip())[-800:])


def run_counts(sizes: list[int], stir: float = 0.05, equal_work: bool = False,
               settle_s: float = 1.2, steps: int = 10, ll_bytes: int = 32 << 20,
               d1_bytes: int = 32 << 10, kernel_opt: str = "fast",
               keep_dir: str | None = None) -> dict:
    """Count the step at each floe count (see the module's text). ``equal_work``: each size
    as a scaled copy of the first (:func:`taichi_ice.bench.similar_scene`). ``kernel_opt``:
    the kernels counted (``ICETANK_KERNEL_OPT``; ``fast`` compiles in seconds, the same
    results). ``keep_dir``: where the callgrind dumps stay (a temporary folder otherwise)."""
    from taichi_ice.bench import similar_scene

    vg, cc = _tools()
    rows = []
    env = dict(os.environ, ICETANK_KERNEL_OPT=kernel_opt)
    tmp = tempfile.TemporaryDirectory(prefix="icetank-count-")
    where = keep_dir or tmp.name
    os.makedirs(where, exist_ok=True)
    try:
        helper = _build_helper(cc, tmp.name)
        for k, n in enumerate(sizes):
            n_stir, kw = similar_scene(n, sizes[0], stir) if equal_work else (stir, {})
            spec = json.dumps(dict(n=n, stir=n_stir, solver_kw=kw, settle_s=settle_s,
                                   steps=steps))
            base = [sys.executable, "-m", "icetank.count", "--worker", spec]
            t0 = time.perf_counter()
            native = _run_worker(base, env, f"native {n}-floe")
            t1 = time.perf_counter()
            out = os.path.join(where, f"callgrind.{k}.{n}.%p")
            counted = _run_worker(
                [vg, "--tool=callgrind", "--instr-atstart=no", "--cache-sim=yes",
                 f"--I1={d1_bytes},8,{LINE_BYTES}", f"--D1={d1_bytes},8,{LINE_BYTES}",
                 f"--LL={ll_bytes},16,{LINE_BYTES}", f"--callgrind-out-file={out}"]
                + base + ["--helper", helper], env, f"counted {n}-floe")
            dumps = sorted(f for f in os.listdir(where)
                           if f.startswith(f"callgrind.{k}.{n}.") and f.endswith(".1"))
            if not dumps:
                raise CountError(f"icetank count: callgrind left no dump for {n} floes in "
                                 f"{where}")
            totals = parse_totals(os.path.join(where, dumps[-1]))
            nf = counted["floes"]
            cpf, ncpf = counted["contacts_per_floe"], native["contacts_per_floe"]
            same = (abs(cpf - ncpf) <= SAME_SCENE_REL * ncpf if ncpf > 0 else cpf == 0.0)
            rows.append(dict(requested=n, floes=nf, stir=n_stir, solver=kw,
                             contacts_per_floe=cpf, units_per_floe=counted["units"] / max(nf, 1),
                             native_contacts_per_floe=ncpf,
                             native_units_per_floe=native["units"] / max(native["floes"], 1),
                             same_scene=bool(same and nf == native["floes"]),
                             bit_identical=counted["digest"] == native["digest"],
                             per_floe_step=per_floe_step(totals, nf, steps), totals=totals,
                             native_s=t1 - t0, counted_s=time.perf_counter() - t1))
    finally:
        tmp.cleanup()
    a, b = rows[0]["per_floe_step"], rows[-1]["per_floe_step"]
    growth = {e: (b[e] / a[e] if a[e] > 0 else None) for e in ("Ir", "D1mr", "DLmr")}
    return dict(counts=rows, growth=growth, steps=steps, settle_s=settle_s,
                equal_work=equal_work, stir=stir, kernel_opt=kernel_opt,
                ll_bytes=ll_bytes, d1_bytes=d1_bytes, dumps=keep_dir)


def format_counts(out: dict) -> str:
    """The human-readable lines of ``icetank count``."""
    how = "each size a scaled copy of the first" if out["equal_work"] else "one speed"
    lines = [f"per floe-step, one-thread step, {out['steps']} steps after "
             f"{out['settle_s']:g} s, stirred at {out['stir']:g} m/s ({how}); simulated "
             f"D1 {out['d1_bytes'] >> 10} kB, LL {out['ll_bytes'] >> 20} MB; "
             f"{out['kernel_opt']} kernels:"]
    for r in out["counts"]:
        p = r["per_floe_step"]
        same = "" if r["same_scene"] else (
            f"  (NOT the native run's scene: {r['native_contacts_per_floe']:.2f} contact "
            "points per floe there)")
        lines.append(
            f"  floes={r['floes']:7d} contacts_per_floe={r['contacts_per_floe']:.2f} "
            f"units_per_floe={r['units_per_floe']:.2f} instructions={p['Ir']:8.0f} "
            f"data_refs={p['Dr'] + p['Dw']:7.0f} D1_misses={p['D1mr'] + p['D1mw']:6.1f} "
            f"LL_misses={p['DLmr'] + p['DLmw']:6.2f} ({p['bytes_from_memory']:.0f} B from "
            f"memory){same}")
    g = out["growth"]
    first, last = out["counts"][0]["floes"], out["counts"][-1]["floes"]
    fmt = {k: ("-" if v is None else f"{v:.2f}x") for k, v in g.items()}
    lines.append(f"growth from {first} to {last} floes: instructions {fmt['Ir']}, D1 read "
                 f"misses {fmt['D1mr']}, LL read misses {fmt['DLmr']}")
    return "\n".join(lines)


def _main(argv: list[str]) -> int:
    if len(argv) >= 2 and argv[0] == "--worker":
        spec = json.loads(argv[1])
        helper = argv[3] if len(argv) >= 4 and argv[2] == "--helper" else None
        res = _worker(spec["n"], spec["stir"], spec["solver_kw"], spec["settle_s"],
                      spec["steps"], helper)
        print(_TAG + json.dumps(res), flush=True)
        return 0
    print("usage: icetank count --floes N1,N2,... (this module's --worker is internal)",
          file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1:]))
