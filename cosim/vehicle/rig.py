"""What the tires stand on: the four-post / seven-post rig, and in road mode the road patch
under each tire.

MJCF: per corner the mocap box ``pad_c`` (half sizes ``[multibody.solver] rig_pad_half_size``)
with the site ``pad_top_c`` at the centre of its top face (its z is the road height under the
tire); on the rig the wheels are chocked by ``equality joint`` locks ``chock_c`` and the tires'
horizontal forces keep the car in place (like a rig with fixed pads): the contact tire's
friction, or the Magic Formula tire's relaxed slips (``tire_force``).

With the Magic Formula tire (``tire_force``) the pads carry no contact (they show the road) and
both classes also write the road under each tire into the element's ``road`` array
(``tire_force.ROAD``) before each step: its height, its vertical rate (the rig's
``inputs.road_rate``) and its slope along x (the road's, 0 on the rig), from which the element
takes the deflection rate relative to the road.

Plant side (world frame, z up; pad heights are of the top face):

- ``PostRig``: pad c follows ``inputs.road[:, c]`` (rate ``inputs.road_rate[:, c]``); with
  nonzero profile moments it is a seven-post rig whose body loaders apply ``pitch_moment`` and
  ``roll_moment`` to the chassis (driving the road, the tire forces make them);
- ``RoadPads``: each physics step every pad is moved under its tire to ``road.height`` at the
  contact point and tilted to ``road.slope`` (about +y, a rising road pitches the pad nose up),
  the road sampled once on a ``ROAD_GRID_M`` grid and read linearly. With
  ``[multibody.tire.enveloping] model = "tandem"`` (``tire_envelopes``) each tire reads instead
  the effective road height and slope of the tandem-cam model (``enveloping``), computed once
  (on a finer grid, ``ENVELOPING_SUBDIVISION``) and read on the same grid: a short obstacle is
  felt through the contact length, not at one point.

Contact half-length of the enveloping model: ``a = sqrt(delta * (2 r_0 - delta))``, half the
chord that the free tire's circle (radius ``r_0``) cuts in a flat road at its static deflection
``delta`` = static load / vertical rate (``contact_half_length``). It uses only the car's own
data (no fitted footprint coefficients) and is held at its static value, since the effective
road is computed once before the run; a real footprint, its side walls bulging, is somewhat
longer.

Fast path: ``RoadPads.place`` runs the pads' placement in one compiled kernel (``_place_pads``,
numba) beside ``RoadPads.place_reference``, the same arithmetic in plain Python; the tests hold
them to each other.

A pad that rises more than half its half-thickness within one physics step can pass through its
tire instead of lifting it (``check_rise``: an input error).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from cosim.errors import InputError
from cosim.vehicle.enveloping import Enveloping, effective_profile
from cosim.vehicle.geometry import CORNERS, axle, vec

ROAD_GRID_M = 0.005  # road sampled once on this grid, interpolated linearly each step
#: the road is enveloped on a grid this many times finer than ``ROAD_GRID_M`` (1 mm): the cams
#: find a sharp edge to within it (on the 5 mm grid the effective road of a cleat is off by up
#: to about 1 mm, at 1 mm by 0.2 mm)
ENVELOPING_SUBDIVISION = 5
#: the optional subtable of ``[multibody.tire]``: the enveloping model (``enveloping``)
ENVELOPING_KEY = "enveloping"


def pad_xml(c: str, wheel_centre, half) -> str:
    """Pad ``c`` under the design wheel centre (chassis frame), its top face at z = 0."""
    wc = wheel_centre
    return (
        f'\n    <body name="pad_{c}" mocap="true" pos="{vec([wc[0], wc[1], -half[2]])}">'
        f'<geom name="pad_{c}" type="box" size="{vec(half)}" rgba=".4 .4 .4 1"/>'
        f'<site name="pad_top_{c}" pos="0 0 {half[2]:.9g}" size="0.01"/></body>'
    )


def chock_xml(c: str) -> str:
    return f'\n    <joint name="chock_{c}" joint1="spin_{c}"/>'


def check_rise(rise_m: float, half_z: float, dt: float, point_tires: bool = False) -> None:
    """Raise ``InputError`` when a pad would rise ``rise_m`` (m) in one physics step ``dt``;
    ``point_tires``: the tires read the road at a point, and enveloping them is a remedy."""
    limit = 0.5 * half_z
    if rise_m > limit:
        envelope = ', envelope the tires ([multibody.tire.enveloping] model = "tandem")'
        raise InputError(
            None,
            "road",
            f"rises {rise_m * 1e3:.1f} mm within one {dt * 1e3:g} ms physics step; the "
            f"multibody car's pads follow at most {limit * 1e3:.0f} mm per step (half their "
            f'half-thickness): smooth the input (e.g. type = "smoothed_step" instead of '
            f'"step"){envelope if point_tires else ""}, or shorten sim.timestep where the rise '
            "is a steep slope",
        )


class PostRig:
    """Four-post rig (seven-post with body loaders): ``set_step(k)`` puts physics step ``k``'s
    pad heights and chassis moments into ``data``, and the road under each tire into
    ``tire_road`` (``tire_force.ROAD`` columns, one row per corner) where given."""

    def __init__(self, data, inputs, half_z: float, chassis: int, dt: float, tire_road=None):
        road = np.asarray(inputs.road, dtype=float)
        check_rise(np.abs(np.diff(road, axis=0)).max(initial=0.0), half_z, dt)
        #: pad centre heights (m) per physics step and corner
        self.pad_heights = road - half_z
        self._road, self._road_rate = road, np.asarray(inputs.road_rate, dtype=float)
        self._tire_road = tire_road
        self._pad_z = data.mocap_pos[:, 2]  # a view: writes move the pads
        yaw = np.zeros_like(inputs.roll_moment)
        self._body_moments = np.column_stack([inputs.roll_moment, inputs.pitch_moment, yaw])
        #: whether the body loaders act (a seven-post rig)
        self.loaders = bool(np.any(self._body_moments))
        self._chassis_torque = data.xfrc_applied[chassis, 3:6]  # a view, world frame

    def set_step(self, k: int) -> None:
        self._pad_z[:] = self.pad_heights[k]
        if self._tire_road is not None:
            self._tire_road[:, 0] = self._road[k]
            self._tire_road[:, 1] = self._road_rate[k]
        if self.loaders:
            self._chassis_torque[:] = self._body_moments[k]


def contact_half_length(radius: float, load: float, rate: float) -> float:
    """The contact half-length (m) of a tire of free ``radius`` (m) under its static ``load``
    (N) at vertical ``rate`` (N/m): the half-chord at deflection ``load / rate`` (module
    docstring)."""
    delta = load / rate
    return math.sqrt(delta * (2.0 * radius - delta))


def tire_envelopes(params, static_tire_load: dict[str, float]) -> list[Enveloping] | None:
    """Per corner (``CORNERS``) the enveloping model of ``[multibody.tire.enveloping]`` of
    ``params`` at that corner's static ``static_tire_load`` (N); None when the table is absent
    or its model is ``"point"`` (the road itself, read at the contact point)."""
    tire = params.tables["multibody"]["tire"]
    if ENVELOPING_KEY not in tire:
        return None
    radius = tire["radius"]
    envelopes = [
        Enveloping.from_table(
            tire[ENVELOPING_KEY],
            radius,
            contact_half_length(radius, static_tire_load[c], params[f"tire_rate_{axle(c)}"]),
            params.path,
        )
        for c in CORNERS
    ]
    return None if envelopes[0].model == "point" else envelopes


class RoadPads:
    """The pads moved under the tires driving ``road`` (module docstring). ``x0`` is the world x
    of distance 0 along the road (the front axle at t = 0); the road is sampled from
    ``s_min`` to ``s_max`` (m); ``max_step_m`` is the longest distance driven in one step.
    ``envelopes`` (one per wheel, ``tire_envelopes``): each tire reads the effective road of
    its model instead of the road. ``tire_road`` (``tire_force.ROAD`` columns, one row per
    wheel): where given, ``place`` writes each tire's road height and slope into it."""

    def __init__(
        self,
        data,
        road,
        wheel_bodies: list[int],
        tracks: list[str],
        *,
        half_z: float,
        x0: float,
        s_min: float,
        s_max: float,
        max_step_m: float,
        dt: float,
        envelopes: list[Enveloping] | None = None,
        tire_road=None,
    ):
        self._xpos, self._pos, self._quat = data.xpos, data.mocap_pos, data.mocap_quat
        self._tire_road = tire_road
        self._wheels, self._effective = wheel_bodies, envelopes is not None
        self._half, self._x0 = half_z, x0
        grid = np.arange(s_min, s_max + ROAD_GRID_M, ROAD_GRID_M)
        self._grid0 = float(grid[0])
        self._grid_n = len(grid) - 2
        sides = ("left", "right")
        if envelopes is None:
            height = {tr: np.asarray(road.height(grid, tr), dtype=float) for tr in sides}
            slope = {tr: np.asarray(road.slope(grid, tr), dtype=float) for tr in sides}
            profiles = [(height[tr], slope[tr]) for tr in tracks]
        else:  # enveloped on a grid n times finer, kept at the grid's points
            n = ENVELOPING_SUBDIVISION
            fine = grid[0] + np.arange((len(grid) - 1) * n + 1) * (ROAD_GRID_M / n)
            height = {tr: np.asarray(road.height(fine, tr), dtype=float) for tr in sides}
            profiles = []
            for tr, env in zip(tracks, envelopes, strict=True):
                w, beta = effective_profile(fine, height[tr], env)
                profiles.append((w[::n], beta[::n]))
        #: per wheel (row) the road height (m) and slope (-) it reads, on the grid
        self._height = np.array([h for h, _ in profiles], dtype=float)
        self._slope = np.array([sl for _, sl in profiles], dtype=float)
        self._wheel_ids = np.array(wheel_bodies, dtype=np.int64)
        self._road_rows = np.zeros((0, 3)) if tire_road is None else tire_road
        cells = max(1, math.ceil(max_step_m / ROAD_GRID_M))  # grid cells a step
        for h, _ in profiles:
            check_rise(np.abs(h[cells:] - h[:-cells]).max(initial=0.0), half_z, dt, not envelopes)

    def place(self, lead: float, radius: float) -> None:
        """Each pad under its tire as ``place_reference`` places it, in one compiled call
        (``_place_pads``; the reference's Python costs a third of the car's ``mj_step``)."""
        _place_pads(
            self._xpos,
            self._pos,
            self._quat,
            self._road_rows,
            self._wheel_ids,
            self._height,
            self._slope,
            self._grid0,
            self._grid_n,
            self._x0,
            self._half,
            self._effective,
            lead,
            radius,
        )

    def _road_at(self, wheel: int, s: float) -> tuple[float, float]:
        """The reference's road read: ``_road_at`` as plain Python."""
        h, sl = self._height[wheel], self._slope[wheel]
        height, slope = _road_at.py_func(h, sl, self._grid0, self._grid_n, s)
        return float(height), float(slope)

    def place_reference(self, lead: float, radius: float) -> None:
        """Each pad under its tire: the wheel centre's x (``xpos``, of the previous position
        stage) plus ``lead`` (m), the contact point ``radius`` (m) below it normal to the road.
        An effective road (``envelopes``) is the plane of height ``w`` and slope ``beta`` at
        the wheel centre's x itself: the pad's top face is that plane, through (x, w). The
        tires' road (``tire_road``) is the height of the pad's top face and the slope read."""
        xpos, pads, quats, half, tire_road = (
            self._xpos,
            self._pos,
            self._quat,
            self._half,
            self._tire_road,
        )
        for i, body in enumerate(self._wheels):
            x = float(xpos[body][0]) + lead
            s = x - self._x0
            height, slope = self._road_at(i, s)
            sin_t = slope / (1.0 + slope * slope) ** 0.5
            cos_t = 1.0 / (1.0 + slope * slope) ** 0.5
            reach = 0.0  # from x to the point of the top face at which the road is read
            if not self._effective:
                reach = radius * sin_t
                height, slope = self._road_at(i, s + reach)
            pads[i][0] = x + reach + half * sin_t
            pads[i][1] = float(xpos[body][1])
            pads[i][2] = height - half * cos_t
            half_angle = -0.5 * math.atan(slope)
            quats[i][0] = math.cos(half_angle)
            quats[i][2] = math.sin(half_angle)
            if tire_road is not None:
                tire_road[i][0] = height
                tire_road[i][2] = slope


@numba.njit(cache=True)
def _road_at(height, slope, grid0, grid_n, s):
    """The road ``height`` and ``slope`` (one wheel's grid rows) read linearly at distance
    ``s`` (m), held at the grid's ends."""
    u = (s - grid0) / ROAD_GRID_M
    i = min(max(int(u), 0), grid_n)
    f = u - i
    return (
        height[i] + f * (height[i + 1] - height[i]),
        slope[i] + f * (slope[i + 1] - slope[i]),
    )


@numba.njit(cache=True)
def _place_pads(xpos, pads, quats, tire_road, wheels, height, slope, grid0, grid_n, x0, half,
                effective, lead, radius):  # fmt: skip
    """``RoadPads.place_reference``'s loop over the wheels, compiled (the same arithmetic in
    the same order); ``tire_road`` has no rows when the tires take no road."""
    for i in range(wheels.shape[0]):
        body = wheels[i]
        x = xpos[body, 0] + lead
        s = x - x0
        road_height, road_slope = _road_at(height[i], slope[i], grid0, grid_n, s)
        sin_t = road_slope / (1.0 + road_slope * road_slope) ** 0.5
        cos_t = 1.0 / (1.0 + road_slope * road_slope) ** 0.5
        reach = 0.0
        if not effective:
            reach = radius * sin_t
            road_height, road_slope = _road_at(height[i], slope[i], grid0, grid_n, s + reach)
        pads[i, 0] = x + reach + half * sin_t
        pads[i, 1] = xpos[body, 1]
        pads[i, 2] = road_height - half * cos_t
        half_angle = -0.5 * math.atan(road_slope)
        quats[i, 0] = math.cos(half_angle)
        quats[i, 2] = math.sin(half_angle)
        if tire_road.shape[0] > 0:
            tire_road[i, 0] = road_height
            tire_road[i, 2] = road_slope
