"""Benchmark of the ice tank on the standard scene (the peer pymunk scene).

75 m x 18 m basin, 80 % concentration, ``n_floes`` floes (:func:`field.standard_bench_field`),
ice-ice friction 0.2, the drillship waterline (:func:`hull.drillship_hull`) towed at 0.2 m/s
from (5, -9) m, dt = 0.01 s, 10 solver iterations. Floes overlapping the hull at the start are
removed (as the peer does).

``realtime_factor`` = simulated seconds per wall second, measured after ``warmup_steps`` steps
(which include the compilation).
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["run_bench", "bench_scene", "remove_overlapping_floes", "time_both_paths",
           "similar_scene"]

HULL_START_T = (5.0, -9.0, 0.0)
TOW_SPEED = 0.2


def remove_overlapping_floes(field, polygon_t: np.ndarray, margin: float = 0.0):
    """Copy of ``field`` without the floes whose polygon intersects ``polygon_t`` (grown by
    ``margin``). Uses shapely."""
    from dataclasses import replace

    import shapely

    hull = shapely.Polygon(polygon_t).buffer(margin)
    polys = field.polygons_t()
    keep = np.ones(field.n_floes, dtype=bool)
    for i in range(field.n_floes):
        n = int(field.n_vertices[i])
        if shapely.Polygon(polys[i, :n]).intersects(hull):
            keep[i] = False
    return replace(field, vertices=field.vertices[keep], n_vertices=field.n_vertices[keep],
                   position_t=field.position_t[keep], angle=field.angle[keep],
                   area=field.area[keep])


def bench_scene(n_floes: int, *, dt: float = 0.01, iterations: int = 10, seed: int = 0,
                breaking: bool = False, cpu_parallel: bool = False, tolerance: float = 0.0,
                pipeline: bool | None = None, scheme: str = "jacobi",
                solver_kw: dict | None = None):
    """Build the standard bench tank (requires :func:`taichi_ice.init` first). ``pipeline``:
    ``solver.cpu_pipeline`` (None: the solver's default); ``scheme``: ``solver.scheme``;
    ``solver_kw``: further :class:`~taichi_ice.params.SolverParams` values (for example
    :func:`similar_scene`'s)."""
    from .field import standard_bench_field
    from .hull import drillship_hull
    from .params import FrictionParams, SolverParams, TankParams
    from .tank import IceTank

    field = standard_bench_field(n_floes, seed=seed)
    hull = drillship_hull()
    c, s = np.cos(HULL_START_T[2]), np.sin(HULL_START_T[2])
    poly = hull.vertices_b @ np.array([[c, s], [-s, c]]) + np.array(HULL_START_T[:2])
    field = remove_overlapping_floes(field, poly, margin=0.01)
    tank = IceTank(field, hull, tank=TankParams(75.0, 18.0, 2.5), friction=FrictionParams(),
                   solver=SolverParams(dt=dt, iterations=iterations, breaking=breaking,
                                       cpu_parallel=cpu_parallel, tolerance=tolerance,
                                       scheme=scheme, **(solver_kw or {}),
                                       **({} if pipeline is None
                                          else dict(cpu_pipeline=bool(pipeline)))))
    tank.reset_vessel(HULL_START_T, (TOW_SPEED, 0.0, 0.0), mode="towing")
    return tank


def run_bench(n_floes: int, seconds: float = 5.0, dt: float = 0.01, arch: str = "cpu",
              precision: str = "f64", iterations: int = 10, warmup_steps: int = 20,
              profile: bool = False, seed: int = 0, cpu_parallel: bool = False,
              stir: float = 0.0, tolerance: float = 0.0, pipeline: bool | str | None = None,
              scheme: str = "jacobi", solver_kw: dict | None = None) -> dict:
    """Time the standard scene.

    ``stir`` (m/s, >= 0) gives every floe a random velocity before the warm-up (each
    component normal with that standard deviation, and a yaw rate of ``stir / radius``), so
    that the whole field moves and collides instead of resting ahead of the hull: the cost of
    a field with no still floes. ``tolerance``: the contact solve's velocity tolerance
    (``solver.tolerance``, m/s; 0: exact). ``pipeline``: ``solver.cpu_pipeline`` (None: the
    solver's default, one thread); ``"auto"``: on the CPU with two threads or more (and not
    ``cpu_parallel`` or ``profile``), the timed run is run on both step kernels from the same
    warmed field (:func:`time_both_paths`) and the faster one's figures are returned;
    elsewhere as None.
    ``scheme``: the contact solve's passes (``solver.scheme``). ``solver_kw``: further
    solver values (:func:`bench_scene`).

    Returns
    -------
    dict with realtime_factor, floes, dt, steps, wall_s, floe_steps_per_s, ns_per_floe_step,
    contacts_per_floe (contact points per floe at the end of the timed run),
    phase_ms_per_step (broadphase, narrowphase, solve, integrate; only with ``profile``:
    a ``ti.sync()`` between phases), arch, precision, execution (``cpu-serial``,
    ``cpu-pipelined``, ``cpu-threaded`` or ``gpu``, see :attr:`IceTank.execution`),
    max_penetration, tau_ice_b; path_ns_per_floe_step: with ``pipeline="auto"`` the timed
    run's cost on each kernel (``serial``, ``pipelined``; empty when only one ran).
    """
    from . import runtime

    runtime.init(arch, precision)
    if not stir >= 0.0:
        raise ValueError(f"stir={stir!r}: must be >= 0 m/s")
    if isinstance(pipeline, str) and pipeline != "auto":
        raise ValueError(f"pipeline={pipeline!r}: must be True, False, None or 'auto'")
    want_both = pipeline == "auto" and not profile
    if pipeline == "auto":
        pipeline = True if want_both else None
    tank = bench_scene(n_floes, dt=dt, iterations=iterations, seed=seed,
                       cpu_parallel=cpu_parallel, tolerance=tolerance, pipeline=pipeline,
                       scheme=scheme, solver_kw=solver_kw)
    # the tank's execution already says whether the pipeline runs here (CPU, not
    # cpu_parallel, two threads or more); elsewhere "auto" is the solver's default
    auto = want_both and tank.execution == "cpu-pipelined"
    if stir > 0.0:
        stir_field(tank, stir, seed)
    tank.advance(warmup_steps * dt)
    steps = int(round(seconds / dt))
    if profile:
        tank.profile = True
        tank.advance(2 * dt)  # compile the per-phase kernels
        for k in tank.phase_s:
            tank.phase_s[k] = 0.0
    both: dict = {}
    execution = tank.execution
    if auto:
        from .pathchoice import PIPELINED, SERIAL

        runs = time_both_paths(tank, steps)
        if not (np.array_equal(runs[SERIAL][1].tau_ice_b, runs[PIPELINED][1].tau_ice_b)
                and runs[SERIAL][1].max_penetration == runs[PIPELINED][1].max_penetration):
            raise RuntimeError("run_bench: the one-thread and the pipelined step kernel gave "
                               "different results (they must agree bit for bit)")
        path = SERIAL if runs[SERIAL][0] < runs[PIPELINED][0] else PIPELINED
        wall, res = runs[path]
        execution = "cpu-serial" if path == SERIAL else "cpu-pipelined"
        both = {p: w / (max(tank.n_floes, 1) * steps) * 1e9 for p, (w, _r) in runs.items()}
    else:
        t0 = time.perf_counter()
        res = tank.advance(steps * dt)
        wall = time.perf_counter() - t0
    nf = tank.n_floes
    # contact points per floe at the end of the timed run (the solve's work is per contact)
    cpf = float(tank.s.cn.to_numpy()[:nf].mean()) if nf else 0.0
    out = dict(
        realtime_factor=steps * dt / wall,
        floes=nf,
        dt=dt,
        steps=steps,
        wall_s=wall,
        floe_steps_per_s=nf * steps / wall,
        ns_per_floe_step=wall / (nf * steps) * 1e9,
        contacts_per_floe=cpf,
        arch=arch,
        execution=execution,
        precision=precision,
        kernel_opt=runtime.kernel_opt(),
        iterations=iterations,
        tolerance=tolerance,
        scheme=scheme,
        stir=stir,
        solver_kw=dict(solver_kw or {}),
        max_penetration=res.max_penetration,
        tau_ice_b=res.tau_ice_b.tolist(),
        phase_ms_per_step={k: v / steps * 1e3 for k, v in tank.phase_s.items()}
        if profile else {},
        path_ns_per_floe_step=both,
    )
    tank.close()
    return out


def similar_scene(n_floes: int, n_ref: int, stir: float) -> tuple[float, dict]:
    """The stirring speed and solver values that make the ``n_floes`` bench field a scaled
    copy of the ``n_ref`` one in its floes' lengths: ``(stir * f, {contact_margin:
    margin * f, slop: slop * f})`` with ``f = sqrt(n_ref / n_floes)`` and the solver's
    default margin and slop.

    The bench fields have one area and concentration at every size, so a floe's length goes
    as ``1 / sqrt(n)``. Stirred at a speed in proportion, a field moves the same number of
    floe lengths per step. The speculative margin (the distance a contact may close within a
    step) and the slop (the band within which floes rest) are lengths that go with the
    distance moved per step, so they scale alike. The neighbour skin, a pure cost setting of
    the solver, stays at its default. So every size does the same work per floe: the
    twenty-ninth round counted 0.75 / 0.74 / 0.73 contact points per floe at the end of a 1 s
    window at 4 000 / 16 000 / 64 000 floes (``icetank bench --sweep 4000,16000,64000 --stir
    0.05 --seconds 1 --equal-work``), against 0.75 / 0.93 / 1.21 with the stirring speed
    scaled alone and 0.75 / 1.23 / 1.75 at one speed."""
    from .params import SolverParams

    f = (n_ref / n_floes) ** 0.5
    d = SolverParams()
    return stir * f, dict(contact_margin=d.contact_margin * f, slop=d.slop * f)


def stir_field(tank, stir: float, seed: int = 0) -> None:
    """Give every floe a random velocity (each component normal with standard deviation
    ``stir``, m/s) and a yaw rate of ``stir / radius`` times a standard normal: the bench's
    ``--stir``."""
    rng = np.random.default_rng(seed + 1)
    n = tank.n_floes
    r = tank._to_user(tank.m.radius.to_numpy()[:n].astype(np.float64))
    tank.set_floe_velocity(rng.normal(0.0, stir, (n, 2)), rng.normal(0.0, 1.0, n) * stir / r)


def compile_bench_kernels(n_floes: int, path: str, precision: str = "f64",
                          seconds: float = 0.2) -> str:
    """Launch every kernel that :func:`run_bench` (both step kernels, the default) launches
    for a field of ``n_floes``, on one step path: ``"pipelined"``, or ``"serial"`` (the
    one-thread step, plus the put-back of :func:`time_both_paths` and the phase-by-phase
    kernels of a profiled run), for ``seconds`` of a
    stirred field. So that one process can compile the one path while another compiles the
    other (``icetank compile --floes``); Taichi keeps both in its cache. Returns the tank's
    execution."""
    from . import runtime
    from .pathchoice import PIPELINED, SERIAL, FixedPath

    if path not in (SERIAL, PIPELINED):
        raise ValueError(f"path={path!r}: allowed {SERIAL!r} or {PIPELINED!r}")
    runtime.init("cpu", precision)
    tank = bench_scene(n_floes, pipeline=True)  # as run_bench(pipeline="auto") builds it
    execution = tank.execution
    if execution == "cpu-pipelined":
        tank.path_chooser = FixedPath(path)
    stir_field(tank, 0.05)
    tank.advance(max(1, int(round(seconds / tank.solver.dt))) * tank.solver.dt)
    if path == SERIAL:
        if execution == "cpu-pipelined":
            _load_fields(tank, _save_fields(tank))
        tank.path_chooser = None
        tank.profile = True  # the phase-by-phase kernels of the CLI's profiled run
        tank.advance(2 * tank.solver.dt)
    tank.s.cn.to_numpy()
    tank.close()
    return execution


def _save_fields(tank) -> dict:
    """Every Taichi field of the tank's model and state as numpy arrays, and its clock."""
    import taichi as ti

    out = {"t": tank.t, "step_count": tank.step_count}
    for part in ("m", "s"):
        for k, f in vars(getattr(tank, part)).items():
            if isinstance(f, (ti.Field, ti.MatrixField)):
                out[(part, k)] = f.to_numpy()
    return out


def _load_fields(tank, saved: dict) -> None:
    """Put back what :func:`_save_fields` took (the floe count must not have changed)."""
    for key, a in saved.items():
        if isinstance(key, tuple):
            getattr(getattr(tank, key[0]), key[1]).from_numpy(a)
    tank.t = saved["t"]
    tank.step_count = saved["step_count"]


def time_both_paths(tank, steps: int) -> dict:
    """Run ``steps`` steps from the tank's present field on the one-thread step kernel,
    put the field back, and run them again on the pipelined kernel: the same simulated
    stretch timed on both (one thread first: on one of this project's 2-core machines a
    one-thread launch right after pipelined ones ran slower for a while, docs/performance-log.md, "A
    fourteenth round"). Each kernel first runs one untimed step (it compiles, or loads from
    Taichi's cache), undone. The tank is left at the end of the pipelined run, which is
    where it would be after ``steps`` steps on either (the kernels agree bit for bit). It
    must be on the pipelined execution (``solver.cpu_pipeline`` with two threads or more),
    and its floe count must not change meanwhile (no breaking); its
    :attr:`~taichi_ice.IceTank.path_chooser` is left None.

    Returns ``{"serial": (wall_s, AdvanceResult), "pipelined": (wall_s, AdvanceResult)}``."""
    from .pathchoice import PIPELINED, SERIAL, FixedPath

    if tank.execution != "cpu-pipelined":
        raise ValueError(f"time_both_paths: the tank's execution is {tank.execution!r}; it "
                         "needs 'cpu-pipelined' (solver.cpu_pipeline, 2+ threads)")
    steps = int(steps)
    if steps < 1:
        raise ValueError(f"steps={steps!r}: must be >= 1")
    n = tank.n_floes
    dt = tank.solver.dt
    saved = _save_fields(tank)
    out = {}
    try:
        for path in (SERIAL, PIPELINED):
            tank.path_chooser = FixedPath(path)
            tank.advance(dt)
            _load_fields(tank, saved)
        for path in (SERIAL, PIPELINED):
            if path == PIPELINED:
                _load_fields(tank, saved)
            tank.path_chooser = FixedPath(path)
            t0 = time.perf_counter()
            res = tank.advance(steps * dt)
            out[path] = (time.perf_counter() - t0, res)
            if tank.n_floes != n:
                raise RuntimeError("time_both_paths: the floe count changed (breaking)")
    finally:
        tank.path_chooser = None
    return out


if __name__ == "__main__":  # pragma: no cover
    import argparse
    import json

    ap = argparse.ArgumentParser()
    ap.add_argument("n_floes", type=int)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--precision", default="f64")
    ap.add_argument("--arch", default="cpu")
    ap.add_argument("--profile", action="store_true")
    a = ap.parse_args()
    print(json.dumps(run_bench(a.n_floes, a.seconds, arch=a.arch, precision=a.precision,
                               profile=a.profile)))
