"""The optional compiled fast path: numba compiles the model's own functions.

Nothing here is a second copy of an equation.  :func:`compile_functions` takes
functions of a module of this package (the 6-DOF right-hand side of
:mod:`subpilot.sixdof` and :mod:`subpilot.sixdof_compiled`, for one) and compiles *those same code objects* with
numba, in nopython mode, each calling the compiled versions of the others; the
plain functions stay what the pure-Python path runs.  Both read their
constants through attribute access (``coef.Xvr``): the pure path from ordinary
Python objects, the compiled path from numpy records with the same field names
(:func:`record`), so one source serves both.

Which path runs (:func:`backend`) is chosen once per process, automatically:

* ``SUBPILOT_BACKEND=python`` or ``numba`` forces one (``numba`` falls back to
  Python with a warning when numba cannot be imported or cannot compile);
* otherwise (``auto``) numba is used when it can be imported and its on-disk
  cache can be used, so the compilation is paid once per machine and build,
  not once per process (what numba still costs per process, about 0.5 s to
  start and load the cache, pays for itself on a run of the length of the
  thesis's, 400 s at 0.01 s; see ``python -m master bench``).

The cache: numba keys its cache on the source file's folder, and an FMU
unpacks its copy of this package into a new temporary folder every time it is
loaded.  :class:`_ContentCacheLocator` keys it on the file's content instead
(under ``$NUMBA_CACHE_DIR`` or the user cache folder), so every unpacked copy of
one build shares one cache, and a different build (other content) gets its own.

Results of the two paths agree to rounding (tests/test_performance_paths.py).
"""
from __future__ import annotations

import hashlib
import os
import types
import warnings
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np

BACKENDS = ("auto", "numba", "python")
ENV = "SUBPILOT_BACKEND"
_HERE = Path(__file__).resolve().parent

_backend: str | None = None


def requested() -> str:
    """The backend asked for by ``$SUBPILOT_BACKEND`` (default ``auto``)."""
    value = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if value not in BACKENDS:
        warnings.warn(f"{ENV}={value!r} is not one of {BACKENDS}; using 'auto'", RuntimeWarning)
        return "auto"
    return value


def backend() -> str:
    """``"numba"`` or ``"python"``: the path this process runs (decided once)."""
    global _backend
    if _backend is None:
        want = requested()
        if want == "python":
            _backend = "python"
        else:
            ok, why = _numba_usable()
            _backend = "numba" if ok else "python"
            if not ok and want == "numba":
                warnings.warn(f"{ENV}=numba: {why}; using the pure-Python path", RuntimeWarning)
    return _backend


def _numba_usable() -> tuple[bool, str]:
    try:
        import numba  # noqa: F401
    except Exception as exc:  # not installed, or a numpy it does not support
        return False, f"numba cannot be imported ({type(exc).__name__}: {exc})"
    try:
        _install_locator()
    except Exception as exc:  # numba's cache internals changed: no cache, no gain
        return False, f"numba's cache cannot be used ({type(exc).__name__}: {exc})"
    return True, ""


# -- compiling a module's functions -----------------------------------------------------
def rebound(module_globals: Mapping[str, Any], names: Iterable[str], bindings: Mapping[str, Any] = {},
            wrap: Callable[[Callable], Any] = lambda fn: fn) -> dict[str, Any]:
    """Twins of the functions ``names`` of a module (given by its globals): the same
    code objects, run in one namespace that is the module's with ``bindings`` over it
    (e.g. ``{"sin": sympy.sin}``: what :data:`subpilot.sixdof.ELEMENTARY` names) and in
    which ``names`` are the twins, ``wrap(twin)`` each (a compiler), so they call one
    another.  The way a tracer or a compiler runs the model's own functions on its
    own numbers; the module itself is not touched."""
    namespace = {**module_globals, **bindings}
    twins = {}
    for name in names:
        fn = module_globals[name]
        twin = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__, fn.__closure__)
        twin.__qualname__ = fn.__qualname__
        twin.__module__ = fn.__module__
        twins[name] = wrap(twin)
    namespace.update(twins)
    return twins


def compile_functions(module_globals: Mapping[str, Any], names: Iterable[str]) -> dict[str, Callable]:
    """numba-compiled twins of the functions ``names`` of a module (given by its
    globals, :func:`rebound`): they call each other compiled.  Raises what numba raises."""
    import numba
    return rebound(module_globals, names, wrap=numba.njit(cache=True, nogil=True))


def record(values: Mapping[str, Any]) -> np.ndarray:
    """A one-element numpy record array with one float64 field per entry (a nested
    array field for array-valued entries): element 0 is what the compiled path
    reads ``c.name`` from.  (The array, not the element, is what a compiled
    function takes: numba's dispatcher recognises an array's type at once, a
    record's only slowly, some 10 us a call.)"""
    fields = []
    for name, value in values.items():
        shape = np.shape(value)
        fields.append((name, np.float64, shape) if shape else (name, np.float64))
    rec = np.zeros(1, dtype=np.dtype(fields))
    for name, value in values.items():
        rec[0][name] = value
    return rec


# -- numba's cache, keyed on content ------------------------------------------------------
def cache_root() -> Path:
    """Where compiled functions are cached: ``$NUMBA_CACHE_DIR/subpilot`` or the
    user cache folder (``~/.cache/subpilot/numba``)."""
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        return Path(base) / "subpilot"
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(xdg) / "subpilot" / "numba"


def _is_ours(py_file: str) -> bool:
    """A module of *a* copy of this package (the source tree or an FMU's)."""
    p = Path(py_file)
    return p.parent.name == "subpilot" and (p.parent / "compiled.py").is_file()


_locator_installed = False


def _install_locator() -> None:
    global _locator_installed
    if _locator_installed:
        return
    from numba.core import caching

    class _ContentCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """numba cache locator for this package's files: the cache folder is named
        after the file's content, not its path."""

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            digest = hashlib.sha256(Path(py_file).read_bytes()).hexdigest()[:20]
            self._cache_path = str(cache_root() / f"{Path(py_file).stem}-{digest}")

        def get_cache_path(self):
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            if not _is_ours(py_file):
                return None
            return super().from_function(py_func, py_file)

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl   # renamed in numba 0.6x
    impl._locator_classes = [_ContentCacheLocator] + [
        c for c in impl._locator_classes if c.__name__ != "_ContentCacheLocator"]
    _locator_installed = True
