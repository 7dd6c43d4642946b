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


#: pytest-xdist's distributions that give a worker every test of a file it runs one of
#: (``loadscope``: a module's tests that are not in a class, as all of ours)
WHOLE_FILES = ("loadfile", "loadscope", "each")


def runs_whole_files(config) -> bool:
    """Whether this process runs every selected test of a file it runs one of: yes,
    unless it is a pytest-xdist worker whose distribution splits files (``--dist
    load``, ``-n``'s default; a worker's ``config.option.dist`` is always ``"no"``, the
    parsed one is in ``known_args_namespace``)."""
    if not hasattr(config, "workerinput"):
        return True
    return getattr(config.known_args_namespace, "dist", "no") in WHOLE_FILES


def selected(request, test: str, argnames: tuple[str, ...] | str = ()) -> list[Any]:
    """The parameters ``argnames`` of each item of the test function ``test`` of the
    requesting module that this session runs (after ``-k``, ``-m``, deselection), in
    their order: one name gives its value, several a tuple, none ``()`` (then the list
    is ``[()]`` or empty: whether the test runs).  Empty where another process may run
    some of them (:func:`runs_whole_files`): then each test's processes are submitted
    when it starts, and none twice."""
    if not runs_whole_files(request.config):
        return []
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
