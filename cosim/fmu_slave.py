"""The car of an exported scenario as an FMI 2.0 co-simulation slave (``pythonfmu``).

``cosim.fmu_export`` packs this file into the FMU as ``resources/fmu_slave.py``, beside the
scenario and every file it references (``resources/car/``, described by ``interface.json``).
The importing tool's Python runs it and it imports ``cosim``: that machine needs this package
installed. Details and limits: ``docs/fmi.md``.

The FMU is the plant alone, as ``cosim.loop.Master`` drives it: after initialisation the
outputs are the plant's measurements at static equilibrium (t = 0); ``doStep(t, h)`` holds the
inputs (the plant's commands) over ``[t, t + h)`` (zero-order hold), advances the plant ``h /
physics_step`` physics steps (a whole number, else an error) and leaves the outputs at the
measurements at ``t + h``. Fed the commands of a record's exchange k over step k, it gives the
record's measurements. The master's measurement delay and sensor noise are not the plant's and
are not in the FMU. Parameters (set before initialisation): ``duration`` (s, the length of the
road and speed profile, which the run cannot pass), ``speed`` (m/s, on a constant-speed drive)
and ``road_seed`` (an ISO 8608 road's); each changes the run as the scenario override
``sim.duration``, ``drive.speed_kmh`` (km/h = 3.6 m/s) or ``road.seed`` does.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from cosim import scenario, signals
from cosim.errors import SimulationDiverged
from cosim.loop import out_of_bounds, physical_bounds
from cosim.run import build_car

#: the folder under the FMU's resources holding the scenario and ``INTERFACE``
CAR_FOLDER = "car"
#: the file in ``CAR_FOLDER`` naming the FMU's variables and the scenario file
INTERFACE = "interface.json"
#: a step size or communication point within this fraction of a physics step of a whole number
#: of physics steps counts as that number (a master's times are sums of floats)
STEP_TOLERANCE = 1e-6
#: relative difference below which a parameter value is the exported one
PARAMETER_TOLERANCE = 1e-12
KMH_PER_MS = 3.6

#: each unit's exponents of the SI base units (FMI ``BaseUnit``), and its display units
#: (name -> factor: display value = factor * value)
UNIT_DEFINITIONS = {
    "m": ({"m": 1}, {}),
    "m/s": ({"m": 1, "s": -1}, {"km/h": KMH_PER_MS}),
    "m/s2": ({"m": 1, "s": -2}, {}),
    "rad": ({"rad": 1}, {}),
    "rad/s": ({"rad": 1, "s": -1}, {}),
    "rad/s2": ({"rad": 1, "s": -2}, {}),
    "N": ({"kg": 1, "m": 1, "s": -2}, {}),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, {}),
    "s": ({"s": 1}, {}),
}


def signal_unit(name: str) -> str:
    """The unit of the plant signal ``name`` (``cosim.signals``); KeyError if none is known."""
    unit = signals.signal_unit(name)
    if unit is None:
        raise KeyError(f"no unit known for the plant signal {name!r}")
    return unit


class _UnitReal(Real):
    """A ``Real`` with ``unit`` (and ``displayUnit``) attributes, which pythonfmu's lacks."""

    def __init__(self, name: str, unit: str, display_unit: str | None = None, **kwargs):
        super().__init__(name, **kwargs)
        self.unit, self.display_unit = unit, display_unit

    def to_xml(self) -> Element:
        node = super().to_xml()
        real = node.find("Real")
        real.set("unit", self.unit)
        if self.display_unit:
            real.set("displayUnit", self.display_unit)
        return node


class StepRefused(Exception):
    """A ``doStep`` the FMU cannot take (its reason logged with the error status)."""


class CosimCar(Fmi2Slave):
    """One instance is one run of the exported car from static equilibrium at t = 0; the
    variables are those ``interface.json`` names (module docstring)."""

    author = "mujoco-cosim"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.folder = Path(self.resources) / CAR_FOLDER
        spec = json.loads((self.folder / INTERFACE).read_text())
        self.spec = spec
        self.description = spec["description"]
        self.dt = spec["physics_step"]
        self.default_experiment = DefaultExperiment(0.0, spec["duration"], spec["interval"])
        self.parameters = dict(spec["parameters"])
        self.commands = [0.0] * len(spec["inputs"])
        self.outputs = np.zeros(len(spec["outputs"]))
        self.plant = None
        #: why the run ended (a divergence), after which every doStep is refused
        self.ended = ""
        self.stop_time: float | None = None
        fixed = {"causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed}
        for name, unit, display_unit, what in (
            ("duration", "s", None, "length of the run (s): the road and speed profile end there"),
            ("speed", "m/s", "km/h", "constant forward speed (m/s)"),
        ):
            if name in self.parameters:
                self.register_variable(
                    _UnitReal(
                        name,
                        unit,
                        display_unit,
                        description=what,
                        getter=lambda n=name: self.parameters[n],
                        setter=lambda v, n=name: self.parameters.__setitem__(n, float(v)),
                        **fixed,
                    )
                )
        if "road_seed" in self.parameters:
            self.register_variable(
                Integer(
                    "road_seed",
                    description="seed of the ISO 8608 road profile",
                    getter=lambda: self.parameters["road_seed"],
                    setter=lambda v: self.parameters.__setitem__("road_seed", int(v)),
                    **fixed,
                )
            )
        self.register_variable(
            _UnitReal(
                "physics_step",
                "s",
                description="the plant's physics step (s): a step size is a whole number of it",
                causality=Fmi2Causality.local,
                variability=Fmi2Variability.constant,
                getter=lambda: self.dt,
            )
        )
        for i, name in enumerate(spec["inputs"]):
            self.register_variable(
                _UnitReal(
                    name,
                    signal_unit(name),
                    causality=Fmi2Causality.input,
                    variability=Fmi2Variability.continuous,
                    getter=lambda i=i: self.commands[i],
                    setter=lambda v, i=i: self.commands.__setitem__(i, float(v)),
                )
            )
        for i, name in enumerate(spec["outputs"]):
            self.register_variable(
                _UnitReal(
                    name,
                    signal_unit(name),
                    causality=Fmi2Causality.output,
                    variability=Fmi2Variability.continuous,
                    getter=lambda i=i: float(self.outputs[i]),
                )
            )

    # -- the model description: units and initial unknowns, which pythonfmu does not write ---
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        root = super().to_xml(model_options or {})
        used = {v.unit for v in self.vars.values() if isinstance(v, _UnitReal)}
        units = Element("UnitDefinitions")
        for name in (u for u in UNIT_DEFINITIONS if u in used):
            exponents, displays = UNIT_DEFINITIONS[name]
            unit = SubElement(units, "Unit", name=name)
            SubElement(unit, "BaseUnit", {k: str(e) for k, e in exponents.items()})
            for display, factor in displays.items():
                SubElement(unit, "DisplayUnit", name=display, factor=repr(factor))
        after = list(root).index(root.find("CoSimulation")) + 1
        root.insert(after, units)
        structure = root.find("ModelStructure")
        initial = SubElement(structure, "InitialUnknowns")
        for i, var in enumerate(self.vars.values()):
            if var.causality == Fmi2Causality.output:
                SubElement(initial, "Unknown", index=str(i + 1))
        return root

    # -- FMI ----------------------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        if start_time != 0.0:
            raise ValueError(f"start time {start_time} s: the car starts at t = 0")
        self.stop_time = stop_time

    def exit_initialization_mode(self):
        """Build the car with the parameters set, at static equilibrium at t = 0."""
        duration = self.parameters["duration"]
        if self.stop_time is not None and self.stop_time > duration * (1 + 1e-12):
            raise ValueError(
                f"stop time {self.stop_time} s beyond the parameter duration ({duration} s)"
            )
        scen, source = scenario.load(str(self.folder / self.spec["scenario"]), self.overrides())
        car = build_car(scen, source, actuated=bool(self.spec["inputs"]))
        plant = car.plant
        outputs, inputs = list(plant.measurement_names), list(plant.command_names)
        if outputs != self.spec["outputs"] or inputs[: len(self.commands)] != self.spec["inputs"]:
            raise ValueError(
                "the installed cosim builds a plant with other signals than this FMU was "
                f"exported with: measurements {outputs}, commands {inputs}"
            )
        if not self.commands:  # the passive car's inert actuators, held at 0 as the master does
            self.commands = [0.0] * len(inputs)
        plant.reset()
        plant.measure(self.outputs)
        self.plant, self.bounds = plant, physical_bounds(plant.measurement_names)
        self.last_step = len(car.inputs.time) - 1

    def overrides(self) -> list[str]:
        """The parameters that differ from the exported scenario's, as ``--set`` overrides (a
        value within ``PARAMETER_TOLERANCE`` of the exported one, as the model description's 16
        digits give it back, is the exported one)."""
        exported, given = self.spec["parameters"], self.parameters
        fields = {"duration": "sim.duration", "speed": "drive.speed_kmh", "road_seed": "road.seed"}
        scale = {"speed": KMH_PER_MS}
        return [
            f"{fields[k]}={given[k] * scale.get(k, 1)!r}"
            for k in fields
            if k in given and not math.isclose(given[k], exported[k], rel_tol=PARAMETER_TOLERANCE)
        ]

    def do_step(self, current_time: float, step_size: float) -> bool:
        plant = self.plant
        try:
            if plant is None:
                raise StepRefused("doStep before the end of initialisation")
            if self.ended:
                raise StepRefused(f"the run ended there: {self.ended}")
            n = self.physics_steps(current_time, step_size)
            plant.apply(list(self.commands))
            plant.advance(n)
            plant.measure(self.outputs)
            if not np.less_equal(np.abs(self.outputs), self.bounds).all():
                cause = out_of_bounds(self.outputs, self.bounds, plant.measurement_names)
                raise SimulationDiverged(plant.step_index * self.dt, cause)
        except StepRefused as exc:
            self.log(f"doStep({current_time:.9g}, {step_size:.9g}): {exc}", Fmi2Status.error)
            return False
        except SimulationDiverged as exc:
            self.ended = f"the car diverged at t = {exc.time:.6g} s: {exc.cause}"
            self.log(self.ended, Fmi2Status.error)
            return False
        return True

    def physics_steps(self, current_time: float, step_size: float) -> int:
        """The number of physics steps of ``step_size`` from ``current_time``, checked."""
        now = self.plant.step_index
        if abs(current_time / self.dt - now) > STEP_TOLERANCE:
            raise StepRefused(f"the car is at t = {now * self.dt:.9g} s (no rollback)")
        ratio = step_size / self.dt
        n = round(ratio)
        if n < 1 or abs(ratio - n) > STEP_TOLERANCE:
            raise StepRefused(
                f"the step size must be a whole number of physics steps ({self.dt:g} s)"
            )
        if now + n > self.last_step:
            raise StepRefused(
                f"past the end of the run (duration {self.parameters['duration']:g} s)"
            )
        return n
