"""Taichi kernels of the ice tank, grouped by phase.

One time step is, in order, the four phases below. They run in one of two ways, with the same
arithmetic and bit-identical results (``fast_math`` is off, see :mod:`taichi_ice.runtime`):

* **one thread, whole periods per launch** (:func:`k_advance_serial`; the CPU default): a
  launch runs up to ``n`` steps with every phase as a serial loop and the Jacobi passes as a
  runtime loop, returning early after a step that flags a floe for breaking. The launch and
  dispatch costs are paid once per period, not per phase.
* **one parallel loop per phase** (:func:`k_step`; the GPU, or ``solver.cpu_parallel`` on the
  CPU): ``iterations + 5`` top-level loops in 4 launches per step. On the 2-core reference
  machine each parallel loop costs 15-40 us to dispatch and join and the worker threads wake
  late: on the benchmark scene this path was slower than the one-thread path at every size
  measured (1k-64k floes); only a fully active 64k field ran faster threaded. It is the
  GPU's path, and the CPU's on machines where threads are cheap.

Still floes
-----------
Three exact shortcuts skip work for floes the last step did not move (``s.still``: the
integration left the pose bit-for-bit unchanged): their world vertices are kept, a floe that
no contact touched (``ninc == 0``) keeps its impulse totals, which are still zero, and a
neighbour pair found separated last step (``s.pe`` holds the separating axis, or
:data:`PE_APART` for bounding circles apart) is skipped while neither floe moves. In a managed
ice field most floes rest, so a step costs mostly what the moving floes cost.

For floes that do move, a pair found separated is skipped on a conservative motion bound:
``s.ps[a, q]`` keeps the separation tested (the bounding-circle gap, or the SAT separation
along the cached axis), and the floes' motion sums at that time; each step adds
``|dx| + radius |dpsi|`` to ``s.dacc`` and ``|dpsi|`` to ``s.racc``. The tested separation can
have fallen by at most ``dD + dR * lever`` since (a point moves by at most ``|dx| + r |dpsi|``,
an edge normal turns by ``dpsi`` over a lever ``<= distance + r_a + r_b + dD``; the circle gap
only by ``dD``), so while that leaves more than ``margin + MOTION_SAFETY`` the full test would
skip the pair too. The sums restart at every neighbour-list rebuild.

The results are bit-identical with all these shortcuts off (``m.gi[SKIP_STILL] = 0``; tests
compare the two, in a towing run and in a field where every floe moves).

1. **broadphase** -- per floe: water drag and external load are applied to the velocity
   (semi-analytically, see :func:`drag_update`), the floe is binned into a uniform grid
   (counting sort: atomic integer counts, a two-level prefix sum over grid rows, scatter).
2. **narrowphase** -- per floe ``a``: candidate floes ``b > a`` from the 3x3 neighbouring cells
   (bounding-circle test), convex polygon vs convex polygon by SAT + reference-face clipping
   (<= 2 contact points, normal, separation), the four tank walls and the hull polygon. The
   contacts are written into slots owned by ``a`` (no atomics on floats).
3. **solve** -- ``iterations`` Jacobi passes of a velocity-level, impulse-based (nonsmooth)
   solver with accumulated-impulse clamping: non-penetration with restitution and speculative
   gaps, Coulomb friction with separate static (stick threshold) and dynamic (sliding)
   coefficients, a crushing cap on the normal impulse, and a split-impulse (pseudo-velocity)
   position correction that never touches the real velocities (no energy is added).
   Mass splitting (each body's mass is divided among its contacts, Tonge et al. 2012) makes the
   Jacobi iteration convergent.
4. **integrate** -- velocities from the accumulated impulses, symplectic Euler for the poses
   (the pseudo-velocity moves the pose only), breaking flags, diagnostics; then the vessel.

Determinism
-----------
Every reduction across threads is an *integer* atomic (counts) or an int64 fixed-point atomic
(impulses, ``FIX = 2**40`` units per N s; the hull load; the kinetic energy), or an order-free
``atomic_max``. Integer addition is associative, so results do not depend on thread scheduling:
the same scene gives bit-identical arrays run after run on one backend. The order of contacts
within a floe's slots may vary, but a contact's computation reads only a snapshot of the body
velocities, so the order never matters. The Jacobi pass ``k`` reads the impulse totals of pass
``k-1`` from one buffer and adds its own and the previous pass's increments into the other
(two ping-pong buffers, one parallel task per pass).

Sloped hull (3-D normal at a hull edge)
---------------------------------------
A hull edge has the outward unit surface normal ``n = (n_h, n_z)``, ``a = |n_h|``,
``c = -n_z >= 0`` (flared: pushes the ice down). The ice in contact is taken to be sliding
*down* the slope as the hull advances (it is submerged), so the friction on the ice acts up the
slope, ``mu_d lambda t_up`` with ``t_up = (c n_h / a, a)``. With the 3-D normal force
``lambda``, the force on the ice is ``lambda n + mu_d lambda t_up``:

* horizontal (along ``n_h / a``): ``lambda_h = lambda (a + mu_d c)`` -- the in-plane
  non-penetration constraint solves for ``lambda_h``;
* vertical: ``F_z = lambda (n_z + mu_d a) = lambda_h (mu_d a - c) / (a + mu_d c)`` (< 0 is
  down); this feeds breaking (``VZ`` in the contact record);
* friction along the waterline is limited by ``mu lambda = mu lambda_h / (a + mu_d c)``.

A wall-sided edge (a = 1, c = 0) reduces to an ordinary contact. The vessel receives the
opposite in-plane impulses; ``tau_ice_b`` is their sum per outer step divided by its length.

Crushing
--------
The normal impulse of every contact point is capped: ``lambda <= sigma_c A_c dt`` with the
contact area ``A_c = h * l / n_points``, ``l = max(manifold length along the face, 2 *
penetration, h)`` (the manifold length is the distance between the two clipped points; the
floor ``h`` gives a vertex contact a crushed width of one ice thickness). For a hull contact the
cap applies to the 3-D normal force (the horizontal cap is ``(a + mu_d c)`` times larger).

Breaking
--------
After the solve, the vertical hull load on each floe ``F_z = sum VZ lambda_h / dt`` is compared
with its bending capacity; a floe with ``-F_z > P_f`` is flagged (with the point and normal of
its strongest hull contact) for the host, which splits it (:mod:`taichi_ice.breaking`).

Sign conventions: a contact's normal ``n`` points from body ``b`` to the owner floe ``a``; the
normal impulse ``+lambda n`` acts on ``a`` and ``-lambda n`` on ``b``. Body index ``HULL`` (=
capacity) is the vessel; ``b = -1`` is a tank wall.
"""


import taichi as ti

# ---- fixed point ---------------------------------------------------------------------------
FIX = 2.0**40  # int64 units per N s (momentum) / per N m s (angular momentum)
INV_FIX = 1.0 / FIX
KE_FIX = 2.0**32  # int64 units per J

# ---- model parameter slots (m.prm) ---------------------------------------------------------
DT, RHO_W, DRAFT, C_LIN, C_SKIN, CUR_X, CUR_Y = 0, 1, 2, 3, 4, 5, 6
MUS_II, MUD_II, MUS_IW, MUD_IW, MUS_IV, MUD_IV = 7, 8, 9, 10, 11, 12
REST, REST_THR, SIG_C, THICK, TANK_L, TANK_W, CELL, MARGIN, SLOP, BETA = (
    13, 14, 15, 16, 17, 18, 19, 20, 21, 22)
HULL_R, VM1, VM2, VM3, VD1, VD2, VD3, MAX_SPEED, GRID_X0, GRID_Y0, SKIN = (
    23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33)
N_PRM = 40
# ---- model int slots (m.gi) ----------------------------------------------------------------
NCX, NCY, KH, HAS_HULL, SKIP_STILL = 0, 1, 2, 3, 4
N_GI = 8
# ---- state int slots (s.si) ----------------------------------------------------------------
N_LIVE, N_OVERFLOW, N_FLAG, N_NAN, MODE, N_CRUSH, N_REBUILD, N_PAIR_OVF = range(8)
N_SI = 10
MODE_TOWING, MODE_DYNAMIC = 0, 1
# ---- state diagnostics (s.sd, reset per advance) -------------------------------------------
MAX_PEN, MAX_CRUSH, MAX_SPD = 0, 1, 2
N_SD = 4
# ---- vessel control (s.ctrl) ---------------------------------------------------------------
TAU_X, TAU_Y, TAU_N, TOW_X, TOW_Y, TOW_R = 0, 1, 2, 3, 4, 5
N_CTRL = 8
# ---- hull load accumulators (s.hacc, reset per advance) ------------------------------------
H_ICE, H_ABS, H_HYD, H_CAR, H_NSTEP, H_NUPREV = 0, 3, 6, 9, 12, 13
N_HACC = 16
# ---- period report (s.rep, written by k_report) ----------------------------------------
R_HACC = 0
R_SI = R_HACC + N_HACC
R_SD = R_SI + N_SI
R_X, R_Y, R_PSI, R_VX, R_VY, R_W, R_KE = range(R_SD + N_SD, R_SD + N_SD + 7)
N_REP = R_KE + 1
# ---- contact record (s.cf[a, k] vector) ----------------------------------------------------
NX, NY, RAX, RAY, RBX, RBY, SEP, LN, LT, LP, KN, KT, TGT, DN, DTG, DP = range(16)
MUS, MUD, CAP, VZ, PX, PY, FR, FAX, FAY, FBX, FBY = range(16, 27)
NCF = 27
# ---- flag record (s.flag_f[q] vector) ------------------------------------------------------
FL_PX, FL_PY, FL_NX, FL_NY, FL_FZ = 0, 1, 2, 3, 4
NFL = 5

BIG = 1.0e30
#: ``s.pe`` code of a neighbour pair whose bounding circles were apart (SAT axes are < 2048)
PE_APART = 4095
#: m; a pair is skipped on the motion bound only with this much to spare over the margin
#: (far above the rounding of the bound in f32 or f64)
MOTION_SAFETY = 5.0e-5
#: m/s; a contact whose tangential relative velocity exceeds this at the end of a step is
#: sliding (dynamic friction next step), otherwise sticking (static friction)
SLIDE_EPS = 2.0e-3


# =============================================================================================
# small helpers
# =============================================================================================
@ti.func
def rot(psi, p):
    c = ti.cos(psi)
    s = ti.sin(psi)
    return ti.Vector([c * p[0] - s * p[1], s * p[0] + c * p[1]])


@ti.func
def cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


@ti.func
def to_fix(x):
    return ti.cast(ti.round(x * FIX), ti.i64)


@ti.func
def body_velocity(m: ti.template(), s: ti.template(), b, buf):
    """Velocity, angular rate, pseudo-velocity and pseudo-rate of body ``b`` from the
    predicted velocity plus the impulse totals in buffer ``buf``. Walls (b < 0) are at rest."""
    v = ti.Vector([0.0, 0.0])
    w = 0.0
    vp = ti.Vector([0.0, 0.0])
    wp = 0.0
    if b >= 0:
        P = ti.Vector([ti.cast(s.P[buf, b, 0], float), ti.cast(s.P[buf, b, 1], float)]) * INV_FIX
        L = ti.cast(s.P[buf, b, 2], float) * INV_FIX
        Pp = ti.Vector([ti.cast(s.P[buf, b, 3], float),
                        ti.cast(s.P[buf, b, 4], float)]) * INV_FIX
        Lp = ti.cast(s.P[buf, b, 5], float) * INV_FIX
        if b == s.hull_index:
            Mi = s.hull_invM[None]
            v = s.v0[b] + Mi @ P
            w = s.w0[b] + s.hull_invI[None] * L
            vp = Mi @ Pp
            wp = s.hull_invI[None] * Lp
        else:
            im = m.inv_m[b]
            ii = m.inv_i[b]
            v = s.v0[b] + im * P
            w = s.w0[b] + ii * L
            vp = im * Pp
            wp = ii * Lp
    return v, w, vp, wp


@ti.func
def body_eff_mass(m: ti.template(), s: ti.template(), b, r, n):
    """n^T M_b^-1 n + (r x n)^2 I_b^-1, times the body's mass-splitting count."""
    k = 0.0
    if b >= 0:
        rn = cross2(r, n)
        cnt = ti.cast(ti.max(s.ninc[b], 1), float)
        if b == s.hull_index:
            k = (n.dot(s.hull_invM[None] @ n) + rn * rn * s.hull_invI[None]) * cnt
        else:
            k = (m.inv_m[b] + rn * rn * m.inv_i[b]) * cnt
    return k


# =============================================================================================
# water drag (documented formulas)
# =============================================================================================
@ti.func
def projected_width(m: ti.template(), a, e_local):
    """Width (m) of floe ``a`` across direction ``e_local`` (unit, floe frame)."""
    lo = BIG
    hi = -BIG
    for k in range(m.nv[a]):
        d = m.verts[a, k].dot(e_local)
        lo = ti.min(lo, d)
        hi = ti.max(hi, d)
    return hi - lo


@ti.func
def drag_update(m: ti.template(), s: ti.template(), a, v, w, dt):
    """Quadratic water drag on floe ``a`` over one step, integrated exactly.

    Translation: ``F = -1/2 rho_w (C_lin * draft * w_perp + C_skin * A) |v_r| v_r`` with
    ``v_r = v - current`` and ``w_perp`` the floe's width across ``v_r``. Over one step with the
    direction of ``v_r`` frozen, ``m dv_r/dt = -k |v_r| v_r`` has the exact solution
    ``v_r(dt) = v_r(0) / (1 + k |v_r(0)| dt / m)`` (unconditionally stable).
    Rotation: ``N = -k_rot |w| w`` with ``k_rot = 1/2 rho_w (C_ang * draft * sum_edges int |s|^3
    ds + C_skin * int_A r^3 dA)`` (the quadratic law integrated over the side faces and the
    bottom, precomputed per floe), integrated the same way.
    """
    cur = ti.Vector([m.prm[CUR_X], m.prm[CUR_Y]])
    vr = v - cur
    sp = vr.norm()
    vn = v
    if sp > 0.0:
        e = ti.Vector([-vr[1], vr[0]]) / sp
        el = rot(-s.psi[a], e)
        wp = projected_width(m, a, el)
        k = 0.5 * m.prm[RHO_W] * (m.prm[C_LIN] * m.prm[DRAFT] * wp + m.prm[C_SKIN] * m.area[a])
        vn = cur + vr / (1.0 + k * sp * dt * m.inv_m[a])
    wn = w / (1.0 + m.k_rot[a] * ti.abs(w) * dt * m.inv_i[a])
    return vn, wn


# =============================================================================================
# phase 1: broadphase (uniform grid, counting sort + two-level prefix sum)
# =============================================================================================
@ti.func
def cell_of(m: ti.template(), p):
    h = m.prm[CELL]
    cx = ti.cast(ti.floor((p[0] - m.prm[GRID_X0]) / h), ti.i32)
    cy = ti.cast(ti.floor((p[1] - m.prm[GRID_Y0]) / h), ti.i32)
    cx = ti.max(0, ti.min(m.gi[NCX] - 1, cx))
    cy = ti.max(0, ti.min(m.gi[NCY] - 1, cy))
    return cx, cy


@ti.func
def phase_predict_and_count(m: ti.template(), s: ti.template(), serial: ti.template()):
    dt = m.prm[DT]
    ti.loop_config(serialize=serial)
    for a in range(s.si[N_LIVE]):
        # no contact touched the floe last step: its impulse totals are still zero
        if s.ninc[a] != 0 or m.gi[SKIP_STILL] == 0:
            for q in ti.static(range(6)):
                s.P[0, a, q] = 0
                s.P[1, a, q] = 0
        s.ninc[a] = 0
        s.cn[a] = 0
        v = s.v[a] + dt * m.inv_m[a] * s.f_ext[a]
        w = s.w[a] + dt * m.inv_i[a] * s.t_ext[a]
        v, w = drag_update(m, s, a, v, w, dt)
        s.v0[a] = v
        s.w0[a] = w
        if s.still[a] == 0 or m.gi[SKIP_STILL] == 0:
            floe_world(m, s, a)
        if s.si[N_REBUILD] == 1:
            # the lists are rebuilt this step (every cached pair forgotten): restart the sums
            s.dacc[a] = 0.0
            s.racc[a] = 0.0
            cx, cy = cell_of(m, s.x[a])
            c = cy * m.gi[NCX] + cx
            s.floe_cell[a] = c
            s.floe_slot[a] = ti.atomic_add(s.cell_count[c], 1)


@ti.func
def phase_row_scan(m: ti.template(), s: ti.template(), serial: ti.template()):
    ncx = m.gi[NCX]
    ti.loop_config(serialize=serial)
    for r in range(m.gi[NCY] * s.si[N_REBUILD]):
        acc = 0
        for cx in range(ncx):
            c = r * ncx + cx
            s.cell_start[c] = acc
            acc += s.cell_count[c]
        s.row_total[r] = acc


@ti.func
def phase_global_scan_and_vessel_predict(m: ti.template(), s: ti.template()):
    ti.loop_config(serialize=True)
    for _ in range(1):
        acc = 0
        for r in range(m.gi[NCY]):
            t = s.row_total[r]
            s.row_total[r] = acc
            acc += t
        vessel_predict(m, s)


@ti.func
def phase_scatter(m: ti.template(), s: ti.template(), serial: ti.template()):
    ncx = m.gi[NCX]
    ti.loop_config(serialize=serial)
    for a in range(s.si[N_LIVE] * s.si[N_REBUILD]):
        c = s.floe_cell[a]
        pos = s.row_total[c // ncx] + s.cell_start[c] + s.floe_slot[a]
        s.sorted_id[pos] = a
        s.sorted_xyr[pos] = ti.Vector([s.x[a][0], s.x[a][1], m.radius[a]])


def broadphase_count_cells(m, s):
    """Host helper (tests): total cells."""
    return m.ncells


# =============================================================================================
# phase 2: narrowphase
# =============================================================================================
@ti.func
def floe_world(m: ti.template(), s: ti.template(), a):
    """World vertices and edge normals of floe ``a`` into ``s.wv[a, :]``, ``s.wn[a, :]``."""
    p = s.x[a]
    psi = s.psi[a]
    c = ti.cos(psi)
    sn = ti.sin(psi)
    for k in range(m.nv[a]):
        q = m.verts[a, k]
        s.wv[a, k] = ti.Vector([p[0] + c * q[0] - sn * q[1], p[1] + sn * q[0] + c * q[1]])
        e = m.nrm[a, k]
        s.wn[a, k] = ti.Vector([c * e[0] - sn * e[1], sn * e[0] + c * e[1]])


@ti.func
def hull_world(m: ti.template(), s: ti.template()):
    H = s.hull_index
    p = s.x[H]
    c = ti.cos(s.psi[H])
    sn = ti.sin(s.psi[H])
    for k in range(m.gi[KH]):
        q = m.hull_v[k]
        s.wv[H, k] = ti.Vector([p[0] + c * q[0] - sn * q[1], p[1] + sn * q[0] + c * q[1]])
        e = m.hull_n[k]
        s.wn[H, k] = ti.Vector([c * e[0] - sn * e[1], sn * e[0] + c * e[1]])


@ti.func
def max_separation(s: ti.template(), A, ca, B, cb, margin):
    """Largest separation of polygon B from the edge lines of polygon A (SAT), early exit."""
    best = -BIG
    be = 0
    for e in range(ca):
        nn = s.wn[A, e]
        av = s.wv[A, e]
        sm = BIG
        for k in range(cb):
            sm = ti.min(sm, nn.dot(s.wv[B, k] - av))
        if sm > best:
            best = sm
            be = e
        if sm > margin:
            break
    return be, best


@ti.func
def clip_pair(s: ti.template(), R, c_ref, e1, I, c_inc, margin):
    """Reference-face clipping. Returns (count, n1 (out of ref), p1, s1, p2, s2, inc_edge)."""
    n1 = s.wn[R, e1]
    v1 = s.wv[R, e1]
    v2 = s.wv[R, (e1 + 1) % c_ref]
    best = BIG
    i1 = 0
    for i in range(c_inc):
        d = n1.dot(s.wn[I, i])
        if d < best:
            best = d
            i1 = i
    w1 = s.wv[I, i1]
    w2 = s.wv[I, (i1 + 1) % c_inc]
    t = ti.Vector([-n1[1], n1[0]])  # CCW tangent of the reference edge
    ok = 1
    d1 = t.dot(w1 - v1)
    d2 = t.dot(w2 - v1)
    if d1 < 0.0 and d2 < 0.0:
        ok = 0
    elif d1 < 0.0:
        w1 = w1 + (w2 - w1) * (d1 / (d1 - d2))
    elif d2 < 0.0:
        w2 = w2 + (w1 - w2) * (d2 / (d2 - d1))
    d1 = t.dot(w1 - v2)
    d2 = t.dot(w2 - v2)
    if d1 > 0.0 and d2 > 0.0:
        ok = 0
    elif d1 > 0.0:
        w1 = w1 + (w2 - w1) * (d1 / (d1 - d2))
    elif d2 > 0.0:
        w2 = w2 + (w1 - w2) * (d2 / (d2 - d1))
    s1 = n1.dot(w1 - v1)
    s2 = n1.dot(w2 - v1)
    cnt = 0
    p1 = w1
    p2 = w2
    q1 = s1
    q2 = s2
    if ok == 1:
        if s1 <= margin and s2 <= margin:
            cnt = 2
        elif s1 <= margin:
            cnt = 1
        elif s2 <= margin:
            cnt = 1
            p1 = w2
            q1 = s2
    return cnt, n1, p1, q1, p2, q2, i1


@ti.func
def polygon_contact(s: ti.template(), A, ca, B, cb, margin):
    """Convex polygon A vs convex polygon B (world vertices in ``s.wv``).

    SAT on the edge normals of both polygons (early exit on a separating axis), then
    clipping of the incident edge against the reference edge (Box2D style).
    Returns (count, n (from B to A), p1, s1, p2, s2, ref_is_a, edge_b, axis): contact points
    midway between the incident vertex and the reference face, signed separations (< 0 is
    penetration), and the index of the edge of B involved (reference edge when B is the
    reference, incident edge otherwise), the separating axis found (edge of A, or 1024 +
    edge of B; -1 when the polygons are within the margin; cached for the next step), a
    feature id (reference side and edges; the warm-starting key) and the separation along
    that axis (> margin when ``axis >= 0``).
    """
    cnt = 0
    n = ti.Vector([0.0, 0.0])
    p1 = ti.Vector([0.0, 0.0])
    p2 = ti.Vector([0.0, 0.0])
    s1 = 0.0
    s2 = 0.0
    ref_a = 1
    edge_b = 0
    feat = 0
    ea, sa = max_separation(s, A, ca, B, cb, margin)
    axis = ea
    sep_axis = sa
    if sa <= margin:
        eb, sb = max_separation(s, B, cb, A, ca, margin)
        axis = 1024 + eb
        sep_axis = sb
        if sb <= margin:
            axis = -1
            n1 = ti.Vector([0.0, 0.0])
            inc = 0
            if sb > sa + 1.0e-5:
                ref_a = 0
                cnt, n1, p1, s1, p2, s2, inc = clip_pair(s, B, cb, eb, A, ca, margin)
                n = n1
                edge_b = eb
                feat = 1024 + eb * 32 + inc
            else:
                cnt, n1, p1, s1, p2, s2, inc = clip_pair(s, A, ca, ea, B, cb, margin)
                n = -n1
                edge_b = inc
                feat = ea * 32 + inc
            p1 = p1 - 0.5 * s1 * n1
            p2 = p2 - 0.5 * s2 * n1
    return cnt, n, p1, s1, p2, s2, ref_a, edge_b, axis, feat, sep_axis


@ti.func
def axis_separation(s: ti.template(), A, ca, B, cb, axis):
    """Separation along a cached SAT axis (``axis < 1024``: edge of A; else edge of B)."""
    P = A
    Q = B
    cq = cb
    e = axis
    if axis >= 1024:
        P = B
        Q = A
        cq = ca
        e = axis - 1024
    nn = s.wn[P, e]
    av = s.wv[P, e]
    sm = BIG
    for k in range(cq):
        sm = ti.min(sm, nn.dot(s.wv[Q, k] - av))
    return sm


@ti.func
def write_contact(m: ti.template(), s: ti.template(), a, b, n, p, sep, length, npts, mus, mud,
                  slope_a, slope_c, key, role, pm):
    """Store one contact point of floe ``a`` with body ``b`` (slot order is irrelevant).

    ``length`` is the contact length along the face (m), ``npts`` the manifold's point count;
    ``slope_a = |n_h|`` and ``slope_c = -n_z`` describe the 3-D surface normal at a hull edge
    (1, 0 for vertical faces). See :func:`solve_contact` for their use. ``key`` identifies
    the contact feature across steps: the impulses of the previous step's contact with the
    same key (owned by ``a``) warm-start this one.
    """
    k = s.cn[a]
    if k < s.cf.shape[1]:
        s.cn[a] = k + 1
        s.cb[a, k] = b
        dt = m.prm[DT]
        ra = p - s.x[a]
        rb = ti.Vector([0.0, 0.0])
        va = s.v0[a] + s.w0[a] * ti.Vector([-ra[1], ra[0]])
        vb = ti.Vector([0.0, 0.0])
        if b >= 0:
            rb = p - s.x[b]
            vb = s.v0[b] + s.w0[b] * ti.Vector([-rb[1], rb[0]])
        vn0 = n.dot(va - vb)
        rest = 0.0
        if vn0 < -m.prm[REST_THR] and sep + vn0 * dt < 0.0:
            rest = -m.prm[REST] * vn0
        tgt = ti.max(rest, -ti.max(sep, 0.0) / dt)
        # 3-D normal force lambda and the horizontal impulse lambda_h solved in the plane:
        # lambda_h = lambda (a + mu_d c); friction along the waterline <= mu lambda.
        hf = slope_a + mud * slope_c
        h = m.prm[THICK]
        ell = ti.max(length, 2.0 * ti.max(-sep, 0.0), h)
        area = h * ell / ti.cast(npts, float)
        cap = m.prm[SIG_C] * area * dt * hf
        vz = 0.0
        if b == s.hull_index:
            vz = (-slope_c + mud * slope_a) / hf
        rec = ti.Vector.zero(float, NCF)
        rec[NX] = n[0]
        rec[NY] = n[1]
        rec[RAX] = ra[0]
        rec[RAY] = ra[1]
        rec[RBX] = rb[0]
        rec[RBY] = rb[1]
        rec[SEP] = sep
        rec[TGT] = tgt
        rec[MUS] = mus / hf
        rec[MUD] = mud / hf
        rec[CAP] = cap
        rec[VZ] = vz
        rec[PX] = p[0]
        rec[PY] = p[1]
        # patch friction: one tangential constraint per manifold at its midpoint ``pm``
        # (role 1: single point, 2: first of two, 0: second of two, no friction row)
        rec[FR] = role
        fa = pm - s.x[a]
        fb = ti.Vector([0.0, 0.0])
        if b >= 0:
            fb = pm - s.x[b]
        rec[FAX] = fa[0]
        rec[FAY] = fa[1]
        rec[FBX] = fb[0]
        rec[FBY] = fb[1]
        # warm start: previous impulses of the same feature, applied as pass "-1"
        # friction limit: static while the contact sticks, dynamic once it slides (state of
        # the same feature at the end of the previous step; a new contact starts sticking)
        wn = 0.0
        wt = 0.0
        for kk in range(s.pcn[a]):
            if s.pk[a, kk] == key:
                w2 = s.pw[a, kk]
                if w2[2] > 0.5:
                    rec[MUS] = rec[MUD]
                wn = ti.min(w2[0], cap)
                if role > 0:
                    wt = ti.min(ti.max(w2[1], -2.0 * rec[MUS] * wn), 2.0 * rec[MUS] * wn)
        s.ck[a, k] = key
        rec[LN] = wn
        rec[LT] = wt
        rec[DN] = wn
        rec[DTG] = wt
        s.cf[a, k] = rec
        if wn != 0.0 or wt != 0.0:
            Jn = wn * n
            Jt = wt * ti.Vector([-n[1], n[0]])
            J = Jn + Jt
            jx = to_fix(J[0])
            jy = to_fix(J[1])
            ti.atomic_add(s.P[1, a, 0], jx)
            ti.atomic_add(s.P[1, a, 1], jy)
            ti.atomic_add(s.P[1, a, 2], to_fix(cross2(ra, Jn) + cross2(fa, Jt)))
            if b >= 0:
                ti.atomic_add(s.P[1, b, 0], -jx)
                ti.atomic_add(s.P[1, b, 1], -jy)
                ti.atomic_add(s.P[1, b, 2], -to_fix(cross2(rb, Jn) + cross2(fb, Jt)))
        ti.atomic_add(s.ninc[a], 1)
        if b >= 0:
            ti.atomic_add(s.ninc[b], 1)
        ti.atomic_max(s.sd[MAX_PEN], -sep)
    else:
        ti.atomic_add(s.si[N_OVERFLOW], 1)


@ti.func
def write_manifold(m: ti.template(), s: ti.template(), a, b, cnt, n, p1, s1, p2, s2, mus, mud,
                   sa, sc, key1, key2):
    """Store the 0-2 points of one manifold (a single inlined copy of write_contact)."""
    t = ti.Vector([-n[1], n[0]])
    length = 0.0
    if cnt == 2:
        length = ti.abs(t.dot(p2 - p1))
    pm = p1
    if cnt == 2:
        pm = 0.5 * (p1 + p2)
    for q in range(cnt):
        p = p1
        sep = s1
        key = key1
        role = cnt  # 1: single point; 2: first of two
        if q == 1:
            p = p2
            sep = s2
            key = key2
            role = 0
        write_contact(m, s, a, b, n, p, sep, length, cnt, mus, mud, sa, sc, key, role, pm)


@ti.func
def wall_contacts(m: ti.template(), s: ti.template(), a, ca, n, d0, margin, wl):
    """Floe ``a`` (world vertices ``va``) vs the wall ``n . p >= d0`` (n into the tank):
    the two deepest vertices within the margin."""
    s1 = BIG
    s2 = BIG
    k1 = -1
    k2 = -1
    for k in range(ca):
        sep = n.dot(s.wv[a, k]) - d0
        if sep <= margin:
            if sep < s1:
                s2 = s1
                k2 = k1
                s1 = sep
                k1 = k
            elif sep < s2:
                s2 = sep
                k2 = k
    if k1 >= 0:
        cnt = 1
        if k2 >= 0:
            cnt = 2
        p1 = s.wv[a, k1] - 0.5 * s1 * n
        p2 = p1
        if k2 >= 0:
            p2 = s.wv[a, k2] - 0.5 * s2 * n
        write_manifold(m, s, a, -1, cnt, n, p1, s1, p2, s2, m.prm[MUS_IW], m.prm[MUD_IW],
                       1.0, 0.0, -(wl * 64 + k1) - 10, -(wl * 64 + k2) - 10)


@ti.func
def build_pair_list(m: ti.template(), s: ti.template(), a):
    """Neighbour (Verlet) list of floe ``a``: floes ``b > a`` in the 3x3 grid cells whose
    bounding circles come within ``margin + skin``. Rebuilt when a floe has moved more than
    ``skin / 2`` since the last build (bounding circles are rotation invariant)."""
    ncx = m.gi[NCX]
    ncy = m.gi[NCY]
    pa = s.x[a]
    ra = m.radius[a] + m.prm[MARGIN] + m.prm[SKIN]
    c = s.floe_cell[a]
    cx0 = c % ncx
    cy0 = c // ncx
    KP = ti.static(s.pl.shape[1])
    n = 0
    for d9 in range(9):
        cx = cx0 + d9 % 3 - 1
        cy = cy0 + d9 // 3 - 1
        if 0 <= cx < ncx and 0 <= cy < ncy:
            cc = cy * ncx + cx
            st = s.row_total[cy] + s.cell_start[cc]
            for q in range(st, st + s.cell_count[cc]):
                b = s.sorted_id[q]
                if b > a:
                    xyr = s.sorted_xyr[q]
                    dx = xyr[0] - pa[0]
                    dy = xyr[1] - pa[1]
                    rr = ra + xyr[2]
                    if dx * dx + dy * dy < rr * rr:
                        if n < KP:
                            s.pl[a, n] = b
                            s.pe[a, n] = -1
                            n += 1
                        else:
                            ti.atomic_add(s.si[N_PAIR_OVF], 1)
    s.pn[a] = n
    s.x_ref[a] = pa


@ti.func
def phase_narrowphase(m: ti.template(), s: ti.template(), serial: ti.template()):
    margin = m.prm[MARGIN]
    L = m.prm[TANK_L]
    W = m.prm[TANK_W]
    H = s.hull_index
    ti.loop_config(serialize=serial)
    for a in range(s.si[N_LIVE]):
        ca = m.nv[a]
        pa = s.x[a]
        ra = m.radius[a]
        sa_still = s.still[a] * m.gi[SKIP_STILL]
        if s.si[N_REBUILD] == 1:
            build_pair_list(m, s, a)
        # candidates: the floe's pair list (d9 == 0), then the hull (d9 == 1)
        for d9 in range(2):
            st = 0
            en = 0
            if d9 == 0:
                en = s.pn[a]
            elif m.gi[HAS_HULL] == 1:
                en = 1
            for q in range(st, en):
                b = H
                cached = -1
                skip = 0
                if d9 == 0:
                    b = s.pl[a, q]
                    cached = s.pe[a, q]
                    # separated last step and neither floe has moved since: still separated
                    if cached >= 0 and sa_still == 1 and s.still[b] == 1:
                        skip = 1
                    elif cached >= 0 and m.gi[SKIP_STILL] == 1:
                        # motion bound: since the pair was found separated by ps[0], the
                        # separation tested (circle gap or SAT axis) fell by at most
                        # dD + dR * L (points move <= |dx| + r |dpsi|; the axis turns by dpsi
                        # with a lever <= L); while that leaves it above the margin, the
                        # test would skip the pair again
                        rec = s.ps[a, q]
                        dD = s.dacc[a] + s.dacc[b] - rec[1]
                        bound = rec[0] - dD
                        if cached < PE_APART:
                            lever = rec[3] + ra + m.radius[b] + dD
                            bound -= (s.racc[a] + s.racc[b] - rec[2]) * lever
                        if bound > margin + MOTION_SAFETY:
                            skip = 1
                dd = 0.0  # squared centre distance (when evaluated)
                if skip == 0:
                    rb = m.prm[HULL_R]
                    if d9 == 0:
                        rb = m.radius[b]
                    pb = s.x[b]
                    d = pb - pa
                    rr = ra + rb + margin
                    dd = d.dot(d)
                    if dd >= rr * rr:
                        skip = 1
                        if d9 == 0:
                            s.pe[a, q] = PE_APART
                            dn = d.norm()
                            s.ps[a, q] = ti.Vector([dn - ra - rb, s.dacc[a] + s.dacc[b],
                                                    s.racc[a] + s.racc[b], dn])
                    elif 0 <= cached < PE_APART:
                        cb0 = m.nv[b]
                        sax = axis_separation(s, a, ca, b, cb0, cached)
                        if sax > margin:
                            skip = 1
                            s.ps[a, q] = ti.Vector([sax, s.dacc[a] + s.dacc[b],
                                                    s.racc[a] + s.racc[b], ti.sqrt(dd)])
                if skip == 0:
                    cb = 0
                    mus = m.prm[MUS_II]
                    mud = m.prm[MUD_II]
                    if b == H:
                        cb = m.gi[KH]
                        mus = m.prm[MUS_IV]
                        mud = m.prm[MUD_IV]
                    else:
                        cb = m.nv[b]
                    cnt, n, p1, s1, p2, s2, refa, eb, axis, feat, sax = polygon_contact(
                        s, a, ca, b, cb, margin)
                    if d9 == 0:
                        s.pe[a, q] = axis
                        if axis >= 0:
                            s.ps[a, q] = ti.Vector([sax, s.dacc[a] + s.dacc[b],
                                                    s.racc[a] + s.racc[b], ti.sqrt(dd)])
                    sa = 1.0
                    sc = 0.0
                    if b == H:
                        n3 = m.hull_n3[eb]
                        sa = ti.sqrt(n3[0] * n3[0] + n3[1] * n3[1])
                        sc = -n3[2]
                    k0 = ((b + 2) * 2048 + feat) * 2
                    write_manifold(m, s, a, b, cnt, n, p1, s1, p2, s2, mus, mud, sa, sc, k0,
                                   k0 + 1)
        # tank walls: x = 0, x = L, y = 0, y = -W (one inlined copy, runtime loop)
        for wl in range(4):
            wn = ti.Vector([1.0, 0.0])
            d0 = 0.0
            near = pa[0] - ra < margin
            if wl == 1:
                wn = ti.Vector([-1.0, 0.0])
                d0 = -L
                near = pa[0] + ra > L - margin
            elif wl == 2:
                wn = ti.Vector([0.0, -1.0])
                d0 = 0.0
                near = pa[1] + ra > -margin
            elif wl == 3:
                wn = ti.Vector([0.0, 1.0])
                d0 = -W
                near = pa[1] - ra < -W + margin
            if near:
                wall_contacts(m, s, a, ca, wn, d0, margin, wl)


# =============================================================================================
# phase 3: contact solve
# =============================================================================================
@ti.func
def solve_contact(m: ti.template(), s: ti.template(), a, k, first, rd, wr):
    """One Jacobi update of contact ``k`` of floe ``a`` (the physics of one contact).

    Normal: ``lambda_n <- clamp(lambda_n - (v_n - v_target) / K_n, 0, cap)`` where ``cap =
    sigma_c A_c dt`` is the crushing cap. Friction is one tangential row per manifold
    (patch friction at the midpoint of its points): ``lambda_t <- clamp(lambda_t - v_t / K_t,
    -mu L_n, mu L_n)`` with ``L_n`` the manifold's total normal impulse and ``mu = mu_s`` while
    the manifold sticks, ``mu_d`` once it slides (saturated and a tangential speed above
    :data:`SLIDE_EPS` at the end of the previous step). Split impulse:
    ``lambda_p <- max(0, lambda_p - (v_pn - beta max(-sep - slop, 0) / dt) / K_n)`` on the
    pseudo-velocities only. The increments of this
    pass and of the previous one are added to buffer ``wr`` (fixed point); velocities are read
    from buffer ``rd``.
    """
    b = s.cb[a, k]
    rec = s.cf[a, k]
    n = ti.Vector([rec[NX], rec[NY]])
    t = ti.Vector([-n[1], n[0]])
    ra = ti.Vector([rec[RAX], rec[RAY]])
    rb = ti.Vector([rec[RBX], rec[RBY]])
    fa = ti.Vector([rec[FAX], rec[FAY]])
    fb = ti.Vector([rec[FBX], rec[FBY]])
    role = ti.cast(rec[FR], ti.i32)
    if first:
        rec[KN] = 1.0 / (body_eff_mass(m, s, a, ra, n) + body_eff_mass(m, s, b, rb, n))
        rec[KT] = 1.0 / (body_eff_mass(m, s, a, fa, t) + body_eff_mass(m, s, b, fb, t))
    va, wa, vpa, wpa = body_velocity(m, s, a, rd)
    vb, wb, vpb, wpb = body_velocity(m, s, b, rd)
    dv = va + wa * ti.Vector([-ra[1], ra[0]]) - vb - wb * ti.Vector([-rb[1], rb[0]])
    dvp = vpa + wpa * ti.Vector([-ra[1], ra[0]]) - vpb - wpb * ti.Vector([-rb[1], rb[0]])
    dt = m.prm[DT]
    # normal
    vn = n.dot(dv)
    ln_old = rec[LN]
    ln = ti.min(ti.max(ln_old - (vn - rec[TGT]) * rec[KN], 0.0), rec[CAP])
    dln = ln - ln_old
    # patch friction at the manifold midpoint, limit mu * (sum of the manifold's lambda_n);
    # MUS holds this step's coefficient: static (sticking) or dynamic (sliding)
    lt_old = rec[LT]
    lt = lt_old
    if role > 0:
        dvf = va + wa * ti.Vector([-fa[1], fa[0]]) - vb - wb * ti.Vector([-fb[1], fb[0]])
        lnt = ln
        if role == 2:
            lnt += s.cf[a, k + 1][LN]
        lim = rec[MUS] * lnt
        lt = ti.min(ti.max(lt_old - t.dot(dvf) * rec[KT], -lim), lim)
    dlt = lt - lt_old
    # split impulse (position correction on pseudo-velocities)
    tgt_p = m.prm[BETA] * ti.max(-rec[SEP] - m.prm[SLOP], 0.0) / dt
    lp_old = rec[LP]
    lp = ti.max(lp_old - (n.dot(dvp) - tgt_p) * rec[KN], 0.0)
    dlp = lp - lp_old
    # total increment to add to the write buffer: this pass + previous pass
    en = dln + rec[DN]
    et = dlt + rec[DTG]
    ep = dlp + rec[DP]
    rec[LN] = ln
    rec[LT] = lt
    rec[LP] = lp
    rec[DN] = dln
    rec[DTG] = dlt
    rec[DP] = dlp
    s.cf[a, k] = rec
    if en != 0.0 or et != 0.0 or ep != 0.0:
        Jn = en * n
        Jt = et * t
        J = Jn + Jt
        Jp = ep * n
        jx = to_fix(J[0])
        jy = to_fix(J[1])
        jpx = to_fix(Jp[0])
        jpy = to_fix(Jp[1])
        ti.atomic_add(s.P[wr, a, 0], jx)
        ti.atomic_add(s.P[wr, a, 1], jy)
        ti.atomic_add(s.P[wr, a, 2], to_fix(cross2(ra, Jn) + cross2(fa, Jt)))
        ti.atomic_add(s.P[wr, a, 3], jpx)
        ti.atomic_add(s.P[wr, a, 4], jpy)
        ti.atomic_add(s.P[wr, a, 5], to_fix(cross2(ra, Jp)))
        if b >= 0:
            ti.atomic_add(s.P[wr, b, 0], -jx)
            ti.atomic_add(s.P[wr, b, 1], -jy)
            ti.atomic_add(s.P[wr, b, 2], -to_fix(cross2(rb, Jn) + cross2(fb, Jt)))
            ti.atomic_add(s.P[wr, b, 3], -jpx)
            ti.atomic_add(s.P[wr, b, 4], -jpy)
            ti.atomic_add(s.P[wr, b, 5], -to_fix(cross2(rb, Jp)))


@ti.func
def solve_pass(m: ti.template(), s: ti.template(), it, serial: ti.template()):
    """Jacobi pass ``it`` over every contact (one task; reads buffer ``(it + 1) % 2``, adds
    into buffer ``it % 2``)."""
    first = it == 0
    rd = (it + 1) % 2
    wr = it % 2
    ti.loop_config(serialize=serial)
    for a in range(s.si[N_LIVE]):
        for k in range(s.cn[a]):
            solve_contact(m, s, a, k, first, rd, wr)


@ti.func
def phase_solve(m: ti.template(), s: ti.template(), it0, chunk: ti.template(),
                serial: ti.template()):
    """Jacobi passes ``it0 .. it0 + chunk - 1`` (one parallel task each)."""
    for j in ti.static(range(chunk)):
        solve_pass(m, s, it0 + j, serial)


# =============================================================================================
# phase 4: integrate (floes, breaking flags, diagnostics; then the vessel)
# =============================================================================================
@ti.func
def phase_integrate(m: ti.template(), s: ti.template(), buf, serial: ti.template()):
    dt = m.prm[DT]
    nlive = s.si[N_LIVE]
    H = s.hull_index
    ti.loop_config(serialize=serial)
    for a in range(ti.max(nlive, m.ncells_f[None])):
        if a < m.ncells_f[None]:
            s.cell_count[a] = 0
        if a < nlive:
            v, w, vp, wp = body_velocity(m, s, a, buf)
            s.v[a] = v
            s.w[a] = w
            x0 = s.x[a]
            psi0 = s.psi[a]
            xn = x0 + dt * (v + vp)
            psin = psi0 + dt * (w + wp)
            s.x[a] = xn
            s.psi[a] = psin
            s.still[a] = 1 if (xn[0] == x0[0] and xn[1] == x0[1] and psin == psi0) else 0
            dpsi = ti.abs(psin - psi0)
            s.dacc[a] += (xn - x0).norm() + m.radius[a] * dpsi
            s.racc[a] += dpsi
            ti.atomic_max(s.dispmax[None], (xn - s.x_ref[a]).norm())
            spd = v.norm() + ti.abs(w) * m.radius[a]
            if not (spd == spd):
                ti.atomic_add(s.si[N_NAN], 1)
            else:
                ti.atomic_max(s.sd[MAX_SPD], spd)
            # vertical hull load and crushing diagnostics of the floe's contacts
            fz = 0.0
            best = 0.0
            kb = -1
            s.pcn[a] = s.cn[a]
            for k in range(s.cn[a]):
                rec = s.cf[a, k]
                s.pk[a, k] = s.ck[a, k]
                # sliding state: tangential relative velocity at the contact after the step
                bb = s.cb[a, k]
                vb, wb, vpb, wpb = body_velocity(m, s, bb, buf)
                rxa = ti.Vector([-rec[FAY], rec[FAX]])
                rxb = ti.Vector([-rec[FBY], rec[FBX]])
                dvc = v + w * rxa - vb - wb * rxb
                if bb == H and s.si[MODE] == MODE_TOWING:
                    dvc = v + w * rxa - s.v0[H] - s.w0[H] * rxb
                vtc = -rec[NY] * dvc[0] + rec[NX] * dvc[1]
                sliding = 0.0
                role = ti.cast(rec[FR], ti.i32)
                if role > 0:
                    lnt = rec[LN]
                    if role == 2:
                        lnt += s.cf[a, k + 1][LN]
                    saturated = ti.abs(rec[LT]) >= 0.999 * rec[MUS] * lnt
                    if saturated and ti.abs(vtc) > SLIDE_EPS:
                        sliding = 1.0
                s.pw[a, k] = ti.Vector([rec[LN], rec[LT], sliding])
                if rec[CAP] > 0.0:
                    ratio = rec[LN] / rec[CAP]
                    ti.atomic_max(s.sd[MAX_CRUSH], ratio)
                    if ratio >= 1.0 - 1e-9:
                        ti.atomic_add(s.si[N_CRUSH], 1)
                if s.cb[a, k] == H:
                    fz += rec[LN] * rec[VZ]
                    if rec[LN] > best:
                        best = rec[LN]
                        kb = k
            fz = fz / dt
            if kb >= 0 and -fz > m.break_cap[a]:
                q = ti.atomic_add(s.si[N_FLAG], 1)
                if q < s.flag_id.shape[0]:
                    rec = s.cf[a, kb]
                    s.flag_id[q] = a
                    s.flag_f[q] = ti.Vector([rec[PX], rec[PY], rec[NX], rec[NY], fz])


@ti.func
def vessel_predict(m: ti.template(), s: ti.template()):
    """Vessel velocity before the contact solve (serial; called from a one-thread task).

    Towing: the carriage prescribes ``[x_dot, y_dot, psi_dot]`` in {t} (kinematic, infinite
    mass for the ice). Dynamic (free running, DP): ``M nu_dot + C(nu) nu + D (nu - nu_c) = tau``
    with ``C(nu) nu = [-m22 r v, m11 r u, (m22 - m11) u v]`` about the CG (the origin of {b}).
    The state is the velocity in {t}, ``v_t = R(psi) nu``, re-projected on the body axes at
    every step, so the turning of {b} is already in it: ``R^T dv_t/dt = nu_dot + S(r) nu``
    with ``S(r) nu = [-r v, r u]``. The translational equation integrated here is therefore
    ``M R^T dv_t/dt = tau - (C(nu) nu - M S(r) nu) - D (nu - nu_c)``, whose Coriolis part
    ``C(nu) nu - M S(r) nu = [(m11 - m22) r v, (m11 - m22) r u]`` vanishes for m11 = m22
    (the rigid body, eq. 28); subtracting the whole ``C(nu) nu`` as well would count the
    turning of the frame twice. Implicit damping:
    ``nu* = (M + dt D)^-1 (M nu + dt (tau - C'(nu) nu + D nu_c))``; the contact solve then adds
    the ice impulses with the mass ``M``.
    """
    H = s.hull_index
    for q in ti.static(range(6)):
        s.P[0, H, q] = 0
        s.P[1, H, q] = 0
    s.ninc[H] = 0
    hull_world(m, s)
    psi = s.psi[H]
    c = ti.cos(psi)
    sn = ti.sin(psi)
    dt = m.prm[DT]
    if s.si[MODE] == MODE_TOWING:
        s.v0[H] = ti.Vector([s.ctrl[TOW_X], s.ctrl[TOW_Y]])
        s.w0[H] = s.ctrl[TOW_R]
        s.hull_invM[None] = ti.Matrix.zero(float, 2, 2)
        s.hull_invI[None] = 0.0
    else:
        vt = s.v[H]
        u = c * vt[0] + sn * vt[1]
        vv = -sn * vt[0] + c * vt[1]
        r = s.w[H]
        cur = ti.Vector([m.prm[CUR_X], m.prm[CUR_Y]])
        uc = c * cur[0] + sn * cur[1]
        vc = -sn * cur[0] + c * cur[1]
        m1 = m.prm[VM1]
        m2 = m.prm[VM2]
        m3 = m.prm[VM3]
        d1 = m.prm[VD1]
        d2 = m.prm[VD2]
        d3 = m.prm[VD3]
        # C(nu) nu - M S(r) nu (see the docstring): the frame turning is in v_t already
        cx = (m1 - m2) * r * vv
        cy = (m1 - m2) * r * u
        cn = (m2 - m1) * u * vv
        u1 = (m1 * u + dt * (s.ctrl[TAU_X] - cx + d1 * uc)) / (m1 + dt * d1)
        v1 = (m2 * vv + dt * (s.ctrl[TAU_Y] - cy + d2 * vc)) / (m2 + dt * d2)
        r1 = (m3 * r + dt * (s.ctrl[TAU_N] - cn)) / (m3 + dt * d3)
        s.v0[H] = ti.Vector([c * u1 - sn * v1, sn * u1 + c * v1])
        s.w0[H] = r1
        # inverse mass in {t}: R diag(1/m1, 1/m2) R^T
        a11 = c * c / m1 + sn * sn / m2
        a12 = c * sn / m1 - c * sn / m2
        a22 = sn * sn / m1 + c * c / m2
        s.hull_invM[None] = ti.Matrix([[a11, a12], [a12, a22]])
        s.hull_invI[None] = 1.0 / m3


@ti.func
def phase_vessel(m: ti.template(), s: ti.template(), buf):
    ti.loop_config(serialize=True)
    for _ in range(1):
        H = s.hull_index
        dt = m.prm[DT]
        psi = s.psi[H]
        c = ti.cos(psi)
        sn = ti.sin(psi)
        # ice load on the hull this step, about the reference point, {t} -> {b}
        Fx = ti.cast(s.P[buf, H, 0], float) * INV_FIX / dt
        Fy = ti.cast(s.P[buf, H, 1], float) * INV_FIX / dt
        Nz = ti.cast(s.P[buf, H, 2], float) * INV_FIX / dt
        X = c * Fx + sn * Fy
        Y = -sn * Fx + c * Fy
        v, w, vp, wp = body_velocity(m, s, H, buf)
        if s.si[MODE] == MODE_TOWING:
            v = s.v0[H]
            w = s.w0[H]
        s.v[H] = v
        s.w[H] = w
        s.x[H] = s.x[H] + dt * v
        s.psi[H] = psi + dt * w
        # body velocities after the step (heading used for {b}: the one at the step start)
        u = c * v[0] + sn * v[1]
        vv = -sn * v[0] + c * v[1]
        cur = ti.Vector([m.prm[CUR_X], m.prm[CUR_Y]])
        uc = c * cur[0] + sn * cur[1]
        vc = -sn * cur[0] + c * cur[1]
        hx = -m.prm[VD1] * (u - uc)
        hy = -m.prm[VD2] * (vv - vc)
        hn = -m.prm[VD3] * w
        s.hacc[H_ICE + 0] += X
        s.hacc[H_ICE + 1] += Y
        s.hacc[H_ICE + 2] += Nz
        s.hacc[H_ABS + 0] = ti.max(s.hacc[H_ABS + 0], ti.abs(X))
        s.hacc[H_ABS + 1] = ti.max(s.hacc[H_ABS + 1], ti.abs(Y))
        s.hacc[H_ABS + 2] = ti.max(s.hacc[H_ABS + 2], ti.abs(Nz))
        s.hacc[H_HYD + 0] += hx
        s.hacc[H_HYD + 1] += hy
        s.hacc[H_HYD + 2] += hn
        # carriage (six-component scale): tau_c = M nu_dot + C(nu) nu - tau_ice - tau_hydro
        m1 = m.prm[VM1]
        m2 = m.prm[VM2]
        m3 = m.prm[VM3]
        up = s.hacc[H_NUPREV + 0]
        vpv = s.hacc[H_NUPREV + 1]
        rp = s.hacc[H_NUPREV + 2]
        cx = -m2 * w * vv
        cy = m1 * w * u
        cn = (m2 - m1) * u * vv
        s.hacc[H_CAR + 0] += m1 * (u - up) / dt + cx - X - hx
        s.hacc[H_CAR + 1] += m2 * (vv - vpv) / dt + cy - Y - hy
        s.hacc[H_CAR + 2] += m3 * (w - rp) / dt + cn - Nz - hn
        s.hacc[H_NUPREV + 0] = u
        s.hacc[H_NUPREV + 1] = vv
        s.hacc[H_NUPREV + 2] = w
        s.hacc[H_NSTEP] += 1.0
        # neighbour lists: rebuild next step once a floe moved more than skin / 2
        s.si[N_REBUILD] = 0
        if s.dispmax[None] > 0.5 * m.prm[SKIN]:
            s.si[N_REBUILD] = 1
        s.dispmax[None] = 0.0
        spd = v.norm()
        if not (spd == spd):
            ti.atomic_add(s.si[N_NAN], 1)


# =============================================================================================
# kernels
# =============================================================================================
@ti.kernel
def k_pre(m: ti.template(), s: ti.template(), serial: ti.template()):
    """Phases 1-2 of a step (broadphase + narrowphase), one launch."""
    phase_predict_and_count(m, s, serial)
    phase_row_scan(m, s, serial)
    phase_global_scan_and_vessel_predict(m, s)
    phase_scatter(m, s, serial)
    phase_narrowphase(m, s, serial)


#: Jacobi passes unrolled per solve launch of the threaded path (compile time grows ~1 s per
#: copy; a parallel pass needs its own top-level loop, so it cannot be a runtime loop).
SOLVE_CHUNK = 5


def k_step(m, s, iters: int):
    """One full time step on the threaded path: ``2 + iters / SOLVE_CHUNK`` launches and
    ``iters + 5`` parallel loops (one fused kernel with the passes unrolled compiles in ~1 s
    per pass, too slow)."""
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
    splits it before the next step. Returns ``2 * steps_done + flagged`` (``flagged``: a floe
    is waiting to be split), so that the host reads nothing else.

    Why one thread: on a small CPU a parallel loop costs 15-40 us to dispatch and to join,
    and the woken worker threads often start late; a step has ``iters + 5`` such loops. On
    the 2-core reference machine this path was faster than the threaded one on the benchmark
    scene from 1k to 64k floes.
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
            for it in range(iters):
                solve_pass(m, s, it, True)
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
def k_integrate(m: ti.template(), s: ti.template(), parity: ti.i32, serial: ti.template()):
    """Phase 4 (the impulse totals are in buffer ``(iters - 1) % 2``; pass ``iters % 2``)."""
    buf = 1 - parity
    phase_integrate(m, s, buf, serial)
    phase_vessel(m, s, buf)


@ti.kernel
def k_begin_period(s: ti.template(), tau_x: float, tau_y: float, tau_n: float, tow_x: float,
                   tow_y: float, tow_r: float):
    """Set the period's vessel inputs and clear the per-period accumulators (one launch)."""
    s.ctrl[TAU_X] = tau_x
    s.ctrl[TAU_Y] = tau_y
    s.ctrl[TAU_N] = tau_n
    s.ctrl[TOW_X] = tow_x
    s.ctrl[TOW_Y] = tow_y
    s.ctrl[TOW_R] = tow_r
    for q in range(H_NUPREV):
        s.hacc[q] = 0.0
    for q in range(N_SD):
        s.sd[q] = 0.0
    s.si[N_CRUSH] = 0
    s.si[N_OVERFLOW] = 0


@ti.kernel
def k_report(m: ti.template(), s: ti.template()):
    """Pack what a period reports into ``s.rep`` (one launch and one read instead of ten):
    the accumulators, counters and diagnostics, the vessel's pose and velocity in {t} and the
    kinetic energy of the floes (:func:`kinetic_energy_fix`)."""
    kinetic_energy_fix(m, s)
    for q in range(N_HACC):
        s.rep[R_HACC + q] = ti.cast(s.hacc[q], ti.f64)
    for q in range(N_SI):
        s.rep[R_SI + q] = ti.cast(s.si[q], ti.f64)
    for q in range(N_SD):
        s.rep[R_SD + q] = ti.cast(s.sd[q], ti.f64)
    ti.loop_config(serialize=True)
    for _ in range(1):
        H = s.hull_index
        s.rep[R_X] = ti.cast(s.x[H][0], ti.f64)
        s.rep[R_Y] = ti.cast(s.x[H][1], ti.f64)
        s.rep[R_PSI] = ti.cast(s.psi[H], ti.f64)
        s.rep[R_VX] = ti.cast(s.v[H][0], ti.f64)
        s.rep[R_VY] = ti.cast(s.v[H][1], ti.f64)
        s.rep[R_W] = ti.cast(s.w[H], ti.f64)
        s.rep[R_KE] = ti.cast(s.ke_fix[None], ti.f64) / KE_FIX


@ti.func
def kinetic_energy_fix(m: ti.template(), s: ti.template()):
    """Kinetic energy of the live floes into ``s.ke_fix`` (int64, KE_FIX units per J): a
    fixed-point reduction, so the sum does not depend on the order of the threads."""
    s.ke_fix[None] = 0
    for a in range(s.si[N_LIVE]):
        v = s.v[a]
        e = 0.5 * (m.mass[a] * v.dot(v) + m.inertia[a] * s.w[a] * s.w[a])
        ti.atomic_add(s.ke_fix[None], ti.cast(ti.round(e * KE_FIX), ti.i64))


@ti.kernel
def k_kinetic_energy(m: ti.template(), s: ti.template()) -> ti.f64:
    """Kinetic energy of the live floes (J), fixed-point reduction (deterministic)."""
    kinetic_energy_fix(m, s)
    return ti.cast(s.ke_fix[None], ti.f64) / KE_FIX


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
    tot = 0
    for a in range(s.si[N_LIVE]):
        cnt = 0
        c = s.floe_cell[a]
        cx0 = c % ncx
        cy0 = c // ncx
        for dy in ti.static(range(-1, 2)):
            for dx in ti.static(range(-1, 2)):
                cx = cx0 + dx
                cy = cy0 + dy
                if 0 <= cx < ncx and 0 <= cy < ncy:
                    cc = cy * ncx + cx
                    st = s.row_total[cy] + s.cell_start[cc]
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


@ti.kernel
def k_write_floe(m: ti.template(), s: ti.template(), a: ti.i32,
                 verts: ti.types.ndarray(), nrm: ti.types.ndarray(), nv: ti.i32,
                 props: ti.types.ndarray(), pose: ti.types.ndarray()):
    """Write one floe (breaking): geometry, mass properties and pose/velocity."""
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
    s.x[a] = ti.Vector([pose[0], pose[1]])
    s.psi[a] = pose[2]
    s.v[a] = ti.Vector([pose[3], pose[4]])
    s.w[a] = pose[5]
    s.f_ext[a] = ti.Vector([0.0, 0.0])
    s.t_ext[a] = 0.0
