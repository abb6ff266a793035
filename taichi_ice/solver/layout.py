"""Memory layout of the solver (parameter, counter and record slots) and the small helpers
every phase uses (rotations, fixed point, body velocities and effective masses).

Reads: nothing (definitions only). Writes: nothing.

Bodies
------
Floes ``0 .. N_LIVE-1`` have six degrees of freedom: surge, sway and yaw in the plane
(``s.x``, ``s.psi``; ``s.v``, ``s.w``) and heave, roll and pitch (``s.z``: centroid height
above its equilibrium height, m; ``s.th``: the tilt as a rotation vector about horizontal
axes of {t}, rad; ``s.vz``, ``s.wh``). The orientation is ``R = R_tilt(th) R_z(psi)``.
Body ``HULL`` (= capacity) is the vessel, which is planar (3 DOF): vertically it is held by
its own buoyancy, stiff compared with the ice (its heave stiffness ``rho_w g A_wp`` is about
1.5e4 times a floe's), so contacts see it as immovable in heave, roll and pitch; the vertical
force and the roll and pitch moments the ice puts on it are recorded.

Impulse totals ``s.P[buf, b, q]`` (int64 fixed point, ``FIX`` units per N s or N m s), with
``q`` = :data:`PX_`, :data:`PY_`, :data:`LZ_` (planar linear and yaw impulse), :data:`QX_`,
:data:`QY_`, :data:`QZ_` (the same for the pseudo-velocities of the split impulse), then
:data:`PZ_`, :data:`LX_`, :data:`LY_` (heave and horizontal-axis angular impulse) and
:data:`QPZ_`, :data:`QLX_`, :data:`QLY_` (their pseudo parts).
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
#: gravity (m/s^2), centroid height at equilibrium (m, {t}: z = 0 is the still water level),
#: hull draught (m), heave and tilt damping ratios (-), vertical drag coefficient (-),
#: breaking-load averaging time (s), largest tilt (rad), vertical sleep tolerance (m)
GRAV, Z_EQ, HULL_D, HEAVE_ZETA, TILT_ZETA, C_VERT, BREAK_TAU, MAX_TILT, SLEEP_TOL = (
    34, 35, 36, 37, 38, 39, 40, 41, 42)
#: the contact solve's velocity tolerance (m/s; 0: exact, :func:`.contact.update_unit`)
SOLVE_TOL = 43
N_PRM = 48
# ---- model int slots (m.gi) ----------------------------------------------------------------
#: SKIP_STILL: 1 turns on the exact shortcuts (still-floe and motion-bound pair skips, quiet and
#: open contact units, the pruned separating-axis search, the hull's corner filter); 0 (tests
#: only) runs every test and update in full, the reference the shortcuts must equal bit for bit
NCX, NCY, KH, HAS_HULL, SKIP_STILL, VERTICAL = 0, 1, 2, 3, 4, 5
#: 1: the grid's cells are stored column by column (lines of constant x along y), 0: row by
#: row; the lines run along the tank's shorter side (:func:`cell_index`)
GRID_COLS = 6
#: the contact solve's scheme (``solver.scheme``): 0 Jacobi passes with mass splitting (two
#: impulse buffers, :func:`.contact.solve_pass`); ``1 + b`` projected Gauss-Seidel passes,
#: every unit reading and adding into impulse buffer ``b`` (the one the integration reads,
#: ``(iterations + 1) % 2``), each body's full mass in every contact
GAUSS_SEIDEL = 7
N_GI = 8


def gauss_seidel_slot(scheme: str, iterations: int) -> int:
    """The value of ``m.gi[GAUSS_SEIDEL]`` for ``solver.scheme`` and the pass count (host side)."""
    return 1 + (int(iterations) + 1) % 2 if scheme == "gauss-seidel" else 0
# ---- state int slots (s.si) ----------------------------------------------------------------
N_LIVE, N_OVERFLOW, N_FLAG, N_NAN, MODE, N_CRUSH, N_REBUILD, N_PAIR_OVF = range(8)
#: ``s.si[N_REBUILD]``: 0 no rebuild this step; 1 rebuild the neighbour lists from scratch
#: (the host: a new or broken floe); REBUILD_KEEP: rebuild them because a floe moved more
#: than half the skin, keeping each surviving pair's cached separation
REBUILD_KEEP = 2
#: contact units the solve skipped as quiet this period (see :func:`.contact.solve_pass`);
#: contact units listed this step (``s.ul``)
N_QUIET, N_UNITS = 8, 9
#: open units the solve left as they were this period (:func:`.contact.solve_unit`); pairs
#: whose cached separation a rebuild of the neighbour lists kept this period
#: (:func:`.narrowphase.build_pair_list`)
N_IDLE, N_KEPT = 10, 11
#: contact units with the vessel listed after the streamed step had taken the vessel's
#: units as complete (:func:`.step.step_streamed`; 0 unless its bound on the vessel's
#: reach is wrong); counted since the tank was made, never reset
N_LATE = 12
#: the step's parity (the warm-start buffer the integration writes, ``s.pk[N_PAR]``) and the
#: contact records the serial narrow phase has packed so far (``s.cbase``)
N_PAR, N_CTOP = 13, 14
N_SI = 15
MODE_TOWING, MODE_DYNAMIC = 0, 1
# ---- state diagnostics (s.sd, reset per advance) -------------------------------------------
MAX_PEN, MAX_CRUSH, MAX_SPD, MAX_HULL_PEN = 0, 1, 2, 3
N_SD = 4
#: ``s.sdi[SDI_OFF + q]``: the integration's maxima (MAX_SPD, MAX_CRUSH), kept apart from the
#: narrow phase's (a cache line of their own); the report merges the two
SDI_OFF = 32
# ---- vessel control (s.ctrl) ---------------------------------------------------------------
TAU_X, TAU_Y, TAU_N, TOW_X, TOW_Y, TOW_R = 0, 1, 2, 3, 4, 5
N_CTRL = 8
# ---- hull load accumulators (s.hacc, reset per advance) ------------------------------------
#: H_VERT: [F_z, M_x, M_y] of the ice on the hull in {b} about the reference point at the
#: waterline; H_UNDER: area of ice (m^2) touching the hull bottom, summed over the steps
H_ICE, H_ABS, H_HYD, H_CAR, H_NSTEP, H_NUPREV, H_VERT, H_UNDER = 0, 3, 6, 9, 12, 13, 16, 19
N_HACC = 20
# ---- period report (the host's array, written by k_report) ------------------------------
R_HACC = 0
R_SI = R_HACC + N_HACC
R_SD = R_SI + N_SI
R_X, R_Y, R_PSI, R_VX, R_VY, R_W, R_KE = range(R_SD + N_SD, R_SD + N_SD + 7)
N_REP = R_KE + 1
# ---- impulse slots (s.P[buf, b, q]) --------------------------------------------------------
PX_, PY_, LZ_, QX_, QY_, QZ_, PZ_, LX_, LY_, QPZ_, QLX_, QLY_ = range(12)
N_P = 12
# ---- contact record (s.cf[c] vector, c = s.cbase[a] + k) ---------------------------------
#: what the solve reads (slots 0 .. 25; it writes only KN, KT, KT2, when it first updates the
#: unit, flag UL_MASS; an open unit may never be updated, see :func:`.contact.solve_unit`): the
#: 3-D normal ``n``, the angular parts of the normal row ``r_a x n`` and ``r_b x n`` (``r``:
#: the point's offset from each body's origin; ``n . v_rel = n . (v_a - v_b) + w_a . (r_a x
#: n) - w_b . (r_b x n)``), the offsets of the patch-friction point from each body's origin,
#: separation, target normal velocity, crushing cap, friction coefficient, patch role, the
#: three effective masses, the horizontal tangent ``t1`` (its z is 0; :func:`tangent_basis`)
#: and the split row's target pseudo-velocity; then the 3-D point (diagnostics and breaking).
#: ``t1`` and the split target are constant over the step: the narrow phase computes them
#: once, with the arithmetic the passes used to repeat, so the values are bit for bit the same
NX, NY, NZ, AAX, AAY, AAZ, ABX, ABY, ABZ, FAX, FAY, FAZ, FBX, FBY, FBZ = range(15)
SEP, TGT, CAP, MUS, FR, KN, KT, KT2 = range(15, 23)
T1X, T1Y, TGP = range(23, 26)
PX, PY, PZ = range(26, 29)
NCF = 29
# ---- contact impulses (s.ci[c] vector: the part of a contact the solve rewrites) ------
#: accumulated normal, two friction and the pseudo impulses, then their last-pass increments
LN, LT, LT2, LP, DN, DTG, DTG2, DP = range(8)
NCI = 8
# ---- contact units (s.ul[u] int vector, listed by the narrow phase) ----------------------
#: a unit is a single contact point or a two-point manifold: the floe, its (first) slot, the
#: other body and flags: UL_TWO (the first of a manifold), UL_QUIET (no impulse of the unit
#: changed in the last pass), UL_MASS (the effective masses of its points are in their records:
#: computed this step when the unit was first updated; the narrow phase lists it without)
UL_A, UL_K, UL_B, UL_FL = range(4)
UL_TWO, UL_QUIET, UL_MASS = 1, 2, 4
#: ``s.moved`` of a body whose two impulse buffers may differ by more than one pass of
#: increments this step (no quiet skip for its units until the next step)
MOVED_TAINT = 1 << 20
#: contact units per block of the serial pass schedule (:func:`.contact.solve_all`)
SCHED_BLOCK = 32
#: ``s.front[it * FRONT_STRIDE]``: the next block of pass ``it`` in the pass schedule; one
#: cache line per pass, because the pipelined step's two threads own different passes
FRONT_STRIDE = 16
# ---- the pipelined step's shared slots (s.duo, i32; :func:`.step.duo_step`) ----------------
#: groups 32 slots (128 bytes) apart, so that what one thread writes often never shares a
#: cache line with what the other writes. Thread 1 joining, the steps the first thread has
#: started and their rebuild flag; what the walk has published (blocks ready, units listed,
#: grid lines done); the steps the second
#: thread has finished, the stop request and the pass split; each thread's waits; the
#: second thread's unit counters (at ``DU_CNT + N_QUIET``, ``DU_CNT + N_IDLE``). The passes'
#: locks of the pipelined step are ``s.front[it * FRONT_STRIDE + 1]``
DU_CLAIM, DU_STEP, DU_REB = 64, 65, 66
DU_READY, DU_NU, DU_LINE = 96, 97, 98
DU_DONE, DU_STOP, DU_K = 128, 129, 130
DU_WAIT_A = 160
DU_WAIT_B = 192
DU_CNT = 224
#: set by the host (tests): ``DU_FIX = k + 1`` fixes the pass split at ``k``; ``DU_SOLO = 1``
#: makes thread 0 do every step alone (the fallback when thread 1 does not join)
DU_FIX, DU_SOLO = 256, 257
N_DUO = 320
# ---- body block (s.bk[b] vector, written by the prediction every step) --------------------
#: predicted velocity (vx, vy, vz) and angular rate (wx, wy, wz) of a floe before the contact
#: impulses: one vector per body, so the solve reads a body in one cache line instead of one
#: per field (the vessel keeps ``s.v0, s.w0``)
BVX, BVY, BVZ, BWX, BWY, BWZ = range(6)
NBK = 6
# ---- floe mobilities (m.mob[a] vector, static) --------------------------------------------
#: 1/m in the plane, 1/m vertically, 1/I_z, 1/I_h about the horizontal axes (the vertical ones
#: 0 when the floes are locked to the plane)
BIM, BIMZ, BII, BIH = range(4)
NMOB = 4
#: contact kinds (s.ck feature keys are per kind; ``s.cb`` holds the other body)
# ---- flag record (s.flag_f[q] vector) ------------------------------------------------------
FL_PX, FL_PY, FL_NX, FL_NY, FL_FZ = 0, 1, 2, 3, 4
NFL = 5

BIG = 1.0e30
#: ``s.pe`` code of a neighbour pair whose bounding circles were apart (SAT axes are < 2048)
PE_APART = 4095
#: m; a pair is skipped on the motion bound only with this much to spare over the margin
#: (far above the rounding of the bound in f32 or f64)
MOTION_SAFETY = 5.0e-5
#: m; the separating-axis test skips an edge's vertex loop only when the bound on that edge's
#: separation is below the answer by this much (far above the rounding of either in f32 or f64)
SAT_SLACK = 5.0e-5
#: m/s; a contact whose tangential relative velocity exceeds this at the end of a step is
#: sliding (dynamic friction next step), otherwise sticking (static friction)
SLIDE_EPS = 2.0e-3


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
def grid_lines(m: ti.template()):
    """The grid's lines (the unit of its two-level prefix sum) and their length in cells:
    columns of ``NCY`` cells when ``gi[GRID_COLS]`` is 1, else rows of ``NCX`` cells."""
    nl = m.gi[NCY]
    ll = m.gi[NCX]
    if m.gi[GRID_COLS] == 1:
        nl = m.gi[NCX]
        ll = m.gi[NCY]
    return nl, ll


@ti.func
def cell_index(m: ti.template(), cx, cy):
    """Index of cell ``(cx, cy)``: line by line along the tank's shorter side, so that the
    floes sorted by cell (``s.sorted_id``) are in an order where neighbours lie within about
    two lines of each other (the solve's pass schedule relies on that for its locality)."""
    nl, ll = grid_lines(m)
    line = cy
    pos = cx
    if m.gi[GRID_COLS] == 1:
        line = cx
        pos = cy
    return line * ll + pos


@ti.func
def cell_coords(m: ti.template(), c):
    """``(cx, cy)`` of cell index ``c`` (the inverse of :func:`cell_index`)."""
    _nl, ll = grid_lines(m)
    cx = c % ll
    cy = c // ll
    if m.gi[GRID_COLS] == 1:
        cx = c // ll
        cy = c % ll
    return cx, cy


@ti.func
def tilt_matrix(th):
    """Rotation matrix of the rotation vector ``(th_x, th_y, 0)`` (Rodrigues)."""
    a = ti.sqrt(th[0] * th[0] + th[1] * th[1])
    R = ti.Matrix.identity(float, 3)
    if a > 0.0:
        kx = th[0] / a
        ky = th[1] / a
        c = ti.cos(a)
        sn = ti.sin(a)
        C = 1.0 - c
        R = ti.Matrix([[c + kx * kx * C, kx * ky * C, ky * sn],
                       [kx * ky * C, c + ky * ky * C, -kx * sn],
                       [-ky * sn, kx * sn, c]])
    return R


@ti.func
def plane_gradient(th):
    """Height gradient ``dz/dx, dz/dy`` of a floe's mid-plane tilted by ``th``."""
    R = tilt_matrix(th)
    nz = R[2, 2]
    return ti.Vector([-R[0, 2] / nz, -R[1, 2] / nz])


@ti.func
def body_velocity(m: ti.template(), s: ti.template(), b, buf):
    """Velocity ``(vx, vy, vz)``, angular rate ``(wx, wy, wz)`` and the pseudo ones of body
    ``b`` from the predicted velocities plus the impulse totals in buffer ``buf``. Walls
    (b < 0) are at rest; the vessel moves in the plane only."""
    v = ti.Vector([0.0, 0.0, 0.0])
    w = ti.Vector([0.0, 0.0, 0.0])
    vp = ti.Vector([0.0, 0.0, 0.0])
    wp = ti.Vector([0.0, 0.0, 0.0])
    if b >= 0:
        P = ti.Vector([ti.cast(s.P[buf, b, PX_], float), ti.cast(s.P[buf, b, PY_], float)]
                      ) * INV_FIX
        L = ti.cast(s.P[buf, b, LZ_], float) * INV_FIX
        Pp = ti.Vector([ti.cast(s.P[buf, b, QX_], float),
                        ti.cast(s.P[buf, b, QY_], float)]) * INV_FIX
        Lp = ti.cast(s.P[buf, b, QZ_], float) * INV_FIX
        if b == s.hull_index:
            Mi = s.hull_invM[None]
            vh = s.v0[b] + Mi @ P
            vph = Mi @ Pp
            v = ti.Vector([vh[0], vh[1], 0.0])
            w = ti.Vector([0.0, 0.0, s.w0[b] + s.hull_invI[None] * L])
            vp = ti.Vector([vph[0], vph[1], 0.0])
            wp = ti.Vector([0.0, 0.0, s.hull_invI[None] * Lp])
        else:
            bk = s.bk[b]
            mob = m.mob[b]
            im = mob[BIM]
            imz = mob[BIMZ]
            ii = mob[BII]
            ih = mob[BIH]
            Pz = ti.cast(s.P[buf, b, PZ_], float) * INV_FIX
            Lx = ti.cast(s.P[buf, b, LX_], float) * INV_FIX
            Ly = ti.cast(s.P[buf, b, LY_], float) * INV_FIX
            Qz = ti.cast(s.P[buf, b, QPZ_], float) * INV_FIX
            Qx = ti.cast(s.P[buf, b, QLX_], float) * INV_FIX
            Qy = ti.cast(s.P[buf, b, QLY_], float) * INV_FIX
            v = ti.Vector([bk[BVX] + im * P[0], bk[BVY] + im * P[1], bk[BVZ] + imz * Pz])
            w = ti.Vector([bk[BWX] + ih * Lx, bk[BWY] + ih * Ly, bk[BWZ] + ii * L])
            vp = ti.Vector([im * Pp[0], im * Pp[1], imz * Qz])
            wp = ti.Vector([ih * Qx, ih * Qy, ii * Lp])
    return v, w, vp, wp


@ti.func
def point_velocity(v, w, r):
    """Velocity of the point at offset ``r`` of a body moving with ``v``, ``w``."""
    return v + w.cross(r)


@ti.func
def body_eff_mass(m: ti.template(), s: ti.template(), b, r, n):
    """``n^T M_b^-1 n + (r x n)^T I_b^-1 (r x n)`` times the body's mass-splitting count
    (Jacobi; 1 with Gauss-Seidel passes, ``m.gi[GAUSS_SEIDEL]``; 3-D; the vessel
    contributes its planar mobility only)."""
    return body_eff_mass_rn(m, s, b, n, r.cross(n))


@ti.func
def body_eff_mass_rn(m: ti.template(), s: ti.template(), b, n, rn):
    """:func:`body_eff_mass` from the row's angular part ``rn = r x n``."""
    k = 0.0
    if b >= 0:
        cnt = ti.cast(ti.max(s.ninc[b], 1), float)
        if m.gi[GAUSS_SEIDEL] > 0:
            cnt = 1.0
        if b == s.hull_index:
            nh = ti.Vector([n[0], n[1]])
            k = (nh.dot(s.hull_invM[None] @ nh) + rn[2] * rn[2] * s.hull_invI[None]) * cnt
        else:
            mob = m.mob[b]
            k = (mob[BIM] * (n[0] * n[0] + n[1] * n[1]) + mob[BIMZ] * n[2] * n[2]
                 + (rn[0] * rn[0] + rn[1] * rn[1]) * mob[BIH] + rn[2] * rn[2] * mob[BII]) * cnt
    return k


@ti.func
def add_fixed(s: ti.template(), buf, b, q, o: ti.template(), serial: ti.template()):
    """Add the int64 vector ``q`` = (x, y, yaw, z, roll, pitch) to body ``b``'s totals in
    buffer ``buf``: the real impulse slots (``o = 0``: PX_ .. LZ_, PZ_ .. LY_) or the pseudo
    ones (``o = 3``: QX_ .. QZ_, QPZ_ .. QLY_). ``serial``: no other thread adds to this
    body meanwhile (the one-thread and the pipelined step), so plain adds do (a locked add
    costs tens of cycles, and the pipelined step's loop is a parallel one, where Taichi
    keeps every atomic); else atomics."""
    if ti.static(serial):
        for j, slot in ti.static(enumerate((PX_, PY_, LZ_, PZ_, LX_, LY_))):
            s.P[buf, b, slot + o] = s.P[buf, b, slot + o] + q[j]
    else:
        ti.atomic_add(s.P[buf, b, PX_ + o], q[0])
        ti.atomic_add(s.P[buf, b, PY_ + o], q[1])
        ti.atomic_add(s.P[buf, b, LZ_ + o], q[2])
        ti.atomic_add(s.P[buf, b, PZ_ + o], q[3])
        ti.atomic_add(s.P[buf, b, LX_ + o], q[4])
        ti.atomic_add(s.P[buf, b, LY_ + o], q[5])


@ti.func
def fixed_twist(J, L, sign: ti.template()):
    """``sign`` times the impulse ``J`` and angular impulse ``L`` in fixed point, in the order
    of :func:`add_fixed`."""
    return ti.Vector([to_fix(J[0]), to_fix(J[1]), to_fix(L[2]), to_fix(J[2]), to_fix(L[0]),
                      to_fix(L[1])]) * sign


@ti.func
def add_impulse(s: ti.template(), buf, b, J, L, Jp, Lp, sign: ti.template(),
                serial: ti.template()):
    """Add ``sign`` times the impulse ``J`` with angular impulse ``L`` (about the body's
    centroid, or the vessel's reference point) and the pseudo impulse ``Jp``, ``Lp`` to the
    fixed-point totals of body ``b`` (no-op for walls, b < 0; ``serial``: :func:`add_fixed`)."""
    if b >= 0:
        add_fixed(s, buf, b, fixed_twist(J, L, sign), 0, serial)
        if Jp[0] != 0.0 or Jp[1] != 0.0 or Jp[2] != 0.0:
            add_fixed(s, buf, b, fixed_twist(Jp, Lp, sign), 3, serial)


@ti.func
def add_warm_start(s: ti.template(), b, J, L, sign: ti.template(), serial: ti.template()):
    """Add ``sign`` times the warm-start impulse ``J`` (angular ``L``) to both buffers of body
    ``b``'s totals (rounded once; no pseudo part; no-op for walls, b < 0; ``serial``:
    :func:`add_fixed`)."""
    if b >= 0:
        q = fixed_twist(J, L, sign)
        for buf in ti.static(range(2)):
            add_fixed(s, buf, b, q, 0, serial)


@ti.func
def predicted_motion(m: ti.template(), s: ti.template(), b):
    """Predicted velocity and angular rate (3-D, before the contact impulses) of body b."""
    v = ti.Vector([0.0, 0.0, 0.0])
    w = ti.Vector([0.0, 0.0, 0.0])
    if b >= 0:
        if b == s.hull_index:
            v = ti.Vector([s.v0[b][0], s.v0[b][1], 0.0])
            w = ti.Vector([0.0, 0.0, s.w0[b]])
        else:
            bk = s.bk[b]
            v = ti.Vector([bk[BVX], bk[BVY], bk[BVZ]])
            w = ti.Vector([bk[BWX], bk[BWY], bk[BWZ]])
    return v, w


@ti.func
def body_origin(m: ti.template(), s: ti.template(), b):
    """3-D point about which body ``b``'s angular impulses are taken: a floe's centroid, the
    vessel's reference point at the waterline, the origin for walls."""
    o = ti.Vector([0.0, 0.0, 0.0])
    if b >= 0:
        o = ti.Vector([s.x[b][0], s.x[b][1], 0.0])
        if b != s.hull_index:
            o[2] = m.prm[Z_EQ] + s.z[b]
    return o


@ti.func
def tangent_basis(n):
    """Unit tangents ``t1`` (horizontal, along the waterline of the contact) and
    ``t2 = n x t1`` of a 3-D unit normal ``n``."""
    h = ti.sqrt(n[0] * n[0] + n[1] * n[1])
    t1 = ti.Vector([1.0, 0.0, 0.0])  # (its z stays 0: the record keeps only x, y)
    if h > 1.0e-9:
        t1 = ti.Vector([-n[1] / h, n[0] / h, 0.0])
    t2 = n.cross(t1)
    return t1, t2
