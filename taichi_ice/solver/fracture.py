"""Phase: breaking (the in-kernel half: the bending load on each floe and the flags).

Reads: the solved contact records of a floe (``s.cf, s.ci, s.cb``), ``m.break_cap``.
Writes: ``s.fbend`` (the floe's bending load, N, averaged over ``BREAK_TAU``), the flags
``s.flag_id, s.flag_f, s.si[N_FLAG]`` for the host, which splits the floe
(:mod:`taichi_ice.breaking`, on the host).

The load is a force, not an impulse over dt
-------------------------------------------
The contact solve gives impulses. Over a step of length ``dt`` a resting contact carries the
impulse ``F dt`` (so ``lambda / dt`` is the force, whatever ``dt``), but an impact carries a
momentum change ``J`` that does not depend on ``dt``, and ``J / dt`` grows as ``dt`` shrinks.
So the vertical force the hull's side faces put on the floe, ``F_z = sum (lambda_n n_z +
lambda_t2 t2_z) / dt`` (bottom contacts excluded: they carry a floe that is already under the
hull with a load spread over its top face, which does not bend it), is averaged over a fixed
physical time ``BREAK_TAU`` (``solver.breaking_load_time``, default 0.05 s):
``F <- F + (dt / tau) (F_z - F)``. A steady load reaches its value after a few ``tau``; an
impact of momentum ``J`` gives at most ``J / tau``, independent of ``dt``.

The floe fails in bending when ``-F`` (downward) reaches its capacity ``m.break_cap``: the
wedge capacity ``C_f (theta/pi)^2 sigma_f h^2`` of a plate on the elastic foundation that the
water's buoyancy provides (Nevel; Kashtelyan; see :mod:`taichi_ice.breaking`), times the
finite-floe factor ``M_inf / M_a >= 1`` for the floe's size (a floe shorter than the bending
wave tilts and is harder to break; set per floe by the host).
"""

import taichi as ti

from .layout import (
    BREAK_TAU,
    DT,
    FL_FZ,
    LN,
    LT2,
    N_FLAG,
    NX,
    NY,
    NZ,
    PX,
    PY,
    tangent_basis,
)


@ti.func
def hull_side_vertical_force(s: ti.template(), a, dt):
    """Vertical force (N, < 0 down) of the hull's side faces on floe ``a`` this step and the
    record (``s.cf`` index) of its strongest hull contact (-1: none)."""
    fz = 0.0
    best = 0.0
    kb = -1
    H = s.hull_index
    c0 = s.cbase[a]
    for c in range(c0, c0 + s.cn[a]):
        if s.cb[c] == H:
            rec = s.cf[c]
            if rec[NZ] > -0.999:
                imp = s.ci[c]
                n = ti.Vector([rec[NX], rec[NY], rec[NZ]])
                _t1, t2 = tangent_basis(n)
                fz += (imp[LN] * n[2] + imp[LT2] * t2[2]) / dt
                if imp[LN] > best:
                    best = imp[LN]
                    kb = c
    return fz, kb


@ti.func
def bending_check(m: ti.template(), s: ti.template(), a):
    """Update the averaged bending load of floe ``a`` and flag it when it fails."""
    dt = m.prm[DT]
    fz = 0.0
    kb = -1
    if s.cn[a] > 0:
        fz, kb = hull_side_vertical_force(s, a, dt)
    f = s.fbend[a]
    if fz != 0.0 or f != 0.0:
        f = f + (dt / m.prm[BREAK_TAU]) * (fz - f)
        if ti.abs(f) < 1.0e-9:
            f = 0.0
        s.fbend[a] = f
    if kb >= 0 and -f > m.break_cap[a]:
        q = ti.atomic_add(s.si[N_FLAG], 1)
        if q < s.flag_id.shape[0]:
            rec = s.cf[kb]
            nh = ti.Vector([rec[NX], rec[NY]])
            ln = nh.norm()
            if ln > 0.0:
                nh = nh / ln
            s.flag_id[q] = a
            s.flag_f[q] = ti.Vector([rec[PX], rec[PY], nh[0], nh[1], f])


__all__ = ["bending_check", "hull_side_vertical_force", "FL_FZ"]
