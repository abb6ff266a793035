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
off): :func:`k_advance_serial` (the CPU default: up to ``n`` whole steps in one launch, on
one thread, the phases streamed over the grid lines by :func:`step_streamed` so that a
floe's data are fetched from memory about once per step) and :func:`k_step` (one parallel
loop per phase, one phase after the other: the GPU, or ``solver.cpu_parallel``). Every
reduction across threads is an integer or int64 fixed-point atomic, or an order-free
``atomic_max``, so results do not depend on thread scheduling.
"""

import taichi as ti

from .broadphase import (
    count_floe,
    phase_global_scan_and_vessel_predict,
    phase_predict_and_count,
    phase_row_scan,
    phase_scatter,
    predict_floe,
)
from .contact import phase_solve, sched_begin, sched_limits, sched_mark, sched_run, solve_all
from .integrate import integrate_floe, phase_integrate
from .layout import (
    CELL,
    GRID_COLS,
    GRID_X0,
    GRID_Y0,
    H_NUPREV,
    H_UNDER,
    H_VERT,
    HAS_HULL,
    HULL_R,
    KE_FIX,
    MARGIN,
    N_CRUSH,
    N_FLAG,
    N_HACC,
    N_IDLE,
    N_KEPT,
    N_LATE,
    N_LIVE,
    N_OVERFLOW,
    N_QUIET,
    N_REBUILD,
    N_SD,
    N_SI,
    N_UNITS,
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
    SCHED_BLOCK,
    SKIN,
    TAU_N,
    TAU_X,
    TAU_Y,
    THICK,
    TOW_R,
    TOW_X,
    TOW_Y,
    UL_B,
    VERTICAL,
    grid_lines,
)
from .narrowphase import narrow_floe, phase_narrowphase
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

    The phases and their arithmetic are those of :func:`k_step`, streamed over the grid
    lines (:func:`step_streamed`; the Jacobi passes become a runtime loop, so this compiles
    once whatever ``iters``); the fixed-point reductions make the result bit-identical to
    the threaded path. With ``stop_on_flag`` the launch returns after the first step that
    flags a floe for breaking, so that the host splits it before the next step. Returns
    ``2 * steps_done + flagged``.

    Why one thread: on a small CPU a parallel loop costs 15-40 us to dispatch and to join,
    and the woken worker threads often start late; a step has ``iters + 5`` such loops.
    """
    done = 0
    stop = 0
    ti.loop_config(serialize=True)
    for _ in range(nsteps):
        if stop == 0:
            step_streamed(m, s, iters)
            done += 1
            if stop_on_flag != 0 and s.si[N_FLAG] > 0:
                stop = 1
    flagged = 0
    if s.si[N_FLAG] > 0:
        flagged = 1
    return 2 * done + flagged


@ti.func
def hull_last_line(m: ti.template(), s: ti.template()):
    """The last grid line (:func:`.layout.grid_lines`) that can hold a floe touching the
    vessel this step; -1 without a vessel.

    A floe touches the hull only if its centre is within ``r + HULL_R + margin + h`` of the
    vessel's reference point (the narrow phase's test), and its radius ``r`` is at most half
    a cell. Its line is that of its cell at the last rebuild of the neighbour lists, and it
    has moved at most half the skin since (else the lists would have been rebuilt). One line
    more covers the rounding."""
    last = -1
    if m.gi[HAS_HULL] == 1:
        nl, _ll = grid_lines(m)
        H = s.hull_index
        h = m.prm[CELL]
        p = s.x[H][1] - m.prm[GRID_Y0]
        if m.gi[GRID_COLS] == 1:
            p = s.x[H][0] - m.prm[GRID_X0]
        reach = m.prm[HULL_R] + 0.5 * h + m.prm[MARGIN] + m.prm[THICK] + 0.5 * m.prm[SKIN]
        c = ti.cast(ti.floor((p + reach) / h), ti.i32) + 1
        last = ti.max(0, ti.min(nl - 1, c))
    return last


@ti.func
def line_span(s: ti.template(), L, nl, nlive):
    """Sorted positions ``[start, end)`` of the floes of grid line ``L`` (of ``nl``)."""
    end = nlive
    if L + 1 < nl:
        end = s.row_total[L + 1]
    return s.row_total[L], end


@ti.func
def step_streamed(m: ti.template(), s: ti.template(), iters):
    """One whole step on one thread, its phases streamed over the grid lines: the result of
    the phases one after the other (:func:`k_step`), bit for bit.

    On a rebuild step every floe is first counted into its cell (that gives the order of
    the walk). Then the floes are visited line by line of the grid (the narrow phase's cell
    order), each predicted one line ahead of its narrow phase (which reads its neighbours'
    predictions). After the narrow phase of line ``L``:

    * every floe of lines ``<= L - 1`` has all its contact units listed (its neighbours lie
      within one line), and so have the bodies of the units listed up to line ``L - 2``;
      those units' complete blocks get their limits (:func:`.contact.sched_limits`) and the
      Jacobi passes go on over them (:func:`.contact.sched_run`). Blocks from the first one
      with a vessel unit on wait until the narrow phase is past the vessel
      (:func:`hull_last_line`);
    * a line ``Li`` is integrated once the last pass has solved every unit listed up to line
      ``Li + 2`` (all units of its floes and of their partners) and the narrow phase is past
      line ``Li + 1`` (no later floe reads its pose). A floe touching the vessel waits for
      the end of the step (the vessel's totals are final only then); those are integrated in
      index order, so the breaking flags keep their order.

    So each floe's data are read from memory about once per step instead of once per
    phase. Every unit sees the inputs of the pass-by-pass order, and integration is per
    floe (its reductions are fixed point or order-free maxima)."""
    rebuild = s.si[N_REBUILD]
    if rebuild >= 1:
        # the order of the walk: every floe's cell first (the prediction does not need it)
        for a in range(s.si[N_LIVE]):
            count_floe(m, s, a)
    phase_row_scan(m, s, True)
    phase_global_scan_and_vessel_predict(m, s)
    phase_scatter(m, s, True)
    nl, _ll = grid_lines(m)
    nlive = s.si[N_LIVE]
    H = s.hull_index
    B = SCHED_BLOCK
    buf = (iters + 1) % 2
    last = iters - 1
    hull_last = hull_last_line(m, s)
    sched_begin(s, iters)
    marked = 0  # units recorded in s.blk_last
    nready = 0  # blocks with their limits set
    hi = 0
    hull_blk = 1 << 30  # the first block with a vessel unit
    nint = 0  # lines integrated
    npred = 0  # lines predicted
    for L in range(nl):
        # predicted one line ahead: the narrow phase of line L reads its neighbours'
        while npred < nl and npred <= L + 1:
            k0, k1 = line_span(s, npred, nl, nlive)
            for i in range(k0, k1):
                predict_floe(m, s, s.sorted_id[i])
            npred += 1
        i0, i1 = line_span(s, L, nl, nlive)
        for i in range(i0, i1):
            narrow_floe(m, s, s.sorted_id[i], True)
        nu = s.si[N_UNITS]
        s.line_units[L] = nu
        for u in range(marked, nu):
            if s.ul[u][UL_B] == H:
                hull_blk = ti.min(hull_blk, u // B)
                if L > hull_last:
                    ti.atomic_add(s.si[N_LATE], 1)
        sched_mark(s, marked, nu)
        marked = nu
        nb = (nu + B - 1) // B
        if L + 1 < nl:
            nb = 0
            if L >= 2:
                nb = s.line_units[L - 2] // B
            if L < hull_last:
                nb = ti.min(nb, hull_blk)
        if nb > nready:
            hi = sched_limits(s, nready, nb, hi)
            nready = nb
        sched_run(m, s, iters, nready)
        # integrate the lines that are done; after the last line, "line" nl: the floes that
        # waited, in index order (one call site: every inlined copy costs compile time)
        while nint <= nl and (nint + 2 <= L or L + 1 == nl):
            walk = 1
            j0 = 0
            j1 = nlive
            if nint < nl:
                if s.front[last] * B < s.line_units[ti.min(nint + 2, nl - 1)]:
                    break
                j0, j1 = line_span(s, nint, nl, nlive)
            else:
                walk = 0
            for i in range(j0, j1):
                a = i
                if walk == 1:
                    a = s.sorted_id[i]
                if s.defer[a] == 1 - walk:
                    integrate_floe(m, s, a, buf)
            nint += 1
    if rebuild >= 1:
        for c in range(m.ncells_f[None]):
            s.cell_count[c] = 0
    phase_vessel(m, s, buf)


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
