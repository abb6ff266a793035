"""SIGKILL part way: the results file left behind holds the run up to its last checkpoint."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from icetank.results import read_results

from .conftest import DATA, ROOT, SMALL_DP, SMALL_TOW

# The file must hold the run up to no more than run.checkpoint_interval (10 s) before the kill.
# The checkpoints' wall-time share (run.checkpoint_wall_share, test_checkpoint_share.py) is set
# to 1 here, so that the simulated interval alone decides: a checkpoint of this small run costs
# a few hundredths of a second, and at the default share of 0.01 the second one would wait a
# few wall seconds, longer than this whole run takes to reach the kill.
# The progress bar gives a lower bound on the simulated time at the kill; the bar itself
# lags by at most one display step (0.5 s simulated), hence the margin.
INTERVAL = 10.0
BAR_LAG = 0.5


def _kill_at(cmd, out, t_kill, total):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         text=True, env=env)
    pat = re.compile(r"(\d+\.\d)/" + re.escape(f"{total:.1f}") + " s sim")
    t_bar, buf, t0 = 0.0, "", time.time()
    try:
        while time.time() - t0 < 300:
            ch = p.stderr.read(1)
            if not ch:
                break
            buf = (buf + ch)[-200:]
            m = pat.findall(buf)
            if m:
                t_bar = max(t_bar, float(m[-1]))
            if t_bar >= t_kill:
                break
        assert t_bar >= t_kill, buf
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == -signal.SIGKILL
    return t_bar, read_results(out)


@pytest.mark.slow
@pytest.mark.parametrize("command", ["tow", "dp"])
def test_sigkill_leaves_the_run_up_to_the_last_checkpoint(tmp_path, command):
    out = tmp_path / f"{command}.nc"
    total = 200.0
    if command == "tow":
        cmd = [sys.executable, "-m", "icetank.cli", "tow", str(DATA / "exp4100.toml"),
               "--out", str(out), "--duration", str(total), "--speed", "0.04"]
        sets = SMALL_TOW
    else:
        cmd = [sys.executable, "-m", "icetank.cli", "dp", str(DATA / "case1.toml"),
               "--out", str(out), "--duration", str(total)]
        sets = SMALL_DP + ["drift.max_speed=0.05"]
    for s in sets + ["run.checkpoint_wall_share=1.0"]:
        cmd += ["--set", s]
    t_bar, ds = _kill_at(cmd, out, 25.0, total)
    assert ds.attrs["status"] == "running"  # written by a checkpoint, never finished
    stopped = float(ds.attrs["stopped_at_s"])
    assert stopped >= INTERVAL
    assert t_bar - stopped <= INTERVAL + BAR_LAG
    t = ds["time"].values
    assert t[-1] == pytest.approx(stopped)
    dt = float(np.median(np.diff(t)))
    assert len(t) == round(stopped / dt)  # every sample up to the checkpoint, none missing
    assert np.isfinite(ds["tau_ice_b"].values).all()
    assert ds.sizes["snapshot"] >= 1 and ds.attrs["scenario_toml"]
