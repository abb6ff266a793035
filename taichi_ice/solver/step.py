"""The step: the phases in order, as kernels (one thread per period, or a parallel loop per
phase), and the period's bookkeeping kernels.

One time step is, in order:

1. :mod:`.broadphase` -- predict (water drag, hydrostatics, vertical damping: :mod:`.hydro`),
   bin the floes into the grid; the vessel's predicted velocity (:mod:`.vessel`);
2. :mod:`.narrowphase` -- floe-floe (capsule-edge 3-D law on the planar manifold), floe-hull
   (3-D faces and bottom), floe-wall contacts, warm started;
3. :mod:`.contact` -- ``iterations`` Jacobi passes (normal, Coulomb cone, split impulse;
   on the serial path interleaved over blocks of the unit list, :func:`.contact.solve_all`);
4. :mod:`.integrate` -- velocities and poses (6 DOF), friction states, diagnostics and the
   bending check (:mod:`.fracture`); then the vessel (:mod:`.vessel`).

Two ways to run it, with the same arithmetic and bit-identical results (``fast_math`` is
off): :func:`k_advance_serial` (the CPU default: up to ``n`` whole steps in one launch, every
phase a serial loop) and :func:`k_step` (one parallel loop per phase: the GPU, or
``solver.cpu_parallel``). Every reduction across threads is an integer or int64 fixed-point
atomic, or an order-free ``atomic_max``, so results do not depend on thread scheduling.
"""

import taichi as ti

from .broadphase import (
    phase_global_scan_and_vessel_predict,
    phase_predict_and_count,
    phase_row_scan,
    phase_scatter,
)
from .contact import phase_solve, solve_all
from .integrate import phase_integrate
from .layout import (
    H_NUPREV,
    H_UNDER,
    H_VERT,
    KE_FIX,
    N_CRUSH,
    N_FLAG,
    N_HACC,
    N_IDLE,
    N_KEPT,
    N_OVERFLOW,
    N_QUIET,
    N_SD,
    N_SI,
    R_HACC,
    R_KE,
    R_PSI,
    R_SD,
    R_SI,
    R_VX,
    R_VY,
    R_W,
    R_X,
    R_Y,
    TAU_N,
    TAU_X,
    TAU_Y,
    TOW_R,
    TOW_X,
    TOW_Y,
    VERTICAL,
)
from .narrowphase import phase_narrowphase
from .vessel import phase_vessel


@ti.kernel
def k_pre(m: ti.template(), s: ti.template(), serial: ti.template()):
    """Phases 1-2 of a step (broadphase + narrowphase), one launch."""
    phase_predict_and_count(m, s, serial)
    phase_row_scan(m, s, serial)
    phase_global_scan_and_vessel_predict(m, s)
    phase_scatter(m, s, serial)
    phase_narrowphase(m, s, serial)


#: Jacobi passes unrolled per solve launch of the threaded path (a parallel pass needs its own
#: top-level loop, so it cannot be a runtime loop). One: every unrolled copy of the 3-D
#: contact solve adds tens of seconds of compilation, and a launch costs ~20 us.
SOLVE_CHUNK = 1


def k_step(m, s, iters: int):
    """One full time step on the threaded path: ``2 + iters / SOLVE_CHUNK`` launches and
    ``iters + 5`` parallel loops."""
    k_pre(m, s, False)
    for it0 in range(0, iters, SOLVE_CHUNK):
        k_solve(m, s, it0, min(SOLVE_CHUNK, iters - it0), False)
    k_integrate(m, s, iters % 2, False)


@ti.kernel
def k_advance_serial(m: ti.template(), s: ti.template(), nsteps: ti.i32, iters: ti.i32,
                     stop_on_flag: ti.i32) -> ti.i32:
    """Up to ``nsteps`` whole time steps in one launch, every phase on one thread.

    The phases, their order and their arithmetic are those of :func:`k_step` (the Jacobi
    passes become a runtime loop, so this compiles once whatever ``iters``); the fixed-point
    reductions make the result bit-identical to the threaded path. With ``stop_on_flag``
    the launch returns after the first step that flags a floe for breaking, so that the host
    splits it before the next step. Returns ``2 * steps_done + flagged``.

    Why one thread: on a small CPU a parallel loop costs 15-40 us to dispatch and to join,
    and the woken worker threads often start late; a step has ``iters + 5`` such loops.
    """
    done = 0
    stop = 0
    ti.loop_config(serialize=True)
    for _ in range(nsteps):
        if stop == 0:
            phase_predict_and_count(m, s, True)
            phase_row_scan(m, s, True)
            phase_global_scan_and_vessel_predict(m, s)
            phase_scatter(m, s, True)
            phase_narrowphase(m, s, True)
            solve_all(m, s, iters)
            buf = (iters + 1) % 2
            phase_integrate(m, s, buf, True)
            phase_vessel(m, s, buf)
            done += 1
            if stop_on_flag != 0 and s.si[N_FLAG] > 0:
                stop = 1
    flagged = 0
    if s.si[N_FLAG] > 0:
        flagged = 1
    return 2 * done + flagged


@ti.kernel
def k_broadphase(m: ti.template(), s: ti.template(), serial: ti.template()):
    """Phase 1 alone (profiling and tests)."""
    phase_predict_and_count(m, s, serial)
    phase_row_scan(m, s, serial)
    phase_global_scan_and_vessel_predict(m, s)
    phase_scatter(m, s, serial)


@ti.kernel
def k_narrowphase(m: ti.template(), s: ti.template(), serial: ti.template()):
    """Phase 2 alone (profiling and tests)."""
    phase_narrowphase(m, s, serial)


@ti.kernel
def k_solve(m: ti.template(), s: ti.template(), it0: ti.i32, chunk: ti.template(),
            serial: ti.template()):
    """Phase 3: Jacobi passes it0 .. it0 + chunk - 1."""
    phase_solve(m, s, it0, chunk, serial)


@ti.kernel
def k_solve_all(m: ti.template(), s: ti.template(), iters: ti.i32):
    """Phase 3 on one thread, all passes in the serial path's order (:func:`.solve_all`)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        solve_all(m, s, iters)


@ti.kernel
def k_integrate(m: ti.template(), s: ti.template(), parity: ti.i32, serial: ti.template()):
    """Phase 4 (the impulse totals are in buffer ``(iters - 1) % 2``; pass ``iters % 2``)."""
    buf = 1 - parity
    phase_integrate(m, s, buf, serial)
    phase_vessel(m, s, buf)


@ti.kernel
def k_begin_period(s: ti.template(), tau_x: float, tau_y: float, tau_n: float, tow_x: float,
                   tow_y: float, tow_r: float):
    """Set the period's vessel inputs and clear the per-period accumulators (one launch and
    one serial task: a parallel loop per line would cost a thread-pool round trip each)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        s.ctrl[TAU_X] = tau_x
        s.ctrl[TAU_Y] = tau_y
        s.ctrl[TAU_N] = tau_n
        s.ctrl[TOW_X] = tow_x
        s.ctrl[TOW_Y] = tow_y
        s.ctrl[TOW_R] = tow_r
        for q in range(H_NUPREV):
            s.hacc[q] = 0.0
        for q in range(H_VERT, H_UNDER + 1):
            s.hacc[q] = 0.0
        for q in range(N_SD):
            s.sd[q] = 0.0
        s.si[N_CRUSH] = 0
        s.si[N_OVERFLOW] = 0
        s.si[N_QUIET] = 0
        s.si[N_IDLE] = 0
        s.si[N_KEPT] = 0


@ti.func
def kinetic_energy_fix(m: ti.template(), s: ti.template(), serial: ti.template()):
    """Kinetic energy of the live floes (6 DOF) into ``s.ke_fix`` (int64, KE_FIX units per
    J): a fixed-point reduction, so the sum does not depend on the order of the threads."""
    s.ke_fix[None] = 0
    ti.loop_config(serialize=serial)
    for a in range(s.si[0]):
        v = s.v[a]
        wh = s.wh[a]
        e = 0.5 * (m.mass[a] * (v.dot(v) + s.vz[a] * s.vz[a]) + m.inertia[a] * s.w[a] * s.w[a]
                   + m.inertia_h[a] * wh.dot(wh))
        ti.atomic_add(s.ke_fix[None], ti.cast(ti.round(e * KE_FIX), ti.i64))


@ti.kernel
def k_report(m: ti.template(), s: ti.template(), serial: ti.template(),
             out: ti.types.ndarray(dtype=ti.f64, ndim=1)):
    """Pack what a period reports into ``out`` (``N_REP`` float64, layout ``R_HACC ..``): one
    launch writing straight into the host's array. ``serial``: the floe loop on one thread
    (CPU; a period's report is small next to a thread-pool round trip)."""
    kinetic_energy_fix(m, s, serial)
    ti.loop_config(serialize=True)
    for _ in range(1):
        for q in range(N_HACC):
            out[R_HACC + q] = ti.cast(s.hacc[q], ti.f64)
        for q in range(N_SI):
            out[R_SI + q] = ti.cast(s.si[q], ti.f64)
        for q in range(N_SD):
            out[R_SD + q] = ti.cast(s.sd[q], ti.f64)
        H = s.hull_index
        out[R_X] = ti.cast(s.x[H][0], ti.f64)
        out[R_Y] = ti.cast(s.x[H][1], ti.f64)
        out[R_PSI] = ti.cast(s.psi[H], ti.f64)
        out[R_VX] = ti.cast(s.v[H][0], ti.f64)
        out[R_VY] = ti.cast(s.v[H][1], ti.f64)
        out[R_W] = ti.cast(s.w[H], ti.f64)
        out[R_KE] = ti.cast(s.ke_fix[None], ti.f64) / KE_FIX


@ti.kernel
def k_kinetic_energy(m: ti.template(), s: ti.template()) -> ti.f64:
    """Kinetic energy of the live floes (J), fixed-point reduction (deterministic)."""
    kinetic_energy_fix(m, s, False)
    return ti.cast(s.ke_fix[None], ti.f64) / KE_FIX


@ti.func
def set_mobility(m: ti.template(), a):
    """Floe ``a``'s mobility vector ``m.mob[a]`` from its inverse mass and inertias (the
    vertical ones 0 when the floes are locked to the plane)."""
    vf = ti.cast(m.gi[VERTICAL], float)
    im = m.inv_m[a]
    m.mob[a] = ti.Vector([im, im * vf, m.inv_i[a], m.inv_ih[a] * vf])


@ti.kernel
def k_mobilities(m: ti.template(), n: ti.i32):
    """:func:`set_mobility` for floes ``0 .. n-1`` (after the model is filled)."""
    for a in range(n):
        set_mobility(m, a)


@ti.kernel
def k_write_floe(m: ti.template(), s: ti.template(), a: ti.i32,
                 verts: ti.types.ndarray(), nrm: ti.types.ndarray(), nv: ti.i32,
                 props: ti.types.ndarray(), pose: ti.types.ndarray()):
    """Write one floe (breaking): geometry, mass properties and the 6-DOF pose/velocity
    (``pose = [x, y, psi, vx, vy, w, z, th_x, th_y, vz, wh_x, wh_y]``)."""
    for k in range(m.verts.shape[1]):
        m.verts[a, k] = ti.Vector([verts[k, 0], verts[k, 1]])
        m.nrm[a, k] = ti.Vector([nrm[k, 0], nrm[k, 1]])
    m.nv[a] = nv
    s.still[a] = 0
    m.mass[a] = props[0]
    m.inv_m[a] = props[1]
    m.inertia[a] = props[2]
    m.inv_i[a] = props[3]
    m.area[a] = props[4]
    m.radius[a] = props[5]
    m.k_rot[a] = props[6]
    m.break_cap[a] = props[7]
    m.inertia_h[a] = props[8]
    m.inv_ih[a] = props[9]
    m.c_heave[a] = props[10]
    m.c_tilt[a] = props[11]
    m.k_tilt[a] = props[12]
    set_mobility(m, a)
    s.x[a] = ti.Vector([pose[0], pose[1]])
    s.psi[a] = pose[2]
    s.v[a] = ti.Vector([pose[3], pose[4]])
    s.w[a] = pose[5]
    s.z[a] = pose[6]
    s.th[a] = ti.Vector([pose[7], pose[8]])
    s.vz[a] = pose[9]
    s.wh[a] = ti.Vector([pose[10], pose[11]])
    s.fbend[a] = 0.0
    s.f_ext[a] = ti.Vector([0.0, 0.0])
    s.t_ext[a] = 0.0
