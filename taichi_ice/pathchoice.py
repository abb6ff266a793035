"""Choosing, while a run goes, between the pipelined and the one-thread step.

``solver.cpu_pipeline_auto`` (with ``solver.cpu_pipeline``): the tank times its launches and
runs whichever of the two paths was faster at the last check. Both paths give the same
results bit for bit, so the choice changes the wall time only. It guards against the two
cases where the pipeline loses (measured on the 2-core reference machine, README "An
eleventh round"): another job on the second core (the spinning threads then ran 1.5 times
slower than one thread), and small or sparse fields whose grid walk is most of the step.

Pure Python; :class:`~taichi_ice.tank.IceTank` asks :meth:`PathChooser.next_path` before a
launch and reports the launch's wall time with :meth:`PathChooser.record`.
"""

from __future__ import annotations

import statistics
from collections import deque

__all__ = ["PathChooser", "PIPELINED", "SERIAL"]

PIPELINED = "pipelined"
SERIAL = "serial"
_PATHS = (PIPELINED, SERIAL)


class PathChooser:
    """Which step kernel the next launch uses.

    A *check* is a short plan of launches: first one untimed launch of each path not yet
    launched (it compiles its kernel, or loads it from Taichi's cache), then ``pairs``
    timed launches of each path, alternating. The medians of their wall times per step
    decide: the other path is chosen if it was more than ``margin`` (a fraction) faster than
    the chosen one. Then ``every`` launches run on the chosen path before the next check.
    The first choice is the pipelined path.

    Parameters
    ----------
    every : launches on the chosen path between two checks, >= 1 (default 200: 10 s of
        simulated time at a 0.05 s control period)
    pairs : timed launches of each path per check, >= 1
    margin : in [0, 0.5); how much faster (a fraction of the chosen path's time per step)
        the other path must be for a switch, so that noise does not flip the choice

    Attributes
    ----------
    choice : the path that runs between checks, ``"pipelined"`` or ``"serial"``
    launches : launches per path so far
    switches : how many checks changed the choice
    last_check : the medians (s per step) of the last check, per path
    """

    def __init__(self, every: int = 200, pairs: int = 3, margin: float = 0.05):
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every={every!r}: must be an integer >= 1")
        if isinstance(pairs, bool) or not isinstance(pairs, int) or pairs < 1:
            raise ValueError(f"pairs={pairs!r}: must be an integer >= 1")
        if not 0.0 <= margin < 0.5:
            raise ValueError(f"margin={margin!r}: must be in [0, 0.5)")
        self.every = every
        self.pairs = pairs
        self.margin = float(margin)
        self.choice = PIPELINED
        self.launches = {p: 0 for p in _PATHS}
        self.switches = 0
        self.last_check: dict[str, float] = {}
        self._seen: set[str] = set()
        self._since = 0
        self._start_check()  # sets the plan (self._plan) and its samples (self._samples)

    def _start_check(self) -> None:
        plan = [(p, False) for p in _PATHS if p not in self._seen]
        for _ in range(self.pairs):
            plan += [(PIPELINED, True), (SERIAL, True)]
        self._plan: deque = deque(plan)
        self._samples: dict[str, list[float]] = {p: [] for p in _PATHS}

    def next_path(self) -> str:
        """The path of the next launch."""
        return self._plan[0][0] if self._plan else self.choice

    def record(self, path: str, seconds: float, steps: int) -> None:
        """Report a launch on ``path`` (which must be :meth:`next_path`'s answer) that took
        ``seconds`` of wall time for ``steps`` steps."""
        if path != self.next_path():
            raise ValueError(f"path={path!r}: the launch was to run on {self.next_path()!r}")
        self.launches[path] += 1
        self._seen.add(path)
        if self._plan:
            _p, timed = self._plan.popleft()
            if timed and steps > 0:
                self._samples[path].append(seconds / steps)
            if not self._plan:
                self._decide()
            return
        self._since += 1
        if self._since >= self.every:
            self._start_check()

    def _decide(self) -> None:
        self._since = 0
        if not all(self._samples[p] for p in _PATHS):
            return  # a check whose timed launches had no steps: keep the choice
        med = {p: statistics.median(self._samples[p]) for p in _PATHS}
        self.last_check = med
        other = SERIAL if self.choice == PIPELINED else PIPELINED
        if med[other] < (1.0 - self.margin) * med[self.choice]:
            self.choice = other
            self.switches += 1
