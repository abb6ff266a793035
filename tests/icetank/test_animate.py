"""``icetank animate``: the file it writes decodes, with one frame per drawn snapshot."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from icetank.animate import animate_results, ffmpeg_available, frame_indices
from icetank.cli import main
from icetank.results import SignalLog, SnapshotLog, make_dataset, write_netcdf
from icetank.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def _gif_frames(path: Path) -> int:
    from PIL import Image

    with Image.open(path) as im:
        assert im.format == "GIF"
        return int(im.n_frames)


def _synthetic_results(tmp_path: Path, n_snap: int = 7) -> Path:
    """A small DP-like results file made without the ice tank: 3 floes drifting past."""
    sc = load_scenario(ROOT / "data" / "quickstart.toml", ["run.duration=3.0"])
    log = SignalLog(30)
    log.declare("eta_t", (3,), "m, m, rad", "t", "vessel pose")
    log.declare("eta_id_t", (3,), "m, m, rad", "t", "{n} in {t}")
    log.declare("setpoint_n", (3,), "m, m, rad", "n", "setpoint")
    log.declare("tau_ice_b", (3,), "N, N, N m", "b", "ice load")
    for i in range(30):
        t = 0.1 * (i + 1)
        log.append(t, eta_t=[10.5 + 0.01 * i, -4.5, 0.0], eta_id_t=[10.5, -4.5, 0.0],
                   setpoint_n=[0.0, 0.0, 0.0], tau_ice_b=[-1.0, 0.1 * i, 0.0])
    snaps = SnapshotLog()
    square = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]])
    for k in range(n_snap):
        snaps.add(0.5 * k, {"position_t": [[14.0 - 0.1 * k, -4.5 + d] for d in (-1, 0, 1)],
                            "angle": [0.0, 0.1 * k, 0.2],
                            "n_vertices": [4, 4, 4],
                            "vertices_local": np.stack([square] * 3)})
    ds = make_dataset(log, sc, snapshots=snaps, mode="dp")
    return write_netcdf(ds, tmp_path / "synthetic.nc")


def test_frame_indices_every():
    assert frame_indices(7, 1).tolist() == list(range(7))
    assert frame_indices(7, 3).tolist() == [0, 3, 6]


def test_gif_has_one_frame_per_snapshot(tmp_path):
    path = _synthetic_results(tmp_path, n_snap=7)
    out = tmp_path / "anim.gif"
    s = animate_results(path, out, fps=5, every=2)
    assert s["frames"] == 4 and s["writer"] == "pillow"
    assert _gif_frames(out) == 4  # snapshots 0, 2, 4, 6
    assert not list(tmp_path.glob("*.part*")), "the partial file was renamed"


def test_cli_bad_input_names_file_and_range(tmp_path, capsys):
    path = _synthetic_results(tmp_path, n_snap=2)
    assert main(["animate", str(path), "--out", str(tmp_path / "a.avi")]) == 2
    assert "a.avi" in capsys.readouterr().err
    assert main(["animate", str(path), "--out", str(tmp_path / "a.gif"), "--every", "0"]) == 2
    assert "--every must be an integer >= 1" in capsys.readouterr().err
    assert main(["animate", str(tmp_path / "missing.nc"), "--out", str(tmp_path / "a.gif")]) == 2
    assert "missing.nc: no such results file" in capsys.readouterr().err


@pytest.mark.skipif(ffmpeg_available(), reason="ffmpeg is installed: MP4 is allowed")
def test_mp4_without_ffmpeg_says_how_to_get_it(tmp_path, capsys):
    path = _synthetic_results(tmp_path, n_snap=2)
    assert main(["animate", str(path), "--out", str(tmp_path / "a.mp4")]) == 2
    assert "ffmpeg" in capsys.readouterr().err


@pytest.mark.skipif(not ffmpeg_available(), reason="needs ffmpeg")
def test_mp4_decodes(tmp_path):
    path = _synthetic_results(tmp_path, n_snap=5)
    out = tmp_path / "anim.mp4"
    animate_results(path, out, fps=5)
    r = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                        "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0", str(out)],
                       capture_output=True, text=True, check=True)
    assert int(r.stdout.strip()) == 5


@pytest.mark.slow
def test_animate_quickstart_results(tmp_path):
    """The acceptance case: a short quick-start run with dense snapshots, then its GIF."""
    nc = tmp_path / "quickstart.nc"
    r = subprocess.run(
        [sys.executable, "-m", "icetank.cli", "dp", str(ROOT / "data" / "quickstart.toml"),
         "--duration", "2.0", "--snapshot-interval", "0.5", "--out", str(nc), "--no-progress",
         "--json"], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run(
        [sys.executable, "-m", "icetank.cli", "animate", str(nc), "--out",
         str(tmp_path / "quickstart.gif"), "--fps", "4", "--json"],
        capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads(r.stdout.strip().splitlines()[-1])
    # snapshots at 0, 0.5, 1.0, 1.5 s during the run and one at its end (2.0 s)
    assert s["frames"] == 5
    assert _gif_frames(tmp_path / "quickstart.gif") == 5
