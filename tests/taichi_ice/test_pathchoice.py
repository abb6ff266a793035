"""The choice between the pipelined and the one-thread step (``solver.cpu_pipeline_auto``):
the chooser's plan and decisions on made-up timings, and a tank that switches paths between
its launches giving the one-thread result bit for bit."""

import numpy as np
import pytest

from taichi_ice.pathchoice import PIPELINED, SERIAL, PathChooser


def _drive(ch, cost, n):
    """``n`` launches of 5 steps each, ``cost[path]`` seconds per step; the paths used."""
    used = []
    for _ in range(n):
        p = ch.next_path()
        used.append(p)
        ch.record(p, cost[p] * 5, 5)
    return used


def test_a_check_warms_both_paths_then_times_them_alternately():
    """The first launch of each path compiles its kernel, so it is not timed; then
    ``pairs`` timed launches of each path, alternating, then ``every`` on the choice."""
    ch = PathChooser(every=4, pairs=2, margin=0.05)
    used = _drive(ch, {PIPELINED: 1.0, SERIAL: 1.0}, 6 + 4 + 4)
    assert used[:6] == [PIPELINED, SERIAL, PIPELINED, SERIAL, PIPELINED, SERIAL]
    assert used[6:10] == [PIPELINED] * 4  # equal times: the choice stays
    # the next check has no warm-up launches (both paths have run)
    assert used[10:14] == [PIPELINED, SERIAL, PIPELINED, SERIAL]
    assert ch.launches == {PIPELINED: 9, SERIAL: 5}
    assert ch.switches == 0


def test_the_faster_path_is_chosen_and_a_change_is_followed():
    ch = PathChooser(every=10, pairs=3, margin=0.05)
    # the warm-up launches are slow (compilation) and must not count
    ch.record(PIPELINED, 500.0, 5)
    ch.record(SERIAL, 300.0, 5)
    # the other core busy: the pipeline at 1.5 times one thread's time
    used = _drive(ch, {PIPELINED: 1.5e-3, SERIAL: 1.0e-3}, 6 + 10)
    assert used[6:] == [SERIAL] * 10
    assert ch.choice == SERIAL and ch.switches == 1
    assert ch.last_check == pytest.approx({PIPELINED: 1.5e-3, SERIAL: 1.0e-3})
    # the core free again: the pipeline 1.6 times faster; the next check switches back
    used = _drive(ch, {PIPELINED: 0.6e-3, SERIAL: 1.0e-3}, 6 + 10)
    assert used[:6] == [PIPELINED, SERIAL] * 3
    assert used[6:] == [PIPELINED] * 10
    assert ch.choice == PIPELINED and ch.switches == 2


def test_a_difference_within_the_margin_keeps_the_choice():
    """Noise of a few per cent must not flip the choice: 4 % faster is within a 5 %
    margin, 6 % is not."""
    ch = PathChooser(every=5, pairs=3, margin=0.05)
    _drive(ch, {PIPELINED: 1.0, SERIAL: 0.96}, 8)
    assert ch.choice == PIPELINED
    ch = PathChooser(every=5, pairs=3, margin=0.05)
    _drive(ch, {PIPELINED: 1.0, SERIAL: 0.94}, 8)
    assert ch.choice == SERIAL


def test_the_median_ignores_one_slow_launch():
    ch = PathChooser(every=5, pairs=3, margin=0.05)
    ch.record(PIPELINED, 1.0, 5)
    ch.record(SERIAL, 1.0, 5)
    for tp, ts in ((0.6, 1.0), (9.0, 1.0), (0.6, 1.0)):  # one pipelined launch descheduled
        ch.record(PIPELINED, tp, 1)
        ch.record(SERIAL, ts, 1)
    assert ch.choice == PIPELINED


def test_chooser_input_is_checked():
    with pytest.raises(ValueError, match="every"):
        PathChooser(every=0)
    with pytest.raises(ValueError, match="pairs"):
        PathChooser(pairs=True)
    with pytest.raises(ValueError, match="margin"):
        PathChooser(margin=0.5)
    ch = PathChooser()
    with pytest.raises(ValueError, match="'serial'.*'pipelined'"):
        ch.record(SERIAL, 1.0, 5)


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
            tank.path_chooser = PathChooser(every=3, pairs=1)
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
