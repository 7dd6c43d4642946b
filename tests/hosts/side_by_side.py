"""Independent host processes side by side: one pool for the session
(``tests/hosts/conftest.py``, fixture ``host_pool``), :data:`WORKERS` processes at
a time.

A host process mostly starts (an interpreter, numpy, numba's cache, the FMUs' Python):
about a second of one core whatever the run's length, so the hosts tests take what
their processes take, and what shortens them is keeping every core busy.  A module's
fixture therefore submits the processes of every test of it that this session runs
(:func:`selected`) at once, in the tests' order (:class:`Ahead`); each test waits for
its own (``future.result()``: a failure or a skip in the process is that test's) and
meanwhile does its own work in this process (our master's reference run, say).
"""
from __future__ import annotations

import os
from typing import Any, Callable, Iterable

#: host processes at a time: one a core, at most two (the machine the suite is timed
#: on has two; each process holds an embedded interpreter with numpy)
WORKERS = max(1, min(2, os.cpu_count() or 1))


def selected(request, test: str, argnames: tuple[str, ...] | str = ()) -> list[Any]:
    """The parameters ``argnames`` of each item of the test function ``test`` of the
    requesting module that this session runs (after ``-k``, ``-m``, deselection), in
    their order: one name gives its value, several a tuple, none ``()`` (then the list
    is ``[()]`` or empty: whether the test runs)."""
    names = (argnames,) if isinstance(argnames, str) else tuple(argnames)
    out = []
    for item in request.session.items:
        if item.path != request.path or getattr(item, "originalname", None) != test:
            continue
        params = item.callspec.params if hasattr(item, "callspec") else {}
        key = params[names[0]] if len(names) == 1 else tuple(params[n] for n in names)
        if key not in out:
            out.append(key)
    return out


class Ahead(dict):
    """``key -> submit(key)``, made at once for ``keys`` (the selected tests':
    :func:`selected`), and on first use for any other key."""

    def __init__(self, submit: Callable[[Any], Any], keys: Iterable[Any]):
        super().__init__()
        self._submit = submit
        for key in keys:
            if key not in self:
                self[key] = submit(key)

    def __missing__(self, key):
        value = self[key] = self._submit(key)
        return value
