"""``icetank capability``: geometry of a trial, the criteria, the bisection, physical trends."""

from __future__ import annotations

import math

import numpy as np
import pytest

import icetank.capability as cap
from dp.frames import vec_n_to_b
from icetank.capability import CapabilityConfig, evaluate_trial, run_capability, trial_overrides
from icetank.scenario import ScenarioError, load_scenario

from .conftest import DATA

CASE1 = str(DATA / "case1.toml")


@pytest.mark.parametrize("beta", [0.0, 45.0, 90.0, 180.0, 270.0])
def test_trial_points_the_ice_at_beta_from_the_bow(beta):
    """The ice comes from +x_t (the vessel moves along +x_t through it); in {b} that source
    direction must be at angle beta from the bow, positive to starboard (+y_b)."""
    sc0 = load_scenario(CASE1)
    cfg = CapabilityConfig(directions_deg=(beta,))
    sc = load_scenario(CASE1, trial_overrides(sc0, cfg, beta, 0.12, 5, False))
    assert sc.drift.kind == "linear" and sc.drift.max_speed == 0.12 and sc.ice.seed == 5
    assert sc.drift.eta0_t[1] == -0.5 * sc.tank.width  # the vessel on the tank's centre line
    psi = math.radians(sc.control.heading_setpoint_deg)
    src_b = vec_n_to_b(psi, np.array([1.0, 0.0, 0.0]))
    ang = math.degrees(math.atan2(src_b[1], src_b[0])) % 360.0
    assert ang == pytest.approx(beta % 360.0, abs=1e-9)
    assert sc.thrusters.failed_group == ""
    scf = load_scenario(CASE1, trial_overrides(sc0, replace_failure(cfg), beta, 0.12, 5, True))
    assert scf.thrusters.failed_group == "bus_a" and scf.thrusters.fail_at == 0.0


def replace_failure(cfg):
    from dataclasses import replace

    return replace(cfg, failure="bus_a")


def test_criteria_are_taken_after_the_settling_time(tmp_path):
    """A synthetic results file: 0.5 m error before settling (ignored), then exactly 0.08 m
    and 2 deg, saturated in 1 sample of 10 after settling."""
    import xarray as xr

    t = np.arange(0.0, 20.0, 1.0)
    eta = np.zeros((20, 3))
    eta[:10, 0] = 0.5
    eta[10:, 0] = 0.06
    eta[10:, 1] = -0.048  # hypot(0.06, 0.048) = 0.0768; one sample larger:
    eta[15, :2] = [0.0, 0.08]
    eta[12, 2] = math.radians(2.0)
    sat = np.zeros(20)
    sat[:10] = 1.0
    sat[17] = 1.0
    ds = xr.Dataset({"eta_n": (("time", "dof"), eta), "setpoint_n": (("time", "dof"),
                                                                      np.zeros((20, 3))),
                     "saturated": (("time",), sat)}, coords={"time": t},
                    attrs={"status": "complete"})
    p = tmp_path / "trial.nc"
    ds.to_netcdf(p)
    cfg = CapabilityConfig(settle=10.0, max_pos_err=0.1, max_heading_err_deg=3.0,
                           max_saturated_fraction=0.1)
    ev = evaluate_trial(p, cfg)
    assert ev["max_pos_err"] == pytest.approx(0.08, abs=1e-12)
    assert ev["max_heading_err_deg"] == pytest.approx(2.0, abs=1e-9)
    assert ev["saturated_fraction"] == pytest.approx(0.1, abs=1e-12)
    assert ev["ok"]
    from dataclasses import replace

    assert not evaluate_trial(p, replace(cfg, max_pos_err=0.079))["ok"]
    assert not evaluate_trial(p, replace(cfg, max_heading_err_deg=1.9))["ok"]
    assert not evaluate_trial(p, replace(cfg, max_saturated_fraction=0.09))["ok"]


class _FakeEngine:
    """Stands in for the sweep engine: every case completes at once."""

    def __init__(self, out_dir, **kw):
        from pathlib import Path

        self.out_dir = Path(out_dir)
        self.interrupted = False
        self.cases = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def run(self, cases, desc=""):
        self.cases += len(cases)
        self.last = {c.key: c for c in cases}
        return {c.key: {"status": "complete"} for c in cases}, {}

    def results_path(self, key):
        return self.last[key]


def test_bisection_brackets_a_known_capability(tmp_path, monkeypatch):
    """With an oracle that keeps station iff v <= v*(beta) (and v*/2 after the failure), the
    bisection must end with lo <= v* < hi, hi - lo = speed_max / 2**iterations."""
    true_cap = {0.0: 0.23, 90.0: 0.071, 180.0: 0.3999, 270.0: 0.0}

    def oracle(case, cfg):
        ov = dict(o.split("=", 1) for o in case.overrides)
        v = float(ov["drift.max_speed"])
        beta = (-float(ov["control.heading_setpoint_deg"])) % 360.0
        vstar = true_cap[beta] * (0.5 if "thrusters.failed_group" in ov else 1.0)
        return dict(ok=v <= vstar, max_pos_err=0.0, max_heading_err_deg=0.0,
                    saturated_fraction=0.0)

    monkeypatch.setattr(cap, "Engine", _FakeEngine)
    monkeypatch.setattr(cap, "evaluate_trial", oracle)
    cfg = CapabilityConfig(directions_deg=tuple(true_cap), seeds=(1,), iterations=6,
                           speed_max=0.4, failure="bus_a", duration=60.0, settle=20.0)
    res, status = run_capability(CASE1, tmp_path, cfg, plot=True)
    assert status == "complete" and res["trials"] == 2 * 4 * 1 * 6
    res_v = 0.4 / 2**6
    assert res["resolution"] == res_v
    for curve, key, f in (("intact", "max_drift_speed", 1.0),
                          ("failed", "max_drift_speed_failed", 0.5)):
        for beta, lo in zip(res["directions_deg"], res[key]):
            vstar = true_cap[beta] * f
            assert lo <= vstar < lo + res_v + 1e-15, (curve, beta)
    assert (tmp_path / "capability.png").stat().st_size > 10_000


def test_bad_capability_input_names_the_option(tmp_path):
    with pytest.raises(ScenarioError, match="--failure 'nope' is not a failure group"):
        run_capability(CASE1, tmp_path, CapabilityConfig(failure="nope"))
    with pytest.raises(ScenarioError, match="past tank.length = 75.0 m"):
        run_capability(CASE1, tmp_path, CapabilityConfig(speed_max=1.0, duration=150.0))
    with pytest.raises(ScenarioError, match=r"--settle must be in \[0, duration\)"):
        run_capability(CASE1, tmp_path, CapabilityConfig(settle=200.0))


# ---- physical trends on a quick configuration --------------------------------------------------

# A small basin with 80 % ice and a weak vessel (a tenth of the Table 5 thrust), so that the
# thrust limit, not the position-control stiffness, decides the capability within 0.4 m/s.
TREND = [
    "tank.length=40.0", "tank.width=10.0", "ice.concentration=0.8",
    "ice.floe_size.mean=0.5", "ice.floe_size.min=0.3", "ice.floe_size.max=0.8",
    "ice.floe_size.std=0.1", "drift.eta0_t=[6.0,-5.0,0.0]",
    "thrusters.max_thrust=[2.2, 2.2, 2.2, 4.5, 4.5, 4.5]",
    'thrusters.failure_groups=[{ name = "stern", thrusters = [3, 4, 5] }]',
    'thrusters.worst_case_failure="stern"',
]


@pytest.mark.slow
def test_capability_shrinks_with_a_failure_and_grows_in_thinner_ice(tmp_path):
    cfg = CapabilityConfig(directions_deg=(0.0, 90.0), seeds=(3,), duration=50.0, settle=30.0,
                           iterations=3, speed_max=0.4, failure="stern", max_pos_err=0.1,
                           overrides=tuple(TREND + ["ice.thickness=0.04"]))
    thick, _ = run_capability(CASE1, tmp_path / "thick", cfg, workers=2, progress=False,
                              plot=False)
    from dataclasses import replace

    thin_cfg = replace(cfg, failure="", overrides=tuple(TREND + ["ice.thickness=0.01"]))
    thin, _ = run_capability(CASE1, tmp_path / "thin", thin_cfg, workers=2, progress=False,
                             plot=False)
    intact = np.array(thick["max_drift_speed"])
    failed = np.array(thick["max_drift_speed_failed"])
    thinner = np.array(thin["max_drift_speed"])
    print("intact", intact, "failed", failed, "thin", thinner)
    # never better after the failure, and worse in at least one direction
    assert np.all(failed <= intact) and np.any(failed < intact)
    # never worse in thinner ice, and better in at least one direction
    assert np.all(thinner >= intact) and np.any(thinner > intact)
