"""Self-describing results files: an xarray Dataset written to netCDF.

Every signal is one variable with ``units``, ``frame`` and ``long_name`` attributes; the global
attributes hold the resolved scenario text, its path, the overrides, the seeds, the software
version, the run status (``complete``, ``interrupted``, ``failed``) and the simulated time at
which the run stopped, so that a file explains itself.
"""

from __future__ import annotations

import datetime as _dt
import os
import signal
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["SignalLog", "SnapshotLog", "make_dataset", "write_netcdf", "read_results",
           "Checkpointer"]

_COMPONENTS = {
    3: ("surge", "sway", "yaw"),
}


@dataclass
class _Sig:
    data: np.ndarray
    units: str
    frame: str
    long_name: str
    components: tuple[str, ...] | None


class SignalLog:
    """Time series logged into preallocated arrays (never stacked per step).

    Parameters
    ----------
    n_max : int
        Capacity in samples; :meth:`append` beyond it raises.
    """

    def __init__(self, n_max: int):
        self.n_max = int(n_max)
        self.n = 0
        self.time = np.full(self.n_max, np.nan)
        self._sig: dict[str, _Sig] = {}

    def declare(self, name: str, shape: tuple[int, ...] = (), units: str = "-", frame: str = "",
                long_name: str = "", components: tuple[str, ...] | None = None) -> None:
        """Declare a signal of per-sample ``shape`` with its metadata."""
        if components is None and len(shape) == 1:
            components = _COMPONENTS.get(shape[0])
        self._sig[name] = _Sig(np.full((self.n_max, *shape), np.nan), units, frame,
                               long_name or name, components)

    def append(self, t: float, **values) -> None:
        """Store one sample at time ``t`` [s]; undeclared names are errors."""
        if self.n >= self.n_max:
            raise IndexError(f"SignalLog full ({self.n_max} samples)")
        i = self.n
        self.time[i] = t
        for k, v in values.items():
            self._sig[k].data[i] = v
        self.n += 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: s.data[: self.n] for k, s in self._sig.items()}

    def to_dataset_vars(self):
        import xarray as xr

        out = {}
        for k, s in self._sig.items():
            d = s.data[: self.n]
            dims = ["time"]
            coords = {}
            for j, n in enumerate(d.shape[1:]):
                if j == 0 and s.components is not None and len(s.components) == n:
                    dim = "dof" if s.components == ("surge", "sway", "yaw") else f"{k}_comp"
                else:
                    dim = f"{k}_dim{j}"
                dims.append(dim)
                if dim == "dof":
                    coords["dof"] = list(s.components)
            attrs = {"units": s.units, "long_name": s.long_name}
            if s.frame:
                attrs["frame"] = s.frame
            out[k] = xr.Variable(dims, d, attrs)
        return out


#: signals of the 3-D ice load that the DP system does not see (the vessel is planar):
#: name -> (shape, units, frame, long_name); :func:`hull_3d_values` reads them off a period
HULL_3D_SIGNALS = {
    "vertical_load_b": ((3,), "N, N m, N m", "b",
                        "vertical force and roll and pitch moments of the ice on the hull, about "
                        "the reference point at the waterline (period mean)"),
    "ice_area_under_hull": ((), "m^2", "", "plan area of the floes touching the hull bottom "
                            "(period mean)"),
    "max_hull_penetration": ((), "m", "", "largest penetration of a floe into the hull volume "
                             "in the period"),
}


def hull_3d_values(res) -> dict:
    """The :data:`HULL_3D_SIGNALS` of one :class:`taichi_ice.AdvanceResult`."""
    return {k: getattr(res, k) for k in HULL_3D_SIGNALS}


@dataclass
class SnapshotLog:
    """Ice-field snapshots: floe poses and shapes at a configurable interval."""

    times: list[float] = field(default_factory=list)
    frames: list[dict] = field(default_factory=list)

    def add(self, t: float, snap: dict) -> None:
        self.times.append(float(t))
        self.frames.append({k: np.asarray(v) for k, v in snap.items()})

    def to_dataset_vars(self):
        import xarray as xr

        if not self.frames:
            return {}
        nmax = max(len(f["position_t"]) for f in self.frames)
        vmax = max(f["vertices_local"].shape[1] for f in self.frames)
        ns = len(self.frames)
        pos = np.full((ns, nmax, 2), np.nan, np.float32)
        ang = np.full((ns, nmax), np.nan, np.float32)
        nv = np.zeros((ns, nmax), np.int8)
        verts = np.full((ns, nmax, vmax, 2), np.nan, np.float32)
        count = np.zeros(ns, np.int32)
        vert = {k: np.full((ns, nmax), np.nan, np.float32) for k in ("heave", "roll", "pitch")}
        for i, f in enumerate(self.frames):
            n = len(f["position_t"])
            count[i] = n
            pos[i, :n] = f["position_t"]
            ang[i, :n] = f["angle"]
            for k in vert:
                if k in f:
                    vert[k][i, :n] = f[k]
            nv[i, :n] = f["n_vertices"]
            v = f["vertices_local"]
            verts[i, :n, : v.shape[1]] = v
        return {
            "snapshot_time": xr.Variable(("snapshot",), np.array(self.times),
                                         {"units": "s", "long_name": "snapshot time"}),
            "snapshot_floe_count": xr.Variable(("snapshot",), count,
                                               {"units": "-", "long_name": "live floes"}),
            "floe_position_t": xr.Variable(("snapshot", "floe", "xy"), pos,
                                           {"units": "m", "frame": "t",
                                            "long_name": "floe centroid"}),
            "floe_angle": xr.Variable(("snapshot", "floe"), ang,
                                      {"units": "rad", "frame": "t", "long_name": "floe yaw"}),
            "floe_heave": xr.Variable(("snapshot", "floe"), vert["heave"],
                                      {"units": "m", "frame": "t", "long_name":
                                       "floe centroid height above its equilibrium height"}),
            "floe_roll": xr.Variable(("snapshot", "floe"), vert["roll"],
                                     {"units": "rad", "frame": "t", "long_name":
                                      "floe tilt about the x axis of {t} (rotation vector)"}),
            "floe_pitch": xr.Variable(("snapshot", "floe"), vert["pitch"],
                                      {"units": "rad", "frame": "t", "long_name":
                                       "floe tilt about the y axis of {t} (rotation vector)"}),
            "floe_n_vertices": xr.Variable(("snapshot", "floe"), nv,
                                           {"units": "-", "long_name": "polygon vertices"}),
            "floe_vertices_local": xr.Variable(
                ("snapshot", "floe", "vertex", "xy"), verts,
                {"units": "m", "frame": "floe", "long_name": "polygon about the centroid"}),
        }


def make_dataset(log: SignalLog | None, scenario=None, *, status: str = "complete",
                 stopped_at: float | None = None, message: str = "",
                 snapshots: SnapshotLog | None = None, summary: dict | None = None,
                 extra_vars: dict | None = None, **attrs):
    """Assemble the Dataset: signals, snapshots, scenario and run metadata."""
    import xarray as xr

    from icetank import __version__

    data_vars = {}
    coords = {}
    if log is not None:
        data_vars.update(log.to_dataset_vars())
        coords["time"] = ("time", log.time[: log.n], {"units": "s", "long_name": "simulated time"})
    if snapshots is not None:
        data_vars.update(snapshots.to_dataset_vars())
    if extra_vars:
        data_vars.update(extra_vars)
    ds = xr.Dataset(data_vars, coords=coords)
    if "dof" in ds.dims:
        ds = ds.assign_coords(dof=["surge", "sway", "yaw"])
    ds.attrs.update(
        title="icetank results",
        software=f"icetank {__version__}",
        created=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        status=status,
        message=message,
        conventions="SNAME eta=[x,y,psi], nu=[u,v,r], tau=[X,Y,N]; frames t (tank), "
                    "n (positioning), b (body); model scale SI",
    )
    if stopped_at is not None:
        ds.attrs["stopped_at_s"] = float(stopped_at)
    if scenario is not None:
        ds.attrs["scenario_toml"] = scenario.to_toml()
        ds.attrs["scenario_path"] = scenario.path
        ds.attrs["scenario_overrides"] = " ".join(scenario.overrides)
        ds.attrs["scenario_name"] = scenario.meta.name
        ds.attrs["ice_seed"] = int(scenario.ice.seed)
        ds.attrs["sensor_seed"] = int(scenario.sensors.seed)
    if summary:
        for k, v in summary.items():
            if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
                ds.attrs[f"summary_{k}"] = float(v)
            elif isinstance(v, (list, tuple, np.ndarray)):
                arr = np.asarray(v, dtype=float)
                ds.attrs[f"summary_{k}"] = arr
    for k, v in attrs.items():
        ds.attrs[k] = v
    return ds


def write_netcdf(ds, path: str | Path, compress: bool = True) -> Path:
    """Write atomically (temporary file, then rename), compressed unless ``compress=False``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    enc = {}
    for k, v in ds.data_vars.items():
        if compress and v.dtype.kind in "fiu" and v.size > 1000:
            enc[k] = {"zlib": True, "complevel": 4}
    ds.to_netcdf(tmp, engine="netcdf4", encoding=enc)
    os.replace(tmp, path)
    return path


@contextmanager
def _interrupts_deferred():
    """Hold Ctrl-C / SIGTERM until the block is done, then raise KeyboardInterrupt.

    A KeyboardInterrupt inside the netCDF library can leave its file (and xarray's lock on it)
    in use, so that the final write of the interrupted run would hang. Only the main thread
    receives signals in Python; elsewhere this does nothing.
    """
    got = []

    def hold(signum, frame):
        got.append(signum)

    try:
        old = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if got:
            raise KeyboardInterrupt


class Checkpointer:
    """Rewrites a results file while a run goes on, so that a killed run leaves a file.

    Every ``interval`` simulated seconds :meth:`maybe_write` replaces the file atomically
    (:func:`write_netcdf`: a temporary file, then a rename) with the dataset built so far,
    with ``status = "running"``. If the process is killed (SIGKILL, power loss) the file holds
    the run up to the last checkpoint.

    Each checkpoint rewrites the whole file, so a checkpoint costs more the longer the run
    has gone: with a fixed interval their total cost would grow with the square of the run's
    length. So a due checkpoint is also put off (and tried again at every later call) until
    the wall time since the end of the last one is at least that one's cost (building the
    dataset and writing it) divided by ``wall_share``: checkpoints then take at most about
    ``wall_share`` of the wall time, and a killed run loses at most ``interval`` simulated
    seconds or the last ``cost / wall_share`` wall seconds, whichever is more. The first
    checkpoint's cost is not counted (it holds the netCDF library's one-time set-up), so the
    second one is always on time.

    Parameters
    ----------
    path : path or None
        The results file (None: do nothing).
    interval : float
        Simulated seconds between checkpoints (0: none).
    wall_share : float
        In (0, 1]: the most of the wall time the checkpoints may take (1: every ``interval``
        whatever they cost).
    clock : callable
        The wall clock (seconds; ``time.perf_counter``): tests pass their own.
    """

    def __init__(self, path: str | Path | None, interval: float, wall_share: float = 1.0,
                 clock=time.perf_counter):
        if not 0.0 < wall_share <= 1.0:
            raise ValueError(f"wall_share={wall_share!r}: must be in (0, 1]")
        self.path = None if path is None or interval <= 0 else Path(path)
        self.interval = float(interval)
        self.wall_share = float(wall_share)
        self.clock = clock
        self.next = self.interval
        self.count = 0
        self.put_off = 0  # calls at which a due checkpoint was put off (wall_share)
        self.cost = 0.0  # wall seconds all checkpoints took
        self._last_cost = 0.0  # the last checkpoint's cost (0 until the second one)
        self._last_end = 0.0

    def summary(self) -> dict:
        """The run summary's checkpoint entries: how many were written and their wall time."""
        return {"checkpoints": self.count, "wall_checkpoint_s": self.cost}

    def due(self, t: float) -> bool:
        return self.path is not None and t >= self.next - 1e-9

    def maybe_write(self, t: float, build) -> bool:
        """At a checkpoint time write ``build()`` (a Dataset), unless the last checkpoint was
        too recent for its cost (``wall_share``); returns whether it wrote."""
        if not self.due(t):
            return False
        start = self.clock()
        if self.wall_share < 1.0 and start - self._last_end < self._last_cost / self.wall_share:
            self.put_off += 1
            return False
        with _interrupts_deferred():  # uncompressed: a checkpoint is rewritten soon
            write_netcdf(build(), self.path, compress=False)
        end = self.clock()
        # the first checkpoint's cost does not count towards the wait: it includes loading the
        # netCDF library and xarray's first encoding (0.8 s on the quick start, against some
        # 0.03 s for the next ones), which would put off the second one for minutes
        self._last_cost = end - start if self.count > 0 else 0.0
        self._last_end = end
        self.cost += end - start
        while self.next <= t + 1e-9:
            self.next += self.interval
        self.count += 1
        return True


def read_results(path: str | Path):
    """Open a results file (loaded into memory)."""
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()
