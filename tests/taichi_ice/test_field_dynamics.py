"""Packed fields: no lasting penetration, no energy gain, no NaN; grid == brute force;
determinism."""

import numpy as np
import pytest

import taichi_ice.kernels as K
from taichi_ice import IceParams, IceTank, SolverParams, TankParams, WaterParams
from taichi_ice.field import FloeSizeDistribution, generate_ice_field

from .conftest import NO_DRAG, hand_field, square

#: penetration bound at the start of any step (m): the slop is 0.5 mm; floes are ~0.4 m
PEN_BOUND = 5e-3
#: kinetic energy may not grow by more than this relative amount between checks
KE_GAIN_RTOL = 1e-9


def packed_field(seed=1, L=10.0, W=5.0, c=0.8, d=0.4):
    return generate_ice_field(L, W, c, 0.0287, FloeSizeDistribution("uniform", d, 0.1 * d,
                                                                     0.5 * d, 1.5 * d), seed)


def test_packed_field_at_rest_10s():
    f = packed_field()
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0))
    res = tank.advance(10.0)
    assert res.max_penetration < PEN_BOUND
    assert res.kinetic_energy_ice == 0.0
    snap = tank.snapshot()
    assert np.all(np.isfinite(snap["position_t"]))
    assert np.array_equal(snap["position_t"], np.asarray(f.position_t))
    tank.close()


@pytest.mark.parametrize("tol", [0.0, 1e-4], ids=["exact", "tolerance"])
def test_packed_field_stirred_no_energy_gain(tol):
    """Random initial velocities, no water drag: collisions (e = 0.1) and friction may only
    remove energy; the split-impulse position correction must not add any, and neither may
    the solve's velocity tolerance (a contact that keeps its impulses keeps what an earlier
    pass or step found)."""
    f = packed_field(seed=2)
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=0.1),
                   water=WaterParams(**NO_DRAG), solver=SolverParams(tolerance=tol))
    rng = np.random.default_rng(0)
    n = f.n_floes
    tank.set_floe_velocity(rng.normal(0, 0.1, (n, 2)), rng.normal(0, 0.2, n))
    ke = [tank.kinetic_energy()]
    pen = []
    for _ in range(10):
        r = tank.advance(1.0)
        ke.append(r.kinetic_energy_ice)
        pen.append(r.max_penetration)
    ke = np.array(ke)
    assert np.all(np.diff(ke) <= KE_GAIN_RTOL * ke[0])
    assert ke[-1] < 0.9 * ke[0]
    assert max(pen[1:]) < PEN_BOUND
    assert r.contact_overflow == 0
    tank.close()


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("serial", [True, False], ids=["serial", "threaded"])
def test_grid_equals_brute_force(seed, serial):
    """Random overlapping scenes: the grid finds exactly the brute-force candidate pairs."""
    import taichi as ti

    rng = np.random.default_rng(seed)
    f = packed_field(seed=seed + 10)
    n = f.n_floes
    pos = np.column_stack([rng.uniform(0, 10, n), rng.uniform(-5, 0, n)])
    f2 = type("F", (), dict(vertices=f.vertices, n_vertices=f.n_vertices, position_t=pos,
                            angle=rng.uniform(0, 6.3, n), thickness=f.thickness))
    tank = IceTank(f2, None, tank=TankParams(10.0, 5.0))
    tank.s.si[K.N_REBUILD] = 1
    K.k_broadphase(tank.m, tank.s, serial)
    out_g = ti.field(ti.i32, shape=tank.capacity)
    out_b = ti.field(ti.i32, shape=tank.capacity)
    tg = K.k_grid_pairs(tank.m, tank.s, out_g)
    tb = K.k_brute_pairs(tank.m, tank.s, out_b)
    assert tg == tb > 0
    assert np.array_equal(out_g.to_numpy(), out_b.to_numpy())
    tank.close()


def _tow_run(cpu_parallel=False, flexural_strength=None, with_stats=False, skip_still=True,
             mode="towing", tolerance=0.0, pipeline=False, split=None, solo=False,
             scheme="jacobi"):
    from taichi_ice.bench import remove_overlapping_floes
    from taichi_ice.hull import drillship_hull

    f = packed_field(seed=3, L=14.0, W=5.0)
    hull = drillship_hull()
    eta = np.array([3.8, -2.5, 0.0])
    poly = hull.vertices_b + eta[:2]
    f = remove_overlapping_floes(f, poly, margin=0.01)
    ice = IceParams() if flexural_strength is None else \
        IceParams(flexural_strength=flexural_strength)
    tank = IceTank(f, hull, tank=TankParams(14.0, 5.0), ice=ice,
                   solver=SolverParams(cpu_parallel=cpu_parallel, tolerance=tolerance,
                                       cpu_pipeline=pipeline, scheme=scheme))
    if not skip_still:
        tank.m.gi[K.SKIP_STILL] = 0
    if split is not None:
        tank.s.duo[K.DU_FIX] = split + 1
    if solo:
        tank.s.duo[K.DU_SOLO] = 1
    tank.reset_vessel(eta, [0.3, 0.0, 0.0], mode=mode)
    # dp: a surge force and a yaw moment, so the ice's impulses on the vessel feed
    # back into its velocity within the step (the vessel is then a body of the solve)
    tau = None if mode == "towing" else [2.0e3, 0.0, 5.0e2]
    res = [tank.advance(0.5, tau_b=tau) for _ in range(4)]
    loads = [r.tau_ice_b for r in res]
    snap = tank.snapshot()
    si = tank.s.si.to_numpy()
    stats = dict(execution=tank.execution, steps=tank.step_count,
                 splits=sum(r.splits for r in res), n_floes=tank.n_floes,
                 late=int(si[K.N_LATE]), quiet=int(si[K.N_QUIET]), idle=int(si[K.N_IDLE]),
                 split=int(tank.s.duo[K.DU_K]))
    tank.close()
    if with_stats:
        return snap, np.array(loads), stats
    return snap, np.array(loads)


@pytest.mark.parametrize("flexural_strength,mode,tolerance",
                         [(None, "towing", 0.0), (3.0e2, "towing", 0.0), (None, "dp", 0.0),
                          (None, "dp", 1e-4)],
                         ids=["no-breaking", "thin-ice-breaking", "dp-vessel",
                              "dp-vessel-tolerance"])
def test_serial_path_equals_threaded_path(flexural_strength, mode, tolerance):
    """The one-thread path (whole periods in one launch, the CPU default: the phases of a
    step streamed over the grid lines, :func:`taichi_ice.solver.step.step_streamed`) and the
    threaded path (one parallel loop per phase, one phase after the other) compute the same
    arithmetic with order-free fixed-point reductions: bit-identical poses, velocities and
    hull loads. The weak-ice case also checks that the serial launch stops after a step that
    flags a floe, so the splits (and thus the floe count) are the same as when the host
    checks after every step; the DP case, a vessel whose velocity the ice changes
    within the step (the floes touching it are integrated at the end of the streamed step).
    No contact with the vessel came after the streamed step took the vessel's contacts as
    complete (its bound on the vessel's reach held). With ``solver.tolerance`` a unit's update
    is still a function of its own inputs only, so the paths stay equal."""
    s1, l1, st1 = _tow_run(False, flexural_strength, with_stats=True, mode=mode,
                           tolerance=tolerance)
    s2, l2, st2 = _tow_run(True, flexural_strength, with_stats=True, mode=mode,
                           tolerance=tolerance)
    assert (st1["execution"], st2["execution"]) == ("cpu-serial", "cpu-threaded")
    assert st1["steps"] == st2["steps"] == 200
    assert st1["late"] == 0
    assert np.abs(l1).max() > 0.0
    if flexural_strength is not None:
        assert st1["splits"] > 0
    assert (st1["splits"], st1["n_floes"]) == (st2["splits"], st2["n_floes"])
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k
    assert np.array_equal(l1, l2)


@pytest.mark.parametrize("flexural_strength,mode,split,solo,share",
                         [(None, "dp", None, False, None), (None, "dp", 0, False, None),
                          (None, "dp", 9, False, None), (3.0e2, "towing", 4, False, None),
                          (None, "towing", None, True, None),
                          (None, "dp", None, False, (1, 0)), (None, "dp", 3, False, (4, 1))],
                         ids=["dp-adaptive", "dp-split-0", "dp-split-9", "breaking-split-4",
                              "solo", "dp-one-block-ascending", "dp-four-blocks-descending"])
def test_pipelined_path_equals_serial_path(flexural_strength, mode, split, solo, share,
                                           monkeypatch):
    """The pipelined step (``solver.cpu_pipeline``: the streamed step on two threads, thread
    0 walking the grid and solving blocks of the first ``k`` Jacobi passes between lines,
    thread 1 solving blocks of any pass, the integration and the vessel; a pass's block to
    whichever thread takes the pass's lock) gives the one-thread step's result bit for bit:
    poses, velocities, hull loads, splits, and the quiet and open unit counts (each thread
    counts apart; thread 1 adds its counts at the end of a step). For the adaptive ``k`` (it
    moves while the run goes), no pass for thread 0 while it walks (``k = 0``), all but the
    last (``k = 9``), and thread 0 alone (the fallback when the second thread does not
    join). With floes breaking, a launch stops after a flagging step on both threads. The
    pass sharing's two run-time choices (``batch``: blocks per take of a pass's lock;
    ``order``: the second thread scans the passes from the last one down) are run at the
    shipped defaults and at both other corners."""
    import taichi_ice

    if share is not None:
        monkeypatch.setattr(K, "SHARE_BATCH", share[0])
        monkeypatch.setattr(K, "SHARE_ORDER", share[1])

    if taichi_ice.runtime.cpu_threads() < 2:
        pytest.skip("the pipelined step needs two threads in Taichi's pool")
    s1, l1, st1 = _tow_run(False, flexural_strength, with_stats=True, mode=mode)
    s2, l2, st2 = _tow_run(False, flexural_strength, with_stats=True, mode=mode,
                           pipeline=True, split=split, solo=solo)
    assert (st1["execution"], st2["execution"]) == ("cpu-serial", "cpu-pipelined")
    assert st1["steps"] == st2["steps"] == 200
    assert np.abs(l1).max() > 0.0
    if flexural_strength is not None:
        assert st1["splits"] > 0
    if split is not None:
        assert st2["split"] == split
    for k in ("splits", "n_floes", "late", "quiet", "idle"):
        assert st1[k] == st2[k], k
    assert st1["quiet"] > 0
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k
    assert np.array_equal(l1, l2)


def test_a_tank_from_the_pool_starts_with_clear_pipeline_slots():
    """Tanks of one field-shape bucket share their Taichi fields through a pool. The
    pipelined step's slots (``s.duo``: the host's knobs ``DU_FIX`` and ``DU_SOLO``, the
    adaptive split ``DU_K``) must start cleared in the next tank: before they were cleared,
    one tank with ``DU_SOLO`` set made every later pipelined tank in the process run on one
    thread (results still equal, so no result test saw it)."""
    f = packed_field(seed=3, L=14.0, W=5.0)
    t1 = IceTank(f, None, tank=TankParams(14.0, 5.0))
    for q, val in ((K.DU_SOLO, 1), (K.DU_FIX, 5), (K.DU_K, 7), (K.DU_WAIT_B, 99)):
        t1.s.duo[q] = val
    slots = t1.s.duo
    t1.close()
    t2 = IceTank(f, None, tank=TankParams(14.0, 5.0))
    assert t2.s.duo is slots  # the same fields came back (else this shows nothing)
    assert not t2.s.duo.to_numpy().any()
    t2.close()


def test_determinism_two_runs_identical():
    s1, l1 = _tow_run()
    s2, l2 = _tow_run()
    assert np.abs(l1).max() > 0.0  # the hull did push ice
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k
    assert np.array_equal(l1, l2)


@pytest.mark.parametrize("flexural_strength", [None, 3.0e2],
                         ids=["no-breaking", "thin-ice-breaking"])
def test_still_floe_skips_are_exact(flexural_strength):
    """Floes whose pose the last step left bit-for-bit unchanged keep their world vertices,
    untouched floes skip clearing their (zero) impulse totals, and a neighbour pair found
    separated last step is skipped while neither floe moves. These are exact shortcuts: the
    run with them equals the run without them bit for bit, with the hull pushing ice (moving
    and resting floes side by side) and with floes breaking (new floes, rebuilt lists)."""
    s1, l1, st1 = _tow_run(False, flexural_strength, with_stats=True)
    s2, l2, st2 = _tow_run(False, flexural_strength, with_stats=True, skip_still=False)
    assert np.abs(l1).max() > 0.0
    assert (st1["splits"], st1["n_floes"]) == (st2["splits"], st2["n_floes"])
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k
    assert np.array_equal(l1, l2)
    # the shortcut did apply: most of the field never moved
    v = np.linalg.norm(s1["velocity_t"], axis=1)
    assert np.count_nonzero(v == 0.0) > 0.5 * v.size


def _stirred_run(skip_still, steps=150, tolerance=0.0, scheme="jacobi", iterations=10):
    f = packed_field(seed=4)
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=0.1),
                   solver=SolverParams(tolerance=tolerance, scheme=scheme,
                                       iterations=iterations))
    if not skip_still:
        tank.m.gi[K.SKIP_STILL] = 0
    rng = np.random.default_rng(3)
    n = f.n_floes
    tank.set_floe_velocity(rng.normal(0, 0.05, (n, 2)), rng.normal(0, 0.3, n))
    res = tank.advance(steps * tank.solver.dt)
    # in that period: contact units the solve skipped as quiet, open units it left as they
    # were, and neighbour pairs whose cached separation a rebuild of the lists kept
    si = tank.s.si.to_numpy()
    counts = dict(quiet=int(si[K.N_QUIET]), idle=int(si[K.N_IDLE]), kept=int(si[K.N_KEPT]))
    # the grid line (of the last rebuild) of each listed unit's floe, in list order
    gi = tank.m.gi.to_numpy()
    line_len = gi[K.NCY] if gi[K.GRID_COLS] == 1 else gi[K.NCX]
    ul = tank.s.ul.to_numpy()[:int(si[K.N_UNITS])]
    counts["lines"] = tank.s.floe_cell.to_numpy()[ul[:, K.UL_A]] // line_len
    # the last step's units: whether the solve computed their effective masses (UL_MASS),
    # and the normal effective mass in the record of each unit's first point
    cf = tank.s.cf.to_numpy()
    first = tank.s.cbase.to_numpy()[ul[:, K.UL_A]] + ul[:, K.UL_K]
    counts["massed"] = (ul[:, K.UL_FL] & K.UL_MASS) != 0
    counts["kn"] = cf[first, K.KN]
    snap = tank.snapshot()
    tank.close()
    return snap, res, counts


def test_motion_bound_skip_is_exact_in_a_moving_field():
    """Every floe translating and spinning in a packed field: pairs skipped on the motion
    bound (separation at the last test minus the largest possible approach since) are exactly
    the pairs the full test would have found separated, and contact units skipped as quiet in
    the solve (no impulse of theirs and no velocity of their bodies changed in the previous
    pass) are exactly those whose update would have changed nothing, so the run equals the
    run without any shortcut bit for bit. A too-optimistic bound would miss a contact, and a
    quiet unit skipped wrongly would keep an impulse the full solve changes."""
    s1, r1, c1 = _stirred_run(True)
    s2, r2, c2 = _stirred_run(False)
    assert r1.kinetic_energy_ice > 0.0
    # the quiet skip did apply (many of a moving field's contacts are speculative ones that
    # carry no impulse), and only with the shortcuts on; the same for open units left as
    # they were and for pair caches kept across a rebuild of the neighbour lists
    assert c1["quiet"] > 10_000 and c2["quiet"] == 0  # 82 520 of them when this was written
    assert c1["idle"] > 1_000 and c2["idle"] == 0  # 23 050
    assert c1["kept"] > 1_000 and c2["kept"] == 0  # 11 751
    # the narrow phase lists the units in space order, grid line by grid line (what keeps
    # the serial pass schedule local), not in floe order
    for c in (c1, c2):
        assert np.all(np.diff(c["lines"]) >= 0) and np.unique(c["lines"]).size > 3
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k
    assert r1.max_penetration == r2.max_penetration


@pytest.mark.parametrize("scheme", ["jacobi", "gauss-seidel"])
def test_open_units_are_left_alone_from_the_first_pass(scheme):
    """An open unit (every impulse zero, every point's normal and split rows at the clamp: a
    speculative contact that does not close within the step) is left as it is from the first
    pass on, and the effective masses of its points are computed only when a pass first
    updates it (``UL_MASS``). Since they depend only on the step's geometry, a unit updated
    first in a later pass gets the same masses, so the run equals the run without the
    shortcuts bit for bit. With one pass per step every open unit is one of the first pass:
    before this shortcut the count was 0 there (the first pass updated every unit)."""
    for iters in (1, 5):
        s1, r1, c1 = _stirred_run(True, steps=60, scheme=scheme, iterations=iters)
        s2, r2, c2 = _stirred_run(False, steps=60, scheme=scheme, iterations=iters)
        assert c2["idle"] == 0 and c1["idle"] > 1_000, iters  # 1 pass, Jacobi: 2 875
        for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
            assert np.array_equal(s1[k], s2[k]), (iters, k)
        assert r1.max_penetration == r2.max_penetration
        # without the shortcuts every unit is updated, with its masses; with them some units
        # stay open all step and never have their masses computed (the record keeps the
        # narrow phase's 0), and every unit that was updated has them (> 0: floes move)
        assert c2["massed"].all() and np.all(c2["kn"] > 0.0)
        m = c1["massed"]
        assert 0 < np.count_nonzero(~m) < m.size, iters
        assert np.all(c1["kn"][m] > 0.0) and np.all(c1["kn"][~m] == 0.0)


#: the least gain in quiet unit-passes the 1e-4 m/s tolerance must give on the stirred field
#: (measured 1.21x; a tolerance that no longer quieted converged units would give 1.0x)
TOLERANCE_QUIET_GAIN = 1.1


def test_solver_tolerance_keeps_the_skips_exact_and_saves_passes():
    """With ``solver.tolerance`` a contact unit whose update would change no impulse by more
    than the tolerance keeps its impulses and goes quiet. That is still a function of the
    unit's own inputs, so the exact shortcuts stay exact (the run with them equals the run
    without them, bit for bit), and many more unit-passes are skipped than in the exact
    solve (the saving the tolerance is for)."""
    s0, r0, c0 = _stirred_run(True)
    s1, r1, c1 = _stirred_run(True, tolerance=1e-4)
    s2, r2, c2 = _stirred_run(False, tolerance=1e-4)
    assert c2["quiet"] == 0 and c1["quiet"] > 0
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k
    assert r1.max_penetration == r2.max_penetration
    # the tolerance changes the run (else the test would not test it) ...
    assert not np.array_equal(s0["velocity_t"], s1["velocity_t"])
    # ... and saves passes: quiet unit-passes 139 473 exact, 168 657 with 1e-4 m/s (1.21x)
    # since the twenty-fourth round (82 541 and 117 020 before it: then every contact inside
    # the margin held its floes, so fewer units went quiet in the exact solve)
    assert c1["quiet"] > TOLERANCE_QUIET_GAIN * c0["quiet"]


def test_solver_tolerance_leaves_the_vessel_contacts_exact():
    """The towed hull pushes two lone floes (no floe touches another floe or a wall): with
    ``solver.tolerance`` every contact unit is a vessel contact, which the tolerance leaves
    alone, so the run equals the exact run bit for bit (poses, velocities and the loads on
    the hull)."""
    from taichi_ice.hull import drillship_hull

    eta = np.array([3.8, -2.5, 0.0])
    out = []
    for tol in (0.0, 1e-4):
        f = hand_field([square(0.5), square(0.4)], [[7.1, -2.3], [7.3, -2.85]])
        tank = IceTank(f, drillship_hull(), tank=TankParams(14.0, 5.0),
                       solver=SolverParams(tolerance=tol))
        tank.reset_vessel(eta, [0.3, 0.0, 0.0], mode="towing")
        loads = np.array([tank.advance(0.5).tau_ice_b for _ in range(6)])
        out.append((tank.snapshot(), loads))
        tank.close()
    (s0, l0), (s1, l1) = out
    assert np.abs(l0).max() > 0.0  # the hull did push them
    assert np.all(np.linalg.norm(s0["velocity_t"], axis=1) > 0.01)
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s0[k], s1[k]), k
    assert np.array_equal(l0, l1)


def _live_records(tank):
    """This step's contact records (rows of ``s.cf``) and the parameters they were built with."""
    _a, idx = tank._record_index()
    prm = tank.m.prm.to_numpy()
    return tank.s.cf.to_numpy()[idx], prm[K.BETA], prm[K.SLOP], prm[K.DT]


def test_records_hold_the_step_constants_of_the_passes():
    """The narrow phase stores in each record what every Jacobi pass used to recompute: the
    horizontal tangent of ``tangent_basis(n)`` and the split row's target ``beta max(-sep -
    slop, 0) / dt``. They must be bit for bit what those expressions give (numpy, the same
    IEEE operations in the same order; fast_math is off), or the solve would no longer be
    the one the other tests were written against. Three scenes: the walled field (planar
    floe-floe and wall contacts), the towed hull (3-D normals on the sloped bow, floes
    pushed down) and two squares set 5 mm into each other."""
    from taichi_ice.bench import bench_scene

    _s, _r, _c, p = _walled_run(False)
    recs = [(p["cf"], p["beta"], p["slop"], p["dt"])]
    tank = bench_scene(4000)
    tank.advance(6.0)
    recs.append(_live_records(tank))
    tank.close()
    # two squares overlapping by 5 mm: the first step's records penetrate beyond the slop
    tank = IceTank(hand_field([square(0.5), square(0.5)], [[2.0, -2.0], [2.495, -2.0]]), None,
                   tank=TankParams(5.0, 4.0))
    tank.advance(tank.solver.dt)
    recs.append(_live_records(tank))
    tank.close()
    n_penetrating = n_3d = 0
    for rec, beta, slop, dt in recs:
        assert rec.shape[0] >= 2
        nx, ny = rec[:, K.NX], rec[:, K.NY]
        h = np.sqrt(nx * nx + ny * ny)
        big = h > 1.0e-9
        t1x = np.where(big, -ny / np.where(big, h, 1.0), 1.0)
        t1y = np.where(big, nx / np.where(big, h, 1.0), 0.0)
        assert np.array_equal(rec[:, K.T1X], t1x) and np.array_equal(rec[:, K.T1Y], t1y)
        tgp = beta * np.maximum(-rec[:, K.SEP] - slop, 0.0) / dt
        assert np.array_equal(rec[:, K.TGP], tgp)
        n_penetrating += np.count_nonzero(tgp)
        n_3d += np.count_nonzero(rec[:, K.NZ])
    assert n_penetrating > 0  # the split target is not only its zero branch
    assert n_3d > 0  # nor the tangent only that of horizontal normals


def _walled_run(cpu_parallel):
    """A stirred packed field driven against the tank's walls: floe-floe and wall contacts."""
    f = packed_field(seed=5)
    tank = IceTank(f, None, tank=TankParams(10.0, 5.0), ice=IceParams(restitution=0.1),
                   solver=SolverParams(cpu_parallel=cpu_parallel))
    rng = np.random.default_rng(7)
    n = f.n_floes
    x = np.asarray(f.position_t)
    # every floe pushed towards its nearest wall (plus noise), so the walls carry load
    centre = np.array([5.0, -2.5])
    tank.set_floe_velocity(0.1 * np.sign(x - centre) + rng.normal(0, 0.03, (n, 2)),
                           rng.normal(0, 0.3, n))
    res = tank.advance(1.0)
    contacts = tank.contacts()
    records = dict(base=tank.s.cbase.to_numpy()[:n].astype(np.int64),
                   cn=tank.s.cn.to_numpy()[:n].astype(np.int64),
                   top=int(tank.s.si.to_numpy()[K.N_CTOP]),
                   order=tank.s.sorted_id.to_numpy()[:n], per_floe=tank.s.max_contacts)
    cf, beta, slop, dt = _live_records(tank)
    records.update(cf=cf, beta=beta, slop=slop, dt=dt)
    snap = tank.snapshot()
    tank.close()
    return snap, res, contacts, records


def test_contact_records_packed_and_equal_across_paths():
    """The contact records are flat arrays: the serial step packs each floe's records right
    after those of the floe before it in the walk (cell order), the threaded path gives
    floe ``a`` the fixed range ``a * max_contacts ..``. Packed, the ranges of the floes in
    walk order follow each other without gap or overlap and end at the packed count
    (an overlap would let one floe's records overwrite another's: a wall contact counted
    late did so once). Both layouts hold the same contacts, bit for bit, and the same run."""
    s1, r1, c1, p1 = _walled_run(False)
    s2, r2, c2, p2 = _walled_run(True)
    assert np.count_nonzero(c1["b"] == -1) > 10  # the walls carry contacts
    assert np.count_nonzero(c1["b"] >= 0) > 100  # and so do floe pairs
    order = p1["order"]
    base, cn = p1["base"][order], p1["cn"][order]
    assert base[0] == 0 and np.array_equal(base[1:], (base + cn)[:-1])
    assert base[-1] + cn[-1] == p1["top"] == cn.sum()
    assert np.array_equal(p2["base"], np.arange(p2["base"].size) * p2["per_floe"])
    for k in c1:
        assert np.array_equal(c1[k], c2[k]), k
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k
    assert r1.max_penetration == r2.max_penetration
