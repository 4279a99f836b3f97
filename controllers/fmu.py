"""Controllers in FMUs: ``[controller] type = "fmu"``, an FMI 2.0 or 3.0 co-simulation FMU run
through fmpy.

The FMU's variables decide the signals: its inputs (``Real``, FMI 3 ``Float64``) are the
measurements, its outputs the commands, both in the order of the modelDescription, by their
names or as renamed in ``signals`` (``{fmu_variable: plant_signal}``). ``parameters``
(``{fmu_parameter: value}``) gives parameters their start values; ``monitor`` names further
variables (locals or outputs) recorded at every exchange under the same names.

One exchange at time ``t`` (s): the measurements are set as the FMU's inputs, the FMU makes one
``doStep`` from ``t`` over ``dt``, and its outputs after the step are the commands held over
``[t, t + dt]``. A static law written in ``doStep`` (the outputs from the inputs given) thus acts
on the same exchange's measurements, as a built-in controller does.

Each controller extracts its FMU into a temporary directory of its own and loads its own copy of
the FMU's library, so that every run of a sweep (and every car of a batch) has its own instance.
``close()`` terminates the instance, frees it and its library and removes the directory; it runs
by itself when the controller is garbage collected or the interpreter exits, so a run that drops
its controller leaks nothing. ``reset()`` re-instantiates the FMU (the initial state, whatever
the FMU's own ``reset`` does). The FMU's log messages go to the Python logger
``controllers.fmu`` (its debug logging is switched on when that logger shows DEBUG).

Bad configuration raises ``FMUOptionError`` (a ``ValueError`` naming the key below
``[controller]``), which the registry reports as an input error.
"""

from __future__ import annotations

import ctypes
import logging
import shutil
import tempfile
import weakref
from pathlib import Path
from typing import Any

from fmpy import extract, read_model_description
from fmpy.fmi1 import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Real,
    fmi2True,
    fmi2ValueReference,
)
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3ValueReference

from controllers.base import ControllerContext

LOGGER = logging.getLogger("controllers.fmu")
#: FMI status -> logging level (ok, warning, discard, error, fatal, pending)
LOG_LEVELS = (
    logging.DEBUG, logging.WARNING, logging.WARNING, logging.ERROR, logging.CRITICAL, logging.INFO
)  # fmt: skip
#: the ``[controller]`` keys of ``type = "fmu"``
OPTIONS = ("path", "signals", "parameters", "monitor")
#: the variable types exchanged each step (FMI 2, FMI 3) and those a parameter may have
REAL_TYPES = ("Real", "Float64")
PARAMETER_TYPES = {"Real": float, "Float64": float, "Integer": int, "Int32": int, "Boolean": bool}


class FMUOptionError(ValueError):
    """A bad ``[controller]`` option of an FMU controller: ``field`` is its dotted key below
    ``[controller]`` (``path``, ``signals.<name>``, ``parameters.<name>``, ...)."""

    def __init__(self, field: str, reason: str):
        self.field = field
        super().__init__(reason)


def _log(instance_name: bytes, status: int, category: bytes, message: bytes) -> None:
    level = LOG_LEVELS[status] if 0 <= status < len(LOG_LEVELS) else logging.ERROR
    LOGGER.log(level, "%s [%s]: %s", instance_name.decode(), category.decode(), message.decode())


class _Instance:
    """What both FMI versions' instances share: the value references and value arrays of one
    exchange, allocated once (``bind``), in the version's C types ``VR`` and ``REAL``."""

    VR: Any
    REAL: Any

    def bind(self, inputs: list[int], outputs: list[int]) -> None:
        self.n_in, self.n_out = len(inputs), len(outputs)
        self.vr_in = (self.VR * self.n_in)(*inputs)
        self.vr_out = (self.VR * self.n_out)(*outputs)
        self.u = (self.REAL * self.n_in)()
        self.y = (self.REAL * self.n_out)()


class _Fmi2(_Instance):
    """One FMI 2.0 co-simulation instance: set inputs, ``doStep``, get outputs."""

    VR, REAL = fmi2ValueReference, fmi2Real

    def __init__(self, md, unzip_dir: str, name: str):
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzip_dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda _env, name, status, category, message: _log(name, status, category, message)
        )
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy  # formats the FMU's variadic log messages

        addLoggerProxy(ctypes.byref(callbacks))
        self.callbacks = callbacks

    def start(self, parameters: list[tuple[Any, Any]]) -> None:
        """Instantiate, set the parameters' start values, initialise at t = 0."""
        slave = self.slave
        slave.instantiate(callbacks=self.callbacks, loggingOn=LOGGER.isEnabledFor(logging.DEBUG))
        self.component = slave.component
        for variable, value in parameters:
            setter = {"Real": slave.setReal, "Integer": slave.setInteger}.get(
                variable.type, slave.setBoolean
            )
            setter([variable.valueReference], [value])
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()

    def exchange(self, t: float, dt: float) -> list[float]:
        slave, c = self.slave, self.component
        slave.fmi2SetReal(c, self.vr_in, self.n_in, self.u)
        slave.fmi2DoStep(c, t, dt, fmi2True)
        slave.fmi2GetReal(c, self.vr_out, self.n_out, self.y)
        return self.y[:]

    def stop(self) -> None:
        self.slave.terminate()
        self.slave.fmi2FreeInstance(self.component)


class _Fmi3(_Instance):
    """One FMI 3.0 co-simulation instance: set inputs, ``doStep``, get outputs."""

    VR, REAL = fmi3ValueReference, fmi3Float64

    def __init__(self, md, unzip_dir: str, name: str):
        self.slave = FMU3Slave(
            guid=md.guid,
            unzipDirectory=unzip_dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.flags = [fmi3Boolean() for _ in range(3)]  # event, terminate, early return
        self.last_time = fmi3Float64()
        self.flag_refs = [*map(ctypes.byref, self.flags), ctypes.byref(self.last_time)]

    def start(self, parameters: list[tuple[Any, Any]]) -> None:
        """Instantiate, set the parameters' start values, initialise at t = 0."""
        slave, name = self.slave, self.slave.instanceName.encode()
        slave.instantiate(
            loggingOn=LOGGER.isEnabledFor(logging.DEBUG),
            logMessage=lambda _env, status, category, message: _log(
                name, status, category, message
            ),
        )
        self.component = slave.component
        for variable, value in parameters:
            setter = {"Float64": slave.setFloat64, "Int32": slave.setInt32}.get(
                variable.type, slave.setBoolean
            )
            setter([variable.valueReference], [value])
        slave.enterInitializationMode(startTime=0.0)
        slave.exitInitializationMode()

    def exchange(self, t: float, dt: float) -> list[float]:
        slave, c = self.slave, self.component
        slave.fmi3SetFloat64(c, self.vr_in, self.n_in, self.u, self.n_in)
        slave.fmi3DoStep(c, t, dt, True, *self.flag_refs)
        slave.fmi3GetFloat64(c, self.vr_out, self.n_out, self.y, self.n_out)
        return self.y[:]

    def stop(self) -> None:
        self.slave.terminate()
        self.slave.fmi3FreeInstance(self.component)


class _Instance:
    """The extracted FMU, its loaded library and its running instance; ``close`` undoes all
    three (safe to call twice). Holds no reference to the controller, so that a finalizer on the
    controller can call it."""

    def __init__(self, md, path: Path, name: str):
        self.directory = tempfile.mkdtemp(prefix="cosim-fmu-")
        self.fmi = None
        self.running = False
        try:
            extract(path, self.directory)
            self.fmi = (_Fmi2 if md.fmiVersion.startswith("2.") else _Fmi3)(
                md, self.directory, name
            )
        except Exception:
            self.close()
            raise

    def start(self, parameters: list[tuple[Any, Any]]) -> None:
        self.fmi.start(parameters)
        self.running = True

    def stop(self) -> None:
        if self.running:
            self.running = False
            self.fmi.stop()

    def close(self) -> None:
        try:
            if self.fmi is not None:
                self.stop()
                self.fmi.slave.freeLibrary()
                self.fmi = None
        finally:
            shutil.rmtree(self.directory, ignore_errors=True)


def read_fmu(path: str | Path):
    """The modelDescription of the co-simulation FMU at ``path`` (FMI 2.0 or 3.0)."""
    path = Path(path)
    if not path.is_file():
        raise FMUOptionError("path", f"no such file {path}")
    try:
        md = read_model_description(str(path))
    except Exception as exc:
        raise FMUOptionError("path", f"{path} is not a readable FMU: {exc}") from None
    if not md.fmiVersion.startswith(("2.", "3.")):
        raise FMUOptionError("path", f"{path} is an FMI {md.fmiVersion} FMU (2.0 or 3.0 run)")
    if md.coSimulation is None:
        kinds = "model exchange" if md.modelExchange is not None else "no co-simulation"
        raise FMUOptionError(
            "path", f"{path} is a {kinds} FMU: type = 'fmu' runs co-simulation FMUs only"
        )
    return md


def _renamed(signals: dict[str, str], variables: dict[str, Any]) -> dict[str, str]:
    """``signals`` checked: every key an input or output of the FMU, every value a name."""
    for name, signal in signals.items():
        if name not in variables:
            known = ", ".join(variables) or "none"
            raise FMUOptionError(
                f"signals.{name}", f"the FMU has no input or output {name!r} (it has: {known})"
            )
        if not isinstance(signal, str) or not signal:
            raise FMUOptionError(f"signals.{name}", "must be a plant signal name (a string)")
    return signals


def _start_values(parameters: dict[str, Any], variables: dict[str, Any]) -> list:
    """``(variable, value)`` per entry of ``parameters``, each a parameter of the FMU of a
    numeric or boolean type."""
    values = []
    for name, value in parameters.items():
        variable = variables.get(name)
        if variable is None:
            known = ", ".join(variables) or "none"
            raise FMUOptionError(
                f"parameters.{name}", f"the FMU has no parameter {name!r} (it has: {known})"
            )
        kind = PARAMETER_TYPES.get(variable.type)
        if kind is None:
            raise FMUOptionError(
                f"parameters.{name}", f"a {variable.type} parameter cannot be set from a scenario"
            )
        if (kind is bool) != isinstance(value, bool) or not isinstance(value, int | float):
            wanted = "true or false" if kind is bool else "a number"
            raise FMUOptionError(f"parameters.{name}", f"must be {wanted}, got {value!r}")
        if kind is int and value != int(value):
            raise FMUOptionError(f"parameters.{name}", f"must be a whole number, got {value!r}")
        values.append((variable, kind(value)))
    return values


class FMUController:
    """A co-simulation FMU as a controller (the module docstring says how it exchanges)."""

    def __init__(
        self,
        path: str | Path,
        signals: dict[str, str] | None = None,
        parameters: dict[str, Any] | None = None,
        monitor: list[str] | tuple[str, ...] = (),
    ):
        md = read_fmu(path)
        by_causality: dict[str, dict[str, Any]] = {}
        for v in md.modelVariables:
            by_causality.setdefault(v.causality, {})[v.name] = v
        inputs, outputs = by_causality.get("input", {}), by_causality.get("output", {})
        for v in (*inputs.values(), *outputs.values()):
            if v.type not in REAL_TYPES:
                raise FMUOptionError(
                    "path", f"{v.causality} {v.name!r} is {v.type}: inputs and outputs are real"
                )
        if not outputs:
            raise FMUOptionError("path", f"{path} has no outputs: a controller needs commands")
        signals = _renamed(dict(signals or {}), inputs | outputs)
        self._parameters = _start_values(dict(parameters or {}), by_causality.get("parameter", {}))
        watched = by_causality.get("local", {}) | outputs
        for name in monitor:
            if name not in watched or watched[name].type not in REAL_TYPES:
                raise FMUOptionError(f"monitor.{name}", "not a real local or output of the FMU")
        self.path = Path(path)
        self.measurements = tuple(signals.get(n, n) for n in inputs)
        self.commands = tuple(signals.get(n, n) for n in outputs)
        self.monitor_names = tuple(monitor)
        self.monitor: list[float] = [0.0] * len(self.monitor_names)
        self._n_commands = len(outputs)
        try:
            self._instance = _Instance(md, self.path, md.modelName)
        except Exception as exc:  # no library for this platform, a broken archive
            raise FMUOptionError("path", f"{path}: cannot load: {exc}") from None
        self._close = weakref.finalize(self, self._instance.close)
        references = [watched[n].valueReference for n in (*outputs, *monitor)]
        self._instance.fmi.bind([v.valueReference for v in inputs.values()], references)
        self._fmi = self._instance.fmi
        try:
            self._instance.start(self._parameters)
        except Exception as exc:  # the FMU refused to instantiate or initialise
            self.close()
            raise FMUOptionError("path", f"{path}: cannot initialise: {exc}") from None
        self._stepped = False

    @classmethod
    def from_config(cls, cfg: dict, ctx: ControllerContext) -> FMUController:
        """Type ``"fmu"``: keys ``path`` (resolved by the registry), ``signals``,
        ``parameters``, ``monitor``."""
        unknown = sorted(set(cfg) - {"type", *OPTIONS})
        if unknown:
            raise FMUOptionError(unknown[0], f"unknown option (type = 'fmu' takes {OPTIONS})")
        if not isinstance(cfg.get("path"), str):
            raise FMUOptionError("path", "missing: the FMU file (type = 'fmu' needs path)")
        for key in ("signals", "parameters"):
            if not isinstance(cfg.get(key, {}), dict):
                raise FMUOptionError(key, "must be a table")
        monitor = cfg.get("monitor", [])
        if not isinstance(monitor, list) or not all(isinstance(n, str) for n in monitor):
            raise FMUOptionError("monitor", "must be a list of FMU variable names")
        return cls(cfg["path"], cfg.get("signals"), cfg.get("parameters"), monitor)

    def reset(self) -> None:
        """The FMU re-instantiated with its parameters, initialised at t = 0 (nothing to do
        before the first step)."""
        if self._stepped:
            self._instance.stop()
            self._instance.start(self._parameters)
            self._stepped = False

    def step(self, t: float, y: list[float], dt: float) -> list[float]:
        self._stepped = True
        fmi = self._fmi
        fmi.u[:] = y[: fmi.n_in]  # the PID force loop appends its own measurements to ours
        values = fmi.exchange(t, dt)
        if self.monitor_names:
            self.monitor[:] = values[self._n_commands :]
            return values[: self._n_commands]
        return values

    def close(self) -> None:
        """Terminate and free the FMU and remove its directory (also done on collection)."""
        self._close()
        self._fmi = None


FACTORIES = {"fmu": FMUController.from_config}
