"""Tire enveloping: the road a tire feels over its contact length, not at one point.

A short obstacle (cleat, pothole, step) is swallowed by the tread over the footprint, so the
wheel sees a smoothed, lengthened, lower version of it. Schmeitz's tandem elliptical cam model
(A. Schmeitz, PhD thesis, TU Delft, 2004; Pacejka, "Tire and Vehicle Dynamics", 2nd ed., ch. 10)
turns the road profile into an effective road height ``w`` and slope ``beta`` that a point
contact can then use in the road's place.

Frame: ``s`` (m) along the road, forward; ``z`` (m) up; slopes are dz/ds, positive uphill.

The cam is the lower half of the super-ellipse ``(x/a_e)^c_e + (z/b_e)^c_e = 1``; at horizontal
distance ``xi`` from its centre (``|xi| <= a_e``) its contour is ``g(xi)`` above its lowest point,

    g(xi) = b_e * (1 - (1 - (|xi|/a_e)^c_e)^(1/c_e))        (``cam_rise``).

A cam centred at ``x`` rests on the road ``h``: its lowest point is as low as it can be without
the contour penetrating the road anywhere under it,

    z(x) = max over road points s_i with |s_i - x| <= a_e of (h(s_i) - g(s_i - x)).

(With c_e = 2 and a_e = b_e = r_0 the cam is the free tire's circle rolling as a rigid wheel.)
A tandem is two cams ``l_s`` apart, centred ``l_s/2`` ahead of and behind its centre ``x + u``,
the front one at ``z_f = z(x + u + l_s/2)``, the rear one at ``z_r = z(x + u - l_s/2)``:

    w = (z_f + z_r) / 2,        beta = (z_f - z_r) / l_s.

``pairs = 1`` is the simple tandem (``u = 0``); ``pairs = N > 1`` spreads N tandems over the
contact length ``[-a, a]`` (``a`` the contact half-length), centred at the mid-points
``u_k = a * ((2k + 1)/N - 1)`` of its N equal slices: ``w`` is the mean of the 2N cams' heights
and ``beta`` the mean of the N tandem slopes. ``model = "point"`` is the point contact of the
linear comparison: ``w = h(x)``, ``beta = dh/ds`` at the wheel centre's ``x``.

On a grid (``effective_profile``): the road sampled on a regular grid ``s_j`` (spacing ``ds``,
continuing level at its end heights beyond the ends) is enveloped once: ``z`` is computed with
the cam centred on each grid point (road points: the grid points), linear in between, and ``w``
and ``beta`` at every grid point from the cams at ``s_j + u_k +- l_s/2``. The plant then reads
``w`` and ``beta`` linearly at the wheel centre's ``x``: the road plane the tire stands on
(``rig.RoadPads``).

Parameters, ``[multibody.tire.enveloping]`` (fractions of the tire's free radius ``r_0`` and of
the contact half-length ``a``; ``Enveloping.from_table``)::

    model = "tandem"     # "tandem" (elliptical cams) or "point" (the road at the wheel centre)
    cam_length = 1.0     # a_e / r_0, cam semi-axis along the road
    cam_height = 1.0     # b_e / r_0, cam semi-axis up
    cam_order = 1.8      # c_e, the super-ellipse exponent
    cam_spacing = 0.8    # l_s / a, distance between a tandem's front and rear cam
    pairs = 1            # tandems over the contact length

These values are the defaults of the contact-patch section of the MF-Swift tyre property file
(the tire model that carries Schmeitz's cams: ellipse semi-axes scaled by the free radius, an
exponent of 1.8, the front and rear cams 0.8 of the contact half-length apart), typical of a
passenger-car tire when no fitted set is at hand.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.errors import InputError

MODELS = ("tandem", "point")
TABLE_FIELD = "multibody.tire.enveloping"
#: the table's keys besides ``model`` and ``pairs``: positive numbers (module docstring)
_NUMBERS = ("cam_length", "cam_height", "cam_order", "cam_spacing")
#: the typical passenger-car table (module docstring: the MF-Swift defaults)
TYPICAL_TANDEM = {
    "model": "tandem", "cam_length": 1.0, "cam_height": 1.0, "cam_order": 1.8,
    "cam_spacing": 0.8, "pairs": 1,
}  # fmt: skip


@dataclass(frozen=True)
class Enveloping:
    """The enveloping model in metres: ``model`` (one of ``MODELS``), the cam's semi-axes
    ``cam_a`` (along the road) and ``cam_b`` (up) and exponent ``cam_c``, the tandem spacing
    ``spacing`` (l_s) and the tandem centres ``centres`` (m ahead of the wheel centre)."""

    model: str
    cam_a: float
    cam_b: float
    cam_c: float
    spacing: float
    centres: tuple[float, ...]

    @classmethod
    def from_table(
        cls,
        table: Mapping,
        radius: float,
        contact_half_length: float,
        file: str | Path | None = None,
    ) -> Enveloping:
        """The model of a ``[multibody.tire.enveloping]`` table (module docstring) on a tire of
        free ``radius`` (m) with contact half-length ``contact_half_length`` (m). Bad keys or
        values: ``InputError`` naming ``file`` and the key."""
        if radius <= 0 or contact_half_length <= 0:
            raise ValueError(
                f"radius and contact_half_length must be > 0, got {radius}, {contact_half_length}"
            )
        expected = ("model", *_NUMBERS, "pairs")
        for key in sorted(set(table) - set(expected)):
            raise InputError(file, f"{TABLE_FIELD}.{key}", "unknown key")
        for key in expected:
            if key not in table:
                raise InputError(file, f"{TABLE_FIELD}.{key}", "missing")
        if table["model"] not in MODELS:
            raise InputError(
                file, f"{TABLE_FIELD}.model", f"must be one of {MODELS}, got {table['model']!r}"
            )
        for key in _NUMBERS:
            value = table[key]
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(file, f"{TABLE_FIELD}.{key}", "must be a number")
            if not math.isfinite(value) or value <= 0:
                raise InputError(
                    file, f"{TABLE_FIELD}.{key}", f"must be finite and > 0, got {value}"
                )
        if table["cam_order"] < 1:
            raise InputError(
                file,
                f"{TABLE_FIELD}.cam_order",
                f"must be >= 1 (a convex cam), got {table['cam_order']}",
            )
        pairs = table["pairs"]
        if isinstance(pairs, bool) or not isinstance(pairs, int) or pairs < 1:
            raise InputError(file, f"{TABLE_FIELD}.pairs", f"must be an integer >= 1, got {pairs}")
        a = contact_half_length
        return cls(
            model=table["model"],
            cam_a=table["cam_length"] * radius,
            cam_b=table["cam_height"] * radius,
            cam_c=float(table["cam_order"]),
            spacing=table["cam_spacing"] * a,
            centres=tuple(a * ((2 * k + 1) / pairs - 1) for k in range(pairs)),
        )


def cam_rise(xi, env: Enveloping) -> np.ndarray:
    """``g(xi)`` (m): the cam's contour above its lowest point at ``xi`` (m) from its centre,
    ``|xi| <= cam_a`` (module docstring)."""
    t = np.abs(np.asarray(xi, dtype=float)) / env.cam_a
    inside = np.clip(1.0 - t**env.cam_c, 0.0, None)
    return env.cam_b * (1.0 - inside ** (1.0 / env.cam_c))


def _grid_step(grid_s: np.ndarray, n_heights: int) -> float:
    """The spacing (m) of the regular increasing grid ``grid_s`` of ``n_heights`` points."""
    if grid_s.ndim != 1 or len(grid_s) != n_heights or len(grid_s) < 2:
        raise ValueError("grid_s and heights must be 1-D of the same length >= 2")
    ds = (grid_s[-1] - grid_s[0]) / (len(grid_s) - 1)
    if not ds > 0 or not np.allclose(np.diff(grid_s), ds, rtol=0.0, atol=1e-9 * ds):
        raise ValueError("grid_s must be a regular increasing grid")
    return float(ds)


def effective_profile(grid_s, heights, env: Enveloping) -> tuple[np.ndarray, np.ndarray]:
    """The effective road height ``w`` (m) and slope ``beta`` (-) at the points of the regular
    grid ``grid_s`` (m) of a road of ``heights`` (m), under ``env`` (module docstring); the
    point model gives the heights themselves and their central differences."""
    grid_s = np.asarray(grid_s, dtype=float)
    heights = np.asarray(heights, dtype=float)
    ds = _grid_step(grid_s, len(heights))
    if env.model == "point":
        return heights.copy(), np.gradient(heights, ds)
    n = len(heights)
    half = 0.5 * env.spacing
    rear = np.array(env.centres) - half
    front = np.array(env.centres) + half
    # z on the grid points of [-extra, n + extra) cells, the road level beyond its ends
    extra = math.ceil(max(np.abs(rear).max(), np.abs(front).max()) / ds) + 1
    reach = math.floor(env.cam_a / ds) + 1
    window = np.arange(-reach, reach + 1)
    window = window[np.abs(window * ds) <= env.cam_a]
    rise = cam_rise(window * ds, env)
    road = np.pad(heights, extra + reach, mode="edge")
    n_z = n + 2 * extra
    z = np.full(n_z, -np.inf)
    for m, g in zip(window, rise, strict=True):
        start = reach + m
        np.maximum(z, road[start : start + n_z] - g, out=z)

    def cams_at(offsets: np.ndarray) -> np.ndarray:
        """The sum over cams at ``s_j + offset`` of z, read linearly between grid points."""
        total = np.zeros(n)
        for offset in offsets:
            r = offset / ds
            q = math.floor(r)
            f = r - q
            lo = extra + q
            total += (1.0 - f) * z[lo : lo + n] + f * z[lo + 1 : lo + 1 + n]
        return total

    z_rear, z_front = cams_at(rear), cams_at(front)
    pairs = len(env.centres)
    return (z_front + z_rear) / (2 * pairs), (z_front - z_rear) / (pairs * env.spacing)
