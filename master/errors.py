"""The errors every layer of the master shares, and the exit codes of
``python -m master`` (the bottom layer: it imports nothing from ``master``).

Exit codes: 0 success, 2 usage or scenario error (found before anything runs),
3 simulation failure, 130 interrupted.
"""
from __future__ import annotations

import difflib
from typing import Iterable

EXIT_OK, EXIT_USAGE, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130

#: the exit code of each run status
EXIT_OF_STATUS = {"ok": EXIT_OK, "failed": EXIT_FAILED, "interrupted": EXIT_INTERRUPTED}


class UsageError(Exception):
    """A command line that cannot be carried out (exit code 2)."""


class UsageErrors(UsageError):
    """Several usage errors found together, so that a user fixes them in one go
    (``python -m master`` prints each on its own ``error:`` line, in order)."""

    def __init__(self, errors: Iterable[Exception]):
        self.errors = list(errors)
        super().__init__("; ".join(str(e) for e in self.errors))


class SimulationError(RuntimeError):
    """A run failed (exit code 3)."""


def nearest(name: str, candidates: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest candidate, or ``""``."""
    m = difflib.get_close_matches(str(name), [str(c) for c in candidates], n=1, cutoff=0.5)
    return f" (did you mean {m[0]!r}?)" if m else ""
