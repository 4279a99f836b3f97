"""A run as a recording root: the 3D scene and poses of its plant and its timeseries.

MuJoCo plants give their own geoms and the body poses captured at the scene rows
(``MujocoPlant.capture_poses``, every ``display_stride`` exchanges); the linear engine is drawn
as the lumped car of ``cosim.recording.lumped_scene`` moved by the twin's states. The sprung body
is drawn on the ``chassis`` body as a translucent box over the wheels (``body_shapes``) with a
sphere at its centre of mass. Tire loads (static + dynamic) are vertical arrows from the contact
patches (``ARROW_OFFSET_M`` outboard of the wheel centre's plane, so the tire does not hide
them), actuator forces vertical arrows at the struts (the wheel tops of the lumped car), both
at one scale from the car: the mean static tire load draws ``ARROW_STATIC_LOAD_M``. In road mode
the road is drawn over the area the wheels cover (``_road_surface``).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from controllers.base import corner_signal
from cosim.display_rate import display_stride
from cosim.recording import (
    CG_MARKER,
    Body,
    RunData,
    Scene,
    Shape,
    lumped_body_poses,
    lumped_scene,
    mujoco_body_names,
    scene_from_mujoco,
)

ARROW_STATIC_LOAD_M = 0.4  # m of arrow for the mean static tire load
ARROW_OFFSET_M = 0.15  # m, tire-load arrows outboard of the wheel centres
ROAD_SPACING_M = 0.1  # m between the road's points along world x
ROAD_LINE_SPACING_M = 1.0  # m, the largest gap between the road's lines across it
ROAD_MARGIN_M = 2.0  # m of road beyond the wheels
_HULL_RGBA = (0.3, 0.45, 0.75, 0.35)
_TIRE_GEOMS = (int(mujoco.mjtGeom.mjGEOM_ELLIPSOID), int(mujoco.mjtGeom.mjGEOM_CYLINDER))


def body_shapes(model) -> tuple[Shape, ...]:
    """The sprung body's shapes in the ``chassis`` frame of a MuJoCo car, from its geometry in
    the reference configuration (``qpos0``): a ``hull`` box over the ``wheel_*`` bodies (from
    the rearmost to the foremost wheel centre plus a wheel radius each way, across the outer
    wheel centres, from the wheel centres' height up to as far above the centre of mass) and a
    ``cg`` sphere at the chassis's centre of mass (``body_ipos``). The wheel radius is the
    largest tire ``geom_size`` (ellipsoid or cylinder) on a wheel body."""
    names = mujoco_body_names(model)
    chassis = names.index("chassis")
    wheels = [i for i, name in enumerate(names) if name.startswith("wheel_")]
    cg = np.asarray(model.body_ipos[chassis], dtype=float)
    shapes = [dataclasses.replace(CG_MARKER, pos=tuple(map(float, cg)))]
    tires = [
        float(model.geom_size[g][0])
        for g in range(model.ngeom)
        if int(model.geom_bodyid[g]) in wheels and int(model.geom_type[g]) in _TIRE_GEOMS
    ]
    if tires:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        rotation = data.xmat[chassis].reshape(3, 3)
        local = (data.xpos[wheels] - data.xpos[chassis]) @ rotation  # in the chassis frame
        lo, hi = local.min(axis=0), local.max(axis=0)
        half = ((hi[0] - lo[0]) / 2 + max(tires), max(-lo[1], hi[1]), cg[2] - lo[2])
        centre = ((hi[0] + lo[0]) / 2, 0.0, cg[2])
        shapes.insert(
            0,
            Shape(
                "hull",
                "box",
                tuple(map(float, half)),
                pos=tuple(map(float, centre)),
                rgba=_HULL_RGBA,
            ),
        )
    return tuple(shapes)


def _mujoco_scene(plant, n_scene: int):
    """The plant's scene (``body_shapes`` added to its chassis) and the poses of its drawn
    bodies (a body without shapes, e.g. a hub, is left out: nothing shows where it is)."""
    names = mujoco_body_names(plant.model)
    scene = scene_from_mujoco(plant.model)
    if "chassis" in names:
        extra = body_shapes(plant.model)
        bodies = [
            Body(b.name, b.shapes + extra) if b.name == "chassis" else b for b in scene.bodies
        ]
        if "chassis" not in {b.name for b in scene.bodies}:
            bodies.append(Body("chassis", extra))
        scene = Scene(tuple(bodies))
    drawn = {b.name for b in scene.bodies}
    poses = {
        name: (plant.pose_positions[:n_scene, i], plant.pose_quaternions[:n_scene, i])
        for i, name in enumerate(names)
        if i > 0 and name in drawn  # the world body does not move
    }
    return scene, poses


def _lumped_scene(sim, scene_columns):
    ctx = sim.context
    poses = lumped_body_poses(
        scene_columns,
        sim.corners,
        ctx.corner_x,
        ctx.corner_y,
        ctx.has_seat,
        seat_xy=(ctx.seat_x, ctx.seat_y),
    )
    return lumped_scene(sim.corners, ctx.corner_x, ctx.corner_y, ctx.has_seat), poses


def arrow_scale(static_tire_load: dict[str, float]) -> float:
    """Metres of arrow per newton: the mean static tire load draws ``ARROW_STATIC_LOAD_M``."""
    return ARROW_STATIC_LOAD_M / float(np.mean(list(static_tire_load.values())))


def _wheel_radius(scene: Scene, wheel: str) -> float:
    shapes = [s for b in scene.bodies if b.name == wheel for s in b.shapes]
    return max((s.size[0] for s in shapes if s.kind in ("ellipsoid", "cylinder")), default=0.0)


def _force_arrows(sim, scene: Scene, scene_columns, poses) -> dict:
    """Tire-load arrows from the contact patches (``ARROW_OFFSET_M`` outboard; a wheel on the
    centre line counts as left), actuator-force arrows at the struts (``strut_rod_<c>`` bodies,
    else the top of the wheel), ``arrow_scale`` m/N, up when positive (a tire pressing on the
    road, an actuator pushing the body up)."""
    static = sim.plant.static_tire_load
    scale = arrow_scale(static)
    arrows = {}
    for c in sim.corners:
        wheel = poses.get(corner_signal("wheel", c))
        if wheel is None:
            continue
        centre = wheel[0]
        radius = _wheel_radius(scene, corner_signal("wheel", c))
        name = corner_signal("tire_load", c)
        if name in scene_columns:
            origin = centre.copy()
            origin[:, 2] -= radius
            origin[:, 1] += np.where(origin[:, 1] < 0.0, -1.0, 1.0) * ARROW_OFFSET_M  # outboard
            arrows[name] = (origin, _vertical((scene_columns[name] + static[c]) * scale))
        name = corner_signal("act_force", c)
        if name in scene_columns:
            strut = corner_signal("strut_rod", c)
            origin = poses[strut][0] if strut in poses else centre + [0.0, 0.0, radius]
            arrows[name] = (origin, _vertical(np.asarray(scene_columns[name]) * scale))
    return arrows


def _vertical(length: np.ndarray) -> np.ndarray:
    vectors = np.zeros((len(length), 3))
    vectors[:, 2] = length
    return vectors


def _road_surface(sim, poses: dict):
    """The road under the car in the multibody car's world frame, ``(x, y, z)`` as
    ``RunData.road``: over the area the wheel centres of ``poses`` cover, ``ROAD_MARGIN_M``
    beyond them, with lines across it at most ``ROAD_LINE_SPACING_M`` apart and on both tracks;
    without posed wheels, along world x under both tracks over the travelled distance. The road
    is a function of world x per track (distance s = x - the front axle's x at t = 0): across it
    the height runs linearly from the right track's to the left track's and keeps the outer
    track's beyond them; a path that leaves the x axis is on a flat road, where that is exact."""
    x0 = sim.plant.front_axle_x0
    left, right = sim.params.get("track_left"), -sim.params.get("track_right")
    wheels = [xyz[:, :2] for name, (xyz, _) in poses.items() if name.startswith("wheel_")]
    if wheels:
        points = np.concatenate(wheels)
        (x_lo, y_lo), (x_hi, y_hi) = points.min(axis=0), points.max(axis=0)
        lines = math.ceil((y_hi - y_lo + 2 * ROAD_MARGIN_M) / ROAD_LINE_SPACING_M) + 1
        y = np.linspace(y_lo - ROAD_MARGIN_M, y_hi + ROAD_MARGIN_M, lines)
        y = np.unique(np.concatenate([y, [right, left]]))
    else:
        x_lo, x_hi = x0 - sim.params.wheelbase, x0 + sim.inputs.distance[-1]
        y = np.array([right, left])
    x = np.arange(x_lo - ROAD_MARGIN_M, x_hi + ROAD_MARGIN_M, ROAD_SPACING_M)
    z_left, z_right = sim.road.height(x - x0, "left"), sim.road.height(x - x0, "right")
    across = np.clip((y - right) / (left - right), 0.0, 1.0)[:, None]
    return x, y, z_right + across * (z_left - z_right)


def run_data(sim, record, columns: dict[str, np.ndarray]) -> RunData:
    """The recording root of one finished (or stopped) run: its signals at every row, its 3D
    scene at every ``display_stride``-th row."""
    stride = display_stride(sim.scenario)
    scene_columns = {name: np.asarray(values)[::stride] for name, values in columns.items()}
    n_scene = len(scene_columns["time"])
    if hasattr(sim.plant, "pose_positions"):
        scene, poses = _mujoco_scene(sim.plant, n_scene)
    else:
        scene, poses = _lumped_scene(sim, scene_columns)
    road_mode = sim.scenario.vehicle.test_mode == "road"
    return RunData(
        columns=columns,
        scene=scene,
        body_poses=poses,
        road=_road_surface(sim, poses) if road_mode else None,
        arrows=_force_arrows(sim, scene, scene_columns, poses),
        controller_columns=tuple(record.monitor_names),
        scene_stride=stride,
        follow="chassis" if road_mode and "chassis" in poses else None,
    )
