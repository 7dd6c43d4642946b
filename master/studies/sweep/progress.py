"""The progress line of a sweep."""
from __future__ import annotations

import math
import sys
import time


class Progress:
    """One line on stderr: runs done of the total, failed, rate, estimated time left
    (redrawn in place on a terminal; otherwise a line every few seconds)."""

    def __init__(self, total: int, done: int, failed: int, enabled: bool = True, stream=None):
        self.total, self.done, self.failed = total, done, failed
        self.done_before = done
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._last = -math.inf
        self._done_shown = -1

    def update(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        self.show()

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        new = self.done - self.done_before
        text = f"sweep: {self.done}/{self.total} runs done, {self.failed} failed"
        if new and elapsed > 0:
            rate = new / elapsed
            left = (self.total - self.done) / rate
            text += f", {rate:.2f} runs/s, about {_duration(left)} left"
        return text

    def show(self, final: bool = False) -> None:
        if not self.enabled:
            return
        now, text = time.perf_counter(), self.line()
        if self.tty:
            print("\r" + text.ljust(78), end="\n" if final else "", file=self.stream, flush=True)
            return
        if self.done != self._done_shown and (final or self.done == self.total or now - self._last >= 5.0):
            print(text, file=self.stream, flush=True)
            self._last, self._done_shown = now, self.done


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}"
