"""High-level ice tank: build a Model/State from an ice field, a hull and parameters; advance.

Typical use::

    taichi_ice.init(arch="cpu", precision="f64")
    tank = IceTank(field, hull, tank=TankParams(75, 18), ice=IceParams(...), ...)
    tank.reset_vessel(eta_t=[10.5, -4.5, 0.0], nu_b=[0.2, 0, 0], mode="towing")
    res = tank.advance(1.0, towing_velocity_t=[0.2, 0, 0])
    res.tau_ice_b   # mean ice load ON the vessel over the period, {b}, [N, N, N m]
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass, field

import numpy as np
import taichi as ti

from . import kernels as K
from . import runtime
from .model import (
    Model,
    State,
    edge_normals,
    floe_mass_properties,
    floe_vertical_properties,
    grid_shape,
)
from .params import (
    FrictionParams,
    IceParams,
    SolverParams,
    TankParams,
    VesselParams,
    WaterParams,
)
from .pathchoice import PIPELINED, PathChooser
from .runtime import SolverDivergedError, _require, runtime_token

__all__ = ["IceTank", "AdvanceResult", "BreakEvent", "VESSEL_MODES"]

VESSEL_MODES = ("towing", "free_running", "dp")
#: most steps per launch on the serial path (a launch cannot be interrupted by Ctrl-C)
SERIAL_CHUNK = 100
#: m, rad, m/s, rad/s: an untouched floe this close to vertical rest is put back at rest
#: exactly (see :mod:`taichi_ice.solver.hydro`, "Vertical sleep")
VERTICAL_SLEEP_TOL = 1.0e-7


def hull_corners(vertices_b: np.ndarray, normal_3d: np.ndarray):
    """Descent directions of the hull's corner lines ({b}).

    The faces ``k - 1`` and ``k`` meet at waterline vertex ``w_k``; below the waterline their
    intersection line is ``w_k + z cd_k`` (z < 0), with ``cd_k`` solving
    ``m_j . cd = tan(zeta_j)`` for both faces (``m_j`` the outward horizontal normal,
    ``zeta_j`` the slope from the vertical: a face is ``m . (p - w) = tan(zeta) z``).
    The narrow phase tests every corner line against the floes' edges (edge-edge contacts).
    """
    hv = np.asarray(vertices_b, dtype=np.float64)
    n3 = np.asarray(normal_3d, dtype=np.float64)
    kh = hv.shape[0]
    mh = n3[:, :2] / np.hypot(n3[:, 0], n3[:, 1])[:, None]
    tz = -n3[:, 2] / np.hypot(n3[:, 0], n3[:, 1])  # tan(zeta)
    cd = np.zeros((kh, 2))
    for k in range(kh):
        j = (k - 1) % kh
        A = np.array([mh[j], mh[k]])
        det = np.linalg.det(A)
        if abs(det) > 1e-9:
            cd[k] = np.linalg.solve(A, np.array([tz[j], tz[k]]))
    return cd


@dataclass
class BreakEvent:
    """One flexural failure: time (s), parent floe index, vertical hull load on it (N, < 0
    down), the bending capacity (N), the child index (or -1 if rejected/skipped), status."""

    t: float
    floe: int
    vertical_load: float
    capacity: float
    child: int
    status: str


@dataclass
class AdvanceResult:
    """Outcome of :meth:`IceTank.advance` (one control period).

    Attributes
    ----------
    t : float, s, simulated time at the end of the period
    eta_t : (3,) vessel pose in {t} [m, m, rad]
    eta_t_dot : (3,) vessel velocity in {t} [m/s, m/s, rad/s]
    nu_b : (3,) vessel velocity in {b} [m/s, m/s, rad/s]
    tau_ice_b : (3,) mean ice load ON the vessel over the period, {b}, about the reference
        point [N, N, N m] (contact impulse accumulated over the period / period)
    tau_ice_b_max : (3,) component-wise max of |per-step ice load| over the period
    tau_hydro_b : (3,) mean open-water damping load ``-D (nu - nu_current)`` [N, N, N m]
    tau_carriage_b : (3,) mean carriage (six-component scale) load ``M nu_dot + C(nu) nu -
        tau_ice - tau_hydro`` (meaningful in towing mode)
    n_floes : live floes
    splits : floes split in this period
    crush_events : contact-steps at the crushing cap in this period
    max_penetration : m, largest penetration at the start of a step in this period
    kinetic_energy_ice : J, at the end of the period
    contact_overflow : contacts dropped for lack of slots (should be 0)
    steps : number of dt steps taken
    wall_s : wall-clock seconds of the period
    vertical_load_b : (3,) mean vertical force and roll and pitch moments of the ice ON the
        vessel over the period, {b} (z up), about the reference point at the waterline
        [N, N m, N m] (not part of ``tau_ice_b``: the vessel is planar)
    ice_area_under_hull : m^2, mean over the period of the plan area of the floes touching
        the hull bottom
    max_hull_penetration : m, largest penetration of a floe into the hull volume in the
        period (0 when none touched it)
    """

    t: float
    eta_t: np.ndarray
    eta_t_dot: np.ndarray
    nu_b: np.ndarray
    tau_ice_b: np.ndarray
    tau_ice_b_max: np.ndarray
    tau_hydro_b: np.ndarray
    tau_carriage_b: np.ndarray
    n_floes: int
    splits: int
    crush_events: int
    max_penetration: float
    kinetic_energy_ice: float
    contact_overflow: int = 0
    steps: int = 0
    wall_s: float = 0.0
    max_crush_ratio: float = 0.0
    break_events: list = field(default_factory=list)
    vertical_load_b: np.ndarray = field(default_factory=lambda: np.zeros(3))
    ice_area_under_hull: float = 0.0
    max_hull_penetration: float = 0.0


# Pool of allocated (Model, State) pairs keyed by their shapes. Kernels take the containers as
# template arguments, so they compile once per container: re-using a released pair for a new
# tank of the same shape class skips the compilation (about a minute for the 3-D solver on a
# small CPU; tests and sweeps build many small tanks). The shapes come in coarse buckets so
# that small tanks share one shape class.
_POOL: dict = {}
#: smallest floe capacity of a tank (every tank of up to half this many floes shares the
#: same field shapes, hence the same compiled kernels; about 100 MB of fields)
POOL_MIN_CAPACITY = 8192

#: Whether a tank that needs fields of a new shape class starts a fresh Taichi program first
#: (:func:`.runtime.restart`) when that loses nothing: no other tank is alive and every
#: Taichi field of the program is one of the pool's. Taichi's kernel cache key holds the
#: numbers of the fields a kernel reads, and only a new program numbers fields from zero
#: again, so without the restart a tank built after a tank of another shape class gets new
#: numbers and its kernels are compiled again (measured in the twenty-seventh round: the
#: first ``icetank bench --sweep 4000,16000,64000`` compiled for 18 min with the default
#: kernels although both sizes had been compiled by single-size runs). With it, such a tank
#: finds the kernels that a fresh process compiled for it. The pool's released pairs of other
#: classes are freed by the restart. Set to False to keep them instead.
FRESH_PROGRAM_FOR_NEW_SHAPES = True

# this program's pairs out of the pool (alive tanks) and the field trees the pool made
# (and how many fresh programs the pool has started in this process)
_LIVE: dict = {"generation": None, "pairs": 0, "trees": 0, "restarts": 0}


def _live() -> dict:
    if _LIVE["generation"] != runtime_token():  # a new program: nothing of ours in it
        _LIVE.update(generation=runtime_token(), pairs=0, trees=0)
    return _LIVE


def _tree_count() -> int:
    return int(ti.lang.impl.get_runtime().prog.get_snode_tree_size())


def _restart_loses_nothing() -> bool:
    """True when a fresh Taichi program would free only pooled (released) pairs: the pool made
    fields in this program, no tank holds a pair, and no other field exists (every field
    tree is the pool's, and no field waits to be placed in one)."""
    live = _live()
    if live["trees"] == 0:
        return False  # nothing of ours to renumber (or only other code's fields)
    if live["pairs"] > 0:
        import gc

        gc.collect()  # a tank that is unreachable but held in a reference cycle
        if live["pairs"] > 0:
            return False
    return _tree_count() == live["trees"] and bool(ti.lang.impl._root_fb.empty)


def _acquire(key, make):
    """A (Model, State) pair for ``key`` (whose first entry is the runtime token): a released
    one from the pool, else new fields (in a fresh program if
    :data:`FRESH_PROGRAM_FOR_NEW_SHAPES` and that loses nothing). Returns (key, pair); the key
    changes with the program."""
    free = _POOL.get(key)
    if free:
        _live()["pairs"] += 1
        return key, free.pop()
    if FRESH_PROGRAM_FOR_NEW_SHAPES and _restart_loses_nothing():
        _POOL.clear()
        runtime.restart()
        _LIVE["restarts"] += 1
        key = (runtime_token(),) + tuple(key[1:])
    trees = _tree_count()
    pair = make()
    ti.lang.impl.get_runtime().materialize()  # the new fields' tree, counted as the pool's
    live = _live()
    live["trees"] += _tree_count() - trees
    live["pairs"] += 1
    return key, pair


def _release(key, pair, token):
    if token.get("released"):
        return
    token["released"] = True
    if key[0] != runtime_token():
        return  # fields of an earlier program (freed with it)
    _live()["pairs"] -= 1
    _POOL.setdefault(key, []).append(pair)


def _hull_face_order(normals: np.ndarray, cap: int) -> np.ndarray:
    """The order in which :func:`.solver.narrowphase.hull_near` visits the hull's faces
    (plan normals ``normals``, (kh, 2), {b}): for each of the 8 compass directions the face
    whose normal is nearest it (first those along and across the hull), then every other
    face in index order; padded with 0 to ``cap`` entries. Any order gives the same
    results; this one rules out a floe away from the hull in one or two faces."""
    kh = normals.shape[0]
    order: list[int] = []
    for ang in np.deg2rad([0.0, 180.0, 90.0, -90.0, 45.0, 135.0, -45.0, -135.0]):
        k = int(np.argmax(normals @ np.array([np.cos(ang), np.sin(ang)])))
        if k not in order:
            order.append(k)
    order += [k for k in range(kh) if k not in order]
    out = np.zeros(cap, dtype=np.int32)
    out[:kh] = order
    return out


def _bucket(n: int, lo: int = 64) -> int:
    return max(lo, 1 << (int(n) - 1).bit_length())


def _check_polygons(v: np.ndarray, nv: np.ndarray) -> None:
    """The floe polygon contract the solver relies on: ``3 <= n_vertices <= M``, finite,
    counter-clockwise and convex, about the centroid (the origin strictly inside; the
    separating-axis test bounds a polygon's vertices by its reference point). Raises
    ValueError naming the first floe that breaks it."""
    if v.ndim != 3 or v.shape[-1] != 2 or nv.shape != v.shape[:1]:
        raise ValueError(f"field.vertices has shape {v.shape} and field.n_vertices "
                         f"{nv.shape}: expected (N, M, 2) and (N,)")
    if v.shape[0] == 0:
        return
    M = v.shape[1]
    bad = np.flatnonzero((nv < 3) | (nv > M))
    if bad.size:
        raise ValueError(f"floe {bad[0]}: n_vertices = {nv[bad[0]]}, allowed [3, {M}]")
    bad = np.flatnonzero(~np.isfinite(v).all(axis=(1, 2)))
    if bad.size:
        raise ValueError(f"floe {bad[0]}: vertices must be finite")
    live = np.arange(M)[None, :] < nv[:, None]
    nrm = edge_normals(v, nv)  # outward unit normals of the edges k -> k + 1 (0: no edge)
    edge = live & (np.abs(nrm).sum(axis=-1) > 0.0)  # live edges of nonzero length
    off = (nrm * v).sum(axis=-1)  # n_k . p_k: the origin's distance inside edge k's line
    # every live vertex on the inner side of every edge line: counter-clockwise and convex
    out = np.einsum("nek,njk->nej", nrm, v) - off[..., None]
    scale = np.maximum(np.abs(v).max(axis=(1, 2)), 1e-300)[:, None, None]
    bad = np.flatnonzero((edge[..., None] & live[:, None, :] & (out > 1e-9 * scale))
                         .any(axis=(1, 2)))
    if bad.size:
        raise ValueError(f"floe {bad[0]}: the polygon must be counter-clockwise and convex")
    bad = np.flatnonzero((edge & (off <= 0.0)).any(axis=1))
    if bad.size:
        raise ValueError(f"floe {bad[0]}: the vertices must be about the floe's centroid (the "
                         f"origin inside the polygon); the least distance of the origin "
                         f"inside an edge is {off[bad[0]][edge[bad[0]]].min():.3g} m")


def _walk_order(pos: np.ndarray, cell: float, ncx: int, ncy: int, width: float,
                grid_cols: bool) -> np.ndarray:
    """Floe indices in the order of the solver's walk: by grid cell, line by line
    (:func:`.solver.layout.cell_index`: lines along the shorter side), in index order within a
    cell. The cells are those of :func:`.solver.broadphase.cell_of` (origin ``(0, -W)``)."""
    cx = np.clip(np.floor(pos[:, 0] / cell), 0, ncx - 1).astype(np.int64)
    cy = np.clip(np.floor((pos[:, 1] + width) / cell), 0, ncy - 1).astype(np.int64)
    key = cx * ncy + cy if grid_cols else cy * ncx + cx
    return np.argsort(key, kind="stable")


def _plane_gradient(th) -> np.ndarray:
    """Height gradient of a mid-plane tilted by the rotation vector ``(th_x, th_y)``."""
    a = math.hypot(float(th[0]), float(th[1]))
    if a == 0.0:
        return np.zeros(2)
    kx, ky = th[0] / a, th[1] / a
    c, sn = math.cos(a), math.sin(a)
    nz = c
    return -np.array([ky * sn, -kx * sn]) / nz


def _R(psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s], [s, c]])


class IceTank:
    """The numerical ice tank (floes, walls, water, vessel) on Taichi.

    Parameters
    ----------
    field : IceField-like
        ``vertices (N, M, 2)`` floe-local CCW convex polygons about the centroids,
        ``n_vertices (N,)``, ``position_t (N, 2)``, ``angle (N,)``, ``thickness``.
    hull : HullGeometry-like or None
        ``vertices_b (K, 2)`` CCW convex waterline in {b}, ``edge_normal_3d (K, 3)``.
        None: no vessel.
    tank, ice, friction, water, vessel, solver : parameter dataclasses (:mod:`.params`).
    """

    def __init__(self, field, hull=None, *, tank: TankParams, ice: IceParams | None = None,
                 friction: FrictionParams | None = None, water: WaterParams | None = None,
                 vessel: VesselParams | None = None, solver: SolverParams | None = None):
        _require()
        self.tank_params = tank
        self.ice = ice or IceParams()
        self.friction = friction or FrictionParams()
        self.water = water or WaterParams()
        self.vessel = vessel or VesselParams()
        self.solver = solver or SolverParams()
        if self.ice.density >= self.water.density:
            raise ValueError(f"ice.density={self.ice.density} must be < water.density="
                             f"{self.water.density} (floating ice)")
        v = np.asarray(field.vertices, dtype=np.float64)
        nv = np.asarray(field.n_vertices, dtype=np.int32)
        n0 = v.shape[0]  # 0 is open water (a calm-water resistance run)
        _check_polygons(v, nv)
        self.thickness = float(self.ice.thickness if self.ice.thickness is not None
                               else field.thickness)
        self.draft = self.thickness * self.ice.density / self.water.density
        S = self.solver
        if S.scheme == "gauss-seidel" and runtime.arch() == "gpu":
            raise ValueError("solver.scheme='gauss-seidel' on the GPU: the Gauss-Seidel passes "
                             "need the one-thread or pipelined CPU path (scheme = 'jacobi' "
                             "runs on the GPU)")
        #: most live floes (breaking stops here): capacity_factor * N0, in powers of two
        self.max_floes = _bucket(int(math.ceil(S.capacity_factor * n0)))
        cap = max(self.max_floes, POOL_MIN_CAPACITY)  # field rows (body ``cap`` is the hull)
        self.capacity = cap
        mv = v.shape[1]
        self._mv = mv
        mass, inertia, area, radius, k_rot = self._floe_props(v, nv)
        # the model's vertex slots come in buckets too (rows past a floe's count repeat its
        # last vertex, the field convention), so fields of 4-gons and of 8-gons share kernels
        mv_cap = _bucket(mv, 8)
        if mv_cap > mv:
            v = np.concatenate([v, np.repeat(v[:, -1:], mv_cap - mv, axis=1)], axis=1)
        self._max_radius = float(radius.max()) if n0 else 0.5
        # hull
        self.has_hull = hull is not None
        if self.has_hull:
            hv = np.asarray(hull.vertices_b, dtype=np.float64)
            hn3 = np.asarray(hull.edge_normal_3d, dtype=np.float64)
            self.hull = hull
            self.hull_draught = float(getattr(hull, "draught", 0.0) or 1.0e3)
        else:
            hv = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
            hn3 = np.concatenate([edge_normals(hv[None], np.array([4]))[0], np.zeros((4, 1))], 1)
            self.hull = None
            self.hull_draught = 1.0
        kh = hv.shape[0]
        hull_r = float(np.hypot(hv[:, 0], hv[:, 1]).max())
        # grid: cell >= the largest bounding diameter (+ margin) so 3x3 cells find all pairs
        L, W = tank.length, tank.width
        ncx, ncy, cell = grid_shape(L, W, 2.0 * self._max_radius + S.contact_margin
                                    + S.neighbor_skin)
        self._cell = cell
        kh_cap = _bucket(kh, 32)
        cells_cap = _bucket(ncx * ncy, 16384)
        # the grid's lines run along the shorter side (solver.layout.cell_index)
        grid_cols = ncx >= ncy
        # the floes are stored in the order the solver walks them (cell by cell, line by
        # line of the grid), so that its phases read every per-floe array as a stream; the
        # API speaks the field's order (_user: stored index -> the caller's index)
        pos0 = np.asarray(field.position_t, dtype=np.float64).reshape(n0, 2)
        order = _walk_order(pos0, cell, ncx, ncy, W, grid_cols)
        v, nv, mass, inertia, area, radius, k_rot = (
            a[order] for a in (v, nv, mass, inertia, area, radius, k_rot))
        pos0 = pos0[order]
        angle0 = np.asarray(field.angle, dtype=np.float64).reshape(n0)[order]
        self._user = np.arange(cap + 1)
        self._user[:n0] = order
        lines_cap = _bucket(ncy if not grid_cols else ncx, 128)
        key = (runtime_token(), cap, mv_cap, kh_cap, cells_cap, lines_cap,
               S.max_contacts_per_floe, S.max_splits_per_step, S.max_pairs_per_floe)

        def make():
            mm = Model(cap, mv_cap, kh_cap, cells_cap, lines_cap)
            ss = State(mm, S.max_contacts_per_floe, S.max_splits_per_step,
                       S.max_pairs_per_floe)
            return mm, ss

        key, (m, s) = _acquire(key, make)
        self._pool_key = key  # (runtime token, field shapes)
        m.gi[K.NCX] = ncx
        m.gi[K.NCY] = ncy
        m.gi[K.GRID_COLS] = 1 if grid_cols else 0
        m.ncells_f[None] = ncx * ncy
        s.dispmax[None] = 0.0
        s.pcn.fill(0)
        self.m, self.s = m, s
        self._token = {"released": False}
        self._finalizer = weakref.finalize(self, _release, key, (m, s), self._token)
        # ---- fill the model ----
        def pad(a, fill=0.0):
            out = np.full((cap,) + a.shape[1:], fill, dtype=a.dtype)
            out[:n0] = a
            return out

        m.verts.from_numpy(pad(v))
        m.nrm.from_numpy(pad(edge_normals(v, nv)))
        m.nv.from_numpy(pad(nv, 3))
        m.mass.from_numpy(pad(mass, 1.0))
        m.inv_m.from_numpy(pad(1.0 / mass, 0.0))
        m.inertia.from_numpy(pad(inertia, 1.0))
        m.inv_i.from_numpy(pad(1.0 / inertia, 0.0))
        m.area.from_numpy(pad(area))
        m.radius.from_numpy(pad(radius))
        m.k_rot.from_numpy(pad(k_rot))
        ih, c_heave, c_tilt, k_tilt = self._floe_vertical(v, nv)
        m.inertia_h.from_numpy(pad(ih, 1.0))
        m.inv_ih.from_numpy(pad(1.0 / ih, 0.0))
        m.c_heave.from_numpy(pad(c_heave))
        m.c_tilt.from_numpy(pad(c_tilt))
        m.k_tilt.from_numpy(pad(k_tilt))
        self.bending_capacity = self._bending_capacity()
        m.break_cap.from_numpy(pad(self._floe_break_cap(area), math.inf))
        hvp = np.zeros((kh_cap, 2))
        hvp[:kh] = hv
        hnp = np.zeros((kh_cap, 2))
        hnp[:kh] = edge_normals(hv[None], np.array([kh]))[0]
        hn3p = np.zeros((kh_cap, 3))
        hn3p[:kh] = hn3
        m.hull_v.from_numpy(hvp)
        m.hull_n.from_numpy(hnp)
        m.hull_n3.from_numpy(hn3p)
        cdp = np.zeros((kh_cap, 2))
        cdp[:kh] = hull_corners(hv, hn3)
        m.hull_cd.from_numpy(cdp)
        m.hull_ord.from_numpy(_hull_face_order(hnp[:kh], kh_cap))
        prm = np.zeros(K.N_PRM)
        fr = self.friction
        prm[K.DT] = S.dt
        prm[K.RHO_W] = self.water.density
        prm[K.DRAFT] = self.draft
        prm[K.C_LIN] = self.water.linear_form_drag
        prm[K.C_SKIN] = self.water.skin_friction
        prm[K.CUR_X], prm[K.CUR_Y] = self.water.current
        prm[K.MUS_II], prm[K.MUD_II] = fr.ice_ice.static, fr.ice_ice.dynamic
        prm[K.MUS_IW], prm[K.MUD_IW] = fr.ice_wall.static, fr.ice_wall.dynamic
        prm[K.MUS_IV], prm[K.MUD_IV] = fr.ice_vessel.static, fr.ice_vessel.dynamic
        prm[K.REST] = self.ice.restitution
        prm[K.REST_THR] = S.restitution_threshold
        prm[K.SIG_C] = self.ice.compressive_strength
        prm[K.THICK] = self.thickness
        prm[K.TANK_L], prm[K.TANK_W] = L, W
        prm[K.CELL] = cell
        prm[K.GRID_X0], prm[K.GRID_Y0] = 0.0, -W
        prm[K.MARGIN] = S.contact_margin
        prm[K.SKIN] = S.neighbor_skin
        prm[K.SLOP] = S.slop
        prm[K.BETA] = S.position_correction
        prm[K.HULL_R] = hull_r
        prm[K.VM1:K.VM3 + 1] = self.vessel.mass
        prm[K.VD1:K.VD3 + 1] = self.vessel.damping
        prm[K.MAX_SPEED] = S.max_speed
        prm[K.GRAV] = self.water.gravity
        prm[K.Z_EQ] = 0.5 * self.thickness - self.draft
        prm[K.HULL_D] = self.hull_draught
        prm[K.HEAVE_ZETA] = self.water.heave_damping_ratio
        prm[K.TILT_ZETA] = self.water.tilt_damping_ratio
        prm[K.C_VERT] = self.water.vertical_drag
        prm[K.BREAK_TAU] = S.breaking_load_time
        prm[K.MAX_TILT] = math.radians(S.max_tilt_deg)
        prm[K.SLEEP_TOL] = VERTICAL_SLEEP_TOL
        prm[K.SOLVE_TOL] = S.tolerance
        m.prm.from_numpy(prm)
        m.gi[K.KH] = kh
        m.gi[K.HAS_HULL] = 1 if self.has_hull else 0
        m.gi[K.SKIP_STILL] = 1
        m.gi[K.VERTICAL] = 1 if S.vertical else 0
        # Gauss-Seidel passes work in the buffer the integration reads (see layout)
        m.gi[K.GAUSS_SEIDEL] = K.gauss_seidel_slot(S.scheme, S.iterations)
        K.k_mobilities(m, n0)  # from the inverse masses and gi[VERTICAL] above
        # ---- fill the state ----
        NB = cap + 1
        x = np.zeros((NB, 2))
        x[:n0] = pos0
        x[cap] = (-1.0e3, -1.0e3) if not self.has_hull else (0.0, 0.0)
        s.x.from_numpy(x)
        psi = np.zeros(NB)
        psi[:n0] = angle0
        s.psi.from_numpy(psi)
        for f in (s.v, s.v0, s.f_ext):
            f.from_numpy(np.zeros((NB, 2)))
        for f in (s.w, s.w0, s.t_ext, s.z, s.vz, s.fbend):
            f.from_numpy(np.zeros(NB))
        for f in (s.th, s.wh):
            f.from_numpy(np.zeros((NB, 2)))
        s.si.from_numpy(np.zeros(K.N_SI, dtype=np.int32))
        # (the fields may come from the pool: clear what the still-floe skips rely on)
        s.P.fill(0)
        s.duo.fill(0)  # the pipelined step's slots, host knobs (DU_FIX, DU_SOLO) included
        s.ninc.fill(0)
        s.still.fill(0)
        s.dacc.fill(0.0)
        s.racc.fill(0.0)
        s.si[K.N_LIVE] = n0
        s.si[K.MODE] = K.MODE_TOWING
        s.si[K.N_REBUILD] = 1
        K.k_clear_cells(m, s)
        self.t = 0.0
        self.step_count = 0
        self.mode = "towing"
        self._tau_b = np.zeros(3)
        self._tow_t = np.zeros(3)
        self.break_events: list[BreakEvent] = []
        self.skipped_splits = 0
        self.profile = False
        #: with ``solver.cpu_pipeline_auto`` on the pipelined execution: which step kernel
        #: each launch uses (None: the execution's own)
        self.path_chooser = (PathChooser() if self.solver.cpu_pipeline_auto
                             and self.execution == "cpu-pipelined" else None)
        #: process breaking flags after every step (tests switch it off to split by hand)
        self.auto_break = True
        self.phase_s = {"broadphase": 0.0, "narrowphase": 0.0, "solve": 0.0,
                        "integrate": 0.0, "breaking": 0.0}
        self.reset_vessel(np.array([-1.0e3, -1.0e3, 0.0]) if not self.has_hull
                          else np.array([L / 2, -W / 2, 0.0]), np.zeros(3), mode="towing")

    def close(self) -> None:
        """Release the Taichi fields to the pool for re-use (the tank is unusable after)."""
        self._finalizer()

    # ------------------------------------------------------------------ helpers
    def _floe_props(self, v, nv):
        return floe_mass_properties(v, nv, self.thickness, self.ice.density,
                                    self.water.density, self.water.angular_form_drag,
                                    self.water.skin_friction)

    def _floe_vertical(self, v, nv):
        w = self.water
        return floe_vertical_properties(v, nv, self.thickness, self.ice.density, w.density,
                                        w.gravity, w.heave_damping_ratio,
                                        w.tilt_damping_ratio, w.vertical_drag)

    def _floe_break_cap(self, area) -> np.ndarray:
        """Per-floe bending capacity (N): the wedge capacity times the finite-floe factor
        for the floe's equivalent diameter (:func:`taichi_ice.breaking.finite_floe_factors`;
        cached on the diameter rounded to 1 mm)."""
        area = np.asarray(area, dtype=float)
        if not math.isfinite(self.bending_capacity):
            return np.full(area.shape, math.inf)
        from . import breaking

        ice = self.ice
        lc = breaking.characteristic_length(ice.elastic_modulus, self.thickness,
                                            ice.poisson_ratio, self.water.density,
                                            self.water.gravity)
        d = np.round(np.sqrt(4.0 * area / math.pi), 3)
        out = np.empty(area.shape)
        cache = self._factor_cache = getattr(self, "_factor_cache", {})
        for i, di in enumerate(d):
            f = cache.get(di)
            if f is None:
                f = cache[di] = breaking.finite_floe_factors(max(float(di), 1e-3), lc)[0]
            out[i] = self.bending_capacity * f
        return out

    def _bending_capacity(self) -> float:
        """Vertical load (N) at which a floe fails in bending (from :mod:`.breaking`)."""
        if not self.solver.breaking or self.ice.flexural_strength >= 1.0e11:
            return math.inf
        from . import breaking

        ice = self.ice
        return float(breaking.bending_capacity(ice.flexural_strength, self.thickness,
                                               ice.elastic_modulus, ice.poisson_ratio,
                                               self.water.density))

    @property
    def n_floes(self) -> int:
        """Live floes."""
        return int(self.s.si[K.N_LIVE])

    def _to_user(self, a: np.ndarray) -> np.ndarray:
        """A per-floe array of the live floes in stored order -> the caller's order (the
        field's order; floes made by breaking follow, in the order they were made)."""
        n = self.n_floes
        out = np.empty_like(a[:n])
        out[self._user[:n]] = a[:n]
        return out

    def _from_user(self, a: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`_to_user`."""
        return np.asarray(a)[self._user[:self.n_floes]]

    # ------------------------------------------------------------------ vessel
    def reset_vessel(self, eta_t, nu_b=(0.0, 0.0, 0.0), mode: str = "towing", *,
                     tau_b=None) -> None:
        """Place the vessel and choose the simulation mode.

        Parameters
        ----------
        eta_t : (3,) pose in {t} [m, m, rad] (vessel reference point, heading)
        nu_b : (3,) velocity in {b} [m/s, m/s, rad/s]
        mode : "towing" (carriage prescribes the velocity; kinematic for the ice),
            "free_running" (constant tau_b), "dp" (tau_b given at every advance)
        tau_b : (3,) body force/moment [N, N, N m] for free running (default zero)
        """
        if mode not in VESSEL_MODES:
            raise ValueError(f"mode={mode!r}: allowed {VESSEL_MODES}")
        eta = np.asarray(eta_t, dtype=np.float64).reshape(3)
        nu = np.asarray(nu_b, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu))):
            raise ValueError("reset_vessel: eta_t and nu_b must be finite")
        H = self.s.hull_index
        self.mode = mode
        self.s.x[H] = eta[:2]
        self.s.psi[H] = eta[2]
        vt = _R(eta[2]) @ nu[:2]
        self.s.v[H] = vt
        self.s.w[H] = nu[2]
        self._tow_t = np.array([vt[0], vt[1], nu[2]])
        self._tau_b = np.zeros(3) if tau_b is None else np.asarray(tau_b, float).reshape(3)
        self.s.si[K.MODE] = K.MODE_TOWING if mode == "towing" else K.MODE_DYNAMIC
        for q in range(3):
            self.s.hacc[K.H_NUPREV + q] = nu[q]

    # ------------------------------------------------------------------ floes
    def set_floe_velocity(self, velocity_t, omega=None) -> None:
        """Set the velocities of the live floes: velocity_t (N, 2) m/s in {t}, omega (N,)."""
        n = self.n_floes
        vt = np.asarray(velocity_t, dtype=np.float64).reshape(n, 2)
        if not np.all(np.isfinite(vt)):
            raise ValueError("velocity_t must be finite")
        v = self.s.v.to_numpy()
        v[:n] = self._from_user(vt)
        self.s.v.from_numpy(v)
        if omega is not None:
            w = self.s.w.to_numpy()
            w[:n] = self._from_user(np.asarray(omega, dtype=np.float64).reshape(n))
            self.s.w.from_numpy(w)

    def set_floe_vertical(self, heave=None, tilt=None, heave_rate=None, tilt_rate=None) -> None:
        """Set the vertical state of the live floes: heave (N,) m above the equilibrium height,
        tilt (N, 2) rad (rotation vector about the x and y axes of {t}), heave_rate (N,) m/s,
        tilt_rate (N, 2) rad/s. Values left None are kept."""
        n = self.n_floes
        s = self.s
        for name, val, fld, shp in (("heave", heave, s.z, (n,)), ("tilt", tilt, s.th, (n, 2)),
                                    ("heave_rate", heave_rate, s.vz, (n,)),
                                    ("tilt_rate", tilt_rate, s.wh, (n, 2))):
            if val is None:
                continue
            arr = np.asarray(val, dtype=np.float64).reshape(shp)
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite")
            if name == "tilt" and np.any(np.hypot(arr[:, 0], arr[:, 1])
                                         > math.radians(self.solver.max_tilt_deg)):
                raise ValueError(f"tilt: |tilt| must be <= solver.max_tilt_deg = "
                                 f"{self.solver.max_tilt_deg} deg")
            cur = fld.to_numpy()
            cur[:n] = self._from_user(arr)
            fld.from_numpy(cur)
        s.still.fill(0)

    def set_floe_force(self, force_t, torque=None) -> None:
        """Constant external load on the live floes: force_t (N, 2) N in {t}, torque (N,) N m.

        (Test and scenario hook; the water loads are computed separately.)"""
        n = self.n_floes
        f = np.zeros((self.capacity + 1, 2))
        f[:n] = self._from_user(np.asarray(force_t, dtype=np.float64).reshape(n, 2))
        self.s.f_ext.from_numpy(f)
        t = np.zeros(self.capacity + 1)
        if torque is not None:
            t[:n] = self._from_user(np.asarray(torque, dtype=np.float64).reshape(n))
        self.s.t_ext.from_numpy(t)

    def snapshot(self) -> dict:
        """Live floes as numpy arrays: position_t (N, 2), angle (N,), velocity_t (N, 2),
        omega (N,), heave (N,: centroid height above its equilibrium height, m), roll and
        pitch (N,: the tilt rotation vector's components about the x and y axes of {t}, rad),
        heave_rate (N,), tilt_rate (N, 2), n_vertices (N,), vertices_local (N, M, 2), area
        (N,), mass (N,); and the vessel pose ``vessel_eta_t`` (3,)."""
        n = self.n_floes
        H = self.s.hull_index
        x = self.s.x.to_numpy()
        psi = self.s.psi.to_numpy()
        v = self.s.v.to_numpy()
        w = self.s.w.to_numpy()
        u = self._to_user
        th = u(self.s.th.to_numpy()[:n].astype(np.float64))
        return dict(
            t=self.t,
            heave=u(self.s.z.to_numpy()[:n].astype(np.float64)),
            roll=th[:, 0].copy(), pitch=th[:, 1].copy(),
            heave_rate=u(self.s.vz.to_numpy()[:n].astype(np.float64)),
            tilt_rate=u(self.s.wh.to_numpy()[:n].astype(np.float64)),
            position_t=u(x[:n].astype(np.float64)), angle=u(psi[:n].astype(np.float64)),
            velocity_t=u(v[:n].astype(np.float64)), omega=u(w[:n].astype(np.float64)),
            n_vertices=u(self.m.nv.to_numpy()[:n]),
            vertices_local=u(self.m.verts.to_numpy()[:n, :self._mv].astype(np.float64)),
            area=u(self.m.area.to_numpy()[:n].astype(np.float64)),
            mass=u(self.m.mass.to_numpy()[:n].astype(np.float64)),
            vessel_eta_t=np.array([x[H, 0], x[H, 1], psi[H]], dtype=np.float64),
            vessel_velocity_t=np.array([v[H, 0], v[H, 1], w[H]], dtype=np.float64),
        )

    def _record_index(self):
        """The last step's contact records: each one's owner (stored numbering) and its index
        in the flat record arrays (floe a's are cbase[a] .. cbase[a] + cn[a] - 1)."""
        n = self.n_floes
        cn = self.s.cn.to_numpy()[:n].astype(np.int64)
        base = self.s.cbase.to_numpy()[:n].astype(np.int64)
        a = np.repeat(np.arange(n), cn)
        first = np.repeat(np.cumsum(cn) - cn, cn)
        return a, np.repeat(base, cn) + (np.arange(a.size) - first)

    def contacts(self) -> dict:
        """Contacts of the last step (diagnostics): owner a, other b (-1 wall, capacity =
        hull), 3-D unit normal (from b to a), 3-D point ({t}, m), separation (m), normal
        impulse, the two friction impulses (N s: along the horizontal tangent and along
        ``n x t1``), crushing cap (N s)."""
        a, idx = self._record_index()
        # in the caller's floe numbering (a wall is -1, the vessel ``capacity``), by owner
        b = self.s.cb.to_numpy()[idx].astype(np.int64)
        a = self._user[a]
        b = np.where(b >= 0, self._user[np.maximum(b, 0)], b)
        by = np.argsort(a, kind="stable")
        a, b, idx = a[by], b[by], idx[by]
        rec = self.s.cf.to_numpy()[idx]
        imp = self.s.ci.to_numpy()[idx]
        return dict(a=a, b=b, normal=rec[:, [K.NX, K.NY, K.NZ]],
                    point=rec[:, [K.PX, K.PY, K.PZ]], separation=rec[:, K.SEP],
                    impulse_n=imp[:, K.LN], impulse_t=imp[:, [K.LT, K.LT2]],
                    cap=rec[:, K.CAP])

    # ------------------------------------------------------------------ stepping
    @property
    def execution(self) -> str:
        """How a step runs: ``"gpu"``, ``"cpu-threaded"`` (``solver.cpu_parallel``),
        ``"cpu-pipelined"`` (``solver.cpu_pipeline``, with two threads or more: whole periods
        in one launch on two threads; with ``solver.cpu_pipeline_auto`` each launch on the
        path :attr:`path_chooser` picks) or ``"cpu-serial"`` (whole periods in one launch on
        one thread)."""
        if runtime.arch() == "gpu":
            return "gpu"
        if self.solver.cpu_parallel:
            return "cpu-threaded"
        if self.solver.cpu_pipeline and runtime.cpu_threads() >= 2:
            return "cpu-pipelined"
        return "cpu-serial"

    def _break_after_step(self) -> bool:
        return math.isfinite(self.bending_capacity) and self.auto_break

    def _timed_breaks(self) -> None:
        tb = time.perf_counter()
        self._process_breaks()
        self.phase_s["breaking"] += time.perf_counter() - tb

    def _after_steps(self, n: int) -> None:
        self.step_count += n
        self.t = self.step_count * self.solver.dt
        if self._break_after_step():
            self._timed_breaks()

    def step(self) -> None:
        """One dt step (all phases)."""
        it = self.solver.iterations
        serial = self.execution in ("cpu-serial", "cpu-pipelined")
        if self.profile:
            t0 = time.perf_counter()
            K.k_broadphase(self.m, self.s, serial)
            ti.sync()
            t1 = time.perf_counter()
            K.k_narrowphase(self.m, self.s, serial)
            ti.sync()
            t2 = time.perf_counter()
            if serial:
                K.k_solve_all(self.m, self.s, it)
            else:
                for it0 in range(0, it, K.SOLVE_CHUNK):
                    K.k_solve(self.m, self.s, it0, min(K.SOLVE_CHUNK, it - it0), serial)
            ti.sync()
            t3 = time.perf_counter()
            K.k_integrate(self.m, self.s, it % 2, serial)
            ti.sync()
            t4 = time.perf_counter()
            ph = self.phase_s
            ph["broadphase"] += t1 - t0
            ph["narrowphase"] += t2 - t1
            ph["solve"] += t3 - t2
            ph["integrate"] += t4 - t3
        elif self.execution == "cpu-pipelined":
            K.k_advance_duo(self.m, self.s, 1, it, 0, *self._share())
        elif serial:
            K.k_advance_serial(self.m, self.s, 1, it, 0)
        else:
            K.k_step(self.m, self.s, it)
        self._after_steps(1)

    @staticmethod
    def _share() -> tuple:
        """The pipelined step's pass sharing (:data:`.solver.step.SHARE_BATCH`,
        :data:`.solver.step.SHARE_ORDER`), read at each launch so that benchmarks can set
        them on :mod:`taichi_ice.kernels` without a recompilation."""
        return int(K.SHARE_BATCH), int(K.SHARE_ORDER)

    def _run_steps(self, n_steps: int) -> None:
        """``n_steps`` steps; on the serial path in launches of up to :data:`SERIAL_CHUNK`
        steps, each ending early after a step that flags a floe for breaking."""
        ex = self.execution
        if self.profile or ex not in ("cpu-serial", "cpu-pipelined"):
            for _ in range(n_steps):
                self.step()
            return
        pipe = ex == "cpu-pipelined"
        chooser = self.path_chooser
        share = self._share()
        it = self.solver.iterations
        left = n_steps
        while left > 0:
            stop = self._break_after_step()
            args = (self.m, self.s, min(left, SERIAL_CHUNK), it, 1 if stop else 0)
            duo = pipe
            if chooser is not None:
                path = chooser.next_path()
                duo = path == PIPELINED
                tl = time.perf_counter()
            if duo:
                ret = int(K.k_advance_duo(*args, *share))
            else:
                ret = int(K.k_advance_serial(*args))
            done, flagged = divmod(ret, 2)
            if chooser is not None:
                chooser.record(path, time.perf_counter() - tl, done)
            left -= done
            self.step_count += done
            self.t = self.step_count * self.solver.dt
            if stop and flagged:
                self._timed_breaks()

    def advance(self, duration: float, tau_b=None, towing_velocity_t=None) -> AdvanceResult:
        """Advance by ``duration`` (an integer number of dt steps) and report the period.

        Parameters
        ----------
        duration : s; must be a whole number of ``solver.dt`` (to 1e-9 relative)
        tau_b : (3,) body force/moment on the vessel [N, N, N m] in {b} (dp mode; in free
            running it replaces the constant one if given). Ignored in towing.
        towing_velocity_t : (3,) carriage velocity [x_dot, y_dot, psi_dot] in {t} (towing);
            default: keep the current one.

        Raises
        ------
        SolverDivergedError
            If a velocity is NaN or faster than ``solver.max_speed`` at the end of the period;
            ``err.t`` is the time. The tank state is the diverged one.
        """
        dt = self.solver.dt
        nst = duration / dt
        n_steps = int(round(nst))
        if n_steps < 1 or abs(nst - n_steps) > 1e-9 * max(1.0, nst):
            raise ValueError(f"duration={duration}: must be a positive whole number of "
                             f"dt={dt} steps")
        s = self.s
        if tau_b is not None:
            tb = np.asarray(tau_b, dtype=np.float64).reshape(3)
            if not np.all(np.isfinite(tb)):
                raise ValueError("tau_b must be finite")
            self._tau_b = tb
        if towing_velocity_t is not None:
            tv = np.asarray(towing_velocity_t, dtype=np.float64).reshape(3)
            if not np.all(np.isfinite(tv)):
                raise ValueError("towing_velocity_t must be finite")
            self._tow_t = tv
        tau = self._tau_b if self.mode != "towing" else np.zeros(3)
        K.k_begin_period(s, *(float(x) for x in tau), *(float(x) for x in self._tow_t))
        nb0 = len(self.break_events)
        t0 = time.perf_counter()
        self._run_steps(n_steps)
        ti.sync()
        wall = time.perf_counter() - t0
        rp = np.empty(K.N_REP, dtype=np.float64)
        K.k_report(self.m, s, self.execution != "gpu", rp)
        hacc = rp[K.R_HACC:K.R_HACC + K.N_HACC]
        si = rp[K.R_SI:K.R_SI + K.N_SI].astype(np.int64)
        sd = rp[K.R_SD:K.R_SD + K.N_SD]
        ns = max(hacc[K.H_NSTEP], 1.0)
        x = rp[K.R_X:K.R_Y + 1].copy()
        psi = float(rp[K.R_PSI])
        vt = rp[K.R_VX:K.R_VY + 1].copy()
        wt = float(rp[K.R_W])
        nu = np.concatenate([_R(psi).T @ vt, [wt]])
        if si[K.N_NAN] > 0 or not math.isfinite(sd[K.MAX_SPD]) or sd[K.MAX_SPD] > \
                self.solver.max_speed:
            raise SolverDivergedError(
                f"ice tank diverged by t={self.t:.4f} s: {int(si[K.N_NAN])} non-finite "
                f"velocities, max speed {sd[K.MAX_SPD]:.3g} m/s (limit "
                f"{self.solver.max_speed} m/s)", self.t)
        ev = self.break_events[nb0:]
        return AdvanceResult(
            t=self.t,
            eta_t=np.array([x[0], x[1], psi]),
            eta_t_dot=np.array([vt[0], vt[1], wt]),
            nu_b=nu,
            tau_ice_b=hacc[K.H_ICE:K.H_ICE + 3] / ns,
            tau_ice_b_max=hacc[K.H_ABS:K.H_ABS + 3].copy(),
            tau_hydro_b=hacc[K.H_HYD:K.H_HYD + 3] / ns,
            tau_carriage_b=hacc[K.H_CAR:K.H_CAR + 3] / ns,
            n_floes=int(si[K.N_LIVE]),
            splits=sum(1 for e in ev if e.status == "split"),
            crush_events=int(si[K.N_CRUSH]),
            max_penetration=max(float(sd[K.MAX_PEN]), 0.0),
            kinetic_energy_ice=float(rp[K.R_KE]),
            contact_overflow=int(si[K.N_OVERFLOW]),
            steps=n_steps,
            wall_s=wall,
            max_crush_ratio=float(sd[K.MAX_CRUSH]),
            break_events=list(ev),
            vertical_load_b=hacc[K.H_VERT:K.H_VERT + 3] / ns,
            ice_area_under_hull=float(hacc[K.H_UNDER] / ns),
            max_hull_penetration=max(float(sd[K.MAX_HULL_PEN]), 0.0),
        )

    def kinetic_energy(self) -> float:
        """Kinetic energy of the live floes, J."""
        return float(K.k_kinetic_energy(self.m, self.s))

    # ------------------------------------------------------------------ breaking
    def process_breaks(self) -> int:
        """Split the floes flagged in the last step (normally called by :meth:`step`).

        Returns the number of floes split."""
        n0 = len(self.break_events)
        self._process_breaks()
        return sum(1 for e in self.break_events[n0:] if e.status == "split")

    def pending_breaks(self) -> int:
        """Floes flagged for breaking in the last step and not processed yet."""
        return int(self.s.si[K.N_FLAG])

    def _process_breaks(self) -> None:
        s = self.s
        nflag = int(s.si[K.N_FLAG])
        if nflag == 0:
            return
        s.si[K.N_FLAG] = 0
        q = min(nflag, s.flag_id.shape[0])
        ids = s.flag_id.to_numpy()[:q]
        ff = s.flag_f.to_numpy()[:q].astype(np.float64)
        order = np.argsort(ids, kind="stable")  # deterministic processing order
        self.skipped_splits += nflag - q
        from . import breaking
        nlive = self.n_floes
        m = self.m
        mv = self._mv
        verts_all = m.verts.to_numpy()
        nv_all = m.nv.to_numpy()
        x_all = s.x.to_numpy()
        psi_all = s.psi.to_numpy()
        v_all = s.v.to_numpy()
        w_all = s.w.to_numpy()
        cap_all = m.break_cap.to_numpy()
        z_all = s.z.to_numpy()
        th_all = s.th.to_numpy()
        vz_all = s.vz.to_numpy()
        wh_all = s.wh.to_numpy()
        ice = self.ice
        for j in order:
            a = int(ids[j])
            fz = float(ff[j, K.FL_FZ])
            ev = BreakEvent(self.t, int(self._user[a]), fz, float(cap_all[a]), -1, "skipped")
            if nlive >= self.max_floes:
                ev.status = "capacity_full"
                self.skipped_splits += 1
                self.break_events.append(ev)
                continue
            dist = float(breaking.breaking_distance(ice.flexural_strength, self.thickness,
                                                    ice.elastic_modulus, ice.poisson_ratio,
                                                    self.water.density))
            pieces = breaking.split_floe(
                verts_all[a].astype(np.float64), int(nv_all[a]),
                x_all[a].astype(np.float64), float(psi_all[a]),
                v_all[a].astype(np.float64), float(w_all[a]), ice.density, self.thickness,
                ff[j, [K.FL_PX, K.FL_PY]], -ff[j, [K.FL_NX, K.FL_NY]], dist,
                min_area=ice.min_floe_area, max_aspect_ratio=ice.max_aspect_ratio,
                max_vertices=mv)
            if not pieces:
                ev.status = "rejected"
                self.break_events.append(ev)
                continue
            # the pieces keep the parent's tilt and vertical rates; each piece's centroid
            # sits on the parent's mid-plane
            grad = _plane_gradient(th_all[a])
            for pi, pc in enumerate(pieces[:2]):
                idx = a if pi == 0 else nlive
                dz = float(grad @ (np.asarray(pc.position_t, float) - x_all[a]))
                self._write_piece(idx, pc, (z_all[a] + dz, th_all[a][0], th_all[a][1],
                                            vz_all[a], wh_all[a][0], wh_all[a][1]))
            ev.child = nlive
            ev.status = "split"
            nlive += 1
            s.si[K.N_LIVE] = nlive
            s.si[K.N_REBUILD] = 1
            self.break_events.append(ev)

    def _write_piece(self, idx: int, pc, vertical=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)) -> None:
        mv = self.m.verts.shape[1]
        vl = np.asarray(pc.vertices_local, dtype=np.float64).reshape(-1, 2)
        nv = int(pc.n_vertices)
        vp = np.empty((mv, 2))
        vp[:nv] = vl[:nv]
        vp[nv:] = vl[nv - 1]
        nvv = np.array([nv], dtype=np.int32)
        mass, inertia, area, radius, k_rot = self._floe_props(vp[None], nvv)
        nrm = edge_normals(vp[None], nvv)[0]
        ih, c_heave, c_tilt, k_tilt = self._floe_vertical(vp[None], nvv)
        props = np.array([mass[0], 1.0 / mass[0], inertia[0], 1.0 / inertia[0], area[0],
                          radius[0], k_rot[0], self._floe_break_cap(area)[0], ih[0],
                          1.0 / ih[0], c_heave[0], c_tilt[0], k_tilt[0]])
        vel = np.asarray(pc.velocity_t, dtype=np.float64).reshape(2)
        pos = np.asarray(pc.position_t, dtype=np.float64).reshape(2)
        pose = np.array([pos[0], pos[1], float(pc.angle), vel[0], vel[1], float(pc.omega),
                         *(float(q) for q in vertical)])
        K.k_write_floe(self.m, self.s, idx, vp, nrm, nv, props, pose)
