"""Shared machinery of the long runs: progress display, interruption and partial results."""

from __future__ import annotations

import signal
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from tqdm import tqdm


def default_out(sc, suffix: str) -> Path:
    """``results/<scenario name>_<suffix>.nc``."""
    return Path("results") / f"{sc.meta.name}_{suffix}.nc"


class Progress:
    """A tqdm bar over simulated time with the real-time factor and a run-specific figure.

    ``t_start``: the simulated time the run starts from (a run continued on the same tank);
    :meth:`update` takes the absolute time and shows the part of ``duration`` done."""

    def __init__(self, duration: float, enabled: bool = True, desc: str = "sim",
                 t_start: float = 0.0):
        self.duration = duration
        self.t_start = t_start
        self.t0 = time.perf_counter()
        self.bar = tqdm(total=round(duration, 3), unit="s", desc=desc, file=sys.stderr,
                        disable=not enabled, dynamic_ncols=True,
                        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s sim [{elapsed}<{remaining}"
                                   "{postfix}]")
        self._last = 0.0

    def update(self, t: float, **postfix) -> None:
        wall = time.perf_counter() - self.t0
        t = min(t - self.t_start, self.duration)  # never past the bar's total
        rtf = t / wall if wall > 0 else float("nan")
        if t - self._last >= 0.5 or t >= self.duration - 1e-9:
            self.bar.update(round(t - self._last, 3))
            self._last = t
            self.bar.set_postfix(rtf=f"{rtf:.2f}", **postfix, refresh=False)

    def close(self) -> None:
        self.bar.close()

    @property
    def wall(self) -> float:
        return time.perf_counter() - self.t0


@contextmanager
def sigterm_as_interrupt():
    """Treat SIGTERM like Ctrl-C so that a killed run still writes its partial results."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not in the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
