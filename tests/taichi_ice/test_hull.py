"""Tests of taichi_ice.hull: the drillship's main particulars, surface-normal geometry (stem,
frame and normal-angle relations), frames, the TOML format and its validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from taichi_ice.hull import (
    HullFileError,
    HullGeometry,
    drillship_hull,
    edge_normals_from_slopes,
    load_hull,
    save_hull,
    waterplane_coefficient_from_block,
)

ROOT = Path(__file__).resolve().parents[2]
ADS_FILE = ROOT / "data" / "hulls" / "ads.toml"
#: Geometric identities hold to round-off.
EXACT = 1e-12


def _buttock_angle(n: np.ndarray) -> np.ndarray:
    """Angle from the horizontal of the surface's cut by a plane y = const (rad)."""
    d = np.cross(n, [0.0, 1.0, 0.0])
    return np.arctan2(np.abs(d[..., 2]), np.abs(d[..., 0]))


def _section_angle(n: np.ndarray) -> np.ndarray:
    """Angle from the vertical of the surface's cut by a plane x = const (rad)."""
    d = np.cross(n, [1.0, 0.0, 0.0])
    return np.arctan2(np.abs(d[..., 1]), np.abs(d[..., 2]))


def test_main_particulars():
    """Table 4: LWL 6.67 m, B 1.37 m, T 0.4 m; waterplane area C_WP L B with the stated
    C_WP = (1 + 2 C_B) / 3 = 0.8333 for C_B = 0.75; 20..40 vertices; strictly convex, CCW."""
    h = drillship_hull()
    assert h.length == pytest.approx(6.67, abs=EXACT)
    assert h.beam == pytest.approx(1.37, abs=EXACT)
    assert h.draught == 0.4
    cwp = waterplane_coefficient_from_block(0.75)
    assert cwp == pytest.approx(2.5 / 3)
    assert h.area == pytest.approx(cwp * 6.67 * 1.37, rel=EXACT)
    assert 20 <= h.n_vertices <= 40
    v = h.vertices_b
    a = v - np.roll(v, 1, axis=0)
    b = np.roll(v, -1, axis=0) - v
    assert np.all(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] > 0)
    # the origin of {b} is the CG, 3.18 m forward of AP (Table 4): the waterline ends at FP
    # (Lpp - 3.18 ahead of it) forward and LWL - Lpp aft of AP
    assert v[:, 0].max() == pytest.approx(6.13 - 3.18, abs=EXACT)
    assert v[:, 0].min() == pytest.approx(-3.18 - (6.67 - 6.13), abs=EXACT)
    # port/starboard symmetry
    mirrored = np.sort((v * [1, -1]).round(12).view("f8,f8"), axis=0)
    assert np.array_equal(mirrored, np.sort(v.round(12).view("f8,f8"), axis=0))


def test_thrusters_inside_waterline():
    """Every azimuth thruster of Table 5 (x, y in mm, taken about the reference point) lies
    inside the waterline polygon: the assumed layout is consistent with the arrangement."""
    import shapely

    h = drillship_hull()
    poly = shapely.Polygon(h.vertices_b)
    xy_mm = [(2272, 316), (2644, 0), (2272, -316), (-3102, 0), (-2664, 190), (-2664, -190)]
    for x, y in xy_mm:
        assert poly.contains(shapely.Point(x / 1000, y / 1000)), (x, y)


def test_normals_unit_outward_and_flared():
    """|n| = 1; horizontal part along the outward edge normal; n_z < 0 on every edge (the ADS
    is flared all round, pushing ice down)."""
    h = drillship_hull()
    n = h.edge_normal_3d
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=EXACT)
    m = h.edge_normal_2d
    hn = np.linalg.norm(n[:, :2], axis=1)
    np.testing.assert_allclose(n[:, :2], hn[:, None] * m, atol=EXACT)
    assert np.all(n[:, 2] < 0)
    mid = 0.5 * (h.vertices_b + np.roll(h.vertices_b, -1, axis=0))
    # outward: the midpoint moved along m leaves the polygon (centroid is on the inner side)
    assert np.all(((mid - h.centroid_b) * m).sum(axis=1) > 0)


def test_midship_frame_angle_and_stern_angle():
    """Parallel-midbody edges have a section angle equal to the frame angle (45 deg); the
    transom edge has a buttock angle equal to the stern angle (here 30 deg)."""
    h = drillship_hull(stern_angle_deg=30.0)
    v, n = h.vertices_b, h.edge_normal_3d
    d = np.roll(v, -1, axis=0) - v
    midbody = (np.abs(d[:, 1]) < EXACT) & (np.abs(d[:, 0]) > 1.0)
    assert midbody.sum() == 2
    np.testing.assert_allclose(_section_angle(n[midbody]), math.radians(45.0), atol=EXACT)
    transom = np.abs(d[:, 0]) < EXACT
    assert transom.sum() == 1
    np.testing.assert_allclose(_buttock_angle(n[transom]), math.radians(30.0), atol=EXACT)


@pytest.mark.parametrize("alpha_deg", [10.0, 25.0, 40.0, 70.0])
@pytest.mark.parametrize("phi_deg", [20.0, 45.0])
def test_normal_angle_relation(alpha_deg, phi_deg):
    """A surface through a waterline edge at entrance angle alpha, with slope from the vertical
    zeta = atan(sin alpha / tan phi) (i.e. normal angle tan psi = tan phi / sin alpha,
    Lindqvist 1989), has buttock angle phi: the relation used at the bow is the stem geometry."""
    a = math.radians(alpha_deg)
    c, s = math.cos(a), math.sin(a)
    # CCW triangle whose edge 0 is a port-bow waterline edge: from the stem aft and outboard
    edge = np.array([[1.0, 0.0], [1.0 - c, s], [1.0 - c, -s]])
    zeta = math.atan(math.sin(a) / math.tan(math.radians(phi_deg)))
    n = edge_normals_from_slopes(edge, np.full(3, zeta))[0]  # edge p1 -> p0
    assert n[0] > 0 and n[1] > 0  # port bow: forward and to port
    assert _buttock_angle(n) == pytest.approx(math.radians(phi_deg), abs=EXACT)
    psi = math.acos(-n[2])  # angle between the normal and the (downward) vertical
    assert math.tan(psi) == pytest.approx(math.tan(math.radians(phi_deg)) / math.sin(a), rel=1e-9)


def test_polygon_t_and_grown_polygon():
    """polygon_t rotates about the reference point (stem at +x_FP ends up at +y for psi =
    90 deg) and keeps the area; the grown polygon's edges sit exactly ``margin`` outside."""
    h = drillship_hull()
    p = h.polygon_t([10.5, -4.5, math.pi / 2])
    stem = int(np.argmax(h.vertices_b[:, 0]))
    np.testing.assert_allclose(p[stem], [10.5, -4.5 + 6.13 - 3.18], atol=EXACT)
    q = p - p[0]
    area = 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - q[:, 1] * np.roll(q[:, 0], -1))
    assert area == pytest.approx(h.area, rel=EXACT)
    g = h.grown_polygon_b(0.2)
    m = h.edge_normal_2d
    # signed distance of each grown edge line from the original edge line
    np.testing.assert_allclose(((g - h.vertices_b) * m).sum(axis=1), 0.2, atol=1e-12)
    np.testing.assert_allclose(((np.roll(g, -1, 0) - h.vertices_b) * m).sum(axis=1), 0.2,
                               atol=1e-12)


def test_file_round_trip(tmp_path):
    """save_hull -> load_hull reproduces the drillship (vertices bit-exact, normals 1e-15)."""
    h = drillship_hull()
    f = tmp_path / "ads.toml"
    save_hull(h, f)
    g = load_hull(f)
    assert g.name == h.name and g.draught == h.draught and g.description == h.description
    assert np.array_equal(g.vertices_b, h.vertices_b)
    np.testing.assert_allclose(g.edge_normal_3d, h.edge_normal_3d, atol=1e-15)


def test_shipped_file_matches_generator():
    """data/hulls/ads.toml is the drillship written out (guards against drift)."""
    g = load_hull(ADS_FILE)
    h = drillship_hull()
    np.testing.assert_allclose(g.vertices_b, h.vertices_b, atol=1e-15)
    np.testing.assert_allclose(g.edge_normal_3d, h.edge_normal_3d, atol=1e-15)


_SQUARE = """name = "box"
draught = 0.3
[waterline]
x = {x}
y = {y}
{slope}
"""


def _write(tmp_path, text, name="h.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_clockwise_reordered_slopes_follow_edges(tmp_path):
    """A clockwise square is reordered to CCW and each per-edge slope stays on its edge
    (identified by the edge midpoint); per-vertex slopes give edge means."""
    x, y = [0, 0, 1, 1], [0, 1, 1, 0]  # clockwise
    slopes = [10.0, 20.0, 30.0, 40.0]  # edge k: vertex k -> k+1
    f = _write(tmp_path, _SQUARE.format(x=x, y=y, slope=f"slope_from_vertical_deg = {slopes}"))
    h = load_hull(f)
    assert h.area == pytest.approx(1.0)
    mid_in = {((x[k] + x[(k + 1) % 4]) / 2, (y[k] + y[(k + 1) % 4]) / 2): slopes[k]
              for k in range(4)}
    mid = 0.5 * (h.vertices_b + np.roll(h.vertices_b, -1, axis=0))
    got = np.degrees(h.edge_slope_from_vertical)
    for k in range(4):
        assert got[k] == pytest.approx(mid_in[tuple(mid[k])], abs=1e-12)
    f = _write(tmp_path, _SQUARE.format(x=[0, 1, 1, 0], y=[0, 0, 1, 1],
                                        slope="vertex_slope_from_vertical_deg = [0, 10, 20, 30]"))
    np.testing.assert_allclose(np.degrees(load_hull(f).edge_slope_from_vertical),
                               [5, 15, 25, 15], atol=1e-12)


@pytest.mark.parametrize(
    "x, y, slope, pattern",
    [
        ([0, 1, 1, 0], [0, 0, 1, 1], "slope_from_vertical_deg = [0, 0, 0, 89]",
         r"slope_from_vertical_deg\[3\] = 89.0: allowed range \[-85.0, 85.0\] deg"),
        ([0, 1, 0.5, 1, 0], [0, 0, 0.5, 1, 1], "slope_from_vertical_deg = [0, 0, 0, 0, 0]",
         "not strictly convex at vertex"),
        ([0, 1, 1, 0], [0, 0, 1, 1], "slope_from_vertical_deg = [0, 0, 0]",
         r"slope_from_vertical_deg has 3 values, expected 4"),
        ([0, 1, 1, 0], [0, 0, 1, 1], "", "exactly one of"),
        ([0, 1, 1, 0], [0, 0, 1, 1], "slope_from_vertical_deg = [0, 0, 0, 0]\ncolour = 1",
         r"unknown key\(s\) in \[waterline\]: \['colour'\]"),
    ],
    ids=["slope-range", "non-convex", "length", "no-slope", "unknown-key"],
)
def test_bad_files_rejected(tmp_path, x, y, slope, pattern):
    """Malformed files raise HullFileError naming the file, the key and the allowed range."""
    f = _write(tmp_path, _SQUARE.format(x=x, y=y, slope=slope), name="bad_hull.toml")
    with pytest.raises(HullFileError, match=pattern) as err:
        load_hull(f)
    assert "bad_hull.toml" in str(err.value)


def test_bad_top_level(tmp_path):
    """Missing/invalid draught and unknown top-level keys are rejected with the key named."""
    body = '[waterline]\nx = [0, 1, 0]\ny = [0, 0, 1]\nslope_from_vertical_deg = [0, 0, 0]\n'
    with pytest.raises(HullFileError, match="missing key 'draught'"):
        load_hull(_write(tmp_path, 'name = "a"\n' + body))
    with pytest.raises(HullFileError, match=r"'draught' = -1: must be a number > 0"):
        load_hull(_write(tmp_path, 'name = "a"\ndraught = -1\n' + body))
    with pytest.raises(HullFileError, match=r"unknown key\(s\) \['speed'\]"):
        load_hull(_write(tmp_path, 'name = "a"\ndraught = 1\nspeed = 2\n' + body))


def test_geometry_validation():
    """HullGeometry refuses a clockwise polygon and non-unit normals."""
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    n = edge_normals_from_slopes(sq, np.zeros(4))
    HullGeometry("ok", sq, n, 0.5)
    with pytest.raises(ValueError, match="CCW"):
        HullGeometry("cw", sq[::-1], n, 0.5)
    with pytest.raises(ValueError, match="unit"):
        HullGeometry("n", sq, 2 * n, 0.5)


def test_reference_point_is_the_centre_of_gravity():
    """M = diag(m, m, I_z) (eq. 28) holds about the CG only, so {b} has its origin there.

    Table 4 puts the CG 3.18 m forward of AP, 0.115 m forward of midship (Lpp / 2): the
    default hull's perpendiculars sit at x = -3.18 (AP) and 6.13 - 3.18 (FP), and an explicit
    midship reference shifts every vertex by exactly those 0.115 m."""
    h = drillship_hull()
    assert "3.1800 m forward of AP" in h.description
    mid = drillship_hull(reference_from_ap=6.13 / 2)
    np.testing.assert_allclose(mid.vertices_b - h.vertices_b, [[0.115, 0.0]] * h.n_vertices,
                               atol=1e-12)
