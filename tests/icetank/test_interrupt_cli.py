"""Ctrl-C on a real `icetank dp` process: the results file is written with the part done."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from icetank.results import read_results

from .conftest import DATA, ROOT, SMALL_DP


@pytest.mark.slow
def test_sigint_writes_partial_results(tmp_path):
    out = tmp_path / "partial.nc"
    cmd = [sys.executable, "-m", "icetank.cli", "dp", str(DATA / "case1.toml"), "--out", str(out),
           "--json", "--duration", "1000"]  # far longer than the test waits: always cut short
    for s in SMALL_DP + ["drift.max_speed=0.01"]:  # a slow drift keeps the track in the tank
        cmd += ["--set", s]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    # default SIGINT in the child even when this test runs in a background job (which starts
    # with SIGINT ignored, and Python then installs no KeyboardInterrupt handler)
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, env=env,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # wait until the progress bar shows simulated time, i.e. the loop is running
    t0 = time.time()
    buf = ""
    while time.time() - t0 < 240:
        ch = p.stderr.read(1)
        if not ch:
            break
        buf += ch
        if "rtf=" in buf:
            break
    assert "rtf=" in buf, buf[-2000:]
    time.sleep(1.0)
    p.send_signal(signal.SIGINT)
    stdout, _ = p.communicate(timeout=120)
    assert p.returncode == 130
    ds = read_results(out)
    assert ds.attrs["status"] == "interrupted"
    stopped = float(ds.attrs["stopped_at_s"])
    assert 0 < stopped < 1000
    assert float(ds["time"].values[-1]) == pytest.approx(stopped)
    last = stdout.strip().splitlines()[-1]
    assert '"status": "interrupted"' in last
