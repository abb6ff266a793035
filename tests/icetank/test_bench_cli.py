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


def test_peer_cost_per_floe_step_is_from_its_wall_time_and_its_own_step_count(tmp_path,
                                                                              monkeypatch):
    """The peer's cost per floe-step comes from its printed wall time and the steps it
    really took: ``int(T / dt)``, which for T = 0.29 s at dt = 0.01 s is 28, not 29 (the
    peer script's own loop; 0.29 / 0.01 is 28.999... in floating point). Its 3-digit
    ``floe_steps_per_s`` is not used. Tolerance 1e-12: one division's rounding."""
    from icetank.bench import run_peer

    fake = tmp_path / "peer.py"
    fake.write_text(
        "def main(N_target=4000, T=5.0, dt=0.01, stir=0.0):\n"
        "    steps = int(T / dt)\n"
        "    print(f'pymunk floes={N_target - 7} dt={dt} sim_s={T} wall_s=0.811 '\n"
        "          f'realtime_factor={T / 0.811:.2f} floe_steps_per_s=1.23e+05 steps={steps}')\n")
    monkeypatch.setenv("ICETANK_PEER_SCRIPT", str(fake))
    out = run_peer(1007, 0.29, 0.05)
    assert out["steps"] == 28
    assert out["ns_per_floe_step"] == pytest.approx(0.811e9 / (1000 * 28), rel=1e-12)


def test_sweep_with_peer_runs_it_after_ours_at_every_size_and_gives_its_growth(monkeypatch,
                                                                              capsys):
    """``--sweep --peer --repeat R``: at every size of every round the peer runs right after
    ours, at the same size and stirring speed. Each row's peer figures are the medians of its
    runs that succeeded (checked against numpy), a failed run is kept as None and left out;
    the peer's growth is its last median over its first, each round's own growth is kept
    (None for the round whose run failed), and the ratio at each size is our median
    real-time factor over the peer's. ``--equal-work`` with ``--peer`` is refused: the
    peer's scene has no margin or slop to scale."""
    import icetank.bench as ib
    import taichi_ice.bench as tb

    calls = []
    monkeypatch.setattr(tb, "run_bench", _fake_bench(calls))
    sizes = [400, 1600, 6400]
    # the peer's cost per floe-step, call by call; None: a failed run
    peer_ns = iter([900.0, 2000.0, 4100.0, 700.0, None, 5200.0, 1100.0, 2600.0, 3900.0])

    def fake_peer(n, seconds, stir=0.0):
        calls.append(("peer", n, stir))
        ns = next(peer_ns)
        if ns is None:
            return {"error": "peer failed"}
        return {"floes": n - 5, "ns_per_floe_step": ns, "stir": stir,
                "realtime_factor": 1e9 / (ns * (n - 5))}

    monkeypatch.setattr(ib, "run_peer", fake_peer)
    argv = ["bench", "--sweep", ",".join(map(str, sizes)), "--stir", "0.05", "--repeat", "3",
            "--seconds", "0.1", "--peer", "--json"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    d = json.loads(out.strip().splitlines()[-1])
    want = []
    for n in sizes * 3:
        want += [(n, 0.05), ("peer", n)]
    assert [(c[0], c[1]) if c[0] != "peer" else ("peer", c[1]) for c in calls] == want
    assert all(c[2] == 0.05 for c in calls if c[0] == "peer")
    ns = np.array([[900.0, 2000.0, 4100.0], [700.0, np.nan, 5200.0],
                   [1100.0, 2600.0, 3900.0]])
    med = np.nanmedian(ns, axis=0)
    rows = d["sweep"]
    for k, r in enumerate(rows):
        p = r["peer_pymunk"]
        assert p["ns_per_floe_step"] == pytest.approx(med[k], rel=1e-15)
        runs = [None if np.isnan(x) else x for x in ns[:, k]]
        assert p["ns_per_floe_step_runs"] == runs
        rtf = np.median([1e9 / (x * (sizes[k] - 5)) for x in ns[:, k] if not np.isnan(x)])
        assert p["realtime_factor"] == pytest.approx(rtf, rel=1e-15)
        assert p["ratio_to_peer"] == pytest.approx(r["realtime_factor"] / rtf, rel=1e-15)
    assert d["peer_growth"] == pytest.approx(med[-1] / med[0], rel=1e-15)
    assert d["peer_growth_runs"] == pytest.approx(ns[:, -1] / ns[:, 0], rel=1e-15)
    assert "peer pymunk's growth from 395 to 6395 floes" in out and "(1 failed)" in out
    calls.clear()
    assert main(argv + ["--equal-work"]) == 2
    assert "--equal-work" in capsys.readouterr().err and calls == []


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


def _fake_bench(calls):
    """A stand-in for ``taichi_ice.bench.run_bench`` that records each call and returns
    figures that differ from call to call (so that a median over the wrong runs shows)."""
    def run_bench(n, seconds=5.0, *, stir=0.0, profile=False, solver_kw=None, **kw):
        k = len(calls)
        calls.append((n, stir, profile, solver_kw))
        ns = 100.0 + n / 50.0 + (37 * k) % 23
        return dict(floes=n - 3, ns_per_floe_step=ns, realtime_factor=1e9 / (ns * n),
                    contacts_per_floe=0.5 + 0.01 * k,
                    execution=("cpu-serial", "cpu-pipelined")[k % 2],
                    kernel_opt="fast", path_ns_per_floe_step={}, phase_ms_per_step={},
                    stir=stir, dt=kw["dt"], iterations=kw["iterations"],
                    precision=kw["precision"], tolerance=kw["tolerance"], scheme=kw["scheme"])
    return run_bench


def test_sweep_repeats_are_rounds_over_every_size_and_medians(monkeypatch, capsys):
    """``--sweep --repeat R`` times every size once per round, in the order given, so that a
    slow spell of the machine falls on every size; each size's figure is the median of its R
    runs (checked against numpy), the growth the ratio of the last and first medians, and
    each round's own growth is kept."""
    import taichi_ice.bench as tb

    calls = []
    monkeypatch.setattr(tb, "run_bench", _fake_bench(calls))
    sizes = [400, 1600, 6400]
    assert main(["bench", "--sweep", ",".join(map(str, sizes)), "--stir", "0.05",
                 "--repeat", "3", "--seconds", "0.1", "--json"]) == 0
    out = capsys.readouterr().out
    d = json.loads(out.strip().splitlines()[-1])
    assert [c[0] for c in calls] == sizes * 3
    assert all(c[1] == 0.05 and not c[2] for c in calls)
    fake = _fake_bench([])  # the same figures again, call by call
    kw = dict(dt=0.01, iterations=10, precision="f64", tolerance=0.0, scheme="jacobi")
    ns = np.array([fake(n, **kw)["ns_per_floe_step"] for n in sizes * 3]).reshape(3, -1)
    med = np.median(ns, axis=0)
    rows = d["sweep"]
    assert [r["ns_per_floe_step"] for r in rows] == pytest.approx(med, rel=1e-15)
    assert [r["ns_per_floe_step_runs"] for r in rows] == ns.T.tolist()
    assert d["growth"] == pytest.approx(med[-1] / med[0], rel=1e-15)
    assert d["growth_runs"] == pytest.approx(ns[:, -1] / ns[:, 0], rel=1e-15)
    assert d["spread"] == pytest.approx(med.max() / med.min(), rel=1e-15)
    assert [r["execution"] for r in rows] == ["per run"] * 3
    assert "median of 3 rounds" in out and "growth in each round" in out


def test_equal_work_scales_speed_margin_and_slop_with_the_floe_length(monkeypatch, capsys):
    """``--equal-work`` runs each size as a scaled copy of the first: the stirring speed,
    ``solver.contact_margin`` and ``solver.slop`` in proportion to the floe length. Checked
    against the mean floe length (square root of the mean area) of the generated bench fields
    themselves, not against the formula. Tolerance 3 %: the fields are random Voronoi cells,
    and a few floes more or fewer than requested move the mean area by about that at 500
    floes. Without the flag every size gets the one speed and the solver's defaults."""
    import taichi_ice.bench as tb
    from taichi_ice import SolverParams
    from taichi_ice.field import standard_bench_field

    calls = []
    monkeypatch.setattr(tb, "run_bench", _fake_bench(calls))
    sizes = [500, 2000, 8000]
    argv = ["bench", "--sweep", ",".join(map(str, sizes)), "--stir", "0.04", "--seconds",
            "0.1", "--json"]
    assert main(argv + ["--equal-work"]) == 0
    d = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert d["equal_work"] is True
    stirs = np.array([c[1] for c in calls])
    margins = np.array([c[3]["contact_margin"] for c in calls])
    slops = np.array([c[3]["slop"] for c in calls])
    assert [r["stir"] for r in d["sweep"]] == stirs.tolist()
    default = SolverParams()
    assert (stirs[0], margins[0], slops[0]) == (0.04, default.contact_margin, default.slop)
    length = np.array([np.sqrt(standard_bench_field(n, seed=0).area.mean()) for n in sizes])
    for scaled in (stirs, margins, slops):
        per_length = scaled / length
        assert per_length == pytest.approx(per_length[0], rel=0.03)
    calls.clear()
    assert main(argv) == 0
    capsys.readouterr()
    assert [(c[1], c[3]) for c in calls] == [(0.04, {})] * 3


def test_peer_repeats_alternate_with_ours_and_the_ratio_is_of_medians(monkeypatch, capsys):
    """``--peer --repeat R``: each of our timed runs is followed by a peer run; the ratio is
    our median real-time factor over the peer's median, a failed peer run is left out of the
    median and reported as such, and each repeat's own ratio is kept."""
    import icetank.bench as ib
    import taichi_ice.bench as tb

    calls = []
    monkeypatch.setattr(tb, "run_bench", _fake_bench(calls))
    peer_rtf = iter([0.30, None, 0.20, 0.50])

    def fake_peer(n, seconds, stir=0.0):
        calls.append(("peer", n, stir))
        r = next(peer_rtf)
        return {"error": "peer failed"} if r is None else {"floes": n, "realtime_factor": r,
                                                            "stir": stir}

    monkeypatch.setattr(ib, "run_peer", fake_peer)
    assert main(["bench", "--floes", "300", "--seconds", "0.1", "--stir", "0.05", "--peer",
                 "--repeat", "4", "--json"]) == 0
    out = capsys.readouterr().out
    d = json.loads(out.strip().splitlines()[-1])
    kinds = ["peer" if c[0] == "peer" else ("profile" if c[2] else "ours") for c in calls]
    assert kinds == ["ours", "peer"] * 4 + ["profile"]
    ours = np.array(d["realtime_factor_runs"])
    assert d["realtime_factor"] == pytest.approx(np.median(ours), rel=1e-15)
    assert d["peer_pymunk"]["realtime_factor"] == pytest.approx(np.median([0.3, 0.2, 0.5]))
    assert d["ratio_to_peer"] == pytest.approx(np.median(ours) / 0.3, rel=1e-15)
    want = [ours[0] / 0.3, None, ours[2] / 0.2, ours[3] / 0.5]
    assert [None if w is None else pytest.approx(w, rel=1e-15) for w in want] \
        == d["ratio_to_peer_runs"]
    assert "failed" in out and "(median of 4)" in out


@pytest.mark.parametrize("argv, message", [
    (["--repeat", "0"], "--repeat must be >= 1 (got 0)"),
    (["--equal-work", "--stir", "0.05"], "--equal-work"),
    (["--equal-work", "--sweep", "100,400"], "--stir > 0"),
])
def test_bad_repeat_or_equal_work_is_a_clear_input_error(argv, message, capsys):
    assert main(["bench", "--floes", "100", "--seconds", "0.1", *argv]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.slow
def test_equal_work_gives_every_size_the_same_contact_points_per_floe():
    """What ``--equal-work`` is for: a field of 4 times the floes, stirred as its scaled copy
    (:func:`taichi_ice.bench.similar_scene`), ends the timed window with the same contact
    points per floe as the reference field, while at the reference's own speed and solver
    values it has about twice as many (the smaller floes collide more often, and the margin
    and slop are larger against them). Tolerance 10 %: a count at one instant over some 1 000
    contact points (a few per cent of sampling noise), in two different random fields whose
    walls take different shares of their floes; the twenty-ninth round measured 0.494 and
    0.499 here."""
    from taichi_ice.bench import run_bench, similar_scene

    def points(n, equal):
        stir, kw = similar_scene(n, 2000, 0.05) if equal else (0.05, {})
        return run_bench(n, seconds=1.0, stir=stir, solver_kw=kw,
                         pipeline=False)["contacts_per_floe"]

    ref = points(2000, False)
    assert 0.3 < ref < 0.8  # the stirred field is in contact, not at rest or jammed
    assert points(8000, True) == pytest.approx(ref, rel=0.10)
    assert points(8000, False) > 1.5 * ref
