"""Hull geometry for the numerical ice tank: a convex waterline polygon whose edges carry the
outward 3-D unit normal of the sloped hull surface (pure numpy; no Taichi).

Frames and units
----------------
Body frame {b}: origin at the vessel reference point, x forward, y to port, z up; metres.
``HullGeometry.polygon_t(eta_t)`` maps the waterline to the tank frame {t} with
``p_t = [x, y] + R(psi) p_b``.

Surface normal of an edge
-------------------------
Edge ``k`` runs from vertex ``k`` to vertex ``k + 1`` (CCW). With ``m`` its outward horizontal
unit normal and ``zeta`` the *slope of the hull surface from the vertical* (0 = wall-sided,
positive = flared: the surface overhangs the water and pushes ice down),

    n = (cos(zeta) m_x, cos(zeta) m_y, -sin(zeta)),      |n| = 1, n_z = -sin(zeta).

The section (frame) angle and the buttock (stem) angle of that surface follow as
``tan(beta) = tan(zeta) / |m_y|`` (angle from the vertical in a plane x = const) and
``tan(phi) = |m_x| / tan(zeta)`` (angle from the horizontal in a plane y = const). For a bow with
waterline entrance angle ``alpha`` (``|m_x| = sin(alpha)``) the second one is the normal-angle
relation of the ice-resistance formulas, ``tan(psi) = tan(phi) / sin(alpha)`` with
``psi = 90 deg - zeta`` the angle between the normal and the vertical (Lindqvist, G., 1989,
"A straightforward method for calculation of ice resistance of ships", POAC'89, Luleå;
also Riska, K., 2011, "Ship-ice interaction in ship design", EOLSS).

The drillship (Table 4 of Kjerstad & Skjetne)
---------------------------------------------
:func:`drillship_hull` builds the Arctic drillship (ADS) from its main particulars. Assumptions
(Table 4 gives no lines; these are ours):

* Longitudinal layout: the waterline ends forward at FP (``x_FP = Lpp - x_ref`` from the
  reference point) and extends ``LWL - Lpp`` = 0.54 m aft of AP. The reference point (the
  origin of {b}) is the centre of gravity, ``x_ref = 3.18 m`` forward of AP (Table 4), i.e.
  0.115 m forward of midship (``Lpp / 2 = 3.065 m``): the vessel model ``M = diag(m, m, I_z)``
  of eq. (28) holds about the CG (no ``m x_g`` coupling terms), so the ice load, the thruster
  positions of Table 5 and the tank's vessel dynamics all refer to that point.
* Waterline: stern run (transom of half-width ``transom_fraction * B/2``, parabolic run),
  parallel midbody, parabolic bow entrance ending in a point at the stem:
  half-breadth ``y = B/2 (1 - xi^2)`` over the entrance (xi = 0 at the shoulder, 1 at the stem),
  ``y = b_t + (B/2 - b_t)(1 - xi^2)`` over the run. The lengths follow from the waterplane
  coefficient ``C_WP = (1 + 2 C_B) / 3`` (Schneekluth & Bertram, 1998, "Ship Design for
  Efficiency and Economy", eq. 1.20 family; 0.833 for C_B = 0.75) with a run/entrance length
  ratio (default 1): solved in closed form on the *polygon* so its area is exactly
  ``C_WP L B``.
* Slopes: parallel midbody ``zeta = beta`` (frame angle at midship, 45 deg). At a bow edge
  with entrance angle ``alpha``: ``zeta = (1 - w) beta + w atan(sin(alpha) / tan(phi))`` with
  ``w`` = xi at the edge's midpoint (stem angle phi = 45 deg reached at the stem); the stern run
  does the same with a "stern angle" (buttock angle at the transom, default = stem angle).

File format (TOML, see ``data/hulls/ads.toml``)
-----------------------------------------------
Top-level keys: ``name`` (string), ``draught`` (m, > 0), optional ``description`` (string).
Table ``[waterline]``: ``x`` and ``y`` (arrays of K >= 3 floats, m, {b}); exactly one of
``slope_from_vertical_deg`` (K values, one per edge k -> k+1) or ``vertex_slope_from_vertical_deg``
(K values, one per vertex; an edge takes the mean of its two vertices). Slopes must lie in
[-85, 85] deg. The polygon is implicitly closed (a repeated first vertex at the end is dropped);
it must be strictly convex; a clockwise polygon is reordered to CCW (per-edge slopes move with
their edges). Unknown keys are errors. :func:`save_hull` writes this format.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "HullGeometry",
    "HullFileError",
    "drillship_hull",
    "load_hull",
    "save_hull",
    "edge_normals_from_slopes",
    "waterplane_coefficient_from_block",
    "SLOPE_LIMIT_DEG",
    "ADS_CG_FROM_AP",
]

#: Centre of gravity of the drillship forward of the aft perpendicular, m (Table 4); the
#: default origin of {b}
ADS_CG_FROM_AP = 3.18

#: Allowed |slope from vertical| of a hull edge, deg (near-horizontal surfaces excluded).
SLOPE_LIMIT_DEG = 85.0
#: Tolerance on |n| = 1 and on the alignment of n's horizontal part with the edge normal.
NORMAL_TOL = 1e-9


class HullFileError(ValueError):
    """A hull file is malformed; the message names the file, the key and the allowed range."""


def waterplane_coefficient_from_block(block_coefficient: float) -> float:
    """Waterplane coefficient ``C_WP = (1 + 2 C_B) / 3`` (Schneekluth & Bertram 1998), -."""
    return (1.0 + 2.0 * block_coefficient) / 3.0


def _edge_frame(vertices_b: np.ndarray):
    d = np.roll(vertices_b, -1, axis=0) - vertices_b
    length = np.hypot(d[:, 0], d[:, 1])
    m = np.stack([d[:, 1], -d[:, 0]], axis=1) / length[:, None]  # outward for CCW
    return d, length, m


def edge_normals_from_slopes(vertices_b: np.ndarray, slope_from_vertical: np.ndarray) -> np.ndarray:
    """Outward 3-D unit normals of the hull surface at each edge.

    Parameters
    ----------
    vertices_b : (K, 2) float
        CCW waterline polygon in {b}, m.
    slope_from_vertical : (K,) float
        Surface slope ``zeta`` from the vertical at edge k (vertex k -> k+1), rad; positive =
        flared (normal points down).

    Returns
    -------
    (K, 3) float
        ``n = (cos zeta m_x, cos zeta m_y, -sin zeta)`` with ``m`` the outward edge normal; z up.
    """
    _, _, m = _edge_frame(np.asarray(vertices_b, dtype=float))
    z = np.asarray(slope_from_vertical, dtype=float)
    return np.column_stack([np.cos(z) * m[:, 0], np.cos(z) * m[:, 1], -np.sin(z)])


def _signed_area(p: np.ndarray) -> float:
    q = p - p[0]
    return 0.5 * float(np.sum(q[:, 0] * np.roll(q[:, 1], -1) - q[:, 1] * np.roll(q[:, 0], -1)))


def _convexity_violation(p: np.ndarray) -> int | None:
    """Index of the first vertex where a CCW polygon does not turn strictly left, else None."""
    a = p - np.roll(p, 1, axis=0)
    b = np.roll(p, -1, axis=0) - p
    turn = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    scale = np.hypot(a[:, 0], a[:, 1]) * np.hypot(b[:, 0], b[:, 1])
    bad = np.nonzero(~(turn > 1e-12 * scale))[0]
    return int(bad[0]) if bad.size else None


@dataclass(frozen=True)
class HullGeometry:
    """Waterline polygon of a hull with the 3-D surface normal of each edge.

    Attributes
    ----------
    name : str
    vertices_b : (K, 2) float64
        Waterline polygon in {b} about the reference point (origin), m; x forward, CCW, convex.
    edge_normal_3d : (K, 3) float64
        Outward unit normal of the hull surface at edge k (vertices k -> k+1), z up. A flared
        surface has ``n_z < 0`` (pushes ice down); wall-sided: ``n_z = 0``.
    draught : float
        Draught at the design waterline, m.
    description : str
        Free text (provenance, assumptions).

    Raises
    ------
    ValueError
        On construction, if the polygon is not a strictly convex CCW polygon, or a normal is not
        unit, not outward, or steeper than :data:`SLOPE_LIMIT_DEG` from the vertical.
    """

    name: str
    vertices_b: np.ndarray
    edge_normal_3d: np.ndarray
    draught: float
    description: str = ""

    def __post_init__(self) -> None:
        v = np.array(self.vertices_b, dtype=np.float64)
        n = np.array(self.edge_normal_3d, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"hull {self.name!r}: vertices_b must be (K>=3, 2), got {v.shape}")
        if n.shape != (v.shape[0], 3):
            raise ValueError(
                f"hull {self.name!r}: edge_normal_3d must be ({v.shape[0]}, 3), got {n.shape}"
            )
        if not np.all(np.isfinite(v)) or not np.all(np.isfinite(n)):
            raise ValueError(f"hull {self.name!r}: non-finite vertices or normals")
        if _signed_area(v) <= 0:
            raise ValueError(f"hull {self.name!r}: waterline polygon must be CCW (area > 0)")
        bad = _convexity_violation(v)
        if bad is not None:
            raise ValueError(f"hull {self.name!r}: waterline not strictly convex at vertex {bad}")
        if np.max(np.abs(np.linalg.norm(n, axis=1) - 1.0)) > NORMAL_TOL:
            raise ValueError(f"hull {self.name!r}: edge normals must be unit vectors")
        _, _, m = _edge_frame(v)
        h = n[:, :2]
        hn = np.linalg.norm(h, axis=1)
        cos_lim = math.cos(math.radians(SLOPE_LIMIT_DEG))
        if np.any(hn < cos_lim - NORMAL_TOL):
            raise ValueError(
                f"hull {self.name!r}: an edge slope exceeds {SLOPE_LIMIT_DEG} deg from vertical"
            )
        if np.max(np.abs(h - hn[:, None] * m)) > 1e-7:
            raise ValueError(
                f"hull {self.name!r}: the horizontal part of each normal must point along the "
                "edge's outward normal"
            )
        if not self.draught > 0:
            raise ValueError(f"hull {self.name!r}: draught={self.draught} must be > 0 m")
        v.setflags(write=False)
        n.setflags(write=False)
        object.__setattr__(self, "vertices_b", v)
        object.__setattr__(self, "edge_normal_3d", n)
        object.__setattr__(self, "draught", float(self.draught))

    # ---- geometry helpers ---------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return int(self.vertices_b.shape[0])

    @property
    def area(self) -> float:
        """Waterplane area, m^2."""
        return _signed_area(self.vertices_b)

    @property
    def length(self) -> float:
        """Waterline length (x extent), m."""
        return float(np.ptp(self.vertices_b[:, 0]))

    @property
    def beam(self) -> float:
        """Waterline beam (y extent), m."""
        return float(np.ptp(self.vertices_b[:, 1]))

    @property
    def centroid_b(self) -> np.ndarray:
        """Waterplane centroid (centre of flotation) in {b}, m."""
        p = self.vertices_b
        q = np.roll(p, -1, axis=0)
        cr = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
        return ((p + q) * cr[:, None]).sum(axis=0) / (3.0 * cr.sum())

    @property
    def edge_normal_2d(self) -> np.ndarray:
        """(K, 2) outward horizontal unit normals of the waterline edges."""
        return _edge_frame(self.vertices_b)[2]

    @property
    def edge_length(self) -> np.ndarray:
        """(K,) waterline edge lengths, m."""
        return _edge_frame(self.vertices_b)[1]

    @property
    def edge_slope_from_vertical(self) -> np.ndarray:
        """(K,) surface slope from the vertical ``zeta = atan2(-n_z, |n_h|)``, rad."""
        n = self.edge_normal_3d
        return np.arctan2(-n[:, 2], np.hypot(n[:, 0], n[:, 1]))

    def polygon_t(self, eta_t) -> np.ndarray:
        """Waterline in {t} for the pose ``eta_t = [x, y, psi]`` (m, m, rad), shape (K, 2)."""
        x, y, psi = (float(e) for e in eta_t)
        c, s = math.cos(psi), math.sin(psi)
        v = self.vertices_b
        return np.column_stack([x + c * v[:, 0] - s * v[:, 1], y + s * v[:, 0] + c * v[:, 1]])

    def edge_normal_3d_t(self, psi: float) -> np.ndarray:
        """(K, 3) surface normals rotated to {t} by heading ``psi`` (rad); z unchanged."""
        c, s = math.cos(psi), math.sin(psi)
        n = self.edge_normal_3d
        return np.column_stack([c * n[:, 0] - s * n[:, 1], s * n[:, 0] + c * n[:, 1], n[:, 2]])

    def grown_polygon_b(self, margin: float) -> np.ndarray:
        """Waterline grown outward by ``margin`` m (mitred offset; convex, CCW), {b}, (K, 2).
        Useful as an ice-field clear zone."""
        v = self.vertices_b
        _, _, m = _edge_frame(v)
        mp = np.roll(m, 1, axis=0)  # normal of the edge ending at vertex k
        bis = m + mp
        # offset vertex along the bisector so both adjacent edges move by margin
        scale = margin / (1.0 + (m * mp).sum(axis=1))
        return v + bis * scale[:, None]


# --------------------------------------------------------------------------------------------
# The Arctic drillship
# --------------------------------------------------------------------------------------------
def drillship_hull(
    length: float = 6.67,
    beam: float = 1.37,
    draught: float = 0.4,
    stem_angle_deg: float = 45.0,
    frame_angle_deg: float = 45.0,
    block_coefficient: float = 0.75,
    n_bow: int = 8,
    n_stern: int = 6,
    *,
    lpp: float = 6.13,
    reference_from_ap: float | None = None,
    run_to_entrance: float = 1.0,
    transom_fraction: float = 0.5,
    stern_angle_deg: float | None = None,
    waterplane_coefficient: float | None = None,
) -> HullGeometry:
    """The Arctic drillship of Table 4 as a parametric hull (assumptions in the module doc).

    Parameters
    ----------
    length, beam, draught : float
        Waterline length LWL, beam B and draught T, m (Table 4: 6.67, 1.37, 0.4).
    stem_angle_deg : float
        Stem angle phi at the design waterline, deg from the horizontal (Table 4: 45).
    frame_angle_deg : float
        Frame angle beta at midship, deg from the vertical (Table 4: 45).
    block_coefficient : float
        C_B (Table 4: 0.75); sets ``C_WP = (1 + 2 C_B) / 3`` unless given.
    n_bow, n_stern : int
        Edges per side over the bow entrance and the stern run.
    lpp : float
        Length between perpendiculars, m (Table 4: 6.13).
    reference_from_ap : float, optional
        Reference point (origin of {b}) forward of AP, m; default the centre of gravity,
        :data:`ADS_CG_FROM_AP` = 3.18 m (Table 4), where ``M`` is diagonal.
    run_to_entrance : float
        Length of the stern run over the length of the bow entrance.
    transom_fraction : float
        Transom half-width over B/2, in [0, 1).
    stern_angle_deg : float, optional
        Buttock angle at the transom, deg from the horizontal; default = stem angle.
    waterplane_coefficient : float, optional
        Overrides ``(1 + 2 C_B) / 3``.

    Returns
    -------
    HullGeometry
        ``2 (n_bow + n_stern) + 3`` vertices, CCW, reference point at the origin.
    """
    if not (length > 0 and beam > 0 and 0 < lpp <= length):
        raise ValueError(f"need length > 0, beam > 0, 0 < lpp <= length (got {length}, {beam}, "
                         f"{lpp})")
    if not 0.0 <= transom_fraction < 1.0:
        raise ValueError(f"transom_fraction={transom_fraction}: allowed range [0, 1)")
    if n_bow < 1 or n_stern < 1:
        raise ValueError("n_bow and n_stern must be >= 1")
    cwp = (waterplane_coefficient if waterplane_coefficient is not None
           else waterplane_coefficient_from_block(block_coefficient))
    x_ref = ADS_CG_FROM_AP if reference_from_ap is None else float(reference_from_ap)
    x_bow = lpp - x_ref
    x_stern = -(length - lpp) - x_ref
    half = beam / 2.0
    bt = transom_fraction * half
    # polygon (chord) area coefficients of the two parabolic ends, per unit length and beam
    xi_b = np.linspace(0.0, 1.0, n_bow + 1)
    xi_s = np.linspace(0.0, 1.0, n_stern + 1)
    f_b = 1.0 - xi_b**2
    f_s = transom_fraction + (1.0 - transom_fraction) * (1.0 - xi_s**2)
    c_b = float(np.sum(0.5 * (f_b[1:] + f_b[:-1]) * np.diff(xi_b)))
    c_s = float(np.sum(0.5 * (f_s[1:] + f_s[:-1]) * np.diff(xi_s)))
    # A = B [L - L_e (1 - c_b) - L_r (1 - c_s)] = C_WP L B, with L_r = run_to_entrance L_e
    l_e = (1.0 - cwp) * length / ((1.0 - c_b) + run_to_entrance * (1.0 - c_s))
    l_r = run_to_entrance * l_e
    if l_e + l_r >= length or l_e <= 0:
        raise ValueError(f"C_WP={cwp:.3f} cannot be met with these end shapes (entrance "
                         f"{l_e:.3f} m + run {l_r:.3f} m >= L)")
    x_fs = x_bow - l_e  # forward shoulder
    x_as = x_stern + l_r  # aft shoulder
    # starboard (y < 0) from the transom forward, then the port side aft: CCW seen from above
    stern_x = x_stern + l_r * (1.0 - xi_s)  # xi_s = 1 at the transom
    bow_x = x_fs + l_e * xi_b
    stbd = np.concatenate([
        np.column_stack([stern_x[::-1], -half * f_s[::-1]]),  # transom corner -> aft shoulder
        np.column_stack([bow_x, -half * f_b]),  # fwd shoulder -> stem
    ])
    port = stbd[:-1][::-1] * np.array([1.0, -1.0])  # stem excluded, back aft
    verts = np.vstack([stbd, port])
    if bt == 0.0:  # pointed stern: the two transom corners coincide
        verts = verts[:-1]
    # slopes per edge
    beta = math.radians(frame_angle_deg)
    phi = math.radians(stem_angle_deg)
    phi_s = math.radians(stem_angle_deg if stern_angle_deg is None else stern_angle_deg)
    _, _, m = _edge_frame(verts)
    mid = 0.5 * (verts + np.roll(verts, -1, axis=0))
    sin_alpha = np.abs(m[:, 0])  # |m_x| = sin(entrance angle)
    w_bow = np.clip((mid[:, 0] - x_fs) / l_e, 0.0, 1.0)
    w_stern = np.clip((x_as - mid[:, 0]) / l_r, 0.0, 1.0)
    zeta = np.full(len(verts), beta)
    bow = mid[:, 0] > x_fs
    stern = mid[:, 0] < x_as
    zeta[bow] = ((1 - w_bow) * beta + w_bow * np.arctan(sin_alpha / math.tan(phi)))[bow]
    zeta[stern] = ((1 - w_stern) * beta
                   + w_stern * np.arctan(sin_alpha / math.tan(phi_s)))[stern]
    normals = edge_normals_from_slopes(verts, zeta)
    desc = (
        f"Arctic drillship (Kjerstad & Skjetne, Table 4), parametric: LWL={length} m, B={beam} m, "
        f"T={draught} m, stem {stem_angle_deg} deg, frame {frame_angle_deg} deg at midship, "
        f"C_B={block_coefficient}, C_WP={cwp:.4f}; reference point {x_ref:.4f} m forward of AP "
        f"(Lpp={lpp} m); entrance {l_e:.4f} m, parallel midbody {length - l_e - l_r:.4f} m, "
        f"run {l_r:.4f} m, transom half-width {bt:.4f} m."
    )
    return HullGeometry("ads", verts, normals, draught, desc)


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------
_TOP_KEYS = {"name", "draught", "description", "waterline"}
_WL_KEYS = {"x", "y", "slope_from_vertical_deg", "vertex_slope_from_vertical_deg"}


def _float_list(path, key, value, n=None) -> np.ndarray:
    if not isinstance(value, list) or not all(
        isinstance(e, (int, float)) and not isinstance(e, bool) for e in value
    ):
        raise HullFileError(f"{path}: [waterline].{key} must be an array of numbers")
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        raise HullFileError(f"{path}: [waterline].{key} must be finite")
    if n is not None and a.size != n:
        raise HullFileError(f"{path}: [waterline].{key} has {a.size} values, expected {n}")
    return a


def load_hull(path) -> HullGeometry:
    """Read a hull from a TOML file (format in the module docstring).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    HullGeometry

    Raises
    ------
    HullFileError
        Naming the file, the key and the allowed range.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            doc = tomllib.load(fh)
    except tomllib.TOMLDecodeError as err:
        raise HullFileError(f"{path}: not valid TOML ({err})") from err
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise HullFileError(
            f"{path}: unknown key(s) {sorted(unknown)}; allowed {sorted(_TOP_KEYS)}"
        )
    for key in ("name", "draught", "waterline"):
        if key not in doc:
            raise HullFileError(f"{path}: missing key {key!r}")
    name = doc["name"]
    if not isinstance(name, str) or not name:
        raise HullFileError(f"{path}: 'name' must be a non-empty string")
    draught = doc["draught"]
    if isinstance(draught, bool) or not isinstance(draught, (int, float)) or not draught > 0:
        raise HullFileError(f"{path}: 'draught' = {draught!r}: must be a number > 0 (m)")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise HullFileError(f"{path}: 'description' must be a string")
    wl = doc["waterline"]
    if not isinstance(wl, dict):
        raise HullFileError(f"{path}: 'waterline' must be a table")
    unknown = set(wl) - _WL_KEYS
    if unknown:
        raise HullFileError(
            f"{path}: unknown key(s) in [waterline]: {sorted(unknown)}; allowed {sorted(_WL_KEYS)}"
        )
    for key in ("x", "y"):
        if key not in wl:
            raise HullFileError(f"{path}: missing key [waterline].{key}")
    x = _float_list(path, "x", wl["x"])
    y = _float_list(path, "y", wl["y"], x.size)
    per_edge = "slope_from_vertical_deg" in wl
    per_vertex = "vertex_slope_from_vertical_deg" in wl
    if per_edge == per_vertex:
        raise HullFileError(
            f"{path}: give exactly one of [waterline].slope_from_vertical_deg (per edge) or "
            "[waterline].vertex_slope_from_vertical_deg (per vertex)"
        )
    skey = "slope_from_vertical_deg" if per_edge else "vertex_slope_from_vertical_deg"
    slope = _float_list(path, skey, wl[skey], x.size)
    v = np.column_stack([x, y])
    if v.shape[0] >= 2 and np.array_equal(v[0], v[-1]):  # explicitly closed ring
        v, slope = v[:-1], slope[:-1]
    if v.shape[0] < 3:
        raise HullFileError(f"{path}: [waterline] needs >= 3 distinct vertices, got {v.shape[0]}")
    if np.any(np.abs(slope) > SLOPE_LIMIT_DEG):
        k = int(np.argmax(np.abs(slope) > SLOPE_LIMIT_DEG))
        raise HullFileError(
            f"{path}: [waterline].{skey}[{k}] = {slope[k]}: allowed range "
            f"[-{SLOPE_LIMIT_DEG}, {SLOPE_LIMIT_DEG}] deg"
        )
    seg = np.hypot(*(np.roll(v, -1, axis=0) - v).T)
    if np.any(seg <= 0):
        raise HullFileError(f"{path}: [waterline] has repeated vertex {int(np.argmin(seg))}")
    if _signed_area(v) < 0:  # clockwise: reorder, slopes follow their edges / vertices
        k = v.shape[0]
        v = v[::-1].copy()
        slope = slope[(k - 2 - np.arange(k)) % k] if per_edge else slope[::-1].copy()
    bad = _convexity_violation(v)
    if bad is not None:
        raise HullFileError(
            f"{path}: [waterline] polygon is not strictly convex at vertex {bad} "
            f"({v[bad, 0]}, {v[bad, 1]}) (after ordering CCW)"
        )
    if per_vertex:
        slope = 0.5 * (slope + np.roll(slope, -1))
    normals = edge_normals_from_slopes(v, np.radians(slope))
    return HullGeometry(name, v, normals, float(draught), description)


def _fmt_array(a: np.ndarray) -> str:
    items = [repr(float(e)) for e in a]
    lines = []
    for i in range(0, len(items), 4):
        lines.append("    " + ", ".join(items[i : i + 4]) + ",")
    return "[\n" + "\n".join(lines) + "\n]"


def save_hull(hull: HullGeometry, path) -> None:
    """Write ``hull`` to a TOML file readable by :func:`load_hull` (per-edge slopes in deg;
    floats written with full precision, so a round trip reproduces the hull to ~1e-15)."""
    desc = hull.description.replace("\\", "\\\\").replace('"', '\\"')
    text = (
        "# Hull geometry for taichi_ice (format: taichi_ice/hull.py module docstring).\n"
        "# {b}: origin at the reference point, x forward, y to port; metres.\n"
        f'name = "{hull.name}"\n'
        f"draught = {float(hull.draught)!r}  # m\n"
        f'description = "{desc}"\n\n'
        "[waterline]\n"
        "# CCW vertices, m\n"
        f"x = {_fmt_array(hull.vertices_b[:, 0])}\n"
        f"y = {_fmt_array(hull.vertices_b[:, 1])}\n"
        "# hull surface slope from the vertical at edge k (vertex k -> k+1), deg; + = flared\n"
        f"slope_from_vertical_deg = {_fmt_array(np.degrees(hull.edge_slope_from_vertical))}\n"
    )
    Path(path).write_text(text)
