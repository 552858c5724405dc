"""A progress line for long sweeps: cases done, rate, ETA and failures so far.

On a terminal the line is redrawn in place; otherwise (CI, a log file, a cluster's batch job) a
whole line is printed every ``log_every_s`` seconds and at the end, so logs stay short and line by
line.  That is why this is not tqdm or rich: both redraw with carriage returns, which a log file
keeps as one ever-growing line, and both would be a dependency for these few lines.

The rate is over the last ``window_s`` seconds of finished work, and its clock starts at the first
finished block, not before: the start-up (compiling or loading the kernels, starting dask) and the
first block's own run are not in it.  The ETA counts what is left, not what was done: given a
``CostModel`` (``engine.sweep.estimate``) and each finished block's grid and kernel seconds, it is
the cost of the cases left (each grid's cases left times the mean cost of its finished ones, the
blocks running in an order that samples the map) over the kernel seconds the run has finished per
second of wall time so far.  A map's cheap cells and its dear ones cost tens of times apart, so
cases per second says little of the time left.
"""
from __future__ import annotations

import sys
import time
from collections import deque


def _clock(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    def __init__(self, total: int, already: int = 0, stream=None, enabled: bool = True, log_every_s: float = 10.0,
                 window_s: float = 60.0, clock=time.perf_counter, cost=None):
        self.total = total
        self.done = already
        self.already = already
        self.failed = 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.log_every_s = log_every_s
        self.window_s = window_s
        self.clock = clock
        self._marks: deque[tuple[float, int]] = deque()  # (time, cases done) at each finished block
        self._last_log = -float("inf")
        self.cost = cost  # a CostModel of the cases to run, or None: the ETA from the rate
        self.started = clock()
        self.kernel_s = 0.0  # kernel seconds of the blocks finished

    def note(self, text: str) -> None:
        """A line of its own (what the run is doing before its first block finishes)."""
        if self.enabled:
            self.stream.write(text + "\n")
            self.stream.flush()

    @property
    def rate(self) -> float:
        """Cases a second over the recent window of finished blocks (0 until two blocks have
        finished: the first only starts the clock)."""
        if len(self._marks) < 2:
            return 0.0
        (t0, n0), (t1, n1) = self._marks[0], self._marks[-1]
        return (n1 - n0) / (t1 - t0) if t1 > t0 else 0.0

    def line(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        width = 24
        filled = int(width * frac)
        bar = "=" * filled + (">" if filled < width else "") + " " * max(0, width - filled - 1)
        rate = self.rate
        eta = self.eta_s()
        shown = f"{rate:7.1f} cases/s" if rate > 0 else "   -- cases/s"
        fail = f"  failed {self.failed}" if self.failed else ""
        return f"[{bar}] {self.done}/{self.total} cases {frac:6.1%}  {shown}  ETA {_clock(eta)}{fail}"

    def start(self) -> None:
        """The run's clock starts now (after its start-up: compiling or loading the kernels, starting dask),
        which the ETA's pace is measured from."""
        self.started = self.clock()

    def eta_s(self) -> float:
        """Seconds left: the cost model's kernel seconds left over the kernel seconds finished per second
        so far, or without one the cases left over the recent rate; NaN until it can say."""
        if self.cost is not None:
            elapsed = self.clock() - self.started
            left = self.cost.remaining_s()
            if self.kernel_s > 0.0 and elapsed > 0.0 and left == left:
                return left / (self.kernel_s / elapsed)
            return float("nan")
        rate = self.rate
        return (self.total - self.done) / rate if rate > 0 else float("nan")

    def update(self, n_cases: int, n_failed: int = 0, grid: int | None = None, kernel_s: float = 0.0) -> None:
        """``n_cases`` more cases finished, ``n_failed`` of them failed; their block's ``grid`` and kernel
        seconds feed the cost model, where there is one."""
        self.done += n_cases
        self.failed += n_failed
        self.kernel_s += kernel_s
        if self.cost is not None and grid is not None:
            self.cost.observe(grid, n_cases, kernel_s)
        now = self.clock()
        self._marks.append((now, self.done))
        # Keep the marks of the last window_s seconds, and at least two to measure a rate over.
        while len(self._marks) > 2 and now - self._marks[1][0] >= self.window_s:
            self._marks.popleft()
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r" + self.line())
            self.stream.flush()
        elif now - self._last_log >= self.log_every_s or self.done >= self.total:
            self._last_log = now
            self.stream.write(self.line() + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
