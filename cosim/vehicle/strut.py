"""The coil-over strut of a corner: spring, damper, the suspension actuator's mount, and the
motion-ratio table that maps forces between the strut and the wheel centre.

MJCF: ``strut_body_c`` on two hinges (``mount_a_c``, ``mount_b_c``, both normal to the strut
axis, so the strut cannot spin) at the top mount (chassis), ``strut_rod_c`` on the slide
``strut_c`` along the strut (qpos = extension from design, m) with the spring ``stiffness``,
``springref`` (preload) and ``damping``; ``connect`` ``strut_end_c`` closes the rod's end to the
template's body at ``strut_bottom`` (``end_xml``). ``act_c``: motor on ``strut_c``, positive
ctrl extends the strut (pushes the body up and the wheel down).

Calibration (``calibrate``, at design height, on the kinematics model): with the motion ratio
MR = -d(strut extension)/d(wheel-centre rise), its slope dMR/dz, W the effective unsprung
weight of the corner and F_tire the static tire load, ``F0 = (F_tire - W) / MR``,
``k = (K_wheel - F0*dMR/dz - dW/dz) / MR^2``, ``c = C_wheel / MR^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from cosim.vehicle import bushing
from cosim.vehicle.geometry import inertial, unit, vec
from cosim.vehicle.linkage import corner_statics, solve_travel

CALIBRATION_TRAVEL_M = 0.005  # +- wheel travel for the motion-ratio slope at design
#: the motion-ratio table's travel grid (m, extension positive): +-MOTION_RATIO_RANGE_M in steps
MOTION_RATIO_RANGE_M = 0.10
MOTION_RATIO_STEP_M = 0.005
#: the strut's keys in an axle table (chassis frame at design, left side) and their shapes
TABLE = {
    "strut_top": (3,),
    "strut_bottom": (3,),
    "strut_body_mass": (),
    "strut_rod_mass": (),
    "strut_inertia": (3,),
}


@dataclass(frozen=True)
class StrutSetting:
    """Strut spring/damper of one corner, set at design height."""

    rate: float  # N/m along the strut
    damping: float  # N s/m along the strut
    preload: float  # N, static strut force (extension positive)
    motion_ratio: float  # -d(strut extension)/d(wheel-centre rise)
    motion_ratio_slope: float  # dMR/dz, 1/m
    unsprung_weight: float  # N, effective unsprung weight at the wheel centre
    #: motion ratio at wheel travel -MOTION_RATIO_RANGE_M, ..., +MOTION_RATIO_RANGE_M (extension
    #: positive, steps of MOTION_RATIO_STEP_M), from the kinematics with the chassis fixed
    motion_ratio_table: tuple[float, ...] = ()


#: the setting the kinematics model is built with (its spring, damper and preload do not matter)
NOMINAL = StrutSetting(1e5, 1e3, 0.0, 1.0, 0.0, 0.0)


def _mount_axes(top, bottom) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    axis = unit(np.subtract(bottom, top))
    e1 = unit(np.cross(axis, [1.0, 0.0, 0.0]))
    return axis, e1, np.cross(axis, e1)


def body_xml(c: str, top, bottom, geo: dict, strut: StrutSetting, top_mount=None) -> str:
    """The strut bodies of corner ``c`` from ``top`` (chassis) to ``bottom`` (chassis frame);
    ``top_mount`` (``bushing.TopMount``): a compliant top mount, None: rigid."""
    axis, e1, e2 = _mount_axes(top, bottom)
    length = bottom - top
    springref = strut.preload / strut.rate
    mount = bushing.top_mount_xml(c, axis, top_mount) if top_mount is not None else ""
    return f"""
      <body name="strut_body_{c}" pos="{vec(top)}">
        {inertial(0.3 * length, geo["strut_body_mass"], geo["strut_inertia"])}{mount}
        <joint name="mount_a_{c}" type="hinge" axis="{vec(e1)}"/>
        <joint name="mount_b_{c}" type="hinge" axis="{vec(e2)}"/>
        <geom type="capsule" fromto="0 0 0 {vec(0.55 * length)}" size="0.04" rgba=".8 .6 .1 1"/>
        <body name="strut_rod_{c}">
          {inertial(0.7 * length, geo["strut_rod_mass"], geo["strut_inertia"])}
          <joint name="strut_{c}" type="slide" axis="{vec(axis)}" stiffness="{strut.rate:.9g}"
                 springref="{springref:.9g}" damping="{strut.damping:.9g}"/>
          <geom type="capsule" fromto="{vec(0.45 * length)} {vec(length)}" size="0.02"
                rgba=".7 .7 .7 1"/>
        </body>
      </body>"""


def end_xml(c: str, top, bottom, body: str) -> str:
    """The ``connect`` closing the rod's end at ``bottom`` to the template's ``body``."""
    return f"""
    <connect name="strut_end_{c}" body1="strut_rod_{c}" body2="{body}"
             anchor="{vec(bottom - top)}"/>"""


def actuator_xml(c: str) -> str:
    return f'\n    <motor name="act_{c}" joint="strut_{c}"/>'


def calibrate(kin, data, c: str, wheel_rate: float, wheel_damping: float, static_load: float):
    """Rate, damping, preload, motion ratio, its slope and the unsprung weight of corner ``c``
    (module docstring) from the kinematics model ``kin`` (chassis fixed), as ``StrutSetting``
    fields in order (the table is ``motion_ratio_table``'s)."""
    samples = []
    for rise in (-CALIBRATION_TRAVEL_M, 0.0, CALIBRATION_TRAVEL_M):
        data.qpos[:] = kin.qpos0
        solve_travel(kin, data, c, rise)
        samples.append(corner_statics(kin, data, c))
    (mr_lo, w_lo), (mr, weight), (mr_hi, w_hi) = samples
    slope = (mr_hi - mr_lo) / (2 * CALIBRATION_TRAVEL_M)
    weight_slope = (w_hi - w_lo) / (2 * CALIBRATION_TRAVEL_M)
    preload = (static_load - weight) / mr
    rate = (wheel_rate - preload * slope - weight_slope) / mr**2
    damping = wheel_damping / mr**2
    return rate, damping, preload, mr, slope, weight


# -- motion-ratio table -----------------------------------------------------------------------


def motion_ratio_travels() -> np.ndarray:
    """The wheel travels (m, extension positive) of ``StrutSetting.motion_ratio_table``."""
    n = round(MOTION_RATIO_RANGE_M / MOTION_RATIO_STEP_M)
    return np.arange(-n, n + 1) * MOTION_RATIO_STEP_M


def motion_ratio_table(model, data, corner: str) -> tuple[float, ...]:
    """Motion ratio of ``corner`` at each of ``motion_ratio_travels`` (chassis fixed; a travel
    of +x is a wheel rise of -x), solved outwards from design so each pose starts near the
    last."""
    travels = motion_ratio_travels()
    ratios = np.zeros(len(travels))
    mid = len(travels) // 2
    for order in (range(mid, len(travels)), range(mid, -1, -1)):
        data.qpos[:] = model.qpos0
        for i in order:
            solve_travel(model, data, corner, -float(travels[i]))
            ratios[i] = corner_statics(model, data, corner)[0]
    return tuple(ratios.tolist())


def motion_ratio_at(table: tuple[float, ...], travel: float) -> float:
    """Reference lookup: the table read linearly at ``travel`` (m), held at its end values
    beyond them; NaN (a diverging run, which the master stops) reads the first entry."""
    if travel != travel:
        return float(table[0])
    return float(np.interp(travel, motion_ratio_travels(), table))


@numba.njit
def _interpolate(table, first, per_step, top, travel) -> float:
    """``table`` (padded by one end value) read linearly at ``travel``, from the grid's
    ``first`` travel in steps of ``1/per_step``, held at its ends (index ``top``); NaN reads
    the first entry."""
    u = (travel - first) * per_step
    if not 0.0 <= u < top:  # beyond the table's ends, or NaN
        u = top if u >= top else 0.0
    j = int(u)
    return table[j] + (u - j) * (table[j + 1] - table[j])


@numba.njit
def _ratios_at(tables, first, per_step, top, travels, ratios) -> None:
    for i in range(tables.shape[0]):
        ratios[i] = _interpolate(tables[i], first, per_step, top, travels[i])


@numba.njit
def _forces_to_wheel(tables, first, per_step, top, out, travel_index, force_index, strut_per_wheel):
    for i in range(tables.shape[0]):
        ratio = _interpolate(tables[i], first, per_step, top, out[travel_index[i]])
        out[force_index[i]] *= ratio
        strut_per_wheel[i] = 1.0 / ratio


class MotionRatios:
    """Fast path of ``motion_ratio_at`` for every corner at once (called at each exchange):
    compiled kernels over the tables as one array, each padded with its end value so the upper
    neighbour always exists. Agrees with the reference to rounding
    (``tests/test_rig_frame.py``)."""

    def __init__(self, tables: list[tuple[float, ...]]):
        self._tables = np.array([list(table) + [table[-1]] for table in tables], dtype=float)
        travels = motion_ratio_travels()
        self._first, self._top = float(travels[0]), len(travels) - 1
        self._per_step = 1.0 / MOTION_RATIO_STEP_M
        self.design = [float(table[len(table) // 2]) for table in tables]

    def at(self, travels) -> np.ndarray:
        """The motion ratio of each corner at its wheel travel (m, extension positive)."""
        ratios = np.empty(len(self._tables))
        travels = np.asarray(travels, dtype=np.float64)
        _ratios_at(self._tables, self._first, self._per_step, self._top, travels, ratios)
        return ratios

    def to_wheel(
        self,
        out: np.ndarray,
        travel_index: np.ndarray,
        force_index: np.ndarray,
        strut_per_wheel: np.ndarray,
    ) -> None:
        """In place, per corner ``i``: with the motion ratio at the travel ``out[travel_index[i]]``
        (as ``at``), ``out[force_index[i]] *= ratio`` (a strut force becomes the wheel-centre
        force) and ``strut_per_wheel[i] = 1/ratio``."""
        _forces_to_wheel(
            self._tables,
            self._first,
            self._per_step,
            self._top,
            out,
            travel_index,
            force_index,
            strut_per_wheel,
        )
