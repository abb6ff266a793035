"""The narrow phase's separating-axis test against a numpy reference on random convex
polygons, and its pruned search against the plain one, bit for bit."""

import numpy as np
import pytest
import taichi as ti

from taichi_ice.solver.narrowphase import max_separation

MV = 8  # vertex slots per polygon, as the solver's fields


@ti.data_oriented
class _Polygons:
    """World vertices, edge normals and reference points (centroids) of ``n`` polygons, laid
    out as the solver's ``s.wv``, ``s.wn``, ``s.x`` (what :func:`max_separation` reads)."""

    def __init__(self, n):
        self.wv = ti.Vector.field(2, float, shape=(n, MV))
        self.wn = ti.Vector.field(2, float, shape=(n, MV))
        self.x = ti.Vector.field(2, float, shape=n)


@ti.kernel
def _k_max_sep(p: ti.template(), nv: ti.types.ndarray(), margin: float, prune: ti.i32,
               out_e: ti.types.ndarray(), out_s: ti.types.ndarray()):
    for i in range(out_e.shape[0]):
        be, best = max_separation(p, 2 * i, nv[2 * i], 2 * i + 1, nv[2 * i + 1], margin,
                                  prune)
        out_e[i] = be
        out_s[i] = best


def _convex_polygon(rng):
    """A random convex CCW polygon of 3 .. 8 vertices (points on an ellipse, rotated)."""
    n = int(rng.integers(3, MV + 1))
    ang = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    while np.min(np.diff(np.r_[ang, ang[0] + 2 * np.pi])) < 0.2:  # no near-duplicate corners
        ang = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    a, b = rng.uniform(0.2, 0.6, 2)
    v = np.c_[a * np.cos(ang), b * np.sin(ang)]
    c, s = np.cos(rng.uniform(0, 2 * np.pi)), np.sin(rng.uniform(0, 2 * np.pi))
    return v @ np.array([[c, s], [-s, c]]).T


def _reference(va, vb, margin):
    """Brute force, with the same early exit: every edge of A against every vertex of B."""
    best, be = -np.inf, 0
    for e in range(len(va)):
        d = va[(e + 1) % len(va)] - va[e]
        nn = np.array([d[1], -d[0]]) / np.hypot(*d)
        sm = np.min((vb - va[e]) @ nn)
        if sm > best:
            best, be = sm, e
        if sm > margin:
            break
    return be, best


def _centroid(v):
    """Area centroid of a CCW polygon (the solver's reference point of a floe)."""
    w = np.roll(v, -1, axis=0)
    cr = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    return ((v + w) * cr[:, None]).sum(axis=0) / (3.0 * cr.sum())


def _gap(va, vb):
    """Largest SAT separation over both polygons' edges (< 0: overlap)."""
    return max(_reference(va, vb, np.inf)[1], _reference(vb, va, np.inf)[1])


def _pairs(rng, npairs, touching):
    """Random pairs (A, B), B drawn around A: anywhere from deep overlap to well apart, or
    (``touching``) moved along a random direction until the pair's gap is within -20 .. +5
    mm (floes in contact, the case the pruning is for)."""
    polys = []
    for _ in range(npairs):
        a = _convex_polygon(rng)
        b = _convex_polygon(rng)
        if touching:
            d = rng.normal(size=2)
            d /= np.hypot(*d)
            target = rng.uniform(-0.02, 0.005)
            b = b - _centroid(b) + _centroid(a)
            while _gap(a, b) >= target:  # the gap along the ray is convex: one crossing
                b = _convex_polygon(rng)
                b = b - _centroid(b) + _centroid(a)
            lo, hi = 0.0, 3.0  # gap(lo) < target < gap(hi)
            for _ in range(50):
                t = 0.5 * (lo + hi)
                lo, hi = (t, hi) if _gap(a, b + t * d) < target else (lo, t)
            b = b + hi * d
        else:
            b = b + rng.uniform(-1.2, 1.2, 2)
        polys += [a, b]
    return polys


def _run(polys, margin, prune):
    """max_separation of every pair (polygons 2i, 2i + 1) in f64 Taichi."""
    npairs = len(polys) // 2
    p = _Polygons(2 * npairs)
    wv = np.zeros((2 * npairs, MV, 2))
    wn = np.zeros((2 * npairs, MV, 2))
    nv = np.zeros(2 * npairs, dtype=np.int32)
    for i, v in enumerate(polys):
        n = len(v)
        nv[i] = n
        wv[i, :n] = v
        d = np.roll(v, -1, axis=0) - v
        wn[i, :n] = np.c_[d[:, 1], -d[:, 0]] / np.hypot(d[:, 0], d[:, 1])[:, None]
    p.wv.from_numpy(wv)
    p.wn.from_numpy(wn)
    p.x.from_numpy(np.array([_centroid(v) for v in polys]))
    out_e = np.zeros(npairs, dtype=np.int32)
    out_s = np.zeros(npairs)
    _k_max_sep(p, nv, margin, prune, out_e, out_s)
    return out_e, out_s


@pytest.mark.parametrize("margin", [0.01, 1e30], ids=["early-exit", "all-edges"])
def test_max_separation_equals_brute_force(margin):
    """400 random pairs, from deep overlap to well apart: the separation and the edge that
    gives it (with the early exit at the first separating edge) agree with the numpy
    search. Tolerance 1e-12 m: the edge normals are normalised in numpy and in f64 Taichi
    the same way, but not with bit-identical arithmetic. (Rotating calipers, a walk round B
    instead of the full ``ca cb`` search, were tried: correct, and 8 % slower per narrow
    phase; the search prunes edges by a bound instead, next test.)"""
    rng = np.random.default_rng(7)
    npairs = 400
    polys = _pairs(rng, npairs, touching=False)
    out_e, out_s = _run(polys, margin, 1)
    ref = [_reference(polys[2 * i], polys[2 * i + 1], margin) for i in range(npairs)]
    ref_e = np.array([r[0] for r in ref])
    ref_s = np.array([r[1] for r in ref])
    assert np.count_nonzero(ref_s < 0) > 50 and np.count_nonzero(ref_s > margin) > 20 \
        or margin > 1  # both overlapping and separated pairs were drawn
    np.testing.assert_allclose(out_s, ref_s, rtol=0, atol=1e-12)
    assert np.array_equal(out_e, ref_e)


@pytest.mark.parametrize("touching", [False, True], ids=["anywhere", "in-contact"])
@pytest.mark.parametrize("margin", [0.002, 1e30], ids=["solver-margin", "all-edges"])
def test_pruned_search_equals_the_plain_search(margin, touching):
    """The pruned search (an edge's vertex loop skipped when B's centroid bounds its
    separation below the best one found, :func:`max_separation`) returns what the plain
    search over every edge and vertex returns, bit for bit: the same separation and the same
    edge, with and without the early exit, for pairs drawn anywhere and for pairs in contact
    (gap -20 .. +5 mm, where most edges are pruned). Exact equality: the pruning leaves the
    arithmetic of every edge it searches unchanged, so there is no tolerance."""
    rng = np.random.default_rng(11)
    polys = _pairs(rng, 300, touching)
    e1, s1 = _run(polys, margin, 1)
    e0, s0 = _run(polys, margin, 0)
    if touching:  # the pairs are in contact, as drawn
        gaps = np.array([_gap(polys[2 * i], polys[2 * i + 1]) for i in range(300)])
        assert np.all((gaps > -0.021) & (gaps < 0.006))
    assert np.array_equal(s1, s0) and np.array_equal(e1, e0)
    ref = np.array([_reference(polys[2 * i], polys[2 * i + 1], margin)[1] for i in range(300)])
    np.testing.assert_allclose(s1, ref, rtol=0, atol=1e-12)
