"""Spectra of the external loads and the closed-loop bandwidth of the DP controller (Figure 9).

The paper (Section 4.2) states the closed-loop bandwidth of the Table 6 gains as
``f_b = [1.83 1.83 1.45] Hz`` and (Figure 9) that the external loads lie "well below" it. Here the
bandwidth is computed from the gains and the control design model instead of quoted:

per DOF i, with the PID law of eq. (26) acting on the whole error and the plant
``M_i e'' + D_i e' = tau_i`` (eq. 12 without bias and disturbances, eqs. 28-29), the transfer
function from the reference to the position (the complementary sensitivity) is

    T_i(s) = (Kd_i s^2 + Kp_i s + Ki_i) / (M_i s^3 + (D_i + Kd_i) s^2 + Kp_i s + Ki_i)

(characteristic polynomial as in :func:`dp.controller.pid_closed_loop_poles`), and the bandwidth
is the lowest frequency at which ``|T_i(j 2 pi f)|`` falls to ``1/sqrt(2)`` (-3 dB), the
definition of Fossen (2011, Section 12.2). The spectrum is the one-sided periodogram of the
mean-removed signal, scaled so that its integral over frequency equals the signal's variance
(Parseval), smoothed with a moving average as in the paper's Figure 9.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = [
    "PAPER_BANDWIDTH_HZ",
    "complementary_sensitivity",
    "closed_loop_bandwidth_hz",
    "load_spectrum",
    "moving_average",
    "energy_fraction_below",
    "plot_external_loads",
]

PAPER_BANDWIDTH_HZ = np.array([1.83, 1.83, 1.45])
"""The closed-loop bandwidth the paper states for the Table 6 gains (Section 4.2), Hz."""


def complementary_sensitivity(f_hz, mass, damping, Kp, Kd, Ki) -> np.ndarray:
    """``T_i(j 2 pi f)`` for every DOF (rows) and frequency (columns), dimensionless.

    Parameters
    ----------
    f_hz : array_like
        Frequencies [Hz].
    mass, damping : (3,) array_like
        Diagonals of M (kg, kg, kg m^2) and D (kg/s, kg/s, kg m^2/s), eqs. (28)-(29).
    Kp, Kd, Ki : (3,) array_like
        PID gains of eq. (26) (Table 6), per DOF [surge, sway, yaw].
    """
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)[None, :]
    M, D, P, Dd, I = (np.asarray(v, dtype=float)[:, None] for v in (mass, damping, Kp, Kd, Ki))
    return (Dd * s**2 + P * s + I) / (M * s**3 + (D + Dd) * s**2 + P * s + I)


def closed_loop_bandwidth_hz(mass, damping, Kp, Kd, Ki) -> np.ndarray:
    """The -3 dB frequency of :func:`complementary_sensitivity` per DOF [Hz].

    Searched on a log grid from 1e-5 to 1e3 Hz and refined by bisection to 1e-9 relative.
    """
    from scipy.optimize import brentq

    f = np.logspace(-5, 3, 4001)
    mag = np.abs(complementary_sensitivity(f, mass, damping, Kp, Kd, Ki))
    out = np.full(3, np.nan)
    for i in range(3):
        below = np.nonzero(mag[i] < 1.0 / np.sqrt(2.0))[0]
        if len(below) == 0 or below[0] == 0:
            continue
        k = below[0]
        args = [np.asarray(v, dtype=float)[i : i + 1] for v in (mass, damping, Kp, Kd, Ki)]

        def g(x, args=args):
            return float(np.abs(complementary_sensitivity([x], *args))[0, 0]) - 2 ** -0.5

        out[i] = brentq(g, f[k - 1], f[k], xtol=1e-12, rtol=1e-9)
    return out


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average of ``n`` samples (``n`` odd); the ends average what exists."""
    n = int(n)
    if n < 1 or n % 2 == 0:
        raise ValueError(f"moving_average: the window must be an odd integer >= 1 (got {n})")
    x = np.asarray(x, dtype=float)
    k = np.ones(n)
    return np.convolve(x, k, mode="same") / np.convolve(np.ones_like(x), k, mode="same")


def load_spectrum(x, dt: float, smooth: int = 9) -> dict:
    """One-sided power spectral density of a sampled load, raw and smoothed.

    Parameters
    ----------
    x : (n,) array_like
        The signal (N or N m), sampled every ``dt`` seconds.
    dt : float
        Sample interval [s].
    smooth : int
        Moving-average window in frequency bins (odd).

    Returns
    -------
    dict
        ``f`` [Hz], ``psd`` and ``psd_smooth`` [unit^2/Hz], ``df`` [Hz], ``variance``
        [unit^2]. ``sum(psd) * df == variance`` (Parseval) to rounding.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or len(x) < 4 or not np.all(np.isfinite(x)):
        raise ValueError("load_spectrum: need a finite 1-D signal of at least 4 samples")
    n = len(x)
    xc = x - x.mean()
    X = np.fft.rfft(xc)
    psd = np.abs(X) ** 2 * dt / n  # two-sided density at f >= 0
    psd[1:] *= 2.0  # fold the negative frequencies onto the positive ones ...
    if n % 2 == 0:
        psd[-1] /= 2.0  # ... except the Nyquist bin, which has no mirror
    f = np.fft.rfftfreq(n, dt)
    df = 1.0 / (n * dt)
    return {"f": f, "psd": psd, "psd_smooth": moving_average(psd, smooth), "df": df,
            "variance": float(xc.var())}


def energy_fraction_below(spec: dict, f_cut: float) -> float:
    """Fraction of the variance (the fluctuating energy) at frequencies ``<= f_cut`` [Hz]."""
    f, p = spec["f"], spec["psd"]
    total = float(p.sum())
    return float(p[f <= f_cut].sum() / total) if total > 0 else float("nan")


def plot_external_loads(ds, bandwidth_hz, path: str | Path | None = None, smooth: int = 9,
                        t_start: float = 0.0, paper_bandwidth_hz=PAPER_BANDWIDTH_HZ):
    """Figure 9: ice and hydrodynamic loads in time and their smoothed spectra, per DOF.

    Parameters
    ----------
    ds : xarray.Dataset
        A closed-loop results file (``tau_ice_b``, ``tau_hydro_b`` in {b}).
    bandwidth_hz : (3,) array_like
        The computed closed-loop bandwidth, marked on the spectra.
    t_start : float
        Leave out the samples before this time [s] (the start-up) from the spectra.
    """
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg",
                                                "module://matplotlib_inline.backend_inline"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = ds["time"].values.astype(float)
    dt = float(np.median(np.diff(t)))
    sel = t >= t_start
    units = ("N", "N", "N m")
    names = ("surge X", "sway Y", "yaw N")
    fig, axs = plt.subplots(3, 2, figsize=(13, 9), constrained_layout=True)
    for i in range(3):
        for var, lab, col in (("tau_ice_b", "ice", "C0"), ("tau_hydro_b", "hydrodynamic", "C1")):
            x = ds[var].values[:, i].astype(float)
            axs[i, 0].plot(t, x, lw=0.5, color=col, label=lab)
            sp = load_spectrum(x[sel], dt, smooth)
            axs[i, 1].semilogy(sp["f"][1:], sp["psd_smooth"][1:], lw=0.8, color=col, label=lab)
        axs[i, 1].axvline(bandwidth_hz[i], color="k", ls="--", lw=1.0,
                          label=f"computed bandwidth {bandwidth_hz[i]:.3f} Hz")
        if paper_bandwidth_hz is not None:
            axs[i, 1].axvline(paper_bandwidth_hz[i], color="0.5", ls=":", lw=1.0,
                              label=f"paper's bandwidth {paper_bandwidth_hz[i]:.2f} Hz")
        axs[i, 0].set_ylabel(f"{names[i]} [{units[i]}]")
        axs[i, 1].set_ylabel(f"PSD [{units[i]}^2/Hz]")
        axs[i, 1].set_xscale("log")
        for a, loc in zip(axs[i], ("upper right", "lower left")):
            a.grid(alpha=0.3)
            a.legend(fontsize=7, loc=loc)
    axs[2, 0].set_xlabel("t [s]")
    axs[2, 1].set_xlabel(f"frequency [Hz] (moving average over {smooth} bins)")
    axs[0, 0].set_title("external loads on the vessel in {b}")
    axs[0, 1].set_title("smoothed one-sided spectra (mean removed)")
    fig.suptitle(f"Figure 9: {ds.attrs.get('scenario_name', '')}")
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path
    return fig
