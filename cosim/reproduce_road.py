"""The road-driving study (``cosim reproduce R``): the multibody car on the road with the Magic
Formula tires and the steering rack (``multibody_road``), steered by the path driver.

Runs the built-in ``multibody-road-*`` scenarios with ``--set``-style overrides and returns the
tables ``(name, columns, rows)`` that ``cosim.reproduce`` writes as ``R_<name>.csv|md``, beside
its figures ``R_<name>.png``:

- ``circle``: the 40 m circle driven at a slowly rising speed, left and right: the lateral
  acceleration against the steering-wheel angle up to the ramp's last speed (about 0.75 g),
  the understeer gradient (road-wheel angle, the steering-wheel angle over the driver's
  ``steering_ratio``) and the roll gradient fitted over ``FIT_G``;
- ``straight``: 50 km/h on ISO class C for 20 s: the lateral drift and the yaw the driver leaves;
- ``braking``: 80 -> 0 km/h at 4.44 m/s^2 on a flat road: deceleration, stopping distance
  against v0^2 / (2 a), front load transfer against m a h / L (m the car's mass, h its centre of
  mass above the road, L the wheelbase) and the tires' longitudinal slip;
- ``cleat``: a 20 mm x 50 mm cleat at 30 km/h under the front-left tire, tandem-cam enveloping
  against the point contact (the road pads' ``[multibody.tire.enveloping]``);
- ``lane_change``: the ISO 3888-2 lane change at 60 km/h, passive and active
  (``LANE_CHANGES``): roll, tire loads, actuator forces;
- ``lqr_roll``: per axle, the roll stiffness the LQR's gain adds to the suspension's
  (``roll_gradient.feedback_roll_stiffness``): why the LQR car rolls further.

Conventions: lateral acceleration, steering and roll are signed so that they are positive in
the turn's own direction (left turn: a_y to the left, steering-wheel angle to the left, body
rolled right side down); the path frame is ``cosim.vehicle.path_following``'s. Passive runs are
stepped here an exchange at a time (zero actuator commands) to read the CG's world velocity and
the tires' relaxed slips; the active lane changes run through ``cosim.run.execute``.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from pathlib import Path

import matplotlib
import mujoco

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cosim.analysis import roll_gradient  # noqa: E402
from cosim.params import load_params  # noqa: E402
from cosim.paths import params_dir  # noqa: E402
from cosim.run import build, execute  # noqa: E402
from cosim.scenario import load  # noqa: E402
from cosim.twin import GRAVITY  # noqa: E402
from cosim.vehicle.enveloping import TYPICAL_TANDEM  # noqa: E402
from cosim.vehicle.path import DoubleLaneChange, footprint  # noqa: E402

TITLE = "Road driving: the multibody car with Magic Formula tires, steered on the road"

#: a table as ``cosim.reproduce`` writes it: name, column headers, rows
RoadTable = tuple[str, list[str], list[list]]

CIRCLE = "multibody-road-circle-40m"
STRAIGHT = "multibody-road-straight-iso-c"
BRAKING = "multibody-road-braking-80kmh"
LANE_CHANGES = (
    ("passive", "multibody-road-lane-change-60kmh"),
    ("fuzzy", "multibody-road-lane-change-60kmh-fuzzy"),
    ("LQR", "multibody-road-lane-change-60kmh-lqr"),
)

#: the circle's steady states: centripetal accelerations (g) and each run's length (s), the last
#: ``STEADY_S`` of it averaged
CIRCLE_G = (0.1, 0.2, 0.3, 0.4, 0.55, 0.7)
CIRCLE_S, STEADY_S = 6.0, 2.0
#: lateral acceleration range (g) of the linear fits on the circle
FIT_G = (0.1, 0.4)
#: understeer gradients (deg/g) below this in magnitude are called neutral steer in the notes
NEUTRAL_DEG_PER_G = 0.5
#: the braking phase's first and last second are left out of its means (transients)
BRAKING_EDGE_S = 1.0
#: speed (m/s) below which the car counts as stopped
STOPPED_MPS = 0.1
#: the cleat (m) and its speed (km/h); it stands START m ahead of the front axle
CLEAT = {"height": 0.02, "length": 0.05, "start": 3.0}
CLEAT_KMH = 30.0
#: road height (m) above which the front-left tire counts as on the (effective) cleat
ON_CLEAT_M = 1e-3


class Drive:
    """A passive scenario run an exchange at a time: per exchange the plant's measurements
    (``cols``), the CG's world position and velocity (``px``, ``py``, ``vx``, ``vy``, m, m/s)
    and, with Magic Formula tires, their relaxed longitudinal slips (``kappa``, tires x time)."""

    def __init__(self, name: str, sets=()):
        scenario, source = load(name, list(sets))
        if scenario.controller.type != "passive":
            raise ValueError(f"{name}: Drive steps a passive car, not {scenario.controller.type}")
        sim = build(scenario, source)
        self.sim, plant = sim, sim.plant
        plant.reset()
        self.x0 = float(plant.data.qpos[0])  #: the CG's world x at rest (m)
        per = round((scenario.sim.exchange_interval or scenario.sim.timestep) / plant.dt)
        n = (len(plant.inputs.time) - 1) // per
        names, out = plant.measurement_names, np.zeros(len(plant.measurement_names))
        rows, world, slips = np.zeros((n, len(names))), np.zeros((n, 4)), []
        qpos, qvel = plant.data.qpos, plant.data.qvel
        for k in range(n):
            plant.advance(per)
            plant.measure(out)
            rows[k] = out
            world[k] = qpos[0], qpos[1], qvel[0], qvel[1]
            if plant.tires is not None:
                slips.append(plant.tires.slips[:, 0].copy())
        self.t = plant.dt * per * np.arange(1, n + 1)
        self.cols = dict(zip(names, rows.T, strict=True))
        self.px, self.py, self.vx, self.vy = world.T
        self.kappa = np.array(slips).T if slips else None
        self.speed = np.hypot(self.vx, self.vy)


def _fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares line ``y = slope * x + intercept``."""
    slope, intercept = np.polyfit(x, y, 1)
    return float(slope), float(intercept)


# -- the circle ----------------------------------------------------------------------------------
def _circle_point(direction: str, a_y: float, radius: float) -> list:
    """One steady state on the circle at the speed of a centripetal ``a_y`` (g) on its radius:
    over the last ``STEADY_S`` seconds the mean lateral acceleration (g, the CG's speed times the
    rate of its course) beside v^2 / R, the mean steering-wheel and road-wheel angles and roll
    (deg), all positive in the turn's direction, and the CG's largest distance from the circle."""
    kmh = 3.6 * math.sqrt(a_y * GRAVITY * radius)
    run = Drive(CIRCLE, [f"driver.direction={direction}", f"drive.speed_kmh={kmh!r}",
                         f"sim.duration={CIRCLE_S}"])  # fmt: skip
    driver = run.sim.scenario.driver
    sign = 1.0 if driver.direction == "left" else -1.0
    steady = run.t >= run.t[-1] - STEADY_S
    course = np.unwrap(np.arctan2(run.vy, run.vx))
    lateral = run.speed * np.gradient(course, run.t)
    steer = math.degrees(sign * float(np.mean(run.cols["steer_angle"][steady])))
    roll = math.degrees(sign * float(np.mean(run.cols["roll"][steady])))
    x, y = run.cols["x"][steady], run.cols["y"][steady]
    return [direction, kmh, sign * float(np.mean(lateral[steady])) / GRAVITY,
            float(np.mean(run.speed[steady] ** 2)) / radius / GRAVITY, steer,
            steer / driver.steering_ratio, roll,
            float(np.abs(radius - np.hypot(x, y - sign * radius)).max())]  # fmt: skip


_POINT_COLUMNS = ["direction", "speed (km/h)", "a_y (g)", "v^2/R (g)",
                  "steering-wheel angle (deg)", "road-wheel angle (deg)", "roll (deg)",
                  "max distance from the circle (m)"]  # fmt: skip
_CIRCLE_COLUMNS = [
    "direction", "radius (m)", "max a_y (g)", "steering-wheel angle at max a_y (deg)",
    f"understeer gradient, fit {FIT_G[0]:g}-{FIT_G[1]:g} g (deg/g)",
    "steering-wheel gradient (deg/g)", "road-wheel angle at 0 g, fitted (deg)",
    "Ackermann angle L/R (deg)", "roll gradient (deg/g)", "max distance from the circle (m)",
]  # fmt: skip


def circle(out: Path, quick: bool) -> list[RoadTable]:
    """Steady states on the circle at ``CIRCLE_G``, left and right (quick: two, left), and per
    direction the gradients fitted over ``FIT_G``."""
    targets = (0.2, 0.4) if quick else CIRCLE_G
    scenario = load(CIRCLE, [])[0]
    radius, wheelbase = scenario.driver.radius, load_params(scenario.vehicle.params).wheelbase
    directions = ("left",) if quick else ("left", "right")
    points = [_circle_point(d, a_y, radius) for d in directions for a_y in targets]
    linear = (np.array(targets) >= FIT_G[0]) & (np.array(targets) <= FIT_G[1])
    summary = []
    fig, (ax_steer, ax_roll) = plt.subplots(1, 2, figsize=(11, 4))
    for direction in directions:
        rows = np.array([p[1:] for p in points if p[0] == direction])
        a_y, steer, wheel, roll, error = rows[:, 1], rows[:, 3], rows[:, 4], rows[:, 5], rows[:, 6]
        k, delta0 = _fit(a_y[linear], wheel[linear])
        peak = int(np.argmax(a_y))
        summary.append([direction, radius, float(a_y[peak]), float(steer[peak]), k,
                        _fit(a_y[linear], steer[linear])[0], delta0,
                        math.degrees(wheelbase / radius), _fit(a_y[linear], roll[linear])[0],
                        float(error.max())])  # fmt: skip
        ax_steer.plot(steer, a_y, "o-", label=direction)
        ax_roll.plot(a_y, roll, "o-", label=direction)
    ax_steer.set(xlabel="steering-wheel angle (deg)", ylabel="lateral acceleration (g)",
                 title=f"{radius:g} m circle, steady states")  # fmt: skip
    ax_roll.set(xlabel="lateral acceleration (g)", ylabel="roll (deg)", title="roll")
    ax_steer.axhspan(*FIT_G, alpha=0.1)
    ax_roll.axvspan(*FIT_G, alpha=0.1)
    for ax in (ax_steer, ax_roll):
        ax.legend()
        ax.grid(alpha=0.3)
    _save(fig, out, "R_circle.png")
    return [("circle", _CIRCLE_COLUMNS, summary), ("circle_points", _POINT_COLUMNS, points)]


# -- straight on ISO C ---------------------------------------------------------------------------
def straight(out: Path, quick: bool) -> RoadTable:
    """50 km/h on ISO class C, 20 s (quick: 3 s): drift and yaw."""
    duration = 3.0 if quick else 20.0
    run = Drive(STRAIGHT, [f"sim.duration={duration}"])
    c = run.cols
    y, yaw, steer = c["y"], np.degrees(c["yaw"]), np.degrees(c["steer_angle"])
    road = run.sim.scenario.road
    table = [[f"ISO 8608 class {road.road_class}", run.sim.scenario.drive.speed_kmh,
              duration, float(c["x"][-1] - c["x"][0]), float(np.abs(y).max()),
              float(np.sqrt(np.mean(y**2))), float(np.abs(yaw).max()),
              float(np.sqrt(np.mean(steer**2))), float(np.abs(steer).max())]]  # fmt: skip
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    for ax, values, label in zip(axes, (y, yaw, steer), ("lateral offset (m)", "yaw (deg)",
                                 "steering-wheel angle (deg)"), strict=True):  # fmt: skip
        ax.plot(c["x"], values)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title(f"straight on {table[0][0]}, {table[0][1]:g} km/h")
    axes[-1].set_xlabel("distance along the path (m)")
    _save(fig, out, "R_straight.png")
    columns = ["road", "speed (km/h)", "duration (s)", "distance (m)", "max |lateral offset| (m)",
               "RMS lateral offset (m)", "max |yaw| (deg)", "RMS steering-wheel angle (deg)",
               "max |steering-wheel angle| (deg)"]  # fmt: skip
    return "straight", columns, table


# -- braking -------------------------------------------------------------------------------------
def _mass_and_height(run: Drive) -> tuple[float, float]:
    """The car's mass (kg) and its centre of mass's height above the road (m) at rest: the
    chassis subtree's (body 1), the level road at rest being z = 0."""
    plant = run.sim.plant
    plant.reset()
    mujoco.mj_forward(plant.model, plant.data)
    return float(plant.model.body_subtreemass[1]), float(plant.data.subtree_com[1][2])


def braking(out: Path, quick: bool) -> RoadTable:
    """The car braked from ``from_kmh`` to ``to_kmh`` at the profile's constant deceleration."""
    run = Drive(BRAKING)
    drive = run.sim.scenario.drive
    v0, v1 = drive.from_kmh / 3.6, drive.to_kmh / 3.6
    decel = (v0 - v1) / drive.decel_duration
    t0, t1 = drive.decel_start, drive.decel_start + drive.decel_duration
    steady = (run.t >= t0 + BRAKING_EDGE_S) & (run.t <= t1 - BRAKING_EDGE_S)
    measured = -_fit(run.t[steady], run.speed[steady])[0]
    start = int(np.searchsorted(run.t, t0))
    stop = start + int(np.argmax(run.speed[start:] < max(v1, STOPPED_MPS)))
    distance = float(np.hypot(run.px[stop] - run.px[start], run.py[stop] - run.py[start]))
    c = run.cols
    front = c["tire_load_fl"] + c["tire_load_fr"]
    rear = c["tire_load_rl"] + c["tire_load_rr"]
    mass, height = _mass_and_height(run)
    wheelbase = run.sim.params.wheelbase
    transfer = mass * decel * height / wheelbase
    kappa_f, kappa_r = (run.kappa[i : i + 2, steady].mean() for i in (0, 2))
    table = [[drive.from_kmh, drive.to_kmh, decel, measured, distance,
              (v0**2 - v1**2) / (2 * decel), float(front[steady].mean()),
              float(rear[steady].mean()), transfer, mass, height, wheelbase, float(kappa_f),
              float(kappa_r), float(np.degrees(c["pitch"][steady]).mean())]]  # fmt: skip
    _plot_braking(run, (t0, t1), decel, transfer, out)
    columns = ["from (km/h)", "to (km/h)", "demanded deceleration (m/s^2)",
               "measured deceleration (m/s^2)", "stopping distance (m)", "v0^2/(2a) (m)",
               "front axle load change (N)", "rear axle load change (N)", "m a h / L (N)",
               "mass m (kg)", "CG height h (m)", "wheelbase L (m)", "front slip (-)",
               "rear slip (-)", "pitch (deg)"]  # fmt: skip
    return "braking", columns, table


def _plot_braking(run: Drive, window, decel: float, transfer: float, out: Path) -> None:
    c = run.cols
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(run.t, 3.6 * run.speed, label="speed")
    axes[0].set_ylabel("speed (km/h)")
    axes[1].plot(run.t, c["tire_load_fl"] + c["tire_load_fr"], label="front axle")
    axes[1].plot(run.t, c["tire_load_rl"] + c["tire_load_rr"], label="rear axle")
    for sign in (1, -1):
        axes[1].axhline(sign * transfer, color="k", ls="--", lw=0.8)
    axes[1].set_ylabel("axle load change (N)")
    axes[2].plot(run.t, run.kappa[:2].mean(axis=0), label="front")
    axes[2].plot(run.t, run.kappa[2:].mean(axis=0), label="rear")
    axes[2].set_ylabel("longitudinal slip (-)")
    axes[2].set_xlabel("time (s)")
    axes[0].set_title(f"braking at {decel:.3g} m/s^2 (dashed: +-m a h / L)")
    for ax in axes:
        ax.axvspan(*window, alpha=0.08)
        ax.legend()
        ax.grid(alpha=0.3)
    _save(fig, out, "R_braking.png")


# -- the cleat -----------------------------------------------------------------------------------
def _cleat_scenario(folder: Path, model: str) -> Path:
    """A scenario file in ``folder``: the built-in multibody car with the tandem-cam enveloping
    tire (``model`` "tandem") or the point contact ("point") at ``CLEAT_KMH`` over ``CLEAT``,
    passive."""
    car = folder / f"car_{model}.toml"
    table = "\n".join(f"{k} = {v!r}" for k, v in {**TYPICAL_TANDEM, "model": model}.items())
    text = (params_dir() / "multibody_ref_a.toml").read_text()
    car.write_text(text + "\n[multibody.tire.enveloping]\n" + table.replace("'", '"') + "\n")
    cleat = "\n".join(f"{k} = {v!r}" for k, v in CLEAT.items())
    scenario = folder / f"cleat_{model}.toml"
    scenario.write_text(
        f'[vehicle]\nmodel = "multibody"\nparams = "{car.name}"\ntest_mode = "road"\n'
        f'[road]\ntype = "cleat"\n{cleat}\n'
        f"[drive]\nspeed_kmh = {CLEAT_KMH!r}\n"
        '[controller]\ntype = "passive"\n[actuator]\ntype = "ideal"\n'
        '[sim]\nengine = "mujoco"\nduration = 0.8\ntimestep = 0.0005\nexchange_interval = 0.0005\n'
    )
    return scenario


def _cleat_run(model: str) -> dict[str, np.ndarray]:
    """Per physics step over the cleat: the front-left wheel centre's distance along the road
    past the cleat's start (m), its rise (m) and vertical acceleration (m/s^2), the tire load
    (N, static included) and the road under the tire (m)."""
    with tempfile.TemporaryDirectory() as folder:
        run = Drive(str(_cleat_scenario(Path(folder), model)))
    plant, c = run.sim.plant, run.cols
    return {
        "s": run.px - run.x0 - CLEAT["start"],  # the car's travel: the front axle's
        "rise": c["wheel_fl"],
        "acc": np.gradient(c["wheel_vel_fl"], run.t),
        "load": plant.static_tire_load["fl"] + c["tire_load_fl"],
        "road": c["road_fl"],
        "static": plant.static_tire_load["fl"],
    }


def cleat(out: Path, quick: bool) -> RoadTable:
    """The cleat under the front-left tire, enveloped and point contact."""
    runs = {"tandem-cam enveloping": _cleat_run("tandem"), "point contact": _cleat_run("point")}
    table = []
    for label, r in runs.items():
        on = r["s"][r["road"] > ON_CLEAT_M]
        table.append([label, 1e3 * CLEAT["height"], 1e3 * CLEAT["length"], CLEAT_KMH,
                      1e3 * float(r["road"].max()), 1e3 * float(on.max() - on.min()),
                      float(r["load"].max()), float(r["load"].min()), float(r["static"]),
                      1e3 * float(r["rise"].max()),
                      float(np.abs(r["acc"]).max())])  # fmt: skip
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for label, r in runs.items():
        near = (r["s"] > -0.5) & (r["s"] < 1.0)
        for ax, key, scale in zip(axes, ("road", "acc", "load"), (1e3, 1.0, 1.0), strict=True):
            ax.plot(r["s"][near], scale * r[key][near], label=label)
    for ax, label in zip(axes, ("road under the tire (mm)", "wheel-centre vertical acc (m/s^2)",
                                "tire load (N)"), strict=True):  # fmt: skip
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0].set_title(f"{table[0][1]:g} mm x {table[0][2]:g} mm cleat at {CLEAT_KMH:g} km/h, "
                      "front-left wheel")  # fmt: skip
    axes[-1].set_xlabel("front axle past the cleat's start (m)")
    _save(fig, out, "R_cleat.png")
    columns = ["contact", "cleat height (mm)", "cleat length (mm)", "speed (km/h)",
               "peak road under the tire (mm)", f"road above {1e3 * ON_CLEAT_M:g} mm over (mm)",
               "peak tire load (N)", "min tire load (N)", "static tire load (N)",
               "peak wheel-centre rise (mm)",
               "peak |wheel-centre vertical acc| (m/s^2)"]  # fmt: skip
    return "cleat", columns, table


# -- the ISO 3888-2 lane change ------------------------------------------------------------------
def footprint_size(sim) -> tuple[float, float]:
    """Half-length (m) of the chassis's box and the car's width (m): the box's or the tires'
    outer edges (track + tire width), the wider."""
    m = sim.plant.model
    chassis = m.body("chassis").id
    box = next(
        g for g in range(m.ngeom)
        if m.geom_bodyid[g] == chassis and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    )  # fmt: skip
    mb = sim.params.tables["multibody"]
    tires = 2.0 * mb["front"]["wheel_centre"][1] + mb["tire"]["width"]
    return float(m.geom_size[box][0]), max(2.0 * float(m.geom_size[box][1]), tires)


def lane_change(out: Path, quick: bool) -> list[RoadTable]:
    """The lane change at 60 km/h per controller of ``LANE_CHANGES`` (quick: passive only):
    how the run ended (a car that spins or rolls over stops the run: its status and time), the
    footprint's smallest clearance to the lane limits (``DoubleLaneChange.clearance``, negative:
    cones hit), max |roll|, the lowest tire load and the largest |actuator force| over the run;
    the figure draws the CG's path with the cones. With the LQR, also ``lqr_roll``: per axle the
    roll stiffness its gain's roll column adds (``roll_gradient.feedback_roll_stiffness``)
    beside the suspension's."""
    table, tables = [], []
    fig, (ax_path, ax_roll) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for label, name in LANE_CHANGES[:1] if quick else LANE_CHANGES:
        scenario, source = load(name, [])
        sim = build(scenario, source)
        record = execute(sim)
        c = record.columns()
        track = DoubleLaneChange(scenario.driver.vehicle_width_m)
        half_length, width = footprint_size(sim)
        corners = footprint(c["x"], c["y"], c["yaw"], front=half_length, rear=half_length,
                            width=width)  # fmt: skip
        ended = "ok" if record.status == "ok" else f"{record.status}: {record.cause}"
        loads = [sim.plant.static_tire_load[k] + c[f"tire_load_{k}"] for k in sim.corners]
        forces = [np.abs(c[f"act_force_{k}"]).max() for k in sim.corners]
        table.append([label, scenario.drive.speed_kmh, ended, float(c["time"][-1]),
                      _yes(c["x"][-1] > track.lanes[-1].x_end), track.clearance(corners),
                      float(np.degrees(np.abs(c["roll"]).max())), float(np.min(loads)),
                      float(max(forces))])  # fmt: skip
        if label == "LQR":
            tables.append(_lqr_roll(sim))
        ax_path.plot(c["x"], c["y"], label=label)
        ax_roll.plot(c["x"], np.degrees(c["roll"]), label=label)
    cones = track.cones()
    ax_path.plot(cones[:, 0], cones[:, 1], "^", color="tab:orange", ms=4, label="cones")
    ax_path.set(ylabel="y (m)", title="ISO 3888-2 lane change, CG path")
    ax_roll.set(xlabel="x along the path (m)", ylabel="roll (deg)")
    for ax in (ax_path, ax_roll):
        ax.legend()
        ax.grid(alpha=0.3)
    _save(fig, out, "R_lane_change.png")
    columns = ["controller", "speed (km/h)", "run", "run ends at (s)", "through the track",
               "smallest clearance to the lane limits (m)", "max |roll| (deg)",
               "min tire load (N)", "max |actuator force| (N)"]  # fmt: skip
    return [("lane_change", columns, table), *tables]


def _lqr_roll(sim) -> RoadTable:
    """Per axle: the suspension's roll stiffness at the wheel centres (wheel rates and bar, K&C
    at design) and what the LQR's gain adds to it."""
    suspension = roll_gradient.predicted(sim.params).suspension_roll_stiffness
    lqr = sim.controller
    added = roll_gradient.feedback_roll_stiffness(
        lqr.gain, lqr.measurements, lqr.commands, sim.params
    )
    rows = [[a, suspension[a], added[a], 100.0 * added[a] / suspension[a]] for a in suspension]
    rows.append(["car", sum(suspension.values()), sum(added.values()),
                 100.0 * sum(added.values()) / sum(suspension.values())])  # fmt: skip
    columns = [
        "axle",
        "suspension roll stiffness (N m/rad)",
        "added by the LQR's roll feedback (N m/rad)",
        "added (% of the suspension's)",
    ]
    return "lqr_roll", columns, rows


def _yes(ok) -> str:
    return "yes" if ok else "no"


def _save(fig, out: Path, name: str) -> None:
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)


def study(out: Path, quick: bool) -> list[RoadTable]:
    """Every part of the study."""
    return [
        *circle(out, quick),
        *(part(out, quick) for part in (straight, braking, cleat)),
        *lane_change(out, quick),
    ]


def notes(t: dict[str, list[dict]], g: Callable[..., str]) -> str:
    """The study's notes from its tables ``t`` (``cosim.reproduce.read_tables``), numbers
    rounded by ``g``."""
    parts = [_notes_circle, _notes_straight, _notes_braking, _notes_cleat]
    return " ".join(part(t, g) for part in parts + ([_notes_lane_change] * ("lane_change" in t)))


def _notes_circle(t, g) -> str:
    rows = {r["direction"]: r for r in t["circle"]}
    left, points = rows["left"], t["circle_points"]
    k = f"understeer gradient, fit {FIT_G[0]:g}-{FIT_G[1]:g} g (deg/g)"
    peak_steer = "steering-wheel angle at max a_y (deg)"
    speeds = [r["speed (km/h)"] for r in points]
    steadiness = max(abs(r["a_y (g)"] / r["v^2/R (g)"] - 1) for r in points)

    def each(column: str, digits: int = 2) -> str:
        """The directions' values, one where they round alike (a mirror-symmetric car)."""
        return " and ".join(dict.fromkeys(g(r[column], digits) for r in rows.values()))

    return f"""On the {g(left["radius (m)"])} m circle ({" and ".join(rows)}{
        ", alike to rounding" if all("and" not in each(c) for c in (k, "max a_y (g)")) else ""
    }), steady states at
constant speeds from {g(min(speeds))} to {g(max(speeds))} km/h (circle_points table and figure;
the mean of each run's last seconds, where the lateral acceleration is v^2/R to
{g(100 * steadiness)} %) reach {each("max a_y (g)")} g at {each(peak_steer)} deg of
steering-wheel angle. Between {FIT_G[0]:g} and
{FIT_G[1]:g} g the road-wheel angle (the steering-wheel angle over the driver's ratio) changes by
{each(k)} deg/g, the understeer gradient ({each("steering-wheel gradient (deg/g)")} deg/g at the
steering wheel): {_steer_character([r[k] for r in rows.values()])}. Extrapolated to 0 g it is
{each("road-wheel angle at 0 g, fitted (deg)", 3)} deg against the Ackermann angle L/R of
{g(left["Ackermann angle L/R (deg)"], 3)} deg. The body rolls {each("roll gradient (deg/g)")}
deg/g, and the driver keeps the CG within
{g(max(r["max distance from the circle (m)"] for r in rows.values()))} m of the circle."""


def _steer_character(gradients) -> str:
    """Understeer gradients (deg/g) in words; within ``NEUTRAL_DEG_PER_G`` of 0: neutral."""
    if max(abs(k) for k in gradients) < NEUTRAL_DEG_PER_G:
        return "the car is close to neutral steer"
    return "the car understeers" if min(gradients) > 0 else "the car oversteers"


def _notes_straight(t, g) -> str:
    r = t["straight"][0]
    return f"""Straight on {r["road"]} at {g(r["speed (km/h)"])} km/h for
{g(r["duration (s)"])} s ({g(r["distance (m)"], 3)} m), the preview driver keeps the CG within
{g(r["max |lateral offset| (m)"])} m of the line ({g(r["RMS lateral offset (m)"])} m RMS) and the
yaw within {g(r["max |yaw| (deg)"])} deg, with {g(r["RMS steering-wheel angle (deg)"])} deg RMS
at the steering wheel."""


def _notes_braking(t, g) -> str:
    r = t["braking"][0]
    front, rear = r["front axle load change (N)"], r["rear axle load change (N)"]
    transfer = r["m a h / L (N)"]
    return f"""Braking from {g(r["from (km/h)"])} to {g(r["to (km/h)"])} km/h at a demanded
{g(r["demanded deceleration (m/s^2)"], 3)} m/s^2 (braking table and figure), the car decelerates
at {g(r["measured deceleration (m/s^2)"], 3)} m/s^2 (the slope of its speed over the braking
phase, less its first and last second) and stops in {g(r["stopping distance (m)"], 3)} m, against
`v0^2/(2a)` = {g(r["v0^2/(2a) (m)"], 3)} m. The front axle gains {g(front, 3)} N and the rear
loses {g(-rear, 3)} N, against the rigid car's m a h / L = {g(transfer, 3)} N (m =
{g(r["mass m (kg)"], 4)} kg, h = {g(r["CG height h (m)"], 3)} m, L =
{g(r["wheelbase L (m)"], 3)} m): {g(100 * abs(front / transfer - 1))} % {
        "more" if front > transfer else "less"
    }. The tires brake at a longitudinal slip of {g(r["front slip (-)"])} front
and {g(r["rear slip (-)"])} rear; the body pitches {g(r["pitch (deg)"])} deg."""


def _notes_cleat(t, g) -> str:
    rows = {r["contact"]: r for r in t["cleat"]}
    env, point = rows["tandem-cam enveloping"], rows["point contact"]
    extent = f"road above {1e3 * ON_CLEAT_M:g} mm over (mm)"

    def pair(column: str, digits: int = 2) -> str:
        return f"{g(env[column], digits)} enveloped against {g(point[column], digits)}"

    return f"""Over the {g(env["cleat height (mm)"])} mm x {g(env["cleat length (mm)"])} mm cleat
at {g(env["speed (km/h)"])} km/h (cleat table and figure, the front-left wheel), the point contact
reads the cleat itself ({g(point["peak road under the tire (mm)"])} mm high for
{g(point[extent])} mm of travel above {1e3 * ON_CLEAT_M:g} mm), the tandem-cam tire an effective
road {g(env["peak road under the tire (mm)"], 3)} mm high over {g(env[extent])} mm. The peak tire
load is {pair("peak tire load (N)", 3)} N (static {g(env["static tire load (N)"], 3)} N), the
wheel centre's vertical acceleration peaks at {pair("peak |wheel-centre vertical acc| (m/s^2)")}
m/s^2 and its rise at {pair("peak wheel-centre rise (mm)")} mm: the point contact's short cleat
is an impulse that the wheel's mass filters, the enveloped one a longer bump that lifts the wheel
more, so that its load then falls to {pair("min tire load (N)", 3)} N."""


def _notes_lane_change(t, g) -> str:
    rows = t["lane_change"]
    clearance = "smallest clearance to the lane limits (m)"

    def case(r: dict) -> str:
        ended = "through the track" if r["through the track"] == "yes" else "not through the track"
        stopped = "" if r["run"] == "ok" else f", the run stopped at {g(r['run ends at (s)'])} s"
        cones = "clear of the cones by" if r[clearance] > 0 else "into the cones by"
        return (f"{r['controller']}: {ended}{stopped}, {cones} {g(abs(r[clearance]))} m, roll up "
                f"to {g(r['max |roll| (deg)'])} deg, least tire load "
                f"{g(r['min tire load (N)'], 3)} N, actuator force up to "
                f"{g(r['max |actuator force| (N)'], 3)} N")  # fmt: skip

    return f"""Through the ISO 3888-2 double lane change at {g(rows[0]["speed (km/h)"])} km/h on a
flat road (lane_change table; the figure draws the CG's path and the cones):
{"; ".join(case(r) for r in rows)}.{_notes_lqr_roll(t, g) if "lqr_roll" in t else ""}"""


def _notes_lqr_roll(t, g) -> str:
    axles = {r["axle"]: r for r in t["lqr_roll"]}
    added, share = "added by the LQR's roll feedback (N m/rad)", "added (% of the suspension's)"
    suspension = "suspension roll stiffness (N m/rad)"

    def each(axle: str) -> str:
        r = axles[axle]
        return f"{g(r[added] / 1e3)} kN m/rad {axle} against {g(r[suspension] / 1e3)}"

    roll = {r["controller"]: r["max |roll| (deg)"] for r in t["lane_change"]}
    return f""" The LQR is designed for ride on the four-post rig (its cost weighs the body's
accelerations, travel, tire loads and forces, not the roll angle, and the rig has no lateral
acceleration): its roll feedback softens the roll mode. With every other state at rest its
forces per rad of roll put {each("front")} and {each("rear")} of the suspension's on the body
(lqr_roll table), {g(axles["car"][share])} % of the suspension's roll stiffness in all, so the
body rolls {g(roll["LQR"] / roll["passive"])} times as far as the passive car's in the lane
change. A controller for road driving needs a weight on the roll angle."""
