"""Model (static data) and State (what changes) of the ice tank, as Taichi fields.

``Model`` holds the floe shapes, mass properties, materials, hull and tank; ``State`` holds
poses, velocities, contacts and impulses. Both are allocated once (``capacity`` floes
preallocated, the live count in ``State.si[N_LIVE]``), so breaking adds floes without
recompiling. Host-side geometry (mass, inertia, drag moments) is numpy.
"""

from __future__ import annotations

import math

import numpy as np
import taichi as ti

from . import kernels as K

__all__ = ["Model", "State", "polygon_properties", "edge_normals", "drag_moment_geometry",
           "floe_vertical_properties"]

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(8)
_GAUSS_X = 0.5 * (_GAUSS_X + 1.0)
_GAUSS_W = 0.5 * _GAUSS_W


def _closed(v: np.ndarray, nv: np.ndarray):
    """(N, M, 2) padded polygons -> (p0, p1, mask) of the edges k -> k+1 (mask: real edges)."""
    n, mmax, _ = v.shape
    k = np.arange(mmax)[None, :]
    nxt = (k + 1) % nv[:, None]
    p0 = v
    p1 = np.take_along_axis(v, nxt[..., None].repeat(2, axis=2), axis=1)
    mask = k < nv[:, None]
    return p0, p1, mask


def polygon_properties(v: np.ndarray, nv: np.ndarray):
    """Area (m^2), centroid (m) and polar second moment about the centroid (m^4).

    Parameters: v (N, M, 2) padded CCW polygons; nv (N,) vertex counts.
    """
    p0, p1, mask = _closed(v, nv)
    cr = (p0[..., 0] * p1[..., 1] - p1[..., 0] * p0[..., 1]) * mask
    area = 0.5 * cr.sum(1)
    cx = ((p0[..., 0] + p1[..., 0]) * cr).sum(1) / (6 * area)
    cy = ((p0[..., 1] + p1[..., 1]) * cr).sum(1) / (6 * area)
    q0 = p0 - np.stack([cx, cy], -1)[:, None]
    q1 = p1 - np.stack([cx, cy], -1)[:, None]
    cr2 = (q0[..., 0] * q1[..., 1] - q1[..., 0] * q0[..., 1]) * mask
    j = (cr2 * ((q0 ** 2).sum(-1) + (q0 * q1).sum(-1) + (q1 ** 2).sum(-1))).sum(1) / 12.0
    return area, np.stack([cx, cy], -1), j


def edge_normals(v: np.ndarray, nv: np.ndarray) -> np.ndarray:
    """(N, M, 2) outward unit normals of the edges k -> k+1 of CCW polygons (0 past nv)."""
    p0, p1, mask = _closed(v, nv)
    d = p1 - p0
    ln = np.hypot(d[..., 0], d[..., 1])
    ln = np.where(ln > 0, ln, 1.0)
    out = np.stack([d[..., 1] / ln, -d[..., 0] / ln], -1)
    return out * mask[..., None]


def drag_moment_geometry(v: np.ndarray, nv: np.ndarray):
    """Geometric factors of the angular drag about the centroid (origin).

    Returns ``g_form = sum_edges int |s|^3 ds`` (m^4; ``s`` = coordinate along the edge from
    the foot of the perpendicular from the centroid) and ``g_skin = int_A r^3 dA`` (m^5).
    """
    p0, p1, mask = _closed(v, nv)
    d = p1 - p0
    ln = np.hypot(d[..., 0], d[..., 1])
    t = d / np.where(ln > 0, ln, 1.0)[..., None]
    s0 = (p0 * t).sum(-1)
    s1 = (p1 * t).sum(-1)

    def F(x):
        return np.sign(x) * x ** 4 / 4.0

    g_form = ((F(s1) - F(s0)) * mask).sum(1)
    # int_A r^3 dA = sum_edges (p0 x p1)/5 int_0^1 |p(u)|^3 du (fan from the centroid)
    cr = p0[..., 0] * p1[..., 1] - p1[..., 0] * p0[..., 1]
    pu = p0[..., None, :] + _GAUSS_X[None, None, :, None] * d[..., None, :]
    r3 = (np.hypot(pu[..., 0], pu[..., 1]) ** 3 * _GAUSS_W).sum(-1)
    g_skin = (cr / 5.0 * r3 * mask).sum(1)
    return g_form, g_skin


@ti.data_oriented
class Model:
    """Static data of one ice tank (fields allocated once, ``capacity`` floes).

    Attributes (host): capacity, max_vertices, ncells (allocated cells), ncy (allocated grid
    lines: rows or columns, see :func:`.solver.layout.cell_index`).
    """

    def __init__(self, capacity: int, max_vertices: int, hull_vertices: int, max_cells: int,
                 max_rows: int):
        C = int(capacity)
        self.capacity = C
        self.max_vertices = int(max_vertices)
        self.ncells = int(max_cells)  # allocated; the grid in use is gi[NCX] x gi[NCY]
        self.ncy = int(max_rows)  # grid lines allocated
        kh = max(int(hull_vertices), 3)
        self.verts = ti.Vector.field(2, float, shape=(C, self.max_vertices))
        self.nrm = ti.Vector.field(2, float, shape=(C, self.max_vertices))
        self.nv = ti.field(ti.i32)
        self.mass = ti.field(float)
        self.inv_m = ti.field(float)
        self.inertia = ti.field(float)
        self.inv_i = ti.field(float)
        self.area = ti.field(float)
        self.radius = ti.field(float)
        self.k_rot = ti.field(float)
        self.break_cap = ti.field(float)
        #: inertia about horizontal axes through the centroid (roll, pitch; kg m^2), taken the
        #: same about every horizontal axis: I_z / 2 + m h^2 / 12 (exact for a square or a disc)
        self.inertia_h = ti.field(float)
        self.inv_ih = ti.field(float)
        #: linear heave and tilt damping (N s/m, N m s) and quadratic tilt drag (N m s^2)
        self.c_heave = ti.field(float)
        self.c_tilt = ti.field(float)
        self.k_tilt = ti.field(float)
        #: mobilities of each floe, one vector (layout.BIM ..)
        self.mob = ti.Vector.field(K.NMOB, float)
        self.hull_v = ti.Vector.field(2, float, shape=kh)
        self.hull_n = ti.Vector.field(2, float, shape=kh)
        self.hull_n3 = ti.Vector.field(3, float, shape=kh)
        #: corner descent: the hull's corner line at waterline vertex k is w_k + z cd_k ({b})
        self.hull_cd = ti.Vector.field(2, float, shape=kh)
        #: the order in which the narrow phase's first hull test visits the faces
        #: (:func:`.solver.narrowphase.hull_near`): the faces facing the 8 compass directions
        #: of {b} first, so that a floe away from the hull is ruled out in one or two faces
        self.hull_ord = ti.field(ti.i32, shape=kh)
        self.prm = ti.field(float, shape=K.N_PRM)
        self.gi = ti.field(ti.i32, shape=K.N_GI)
        self.ncells_f = ti.field(ti.i32, shape=())
        # one record per floe: the fields a phase reads together share cache lines
        ti.root.dense(ti.i, C).place(*(getattr(self, k) for k in (
            "mob", "radius", "nv", "mass", "inv_m", "inertia", "inv_i", "area", "k_rot",
            "break_cap", "inertia_h", "inv_ih", "c_heave", "c_tilt", "k_tilt")))


def _slot_major(kind, rows: int, slots: int):
    """A ``(rows, slots)`` field indexed ``f[a, k]`` but stored slot-major: slot ``k`` of
    every floe is contiguous, so the first contacts (or pairs) of neighbouring floes share
    cache lines and pages. A floe uses only a few of its slots, so a row-major layout
    would put every floe's records one row stride (kilobytes) apart. ``kind`` is a scalar
    dtype or the length of a float vector."""
    f = ti.field(kind) if not isinstance(kind, int) else ti.Vector.field(kind, float)
    ti.root.dense(ti.j, int(slots)).dense(ti.i, int(rows)).place(f)
    return f


@ti.data_oriented
class State:
    """Dynamic data of one ice tank: poses, velocities, contacts, impulses, grid, diagnostics.

    Body ``hull_index = capacity`` is the vessel.
    """

    def __init__(self, model: Model, max_contacts: int, max_flags: int, max_pairs: int = 24):
        C = model.capacity
        NB = C + 1
        self.hull_index = C
        self.x = ti.Vector.field(2, float)
        self.psi = ti.field(float)
        #: 1 when the last integration left the body's pose bit-for-bit unchanged (its world
        #: vertices stay valid; see :mod:`taichi_ice.kernels`, "Still floes")
        self.still = ti.field(ti.i32)
        self.v = ti.Vector.field(2, float)
        self.w = ti.field(float)
        self.v0 = ti.Vector.field(2, float, shape=NB)
        self.w0 = ti.field(float, shape=NB)
        self.f_ext = ti.Vector.field(2, float)
        self.t_ext = ti.field(float)
        #: heave (centroid height above its equilibrium height, m), tilt (rotation vector
        #: about horizontal axes of {t}, rad) and their rates (the predicted ones are in s.bk)
        self.z = ti.field(float)
        self.th = ti.Vector.field(2, float)
        self.vz = ti.field(float)
        self.wh = ti.Vector.field(2, float)
        #: bending load (N, < 0 down), averaged over solver.breaking_load_time
        self.fbend = ti.field(float)
        #: predicted twist of each floe, one vector per body (layout.BVX ..)
        self.bk = ti.Vector.field(K.NBK, float)
        #: indexed P[buf, b, q] but stored body-major: a body's read and write buffers are
        #: adjacent (one 192-byte block), so a contact touches a body in three cache lines
        self.P = ti.field(ti.i64)
        ti.root.dense(ti.j, NB).dense(ti.ik, (2, K.N_P)).place(self.P)
        bm = max(model.max_vertices, model.hull_v.shape[0])
        self.wv = ti.Vector.field(2, float, shape=(NB, bm))  # world vertices (this step)
        self.wn = ti.Vector.field(2, float, shape=(NB, bm))  # world edge normals
        self.ninc = ti.field(ti.i32)
        #: the last Jacobi pass of this step that changed an impulse on the body (-1: none
        #: yet); the solve skips a unit whose bodies did not move in the previous pass
        self.moved = ti.field(ti.i32)
        self.cn = ti.field(ti.i32)
        self.pl = _slot_major(ti.i32, C, max_pairs)  # neighbour lists (b > a)
        self.pn = ti.field(ti.i32)
        self.pe = _slot_major(ti.i32, C, max_pairs)  # cached separating axis
        #: per neighbour pair, at its last evaluation: [separation, dacc_a + dacc_b,
        #: racc_a + racc_b, centre distance] (the motion-bound skip, see kernels)
        self.ps = _slot_major(4, C, max_pairs)
        #: per body, since the last neighbour-list build: sum of |dx| + radius |dpsi| over the
        #: steps (dacc, m) and sum of |dpsi| (racc, rad)
        self.dacc = ti.field(float)
        self.racc = ti.field(float)
        self.x_ref = ti.Vector.field(2, float)
        #: dacc, racc just before the last rebuild (to rebase the pairs kept)
        self.dacc_prev = ti.field(float)
        self.racc_prev = ti.field(float)
        self.dispmax = ti.field(float, shape=())
        #: the contact records, flat: floe ``a``'s ``cn[a]`` contacts this step lie at
        #: ``cbase[a] .. cbase[a] + cn[a] - 1`` (:func:`.solver.narrowphase.contact_base`).
        #: The serial step packs them in the order the narrow phase lists them, so every
        #: phase reads them as one stream (the slot-major layout they replace had a stream per
        #: slot); the threaded path gives floe ``a`` the fixed range from ``a * max_contacts``
        self.max_contacts = int(max_contacts)
        CK = C * self.max_contacts
        self.cbase = ti.field(ti.i32)
        self.pbase = ti.field(ti.i32)  # cbase of the previous step (warm start)
        self.cb = ti.field(ti.i32, shape=CK)
        self.cf = ti.Vector.field(K.NCF, float, shape=CK)
        self.ci = ti.Vector.field(K.NCI, float, shape=CK)  # the impulses of each contact
        #: this step's contact units, what the solve's passes loop over (layout.UL_A ..)
        self.ul = ti.Vector.field(4, ti.i32, shape=C * max_contacts)
        #: the serial pass schedule (solver.contact.solve_all): per body the last block of
        #: the unit list with a unit touching it; per block the last block it depends on;
        #: per pass the next block to solve
        self.blk_last = ti.field(ti.i32, shape=NB)
        self.blk_hi = ti.field(ti.i32, shape=(C * max_contacts) // K.SCHED_BLOCK + 1)
        # solver.iterations is at most 200; one cache line per pass (layout.FRONT_STRIDE)
        self.front = ti.field(ti.i32, shape=256 * K.FRONT_STRIDE)
        #: the pipelined step's shared slots (layout.DU_CLAIM ..; solver.step.duo_step)
        self.duo = ti.field(ti.i32, shape=K.N_DUO)
        self.ck = ti.field(ti.i32, shape=CK)  # feature keys
        self.pcn = ti.field(ti.i32)  # previous step's contacts (warm start)
        #: the warm-start memory, flat like the records, one buffer per step parity
        #: (``si[N_PAR]``): the streamed step integrates a floe (writing this step's memory)
        #: before the narrow phase of later floes has read the previous step's
        self.pk = ti.field(ti.i32, shape=(2, CK))
        self.pw = ti.Vector.field(4, float, shape=(2, CK))
        self.cell_count = ti.field(ti.i32, shape=model.ncells)
        self.cell_start = ti.field(ti.i32, shape=model.ncells)
        self.row_total = ti.field(ti.i32, shape=model.ncy)
        #: the streamed serial step (solver.step.step_streamed): contact units listed up to
        #: the end of each grid line; per body, whether its integration waits for the end of
        #: the step (it touches the vessel)
        self.line_units = ti.field(ti.i32, shape=model.ncy)
        self.defer = ti.field(ti.i32)
        self.floe_cell = ti.field(ti.i32)
        self.floe_slot = ti.field(ti.i32)
        # one record per body (and per floe): the fields a phase reads together share cache
        # lines, where one field each would cost a line (and a prefetch stream) each
        ti.root.dense(ti.i, NB).place(*(getattr(self, k) for k in (
            "bk", "ninc", "moved", "x", "psi", "still", "v", "w", "z", "th", "vz", "wh",
            "f_ext", "t_ext", "fbend", "dacc", "racc", "x_ref", "dacc_prev", "racc_prev",
            "defer")))
        ti.root.dense(ti.i, C).place(self.cn, self.pn, self.pcn, self.cbase, self.pbase,
                                     self.floe_cell, self.floe_slot)
        self.sorted_id = ti.field(ti.i32, shape=C)
        self.sorted_xyr = ti.Vector.field(3, float, shape=C)
        self.hull_invM = ti.Matrix.field(2, 2, float, shape=())
        self.hull_invI = ti.field(float, shape=())
        self.hn3w = ti.Vector.field(3, float, shape=model.hull_v.shape[0])  # {t} face normals
        self.hcw = ti.Vector.field(2, float, shape=model.hull_v.shape[0])  # {t} corner descent
        self.uacc = ti.field(ti.i64, shape=())  # area under the hull bottom, this step
        self.si = ti.field(ti.i32, shape=K.N_SI)
        self.sd = ti.field(float, shape=K.N_SD)
        #: the integration's maxima (MAX_SPD, MAX_CRUSH at SDI_OFF + q), apart from the narrow
        #: phase's in s.sd: on the pipelined step two threads write them at once; the report
        #: gives the larger of the two
        self.sdi = ti.field(float, shape=K.SDI_OFF + K.N_SD + 32)
        self.ctrl = ti.field(float, shape=K.N_CTRL)
        self.hacc = ti.field(float, shape=K.N_HACC)
        self.ke_fix = ti.field(ti.i64, shape=())
        self.flag_id = ti.field(ti.i32, shape=max(int(max_flags), 1))
        self.flag_f = ti.Vector.field(K.NFL, float, shape=max(int(max_flags), 1))


def floe_mass_properties(v: np.ndarray, nv: np.ndarray, thickness: float, density: float,
                         water_density: float, angular_form_drag: float,
                         skin_friction: float):
    """Per-floe mass (kg), yaw inertia (kg m^2), area (m^2), bounding radius (m), k_rot.

    ``k_rot = 1/2 rho_w (C_ang draft g_form + C_skin g_skin)`` (see
    :func:`taichi_ice.kernels.drag_update`), ``draft = h rho_ice / rho_w``.
    """
    area, _, j = polygon_properties(v, nv)
    mass = density * thickness * area
    inertia = density * thickness * j
    mask = np.arange(v.shape[1])[None, :] < nv[:, None]
    radius = (np.hypot(v[..., 0], v[..., 1]) * mask).max(1)
    g_form, g_skin = drag_moment_geometry(v, nv)
    draft = thickness * density / water_density
    k_rot = 0.5 * water_density * (angular_form_drag * draft * g_form + skin_friction * g_skin)
    return mass, inertia, area, radius, k_rot


def floe_vertical_properties(v: np.ndarray, nv: np.ndarray, thickness: float, density: float,
                             water_density: float, gravity: float, heave_zeta: float,
                             tilt_zeta: float, vertical_drag: float):
    """Per-floe horizontal-axis inertia (kg m^2) and the vertical damping coefficients
    ``(inertia_h, c_heave, c_tilt, k_tilt)`` (see :mod:`taichi_ice.solver.hydro`).

    ``inertia_h = I_z / 2 + m h^2 / 12``: for a thin prism the second moments about the two
    horizontal axes add up to the polar one, so their mean is ``I_z / 2`` (the tilt inertia is
    taken the same about every horizontal axis: exact for squares, regular polygons and discs).
    The waterplane second moment is taken the same way, ``J_h = J_polar / 2``.
    """
    from .solver.hydro import damping_coefficients

    area, _, j = polygon_properties(v, nv)
    mass = density * thickness * area
    inertia_h = 0.5 * density * thickness * j + mass * thickness**2 / 12.0
    _g_form, g_skin = drag_moment_geometry(v, nv)
    c_heave, c_tilt, k_tilt = damping_coefficients(
        area, mass, 0.5 * j, inertia_h, water_density, gravity, heave_zeta, tilt_zeta,
        vertical_drag, g_skin)
    return inertia_h, c_heave, c_tilt, k_tilt


def grid_shape(length: float, width: float, cell: float, max_cells: int = 4_000_000):
    """Grid cells covering the tank: (ncx, ncy, cell size)."""
    cell = max(cell, math.sqrt(length * width / max_cells))
    return max(1, math.ceil(length / cell)), max(1, math.ceil(width / cell)), cell
