"""The environment that makes glibc check the heap: ``MALLOC_CHECK_=3`` (abort at the
first corruption seen).  Since glibc 2.34 the checks live in ``libc_malloc_debug.so.0``
and ``MALLOC_CHECK_`` does nothing unless that library is preloaded: so it is, when
this machine has it (then added in front of any ``LD_PRELOAD`` already given)."""
from __future__ import annotations

import os
from pathlib import Path

_CANDIDATES = ("/lib/x86_64-linux-gnu/libc_malloc_debug.so.0", "/usr/lib/x86_64-linux-gnu/libc_malloc_debug.so.0",
               "/lib64/libc_malloc_debug.so.0", "/usr/lib64/libc_malloc_debug.so.0")
MALLOC_DEBUG = next((p for p in _CANDIDATES if Path(p).exists()), None)


#: Both ways of running matter: the debug allocator lays the heap out differently,
#: and pythonfmu 0.7.0's write into freed memory at exit aborted C hosts 7 and 10
#: times in 10 as a user runs them, and 0 in 10 under the debug allocator
#: (benchmarks/host_exit_counts.py).  So the exit tests alternate the two
#: (:func:`exit_env`).
#: how a shell starts a command (inherited descriptors and signal dispositions): the
#: heap layout at exit depends on it, and with subprocess's defaults the corruption
#: of pythonfmu 0.7.0's binary aborted far less often (0 in 12 against 4 in 6)
AS_A_SHELL = {"close_fds": False, "restore_signals": False}


def malloc_check_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: this process's) with glibc's heap checks on."""
    out = dict(os.environ if env is None else env)
    out["MALLOC_CHECK_"] = "3"
    if MALLOC_DEBUG:
        out["LD_PRELOAD"] = " ".join(p for p in (MALLOC_DEBUG, out.get("LD_PRELOAD", "")) if p)
    return out


def exit_env(i: int, env: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of the ``i``-th repetition of an exit test: glibc's heap checks
    on even ``i``, the environment as a user has it on odd ``i``."""
    return malloc_check_env(env) if i % 2 == 0 else dict(os.environ if env is None else env)
