"""Phase: predict and broad phase (uniform grid, counting sort + two-level prefix sum).

Reads: poses and velocities, ``s.f_ext, s.t_ext``, ``s.ninc`` of the last step.
Writes: cleared impulse totals ``s.P``, the predicted velocities into the body blocks ``s.bk``
(through
:mod:`.hydro`: water drag, hydrostatics and vertical damping), the projected world vertices
of moving floes, and on a rebuild step the grid (``s.floe_cell, s.cell_count, s.cell_start,
s.row_total, s.sorted_id, s.sorted_xyr``; cells stored line by line along the tank's
shorter side, :func:`.layout.cell_index`) and the motion sums ``s.dacc, s.racc`` (restarted;
their old values into ``s.dacc_prev, s.racc_prev``).
"""

import taichi as ti

from .hydro import drag_update, vertical_update
from .layout import (
    CELL,
    CUR_X,
    CUR_Y,
    DT,
    GRID_X0,
    GRID_Y0,
    MARGIN,
    N_CTOP,
    N_LIVE,
    N_P,
    N_PAR,
    N_REBUILD,
    N_UNITS,
    NCX,
    NCY,
    SKIP_STILL,
    VERTICAL,
    cell_coords,
    cell_index,
    grid_lines,
)
from .narrowphase import floe_world
from .vessel import vessel_predict


@ti.func
def cell_of(m: ti.template(), p):
    h = m.prm[CELL]
    cx = ti.cast(ti.floor((p[0] - m.prm[GRID_X0]) / h), ti.i32)
    cy = ti.cast(ti.floor((p[1] - m.prm[GRID_Y0]) / h), ti.i32)
    cx = ti.max(0, ti.min(m.gi[NCX] - 1, cx))
    cy = ti.max(0, ti.min(m.gi[NCY] - 1, cy))
    return cx, cy


@ti.func
def vertical_rest(s: ti.template(), a):
    """The floe is exactly at vertical rest (level, at its equilibrium height, no rates)."""
    return (s.z[a] == 0.0 and s.th[a][0] == 0.0 and s.th[a][1] == 0.0 and s.vz[a] == 0.0
            and s.wh[a][0] == 0.0 and s.wh[a][1] == 0.0)


@ti.func
def phase_predict_and_count(m: ti.template(), s: ti.template(), serial: ti.template()):
    ti.loop_config(serialize=serial)
    for a in range(s.si[N_LIVE]):
        predict_floe(m, s, a)
        if s.si[N_REBUILD] >= 1:
            count_floe(m, s, a)


@ti.func
def count_floe(m: ti.template(), s: ti.template(), a):
    """The lists are rebuilt this step: restart floe ``a``'s motion sums (a pair whose
    cached separation carries over is rebased on the old sums, see
    :func:`.narrowphase.build_pair_list`) and count it into its grid cell. Independent of
    :func:`predict_floe` (neither reads what the other writes)."""
    s.dacc_prev[a] = s.dacc[a]
    s.racc_prev[a] = s.racc[a]
    s.dacc[a] = 0.0
    s.racc[a] = 0.0
    cx, cy = cell_of(m, s.x[a])
    c = cell_index(m, cx, cy)
    s.floe_cell[a] = c
    s.floe_slot[a] = ti.atomic_add(s.cell_count[c], 1)


@ti.func
def predict_floe(m: ti.template(), s: ti.template(), a):
    """Floe ``a``'s prediction: impulse totals and contact counts cleared, velocities after
    the external force, water drag and hydrostatics (``s.bk``), world geometry."""
    dt = m.prm[DT]
    # no contact touched the floe last step: its impulse totals are still zero
    if s.ninc[a] != 0 or m.gi[SKIP_STILL] == 0:
        for q in ti.static(range(N_P)):
            s.P[0, a, q] = 0
            s.P[1, a, q] = 0
    s.ninc[a] = 0
    s.moved[a] = -1
    s.cn[a] = 0
    v = s.v[a] + dt * m.inv_m[a] * s.f_ext[a]
    w = s.w[a] + dt * m.inv_i[a] * s.t_ext[a]
    # a floe at vertical rest stays there unless a contact moves it (its hydrostatic
    # load is exactly zero): skip the immersed-volume computation
    vert = m.gi[VERTICAL] == 1 and not vertical_rest(s, a)
    world = s.still[a] == 0 or m.gi[SKIP_STILL] == 0
    # the yaw's cosine and sine, once for the drag, the hydrostatics and the world
    # vertices (only where one of them needs it: a floe at rest in still water, none)
    cs = 1.0
    sn = 0.0
    if world or vert or v[0] != m.prm[CUR_X] or v[1] != m.prm[CUR_Y]:
        cs = ti.cos(s.psi[a])
        sn = ti.sin(s.psi[a])
    v, w = drag_update(m, s, a, v, w, dt, cs, sn)
    vz0 = s.vz[a]
    wh0 = s.wh[a]
    if vert:
        vz0, wh0 = vertical_update(m, s, a, dt, cs, sn)
    s.bk[a] = ti.Vector([v[0], v[1], vz0, wh0[0], wh0[1], w])
    if world:
        floe_world(m, s, a, cs, sn)


@ti.func
def phase_row_scan(m: ti.template(), s: ti.template(), serial: ti.template()):
    """First level of the prefix sum: within each line of the grid (:func:`.grid_lines`)."""
    nl, ll = grid_lines(m)
    ti.loop_config(serialize=serial)
    for r in range(nl * ti.min(s.si[N_REBUILD], 1)):
        acc = 0
        for j in range(ll):
            c = r * ll + j
            s.cell_start[c] = acc
            acc += s.cell_count[c]
        s.row_total[r] = acc


@ti.func
def phase_global_scan_and_vessel_predict(m: ti.template(), s: ti.template()):
    ti.loop_config(serialize=True)
    for _ in range(1):
        s.si[N_UNITS] = 0  # the narrow phase lists this step's contact units
        s.si[N_CTOP] = 0  # and packs their records (serial path)
        s.si[N_PAR] = 1 - s.si[N_PAR]  # the warm-start buffer this step writes
        if s.si[N_REBUILD] >= 1:
            # line totals -> the first sorted position of each line (kept until the next
            # rebuild: the streamed step walks the floes line by line)
            acc = 0
            nl, _ll = grid_lines(m)
            for r in range(nl):
                t = s.row_total[r]
                s.row_total[r] = acc
                acc += t
        vessel_predict(m, s)


@ti.func
def phase_scatter(m: ti.template(), s: ti.template(), serial: ti.template()):
    _nl, ll = grid_lines(m)
    ti.loop_config(serialize=serial)
    for a in range(s.si[N_LIVE] * ti.min(s.si[N_REBUILD], 1)):
        c = s.floe_cell[a]
        pos = s.row_total[c // ll] + s.cell_start[c] + s.floe_slot[a]
        s.sorted_id[pos] = a
        s.sorted_xyr[pos] = ti.Vector([s.x[a][0], s.x[a][1], m.radius[a]])


@ti.kernel
def k_brute_pairs(m: ti.template(), s: ti.template(), out: ti.template()) -> ti.i32:
    """O(N^2) candidate-pair search (bounding circles + margin), the reference for the grid.

    Writes ``out[a] = number of b > a whose bounding circles overlap``.
    """
    margin = m.prm[MARGIN]
    n = s.si[N_LIVE]
    tot = 0
    for a in range(n):
        cnt = 0
        for b in range(a + 1, n):
            d = s.x[b] - s.x[a]
            rr = m.radius[a] + m.radius[b] + margin
            if d.dot(d) < rr * rr:
                cnt += 1
        out[a] = cnt
        tot += cnt
    return tot


@ti.kernel
def k_grid_pairs(m: ti.template(), s: ti.template(), out: ti.template()) -> ti.i32:
    """Candidate pairs from the grid (after :func:`k_broadphase`), same test as brute force."""
    margin = m.prm[MARGIN]
    ncx = m.gi[NCX]
    ncy = m.gi[NCY]
    _nl, ll = grid_lines(m)
    tot = 0
    for a in range(s.si[N_LIVE]):
        cnt = 0
        cx0, cy0 = cell_coords(m, s.floe_cell[a])
        for dy in ti.static(range(-1, 2)):
            for dx in ti.static(range(-1, 2)):
                cx = cx0 + dx
                cy = cy0 + dy
                if 0 <= cx < ncx and 0 <= cy < ncy:
                    cc = cell_index(m, cx, cy)
                    st = s.row_total[cc // ll] + s.cell_start[cc]
                    for q in range(st, st + s.cell_count[cc]):
                        b = s.sorted_id[q]
                        if b > a:
                            d = s.x[b] - s.x[a]
                            rr = m.radius[a] + m.radius[b] + margin
                            if d.dot(d) < rr * rr:
                                cnt += 1
        out[a] = cnt
        tot += cnt
    return tot


@ti.kernel
def k_clear_cells(m: ti.template(), s: ti.template()):
    for c in range(m.ncells_f[None]):
        s.cell_count[c] = 0
