"""Scenarios: TOML files validated with pydantic, built-in ones shipped under ``models/scenarios``.

A scenario names the vehicle model and parameter set, the road, the drive (speed or a speed
profile), optionally the steering driver on the road (``[driver]``: the path the multibody car
follows), the controller, the actuator and the simulation settings. ``--set key=value`` overrides
any field, typed by the schema; one that changes a road, controller or actuator ``type`` replaces
that table, and ``load`` appends the overrides to the description. Every number must be finite
(but ``actuator.force_limit = inf``: no limit). Every error names the file, the dotted field and
the reason.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from cosim.errors import InputError
from cosim.params import read_toml
from cosim.paths import scenarios_dir


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True, allow_inf_nan=False)


class Vehicle(_Strict):
    model: Literal["quarter", "half", "full", "full-seat", "multibody"] = "half"
    params: str = "ref_a_half"
    test_mode: Literal["rig", "road"] = "rig"
    #: suspension spring: the set's linear rate, or its nonlinear ``[air_spring]`` (MuJoCo only)
    spring: Literal["linear", "air"] = "linear"


class _RoadCfg(_Strict):
    #: raised-cosine fade-in of the profile over the first ``fade_in_m`` metres (``None``: the
    #: distance of ``roads.FADE_IN_S`` at the start speed on the roads that do not start at rest,
    #: ``iso8608`` and ``sine``; 0 elsewhere): every wheel starts at rest on level road
    fade_in_m: float | None = Field(default=None, ge=0)


class SineRoadCfg(_RoadCfg):
    type: Literal["sine"]
    amplitude: float = Field(gt=0)
    wavelength: float | None = Field(default=None, gt=0)
    frequency_hz: float | None = Field(default=None, gt=0)

    @model_validator(mode="after")
    def _one_of(self):
        if (self.wavelength is None) == (self.frequency_hz is None):
            raise ValueError("give exactly one of wavelength (m) or frequency_hz (Hz)")
        return self


class ISORoadCfg(_RoadCfg):
    type: Literal["iso8608"]
    road_class: Literal["A", "B", "C", "D", "E", "F", "G", "H"] = Field(alias="class")
    seed: int = 0
    method: Literal["fft", "filter"] = "fft"


class BumpRoadCfg(_RoadCfg):
    type: Literal["bump"]
    height: float = Field(gt=0)
    length: float = Field(gt=0)
    start: float = Field(default=5.0, ge=0)


class CleatRoadCfg(_RoadCfg):
    """A rectangular cleat (``roads.CleatRoad``): height and length (m), start (m of travel)."""

    type: Literal["cleat"]
    height: float = Field(gt=0)
    length: float = Field(gt=0)
    start: float = Field(default=5.0, ge=0)


class StepRoadCfg(_RoadCfg):
    type: Literal["step"]
    height: float
    start: float = Field(default=5.0, ge=0)
    smoothing_length: float = Field(default=0.0, ge=0)


class ShockRoadCfg(_RoadCfg):
    """Ref C's impulse and smoothed step (``docs/references.md#ref-c-roads``), defined in time:
    w0 (m), gamma (shock severity), omega0 (rad/s), start (m of travel)."""

    type: Literal["impulse", "smoothed_step"]
    w0: float = 0.1
    gamma: float = Field(default=5.0, gt=0)
    omega0: float = Field(default=6.283185307179586, gt=0)
    start: float = Field(default=0.0, ge=0)


class ThreeBumpRoadCfg(_RoadCfg):
    type: Literal["three_bump"]
    amplitude: float = Field(default=0.005, gt=0)


class FlatRoadCfg(_RoadCfg):
    type: Literal["flat"]


class MeasuredRoadCfg(_RoadCfg):
    """A measured road read from ``path`` (relative to the scenario file unless absolute):
    ``csv``, a profile (columns ``distance_m`` and ``left_m``, ``right_m`` or one
    ``elevation_m``), or ``crg``, an OpenCRG surface. ``start``: the file's distance (m, a
    CRG's u) under the front axle at t = 0; by default the rear axle starts a margin past its
    first sample (``measured_roads.measured_road``)."""

    type: Literal["csv", "crg"]
    path: str = Field(min_length=1)
    start: float | None = None


RoadCfg = Annotated[
    SineRoadCfg
    | ISORoadCfg
    | BumpRoadCfg
    | CleatRoadCfg
    | StepRoadCfg
    | ShockRoadCfg
    | ThreeBumpRoadCfg
    | FlatRoadCfg
    | MeasuredRoadCfg,
    Field(discriminator="type"),
]


class Drive(_Strict):
    """Constant ``speed_kmh``, or a constant deceleration ``from_kmh`` -> ``to_kmh`` over
    ``decel_duration`` seconds starting at ``decel_start`` (then constant); optionally a turn of
    ``curvature``. On the rig the profile's body moments are applied to the sprung mass (the
    seven-post rig's body loaders); driving the road, the multibody car makes them itself."""

    speed_kmh: float = Field(default=50.0, ge=0)
    #: path curvature (1/m, positive turning left), reached by a linear ramp from
    #: ``curve_start`` (s) over ``curve_ramp`` (s); gives the roll moment m*h*v^2*curvature
    curvature: float = 0.0
    curve_start: float = Field(default=0.0, ge=0)
    curve_ramp: float = Field(default=1.0, ge=0)
    from_kmh: float | None = Field(default=None, ge=0)
    to_kmh: float | None = Field(default=None, ge=0)
    decel_duration: float | None = Field(default=None, gt=0)
    decel_start: float = Field(default=0.0, ge=0)

    @model_validator(mode="after")
    def _profile(self):
        given = [v is not None for v in (self.from_kmh, self.to_kmh, self.decel_duration)]
        if any(given) and not all(given):
            raise ValueError("a deceleration profile needs from_kmh, to_kmh and decel_duration")
        return self


class PathDriver(_Strict):
    """The multibody car's steering driver on the road (``cosim.vehicle.path_following``): the
    preview driver (``cosim.vehicle.steering_driver``) on ``path``, the car's wheelbase its own;
    the speed follows ``[drive]``. ``steering_ratio`` is the driver's steering-wheel to road-wheel
    ratio (``cosim kinematics`` reports the car's), ``understeer_gradient`` its model of the car
    (rad per m/s^2). The road's profile is read along world x, so a path that leaves the x axis
    (a circle) needs a flat road."""

    path: Literal["straight", "circle", "iso3888_2"]
    radius: float | None = Field(default=None, gt=0)  # m, the circle's
    direction: Literal["left", "right"] = "left"  # the circle's
    vehicle_width_m: float = Field(default=1.8, gt=0)  # the ISO 3888-2 track's lane widths
    run_in_m: float = Field(default=10.0, ge=0)  # m of straight before the path's station 0
    preview_time_s: float = Field(default=0.4, gt=0)
    min_preview_m: float = Field(default=2.0, gt=0)
    gain: float = Field(default=2.0, gt=0)  # 2: critical damping
    steering_ratio: float = Field(gt=0)
    max_rate_rad_s: float = Field(default=15.0, gt=0)  # steering-wheel rate limit
    understeer_gradient: float = 0.0

    @model_validator(mode="after")
    def _radius(self):
        if (self.path == "circle") != (self.radius is not None):
            raise ValueError("radius (m) is given with path = 'circle' and only then")
        return self


class Actuator(_Strict):
    type: Literal["ideal", "lag", "hydraulic"] = "ideal"
    time_constant: float = Field(default=0.01, gt=0)
    #: N along the actuator (ideal, lag; the strut on the multibody car); ``inf``: no limit
    #: (the one field that takes it; nan fails gt)
    force_limit: float = Field(default=5000.0, gt=0, allow_inf_nan=True)
    params: str = "hydraulic_actuator"
    model: Literal["linear", "nonlinear"] = "linear"


class _OptionError(ValueError):
    """A bad value of the free-form option ``field`` (dotted, below its table)."""

    def __init__(self, field: str, reason: str):
        self.field = field
        super().__init__(reason)


def _check_finite(value: Any, field: str) -> None:
    """Every number in ``value`` (nested tables and arrays too) is finite."""
    if isinstance(value, float) and not math.isfinite(value):
        raise _OptionError(field, f"must be a finite number (not inf or nan), got {value}")
    if isinstance(value, (dict, list)):
        for key, item in value.items() if isinstance(value, dict) else enumerate(value):
            _check_finite(item, f"{field}.{key}")


class Controller(BaseModel):
    """``type`` selects the family; every other key is that family's parameter (numbers finite)."""

    model_config = ConfigDict(extra="allow")
    type: str = "passive"

    @model_validator(mode="after")
    def _finite(self):
        for key, value in self.options().items():
            _check_finite(value, key)
        return self

    def options(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class Sim(_Strict):
    engine: Literal["linear", "mujoco"] = "linear"
    duration: float = Field(default=10.0, gt=0)
    timestep: float = Field(default=0.001, gt=0, le=0.05)
    integrator: Literal["euler", "implicitfast", "rk4"] = "implicitfast"
    exchange_interval: float | None = Field(default=None, gt=0)
    delay_intervals: int = Field(default=0, ge=0)
    sensor_noise: dict[str, Annotated[float, Field(ge=0)]] = Field(default_factory=dict)
    seed: int = 0

    @model_validator(mode="after")
    def _exchange(self):
        interval = self.exchange_interval or self.timestep
        ratio = interval / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"exchange_interval ({interval} s) must be a whole multiple of timestep "
                f"({self.timestep} s)"
            )
        if interval > self.duration:
            raise ValueError("exchange_interval longer than the duration")
        return self

    @property
    def interval(self) -> float:
        return self.exchange_interval or self.timestep


class Metrics(_Strict):
    """The window of every ride metric: samples at ``time >= start_s`` (s). ``None``: the time
    at which the rear wheels leave the road's fade-in (0 on a road without one)."""

    start_s: float | None = Field(default=None, ge=0)


class Output(_Strict):
    """What a run writes besides its record. ``display_rate_hz``: the 3D scene of
    ``recording.rrd`` (body poses, force arrows) at about this rate (Hz): every n-th exchange,
    n the largest whole number with ``n * exchange interval <= 1 / display_rate_hz`` (at least
    every exchange); the signals are at every exchange. 60 Hz plays smoothly on a 60 Hz display
    and keeps a 600 s multibody recording under 300 MB."""

    display_rate_hz: float = Field(default=60.0, gt=0)


class Scenario(_Strict):
    name: str = "scenario"
    description: str = ""
    vehicle: Vehicle = Field(default_factory=Vehicle)
    road: RoadCfg = Field(default_factory=lambda: ISORoadCfg(type="iso8608", road_class="C"))
    drive: Drive = Field(default_factory=Drive)
    #: the steering driver on the road; None: the car drives straight ahead, unsteered
    driver: PathDriver | None = None
    controller: Controller = Field(default_factory=Controller)
    actuator: Actuator = Field(default_factory=Actuator)
    sim: Sim = Field(default_factory=Sim)
    metrics: Metrics = Field(default_factory=Metrics)
    output: Output = Field(default_factory=Output)

    @model_validator(mode="after")
    def _engine_model(self):
        if self.vehicle.model == "multibody" and self.sim.engine != "mujoco":
            raise ValueError("vehicle.model = 'multibody' needs sim.engine = 'mujoco'")
        if self.vehicle.test_mode == "road" and self.vehicle.model != "multibody":
            raise ValueError("vehicle.test_mode = 'road' needs the multibody model")
        if self.driver is not None:
            if self.vehicle.test_mode != "road":
                raise ValueError("[driver] steers the car on the road: vehicle.test_mode = 'road'")
            if self.driver.path == "circle" and self.road.type != "flat":
                raise ValueError(
                    "[driver] path = 'circle' needs road.type = 'flat': the road's profile is "
                    "read along world x, which a circle leaves"
                )
        return self


def builtin_scenarios() -> dict[str, Path]:
    return {p.stem: p for p in sorted(scenarios_dir().glob("*.toml"))}


def _road_types() -> set[str]:
    """The ``type`` tags of the road tables (pydantic puts the tag in an error's location)."""
    models = get_args(get_args(RoadCfg)[0])
    return {tag for m in models for tag in get_args(m.model_fields["type"].annotation)}


def _format_loc(loc: tuple) -> str:
    parts = [str(p) for p in loc if not str(p).endswith("RoadCfg") and "-" not in str(p)]
    if parts[:1] == ["road"] and len(parts) > 2 and parts[1] in _road_types():
        del parts[1]
    return ".".join(parts)


_MESSAGES = {
    "extra_forbidden": "unknown field",
    "missing": "missing (required)",
    "finite_number": "must be a finite number (not inf or nan)",
}


def validate(
    data: dict[str, Any], source: str | Path, overrides: list[str] | None = None
) -> Scenario:
    """Validate ``data``; an error in a field set by ``overrides`` is reported against --set."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = _format_loc(err["loc"])
        reason = _MESSAGES.get(err["type"], err["msg"])
        cause = err.get("ctx", {}).get("error")
        if isinstance(cause, _OptionError):
            field, reason = f"{field}.{cause.field}", str(cause)
        set_keys = [o.split("=", 1)[0].strip() for o in overrides or []]
        if any(
            field == k or field.startswith(k + ".") or field.endswith("." + k.split(".")[-1])
            for k in set_keys
        ):
            source = "--set"
        raise InputError(source, field or None, reason) from None


def resolve(name_or_path: str) -> Path:
    path = Path(name_or_path)
    if path.is_file():
        return path
    builtin = builtin_scenarios()
    if name_or_path in builtin:
        return builtin[name_or_path]
    raise InputError(
        name_or_path,
        None,
        f"no such scenario file or built-in scenario (built-in: {', '.join(builtin)})",
    )


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"sim.duration=20"`` -> (["sim", "duration"], 20); values parse as TOML, else strings."""
    if "=" not in text:
        raise InputError("--set", text, "expected KEY=VALUE")
    key, raw = text.split("=", 1)
    keys = key.strip().split(".")
    if not all(keys):
        raise InputError("--set", key, "empty key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return keys, value


#: tables whose ``type`` selects their other fields, and the type a table without one has
_TYPED_TABLES = {
    "road": None,
    "controller": Controller.model_fields["type"].default,
    "actuator": Actuator.model_fields["type"].default,
}


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``KEY=VALUE`` overrides in order. One that changes the ``type`` of a road, controller
    or actuator table replaces the table: it keeps only the keys these overrides set."""
    parsed = [parse_override(text) for text in overrides]
    for keys, value in parsed:
        if len(keys) == 2 and keys[1] == "type" and keys[0] in _TYPED_TABLES:
            table = data.get(keys[0])
            if isinstance(table, dict) and table.get("type", _TYPED_TABLES[keys[0]]) != value:
                data[keys[0]] = {}
    for keys, value in parsed:
        node = data
        for key in keys[:-1]:
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise InputError("--set", ".".join(keys), "not a table")
        node[keys[-1]] = value
    return data


def load(name_or_path: str, overrides: list[str] | None = None) -> tuple[Scenario, Path]:
    """Read, override and validate a scenario; returns it and its source file."""
    path = resolve(name_or_path)
    data = apply_overrides(read_toml(path), overrides or [])
    data.setdefault("name", path.stem)
    description = data.get("description", "")
    set_keys = {".".join(parse_override(o)[0]) for o in overrides or []}
    if set_keys and isinstance(description, str) and "description" not in set_keys:
        note = f"(overridden: {', '.join(o.strip() for o in overrides)})"
        data["description"] = f"{description} {note}".lstrip()
    return validate(data, path, overrides), path


def to_toml(scenario: Scenario) -> str:
    """The fully resolved scenario as TOML text (written as ``scenario.toml`` with every run)."""
    data = scenario.model_dump(by_alias=True, exclude_none=True)
    lines = [f"name = {_toml_value(data.pop('name'))}"]
    lines.append(f"description = {_toml_value(data.pop('description'))}")
    for table, values in data.items():
        nested = {k: v for k, v in values.items() if isinstance(v, dict)}
        lines.append(f"\n[{table}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in values.items() if k not in nested]
        for key, sub in nested.items():
            lines.append(f"\n[{table}.{key}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in sub.items()]
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")
