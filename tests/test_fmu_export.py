"""``cosim export-fmu``: the car as an FMI 2.0 co-simulation FMU, checked by third-party tools.

fmpy's validator reads the model description; fmpy's own master (``simulate_fmu``) drives the
FMU with the commands our master recorded, command k over [t_k, t_k+1), and must give the
measurements our master recorded at every t_k: the FMU's step is our exchange, its zero-order
hold ours. Parameters must change the run as the scenario overrides do.
"""

import copy
import dataclasses
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Discard,
    fmi2Error,
    free,
)
from fmpy.validation import validate_fmu

from cosim import run, scenario
from cosim.cli import EXIT_INPUT, main
from cosim.fmu_export import embed_files, export_fmu
from cosim.params import load_params
from cosim.vehicle.tire_force import property_file

QUARTER = "quarter-c-skyhook-sine-1hz"
HALF_HYDRAULIC = "half-fuzzy-hydraulic-iso-c-50kmh"


def master_record(name_or_path, overrides):
    scen, source = scenario.load(str(name_or_path), overrides)
    sim = run.build(scen, source)
    record = run.execute(sim)
    assert record.status == "ok"
    return scen, sim, record


def fmpy_run(fmu, scen, record, commanded=True, parameters=None):
    """fmpy's master on ``fmu`` with ``record``'s commands as its input at the exchange
    instants (exact sample times: fmpy's interpolation gives command k at t_k)."""
    signals = None
    if commanded:
        names = record.command_names
        signals = np.zeros(record.n, dtype=[("time", float)] + [(n, float) for n in names])
        signals["time"] = record.time[: record.n]
        for j, name in enumerate(names):
            signals[name] = record.commands[: record.n, j]
    return simulate_fmu(
        str(fmu),
        stop_time=scen.sim.duration,
        step_size=scen.sim.interval,
        output_interval=scen.sim.interval,
        input=signals,
        start_values=parameters or {},
    )


def assert_reproduces(result, record, rtol=1e-9):
    """Every measurement of ``record`` at every exchange, to ``rtol`` of the signal's peak."""
    assert len(result) == record.n
    np.testing.assert_array_equal(result["time"], record.time[: record.n])
    for j, name in enumerate(record.measurement_names):
        ours = record.measurements[: record.n, j]
        peak = max(float(np.abs(ours).max()), 1e-12)
        np.testing.assert_allclose(result[name], ours, rtol=0, atol=rtol * peak, err_msg=name)


@pytest.fixture(scope="module")
def quarter(tmp_path_factory):
    """The Ref C quarter car with its sky-hook force demands, 1 s: FMU and our master's run."""
    overrides = ["sim.duration=1"]
    fmu = export_fmu(QUARTER, tmp_path_factory.mktemp("fmu") / "quarter.fmu", overrides)
    return fmu, *master_record(QUARTER, overrides)


def test_the_model_description_is_valid_with_the_plants_names_and_units(quarter):
    fmu, scen, sim, record = quarter
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    by_causality = {}
    for v in md.modelVariables:
        by_causality.setdefault(v.causality, []).append(v)
    assert [v.name for v in by_causality["input"]] == list(sim.plant.command_names)
    assert [v.name for v in by_causality["output"]] == list(sim.plant.measurement_names)
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["act_demand"] == "N"
    assert (units["heave"], units["heave_vel"], units["heave_acc"]) == ("m", "m/s", "m/s2")
    assert (units["tire_load"], units["duration"], units["speed"]) == ("N", "s", "m/s")
    # each unit's SI base-unit exponents: N = kg m s^-2, km/h = 3.6 * m/s for display
    base = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert (base["N"].kg, base["N"].m, base["N"].s) == (1, 1, -2)
    assert (base["m/s2"].m, base["m/s2"].s) == (1, -2)
    kmh = next(u for u in md.unitDefinitions if u.name == "m/s").displayUnits[0]
    assert (kmh.name, kmh.factor) == ("km/h", 3.6)
    start = {v.name: v.start for v in by_causality["parameter"]}
    assert float(start["duration"]) == 1.0
    assert float(start["speed"]) == pytest.approx(36.0 / 3.6, rel=1e-15)
    experiment = md.defaultExperiment
    assert (float(experiment.stopTime), float(experiment.stepSize)) == (1.0, scen.sim.interval)


def test_the_fmu_carries_the_scenario_and_its_parameter_set(quarter):
    names = zipfile.ZipFile(quarter[0]).namelist()
    assert "resources/fmu_slave.py" in names
    assert "resources/car/scenario.toml" in names
    assert "resources/car/vehicle/ref_c_quarter.toml" in names


def test_fmpy_driving_the_fmu_with_our_commands_reproduces_our_record(quarter):
    fmu, scen, sim, record = quarter
    assert np.abs(record.commands[: record.n]).max() > 100.0  # the sky-hook force acts
    assert_reproduces(fmpy_run(fmu, scen, record), record)


def test_the_commands_act_over_the_step_after_their_exchange(quarter):
    """The same commands one exchange late (fmpy told command k at t_k+1) do not reproduce the
    record: the check above can tell the hold's timing."""
    fmu, scen, sim, record = quarter
    late = dataclasses.replace(record, commands=np.roll(record.commands, 1, axis=0))
    late.commands[0] = 0.0
    result = fmpy_run(fmu, scen, late)
    heave = record.measurements[: record.n, record.measurement_names.index("heave")]
    assert np.abs(result["heave"] - heave).max() > 1e-6 * np.abs(heave).max()


@pytest.fixture(scope="module")
def hydraulic(tmp_path_factory):
    fmu = tmp_path_factory.mktemp("fmu") / "half.fmu"
    return export_fmu(HALF_HYDRAULIC, fmu, ["sim.duration=1"])


def test_a_hydraulic_car_takes_valve_voltages(hydraulic):
    assert validate_fmu(str(hydraulic)) == []
    md = read_model_description(str(hydraulic))
    inputs = {v.name: v.unit for v in md.modelVariables if v.causality == "input"}
    assert inputs == {"valve_f": "V", "valve_r": "V"}


def test_parameters_change_the_run_as_the_scenario_overrides_do(hydraulic):
    """duration 0.6 s, 20 m/s and road seed 7 in the FMU are ``sim.duration=0.6``,
    ``drive.speed_kmh=72`` and ``road.seed=7`` in our master."""
    overrides = ["sim.duration=0.6", f"drive.speed_kmh={20.0 * 3.6!r}", "road.seed=7"]
    scen, sim, record = master_record(HALF_HYDRAULIC, overrides)
    parameters = {"duration": 0.6, "speed": 20.0, "road_seed": 7}
    assert_reproduces(fmpy_run(hydraulic, scen, record, parameters=parameters), record)
    # and they do change it: the exported road and speed give another road under the wheels
    exported = fmpy_run(hydraulic, scen, record, parameters={"duration": 0.6})
    road = record.measurements[: record.n, record.measurement_names.index("road_f")]
    assert np.abs(exported["road_f"] - road).max() > 0.1 * np.abs(road).max()


class Instance:
    """An FMU instance driven call by call through fmpy, its log messages kept."""

    def __init__(self, fmu, tmp_path):
        self.md = read_model_description(str(fmu))
        self.log = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=extract(str(fmu), str(tmp_path / "unzipped")),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="car",
        )
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}

    def _logger(self, env, instance, status, category, message):
        self.log.append((status, message.decode()))

    def refused(self, t, h) -> str:
        """The message of a refused ``doStep(t, h)`` (its status an error)."""
        with pytest.raises(FMICallException) as failed:
            self.fmu.doStep(t, h)
        assert failed.value.status in (fmi2Discard, fmi2Error)
        status, message = self.log[-1]
        assert status == fmi2Error
        return message

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_a_step_of_no_whole_number_of_physics_steps_is_an_error(quarter, tmp_path):
    car = Instance(quarter[0], tmp_path)
    try:
        assert "whole number of physics steps" in car.refused(0.0, 0.0015)
        car.fmu.doStep(0.0, 0.002)  # two physics steps: fine
        assert "no rollback" in car.refused(0.001, 0.001)
        assert "past the end of the run" in car.refused(0.002, 1.0)
    finally:
        car.close()


def test_a_stop_time_past_the_duration_is_refused_at_initialisation(quarter):
    messages = []
    with pytest.raises(FMICallException):
        simulate_fmu(
            str(quarter[0]),
            stop_time=1.5,
            step_size=0.001,
            debug_logging=True,
            logger=lambda env, instance, status, category, text: messages.append(text.decode()),
        )
    assert any("beyond the parameter duration (1.0 s)" in m for m in messages)


def test_a_divergence_is_an_error_with_its_time_and_cause(tmp_path):
    """1 GN on the 1-DOF quarter car without a force limit: the body leaves its 1 m bound."""
    fmu = export_fmu(QUARTER, tmp_path / "q.fmu", ["sim.duration=1", "actuator.force_limit=inf"])
    car = Instance(fmu, tmp_path)
    try:
        car.fmu.setReal([car.vr["act_demand"]], [1e9])
        k, message = 0, ""
        while not message and k < 100:
            try:
                car.fmu.doStep(k * 0.001, 0.001)
            except FMICallException:
                message = car.log[-1][1]
            k += 1
        # heave = F t^2 / (2 m) passes 1 m after sqrt(2 m / F) (m = 355 kg: 0.84 ms): 1st step
        assert k == 1
        assert "diverged at t = 0.001 s" in message and "heave" in message
        assert "the run ended there" in car.refused(0.001, 0.001)
    finally:
        car.close()


def test_a_passive_car_has_no_inputs_and_runs_as_our_master(tmp_path):
    name, overrides = "half-passive-sine-50kmh", ["sim.duration=0.5"]
    fmu = export_fmu(name, tmp_path / "passive.fmu", overrides)
    md = read_model_description(str(fmu))
    assert [v for v in md.modelVariables if v.causality == "input"] == []
    scen, sim, record = master_record(name, overrides)
    assert_reproduces(fmpy_run(fmu, scen, record, commanded=False), record)


def test_the_fmu_runs_without_the_files_it_was_exported_from(tmp_path):
    """A scenario of the user's with its own parameter set and a measured road: the FMU
    carries copies, and runs after the originals are gone."""
    source = tmp_path / "mine"
    source.mkdir()
    params = load_params("ref_c_quarter")
    (source / "my_car.toml").write_text(params.path.read_text())
    distance = np.arange(0.0, 60.0, 0.05)
    rows = "".join(f"{d:.17g},{0.01 * math.sin(d):.17g}\n" for d in distance)
    (source / "road.csv").write_text("distance_m,elevation_m\n" + rows)
    (source / "s.toml").write_text(
        '[vehicle]\nmodel = "quarter"\nparams = "my_car.toml"\n'
        '[road]\ntype = "csv"\npath = "road.csv"\n[drive]\nspeed_kmh = 36.0\n'
        '[controller]\ntype = "skyhook"\nvariant = "reference"\n'
        "[sim]\nduration = 0.5\n"
    )
    scen, sim, record = master_record(source / "s.toml", [])
    fmu = export_fmu(str(source / "s.toml"), tmp_path / "mine.fmu")
    for path in source.iterdir():
        path.unlink()
    source.rmdir()
    assert "resources/car/road/road.csv" in zipfile.ZipFile(fmu).namelist()
    assert_reproduces(fmpy_run(fmu, scen, record), record)


def test_a_tire_property_file_is_embedded_beside_the_parameter_set(tmp_path):
    scen, source = scenario.load("multibody-road-lane-change-60kmh")
    embedded = embed_files(scen, source, tmp_path)
    inside = load_params(tmp_path / embedded.vehicle.params)
    original = load_params(scen.vehicle.params)

    def without_tire_file(params):
        tables = copy.deepcopy(params.tables)
        del tables["multibody"]["tire"]["property_file"]
        return tables

    assert inside.values == original.values
    assert without_tire_file(inside) == without_tire_file(original)
    tire = property_file(inside)
    assert tmp_path in Path(tire.file).parents
    assert tire.values == property_file(original).values


def test_the_multibody_car_as_an_fmu_reproduces_our_record(tmp_path):
    name, overrides = "multibody-fuzzy-ideal-iso-c-50kmh", ["sim.duration=0.3"]
    fmu = export_fmu(name, tmp_path / "multibody.fmu", overrides)
    assert validate_fmu(str(fmu)) == []
    scen, sim, record = master_record(name, overrides)
    assert sim.scenario.sim.interval == 2 * sim.plant.dt  # two physics steps per doStep
    assert_reproduces(fmpy_run(fmu, scen, record), record)


def test_export_fmu_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "car.fmu"
    assert main(["export-fmu", QUARTER, "--out", str(out), "--set", "sim.duration=0.5"]) == 0
    assert validate_fmu(str(out)) == []
    assert main(["export-fmu", "no-such-scenario", "--out", str(out)]) == EXIT_INPUT
    assert main(["export-fmu", QUARTER, "--out", str(tmp_path / "car.zip")]) == EXIT_INPUT
    assert main(["export-fmu", QUARTER, "--out", str(out), "--set", "sim.duration=-1"]) == 2
    assert "error:" in capsys.readouterr().err


@pytest.mark.slow
def test_the_car_on_the_road_with_its_tire_file_and_driver_reproduces_our_record(tmp_path):
    """The multibody car driving the lane change on the road: the Magic Formula tire's property
    file travels in the FMU, the driver is the plant's (outputs steer_angle, x, y, yaw)."""
    name, overrides = "multibody-road-lane-change-60kmh", ["sim.duration=0.3"]
    fmu = export_fmu(name, tmp_path / "road.fmu", overrides)
    assert validate_fmu(str(fmu)) == []
    assert "resources/car/vehicle/tire_235_60r16.toml" in zipfile.ZipFile(fmu).namelist()
    units = {v.name: v.unit for v in read_model_description(str(fmu)).modelVariables}
    assert (units["steer_angle"], units["x"], units["yaw"]) == ("rad", "m", "rad")
    scen, sim, record = master_record(name, overrides)
    assert_reproduces(fmpy_run(fmu, scen, record, commanded=False), record)
