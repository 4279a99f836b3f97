"""``cosim export-fmu``: a scenario's car as an FMI 2.0 co-simulation FMU (``pythonfmu``).

The FMU's slave is ``cosim.fmu_slave`` (packed as ``resources/fmu_slave.py``). Under
``resources/car/`` it holds the scenario with every file it references copied in and its paths
rewritten to the copies (the parameter set and its tire property file, the hydraulic actuator's
parameters, a measured road), and ``interface.json``: the variables and the exported parameter
values. The FMU so depends on no path of the exporting machine; it imports the installed
``cosim`` when it runs. Inputs are the plant's commands (none on a passive car: the FMU is the
car with struts only), outputs its measurements, both with their units; ``docs/fmi.md``.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

from cosim import controller_registry, fmu_slave, scenario
from cosim.errors import InputError
from cosim.measured_roads import road_file
from cosim.params import load_params, read_toml, resolve_params_path
from cosim.run import KMH, build_car
from cosim.scenario import Scenario, to_toml
from cosim.sweep import toml_literal
from cosim.vehicle.tire_force import property_file

#: the scenario's file name in the FMU's ``resources/car/``
SCENARIO_FILE = "scenario.toml"


def export_fmu(name_or_path: str, out: Path, overrides: list[str] | None = None) -> Path:
    """Write the FMU of the scenario ``name_or_path`` (with ``--set`` ``overrides``) to
    ``out``; returns its path. A scenario that cannot be built is an ``InputError``."""
    out = Path(out)
    if out.suffix != ".fmu":
        raise InputError(None, "--out", f"an FMU's file name ends in .fmu, got {out.name!r}")
    scen, source = scenario.load(name_or_path, overrides)
    control = scen.controller
    actuated = controller_registry.resolve(control.type, control.options(), source).actuated
    plant = build_car(scen, source, actuated).plant
    inputs = list(plant.command_names) if actuated else []
    outputs = list(plant.measurement_names)
    for name in inputs + outputs:
        fmu_slave.signal_unit(name)  # every variable has its unit
    with tempfile.TemporaryDirectory(prefix="cosim-fmu-") as tmp:
        stage = Path(tmp)
        folder = stage / fmu_slave.CAR_FOLDER
        folder.mkdir()
        embedded = embed_files(scen, source, folder)
        (folder / SCENARIO_FILE).write_text(to_toml(embedded))
        interface = {
            "scenario": SCENARIO_FILE,
            "description": description(scen, bool(inputs)),
            "physics_step": plant.dt,
            "interval": scen.sim.interval,
            "duration": scen.sim.duration,
            "parameters": parameters(scen),
            "inputs": inputs,
            "outputs": outputs,
        }
        (folder / fmu_slave.INTERFACE).write_text(json.dumps(interface, indent=1) + "\n")
        script = stage / "fmu_slave.py"
        shutil.copyfile(fmu_slave.__file__, script)
        return _build(script, folder, out)


def parameters(scen: Scenario) -> dict[str, float | int]:
    """The FMU's parameters and their exported values: ``duration`` (s), ``speed`` (m/s, on a
    constant-speed drive) and ``road_seed`` (on an ISO 8608 road)."""
    values: dict[str, float | int] = {"duration": scen.sim.duration}
    if scen.drive.from_kmh is None:
        values["speed"] = scen.drive.speed_kmh * KMH
    if scen.road.type == "iso8608":
        values["road_seed"] = scen.road.seed
    return values


def description(scen: Scenario, actuated: bool) -> str:
    """The FMU's description: the scenario's, what the FMU is and what running it needs."""
    what = "its actuators' commands in" if actuated else "no inputs (the passive car)"
    return (
        f"{scen.name}: {scen.description} -- the car as a co-simulation FMU, {what}, its "
        "measurements out. Runs in Python with the mujoco-cosim package installed."
    )


def embed_files(scen: Scenario, source: Path | None, folder: Path) -> Scenario:
    """Copy the files ``scen`` references into ``folder`` (``vehicle/``, ``actuator/``,
    ``road/``); returns the scenario with its paths rewritten, relative to ``folder``."""
    relative = source.parent if source else None
    embedded = scen.model_copy(deep=True)
    params_path = resolve_params_path(scen.vehicle.params, relative)
    data = read_toml(params_path)
    (folder / "vehicle").mkdir()
    tire = data.get("multibody", {}).get("tire", {})
    if isinstance(tire.get("property_file"), str):
        tire_path = Path(property_file(load_params(params_path)).file)
        shutil.copyfile(tire_path, folder / "vehicle" / tire_path.name)
        tire["property_file"] = tire_path.name  # relative to the parameter file
    text = "".join(f"{json.dumps(k)} = {toml_literal(v)}\n" for k, v in data.items())
    (folder / "vehicle" / params_path.name).write_text(text)
    embedded.vehicle.params = f"vehicle/{params_path.name}"
    if scen.actuator.type == "hydraulic":
        path = resolve_params_path(scen.actuator.params, relative, "actuator.params")
        _copy(path, folder / "actuator")
        embedded.actuator.params = f"actuator/{path.name}"
    if scen.road.type in ("csv", "crg"):
        path = road_file(Path(scen.road.path), relative)
        _copy(path, folder / "road")
        embedded.road.path = f"road/{path.name}"
    return embedded


def _copy(path: Path, folder: Path) -> None:
    folder.mkdir(exist_ok=True)
    shutil.copyfile(path, folder / path.name)


def _build(script: Path, folder: Path, out: Path) -> Path:
    """``pythonfmu``'s builder on the staged slave ``script`` and ``folder``; the builder puts
    the script's folder on ``sys.path`` and imports it as a top-level module: both undone."""
    from pythonfmu import FmuBuilder

    path_before = list(sys.path)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        return Path(FmuBuilder.build_FMU(script, dest=out, project_files=[folder]))
    finally:
        sys.path[:] = path_before
        module = sys.modules.get(script.stem)
        if module is not None and Path(getattr(module, "__file__", "")).parent == script.parent:
            del sys.modules[script.stem]
