"""Phase: contact solve (velocity level, nonsmooth; Jacobi with mass splitting, or projected
Gauss-Seidel), in 3-D.

Reads: the contact units ``s.ul`` and records ``s.cf`` (narrow phase), the body blocks
``s.bk`` (predicted velocities and mobilities) and the impulse totals of the read buffer of
``s.P``. Writes: the contact impulses ``s.ci`` (accumulated and last-pass increments), the
effective masses into ``s.cf`` (a unit's first update), the increments into the write buffer
of ``s.P``, the units' flags, the bodies' ``s.moved``, the counters ``s.si[N_QUIET], s.si[N_IDLE]``
and, on the serial path, the pass schedule ``s.blk_last, s.blk_hi, s.front``
(:func:`solve_all`).

The physics of one contact (:func:`solve_unit`)
-----------------------------------------------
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
* Tolerance (``solver.tolerance``, m/s; 0 by default): a floe-floe or floe-wall unit whose
  every row would change its impulse by at most the tolerance times the row's effective
  mass (all its velocity errors below the tolerance) keeps its impulses in that pass, unless
  a normal impulse would be released to zero. It is then quiet, and the exact quiet skip
  passes it by until one of its bodies moves. The update stays a function of the unit's
  own inputs, so the skips stay exact and the serial and threaded paths equal. What it
  costs: each contact's velocity error may stay up to the tolerance, of either sign (a slow
  impact can rebound by up to it; a contact met at less than it is held by the split
  impulse alone). The vessel's contacts are always solved exactly.

Two schemes (``solver.scheme``, ``m.gi[GAUSS_SEIDEL]``):

* **Jacobi** (the default): every body's mass is divided among its contacts (Tonge et al.
  2012), which makes the Jacobi iteration convergent; the passes read one buffer and write
  the other, and all sums are int64 fixed point, so the result does not depend on the order
  of the threads (the threaded path, the GPU).
* **Gauss-Seidel** (projected Gauss-Seidel, "sequential impulses"): each unit reads its
  bodies' totals as the units before it in the pass order left them and adds its own
  increments into the same buffer at once; every body's full mass is in every contact (no
  splitting). The pass order is the one the one-thread schedule (:func:`solve_all`) and
  the pipelined one (:func:`sched_shared`) already keep for Jacobi: pass ``it`` solves a
  block only after pass ``it - 1`` has solved every block sharing a body with it, and one
  pass is never solved by two threads at once. So each unit sees exactly the updates of
  the pass-by-pass sequential order (passes one after the other, units in list order),
  and the one-thread and pipelined steps agree bit for bit (tested). A
  parallel loop over the units cannot keep that order: the threaded CPU path and the GPU
  refuse the scheme (:class:`taichi_ice.IceTank`). A pass carries information across the
  whole contact network instead of one contact deep, so fewer passes reach the same
  accuracy (docs/performance-log.md, "A fifteenth round").
"""

import taichi as ti

from .layout import (
    AAX,
    AAY,
    AAZ,
    ABX,
    ABY,
    ABZ,
    CAP,
    DN,
    DP,
    DTG,
    DTG2,
    FAX,
    FAY,
    FAZ,
    FBX,
    FBY,
    FBZ,
    FR,
    FRONT_STRIDE,
    GAUSS_SEIDEL,
    KN,
    KT,
    KT2,
    LN,
    LP,
    LT,
    LT2,
    MOVED_TAINT,
    MUS,
    N_IDLE,
    N_QUIET,
    N_UNITS,
    NX,
    NY,
    NZ,
    SCHED_BLOCK,
    SKIP_STILL,
    SOLVE_TOL,
    T1X,
    T1Y,
    TGP,
    TGT,
    UL_A,
    UL_B,
    UL_FL,
    UL_K,
    UL_MASS,
    UL_QUIET,
    UL_TWO,
    add_impulse,
    body_eff_mass,
    body_eff_mass_rn,
    body_velocity,
    point_velocity,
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
def normal_frame(rec):
    """A contact record's normal ``n`` and the normal row's angular parts ``r_a x n``,
    ``r_b x n``."""
    return (ti.Vector([rec[NX], rec[NY], rec[NZ]]), ti.Vector([rec[AAX], rec[AAY], rec[AAZ]]),
            ti.Vector([rec[ABX], rec[ABY], rec[ABZ]]))


@ti.func
def normal_residuals(m: ti.template(), rec, n, an, bn, va, wa, vpa, wpa, vb, wb, vpb, wpb):
    """How far a point's normal velocity and normal pseudo-velocity lie above their targets
    (``v_n - v_target``, ``v_pn - v_ptarget``): the normal and split rows push only when
    these are negative (:func:`normal_and_split`, :func:`stays_open`)."""
    vn = n.dot(va - vb) + wa.dot(an) - wb.dot(bn)
    vpn = n.dot(vpa - vpb) + wpa.dot(an) - wpb.dot(bn)
    return vn - rec[TGT], vpn - rec[TGP]


@ti.func
def contact_rows(m: ti.template(), s: ti.template(), a, b, c, need):
    """Contact record ``c`` of floe ``a`` (other body ``b``): the record, frame and effective masses
    (with ``need``, computed and stored in the record: the first update of the unit this step,
    flag :data:`layout.UL_MASS`). They depend only on the step's constant geometry, masses and
    contact counts, so computing them in a later pass gives the same values."""
    rec = s.cf[c]
    n, an, bn = normal_frame(rec)
    fa = ti.Vector([rec[FAX], rec[FAY], rec[FAZ]])
    fb = ti.Vector([rec[FBX], rec[FBY], rec[FBZ]])
    # the tangents of tangent_basis(n), the horizontal one stored by the narrow phase
    t1 = ti.Vector([rec[T1X], rec[T1Y], 0.0])
    t2 = n.cross(t1)
    kn = rec[KN]
    kt = rec[KT]
    kt2 = rec[KT2]
    if need:
        kn = safe_inv(body_eff_mass_rn(m, s, a, n, an) + body_eff_mass_rn(m, s, b, n, bn))
        kt = safe_inv(body_eff_mass(m, s, a, fa, t1) + body_eff_mass(m, s, b, fb, t1))
        kt2 = safe_inv(body_eff_mass(m, s, a, fa, t2) + body_eff_mass(m, s, b, fb, t2))
        s.cf[c][KN] = kn
        s.cf[c][KT] = kt
        s.cf[c][KT2] = kt2
    return rec, n, an, bn, fa, fb, t1, t2, kn, kt, kt2


@ti.func
def normal_and_split(m: ti.template(), rec, imp, n, an, bn, kn, va, wa, vpa, wpa, vb, wb, vpb,
                     wpb):
    """The normal row (crushing cap) and the split-impulse row of one contact point (angular
    parts ``an = r_a x n``, ``bn = r_b x n``): the new accumulated impulses and their
    increments ``ln, dln, lp, dlp``."""
    rn, rp = normal_residuals(m, rec, n, an, bn, va, wa, vpa, wpa, vb, wb, vpb, wpb)
    ln_old = imp[LN]
    ln = ti.min(ti.max(ln_old - rn * kn, 0.0), rec[CAP])
    lp_old = imp[LP]
    lp = ti.max(lp_old - rp * kn, 0.0)
    return ln, ln - ln_old, lp, lp - lp_old


@ti.func
def friction_cone(rec, imp, lnt, t1, t2, fa, fb, kt, kt2, va, wa, vb, wb):
    """The two friction rows at the (patch) friction point, projected on the Coulomb disc
    ``|lambda_t| <= mu lnt``: the new impulses and their increments."""
    dvf = point_velocity(va, wa, fa) - point_velocity(vb, wb, fb)
    lim = rec[MUS] * lnt
    lt_old = imp[LT]
    lt2_old = imp[LT2]
    lt = lt_old - t1.dot(dvf) * kt
    lt2 = lt2_old - t2.dot(dvf) * kt2
    tl = ti.sqrt(lt * lt + lt2 * lt2)
    if tl > lim:
        sc = 0.0
        if tl > 0.0:
            sc = lim / tl
        lt *= sc
        lt2 *= sc
    return lt, lt2, lt - lt_old, lt2 - lt2_old


@ti.func
def stays_open(m: ti.template(), rec, massed, va, wa, vpa, wpa, vb, wb, vpb, wpb):
    """Whether a contact point with zero impulses keeps them all zero in this pass: its
    normal row and its split row both stay at the clamp (``(v_n - v_target) K_n >= 0``, the
    same products as :func:`normal_and_split`); its friction rows then have a zero limit.
    Before its effective mass is computed (``massed`` false) the residuals' signs decide
    (``K_n >= 0``, so ``v_n >= v_target`` suffices; a point that fails only this, not the
    product test, is updated instead, with the same zero result)."""
    n, an, bn = normal_frame(rec)
    rn, rp = normal_residuals(m, rec, n, an, bn, va, wa, vpa, wpa, vb, wb, vpb, wpb)
    res = rn >= 0.0 and rp >= 0.0
    if massed:
        kn = rec[KN]
        res = rn * kn >= 0.0 and rp * kn >= 0.0
    return res


@ti.func
def all_zero(imp):
    """Every accumulated impulse and last-pass increment of a contact is zero."""
    return (imp[LN] == 0.0 and imp[LT] == 0.0 and imp[LT2] == 0.0 and imp[LP] == 0.0
            and imp[DN] == 0.0 and imp[DTG] == 0.0 and imp[DTG2] == 0.0 and imp[DP] == 0.0)


@ti.func
def solve_unit(m: ti.template(), s: ti.template(), a, b, c, two, need, it, rd, wr, lazy, cq,
               serial: ti.template()):
    """The unit's update (:func:`update_unit`), or, with ``lazy`` (the exact shortcuts on),
    nothing for an *open* unit: every impulse and increment of its points zero and every
    point staying open (:func:`stays_open`). The full update would then leave them all zero
    (up to the sign of a zero, which no later product or comparison can tell) and add
    nothing, so the result is the same; the check costs the two bodies' velocities and the
    normal rows. This holds in every pass, the first included: ``need`` says that the
    effective masses are not yet in the records (:data:`layout.UL_MASS`), and the first
    update computes them, so a unit that stays open all step never has them computed (about
    half of Case 2's units are open speculative contacts, docs/performance-log.md, "A
    twenty-fifth round").
    ``cq``: where the open unit is counted (:func:`bump`); ``serial``: no other thread
    touches the two bodies meanwhile (plain updates, :func:`.layout.add_fixed`). Returns
    whether an impulse changed and whether the unit was updated (its masses now stored)."""
    va, wa, vpa, wpa = body_velocity(m, s, a, rd)
    vb, wb, vpb, wpb = body_velocity(m, s, b, rd)
    idle = False
    if lazy and all_zero(s.ci[c]):
        idle = stays_open(m, s.cf[c], not need, va, wa, vpa, wpa, vb, wb, vpb, wpb)
        if idle and two:
            idle = all_zero(s.ci[c + 1]) and stays_open(m, s.cf[c + 1], not need, va, wa,
                                                           vpa, wpa, vb, wb, vpb, wpb)
    now = False
    if idle:
        bump(s, cq, N_IDLE, serial)
    else:
        now = update_unit(m, s, a, b, c, two, need, it, wr, va, wa, vpa, wpa, vb, wb, vpb,
                          wpb, serial)
    return now, not idle


@ti.func
def update_unit(m: ti.template(), s: ti.template(), a, b, c, two, need, it, wr, va, wa, vpa,
                wpa, vb, wb, vpb, wpb, serial: ti.template()):
    """One Jacobi update of a contact unit of floe ``a``: the single point in record ``c``
    (``two`` false), or the two-point manifold in records ``c`` (role 2: it carries the patch
    friction rows) and ``c + 1`` (role 0) against the same body ``b``.

    Both bodies' velocities and pseudo-velocities (``va .. wpb``) come from the read buffer,
    read once for the unit (:func:`solve_unit`). Each point has its own normal row and split
    row; the friction limit is ``mu`` times the unit's normal impulse (for a manifold the
    first point's new one plus the second's from the previous pass). The increments of the
    previous pass and of this one, of all the unit's points, are added to each body's totals
    in buffer ``wr`` in one go (fixed point; that buffer holds the totals of two passes ago),
    and a unit that changed an impulse marks both bodies in ``s.moved`` (:func:`solve_pass`).
    With Gauss-Seidel passes (``m.gi[GAUSS_SEIDEL]``) the read and the write buffer are one,
    the velocities are those the units before this one left, and only this pass's
    increments are added. One inlined copy serves both kinds of unit (compile time).
    Returns whether an impulse changed."""
    rec1, n1, an1, bn1, fa, fb, t1, t2, kn1, kt, kt2 = contact_rows(m, s, a, b, c, need)
    imp1 = s.ci[c]
    ln1, dln1, lp1, dlp1 = normal_and_split(m, rec1, imp1, n1, an1, bn1, kn1, va, wa, vpa, wpa,
                                            vb, wb, vpb, wpb)
    zero3 = ti.Vector([0.0, 0.0, 0.0])
    n2 = zero3
    an2 = zero3
    bn2 = zero3
    kn2 = 0.0
    ln2_old = 0.0
    lp2_old = 0.0
    ln2 = 0.0
    dln2 = 0.0
    lp2 = 0.0
    dlp2 = 0.0
    pn2 = 0.0
    pp2 = 0.0
    if two:
        rec2, n2b, an2b, bn2b, _fa2, _fb2, _t12, _t22, kn2b, _kt2, _kt22 = contact_rows(
            m, s, a, b, c + 1, need)
        imp2 = s.ci[c + 1]
        n2 = n2b
        an2 = an2b
        bn2 = bn2b
        kn2 = kn2b
        ln2_old = imp2[LN]
        lp2_old = imp2[LP]
        ln2, dln2, lp2, dlp2 = normal_and_split(m, rec2, imp2, n2, an2, bn2, kn2, va, wa, vpa,
                                                wpa, vb, wb, vpb, wpb)
        pn2 = imp2[DN]
        pp2 = imp2[DP]
    lt = imp1[LT]
    lt2 = imp1[LT2]
    dlt = 0.0
    dlt2 = 0.0
    if ti.cast(rec1[FR], ti.i32) > 0:
        lt, lt2, dlt, dlt2 = friction_cone(rec1, imp1, ln1 + ln2_old, t1, t2, fa, fb, kt, kt2,
                                           va, wa, vb, wb)
    tol = m.prm[SOLVE_TOL]
    if tol > 0.0 and b != s.hull_index:
        # the solve's tolerance: a unit whose every row would change its impulse by at most
        # tol times the row's effective mass (its velocity error is below tol) keeps its
        # impulses, unless a normal impulse is released to zero (a contact that opens). The
        # vessel's contacts (the loads the platform measures) are always solved exactly
        if (ti.abs(dln1) <= tol * kn1 and ti.abs(dlp1) <= tol * kn1
                and ti.abs(dln2) <= tol * kn2 and ti.abs(dlp2) <= tol * kn2
                and ti.abs(dlt) <= tol * kt and ti.abs(dlt2) <= tol * kt2
                and not (ln1 == 0.0 and imp1[LN] != 0.0)
                and not (ln2 == 0.0 and ln2_old != 0.0)):
            ln1 = imp1[LN]
            lp1 = imp1[LP]
            lt = imp1[LT]
            lt2 = imp1[LT2]
            ln2 = ln2_old
            lp2 = lp2_old
            dln1 = 0.0
            dlp1 = 0.0
            dlt = 0.0
            dlt2 = 0.0
            dln2 = 0.0
            dlp2 = 0.0
    if two:
        s.ci[c + 1] = ti.Vector([ln2, 0.0, 0.0, lp2, dln2, 0.0, 0.0, dlp2])
    s.ci[c] = ti.Vector([ln1, lt, lt2, lp1, dln1, dlt, dlt2, dlp1])
    now = dln1 != 0.0 or dln2 != 0.0 or dlt != 0.0 or dlt2 != 0.0 or dlp1 != 0.0 or dlp2 != 0.0
    # what goes into buffer wr: Gauss-Seidel, this pass's increments (the buffer holds the
    # totals up to the last update); Jacobi, those of the previous pass and of this one
    # (wr holds the totals of two passes ago)
    en1 = dln1
    en2 = dln2
    et = dlt
    et2 = dlt2
    ep1 = dlp1
    ep2 = dlp2
    before = False
    if m.gi[GAUSS_SEIDEL] == 0:
        en1 = dln1 + imp1[DN]
        en2 = dln2 + pn2
        et = dlt + imp1[DTG]
        et2 = dlt2 + imp1[DTG2]
        ep1 = dlp1 + imp1[DP]
        ep2 = dlp2 + pp2
        before = (imp1[DN] != 0.0 or pn2 != 0.0 or imp1[DTG] != 0.0 or imp1[DTG2] != 0.0
                  or imp1[DP] != 0.0 or pp2 != 0.0)
    if now:
        # moved in this pass; "tainted" for the rest of the step when the previous pass's
        # increments were not zero either (Jacobi only, see solve_pass)
        mark = it
        if before:
            mark = MOVED_TAINT
        if ti.static(serial):
            s.moved[a] = ti.max(s.moved[a], mark)
            if b >= 0:
                s.moved[b] = ti.max(s.moved[b], mark)
        else:
            ti.atomic_max(s.moved[a], mark)
            if b >= 0:
                ti.atomic_max(s.moved[b], mark)
    if now or before:
        Jn1 = en1 * n1
        Jn2 = en2 * n2
        Jt = et * t1 + et2 * t2
        J = Jn1 + Jn2 + Jt
        Jp = ep1 * n1 + ep2 * n2
        # angular impulses: r x (e n) = e (r x n) for the normal and split rows
        add_impulse(s, wr, a, J, en1 * an1 + en2 * an2 + fa.cross(Jt), Jp,
                    ep1 * an1 + ep2 * an2, 1, serial)
        add_impulse(s, wr, b, J, en1 * bn1 + en2 * bn2 + fb.cross(Jt), Jp,
                    ep1 * bn1 + ep2 * bn2, -1, serial)
    return now


@ti.func
def solve_pass(m: ti.template(), s: ti.template(), it, serial: ti.template()):
    """Jacobi pass ``it`` over every contact unit (one task; reads buffer ``(it + 1) % 2``,
    adds into buffer ``it % 2``).

    The units are those the narrow phase listed this step in ``s.ul`` (:data:`layout.UL_A`
    ..: the floe, its slot, the other body, the flags), 16 bytes each, so a pass streams the
    list and touches a contact's record only when it solves it.

    From the second pass on a *quiet* unit is skipped, exactly. Write ``T_j`` for a body's
    totals after pass ``j`` and ``d_j`` for a unit's increments in pass ``j``. Pass ``j``
    adds ``fix(d_{j-1} + d_j)`` to ``T_{j-2}``; both buffers start from the same warm start,
    and ``fix(d_{j-1} + d_j) = fix(d_{j-1}) + fix(d_j)`` whenever one of the two is zero, so
    ``T_j = T_{j-1} + sum fix(d_j)`` holds for a body until a unit touching it has two
    nonzero increments in a row (then ``s.moved`` of both bodies is set to
    :data:`layout.MOVED_TAINT` for the rest of the step; otherwise to the last pass in which
    a unit touching it changed). A unit is skipped in pass ``it`` when none of its impulses
    changed in pass ``it - 1`` (flag :data:`layout.UL_QUIET`) and ``s.moved`` of both bodies
    is below ``it - 1``: its inputs (its impulses, both bodies' velocities) are then
    bit-for-bit those of pass ``it - 1``, which left every impulse unchanged, so this pass
    would too, and it would add ``fix(0 + 0) = 0``. The result is the one of solving every
    unit in every pass. ``s.moved`` only grows within a step, so a value written
    concurrently in this pass can only prevent a skip, and the order of the list does not
    matter (every sum is fixed point).

    With Gauss-Seidel passes (serial paths only) the same skip is exact without the taint:
    a unit that changed nothing when it was solved in pass ``it - 1``, and whose bodies no
    unit has changed since (none in pass ``it - 1``, before or after it, none so far in
    pass ``it``: ``s.moved`` of both below ``it - 1``), would see the same impulses and the
    same velocities again, and change nothing again."""
    rd, wr, skip_on = pass_setup(m, it)
    ti.loop_config(serialize=serial)
    for u in range(s.si[N_UNITS]):
        solve_listed(m, s, u, it, rd, wr, skip_on, 0, serial)


@ti.func
def bump(s: ti.template(), cq, q, serial: ti.template()):
    """Count one unit in ``s.si[q]`` (``q``: :data:`layout.N_QUIET` or :data:`layout.N_IDLE`)
    with ``cq = 0``, else in ``s.duo[cq + q]``: the pipelined step's second thread counts
    apart (the line of ``s.si`` is the first thread's) and adds its counts at the end of
    the step (:func:`.step.duo_step`). ``serial``: each counter has one writer (plain adds)."""
    if ti.static(serial):
        if cq == 0:
            s.si[q] = s.si[q] + 1
        else:
            s.duo[cq + q] = s.duo[cq + q] + 1
    else:
        if cq == 0:
            ti.atomic_add(s.si[q], 1)
        else:
            ti.atomic_add(s.duo[cq + q], 1)


@ti.func
def pass_setup(m: ti.template(), it):
    """Pass ``it``: its read and write buffers (the same one with Gauss-Seidel passes) and
    whether the quiet skip applies (never in the first pass; the open-unit shortcut of
    :func:`solve_unit` applies in every pass)."""
    first = it == 0
    rd = (it + 1) % 2
    wr = it % 2
    gs = m.gi[GAUSS_SEIDEL]
    if gs > 0:
        # Gauss-Seidel: one buffer, read and added into by every pass
        rd = gs - 1
        wr = gs - 1
    return rd, wr, (not first) and m.gi[SKIP_STILL] == 1


@ti.func
def solve_listed(m: ti.template(), s: ti.template(), u, it, rd, wr, skip_on, cq,
                 serial: ti.template()):
    """Unit ``u`` of the list in pass ``it``: skipped if quiet (:func:`solve_pass`), else
    solved, and its quiet flag set for the next pass (counters: :func:`bump`)."""
    e = s.ul[u]
    a = e[UL_A]
    k = e[UL_K]
    b = e[UL_B]
    fl = e[UL_FL]
    quiet = (fl & UL_QUIET) != 0
    if skip_on and quiet and s.moved[a] < it - 1 and (b < 0 or s.moved[b] < it - 1):
        bump(s, cq, N_QUIET, serial)
    else:
        two = (fl & UL_TWO) != 0 and k + 1 < s.cn[a]
        massed = (fl & UL_MASS) != 0
        now, upd = solve_unit(m, s, a, b, s.cbase[a] + k, two, not massed, it, rd, wr,
                              m.gi[SKIP_STILL] == 1, cq, serial)
        q = UL_QUIET
        if now:
            q = 0
        if massed or upd:
            q |= UL_MASS
        s.ul[u][UL_FL] = (fl & UL_TWO) | q


@ti.func
def solve_all(m: ti.template(), s: ti.template(), iters):
    """All ``iters`` Jacobi passes on one thread, in a skewed order that keeps the working
    set in cache: the result of :func:`solve_pass` for ``it = 0 .. iters - 1``, bit for bit.

    The unit list is cut into blocks of :data:`SCHED_BLOCK` units. Pass ``it`` may solve
    block ``j`` as soon as pass ``it - 1`` has solved every block up to ``hi[j]``, the last
    block with a unit that shares a body with block ``j`` (running maximum over the
    blocks): then both bodies of every unit of block ``j`` have their final totals of pass
    ``it - 1`` in the read buffer, and no unit of pass ``it - 1`` still has to read the
    buffer that pass ``it`` writes. A unit's inputs, including ``s.moved`` of its bodies
    (no unit of a later pass can have touched them yet, for the same reason), are then
    those of the pass-by-pass order, and within a pass the units keep their list order.
    The passes take turns, one block each while it is allowed, so pass ``it`` trails pass
    ``it - 1`` by about ``hi[j] - j`` blocks: with the units listed in space order (the
    narrow phase walks the floes line by line of the grid) that is about two grid lines,
    and all passes together work on some ``iters`` grid lines' worth of contacts and bodies
    (about a megabyte at 64 000 floes) instead of streaming the whole list ``iters`` times.
    """
    nu = s.si[N_UNITS]
    nblk = (nu + SCHED_BLOCK - 1) // SCHED_BLOCK
    sched_begin(s, iters)
    sched_mark(s, 0, nu)
    sched_limits(s, 0, nblk, 0)
    sched_run(m, s, iters, nblk, nu)


@ti.func
def sched_begin(s: ti.template(), iters):
    """Start the pass schedule of a step: no pass has solved a block yet."""
    for it in range(iters):
        s.front[it * FRONT_STRIDE] = 0


@ti.func
def sched_mark(s: ti.template(), u0, u1):
    """Record units ``u0 .. u1 - 1`` in ``s.blk_last`` (per body, the last block touching
    it: final once every unit touching the body is listed)."""
    for u in range(u0, u1):
        e = s.ul[u]
        s.blk_last[e[UL_A]] = u // SCHED_BLOCK
        if e[UL_B] >= 0:
            s.blk_last[e[UL_B]] = u // SCHED_BLOCK


@ti.func
def sched_limits(s: ti.template(), j0, j1, hi):
    """``s.blk_hi`` of blocks ``j0 .. j1 - 1`` (the running maximum, over the blocks up to
    each, of the last block touching one of their bodies), continuing from ``hi`` (that of
    block ``j0 - 1``). Returns the running maximum. Every body of these blocks must have all
    its units listed."""
    nu = s.si[N_UNITS]
    for j in range(j0, j1):
        for u in range(j * SCHED_BLOCK, ti.min(nu, (j + 1) * SCHED_BLOCK)):
            e = s.ul[u]
            hi = ti.max(hi, s.blk_last[e[UL_A]])
            if e[UL_B] >= 0:
                hi = ti.max(hi, s.blk_last[e[UL_B]])
        s.blk_hi[j] = hi
    return hi


@ti.func
def sched_run(m: ti.template(), s: ti.template(), iters, nready, nu):
    """Let the ``iters`` passes take turns, one block each while it is allowed
    (:func:`solve_all`), over the first ``nready`` blocks (those whose ``s.blk_hi`` is set;
    ``nu`` units listed), until none can go on: the one-thread schedule. Pass 0 may solve
    any of them; pass ``it`` block ``f`` once pass ``it - 1`` has solved every block up to
    ``s.blk_hi[f]``. Returns the number of blocks solved."""
    go = 1
    done = 0
    while go == 1:
        go = 0
        for it in range(iters):
            f = s.front[it * FRONT_STRIDE]
            ok = f < nready
            if ok and it > 0:
                ok = s.front[(it - 1) * FRONT_STRIDE] > s.blk_hi[f]
            if ok:
                rd, wr, skip_on = pass_setup(m, it)
                for u in range(f * SCHED_BLOCK, ti.min(nu, (f + 1) * SCHED_BLOCK)):
                    solve_listed(m, s, u, it, rd, wr, skip_on, 0, True)
                s.front[it * FRONT_STRIDE] = f + 1
                go = 1
                done += 1
    return done


@ti.func
def sched_shared(m: ti.template(), s: ti.template(), p1, nready, nu, cq, down, batch):
    """:func:`sched_run` for the pipelined step with the passes shared by both threads:
    passes ``0 .. p1 - 1`` take turns, but a pass's blocks are solved by whichever thread
    first takes the pass's lock (``s.front[it * FRONT_STRIDE + 1]``, an atomic or). Under
    it the thread checks the pass's front and the previous pass's again, solves up to
    ``batch`` ready blocks of the pass (each front published with an atomic add, after the
    block's results), then releases the lock. ``down``: the passes are scanned from the
    last one down (the second thread: so the two threads meet in the middle of the passes
    instead of both trying the first ones). One pass is never solved by two threads at
    once, and a pass's block goes only once the previous pass has solved every block that
    shares a body with it, so two blocks solved at the same time never share a body (as in
    :func:`sched_run`). With ``batch = 1`` and ``down = 0`` on one thread it takes the
    blocks in :func:`sched_run`'s order: the pipelined kernel's one-thread fallback uses it
    so, to hold one copy of the contact solve. Returns the number of blocks solved."""
    go = 1
    done = 0
    while go == 1:
        go = 0
        for jt in range(p1):
            it = jt
            if down != 0:
                it = p1 - 1 - jt
            q = it * FRONT_STRIDE
            f = s.front[q]  # a hint; checked again under the lock
            ok = f < nready
            if ok and it > 0:
                ok = s.front[q - FRONT_STRIDE] > s.blk_hi[f]
            if ok:
                if ti.atomic_or(s.front[q + 1], 1) == 0:
                    f = ti.atomic_add(s.front[q], 0)
                    n = 0
                    while n < batch:
                        ok = f < nready
                        if ok and it > 0:
                            ok = ti.atomic_add(s.front[q - FRONT_STRIDE], 0) > s.blk_hi[f]
                        if not ok:
                            break
                        rd, wr, skip_on = pass_setup(m, it)
                        for u in range(f * SCHED_BLOCK, ti.min(nu, (f + 1) * SCHED_BLOCK)):
                            solve_listed(m, s, u, it, rd, wr, skip_on, cq, True)
                        ti.atomic_add(s.front[q], 1)
                        f += 1
                        n += 1
                    ti.atomic_and(s.front[q + 1], 0)
                    if n > 0:
                        go = 1
                        done += n
    return done


@ti.func
def phase_solve(m: ti.template(), s: ti.template(), it0, chunk: ti.template(),
                serial: ti.template()):
    """Jacobi passes ``it0 .. it0 + chunk - 1`` (one parallel task each)."""
    for j in ti.static(range(chunk)):
        solve_pass(m, s, it0 + j, serial)
