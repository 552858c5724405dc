"""A progress line for long sweeps: cases done, rate, ETA and failures so far.

On a terminal the line is redrawn in place; otherwise (CI, a log file, a cluster's batch job) a
whole line is printed every ``log_every_s`` seconds and at the end, so logs stay short and line by
line.  That is why this is not tqdm or rich: both redraw with carriage returns, which a log file
keeps as one ever-growing line, and both would be a dependency for these few lines.

The rate is over the last ``window_s`` seconds of finished work, and its clock starts at the first
finished block, not before: the start-up (compiling or loading the kernels, starting dask) and the
first block's own run are not in it, and the ETA follows the sweep's pace as it changes (a map's
cheap cells and its dear ones usually come in runs).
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
                 window_s: float = 60.0, clock=time.perf_counter):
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
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        shown = f"{rate:7.1f} cases/s" if rate > 0 else "   -- cases/s"
        fail = f"  failed {self.failed}" if self.failed else ""
        return f"[{bar}] {self.done}/{self.total} cases {frac:6.1%}  {shown}  ETA {_clock(eta)}{fail}"

    def update(self, n_cases: int, n_failed: int = 0) -> None:
        self.done += n_cases
        self.failed += n_failed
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
