"""Phase: hydrostatics and water drag of the floes (applied to the predicted velocities at the
start of every step, before the contact solve).

Reads: ``m`` (floe shapes, masses, inertias, drag factors, water parameters), ``s.x, s.psi,
s.z, s.th`` (pose), ``s.v, s.w, s.vz, s.wh`` (velocities), ``s.f_ext, s.t_ext``.
Writes: nothing; returns the predicted velocities (the broad phase stores them in ``s.bk``).

Water drag in the plane (paper Table 1 coefficients)
-----------------------------------------------------
See :func:`drag_update`: quadratic form drag on the immersed side faces and skin friction on
the bottom, integrated exactly over a step with the direction frozen.

Hydrostatics (exact immersed volume of the tilted prism)
--------------------------------------------------------
A floe is a rigid prism: its polygon times the thickness ``h``, tilted by the rotation vector
``th`` and lifted by ``z`` above its equilibrium height ``Z_EQ = h/2 - d`` (``d = h rho_i /
rho_w``, the equilibrium draught; the still water surface is ``z = 0`` of {t}). The buoyancy is
``rho_w g V`` upward at the centre of buoyancy, where ``V`` is the volume of the prism below
``z = 0``. ``V`` and its first moments are computed exactly for any pose with the divergence
theorem: ``V = sum_faces int z n_z dA``, ``int x dV = sum int x z n_z dA``, ``int z dV = sum
int z^2/2 n_z dA`` over the prism's faces clipped to ``z <= 0`` (the waterline section has
``z = 0`` and contributes nothing), each face fanned into triangles and each triangle clipped
by the plane; the integrands are polynomials of degree <= 2, integrated exactly on a
triangle (``int f g dA = A/12 (sum f_i g_i + sum f_i sum g_i)``). Nonlinear: a floe pushed
45 degrees down under a bow, or entirely under water, gets its true buoyancy and moment.

While the plate tilts less than 60 degrees (``R[2, 2] >= PLAN_MIN_NZ``) the same moments come
from a cheaper exact integral over the floe's plan (:func:`immersed_moments_plan`): the
submerged thickness of each column across the plate is a clamped linear function of the
position in the plan, so the moments are degree-2 moments of the plan clipped by two lines
(Green's theorem on the clipped polygon). For an 8-vertex floe that is two loops over its
vertices instead of some 28 clipped triangles; the two integrals agree to rounding (tested
on every way the water line can cut a floe). Case 2's state at t = 400 s: 24-62 ns per
floe-step against 196-280 ns for the face integrals (docs/performance-log.md, "A
twenty-first round").

The weight is defined as ``rho_w g A d`` (= ``rho_i g A h``), and an untilted floe takes the
closed form ``rho_w g A (clamp(d - z, 0, h) - d)``, so a floe at ``z = 0`` with no tilt has a
net vertical force of exactly zero: it floats at its equilibrium draught exactly, and floes at
vertical rest cost no more than in the planar solver (their vertical state never changes).

No added mass: the paper's tank treats the water as "a static plane that produces buoyancy and
drag loads" (Kjerstad & Skjetne, Section 2.2), and so does this one.

Vertical damping (our assumptions, recorded in ``data/dypic/assumptions.toml``)
--------------------------------------------------------------------------------
* Quadratic drag of the floe's plan area moving vertically: ``F_z = -1/2 rho_w C_v A |v_z|
  v_z`` with ``C_v = 1.17``, the drag coefficient of a circular disk normal to the flow
  (Hoerner, S.F., 1965, *Fluid-Dynamic Drag*, ch. 3, fig. 24). The same law on the tilt rates
  with the moment arm ``|y|^3`` averaged over the directions: ``N = -1/2 rho_w C_v (4 / 3 pi)
  int_A r^3 dA |w_h| w_h``.
* A linear damping of a fraction ``zeta`` of critical in heave (``2 zeta sqrt(rho_w g A m)``)
  and tilt (``2 zeta sqrt(rho_w g J_h I_h)``), standing in for the wave radiation damping that
  a static water plane does not have; default ``zeta = 0.2`` (heave) and 0.2 (tilt). It sets
  how fast a disturbed floe settles (a few periods of ~0.3 s), not the quasi-static loads of a
  floe held down by the hull.

Both are integrated implicitly (unconditionally stable). The hydrostatic force is explicit
(symplectic Euler): the heave period of a floe is ``2 pi sqrt(rho_i h / (rho_w g))`` = 0.32 s
for 28.7 mm ice, 32 steps of 0.01 s.

Vertical sleep
--------------
A floe with no contact whose heave, tilt and vertical rates all fall below ``SLEEP_TOL``
(1e-7 m, rad, m/s, rad/s) is put exactly back at vertical rest (``phase_integrate``), so that
the still-floe shortcuts work again for it. The energy removed is below 1e-12 J per floe.
"""

import taichi as ti

from .layout import (
    BIG,
    C_LIN,
    C_SKIN,
    C_VERT,
    CUR_X,
    CUR_Y,
    DRAFT,
    GRAV,
    HEAVE_ZETA,
    RHO_W,
    THICK,
    TILT_ZETA,
    Z_EQ,
    rot,
    tilt_matrix,
)

#: (4 / 3 pi): mean of |sin|^3 over a turn, the arm factor of the quadratic tilt drag
TILT_ARM = 0.4244131815783876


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
def drag_update(m: ti.template(), s: ti.template(), a, v, w, dt, cs, sn):
    """Quadratic water drag on floe ``a`` in the plane over one step, integrated exactly
    (``cs, sn``: the cosine and sine of its yaw).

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
        # e turned by -psi (cos and sin are exactly even and odd: rot(-psi, e) bit for bit)
        el = ti.Vector([cs * e[0] + sn * e[1], cs * e[1] - sn * e[0]])
        wp = projected_width(m, a, el)
        k = 0.5 * m.prm[RHO_W] * (m.prm[C_LIN] * m.prm[DRAFT] * wp + m.prm[C_SKIN] * m.area[a])
        vn = cur + vr / (1.0 + k * sp * dt * m.inv_m[a])
    wn = w / (1.0 + m.k_rot[a] * ti.abs(w) * dt * m.inv_i[a])
    return vn, wn


@ti.func
def tri_moments(p0, p1, p2):
    """Contributions of one triangle (vertices relative to the floe centroid horizontally,
    absolute z) to ``[V, int x dV, int y dV, int z dV]`` through ``n_z dA``."""
    S = 0.5 * (p1 - p0).cross(p2 - p0)
    sz = S[2]
    zs = p0[2] + p1[2] + p2[2]
    xs = p0[0] + p1[0] + p2[0]
    ys = p0[1] + p1[1] + p2[1]
    xz = p0[0] * p0[2] + p1[0] * p1[2] + p2[0] * p2[2]
    yz = p0[1] * p0[2] + p1[1] * p1[2] + p2[1] * p2[2]
    zz = p0[2] * p0[2] + p1[2] * p1[2] + p2[2] * p2[2]
    return ti.Vector([sz * zs / 3.0, sz * (xz + xs * zs) / 12.0, sz * (yz + ys * zs) / 12.0,
                      sz * (zz + zs * zs) / 24.0])


@ti.func
def cut(p, q):
    """Point of segment p-q on the plane z = 0 (p and q on opposite sides)."""
    t = p[2] / (p[2] - q[2])
    return p + t * (q - p)


@ti.func
def clipped_tri_moments(p0, p1, p2):
    """:func:`tri_moments` of the part of a triangle below z = 0 (orientation kept): the
    whole triangle, one smaller triangle or a quad cut in two (one inlined copy)."""
    r = ti.Vector([0.0, 0.0, 0.0, 0.0])
    b0 = p0[2] < 0.0
    b1 = p1[2] < 0.0
    b2 = p2[2] < 0.0
    nb = ti.cast(b0, ti.i32) + ti.cast(b1, ti.i32) + ti.cast(b2, ti.i32)
    # rotate so that the odd vertex (alone on its side) is first, keeping the orientation
    a = p0
    b = p1
    c = p2
    if (nb == 1 and b1) or (nb == 2 and not b1):
        a = p1
        b = p2
        c = p0
    elif (nb == 1 and b2) or (nb == 2 and not b2):
        a = p2
        b = p0
        c = p1
    ntri = 0
    q0 = a
    q1 = b
    q2 = c
    if nb == 3:
        ntri = 1
    elif nb == 1:  # only a is below: triangle a, ab, ac
        ntri = 1
        q1 = cut(a, b)
        q2 = cut(a, c)
    elif nb == 2:  # a is above: quad ab, b, c, ac
        ntri = 2
        q0 = cut(a, b)
    ac = q2
    if nb == 2:
        ac = cut(a, c)
    for j in range(ntri):
        u1 = q1
        u2 = q2
        if j == 1:
            u1 = c
            u2 = ac
        elif nb == 2:
            u1 = b
            u2 = c
        r += tri_moments(q0, u1, u2)
    return r


@ti.func
def prism_corner(m: ti.template(), s: ti.template(), a, R, k, top):
    """Corner of floe ``a``'s prism: vertex ``k``, top (1) or bottom (0) face; horizontal
    offset from the centroid and absolute height (m)."""
    h = m.prm[THICK]
    q = rot(s.psi[a], m.verts[a, k])
    zz = -0.5 * h
    if top == 1:
        zz = 0.5 * h
    p = R @ ti.Vector([q[0], q[1], zz])
    return ti.Vector([p[0], p[1], p[2] + m.prm[Z_EQ] + s.z[a]])


@ti.func
def immersed_moments(m: ti.template(), s: ti.template(), a, R):
    """``[V, int x dV, int y dV, int z dV]`` of the part of floe ``a`` below the water surface
    (x, y about the centroid; z absolute), exact for any tilt (see the module docstring).
    Per vertex k: the side quad ``b_k, b_k1, t_k1, t_k`` (two triangles, outward for a CCW
    polygon) and, for 0 < k < n - 1, the cap triangles fanned from vertex 0 (top CCW, outward
    up; bottom reversed, outward down)."""
    acc = ti.Vector([0.0, 0.0, 0.0, 0.0])
    n = m.nv[a]
    b0 = prism_corner(m, s, a, R, 0, 0)
    t0 = prism_corner(m, s, a, R, 0, 1)
    for k in range(n):
        k1 = (k + 1) % n
        bk = prism_corner(m, s, a, R, k, 0)
        bk1 = prism_corner(m, s, a, R, k1, 0)
        tk = prism_corner(m, s, a, R, k, 1)
        tk1 = prism_corner(m, s, a, R, k1, 1)
        ntri = 2
        if 0 < k < n - 1:
            ntri = 4
        for j in range(ntri):
            u0 = bk
            u1 = bk1
            u2 = tk1
            if j == 1:
                u1 = tk1
                u2 = tk
            elif j == 2:
                u0 = t0
                u1 = tk
                u2 = tk1
            elif j == 3:
                u0 = b0
                u1 = bk1
                u2 = bk
            acc += clipped_tri_moments(u0, u1, u2)
    return acc


@ti.func
def plan_moments(m: ti.template(), a, cs, sn, al, be, ga, t):
    """``[int 1, int x, int y, int x^2, int x y, int y^2] dA`` over the part of floe ``a``'s
    plan (vertices turned by the yaw, ``cs = cos psi``, ``sn = sin psi``; about the centroid)
    where the linear function ``L(q) = al + be q_x + ga q_y`` exceeds ``t``: the convex
    polygon clipped by the line ``L = t``, its moments by Green's theorem over the clipped
    edges (accumulated as the clipped polygon's vertices come, none stored)."""
    acc = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    n = m.nv[a]
    v0 = m.verts[a, 0]
    q0 = ti.Vector([cs * v0[0] - sn * v0[1], sn * v0[0] + cs * v0[1]])
    f0 = al + be * q0[0] + ga * q0[1] - t
    qk = q0
    fk = f0
    first = q0
    prev = q0
    have = 0
    for k in range(n):
        qn = q0
        fn = f0
        if k + 1 < n:
            vn = m.verts[a, k + 1]
            qn = ti.Vector([cs * vn[0] - sn * vn[1], sn * vn[0] + cs * vn[1]])
            fn = al + be * qn[0] + ga * qn[1] - t
        # emit q_k when inside, then the crossing of edge k (one inlined copy: two slots)
        for e in ti.static(range(2)):
            p = qk
            emit = fk > 0.0
            if ti.static(e == 1):
                emit = (fk > 0.0) != (fn > 0.0)
                p = qk + (fk / (fk - fn)) * (qn - qk)
            if emit:
                if have == 1:
                    acc += green_edge(prev, p)
                else:
                    first = p
                    have = 1
                prev = p
        qk = qn
        fk = fn
    if have == 1:
        acc += green_edge(prev, first)
    return ti.Vector([acc[0] / 2.0, acc[1] / 6.0, acc[2] / 6.0, acc[3] / 12.0, acc[4] / 24.0,
                      acc[5] / 12.0])


@ti.func
def green_edge(p, q):
    """Edge ``p -> q``'s terms of the polygon moments (:func:`plan_moments`, before their
    common factors 1/2, 1/6, 1/6, 1/12, 1/24, 1/12)."""
    cr = p[0] * q[1] - q[0] * p[1]
    return cr * ti.Vector([1.0, p[0] + q[0], p[1] + q[1],
                           p[0] * p[0] + p[0] * q[0] + q[0] * q[0],
                           p[0] * q[1] + 2.0 * p[0] * p[1] + 2.0 * q[0] * q[1] + q[0] * p[1],
                           p[1] * p[1] + p[1] * q[1] + q[1] * q[1]])


@ti.func
def linear_integrals(M, al, be, ga):
    """From plan moments ``M`` (:func:`plan_moments`) of a region: ``int L, int x L,
    int y L, int L^2`` over it, for ``L = al + be x + ga y``."""
    iL = al * M[0] + be * M[1] + ga * M[2]
    ixL = al * M[1] + be * M[3] + ga * M[4]
    iyL = al * M[2] + be * M[4] + ga * M[5]
    iLL = (al * al * M[0] + 2.0 * al * be * M[1] + 2.0 * al * ga * M[2] + be * be * M[3]
           + 2.0 * be * ga * M[4] + ga * ga * M[5])
    return iL, ixL, iyL, iLL


@ti.func
def immersed_moments_plan(m: ti.template(), s: ti.template(), a, R, cs, sn):
    """:func:`immersed_moments` by the plan integral (valid while the plate's normal points
    up, ``R[2, 2] > 0``). In the floe's frame turned by the yaw (``q``, and ``w`` across the
    plate) a point is under water where ``w < zeta(q)``, ``zeta`` linear in ``q``
    (``z0 + R[2, 0] q_x + R[2, 1] q_y + R[2, 2] w < 0``), so the submerged thickness of the
    column at ``q`` is ``c = clamp(L, 0, h)`` with ``L = zeta + h/2``. With ``P0 = {L > 0}``
    and ``P1 = {L > h}`` of the plan: ``V = int_P0 L - int_P1 (L - h)``, the same for
    ``q V``, and ``int w dV = int (c^2 - h c) / 2 = int_P0 (L^2 - h L) / 2 - int_P1 (the
    same)`` (the columns cut by neither face add nothing to it). Each is a moment of degree
    <= 2 of a clipped convex polygon, so the result is exact; it is rotated to {t} with R.
    About a fifth of the work of the face integrals for an 8-vertex floe."""
    h = m.prm[THICK]
    z0 = m.prm[Z_EQ] + s.z[a]
    inz = 1.0 / R[2, 2]
    al = -z0 * inz + 0.5 * h
    be = -R[2, 0] * inz
    ga = -R[2, 1] * inz
    M0 = plan_moments(m, a, cs, sn, al, be, ga, 0.0)
    M1 = plan_moments(m, a, cs, sn, al, be, ga, h)
    iL0, ixL0, iyL0, iLL0 = linear_integrals(M0, al, be, ga)
    iL1, ixL1, iyL1, iLL1 = linear_integrals(M1, al, be, ga)
    V = iL0 - (iL1 - h * M1[0])
    u = ti.Vector([ixL0 - (ixL1 - h * M1[1]), iyL0 - (iyL1 - h * M1[2]),
                   0.5 * ((iLL0 - h * iL0) - (iLL1 - h * iL1))])
    wm = R @ u
    return ti.Vector([V, wm[0], wm[1], wm[2] + z0 * V])


#: below this ``R[2, 2]`` (the plate tilted past 60 degrees) the face integrals are used: the
#: plan integral divides by it
PLAN_MIN_NZ = 0.5


@ti.func
def hydrostatic_load(m: ti.template(), s: ti.template(), a, cs, sn):
    """Net vertical force (N, buoyancy minus weight) and the moment of the buoyancy about the
    centroid (horizontal components, N m, {t}) on floe ``a`` (``cs, sn``: the cosine and sine
    of its yaw)."""
    g = m.prm[GRAV]
    rho = m.prm[RHO_W]
    d = m.prm[DRAFT]
    h = m.prm[THICK]
    A = m.area[a]
    th = s.th[a]
    fz = 0.0
    mx = 0.0
    my = 0.0
    if th[0] == 0.0 and th[1] == 0.0:
        # level floe: the closed form (exactly zero at z = 0)
        sub = ti.min(ti.max(d - s.z[a], 0.0), h)
        fz = rho * g * A * (sub - d)
    else:
        R = tilt_matrix(th)
        mo = ti.Vector([0.0, 0.0, 0.0, 0.0])
        if R[2, 2] >= PLAN_MIN_NZ:
            mo = immersed_moments_plan(m, s, a, R, cs, sn)
        else:
            mo = immersed_moments(m, s, a, R)
        fb = rho * g * mo[0]
        fz = fb - rho * g * A * d
        # buoyancy fb at (xB, yB) relative to the centroid: moment r x (0, 0, fb)
        mx = rho * g * mo[2]
        my = -rho * g * mo[1]
    return fz, mx, my


@ti.func
def vertical_update(m: ti.template(), s: ti.template(), a, dt, cs, sn):
    """Predicted heave and tilt rates of floe ``a`` after hydrostatics, external vertical
    load and damping over one step (see the module docstring; ``cs, sn``: the cosine and
    sine of its yaw)."""
    vz = s.vz[a]
    wh = s.wh[a]
    im = m.inv_m[a]
    ih = m.inv_ih[a]
    # damping acts on the velocity the floe has (implicit: unconditionally stable) ...
    vz = vz / (1.0 + dt * m.c_heave[a] * im)
    wh = wh / (1.0 + dt * m.c_tilt[a] * ih)
    kz = 0.5 * m.prm[RHO_W] * m.prm[C_VERT] * m.area[a]
    vz = vz / (1.0 + kz * ti.abs(vz) * dt * im)
    ww = wh.norm()
    wh = wh / (1.0 + m.k_tilt[a] * ww * dt * ih)
    # ... and the hydrostatic load is added whole, so that a contact holding the floe still
    # carries exactly the net buoyancy (damping a velocity the floe never reaches would
    # take a share of it away)
    fz, mx, my = hydrostatic_load(m, s, a, cs, sn)
    vz = vz + dt * im * fz
    wh = wh + dt * ih * ti.Vector([mx, my])
    return vz, wh


def damping_coefficients(area, mass, j_h, inertia_h, rho_w, g, heave_zeta, tilt_zeta,
                         c_vert, g_skin):
    """Host side: linear heave and tilt damping (N s/m, N m s) and the quadratic tilt drag
    factor (N m s^2) per floe (numpy arrays in, arrays out); see the module docstring."""
    import numpy as np

    c_heave = 2.0 * heave_zeta * np.sqrt(rho_w * g * area * mass)
    c_tilt = 2.0 * tilt_zeta * np.sqrt(rho_w * g * j_h * inertia_h)
    k_tilt = 0.5 * rho_w * c_vert * TILT_ARM * g_skin
    return c_heave, c_tilt, k_tilt


__all__ = ["drag_update", "vertical_update", "hydrostatic_load", "immersed_moments",
           "immersed_moments_plan", "PLAN_MIN_NZ",
           "damping_coefficients", "TILT_ARM", "HEAVE_ZETA", "TILT_ZETA"]


@ti.kernel
def k_hydrostatics(m: ti.template(), s: ti.template(), out: ti.types.ndarray()):
    """Test hook: ``out[a] = [F_z, M_x, M_y, V]`` of every live floe (N, N m, N m, m^3)."""
    for a in range(s.si[0]):
        fz, mx, my = hydrostatic_load(m, s, a, ti.cos(s.psi[a]), ti.sin(s.psi[a]))
        mo = immersed_moments(m, s, a, tilt_matrix(s.th[a]))
        out[a, 0] = fz
        out[a, 1] = mx
        out[a, 2] = my
        out[a, 3] = mo[0]


@ti.kernel
def k_immersed_both_ways(m: ti.template(), s: ti.template(), out: ti.types.ndarray()):
    """Test hook: ``out[a, 0:4]`` the face integrals (:func:`immersed_moments`) and
    ``out[a, 4:8]`` the plan integral (:func:`immersed_moments_plan`) of every live floe."""
    for a in range(s.si[0]):
        R = tilt_matrix(s.th[a])
        mf = immersed_moments(m, s, a, R)
        mp = immersed_moments_plan(m, s, a, R, ti.cos(s.psi[a]), ti.sin(s.psi[a]))
        for j in ti.static(range(4)):
            out[a, j] = mf[j]
            out[a, 4 + j] = mp[j]
