"""`icetank bench`: input errors and the self-consistency of the figures it prints."""

from __future__ import annotations

import json

import pytest

from icetank.cli import main


@pytest.mark.parametrize("sweep", ["1000,abc", "5,1000", ","])
def test_bad_sweep_is_a_clear_input_error(sweep, capsys):
    assert main(["bench", "--sweep", sweep]) == 2
    err = capsys.readouterr().err
    assert "--sweep" in err and repr(sweep) in err


def test_sweep_figures_are_consistent(capsys):
    """One timed run per size (--repeat 1): the real-time factor and the cost per floe-step
    come from the same wall time, so RTF * cost * floes = dt exactly (to round-off), and the
    printed spread is max/min of the printed costs."""
    dt = 0.01
    assert main(["bench", "--sweep", "300,400", "--seconds", "0.3", "--dt", str(dt),
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    rows = d["sweep"]
    assert [r["requested"] for r in rows] == [300, 400]
    for r in rows:
        # floes overlapping the hull's start pose are removed: a few at most
        assert 0.9 * r["requested"] <= r["floes"] <= r["requested"]
        assert r["realtime_factor"] * r["ns_per_floe_step"] * 1e-9 * r["floes"] == \
            pytest.approx(dt, rel=1e-9)
        assert r["execution"] == "cpu-serial"
    c = [r["ns_per_floe_step"] for r in rows]
    assert d["spread"] == pytest.approx(max(c) / min(c), rel=1e-12)
