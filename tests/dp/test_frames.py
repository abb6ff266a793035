"""Frame transforms of Sec. 2.1: definitions and round trips."""

import numpy as np
import pytest

from dp.frames import (
    DOF,
    R_bn,
    R_nb,
    eta_n_from_t,
    eta_t_dot_from_nu_b,
    eta_t_from_n,
    nu_b_from_t,
    vec_b_to_n,
    vec_n_to_b,
    wrap_angle,
)

ROUND_OFF = 1e-12  # double precision with O(1) magnitudes


def test_dof_indices():
    assert (DOF.SURGE, DOF.SWAY, DOF.YAW) == (0, 1, 2)


def test_wrap_angle_range_and_congruence(rng):
    a = rng.uniform(-50.0, 50.0, 10_000)
    w = wrap_angle(a)
    assert np.all(w > -np.pi) and np.all(w <= np.pi)
    k = (a - w) / (2 * np.pi)  # an integer number of turns was removed
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    assert wrap_angle(np.pi) == pytest.approx(np.pi)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)  # interval is (-pi, pi]
    assert wrap_angle(3 * np.pi) == pytest.approx(np.pi)
    assert isinstance(wrap_angle(1.0), float)


def test_R_nb_maps_surge_to_heading_direction():
    psi = 0.7
    v_n = R_nb(psi) @ np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(v_n, [np.cos(psi), np.sin(psi), 0.0], atol=ROUND_OFF)
    # yaw rate is unchanged; R is orthonormal with det 1
    R = R_nb(psi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=ROUND_OFF)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R_bn(psi), R.T, atol=ROUND_OFF)


def test_vectorised_rotation_matches_matrix(rng):
    psi = rng.uniform(-4, 4, (5, 7))
    v = rng.normal(size=(5, 7, 3))
    expected = np.einsum("...ij,...j->...i", R_nb(psi), v)
    np.testing.assert_allclose(vec_b_to_n(psi, v), expected, atol=ROUND_OFF)
    np.testing.assert_allclose(vec_n_to_b(psi, vec_b_to_n(psi, v)), v, atol=ROUND_OFF)
    # scalar fast path agrees with the broadcast path
    np.testing.assert_allclose(vec_b_to_n(float(psi[0, 0]), v[0, 0]), expected[0, 0])


def test_eta_round_trip_t_n_t(rng):
    eta_t = rng.uniform(-30, 30, (100, 3))
    eta_t[:, 2] = rng.uniform(-np.pi, np.pi, 100)
    eta_id = rng.uniform(-30, 30, (100, 3))
    eta_id[:, 2] = 0.0
    eta_n = eta_n_from_t(eta_t, eta_id)
    np.testing.assert_allclose(eta_n[:, :2], eta_t[:, :2] - eta_id[:, :2], atol=ROUND_OFF)
    back = eta_t_from_n(eta_n, eta_id)
    np.testing.assert_allclose(back[:, :2], eta_t[:, :2], atol=1e-11)
    np.testing.assert_allclose(wrap_angle(back[:, 2] - eta_t[:, 2]), 0.0, atol=ROUND_OFF)
    # 1-D fast path
    np.testing.assert_allclose(eta_n_from_t(eta_t[0], eta_id[0]), eta_n[0], atol=ROUND_OFF)


def test_velocity_round_trip_and_definition(rng):
    psi = rng.uniform(-np.pi, np.pi, 50)
    eta_t_dot = rng.normal(size=(50, 3))
    eta_id_dot = rng.normal(size=(50, 3))
    eta_id_dot[:, 2] = 0.0
    nu_b = nu_b_from_t(eta_t_dot, eta_id_dot, psi)
    # definition: nu_b = R(psi)^T (eta_t_dot - eta_id_dot)
    expected = np.einsum("...ji,...j->...i", R_nb(psi), eta_t_dot - eta_id_dot)
    np.testing.assert_allclose(nu_b, expected, atol=ROUND_OFF)
    back = eta_t_dot_from_nu_b(nu_b, eta_id_dot, psi)
    np.testing.assert_allclose(back, eta_t_dot, atol=ROUND_OFF)


def test_inputs_not_aliased():
    eta_t = np.array([1.0, 2.0, 0.5])
    out = eta_n_from_t(eta_t, np.zeros(3))
    out[0] = 99.0
    assert eta_t[0] == 1.0


def test_axes_are_y_to_port_z_up():
    """{b}: x forward, y to port, z up (as the hull, the tank and Table 5 have it).

    Table 5's "Port" thrusters (1 and 5) sit at y > 0. Pushing forward on a port thruster
    turns the bow to starboard, i.e. a negative yaw moment when z is up (N = x fy - y fx);
    a positive yaw rate turns the bow's direction from +x towards +y (counter-clockwise seen
    from above). With z down (y to starboard) both signs would be the opposite.
    """
    from dp import ThrusterParams, thrust_configuration_matrix

    p = ThrusterParams()
    assert p.y[0] > 0 and p.y[4] > 0  # 1 Port-Bow, 5 Port-Stern
    assert p.y[2] < 0 and p.y[5] < 0  # 3 Stb-Bow, 6 Stb-Stern
    T = thrust_configuration_matrix(p.x, p.y)
    u = np.zeros(12)
    u[0] = 10.0  # thruster 1 pushes forward
    assert (T @ u)[DOF.YAW] == pytest.approx(-p.y[0] * 10.0)
    assert (T @ u)[DOF.YAW] < 0
    # heading after a small positive yaw: the bow points towards +y of {n}
    bow_n = R_nb(0.1) @ np.array([1.0, 0.0, 0.0])
    assert bow_n[1] > 0
