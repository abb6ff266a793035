"""Spectra (Parseval, peak location, smoothing) and the closed-loop bandwidth of Figure 9."""

from __future__ import annotations

import numpy as np
import pytest

from icetank.spectra import (
    closed_loop_bandwidth_hz,
    complementary_sensitivity,
    energy_fraction_below,
    load_spectrum,
    moving_average,
)

# Table 6 and eqs. (28)-(29)
M = [2535.0, 2535.0, 8485.0]
D = [75.0, 100.0, 3205.0]
KP = [200.0, 200.0, 400.0]
KD = [1000.0, 1000.0, 3000.0]
KI = [6.0, 6.0, 14.0]

PARSEVAL_RTOL = 1e-10
"""The periodogram's integral is the variance exactly; only rounding separates them."""


@pytest.mark.parametrize("n", [1000, 1001])
def test_parseval(n):
    rng = np.random.default_rng(3)
    x = 5.0 + np.cumsum(rng.normal(size=n)) + rng.normal(size=n)
    sp = load_spectrum(x, dt=0.05)
    assert sp["psd"].sum() * sp["df"] == pytest.approx(np.var(x), rel=PARSEVAL_RTOL)
    assert sp["psd"][0] == pytest.approx(0.0, abs=1e-9)  # the mean is removed


def test_sinusoid_peak_and_energy_fraction():
    dt, n = 0.05, 4000  # 200 s: 0.005 Hz bins; 0.3 Hz and 2.0 Hz fall on bins exactly
    t = dt * np.arange(n)
    x = 3.0 * np.sin(2 * np.pi * 0.3 * t) + 1.0 * np.sin(2 * np.pi * 2.0 * t)
    sp = load_spectrum(x, dt)
    assert sp["f"][np.argmax(sp["psd"])] == pytest.approx(0.3, abs=sp["df"])
    # variances 9/2 and 1/2: 90 % of the energy lies below 1 Hz
    assert energy_fraction_below(sp, 1.0) == pytest.approx(0.9, abs=1e-9)


def test_moving_average_keeps_a_constant_and_needs_odd_window():
    assert np.allclose(moving_average(np.full(20, 2.5), 7), 2.5)
    with pytest.raises(ValueError, match="odd"):
        moving_average(np.ones(5), 4)


def test_bandwidth_of_a_second_order_loop_is_its_natural_frequency():
    """Ki = Kd = 0, D = sqrt(2) w M, Kp = w^2 M: T = w^2 / (s^2 + sqrt(2) w s + w^2), a
    Butterworth pair whose -3 dB frequency is w exactly."""
    w = np.array([0.5, 1.0, 3.0])
    m = np.array([2.0, 10.0, 7.0])
    fb = closed_loop_bandwidth_hz(m, np.sqrt(2) * w * m, w**2 * m, [0, 0, 0], [0, 0, 0])
    assert np.allclose(fb, w / (2 * np.pi), rtol=1e-7)


def test_table6_bandwidth_against_scipy_freqs():
    """Differential check with scipy.signal.freqs on the same polynomials."""
    from scipy.signal import freqs

    fb = closed_loop_bandwidth_hz(M, D, KP, KD, KI)
    for i in range(3):
        _, h = freqs([KD[i], KP[i], KI[i]], [M[i], D[i] + KD[i], KP[i], KI[i]],
                     worN=[2 * np.pi * fb[i]])
        assert abs(h[0]) == pytest.approx(2 ** -0.5, rel=1e-6)
    below = np.abs(complementary_sensitivity(0.5 * fb, M, D, KP, KD, KI))
    assert np.all(np.diag(below) > 2 ** -0.5)  # the first crossing, not a later one
    # the value the notebook reports beside the paper's 1.83 / 1.83 / 1.45 Hz
    assert np.allclose(fb, [0.0878, 0.0866, 0.0177], rtol=5e-3)  # 3 significant digits
