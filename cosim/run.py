"""One co-simulation run: scenario -> plant + controller -> master loop -> run directory.

``build`` turns a validated scenario into the pieces (parameter set, exogenous inputs, actuators,
plant, controller); ``execute`` runs the master loop; ``write`` stores the outputs. The CLI's
``cosim run`` is ``run_scenario``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.base import ControllerContext, corner_signal
from cosim import compiled_exchange, controller_registry, outputs, roads, twin
from cosim.actuators import actuator_from_config
from cosim.display_rate import capture_scene
from cosim.errors import InputError
from cosim.loop import Master, Record, drive
from cosim.metrics import ride_metrics
from cosim.params import MODEL_ACCEPTS, ParameterSet, load_params, resolve_params_path
from cosim.plants.base import PlantInputs
from cosim.plants.linear import LinearPlant
from cosim.road_builder import road_from_config
from cosim.scenario import Scenario, to_toml
from cosim.twin import LumpedModel, build_lumped, corners_of

KMH = 1.0 / 3.6


@dataclass
class Simulation:
    scenario: Scenario
    params: ParameterSet
    corners: tuple[str, ...]
    inputs: PlantInputs
    plant: object
    controller: object
    context: ControllerContext
    road: roads.Road
    files: dict[str, str] = field(default_factory=dict)
    #: start of the metrics window (s, ``metrics_start``)
    metrics_start_s: float = 0.0

    @property
    def actuated(self) -> bool:
        """Whether the car has actuators (not struts only: a controller with ``actuated =
        False``, the passive car)."""
        return not self.plant.actuator.inert


def speed_profile(scenario: Scenario) -> roads.SpeedProfile:
    drive = scenario.drive
    if drive.from_kmh is not None:
        return roads.ConstantDecel(
            drive.from_kmh * KMH, drive.to_kmh * KMH, drive.decel_duration, drive.decel_start
        )
    return roads.ConstantSpeed(drive.speed_kmh * KMH)


def fade_in_length(scenario: Scenario) -> float:
    """The road's fade-in (m): ``road.fade_in_m``, by default ``roads.FADE_IN_S`` of travel at
    the start speed on the roads that do not start level (``roads.FADED_BY_DEFAULT``)."""
    road = scenario.road
    if road.fade_in_m is not None:
        return road.fade_in_m
    if road.type not in roads.FADED_BY_DEFAULT:
        return 0.0
    return float(speed_profile(scenario).speed(np.array([0.0]))[0]) * roads.FADE_IN_S


def build_road(
    scenario: Scenario, params: ParameterSet, track_width: float | None, source: Path | None
) -> roads.Road:
    """The scenario's road; a measured road's file is relative to the scenario file ``source``."""
    cfg = scenario.road.model_dump(by_alias=True, exclude_none=True)
    cfg.pop("fade_in_m", None)
    if cfg["type"] == "flat":
        return roads.StepRoad(height=0.0, start=0.0)
    profile = speed_profile(scenario)
    max_speed = float(np.max(profile.speed(np.array([0.0, scenario.sim.duration]))))
    if max_speed <= 0.0:
        raise InputError(None, "drive.speed_kmh", "must be > 0 on a road defined in space")
    try:
        road = road_from_config(
            cfg,
            params.wheelbase,
            track_width,
            scenario.sim.duration,
            max_speed,
            relative_to=source.parent if source else None,
        )
    except ValueError as exc:
        raise InputError(None, "road", str(exc)) from None
    fade = fade_in_length(scenario)
    return roads.FadedRoad(road, fade) if fade > 0 else road


#: the fewest samples the ride metrics are computed from
MIN_METRIC_SAMPLES = 8


def metrics_start(scenario: Scenario, params: ParameterSet) -> float:
    """Start of the metrics window (s): ``metrics.start_s``, by default the time at which the
    rear axle has left the road's fade-in (0 without one, and on a run too short to leave it:
    such a run is measured whole)."""
    duration = scenario.sim.duration
    if scenario.metrics.start_s is not None:
        if scenario.metrics.start_s >= duration:
            raise InputError(
                None, "metrics.start_s", f"must be below sim.duration ({duration:g} s)"
            )
        return scenario.metrics.start_s
    fade = fade_in_length(scenario)
    if fade == 0.0:
        return 0.0
    t = np.arange(round(duration / scenario.sim.interval) + 1) * scenario.sim.interval
    past = np.flatnonzero(speed_profile(scenario).distance(t) >= fade + params.wheelbase)
    return float(t[past[0]]) if len(past) and past[0] < len(t) - MIN_METRIC_SAMPLES else 0.0


def in_window(columns: dict[str, np.ndarray], start_s: float) -> dict[str, np.ndarray]:
    """``columns`` (with ``time``) restricted to the samples at ``time >= start_s``."""
    keep = columns["time"] >= start_s - 1e-9
    return {name: values[keep] for name, values in columns.items()}


def body_moments(
    scenario: Scenario, params: ParameterSet, profile: roads.SpeedProfile, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and roll moments (N m) of the speed and curvature profile on the sprung mass:
    ``-m*h*a_x`` (nose-down positive) and ``m*h*v^2*curvature`` (right side down positive),
    ``m*h`` = sprung_mass * cg_height. A profile that makes a moment the model cannot take (no
    pitch or roll degree of freedom, no ``cg_height``) is an input error, never ignored."""
    drive, model = scenario.drive, scenario.vehicle.model
    braking = bool(np.any(profile.accel(t) != 0.0))
    turning = drive.curvature != 0.0
    if not (braking or turning):
        return np.zeros(len(t)), np.zeros(len(t))
    field = "drive.curvature" if turning else "drive.from_kmh"
    if model == "quarter" or (turning and model == "half"):
        dof = "roll" if turning else "pitch"
        raise InputError(
            None,
            field,
            f"the {model} car has no {dof} degree of freedom to take the profile's {dof} "
            "moment: use a model with one, or a constant speed on a straight road",
        )
    if turning and scenario.vehicle.test_mode == "road":
        raise InputError(
            None, field, "the multibody car drives the road straight ahead: turn on the rig"
        )
    if "cg_height" not in params.values:
        raise InputError(
            params.path, "vehicle.cg_height", "needed for the body moments of a speed profile"
        )
    mh = params["sprung_mass"] * params["cg_height"]
    pitch = roads.pitch_moment(profile, t, mh)
    roll = roads.roll_moment(profile, t, mh, drive.curvature, drive.curve_start, drive.curve_ramp)
    return np.asarray(pitch, dtype=float), np.asarray(roll, dtype=float)


def plant_inputs(
    scenario: Scenario, params: ParameterSet, corners, corner_x, corner_y, source: Path | None
) -> tuple[PlantInputs, roads.Road]:
    """Road under each wheel and the speed profile's body moments on the physics-step grid."""
    sim = scenario.sim
    n_steps = round(sim.duration / sim.timestep) + 1
    t = np.arange(n_steps) * sim.timestep
    track_width = (
        params.get("track_left") + params.get("track_right") if len(corners) == 4 else None
    )
    road = build_road(scenario, params, track_width, source)
    profile = speed_profile(scenario)
    front_x = params.get("cg_to_front_axle")
    wheel_x = [x - front_x for x in corner_x]
    tracks = ["left" if y >= 0 else "right" for y in corner_y]
    try:
        z, dz = roads.wheel_inputs(road, profile, t, wheel_x, tracks)
    except ValueError as exc:
        raise InputError(None, "road", str(exc)) from None
    pitch, roll = body_moments(scenario, params, profile, t)
    inputs = PlantInputs(
        time=t,
        road=z,
        road_rate=dz,
        pitch_moment=pitch,
        roll_moment=roll,
        speed=np.asarray(profile.speed(t), dtype=float) * np.ones(n_steps),
        distance=np.asarray(profile.distance(t), dtype=float),
    )
    return inputs, road


def actuator_config(scenario: Scenario, source: Path | None) -> dict:
    """The scenario's ``[actuator]`` table as ``cosim.actuators.actuator_from_config`` takes it."""
    act = scenario.actuator
    if act.type == "ideal":
        return {"kind": "ideal", "force_limit": act.force_limit}
    if act.type == "lag":
        return {"kind": "lag", "time_constant": act.time_constant, "force_limit": act.force_limit}
    path = resolve_params_path(act.params, source.parent if source else None, "actuator.params")
    return {"kind": "hydraulic", "params": path, "model": act.model}


@dataclass
class Car:
    """The plant of a scenario and what it is built from, without a controller."""

    params: ParameterSet
    lumped: LumpedModel
    corners: tuple[str, ...]
    inputs: PlantInputs
    road: roads.Road
    plant: object
    #: the ``[actuator]`` type, "none" for a car with struts only
    actuator: str
    #: the actuator bank the plant integrates (``cosim.actuators``)
    actuator_bank: object
    files: dict[str, str] = field(default_factory=dict)


def build_car(
    scenario: Scenario,
    source: Path | None = None,
    actuated: bool = True,
    inputs: PlantInputs | None = None,
) -> Car:
    """The parameter set, inputs and plant of ``scenario``; ``actuated`` False gives the car
    with struts only (the passive controller's). ``inputs`` replaces the road and moments the
    scenario would give (the plant is fed exactly these arrays, on the physics-step grid); the
    road object is still built for road mode."""
    vehicle, sim = scenario.vehicle, scenario.sim
    params = load_params(vehicle.params, relative_to=source.parent if source else None)
    model = vehicle.model
    twin_model = twin.twin_model(model)
    if params.kind not in MODEL_ACCEPTS[twin_model]:
        raise InputError(
            params.path,
            "vehicle",
            f"a {params.kind} parameter set cannot build the {model} model "
            f"(scenario vehicle.model needs one of {', '.join(MODEL_ACCEPTS[twin_model])})",
        )
    if vehicle.spring == "air" and sim.engine == "linear":
        raise InputError(
            source, "vehicle.spring", "'air' needs sim.engine = 'mujoco' (the twin is linear)"
        )
    lumped = build_lumped(params, twin_model)
    corners = corners_of(twin_model)
    scenario_inputs, road = plant_inputs(
        scenario, params, corners, lumped.corner_x, lumped.corner_y, source
    )
    inputs = scenario_inputs if inputs is None else inputs

    actuator = scenario.actuator.type if actuated else "none"
    act_cfg = actuator_config(scenario, source) if actuated else {"kind": "none"}
    channels = [*corners, "seat"] if twin_model == "full-seat" else list(corners)
    actuator_bank = actuator_from_config(act_cfg, channels=len(channels))
    command_names = tuple(
        ("act_demand_seat" if c == "seat" else corner_signal(actuator_bank.command, c))
        for c in channels
    )
    files: dict[str, str] = {}
    if sim.engine == "linear":
        plant = LinearPlant(
            lumped, inputs, sim.timestep, actuator_bank, tuple(channels), command_names
        )
    else:
        from cosim.plants.build import build_mujoco_plant

        plant = build_mujoco_plant(
            params,
            model,
            inputs,
            timestep=sim.timestep,
            integrator=sim.integrator,
            actuator=actuator_bank,
            command_names=command_names,
            test_mode=vehicle.test_mode,
            road=road,
            speed_profile=speed_profile(scenario),
            spring=vehicle.spring,
            path_driver=None if scenario.driver is None else scenario.driver.model_dump(),
        )
        files["model.xml"] = plant.xml
    return Car(params, lumped, corners, inputs, road, plant, actuator, actuator_bank, files)


def build(
    scenario: Scenario, source: Path | None = None, inputs: PlantInputs | None = None
) -> Simulation:
    """Assemble parameter set, inputs, actuators, plant (``build_car``) and controller for
    ``scenario``; ``inputs`` as ``build_car`` takes them."""
    control = scenario.controller
    spec = controller_registry.resolve(control.type, control.options(), source)
    # a controller that drives no actuator (the passive one) gets a car with struts only
    car = build_car(scenario, source, spec.actuated, inputs)
    twin_model, lumped = twin.twin_model(scenario.vehicle.model), car.lumped
    ctx = ControllerContext(
        model=twin_model,
        corners=car.corners,
        corner_x=lumped.corner_x,
        corner_y=lumped.corner_y,
        vehicle=dict(car.params.values),
        dt=scenario.sim.interval,
        actuator=car.actuator,
        has_seat=twin_model == "full-seat",
        seat_x=lumped.seat_x,
        seat_y=lumped.seat_y,
        twin=lumped,
        strut_per_wheel=tuple(car.plant.strut_per_wheel[: len(car.corners)]),
    )
    controller = controller_registry.build_controller(spec, ctx, car.actuator_bank, source)
    start = metrics_start(scenario, car.params)
    return Simulation(
        scenario,
        car.params,
        car.corners,
        car.inputs,
        car.plant,
        controller,
        ctx,
        car.road,
        car.files,
        start,
    )


def master(sim: Simulation, plant=None) -> Master:
    """The master loop of ``sim`` with its scenario's exchange settings, on ``sim.plant`` or on
    ``plant`` (a stand-in with its names, e.g. one car of a batch)."""
    s = sim.scenario.sim
    return Master(
        sim.plant if plant is None else plant,
        sim.controller,
        s.duration,
        s.interval,
        delay_intervals=s.delay_intervals,
        sensor_noise=s.sensor_noise,
        seed=s.seed,
    )


def execute(sim: Simulation, progress=None, live=None) -> Record:
    """Run the master loop of ``sim``; ``live`` (a ``cosim.live.LiveStream``) streams the
    record to a viewer as it fills."""
    m = master(sim)
    compiled = compiled_exchange.for_master(m)
    if live is None:
        return drive(m, progress, compiled)
    live.begin(sim, m.record)
    try:
        return drive(m, live.progress(progress), compiled)
    finally:
        live.finish()


#: plant signals always written to timeseries.parquet (when the plant has them)
_CORNER_COLUMNS = ("susp_travel", "susp_vel", "tire_load", "road", "wheel")
_BODY_COLUMNS = (
    "heave", "heave_vel", "heave_acc", "pitch", "pitch_rate", "pitch_acc",
    "roll", "roll_rate", "roll_acc", "seat", "seat_acc",
)  # fmt: skip


def timeseries(sim: Simulation, record: Record) -> dict[str, np.ndarray]:
    """The public columns: body motion, per-corner signals, actuator demand/force, monitors."""
    cols = record.columns()
    keep = ["time", *_BODY_COLUMNS]
    keep += [corner_signal(b, c) for b in _CORNER_COLUMNS for c in sim.corners]
    if sim.actuated:
        keep += [n for n in cols if n.startswith(("act_force", "act_demand", "valve"))]
    keep += list(record.monitor_names)
    keep += [n for n in cols if n.startswith("closure_")]
    return {n: cols[n] for n in dict.fromkeys(keep) if n in cols}


def metrics(sim: Simulation, record: Record, columns: dict[str, np.ndarray]) -> dict:
    """``metrics.json``: the ride metrics over the window from ``sim.metrics_start_s`` to the
    end of the record, the status and the run's costs."""
    window = in_window(columns, sim.metrics_start_s)
    result: dict = {"status": record.status, "metrics_start_s": sim.metrics_start_s}
    if len(window["time"]) >= MIN_METRIC_SAMPLES:
        result |= ride_metrics(window["time"], window, sim.corners, sim.plant.static_tire_load)
    if record.status != "ok":
        result["stop_time_s"] = record.stop_time
        result["cause"] = record.cause
    result["sim_time_s"] = float(columns["time"][-1]) if record.n else 0.0
    result["loop_wall_time_s"] = record.loop_wall_time_s
    for key, value in result.items():  # a diverged run can overflow a statistic: say so, as null
        if isinstance(value, float) and not math.isfinite(value):
            result[key] = None
    for key in ("closure_violation_max_m", "warning_count"):
        if hasattr(sim.plant, key):
            name = "mujoco_warnings" if key == "warning_count" else key
            result[name] = getattr(sim.plant, key)
    return result


@dataclass
class RunResult:
    metrics: dict
    out_dir: Path
    record: Record
    recording: object | None  # cosim.recording.RunData when a recording was written


def write(
    sim: Simulation, record: Record, out_dir: Path, wall_start: float, rrd: bool = True
) -> RunResult:
    """Write ``timeseries.parquet``, the plant's files, ``recording.rrd`` and ``metrics.json``
    (last, with the recording's cost), then clear the run directory's incomplete mark."""
    cols = timeseries(sim, record)
    result = metrics(sim, record, cols)
    outputs.write_timeseries(out_dir / "timeseries.parquet", cols)
    for name, text in sim.files.items():
        outputs.write_text(out_dir / name, text)
    recording = None
    if rrd:
        from cosim.recording import write_recording
        from cosim.run_recording import run_data

        start = time.perf_counter()
        recording = run_data(sim, record, cols)
        write_recording(
            out_dir / "recording.rrd",
            app_id="cosim",
            blueprint_title=sim.scenario.name,
            roots={recording_root(sim.scenario.name): recording},
        )
        result["recording_wall_time_s"] = time.perf_counter() - start
        result["recording_overhead"] = result["recording_wall_time_s"] / max(
            record.loop_wall_time_s, 1e-9
        )
    result["wall_time_s"] = time.perf_counter() - wall_start
    outputs.write_metrics(out_dir / "metrics.json", result)
    outputs.finish(out_dir)
    return RunResult(result, out_dir, record, recording)


def recording_root(name: str) -> str:
    """A scenario name as a recording entity-path part."""
    return "".join(ch if ch.isalnum() or ch in "_.-" else "_" for ch in name)


def default_run_dir(scenario: Scenario) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{scenario.name}-{stamp}"


def run_scenario(
    scenario: Scenario,
    source: Path | None,
    out_dir: Path | None = None,
    force: bool = False,
    progress=None,
    rrd: bool = True,
    live=None,
) -> RunResult:
    """Build, run and write one scenario (with ``recording.rrd`` unless ``rrd`` is false),
    streaming it to a viewer as it runs with ``live`` (a ``cosim.live.LiveStream``)."""
    wall_start = time.perf_counter()
    sim = build(scenario, source)
    out_dir = outputs.prepare(out_dir or default_run_dir(scenario), force)
    outputs.write_text(out_dir / "scenario.toml", to_toml(scenario))
    if rrd or live is not None:
        capture_scene(sim)  # imports no rerun: a Ctrl-C before the loop finds its handler
    record = execute(sim, progress, live)
    return write(sim, record, out_dir, wall_start, rrd)
