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
from .contact import (
    phase_solve,
    sched_begin,
    sched_limits,
    sched_mark,
    sched_run,
    sched_shared,
    solve_all,
)
from .integrate import integrate_floe, phase_integrate
from .layout import (
    CELL,
    DU_CLAIM,
    DU_CNT,
    DU_DONE,
    DU_FIX,
    DU_K,
    DU_LINE,
    DU_NU,
    DU_READY,
    DU_REB,
    DU_SOLO,
    DU_STEP,
    DU_STOP,
    DU_WAIT_A,
    DU_WAIT_B,
    FRONT_STRIDE,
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
    MODE,
    N_CRUSH,
    N_FLAG,
    N_HACC,
    N_IDLE,
    N_KEPT,
    N_LATE,
    N_LIVE,
    N_OVERFLOW,
    N_PAR,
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
    SDI_OFF,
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
    rebuild = step_start(m, s)
    nl, _ll = grid_lines(m)
    nlive = s.si[N_LIVE]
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
        npred, marked, hull_blk, nready, hi = walk_line(m, s, L, nl, nlive, hull_last, npred,
                                                        marked, hull_blk, nready, hi)
        sched_run(m, s, iters, nready, s.si[N_UNITS])
        # integrate the lines that are done; after the last line, "line" nl: the floes that
        # waited, in index order (one call site: every inlined copy costs compile time)
        while nint <= nl and (nint + 2 <= L or L + 1 == nl):
            if nint < nl:
                if s.front[last * FRONT_STRIDE] * SCHED_BLOCK < s.line_units[
                        ti.min(nint + 2, nl - 1)]:
                    break
            integrate_line(m, s, nint, nl, nlive, buf, s.si[N_PAR], s.si[MODE])
            nint += 1
    step_end(m, s, rebuild, buf)


@ti.func
def step_start(m: ti.template(), s: ti.template()):
    """The start of a streamed step: on a rebuild step every floe counted into its cell
    first (that gives the order of the walk; the prediction does not need it), the scans,
    the vessel's prediction and the floes scattered in walk order. Returns the rebuild
    flag."""
    rebuild = s.si[N_REBUILD]
    if rebuild >= 1:
        for a in range(s.si[N_LIVE]):
            count_floe(m, s, a)
    phase_row_scan(m, s, True)
    phase_global_scan_and_vessel_predict(m, s)
    phase_scatter(m, s, True)
    return rebuild


@ti.func
def step_end(m: ti.template(), s: ti.template(), rebuild, buf):
    """The end of a streamed step: the cell counts cleared after a rebuild, then the
    vessel (its impulse totals in buffer ``buf``)."""
    if rebuild >= 1:
        for c in range(m.ncells_f[None]):
            s.cell_count[c] = 0
    phase_vessel(m, s, buf)


@ti.func
def walk_line(m: ti.template(), s: ti.template(), L, nl, nlive, hull_last, npred, marked,
              hull_blk, nready, hi):
    """Grid line ``L`` of a streamed step's walk: the floes predicted up to line ``L + 1``
    (the narrow phase of line ``L`` reads its neighbours' predictions), the narrow phase of
    line ``L``, its units recorded for the pass schedule (:func:`.contact.sched_mark`;
    ``s.line_units[L]``, the first block with a vessel unit, the vessel units listed after
    :func:`hull_last_line`), and the limits of the blocks that have become complete
    (:func:`.contact.sched_limits`): every floe of lines ``<= L - 1`` has all its units
    listed, and so have the bodies of the units listed up to line ``L - 2``; blocks from the
    first one with a vessel unit on wait until the walk is past the vessel. Returns the
    walk's running values ``npred, marked, hull_blk, nready, hi`` (lines predicted, units
    marked, the first vessel block, blocks ready, the running maximum of ``s.blk_hi``)."""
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
    H = s.hull_index
    for u in range(marked, nu):
        if s.ul[u][UL_B] == H:
            hull_blk = ti.min(hull_blk, u // SCHED_BLOCK)
            if L > hull_last:
                ti.atomic_add(s.si[N_LATE], 1)
    sched_mark(s, marked, nu)
    marked = nu
    nb = (nu + SCHED_BLOCK - 1) // SCHED_BLOCK
    if L + 1 < nl:
        nb = 0
        if L >= 2:
            nb = s.line_units[L - 2] // SCHED_BLOCK
        if L < hull_last:
            nb = ti.min(nb, hull_blk)
    if nb > nready:
        hi = sched_limits(s, nready, nb, hi)
        nready = nb
    return npred, marked, hull_blk, nready, hi


@ti.func
def integrate_line(m: ti.template(), s: ti.template(), j, nl, nlive, buf, par, mode):
    """Integrate grid line ``j`` of the walk (its floes that do not wait for the vessel);
    "line" ``j = nl``: the floes that waited (:func:`hull_last_line`), in index order, so
    the breaking flags keep their order."""
    walk = 1
    j0 = 0
    j1 = nlive
    if j < nl:
        j0, j1 = line_span(s, j, nl, nlive)
    else:
        walk = 0
    for i in range(j0, j1):
        a = i
        if walk == 1:
            a = s.sorted_id[i]
        if s.defer[a] == 1 - walk:
            integrate_floe(m, s, a, buf, par, mode, True)


#: items per thread in :func:`k_advance_duo`'s loop. Taichi's CPU backend hands a range-for
#: to its threads in tasks of 512 items (measured: a loop of 512 items ran as one task, one
#: of 1 024 as two), so the two roles, at items 0 and DUO_GRAIN, fall in different tasks
DUO_GRAIN = 4096
#: waits (:func:`backoff`, some 100 ns each) thread 0 gives thread 1 to join a launch before
#: it does the launch's steps alone (a thread pool of one thread, or a thread that never
#: starts): about 20 ms
DUO_JOIN_SPINS = 200000
#: the pipelined step's defaults for :func:`k_advance_duo`'s ``batch`` (blocks solved per
#: take of a pass's lock) and ``order`` (1: the second thread scans the passes from the
#: last one down); see docs/performance-log.md, "A tenth round"
SHARE_BATCH = 16
SHARE_ORDER = 1


@ti.func
def aread(s: ti.template(), q):
    """``s.duo[q]`` read with an atomic (sequentially consistent: what the other thread
    wrote before publishing the value is visible after it, and the read cannot be hoisted
    out of a wait loop)."""
    return ti.atomic_add(s.duo[q], 0)


@ti.func
def backoff(seed):
    """Wait some 100 ns (a chain of 32 dependent multiply-adds, seeded at run time so that
    it cannot be folded away) between two looks at the other thread's progress, so that a
    waiting thread does not take the shared cache line away from the working one every few
    cycles. Returns 1."""
    x = ti.cast(seed & 7, float)
    for _ in range(32):
        x = x * 0.5 + 1.0
    return 1 + ti.cast(x > 3.0, ti.i32)  # x tends to 2: always 1


@ti.func
def duo_step(m: ti.template(), s: ti.template(), tid, solo, iters, step, stop_on_flag, batch,
             order):
    """Step ``step`` of a launch of :func:`k_advance_duo` on thread ``tid``: the streamed step
    (:func:`step_streamed`) split between two threads as a pipeline; with ``solo`` thread
    0 does it all, in the serial step's order. Returns 1 when the launch is to stop.

    Thread 0 (the *lead*) does the step's start (cell counts, scans, the vessel's
    prediction) and the walk over the grid lines (prediction, narrow phase, the pass
    schedule's limits); between two lines it solves blocks of the first ``k`` Jacobi
    passes, and after the walk blocks of any pass. Thread 1 (the *tail*) solves blocks of
    any pass from the start, integrates the lines that are done and the floes that waited,
    and does the vessel. A pass's next block goes to whichever thread takes the pass's lock
    first (:func:`.contact.sched_shared`), so both threads drain the passes' trailing window
    together. They share what the walk publishes in ``s.duo`` (blocks ready, units listed,
    lines done) and the passes' fronts, with atomics, which order every write before them;
    the tail finishes the step, and thread 0 starts the next one when the tail is done
    (``DU_DONE``). Pass ``it`` of a block goes only after pass ``it - 1`` has done every
    block sharing a body with it, and one pass is never solved by two threads at once, so
    two blocks solved at the same time never share a body, and each unit sees the inputs
    of the pass-by-pass order: the result is that of :func:`step_streamed` bit for bit,
    whatever ``k`` and the timing. ``k`` moves by one after each step towards the split at
    which neither thread waits for the other (the waits of the last step; ``DU_K``;
    ``DU_WAIT_A``, ``DU_WAIT_B``, ``DU_WAIT_B + 1``: the lead's waits for the tail at the
    step's start, the tail's waits, and those before its first block). With ``solo`` the
    lead runs :func:`.contact.sched_shared` over all passes one block per take, which is
    the one-thread schedule's order (:func:`.contact.sched_run`); one copy of the contact
    solve in the kernel instead of two cut its compilation from about 12 to 7 minutes on
    the 2-core machine."""
    lead = tid == 0
    tail = tid == 1 or solo == 1
    stop = 0
    if lead:
        wa = 0
        if solo == 0:
            while aread(s, DU_DONE) < step:
                wa += backoff(wa)
        s.duo[DU_WAIT_A] = wa
        if aread(s, DU_STOP) != 0:
            stop = 1
    else:
        wt = 0
        while aread(s, DU_STEP) <= step:
            wt += backoff(wt)
    if stop == 0:
        k = iters
        fix = s.duo[DU_FIX]
        if solo == 0:
            if fix > 0:
                s.duo[DU_K] = fix - 1  # both threads write the same value
            k = ti.max(0, ti.min(s.duo[DU_K], iters - 1))
        nl, _ll = grid_lines(m)
        nlive = s.si[N_LIVE]
        mode = s.si[MODE]
        buf = (iters + 1) % 2
        last = iters - 1
        rebuild = 0
        hull_last = -1
        if lead:
            rebuild = step_start(m, s)
            sched_begin(s, iters)
            hull_last = hull_last_line(m, s)
            s.duo[DU_READY] = 0
            s.duo[DU_NU] = 0
            s.duo[DU_LINE] = 0
            s.duo[DU_REB] = rebuild
            ti.atomic_add(s.duo[DU_STEP], 1)  # the step has started: publishes all of it
        else:
            rebuild = s.duo[DU_REB]
        par = s.si[N_PAR]  # set by step_start above
        marked = 0
        nready = 0
        hi = 0
        hull_blk = 1 << 30
        nint = 0
        npred = 0
        nln = 0  # lines walked
        wb = 0  # this thread's waits in the step (backoffs)
        wf = 0  # the tail's waits before the first block of pass 0
        fin = 0
        while fin == 0:
            prog = 0
            if lead and nln < nl:
                npred, marked, hull_blk, nready, hi = walk_line(
                    m, s, nln, nl, nlive, hull_last, npred, marked, hull_blk, nready, hi)
                nln += 1
                if solo == 0:
                    # in this order: the tail reads them in the reverse one
                    ti.atomic_max(s.duo[DU_NU], s.si[N_UNITS])
                    ti.atomic_max(s.duo[DU_LINE], nln)
                    ti.atomic_max(s.duo[DU_READY], nready)
                prog = 1
            rdy = nready
            lines = nln
            nuv = 0
            cq = 0
            if lead:
                nuv = s.si[N_UNITS]
            else:
                rdy = aread(s, DU_READY)
                lines = aread(s, DU_LINE)
                nuv = aread(s, DU_NU)
                cq = DU_CNT
            pk = iters
            bt = batch
            if solo == 1:
                bt = 1  # one block per pass in turn: the one-thread schedule (sched_run)
            elif lead and nln < nl:
                pk = k  # while walking, thread 0 takes only the first k passes
            if pk > 0:
                if sched_shared(m, s, pk, rdy, nuv, cq, tid * order, bt) > 0:
                    prog = 1
            if tail:
                # integrate the lines that are done (as in step_streamed); after the last
                # line, "line" nl: the floes that waited, in index order
                while nint <= nl:
                    fl = s.front[last * FRONT_STRIDE]
                    if solo == 0:
                        fl = ti.atomic_add(s.front[last * FRONT_STRIDE], 0)
                    if nint < nl:
                        if nint + 3 > lines and lines < nl:
                            break
                        if fl * SCHED_BLOCK < s.line_units[ti.min(nint + 2, nl - 1)]:
                            break
                    elif lines < nl or fl * SCHED_BLOCK < nuv:
                        break
                    integrate_line(m, s, nint, nl, nlive, buf, par, mode)
                    nint += 1
                    prog = 1
                if nint > nl:
                    fin = 1
            elif nln == nl:
                if ti.atomic_add(s.front[last * FRONT_STRIDE], 0) * SCHED_BLOCK >= nuv:
                    fin = 1
            if fin == 0 and prog == 0:
                wb += backoff(wb)
                if not lead and s.front[0] == 0:
                    wf += 1
        if not lead:
            s.duo[DU_WAIT_B] = wb
            s.duo[DU_WAIT_B + 1] = wf
        if tail:
            step_end(m, s, rebuild, buf)
            if solo == 0:
                for q in ti.static((N_QUIET, N_IDLE)):
                    s.si[q] += s.duo[DU_CNT + q]
                    s.duo[DU_CNT + q] = 0
                # the next step's split: a pass more for the thread that waited less
                wa = aread(s, DU_WAIT_A)
                if fix > 0:
                    pass
                elif wb > 2 * wa + 8 and k > 0:
                    s.duo[DU_K] = k - 1
                elif wa > 2 * wb + 8 and k < iters - 1:
                    s.duo[DU_K] = k + 1
            if stop_on_flag != 0 and s.si[N_FLAG] > 0:
                stop = 1
                ti.atomic_add(s.duo[DU_STOP], 1)
            ti.atomic_add(s.duo[DU_DONE], 1)  # after everything the step wrote
    return stop


@ti.func
def duo_worker(m: ti.template(), s: ti.template(), tid, nsteps, iters, stop_on_flag, batch,
               order):
    """Thread ``tid``'s part of :func:`k_advance_duo`: join (thread 1 claims ``DU_CLAIM``;
    thread 0 waits for that at most :data:`DUO_JOIN_SPINS` and else claims it itself and
    runs alone), then the steps (:func:`duo_step`). ``DU_SOLO`` set: thread 0 alone at
    once."""
    solo = 0
    live = 1
    if s.duo[DU_SOLO] != 0:
        solo = 1
        if tid == 1:
            live = 0
    elif tid == 1:
        if ti.atomic_add(s.duo[DU_CLAIM], 1) != 0:
            live = 0  # thread 0 has gone on alone
    else:
        sp = 0
        while aread(s, DU_CLAIM) == 0 and sp < DUO_JOIN_SPINS:
            sp += backoff(sp)
        if ti.atomic_add(s.duo[DU_CLAIM], 1) == 0:
            solo = 1
    if live == 1:
        st = 0
        for step in range(nsteps):
            if st == 0:
                st = duo_step(m, s, tid, solo, iters, step, stop_on_flag, batch, order)


@ti.kernel
def k_advance_duo(m: ti.template(), s: ti.template(), nsteps: ti.i32, iters: ti.i32,
                  stop_on_flag: ti.i32, batch: ti.i32, order: ti.i32) -> ti.i32:
    """:func:`k_advance_serial` on two threads (``solver.cpu_pipeline``): up to ``nsteps``
    whole steps in one launch, each split between two threads as a pipeline
    (:func:`duo_step`), with the same result bit for bit. ``batch``: blocks a thread solves
    per take of a pass's lock (:data:`SHARE_BATCH`); ``order = 1``: the second thread scans
    the passes from the last one down (:data:`SHARE_ORDER`). Both are run-time arguments,
    so tuning them recompiles nothing. Returns ``2 * steps_done + flagged``. Needs Taichi's
    thread pool to have at least two threads (else thread 0 runs the launch alone, after
    waiting about 20 ms for the other)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        s.duo[DU_CLAIM] = 0
        s.duo[DU_STEP] = 0
        s.duo[DU_DONE] = 0
        s.duo[DU_STOP] = 0
    for i in range(2 * DUO_GRAIN):
        if i % DUO_GRAIN == 0:
            duo_worker(m, s, i // DUO_GRAIN, nsteps, iters, stop_on_flag, batch, order)
    flagged = 0
    if s.si[N_FLAG] > 0:
        flagged = 1
    return 2 * s.duo[DU_DONE] + flagged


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
            s.sdi[SDI_OFF + q] = 0.0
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
            out[R_SD + q] = ti.cast(ti.max(s.sd[q], s.sdi[SDI_OFF + q]), ti.f64)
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
