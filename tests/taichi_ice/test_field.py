"""Tests of the ice-field generator (taichi_ice.field): concentration, overlaps, walls, clear
zones, determinism, size distribution and the floe polygon invariants the solver relies on."""

from __future__ import annotations

import math

import matplotlib
import numpy as np
import pytest
import shapely

from taichi_ice.field import (
    FloeSizeDistribution,
    IceField,
    bench_hull_polygon_t,
    generate_ice_field,
    plot_field,
    polygon_area,
    polygon_centroid,
    polygon_second_moment,
    principal_aspect_ratio,
    simplify_polygons,
    standard_bench_field,
)

matplotlib.use("Agg")

#: Concentration tolerance of the brief (absolute fraction).
CONC_TOL = 0.01
#: Overlap tolerance: pairwise intersection area, m^2.
OVERLAP_TOL = 1e-9
#: Small test tank, m (fast, but several floe diameters across).
L_SMALL, W_SMALL = 20.0, 10.0
#: A hull-like clear zone inside the small tank (pentagon, {t}, m).
ZONE = np.array([[4.0, -6.0], [8.0, -6.0], [9.0, -5.0], [8.0, -4.0], [4.0, -4.0]])
TARGETS = [0.55, 0.68, 0.70, 0.80, 0.82, 0.84, 0.90]
FSD = FloeSizeDistribution("lognormal", mean=0.8, std=0.3, min=0.3, max=2.5)


def _shapes(f: IceField) -> np.ndarray:
    return shapely.polygons(f.polygons_t())


def _max_pair_overlap(f: IceField) -> float:
    """Largest intersection area over every pair of floes whose envelopes touch."""
    polys = _shapes(f)
    tree = shapely.STRtree(polys)
    i, j = tree.query(polys)  # pairs whose bounding boxes overlap: the neighbours
    m = i < j
    assert m.sum() > f.n_floes  # non-vacuous: every floe has neighbours to check against
    return float(shapely.area(shapely.intersection(polys[i[m]], polys[j[m]])).max())


def _check_polygons(f: IceField, max_vertices: int) -> None:
    """Convex, CCW, centroid at the local origin, padding repeats the last vertex."""
    v, nv = f.vertices, f.n_vertices
    assert v.shape == (f.n_floes, max_vertices, 2) and v.dtype == np.float64
    assert nv.dtype == np.int32 and nv.min() >= 3 and nv.max() <= max_vertices
    size = np.sqrt(f.area)[:, None]
    j = np.arange(max_vertices)[None, :]
    prv = np.where(j == 0, nv[:, None] - 1, j - 1)
    nxt = np.where(j + 1 < nv[:, None], j + 1, 0)
    p = np.take_along_axis(v, prv[..., None], 1)
    q = np.take_along_axis(v, nxt[..., None], 1)
    turn = (v - p)[..., 0] * (q - v)[..., 1] - (v - p)[..., 1] * (q - v)[..., 0]
    real = j < nv[:, None]
    # every real corner turns left (CCW, strictly convex); scale-free tolerance on size^2
    assert np.all(turn[real] > 1e-10 * (size**2 * np.ones_like(turn))[real])
    # padding rows repeat the last real vertex exactly
    last = np.take_along_axis(v, (nv[:, None] - 1)[..., None], 1)
    assert np.all((v == last)[~real])
    # centroid at the origin to round-off (1e-12 of the floe size)
    assert np.all(np.abs(polygon_centroid(v)) < 1e-12 * size)
    np.testing.assert_allclose(polygon_area(v), f.area, rtol=1e-12)


def test_polygon_helpers_rectangle():
    """Area, centroid and second moments of a 2 x 1 rectangle against the closed forms,
    including a padded copy (repeated last vertex changes nothing)."""
    r = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 2.0], [1.0, 2.0]])
    padded = np.vstack([r, r[-1:], r[-1:]])
    for p in (r, padded):
        assert polygon_area(p) == pytest.approx(2.0, rel=1e-14)
        np.testing.assert_allclose(polygon_centroid(p), [2.0, 1.5], rtol=1e-14)
        c = p - [2.0, 1.5]
        # int x^2 dA = b^3 h / 12 with b = 2, h = 1; int y^2 dA = b h^3 / 12
        np.testing.assert_allclose(polygon_second_moment(c), [8 / 12, 2 / 12, 0.0], atol=1e-14)


def test_simplify_keeps_convex_inside_and_caps():
    """Vertex removal caps the count, loses the least area first, stays inside the input."""
    k = 24
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    circ = np.stack([np.cos(ang), np.sin(ang)], 1)[None]
    out, nv = simplify_polygons(circ, np.array([k]), 8, 1e-7)
    assert nv[0] == 8
    inner = shapely.Polygon(out[0, : nv[0]])
    assert shapely.Polygon(circ[0]).buffer(1e-12).contains(inner)
    # least-area-change first: a unit square with a bump vertex (triangle area 0.01) and a
    # vertex cap of 4 loses exactly the bump
    sq = np.array([[[0.0, 0.0], [0.5, -0.04], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]])
    out, nv = simplify_polygons(sq, np.array([5]), 4, 1e-7)
    assert nv[0] == 4
    assert polygon_area(out[0]) == pytest.approx(1.0, rel=1e-14)
    # a near-collinear vertex (relative triangle area 1e-9 < tolerance) goes without a cap
    sq[0, 1, 1] = -2e-9
    out, nv = simplify_polygons(sq, np.array([5]), 8, 1e-7)
    assert nv[0] == 4


@pytest.mark.parametrize("target", TARGETS)
def test_concentration_overlap_walls_zone(target):
    """Each target of the brief in a 20 x 10 m tank with a clear zone: achieved concentration
    within 1 % (absolute), no pair overlap, every floe inside the walls and off the zone."""
    f = generate_ice_field(L_SMALL, W_SMALL, target, 0.03, FSD, seed=7, clear_zones=[ZONE])
    assert abs(f.concentration - target) < CONC_TOL
    open_area = L_SMALL * W_SMALL - shapely.Polygon(ZONE).area
    assert f.area.sum() / open_area == pytest.approx(f.concentration, rel=1e-12)
    assert _max_pair_overlap(f) < OVERLAP_TOL
    pt = f.polygons_t()
    assert pt[..., 0].min() > 0 and pt[..., 0].max() < L_SMALL
    assert pt[..., 1].min() > -W_SMALL and pt[..., 1].max() < 0
    zone = shapely.Polygon(ZONE)
    assert not shapely.intersects(_shapes(f), zone).any()
    _check_polygons(f, 8)


def test_bench_field_75x18():
    """The standard scene: exactly N floes, 80 %, off the hull clear zone, no overlaps on a
    sample of 3000 floes (every pair whose envelopes touch)."""
    n = 8000
    f = standard_bench_field(n, seed=3)
    assert f.n_floes == n
    assert (f.tank_length, f.tank_width) == (75.0, 18.0)
    assert abs(f.concentration - 0.80) < CONC_TOL
    hull = shapely.Polygon(bench_hull_polygon_t())
    assert not shapely.intersects(_shapes(f), hull).any()
    rng = np.random.default_rng(0)
    sample = np.sort(rng.choice(n, 3000, replace=False))
    polys = _shapes(f)
    tree = shapely.STRtree(polys)
    i, j = tree.query(polys[sample])  # bounding-box neighbours of the sample
    i = sample[i]
    m = i != j
    assert m.sum() > 3 * sample.size
    assert shapely.area(shapely.intersection(polys[i[m]], polys[j[m]])).max() < OVERLAP_TOL
    # floe size chosen so N floes fill it: mean area = c A_open / N
    assert f.area.mean() == pytest.approx(0.8 * f.open_area / n, rel=1e-12)
    _check_polygons(f, 8)


def test_determinism_by_seed():
    """Same seed -> bit-identical arrays; another seed -> a different field."""
    a = generate_ice_field(L_SMALL, W_SMALL, 0.7, 0.03, FSD, seed=11, clear_zones=[ZONE])
    b = generate_ice_field(L_SMALL, W_SMALL, 0.7, 0.03, FSD, seed=11, clear_zones=[ZONE])
    c = generate_ice_field(L_SMALL, W_SMALL, 0.7, 0.03, FSD, seed=12, clear_zones=[ZONE])
    for name in ("vertices", "n_vertices", "position_t", "angle", "area"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert a.n_floes != c.n_floes or not np.array_equal(a.position_t, c.position_t)


@pytest.mark.parametrize(
    "fsd",
    [
        FloeSizeDistribution("constant", 1.0),
        FloeSizeDistribution("uniform", 1.0, 0.25),
        FloeSizeDistribution("lognormal", 1.0, 0.4),
    ],
    ids=["constant", "uniform", "lognormal"],
)
def test_size_distribution_mean(fsd):
    """Without a clear zone the floes carry the drawn areas times a common factor 1 + O(1/N),
    so the sample mean of d matches the requested mean within 3 standard errors
    (std / sqrt(N)) plus 1 % for that factor; the sample std matches within 15 %."""
    f = generate_ice_field(30.0, 15.0, 0.8, 0.03, fsd, seed=5)
    d = f.equivalent_diameter
    tol = 3 * fsd.std / math.sqrt(d.size) + 0.01 * fsd.mean
    assert abs(d.mean() - fsd.mean) < tol
    if fsd.std == 0:
        assert d.std() < 1e-6 * fsd.mean
    else:
        assert d.std() == pytest.approx(fsd.std, rel=0.15)
    rep = f.report()
    assert rep["n_floes"] == f.n_floes
    assert rep["size_histogram"]["counts"].sum() == f.n_floes
    assert rep["mean_diameter"] == pytest.approx(d.mean())
    assert rep["target_concentration"] == 0.8


def test_vertex_cap():
    """max_vertices = 4 caps every floe at 4 vertices and still meets concentration without
    overlaps (vertex removal keeps each floe inside its cell)."""
    f = generate_ice_field(L_SMALL, W_SMALL, 0.84, 0.03, FSD, seed=2, clear_zones=[ZONE],
                           max_vertices=4)
    assert f.n_vertices.max() <= 4
    assert abs(f.concentration - 0.84) < CONC_TOL
    assert _max_pair_overlap(f) < OVERLAP_TOL
    _check_polygons(f, 4)


def test_no_slivers():
    """Every floe's principal-axis aspect ratio is at most the generator's max_aspect_ratio
    (5, the solver's split limit), including the clipped floes next to the clear zone; 2 %
    slack for the vertex cap applied after the slender-cell halving."""
    f = generate_ice_field(L_SMALL, W_SMALL, 0.9, 0.03, FSD, seed=4, clear_zones=[ZONE])
    assert principal_aspect_ratio(f.vertices).max() <= 5.0 * 1.02
    f = generate_ice_field(L_SMALL, W_SMALL, 0.9, 0.03, FSD, seed=4, clear_zones=[ZONE],
                           max_aspect_ratio=3.0)
    assert principal_aspect_ratio(f.vertices).max() <= 3.0 * 1.02


def test_clear_zone_too_large_for_concentration():
    """When the cells left after clipping at a clear zone cover less of the open area than the
    target, ValueError is raised (the common shrink factor would have to exceed 1): 3 m floes
    around the 4 m x 2 m zone leave 98.1 % of the open area (seed 0), short of 99 %."""
    big = FloeSizeDistribution("constant", 3.0)
    with pytest.raises(ValueError, match="cannot be reached"):
        generate_ice_field(L_SMALL, W_SMALL, 0.99, 0.03, big, seed=0, clear_zones=[ZONE])
    f = generate_ice_field(L_SMALL, W_SMALL, 0.9, 0.03, big, seed=0, clear_zones=[ZONE])
    assert abs(f.concentration - 0.9) < CONC_TOL


def test_bench_field_64000(capsys):
    """The largest benchmark field: 64 000 floes at 80 %, non-overlapping, inside the basin.
    The generation time is a benchmark figure, printed (about 3 s on the 2-core dev
    machine), never asserted."""
    import time

    t0 = time.perf_counter()
    f = standard_bench_field(64000, seed=0)
    wall = time.perf_counter() - t0
    assert f.n_floes == 64000
    assert abs(f.concentration - 0.8) < CONC_TOL
    # a sample of the floes: inside the 75 x 18 m basin and disjoint from their neighbours
    rng = np.random.default_rng(0)
    idx = rng.choice(f.n_floes, 400, replace=False)
    polys = []
    for k in range(f.n_floes):
        c, s = np.cos(f.angle[k]), np.sin(f.angle[k])
        polys.append(f.vertices[k, : f.n_vertices[k]] @ np.array([[c, s], [-s, c]])
                     + f.position_t[k])
    tree = shapely.STRtree([shapely.Polygon(p) for p in polys])
    geoms = tree.geometries
    for k in idx:
        p = geoms[k]
        x0, y0, x1, y1 = p.bounds
        assert x0 >= -1e-9 and x1 <= 75.0 + 1e-9 and y0 >= -18.0 - 1e-9 and y1 <= 1e-9
        for j in tree.query(p):
            if j != k:
                assert geoms[j].intersection(p).area < 1e-9
    with capsys.disabled():
        print(f"\nbench figure: standard_bench_field(64000) generated in {wall:.2f} s")


def test_unreachable_and_bad_arguments():
    """A concentration the cells left outside a huge clear zone cannot carry, and out-of-range
    arguments, raise ValueError naming the quantity."""
    with pytest.raises(ValueError, match="concentration"):
        generate_ice_field(L_SMALL, W_SMALL, 1.2, 0.03, FSD, seed=0)
    with pytest.raises(ValueError, match="thickness"):
        generate_ice_field(L_SMALL, W_SMALL, 0.5, -1.0, FSD, seed=0)
    with pytest.raises(ValueError, match="distribution"):
        FloeSizeDistribution("weibull", 1.0)
    with pytest.raises(ValueError, match="min"):
        FloeSizeDistribution("uniform", 1.0, 0.1, min=2.0)


def test_plot_field_draws_every_floe():
    """plot_field adds one PolyCollection path per floe and the hull patch."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    f = generate_ice_field(10.0, 5.0, 0.7, 0.03, FloeSizeDistribution("constant", 1.0), seed=0)
    ax = plot_field(f, hull_polygon_t=ZONE / 2)
    cols = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(cols) == 1 and len(cols[0].get_paths()) == f.n_floes
    assert len(ax.patches) == 2  # walls + hull
    plt.close(ax.figure)
