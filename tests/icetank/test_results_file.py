"""The results file explains itself: units and frames on every signal (and the frame agrees
with the name's suffix), the run can be re-made bit for bit from the scenario stored in it,
and the ice-field snapshots have the documented dtypes and keep the tank's poses to that
precision."""

from __future__ import annotations

import numpy as np
import pytest

from icetank.closed_loop import ClosedLoop, run_dp
from icetank.openwater import run_openwater
from icetank.results import read_results
from icetank.scenario import load_scenario, parse_scenario

from .conftest import DATA, SMALL_DP

SHORT_DP = [*SMALL_DP, "run.duration=1.0", "run.snapshot_interval=0.5"]
FRAMES = {"t", "n", "b", "n, b", "n, b, n", "floe"}


@pytest.fixture(scope="module")
def dp_file(tmp_path_factory):
    sc = load_scenario(DATA / "case1.toml", SHORT_DP)
    out = tmp_path_factory.mktemp("res") / "dp.nc"
    run_dp(sc, out=str(out), progress=False)
    return sc, read_results(out)


def _suffix_frame(name: str) -> str | None:
    for suf in ("_t", "_n", "_b"):
        if name.endswith(suf) or name.endswith(f"{suf}_max"):
            return suf[1:]
    return None


def test_every_signal_has_units_and_a_consistent_frame(dp_file):
    _, ds = dp_file
    n_checked = 0
    for name, var in ds.data_vars.items():
        assert var.attrs.get("units"), name
        assert var.attrs.get("long_name"), name
        frame = var.attrs.get("frame", "")
        if frame:
            assert frame in FRAMES, (name, frame)
        want = _suffix_frame(name)
        if want is not None:
            assert frame == want, (name, frame)
            n_checked += 1
    assert n_checked >= 10  # eta_t, eta_n, nu_b, tau_b, tau_ice_b, setpoint_n, ...
    # the vector signals carry their components
    assert list(ds["tau_ice_b"].coords["dof"].values) == ["surge", "sway", "yaw"]
    assert ds["time"].attrs["units"] == "s"
    assert ds.attrs["status"] == "complete"


def test_dp_run_remade_from_the_file_is_bit_identical(dp_file):
    sc, ds = dp_file
    sc2 = parse_scenario(ds.attrs["scenario_toml"])
    assert ds.attrs["ice_seed"] == sc2.ice.seed and ds.attrs["sensor_seed"] == sc2.sensors.seed
    loop = ClosedLoop(sc2)
    try:
        ds2, _, status = loop.run(progress=False)
    finally:
        loop.close()
    assert status == "complete"
    for name in ("eta_t", "tau_b", "tau_ice_b", "xhat", "y", "floe_position_t"):
        np.testing.assert_array_equal(ds2[name].values, ds[name].values, err_msg=name)


def test_openwater_run_remade_from_the_file(tmp_path):
    sc = load_scenario(DATA / "case1.toml", ["run.duration=20.0",
                                             "disturbance.bias_n=[20.0,-10.0,5.0]"])
    out = tmp_path / "ow.nc"
    run_openwater(sc, out=str(out), progress=False)
    ds = read_results(out)
    sc2 = parse_scenario(ds.attrs["scenario_toml"])
    out2 = tmp_path / "ow2.nc"
    run_openwater(sc2, out=str(out2), progress=False)
    ds2 = read_results(out2)
    assert set(ds2.data_vars) == set(ds.data_vars)
    for name in ds.data_vars:
        np.testing.assert_array_equal(ds2[name].values, ds[name].values, err_msg=name)
    # and the stored scenario is the resolved one (the override is in it)
    assert list(sc2.disturbance.bias_n) == [20.0, -10.0, 5.0]


def test_snapshot_dtypes_and_precision(dp_file):
    """Snapshots are stored compactly: float32 poses and shapes, int8 vertex counts, int32
    floe counts; the float32 positions keep the tank's float64 ones to float32 rounding."""
    sc, ds = dp_file
    assert ds["floe_position_t"].dtype == np.float32
    assert ds["floe_angle"].dtype == np.float32
    assert ds["floe_vertices_local"].dtype == np.float32
    assert ds["floe_n_vertices"].dtype == np.int8
    assert ds["snapshot_floe_count"].dtype == np.int32
    assert ds["snapshot_time"].dtype == np.float64
    np.testing.assert_allclose(ds["snapshot_time"].values, [0.0, 0.5, 1.0], atol=1e-9)
    # the first snapshot is the generated field: compare with a fresh build in float64
    from icetank.build import build_field, build_hull, initial_pose_t

    field, _, _ = build_field(sc, build_hull(sc), initial_pose_t(sc))
    n = int(ds["snapshot_floe_count"].values[0])
    assert n == field.n_floes
    pos = ds["floe_position_t"].values[0, :n].astype(np.float64)
    # float32 has a 2^-24 relative step: 4.8e-7 m at the 24 m end of this basin
    np.testing.assert_allclose(pos, field.position_t, rtol=0, atol=24.0 * 2.0**-24)
    nv = ds["floe_n_vertices"].values[0, :n]
    assert np.array_equal(nv, field.n_vertices)
    assert np.all(np.isnan(ds["floe_position_t"].values[0, n:]))  # padding is NaN
