"""Taichi runtime set-up for the ice tank: one ``ti.init`` per process, never at import.

``init(arch, precision)`` must be called once before any :class:`~taichi_ice.tank.IceTank` is
built. The precision fixes Taichi's ``default_fp``: every ``float`` in the kernels and every
field allocated afterwards uses it.
"""

from __future__ import annotations

import os

import taichi as ti

__all__ = ["init", "restart", "is_initialized", "precision", "arch", "cpu_threads", "kernel_opt",
           "KERNEL_OPTS", "SolverDivergedError", "GPUUnavailableError"]

_STATE: dict = {"initialized": False, "arch": None, "precision": None, "kernel_opt": None}

#: How much of Taichi's own optimisation the kernels get (``init``'s ``kernel_opt``, or the
#: environment variable ``ICETANK_KERNEL_OPT``):
#:
#: * ``"fast"``: Taichi's advanced IR passes off (``advanced_optimization=False``: no
#:   whole-kernel common-subexpression elimination, no store-to-load forwarding or dead-store
#:   elimination over the control-flow graph); LLVM still optimises the code. The solver's
#:   one-thread step kernel compiles in about 20 s instead of about 5 minutes on the 2-core
#:   machine (measured: Taichi's scoped profiler put 88 % of those 5 minutes in the
#:   control-flow-graph passes, and most of the rest in the common-subexpression pass).
#: * ``"full"``: Taichi's defaults.
#:
#: The passes only forward stored values and remove redundant loads, stores and repeated
#: subexpressions; with ``fast_math`` off they cannot change a floating-point result, so both
#: modes give the same results bit for bit (tested). Compiled kernels are cached per mode.
KERNEL_OPTS = ("fast", "full")
#: the mode ``init`` uses when neither its argument nor ``ICETANK_KERNEL_OPT`` names one
DEFAULT_KERNEL_OPT = "full"

#: Size limit (bytes) of Taichi's offline kernel cache that :func:`init` sets, unless the
#: environment variable ``TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES`` sets one. Taichi's own default
#: is 100 MiB with least-recently-used cleaning of a quarter of the files at every exit once
#: the cache is over the limit. The solver's kernels for a few field-size buckets, one-thread
#: and pipelined, plus the test suite's, come to about that (the cache of this project's CI
#: machine held 90 MB in 2 799 files), so every exit evicted kernels that take 6 to 15
#: minutes each to compile again on a 2-core machine, with nothing in the log to say so.
#: Taichi stores the limit as a C ``int``, hence just under 2 GiB.
KERNEL_CACHE_BYTES = 2_000_000_000


class SolverDivergedError(RuntimeError):
    """The ice tank produced a non-finite or exploding state.

    Attributes
    ----------
    t : float
        Simulated time (s) at the end of the step in which the problem was detected.
    """

    def __init__(self, message: str, t: float):
        super().__init__(message)
        self.t = t


class GPUUnavailableError(RuntimeError):
    """``arch="gpu"`` was requested but Taichi found no CUDA/Vulkan/Metal device."""


def init(arch: str = "cpu", precision: str = "f64", *, cpu_threads: int | None = None,
         debug: bool = False, force: bool = False, kernel_opt: str | None = None) -> None:
    """Initialise Taichi for the ice tank.

    Parameters
    ----------
    arch : {"cpu", "gpu"}
        Backend. ``"gpu"`` requires a working CUDA device (int64 atomics are used for the
        deterministic reductions); if none is found :class:`GPUUnavailableError` is raised
        instead of silently running on the CPU.
    precision : {"f64", "f32"}
        Floating point type of all kernels and fields.
    cpu_threads : int, optional
        Number of CPU worker threads (default: the environment variable
        ``ICETANK_CPU_THREADS`` if set, else all cores). With one thread the pipelined step
        (``solver.cpu_pipeline``) falls back to the one-thread step.
    debug : bool
        Taichi debug mode (bounds checks; slow).
    force : bool
        Re-initialise even if already initialised with another configuration (calls
        ``ti.reset()``; every existing tank becomes invalid).
    kernel_opt : {"fast", "full"}, optional
        Taichi's optimisation of the kernels (:data:`KERNEL_OPTS`; default: the environment
        variable ``ICETANK_KERNEL_OPT`` if set, else :data:`DEFAULT_KERNEL_OPT`). The same
        results either way; ``"fast"`` compiles the step kernels 14 to 30 times faster.
    """
    if arch not in ("cpu", "gpu"):
        raise ValueError(f"arch={arch!r}: allowed 'cpu' or 'gpu'")
    if precision not in ("f64", "f32"):
        raise ValueError(f"precision={precision!r}: allowed 'f64' or 'f32'")
    kernel_opt = _kernel_opt(kernel_opt)
    if _STATE["initialized"]:
        same = (_STATE["arch"], _STATE["precision"], _STATE["kernel_opt"]) == (
            arch, precision, kernel_opt)
        if same and not force:
            return
        if not force:
            raise RuntimeError(
                f"taichi_ice already initialised with arch={_STATE['arch']!r}, "
                f"precision={_STATE['precision']!r}, kernel_opt={_STATE['kernel_opt']!r}; "
                "pass force=True to re-initialise")
        ti.reset()
    fp = ti.f64 if precision == "f64" else ti.f32
    # fast_math off: no re-association or fused multiply-add contraction, so that the
    # one-thread and the threaded kernels (compiled differently) agree bit for bit
    kw = dict(default_fp=fp, default_ip=ti.i32, debug=debug, offline_cache=True,
              fast_math=False, log_level=ti.WARN,
              advanced_optimization=(kernel_opt == "full"))
    if not os.environ.get("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", "").strip():
        kw["offline_cache_max_size_of_files"] = KERNEL_CACHE_BYTES
    if cpu_threads is None:
        cpu_threads = env_cpu_threads()
    if cpu_threads is not None and int(cpu_threads) < 1:
        raise ValueError(f"cpu_threads={cpu_threads!r}: must be an integer >= 1")
    if arch == "cpu":
        if cpu_threads is not None:
            kw["cpu_max_num_threads"] = int(cpu_threads)
        ti.init(arch=ti.cpu, **kw)
    else:
        ti.init(arch=ti.cuda, **kw)
        if ti.lang.impl.current_cfg().arch != ti.cuda:
            ti.reset()
            raise GPUUnavailableError(
                "arch='gpu' requested but no CUDA device is available to Taichi; "
                "use arch='cpu'")
    _STATE.update(initialized=True, arch=arch, precision=precision, kernel_opt=kernel_opt,
                  generation=int(_STATE.get("generation", 0)) + 1, ti_kw=kw)


def restart() -> None:
    """Start a new Taichi program with the settings of the last :func:`init`.

    Every field allocated so far is freed (every existing tank becomes invalid) and Taichi's
    field numbering starts again from zero. Taichi's kernel cache key holds the numbers of
    the fields a kernel reads (``SNode`` ids, which only a new program resets), so a tank
    built in a fresh program finds the kernels that a fresh process compiled for it, while
    the same tank built after a tank of another shape class in the same program gets new
    numbers and is compiled again. :class:`~taichi_ice.tank.IceTank` calls this itself when
    that is safe (see ``taichi_ice.tank``); call it by hand only when no field of the old
    program is needed any more.
    """
    _require()
    ti.reset()
    ti.init(arch=ti.cpu if _STATE["arch"] == "cpu" else ti.cuda, **_STATE["ti_kw"])
    _STATE["generation"] = int(_STATE.get("generation", 0)) + 1


def env_cpu_threads() -> int | None:
    """The thread count that ``ICETANK_CPU_THREADS`` names (None when unset or blank); a
    clear error naming the variable for anything but an integer >= 1."""
    raw = os.environ.get("ICETANK_CPU_THREADS", "").strip()
    if not raw:
        return None
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"environment variable ICETANK_CPU_THREADS={raw!r}: must be an "
                         "integer >= 1")
    return n


def _kernel_opt(value: str | None) -> str:
    """The kernel optimisation mode from ``init``'s argument, else ``ICETANK_KERNEL_OPT``,
    else the default; a clear error for anything else."""
    allowed = " or ".join(map(repr, KERNEL_OPTS))
    if value is not None:
        if value not in KERNEL_OPTS:
            raise ValueError(f"kernel_opt={value!r}: allowed {allowed}")
        return value
    raw = os.environ.get("ICETANK_KERNEL_OPT", "").strip()
    if not raw:
        return DEFAULT_KERNEL_OPT
    if raw not in KERNEL_OPTS:
        raise ValueError(f"environment variable ICETANK_KERNEL_OPT={raw!r}: allowed {allowed}")
    return raw


def runtime_token() -> int:
    """Counter of (re-)initialisations (fields of an older runtime are invalid)."""
    return int(_STATE.get("generation", 0))


def cpu_threads() -> int:
    """Threads in Taichi's CPU thread pool (``cpu_threads`` of :func:`init`, else all
    cores)."""
    _require()
    return int(ti.lang.impl.current_cfg().cpu_max_num_threads)


def kernel_opt() -> str:
    """The kernel optimisation mode chosen in :func:`init` ("fast" or "full")."""
    _require()
    return _STATE["kernel_opt"]


def is_initialized() -> bool:
    """True once :func:`init` has run."""
    return bool(_STATE["initialized"])


def precision() -> str:
    """The precision chosen in :func:`init` ("f64" or "f32")."""
    _require()
    return _STATE["precision"]


def arch() -> str:
    """The arch chosen in :func:`init` ("cpu" or "gpu")."""
    _require()
    return _STATE["arch"]


def _require() -> None:
    if not _STATE["initialized"]:
        raise RuntimeError("call taichi_ice.init(arch, precision) before building an IceTank")
