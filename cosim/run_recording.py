"""A run as a rerun recording root: the 3D scene and poses of its plant and its timeseries.

MuJoCo plants give their own geoms and the body poses captured at every exchange
(``MujocoPlant.capture_poses``); the linear engine is drawn as the lumped car of
``cosim.recording.lumped_scene`` moved by the twin's states. Tire loads (static + dynamic) and,
on an active car, actuator forces are vertical arrows at the wheels, ``ARROW_M_PER_N`` metres per
newton. In road mode the road is drawn over the area the wheels cover (``_road_surface``).
"""

from __future__ import annotations

import math

import numpy as np

from controllers.base import corner_signal
from cosim.recording import (
    RunData,
    lumped_body_poses,
    lumped_scene,
    mujoco_body_names,
    scene_from_mujoco,
)

ARROW_M_PER_N = 1e-4  # 1 kN draws as 0.1 m
ROAD_SPACING_M = 0.1  # m between the road's points along world x
ROAD_LINE_SPACING_M = 1.0  # m, the largest gap between the road's lines across it
ROAD_MARGIN_M = 2.0  # m of road beyond the wheels


def _mujoco_scene(plant, n: int):
    names = mujoco_body_names(plant.model)
    poses = {
        name: (plant.pose_positions[:n, i], plant.pose_quaternions[:n, i])
        for i, name in enumerate(names)
        if i > 0  # the world body does not move
    }
    return scene_from_mujoco(plant.model), poses


def _lumped_scene(sim, columns):
    ctx = sim.context
    poses = lumped_body_poses(
        columns,
        sim.corners,
        ctx.corner_x,
        ctx.corner_y,
        ctx.has_seat,
        seat_xy=(ctx.seat_x, ctx.seat_y),
    )
    return lumped_scene(sim.corners, ctx.corner_x, ctx.corner_y, ctx.has_seat), poses


def _force_arrows(sim, columns, poses) -> dict:
    arrows = {}
    for c in sim.corners:
        wheel = poses.get(corner_signal("wheel", c))
        for base, offset in (("tire_load", sim.plant.static_tire_load[c]), ("act_force", 0.0)):
            name = corner_signal(base, c)
            if wheel is not None and name in columns:
                vector = np.zeros_like(wheel[0])
                vector[:, 2] = (columns[name] + offset) * ARROW_M_PER_N
                arrows[name] = (wheel[0], vector)
    return arrows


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
    """The recording root of one finished (or stopped) run."""
    if hasattr(sim.plant, "pose_positions"):
        scene, poses = _mujoco_scene(sim.plant, record.n)
    else:
        scene, poses = _lumped_scene(sim, columns)
    road_mode = sim.scenario.vehicle.test_mode == "road"
    return RunData(
        columns=columns,
        scene=scene,
        body_poses=poses,
        road=_road_surface(sim, poses) if road_mode else None,
        arrows=_force_arrows(sim, columns, poses),
        controller_columns=tuple(record.monitor_names),
    )
