"""data/dypic/assumptions.toml records every value the paper does not give, and says the same
as the code: where an entry's value is a number or a list it must equal what the shipped
scenarios (or the library) actually use."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from icetank.scenario import load_scenario

DATA = Path(__file__).resolve().parents[2] / "data" / "dypic"
ENTRIES = {a["key"]: a for a in tomllib.loads((DATA / "assumptions.toml").read_text())
           ["assumption"]}
SCENARIOS = sorted(DATA.glob("case*.toml")) + sorted(DATA.glob("exp*.toml"))

#: values the issue list asks to be recorded (beyond the earlier entries)
REQUIRED = ("vessel.reference_point", "frames", "thrusters.azimuth_rate_limit_deg",
            "thrusters.thrust_ramp_time", "allocation.method", "allocation.priority",
            "allocation.weights", "observer.thrust_input", "pid.bandwidth", "vessel.mass",
            "vessel.damping", "thrusters.time_constant", "control.period")


def _get(sc, key):
    obj = sc
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def test_required_entries_are_there_with_a_reason():
    for key in REQUIRED:
        assert key in ENTRIES, key
        assert len(ENTRIES[key]["why"]) > 40, key


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_numeric_entries_match_the_scenarios(path):
    sc = load_scenario(path)
    checked = 0
    for key, a in ENTRIES.items():
        v = a["value"]
        if isinstance(v, str) or not key.startswith(("thrusters.", "allocation.", "vessel.",
                                                     "ice.", "control.")):
            continue
        try:
            got = _get(sc, key)
        except AttributeError:
            continue
        if isinstance(v, list) and v and isinstance(v[0], str):
            assert list(got) == v, key
        else:
            np.testing.assert_allclose(np.asarray(got, float), np.asarray(v, float),
                                       err_msg=key)
        checked += 1
    assert checked >= 4  # the rate limits, the priority, the damping, ...


def test_bandwidth_entry_is_what_the_gains_give():
    from dp import PIDParams, VesselModel, pid_bandwidth_hz

    sc = load_scenario(DATA / "case1.toml")
    vessel = VesselModel(mass=tuple(sc.vessel.mass), damping=tuple(sc.vessel.damping))
    pid = PIDParams(Kp=tuple(sc.pid.Kp), Kd=tuple(sc.pid.Kd), Ki=tuple(sc.pid.Ki))
    fb = pid_bandwidth_hz(vessel, pid)
    # the file rounds to 4 significant digits
    np.testing.assert_allclose(fb, ENTRIES["pid.bandwidth"]["value"], rtol=5e-4)


def test_allocation_weights_entry_is_the_default():
    """'capacity weighting' is what a scenario without weights gets."""
    from dp import AllocationParams, NullspaceAllocator, ThrusterParams

    sc = load_scenario(DATA / "case1.toml")
    assert getattr(sc.allocation, "weights", None) is None  # the scenario sets none
    a = NullspaceAllocator(ThrusterParams(), AllocationParams())
    np.testing.assert_allclose(a.weights, np.repeat(1.0 / np.array(ThrusterParams().max_thrust)
                                                    ** 2, 2))
