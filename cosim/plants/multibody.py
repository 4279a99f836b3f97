"""``MultibodyPlant``: the multibody car (``cosim.vehicle``) on the rig or driving a road, as a
Plant (stepping, command hold and divergence checks: ``cosim.plants.mujoco.MujocoPlant``).

Parts it composes: ``cosim.vehicle.assembly`` (the MJCF and its calibration), ``cosim.vehicle.rig``
(the pads: four-/seven-post rig, or the road patches under the tires), ``cosim.vehicle.driver``
(the speed-following driver on the road, called each physics step: its brake torques to the
friction brakes ``brake_c``, its axle drive torques to ``cosim.vehicle.driveline``),
``cosim.vehicle.tire_force`` (the Magic Formula tires on the rig and the road, when the parameter
set chooses them: the road under each tire is written into it and its relaxed slips are stepped
before each physics step), ``cosim.vehicle.strut_elements`` (the stops, damper tables and
anti-roll bars the parameter set has), ``cosim.vehicle.strut`` (the motion-ratio table between
strut and wheel-centre forces), ``cosim.vehicle.path_following``
(with ``path_driver``: the steering driver on a reference path, called each physics step before
the speed driver, which then follows the CG's speed along its yaw instead of its world-x speed).
``lockstep_group`` steps many of these plants in one ``mujoco.batch.Batch``
(``cosim.plants.multibody_batch``).

Static equilibrium: the generator sets the strut preloads for design height; the plant then settles
the car on level ground (every pad at 0) before t = 0 (``SETTLE_S``) and takes that state as the
reference of every measurement and as the start of every run (roads fade in from 0:
``roads.FadedRoad``). The Magic Formula tires settle on their vertical force alone (their horizontal
forces switched off, ``tire_force``): the run starts with zero relaxed slips, so the settled state
must be one in which the tires carry no horizontal force. Measurements (world frame, deviations from
it): heave/pitch/roll of the CG (pitch about +y, nose down positive, and roll about +x, right side
down positive, from ``cg_quat``; rates and accelerations from ``cg_angvel``/``cg_angacc``;
``heave_acc`` = ``cg_linacc`` z minus gravity); ``susp_travel_c`` = height of the chassis point at
the design wheel centre above the wheel centre (wheel-centre travel, extension positive);
``wheel_c`` the wheel-centre height; ``tire_load_c`` the touch force (the Magic Formula tire: the
element's vertical force, in ``finish_measurement``); ``road_c`` the road height under the tire (the
pad's top face); ``act_force_c`` the actuator force at the wheel centre and ``strut_vel_c`` the
strut's extension rate (``_to_wheel``). Following a path, also ``steer_angle`` (the steering-wheel
angle the driver sets, rad, positive left) and the CG's ``x``, ``y`` (m) and ``yaw`` (rad,
continuous) in the path frame (``path_following``).

Fast paths: ``_measure`` (one matrix product over ``sensordata``) beside ``measure_reference``
(each measurement from its named sensors), and ``strut.MotionRatios`` beside
``strut.motion_ratio_at``; the tests hold each to its reference.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from cosim.errors import SimulationDiverged
from cosim.params import ParameterSet
from cosim.plants import multibody_batch
from cosim.plants.base import PlantInputs
from cosim.plants.mujoco import (
    CHECK_BLOCK,
    CLOSURE_LIMIT_M,
    PENETRATION_LIMIT_M,
    MujocoPlant,
    check_channels,
)
from cosim.twin import GRAVITY
from cosim.vehicle import assembly, rig, strut, strut_elements, tire_force
from cosim.vehicle.driveline import Driveline
from cosim.vehicle.driver import SpeedDriver
from cosim.vehicle.geometry import CORNERS, axle
from cosim.vehicle.linkage import equality_rows
from cosim.vehicle.path_following import PathFollower

SETTLE_S = (1.5, 0.5)  # settling before t = 0: with extra chassis damping, then without
SETTLE_DAMPING = (2e4, 5e3)  # extra chassis damping while settling: N s/m, N m s/rad
ROAD_MARGIN_M = 2.0  # road sampled this far beyond the wheels' first and last positions

#: the measurement map's rows but pitch and roll: (output, [(sensor, component, sign)], is a
#: position, i.e. measured from its static value), per corner with ``{c}``
_BODY_ROWS = [
    ("heave", [("cg_pos", 2, 1)], True),
    ("heave_vel", [("cg_linvel", 2, 1)], False),
    ("heave_acc", [("cg_linacc", 2, 1)], False),
    ("pitch_rate", [("cg_angvel", 1, 1)], False),
    ("pitch_acc", [("cg_angacc", 1, 1)], False),
    ("roll_rate", [("cg_angvel", 0, 1)], False),
    ("roll_acc", [("cg_angacc", 0, 1)], False),
]
_CORNER_ROWS = [
    ("susp_travel_{c}", [("body_pos_{c}", 2, 1), ("wheel_pos_{c}", 2, -1)], True),
    ("susp_vel_{c}", [("body_vel_{c}", 2, 1), ("wheel_vel_{c}", 2, -1)], False),
    ("body_vel_{c}", [("body_vel_{c}", 2, 1)], False),
    ("wheel_{c}", [("wheel_pos_{c}", 2, 1)], True),
    ("wheel_vel_{c}", [("wheel_vel_{c}", 2, 1)], False),
    ("tire_load_{c}", [("tire_force_{c}", 0, 1)], True),
    ("road_{c}", [("road_{c}", 2, 1)], False),
    ("act_force_{c}", [("act_force_{c}", 0, 1)], False),
    ("strut_vel_{c}", [("strut_vel_{c}", 0, 1)], False),
]


def _rows(contact_tire: bool) -> list[tuple[str, list[tuple[str, int, int]], bool]]:
    """The map's rows; without the contact tire ``tire_load_<c>`` has no sensor terms (the
    plant sets it from the tire element)."""
    rows = list(_BODY_ROWS)
    for c in CORNERS:
        for name, terms, is_position in _CORNER_ROWS:
            if not contact_tire and name.startswith("tire_load"):
                terms = []
            sensors = [(s.format(c=c), comp, sign) for s, comp, sign in terms]
            rows.append((name.format(c=c), sensors, is_position))
    return rows


def pitch_roll(quat) -> tuple[float, float]:
    """Pitch about +y (nose down positive) and roll about +x (right side down positive) from the
    unit quaternion (w, x, y, z): rotation matrix row 3 is (2(xz - wy), 2(yz + wx),
    1 - 2(x^2 + y^2))."""
    w, x, y, z = quat
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    r20 = -1.0 if r20 < -1.0 else 1.0 if r20 > 1.0 else r20  # rounding of a unit quaternion
    return -math.asin(r20), math.atan2(r21, r22)


class MultibodyPlant(MujocoPlant):
    """The multibody car on the rig (``test_mode="rig"``: ``rig.PostRig``, pad c following
    ``inputs.road[:, c]``, body loaders with the profile's moments) or driving ``road`` at
    ``speed_profile`` (``"road"``: ``rig.RoadPads`` and ``driver.SpeedDriver``)."""

    measures_forward_pass = True

    def __init__(
        self,
        params: ParameterSet,
        inputs: PlantInputs,
        *,
        timestep: float,
        integrator: str,
        actuator: Any,
        test_mode: str,
        road,
        speed_profile,
        path_driver: dict | None = None,
    ):
        if test_mode not in ("rig", "road"):
            raise ValueError(f"test_mode must be 'rig' or 'road', got {test_mode!r}")
        if test_mode == "road" and (road is None or speed_profile is None):
            raise ValueError("test_mode 'road' needs a road and a speed_profile")
        spec = assembly.multibody_mjcf(
            params, timestep=timestep, integrator=integrator, test_mode=test_mode
        )
        model = mujoco.MjModel.from_xml_string(spec.xml)
        check_channels(actuator, CORNERS)
        super().__init__(spec.xml, model, inputs, actuator, integrator)
        self.spec, self.test_mode = spec, test_mode
        self.command_names = tuple(f"act_demand_{c}" for c in CORNERS)
        names = ["heave", "heave_vel", "heave_acc", "pitch", "pitch_rate", "pitch_acc"]
        names += ["roll", "roll_rate", "roll_acc"]
        for c in CORNERS:
            names += [
                f"{s}_{c}"
                for s in ("susp_travel", "susp_vel", "body_vel", "wheel", "wheel_vel")
                + ("tire_load", "road")
            ]
        names += [f"act_force_{c}" for c in CORNERS] + [f"strut_vel_{c}" for c in CORNERS]
        if path_driver is not None:
            if test_mode != "road":
                raise ValueError("a path driver needs test_mode 'road'")
            names += ["steer_angle", "x", "y", "yaw"]
        self.measurement_names = tuple(names)
        self._build_measurement_map(_rows(spec.tire_coefficients is None))
        self._build_wheel_map(spec, actuator)
        self._half_z = spec.pad_half_size[2]
        self._pad_z = self.data.mocap_pos[:, 2]  # a view: writes move the pads
        self._sensordata = self.data.sensordata
        self._wheel_bodies = [
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"wheel_{c}") for c in CORNERS
        ]
        self.rig = self.driver = self.road_pads = self.driveline = None
        #: the steering driver on the road (``path_following``), None: straight ahead, unsteered
        self.path_follower: PathFollower | None = None
        if path_driver is not None:
            self.path_follower = PathFollower(
                path_driver, model, self.data, wheelbase=params.wheelbase, file=params.path
            )
            self._i_steer = names.index("steer_angle")
        self._spin_dofs = [
            int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"spin_{c}")])
            for c in CORNERS
        ]
        #: the Magic Formula tires' force element (``tire_force``), None: the contact tire
        self.tires: tire_force.MagicFormulaTires | None = None
        self._tire_load_index = [names.index(f"tire_load_{c}") for c in CORNERS]
        if spec.tire_coefficients is not None:
            self._setup_tires(params)
        tire_road = None if self.tires is None else self.tires.road
        if test_mode == "rig":
            chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
            self.rig = rig.PostRig(self.data, inputs, self._half_z, chassis, self.dt, tire_road)
        #: the struts' stops, damper tables and anti-roll bars (``strut_elements``), None: none
        self.strut_elements = strut_elements.for_car(
            params, model, self.data, {c: spec.struts[c].motion_ratio for c in CORNERS}
        )
        self._settle()
        if test_mode == "road":
            self._setup_road(params, road, speed_profile)
        self.reset()

    # -- static equilibrium and measurement reference -------------------------------------
    def reset(self) -> None:
        super().reset()
        self._strut_per_wheel[:] = self._design_strut_per_wheel

    def _set_pads_flat(self, height: float) -> None:
        self._pad_z[:] = height - self._half_z

    def _settle(self) -> None:
        """Static equilibrium on level ground (every pad at height 0): the state every run
        starts from (the road fades in from 0, ``roads.FadedRoad``) and the reference of every
        measurement."""
        m, d, tires = self.model, self.data, self.tires
        self._set_pads_flat(0.0)
        if tires is not None:  # on the vertical force alone (module docstring)
            tires.road[:] = 0.0
            tires.horizontal[0] = 0.0
        damping = m.dof_damping[:6].copy()
        for seconds, (lin, ang) in zip(SETTLE_S, (SETTLE_DAMPING, (0.0, 0.0)), strict=True):
            m.dof_damping[:3] = damping[:3] + lin
            m.dof_damping[3:6] = damping[3:6] + ang
            for _ in range(round(seconds / self.dt)):
                mujoco.mj_step(m, d)
            d.qvel[:] = 0.0
        m.dof_damping[:6] = damping
        self._static_qpos = d.qpos.copy()
        mujoco.mj_forward(m, d)
        rows = equality_rows(m, d)
        if not np.array_equal(rows, np.arange(rows[0], rows[-1] + 1)):
            raise ValueError("the loop-closure constraint rows are not contiguous")
        self._closure_rows = slice(int(rows[0]), int(rows[-1]) + 1)
        self._closure_block = np.zeros((CHECK_BLOCK, len(rows)))
        # the first contact row: fixed without joint or tendon limits and friction loss
        fixed = not (m.jnt_limited.any() or m.tendon_limited.any() or d.nf)
        self._contact_row = d.ne if fixed else None
        if tires is None:
            loads = [float(d.sensordata[self._sensor(f"tire_force_{c}")]) for c in CORNERS]
        else:
            tires.horizontal[0] = 1.0
            loads = tires.held[:, tire_force.HELD.index("fz")].tolist()
        self.static_tire_load = dict(zip(CORNERS, loads, strict=True))
        self._static_loads = np.array(loads)
        self._static_sensordata = d.sensordata.copy()
        raw = self._weights @ d.sensordata
        self._offset = np.where(self._is_position, raw, 0.0)
        self._offset[self.measurement_names.index("heave_acc")] = GRAVITY
        self._static_angles = self._pitch_roll(d.sensordata)

    def _set_state_static(self) -> None:
        d = self.data
        d.qpos[:] = self._static_qpos
        d.qvel[:] = 0.0
        if self.tires is not None:
            self.tires.reset()
        if self.driver is not None:
            v0 = self.driver.v_ref[0]
            d.qvel[0] = v0
            for dof in self._spin_dofs:
                d.qvel[dof] = v0 / self._rolling_radius
            self.driver.reset()
            if self.path_follower is not None:
                self.path_follower.reset()
            self._set_pads_flat(0.0)
            mujoco.mj_kinematics(self.model, d)  # wheel positions for the first road patches

    def _sensor(self, name: str) -> int:
        return int(
            self.model.sensor_adr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)]
        )

    def _build_measurement_map(self, rows) -> None:
        """Every measurement but pitch and roll as ``W @ sensordata - offset``. Each row of W
        has at most two weights, each +-1: the result does not depend on the summation order
        (a batch computes it for many cars at once, to the bit)."""
        names = self.measurement_names
        self._rows = rows
        self._weights = np.zeros((len(names), self.model.nsensordata))
        self._is_position = np.zeros(len(names), dtype=bool)
        for name, terms, is_position in rows:
            for sensor, comp, sign in terms:
                self._weights[names.index(name), self._sensor(sensor) + comp] += sign
            self._is_position[names.index(name)] = is_position
        self._quat_adr = self._sensor("cg_quat")
        self._i_pitch = names.index("pitch")
        self._i_roll = names.index("roll")

    def _build_wheel_map(self, spec: assembly.MultibodyMjcf, actuator: Any) -> None:
        """Per corner, the measurement indices of its travel and actuator force and its
        motion-ratio table (``_to_wheel``)."""
        names = self.measurement_names
        self._tables = [spec.struts[c].motion_ratio_table for c in CORNERS]
        self._ratios = strut.MotionRatios(self._tables)
        self._travel_index = np.array([names.index(f"susp_travel_{c}") for c in CORNERS])
        self._force_index = np.array([names.index(f"act_force_{c}") for c in CORNERS])
        self._design_strut_per_wheel = [1.0 / ratio for ratio in self._ratios.design]
        self._strut_per_wheel = np.array(self._design_strut_per_wheel)
        self._converts_demands = actuator.force_commands and not actuator.inert

    # -- the force path between wheel and strut -------------------------------------------
    @property
    def strut_per_wheel(self) -> list[float]:
        """Strut force per unit force at the wheel centre (1/motion ratio) of each corner at the
        last measured travel: what ``apply`` multiplies force demands by."""
        return self._strut_per_wheel.tolist()

    def _to_wheel(self, out: np.ndarray) -> None:
        """The wheel side of the force path. ``act_demand_<c>`` is a force at the wheel centre
        in the wheel-travel direction (the twins' actuator force); the actuator pushes along the
        strut. With the motion ratio MR = -d(strut extension)/d(wheel rise) at the travel in
        ``out`` (``strut.MotionRatios``), ``act_force_<c>`` in ``out`` becomes the wheel-centre
        force (strut force x MR, virtual work), and ``apply`` turns the next force demands into
        strut forces (demand / MR). Without an actuator there is neither."""
        if not self._live:
            return
        self._ratios.to_wheel(out, self._travel_index, self._force_index, self._strut_per_wheel)

    def _hold(self, commands: list[float]) -> None:
        """The held commands; force demands at the wheel centre become strut forces."""
        if self._converts_demands:
            np.multiply(commands, self._strut_per_wheel, out=self._commands)
        else:
            super()._hold(commands)

    # -- fast path: the measurements from sensordata ----------------------------------------
    def _pitch_roll(self, sensordata: np.ndarray) -> tuple[float, float]:
        adr = self._quat_adr
        return pitch_roll(sensordata[adr : adr + 4].tolist())

    def _measure(self, out: np.ndarray, sensordata: np.ndarray | None = None) -> None:
        """``measure_reference`` as one matrix product over ``sensordata`` (default this
        plant's; a lockstep batch passes its car's row), the static values subtracted."""
        sensordata = self._sensordata if sensordata is None else sensordata
        self._weights.dot(sensordata, out=out)  # the method: no Python-level dispatch
        out -= self._offset
        self.finish_measurement(out, sensordata)

    def finish_measurement(self, out: np.ndarray, sensordata: np.ndarray) -> None:
        """The measurements that are not linear in ``sensordata``: pitch and roll from the
        CG quaternion, and the wheel-side actuator forces (``_to_wheel``). ``out`` holds the
        linear map's values (``measurement_weights @ sensordata - measurement_offset``)."""
        pitch, roll = self._pitch_roll(sensordata)
        out[self._i_pitch] = pitch - self._static_angles[0]
        out[self._i_roll] = roll - self._static_angles[1]
        if self.tires is not None:
            loads = self.tires.held[:, tire_force.HELD.index("fz")]
            out[self._tire_load_index] = loads - self._static_loads
        self._to_wheel(out)
        if self.path_follower is not None:
            i, follower = self._i_steer, self.path_follower
            out[i] = follower.driver.wheel_angle
            out[i + 1], out[i + 2] = follower.position
            out[i + 3] = follower.observe()

    def measure_reference(self) -> dict[str, float]:
        """The measurements of the last ``measure``, plainly: each from its named sensors
        (``data.sensor``) minus its value at static equilibrium, motion ratios from
        ``strut.motion_ratio_at``. Agrees with ``measure``: bit for bit but ``act_force_<c>``
        (to rounding: another interpolation formula)."""
        d = self.data

        def value(sensor: str, comp: int, static: bool = False) -> float:
            adr = self._sensor(sensor) + comp
            return float((self._static_sensordata if static else d.sensordata)[adr])

        out = {}
        for name, terms, is_position in self._rows:
            now = sum(sign * value(s, comp) for s, comp, sign in terms)
            ref = sum(sign * value(s, comp, True) for s, comp, sign in terms)
            out[name] = now - ref if is_position else now
        out["heave_acc"] -= GRAVITY
        pitch, roll = pitch_roll(d.sensor("cg_quat").data.tolist())
        out["pitch"] = pitch - self._static_angles[0]
        out["roll"] = roll - self._static_angles[1]
        if self.tires is not None:
            _, loads = self.tires.vertical_reference(self.model)
            for c, load in zip(CORNERS, loads, strict=True):
                out[f"tire_load_{c}"] = load - self.static_tire_load[c]
        if self._live:
            for c, table in zip(CORNERS, self._tables, strict=True):
                ratio = strut.motion_ratio_at(table, out[f"susp_travel_{c}"])
                out[f"act_force_{c}"] *= ratio
        if self.path_follower is not None:
            out["steer_angle"] = self.path_follower.driver.wheel_angle
            out["x"], out["y"] = self.path_follower.position
            out["yaw"] = self.path_follower.observe()
        return {name: out[name] for name in self.measurement_names}

    # -- inputs ---------------------------------------------------------------------------
    def _set_inputs(self, k: int) -> None:
        if self.rig is not None:
            self.rig.set_step(k)
            if self.tires is not None:
                self.tires.before_step(self.dt)
            return
        v = float(self.data.qvel[0])
        speed = v if self.path_follower is None else self.path_follower.step(self.dt)
        self.driver.step(k, speed, self.dt)
        self._brake_ctrl[:] = self.driver.brake
        self.driveline.apply(self.driver.axle_drive)
        self.road_pads.place(v * self.dt, self._rolling_radius)  # xpos: previous position stage
        if self.tires is not None:
            self.tires.before_step(self.dt)

    def _spin_rates(self) -> list[float]:
        return self.data.qvel.take(self._spin_dofs).tolist()

    def _setup_road(self, params: ParameterSet, road, speed_profile) -> None:
        m, d = self.model, self.data
        brake = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"brake_{c}") for c in CORNERS]
        if brake != list(range(brake[0], brake[0] + len(brake))):
            raise ValueError("the brakes are not contiguous")
        self._brake_ctrl = d.ctrl[brake[0] : brake[0] + len(brake)]  # a view: coefficients
        self.driveline = Driveline(m, d)
        mujoco.mj_forward(m, d)
        wheel_x = [float(d.xpos[b][0]) for b in self._wheel_bodies]
        self._rolling_radius = float(np.mean([d.xpos[b][2] for b in self._wheel_bodies]))
        #: world x of distance 0 along the road: the front axle at t = 0
        self.front_axle_x0 = float(np.mean(wheel_x[:2]))
        self.driver = SpeedDriver(
            params.tables["multibody"]["road_mode"],
            speed_profile,
            self.inputs.time,
            total_mass=self.spec.total_mass,
            rolling_radius=self._rolling_radius,
            spin_rates=self._spin_rates,
        )
        t_end = np.asarray(self.inputs.time, dtype=float)[-1]
        self.road_pads = rig.RoadPads(
            d,
            road,
            self._wheel_bodies,
            ["left" if c.endswith("l") else "right" for c in CORNERS],
            half_z=self._half_z,
            x0=self.front_axle_x0,
            s_min=min(wheel_x) - self.front_axle_x0 - ROAD_MARGIN_M,
            s_max=float(speed_profile.distance(t_end)) + ROAD_MARGIN_M,
            max_step_m=max(self.driver.v_ref) * self.dt,
            dt=self.dt,
            envelopes=rig.tire_envelopes(params, self.spec.static_tire_load),
            tire_road=None if self.tires is None else self.tires.road,
        )

    def _setup_tires(self, params: ParameterSet) -> None:
        """The Magic Formula tires' force element (``tire_force``) of ``params``."""
        self.tires = tire_force.MagicFormulaTires(
            self.model,
            self.data,
            self.spec.tire_coefficients,
            wheels=self._wheel_bodies,
            right=[c.endswith("r") for c in CORNERS],
            radius=self.spec.tire_radius,
            rates=[params[f"tire_rate_{axle(c)}"] for c in CORNERS],
            progressive_rate=tire_force.element_parameter(params, "progressive_rate"),
            low_speed_damping=tire_force.element_parameter(params, "low_speed_damping"),
            damping=params.tables["multibody"]["tire"]["damping"],
        )

    # -- divergence -----------------------------------------------------------------------
    def _sample_constraints(self, flush: bool) -> None:
        """Copy the last step's closure residuals (``efc_pos`` rows ``_closure_rows``) into a
        block of ``CHECK_BLOCK`` samples; once the block is full, at the last physics step or
        when ``flush``, check it (``_check_samples``)."""
        j = self._block_fill
        self._closure_block[j] = self.data.efc_pos[self._closure_rows]
        self._block_steps[j] = self.step_index
        self._block_fill = j + 1
        if flush or self._block_fill == CHECK_BLOCK or self.step_index >= self._n_steps - 1:
            self._check_samples()

    def _check_samples(self) -> None:
        """Check the block of samples (its largest residual against ``CLOSURE_LIMIT_M``,
        reported at the time of the first sample over it) and the tire penetration now; empty
        the block."""
        j, self._block_fill = self._block_fill, 0
        block = np.abs(self._closure_block[:j])
        largest = float(block.max())
        self._closure_max = max(self._closure_max, largest)
        if not largest <= CLOSURE_LIMIT_M:  # NaN too
            worst = block.max(axis=1)
            i = int(np.argmax(~(worst <= CLOSURE_LIMIT_M)))
            raise SimulationDiverged(
                int(self._block_steps[i]) * self.dt,
                f"loop-closure violation {worst[i] * 1e3:.2f} mm",
            )
        penetration = self._penetration()
        if penetration > PENETRATION_LIMIT_M:
            what = "tire penetration" if self.tires is None else "tire deflection"
            raise SimulationDiverged(
                self.step_index * self.dt, f"{what} {penetration * 1e3:.1f} mm"
            )

    def _penetration(self) -> float:
        """Deepest tire penetration (m) of the last step, from the contact rows of ``efc_pos``,
        which MuJoCo puts after the equality, friction and limit rows (each pyramid edge of a
        contact has the contact's distance; ``_contact_row`` is their start where it is
        fixed). The Magic Formula tire has no contact rows: its deepest deflection instead (of
        its last forward pass)."""
        if self.tires is not None:
            return float(self.tires.held[:, tire_force.HELD.index("deflection")].max())
        d = self.data
        first_contact = self._contact_row or d.ne + d.nf + d.nl
        distances = d.efc_pos[first_contact:].tolist()
        return -min(distances) if distances else 0.0

    # -- batched stepping (cosim.plants.base.BatchStepping) -------------------------------
    @property
    def measurement_weights(self) -> np.ndarray:
        """The linear part of ``measure``: measurements = weights @ sensordata - offset (pitch
        and roll rows zero; ``finish_measurement`` completes them)."""
        return self._weights

    @property
    def measurement_offset(self) -> np.ndarray:
        """The static values the linear part of ``measure`` subtracts."""
        return self._offset

    def check_divergence(self) -> None:
        """The plant's full divergence check on the current ``data`` at ``step_index`` (MuJoCo
        warnings, loop closure, tire penetration); raises ``SimulationDiverged``."""
        self._check_warnings()
        self._sample_constraints(flush=True)

    def lockstep_refusal(self, plants: list) -> str | None:
        """Why ``plants`` (this one first) cannot be stepped in lockstep, None if they can: not
        with the Magic Formula tire (its callback acts on the plant's own ``MjData`` only)."""
        reason = multibody_batch.refusal(plants)
        for i, plant in enumerate(plants):
            if reason is None and plant.tires is not None:
                reason = f"car {i} has the Magic Formula tires (a force element on its own MjData)"
        return reason

    def lockstep_group(self, plants: list, threads: int) -> multibody_batch.MultibodyLockstep:
        """``plants`` (this one first) in one ``mujoco.batch.Batch`` on ``threads`` threads."""
        return multibody_batch.MultibodyLockstep(plants, threads)
