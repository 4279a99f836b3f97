"""Rubber bushings and strut top mounts: compliant pivots in place of ideal joints, where a
parameter set switches them on. Ideal joints stay the default (the Ref A reproduction).

Per axle, optional subtables of ``[multibody.front]`` / ``[multibody.rear]``:

- ``bushings``: one bushing's ``radial_rate``, ``axial_rate`` (N/m), ``conical_rate`` (N m/rad)
  and ``radial_damping``, ``axial_damping`` (N s/m), ``conical_damping`` (N m s/rad), the same for
  every bushing of the axle;
- ``top_mount``: the strut top mount's ``axial_rate`` (N/m) and ``axial_damping`` (N s/m) along
  the strut.

How each template carries them (stated equivalents, ``pivot_xml`` / ``link_attributes``):

- an arm on two bushings at its inner pivots ``a``, ``b`` (double wishbone): the pair as one
  compliant mount at the arm's pivot axis ``u = unit(b - a)``: slides along ``u`` (``2 k_a``) and
  along two radial axes (``2 k_r`` each), and hinges about the two radial axes through the
  midpoint (``2 k_c + k_r s^2 / 2``, ``s = |b - a|``: the two radial springs ``s/2`` off the
  midpoint); the rotation about ``u`` stays the arm's free hinge (the rubber's torsional windup is
  not modelled, so the wheel rate is the strut's alone);
- a link with a bushing at each end (multilink): the link's length held by a spring of the two
  radial rates in series, ``k_r / 2`` (damping ``c_r / 2``), in place of its ideal length
  constraint; its rest length is its design length (MuJoCo's tendon spring length at ``qpos0``);
- the top mount: a slide along the strut axis between chassis and strut body, ``k`` and ``c``.

Every compliant part is at rest at design, so under the static loads the car settles a little
lower than the ideal-jointed one (millimetres): the static state the plant settles to is the
reference of every measurement, as always. The kinematics model (``test_mode="kinematics"``,
the K&C sweep and the strut calibration) has ideal joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.errors import InputError
from cosim.vehicle.geometry import unit, vec

#: the optional subtables of an axle table and their keys
BUSHINGS_KEYS = (
    "radial_rate", "axial_rate", "conical_rate", "radial_damping", "axial_damping",
    "conical_damping",
)  # fmt: skip
TOP_MOUNT_KEYS = ("axial_rate", "axial_damping")
KEYS = ("bushings", "top_mount")


@dataclass(frozen=True)
class Bushing:
    """One bushing's rates and damping (module docstring)."""

    radial_rate: float
    axial_rate: float
    conical_rate: float
    radial_damping: float
    axial_damping: float
    conical_damping: float


@dataclass(frozen=True)
class TopMount:
    axial_rate: float
    axial_damping: float


def _numbers(table, keys: tuple[str, ...], where: str, file) -> dict[str, float]:
    if not isinstance(table, dict):
        raise InputError(file, where, "must be a table")
    for key in sorted(set(table) - set(keys)):
        raise InputError(file, f"{where}.{key}", f"unknown key (known: {', '.join(keys)})")
    out = {}
    for key in keys:
        value = table.get(key)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(file, f"{where}.{key}", "missing or not a number")
        if not (np.isfinite(value) and value >= 0 and (value > 0 or "damping" in key)):
            raise InputError(file, f"{where}.{key}", f"{value}: rates > 0, damping >= 0")
        out[key] = float(value)
    return out


def bushing(table: dict, axle_name: str, file=None) -> Bushing | None:
    """``[multibody.<axle_name>.bushings]`` of the axle ``table``; None: ideal joints."""
    if "bushings" not in table:
        return None
    where = f"multibody.{axle_name}.bushings"
    return Bushing(**_numbers(table["bushings"], BUSHINGS_KEYS, where, file))


def top_mount(table: dict, axle_name: str, file=None) -> TopMount | None:
    """``[multibody.<axle_name>.top_mount]`` of the axle ``table``; None: a rigid top mount."""
    if "top_mount" not in table:
        return None
    where = f"multibody.{axle_name}.top_mount"
    return TopMount(**_numbers(table["top_mount"], TOP_MOUNT_KEYS, where, file))


def radial_axes(axis) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors normal to ``axis`` and to each other."""
    u = unit(axis)
    helper = [0.0, 0.0, 1.0] if abs(u[2]) < 0.9 else [1.0, 0.0, 0.0]
    e1 = unit(np.cross(u, helper))
    return e1, np.cross(u, e1)


def pivot_xml(arm: str, c: str, a, b, origin, b_: Bushing) -> str:
    """The compliant joints ``<arm>_bush_<direction>_<c>`` of an arm on bushings at ``a`` and
    ``b`` (chassis frame), for a body whose frame origin is ``origin`` (module docstring); put
    before the arm's hinge about ``b - a``."""
    u = unit(np.subtract(b, a))
    e1, e2 = radial_axes(u)
    span = float(np.linalg.norm(np.subtract(b, a)))
    mid = 0.5 * (np.asarray(a, float) + np.asarray(b, float)) - np.asarray(origin, float)
    conical_rate = 2 * b_.conical_rate + b_.radial_rate * span**2 / 2
    conical_damping = 2 * b_.conical_damping + b_.radial_damping * span**2 / 2
    rows = [
        ("axial", "slide", u, 2 * b_.axial_rate, 2 * b_.axial_damping, ""),
        ("radial_1", "slide", e1, 2 * b_.radial_rate, 2 * b_.radial_damping, ""),
        ("radial_2", "slide", e2, 2 * b_.radial_rate, 2 * b_.radial_damping, ""),
        ("conical_1", "hinge", e1, conical_rate, conical_damping, f' pos="{vec(mid)}"'),
        ("conical_2", "hinge", e2, conical_rate, conical_damping, f' pos="{vec(mid)}"'),
    ]
    return "".join(
        f'\n        <joint name="{arm}_bush_{label}_{c}" type="{kind}" axis="{vec(axis)}"{pos}'
        f' stiffness="{rate:.9g}" damping="{damping:.9g}"/>'
        for label, kind, axis, rate, damping, pos in rows
    )


def link_attributes(b_: Bushing) -> str:
    """The spatial tendon attributes of a link with a bushing at each end (module docstring)."""
    return f' stiffness="{b_.radial_rate / 2:.9g}" damping="{b_.radial_damping / 2:.9g}"'


def top_mount_xml(c: str, axis, mount: TopMount) -> str:
    """The top mount's slide ``top_mount_c`` along the strut ``axis``, in the strut body."""
    return (
        f'\n        <joint name="top_mount_{c}" type="slide" axis="{vec(unit(axis))}"'
        f' stiffness="{mount.axial_rate:.9g}" damping="{mount.axial_damping:.9g}"/>'
    )
