"""Scenario loading: every kind of bad input is rejected with a message naming file and key."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from icetank.cli import EXIT_BAD_INPUT, main
from icetank.scenario import (
    Scenario,
    ScenarioError,
    load_scenario,
    parse_override,
    parse_scenario,
)

DATA = Path(__file__).resolve().parents[2] / "data" / "dypic"


def _write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _errors(tmp_path, text):
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as ei:
        load_scenario(p)
    msg = str(ei.value)
    assert str(p) in msg, "every message names the file"
    return msg


def test_defaults_are_the_papers_values():
    sc = Scenario()
    assert sc.friction.ice_vessel.static == 0.0976  # Table 1
    assert sc.water.linear_form_drag == 0.4 and sc.water.angular_form_drag == 0.6
    assert sc.vessel.mass == (2535.0, 2535.0, 8485.0)  # eq. 28
    assert sc.vessel.damping == (75.0, 100.0, 3205.0)  # eq. 29
    assert sc.pid.Kp == (200.0, 200.0, 400.0)  # Table 6


def test_round_trip_through_toml():
    sc = load_scenario(DATA / "case2.toml")
    again = parse_scenario(sc.to_toml(), str(DATA / "case2.toml"))
    assert again == sc


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_toml_syntax_error_names_line(tmp_path):
    msg = _errors(tmp_path, "[ice]\nconcentration = 0.5\nthickness = = 3\n")
    assert "TOML syntax error" in msg and "line 3" in msg


def test_unknown_section_suggests_nearest(tmp_path):
    msg = _errors(tmp_path, "[watr]\ndensity = 1000.0\n")
    assert "watr" in msg and "did you mean 'water'" in msg


def test_unknown_key_suggests_nearest(tmp_path):
    msg = _errors(tmp_path, "[ice]\nthicknes = 0.03\n")
    assert "ice.thicknes" in msg and "did you mean 'thickness'" in msg


def test_wrong_type(tmp_path):
    msg = _errors(tmp_path, '[ice]\nthickness = "thin"\n')
    assert "ice.thickness" in msg and "expected a number" in msg


def test_pipeline_choice_key_reaches_the_tank(tmp_path):
    """``solver.cpu_pipeline_auto`` is a true/false key, and the scenario's value reaches the
    tank's solver parameters (the tank builds its path chooser from them)."""
    msg = _errors(tmp_path, '[solver]\ncpu_pipeline_auto = "yes"\n')
    assert "solver.cpu_pipeline_auto" in msg and "expected true or false" in msg
    from icetank.build import tank_params

    sc = load_scenario(DATA / "exp4100.toml",
                       ["solver.cpu_pipeline=true", "solver.cpu_pipeline_auto=true"])
    solver = tank_params(sc)["solver"]
    assert solver.cpu_pipeline and solver.cpu_pipeline_auto
    assert not tank_params(load_scenario(DATA / "exp4100.toml"))["solver"].cpu_pipeline_auto
    for name in ("case2", "case2_suite2"):  # the two late-field cases ship it on
        shipped = tank_params(load_scenario(DATA / f"{name}.toml"))["solver"]
        assert shipped.cpu_pipeline and shipped.cpu_pipeline_auto
    off = load_scenario(DATA / "case2.toml", ["solver.cpu_pipeline_auto=false"])
    assert not tank_params(off)["solver"].cpu_pipeline_auto


def test_contact_margin_key_reaches_the_tank_and_defaults_to_the_solvers():
    """``solver.contact_margin`` reaches the tank's solver parameters, and a scenario that
    does not set it gets the solver's own default (2 mm). The Case 2 scenarios ship 5 mm with
    their 0.025 s step (docs/performance-log.md, "A twenty-fifth round"); the others the default."""
    import taichi_ice as tic
    from icetank.build import tank_params

    sc = load_scenario(DATA / "case1.toml", ["solver.contact_margin=0.005"])
    assert tank_params(sc)["solver"].contact_margin == 0.005
    for name in ("exp4100", "case1"):
        solver = tank_params(load_scenario(DATA / f"{name}.toml"))["solver"]
        assert solver.contact_margin == tic.SolverParams().contact_margin == 0.002
    for name in ("case2", "case2_suite2"):
        solver = tank_params(load_scenario(DATA / f"{name}.toml"))["solver"]
        assert (solver.contact_margin, solver.dt) == (0.005, 0.025)


@pytest.mark.parametrize(
    "text, key, allowed",
    [
        ("[ice]\nconcentration = 0.97", "ice.concentration", "[0, 0.95]"),
        ("[ice]\nconcentration = -0.1", "ice.concentration", "[0, 0.95]"),
        ("[ice]\nthickness = 0.0", "ice.thickness", "(0, 10]"),
        ("[ice]\ndensity = -900.0", "ice.density", "(0, 2000]"),
        ("[friction]\nice_ice = -0.2", "friction.ice_ice.static", "[0, 10]"),
        ("[friction]\nice_wall = { static = 0.2, dynamic = -1.0 }", "friction.ice_wall.dynamic",
         "[0, 10]"),
        ("[solver]\ndt = 0.0", "solver.dt", "(0, 0.1]"),
        ("[solver]\ndt = -0.01", "solver.dt", "(0, 0.1]"),
        ("[solver]\narch = 'tpu'", "solver.arch", "'cpu', 'gpu'"),
        ("[solver]\ntolerance = 0.05", "solver.tolerance", "[0, 0.01]"),
        ("[solver]\ntolerance = -1e-4", "solver.tolerance", "[0, 0.01]"),
        ("[solver]\nscheme = 'gs'", "solver.scheme", "'jacobi', 'gauss-seidel'"),
        ("[solver]\ncontact_margin = 0.1", "solver.contact_margin", "[0, 0.05]"),
        ("[solver]\ncontact_margin = -0.001", "solver.contact_margin", "[0, 0.05]"),
        ("[vessel]\nmass = [2535.0, 0.0, 8485.0]", "vessel.mass[1]", "(0, inf)"),
    ],
)
def test_out_of_range_names_key_value_and_range(tmp_path, text, key, allowed):
    msg = _errors(tmp_path, text + "\n")
    assert key in msg and allowed in msg


def test_wrong_vector_length(tmp_path):
    msg = _errors(tmp_path, "[vessel]\ndamping = [75.0, 100.0]\n")
    assert "vessel.damping" in msg and "3 elements" in msg


def test_all_problems_reported_at_once(tmp_path):
    msg = _errors(tmp_path, "[ice]\nconcentration = 2.0\nthickness = -1.0\n[tank]\nlenght = 3\n")
    assert "ice.concentration" in msg and "ice.thickness" in msg and "tank.lenght" in msg


def test_cross_checks(tmp_path):
    msg = _errors(tmp_path, "[ice]\ndensity = 1100.0\n")
    assert "ice.density" in msg and "float" in msg
    msg = _errors(tmp_path, "[control]\nperiod = 0.015\n")
    assert "control.period" in msg and "multiple of solver.dt" in msg
    msg = _errors(tmp_path, "[ice.floe_size]\nmean = 3.0\nmax = 1.5\n")
    assert "ice.floe_size" in msg
    # the Gauss-Seidel passes need a serial CPU path: each conflicting key is named
    msg = _errors(tmp_path, "[solver]\nscheme = 'gauss-seidel'\ncpu_parallel = true\n")
    assert "solver.cpu_parallel" in msg and "gauss-seidel" in msg
    msg = _errors(tmp_path, "[solver]\nscheme = 'gauss-seidel'\narch = 'gpu'\n")
    assert "solver.arch" in msg and "gauss-seidel" in msg


def test_overrides_apply_and_validate():
    sc = load_scenario(DATA / "exp4100.toml", ["run.speed=0.023", "ice.floe_size.mean=0.7"])
    assert sc.run.speed == 0.023 and sc.ice.floe_size.mean == 0.7
    assert sc.overrides == ("run.speed=0.023", "ice.floe_size.mean=0.7")
    with pytest.raises(ScenarioError, match=r"ice\.concentration.*\[0, 0\.95\]"):
        load_scenario(DATA / "exp4100.toml", ["ice.concentration=1.5"])
    assert parse_override('control.observer=kalman') == (["control", "observer"], "kalman")
    with pytest.raises(ScenarioError):
        parse_override("run.duration")


def test_scenario_is_frozen():
    sc = Scenario()
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.ice.concentration = 0.3  # type: ignore[misc]


def test_cli_validate_ok_and_errors(tmp_path, capsys):
    assert main(["validate", str(DATA / "exp4100.toml")]) == 0
    out = capsys.readouterr().out
    assert "concentration = 0.817" in out
    bad = _write(tmp_path, "[ice]\nconcentration = 1.3\n")
    assert main(["validate", str(bad)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "ice.concentration" in err and "1.3" in err and "[0, 0.95]" in err
    assert main(["validate", str(tmp_path / "missing.toml")]) == EXIT_BAD_INPUT
    assert main(["validate", str(DATA / "exp4100.toml"), "--set", "solver.dt=0"]) == \
        EXIT_BAD_INPUT
    assert "solver.dt" in capsys.readouterr().err


def test_cli_validate_json_is_last_line(capsys):
    import json

    assert main(["validate", str(DATA / "case1.toml"), "--json"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    d = json.loads(last)
    assert d["valid"] and d["scenario"]["ice"]["concentration"] == 0.55
