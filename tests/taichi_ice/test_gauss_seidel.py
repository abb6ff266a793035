"""The contact solve's Gauss-Seidel passes (``solver.scheme = "gauss-seidel"``).

What must hold:

* the exact shortcuts stay exact (the quiet-unit skip is argued afresh for one buffer, see
  :func:`taichi_ice.solver.contact.solve_pass`): the run with them equals the run without
  them bit for bit, in a stirred field and with a DP vessel;
* the pipelined step gives the one-thread result bit for bit (the pass schedule keeps the
  sequential order of the passes and of the units within a pass);
* it converges faster than the Jacobi passes: a period solved with 5 Gauss-Seidel passes
  leaves less error in the load on the vessel than one solved with 10 Jacobi passes (the
  error against 200 Gauss-Seidel passes from the same state, averaged over states along a
  DP run), and it holds a two-floe stack
  at 0.99 of the friction limit with the default 10 passes, where 10 Jacobi passes let it
  slide (tests/taichi_ice/test_ice_friction.py);
* the paths that cannot keep the order refuse it with a clear error.
"""

import numpy as np
import pytest
import taichi as ti

import taichi_ice.kernels as K
from taichi_ice import IceTank, SolverParams, TankParams

from .test_field_dynamics import _stirred_run, _tow_run
from .test_ice_friction import MU_D, SLIDE_RTOL, STICK_SPEED_TOL, stack_run

GS = "gauss-seidel"
POSE_KEYS = ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch")


def test_gauss_seidel_skips_are_exact_in_a_moving_field():
    """Every floe translating and spinning: with Gauss-Seidel passes the quiet-unit and
    open-unit skips (and the narrow phase's shortcuts) leave the run bit for bit that of the
    run without any shortcut. The scheme does change the run (else this would test the
    Jacobi passes again)."""
    s1, r1, c1 = _stirred_run(True, scheme=GS)
    s2, r2, c2 = _stirred_run(False, scheme=GS)
    s0, _r0, _c0 = _stirred_run(True)
    assert r1.kinetic_energy_ice > 0.0
    assert c1["quiet"] > 10_000 and c2["quiet"] == 0
    assert c1["idle"] > 1_000 and c2["idle"] == 0
    for k in POSE_KEYS:
        assert np.array_equal(s1[k], s2[k]), k
    assert r1.max_penetration == r2.max_penetration
    assert not np.array_equal(s0["velocity_t"], s1["velocity_t"])


def test_gauss_seidel_paths_and_skips_agree_with_a_dp_vessel():
    """The DP vessel pushed into a packed field (its velocity changes within the step, so
    it is a body of the solve): the one-thread run with the shortcuts, the one without them
    and the pipelined run (both threads sharing the passes) agree bit for bit, in poses,
    velocities, loads and, between the two paths with shortcuts, in the units skipped."""
    import taichi_ice

    s1, l1, st1 = _tow_run(False, with_stats=True, mode="dp", scheme=GS)
    s2, l2, st2 = _tow_run(False, with_stats=True, mode="dp", scheme=GS, skip_still=False)
    assert np.abs(l1).max() > 0.0 and st1["late"] == 0
    for k in POSE_KEYS:
        assert np.array_equal(s1[k], s2[k]), k
    assert np.array_equal(l1, l2)
    if taichi_ice.runtime.cpu_threads() < 2:
        pytest.skip("the pipelined step needs two threads in Taichi's pool")
    s3, l3, st3 = _tow_run(False, with_stats=True, mode="dp", scheme=GS, pipeline=True)
    assert (st1["execution"], st3["execution"]) == ("cpu-serial", "cpu-pipelined")
    for k in ("splits", "n_floes", "late", "quiet", "idle"):
        assert st1[k] == st3[k], k
    assert st1["quiet"] > 0
    for k in POSE_KEYS:
        assert np.array_equal(s1[k], s3[k]), k
    assert np.array_equal(l1, l3)


def _state(s):
    return {k: f.to_numpy() for k, f in vars(s).items()
            if isinstance(f, (ti.Field, ti.MatrixField))}


def _restore(s, st):
    for k, a in st.items():
        getattr(s, k).from_numpy(a)


#: Gauss-Seidel passes whose error in the load on the vessel must be below that of the
#: default 10 Jacobi passes (the pass count data/dypic/case1.toml and case2.toml ship)
FEWER_GS_PASSES = 5
#: states along the run (every 0.5 s) over which the errors are averaged: one state's error
#: jumps with every contact that switches between stick and slip or opens (measured on this
#: scene against 300 passes: 10 Jacobi passes 0.01 to 0.22 of the load, 5 Gauss-Seidel ones
#: below 0.001 to 0.066)
N_STATES = 8


def test_gauss_seidel_converges_in_fewer_passes_than_jacobi():
    """The DP vessel pushed into a packed field: at 8 states along the run, one period (5
    steps) from the state with each scheme and pass count, the load on the vessel compared
    with that of 200 Gauss-Seidel passes from the same state. The mean relative error of 5
    Gauss-Seidel passes is below that of 10 Jacobi passes (when written: 0.026 against
    0.071; 10 Gauss-Seidel passes 0.014, 20 Jacobi passes 0.046), and each scheme's error
    falls with more passes (so the reference is what they tend to)."""
    from taichi_ice.bench import remove_overlapping_floes
    from taichi_ice.hull import drillship_hull

    from .test_field_dynamics import packed_field

    f = packed_field(seed=3, L=14.0, W=5.0)
    hull = drillship_hull()
    eta = np.array([3.8, -2.5, 0.0])
    f = remove_overlapping_floes(f, hull.vertices_b + eta[:2], margin=0.01)
    tank = IceTank(f, hull, tank=TankParams(14.0, 5.0), solver=SolverParams(scheme=GS))
    tank.reset_vessel(eta, [0.3, 0.0, 0.0], mode="dp")
    m, s = tank.m, tank.s
    gs_slot = int(m.gi[K.GAUSS_SEIDEL])
    steps = int(round(0.05 / tank.solver.dt))
    configs = ((GS, FEWER_GS_PASSES), (GS, 10), ("jacobi", 10), ("jacobi", 20))
    err = {c: [] for c in configs}

    def load(st, scheme, iters):
        """The vessel's ice load over one period from state ``st``."""
        _restore(s, st)
        m.gi[K.GAUSS_SEIDEL] = K.gauss_seidel_slot(scheme, iters)
        K.k_advance_serial(m, s, steps, iters, 0)  # the pass count: a run-time argument
        return s.hacc.to_numpy()[K.H_ICE:K.H_ICE + 3] - st["hacc"][K.H_ICE:K.H_ICE + 3]

    for _ in range(N_STATES):
        tank.advance(0.5, tau_b=[2.0e3, 0.0, 5.0e2])
        st = _state(s)
        ref = load(st, GS, 200)
        assert np.linalg.norm(ref) > 0.0
        for c in configs:
            err[c].append(np.linalg.norm(load(st, *c) - ref) / np.linalg.norm(ref))
        _restore(s, st)
        m.gi[K.GAUSS_SEIDEL] = gs_slot
    tank.close()
    mean = {c: float(np.mean(e)) for c, e in err.items()}
    assert mean[(GS, FEWER_GS_PASSES)] < mean[("jacobi", 10)], mean
    assert mean[(GS, 10)] < mean[(GS, FEWER_GS_PASSES)], mean
    assert mean[("jacobi", 20)] < mean[("jacobi", 10)], mean


def test_gauss_seidel_holds_a_stack_near_the_friction_limit_and_slides_by_coulomb():
    """The two-floe stack of test_ice_friction: at 0.99 mu_s the default 10 passes hold it
    with Gauss-Seidel (10 Jacobi passes do not: the strict xfail there), and above the limit
    the top floe slides with Coulomb's acceleration."""
    snap, *_ = stack_run(0.99, 10, scheme=GS)
    assert np.all(np.abs(snap["velocity_t"][:, 0]) < STICK_SPEED_TOL)
    for ratio in (1.2, 2.0):
        snap, v_a, ft, fn = stack_run(ratio, 10, scheme=GS)
        a_coulomb = (ft - MU_D * fn) / snap["mass"][0]
        assert (snap["velocity_t"][0, 0] - v_a) / 1.0 == pytest.approx(a_coulomb,
                                                                        rel=SLIDE_RTOL)


def test_gauss_seidel_refused_where_the_order_cannot_be_kept():
    """A parallel loop over the units cannot keep the passes' order: the threaded CPU path
    refuses the scheme when the parameters are made, naming both keys; an unknown scheme
    names the allowed ones."""
    with pytest.raises(ValueError, match=r"solver.scheme='gauss-seidel' with "
                                         r"solver.cpu_parallel=true"):
        SolverParams(scheme=GS, cpu_parallel=True)
    with pytest.raises(ValueError, match=r"solver.scheme='gs': allowed 'jacobi' or "
                                         r"'gauss-seidel'"):
        SolverParams(scheme="gs")
