"""The narrow phase's separating-axis test against a numpy reference on random convex
polygons."""

import numpy as np
import pytest
import taichi as ti

from taichi_ice.solver.narrowphase import max_separation

MV = 8  # vertex slots per polygon, as the solver's fields


@ti.data_oriented
class _Polygons:
    """World vertices and edge normals of ``n`` polygons, laid out as the solver's ``s.wv``,
    ``s.wn`` (what :func:`max_separation` reads)."""

    def __init__(self, n):
        self.wv = ti.Vector.field(2, float, shape=(n, MV))
        self.wn = ti.Vector.field(2, float, shape=(n, MV))


@ti.kernel
def _k_max_sep(p: ti.template(), nv: ti.types.ndarray(), margin: float,
               out_e: ti.types.ndarray(), out_s: ti.types.ndarray()):
    for i in range(out_e.shape[0]):
        be, best = max_separation(p, 2 * i, nv[2 * i], 2 * i + 1, nv[2 * i + 1], margin)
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


@pytest.mark.parametrize("margin", [0.01, 1e30], ids=["early-exit", "all-edges"])
def test_max_separation_equals_brute_force(margin):
    """400 random pairs, from deep overlap to well apart: the separation and the edge that
    gives it (with the early exit at the first separating edge) agree with the numpy
    search. Tolerance 1e-12 m: the edge normals are normalised in numpy and in f64 Taichi
    the same way, but not with bit-identical arithmetic. (Rotating calipers, a walk round B
    instead of the full ``ca cb`` search, were tried: correct, and 8 % slower per narrow
    phase, so the search stays brute force.)"""
    rng = np.random.default_rng(7)
    npairs = 400
    p = _Polygons(2 * npairs)
    wv = np.zeros((2 * npairs, MV, 2))
    wn = np.zeros((2 * npairs, MV, 2))
    nv = np.zeros(2 * npairs, dtype=np.int32)
    polys = []
    for i in range(2 * npairs):
        v = _convex_polygon(rng)
        if i % 2 == 1:  # B somewhere around A: overlapping, touching or apart
            v = v + rng.uniform(-1.2, 1.2, 2)
        polys.append(v)
        n = len(v)
        nv[i] = n
        wv[i, :n] = v
        d = np.roll(v, -1, axis=0) - v
        wn[i, :n] = np.c_[d[:, 1], -d[:, 0]] / np.hypot(d[:, 0], d[:, 1])[:, None]
    p.wv.from_numpy(wv)
    p.wn.from_numpy(wn)
    out_e = np.zeros(npairs, dtype=np.int32)
    out_s = np.zeros(npairs)
    _k_max_sep(p, nv, margin, out_e, out_s)
    ref = [_reference(polys[2 * i], polys[2 * i + 1], margin) for i in range(npairs)]
    ref_e = np.array([r[0] for r in ref])
    ref_s = np.array([r[1] for r in ref])
    assert np.count_nonzero(ref_s < 0) > 50 and np.count_nonzero(ref_s > margin) > 20 \
        or margin > 1  # both overlapping and separated pairs were drawn
    np.testing.assert_allclose(out_s, ref_s, rtol=0, atol=1e-12)
    assert np.array_equal(out_e, ref_e)
