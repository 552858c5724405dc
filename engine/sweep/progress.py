"""A progress line for long sweeps: cases done, rate, ETA and failures so far.

On a terminal the line is redrawn in place; otherwise (CI, a log file) a line is printed
every ``log_every_s`` seconds and at the end, so logs stay short.
"""
from __future__ import annotations

import sys
import time


def _clock(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    def __init__(self, total: int, already: int = 0, stream=None, enabled: bool = True, log_every_s: float = 10.0):
        self.total = total
        self.done = already
        self.already = already
        self.failed = 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.log_every_s = log_every_s
        self.start = time.perf_counter()
        self._last_log = -float("inf")

    @property
    def rate(self) -> float:
        elapsed = time.perf_counter() - self.start
        computed = self.done - self.already
        return computed / elapsed if elapsed > 0 and computed > 0 else 0.0

    def line(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        width = 24
        filled = int(width * frac)
        bar = "=" * filled + (">" if filled < width else "") + " " * max(0, width - filled - 1)
        rate = self.rate
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        fail = f"  failed {self.failed}" if self.failed else ""
        return f"[{bar}] {self.done}/{self.total} cases {frac:6.1%}  {rate:7.1f} cases/s  ETA {_clock(eta)}{fail}"

    def update(self, n_cases: int, n_failed: int = 0) -> None:
        self.done += n_cases
        self.failed += n_failed
        if not self.enabled:
            return
        now = time.perf_counter()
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
