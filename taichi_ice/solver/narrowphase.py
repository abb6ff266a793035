"""Phase: narrow phase (contact detection and contact records), in 3-D.

Reads: ``m`` (floe polygons, hull planes and corners, materials), ``s.x, s.psi, s.z, s.th``
(poses), the neighbour lists ``s.pl`` and the grid (broad phase), the predicted velocities
``s.bk`` (the vessel's ``s.v0, s.w0``), last step's contact impulses ``s.pk, s.pw`` (warm start).
Writes: world geometry ``s.wv, s.wn, s.hn3w, s.hcw``; the contacts of each floe ``s.cf, s.ci,
s.cb, s.ck, s.cn`` and the solve's unit list ``s.ul``; the warm-start impulses into both
buffers of ``s.P``; ``s.ninc`` (contacts per body, for mass splitting); the pair cache
``s.pe, s.ps`` (kept across a rebuild triggered by motion, :func:`build_pair_list`, rebased
with ``s.dacc_prev, s.racc_prev``); diagnostics ``s.sd[MAX_PEN]``, ``s.si[N_KEPT]``. The
floes are visited in cell order (``s.sorted_id``), so the unit list is in space order.

Geometry
--------
A floe is a thin prism (thickness ``h``) tilted by ``s.th``. Its *projected* polygon (the
mid-plane vertices' horizontal positions; exact for a level floe) is what the planar
separating-axis test (SAT) and the reference-face clipping use, as before; the vertical is
added per contact point:

* **Floe-floe** (capsule-edge law). At a contact point ``p`` of the planar manifold with
  horizontal separation ``s`` (< 0: the projections overlap) and normal ``n_h``, let ``dz`` be
  the height of floe a's mid-plane above floe b's at ``p``. Each floe's edge is taken as
  rounded with radius ``h/2``; the gap between the two rounded plates and the contact normal
  (from b to a) are, in the vertical plane of ``n_h``,

      u = max(s + h, 0),   gap = sqrt(u^2 + dz^2) - h,   n = (u n_h, dz) / sqrt(u^2 + dz^2).

  Level floes (``dz = 0``) give ``gap = s``, ``n = n_h``: the planar contact, exactly. A floe
  riding on another (``s + h < 0``) gets a face contact ``n = sign(dz) e_z``, gap ``|dz| - h``,
  continuously: a floe can be pushed under another (rafting), and floes at different heights
  that do not touch (``gap > margin``) do not interact (a floe under the hull passes beneath
  the surface floes).
* **Floe-hull.** The hull is the convex solid bounded by the planes of its side faces (the
  waterline edges with their 3-D normals ``n_k``, flared or wall-sided, continued above and
  below the waterline) and the flat bottom ``z = -draught``. Its signed distance is
  ``phi(p) = max(max_k n_k . (p - w_k), -z - D)`` (exact outside a face, a lower bound near
  edges; 1-Lipschitz, so ``phi(centroid) - radius > margin`` rejects a floe at once). Each of
  the floe's ``2 nv`` prism corners with ``phi <= margin`` is a point contact whose normal is
  the nearest face's ``n_k`` (or ``-e_z`` under the bottom): a floe meeting a 45 degree flare
  is pushed down and out along the true 3-D normal; a floe under the hull is held against the
  bottom by its buoyancy. Where a hull corner line (the edge between two side faces, sloping
  with them) meets a floe edge between the floe's corners, an edge-edge contact is made: the
  normal is the cross product of the two edges (so a flared corner pushes down too), the
  separation is measured along it between the closest points, and the floe's point must lie
  within the margin of the hull (``phi <= margin``). The hull's bottom corners are tested
  against the floe's top face (a floe straddling the narrow bottom of a flared hull).
* **Walls** are vertical planes; the contact point is on the floe's mid-plane.

Contact record (``s.cf``, ``layout.NX ..``): the 3-D normal, the offsets of the point and of
the patch-friction point from each body's origin (:func:`layout.body_origin`), the separation,
the target normal velocity, the crushing cap, the friction coefficient, the patch role and the
3-D point; the impulses (warm-started here, then solved) are in ``s.ci`` (``layout.LN ..``).
Both are stored slot-major (see :func:`taichi_ice.model._slot_major`).
"""

import taichi as ti

from .layout import (
    AAX,
    AAY,
    AAZ,
    ABX,
    ABY,
    ABZ,
    BETA,
    BIG,
    CAP,
    DT,
    FAX,
    FAY,
    FAZ,
    FBX,
    FBY,
    FBZ,
    FR,
    HAS_HULL,
    HULL_D,
    HULL_R,
    KH,
    MARGIN,
    MAX_HULL_PEN,
    MAX_PEN,
    MOTION_SAFETY,
    MUD_II,
    MUD_IV,
    MUD_IW,
    MUS,
    MUS_II,
    MUS_IV,
    MUS_IW,
    N_CTOP,
    N_KEPT,
    N_LIVE,
    N_OVERFLOW,
    N_PAIR_OVF,
    N_PAR,
    N_REBUILD,
    N_UNITS,
    NCF,
    NCX,
    NCY,
    NX,
    NY,
    NZ,
    PE_APART,
    PX,
    PY,
    PZ,
    REBUILD_KEEP,
    REST,
    REST_THR,
    SAT_SLACK,
    SEP,
    SIG_C,
    SKIN,
    SKIP_STILL,
    SLOP,
    T1X,
    T1Y,
    TANK_L,
    TANK_W,
    TGP,
    TGT,
    THICK,
    UL_TWO,
    Z_EQ,
    add_warm_start,
    body_origin,
    cell_coords,
    cell_index,
    grid_lines,
    plane_gradient,
    point_velocity,
    predicted_motion,
    tangent_basis,
    tilt_matrix,
)


# =============================================================================================
# world geometry
# =============================================================================================
@ti.func
def floe_world(m: ti.template(), s: ti.template(), a, c, sn):
    """Projected world vertices and edge normals of floe ``a`` into ``s.wv[a, :]``,
    ``s.wn[a, :]`` (a level floe: its polygon rotated and moved; a tilted one: the horizontal
    positions of its mid-plane vertices, normals from the projected edges; ``c, sn``: the
    cosine and sine of its yaw)."""
    p = s.x[a]
    th = s.th[a]
    if th[0] == 0.0 and th[1] == 0.0:
        for k in range(m.nv[a]):
            q = m.verts[a, k]
            s.wv[a, k] = ti.Vector([p[0] + c * q[0] - sn * q[1], p[1] + sn * q[0] + c * q[1]])
            e = m.nrm[a, k]
            s.wn[a, k] = ti.Vector([c * e[0] - sn * e[1], sn * e[0] + c * e[1]])
    else:
        R = tilt_matrix(th)
        n = m.nv[a]
        for k in range(n):
            q = m.verts[a, k]
            qh = ti.Vector([c * q[0] - sn * q[1], sn * q[0] + c * q[1], 0.0])
            r = R @ qh
            s.wv[a, k] = ti.Vector([p[0] + r[0], p[1] + r[1]])
        for k in range(n):
            d = s.wv[a, (k + 1) % n] - s.wv[a, k]
            ln = d.norm()
            nn = ti.Vector([1.0, 0.0])
            if ln > 0.0:
                nn = ti.Vector([d[1], -d[0]]) / ln
            s.wn[a, k] = nn


@ti.func
def hull_world(m: ti.template(), s: ti.template()):
    """Hull waterline vertices, 2-D and 3-D face normals and corner descent directions in
    {t} for this step."""
    H = s.hull_index
    p = s.x[H]
    c = ti.cos(s.psi[H])
    sn = ti.sin(s.psi[H])
    for k in range(m.gi[KH]):
        q = m.hull_v[k]
        s.wv[H, k] = ti.Vector([p[0] + c * q[0] - sn * q[1], p[1] + sn * q[0] + c * q[1]])
        e = m.hull_n[k]
        s.wn[H, k] = ti.Vector([c * e[0] - sn * e[1], sn * e[0] + c * e[1]])
        n3 = m.hull_n3[k]
        s.hn3w[k] = ti.Vector([c * n3[0] - sn * n3[1], sn * n3[0] + c * n3[1], n3[2]])
        dd = m.hull_cd[k]
        s.hcw[k] = ti.Vector([c * dd[0] - sn * dd[1], sn * dd[0] + c * dd[1]])


@ti.func
def mid_height(m: ti.template(), s: ti.template(), a, p):
    """Height (m, {t}) of floe ``a``'s mid-plane above the horizontal point ``p``."""
    zc = m.prm[Z_EQ] + s.z[a]
    th = s.th[a]
    z = zc
    if th[0] != 0.0 or th[1] != 0.0:
        g = plane_gradient(th)
        z = zc + g.dot(p - s.x[a])
    return z


# =============================================================================================
# planar SAT (on the projected polygons)
# =============================================================================================
@ti.func
def max_separation(s: ti.template(), A, ca, B, cb, margin, prune):
    """Largest separation of polygon B from the edge lines of polygon A (SAT), early exit:
    the edge of A and the separation, those of the plain loop over every edge and vertex
    (first largest; the first edge beyond ``margin`` when there is one), with fewer vertex
    loops.

    B's reference point ``s.x[B]`` lies inside its projected polygon (the vertices are about
    the centroid, checked when the floes are set), so its separation ``u_e`` from the line of
    edge ``e`` bounds the least separation of B's vertices, ``sm_e <= u_e``. The exact
    ``sm`` of the edge with the largest ``u`` is a lower bound ``T`` on the answer. An edge
    with ``u_e + SAT_SLACK < T`` and ``u_e + SAT_SLACK <= margin`` is then neither the answer
    nor an early exit, and its vertex loop is skipped: the result is bit for bit that of the
    plain loop. For two floes in contact this leaves the one or two edges facing B. With
    ``prune`` 0 (the exact shortcuts off, ``m.gi[SKIP_STILL]``) every edge is searched."""
    xb = s.x[B]
    eg = 0
    ug = -BIG
    for e in range(ca):
        u = s.wn[A, e].dot(xb - s.wv[A, e])
        if u > ug:
            ug = u
            eg = e
    ng = s.wn[A, eg]
    ag = s.wv[A, eg]
    T = BIG
    for k in range(cb):
        T = ti.min(T, ng.dot(s.wv[B, k] - ag))
    best = -BIG
    be = 0
    for e in range(ca):
        nn = s.wn[A, e]
        av = s.wv[A, e]
        u = nn.dot(xb - av) + SAT_SLACK
        if e == eg or u >= T or u > margin or prune == 0:
            sm = T
            if e != eg:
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
    """Reference-face clipping. Returns (count, n1 (out of ref), p1, s1, p2, s2, inc_edge).
    ``margin`` here is the largest separation kept (the 3-D tests decide afterwards)."""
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
def polygon_contact(s: ti.template(), A, ca, B, cb, margin, prune):
    """Convex polygon A vs convex polygon B (world vertices in ``s.wv``).

    SAT on the edge normals of both polygons (early exit on a separating axis), then
    clipping of the incident edge against the reference edge (Box2D style).
    Returns (count, n (from B to A), p1, s1, p2, s2, ref_is_a, edge_b, axis, feat,
    sep_axis): contact points midway between the incident vertex and the reference face,
    signed separations (< 0 is penetration), the edge of B involved, the separating axis
    found (edge of A, or 1024 + edge of B; -1 when the polygons are within the margin; cached
    for the next step), a feature id (the warm-starting key) and the separation along that
    axis (> margin when ``axis >= 0``).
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
    ea, sa = max_separation(s, A, ca, B, cb, margin, prune)
    axis = ea
    sep_axis = sa
    if sa <= margin:
        eb, sb = max_separation(s, B, cb, A, ca, margin, prune)
        axis = 1024 + eb
        sep_axis = sb
        if sb <= margin:
            axis = -1
            n1 = ti.Vector([0.0, 0.0])
            inc = 0
            if sb > sa + 1.0e-5:
                ref_a = 0
                cnt, n1, p1, s1, p2, s2, inc = clip_pair(s, B, cb, eb, A, ca, BIG)
                n = n1
                edge_b = eb
                feat = 1024 + eb * 32 + inc
            else:
                cnt, n1, p1, s1, p2, s2, inc = clip_pair(s, A, ca, ea, B, cb, BIG)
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


# =============================================================================================
# contact records
# =============================================================================================
@ti.func
def write_contact(m: ti.template(), s: ti.template(), a, b, n, p, sep, length, npts, mus, mud,
                  key, role, pm, serial: ti.template()):
    """Store one contact point of floe ``a`` with body ``b`` (slot order is irrelevant).

    ``n`` is the 3-D unit normal from ``b`` to ``a``, ``p`` the 3-D point, ``sep`` the
    separation along ``n`` (< 0: penetration), ``length`` the contact length along the face
    (m), ``npts`` the manifold's point count, ``role`` the patch-friction role (1: single
    point with its own friction rows; 2: first of two, carrying the patch rows at ``pm``;
    0: second of two). ``key`` identifies the feature across steps: the impulses of the
    previous step's contact with the same key (owned by ``a``) warm-start this one.
    """
    k = s.cn[a]
    if k < s.max_contacts:
        c = s.cbase[a] + k
        s.cn[a] = k + 1
        s.cb[c] = b
        dt = m.prm[DT]
        ra = p - body_origin(m, s, a)
        rb = p - body_origin(m, s, b)
        fa = pm - body_origin(m, s, a)
        fb = pm - body_origin(m, s, b)
        va, wa = predicted_motion(m, s, a)
        vb, wb = predicted_motion(m, s, b)
        vn0 = n.dot(point_velocity(va, wa, ra) - point_velocity(vb, wb, rb))
        # speculative target: an open contact may close its gap within the step and no more;
        # a gap within the slop counts as touching (as a penetration within it goes
        # uncorrected): it may not approach, so a loaded contact rests where it is. Until the
        # twenty-fourth round every gap inside the margin counted as touching (the target
        # was max(0, -gap / dt) = 0), so the margin acted as a skin round every floe and the
        # ice loads grew with it (docs/performance-log.md, "A twenty-fourth round")
        tgt = 0.0
        if sep > m.prm[SLOP]:
            tgt = -sep / dt
        if vn0 < -m.prm[REST_THR] and sep + vn0 * dt < 0.0 and m.prm[REST] > 0.0:
            # an impact within the step bounces (with the restitution coefficient)
            tgt = ti.max(-m.prm[REST] * vn0, tgt)
        # crushing: the normal force is capped by sigma_c on the crushed area h * l / npts
        h = m.prm[THICK]
        ell = ti.max(length, 2.0 * ti.max(-sep, 0.0), h)
        area = h * ell / ti.cast(npts, float)
        cap = m.prm[SIG_C] * area * dt
        rec = ti.Vector.zero(float, NCF)
        rec[NX] = n[0]
        rec[NY] = n[1]
        rec[NZ] = n[2]
        an = ra.cross(n)
        bn = rb.cross(n)
        rec[AAX] = an[0]
        rec[AAY] = an[1]
        rec[AAZ] = an[2]
        rec[ABX] = bn[0]
        rec[ABY] = bn[1]
        rec[ABZ] = bn[2]
        rec[SEP] = sep
        rec[TGT] = tgt
        t1, t2 = tangent_basis(n)
        rec[T1X] = t1[0]
        rec[T1Y] = t1[1]
        # the split row's target (contact.normal_residuals): constant over the step
        rec[TGP] = m.prm[BETA] * ti.max(-sep - m.prm[SLOP], 0.0) / dt
        rec[MUS] = mus
        rec[CAP] = cap
        rec[PX] = p[0]
        rec[PY] = p[1]
        rec[PZ] = p[2]
        rec[FR] = role
        rec[FAX] = fa[0]
        rec[FAY] = fa[1]
        rec[FAZ] = fa[2]
        rec[FBX] = fb[0]
        rec[FBY] = fb[1]
        rec[FBZ] = fb[2]
        # warm start: previous impulses of the same feature, applied as pass "-1"; friction
        # limit: static while the contact sticks, dynamic once it slides
        wn = 0.0
        wt = 0.0
        wt2 = 0.0
        pb = s.pbase[a]
        rd = 1 - s.si[N_PAR]
        for kk in range(s.pcn[a]):
            if s.pk[rd, pb + kk] == key:
                w2 = s.pw[rd, pb + kk]
                if w2[3] > 0.5:
                    rec[MUS] = mud
                wn = ti.min(w2[0], cap)
                if role > 0:
                    lim = 2.0 * rec[MUS] * wn
                    tl = ti.sqrt(w2[1] * w2[1] + w2[2] * w2[2])
                    sc = 1.0
                    if tl > lim:
                        sc = lim / tl
                    wt = w2[1] * sc
                    wt2 = w2[2] * sc
        s.ck[c] = key
        s.cf[c] = rec
        if role > 0:  # a single point, or the first of a manifold: a unit of the solve
            u = 0
            if ti.static(serial):
                u = s.si[N_UNITS]
                s.si[N_UNITS] = u + 1
            else:
                u = ti.atomic_add(s.si[N_UNITS], 1)
            s.ul[u] = ti.Vector([a, k, b, UL_TWO if role == 2 else 0])
        s.ci[c] = ti.Vector([wn, wt, wt2, 0.0, 0.0, 0.0, 0.0, 0.0])
        if wn != 0.0 or wt != 0.0 or wt2 != 0.0:
            # into both buffers: the solve's first pass then adds only its own increments
            # (the two buffers start equal, what its quiet-unit skip needs; see .contact)
            Jn = wn * n
            Jt = wt * t1 + wt2 * t2
            add_warm_start(s, a, Jn + Jt, ra.cross(Jn) + fa.cross(Jt), 1, serial)
            add_warm_start(s, b, Jn + Jt, rb.cross(Jn) + fb.cross(Jt), -1, serial)
        if ti.static(serial):
            # one thread lists the contacts (the one-thread and the pipelined step): plain
            # updates (in the pipelined step's parallel loop Taichi would keep atomics)
            s.ninc[a] = s.ninc[a] + 1
            if b >= 0:
                s.ninc[b] = s.ninc[b] + 1
            s.sd[MAX_PEN] = ti.max(s.sd[MAX_PEN], -sep)
            if b == s.hull_index:
                s.sd[MAX_HULL_PEN] = ti.max(s.sd[MAX_HULL_PEN], -sep)
        else:
            ti.atomic_add(s.ninc[a], 1)
            if b >= 0:
                ti.atomic_add(s.ninc[b], 1)
            ti.atomic_max(s.sd[MAX_PEN], -sep)
            if b == s.hull_index:
                ti.atomic_max(s.sd[MAX_HULL_PEN], -sep)
    else:
        ti.atomic_add(s.si[N_OVERFLOW], 1)


@ti.func
def floe_pair_point(m: ti.template(), s: ti.template(), a, b, n2, p, sep):
    """3-D normal, separation and point of a floe-floe contact at the planar manifold point
    ``p`` (capsule-edge law, module docstring)."""
    h = m.prm[THICK]
    za = mid_height(m, s, a, p)
    zb = mid_height(m, s, b, p)
    dz = za - zb
    n = ti.Vector([n2[0], n2[1], 0.0])
    gap = sep
    if dz != 0.0:
        u = ti.max(sep + h, 0.0)
        dist = ti.sqrt(u * u + dz * dz)
        gap = dist - h
        n = ti.Vector([n2[0] * u / dist, n2[1] * u / dist, dz / dist])
    return n, gap, ti.Vector([p[0], p[1], 0.5 * (za + zb)])


@ti.func
def floe_pair_manifold(m: ti.template(), s: ti.template(), a, b, cnt, n2, p1, s1, p2, s2,
                       key1, key2, serial: ti.template()):
    """The 0-2 points of a floe-floe manifold, each kept if its 3-D gap is within the
    margin; patch friction at the midpoint of the kept points."""
    margin = m.prm[MARGIN]
    na, ga, qa = floe_pair_point(m, s, a, b, n2, p1, s1)
    nb, gb, qb = floe_pair_point(m, s, a, b, n2, p2, s2)
    ka = cnt >= 1 and ga <= margin
    kb = cnt >= 2 and gb <= margin
    if (not ka) and kb:
        na = nb
        ga = gb
        qa = qb
        key1 = key2
        ka = True
        kb = False
    if ka:
        npts = 1
        length = 0.0
        pm = qa
        if kb:
            npts = 2
            t = ti.Vector([-n2[1], n2[0]])
            length = ti.abs(t.dot(p2 - p1))
            pm = 0.5 * (qa + qb)
        for j in range(npts):  # one inlined copy of write_contact
            n = na
            q = qa
            g = ga
            key = key1
            role = npts
            if j == 1:
                n = nb
                q = qb
                g = gb
                key = key2
                role = 0
            write_contact(m, s, a, b, n, q, g, length, npts, m.prm[MUS_II], m.prm[MUD_II],
                          key, role, pm, serial)


@ti.func
def wall_contacts(m: ti.template(), s: ti.template(), a, ca, n2, d0, margin, wl,
                  serial: ti.template()):
    """Floe ``a`` (projected world vertices) vs the vertical wall ``n . p >= d0`` (n into
    the tank): the two deepest vertices within the margin, at the floe's mid-plane."""
    s1 = BIG
    s2 = BIG
    k1 = -1
    k2 = -1
    for k in range(ca):
        sep = n2.dot(s.wv[a, k]) - d0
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
        p1 = s.wv[a, k1] - 0.5 * s1 * n2
        p2 = p1
        if k2 >= 0:
            p2 = s.wv[a, k2] - 0.5 * s2 * n2
        n = ti.Vector([n2[0], n2[1], 0.0])
        q1 = ti.Vector([p1[0], p1[1], mid_height(m, s, a, p1)])
        q2 = ti.Vector([p2[0], p2[1], mid_height(m, s, a, p2)])
        length = 0.0
        pm = q1
        if cnt == 2:
            length = ti.abs(ti.Vector([-n2[1], n2[0]]).dot(p2 - p1))
            pm = 0.5 * (q1 + q2)
        for j in range(cnt):  # one inlined copy of write_contact
            q = q1
            sep = s1
            key = -(wl * 64 + k1) - 10
            role = cnt
            if j == 1:
                q = q2
                sep = s2
                key = -(wl * 64 + k2) - 10
                role = 0
            write_contact(m, s, a, -1, n, q, sep, length, cnt, m.prm[MUS_IW], m.prm[MUD_IW],
                          key, role, pm, serial)


@ti.func
def hull_term(m: ti.template(), s: ti.template(), p, k):
    """The signed distance of the 3-D point ``p`` from the plane of hull face ``k`` (``KH``:
    the bottom): the terms of which :func:`hull_distance` takes the largest (one
    expression, so that :func:`hull_near` and :func:`hull_clear` compare the same bits)."""
    d = -p[2] - m.prm[HULL_D]
    if k < m.gi[KH]:
        w = s.wv[s.hull_index, k]
        n3 = s.hn3w[k]
        d = n3[0] * (p[0] - w[0]) + n3[1] * (p[1] - w[1]) + n3[2] * p[2]
    return d


@ti.func
def hull_distance(m: ti.template(), s: ti.template(), p):
    """Signed distance bound ``phi`` of the 3-D point ``p`` from the hull solid and the face
    that attains it (``KH`` = the bottom)."""
    best = hull_term(m, s, p, m.gi[KH])
    kb = m.gi[KH]
    for k in range(m.gi[KH]):
        d = hull_term(m, s, p, k)
        if d > best:
            best = d
            kb = k
    return best, kb


@ti.func
def hull_near(m: ti.template(), s: ti.template(), p, r, h, margin):
    """Whether the test ``phi - r - h <= margin`` holds, ``phi`` being the distance bound
    of :func:`hull_distance` at ``p``, and if it does the face of the largest term.

    ``phi`` is the largest of the bottom's and the faces' terms, and ``x - r - h`` rounds
    monotonically in ``x``, so the test holds exactly when it holds for every term: the
    faces are visited in the order ``m.hull_ord`` (the faces facing the 8 compass
    directions first) and the search stops at the first term that fails it (with the exact
    shortcuts off, ``m.gi[SKIP_STILL]`` 0, every face is visited). A point away from the
    hull is then ruled out in one or two faces instead of all of them; the answer is bit for
    bit that of the full search. Returns ``(near, kg)``; ``kg`` (``KH``: the
    bottom) is a face of the largest term when ``near``."""
    KHn = m.gi[KH]
    every = m.gi[SKIP_STILL] == 0  # the exact shortcuts off: every face visited
    best = hull_term(m, s, p, KHn)
    kb = KHn
    near = best - r - h <= margin
    i = 0
    while i < KHn and (near or every):
        k = m.hull_ord[i]
        d = hull_term(m, s, p, k)
        if d > best:
            best = d
            kb = k
        near = near and d - r - h <= margin
        i += 1
    return near, kb


@ti.func
def hull_clear(m: ti.template(), s: ti.template(), p, kg, margin):
    """Whether the 3-D point ``p`` is certainly farther than ``margin`` from the hull solid,
    judged on face ``kg`` alone (``KH``: the bottom): :func:`hull_distance` is the largest
    of the :func:`hull_term` s, so a term above ``margin`` makes its ``phi > margin`` (the
    point then gives no contact; the test that it replaces would have said the same)."""
    return hull_term(m, s, p, kg) > margin


@ti.func
def hull_contacts(m: ti.template(), s: ti.template(), a, ca, serial: ti.template()):
    """Floe ``a`` against the 3-D hull: prism corners against the hull faces and bottom,
    sharp hull corners against the floe's faces (module docstring).

    The candidates are tested in the order of their contact keys ``q`` (the prism corners,
    then each floe edge against the hull's corner lines, then the hull's bottom corners), so
    the contacts are written in that order. Exact shortcuts: a floe whose centre is away
    from the hull is ruled out in a face or two (:func:`hull_near`); a prism corner whose
    distance from the face of the largest term at the floe's centre (``k0``) alone exceeds
    the margin is not searched over every face (:func:`hull_clear`); a floe edge's end
    points are placed once for all the corner lines near the floe, and only those lines
    are visited."""
    margin = m.prm[MARGIN]
    H = s.hull_index
    h = m.prm[THICK]
    zc = m.prm[Z_EQ] + s.z[a]
    c0 = ti.Vector([s.x[a][0], s.x[a][1], zc])
    near0, k0 = hull_near(m, s, c0, m.radius[a], h, margin)
    if near0:
        mu_s = m.prm[MUS_IV]
        mu_d = m.prm[MUD_IV]
        R = tilt_matrix(s.th[a])
        ps = s.psi[a]
        cs = ti.cos(ps)
        sn = ti.sin(ps)
        D = m.prm[HULL_D]
        KHn = m.gi[KH]
        # key ranges: the 2 nv prism corners against the hull's faces [0, n1); the floe's
        # 2 nv top and bottom edges against the hull's corner lines (edge-edge) [n1, n2); the
        # hull's bottom corners against the floe's top face [n2, n2 + KHn)
        n1 = 2 * ca
        n2 = n1 + 2 * ca * KHn
        # the hull corner lines and bottom corners that can touch this floe at all (bit j of
        # ``near``; every line when the hull has more than 62 corners or the exact shortcuts
        # are off, ``m.gi[SKIP_STILL]`` 0): a hit of an edge of
        # the floe on corner line j has the two closest points within max(h, margin) of each
        # other, and the floe point within radius + h/2 of the centroid ``c0``, so c0 is
        # within ``reach`` of the line; a bottom corner must lie over the floe's polygon, so
        # within its radius of c0. The hits and their order are those without this filter.
        reach = m.radius[a] + 0.5 * h + ti.max(h, margin) + SAT_SLACK
        near = ti.cast(-1, ti.i64)
        nearb = ti.cast(-1, ti.i64)
        kg = k0
        if KHn <= 62 and m.gi[SKIP_STILL] == 1:
            near = ti.cast(0, ti.i64)
            nearb = ti.cast(0, ti.i64)
            rb2 = (m.radius[a] + SAT_SLACK) ** 2
            for j in range(KHn):
                wj = s.wv[H, j]
                cdj = s.hcw[j]
                vv = ti.Vector([cdj[0], cdj[1], 1.0])
                w0 = c0 - ti.Vector([wj[0], wj[1], 0.0])
                if w0.cross(vv).norm_sqr() <= reach * reach * vv.norm_sqr():
                    near |= ti.cast(1, ti.i64) << j
                bc = wj - D * cdj
                dc = bc - ti.Vector([c0[0], c0[1]])
                if dc.norm_sqr() <= rb2:
                    nearb |= ti.cast(1, ti.i64) << j
        else:
            kg = -1  # no shortcut: every corner searched over every face
        # one loop over the keys q (one inlined copy of write_contact): the prism corners
        # [0, n1); edge e against corner line j at q = n1 + e KHn + j, only the lines near the
        # floe, with edge e's end points placed once; the bottom corners [n2, n2 + KHn)
        P0 = c0
        u = ti.Vector([0.0, 0.0, 0.0])
        e = 0
        j = 0
        e_placed = -1
        q = 0
        while q < n2 + KHn:
            hit = 0
            n = ti.Vector([0.0, 0.0, -1.0])
            pc = c0
            sep = 0.0
            if q < n1:
                k = q // 2
                zz = -0.5 * h
                if q % 2 == 1:
                    zz = 0.5 * h
                v = m.verts[a, k]
                r = R @ ti.Vector([cs * v[0] - sn * v[1], sn * v[0] + cs * v[1], zz])
                p = c0 + r
                if kg < 0 or not hull_clear(m, s, p, kg, margin):
                    phi, kf = hull_distance(m, s, p)
                    if phi <= margin:
                        hit = 1
                        if kf < KHn:
                            n = s.hn3w[kf]
                        pc = p - 0.5 * phi * n
                        sep = phi
            elif q < n2:
                if e != e_placed:  # floe edge e: vertex e // 2 -> next, top (e odd) or bottom
                    e_placed = e
                    k = e // 2
                    zz = -0.5 * h
                    if e % 2 == 1:
                        zz = 0.5 * h
                    v0 = m.verts[a, k]
                    v1 = m.verts[a, (k + 1) % ca]
                    P0 = c0 + R @ ti.Vector([cs * v0[0] - sn * v0[1], sn * v0[0] + cs * v0[1],
                                             zz])
                    P1 = c0 + R @ ti.Vector([cs * v1[0] - sn * v1[1], sn * v1[0] + cs * v1[1],
                                             zz])
                    u = P1 - P0
                # hull corner line j at its waterline vertex (one near the floe)
                wj = s.wv[H, j]
                cdj = s.hcw[j]
                vv = ti.Vector([cdj[0], cdj[1], 1.0])
                Q0 = ti.Vector([wj[0], wj[1], 0.0])
                nn = u.cross(vv)
                ln = nn.norm()
                # out of the hull at that corner: the sum of its two faces' 3-D normals
                o = s.hn3w[j] + s.hn3w[(j + KHn - 1) % KHn]
                on = ln * o.norm()
                # skip an edge nearly parallel to the corner line, or one whose normal is
                # nearly tangent to both faces (its orientation would be ill-defined)
                if ln > 1.0e-9 * u.norm() * vv.norm() and ti.abs(nn.dot(o)) > 0.1 * on:
                    nn = nn / ln
                    if nn.dot(o) < 0.0:
                        nn = -nn
                    # closest points of the segment P0 + s u and the line Q0 + t vv
                    w0 = P0 - Q0
                    aa = u.dot(u)
                    bb = u.dot(vv)
                    cc = vv.dot(vv)
                    dd = u.dot(w0)
                    ee = vv.dot(w0)
                    den = aa * cc - bb * bb
                    sp = (bb * ee - cc * dd) / den
                    tp = (aa * ee - bb * dd) / den
                    if 0.0 <= sp <= 1.0 and -D <= tp:
                        pf = P0 + sp * u
                        ph = Q0 + tp * vv
                        d = nn.dot(pf - ph)
                        if -h <= d <= margin:
                            phi, _kf = hull_distance(m, s, pf)
                            if phi <= margin:
                                hit = 1
                                n = nn
                                # the floe point is inside the hull by no more than -phi
                                # (exact for a convex solid): never report a deeper overlap
                                sep = ti.max(d, phi)
                                pc = 0.5 * (pf + ph)
            else:
                jb = q - n2
                if (nearb >> ti.min(jb, 62)) & 1 == 1:
                    # a bottom corner of the hull against the floe's top face
                    bc = s.wv[H, jb] - D * s.hcw[jb]
                    best = -BIG
                    for e2 in range(ca):
                        best = ti.max(best, s.wn[a, e2].dot(bc - s.wv[a, e2]))
                    if best <= 0.0:
                        zt = mid_height(m, s, a, bc) + 0.5 * h
                        d = -D - zt
                        if -h <= d <= margin:
                            # the floe's top under the corner is inside the hull by <= -phi
                            phi, _kf = hull_distance(m, s, ti.Vector([bc[0], bc[1], zt]))
                            hit = 1
                            sep = ti.max(d, phi)
                            pc = ti.Vector([bc[0], bc[1], -D - 0.5 * sep])
            if hit == 1:
                write_contact(m, s, a, H, n, pc, sep, 0.0, 1, mu_s, mu_d,
                              ((H + 2) * 2048 + q) * 2, 1, pc, serial)
            # the next key
            if q < n1 - 1 or q >= n2:
                q += 1
            else:  # the next near corner line, of this edge or of the next (none: on to n2)
                if q >= n1:
                    j += 1
                if near == 0:
                    e = 2 * ca
                    j = 0
                while e < 2 * ca:
                    if j >= KHn:
                        j = 0
                        e += 1
                    elif (near >> ti.min(j, 62)) & 1 == 1:
                        break
                    else:
                        j += 1
                q = n1 + e * KHn + j


# =============================================================================================
# neighbour lists and the phase
# =============================================================================================
@ti.func
def swap_pair(s: ti.template(), a, i, j):
    """Swap entries ``i`` and ``j`` of floe ``a``'s neighbour list (with their caches)."""
    b = s.pl[a, i]
    e = s.pe[a, i]
    r = s.ps[a, i]
    s.pl[a, i] = s.pl[a, j]
    s.pe[a, i] = s.pe[a, j]
    s.ps[a, i] = s.ps[a, j]
    s.pl[a, j] = b
    s.pe[a, j] = e
    s.ps[a, j] = r


@ti.func
def build_pair_list(m: ti.template(), s: ti.template(), a, keep):
    """Neighbour (Verlet) list of floe ``a``: floes ``b > a`` in the 3x3 grid cells whose
    bounding circles come within ``margin + skin``. Rebuilt when a floe has moved more than
    ``skin / 2`` since the last build (bounding circles are rotation invariant).

    With ``keep`` (the geometry is unchanged since the last build), a pair that was in the
    old list keeps its cached separation (``s.pe``, ``s.ps``), rebased on the motion sums
    restarted this step: its motion bound and its still-floe skip stay what they were, and
    a rebuild no longer sends every pair through the full separating-axis test. The new list
    is written over the old one in place: the old entries not yet matched sit in
    ``[n, end)``; a matched one is swapped into slot ``n``, an unmatched one in slot ``n``
    is moved to ``end`` (or dropped, with its cache, when the list is full). The order of
    the new list is the order in which the cells are searched, as without ``keep``."""
    ncx = m.gi[NCX]
    ncy = m.gi[NCY]
    _nl, ll = grid_lines(m)
    pa = s.x[a]
    ra = m.radius[a] + m.prm[MARGIN] + m.prm[SKIN]
    cx0, cy0 = cell_coords(m, s.floe_cell[a])
    KP = ti.static(s.pl.shape[1])
    n = 0
    end = 0  # old entries not yet matched: [n, end)
    if keep:
        end = s.pn[a]
    for d9 in range(9):
        cx = cx0 + d9 % 3 - 1
        cy = cy0 + d9 // 3 - 1
        if 0 <= cx < ncx and 0 <= cy < ncy:
            cc = cell_index(m, cx, cy)
            st = s.row_total[cc // ll] + s.cell_start[cc]
            for q in range(st, st + s.cell_count[cc]):
                b = s.sorted_id[q]
                if b > a:
                    xyr = s.sorted_xyr[q]
                    dx = xyr[0] - pa[0]
                    dy = xyr[1] - pa[1]
                    rr = ra + xyr[2]
                    if dx * dx + dy * dy < rr * rr:
                        if n < KP:
                            j = -1
                            for q2 in range(n, end):
                                if j < 0 and s.pl[a, q2] == b:
                                    j = q2
                            if j >= 0:
                                if j != n:
                                    swap_pair(s, a, j, n)
                                if s.pe[a, n] >= 0:
                                    ti.atomic_add(s.si[N_KEPT], 1)
                                    rec = s.ps[a, n]
                                    rec[1] -= s.dacc_prev[a] + s.dacc_prev[b]
                                    rec[2] -= s.racc_prev[a] + s.racc_prev[b]
                                    s.ps[a, n] = rec
                            else:
                                if n < end and end < KP:
                                    # the old entry in slot n may match a later candidate
                                    swap_pair(s, a, n, end)
                                    end += 1
                                s.pl[a, n] = b
                                s.pe[a, n] = -1
                            n += 1
                            end = ti.max(end, n)
                        else:
                            ti.atomic_add(s.si[N_PAIR_OVF], 1)
    s.pn[a] = n
    s.x_ref[a] = pa


@ti.func
def phase_narrowphase(m: ti.template(), s: ti.template(), serial: ti.template()):
    ti.loop_config(serialize=serial)
    for i in range(s.si[N_LIVE]):
        # floes in cell order: the contact units are then listed in space order, line by
        # line of the grid, which the solve's pass schedule needs (:func:`.contact.solve_all`)
        narrow_floe(m, s, s.sorted_id[i], serial)


@ti.func
def contact_base(s: ti.template(), a, serial: ti.template()):
    """Where floe ``a``'s contact records start this step (``s.cbase``): on one thread,
    right after those of the floes before it in the walk (the records of a step are then
    one packed stream in the order the units are listed); in a parallel loop, the fixed
    range ``a * max_contacts ..`` (no thread waits on another; the arithmetic is the same)."""
    if ti.static(serial):
        s.cbase[a] = s.si[N_CTOP]
    else:
        s.cbase[a] = a * s.max_contacts


@ti.func
def narrow_floe(m: ti.template(), s: ti.template(), a, serial: ti.template()):
    """The narrow phase of floe ``a``: its neighbour list (when rebuilt), its pairs, the
    hull and the walls; lists its contact units (records from :func:`contact_base`)."""
    contact_base(s, a, serial)
    margin = m.prm[MARGIN]
    L = m.prm[TANK_L]
    W = m.prm[TANK_W]
    H = s.hull_index
    ca = m.nv[a]
    pa = s.x[a]
    ra = m.radius[a]
    sa_skip = m.gi[SKIP_STILL]
    sa_still = s.still[a] * sa_skip
    if s.si[N_REBUILD] >= 1:
        build_pair_list(m, s, a, s.si[N_REBUILD] == REBUILD_KEEP and sa_skip == 1)
    for q in range(s.pn[a]):
        b = s.pl[a, q]
        cached = s.pe[a, q]
        skip = 0
        # separated last step and neither floe has moved since: still separated
        if cached >= 0 and sa_still == 1 and s.still[b] == 1:
            skip = 1
        elif cached >= 0 and m.gi[SKIP_STILL] == 1:
            # motion bound: since the pair was found separated by ps[0], the separation
            # tested (circle gap or SAT axis) fell by at most dD + dR * L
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
            rb = m.radius[b]
            d = s.x[b] - pa
            rr = ra + rb + margin
            dd = d.dot(d)
            if dd >= rr * rr:
                skip = 1
                s.pe[a, q] = PE_APART
                dn = d.norm()
                s.ps[a, q] = ti.Vector([dn - ra - rb, s.dacc[a] + s.dacc[b],
                                        s.racc[a] + s.racc[b], dn])
            elif 0 <= cached < PE_APART:
                sax = axis_separation(s, a, ca, b, m.nv[b], cached)
                if sax > margin:
                    skip = 1
                    s.ps[a, q] = ti.Vector([sax, s.dacc[a] + s.dacc[b],
                                            s.racc[a] + s.racc[b], ti.sqrt(dd)])
        if skip == 0:
            cnt, n, p1, s1, p2, s2, refa, eb, axis, feat, sax = polygon_contact(
                s, a, ca, b, m.nv[b], margin, m.gi[SKIP_STILL])
            s.pe[a, q] = axis
            if axis >= 0:
                s.ps[a, q] = ti.Vector([sax, s.dacc[a] + s.dacc[b],
                                        s.racc[a] + s.racc[b], ti.sqrt(dd)])
            k0 = ((b + 2) * 2048 + feat) * 2
            floe_pair_manifold(m, s, a, b, cnt, n, p1, s1, p2, s2, k0, k0 + 1, serial)
    # the streamed step defers the integration of a floe with a vessel contact to the end of
    # the step (the vessel's totals are final only then): hull contacts are written here only
    touch = 0
    if m.gi[HAS_HULL] == 1:
        d = s.x[H] - pa
        rr = ra + m.prm[HULL_R] + margin + m.prm[THICK]
        if d.dot(d) < rr * rr:
            c0 = s.cn[a]
            hull_contacts(m, s, a, ca, serial)
            if s.cn[a] > c0:
                touch = 1
    s.defer[a] = touch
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
            wall_contacts(m, s, a, ca, wn, d0, margin, wl, serial)
    if ti.static(serial):
        s.si[N_CTOP] = s.si[N_CTOP] + s.cn[a]  # the next floe's records follow these


@ti.kernel
def k_hull_near_both_ways(m: ti.template(), s: ti.template(), p: ti.types.ndarray(),
                          r: ti.types.ndarray(), h: float, margin: float,
                          out: ti.types.ndarray()):
    """Test hook: for each 3-D point ``p[i]`` ({t}) and radius ``r[i]``, the answer of
    :func:`hull_near` (``out[i, 0]``), that of the full search ``phi - r - h <= margin``
    (``out[i, 1]``), ``phi`` (``out[i, 2]``) and the term of the face :func:`hull_near`
    returned (``out[i, 3]``; the bottom's for ``KH``)."""
    for i in range(p.shape[0]):
        q = ti.Vector([p[i, 0], p[i, 1], p[i, 2]])
        near, kb = hull_near(m, s, q, r[i], h, margin)
        phi, _kf = hull_distance(m, s, q)
        out[i, 0] = 1.0 if near else 0.0
        out[i, 1] = 1.0 if phi - r[i] - h <= margin else 0.0
        out[i, 2] = phi
        out[i, 3] = hull_term(m, s, q, kb)
