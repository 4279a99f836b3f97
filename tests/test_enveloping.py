"""Tire enveloping (``cosim.vehicle.enveloping``): the tandem elliptical cams against closed
forms of a cam resting on a step, a cleat and a pothole, a long smooth road reproduced, the point
contact, and the vectorised grid evaluation against a plain loop straight from the definition.

Closed forms (one cam of semi-axes a_e, b_e and exponent c_e, contour ``g(xi) = b_e (1 - (1 -
(|xi|/a_e)^c_e)^(1/c_e))`` above its lowest point): a cam whose centre is ``d`` (0 <= d <= a_e)
before the corner of a step up of height h touches the corner, so its lowest point is at
``max(0, h - g(d))``, and at h once its centre is past the corner (the profile points behind it,
at 0, lie below). A cleat or pothole edge is the same corner seen from either side.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from cosim.errors import InputError
from cosim.vehicle.enveloping import TYPICAL_TANDEM, Enveloping, cam_rise, effective_profile

DS = 0.005  # m, the plant's road grid (cosim.vehicle.rig.ROAD_GRID_M)
R0 = 0.316  # m, free radius of the reference car's 205/55 R16 tire
A_STATIC = 0.09  # m, contact half-length: about the chord of its 13 mm static deflection
TABLE = TYPICAL_TANDEM  # typical passenger-car values (the MF-Swift defaults)
#: a = 0.1 m puts the cams of one and of two tandems on grid points (l_s/2 = 8, a/2 = 10 cells)
A_ALIGNED = 0.1


def _env(a: float = A_STATIC, **changes) -> Enveloping:
    return Enveloping.from_table(TABLE | changes, R0, a)


def _grid(length: float) -> np.ndarray:
    return np.arange(round(length / DS) + 1) * DS


def _g(xi: float, env: Enveloping) -> float:
    """The cam contour, written out independently of ``cam_rise``."""
    t = abs(xi) / env.cam_a
    return env.cam_b * (1.0 - max(1.0 - t**env.cam_c, 0.0) ** (1.0 / env.cam_c))


def _reference(grid_s: np.ndarray, heights: np.ndarray, env: Enveloping):
    """Effective height and slope straight from the definition, in loops: each cam's lowest point
    over the road points under it (the road level beyond its ends), linear between grid points."""
    n, s0 = len(heights), float(grid_s[0])
    ds = float(grid_s[1] - grid_s[0])

    @cache
    def cam_on_point(k: int) -> float:
        best = -math.inf
        for i in range(k - int(env.cam_a / ds) - 2, k + int(env.cam_a / ds) + 3):
            xi = (i - k) * ds
            if abs(xi) <= env.cam_a:
                best = max(best, float(heights[min(max(i, 0), n - 1)]) - _g(xi, env))
        return best

    def cam(x: float) -> float:
        r = (x - s0) / ds
        k = math.floor(r)
        f = r - k
        return (1.0 - f) * cam_on_point(k) + f * cam_on_point(k + 1)

    w, beta = np.zeros(n), np.zeros(n)
    for j in range(n):
        x = float(grid_s[j])
        fronts = [cam(x + u + env.spacing / 2) for u in env.centres]
        rears = [cam(x + u - env.spacing / 2) for u in env.centres]
        w[j] = (sum(fronts) + sum(rears)) / (2 * len(env.centres))
        beta[j] = sum((f - r) / env.spacing for f, r in zip(fronts, rears, strict=True)) / len(
            env.centres
        )
    return w, beta


def _step_cam(x: np.ndarray, x0: float, h: float, env: Enveloping) -> np.ndarray:
    """The closed-form lowest point of one cam centred at ``x`` on a step up of ``h`` at ``x0``."""
    out = np.empty_like(x)
    for i, xi in enumerate(x):
        d = x0 - xi
        out[i] = h if d <= 0 else (max(0.0, h - _g(d, env)) if d <= env.cam_a else 0.0)
    return out


def _rise_length(h: float, env: Enveloping) -> float:
    """d_h: how far before the corner a cam first touches a step of ``h`` (g(d_h) = h)."""
    c = env.cam_c
    return env.cam_a * (1.0 - (1.0 - h / env.cam_b) ** c) ** (1.0 / c)


def test_table_scales_the_cams():
    env = Enveloping.from_table(TABLE | {"pairs": 3, "cam_height": 0.9}, R0, A_STATIC)
    assert (env.cam_a, env.cam_b, env.cam_c) == (R0, pytest.approx(0.9 * R0), 1.8)
    assert env.spacing == pytest.approx(0.8 * A_STATIC)
    # three tandems centred on the thirds of the contact length [-a, a]
    np.testing.assert_allclose(env.centres, [-2 * A_STATIC / 3, 0.0, 2 * A_STATIC / 3], atol=1e-15)


def test_cam_rise_is_the_super_ellipse():
    env = _env()
    xi = np.linspace(-env.cam_a, env.cam_a, 41)
    g = cam_rise(xi, env)
    # the contour's points lie on (x/a)^c + (z/b)^c = 1, z measured from the cam centre
    z_centre = env.cam_b - g
    ellipse = (np.abs(xi) / env.cam_a) ** env.cam_c + (z_centre / env.cam_b) ** env.cam_c
    np.testing.assert_allclose(ellipse, 1.0, atol=1e-12)
    assert cam_rise(0.0, env) == 0.0 and cam_rise(env.cam_a, env) == pytest.approx(env.cam_b)


@pytest.mark.parametrize("pairs", [1, 3])
def test_long_wavelength_is_followed(pairs):
    """A 10 m, 10 mm sine is far longer than the footprint: the cams follow it."""
    s = _grid(20.0)
    k = 2 * np.pi / 10.0
    amplitude = 0.010
    w, beta = effective_profile(s, amplitude * np.sin(k * s), _env(pairs=pairs))
    inner = (s > 1.0) & (s < 19.0)
    assert np.abs(w - amplitude * np.sin(k * s))[inner].max() < 0.01 * amplitude
    assert np.abs(beta - amplitude * k * np.cos(k * s))[inner].max() < 0.01 * amplitude * k


@pytest.mark.parametrize("pairs", [1, 2])
def test_step_is_the_closed_form_of_cams_on_a_corner(pairs):
    """Cams on grid points (a = 0.1 m): the effective height is exactly the mean of the closed-form
    cams; it rises monotonically from 0 to h, starting d_h + the farthest cam offset before the
    corner, and the slope's integral is the rise h."""
    env = _env(A_ALIGNED, pairs=pairs)
    s = _grid(2.0)
    x0, h = 1.0, 0.020
    w, beta = effective_profile(s, np.where(s >= x0 - 1e-9, h, 0.0), env)
    # tandem centres: the mid-points of `pairs` equal slices of the contact length [-a, a]
    centres = {1: [0.0], 2: [-A_ALIGNED / 2, A_ALIGNED / 2]}[pairs]
    spacing = 0.8 * A_ALIGNED
    offsets = [u + sign * spacing / 2 for u in centres for sign in (1.0, -1.0)]
    cams = [_step_cam(s + o, x0, h, env) for o in offsets]
    np.testing.assert_allclose(w, np.mean(cams, axis=0), rtol=0, atol=1e-12)
    assert np.all(np.diff(w) >= -1e-15)
    assert w[0] == 0.0 and w[-1] == pytest.approx(h, abs=1e-15)
    # the rise spans d_h + the cams' spread: the footprint plus the cam's reach onto the step
    first = s[np.argmax(w > 1e-12)]
    last = s[np.argmax(w >= h - 1e-15)]
    start = x0 - _rise_length(h, env) - max(offsets)
    assert start <= first <= start + DS
    assert last == pytest.approx(x0 - min(offsets), abs=1e-9)
    assert np.sum(beta) * DS == pytest.approx(h, abs=1e-12)


def test_step_rise_off_grid_cams():
    """Typical contact half-length (cams between grid points): still monotonic 0 -> h over
    about d_h + l_s, and the slope integrates to h exactly."""
    env = _env()
    s = _grid(2.0)
    x0, h = 1.0, 0.020
    w, beta = effective_profile(s, np.where(s >= x0 - 1e-9, h, 0.0), env)
    assert np.all(np.diff(w) >= -1e-15)
    assert w[0] == 0.0 and w[-1] == pytest.approx(h, abs=1e-15)
    length = s[np.argmax(w >= h - 1e-15)] - s[np.argmax(w > 1e-12)]
    expected = _rise_length(h, env) + env.spacing  # about 93 mm + 72 mm
    assert abs(length - expected) <= 2 * DS
    assert np.sum(beta) * DS == pytest.approx(h, abs=1e-12)


@pytest.mark.parametrize("pairs", [1, 3])
def test_cleat_is_filtered(pairs):
    """A 20 mm high, 50 mm long cleat: the effective height peaks below 20 mm, lasts longer than
    50 mm, returns to level, and the slope integrates to zero over the event."""
    env = _env(pairs=pairs)
    s = _grid(2.0)
    h, length = 0.020, 0.050
    cleat = np.where((s >= 1.0 - 1e-9) & (s <= 1.0 + length + 1e-9), h, 0.0)
    w, beta = effective_profile(s, cleat, env)
    assert w.max() < h
    touched = s[w > 1e-12]
    assert touched[-1] - touched[0] > length
    assert w[0] == 0.0 and w[-1] == 0.0
    assert abs(np.sum(beta) * DS) < 1e-12
    assert np.abs(beta).max() > 0


def test_cleat_peak_and_length_closed_form():
    """Cams on grid points: with l_s (80 mm) longer than the cleat (50 mm), the tandem straddling
    the cleat has both cams (l_s - L)/2 beyond its edges, the highest it gets: w = h - g(15 mm);
    it is touched over L + 2 d_h + l_s."""
    env = _env(A_ALIGNED)
    s = _grid(2.0)
    h, length = 0.020, 0.050
    cleat = np.where((s >= 1.0 - 1e-9) & (s <= 1.0 + length + 1e-9), h, 0.0)
    w, _ = effective_profile(s, cleat, env)
    assert w.max() == pytest.approx(h - _g((env.spacing - length) / 2, env), abs=1e-12)
    assert s[np.argmax(w)] == pytest.approx(1.0 + length / 2, abs=1e-9)
    touched = s[w > 1e-12]
    expected = length + 2 * _rise_length(h, env) + env.spacing
    assert abs((touched[-1] - touched[0]) - expected) <= 2 * DS


def test_pothole_is_bridged():
    """A 50 mm wide, 20 mm deep pothole: a cam over its middle rests on both edges, g(25 mm)
    below the road, so the effective height dips only half that (the other cam on the level)."""
    env = _env(A_ALIGNED)
    s = _grid(2.0)
    width, depth = 0.050, 0.020
    hole = np.where((s > 1.0 + 1e-9) & (s < 1.0 + width - 1e-9), -depth, 0.0)
    w, beta = effective_profile(s, hole, env)
    dip = _g(width / 2, env)
    assert dip < 0.1 * depth
    assert w.min() == pytest.approx(-dip / 2, abs=1e-12)
    assert abs(np.sum(beta) * DS) < 1e-12


def test_point_mode_is_the_raw_profile():
    s = _grid(2.0)
    k = 2 * np.pi / 0.5
    heights = 0.01 * np.sin(k * s)
    w, beta = effective_profile(s, heights, _env(model="point"))
    np.testing.assert_array_equal(w, heights)
    # central differences of the sampled road: the slope within O(k^2 ds^2)
    inner = slice(1, -1)
    np.testing.assert_allclose(beta[inner], (0.01 * k * np.cos(k * s))[inner], atol=2e-3 * 0.01 * k)


@pytest.mark.parametrize("pairs", [1, 3])
def test_vectorised_equals_reference(pairs):
    """A road with a ramp up to its end (level continuation matters), a cleat, a pothole and
    roughness: the grid evaluation equals the plain loops to 1e-12."""
    rng = np.random.default_rng(16)
    s = _grid(1.5) + 3.0
    heights = (
        0.005 * np.sin(2 * np.pi * s / 0.7)
        + 0.002 * rng.standard_normal(len(s))
        + np.where((s > 3.5) & (s < 3.55), 0.02, 0.0)
        - np.where((s > 3.9) & (s < 3.96), 0.015, 0.0)
        + 0.05 * np.clip(s - 4.3, 0.0, None)
    )
    env = _env(pairs=pairs)
    w, beta = effective_profile(s, heights, env)
    w_ref, beta_ref = _reference(s, heights, env)
    np.testing.assert_allclose(w, w_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(beta, beta_ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"model": "disc"}, "model"),
        ({"cam_order": 0.5}, "cam_order"),
        ({"cam_length": 0.0}, "cam_length"),
        ({"cam_height": "1"}, "cam_height"),
        ({"pairs": 1.5}, "pairs"),
        ({"extra": 1.0}, "extra"),
    ],
)
def test_bad_table_names_the_key(change, field):
    with pytest.raises(InputError) as err:
        Enveloping.from_table(TABLE | change, R0, A_STATIC, "car.toml")
    assert err.value.file == "car.toml"
    assert err.value.field == f"multibody.tire.enveloping.{field}"


def test_missing_key_names_it():
    table = {k: v for k, v in TABLE.items() if k != "cam_spacing"}
    with pytest.raises(InputError, match="missing") as err:
        Enveloping.from_table(table, R0, A_STATIC)
    assert err.value.field == "multibody.tire.enveloping.cam_spacing"
