"""Phase: the vessel (planar, 3 DOF): velocity prediction before the solve, integration and
the hull load accumulators after it.

Reads: ``s.ctrl`` (tau_b or the carriage velocity), the vessel's pose and velocity, the
impulse totals on the hull (``s.P[buf, HULL]``), ``s.uacc`` (ice area under the bottom).
Writes: ``s.v0, s.w0, s.hull_invM, s.hull_invI`` of the hull, the hull's world geometry
(:func:`narrowphase.hull_world`), its pose and velocity, ``s.hacc`` (ice, hydrodynamic and
carriage loads, the vertical load and the area of ice under the bottom), ``s.si[N_REBUILD]``.
"""

import taichi as ti

from .layout import (
    CUR_X,
    CUR_Y,
    DT,
    H_ABS,
    H_CAR,
    H_HYD,
    H_ICE,
    H_NSTEP,
    H_NUPREV,
    H_UNDER,
    H_VERT,
    INV_FIX,
    LX_,
    LY_,
    LZ_,
    MODE,
    MODE_TOWING,
    N_NAN,
    N_P,
    N_REBUILD,
    PX_,
    PY_,
    PZ_,
    REBUILD_KEEP,
    SKIN,
    TAU_N,
    TAU_X,
    TAU_Y,
    TOW_R,
    TOW_X,
    TOW_Y,
    VD1,
    VD2,
    VD3,
    VM1,
    VM2,
    VM3,
    body_velocity,
)
from .narrowphase import hull_world

#: m^2 per int64 unit of the under-hull area sum (fixed point: order-free)
AREA_FIX = 2.0**40


@ti.func
def vessel_predict(m: ti.template(), s: ti.template()):
    """Vessel velocity before the contact solve (serial; called from a one-thread task).

    Towing: the carriage prescribes ``[x_dot, y_dot, psi_dot]`` in {t} (kinematic, infinite
    mass for the ice). Dynamic (free running, DP): ``M nu_dot + C(nu) nu + D (nu - nu_c) = tau``
    with ``C(nu) nu = [-m22 r v, m11 r u, (m22 - m11) u v]``, integrated with implicit damping
    on the velocity held in {t}: since re-projecting that velocity on the turned body axes
    already accounts for ``M S(r) nu``, the step subtracts ``C(nu) nu - M S(r) nu = [(m11 -
    m22) r v, (m11 - m22) r u, (m22 - m11) u v]``; the contact solve then adds the ice
    impulses with the mass ``M``.
    """
    H = s.hull_index
    for q in ti.static(range(N_P)):
        s.P[0, H, q] = 0
        s.P[1, H, q] = 0
    s.ninc[H] = 0
    s.moved[H] = -1
    s.uacc[None] = 0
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
        # the velocity is kept in {t} and projected on the body axes every step, so the
        # turning of {b} is already in it: subtract C(nu) nu - M S(r) nu, not C(nu) nu
        # (zero for m11 = m22; the audit's ODE test caught the double count)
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
        Fx = ti.cast(s.P[buf, H, PX_], float) * INV_FIX / dt
        Fy = ti.cast(s.P[buf, H, PY_], float) * INV_FIX / dt
        Nz = ti.cast(s.P[buf, H, LZ_], float) * INV_FIX / dt
        X = c * Fx + sn * Fy
        Y = -sn * Fx + c * Fy
        Fz = ti.cast(s.P[buf, H, PZ_], float) * INV_FIX / dt
        Lx = ti.cast(s.P[buf, H, LX_], float) * INV_FIX / dt
        Ly = ti.cast(s.P[buf, H, LY_], float) * INV_FIX / dt
        s.hacc[H_VERT + 0] += Fz
        s.hacc[H_VERT + 1] += c * Lx + sn * Ly
        s.hacc[H_VERT + 2] += -sn * Lx + c * Ly
        s.hacc[H_UNDER] += ti.cast(s.uacc[None], float) / AREA_FIX
        v3, w3, vp3, wp3 = body_velocity(m, s, H, buf)
        v = ti.Vector([v3[0], v3[1]])
        w = w3[2]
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
        # neighbour lists: rebuild next step once a floe moved more than skin / 2 (the
        # geometry is unchanged, so the pairs' cached separations carry over)
        s.si[N_REBUILD] = 0
        if s.dispmax[None] > 0.5 * m.prm[SKIN]:
            s.si[N_REBUILD] = REBUILD_KEEP
        s.dispmax[None] = 0.0
        spd = v.norm()
        if not (spd == spd):
            ti.atomic_add(s.si[N_NAN], 1)
