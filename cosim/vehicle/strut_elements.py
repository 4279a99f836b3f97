"""The strut's force elements beyond its linear spring: bump and rebound stops (progressive
elastomer force-travel curves behind a clearance), the damper's force-velocity table, and the
anti-roll bar, each on the struts' slide joints ``strut_c`` and computed inside ``mj_step`` by a
compiled passive-force callback (``cosim.vehicle.passive_callbacks``).

Per axle, optional subtables of ``[multibody.front]`` / ``[multibody.rear]``:

- ``bump_stop``: ``clearance`` (m of strut compression from design height before the elastomer
  touches) and the curve ``travel`` (m of compression beyond contact, from 0) / ``force`` (N,
  from 0, increasing): the stop pushes the strut apart (extension) with ``force`` at ``travel``;
- ``rebound_stop``: the same for strut extension beyond its ``clearance``, pulling it back;
- ``damper``: ``velocity`` (m/s of strut extension, increasing, through 0) / ``force`` (N, the
  damper's resisting force, same sign as the velocity: rebound positive, bump negative): digressive
  curves and rebound/bump asymmetry are tables; a linear damper is two points;
- ``anti_roll_bar``: ``roll_rate`` (N/m), the rate the bar adds at each wheel centre of the axle
  when the wheels travel opposite ways (pure roll) and none in heave, so it adds
  ``roll_rate * track^2 / 2`` (N m/rad) to the axle's roll stiffness (``AntiRollBar``). The stated
  equivalent of torsion bar and drop links: a coupling of the axle's two struts, potential
  ``k_s (e_l - e_r)^2 / 4`` in the strut extensions with ``k_s = roll_rate / MR^2`` (MR the
  motion ratio at design height), so each strut sees ``k_s`` in roll and the pair nothing in heave.

Conventions: the strut joint's qpos is its extension from design (m, positive extension), qvel its
extension rate; a force on the joint is positive extending. Between the table's points the curve is
linear; beyond the last it continues with the last segment's slope (a stop gets stiffer as given,
never flat). The elements add ``-stop(x) - damper(v)`` to ``qfrc_passive`` of the strut's dof.

The damper is split for the integrator's sake: the strut joint keeps a linear damping at the
table's steepest slope (``StrutElements.implicit_damping``, MJCF ``damping``, which MuJoCo's
``implicitfast`` and ``Euler`` integrate implicitly) and the callback adds the rest,
``damper(v) - c v`` (explicit). The rest's slope is never positive, so the explicit part cannot
destabilise the step even where a light part carries the damper (a strut body on its top mount:
the whole table explicit would need ``c dt / m < 2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from cosim.errors import InputError
from cosim.vehicle import passive_callbacks
from cosim.vehicle.geometry import AXLES, CORNERS
from cosim.vehicle.passive_callbacks import double_pointer

#: the optional strut-element subtables of an axle table
KEYS = ("bump_stop", "rebound_stop", "damper", "anti_roll_bar")


@dataclass(frozen=True)
class Curve:
    """A piecewise-linear curve ``y(x)`` through ``(x, y)``, x increasing, extended linearly."""

    x: tuple[float, ...]
    y: tuple[float, ...]

    def __call__(self, x: float) -> float:
        return float(interpolate(np.asarray(self.x), np.asarray(self.y), float(x)))

    def slope(self, x: float) -> float:
        """dy/dx of the segment holding ``x``."""
        xs, ys = np.asarray(self.x), np.asarray(self.y)
        i = min(max(int(np.searchsorted(xs, x, side="right")) - 1, 0), len(xs) - 2)
        return float((ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]))


@dataclass(frozen=True)
class Stop:
    """An elastomer stop: ``curve`` (force vs travel beyond contact) behind ``clearance`` (m)."""

    clearance: float
    curve: Curve

    def force(self, travel: float) -> float:
        """The stop's force (N, >= 0) at ``travel`` (m) toward it from design."""
        beyond = travel - self.clearance
        return self.curve(beyond) if beyond > 0.0 else 0.0


@dataclass(frozen=True)
class AntiRollBar:
    """An axle's anti-roll bar: ``roll_rate`` (N/m) added per wheel in pure roll (module
    docstring)."""

    roll_rate: float

    def roll_stiffness(self, track: float) -> float:
        """The roll stiffness it adds to its axle (N m/rad) at ``track`` (m)."""
        return self.roll_rate * track**2 / 2.0

    def strut_forces(self, left: float, right: float, motion_ratio: float) -> tuple[float, float]:
        """The plain version: its forces on the left and right struts (N, positive extending)
        at their extensions ``left``, ``right`` (m)."""
        k = self.roll_rate / motion_ratio**2
        return -0.5 * k * (left - right), 0.5 * k * (left - right)


@dataclass(frozen=True)
class StrutElements:
    """One corner's strut elements (None: absent)."""

    bump: Stop | None = None
    rebound: Stop | None = None
    damper: Curve | None = None

    @property
    def implicit_damping(self) -> float:
        """The damper table's steepest slope (N s/m): the strut joint's linear damping (module
        docstring); 0 without a table."""
        if self.damper is None:
            return 0.0
        return max(self.damper.slope(x) for x in self.damper.x[:-1])

    def explicit_force(self, extension: float, rate: float) -> float:
        """What the compiled callback adds (N): ``force`` less the joint's linear damping."""
        return self.force(extension, rate) + self.implicit_damping * rate

    def force(self, extension: float, rate: float) -> float:
        """The elements' force on the strut (N, positive extending) at ``extension`` (m) and
        extension ``rate`` (m/s), the damper whole: the plain version of what the compiled
        callback and the joint's damping give together."""
        f = 0.0
        if self.bump is not None:
            f += self.bump.force(-extension)
        if self.rebound is not None:
            f -= self.rebound.force(extension)
        if self.damper is not None:
            f -= self.damper(rate)
        return f


def _curve(table: dict, keys: tuple[str, str], where: str, file) -> Curve:
    xs, ys = (table.get(k) for k in keys)
    for k, v in zip(keys, (xs, ys), strict=True):
        if not isinstance(v, list) or len(v) < 2:
            raise InputError(file, f"{where}.{k}", "a list of at least two numbers")
    if len(xs) != len(ys):
        raise InputError(file, f"{where}.{keys[1]}", f"{len(ys)} values for {len(xs)} {keys[0]}")
    x, y = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise InputError(file, where, "every value must be finite")
    if np.any(np.diff(x) <= 0):
        raise InputError(file, f"{where}.{keys[0]}", "must increase")
    return Curve(tuple(x.tolist()), tuple(y.tolist()))


def _known(table: dict, keys: tuple[str, ...], where: str, file) -> None:
    for key in sorted(set(table) - set(keys)):
        raise InputError(file, f"{where}.{key}", f"unknown key (known: {', '.join(keys)})")


def _stop(table: dict, where: str, file) -> Stop:
    _known(table, ("clearance", "travel", "force"), where, file)
    clearance = table.get("clearance")
    if not isinstance(clearance, int | float) or clearance < 0:
        raise InputError(file, f"{where}.clearance", "a length >= 0 (m)")
    curve = _curve(table, ("travel", "force"), where, file)
    if curve.x[0] != 0.0 or curve.y[0] != 0.0 or np.any(np.diff(curve.y) <= 0):
        raise InputError(file, where, "the curve starts at travel 0, force 0 and rises")
    return Stop(float(clearance), curve)


def from_axle_table(table: dict, axle_name: str, file=None) -> StrutElements:
    """The strut elements of ``[multibody.<axle_name>]`` ``table`` (module docstring)."""
    where = f"multibody.{axle_name}"
    bump = _stop(table["bump_stop"], f"{where}.bump_stop", file) if "bump_stop" in table else None
    rebound = (
        _stop(table["rebound_stop"], f"{where}.rebound_stop", file)
        if "rebound_stop" in table
        else None
    )
    damper = None
    if "damper" in table:
        _known(table["damper"], ("velocity", "force"), f"{where}.damper", file)
        damper = _curve(table["damper"], ("velocity", "force"), f"{where}.damper", file)
        if damper(0.0) != 0.0 or np.any(np.diff(damper.y) <= 0):
            raise InputError(file, f"{where}.damper", "the force is 0 at rest and rises")
    return StrutElements(bump, rebound, damper)


def anti_roll_bar(table: dict, axle_name: str, file=None) -> AntiRollBar | None:
    """The anti-roll bar of ``[multibody.<axle_name>]`` ``table``, None when it has none."""
    if "anti_roll_bar" not in table:
        return None
    _known(table["anti_roll_bar"], ("roll_rate",), f"multibody.{axle_name}.anti_roll_bar", file)
    rate = table["anti_roll_bar"].get("roll_rate")
    if not isinstance(rate, int | float) or not rate > 0 or rate == float("inf"):
        raise InputError(file, f"multibody.{axle_name}.anti_roll_bar.roll_rate", "a rate > 0 (N/m)")
    return AntiRollBar(float(rate))


@numba.njit
def interpolate(xs, ys, x):
    """``ys`` at ``x`` linearly between the points ``xs`` (increasing), extended linearly."""
    n = xs.shape[0]
    i = 0
    while i < n - 2 and x >= xs[i + 1]:
        i += 1
    return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])


class CompiledStrutElements:
    """The elements of every corner on the strut joints ``joints`` (ids, one per ``corners``
    entry) of ``model``, and the ``bars`` (left joint id, right joint id, bar, design motion
    ratio), as one compiled passive-force element registered for ``data``. A joint with a damper
    table has its ``implicit_damping`` in the model already (``assembly``); this adds the rest."""

    def __init__(self, model, data, joints: list[int], corners: list[StrutElements], bars=()):
        self.data = data

        def address(joint):
            return int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])

        curves = []  # (qpos address, dof address, kind, clearance, curve)
        for joint, elements in zip(joints, corners, strict=True):
            for kind, stop in ((1, elements.bump), (-1, elements.rebound)):
                if stop is not None:
                    curves.append((*address(joint), kind, stop.clearance, stop.curve))
            if elements.damper is not None:  # less the joint's own linear damping
                damper, c = elements.damper, elements.implicit_damping
                rest = tuple(f - c * v for v, f in zip(damper.x, damper.y, strict=True))
                curves.append((*address(joint), 0, 0.0, Curve(damper.x, rest)))
        couplings = [  # (left qpos, left dof, right qpos, right dof, strut roll rate k_s)
            (*address(left), *address(right), bar.roll_rate / ratio**2)
            for left, right, bar, ratio in bars
        ]
        self.active = bool(curves or couplings)
        if self.active:
            self._callback = _compile(data, curves, couplings)
            passive_callbacks.register(self, data, self._callback.address)


def _compile(data, curves, couplings):
    """The cfunc adding each curve's force (module docstring) to ``qfrc_passive``, ``kind`` 1 a
    bump stop, -1 a rebound stop, 0 a damper; and each coupling's (an anti-roll bar)."""
    qpos, qvel, qfrc = (a.ctypes.data for a in (data.qpos, data.qvel, data.qfrc_passive))
    nq, nv = data.qpos.shape[0], data.qvel.shape[0]
    n, width = len(curves), max((len(c[4].x) for c in curves), default=2)
    # arrays, not tuples, so that an empty set compiles too (numba freezes them as constants)
    adr = np.array([c[:3] for c in curves], dtype=np.int64).reshape(n, 3)  # qpos, dof, kind
    clearances = np.array([c[3] for c in curves], dtype=float)
    sizes = np.array([len(c[4].x) for c in curves], dtype=np.int64)
    xs, ys = np.zeros((n, width)), np.zeros((n, width))
    for i, c in enumerate(curves):
        xs[i, : sizes[i]], ys[i, : sizes[i]] = c[4].x, c[4].y
    bar_adr = np.array([b[:4] for b in couplings], dtype=np.int64).reshape(len(couplings), 4)
    bar_rates = np.array([b[4] for b in couplings], dtype=float)

    @numba.cfunc("void(voidptr, voidptr)")
    def strut_forces(model_ptr, data_ptr):
        q = numba.carray(double_pointer(qpos), (nq,))
        v = numba.carray(double_pointer(qvel), (nv,))
        f = numba.carray(double_pointer(qfrc), (nv,))
        for i in range(n):
            qi, vi, kind, m = adr[i, 0], adr[i, 1], adr[i, 2], sizes[i]
            if kind == 0:  # the damper resists the extension rate
                f[vi] -= interpolate(xs[i, :m], ys[i, :m], v[vi])
                continue
            beyond = -kind * q[qi] - clearances[i]  # past the clearance toward the stop
            if beyond > 0.0:
                f[vi] += kind * interpolate(xs[i, :m], ys[i, :m], beyond)
        for i in range(bar_adr.shape[0]):  # left qpos, left dof, right qpos, right dof
            twist = 0.5 * bar_rates[i] * (q[bar_adr[i, 0]] - q[bar_adr[i, 2]])
            f[bar_adr[i, 1]] -= twist
            f[bar_adr[i, 3]] += twist

    return strut_forces


def for_car(params, model, data, motion_ratios: dict[str, float]) -> CompiledStrutElements | None:
    """The strut elements of the multibody car of ``params`` (``model``, ``data``; its design
    ``motion_ratios`` per corner), registered for ``data``; None when it has none."""
    tables = params.tables["multibody"]
    corners, bars = [], []
    for a in AXLES:
        table = tables[a]
        corners += [from_axle_table(table, a, params.path)] * 2
        bar = anti_roll_bar(table, a, params.path)
        if bar is not None:
            left, right = (f"{a[0]}l", f"{a[0]}r")
            joints = [model.joint(f"strut_{c}").id for c in (left, right)]
            bars.append((*joints, bar, motion_ratios[left]))
    joints = [model.joint(f"strut_{c}").id for c in CORNERS]
    elements = CompiledStrutElements(model, data, joints, corners, bars)
    return elements if elements.active else None
