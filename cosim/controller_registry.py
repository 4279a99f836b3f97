"""Controllers by ``[controller] type``: the built-in families, the user's own (``type =
"python"``) and those of installed distributions (entry-point group ``cosim.controllers``).

- A built-in family's module (``FAMILIES``) maps its type names to factories
  ``factory(cfg, ctx)`` in ``FACTORIES`` (``cfg``: the ``[controller]`` table, ``type`` included).
- ``type = "python"``: ``module`` is a Python file (a path ending in ``.py``, relative to the
  scenario file) or a dotted module name on ``sys.path``; ``class`` names the class or function
  in it. It is called ``factory(ctx, **options)`` with the table's other keys.
- ``type = "fmu"`` (``controllers.fmu``): ``path`` is an FMI 2.0 or 3.0 co-simulation FMU
  (relative to the scenario file).
- Any other type is looked up by name in the entry points of the group ``cosim.controllers``
  (``name = "package.module:factory"``), called as ``type = "python"``'s factory is.

A factory, or the class whose classmethod it is, that declares ``actuated = False`` makes a
controller that drives no actuator (the passive car): its car is built with struts only. A
controller that commands force demands (``act_demand_<c>``) on an actuator bank that does not
take them (``force_commands`` false: the hydraulic actuator's valve voltages) is put behind the
PID force-tracking loop (``controllers.pid.ForceTrackingLoop``, options ``[controller.pid]``):
the two-loop structure of Ref A (``docs/references.md#ref-a-controller``), for every
force-demand controller, plug-ins included.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from controllers.base import Controller, ControllerContext
from controllers.pid import ForceTrackingLoop
from cosim.analysis import lqr_design
from cosim.errors import InputError

FAMILIES = {
    "passive": "controllers.passive",
    "skyhook": "controllers.skyhook",
    "fuzzy": "controllers.fuzzy",
    "fuzzy_quarter": "controllers.fuzzy",
    "lqr": "controllers.lqr",
    "supertwisting": "controllers.supertwisting",
    "fmu": "controllers.fmu",
}
#: the type of a controller class or function in a Python file or module of the user's
PYTHON = "python"
#: the type of a co-simulation FMU (``controllers.fmu``): its ``path`` is relative to the scenario
FMU = "fmu"
#: the entry-point group of controller factories of installed distributions
ENTRY_POINT_GROUP = "cosim.controllers"
#: what a controller must have (``controllers.base.Controller``): attributes, then methods
PROTOCOL_MEMBERS = ("measurements", "commands", "monitor_names", "monitor", "reset", "step")


@dataclass(frozen=True)
class ControllerSpec:
    """A ``[controller]`` table resolved to its factory, before the plant exists."""

    kind: str
    #: ``make(ctx, **options) -> Controller``
    make: Callable[..., Any]
    #: the keys the factory takes (not ``type``, ``pid``, ``module``, ``class``)
    options: dict[str, Any]
    #: ``[controller.pid]``: the force loop's options
    pid: dict[str, Any]
    #: False: the controller drives no actuator (the car gets struts only)
    actuated: bool
    #: the scenario field a construction error is reported under
    field: str
    #: a factory of the user's (any exception it raises is an input error, named)
    plugin: bool


def declares_actuated(factory: Callable) -> bool:
    """False when ``factory``, or the class or object it is a method of, sets ``actuated =
    False``."""
    owner = getattr(factory, "__self__", factory)
    return bool(getattr(owner, "actuated", True))


def entry_point_names() -> tuple[str, ...]:
    return tuple(ep.name for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))


def known_types() -> tuple[str, ...]:
    """Every ``[controller] type`` there is: built-in, ``"python"``, installed plug-ins."""
    return (*FAMILIES, PYTHON, *entry_point_names())


def resolve(kind: str, options: dict[str, Any], source: Path | None = None) -> ControllerSpec:
    """The factory of ``[controller] type = kind`` with ``options`` (the table's other keys)
    in the scenario file ``source`` (None: a scenario built in code; paths from the cwd)."""
    options = dict(options)
    pid = options.pop("pid", {})
    if kind == FMU and isinstance(options.get("path"), str):
        options["path"] = str(_relative_to_scenario(options["path"], source))
    if kind in FAMILIES:
        factory = importlib.import_module(FAMILIES[kind]).FACTORIES[kind]

        def make(ctx: ControllerContext, **opts) -> Controller:
            opts, ctx = lqr_design.prepare(kind, opts, ctx)
            return factory({"type": kind, **opts}, ctx)

        return ControllerSpec(
            kind, make, options, pid, declares_actuated(factory), "controller", plugin=False
        )
    if kind == PYTHON:
        factory, field = _python_factory(options, source), "controller.class"
    else:
        factory, field = _entry_point_factory(kind, source), "controller.type"
    return ControllerSpec(kind, factory, options, pid, declares_actuated(factory), field, True)


def _python_factory(options: dict[str, Any], source: Path | None) -> Callable:
    """The ``class`` of ``module`` (both keys popped from ``options``)."""
    for key in ("module", "class"):
        if not isinstance(options.get(key), str):
            raise InputError(
                source, f"controller.{key}", 'missing (type = "python" needs module and class)'
            )
    module_name, name = options.pop("module"), options.pop("class")
    module = _load_module(module_name, source)
    factory = getattr(module, name, None)
    if not callable(factory):
        raise InputError(
            source, "controller.class", f"{module_name} has no class or function {name!r}"
        )
    return factory


def _load_module(name: str, source: Path | None):
    """A Python file (``*.py``, relative to the scenario file) or an importable module."""
    try:
        if not name.endswith(".py"):
            return importlib.import_module(name)
        path = _relative_to_scenario(name, source)
        if not path.is_file():
            raise InputError(source, "controller.module", f"no such file {path}")
        spec = importlib.util.spec_from_file_location(f"cosim_user_controller_{path.stem}", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # dataclasses and pickling look the module up there
        spec.loader.exec_module(module)
        return module
    except InputError:
        raise
    except Exception as exc:
        raise InputError(
            source, "controller.module", f"cannot load {name}: {type(exc).__name__}: {exc}"
        ) from None


def _relative_to_scenario(name: str, source: Path | None) -> Path:
    """The file ``name``, relative to the scenario file ``source`` unless absolute."""
    path = Path(name)
    return Path(source).parent / path if not path.is_absolute() and source is not None else path


def _entry_point_factory(kind: str, source: Path | None) -> Callable:
    found = importlib.metadata.entry_points(group=ENTRY_POINT_GROUP, name=kind)
    if not found:
        raise InputError(
            source,
            "controller.type",
            f"unknown controller {kind!r} (known: {', '.join(known_types())})",
        )
    entry_point = next(iter(found))
    try:
        factory = entry_point.load()
    except Exception as exc:
        raise InputError(
            source,
            "controller.type",
            f"plug-in {kind!r} ({entry_point.value}): cannot load: {type(exc).__name__}: {exc}",
        ) from None
    if not callable(factory):
        raise InputError(source, "controller.type", f"plug-in {kind!r} is not callable")
    return factory


def build_controller(
    spec: ControllerSpec, ctx: ControllerContext, actuator, source: Path | None = None
) -> Controller:
    """The controller of ``spec`` for the plant of ``ctx`` and its actuator bank ``actuator``
    (behind the PID force loop where the bank needs it); checked against the protocol."""
    kind, options = spec.kind, spec.options
    caught = Exception if spec.plugin else (TypeError, ValueError, KeyError, OSError)
    try:
        controller = spec.make(ctx, **options)
    except caught as exc:
        if not spec.plugin:  # a ValueError may name its key below [controller] (``field``)
            field = ".".join(filter(None, (spec.field, getattr(exc, "field", None))))
            raise InputError(source, field, f"{kind}: {exc}") from None
        name = getattr(spec.make, "__qualname__", kind)
        raise InputError(source, spec.field, f"{name}: {type(exc).__name__}: {exc}") from None
    check_protocol(controller, source, spec.field)
    return with_force_loop(controller, spec.pid, ctx, actuator, source)


def check_protocol(controller, source: Path | None, field: str) -> None:
    """``controller`` has every member of ``controllers.base.Controller``: tuples of signal
    names, a monitor list as long as its names, ``reset`` and ``step``."""
    owner = type(controller).__name__
    missing = [m for m in PROTOCOL_MEMBERS if not hasattr(controller, m)]
    if missing:
        raise InputError(
            source,
            field,
            f"{owner} is not a controller (controllers.base.Controller): no {', '.join(missing)}",
        )
    for member in ("measurements", "commands", "monitor_names"):
        names = getattr(controller, member)
        if not isinstance(names, tuple) or not all(isinstance(n, str) for n in names):
            raise InputError(source, field, f"{owner}.{member} must be a tuple of signal names")
    if not isinstance(controller.monitor, list) or len(controller.monitor) != len(
        controller.monitor_names
    ):
        raise InputError(
            source, field, f"{owner}.monitor must be a list of one float per monitor name"
        )
    for method in ("reset", "step"):
        if not callable(getattr(controller, method)):
            raise InputError(source, field, f"{owner}.{method} must be a method")


def with_force_loop(
    controller: Controller,
    pid: dict[str, Any],
    ctx: ControllerContext,
    actuator,
    source: Path | None = None,
) -> Controller:
    """``controller`` behind the PID force loop (options ``pid``) if it commands force demands
    and ``actuator`` does not take them; else ``controller`` itself."""
    demands = any(c.startswith("act_demand") for c in controller.commands)
    if actuator.force_commands or not demands:
        return controller
    try:
        return ForceTrackingLoop.from_config(controller, pid, ctx)
    except (TypeError, ValueError) as exc:
        raise InputError(source, "controller.pid", str(exc)) from None
