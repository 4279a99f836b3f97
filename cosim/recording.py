"""``recording.rrd``: a run's signals and 3D scene as a rerun recording, and reading it back.

Conventions: positions are in the MuJoCo world frame (x forward, y left, z up, metres);
quaternions in ``Scene``, ``RunData`` and this module's arguments are MuJoCo's ``w, x, y, z``
(converted to rerun's ``x, y, z, w`` on logging). The one timeline is ``sim_time``, a duration
built from whole nanoseconds (``round(t * 1e9)``), so a sample's time survives the round trip to
the nanosecond.

Entity layout, per root (``passive``, ``fuzzy``, ... : several runs overlay in one file):

- ``/<root>/signals``: every Parquet column at every row, in one chunk per ``log_rows`` call:
  one ``SIGNALS`` struct per row with a float64 field per column, named like it (one shared
  time and row id per row: a signal costs its 8 bytes a sample, where an entity of its own
  would add about 14 more);
- ``/<root>/scene/bodies/<body>``: the body's world pose as ``Transform3D`` columns at the scene
  rows (``RunData.scene_stride``: the display rate), with its shapes as static children
  ``/<root>/scene/bodies/<body>/<shape>``;
- ``/<root>/scene/road``: the road strip (static); ``/<root>/scene/forces/<name>``: force arrows
  at the scene rows (``ARROW_COLORS``).
- ``/<root>/scene/chase_camera``: with ``RunData.follow`` (a car on the road), a pinhole camera
  at the scene rows that keeps the car in view (``chase_camera_poses``); the 3D view looks
  through it (rerun's eye follows an entity only by its own shapes' bounds, which a body's
  transform does not have).

Everything time-varying goes in with column sends (``send_columns``), never one ``log`` per
step; ``log_static`` and ``log_rows`` are what a live stream sends too. The file carries a
default blueprint (``blueprint``): the 3D view, its eye framing the car (``eye_for``) or the
chase camera, beside
one time-series panel per quantity and unit (``PANELS``), each line a ``SeriesLines``
visualizer reading its column's field of the struct, each panel overlaying every root.
"""

from __future__ import annotations

import os
import re
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import ComponentSourceKind, VisualizerComponentMapping
from rerun.chunk import RrdReader

from controllers.base import corner_signal
from cosim.signals import signal_unit

TIMELINE = "sim_time"
SCALARS = "Scalars:scalars"
SIGNALS_ARCHETYPE, SIGNALS_FIELD = "cosim.Signals", "values"
SIGNALS = f"{SIGNALS_ARCHETYPE}:{SIGNALS_FIELD}"  # the signals' component
#: line colours of a panel's series, in turn (tab10)
PALETTE = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)  # fmt: skip

#: the time-series panels in layout order: (column prefix, quantity); a column is in the first
#: row whose prefix it equals or extends by ``_...`` (so ``heave_acc`` before ``heave``), and its
#: panel is the quantity in the column's unit (``cosim.signals``), one panel per quantity and
#: unit. Actuator demand and force share one panel per corner (``act_demand_fl`` beside
#: ``act_force_fl``); the controllers' monitors are at the end.
PANELS = (
    ("heave_acc", "body accelerations"),
    ("seat_acc", "body accelerations"),
    ("pitch_acc", "body angular accelerations"),
    ("roll_acc", "body angular accelerations"),
    ("heave_vel", "body velocities"),
    ("seat_vel", "body velocities"),
    ("body_vel", "body velocities"),
    ("pitch_rate", "body rates"),
    ("roll_rate", "body rates"),
    ("heave", "body displacements"),
    ("seat_travel", "suspension travel"),
    ("seat_susp_vel", "suspension velocities"),
    ("seat", "body displacements"),
    ("pitch", "body angles"),
    ("roll", "body angles"),
    ("susp_travel", "suspension travel"),
    ("susp_vel", "suspension velocities"),
    ("strut_vel", "suspension velocities"),
    ("wheel_vel", "wheel velocities"),
    ("wheel", "wheel displacements"),
    ("tire_load", "tire loads"),
    ("road", "road"),
    ("act_demand", "actuator demand vs force"),
    ("act_force", "actuator demand vs force"),
    ("valve", "valve voltages"),
    ("x", "position on the road"),
    ("y", "position on the road"),
    ("yaw", "heading"),
    ("steer_angle", "steering-wheel angle"),
    ("fuzzy_heave_force", "controller forces"),
    ("fuzzy_pitch_moment", "controller moments"),
    ("lqr_schedule", "controller schedule"),
    ("smc_s_pitch", "sliding surfaces, angular"),
    ("smc_s_roll", "sliding surfaces, angular"),
    ("smc_s", "sliding surfaces"),
)
_PER_CORNER = ("act_demand", "act_force")  # one panel per corner: the suffix names it
#: force arrows' colours by name prefix (``RunData.arrows``): tire loads green, actuators orange
ARROW_COLORS = (("tire_load", (40, 170, 60)), ("act_force", (240, 120, 20)))
ARROW_RADIUS_M = 0.015  # the arrows' shaft radius

ShapeKind = Literal["box", "capsule", "sphere", "ellipsoid", "cylinder"]


@dataclass(frozen=True)
class Shape:
    """One primitive in its body's frame; ``size`` follows MuJoCo's ``geom_size``.

    box, ellipsoid: half-sizes (x, y, z); capsule, cylinder: (radius, half-length of the
    cylindrical part along local z); sphere: (radius,). ``quat`` is w, x, y, z; ``rgba`` in 0..1.
    """

    name: str
    kind: ShapeKind
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)


@dataclass(frozen=True)
class Body:
    """A rigid body: ``name`` is its entity-path part, ``shapes`` are in its frame."""

    name: str
    shapes: tuple[Shape, ...]


@dataclass(frozen=True)
class Scene:
    bodies: tuple[Body, ...]


@dataclass
class RunData:
    """One root of a recording.

    ``columns``: the ``timeseries.parquet`` columns, ``time`` (s, uniform) included.
    ``body_poses``: body name -> (positions (n, 3), quaternions (n, 4) w, x, y, z), world frame,
    at ``time``. ``road``: ``(x (n,), y (m,), z (m, n))``, the road height ``z[j, i]`` at forward
    position ``x[i]`` on the lateral line ``y[j]`` (world frame). ``arrows``: name -> (origins
    (n, 3), vectors (n, 3)) in metres (the caller scales forces to lengths).
    ``controller_columns``: the controller's monitor columns (``signal_group``).
    ``scene_stride``: the 3D scene is at every ``scene_stride``-th row (rows ``0, s, 2 s, ...``,
    the display rate): ``body_poses`` and ``arrows`` hold one row per scene row, at
    ``scene_time``; the signals are at every row. ``follow``: a body of ``body_poses`` that the
    3D view's chase camera (``CHASE_CAMERA``) follows (a car driving a road), or None.
    """

    columns: dict[str, np.ndarray]
    scene: Scene | None = None
    body_poses: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    road: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    arrows: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    controller_columns: tuple[str, ...] = ()
    scene_stride: int = 1
    follow: str | None = None

    @property
    def time(self) -> np.ndarray:
        return np.asarray(self.columns["time"], dtype=float)

    @property
    def scene_time(self) -> np.ndarray:
        """The times of the scene rows (s)."""
        return self.time[:: self.scene_stride]


# -- scene descriptions ---------------------------------------------------------------------
_MJ_SHAPE_KINDS = {
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_BOX: "box",
}
_MJ_SIZE_LEN = {"sphere": 1, "capsule": 2, "cylinder": 2, "ellipsoid": 3, "box": 3}
_MJ_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)  # a geom rgba other than this overrides its material


def mujoco_body_names(model) -> list[str]:
    """Entity-path names of a ``mujoco.MjModel``'s bodies by id (``body<id>`` when unnamed)."""
    return [_path_part(model.body(i).name or f"body{i}") for i in range(model.nbody)]


def scene_from_mujoco(model) -> Scene:
    """Every visible primitive geom of a compiled ``mujoco.MjModel``, attached to its body.

    Visible: group 0-2 and alpha > 0, colour as MuJoCo draws it (the geom's rgba, or its
    material's while the geom rgba is the default). Planes (the world floor), height fields,
    meshes and SDFs are left out. Poses are ``geom_pos``/``geom_quat`` (the geom in its body's
    frame); shapes on the world body are at fixed world poses.
    """
    names = mujoco_body_names(model)
    shapes: dict[int, list[Shape]] = defaultdict(list)
    for g in range(model.ngeom):
        kind = _MJ_SHAPE_KINDS.get(int(model.geom_type[g]))
        mat = int(model.geom_matid[g])
        rgba = model.geom_rgba[g]
        if mat >= 0 and np.allclose(rgba, _MJ_DEFAULT_RGBA):
            rgba = model.mat_rgba[mat]
        if kind is None or not 0 <= model.geom_group[g] <= 2 or rgba[3] <= 0.0:
            continue
        shapes[int(model.geom_bodyid[g])].append(
            Shape(
                name=_path_part(model.geom(g).name or f"geom{g}"),
                kind=kind,
                size=tuple(float(s) for s in model.geom_size[g][: _MJ_SIZE_LEN[kind]]),
                pos=tuple(float(v) for v in model.geom_pos[g]),
                quat=tuple(float(v) for v in model.geom_quat[g]),
                rgba=tuple(float(v) for v in rgba),
            )
        )
    return Scene(tuple(Body(names[b], tuple(s)) for b, s in sorted(shapes.items())))


# lumped-model drawing proportions (visual only; as in the lumped MJCF's drawing)
WHEEL_RADIUS_M = 0.3
BODY_HEIGHT_M = 0.55  # CG height at rest
_WHEEL_HALF_WIDTH_M = 0.1
_BODY_HALF_HEIGHT_M = 0.15
_BODY_OVERHANG_M = 0.5
_BODY_MIN_HALF_WIDTH_M = 0.4
_SEAT_HALF_SIZE_M = (0.25, 0.25, 0.05)
_SEAT_HEIGHT_M = 0.35  # seat above the CG at rest
_WHEEL_AXLE_QUAT = (np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0)  # cylinder axis z -> y
_BLUE, _DARK, _GREY = (0.3, 0.4, 0.6, 0.6), (0.1, 0.1, 0.1, 1.0), (0.7, 0.7, 0.7, 1.0)
#: the centre-of-mass marker of a sprung body, at its body's origin (``pos`` moves it)
CG_MARKER = Shape("cg", "sphere", (0.06,), rgba=(1.0, 0.85, 0.0, 1.0))


def lumped_scene(
    corners: tuple[str, ...],
    corner_x: tuple[float, ...],
    corner_y: tuple[float, ...],
    has_seat: bool,
) -> Scene:
    """A lumped car: a ``body`` box centred on the CG (``CG_MARKER`` there), a ``wheel_<c>``
    cylinder per corner (axle along y) and a ``seat`` box, each centred on its body frame;
    ``lumped_body_poses`` places them.
    Corner positions are from the CG (x forward, y left), as ``LumpedModel`` has them; the body
    box spans the corners plus an overhang. Proportions are visual only.
    """
    half_x = max(abs(x) for x in corner_x) + _BODY_OVERHANG_M
    half_y = max(max(abs(y) for y in corner_y), _BODY_MIN_HALF_WIDTH_M)
    bodies = [
        Body(
            "body",
            (Shape("box", "box", (half_x, half_y, _BODY_HALF_HEIGHT_M), rgba=_BLUE), CG_MARKER),
        ),
    ]
    wheel = Shape(
        "tire", "cylinder", (WHEEL_RADIUS_M, _WHEEL_HALF_WIDTH_M), quat=_WHEEL_AXLE_QUAT, rgba=_DARK
    )
    bodies += [Body(corner_signal("wheel", c), (wheel,)) for c in corners]
    if has_seat:
        bodies.append(Body("seat", (Shape("box", "box", _SEAT_HALF_SIZE_M, rgba=_GREY),)))
    return Scene(tuple(bodies))


def lumped_body_poses(
    columns: dict[str, np.ndarray],
    corners: tuple[str, ...],
    corner_x: tuple[float, ...],
    corner_y: tuple[float, ...],
    has_seat: bool,
    *,
    body_height: float = BODY_HEIGHT_M,
    seat_xy: tuple[float, float] = (0.0, 0.0),
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World poses of ``lumped_scene``'s bodies from the twin's ``heave``, ``pitch`` (about +y,
    nose down), ``roll`` (about +x, right side down), ``wheel_<c>`` and ``seat`` columns
    (deviations from static; a missing column is zero). At rest the body is at (0, 0,
    ``body_height``), wheel c at (x_c, y_c, wheel radius), the seat 0.35 m above the body at
    ``seat_xy``. Body rotation is pitch then roll (intrinsic); wheels and seat do not rotate."""
    n = len(columns["time"])

    def col(name: str) -> np.ndarray:
        return np.asarray(columns.get(name, np.zeros(n)), dtype=float)

    identity = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    cp, sp = np.cos(col("pitch") / 2), np.sin(col("pitch") / 2)
    cr, sr = np.cos(col("roll") / 2), np.sin(col("roll") / 2)
    body_quat = np.column_stack([cp * cr, cp * sr, sp * cr, -sp * sr])  # q_y(pitch) * q_x(roll)
    zeros = np.zeros(n)
    poses = {"body": (np.column_stack([zeros, zeros, body_height + col("heave")]), body_quat)}
    for c, x, y in zip(corners, corner_x, corner_y, strict=True):
        wheel = corner_signal("wheel", c)
        z = WHEEL_RADIUS_M + col(wheel)
        poses[wheel] = (np.column_stack([np.full(n, x), np.full(n, y), z]), identity)
    if has_seat:
        z = body_height + _SEAT_HEIGHT_M + col("seat")
        poses["seat"] = (
            np.column_stack([np.full(n, seat_xy[0]), np.full(n, seat_xy[1]), z]),
            identity,
        )
    return poses


# -- writing --------------------------------------------------------------------------------
def signal_panel(column: str, controller_columns: tuple[str, ...] = ()) -> tuple[str, str]:
    """The time-series panel of a Parquet column, ``(title, unit)``: the first ``PANELS`` match
    (``actuator demand vs force fl (N)`` per corner; a monitor named like a plant signal, e.g. an
    outer loop's ``act_demand_fl``, sits beside that signal); else ``controller internals`` for
    the controller's other monitors and ``other`` for the rest, unit unknown (``""``)."""
    return _panel(column, controller_columns)[1:]


def _panel(column: str, controller_columns: tuple[str, ...]) -> tuple[int, str, str]:
    """``(rank, title, unit)``: the rank orders the panels (``PANELS`` row, unknown ones last)."""
    for rank, (prefix, quantity) in enumerate(PANELS):
        if column == prefix or column.startswith(prefix + "_"):
            corner = column.removeprefix(prefix).lstrip("_") if prefix in _PER_CORNER else ""
            title = f"{quantity} {corner}" if corner else quantity
            unit = signal_unit(column) or ""
            return rank, f"{title} ({unit})" if unit else title, unit
    if column in controller_columns:
        return len(PANELS), "controller internals", ""
    return len(PANELS) + 1, "other", ""


def signal_entity(root: str) -> str:
    """The entity of a root's signals: one row per sample, its ``SIGNALS`` component a struct
    with one float64 field per column (``RunData.columns`` but ``time``, named like them)."""
    return f"/{root}/signals"


def write_recording(
    path: str | Path,
    *,
    app_id: str,
    roots: dict[str, RunData],
    blueprint_title: str = "cosim",
) -> None:
    """Write ``roots`` (root name -> run) to ``path`` (atomically: a temporary file is renamed).

    ``blueprint_title`` names the recording and its 3D view; the first root's ``follow`` body,
    if any, is followed by the 3D view's chase camera.
    Root names and column names must be plain entity-path parts (letters, digits, ``_.-``).
    Uses its own ``RecordingStream``, so recordings written in turn in a process do not mix.
    """
    _validate(roots)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    rec = rr.RecordingStream(app_id, send_properties=False)
    rec.save(tmp, default_blueprint=blueprint(roots, blueprint_title))
    rec.send_recording_name(blueprint_title)
    for root, run in roots.items():
        log_static(rec, root, run)
        log_rows(rec, root, run, 0, len(run.time))
    rec.flush()
    rec.disconnect()
    os.replace(tmp, path)


def log_static(rec: rr.RecordingStream, root: str, run: RunData) -> None:
    """Everything static of ``root``: the world's axes (z up), the bodies' shapes, the arrows'
    colours and the road (the series' names and colours are the blueprint's)."""
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    scene = f"/{root}/scene"
    for body in run.scene.bodies if run.scene else ():
        for shape in body.shapes:
            entity = f"{scene}/bodies/{_path_part(body.name)}/{_path_part(shape.name)}"
            rec.log(entity, _archetype(shape), static=True)
    for name in run.arrows:
        color = next((c for p, c in ARROW_COLORS if name.startswith(p)), None)
        if color:
            entity = f"{scene}/forces/{_path_part(name)}"
            rec.log(
                entity, rr.Arrows3D.from_fields(colors=[color], radii=[ARROW_RADIUS_M]), static=True
            )
    if run.road is not None:
        _log_road(rec, f"{scene}/road", *run.road)
    if run.follow:
        rec.log(
            f"{scene}/{CHASE_CAMERA}",
            rr.Pinhole(
                fov_y=np.radians(CHASE_FOV_Y_DEG),
                aspect_ratio=CHASE_ASPECT,
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.1,
            ),
            static=True,
        )


def log_rows(rec: rr.RecordingStream, root: str, run: RunData, start: int, stop: int) -> None:
    """The time-varying rows ``[start, stop)`` of ``run``: every signal at each row (one chunk:
    the columns share its time and row ids, so a signal costs its 8 bytes a sample), the body
    poses and force arrows at the scene rows among them (row index a multiple of
    ``run.scene_stride``), so consecutive ranges log exactly what one range over all rows does.
    """
    time = run.time
    columns = {c: v[start:stop] for c, v in run.columns.items() if c != "time"}
    if stop > start and columns:
        values = pa.StructArray.from_arrays(
            [pa.array(np.asarray(v, dtype=np.float64)) for v in columns.values()],
            names=list(columns),
        )
        rec.send_columns(
            signal_entity(root),
            [rr.TimeColumn(TIMELINE, duration=_nanoseconds(time[start:stop]))],
            rr.DynamicArchetype.columns(
                archetype=SIGNALS_ARCHETYPE, components={SIGNALS_FIELD: values}
            ),
        )
    stride = run.scene_stride
    first, last = -(-start // stride), -(-stop // stride)  # the scene rows k * stride in range
    if first >= last:
        return
    times = [
        rr.TimeColumn(
            TIMELINE, duration=_nanoseconds(time[first * stride : last * stride : stride])
        )
    ]
    scene = f"/{root}/scene"
    for name, (pos, quat) in run.body_poses.items():
        rec.send_columns(
            f"{scene}/bodies/{_path_part(name)}",
            times,
            rr.Transform3D.columns(
                translation=pos[first:last], quaternion=_xyzw(np.asarray(quat[first:last]))
            ),
        )
    for name, (origins, vectors) in run.arrows.items():
        rec.send_columns(
            f"{scene}/forces/{_path_part(name)}",
            times,
            rr.Arrows3D.columns(origins=origins[first:last], vectors=vectors[first:last]),
        )
    if run.follow:
        position, rotation = chase_camera_poses(run)
        rec.send_columns(
            f"{scene}/{CHASE_CAMERA}",
            times,
            rr.Transform3D.columns(translation=position[first:last], mat3x3=rotation[first:last]),
        )


def _log_road(rec: rr.RecordingStream, entity: str, x, y, z) -> None:
    x, y, z = np.asarray(x, float), np.asarray(y, float), np.atleast_2d(np.asarray(z, float))
    m, n = z.shape
    vertices = np.stack(
        [np.broadcast_to(x, (m, n)), np.broadcast_to(y[:, None], (m, n)), z], axis=-1
    )
    rec.log(f"{entity}/tracks", rr.LineStrips3D(vertices, colors=(90, 90, 90)), static=True)
    if m >= 2:  # a surface between neighbouring lines: two triangles per cell
        idx = np.arange(m * n).reshape(m, n)
        a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
        triangles = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).reshape(
            -1, 3
        )
        rec.log(
            f"{entity}/surface",
            rr.Mesh3D(
                vertex_positions=vertices.reshape(-1, 3),
                triangle_indices=triangles,
                albedo_factor=(150, 150, 150, 255),
            ),
            static=True,
        )


def _archetype(shape: Shape):
    """The rerun primitive of ``shape``, solid (translucent by its alpha)."""
    color = tuple(int(round(255 * c)) for c in shape.rgba)
    quat = rr.Quaternion(xyzw=_xyzw(np.asarray(shape.quat)))
    pos = np.asarray(shape.pos, dtype=float)
    common = {"quaternions": [quat], "colors": [color], "fill_mode": rr.components.FillMode.Solid}
    if shape.kind in ("box", "ellipsoid", "sphere"):
        half = shape.size * 3 if shape.kind == "sphere" else shape.size  # (r,) -> (r, r, r)
        cls = rr.Boxes3D if shape.kind == "box" else rr.Ellipsoids3D
        return cls(half_sizes=[half], centers=[pos], **common)
    radius, half_length = shape.size
    if shape.kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * half_length], radii=[radius], centers=[pos], **common)
    # rerun's capsule runs from its translation along +z; MuJoCo's is centred on pos
    start = pos - _rotate(shape.quat, (0.0, 0.0, half_length))
    return rr.Capsules3D(lengths=[2 * half_length], radii=[radius], translations=[start], **common)


def blueprint(roots: dict[str, RunData], title: str = "cosim") -> rrb.Blueprint:
    """The default layout: the 3D view (when any root has 3D content) beside one time-series
    panel per quantity and unit (``signal_panel``), each overlaying every root that has it.

    The 3D view's eye looks at the car from the front left, above (``eye_for``: the bounding
    box of every root's shapes at its first scene row); when the first root has a ``follow``
    body, the view looks through its chase camera (``chase_camera_poses``) instead."""
    panels: dict[str, dict[str, list[str]]] = defaultdict(dict)  # title -> root -> columns
    rank: dict[str, tuple[int, str]] = {}
    for root, run in roots.items():
        for column in run.columns:
            if column != "time":
                r, panel, _ = _panel(column, run.controller_columns)
                rank[panel] = min(rank.get(panel, (r, panel)), (r, panel))
                panels[panel].setdefault(root, []).append(column)
    views = []
    for panel in sorted(panels, key=rank.__getitem__):
        overrides, n = {}, 0
        for root, columns in panels[panel].items():
            lines = []
            for column in columns:
                name = f"{column} [{root}]" if len(roots) > 1 else column
                lines.append(_series(column, name, PALETTE[n % len(PALETTE)]))
                n += 1
            overrides[signal_entity(root)] = lines
        contents = [f"+ {signal_entity(root)}" for root in panels[panel]]
        views.append(
            rrb.TimeSeriesView(name=panel, origin="/", contents=contents, overrides=overrides)
        )
    layout = rrb.Grid(*views, grid_columns=1 if len(views) <= 3 else 2 if len(views) <= 8 else 3)
    in_3d = [r for r, run in roots.items() if run.scene or run.body_poses or run.arrows or run.road]
    if in_3d:
        first, first_run = next(iter(roots.items()))
        eye = eye_for([roots[r] for r in in_3d])
        controls = None
        if first_run.follow and eye:
            controls = rrb.EyeControls3D(tracking_entity=f"/{first}/scene/{CHASE_CAMERA}")
        elif eye:
            position, target = eye
            controls = rrb.EyeControls3D(
                position=position, look_target=target, eye_up=(0.0, 0.0, 1.0)
            )
        scene = rrb.Spatial3DView(
            name=title,
            origin="/",
            contents=[f"+ /{root}/scene/**" for root in in_3d],
            eye_controls=controls,
        )
        layout = rrb.Horizontal(scene, layout, column_shares=[2, 3])
    return rrb.Blueprint(layout, rrb.TimePanel(timeline=TIMELINE))


def _series(column: str, name: str, color) -> rrb.Visualizer:
    """A line of ``column`` (its field of the ``SIGNALS`` struct) named ``name``."""
    source = VisualizerComponentMapping(
        target=SCALARS,
        source_kind=ComponentSourceKind.SourceComponent,
        source_component=SIGNALS,
        selector=f".{column}",
    )
    return rr.SeriesLines(names=name, colors=[color]).visualizer(mappings=[source])


#: the eye's direction from the car's centre (front left, above: a 3/4 front view) and the
#: half-angle the car's bounding sphere fills at most: rerun's 3D eye has a 55 deg vertical field
#: of view, and the 3D view beside the panels is about 0.55 as wide as it is tall, so its
#: horizontal half-angle is atan(0.55 tan 27.5 deg) = 16 deg
EYE_DIRECTION = (1.0, 0.8, 0.55)
EYE_HALF_ANGLE_DEG = 14.0


def eye_for(runs: list[RunData]) -> tuple[np.ndarray, np.ndarray] | None:
    """``(position, look_target)`` of an eye that frames every shape of ``runs`` at their first
    scene row: it looks at the centre of their bounding box along ``EYE_DIRECTION`` from a
    distance at which the box's bounding sphere spans ``EYE_HALF_ANGLE_DEG`` (None when no
    shape is posed)."""
    boxes = [b for run in runs if (b := scene_bounds(run)) is not None]
    if not boxes:
        return None
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    direction = np.asarray(EYE_DIRECTION) / np.linalg.norm(EYE_DIRECTION)
    distance = radius / np.sin(np.radians(EYE_HALF_ANGLE_DEG))
    return centre + distance * direction, centre


#: the chase camera's entity below ``/<root>/scene``, its vertical field of view and aspect
#: ratio (width / height; the 3D view beside the panels is about as wide as tall)
CHASE_CAMERA = "chase_camera"
CHASE_FOV_Y_DEG = 50.0
CHASE_ASPECT = 0.9


def chase_camera_poses(run: RunData) -> tuple[np.ndarray, np.ndarray]:
    """The chase camera of ``run`` at its scene rows: world positions ``(k, 3)`` and rotations
    ``(k, 3, 3)`` (columns: the camera's right, down and forward axes in the world frame, rerun's
    RDF). At the first row it is ``eye_for``'s eye; it then moves with the ``follow`` body's
    horizontal position and keeps its height and direction, so the car's pitch, roll and bounce
    show against the road while the car stays in view."""
    eye, target = eye_for([run])
    body = run.body_poses[run.follow][0]
    position = eye + (body - body[0]) * np.array([1.0, 1.0, 0.0])
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    rotation = np.column_stack([right, np.cross(forward, right), forward])
    return position, np.broadcast_to(rotation, (len(position), 3, 3))


def scene_bounds(run: RunData, row: int = 0) -> tuple[np.ndarray, np.ndarray] | None:
    """The world-frame bounding box ``(lo, hi)`` of the posed bodies' shapes at scene row
    ``row`` (each shape's own box turned into the world frame), None without posed shapes."""
    lo, hi = [], []
    for body in run.scene.bodies if run.scene else ():
        if body.name not in run.body_poses:
            continue
        pos, quat = run.body_poses[body.name]
        for shape in body.shapes:
            centre = pos[row] + _rotate(quat[row], shape.pos)
            turn = _matrix(_multiply(quat[row], shape.quat))
            reach = np.abs(turn) @ _half_extent(shape)
            lo.append(centre - reach)
            hi.append(centre + reach)
    if not lo:
        return None
    return np.min(lo, axis=0), np.max(hi, axis=0)


def _half_extent(shape: Shape) -> np.ndarray:
    """The half-sizes of the box around ``shape`` in its own frame."""
    if shape.kind in ("box", "ellipsoid"):
        return np.asarray(shape.size, dtype=float)
    if shape.kind == "sphere":
        return np.full(3, shape.size[0])
    radius, half_length = shape.size
    return np.array([radius, radius, half_length + (radius if shape.kind == "capsule" else 0.0)])


def _multiply(p, q) -> np.ndarray:
    """The quaternion product ``p q`` (w, x, y, z)."""
    pw, pv, qw, qv = p[0], np.asarray(p[1:]), q[0], np.asarray(q[1:])
    return np.concatenate([[pw * qw - pv @ qv], pw * qv + qw * pv + np.cross(pv, qv)])


def _matrix(quat_wxyz) -> np.ndarray:
    """The rotation matrix of a unit quaternion (w, x, y, z)."""
    return np.column_stack([_rotate(quat_wxyz, axis) for axis in np.eye(3)])


def _nanoseconds(time_s) -> np.ndarray:
    return np.round(np.asarray(time_s, dtype=float) * 1e9).astype("timedelta64[ns]")


def _xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    return quat_wxyz[..., [1, 2, 3, 0]]


def _rotate(quat_wxyz, v) -> np.ndarray:
    w, u = quat_wxyz[0], np.asarray(quat_wxyz[1:], dtype=float)
    v = np.asarray(v, dtype=float)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _validate(roots: dict[str, RunData]) -> None:
    """Refuse bad input before the file is opened, so no partial recording is left behind."""
    if not roots:
        raise ValueError("write_recording needs at least one root")
    for root, run in roots.items():
        for name in (root, *run.columns):
            if _path_part(name) != name:
                raise ValueError(f"{name!r} is not a plain entity-path part")
        n = len(run.scene_time)
        arrays = {"body_poses": run.body_poses, "arrows": run.arrows}
        for field_name, entries in arrays.items():
            for key, pair in entries.items():
                for a in pair:
                    if len(a) != n:
                        message = f"has {len(a)} rows, the run has {n} scene rows"
                        raise ValueError(f"{root}: {field_name}[{key!r}] {message}")


def _path_part(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", name)


# -- reading back ---------------------------------------------------------------------------
def read_recording_series(
    path: str | Path, component: str = SCALARS
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every ``sim_time`` series of ``component`` in the file: entity path -> (time (s), values).

    Values are ``(n,)`` for one number per row (``Scalars:scalars``), else ``(n, k)`` (e.g.
    ``Transform3D:translation``, ``(n, 3)``). Chunks of one entity are joined and sorted by time.
    """
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        if chunk.is_static or TIMELINE not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        values = batch.column(component)
        valid = values.is_valid().to_numpy(zero_copy_only=False)
        ns = batch.column(TIMELINE).cast(pa.int64()).to_numpy()[valid]
        parts[chunk.entity_path].append((ns, _rows(values.filter(valid))))
    series = {}
    for entity, pieces in parts.items():
        ns = np.concatenate([p[0] for p in pieces])
        values = np.concatenate([p[1] for p in pieces])
        order = np.argsort(ns, kind="stable")
        series[entity] = (ns[order] / 1e9, values[order])
    return series


def read_recording_signals(path: str | Path) -> dict[str, dict[str, tuple]]:
    """Every root's signals in the file: root -> column -> (time (s), values (n,)), chunks of
    one root joined and sorted by time."""
    parts: dict[str, list[tuple[np.ndarray, dict[str, np.ndarray]]]] = defaultdict(list)
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        if chunk.is_static or SIGNALS not in batch.schema.names:
            continue
        rows = batch.column(SIGNALS).flatten()  # one struct per row
        ns = batch.column(TIMELINE).cast(pa.int64()).to_numpy()
        fields = {f.name: rows.field(f.name).to_numpy() for f in rows.type}
        parts[chunk.entity_path.strip("/").split("/")[0]].append((ns, fields))
    signals = {}
    for root, pieces in parts.items():
        ns = np.concatenate([p[0] for p in pieces])
        order = np.argsort(ns, kind="stable")
        signals[root] = {
            name: (ns[order] / 1e9, np.concatenate([p[1][name] for p in pieces])[order])
            for name in pieces[0][1]
        }
    return signals


def recording_components(path: str | Path) -> dict[str, set[str]]:
    """Entity path -> the components logged there (static or not), e.g. ``Boxes3D:half_sizes``."""
    found: dict[str, set[str]] = defaultdict(set)
    for chunk in RrdReader(path).stream():
        names = chunk.to_record_batch().schema.names
        found[chunk.entity_path].update(n for n in names if ":" in n)
    return dict(found)


def recording_has_blueprint(path: str | Path) -> bool:
    return bool(RrdReader(path).blueprints())


def _rows(values: pa.Array) -> np.ndarray:
    n = len(values)
    while pa.types.is_list(values.type) or pa.types.is_fixed_size_list(values.type):
        values = values.flatten()
    flat = values.to_numpy(zero_copy_only=False)
    return flat if len(flat) == n else flat.reshape(n, -1)
