"""Thruster failures in scenarios: validation, and their effect on an open-water run."""

from __future__ import annotations

import pytest

from icetank.openwater import run_openwater
from icetank.scenario import ScenarioError, failed_thrusters, load_scenario

from .conftest import DATA

# replaces case1.toml's groups (and so its worst-case group, which names one of them)
GROUPS = ['thrusters.failure_groups=[{ name = "stern", thrusters = [3, 4, 5] }]',
          'thrusters.worst_case_failure="stern"']


def test_failure_keys_are_validated_naming_file_and_key():
    with pytest.raises(ScenarioError) as e:
        load_scenario(DATA / "case1.toml", ["thrusters.failed=[0, 9]", *GROUPS,
                                            'thrusters.failed_group="bow"'])
    text = str(e.value)
    assert "case1.toml: thrusters.failed: value [0, 9] must list distinct thruster indices " \
           "in [0, 5]" in text
    assert "thrusters.failed_group: value 'bow' is not a failure group: one of 'stern'" in text


def test_failed_set_is_the_union_of_indices_and_group():
    sc = load_scenario(DATA / "case1.toml", ["thrusters.failed=[0]", *GROUPS,
                                             'thrusters.failed_group="stern"'])
    assert failed_thrusters(sc) == (0, 3, 4, 5)


def test_a_load_held_intact_saturates_after_the_stern_fails():
    """A constant 120 N surge bias: 201 N of surge thrust holds it; after losing the three
    stern thrusters (135 N) only 66 N remain, so the allocation saturates from then on.

    The bound 0.9 on the saturated fraction after the failure leaves room for the first
    period after it (the PID integral was already wound to the bias)."""
    # rate limits off: a rate-limited period also reports a shortfall ("saturated"), and
    # this test is about the thrust the remaining thrusters have, not how fast they get there
    base = ["run.duration=60.0", "disturbance.bias_n=[120.0, 0.0, 0.0]", *GROUPS,
            "thrusters.thrust_ramp_time=0.0", "thrusters.azimuth_rate_limit_deg=0.0"]
    s0, _ = run_openwater(load_scenario(DATA / "case1.toml", base), progress=False, write=False)
    assert s0["saturated_fraction"] == 0.0
    sc = load_scenario(DATA / "case1.toml", base + ['thrusters.failed_group="stern"',
                                                     "thrusters.fail_at=30.0"])
    s1, _ = run_openwater(sc, progress=False, write=False)
    # saturated in (nearly) every sample of the second half and in none of the first
    assert 0.5 * 0.9 < s1["saturated_fraction"] <= 0.5 + 1e-9
    # 54 N unopposed for 30 s pushes the vessel off: far beyond the intact start transient
    # (1.8 m, the observer starts without the bias), here more than 3 times it
    assert s1["max_pos_err_n"] > 3 * s0["max_pos_err_n"]
