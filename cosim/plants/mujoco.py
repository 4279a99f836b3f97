"""``MujocoPlant``: the Plant protocol on a MuJoCo model, the base of ``cosim.plants.lumped`` and
``cosim.plants.multibody``.

One physics step ``k`` (state x_k, inputs u_k) runs: road/mocap inputs of step k, each actuator's
force over the step (the held command for an ideal actuator, the force state of a lag or
hydraulic one: ``output`` after a new command, else what the last ``step`` returned) into
``data.ctrl``, ``mj_step`` (sensors disabled), then each actuator's ``step`` with the strut
extension rate at x_k (``data.actuator_velocity``, still from the step's velocity stage).

``measure`` needs the forward pass at the *current* state (sensors, accelerations: after RK4
``data.qacc`` is a blend of the stages) with the actuator outputs of the commands held so far (an
accelerometer sampled just before the new command). Two ways, same numbers:

- the fast path (``step_first``): no actuator has feedthrough (none, lag, hydraulic), the plant
  measures only forward-pass results (``measures_forward_pass``: the multibody car's sensors)
  and the integrator is not RK4 (its stages overwrite kinematics and velocities): the new
  command cannot change the coming step's forces, so ``measure`` runs that step's ``mj_step``
  itself and reads its forward pass (``mj_step`` integrates after it and leaves it as it was);
  the interval then needs only the actuator updates for that step. No extra MuJoCo work;
- otherwise (or with ``step_first = False``, the plain path): ``measure`` runs ``mj_forward``;
  the interval's first step reuses it and only integrates, after recomputing the acceleration
  stage if a new command changed ``data.ctrl`` (an ideal actuator).

``advance`` is the hot loop (lookups hoisted, sensors disabled while stepping);
``advance_reference`` beside it is the same step written plainly, which the tests hold it to, bit
for bit.

Divergence: after each ``advance`` a new MuJoCo warning (among them ``mj_step``'s
bad-qpos/qvel/qacc checks) raises ``SimulationDiverged``. The loop-closure residuals are sampled
every ``CLOSURE_SAMPLE_S`` (at the end of an ``advance``: the last step's) and checked in blocks
of ``CHECK_BLOCK`` samples (one vectorised reduction instead of one per exchange): a residual
above ``CLOSURE_LIMIT_M`` raises with the time of its sample, a tire penetration above
``PENETRATION_LIMIT_M`` (checked at each block's end) with the time of the check. The residuals
vary at the body and wheel frequencies (below 20 Hz), so the 500 Hz samples catch their maximum
within 1 %. A non-finite state also shows in the next measurements, which the master checks.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from cosim.errors import SimulationDiverged
from cosim.plants.base import PlantInputs

CLOSURE_LIMIT_M = 5e-3
CLOSURE_SAMPLE_S = 2e-3  # loop-closure residuals sampled this often (s of simulated time) ...
CHECK_BLOCK = 16  # ... and checked this many samples at a time
PENETRATION_LIMIT_M = 0.12
INTEGRATE = {
    "euler": mujoco.mj_Euler,
    "implicitfast": mujoco.mj_implicit,
    "rk4": lambda m, d: mujoco.mj_RungeKutta(m, d, 4),
}
_STAGE_VEL = mujoco.mjtStage.mjSTAGE_VEL
_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


class MujocoPlant:
    """Common stepping, command hold and divergence checks; subclasses map inputs/outputs.

    ``actuator`` is the bank of suspension actuators (``cosim.actuators``), one channel per
    ``command_names`` entry, in ``data.ctrl`` order (the model's first actuators).
    """

    measurement_names: tuple[str, ...]
    command_names: tuple[str, ...]
    static_tire_load: dict[str, float]
    #: whether ``_measure`` reads only what the forward pass computes and integration leaves as
    #: it was (sensors, kinematics, actuator velocities; not ``qpos``/``qvel``/``qacc``)
    measures_forward_pass = False

    def __init__(
        self,
        xml: str,
        model: mujoco.MjModel,
        inputs: PlantInputs,
        actuator: Any,
        integrator: str,
    ):
        self.xml = xml
        self.model = model
        self.data = mujoco.MjData(model)
        self.inputs = inputs
        self.dt = float(model.opt.timestep)
        self.step_index = 0
        self._closure_max = 0.0
        self._closure_block = np.zeros((CHECK_BLOCK, 0))  # the multibody car sets its width
        self._block_steps = np.zeros(CHECK_BLOCK, dtype=np.int64)  # each sample's step
        self._block_fill = 0
        self._sample_steps = max(1, round(CLOSURE_SAMPLE_S / self.dt))
        self._next_sample = 0
        self.warning_count = 0
        self._integrate = INTEGRATE[integrator]
        n = actuator.channels
        self.actuator = actuator
        self._live = not actuator.inert
        self._feedthrough = actuator.feedthrough
        #: the fast path of ``measure`` (module docstring); False gives the plain path, same bits
        self.step_first = (
            self.measures_forward_pass and integrator != "rk4" and not self._feedthrough
        )
        self._ctrl = self.data.ctrl[:n]  # views of the suspension actuators' entries
        self._velocity = self.data.actuator_velocity[:n]
        self._opt = model.opt
        self._commands = np.zeros(n)  # the held commands
        self._forces = np.zeros(n)  # each actuator's force over the next physics step
        self._changed = False  # a new command changed a feedthrough force after the forward pass
        self._n_steps = len(inputs.time)
        self._fresh = False
        self._warning_numbers = self.data.warning.number  # a live view of MjData's counters
        self.pose_positions = self.pose_quaternions = np.zeros((0, model.nbody, 3))
        self._n_poses = self._pose_capacity = self._pose_wait = 0
        self._pose_stride = 1

    # -- Plant protocol -------------------------------------------------------------------
    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self._set_state_static()
        self.actuator.reset()
        self._commands[:] = 0.0
        self._forces = self.actuator.output(self._commands)
        self._changed = False
        self.step_index = 0
        self._closure_max = 0.0
        self._block_fill = 0
        self._next_sample = 0
        self.warning_count = 0
        self._fresh = False
        self._n_poses = self._pose_wait = 0

    def apply(self, commands: list[float]) -> None:
        self._hold(commands)
        if self._feedthrough:
            forces = self.actuator.output(self._commands)
            self._changed = forces.tolist() != self._forces.tolist()  # few values: lists are faster
            self._forces = forces

    def _hold(self, commands: list[float]) -> None:
        """Keep ``commands`` as the actuators' commands until the next ``apply``."""
        self._commands[:] = commands

    def measure(self, out: np.ndarray) -> None:
        if not self._fresh:
            self._set_inputs(min(self.step_index, self._n_steps - 1))
            if self._live:
                self._ctrl[:] = self._forces
            if self.step_first:
                mujoco.mj_step(self.model, self.data)
            else:
                mujoco.mj_forward(self.model, self.data)
            self._fresh = True
        self._measure(out)
        if self._n_poses < self._pose_capacity:
            if not self._pose_wait:
                self.pose_positions[self._n_poses] = self.data.xpos
                self.pose_quaternions[self._n_poses] = self.data.xquat
                self._n_poses += 1
                self._pose_wait = self._pose_stride
            self._pose_wait -= 1

    @property
    def strut_per_wheel(self) -> list[float]:
        """Actuator force per unit force demand, per channel: 1 (the lumped models' actuators
        act at the wheel, as the twin's)."""
        return [1.0] * self.actuator.channels

    def capture_poses(self, n_samples: int, stride: int = 1) -> None:
        """Keep every body's world pose (``xpos``, ``xquat`` w-x-y-z) at every ``stride``-th
        ``measure`` call since ``reset`` (calls 0, stride, 2 stride, ...: the recording's scene
        rows), up to ``n_samples``, in ``pose_positions`` (n, nbody, 3) and
        ``pose_quaternions``."""
        self.pose_positions = np.zeros((n_samples, self.model.nbody, 3))
        self.pose_quaternions = np.zeros((n_samples, self.model.nbody, 4))
        self._n_poses, self._pose_capacity, self._pose_wait = 0, n_samples, 0
        self._pose_stride = stride

    # -- the actuators, for a batch that steps the physics itself -------------------------
    @property
    def has_active_actuators(self) -> bool:
        """Whether the plant has actuators that act (not the passive car's inert bank)."""
        return self._live

    @property
    def actuator_forces(self) -> np.ndarray:
        """Each actuator's force (N, along its own axis) over the next physics step."""
        return self._forces

    def step_actuators(self, rel_vel) -> None:
        """The actuators' update over the physics step just taken, with the held commands and
        the strut extension rates ``rel_vel`` at the step's start; the returned forces act over
        the next step (for an ideal actuator: its held commands)."""
        self._forces = self.actuator.step(self.dt, self._commands, rel_vel)

    # -- fast path: the physics steps of one interval --------------------------------------
    def advance(self, n_steps: int) -> None:
        """``advance_reference`` with the attribute lookups hoisted out of the step loop, the
        sensors disabled while stepping (only ``measure`` reads them) and the strut velocities
        handed to the actuators as the view of ``data.actuator_velocity`` (no copy)."""
        m, d, opt, dt = self.model, self.data, self._opt, self.dt
        set_inputs, ctrl, velocity = self._set_inputs, self._ctrl, self._velocity
        actuate = self.actuator.step if self._live else None  # as step_actuators
        flags = opt.disableflags
        opt.disableflags = flags | _NO_SENSORS
        try:
            for _ in range(n_steps):
                if self._fresh:  # measure's forward pass is this step's
                    self._fresh = False
                    if not self.step_first:  # measure did not integrate
                        if self._changed:
                            ctrl[:] = self._forces
                            mujoco.mj_forwardSkip(m, d, _STAGE_VEL, 1)
                            self._changed = False
                        self._integrate(m, d)
                else:
                    set_inputs(self.step_index)
                    if actuate:
                        ctrl[:] = self._forces
                    mujoco.mj_step(m, d)
                if actuate:
                    self._forces = actuate(dt, self._commands, velocity)
                self.step_index += 1
        finally:
            opt.disableflags = flags
        self._end_interval()

    def advance_reference(self, n_steps: int) -> None:
        """Plain version of ``advance``, the same numbers: per physics step, finish the step
        ``measure`` began (integrate it, or nothing if it integrated already) or run a whole
        ``mj_step`` with this step's inputs and actuator forces; then the actuator update."""
        for _ in range(n_steps):
            if self._fresh:
                self._fresh = False
                if not self.step_first:
                    if self._changed:
                        self._ctrl[:] = self._forces
                        mujoco.mj_forwardSkip(self.model, self.data, _STAGE_VEL, 1)
                        self._changed = False
                    self._integrate(self.model, self.data)
            else:
                self._set_inputs(self.step_index)
                if self._live:
                    self._ctrl[:] = self._forces
                mujoco.mj_step(self.model, self.data)
            if self._live:
                self.step_actuators(self._velocity.tolist())
            self.step_index += 1
        self._end_interval()

    def _end_interval(self) -> None:
        """The divergence checks after an interval (module docstring)."""
        self._check_warnings()
        if self.step_index >= self._next_sample or self.step_index >= self._n_steps - 1:
            self._next_sample = self.step_index + self._sample_steps
            self._sample_constraints(False)

    # -- hooks ----------------------------------------------------------------------------
    def _set_state_static(self) -> None:
        raise NotImplementedError

    def _set_inputs(self, k: int) -> None:
        raise NotImplementedError

    def _measure(self, out: np.ndarray) -> None:
        raise NotImplementedError

    @property
    def closure_violation_max_m(self) -> float:
        """Largest loop-closure residual (m) sampled so far (every ``CLOSURE_SAMPLE_S``)."""
        pending = self._closure_block[: self._block_fill]
        return max(self._closure_max, float(np.abs(pending).max(initial=0.0)))

    @closure_violation_max_m.setter
    def closure_violation_max_m(self, value: float) -> None:
        self._closure_max = value

    def _sample_constraints(self, flush: bool) -> None:
        """Keep the last step's constraint residuals; check them when ``flush`` (the lumped
        models have none)."""

    # -- divergence -----------------------------------------------------------------------
    def _check_warnings(self) -> None:
        """Raise on a new MuJoCo warning: non-finite states surface as ``mj_step``'s
        bad-qpos/qvel/qacc warnings or as non-finite measurements (the master's check)."""
        numbers = self._warning_numbers.tolist()
        warnings = sum(numbers)
        if warnings > self.warning_count:
            names = [mujoco.mjtWarning(i).name for i, n in enumerate(numbers) if n]
            self.warning_count = warnings
            time = self.step_index * self.dt
            raise SimulationDiverged(time, f"MuJoCo warning {', '.join(names)}")


def check_channels(actuator: Any, keys) -> None:
    """The actuator bank has one channel per entry of ``keys`` (corners, "seat")."""
    if actuator.channels != len(keys):
        raise ValueError(f"{actuator.channels} actuator channels for the corners {tuple(keys)}")
