"""Phase: contact solve (velocity level, nonsmooth, Jacobi with mass splitting), in 3-D.

Reads: the contact records ``s.cf, s.cb`` (narrow phase), the body blocks ``s.bk`` (predicted
velocities and mobilities) and the impulse totals of the read buffer of ``s.P``. Writes: the
contact impulses ``s.ci`` (accumulated and last-pass increments), the effective masses into
``s.cf`` (first pass) and the increments into the write buffer of ``s.P``.

The physics of one contact (:func:`solve_contact`)
--------------------------------------------------
* Normal: ``lambda_n <- clamp(lambda_n - (v_n - v_target) K_n, 0, cap)`` with ``cap =
  sigma_c A_c dt`` (crushing: the normal *force* is limited by the compressive strength on the
  crushed area) and the target velocity from restitution or the speculative gap.
* Friction: a true Coulomb cone. Two tangential rows ``t1`` (horizontal) and ``t2 = n x t1``
  are solved together and the pair is projected onto the disc ``|lambda_t| <= mu L_n``, with
  ``L_n`` the normal impulse of the contact (hull, a single point) or of its manifold (patch
  friction at the manifold's midpoint for floe-floe and wall manifolds). ``mu`` is static
  while the contact sticks and dynamic once it slides (state of the previous step).
  The planar solver's sloped-hull contact resolved the friction along the waterline and the
  slope separately and could reach ``sqrt(2) mu lambda``; the disc cannot.
* Split impulse: the position error is removed on pseudo-velocities that move the poses but
  never the real velocities (no energy is added).

Every body's mass is divided among its contacts (Tonge et al. 2012), which makes the Jacobi
iteration convergent; the passes read one buffer and write the other, and all sums are int64
fixed point, so the result does not depend on the order of the threads.
"""

import taichi as ti

from .layout import (
    BETA,
    CAP,
    DN,
    DP,
    DT,
    DTG,
    DTG2,
    FAX,
    FAY,
    FAZ,
    FBX,
    FBY,
    FBZ,
    FR,
    KN,
    KT,
    KT2,
    LN,
    LP,
    LT,
    LT2,
    MUS,
    N_LIVE,
    NX,
    NY,
    NZ,
    RAX,
    RAY,
    RAZ,
    RBX,
    RBY,
    RBZ,
    SEP,
    SLOP,
    TGT,
    add_impulse,
    body_eff_mass,
    body_velocity,
    point_velocity,
    tangent_basis,
)


@ti.func
def safe_inv(k):
    """1 / k, or 0 for a direction no body can move in (floes locked to the plane:
    ``solver.vertical = false``)."""
    r = 0.0
    if k > 0.0:
        r = 1.0 / k
    return r


@ti.func
def contact_frame(rec):
    n = ti.Vector([rec[NX], rec[NY], rec[NZ]])
    ra = ti.Vector([rec[RAX], rec[RAY], rec[RAZ]])
    rb = ti.Vector([rec[RBX], rec[RBY], rec[RBZ]])
    fa = ti.Vector([rec[FAX], rec[FAY], rec[FAZ]])
    fb = ti.Vector([rec[FBX], rec[FBY], rec[FBZ]])
    return n, ra, rb, fa, fb


@ti.func
def solve_contact(m: ti.template(), s: ti.template(), a, k, first, rd, wr):
    """One Jacobi update of contact ``k`` of floe ``a`` (module docstring). The increments
    of this pass and of the previous one are added to buffer ``wr`` (fixed point);
    velocities are read from buffer ``rd``. The record ``s.cf`` is read (its effective
    masses written in the first pass only); the impulses ``s.ci`` are rewritten."""
    b = s.cb[a, k]
    rec = s.cf[a, k]
    imp = s.ci[a, k]
    n, ra, rb, fa, fb = contact_frame(rec)
    t1, t2 = tangent_basis(n)
    role = ti.cast(rec[FR], ti.i32)
    kn = rec[KN]
    kt = rec[KT]
    kt2 = rec[KT2]
    if first:
        kn = safe_inv(body_eff_mass(m, s, a, ra, n) + body_eff_mass(m, s, b, rb, n))
        kt = safe_inv(body_eff_mass(m, s, a, fa, t1) + body_eff_mass(m, s, b, fb, t1))
        kt2 = safe_inv(body_eff_mass(m, s, a, fa, t2) + body_eff_mass(m, s, b, fb, t2))
        s.cf[a, k][KN] = kn
        s.cf[a, k][KT] = kt
        s.cf[a, k][KT2] = kt2
    va, wa, vpa, wpa = body_velocity(m, s, a, rd)
    vb, wb, vpb, wpb = body_velocity(m, s, b, rd)
    dv = point_velocity(va, wa, ra) - point_velocity(vb, wb, rb)
    dvp = point_velocity(vpa, wpa, ra) - point_velocity(vpb, wpb, rb)
    dt = m.prm[DT]
    # normal
    vn = n.dot(dv)
    ln_old = imp[LN]
    ln = ti.min(ti.max(ln_old - (vn - rec[TGT]) * kn, 0.0), rec[CAP])
    dln = ln - ln_old
    # friction cone (patch rows for manifolds)
    lt_old = imp[LT]
    lt2_old = imp[LT2]
    lt = lt_old
    lt2 = lt2_old
    if role > 0:
        dvf = point_velocity(va, wa, fa) - point_velocity(vb, wb, fb)
        lnt = ln
        if role == 2:
            lnt += s.ci[a, k + 1][LN]
        lim = rec[MUS] * lnt
        lt = lt_old - t1.dot(dvf) * kt
        lt2 = lt2_old - t2.dot(dvf) * kt2
        tl = ti.sqrt(lt * lt + lt2 * lt2)
        if tl > lim:
            sc = 0.0
            if tl > 0.0:
                sc = lim / tl
            lt *= sc
            lt2 *= sc
    dlt = lt - lt_old
    dlt2 = lt2 - lt2_old
    # split impulse (position correction on pseudo-velocities)
    tgt_p = m.prm[BETA] * ti.max(-rec[SEP] - m.prm[SLOP], 0.0) / dt
    lp_old = imp[LP]
    lp = ti.max(lp_old - (n.dot(dvp) - tgt_p) * kn, 0.0)
    dlp = lp - lp_old
    # total increment to add to the write buffer: this pass + previous pass
    en = dln + imp[DN]
    et = dlt + imp[DTG]
    et2 = dlt2 + imp[DTG2]
    ep = dlp + imp[DP]
    s.ci[a, k] = ti.Vector([ln, lt, lt2, lp, dln, dlt, dlt2, dlp])
    if en != 0.0 or et != 0.0 or et2 != 0.0 or ep != 0.0:
        Jn = en * n
        Jt = et * t1 + et2 * t2
        Jp = ep * n
        add_impulse(s, wr, a, Jn + Jt, ra.cross(Jn) + fa.cross(Jt), Jp, ra.cross(Jp), 1)
        add_impulse(s, wr, b, Jn + Jt, rb.cross(Jn) + fb.cross(Jt), Jp, rb.cross(Jp), -1)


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
