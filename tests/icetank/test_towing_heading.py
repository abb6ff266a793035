"""Oblique towing: the signs of the sway load and the yaw moment against the geometry.

Table 3's oblique angle psi_r = 170 deg gives the heading psi = 180 - psi_r = +10 deg
(:func:`icetank.build.towing_heading`): the bow points 10 deg to port of the towing direction
+x_t, so the ice, at rest in {t}, meets the vessel at ``-R(psi)^T v = (-v cos psi, +v sin psi)``
in {b}: from 10 deg off the starboard bow, flowing to port. The load it exerts follows the
flow: surge load astern (X < 0), sway load to port (Y > 0), and, acting mostly on the bow
(ahead of the CG), a yaw moment turning the bow to port (N > 0). psi_r = 190 deg mirrors it.
30 deg (psi_r = 150 / 210) makes the signs stand clear of the scatter of a short run
(measured mean Y = +3.5 / -3.1 N against a std of 5 N; at 170 / 190 deg: +0.58 / -0.59 N).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from icetank.build import towing_heading
from icetank.cli import main
from icetank.results import read_results

from .conftest import DATA, SMALL_TOW


def test_towing_heading_of_table3():
    assert np.degrees(towing_heading(170.0)) == pytest.approx(10.0)
    assert np.degrees(towing_heading(180.0)) == pytest.approx(0.0)


@pytest.mark.slow
@pytest.mark.parametrize("psi_r", [150.0, 210.0])
def test_oblique_towing_load_signs(tmp_path, capsys, psi_r):
    out = tmp_path / "tow.nc"
    args = ["tow", str(DATA / "exp4100.toml"), "--speed", "0.2", "--heading-deg", str(psi_r),
            "--duration", "10", "--json", "--no-progress", "--out", str(out)]
    for s in SMALL_TOW:
        args += ["--set", s]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    ds = read_results(out)
    psi = ds["eta_t"].values[0, 2]
    assert psi == pytest.approx(towing_heading(psi_r), abs=1e-12)
    # the flow of the (resting) ice relative to the vessel, in {b}: -R(psi)^T eta_t_dot
    eta = ds["eta_t"].values
    v_t = (eta[-1, :2] - eta[0, :2]) / (ds["time"].values[-1] - ds["time"].values[0])
    assert v_t == pytest.approx([0.2, 0.0], abs=1e-9)  # towed along +x_t
    c, s = np.cos(psi), np.sin(psi)
    flow_b = -np.array([c * v_t[0] + s * v_t[1], -s * v_t[0] + c * v_t[1]])
    side = np.sign(flow_b[1])
    assert side == np.sign(np.sin(psi))  # +10 / +30 deg heading: ice flows to port
    X, Y, N = d["mean_tau_ice_b"]
    assert X < 0
    assert np.sign(Y) == side  # pushed the way the ice flows
    assert np.sign(N) == side  # the bow, ahead of the CG, is pushed the same way
