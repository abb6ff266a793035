"""Animations of a results file: the ice field snapshots and the vessel, frame by frame.

``icetank animate RESULTS.nc --out FILE.mp4|FILE.gif [--fps N] [--every K]``

Each frame is one ice-field snapshot of the results file (``snapshot_time``), drawn in the tank
frame {t} at model scale with the tank walls, the vessel's waterline polygon at the pose logged
nearest to the snapshot time, and, in DP runs, the origin and axes of the positioning frame {n}
and the setpoint. The caption gives the time and the ice load ``tau_ice_b`` (the load ON the
vessel in {b}) at that sample.

Runs write snapshots every ``run.snapshot_interval`` seconds (5 s by default); for a smooth
animation ask for dense ones, e.g. ``icetank dp SCENARIO --set run.snapshot_interval=0.5``.

MP4 goes through ffmpeg (``apt-get install ffmpeg``, ``conda install -c conda-forge ffmpeg`` or
``brew install ffmpeg``); without it, write a GIF, which Pillow (a matplotlib dependency) makes.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from icetank.plotting import snapshot_colors, snapshot_polygons
from icetank.scenario import ScenarioError

__all__ = ["animate_results", "frame_indices", "ffmpeg_available"]

WRITERS = {".gif": "pillow", ".mp4": "ffmpeg"}


def ffmpeg_available() -> bool:
    """True when an ``ffmpeg`` executable is on the PATH."""
    return shutil.which("ffmpeg") is not None


def frame_indices(n_snapshots: int, every: int) -> np.ndarray:
    """The snapshot indices drawn: every ``every``-th, starting with the first."""
    return np.arange(0, int(n_snapshots), int(every))


def _check_args(path: Path, out: Path, fps: float, every: int) -> str:
    probs = []
    suffix = out.suffix.lower()
    if suffix not in WRITERS:
        probs.append(f"{out}: --out must end in .mp4 or .gif (got {out.suffix or 'no suffix'!r})")
    elif suffix == ".mp4" and not ffmpeg_available():
        probs.append(f"{out}: MP4 needs ffmpeg, which is not installed (apt-get install ffmpeg, "
                     "conda install -c conda-forge ffmpeg, brew install ffmpeg); or write a .gif, "
                     "which needs only Pillow")
    if not (fps > 0 and fps <= 120):
        probs.append(f"{path}: --fps must be in (0, 120] frames per second (got {fps})")
    if every < 1:
        probs.append(f"{path}: --every must be an integer >= 1 (got {every})")
    if probs:
        raise ScenarioError(probs)
    return WRITERS[suffix]


def _hull_outline_b(ds) -> np.ndarray | None:
    """The hull's waterline polygon in {b} (m), rebuilt from the scenario stored in the file."""
    try:
        from icetank.build import build_hull
        from icetank.scenario import parse_scenario

        sc = parse_scenario(ds.attrs["scenario_toml"])
        return np.asarray(build_hull(sc).vertices_b, dtype=float)
    except Exception:  # an old or foreign file: draw the vessel as a point
        return None


def _tank(ds):
    import tomllib

    try:
        d = tomllib.loads(ds.attrs["scenario_toml"])
        return float(d["tank"]["length"]), float(d["tank"]["width"])
    except Exception:
        return None, None


def animate_results(results, out: str | Path, fps: float = 10.0, every: int = 1,
                    dpi: int = 100, progress: bool = False) -> dict:
    """Write an animation of a results file's snapshots; returns a summary dict.

    Parameters
    ----------
    results : str or Path or xarray.Dataset
        A results file of ``icetank tow`` / ``icetank dp`` (or the dataset itself).
    out : str or Path
        ``.mp4`` (needs ffmpeg) or ``.gif`` (Pillow).
    fps : float
        Frames per second of the animation file.
    every : int
        Draw every ``every``-th snapshot.
    dpi : int
        Resolution of the frames.

    Returns
    -------
    dict
        ``frames`` (number written), ``out``, ``writer``, ``snapshot_times`` (s, of the frames).
    """
    from icetank.results import read_results

    path = Path(results) if not hasattr(results, "attrs") else Path("<dataset>")
    out = Path(out)
    writer_name = _check_args(path, out, fps, int(every))
    if hasattr(results, "attrs"):
        ds = results
    else:
        if not path.exists():
            raise ScenarioError([f"{path}: no such results file"])
        try:
            ds = read_results(path)
        except Exception as e:
            raise ScenarioError([f"{path}: not a readable results file: {e}"]) from None
    if "snapshot_time" not in ds or ds.sizes.get("snapshot", 0) == 0:
        raise ScenarioError([f"{path}: the file has no ice-field snapshots (run with "
                             "--set run.snapshot_interval=0.5 for dense ones)"])
    idx = frame_indices(ds.sizes["snapshot"], int(every))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.collections import PolyCollection

    snap_t = ds["snapshot_time"].values.astype(float)
    have_series = "time" in ds.coords and ds.sizes.get("time", 0) > 0
    t_series = ds["time"].values.astype(float) if have_series else np.array([])
    eta_t = ds["eta_t"].values if "eta_t" in ds else None
    tau_ice = ds["tau_ice_b"].values if "tau_ice_b" in ds else None
    eta_id = ds["eta_id_t"].values if "eta_id_t" in ds else None
    setpoint_n = ds["setpoint_n"].values if "setpoint_n" in ds else None
    hull_b = _hull_outline_b(ds)
    L, W = _tank(ds)

    def sample(t):
        if not len(t_series):
            return None
        return int(np.argmin(np.abs(t_series - t)))

    fig, ax = plt.subplots(figsize=(12, 3.6) if (L and W and L / W > 2.5) else (8, 6),
                           constrained_layout=True)
    if L:
        ax.plot([0, L, L, 0, 0], [0, 0, -W, -W, 0], "k", lw=1.0)
        ax.set_xlim(-0.5, L + 0.5)
        ax.set_ylim(-W - 0.5, 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x_t [m]")
    ax.set_ylabel("y_t [m]")
    floes = PolyCollection([], facecolor="#dbe9f6", edgecolor="#7a9cc6", linewidths=0.3)
    ax.add_collection(floes)
    (vessel,) = ax.fill([], [], facecolor="#c0392b", edgecolor="k", lw=0.8, zorder=5)
    (n_x,) = ax.plot([], [], "k-", lw=1.0, zorder=6)
    (n_y,) = ax.plot([], [], "k-", lw=1.0, zorder=6)
    (sp,) = ax.plot([], [], "k+", ms=10, mew=1.5, zorder=7, label="setpoint")
    caption = ax.set_title("")
    axis_len = 1.0  # m: the drawn length of the {n} axes

    def draw(k):
        floes.set_verts(snapshot_polygons(ds, k))
        colors = snapshot_colors(ds, k)  # floes pushed down or tilted drawn darker
        if colors is not None:
            floes.set_facecolor(colors)
        i = sample(snap_t[k])
        text = f"{ds.attrs.get('scenario_name', '')}  t = {snap_t[k]:7.2f} s"
        if i is not None and eta_t is not None:
            x, y, psi = (float(v) for v in eta_t[i])
            if hull_b is not None:
                c, s = np.cos(psi), np.sin(psi)
                vx = x + c * hull_b[:, 0] - s * hull_b[:, 1]
                vy = y + s * hull_b[:, 0] + c * hull_b[:, 1]
                vessel.set_xy(np.column_stack([vx, vy]))
            else:
                vessel.set_xy(np.array([[x, y]] * 3))
        if i is not None and eta_id is not None:
            ox, oy, opsi = (float(v) for v in eta_id[i])
            c, s = np.cos(opsi), np.sin(opsi)
            n_x.set_data([ox, ox + axis_len * c], [oy, oy + axis_len * s])
            n_y.set_data([ox, ox - axis_len * s], [oy, oy + axis_len * c])
            if setpoint_n is not None:
                spx, spy = float(setpoint_n[i][0]), float(setpoint_n[i][1])
                sp.set_data([ox + c * spx - s * spy], [oy + s * spx + c * spy])
        if i is not None and tau_ice is not None:
            X, Y, N = (float(v) for v in tau_ice[i])
            text += f"   ice load on the vessel {{b}}: X = {X:7.2f} N, Y = {Y:7.2f} N, " \
                    f"N = {N:7.2f} N m"
        caption.set_text(text)

    out.parent.mkdir(parents=True, exist_ok=True)
    writer = (animation.PillowWriter(fps=fps) if writer_name == "pillow"
              else animation.FFMpegWriter(fps=fps, codec="libx264",
                                          extra_args=["-pix_fmt", "yuv420p"]))
    tmp = out.with_name(out.stem + ".part" + out.suffix)
    with writer.saving(fig, str(tmp), dpi):
        for j, k in enumerate(idx):
            draw(int(k))
            writer.grab_frame()
            if progress and j % 10 == 0:
                print(f"frame {j + 1}/{len(idx)}", flush=True, file=__import__("sys").stderr)
    plt.close(fig)
    tmp.replace(out)
    return {"frames": int(len(idx)), "out": str(out), "writer": writer_name,
            "fps": float(fps), "every": int(every),
            "snapshot_times": [float(snap_t[k]) for k in idx]}
