"""A literal, fast FMI 2.0 and FMI 3.0 Co-Simulation layer over fmpy's ctypes bindings.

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

The FMI 3.0 layer, :class:`Fmu3Slave`, is the same over :class:`fmpy.fmi3.FMU3Slave`'s
functions (``fmi3SetFloat64``, ``fmi3GetFloat64``, ``fmi3DoStep`` ...), with the same
methods as :class:`Fmu2Slave` so that the layers above take either (:func:`open_slave`
picks the class by the model description's ``fmiVersion``): ``set_real``/``get_real`` are
fmi3Set/GetFloat64 (one value per value reference), ``setup_experiment`` keeps the times
that ``fmi3EnterInitializationMode`` takes, ``do_step`` is fmi3DoStep with its four
results kept in arguments made once.  Only the raw entry points differ in shape (the
``nValues`` of get/set, doStep's results): ``fmi_version`` says which, and the generated
steps (:mod:`master.cosim.algorithm`, :mod:`master.cosim.codegen`) write the calls of each.
An error names the FMI 3.0 function (``fmi3SetFloat64``) where the layers above name the
FMI 2.0 one they call for either (:data:`FMI3_NAMES`).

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
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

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

    fmi_version = 2

    def __init__(self, name: str, fmu_path: str | os.PathLike, model_description=None):
        md = self._describe(name, fmu_path, model_description)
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
        #: the C functions of the hot path (their addresses go into the compiled step)
        self.c_set_real, self.c_get_real, self.c_do_step = self._set_real, self._get_real, self._do_step
        #: the hot-path entry points (:func:`raw_function`): set/get/doStep
        self.raw_set_real = raw_function(self._set_real)
        self.raw_get_real = raw_function(self._get_real)
        self.raw_do_step = raw_function(self._do_step)
        self.component = None
        self.time = None
        self._name_b = name.encode("utf-8")
        self._vr_names = {v.valueReference: v.name for v in md.modelVariables}

    def _describe(self, name: str, fmu_path, model_description):
        """Keep the name, the path and the model description (read if not given); a
        :class:`ValueError` unless it is a co-simulation FMU of this class's FMI version."""
        self.name, self.fmu_path = name, str(fmu_path)
        md = self.model_description = model_description or read_model_description(self.fmu_path)
        if md.coSimulation is None or not md.fmiVersion.startswith(f"{self.fmi_version}."):
            raise ValueError(f"unit '{name}': {self.fmu_path} is not an FMI {self.fmi_version}.0 co-simulation FMU")
        return md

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


# -- FMI 3.0 ------------------------------------------------------------------------------
#: the FMI 3.0 function a layer above means when it names the FMI 2.0 one
FMI3_NAMES = {"fmi2SetReal": "fmi3SetFloat64", "fmi2GetReal": "fmi3GetFloat64", "fmi2DoStep": "fmi3DoStep",
              "fmi2SetInteger": "fmi3SetInt32", "fmi2GetInteger": "fmi3GetInt32",
              "fmi2SetBoolean": "fmi3SetBoolean", "fmi2GetBoolean": "fmi3GetBoolean",
              "fmi2SetString": "fmi3SetString", "fmi2GetString": "fmi3GetString",
              "fmi2GetFMUstate": "fmi3GetFMUState", "fmi2SetFMUstate": "fmi3SetFMUState",
              "fmi2FreeFMUstate": "fmi3FreeFMUState", "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
              "fmi2Terminate": "fmi3Terminate"}

#: instance environment (a number) -> instance name, for the FMI 3.0 logger (which is not told the name)
_ENVIRONMENTS: dict[int, bytes] = {}


def _environment_of(name: bytes) -> int:
    """The instance environment of the instances named ``name`` (one number per name)."""
    with _LOG_LOCK:
        for env, known in _ENVIRONMENTS.items():
            if known == name:
                return env
        _ENVIRONMENTS[len(_ENVIRONMENTS) + 1] = name
        return len(_ENVIRONMENTS)


def _logger3(env, status, category, message):  # C callback
    _logger(None, _ENVIRONMENTS.get(env or 0, b""), status, category, message.replace(b"%", b"%%") if message else message)


_LOGGER3 = fmi3LogMessageCallback(_logger3)
_NO_INTERMEDIATE_UPDATE = fmi3IntermediateUpdateCallback()   # NULL: none asked for


def open_slave(name: str, fmu_path: str | os.PathLike, model_description=None):
    """:class:`Fmu2Slave` or :class:`Fmu3Slave`, as the model description's ``fmiVersion`` says."""
    md = model_description or read_model_description(str(fmu_path))
    return (Fmu3Slave if md.fmiVersion.startswith("3.") else Fmu2Slave)(name, fmu_path, md)


class Fmu3Slave(Fmu2Slave):
    """One FMI 3.0 Co-Simulation instance, with :class:`Fmu2Slave`'s methods.

    The raw entry points take FMI 3.0's arguments: ``raw_set_real(c, vr, n, values, n)``,
    ``raw_get_real(c, vr, n, values, n)``, ``raw_do_step(c, t, h, no_set_prior,
    *do_step_results)``; ``_set_real``/``_get_real``/``_do_step`` take FMI 2.0's
    (component, vr, n, values) and (component, t, h, no_set_prior), for the layers above.
    """

    fmi_version = 3

    def __init__(self, name: str, fmu_path: str | os.PathLike, model_description=None):
        md = self._describe(name, fmu_path, model_description)
        self.unzip_dir = extracted_dir(self.fmu_path)
        self._fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=self.unzip_dir,
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f = self._fmu._functions
        self._f = f
        # what Fmu2Slave's methods call, where FMI 3.0's function has FMI 2.0's arguments
        self._exit_init, self._terminate = f["fmi3ExitInitializationMode"], f["fmi3Terminate"]
        self._free_instance = f["fmi3FreeInstance"]
        self._get_fmu_state, self._set_fmu_state = f["fmi3GetFMUState"], f["fmi3SetFMUState"]
        self._free_fmu_state = f["fmi3FreeFMUState"]
        #: the C functions of the hot path (their addresses go into the compiled step)
        self.c_set_real, self.c_get_real, self.c_do_step = f["fmi3SetFloat64"], f["fmi3GetFloat64"], f["fmi3DoStep"]
        self.raw_set_real = raw_function(self.c_set_real)
        self.raw_get_real = raw_function(self.c_get_real)
        self.raw_do_step = raw_function(self.c_do_step)
        #: fmi3DoStep's results: eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
        self.step_results = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), c_double())
        self.do_step_results = tuple(byref(r) for r in self.step_results)
        self.component = None
        self.time = None
        self._experiment = (0.0, None, None)
        self._name_b = name.encode("utf-8")
        self._environment = _environment_of(self._name_b)
        self._vr_names = {v.valueReference: v.name for v in md.modelVariables}

    def _fail(self, function: str, status: int, vr=None, n: int = 0):
        super()._fail(FMI3_NAMES.get(function, function), status, vr, n)

    # -- FMI 2.0's shapes over the FMI 3.0 functions, for the layers above ----------------
    def _set_real(self, component, vr, n, values):
        return self.c_set_real(component, vr, n, values, n)

    def _get_real(self, component, vr, n, values):
        return self.c_get_real(component, vr, n, values, n)

    def _do_step(self, component, t, h, no_set_prior):
        return self.c_do_step(component, t, h, bool(no_set_prior), *self.do_step_results)

    # -- creation, initialization, destruction --------------------------------------
    def instantiate(self, visible: bool = False, logging_on: bool = True) -> None:
        resource = os.path.join(self.unzip_dir, "resources") + os.sep
        self.component = self._f["fmi3InstantiateCoSimulation"](
            self._name_b, self.model_description.instantiationToken.encode(), resource.encode(), visible,
            logging_on, False, False, None, 0, c_void_p(self._environment), _LOGGER3, _NO_INTERMEDIATE_UPDATE)
        if not self.component:
            raise FmiError(self.name, "fmi3InstantiateCoSimulation", FMI2_ERROR, None, (), self.messages())

    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        """FMI 3.0 has no fmi2SetupExperiment: the times go to fmi3EnterInitializationMode."""
        self.time = start_time
        self._experiment = (start_time, stop_time, tolerance)

    def enter_initialization_mode(self) -> None:
        start, stop, tolerance = self._experiment
        s = self._f["fmi3EnterInitializationMode"](self.component, tolerance is not None, tolerance or 0.0,
                                                    start, stop is not None, stop or 0.0)
        if s > FMI2_WARNING:
            self._fail("fmi3EnterInitializationMode", s)

    # -- values (start values and parameters; not for the hot path) ------------------
    def _set(self, function: str, ctype, vrs: Sequence[int], values: Sequence) -> None:
        vr = vr_array(vrs)
        s = self._f[function](self.component, vr, len(vrs), (ctype * len(vrs))(*values), len(vrs))
        if s > FMI2_WARNING:
            self._fail(function, s, vr, len(vrs))

    def _get(self, function: str, ctype, vrs: Sequence[int]) -> list:
        vr = vr_array(vrs)
        out = (ctype * len(vrs))()
        s = self._f[function](self.component, vr, len(vrs), out, len(vrs))
        if s > FMI2_WARNING:
            self._fail(function, s, vr, len(vrs))
        return list(out)

    def set_integer(self, vrs: Sequence[int], values: Sequence[int]) -> None:
        self._set("fmi3SetInt32", ctypes.c_int32, vrs, values)

    def set_boolean(self, vrs: Sequence[int], values: Sequence[bool]) -> None:
        self._set("fmi3SetBoolean", ctypes.c_bool, vrs, [bool(v) for v in values])

    def set_string(self, vrs: Sequence[int], values: Sequence[str]) -> None:
        self._set("fmi3SetString", c_char_p, vrs, [str(v).encode("utf-8") for v in values])

    def get_integers(self, vrs: Sequence[int]) -> list[int]:
        return self._get("fmi3GetInt32", ctypes.c_int32, vrs)

    def get_booleans(self, vrs: Sequence[int]) -> list[bool]:
        return [bool(v) for v in self._get("fmi3GetBoolean", ctypes.c_bool, vrs)]

    def get_strings(self, vrs: Sequence[int]) -> list[str]:
        return [v.decode("utf-8") if v else "" for v in self._get("fmi3GetString", c_char_p, vrs)]
