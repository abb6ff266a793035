"""Figures from results files (Figure 10 of the paper and the towing loads)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from icetank.froude import LAMBDA, to_full_scale


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - interactive sessions keep theirs
            pass
    import matplotlib.pyplot as plt

    return plt


def snapshot_polygons(ds, index: int = -1) -> list[np.ndarray]:
    """The floes of snapshot ``index`` of a results file as polygons in {t} (m)."""
    n = int(ds["snapshot_floe_count"].values[index])
    pos = ds["floe_position_t"].values[index, :n].astype(float)
    ang = ds["floe_angle"].values[index, :n].astype(float)
    nv = ds["floe_n_vertices"].values[index, :n].astype(int)
    vl = ds["floe_vertices_local"].values[index, :n].astype(float)
    c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
    xs = pos[:, None, 0] + c * vl[..., 0] - s * vl[..., 1]
    ys = pos[:, None, 1] + s * vl[..., 0] + c * vl[..., 1]
    return [np.column_stack([xs[i, : nv[i]], ys[i, : nv[i]]]) for i in range(n)]


def snapshot_colors(ds, index: int = -1) -> np.ndarray | None:
    """RGB face colours (n, 3) of the floes of a snapshot, shaded by how far the hull pushed
    them into the third dimension: the larger of ``-heave / HEAVE_SCALE_M`` and
    ``tilt / TILT_SCALE_RAD`` (white: level at the surface; dark blue: a thickness down or
    30 deg tilted). None for a results file without heave (older files)."""
    if "floe_heave" not in ds:
        return None
    n = int(ds["snapshot_floe_count"].values[index])
    heave = np.nan_to_num(ds["floe_heave"].values[index, :n].astype(float))
    tilt = np.hypot(np.nan_to_num(ds["floe_roll"].values[index, :n].astype(float)),
                    np.nan_to_num(ds["floe_pitch"].values[index, :n].astype(float)))
    depth = np.clip(np.maximum(-heave / HEAVE_SCALE_M, tilt / TILT_SCALE_RAD), 0.0, 1.0)
    light = np.array([0.859, 0.914, 0.965])  # #dbe9f6
    dark = np.array([0.12, 0.25, 0.52])
    return light[None] * (1.0 - depth[:, None]) + dark[None] * depth[:, None]


def draw_snapshot(ax, ds, index: int = -1, **kw):
    """Draw one ice-field snapshot of a results file on ``ax`` (tank frame, model scale),
    floes shaded by :func:`snapshot_colors` unless ``facecolor`` is given."""
    from matplotlib.collections import PolyCollection

    if "floe_position_t" not in ds:
        return None
    pc = PolyCollection(snapshot_polygons(ds, index), facecolor=kw.get("facecolor", "#dbe9f6"),
                        edgecolor=kw.get("edgecolor", "#7a9cc6"), linewidths=0.3)
    colors = None if "facecolor" in kw else snapshot_colors(ds, index)
    if colors is not None:
        pc.set_facecolor(colors)
    ax.add_collection(pc)
    return pc


#: m and rad at which a floe is drawn darkest (pushed a thickness down, or tilted 30 deg)
HEAVE_SCALE_M = 0.03
TILT_SCALE_RAD = 0.52


def plot_dp_run(ds, path: str | Path | None = None, lam: float = LAMBDA, title: str = ""):
    """The panels of Figure 10 for one closed-loop run.

    Positioning-frame trace at full scale (lambda), tank-frame position with the ice at the last
    snapshot, heading, control input norms and observer performance Q(t).
    """
    plt = _plt()
    t = ds["time"].values
    eta_n = ds["eta_n"].values
    eta_t = ds["eta_t"].values
    eta_id = ds["eta_id_t"].values
    tau = ds["tau_b"].values
    fig = plt.figure(figsize=(13, 9), constrained_layout=True)
    gs = fig.add_gridspec(3, 2)
    ax = fig.add_subplot(gs[0, 0])
    ax.plot(to_full_scale(eta_n[:, 1], "length", lam), to_full_scale(eta_n[:, 0], "length", lam),
            lw=0.8)
    ax.plot([0], [0], "k+", ms=12)
    ax.set_xlabel("y_n [m, full scale]")
    ax.set_ylabel("x_n [m, full scale]")
    ax.set_title(f"positioning frame {{n}} (lambda = {lam:g})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(gs[0, 1])
    draw_snapshot(ax, ds, -1)
    ax.plot(eta_id[:, 0], eta_id[:, 1], "k--", lw=0.8, label="{n} origin (drift)")
    ax.plot(eta_t[:, 0], eta_t[:, 1], "r", lw=1.0, label="vessel")
    L, W = _tank_size(ds)
    if L:
        ax.plot([0, L, L, 0, 0], [0, 0, -W, -W, 0], "k", lw=1)
    ax.set_xlabel("x_t [m]")
    ax.set_ylabel("y_t [m]")
    ax.set_title("tank frame {t} (model scale), ice at the last snapshot")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper right", fontsize=8)

    ax = fig.add_subplot(gs[1, 0])
    ax.plot(t, np.degrees(eta_n[:, 2]), lw=0.8, label="psi")
    if "xhat" in ds:
        ax.plot(t, np.degrees(ds["xhat"].values[:, 2]), lw=0.6, alpha=0.7, label="psi_hat")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("heading [deg]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(gs[1, 1])
    ax.plot(t, np.hypot(tau[:, 0], tau[:, 1]), lw=0.6, label="|[X, Y]| [N]")
    ax.plot(t, np.abs(tau[:, 2]), lw=0.6, label="|N| [N m]")
    if "tau_ice_b" in ds:
        ti = ds["tau_ice_b"].values
        ax.plot(t, np.hypot(ti[:, 0], ti[:, 1]), lw=0.5, alpha=0.6, label="|ice [X, Y]| [N]")
    ax.set_xlabel("t [s]")
    ax.set_title("control input norms")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(gs[2, 0])
    err = np.hypot(eta_n[:, 0] - ds["setpoint_n"].values[:, 0],
                   eta_n[:, 1] - ds["setpoint_n"].values[:, 1])
    ax.plot(t, err, lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [m, model scale]")
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(gs[2, 1])
    ctrl = (f"suite {ds.attrs.get('controlling_suite', '?')} "
            f"{ds.attrs.get('controlling_observer', '')} (controlling)")
    ax.plot(t, ds["Q"].values, label=ctrl)
    if "Q_extra" in ds:
        names = [s.strip() for s in str(ds.attrs.get("extra_observers", "")).split(",")]
        q = ds["Q_extra"].values
        for k in range(q.shape[1]):
            ax.plot(t, q[:, k], label=(names[k] if k < len(names) else f"extra {k}"))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("Q(t) (eq. 30)")
    ax.set_title("observer performance")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.suptitle(title or str(ds.attrs.get("scenario_name", "")))
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path
    return fig


def _tank_size(ds):
    import tomllib

    try:
        sc = tomllib.loads(ds.attrs["scenario_toml"])
        return sc["tank"]["length"], sc["tank"]["width"]
    except Exception:
        return None, None
