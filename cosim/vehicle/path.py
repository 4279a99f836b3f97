"""Reference paths in the ground plane for the steering driver, and the ISO 3888-2 track.

Frame: the world's ground plane, x forward (the direction the car starts in), y left; a heading
(yaw) is the angle from +x, counter-clockwise positive (rad). A path is parametrised by its arc
length s (m) and runs on without end both ways (straights before its start and after its end),
so s may be negative; its curvature (1/m) is positive where it turns left.

``point(s)``, ``heading(s)`` and ``curvature(s)`` take a station or an array of them.
``project(x, y, yaw, hint_s)`` takes one point of the car (x, y, m) and the car's yaw (rad) and
returns a ``Projection``: the station s of the path's nearest point (near ``hint_s``, the
station the car was at a moment ago), the lateral error (the signed distance of the point from
the path, positive when the point is left of the path's direction of travel) and the heading
error (the yaw minus the path's heading there, wrapped to [-pi, pi)).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import linprog

_GAUSS_T, _GAUSS_W = np.polynomial.legendre.leggauss(8)  # arc length on [-1, 1], per interval
_NEWTON_TOL = 1e-12  # m
_NEWTON_ITERATIONS = 30


class Projection(NamedTuple):
    s: float  # m, station of the nearest point
    lateral_error: float  # m, positive left of the path
    heading_error: float  # rad, yaw - heading(s), in [-pi, pi)


def wrap_angle(angle):
    """``angle`` (rad) wrapped to [-pi, pi)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def _projection(s: float, lateral_error: float, yaw: float, heading: float) -> Projection:
    return Projection(float(s), float(lateral_error), float(wrap_angle(yaw - heading)))


class StraightPath:
    """The straight line through (x0, y0) with heading ``heading`` (rad); s = 0 at (x0, y0)."""

    def __init__(self, x0: float = 0.0, y0: float = 0.0, heading: float = 0.0):
        self._x0, self._y0, self._heading = float(x0), float(y0), float(heading)
        self._c, self._s = np.cos(self._heading), np.sin(self._heading)

    def point(self, s):
        s = np.asarray(s, dtype=float)
        return self._x0 + s * self._c, self._y0 + s * self._s

    def heading(self, s):
        return np.full_like(np.asarray(s, dtype=float), self._heading)

    def curvature(self, s):
        return np.zeros_like(np.asarray(s, dtype=float))

    def project(self, x: float, y: float, yaw: float, hint_s: float = 0.0) -> Projection:
        """The foot of the perpendicular (unique: ``hint_s`` is not needed)."""
        dx, dy = x - self._x0, y - self._y0
        s = dx * self._c + dy * self._s
        return _projection(s, -dx * self._s + dy * self._c, yaw, self._heading)


class CirclePath:
    """A circle of ``radius`` (m) turning left (``direction`` +1) or right (-1), entered from a
    straight run-in: for s < 0 the path is the x axis (heading 0, y = 0), for s >= 0 the circle
    tangent to it at the origin, centre (0, direction * radius), laps after laps (s grows on).
    The curvature steps from 0 to direction / radius at s = 0 (no clothoid): heading and position
    are continuous there, curvature is not.
    """

    def __init__(self, radius: float, direction: int = 1):
        if radius <= 0.0 or direction not in (1, -1):
            raise ValueError("CirclePath needs radius > 0 and direction +1 (left) or -1 (right)")
        self.radius = float(radius)
        self.direction = direction

    def point(self, s):
        s = np.asarray(s, dtype=float)
        theta = np.maximum(s, 0.0) / self.radius
        x = np.where(s < 0.0, s, self.radius * np.sin(theta))
        y = self.direction * self.radius * (1.0 - np.cos(theta))
        return x, y

    def heading(self, s):
        s = np.asarray(s, dtype=float)
        return self.direction * np.maximum(s, 0.0) / self.radius

    def curvature(self, s):
        s = np.asarray(s, dtype=float)
        return np.where(s < 0.0, 0.0, self.direction / self.radius)

    def project(self, x: float, y: float, yaw: float, hint_s: float = 0.0) -> Projection:
        """The nearer in station to ``hint_s`` of the run-in's perpendicular foot (if at s <= 0)
        and the circle's radial foot (the lap nearest ``hint_s``, never before s = 0)."""
        r, d = self.radius, self.direction
        theta = float(np.arctan2(x, r - d * y))  # angle travelled on the circle, in (-pi, pi]
        laps = max(round((hint_s / r - theta) / (2.0 * np.pi)), 0)
        theta += 2.0 * np.pi * laps
        candidates = []
        if theta >= 0.0:
            rho = float(np.hypot(x, y - d * r))
            candidates.append((r * theta, d * (r - rho), d * theta))
        if x <= 0.0:
            candidates.append((x, y, 0.0))
        s, lateral, heading = min(candidates, key=lambda c: abs(c[0] - hint_s))
        return _projection(s, lateral, yaw, heading)


def _spline_knots(x, ddy, y0: float):
    """f and f' at the knots ``x`` of the C2 cubic spline whose f'' is linear between the
    knots through ``ddy`` (its columns, if a matrix: the spline is linear in ddy), f = y0 and
    f' = 0 at the first knot."""
    d = np.diff(x).reshape((-1,) + (1,) * (np.ndim(ddy) - 1))
    k0, k1 = ddy[:-1], ddy[1:]
    dy = np.concatenate((np.zeros_like(ddy[:1]), np.cumsum(0.5 * d * (k0 + k1), axis=0)))
    rise = d * dy[:-1] + d * d * (k0 / 3.0 + k1 / 6.0)
    y = y0 + np.concatenate((np.zeros_like(ddy[:1]), np.cumsum(rise, axis=0)))
    return y, dy


class LaneChangePath:
    """The path y = f(x) whose second derivative f'' is piecewise linear through ``ddy`` (1/m)
    at the knots ``x`` (m, increasing; ``ddy`` zero at the first and last), f = ``y0`` and
    f' = 0 at the first knot: a cubic spline on each interval. Straight before the first knot
    (y = y0, s = x) and after the last (on its tangent). Position, heading and curvature are
    continuous everywhere (the curvature's slope steps at the knots). Arc length by
    Gauss-Legendre on each interval.
    """

    def __init__(self, x, ddy, y0: float = 0.0):
        self._x = np.asarray(x, dtype=float)
        self._k = np.asarray(ddy, dtype=float)
        if (
            self._x.ndim != 1
            or self._x.shape != self._k.shape
            or self._x.size < 2
            or np.any(np.diff(self._x) <= 0.0)
            or self._k[0] != 0.0
            or self._k[-1] != 0.0
        ):
            raise ValueError(
                "LaneChangePath needs increasing knots x and f'' at them, zero at both ends"
            )
        self._y, self._dy = _spline_knots(self._x, self._k, float(y0))
        self._s = self._x[0] + np.concatenate(([0.0], np.cumsum(self._interval_lengths())))

    def _interval_lengths(self):
        a, b = self._x[:-1], self._x[1:]
        half = 0.5 * (b - a)
        nodes = (a + half)[:, None] + half[:, None] * _GAUSS_T
        return half * (np.sqrt(1.0 + self._f(nodes)[1] ** 2) @ _GAUSS_W)

    def _f(self, x):
        """f(x), f'(x), f''(x)."""
        x = np.asarray(x, dtype=float)
        xk, k = self._x, self._k
        i = np.minimum(np.maximum(np.searchsorted(xk, x, side="right") - 1, 0), xk.size - 2)
        h = np.minimum(np.maximum(x, xk[0]), xk[-1]) - xk[i]
        slope = (k[i + 1] - k[i]) / (xk[i + 1] - xk[i])  # f''' on the interval
        ddy = k[i] + slope * h
        dy = self._dy[i] + h * (k[i] + 0.5 * slope * h)
        y = self._y[i] + h * (self._dy[i] + h * (0.5 * k[i] + slope * h / 6.0))
        beyond = np.maximum(x - xk[-1], 0.0)  # on the last knot's tangent
        return y + beyond * dy, dy, ddy

    def _s_of_x(self, x):
        """Arc length from x = 0 (s = x before the first knot)."""
        x = np.asarray(x, dtype=float)
        xk = self._x
        i = np.minimum(np.maximum(np.searchsorted(xk, x, side="right") - 1, 0), xk.size - 2)
        lo, hi = xk[i], np.minimum(np.maximum(x, xk[0]), xk[-1])
        half = 0.5 * (hi - lo)
        nodes = (lo + half)[..., None] + half[..., None] * _GAUSS_T
        inside = half * (np.sqrt(1.0 + self._f(nodes)[1] ** 2) @ _GAUSS_W)
        before = np.minimum(x - xk[0], 0.0)
        beyond = np.maximum(x - xk[-1], 0.0) * np.sqrt(1.0 + self._dy[-1] ** 2)
        return self._s[i] + inside + before + beyond

    def _x_of_s(self, s):
        s = np.asarray(s, dtype=float)
        x = np.interp(s, self._s, self._x) + (s - np.clip(s, self._s[0], self._s[-1]))
        for _ in range(_NEWTON_ITERATIONS):
            step = (self._s_of_x(x) - s) / np.sqrt(1.0 + self._f(x)[1] ** 2)
            x = x - step
            if np.all(np.abs(step) < _NEWTON_TOL):
                return x
        raise RuntimeError("LaneChangePath: arc length not inverted")

    def point(self, s):
        x = self._x_of_s(s)
        return x, self._f(x)[0]

    def heading(self, s):
        return np.arctan(self._f(self._x_of_s(s))[1])

    def curvature(self, s):
        _, dy, ddy = self._f(self._x_of_s(s))
        return ddy / (1.0 + dy * dy) ** 1.5

    def project(self, x: float, y: float, yaw: float, hint_s: float = 0.0) -> Projection:
        """The foot of the normal through (x, y), by Newton from the foot's abscissa = x; unique
        for points nearer the path than its smallest radius of curvature (``hint_s`` is not
        needed)."""
        xi = float(x)
        for _ in range(_NEWTON_ITERATIONS):
            f, df, ddf = (float(v) for v in self._f(xi))
            step = ((xi - x) + (f - y) * df) / (1.0 + df * df + (f - y) * ddf)
            xi -= step
            if abs(step) < _NEWTON_TOL:
                break
        else:
            raise RuntimeError("LaneChangePath: projection did not converge")
        f, df, _ = (float(v) for v in self._f(xi))
        heading = float(np.arctan(df))
        lateral = -(x - xi) * np.sin(heading) + (y - f) * np.cos(heading)
        return _projection(float(self._s_of_x(xi)), lateral, yaw, heading)


ISO3888_2_SECTION_LENGTHS = (12.0, 13.5, 11.0, 12.5, 12.0)  # m
ISO3888_2_LANE_OFFSET = 1.0  # m, section 1's left limit to section 3's right limit
ISO3888_2_MIN_EXIT_WIDTH = 3.0  # m, section 5
# the reference line (``DoubleLaneChange.reference_line``)
LINE_START, LINE_END = -10.0, 72.0  # m, its first and last knots
LINE_KNOT_SPACING = 0.25  # m
#: 1/m^2: at 60 km/h, 0.1 1/m/s, about 4 rad/s at a 15.9:1 steering wheel for L = 2.6 m
LINE_CURVATURE_SLOPE = 0.006
LINE_PEAK_SLACK = 0.01  # the share of the least peak curvature given up for smoothness


class Lane(NamedTuple):
    x_start: float  # m
    x_end: float  # m
    y_right: float  # m, right limit
    y_left: float  # m, left limit

    @property
    def width(self) -> float:
        return self.y_left - self.y_right

    @property
    def centre(self) -> float:
        return 0.5 * (self.y_left + self.y_right)


class DoubleLaneChange:
    """The ISO 3888-2 track (obstacle avoidance, the "moose test") for a car ``vehicle_width``
    W (m) wide, swerving left; section 1 starts at x = 0. Our reading of the standard's table:

    ========  ======  =====================================================================
    section   length  lane
    ========  ======  =====================================================================
    1         12 m    width 1.1 W + 0.25 m, centred on y = 0 (the entry)
    2         13.5 m  none (the swerve)
    3         11 m    width W + 1 m, to the left: its right limit 1 m left of section 1's
                      left limit (the right limits 1.1 W + 1.25 m apart)
    4         12.5 m  none (the return)
    5         12 m    width 1.3 W + 0.25 m but at least 3 m, its right limit in line with
                      section 1's
    ========  ======  =====================================================================

    61 m in all; the lane limits are tangent to the cones' base circles. ``lanes``: sections 1,
    3 and 5 as ``Lane`` (x from start to end, y of the right and left limits).
    """

    def __init__(self, vehicle_width: float):
        w = float(vehicle_width)
        if w <= 0.0:
            raise ValueError("DoubleLaneChange needs a vehicle width > 0")
        edges = [0.0, *np.cumsum(ISO3888_2_SECTION_LENGTHS).tolist()]
        b1 = 1.1 * w + 0.25
        b3 = w + 1.0
        b5 = max(1.3 * w + 0.25, ISO3888_2_MIN_EXIT_WIDTH)
        y3 = 0.5 * b1 + ISO3888_2_LANE_OFFSET
        self.vehicle_width = w
        self.lanes = (
            Lane(edges[0], edges[1], -0.5 * b1, 0.5 * b1),
            Lane(edges[2], edges[3], y3, y3 + b3),
            Lane(edges[4], edges[5], -0.5 * b1, -0.5 * b1 + b5),
        )

    def cones(self) -> np.ndarray:
        """Cone positions (n, 2), m: on both limits of each lane at its start, middle and end,
        where each cone's base touches the limit (the number along a lane is our choice)."""
        return np.array(
            [
                (x, y)
                for lane in self.lanes
                for y in (lane.y_right, lane.y_left)
                for x in (lane.x_start, 0.5 * (lane.x_start + lane.x_end), lane.x_end)
            ]
        )

    def reference_line(self, half_length: float = 2.3, margin: float = 0.03) -> LaneChangePath:
        """The CG line of least peak curvature through the track for a car ``half_length``
        (m) long on each side of its CG and ``vehicle_width`` wide, yawed along the line: its
        footprint stays ``margin`` (m) inside every lane's limits. Computed once, by linear
        programming (``scipy.optimize.linprog``) on a ``LaneChangePath`` with knots every
        ``LINE_KNOT_SPACING`` from ``LINE_START`` to ``LINE_END``, starting straight on lane 1's
        centre and ending straight where it will in lane 5; the footprint's sides are taken on
        the line's tangent with the small-angle yaw (sin psi = f', cos psi = 1) at every knot,
        across each lane's length and at its ends. The curvature's slope is held below
        ``LINE_CURVATURE_SLOPE``; among the lines within ``LINE_PEAK_SLACK`` of the least peak,
        the one with the least turning (the integral of |kappa| ds, rad) plus total variation of
        its curvature (1/m): no needless wiggles where the lanes leave room. The best line is near
        constant-curvature arcs joined by linear (clothoid) ramps; it moves a little right in
        lane 1 before the swerve and uses each lane's width.

        For W = 1.71 m, half length 2.3 m and margin 0.03 m: peak curvature 0.0222 1/m, v^2 kappa
        = 0.63 g at 60 km/h (quintic transitions between the lane centres, reaching 4 m into
        lanes 1 and 5, asked 0.0365 1/m, 1.03 g); the exact footprint (yawed) on the line
        clears the lanes by 0.01 m, the small-angle sides being a little optimistic."""
        w = self.vehicle_width
        x = np.arange(LINE_START, LINE_END + 0.5 * LINE_KNOT_SPACING, LINE_KNOT_SPACING)
        n = x.size
        y0 = self.lanes[0].centre
        y, dy = _spline_knots(x, np.eye(n), 0.0)  # f, f' at the knots: linear in f''
        rows, bounds = [], []
        for lane in self.lanes:
            for i in range(n):  # the CG at knot i; a: along the car from it
                lo, hi = max(-half_length, lane.x_start - x[i]), min(half_length, lane.x_end - x[i])
                for a in (lo, hi) if lo <= hi else ():
                    rows.append(y[i] + a * dy[i])
                    bounds.append(
                        (lane.y_right - y0 + 0.5 * w + margin, lane.y_left - y0 - 0.5 * w - margin)
                    )
        side = np.array(rows)
        lower, upper = np.array(bounds).T
        eye = np.eye(n)
        ramp = eye[1:] - eye[:-1]
        # variables: f'' at the knots (n), its peak (1), |its steps| (n - 1), |f''| (n)
        zeros, rows_ = np.zeros, len(side)
        a_ub = np.block(
            [
                [side, zeros((rows_, 1)), zeros((rows_, n - 1)), zeros((rows_, n))],
                [-side, zeros((rows_, 1)), zeros((rows_, n - 1)), zeros((rows_, n))],
                [eye, zeros((n, 1)), zeros((n, n - 1)), -eye],
                [-eye, zeros((n, 1)), zeros((n, n - 1)), -eye],
                [zeros((n, n)), -np.ones((n, 1)), zeros((n, n - 1)), eye],
                [ramp, zeros((n - 1, 1)), -np.eye(n - 1), zeros((n - 1, n))],
                [-ramp, zeros((n - 1, 1)), -np.eye(n - 1), zeros((n - 1, n))],
            ]
        )
        b_ub = np.concatenate([upper, -lower, zeros(3 * n), zeros(2 * (n - 1))])
        a_eq = np.zeros((3, 3 * n))
        a_eq[0, 0] = a_eq[1, n - 1] = 1.0  # f'' = 0 at both ends
        a_eq[2, :n] = dy[-1]  # straight at the end
        step_max = LINE_CURVATURE_SLOPE * LINE_KNOT_SPACING
        limits = (
            [(None, None)] * n + [(0.0, None)] + [(0.0, step_max)] * (n - 1) + [(0.0, None)] * n
        )
        peak = np.zeros(3 * n)
        peak[n] = 1.0
        first = linprog(peak, a_ub, b_ub, a_eq, np.zeros(3), limits)
        if not first.success:
            raise ValueError(f"no line keeps a car this wide {margin} m inside the lanes")
        limits[n] = (0.0, (1.0 + LINE_PEAK_SLACK) * first.fun)
        # the turning (sum |f''| h, rad) and the curvature's variation (sum |steps|, 1/m) in m
        turning = np.concatenate([zeros(n + 1), np.ones(n - 1), np.full(n, LINE_KNOT_SPACING)])
        best = linprog(turning, a_ub, b_ub, a_eq, np.zeros(3), limits)
        ddy = best.x[:n]
        ddy[[0, -1]] = 0.0
        return LaneChangePath(x, ddy, y0)

    def clearance(self, corners) -> float:
        """The smallest lateral clearance (m) between a car's footprint and the lane limits over
        a trajectory: ``corners`` (n, 4, 2), the footprint's corners in order around it at each
        of n instants (``footprint``). At each instant and lane the footprint is clipped to the
        lane's length (its corners there and its edges' crossings of the lane's ends), and its
        clearance is min(y_left - its largest y, its smallest y - y_right). Negative: the car
        crossed a limit (hit a cone) by that much; inf if it never overlapped a lane."""
        c = np.asarray(corners, dtype=float)
        x, y = c[..., 0], c[..., 1]
        xb, yb = np.roll(x, -1, axis=-1), np.roll(y, -1, axis=-1)  # each edge's other end
        best = np.inf
        for lane in self.lanes:
            inside = (x >= lane.x_start) & (x <= lane.x_end)
            ys = [np.where(inside, y, np.nan)]
            for x_cut in (lane.x_start, lane.x_end):
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = (x_cut - x) / (xb - x)
                cuts = (t >= 0.0) & (t <= 1.0)
                ys.append(np.where(cuts, y + t * (yb - y), np.nan))
            ys = np.concatenate(ys, axis=-1)
            seen = ~np.all(np.isnan(ys), axis=-1)
            if not np.any(seen):
                continue
            top = np.nanmax(ys[seen], axis=-1)
            bottom = np.nanmin(ys[seen], axis=-1)
            best = min(best, float(np.min(lane.y_left - top)), float(np.min(bottom - lane.y_right)))
        return best


def footprint(x, y, yaw, *, front: float, rear: float, width: float) -> np.ndarray:
    """The corners (n, 4, 2), m, of a car's rectangular footprint, front-left, front-right,
    rear-right, rear-left, from its reference point's track (x, y, yaw: n each), the distances
    ``front`` and ``rear`` from that point to the car's front and rear ends and its ``width``."""
    x, y, yaw = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, y, yaw))
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    along = np.array([front, front, -rear, -rear])
    across = 0.5 * width * np.array([1.0, -1.0, -1.0, 1.0])
    return np.stack([x[:, None] + along * c - across * s, y[:, None] + along * s + across * c], -1)
