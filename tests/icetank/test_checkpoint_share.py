"""The checkpoints' share of the wall time (``run.checkpoint_wall_share``), on a made-up clock.

Each checkpoint rewrites the whole results file, so its cost grows with the run. With a fixed
simulated interval the checkpoints' total cost would grow with the square of the run's length;
the share keeps it to a fixed fraction of the wall time. No netCDF is written here: the
writer is replaced, and the clock is advanced by hand, so every figure below is exact.
"""

from __future__ import annotations

import pytest

import icetank.results as results
from icetank.results import Checkpointer
from icetank.scenario import ScenarioError, parse_scenario


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def _run(monkeypatch, tmp_path, share, periods, period_wall, write_cost, interval=1.0,
         period=0.5):
    """Drive a Checkpointer through ``periods`` control periods of ``period`` simulated and
    ``period_wall`` wall seconds; a write costs ``write_cost(k)`` wall seconds (k: the
    checkpoint's number). Returns the simulated times written and the checkpointer."""
    clock = Clock()
    written = []

    def fake_write(ds, path, compress=True):
        clock.now += write_cost(len(written))
        written.append(ds)

    monkeypatch.setattr(results, "write_netcdf", fake_write)
    ck = Checkpointer(tmp_path / "r.nc", interval, share, clock=clock)
    times = []
    for k in range(1, periods + 1):
        clock.now += period_wall
        t = k * period
        if ck.maybe_write(t, lambda t=t: t):
            times.append(t)
    assert written == times  # build() is called for exactly the checkpoints written
    return times, ck, clock


def test_share_one_writes_every_interval_whatever_the_cost(monkeypatch, tmp_path):
    times, ck, _ = _run(monkeypatch, tmp_path, 1.0, 40, 0.1, lambda k: 5.0)
    assert times == [float(t) for t in range(1, 21)]
    assert ck.put_off == 0 and ck.cost == pytest.approx(100.0)


def test_a_cheap_checkpoint_is_never_put_off(monkeypatch, tmp_path):
    # 1 ms per write, 10 s of wall time between two due checkpoints: 0.01 % of the wall time
    times, ck, _ = _run(monkeypatch, tmp_path, 0.01, 40, 5.0, lambda k: 1e-3)
    assert times == [float(t) for t in range(1, 21)] and ck.put_off == 0


def test_costly_checkpoints_are_spaced_by_their_cost_over_the_share(monkeypatch, tmp_path):
    # each period is 0.125 s of wall time, a checkpoint costs 0.125 s: at a share of 1/16 the
    # next one may start 2 s of wall time (16 periods) after the end of the last one. Binary
    # fractions, so the made-up clock adds up exactly
    times, ck, clock = _run(monkeypatch, tmp_path, 1 / 16, 200, 0.125, lambda k: 0.125)
    # the first two are on time: nothing precedes the first, and the first one's cost (the
    # netCDF library's set-up, in a real run) does not count
    assert times[:2] == [1.0, 2.0]
    gaps = [b - a for a, b in zip(times[1:], times[2:])]
    assert len(gaps) >= 10 and all(g == 16 * 0.5 for g in gaps)  # 16 periods of 0.5 s
    assert ck.count == len(times) and ck.put_off > 0
    # the share holds: all but the first two checkpoints took at most 1/16 of the wall time
    assert ck.cost - 2 * 0.125 <= clock.now / 16


def test_a_slow_first_checkpoint_does_not_put_off_the_second(monkeypatch, tmp_path):
    # the first write costs 100 s (the library's set-up), the next ones 1 ms
    times, ck, _ = _run(monkeypatch, tmp_path, 0.01, 40, 0.1,
                        lambda k: 100.0 if k == 0 else 1e-3)
    assert times == [float(t) for t in range(1, 21)] and ck.put_off == 0


def test_the_total_cost_stays_a_share_when_writes_grow_with_the_run(monkeypatch, tmp_path):
    # a write's cost grows with the file: 10 ms per checkpoint written so far. Without the
    # share the total grows with the square of the run's length
    grow = lambda k: 0.01 * (k + 1)  # noqa: E731
    _, full, clock_full = _run(monkeypatch, tmp_path, 1.0, 2000, 0.05, grow)
    _, capped, clock_cap = _run(monkeypatch, tmp_path, 0.02, 2000, 0.05, grow)
    assert full.cost / clock_full.now > 0.5  # most of the wall time, without the share
    assert capped.cost <= 0.02 * clock_cap.now + grow(0) + grow(capped.count) + 1e-9
    assert capped.count >= 10  # and the run is still checkpointed all along


def test_the_share_is_validated_with_its_key_and_range():
    with pytest.raises(ScenarioError) as e:
        parse_scenario('[run]\ncheckpoint_wall_share = 0.0\n', source="x.toml")
    msg = str(e.value)
    assert "checkpoint_wall_share" in msg and "x.toml" in msg
    with pytest.raises(ValueError, match="wall_share"):
        Checkpointer(None, 10.0, 1.5)


@pytest.mark.parametrize("share,interval,expected", [(0.01, 0.5, 2), (1.0, 0.25, 4)])
def test_a_dp_run_reports_its_checkpoints(tmp_path, share, interval, expected):
    """The DP summary (and the results file) count the checkpoints and their wall time. A
    1 s run with a checkpoint every ``interval`` s: with a share of 1 every one is written;
    with the default share the first two are always on time (the first one's cost, the
    netCDF library's set-up, does not count), and the run ends with the second."""
    from icetank.closed_loop import run_dp
    from icetank.results import read_results
    from icetank.scenario import load_scenario

    from .conftest import DATA, SMALL_DP

    sc = load_scenario(DATA / "case1.toml", [
        *SMALL_DP, "run.duration=1.0", "run.snapshot_interval=0.5",
        f"run.checkpoint_interval={interval}", f"run.checkpoint_wall_share={share}"])
    out = tmp_path / "dp.nc"
    summary, status = run_dp(sc, out=str(out), progress=False)
    assert status == "complete"
    assert summary["checkpoints"] == expected
    # the checkpoints are part of the rest of the wall time (not the plant, not the control)
    assert 0.0 < summary["wall_checkpoint_s"] <= summary["wall_other_s"]
    assert read_results(out).attrs["summary_checkpoints"] == expected
