"""Phase: integrate the floes (velocities from the impulse totals, symplectic Euler for the
poses, the pseudo-velocities moving the poses only), friction states, diagnostics and the
breaking check.

Reads: the impulse totals ``s.P[buf]``, the contact records and impulses (``s.cf, s.ci``),
the predicted velocities.
Writes: ``s.v, s.w, s.vz, s.wh`` and ``s.x, s.psi, s.z, s.th``; ``s.still``; the motion sums
``s.dacc, s.racc`` and ``s.dispmax``; the warm-start memory ``s.pcn, s.pk, s.pw``; the
diagnostics (``s.sd``, crushing and NaN counters); the under-hull area ``s.uacc``; and,
through :mod:`.fracture`, the bending loads and breaking flags. Clears the grid counts.
"""

import taichi as ti

from .fracture import bending_check
from .layout import (
    CAP,
    DT,
    FAX,
    FAY,
    FAZ,
    FBX,
    FBY,
    FBZ,
    FR,
    LN,
    LT,
    LT2,
    MAX_CRUSH,
    MAX_SPD,
    MAX_TILT,
    MODE,
    MODE_TOWING,
    MUS,
    N_CRUSH,
    N_LIVE,
    N_NAN,
    N_PAR,
    NX,
    NY,
    NZ,
    SDI_OFF,
    SLEEP_TOL,
    SLIDE_EPS,
    T1X,
    T1Y,
    body_velocity,
    point_velocity,
    predicted_motion,
)
from .vessel import AREA_FIX


@ti.func
def phase_integrate(m: ti.template(), s: ti.template(), buf, serial: ti.template()):
    nlive = s.si[N_LIVE]
    ti.loop_config(serialize=serial)
    for a in range(ti.max(nlive, m.ncells_f[None])):
        if a < m.ncells_f[None]:
            s.cell_count[a] = 0
        if a < nlive:
            integrate_floe(m, s, a, buf, s.si[N_PAR], s.si[MODE], serial)


@ti.func
def integrate_floe(m: ti.template(), s: ti.template(), a, buf, par, mode, serial: ti.template()):
    """Floe ``a``'s step (impulse totals in buffer ``buf``): velocities, pose, motion sums,
    friction states and warm-start memory (buffer ``par = s.si[N_PAR]``), diagnostics, bending
    check; ``mode = s.si[MODE]``. The caller reads those two once (on the pipelined step the
    line of ``s.si`` is the other thread's). ``serial``: one thread integrates (the
    one-thread and the pipelined step), so the step's maxima are plain updates."""
    dt = m.prm[DT]
    H = s.hull_index
    tol = m.prm[SLEEP_TOL]
    # no contact touched the floe this step: its impulse totals are zero, its
    # velocity is the predicted one (exactly what the totals would add to it)
    v3 = ti.Vector([0.0, 0.0, 0.0])
    w3 = ti.Vector([0.0, 0.0, 0.0])
    vp3 = ti.Vector([0.0, 0.0, 0.0])
    wp3 = ti.Vector([0.0, 0.0, 0.0])
    if s.ninc[a] == 0:
        v3, w3 = predicted_motion(m, s, a)
    else:
        v3, w3, vp3, wp3 = body_velocity(m, s, a, buf)
    v = ti.Vector([v3[0], v3[1]])
    w = w3[2]
    s.v[a] = v
    s.w[a] = w
    x0 = s.x[a]
    psi0 = s.psi[a]
    z0 = s.z[a]
    th0 = s.th[a]
    xn = x0 + dt * (v + ti.Vector([vp3[0], vp3[1]]))
    psin = psi0 + dt * (w + wp3[2])
    vz = v3[2]
    wh = ti.Vector([w3[0], w3[1]])
    zn = z0 + dt * (vz + vp3[2])
    thn = th0 + dt * (wh + ti.Vector([wp3[0], wp3[1]]))
    # a floe is not allowed to turn over: the tilt stops at MAX_TILT
    tn = thn.norm()
    if tn > m.prm[MAX_TILT]:
        e = thn / tn
        thn = e * m.prm[MAX_TILT]
        wr = wh.dot(e)
        if wr > 0.0:
            wh -= wr * e
    # vertical sleep: an untouched floe that has all but settled rests exactly
    if (s.cn[a] == 0 and ti.abs(zn) < tol and ti.abs(thn[0]) < tol
            and ti.abs(thn[1]) < tol and ti.abs(vz) < tol and ti.abs(wh[0]) < tol
            and ti.abs(wh[1]) < tol):
        zn = 0.0
        thn = ti.Vector([0.0, 0.0])
        vz = 0.0
        wh = ti.Vector([0.0, 0.0])
    s.vz[a] = vz
    s.wh[a] = wh
    s.x[a] = xn
    s.psi[a] = psin
    s.z[a] = zn
    s.th[a] = thn
    s.still[a] = 1 if (xn[0] == x0[0] and xn[1] == x0[1] and psin == psi0
                       and thn[0] == th0[0] and thn[1] == th0[1]) else 0
    dpsi = ti.abs(psin - psi0)
    dth = (thn - th0).norm()
    # the floe's own sums: one writer on every path (no atomic, which for a float in a
    # parallel loop is a compare-and-swap loop)
    s.dacc[a] = s.dacc[a] + (xn - x0).norm() + m.radius[a] * (dpsi + dth)
    s.racc[a] = s.racc[a] + dpsi + dth
    disp = (xn - s.x_ref[a]).norm()
    spd = v3.norm() + w3.norm() * m.radius[a]
    if ti.static(serial):
        s.dispmax[None] = ti.max(s.dispmax[None], disp)
    else:
        ti.atomic_max(s.dispmax[None], disp)
    if not (spd == spd):
        ti.atomic_add(s.si[N_NAN], 1)
    elif ti.static(serial):
        s.sdi[SDI_OFF + MAX_SPD] = ti.max(s.sdi[SDI_OFF + MAX_SPD], spd)
    else:
        ti.atomic_max(s.sdi[SDI_OFF + MAX_SPD], spd)
    # friction states, crushing diagnostics, the ice under the hull
    s.pcn[a] = s.cn[a]
    c0 = s.cbase[a]
    s.pbase[a] = c0
    under = 0
    for k in range(s.cn[a]):
        c = c0 + k
        rec = s.cf[c]
        imp = s.ci[c]
        s.pk[par, c] = s.ck[c]
        bb = s.cb[c]
        vb, wb, vpb, wpb = body_velocity(m, s, bb, buf)
        if bb == H and mode == MODE_TOWING:
            vb = ti.Vector([s.v0[H][0], s.v0[H][1], 0.0])
            wb = ti.Vector([0.0, 0.0, s.w0[H]])
        fa = ti.Vector([rec[FAX], rec[FAY], rec[FAZ]])
        fb = ti.Vector([rec[FBX], rec[FBY], rec[FBZ]])
        n = ti.Vector([rec[NX], rec[NY], rec[NZ]])
        t1 = ti.Vector([rec[T1X], rec[T1Y], 0.0])  # tangent_basis(n), from the record
        t2 = n.cross(t1)
        dvc = point_velocity(v3, w3, fa) - point_velocity(vb, wb, fb)
        vt1 = t1.dot(dvc)
        vt2 = t2.dot(dvc)
        sliding = 0.0
        role = ti.cast(rec[FR], ti.i32)
        if role > 0:
            lnt = imp[LN]
            if role == 2 and k + 1 < s.cn[a]:  # as in the solve: partner present
                lnt += s.ci[c + 1][LN]
            tl = ti.sqrt(imp[LT] * imp[LT] + imp[LT2] * imp[LT2])
            saturated = tl >= 0.999 * rec[MUS] * lnt
            if saturated and ti.sqrt(vt1 * vt1 + vt2 * vt2) > SLIDE_EPS:
                sliding = 1.0
        s.pw[par, c] = ti.Vector([imp[LN], imp[LT], imp[LT2], sliding])
        if rec[CAP] > 0.0:
            ratio = imp[LN] / rec[CAP]
            if ti.static(serial):
                s.sdi[SDI_OFF + MAX_CRUSH] = ti.max(s.sdi[SDI_OFF + MAX_CRUSH], ratio)
            else:
                ti.atomic_max(s.sdi[SDI_OFF + MAX_CRUSH], ratio)
            if ratio >= 1.0 - 1e-9:
                ti.atomic_add(s.si[N_CRUSH], 1)
        if bb == H and rec[NZ] <= -0.999:
            under = 1
    if under == 1:
        ua = ti.cast(ti.round(m.area[a] * AREA_FIX), ti.i64)
        if ti.static(serial):
            s.uacc[None] = s.uacc[None] + ua
        else:
            ti.atomic_add(s.uacc[None], ua)
    bending_check(m, s, a)
