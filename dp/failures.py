"""Thruster failures: a set of thrusters that stop at a given time.

At the first control step at or after ``fail_at`` (s) the failed thrusters stop at once (their
produced force is set to zero, a trip rather than a spin-down) and the allocation redistributes
the commanded load over the remaining thrusters (:meth:`~dp.allocation.NullspaceAllocator.
set_available`): priorities still hold, and what the remaining thrusters cannot produce is
reported as saturation (``ControlOutput.saturated``).

Thrusters are numbered from 0 here (index 0 is thruster T1 of Table 5 and of the logs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ThrusterFailure", "FailureSchedule"]


@dataclass(frozen=True)
class ThrusterFailure:
    """Which thrusters fail and when.

    Attributes
    ----------
    failed : tuple of int
        Indices of the failed thrusters (0-based; 0 is T1).
    fail_at : float
        Time of the failure, s (0: failed from the start).
    name : str
        Name of the failure group, for reports ("" if none).
    """

    failed: tuple[int, ...] = ()
    fail_at: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        idx = tuple(int(i) for i in self.failed)
        if any(i < 0 for i in idx) or len(set(idx)) != len(idx):
            raise ValueError(f"ThrusterFailure.failed must be distinct indices >= 0, got {idx}")
        if not self.fail_at >= 0.0:
            raise ValueError(f"ThrusterFailure.fail_at must be >= 0 s, got {self.fail_at}")
        object.__setattr__(self, "failed", tuple(sorted(idx)))

    def available(self, n: int) -> np.ndarray:
        """(n,) bool: True for the thrusters that still work after the failure."""
        if any(i >= n for i in self.failed):
            raise ValueError(f"ThrusterFailure.failed {self.failed}: only {n} thrusters "
                             f"(indices 0 .. {n - 1})")
        a = np.ones(n, bool)
        a[list(self.failed)] = False
        return a


class FailureSchedule:
    """Applies a :class:`ThrusterFailure` to an allocator and a thruster model at its time.

    Parameters
    ----------
    failure : ThrusterFailure
    """

    def __init__(self, failure: ThrusterFailure) -> None:
        self.failure = failure
        self.active = False

    def reset(self, allocator) -> None:
        """Back to the intact configuration (all thrusters available)."""
        self.active = False
        allocator.set_available(np.ones(allocator.f_max.shape[0], bool))

    def update(self, t: float, allocator, thrusters) -> bool:
        """At ``t >= fail_at`` take the failed thrusters out; returns whether they are out."""
        if self.active or not self.failure.failed or t < self.failure.fail_at - 1e-12:
            return self.active
        avail = self.failure.available(allocator.f_max.shape[0])
        allocator.set_available(avail)
        u = thrusters.u.reshape(-1, 2)
        u[~avail] = 0.0  # the failed thrusters stop at once
        thrusters.reset(u0=u.reshape(-1), azimuth0=thrusters.azimuth)
        self.active = True
        return True
