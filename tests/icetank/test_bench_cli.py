"""`icetank bench`: input errors and what the sweep times (its figures are printed only)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from icetank.cli import main


@pytest.mark.parametrize("sweep", ["1000,abc", "5,1000", ","])
def test_bad_sweep_is_a_clear_input_error(sweep, capsys):
    assert main(["bench", "--sweep", sweep]) == 2
    err = capsys.readouterr().err
    assert "--sweep" in err and repr(sweep) in err


@pytest.mark.parametrize("opt, value, allowed", [
    ("--tolerance", "0.5", "solver.tolerance=0.5: allowed range [0.0, 0.01]"),
    ("--tolerance", "-1e-4", "solver.tolerance=-0.0001: allowed range [0.0, 0.01]"),
    ("--iterations", "0", "solver.iterations=0: allowed range [1, 200]"),
    ("--scheme", "gauss-seidel --cpu-parallel", "solver.scheme='gauss-seidel' with "
     "solver.cpu_parallel=true"),
])
def test_bad_solver_option_is_a_clear_input_error(opt, value, allowed, capsys):
    """Out-of-range solver options stop before any kernel runs, naming the key and range."""
    value, *more = value.split()
    assert main(["bench", "--floes", "100", "--seconds", "0.1", f"{opt}={value}", *more]) == 2
    err = capsys.readouterr().err
    assert allowed in err and opt in err


def test_sweep_times_the_standard_scene(capsys):
    """The sweep times the standard scene at each size: the floe count it reports is the
    generated field less the floes that overlap the hull at its start pose, counted here with
    shapely (independently of the bench's own filter). The timings themselves are figures,
    printed, never asserted."""
    import shapely

    from taichi_ice.bench import HULL_START_T
    from taichi_ice.field import standard_bench_field
    from taichi_ice.hull import drillship_hull

    dt = 0.01
    assert main(["bench", "--sweep", "300,400", "--seconds", "0.3", "--dt", str(dt),
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    rows = d["sweep"]
    assert [r["requested"] for r in rows] == [300, 400]
    x0, y0, psi = HULL_START_T
    hull = shapely.Polygon(drillship_hull().polygon_t([x0, y0, psi])).buffer(0.01)
    for r in rows:
        f = standard_bench_field(r["requested"], seed=0)
        keep = 0
        for k in range(f.n_floes):
            c, s = np.cos(f.angle[k]), np.sin(f.angle[k])
            v = f.vertices[k, : f.n_vertices[k]] @ np.array([[c, s], [-s, c]]) + f.position_t[k]
            keep += not shapely.Polygon(v).intersects(hull)
        assert r["floes"] == keep
        tr = r["path_ns_per_floe_step"]
        if tr:  # the timed run on both kernels: the faster one reported
            assert r["execution"] == ("cpu-serial" if tr["serial"] < tr["pipelined"]
                                      else "cpu-pipelined")
        else:
            assert r["execution"] == "cpu-serial"
        assert np.isfinite(r["ns_per_floe_step"]) and r["ns_per_floe_step"] > 0
        print(f"bench figure: {r['floes']} floes, {r['ns_per_floe_step']:.0f} ns per floe-step")


def test_peer_is_stirred_like_our_scene(tmp_path, monkeypatch):
    """``--peer`` hands the floe count, the duration and ``--stir`` to the peer script, so a
    moving-field ratio compares like with like. A stand-in peer (same ``main`` signature as
    ``shared/bench/peer_pymunk.py``) reports back the arguments it got."""
    from icetank.bench import run_peer

    fake = tmp_path / "peer.py"
    fake.write_text(
        "def main(N_target=4000, T=5.0, dt=0.01, stir=0.0):\n"
        "    print(f'pymunk floes={N_target} sim_s={T} stir={stir} realtime_factor=1.5')\n")
    monkeypatch.setenv("ICETANK_PEER_SCRIPT", str(fake))
    out = run_peer(1234, 0.7, 0.05)
    assert out == {"floes": 1234.0, "sim_s": 0.7, "stir": 0.05, "realtime_factor": 1.5}
    assert run_peer(1234, 0.7)["stir"] == 0.0


def test_bench_scheme_option_reaches_the_solver(capsys):
    """``--scheme`` is reported in the bench's JSON, and the bench scene's tank is built
    with it: its model slot holds the Gauss-Seidel buffer (1 + (iterations + 1) % 2) or 0
    for the Jacobi passes (the figures themselves are printed, never asserted)."""
    import taichi_ice.kernels as K
    from taichi_ice.bench import bench_scene

    for scheme in ("jacobi", "gauss-seidel"):
        assert main(["bench", "--floes", "300", "--seconds", "0.1", "--iterations", "7",
                     "--scheme", scheme, "--no-pipeline", "--json"]) == 0
        out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert (out["scheme"], out["iterations"], out["execution"]) == (scheme, 7, "cpu-serial")
        tank = bench_scene(300, iterations=7, scheme=scheme)
        assert int(tank.m.gi[K.GAUSS_SEIDEL]) == (1 if scheme == "gauss-seidel" else 0)
        tank.close()


def test_bench_times_both_step_kernels_unless_one_is_pinned(capsys):
    """Without ``--pipeline``/``--no-pipeline`` the bench times the run on the one-thread
    and on the pipelined kernel, from the same warmed field, and reports the faster (on a
    pool of two threads or more; else one thread only); either flag pins the kernel. The
    figures are printed, never asserted; what is asserted is which kernel is reported
    given the two figures."""
    import taichi_ice

    base = ["bench", "--floes", "600", "--seconds", "0.1", "--stir", "0.05", "--json"]
    assert main(base) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    tr = out["path_ns_per_floe_step"]
    if taichi_ice.runtime.cpu_threads() >= 2:
        assert set(tr) == {"serial", "pipelined"}
        faster = "cpu-serial" if tr["serial"] < tr["pipelined"] else "cpu-pipelined"
        assert out["execution"] == faster
        assert out["ns_per_floe_step"] == min(tr.values())
    else:
        assert (tr, out["execution"]) == ({}, "cpu-serial")
    for flag, ex in (("--no-pipeline", "cpu-serial"), ("--pipeline", "cpu-pipelined")):
        if ex == "cpu-pipelined" and taichi_ice.runtime.cpu_threads() < 2:
            continue
        assert main(base + [flag]) == 0
        out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert (out["execution"], out["path_ns_per_floe_step"]) == (ex, {}), flag
