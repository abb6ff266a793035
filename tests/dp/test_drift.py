"""Ice drift generator of Sec. 2.4, eqs. (5)-(7)."""

import numpy as np
import pytest

from dp import DriftParams, EllipticDrift, LinearDrift, NoDrift, make_drift

ROUND_OFF = 1e-12


@pytest.fixture
def drift() -> EllipticDrift:
    return EllipticDrift(DriftParams())  # a = 45 m, b = 4.5 m, v_i = 0.2 m/s


def test_start_speed_is_max_speed(drift):
    s = drift.update(0.0)
    np.testing.assert_allclose(s.eta_id, drift.params.eta0_t, atol=ROUND_OFF)
    np.testing.assert_allclose(s.eta_id_dot, [0.2, 0.0, 0.0], atol=ROUND_OFF)


def test_pivot_speed_and_run_duration(drift):
    p = drift.params
    alpha = p.max_speed / p.a
    assert drift.run_duration == pytest.approx(np.pi / alpha)
    assert drift.run_duration == pytest.approx(706.858, abs=1e-3)  # the paper's 707 s run
    s = drift.update(0.5 * drift.run_duration)
    assert np.linalg.norm(s.eta_id_dot) == pytest.approx(p.b * alpha, rel=1e-12)
    # pivot: furthest along x of {t}
    assert s.eta_id[0] - p.eta0_t[0] == pytest.approx(p.a, rel=1e-12)


def test_endpoint(drift):
    p = drift.params
    s = drift.update(drift.run_duration)
    np.testing.assert_allclose(s.eta_id - p.eta0_t, [0.0, -2.0 * p.b, 0.0], atol=1e-10)
    assert np.linalg.norm(s.eta_id_dot) == pytest.approx(p.max_speed, rel=1e-12)


def test_second_derivative_of_the_pose_is_eq7_psi(drift):
    """Eq. (7) as printed, Psi = [-a alpha^2 sin(alpha t), -b alpha^2 cos(alpha t), 0], written
    here from the paper, against the second central difference of the POSE eta_id (not the
    generator's own acceleration output): the reading "Psi is the second derivative"."""
    p = drift.params
    alpha = p.max_speed / p.a
    h = 0.5  # s; truncation h^2 / 12 * a alpha^4 ~ 8e-10 m/s^2, round-off 1e-14 / h^2 ~ 4e-14
    for t in np.linspace(1.0, drift.run_duration - 1.0, 37):
        fd = (drift.update(t + h).eta_id - 2 * drift.update(t).eta_id
              + drift.update(t - h).eta_id) / h**2
        psi = np.array([-p.a * alpha**2 * np.sin(alpha * t),
                        -p.b * alpha**2 * np.cos(alpha * t), 0.0])
        np.testing.assert_allclose(fd, psi, atol=1e-8)
        # and the generator's acceleration output is that same Psi
        np.testing.assert_allclose(drift.update(t).eta_id_ddot, psi, atol=1e-8)


def test_derivatives_are_consistent(drift):
    # central differences: truncation O(h^2 * third derivative) ~ 1e-12 for h = 0.01 s
    h = 0.01
    for t in (3.0, 200.0, 500.0):
        fd_v = (drift.update(t + h).eta_id - drift.update(t - h).eta_id) / (2 * h)
        fd_a = (drift.update(t + h).eta_id_dot - drift.update(t - h).eta_id_dot) / (2 * h)
        np.testing.assert_allclose(fd_v, drift.update(t).eta_id_dot, atol=1e-8)
        np.testing.assert_allclose(fd_a, drift.update(t).eta_id_ddot, atol=1e-10)


def test_reset_shifts_time_origin(drift):
    drift.reset(100.0)
    np.testing.assert_allclose(drift.update(100.0).eta_id, drift.params.eta0_t, atol=ROUND_OFF)


def test_linear_and_none():
    lin = make_drift(DriftParams(kind="linear", max_speed=0.1, direction_deg=90.0))
    assert isinstance(lin, LinearDrift)
    s = lin.update(10.0)
    np.testing.assert_allclose(s.eta_id - lin.params.eta0_t, [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.eta_id_ddot, 0.0)
    none = make_drift(DriftParams(kind="none"))
    assert isinstance(none, NoDrift)
    np.testing.assert_allclose(none.update(123.0).eta_id_dot, 0.0)


def test_bad_kind_is_rejected():
    with pytest.raises(ValueError, match="DriftParams.kind"):
        DriftParams(kind="circular")
