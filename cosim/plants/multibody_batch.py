"""Multibody rig cars stepped in lockstep: one ``mujoco.batch.Batch`` holds every car's state
and steps them all with one call per physics step on ``threads`` threads inside MuJoCo
(bit-identical to one MjData per car). The ``cosim.plants.base.LockstepGroup`` of
``MultibodyPlant``; ``cosim.batch`` drives it.

Which cars (``refusal``): multibody cars on the four-post rig whose plants take the fast path
of measuring the step's own forward pass (``MujocoPlant.step_first``: no actuator feedthrough,
not RK4), without body loaders, pose capture or compiled force elements (``tire_force``,
``strut_elements``: they act on the plant's own MjData), with one physics step and one
measurement map.

Between the batch calls this thread sets each car's pad heights (one array operation for all)
and actuator forces, and at each exchange computes every car's measurements from the batch's
sensor rows at once (``_map``; pitch, roll and the wheel-side forces per car as the plant does).
Each exchange checks every car's loop closure (MuJoCo's constraint residuals recomputed from
the bound body poses and tendon lengths, of the exchange's forward pass where a solo run uses
its interval's last one); the MuJoCo warnings are checked at each interval's end, and the
plant's own divergence check (tire penetration) runs on a copy of the car's MjData every
``CHECK_EVERY`` exchanges and at the end. The solo plant is the reference: the tests hold the
records to it, bit for bit.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import batch as mj_batch

from cosim.errors import SimulationDiverged
from cosim.plants.mujoco import CLOSURE_LIMIT_M

#: exchanges between a lockstep batch's full divergence checks (tire penetration)
CHECK_EVERY = 25


def _closures(model: mujoco.MjModel) -> tuple[list[int], list[int]] | None:
    """The loop-closure equalities (``cosim.vehicle.linkage.equality_rows``): connects between
    two bodies and single-tendon equalities; None if there are others."""
    connect, tendon = mujoco.mjtEq.mjEQ_CONNECT, mujoco.mjtEq.mjEQ_TENDON
    connects = [i for i in range(model.neq) if model.eq_type[i] == connect]
    tendons = [i for i in range(model.neq) if model.eq_type[i] == tendon]
    if any(model.eq_objtype[i] != mujoco.mjtObj.mjOBJ_BODY for i in connects):
        return None
    if any(model.eq_obj2id[i] >= 0 for i in tendons):
        return None
    return connects, tendons


def _order_free(weights: np.ndarray) -> bool:
    """Whether ``weights @ x`` is exact whatever the summation order: at most two nonzero
    weights per row, each +-1 (one rounding, of the one sum or difference)."""
    nonzero = weights != 0.0
    return bool((nonzero.sum(axis=1) <= 2).all() and (np.abs(weights[nonzero]) == 1.0).all())


def refusal(plants: list) -> str | None:
    """Why ``plants`` (multibody plants first) cannot share a lockstep group, None if they can."""
    first = plants[0]
    for i, p in enumerate(plants):
        if type(p) is not type(first):
            return f"car {i} is a {type(p).__name__}, car 0 a {type(first).__name__}"
        if p.test_mode != "rig":
            return f"car {i} drives the road (lockstep steps cars on the rig)"
        if not p.step_first:
            return (
                f"car {i}'s actuators have feedthrough or its integrator is RK4 (lockstep "
                "measures each exchange step's own forward pass)"
            )
        if p.rig.loaders:
            return f"car {i} is on the seven-post rig (body loaders)"
        if p.tires is not None or p.strut_elements is not None:
            return (
                f"car {i} has compiled force elements (Magic Formula tires or strut elements), "
                "which act on its own MjData, not on the batch's"
            )
        if p.dt != first.dt:
            return f"car {i}'s physics step {p.dt} s differs from car 0's {first.dt} s"
        if len(p.pose_positions):
            return f"car {i} captures body poses"
        if not np.array_equal(p.measurement_weights, first.measurement_weights):
            return f"car {i}'s measurement map differs from car 0's"
    if not _order_free(first.measurement_weights) or _closures(first.model) is None:
        return "the model's measurement map or loop closures are not the multibody car's"
    return None


class _BatchedCar:
    """The Plant protocol for one car of a lockstep group: measurements from the group's rows,
    commands kept for the actuator updates; the group steps every car together."""

    def __init__(self, group: MultibodyLockstep, index: int):
        plant = group.plants[index]
        self.plant, self.dt = plant, plant.dt
        self.measurement_names, self.command_names = plant.measurement_names, plant.command_names
        self._group, self._index = group, index

    def reset(self) -> None:
        """The batch holds the state of the reset plant."""

    def measure(self, out: np.ndarray) -> None:
        self._group.measure(self._index, out)

    def apply(self, commands: list[float]) -> None:
        self.plant.apply(commands)  # no feedthrough: converts and keeps them

    def advance(self, n_steps: int) -> None:
        """The group advances every car (``MultibodyLockstep.step``)."""


class MultibodyLockstep:
    """Multibody rig cars in one ``mujoco.batch.Batch`` (module docstring; the protocol:
    ``cosim.plants.base.LockstepGroup``)."""

    def __init__(self, plants: list, threads: int):
        self.plants = plants
        self.batch = b = mj_batch.Batch(plants[0].model, len(plants), threads, persistent=True)
        b.set_models([p.model for p in plants])
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        for i, plant in enumerate(plants):
            plant.reset()
            mujoco.mj_getState(plant.model, plant.data, b.state[i], spec)
        self.sensordata, self.velocity = b.bind("sensordata"), b.bind("actuator_velocity")
        self.mocap, self.ctrl = b.bind("mocap_pos"), b.bind("ctrl")
        self.pads = np.array([p.rig.pad_heights for p in plants])  # (car, step, corner)
        self.live = [i for i, p in enumerate(plants) if p.has_active_actuators]
        self._n_act = plants[0].actuator.channels
        self._weights = plants[0].measurement_weights
        self._offsets = np.array([p.measurement_offset for p in plants])
        self._rows = np.zeros((len(plants), len(plants[0].measurement_names)))
        connects, tendons = _closures(plants[0].model)
        m0 = plants[0].model
        self._bodies = m0.eq_obj1id[connects], m0.eq_obj2id[connects]
        self._anchors = (
            np.array([p.model.eq_data[connects, 0:3] for p in plants]),
            np.array([p.model.eq_data[connects, 3:6] for p in plants]),
        )
        self._tendons = m0.eq_obj1id[tendons]
        self._tendon_ref = np.array(
            [p.model.tendon_length0[self._tendons] + p.model.eq_data[tendons, 0] for p in plants]
        )
        self.xpos, self.xmat = b.bind("xpos"), b.bind("xmat")
        self.ten_length = b.bind("ten_length")
        self._cars = [_BatchedCar(self, i) for i in range(len(plants))]
        self._warnings = b.warning[:, :, 1].sum(axis=1)  # mjWarningStat (lastinfo, number)
        self._closure_max = np.zeros(len(plants))
        self._steps_done = 0

    # -- LockstepGroup --------------------------------------------------------------------
    def car(self, i: int) -> _BatchedCar:
        return self._cars[i]

    def step(self, s: int, ids: np.ndarray, exchange: bool) -> list[tuple[int, str]]:
        self._prep(s, ids)
        self.batch.step(None if len(ids) == len(self.plants) else ids)
        self._steps_done = s + 1
        if not exchange:
            return []
        self._map(ids)
        closure = self._closure_violations(ids)
        self._closure_max[ids] = np.maximum(self._closure_max[ids], closure)
        over = closure > CLOSURE_LIMIT_M
        return [
            (i, f"loop-closure violation {violation * 1e3:.2f} mm")
            for i, violation in zip(ids[over].tolist(), closure[over].tolist(), strict=True)
        ]

    def after_step(
        self,
        ids: np.ndarray,
        running: list[int],
        exchange: int | None,
        last_of_interval: bool,
        last_exchange: bool,
    ) -> list[tuple[int, SimulationDiverged]]:
        if self.live:
            self._update(running)
        if not last_of_interval:
            return []
        now = self.batch.warning[ids, :, 1].sum(axis=1)  # mjWarningStat (lastinfo, number)
        full = exchange is not None and (exchange % CHECK_EVERY == 0 or last_exchange)
        due = ids if full else ids[now > self._warnings[ids]]
        self._warnings[ids] = now
        stopped = []
        for i in due.tolist():
            if i in running:
                try:
                    self._constraint_check(i)
                except SimulationDiverged as exc:
                    stopped.append((i, exc))
        return stopped

    def finish(self, finished: list[int]) -> None:
        for i, plant in enumerate(self.plants):
            plant.closure_violation_max_m = float(self._closure_max[i])
            if i in finished:
                plant.step_index = self._steps_done

    # -- the plants' work, for every car at once ------------------------------------------
    def measure(self, i: int, out: np.ndarray) -> None:
        """Car ``i``'s measurements: its row of ``_map``, pitch and roll from its quaternion."""
        out[:] = self._rows[i]
        self.plants[i].finish_measurement(out, self.sensordata[i])

    def _map(self, ids: np.ndarray) -> None:
        """The measurements of cars ``ids`` but pitch and roll at once (``MultibodyPlant.
        _measure``). Each row of the map has at most two nonzero weights of +-1
        (``_order_free``), so the result does not depend on the summation order: it is the solo
        plant's to the bit."""
        sel = slice(None) if len(ids) == len(self.plants) else ids
        self._rows[sel] = self.sensordata[sel] @ self._weights.T - self._offsets[sel]

    def _prep(self, s: int, ids: np.ndarray) -> None:
        """Physics step ``s``'s inputs of cars ``ids``: pad heights and actuator forces."""
        self.mocap[ids, :, 2] = self.pads[ids, min(s, self.pads.shape[1] - 1), :]
        for i in self.live:
            if i in ids:
                self.ctrl[i, : self._n_act] = self.plants[i].actuator_forces

    def _update(self, ids: list[int]) -> None:
        """Each live actuator's update over the step just taken (``MujocoPlant.
        step_actuators``) with the strut velocity of the step's forward pass."""
        n = self._n_act
        for i in self.live:
            if i in ids:
                self.plants[i].step_actuators(self.velocity[i, :n].tolist())

    def _closure_violations(self, ids: np.ndarray) -> np.ndarray:
        """Per car of ``ids``, the largest loop-closure residual (m) of the last forward pass:
        MuJoCo's ``efc_pos`` of the closure rows, ``p1 - p2`` of each connect's anchors in world
        and ``L - L0 - a0`` of each tendon equality."""
        (b1, b2), (a1, a2) = self._bodies, self._anchors
        every = len(ids) == len(self.plants)
        sel = slice(None) if every else ids
        xpos, xmat = self.xpos[sel], self.xmat[sel].reshape(len(ids), -1, 3, 3)
        p1 = xpos[:, b1] + np.einsum("ckij,ckj->cki", xmat[:, b1], a1[sel])
        p2 = xpos[:, b2] + np.einsum("ckij,ckj->cki", xmat[:, b2], a2[sel])
        connect = np.abs(p1 - p2).max(axis=(1, 2), initial=0.0)
        tendon = np.abs(self.ten_length[sel][:, self._tendons] - self._tendon_ref[sel])
        return np.maximum(connect, tendon.max(axis=1, initial=0.0))

    def _constraint_check(self, i: int) -> None:
        """The plant's divergence check on a copy of car ``i``'s MjData (raises)."""
        plant = self.plants[i]
        self.batch.get_data(i, plant.data)
        plant.step_index = self._steps_done
        plant.closure_violation_max_m = self._closure_max[i]
        plant.check_divergence()
        self._closure_max[i] = plant.closure_violation_max_m
