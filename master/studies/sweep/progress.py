"""The progress line of a sweep."""
from __future__ import annotations

import sys
import time


class Progress:
    """One line on stderr, redrawn in place, only when stderr is a terminal (nothing
    otherwise): runs done of the total, per cent done, failed, rate and the wall
    time left, estimated from the rate of the runs done in this invocation."""

    def __init__(self, total: int, done: int, failed: int, enabled: bool = True, stream=None):
        self.total, self.done, self.failed = total, done, failed
        self.done_before = done
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.enabled = enabled and self.tty
        self.t0 = time.perf_counter()
        self.t_last: float | None = None  #: when the last run finished

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        self.t_last = time.perf_counter()
        self.show()

    def line(self) -> str:
        elapsed = (self.t_last or self.t0) - self.t0  # to the last run done: its rate
        new = self.done - self.done_before
        percent = 100 * self.done / self.total if self.total else 100.0
        text = f"sweep: {self.done}/{self.total} runs done ({percent:.0f} %), {self.failed} failed"
        if new and elapsed > 0:
            rate = new / elapsed
            left = (self.total - self.done) / rate
            text += f", {rate:.2f} runs/s, about {duration_text(left)} left"
        return text

    def show(self, final: bool = False) -> None:
        if not self.enabled:
            return
        print("\r" + self.line().ljust(78), end="\n" if final else "", file=self.stream, flush=True)


def duration_text(seconds: float) -> str:
    """A wall time as h:mm:ss."""
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}"
