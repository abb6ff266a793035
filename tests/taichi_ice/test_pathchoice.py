"""The choice between the pipelined and the one-thread step (``solver.cpu_pipeline_auto``):
the chooser's plan and decisions on made-up timings, and a tank that switches paths between
its launches giving the one-thread result bit for bit."""

import numpy as np
import pytest

from taichi_ice.pathchoice import PIPELINED, SERIAL, FixedPath, PathChooser


def _drive(ch, cost, n):
    """``n`` launches of 5 steps each, ``cost[path]`` seconds per step; the paths used."""
    used = []
    for _ in range(n):
        p = ch.next_path()
        used.append(p)
        ch.record(p, cost[p] * 5, 5)
    return used


class _Machine:
    """A made-up 2-core machine with the reference machine's after-effect
    (docs/performance-log.md, "A fourteenth round"): a one-thread launch that starts within
    ``memory`` s of wall time after a pipelined launch ended runs ``slow`` times slower than in
    a run of one-thread launches."""

    def __init__(self, pipe, one, slow=1.25, memory=0.25):
        self.cost = {PIPELINED: pipe, SERIAL: one}
        self.slow, self.memory = slow, memory
        self.clock = 0.0
        self.last_pipe_end = -1e9

    def launch(self, path, steps=5):
        t = self.cost[path] * steps
        if path == SERIAL and self.clock - self.last_pipe_end < self.memory:
            t *= self.slow
        self.clock += t
        if path == PIPELINED:
            self.last_pipe_end = self.clock
        return t

    def run(self, ch, n):
        """``n`` launches chosen by ``ch``; returns the paths and the wall time."""
        used, t0 = [], self.clock
        for _ in range(n):
            p = ch.next_path()
            used.append(p)
            ch.record(p, self.launch(p), 5)
        return used, self.clock - t0


def test_the_first_check_settles_and_times_each_path():
    """The first check: the pipelined path settled (untimed launches until ``settle_s`` of
    wall time, at least one: its compilation) and timed, then the one-thread path the same
    way; then ``every`` launches on the choice; later checks measure the other path only."""
    ch = PathChooser(every=4, timed=2, margin=0.05, settle_s=12.0)  # 5 s per launch: 3 untimed
    used = _drive(ch, {PIPELINED: 1.0, SERIAL: 1.0}, 5 + 5 + 4)
    assert used[:10] == [PIPELINED] * 5 + [SERIAL] * 5
    assert ch.checks == 1 and ch.choice == PIPELINED  # equal times: the choice stays
    assert used[10:14] == [PIPELINED] * 4
    used = _drive(ch, {PIPELINED: 1.0, SERIAL: 1.0}, 5 + 4)
    assert used == [SERIAL] * 5 + [PIPELINED] * 4  # the other path only, settled
    assert ch.launches == {PIPELINED: 13, SERIAL: 10}
    assert ch.checks == 2 and ch.switches == 0
    # short launches settle for settle_max launches at most
    ch = PathChooser(every=4, timed=2, settle_s=100.0, settle_max=4)
    used = _drive(ch, {PIPELINED: 1.0, SERIAL: 1.0}, 6 + 6)
    assert used == [PIPELINED] * 6 + [SERIAL] * 6 and ch.checks == 1
    # one slow launch is enough to settle: settle_s is wall time
    ch = PathChooser(every=4, timed=2, settle_s=12.0)
    ch.record(PIPELINED, 300.0, 5)  # compilation
    assert ch.next_path() == PIPELINED
    ch.record(PIPELINED, 5.0, 5)
    ch.record(PIPELINED, 5.0, 5)
    assert ch.next_path() == SERIAL


def test_the_faster_path_is_chosen_and_a_change_is_followed():
    ch = PathChooser(every=10, timed=3, margin=0.05, settle_s=0.0)
    # the settling launches are slow (compilation) and must not count
    ch.record(PIPELINED, 500.0, 5)
    # the other core busy: the pipeline at 1.5 times one thread's time
    used = _drive(ch, {PIPELINED: 1.5e-3, SERIAL: 1.0e-3}, 3)
    ch.record(SERIAL, 300.0, 5)
    used = _drive(ch, {PIPELINED: 1.5e-3, SERIAL: 1.0e-3}, 3 + 10)
    assert used == [SERIAL] * 13
    assert ch.choice == SERIAL and ch.switches == 1
    assert ch.last_check == pytest.approx({PIPELINED: 1.5e-3, SERIAL: 1.0e-3})
    # the core free again: the pipeline 1.6 times faster; the next check switches back
    used = _drive(ch, {PIPELINED: 0.6e-3, SERIAL: 1.0e-3}, 4 + 10)
    assert used == [PIPELINED] * 14
    assert ch.choice == PIPELINED and ch.switches == 2
    assert ch.last_check == pytest.approx({PIPELINED: 0.6e-3, SERIAL: 1.0e-3})


def test_settled_checks_see_past_the_after_effect_of_the_pipeline():
    """The reason for settling: on a machine where one thread is 10 % faster in a run of its
    own but 1.25 times slower for 0.25 s after a pipelined launch, checks that alternate the
    paths launch by launch (settle_s = 0, one timed launch: what the chooser did before)
    keep the pipeline; settled checks choose one thread and save wall time. And where the
    pipeline is faster in its own run, it is kept either way."""
    pipe, one = 20e-3 / 5, 18e-3 / 5  # s per step: 20 and 18 ms per launch of 5 steps

    def wall(settle_s, timed, n=4000):
        ch = PathChooser(every=200, timed=timed, settle_s=settle_s)
        m = _Machine(pipe, one)
        _used, w = m.run(ch, n)
        return ch, w

    # the old plan: 1 untimed + 3 alternating pairs; modelled as alternating timed launches
    alt, w_alt = wall(0.0, 1)
    assert alt.choice == PIPELINED  # fooled: one thread timed in its slow state
    settled, w_settled = wall(0.3, 3)
    assert settled.choice == SERIAL
    assert settled.last_check[SERIAL] == pytest.approx(one)
    # the checks cost under 3 % here (each: 0.3 s and 3 launches on the pipeline, 10 %
    # slower, and the after-effect on the one-thread launches that follow); the fooled
    # chooser's run is about 10 % slower than one thread alone
    ideal = 4000 * 5 * one
    assert w_settled < 1.03 * ideal
    assert w_alt > 1.08 * ideal
    # the pipeline faster in its own run (16 against 18 ms): it stays
    ch = PathChooser(every=200, timed=3, settle_s=0.3)
    m = _Machine(16e-3 / 5, one)
    m.run(ch, 4000)
    assert ch.choice == PIPELINED and ch.switches == 0


def test_a_clear_difference_is_checked_less_often():
    """A check whose other path is more than ``clear`` slower doubles the launches to the
    next one, up to ``max_every``; a close check sets them back to ``every``."""
    ch = PathChooser(every=10, timed=2, settle_s=0.0, max_every=40, clear=0.25)
    # a path's first launch settles it (at least one untimed launch), then 2 timed ones
    _drive(ch, {PIPELINED: 1.0, SERIAL: 2.0}, 3 + 3)
    assert ch.checks == 1 and ch.interval == 20
    _drive(ch, {PIPELINED: 1.0, SERIAL: 2.0}, 20 + 3)
    assert ch.checks == 2 and ch.interval == 40
    _drive(ch, {PIPELINED: 1.0, SERIAL: 2.0}, 40 + 3)
    assert ch.checks == 3 and ch.interval == 40  # capped
    _drive(ch, {PIPELINED: 1.0, SERIAL: 1.1}, 40 + 3)  # close: back to every
    assert ch.checks == 4 and ch.interval == 10 and ch.choice == PIPELINED


def test_a_difference_within_the_margin_keeps_the_choice():
    """Noise of a few per cent must not flip the choice: 4 % faster is within a 5 %
    margin, 6 % is not."""
    ch = PathChooser(every=5, timed=3, margin=0.05, settle_s=0.0)
    _drive(ch, {PIPELINED: 1.0, SERIAL: 0.96}, 8)
    assert ch.choice == PIPELINED
    ch = PathChooser(every=5, timed=3, margin=0.05, settle_s=0.0)
    _drive(ch, {PIPELINED: 1.0, SERIAL: 0.94}, 8)
    assert ch.choice == SERIAL


def test_the_median_ignores_one_slow_launch():
    ch = PathChooser(every=5, timed=3, margin=0.05, settle_s=0.0)
    ch.record(PIPELINED, 1.0, 5)  # settling
    for tp in (0.6, 9.0, 0.6):  # one pipelined launch descheduled
        ch.record(PIPELINED, tp, 1)
    ch.record(SERIAL, 1.0, 5)  # settling
    for ts in (1.0, 1.0, 1.0):
        ch.record(SERIAL, ts, 1)
    assert ch.checks == 1 and ch.choice == PIPELINED


def test_chooser_input_is_checked():
    with pytest.raises(ValueError, match="every"):
        PathChooser(every=0)
    with pytest.raises(ValueError, match="timed"):
        PathChooser(timed=True)
    with pytest.raises(ValueError, match="margin"):
        PathChooser(margin=0.5)
    with pytest.raises(ValueError, match="settle_s"):
        PathChooser(settle_s=float("nan"))
    with pytest.raises(ValueError, match="max_every"):
        PathChooser(every=200, max_every=100)
    with pytest.raises(ValueError, match="clear"):
        PathChooser(clear=-0.1)
    with pytest.raises(ValueError, match="settle_max"):
        PathChooser(settle_max=0)
    ch = PathChooser()
    with pytest.raises(ValueError, match="'serial'.*'pipelined'"):
        ch.record(SERIAL, 1.0, 5)
    with pytest.raises(ValueError, match="path='both'"):
        FixedPath("both")
    fx = FixedPath(SERIAL)
    with pytest.raises(ValueError, match="'pipelined'.*'serial'"):
        fx.record(PIPELINED, 1.0, 5)


def test_a_tank_switching_paths_between_launches_equals_the_one_thread_run():
    """With ``solver.cpu_pipeline_auto`` the launches of one run go to both kernels; the
    State carries over between them, so the result must be the one-thread run's bit for
    bit (poses, velocities, heave, tilts, and the hull loads of every period). A chooser
    that checks every 3 launches, one timed launch per path, makes both run often."""
    import taichi_ice

    if taichi_ice.runtime.cpu_threads() < 2:
        pytest.skip("the pipelined step needs two threads in Taichi's pool")
    from taichi_ice import IceTank, SolverParams, TankParams
    from taichi_ice.bench import remove_overlapping_floes
    from taichi_ice.hull import drillship_hull

    from .test_field_dynamics import packed_field

    def run(auto):
        f = packed_field(seed=3, L=14.0, W=5.0)
        hull = drillship_hull()
        eta = np.array([3.8, -2.5, 0.0])
        f = remove_overlapping_floes(f, hull.vertices_b + eta[:2], margin=0.01)
        tank = IceTank(f, hull, tank=TankParams(14.0, 5.0),
                       solver=SolverParams(cpu_pipeline=auto, cpu_pipeline_auto=auto))
        if auto:
            assert isinstance(tank.path_chooser, PathChooser)
            tank.path_chooser = PathChooser(every=3, timed=1, settle_s=0.0)
        tank.reset_vessel(eta, [0.3, 0.0, 0.0], mode="dp")
        loads = np.array([tank.advance(0.05, tau_b=[2.0e3, 0.0, 5.0e2]).tau_ice_b
                          for _ in range(40)])
        snap = tank.snapshot()
        ch = tank.path_chooser
        tank.close()
        return snap, loads, ch

    s1, l1, ch1 = run(False)
    s2, l2, ch2 = run(True)
    assert ch1 is None
    assert ch2.launches[PIPELINED] >= 8 and ch2.launches[SERIAL] >= 8, ch2.launches
    assert sum(ch2.launches.values()) == 40
    assert np.abs(l1).max() > 0.0
    assert np.array_equal(l1, l2)
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k


#: floe count, stirring speed (m/s) and steps of the test of the bench's run on both
#: kernels: enough floes and speed for a few hundred contact units, so that a field left out
#: of the put-back changes the run (checked by leaving out the warm-start memory or the
#: velocities: the poses and the hull load then differ)
BOTH_FLOES, BOTH_STIR, BOTH_STEPS = 1500, 0.3, 30


def test_the_benchmark_run_on_both_kernels_starts_each_from_the_same_field():
    """``run_bench(pipeline="auto")`` runs the timed stretch on the one-thread kernel, puts
    the field back, and runs it on the pipelined one (:func:`taichi_ice.bench.time_both_paths`,
    after one untimed step on each, also undone). Differential check: both runs' hull loads
    and the tank's end state must equal bit for bit those of an identical tank that ran the
    30 steps once (poses, velocities, heave, tilts, clock), on a field that moves (the poses
    change) and has contacts."""
    import math

    import taichi_ice
    from taichi_ice.bench import bench_scene, time_both_paths

    if taichi_ice.runtime.cpu_threads() < 2:
        pytest.skip("the pipelined step needs two threads in Taichi's pool")

    def run(both):
        tank = bench_scene(BOTH_FLOES, pipeline=True)
        rng = np.random.default_rng(1)
        n = tank.n_floes
        r = tank._to_user(tank.m.radius.to_numpy()[:n].astype(np.float64))
        tank.set_floe_velocity(rng.normal(0.0, BOTH_STIR, (n, 2)),
                               rng.normal(0.0, 1.0, n) * BOTH_STIR / r)
        tank.advance(0.2)
        before = tank.snapshot()
        if both:
            runs = time_both_paths(tank, BOTH_STEPS)
            assert tank.path_chooser is None
            loads = [np.asarray(runs[p][1].tau_ice_b) for p in (SERIAL, PIPELINED)]
            walls = [runs[p][0] for p in (SERIAL, PIPELINED)]
        else:
            loads = [np.asarray(tank.advance(BOTH_STEPS * tank.solver.dt).tau_ice_b)]
            walls = []
        nu = int(tank.s.si.to_numpy()[taichi_ice.kernels.N_UNITS])
        out = (before, tank.snapshot(), loads, tank.t, walls, nu)
        tank.close()
        return out

    b1, s1, (l1,), t1, _, nu = run(False)
    b2, s2, (ls, lp), t2, walls, _ = run(True)
    assert all(math.isfinite(w) and w > 0.0 for w in walls), walls
    assert nu > 300, nu  # a field of contacts, not a quiet one
    assert np.abs(l1).max() > 0.0
    assert not np.array_equal(b1["position_t"], s1["position_t"])
    assert t1 == t2
    assert np.array_equal(l1, ls) and np.array_equal(l1, lp)
    for k in ("position_t", "angle", "velocity_t", "omega", "heave", "roll", "pitch"):
        assert np.array_equal(s1[k], s2[k]), k


def test_time_both_paths_needs_the_pipelined_execution():
    from taichi_ice.bench import bench_scene, run_bench, time_both_paths

    tank = bench_scene(200, pipeline=False)
    with pytest.raises(ValueError, match="execution is 'cpu-serial'"):
        time_both_paths(tank, 5)
    tank.close()
    with pytest.raises(ValueError, match="pipeline='yes'"):
        run_bench(200, 0.05, pipeline="yes")
