"""The master loop's fast path for the flagship's parts: whole exchanges in one compiled call.

``Master.exchange`` (``cosim.loop``) is the reference. It makes a few dozen Python calls between
each two ``mj_step``: the measurement map, the fuzzy and PID controllers, the command hold, the
pads and the actuator bank of every physics step, the divergence checks. However little each
does, the Python code and MuJoCo's evict each other from the caches, and the loop runs at about
two thirds of the bare ``mj_step`` rate. Where every part of an exchange has a compiled form,
``CompiledExchanges`` runs the exchanges in one numba function, ``_run_block``, that calls
MuJoCo's C ``mj_step`` itself, with the checks of the reference in it: the master's bounds check
every ``BOUNDS_BLOCK`` exchanges, the plant's warning check after every interval and its
loop-closure samples. It returns to Python only where Python must act: to raise (a check
failed), to check a full block of closure samples (``MultibodyPlant._check_samples``), to call
the progress callback, and for the last exchange (``Master.exchange``).

Parts with a compiled form (``for_master`` returns None for any other combination):

- plant: ``MultibodyPlant`` on the four-post rig (no body loaders) with the contact tires or the
  Magic Formula tires (their force element runs inside ``mj_step``; their relaxed slips are
  stepped by ``tire_force.relax``), measuring on the step it integrates (``step_first``);
- actuators: the hydraulic bank (``HydraulicActuator``, linear or nonlinear), stepped by its own
  compiled kernels (``cosim.actuators``);
- controller: the PID force-tracking loop (``ForceTrackingLoop``) around the two-loop fuzzy
  controller (``TwoLoopFuzzy``; its surfaces are looked up as ``CompiledMamdani.evaluate``);
- master: no measurement delay and no sensor noise.

Each exchange does what ``Master.exchange`` does with these parts, the same arithmetic in the
same order (numba without fast-math: IEEE operations as Python's), so the records and the
parts' states are the same to the bit (``tests/test_compiled_exchange.py``). MuJoCo's own fields
that the bindings give only by value (``opt.disableflags``, to switch the sensors off between
measurements as the reference does) or as a fresh view (``efc_pos``) are reached at the
addresses ``cosim.mujoco_fields`` finds; without them, or without MuJoCo's library beside the
bindings, every exchange is the reference's.

Divergence: it is reported at the same time, with the same rows kept, as by the reference. A
non-finite sensor value reaches only the measurements made from it here (the reference's matrix
product spreads it to all of them: 0 * NaN), so the report names the measurement it came in by.
A MuJoCo *error* (not a warning) inside the compiled loop would end the process instead of
raising; MuJoCo raises none for this car's fixed-size model.

Compiling the loop takes about 15 s, so numba caches it beside this module (``__pycache__``). Its
cache sees changes to this file only, not to the kernels it calls in ``cosim.actuators``,
``cosim.vehicle.strut`` and ``cosim.vehicle.tire_force``: after changing those, delete
``cosim/__pycache__/compiled_exchange*`` (the tests here, which compare with the reference, fail
until then).
"""

from __future__ import annotations

import ctypes
import functools
import math
import sys
from pathlib import Path
from typing import NamedTuple

import mujoco
import numba
import numpy as np

from controllers.fuzzy import CompiledMamdani, TwoLoopFuzzy
from controllers.pid import ForceTrackingLoop
from cosim import mujoco_fields
from cosim.actuators import HydraulicActuator, _linear_bank_step, _nonlinear_bank_step
from cosim.loop import BOUNDS_BLOCK, PROGRESS_EVERY, Master
from cosim.plants.multibody import MultibodyPlant
from cosim.vehicle import tire_force
from cosim.vehicle.passive_callbacks import (
    call_model_data,
    double_pointer,
    int32_pointer,
    int64_pointer,
)
from cosim.vehicle.strut import _forces_to_wheel
from cosim.vehicle.tire_force import relax

#: why ``_run_block`` returned: it reached ``k_stop``; the master's bounds check failed (or a
#: measurement is not finite); a new MuJoCo warning; a full block of closure samples to check
BLOCK_DONE, OUT_OF_BOUNDS, WARNING, SAMPLES_FULL = 0, 1, 2, 3
#: ``counters`` entries, the state the kernel and Python share: the plant's step index, its
#: next closure-sample step, samples in its block, poses kept, exchanges to the next pose, the
#: master's first unchecked row, whether the tires' slips have inputs to relax with
STEP, NEXT_SAMPLE, FILL, N_POSES, POSE_WAIT, CHECKED, TIRES_VALID = range(7)
_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


@functools.cache
def _mj_step_address() -> int | None:
    """The address of MuJoCo's C ``mj_step`` in the library the bindings load, None if the
    library is not found beside them."""
    names = {"linux": "libmujoco.so*", "darwin": "libmujoco*.dylib", "win32": "mujoco.dll"}
    found = sorted(Path(mujoco.__file__).parent.glob(names.get(sys.platform, "libmujoco.so*")))
    if not found:
        return None
    return ctypes.cast(ctypes.CDLL(str(found[0])).mj_step, ctypes.c_void_p).value


class ControllerArrays(NamedTuple):
    """``ForceTrackingLoop`` around ``TwoLoopFuzzy`` as arrays (``_controller_step``)."""

    bounce: np.ndarray  # the bounce surface, float64 (``CompiledMamdani``)
    bounce_geometry: np.ndarray  # its (grid points, e low, e high, e scale, ec low, ...)
    pitch: np.ndarray
    pitch_geometry: np.ndarray
    #: ku_z, ke_z, kec_z, ku_phi, ke_phi, kec_phi, a, b, per corner, flow feed-forward
    gains: np.ndarray
    is_front: np.ndarray  # per outer command (corner): 1 at the front axle
    channels: np.ndarray  # per PID channel: outer command, force and strut-velocity index in y
    scales: np.ndarray  # per PID channel: strut per wheel
    pid: np.ndarray  # keep, gain, kp, ki, tracking gain, lag a, lead, back, output limit
    integral: np.ndarray  # the PID's state per channel
    derivative: np.ndarray
    lagged: np.ndarray
    previous: np.ndarray


class PlantArrays(NamedTuple):
    """The multibody car on the rig with its hydraulic bank as arrays and views of its
    ``MjData`` (``_run_block``)."""

    #: mj_step, the MjModel, the MjData, opt.disableflags, the efc_pos field
    addresses: np.ndarray
    counters: np.ndarray  # STEP, ... (module constants), shared with Python
    #: physics steps, interval steps, closure-sample period, warnings so far, commands,
    #: nonlinear bank, its sub-steps, pose stride, disable flags, closure rows start, stop,
    #: Magic Formula tires, their held vertical force's column
    ints: np.ndarray
    sensordata: np.ndarray
    rows: np.ndarray  # per measurement: its (at most two) sensordata indices, -1 none
    signs: np.ndarray  # their weights, +-1
    offset: np.ndarray
    angles: np.ndarray  # static pitch and roll
    indices: np.ndarray  # the CG quaternion in sensordata, pitch and roll in the measurements
    ratio_tables: np.ndarray  # ``strut.MotionRatios``
    ratio_axis: np.ndarray  # its first travel, steps per metre, last index
    travel_index: np.ndarray
    force_index: np.ndarray
    strut_per_wheel: np.ndarray
    pads: np.ndarray  # pad centre heights per physics step and corner (``rig.PostRig``)
    mocap_pos: np.ndarray  # views of MjData: the pads' positions, the struts' ctrl, velocities
    ctrl: np.ndarray
    commands: np.ndarray  # the held commands
    velocity: np.ndarray
    state: np.ndarray  # the bank's state (forces, spools)
    coefficients: np.ndarray  # the bank's per-dt coefficients
    warnings: np.ndarray  # MjData's warning counters
    poses: np.ndarray  # ``capture_poses``'s arrays and MjData's xpos, xquat
    quaternions: np.ndarray
    xpos: np.ndarray
    xquat: np.ndarray
    closure_block: np.ndarray  # the plant's block of closure samples and their steps
    block_steps: np.ndarray
    #: the Magic Formula tires (no rows with the contact tire): the rig's road and its rate
    #: per physics step and corner, the tires' road, relaxed slips and held values
    #: (``tire_force.MagicFormulaTires``), their static loads and measurement indices
    road: np.ndarray
    road_rate: np.ndarray
    tire_road: np.ndarray
    slips: np.ndarray
    held: np.ndarray
    static_loads: np.ndarray
    tire_load_index: np.ndarray


class MasterArrays(NamedTuple):
    measurements: np.ndarray  # the record's
    outputs: np.ndarray  # commands then monitor, per exchange
    seen_index: np.ndarray  # the controller's measurements in the plant's
    bounds: np.ndarray  # per measurement (``loop.physical_bounds``)


#: each field's view in the kernel (``_views``): f/i/w float64/int64/int32, and its dimensions
PLANT_KINDS = (
    "i1", "i1", "i1", "f1", "i2", "f2", "f1", "f1", "i1", "f2", "f1", "i1", "i1", "f1", "f2",
    "f2", "f1", "f1", "f1", "f2", "f1", "w1", "f3", "f3", "f2", "f2", "f2", "i1", "f2", "f2",
    "f2", "f2", "f2", "f1", "i1",
)  # fmt: skip
CONTROLLER_KINDS = ("f1", "f1", "f1", "f1", "f1", "i1", "i2", "f1", "f1", "f1", "f1", "f1", "f1")
MASTER_KINDS = ("f2", "f2", "i1", "f1")
_DTYPES = {"f": np.float64, "i": np.int64, "w": np.int32}


def _table(arrays: NamedTuple, kinds: tuple[str, ...]) -> np.ndarray:
    """The arrays of ``arrays`` as one table for the kernel: per field (address, shape padded
    with 1 to three dimensions, first-axis stride in elements). numba unboxes every array it
    is given at every call, about 0.3 us each; a table is one array, from which the kernel
    rebuilds the views (``_plant_views`` and the others, field by field as ``kinds``). The
    table holds addresses only: the caller keeps ``arrays``."""
    rows = []
    for name, array, kind in zip(arrays._fields, arrays, kinds, strict=True):
        dtype, ndim = _DTYPES[kind[0]], int(kind[1])
        contiguous = array.ndim == 1 or array.flags.c_contiguous
        if array.dtype != dtype or array.ndim != ndim or not contiguous:
            raise ValueError(f"{name}: {array.dtype} {array.shape}, the kernel views {kind}")
        shape = [*array.shape, 1, 1][:3]
        stride = max(array.strides[0] // array.itemsize, 1) if ndim == 1 else 0  # empty: 0
        rows.append([array.ctypes.data, *shape, stride])
    return np.array(rows, dtype=np.int64)


@numba.njit(inline="always")
def _f1(t, i):
    return numba.carray(double_pointer(t[i, 0]), (t[i, 1] * t[i, 4],))[:: t[i, 4]]


@numba.njit(inline="always")
def _f2(t, i):
    return numba.carray(double_pointer(t[i, 0]), (t[i, 1], t[i, 2]))


@numba.njit(inline="always")
def _f3(t, i):
    return numba.carray(double_pointer(t[i, 0]), (t[i, 1], t[i, 2], t[i, 3]))


@numba.njit(inline="always")
def _i1(t, i):
    return numba.carray(int64_pointer(t[i, 0]), (t[i, 1] * t[i, 4],))[:: t[i, 4]]


@numba.njit(inline="always")
def _i2(t, i):
    return numba.carray(int64_pointer(t[i, 0]), (t[i, 1], t[i, 2]))


@numba.njit(inline="always")
def _w1(t, i):
    return numba.carray(int32_pointer(t[i, 0]), (t[i, 1] * t[i, 4],))[:: t[i, 4]]


@numba.njit(cache=True)
def _plant_views(t):
    """``PlantArrays`` from its table (the views as ``PLANT_KINDS``)."""
    return PlantArrays(
        _i1(t, 0), _i1(t, 1), _i1(t, 2), _f1(t, 3), _i2(t, 4), _f2(t, 5), _f1(t, 6), _f1(t, 7),
        _i1(t, 8), _f2(t, 9), _f1(t, 10), _i1(t, 11), _i1(t, 12), _f1(t, 13), _f2(t, 14),
        _f2(t, 15), _f1(t, 16), _f1(t, 17), _f1(t, 18), _f2(t, 19), _f1(t, 20), _w1(t, 21),
        _f3(t, 22), _f3(t, 23), _f2(t, 24), _f2(t, 25), _f2(t, 26), _i1(t, 27), _f2(t, 28),
        _f2(t, 29), _f2(t, 30), _f2(t, 31), _f2(t, 32), _f1(t, 33), _i1(t, 34),
    )  # fmt: skip


@numba.njit(cache=True)
def _controller_views(t):
    """``ControllerArrays`` from its table (``CONTROLLER_KINDS``)."""
    return ControllerArrays(
        _f1(t, 0), _f1(t, 1), _f1(t, 2), _f1(t, 3), _f1(t, 4), _i1(t, 5), _i2(t, 6), _f1(t, 7),
        _f1(t, 8), _f1(t, 9), _f1(t, 10), _f1(t, 11), _f1(t, 12),
    )  # fmt: skip


@numba.njit(cache=True)
def _master_views(t):
    """``MasterArrays`` from its table (``MASTER_KINDS``)."""
    return MasterArrays(_f2(t, 0), _f2(t, 1), _i1(t, 2), _f1(t, 3))


@numba.njit(cache=True)
def _surface(flat, geometry, e, ec):
    """``CompiledMamdani.evaluate``: ``geometry`` is (grid points, e low, e high, e scale, ec
    low, ec high, ec scale), ``flat`` the surface as float64."""
    n = int(geometry[0])
    last_node, last_cell = n - 1.0, n - 2
    if e <= geometry[1]:
        x = 0.0
    elif e >= geometry[2]:
        x = last_node
    else:
        x = (e - geometry[1]) * geometry[3]
    if ec <= geometry[4]:
        y = 0.0
    elif ec >= geometry[5]:
        y = last_node
    else:
        y = (ec - geometry[4]) * geometry[6]
    i = int(x)
    j = int(y)
    if i > last_cell:
        i = last_cell
    if j > last_cell:
        j = last_cell
    fx = x - i
    fy = y - j
    k = i * n + j
    v00 = flat[k]
    v01 = flat[k + 1]
    v10 = flat[k + n]
    v11 = flat[k + n + 1]
    return v00 + fx * (v10 - v00) + fy * (v01 - v00) + fx * fy * (v00 - v01 - v10 + v11)


@numba.njit(cache=True)
def _controller_step(y, dt, c, commands, monitor):
    """``ForceTrackingLoop.step`` around ``TwoLoopFuzzy.step`` on the seen measurements ``y``:
    the valve commands into ``commands``, the monitor (fuzzy heave force, pitch moment, then
    the force demands) into ``monitor``."""
    g, pid = c.gains, c.pid
    ku_z, ke_z, kec_z, ku_phi, ke_phi, kec_phi = g[0], g[1], g[2], g[3], g[4], g[5]
    a, b, per_corner, feedforward = g[6], g[7], g[8], g[9]
    heave_force = ku_z * _surface(c.bounce, c.bounce_geometry, y[0] * ke_z, y[1] * kec_z)
    pitch_moment = ku_phi * _surface(c.pitch, c.pitch_geometry, y[2] * ke_phi, y[3] * kec_phi)
    monitor[0] = heave_force
    monitor[1] = pitch_moment
    front = (b * heave_force - pitch_moment) * per_corner
    rear = (a * heave_force + pitch_moment) * per_corner
    keep, gain, kp, ki, tracking = pid[0], pid[1], pid[2], pid[3], pid[4]
    lag, lead, back, limit = pid[5], pid[6], pid[7], pid[8]
    integral, derivative, lagged, previous = c.integral, c.derivative, c.lagged, c.previous
    for i in range(c.channels.shape[0]):
        demand = front if c.is_front[c.channels[i, 0]] else rear
        monitor[2 + i] = demand
        error = (demand - y[c.channels[i, 1]]) * c.scales[i]
        flow = feedforward * y[c.channels[i, 2]]
        rate = keep * derivative[i] + gain * (error - previous[i])
        derivative[i] = rate
        previous[i] = error
        target = kp * error + integral[i] + rate
        target += flow
        raw = lead * target - back * lagged[i]
        output = -limit if raw < -limit else limit if raw > limit else raw
        reached = lag * lagged[i] + (1.0 - lag) * output
        lagged[i] = reached
        integral[i] += dt * (ki * error + tracking * (reached - target))
        commands[i] = output


@numba.njit(cache=True)
def _measure(p, out):
    """``MultibodyPlant._measure`` of the contact-tire car on the rig into ``out``."""
    sensordata = p.sensordata
    for r in range(out.shape[0]):  # each row: at most two +-1 weights (the sum is exact)
        value = 0.0
        for t in range(p.rows.shape[1]):
            if p.rows[r, t] >= 0:
                value += p.signs[r, t] * sensordata[p.rows[r, t]]
        out[r] = value - p.offset[r]
    q = p.indices[0]
    w, x, y, z = sensordata[q], sensordata[q + 1], sensordata[q + 2], sensordata[q + 3]
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    r20 = -1.0 if r20 < -1.0 else 1.0 if r20 > 1.0 else r20
    out[p.indices[1]] = -math.asin(r20) - p.angles[0]
    out[p.indices[2]] = math.atan2(r21, r22) - p.angles[1]
    for i in range(p.tire_load_index.shape[0]):
        out[p.tire_load_index[i]] = p.held[i, p.ints[12]] - p.static_loads[i]
    axis = p.ratio_axis
    _forces_to_wheel(
        p.ratio_tables, axis[0], axis[1], int(axis[2]), out, p.travel_index, p.force_index,
        p.strut_per_wheel,
    )  # fmt: skip


@numba.njit(cache=True)
def _step_actuators(p):
    """``HydraulicActuator.step`` over one physics step with the held commands."""
    if p.ints[5]:
        _nonlinear_bank_step(p.coefficients, p.ints[6], p.commands, p.velocity, p.state)
    else:
        _linear_bank_step(p.coefficients, p.commands, p.velocity, p.state)


@numba.njit(cache=True)
def _physics_step(p, step, sensors, dt):
    """Physics step ``step``'s inputs (pads, the Magic Formula tires' road and their slips
    relaxed over the last step ``dt``, actuator forces) and its ``mj_step``, with or without
    the sensors."""
    for c in range(p.pads.shape[1]):
        p.mocap_pos[c, 2] = p.pads[step, c]
    if p.ints[11]:
        for c in range(p.tire_road.shape[0]):
            p.tire_road[c, 0] = p.road[step, c]
            p.tire_road[c, 1] = p.road_rate[step, c]
        if p.counters[TIRES_VALID]:
            relax(p.slips, p.held, dt)
        p.counters[TIRES_VALID] = 1
    for c in range(p.ctrl.shape[0]):
        p.ctrl[c] = p.state[0, c]
    flags = numba.carray(int32_pointer(p.addresses[3]), (1,))
    flags[0] = p.ints[8] if sensors else p.ints[8] | _NO_SENSORS
    call_model_data(p.addresses[0], p.addresses[1], p.addresses[2])
    flags[0] = p.ints[8]


@numba.njit(cache=True)
def _within(rows, bounds):
    """``Master._check_bounds``'s test: every |value| of ``rows`` within ``bounds``."""
    for r in range(rows.shape[0]):
        for j in range(rows.shape[1]):
            if not abs(rows[r, j]) <= bounds[j]:
                return False
    return True


@numba.njit(cache=True)
def _keep_sample(p, step):
    """``MultibodyPlant._sample_constraints``'s copy: the last step's closure residuals (at
    ``efc_pos``'s address now: it moves with the contacts) into the next row of the block."""
    start = numba.carray(int64_pointer(p.addresses[4]), (1,))[0]  # the pointer field's value
    efc_pos = numba.carray(double_pointer(start), (p.ints[10],))
    fill = p.counters[FILL]
    p.closure_block[fill] = efc_pos[p.ints[9] : p.ints[10]]
    p.block_steps[fill] = step
    p.counters[FILL] = fill + 1


@numba.njit(cache=True, nogil=True)
def _run_block(k, k_stop, interval, dt, plant_table, controller_table, master_table):
    """Exchanges ``k`` .. at most ``k_stop - 1``, each as ``Master.exchange`` on the parts of
    the module docstring, then the end of its interval as ``MujocoPlant._end_interval``.
    Returns the next exchange and why it returned; after ``OUT_OF_BOUNDS`` the returned
    exchange is measured but not done (the controller has not seen it)."""
    p = _plant_views(plant_table)
    c = _controller_views(controller_table)
    m = _master_views(master_table)
    counters, ints = p.counters, p.ints
    n_steps, n_sub, sample_steps, warning_count = ints[0], ints[1], ints[2], ints[3]
    n_commands = ints[4]
    seen = np.empty(m.seen_index.shape[0])
    while k < k_stop:
        step = counters[STEP]
        _physics_step(p, min(step, n_steps - 1), True, dt)  # the measurement's (step_first)
        row = m.measurements[k]
        _measure(p, row)
        if counters[N_POSES] < p.poses.shape[0]:
            if counters[POSE_WAIT] == 0:
                p.poses[counters[N_POSES]] = p.xpos
                p.quaternions[counters[N_POSES]] = p.xquat
                counters[N_POSES] += 1
                counters[POSE_WAIT] = ints[7]
            counters[POSE_WAIT] -= 1
        total = 0.0
        for j in range(seen.shape[0]):
            seen[j] = row[m.seen_index[j]]
            total += seen[j]
        if not math.isfinite(total) or k - counters[CHECKED] >= BOUNDS_BLOCK - 1:
            if not _within(m.measurements[counters[CHECKED] : k + 1], m.bounds):
                return k, OUT_OF_BOUNDS
            counters[CHECKED] = k + 1
        out = m.outputs[k]
        _controller_step(seen, interval, c, out[:n_commands], out[n_commands:])
        p.commands[:] = out[:n_commands]
        _step_actuators(p)  # the interval's first step is the measurement's
        for s in range(1, n_sub):
            _physics_step(p, step + s, False, dt)
            _step_actuators(p)
        step += n_sub
        counters[STEP] = step
        k += 1
        if p.warnings.sum() > warning_count:
            return k, WARNING
        if step >= counters[NEXT_SAMPLE] or step >= n_steps - 1:
            counters[NEXT_SAMPLE] = step + sample_steps
            _keep_sample(p, step)
            if counters[FILL] == p.closure_block.shape[0] or step >= n_steps - 1:
                return k, SAMPLES_FULL
    return k, BLOCK_DONE


def _surface_arrays(surface: CompiledMamdani) -> tuple[np.ndarray, np.ndarray]:
    """A surface's values as float64 (exactly its float32 ones) and its lookup geometry."""
    geometry = [surface.grid_points, surface._e_lo, surface._e_hi, surface._e_scale]
    geometry += [surface._ec_lo, surface._ec_hi, surface._ec_scale]
    return np.asarray(surface._flat, dtype=np.float64), np.array(geometry, dtype=float)


def _sparse_rows(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of the measurement map its sensordata indices and weights (at most two)."""
    rows = np.full((len(weights), 2), -1, dtype=np.int64)
    signs = np.zeros((len(weights), 2))
    for r, row in enumerate(weights):
        nonzero = np.flatnonzero(row)
        if len(nonzero) > 2 or not np.all(np.abs(row[nonzero]) == 1.0):
            raise ValueError(f"measurement row {r} is not at most two weights of +-1")
        rows[r, : len(nonzero)] = nonzero
        signs[r, : len(nonzero)] = row[nonzero]
    return rows, signs


class CompiledExchanges:
    """The exchanges of one ``Master`` run by ``_run_block`` (``for_master`` decides whether
    its parts allow it). ``drive`` runs exchanges 0 .. n-1; ``cosim.loop.drive`` runs the
    last one (``Master.exchange``) after it."""

    def __init__(self, master: Master, addresses: list[int]):
        self.master = master
        plant, controller = master.plant, master.controller
        self.plant, self.controller = plant, controller
        self._pid, self._outer = controller.pid, controller.outer
        self._addresses = addresses  # mj_step, opt.disableflags, the efc_pos field
        self.counters = np.zeros(7, dtype=np.int64)
        self._ints = np.zeros(13, dtype=np.int64)
        self._pid_state = np.zeros((4, self._pid.channels))
        self._master_arrays = MasterArrays(
            master.record.measurements,
            master._outputs,
            master.meas_idx.astype(np.int64),
            master.bounds,
        )
        self._master = _table(self._master_arrays, MASTER_KINDS)
        # compile the loop (or load it from numba's cache) now, not inside the timed loop
        self._load()
        _run_block(0, 0, master.interval, plant.dt, self._plant, self._controller, self._master)

    def _load(self) -> None:
        """The kernel's arrays and tables from the parts, then their state (``_load_state``)."""
        master, plant, pid, outer = self.master, self.plant, self._pid, self._outer
        model, data, act, controller = plant.model, plant.data, plant.actuator, self.controller
        if act._dt != plant.dt:
            act._prepare(plant.dt)
        if pid._dt != master.interval:
            pid._prepare(master.interval)
        names, ratios = plant.measurement_names, plant._ratios
        rows, signs = _sparse_rows(plant._weights)
        closure, tires, rig = plant._closure_rows, plant.tires, plant.rig
        self._ints[:] = (
            plant._n_steps, master.n_sub, plant._sample_steps, plant.warning_count,
            len(plant.command_names), act._nonlinear, act.n_sub, plant._pose_stride,
            model.opt.disableflags, closure.start, closure.stop, tires is not None,
            tire_force.HELD.index("fz"),
        )  # fmt: skip
        mj_step, flags, efc_pos = self._addresses
        self._plant_arrays = PlantArrays(
            addresses=np.array(
                [mj_step, model._address, data._address, flags, efc_pos], dtype=np.int64
            ),
            counters=self.counters,
            ints=self._ints,
            sensordata=data.sensordata,
            rows=rows,
            signs=signs,
            offset=plant._offset,
            angles=np.array(plant._static_angles, dtype=float),
            indices=np.array(
                [plant._quat_adr, names.index("pitch"), names.index("roll")], dtype=np.int64
            ),
            ratio_tables=ratios._tables,
            ratio_axis=np.array([ratios._first, ratios._per_step, ratios._top], dtype=float),
            travel_index=plant._travel_index.astype(np.int64),
            force_index=plant._force_index.astype(np.int64),
            strut_per_wheel=plant._strut_per_wheel,
            pads=plant.rig.pad_heights,
            mocap_pos=data.mocap_pos,
            ctrl=plant._ctrl,
            commands=plant._commands,
            velocity=plant._velocity,
            state=act._state,
            coefficients=(
                act._nonlinear_coefficients if act._nonlinear else act._linear_coefficients
            ),
            warnings=plant._warning_numbers,
            poses=plant.pose_positions,
            quaternions=plant.pose_quaternions,
            xpos=data.xpos,
            xquat=data.xquat,
            closure_block=plant._closure_block,
            block_steps=plant._block_steps,
            road=rig._road if tires is not None else np.zeros((0, 0)),
            road_rate=rig._road_rate if tires is not None else np.zeros((0, 0)),
            tire_road=tires.road if tires is not None else np.zeros((0, 0)),
            slips=tires.slips if tires is not None else np.zeros((0, 0)),
            held=tires.held if tires is not None else np.zeros((0, 0)),
            static_loads=plant._static_loads if tires is not None else np.zeros(0),
            tire_load_index=np.array(
                plant._tire_load_index if tires is not None else [], dtype=np.int64
            ),
        )
        bounce, bounce_geometry = _surface_arrays(outer.bounce)
        pitch, pitch_geometry = _surface_arrays(outer.pitch)
        gains = [outer.ku_z, outer.ke_z, outer.kec_z, outer.ku_phi, outer.ke_phi, outer.kec_phi]
        gains += [outer.a, outer.b, outer._per_corner, controller._feedforward]
        pid_coefficients = [pid._keep, pid._gain, pid.kp, pid.ki, pid._tracking_gain]
        pid_coefficients += [pid._a, pid._lead, pid._back, pid.output_limit]
        self._controller_arrays = ControllerArrays(
            bounce,
            bounce_geometry,
            pitch,
            pitch_geometry,
            np.array(gains, dtype=float),
            np.array(outer._is_front, dtype=np.int64),
            np.array([channel[:3] for channel in controller._channels], dtype=np.int64),
            np.array([channel[3] for channel in controller._channels], dtype=float),
            np.array(pid_coefficients, dtype=float),
            *self._pid_state,
        )
        self._plant = _table(self._plant_arrays, PLANT_KINDS)
        self._controller = _table(self._controller_arrays, CONTROLLER_KINDS)
        self._load_state()

    def _load_state(self) -> None:
        """The state of the parts (as ``Master.reset`` left them) into the kernel's arrays."""
        plant, pid, tires = self.plant, self._pid, self.plant.tires
        self._ints[3] = plant.warning_count
        self.counters[:] = (
            plant.step_index, plant._next_sample, plant._block_fill, plant._n_poses,
            plant._pose_wait, self.master._checked, tires is not None and tires._valid,
        )  # fmt: skip
        self._pid_state[:] = pid.integral, pid.derivative, pid.lagged, pid._previous_error

    def _sync(self) -> None:
        """The shared counters into the plant and the master (before Python checks)."""
        counters, plant = self.counters, self.plant
        plant.step_index = int(counters[STEP])
        plant._next_sample = int(counters[NEXT_SAMPLE])
        plant._block_fill = int(counters[FILL])
        self.master._checked = int(counters[CHECKED])

    def _store(self) -> None:
        """The kernel's state back into the parts, so that ``Master.exchange`` goes on from it."""
        plant, pid, counters, master = self.plant, self._pid, self.counters, self.master
        self._sync()
        plant._n_poses, plant._pose_wait = int(counters[N_POSES]), int(counters[POSE_WAIT])
        plant._fresh = False
        if plant.tires is not None:
            plant.tires._valid = bool(counters[TIRES_VALID])
        pid.integral, pid.derivative, pid.lagged, pid._previous_error = (
            state.tolist() for state in self._pid_state
        )
        if master.record.n:
            monitor = master._outputs[master.record.n - 1, len(plant.command_names) :].tolist()
            self.controller.monitor[:] = monitor
            self._outer.monitor[:] = monitor[: len(self._outer.monitor)]

    def drive(self, progress=None) -> None:
        """Exchanges 0 .. ``n_exchanges - 1`` from the reset parts, raising where the
        reference raises and calling ``progress`` where it does."""
        master, plant, rec, counters = self.master, self.plant, self.master.record, self.counters
        n, interval, dt = master.n_exchanges, master.interval, plant.dt
        if plant.pose_positions is self._plant_arrays.poses:  # the arrays of the tables
            self._load_state()
        else:  # ``capture_poses`` since
            self._load()
        tables = self._plant, self._controller, self._master
        k = 0
        try:
            while k < n:
                master.k = k
                next_progress = -(-k // PROGRESS_EVERY) * PROGRESS_EVERY
                k, why = _run_block(k, min(n, next_progress + 1), interval, dt, *tables)
                rec.n = k
                if why != BLOCK_DONE:
                    self._sync()
                if why == OUT_OF_BOUNDS:
                    master.k = k
                    master._check_bounds(k)
                    raise RuntimeError(f"the kernel's bounds check and the master's differ at {k}")
                if why == WARNING:
                    plant._check_warnings()
                if why == SAMPLES_FULL:
                    plant._check_samples()
                    counters[FILL] = 0
                if progress is not None and (k - 1) % PROGRESS_EVERY == 0:
                    progress((k - 1) / n)
            master.k = n
        finally:
            self._store()


def for_master(master: Master) -> CompiledExchanges | None:
    """The compiled exchanges of ``master``, None where its parts have no compiled form or
    MuJoCo's fields are not found (module docstring)."""
    plant, controller = master.plant, master.controller
    eligible = (
        isinstance(plant, MultibodyPlant)
        and plant.rig is not None
        and not plant.rig.loaders
        and plant.step_first
        and isinstance(plant.actuator, HydraulicActuator)
        and type(controller) is ForceTrackingLoop
        and type(controller.outer) is TwoLoopFuzzy
        and not controller._passthrough
        and master.delay == 0
        and master.noise is None
        and not master._scatter
    )
    if not eligible:
        return None
    efc_pos = mujoco_fields.efc_pos_field_offset(plant.model)
    addresses = [
        _mj_step_address(),
        mujoco_fields.disableflags_address(plant.model),
        None if efc_pos is None else plant.data._address + efc_pos,
    ]
    return None if None in addresses else CompiledExchanges(master, addresses)
