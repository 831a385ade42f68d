"""Progress of a compiled run, reported by time, not by step count.

A run compiled with progress checks, every ``check`` steps, whether it has
reached the step the host last asked to hear about; only then does it call
the host (one ``io_callback``), and the host answers with the next step to
report at: the step the run will reach about :data:`REPORT_INTERVAL_S`
seconds later at the rate measured so far.  So a run calls the host about
once per interval however fast the machine is, and a host callback (0.3-0.8
ms each on XLA:CPU here) costs a long run well under 1%.

The first report step cannot be measured before the run starts; it is the
step reached after :data:`FIRST_REPORT_S` at an optimistic pair rate
(:data:`PAIR_RATE` times :data:`FAST`).  A run that would end before it is
compiled with no progress at all: the quiet program (:func:`reports_expected`).
The solver never prints: the host function is the caller's.
"""
from __future__ import annotations

import threading
import time
from types import MappingProxyType
from typing import Callable

__all__ = ["REPORT_INTERVAL_S", "FIRST_REPORT_S", "PAIR_RATE", "FAST", "first_report_step", "reports_expected",
           "Reporter"]

REPORT_INTERVAL_S = 0.5
FIRST_REPORT_S = 1.0
# pair interactions per second (each unordered pair once), fixed particles,
# viscous, float64, measured on the 2-core CI machine (docs/performance.md)
PAIR_RATE = MappingProxyType({1: 1.2e8, 2: 6.0e7, 3: 2.2e7})
FAST = 3.0  # how much faster than PAIR_RATE a machine may be before the first report comes early


def first_report_step(dim: int, n_pairs: int, n_steps: int) -> int:
    """The step after which an optimistic estimate puts :data:`FIRST_REPORT_S`
    of run time (at least 1, at most ``n_steps``)."""
    per_step = max(n_pairs, 1) / (FAST * PAIR_RATE.get(dim, PAIR_RATE[3]))
    return int(min(n_steps, max(1, FIRST_REPORT_S / per_step)))


def reports_expected(dim: int, n_pairs: int, n_steps: int) -> bool:
    """Whether a run of ``n_steps`` is expected to reach its first report;
    if not, its progress program would be the quiet one."""
    return first_report_step(dim, n_pairs, n_steps) < n_steps


class Reporter:
    """The host side of a run's progress: :meth:`start` before the call (the
    clock starts there, so compilation is never counted), then the program
    calls the instance with the steps done and gets the next step to report at."""

    def __init__(self, total: int, first: int):
        self.total, self.first = total, first
        self.fn: Callable[[int, int], None] | None = None
        self.t0 = 0.0
        self.last = 0
        self.lock = threading.Lock()

    def start(self, fn: Callable[[int, int], None] | None):
        with self.lock:
            self.fn, self.t0, self.last = fn, time.perf_counter(), 0
        if fn is not None:
            fn(0, self.total)

    def stop(self) -> int:
        """Detach the host function; returns the last step reported."""
        with self.lock:
            self.fn = None
            return self.last

    def __call__(self, done: int) -> int:
        with self.lock:
            fn, t0 = self.fn, self.t0
            self.last = max(self.last, done)
        if fn is not None:
            fn(done, self.total)
        el = time.perf_counter() - t0
        rate = done / el if el > 0 else 0.0
        ahead = int(rate * REPORT_INTERVAL_S) if rate > 0 else self.first
        nxt = done + max(1, ahead)
        return nxt if nxt <= self.total else self.total + 1  # past the end: no more calls (the host reports the end)
