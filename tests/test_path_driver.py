"""Reference paths and the preview steering driver, against closed forms, on a linear
single-track (bicycle) model written here.

The model: constant forward speed u, lateral velocity v_y and yaw rate r in the body frame,
linear axle forces F = C * alpha (alpha_f = delta - (v_y + a r) / u, alpha_r = -(v_y - b r) / u),
m (v_y' + u r) = F_f + F_r, I_z r' = a F_f - b F_r, and the CG's track in the world frame;
RK4 with the steering held over each step. Its steady cornering on radius R needs
delta = L / R + K_us a_y, K_us = m / L * (b / C_f - a / C_r) (rad per m/s^2).
"""

import math

import numpy as np
import pytest

from cosim.errors import InputError
from cosim.vehicle.path import (
    CirclePath,
    DoubleLaneChange,
    LaneChangePath,
    StraightPath,
    footprint,
    wrap_angle,
)
from cosim.vehicle.steering_driver import PreviewSteering

MASS, YAW_INERTIA = 1500.0, 2500.0  # kg, kg m^2
A, B = 1.2, 1.5  # m, CG to front / rear axle
C_F, C_R = 110000.0, 120000.0  # N/rad, per axle
L = A + B
K_US = MASS / L * (B / C_F - A / C_R)  # rad per m/s^2
WIDTH, FRONT, REAR = 1.8, A + 0.9, B + 1.0  # m: body width, CG to front / rear end
DT = 0.005  # s
DRIVER = {
    "preview_time_s": 0.4,
    "min_preview_m": 2.0,
    "gain": 2.0,
    "steering_ratio": 16.0,
    "max_rate_rad_s": 15.0,
    "wheelbase_m": L,
    "understeer_gradient": K_US,
}


def _rates(state, u, delta):
    x, y, psi, vy, r = state
    force_f = C_F * (delta - (vy + A * r) / u)
    force_r = -C_R * (vy - B * r) / u
    return np.array(
        [
            u * math.cos(psi) - vy * math.sin(psi),
            u * math.sin(psi) + vy * math.cos(psi),
            r,
            (force_f + force_r) / MASS - u * r,
            (A * force_f - B * force_r) / YAW_INERTIA,
        ]
    )


def drive(path, u, duration, x0=0.0, y0=0.0, cfg=DRIVER):
    """The car at speed u (m/s) from (x0, y0) heading +x, steered by the driver on ``path``:
    per step (t, x, y, yaw, road-wheel angle, the driver's lateral error)."""
    driver = PreviewSteering(cfg, path)
    state = np.array([x0, y0, 0.0, 0.0, 0.0])
    rows = []
    for k in range(round(duration / DT)):
        x, y, psi, vy, _ = state
        c, s = math.cos(psi), math.sin(psi)
        driver.step(x, y, psi, u * c - vy * s, u * s + vy * c, DT)
        delta = driver.road_wheel_angle
        rows.append((k * DT, x, y, psi, delta, driver.projection.lateral_error))
        k1 = _rates(state, u, delta)
        k2 = _rates(state + 0.5 * DT * k1, u, delta)
        k3 = _rates(state + 0.5 * DT * k2, u, delta)
        k4 = _rates(state + DT * k3, u, delta)
        state = state + DT / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return np.array(rows).T


def test_straight_offset_decays_without_overshoot():
    """0.5 m left of a straight at 60 km/h: back onto it without crossing it by more than 1 mm
    (the gain 2 damps a car that followed curvature at once critically), below 1 cm in 2 s."""
    t, _, _, _, _, e = drive(StraightPath(), 60.0 / 3.6, 5.0, y0=0.5)
    assert e[0] == pytest.approx(0.5)
    assert e.min() > -1e-3
    assert np.all(np.abs(e[t >= 2.0]) < 0.01)
    assert abs(e[-1]) < 1e-4


@pytest.mark.parametrize("kmh", [50.0, 55.0, 60.0])
def test_circle_steady_steering_is_the_closed_form(kmh):
    """R = 40 m: the steady road-wheel angle is L / R + K_us a_y within 2 %, the CG on the
    circle within 5 cm (a few micrometres: the feedforward carries the whole steady angle)."""
    u, radius = kmh / 3.6, 40.0
    t, _, _, _, delta, e = drive(CirclePath(radius), u, 15.0, x0=-20.0)
    steady = t >= 13.0
    closed_form = L / radius + K_US * u * u / radius
    assert np.all(np.abs(delta[steady] / closed_form - 1.0) < 0.02)
    assert np.all(np.abs(e[steady]) < 0.05)
    assert np.all(np.abs(e[steady]) < 1e-4)


def test_circle_without_understeer_feedforward_sits_outside_by_the_closed_form():
    """A driver that takes the car as neutral (K_us = 0) leaves the understeer angle to its
    feedback: concentric at radius R' = R - e, L / R - 2 g L e / d^2 = L / R' + K_us u^2 / R',
    so e = -K_us u^2 / (R' L (2 g / d^2 + 1 / R^2)) (d = T_p u): outside the circle."""
    u, radius = 55.0 / 3.6, 40.0
    cfg = dict(DRIVER, understeer_gradient=0.0)
    *_, e = drive(CirclePath(radius), u, 15.0, x0=-20.0, cfg=cfg)
    d, gain = DRIVER["preview_time_s"] * u, DRIVER["gain"]
    r_car = radius - e[-1]
    expected = -K_US * u * u / (r_car * L * (2.0 * gain / d**2 + 1.0 / radius**2))
    assert expected < -0.03
    assert e[-1] == pytest.approx(expected, rel=0.01)


def test_double_lane_change_at_60_kmh_stays_within_the_cones():
    track = DoubleLaneChange(WIDTH)
    u = 60.0 / 3.6
    _, x, y, psi, _, e = drive(track.reference_line(half_length=REAR), u, 120.0 / u, x0=-50.0)
    assert x[-1] > 61.0 + FRONT + REAR
    clearance = track.clearance(footprint(x, y, psi, front=FRONT, rear=REAR, width=WIDTH))
    assert clearance > 0.02
    assert np.max(np.abs(e)) < 0.2


def test_reference_line_keeps_the_footprint_inside_the_lanes_at_low_curvature():
    """The car exactly on the line, yawed along it (the exact footprint): inside every lane
    with the line's margin (0.03 m) less the small-angle sides' error (below 0.025 m). Peak
    curvature 0.0222 1/m for W = 1.71 m and half length 2.2 m: v^2 kappa below 0.65 g at
    60 km/h, against the 1.03 g of quintic transitions between the lane centres."""
    s = np.linspace(-10.0, 80.0, 18001)
    demand = []
    for width, half_length, peak in ((1.71, 2.2, 0.0225), (WIDTH, REAR, 0.025)):
        track = DoubleLaneChange(width)
        line = track.reference_line(half_length=half_length)
        x, y = line.point(s)
        corners = footprint(x, y, line.heading(s), front=half_length, rear=half_length, width=width)
        assert track.clearance(corners) > 0.03 - 0.025
        kappa = np.max(np.abs(line.curvature(s)))
        assert kappa < peak  # 1/m
        demand.append(kappa * (60.0 / 3.6) ** 2 / 9.81)
    assert demand[0] < 0.65  # g


def test_reference_line_too_wide_a_margin_is_refused():
    """Lane 1 is 1.1 W + 0.25 m wide: a margin of 0.2 m each side leaves no room."""
    with pytest.raises(ValueError, match="inside the lanes"):
        DoubleLaneChange(1.71).reference_line(margin=0.2)


def test_straight_projection_signs():
    path = StraightPath(1.0, 2.0, math.pi / 2.0)  # heading +y: left is -x
    proj = path.project(0.5, 5.0, math.pi / 2.0 + 0.2, 0.0)
    assert proj == pytest.approx((3.0, 0.5, 0.2))


def test_lane_change_path_arc_length_heading_curvature():
    """Against independent numbers: the polyline length of y = f(x), finite differences of
    the points (heading) and of the heading (curvature)."""
    line = DoubleLaneChange(WIDTH).reference_line()
    s = np.linspace(-5.0, 70.0, 20001)
    x, y = line.point(s)
    assert np.allclose(np.hypot(np.diff(x), np.diff(y)), np.diff(s), rtol=0, atol=1e-9)
    assert np.all(np.diff(x) > 0.0)
    mid = 0.5 * (s[1:] + s[:-1])
    assert np.allclose(line.heading(mid), np.arctan2(np.diff(y), np.diff(x)), rtol=0, atol=1e-7)
    heading = line.heading(s)
    # 1e-5 1/m: the differences straddling a knot, where the curvature's slope steps
    assert np.allclose(line.curvature(mid), np.diff(heading) / np.diff(s), rtol=0, atol=1e-5)


def test_lane_change_path_closed_form_and_continuity():
    """f'' a triangle 0 -> k -> 0 over x = 0, a, 2a: f(a) = k a^2 / 6, f'(a) = k a / 2,
    f'(2a) = k a and f(2a) = k a^2 (its area k a at its centroid x = a, a short of 2a); then
    straight on the tangent. Heading and curvature continuous at the knots, the curvature's
    slope steps there (C2, not C3)."""
    a, k, y0 = 10.0, 0.02, 0.3
    path = LaneChangePath([0.0, a, 2.0 * a], [0.0, k, 0.0], y0)
    x_probe = np.array([-5.0, a, 2.0 * a, 2.0 * a + 7.0])
    y_probe, dy_probe, ddy_probe = path._f(x_probe)
    assert y_probe == pytest.approx(
        [y0, y0 + k * a * a / 6.0, y0 + k * a * a, y0 + k * a * a + 7.0 * k * a]
    )
    assert dy_probe == pytest.approx([0.0, k * a / 2.0, k * a, k * a])
    assert ddy_probe == pytest.approx([0.0, k, 0.0, 0.0])
    eps = 1e-6
    for x_knot in (0.0, a, 2.0 * a):
        s_knot = path.project(x_knot, float(path._f(x_knot)[0]), 0.0, x_knot).s
        assert abs(float(path.heading(s_knot + eps) - path.heading(s_knot - eps))) < 1e-6
        assert abs(float(path.curvature(s_knot + eps) - path.curvature(s_knot - eps))) < 1e-6
        slope = np.diff(path.curvature(s_knot + np.array([-2e-3, -1e-3, 1e-3, 2e-3])))
        assert abs(slope[0] - slope[2]) > 1e-6
    assert path.point(-5.0) == pytest.approx((-5.0, y0))  # s = x before the first knot
    with pytest.raises(ValueError):
        LaneChangePath([0.0, a, 2.0 * a], [k, k, 0.0])


def test_lane_change_projection_round_trip():
    """Points offset e along the normal at s project back to (s, e); the heading error is the
    yaw less the heading."""
    line = DoubleLaneChange(WIDTH).reference_line()
    for s in (-3.0, 9.5, 14.0, 20.0, 31.0, 40.0, 47.0, 58.0):
        x, y = (float(v) for v in line.point(s))
        h = float(line.heading(s))
        for e in (-0.8, 0.0, 0.4):
            proj = line.project(x - e * math.sin(h), y + e * math.cos(h), h + 0.1, s + 3.0)
            assert proj.s == pytest.approx(s, abs=1e-9)
            assert proj.lateral_error == pytest.approx(e, abs=1e-9)
            assert proj.heading_error == pytest.approx(0.1)


def test_wrap_angle():
    assert wrap_angle(3.0 * math.pi / 2.0) == pytest.approx(-math.pi / 2.0)
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)


def test_rate_limit_and_ratio():
    """A large error: the wheel moves by max_rate * dt per step, the road wheels by that over
    the ratio."""
    driver = PreviewSteering(DRIVER, StraightPath())
    wheel = driver.step(0.0, 3.0, 0.0, 20.0, 0.0, DT)
    assert wheel == pytest.approx(-DRIVER["max_rate_rad_s"] * DT)
    assert driver.road_wheel_angle == pytest.approx(wheel / DRIVER["steering_ratio"])


@pytest.mark.parametrize(
    ("field", "value"),
    [("gain", None), ("preview_time_s", 0.0), ("steering_ratio", -16.0), ("wheelbase_m", "2.7")],
)
def test_bad_driver_parameters(field, value):
    cfg = dict(DRIVER)
    if value is None:
        del cfg[field]
    else:
        cfg[field] = value
    with pytest.raises(InputError) as err:
        PreviewSteering(cfg, StraightPath(), file="car.toml")
    assert (err.value.file, err.value.field) == ("car.toml", field)


def test_negative_understeer_gradient_is_allowed():
    PreviewSteering(dict(DRIVER, understeer_gradient=-1e-3), StraightPath())
