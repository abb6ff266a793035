"""Choosing, while a run goes, between the pipelined and the one-thread step.

``solver.cpu_pipeline_auto`` (with ``solver.cpu_pipeline``): the tank times its launches and
runs whichever of the two paths was faster at the last check. Both paths give the same
results bit for bit, so the choice changes the wall time only. It guards against the two
cases where the pipeline loses (measured on the 2-core reference machine,
docs/performance-log.md, "An eleventh round"): another job on the second core (the spinning
threads then ran 1.5 times slower than one thread), and small or sparse fields whose grid walk
is most of the step.

Pure Python; :class:`~taichi_ice.tank.IceTank` asks :meth:`PathChooser.next_path` before a
launch and reports the launch's wall time with :meth:`PathChooser.record`.
"""

from __future__ import annotations

import math
import statistics
from collections import deque

__all__ = ["PathChooser", "FixedPath", "PIPELINED", "SERIAL"]

PIPELINED = "pipelined"
SERIAL = "serial"
_PATHS = (PIPELINED, SERIAL)


class PathChooser:
    """Which step kernel the next launch uses.

    Between two *checks* every launch runs on the chosen path, and the chooser keeps the
    wall times per step of the last ``timed`` of them: the chosen path's reference. A check
    then runs the other path: first untimed launches until they have taken ``settle_s`` of
    wall time together (at least one launch; the first launch of a path also compiles its
    kernel, or loads it from Taichi's cache), then ``timed`` timed launches. The other path
    is chosen if the median of its timed launches per step was more than ``margin`` (a
    fraction) below the median of the reference. Short launches settle for at most
    ``settle_max`` launches. The first check has no reference yet: it
    measures the pipelined path (the first choice) and then the one-thread path, each
    settled and timed so.

    Why settled launches: on one of this project's 2-core machines a one-thread launch that follows
    pipelined launches ran about 1.25 times slower than in a run of one-thread launches,
    for about a quarter of a second, fading out over some 15 launches of Case 2's late field
    (docs/performance-log.md, "A fourteenth round"). Checks that alternated the two paths launch
    by launch therefore timed the one-thread path in that state and kept the pipeline where
    one thread was faster; 12 settling launches were still too few there.

    A check that keeps the choice by a wide margin (the other path more than ``clear``
    slower) doubles the number of launches to the next check, up to ``max_every``; any
    other check sets it back to ``every``. A check costs about ``settle_s`` plus ``timed``
    launches on the other path, and a clear difference is checked less often. The price:
    a clear choice is looked at again only after up to ``max_every`` launches (80 s of
    simulated time at Case 2's control period), so a job that starts on the second core
    meanwhile slows the pipeline that long.

    Parameters
    ----------
    every : launches on the chosen path between two checks, >= 1 (default 200: 10 s of
        simulated time at a 0.05 s control period)
    timed : timed launches of the other path per check, and the chosen path's launches its
        reference is taken from, >= 1
    margin : in [0, 0.5); how much faster (a fraction of the chosen path's time per step)
        the other path must be for a switch, so that noise does not flip the choice
    settle_s : s, >= 0; untimed wall time on the other path before its timed launches
    settle_max : >= 1; the most untimed launches a path settles for (short launches)
    max_every : >= every; the most launches between two checks
    clear : >= 0; a check whose other path was more than this fraction slower doubles the
        launches to the next check

    Attributes
    ----------
    choice : the path that runs between checks, ``"pipelined"`` or ``"serial"``
    launches : launches per path so far
    switches : how many checks changed the choice
    checks : how many checks have been decided
    interval : launches from the end of the last check to the next one
    last_check : the medians (s per step) the last check compared, per path
    """

    def __init__(self, every: int = 200, timed: int = 3, margin: float = 0.05,
                 settle_s: float = 0.5, max_every: int = 1600, clear: float = 0.25,
                 settle_max: int = 40):
        for name, v, lo in (("every", every, 1), ("timed", timed, 1),
                            ("settle_max", settle_max, 1)):
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"{name}={v!r}: must be an integer >= {lo}")
        if isinstance(max_every, bool) or not isinstance(max_every, int) or max_every < every:
            raise ValueError(f"max_every={max_every!r}: must be an integer >= every ({every})")
        if not 0.0 <= margin < 0.5:
            raise ValueError(f"margin={margin!r}: must be in [0, 0.5)")
        if not (math.isfinite(settle_s) and settle_s >= 0.0):
            raise ValueError(f"settle_s={settle_s!r}: must be a finite number >= 0")
        if not (math.isfinite(clear) and clear >= 0.0):
            raise ValueError(f"clear={clear!r}: must be a finite number >= 0")
        self.every = every
        self.timed = timed
        self.margin = float(margin)
        self.settle_s = float(settle_s)
        self.settle_max = settle_max
        self.max_every = max_every
        self.clear = float(clear)
        self.choice = PIPELINED
        self.launches = {p: 0 for p in _PATHS}
        self.switches = 0
        self.checks = 0
        self.interval = every
        self.last_check: dict[str, float] = {}
        self._recent: deque = deque(maxlen=timed)  # the chosen path's s per step
        self._since = 0
        self._start_check(list(_PATHS))  # the first check measures both paths

    def _start_check(self, paths: list[str]) -> None:
        self._check: deque = deque(paths)  # the paths still to measure in this check
        self._samples: dict[str, list[float]] = {p: [] for p in _PATHS}
        self._begin_path()

    def _begin_path(self) -> None:
        self._settled = 0.0  # untimed wall time on the path being measured
        self._nsettle = 0  # and its untimed launches
        self._ntimed = 0

    def _other(self) -> str:
        return SERIAL if self.choice == PIPELINED else PIPELINED

    def _settling(self) -> bool:
        """Whether the path being measured still settles: at least one untimed launch, then
        until ``settle_s`` of wall time or ``settle_max`` launches."""
        return self._nsettle == 0 or (self._settled < self.settle_s
                                      and self._nsettle < self.settle_max)

    def next_path(self) -> str:
        """The path of the next launch."""
        return self._check[0] if self._check else self.choice

    def record(self, path: str, seconds: float, steps: int) -> None:
        """Report a launch on ``path`` (which must be :meth:`next_path`'s answer) that took
        ``seconds`` of wall time for ``steps`` steps."""
        if path != self.next_path():
            raise ValueError(f"path={path!r}: the launch was to run on {self.next_path()!r}")
        self.launches[path] += 1
        if not self._check:
            if steps > 0:
                self._recent.append(seconds / steps)
            self._since += 1
            if self._since >= self.interval:
                self._start_check([self._other()])
            return
        if self._settling():
            self._settled += seconds
            self._nsettle += 1
            return
        if steps > 0:
            self._samples[path].append(seconds / steps)
        self._ntimed += 1
        if self._ntimed >= self.timed:
            self._check.popleft()
            if self._check:
                self._begin_path()
            else:
                self._decide()

    def _decide(self) -> None:
        self._since = 0
        self.checks += 1
        other = self._other()
        ref = self._samples[self.choice] or list(self._recent)
        if not (ref and self._samples[other]):
            self.interval = self.every
            return  # a check whose launches had no steps: keep the choice
        med = {self.choice: statistics.median(ref),
               other: statistics.median(self._samples[other])}
        self.last_check = med
        if med[other] < (1.0 - self.margin) * med[self.choice]:
            self.choice = other
            self.switches += 1
            self._recent.clear()
            self.interval = self.every
        elif med[other] > (1.0 + self.clear) * med[self.choice]:
            self.interval = min(2 * self.interval, self.max_every)
        else:
            self.interval = self.every


class FixedPath:
    """A choice that never changes: every launch on ``path`` (:data:`PIPELINED` or
    :data:`SERIAL`). Set as :attr:`taichi_ice.IceTank.path_chooser` of a tank on the
    pipelined execution to run the one-thread kernel instead, or to pin the pipeline, without
    building a new tank (the benchmark's run on both kernels,
    :func:`taichi_ice.bench.time_both_paths`). Counts the launches like :class:`PathChooser`."""

    def __init__(self, path: str):
        if path not in _PATHS:
            raise ValueError(f"path={path!r}: must be one of {list(_PATHS)}")
        self.choice = path
        self.launches = {p: 0 for p in _PATHS}
        self.switches = 0
        self.checks = 0

    def next_path(self) -> str:
        """The path of the next launch: always :attr:`choice`."""
        return self.choice

    def record(self, path: str, seconds: float, steps: int) -> None:
        """Count a launch on ``path`` (the fixed one)."""
        if path != self.choice:
            raise ValueError(f"path={path!r}: the launch was to run on {self.choice!r}")
        self.launches[path] += 1
