"""A literal, fast FMI 2.0 Co-Simulation layer over fmpy's ctypes bindings.

One method per FMI function, same names in snake case, no policy.  What it adds
to :class:`fmpy.fmi2.FMU2Slave`:

* the raw C functions are called directly (``fmi2SetReal``, ``fmi2GetReal``,
  ``fmi2DoStep`` ...), with caller-owned, preallocated ctypes arrays, so the hot
  loop of a master allocates nothing per call;
* every status is checked; on a status worse than ``fmi2Warning`` an
  :class:`FmiError` is raised that names the unit, the FMI function, the
  variables concerned, the simulation time and the messages the FMU logged
  (pythonfmu logs the Python exception of the model there);
* log messages are collected per instance instead of printed.

Ordering, exchange, recording and scenarios live in the layers above
(:mod:`master.system`, :mod:`master.algorithm`).
"""
from __future__ import annotations

import ctypes
import math
import os
import shutil
import tempfile
import threading
from ctypes import byref, c_char_p, c_double, c_int, c_uint, c_void_p
from pathlib import Path
from typing import Sequence

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy import calloc, free

STATUS_LABELS = ("ok", "warning", "discard", "error", "fatal", "pending")
FMI2_OK, FMI2_WARNING, FMI2_DISCARD, FMI2_ERROR, FMI2_FATAL = range(5)


class FmiError(RuntimeError):
    """An FMI call failed.  Carries the unit (instance) name, the function, the
    simulation time, the variables concerned and the FMU's logged messages."""

    def __init__(self, unit: str, function: str, status: int, time: float | None = None,
                 variables: Sequence[str] = (), messages: Sequence[str] = ()):
        self.unit = unit
        self.function = function
        self.status = status
        self.time = time
        self.variables = tuple(variables)
        self.messages = tuple(messages)
        label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else f"status {status}"
        text = f"unit '{unit}': {function} returned {label}"
        if time is not None:
            text += f" at t = {time:.6g} s"
        if self.variables:
            text += f" (variables: {', '.join(self.variables)})"
        if self.messages:
            text += ": " + " | ".join(m.strip() for m in self.messages[-5:])
        super().__init__(text)


# -- logging ----------------------------------------------------------------------
_LOG_LOCK = threading.Lock()
_LOGS: dict[bytes, list[str]] = {}


def _logger(env, instance_name, status, category, message):  # C callback
    try:
        # the message is a printf format with no arguments (FMI 2.0, 2.1.5): '%%' is '%'
        text = message.decode("utf-8", "replace").replace("%%", "%") if message else ""
        label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
        with _LOG_LOCK:
            _LOGS.setdefault(instance_name or b"", []).append(f"[{label}] {text}")
    except Exception:  # a callback must never raise into C
        pass


_CALLBACKS = fmi2CallbackFunctions()
_CALLBACKS.logger = fmi2CallbackLoggerTYPE(_logger)
_CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
_CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)


#: prototype of an FMI function called with ready-made ctypes arguments only (a
#: ``c_void_p`` component, ``c_size_t`` counts, ``c_double`` times, arrays): no
#: argtypes, so ctypes converts nothing per call.  About three times cheaper per
#: call than a function with argtypes (fmpy's); the hot loop of
#: :mod:`master.algorithm` uses it, everything else the checked wrappers.
RAW_FUNCTION = ctypes.CFUNCTYPE(c_int)


def raw_function(function) -> ctypes._CFuncPtr:
    """The same C function as ``function`` (a ctypes function of the FMU's
    library), callable without argument conversion (:data:`RAW_FUNCTION`)."""
    return RAW_FUNCTION(ctypes.cast(function, c_void_p).value)


def real_array(n: int, values: Sequence[float] | None = None):
    """A preallocated ``fmi2Real[n]`` (optionally filled)."""
    arr = (c_double * n)()
    if values is not None:
        arr[:] = list(values)
    return arr


def vr_array(vrs: Sequence[int]):
    """A preallocated ``fmi2ValueReference[n]``."""
    return (c_uint * len(vrs))(*vrs)


# -- extraction cache ------------------------------------------------------------------
_EXTRACTED: dict[str, str] = {}
_EXTRACT_ROOT: str | None = None


def extracted_dir(fmu_path: str | os.PathLike) -> str:
    """Extract an FMU once per process (and per file content) and return the folder."""
    global _EXTRACT_ROOT
    path = Path(fmu_path).resolve()
    stat = path.stat()
    key = f"{path}:{stat.st_mtime_ns}:{stat.st_size}"
    if key not in _EXTRACTED:
        if _EXTRACT_ROOT is None:
            _EXTRACT_ROOT = tempfile.mkdtemp(prefix="master-fmus-")
            import atexit
            atexit.register(shutil.rmtree, _EXTRACT_ROOT, True)
        target = os.path.join(_EXTRACT_ROOT, f"{path.stem}-{len(_EXTRACTED)}")
        _EXTRACTED[key] = extract(str(path), unzipdir=target)
    return _EXTRACTED[key]


class Fmu2Slave:
    """One FMI 2.0 Co-Simulation instance.

    ``name`` is the instance (unit) name used in every error.  ``time`` is the
    current communication point, kept for error messages.
    """

    def __init__(self, name: str, fmu_path: str | os.PathLike, model_description=None):
        self.name = name
        self.fmu_path = str(fmu_path)
        self.model_description = model_description or read_model_description(self.fmu_path)
        md = self.model_description
        if md.coSimulation is None:
            raise ValueError(f"unit '{name}': {self.fmu_path} is not an FMI 2.0 co-simulation FMU")
        self.unzip_dir = extracted_dir(self.fmu_path)
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzip_dir,
                              modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=name)
        f = self._fmu._functions
        self._instantiate = f["fmi2Instantiate"]
        self._setup_experiment = f["fmi2SetupExperiment"]
        self._enter_init = f["fmi2EnterInitializationMode"]
        self._exit_init = f["fmi2ExitInitializationMode"]
        self._terminate = f["fmi2Terminate"]
        self._free_instance = f["fmi2FreeInstance"]
        self._set_real = f["fmi2SetReal"]
        self._get_real = f["fmi2GetReal"]
        self._set_integer = f["fmi2SetInteger"]
        self._get_integer = f["fmi2GetInteger"]
        self._set_boolean = f["fmi2SetBoolean"]
        self._get_boolean = f["fmi2GetBoolean"]
        self._set_string = f["fmi2SetString"]
        self._get_string = f["fmi2GetString"]
        self._do_step = f["fmi2DoStep"]
        self._get_fmu_state = f["fmi2GetFMUstate"]
        self._set_fmu_state = f["fmi2SetFMUstate"]
        self._free_fmu_state = f["fmi2FreeFMUstate"]
        #: the hot-path entry points (:func:`raw_function`): set/get/doStep
        self.raw_set_real = raw_function(self._set_real)
        self.raw_get_real = raw_function(self._get_real)
        self.raw_do_step = raw_function(self._do_step)
        self.component = None
        self.time = None
        self._name_b = name.encode("utf-8")
        self._vr_names = {v.valueReference: v.name for v in md.modelVariables}

    # -- errors ---------------------------------------------------------------------
    def messages(self, clear: bool = False) -> list[str]:
        """The messages this instance logged so far."""
        with _LOG_LOCK:
            msgs = list(_LOGS.get(self._name_b, ()))
            if clear:
                _LOGS.pop(self._name_b, None)
        return msgs

    def _fail(self, function: str, status: int, vr=None, n: int = 0):
        names = [self._vr_names.get(vr[i], f"vr {vr[i]}") for i in range(n)] if vr is not None else []
        raise FmiError(self.name, function, status, self.time, names, self.messages())

    # -- creation, initialization, destruction --------------------------------------
    def instantiate(self, visible: bool = False, logging_on: bool = True) -> None:
        resource = Path(self.unzip_dir, "resources").as_uri()
        self.component = self._instantiate(self._name_b, 1, self.model_description.guid.encode(),
                                           resource.encode(), byref(_CALLBACKS), int(visible),
                                           int(logging_on))
        if not self.component:
            raise FmiError(self.name, "fmi2Instantiate", FMI2_ERROR, None, (), self.messages())

    @property
    def component_arg(self) -> c_void_p:
        """The component as a ``c_void_p``, for the :func:`raw_function` entry points."""
        return c_void_p(self.component)

    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self.time = start_time
        s = self._setup_experiment(self.component, int(tolerance is not None), tolerance or 0.0,
                                   start_time, int(stop_time is not None), stop_time or 0.0)
        if s > FMI2_WARNING:
            self._fail("fmi2SetupExperiment", s)

    def enter_initialization_mode(self) -> None:
        s = self._enter_init(self.component)
        if s > FMI2_WARNING:
            self._fail("fmi2EnterInitializationMode", s)

    def exit_initialization_mode(self) -> None:
        s = self._exit_init(self.component)
        if s > FMI2_WARNING:
            self._fail("fmi2ExitInitializationMode", s)

    def terminate(self) -> None:
        s = self._terminate(self.component)
        if s > FMI2_WARNING:
            self._fail("fmi2Terminate", s)

    def free_instance(self) -> None:
        if self.component:
            self._free_instance(self.component)
            self.component = None
            # The shared library is deliberately not unloaded (dlclose): a pythonfmu
            # library leaves Python objects in the one interpreter that refer to
            # its code, and the garbage collector would touch unmapped memory.


    # -- values (hot path: caller-owned preallocated arrays) -------------------------
    def set_real(self, vr, n: int, values) -> None:
        s = self._set_real(self.component, vr, n, values)
        if s:
            if s > FMI2_WARNING:
                self._fail("fmi2SetReal", s, vr, n)

    def get_real(self, vr, n: int, values) -> None:
        s = self._get_real(self.component, vr, n, values)
        if s:
            if s > FMI2_WARNING:
                self._fail("fmi2GetReal", s, vr, n)

    def do_step(self, current_time: float, step_size: float, no_set_prior: int = 1) -> None:
        self.time = current_time
        s = self._do_step(self.component, current_time, step_size, no_set_prior)
        if s:
            if s > FMI2_WARNING:
                self._fail("fmi2DoStep", s)

    # -- values (start values and parameters; not for the hot path) ------------------
    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> None:
        vr = vr_array(vrs)
        s = self._set_integer(self.component, vr, len(vrs), (c_int * len(vrs))(*values))
        if s > FMI2_WARNING:
            self._fail("fmi2SetInteger", s, vr, len(vrs))

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> None:
        vr = vr_array(vrs)
        s = self._set_boolean(self.component, vr, len(vrs), (c_int * len(vrs))(*[int(bool(v)) for v in values]))
        if s > FMI2_WARNING:
            self._fail("fmi2SetBoolean", s, vr, len(vrs))

    def set_string(self, vrs: Sequence[int], values: Sequence[str]) -> None:
        vr = vr_array(vrs)
        s = self._set_string(self.component, vr, len(vrs),
                             (c_char_p * len(vrs))(*[str(v).encode("utf-8") for v in values]))
        if s > FMI2_WARNING:
            self._fail("fmi2SetString", s, vr, len(vrs))

    def get_reals(self, vrs: Sequence[int]) -> list[float]:
        vr = vr_array(vrs)
        out = real_array(len(vrs))
        self.get_real(vr, len(vrs), out)
        return list(out)

    def get_integers(self, vrs: Sequence[int]) -> list[int]:
        vr = vr_array(vrs)
        out = (c_int * len(vrs))()
        s = self._get_integer(self.component, vr, len(vrs), out)
        if s > FMI2_WARNING:
            self._fail("fmi2GetInteger", s, vr, len(vrs))
        return list(out)

    def get_booleans(self, vrs: Sequence[int]) -> list[bool]:
        vr = vr_array(vrs)
        out = (c_int * len(vrs))()
        s = self._get_boolean(self.component, vr, len(vrs), out)
        if s > FMI2_WARNING:
            self._fail("fmi2GetBoolean", s, vr, len(vrs))
        return [bool(v) for v in out]

    def get_strings(self, vrs: Sequence[int]) -> list[str]:
        vr = vr_array(vrs)
        out = (c_char_p * len(vrs))()
        s = self._get_string(self.component, vr, len(vrs), out)
        if s > FMI2_WARNING:
            self._fail("fmi2GetString", s, vr, len(vrs))
        return [v.decode("utf-8") if v else "" for v in out]

    # -- state (rollback) ------------------------------------------------------------
    @property
    def can_get_and_set_state(self) -> bool:
        return bool(self.model_description.coSimulation.canGetAndSetFMUstate)

    def get_fmu_state(self, state: c_void_p | None = None) -> c_void_p:
        """fmi2GetFMUstate; pass a previous state to overwrite it in place."""
        state = state if state is not None else c_void_p()
        s = self._get_fmu_state(self.component, byref(state))
        if s > FMI2_WARNING:
            self._fail("fmi2GetFMUstate", s)
        return state

    def set_fmu_state(self, state: c_void_p) -> None:
        s = self._set_fmu_state(self.component, state)
        if s > FMI2_WARNING:
            self._fail("fmi2SetFMUstate", s)

    def free_fmu_state(self, state: c_void_p) -> None:
        s = self._free_fmu_state(self.component, byref(state))
        if s > FMI2_WARNING:
            self._fail("fmi2FreeFMUstate", s)


def all_finite(values, n: int) -> bool:
    """True when the first ``n`` values are finite (cheap scalar check)."""
    isfinite = math.isfinite
    for i in range(n):
        if not isfinite(values[i]):
            return False
    return True
