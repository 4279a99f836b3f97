"""The driveline of the multibody car on the road: an open differential per driven axle, its
halfshaft torques reacted at the chassis.

An open differential (massless gears, no friction) gives both of its wheels the same torque,
half the axle's drive torque, whatever their speeds. Each halfshaft's torque T acts on its wheel
about the wheel's spin axis a (the world axis of the hinge ``spin_c``, positive rolling forward)
and, as the differential housing is carried by the chassis, -T about the same axis on the
chassis: a pure couple pair between wheel and chassis, applied as ``xfrc_applied`` torques
(world frame). Its generalized force is T (J_wheel - J_chassis)^T a, J the bodies' rotational
Jacobians: T on the spin joint, nothing on the chassis's free joint (the couple is internal),
and T a . omega_k on each suspension joint, omega_k the wheel carrier's angular velocity per
unit rate of that joint (the drive's jacking through the suspension's pitch geometry). The
brakes, by contrast, are actuators ``brake_c`` on the spin joints (``assembly``, ``driver``),
reacted at the upright or knuckle, as outboard brakes: they load only the spin joints.

MuJoCo's site transmission with a ``refsite`` on the chassis would also react at the chassis,
but its gear is fixed in the refsite's frame, so its torque would not follow the wheel's spin
axis as the wheel steers and cambers; the applied pair does, from the axis of the last position
stage (the step before).
"""

from __future__ import annotations

import mujoco
import numba
import numpy as np

from cosim.vehicle.geometry import AXLES, CORNERS, axle


def open_differential(axle_torque: float) -> tuple[float, float]:
    """Left and right halfshaft torques (N m) of an open differential given ``axle_torque``."""
    half = 0.5 * axle_torque
    return half, half


class Driveline:
    """The halfshaft torque pairs of the car in ``model``/``data``, one open differential per
    axle (``AXLES`` order), wheels in ``CORNERS`` order."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        joint = mujoco.mjtObj.mjOBJ_JOINT
        self._spin_joints = [mujoco.mj_name2id(model, joint, f"spin_{c}") for c in CORNERS]
        self._wheels = [int(model.jnt_bodyid[j]) for j in self._spin_joints]
        self._chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
        #: per wheel: its axle (``AXLES`` index) and its side of the differential (0 left)
        self._slots = [(AXLES.index(axle(c)), 0 if c.endswith("l") else 1) for c in CORNERS]
        self._xaxis, self._xfrc = data.xaxis, data.xfrc_applied
        self._joint_ids = np.array(self._spin_joints, dtype=np.int64)
        self._wheel_ids = np.array(self._wheels, dtype=np.int64)
        self._torques = np.zeros(len(CORNERS))
        #: halfshaft torques (N m) per wheel of the last ``apply``
        self.halfshaft_torques = [0.0] * len(CORNERS)

    def apply(self, axle_torques) -> None:
        """Apply ``axle_torques`` (N m, per axle, positive driving forward) through the
        differentials: each wheel's torque about its spin axis, minus their sum on the chassis."""
        shares = [open_differential(t) for t in axle_torques]
        torques = [shares[a][side] for a, side in self._slots]
        self._torques[:] = torques
        _apply_couples(self._xaxis, self._xfrc, self._joint_ids, self._wheel_ids, self._chassis,
                       self._torques)  # fmt: skip
        self.halfshaft_torques = torques


@numba.njit
def _apply_couples(xaxis, xfrc, joints, wheels, chassis, torques):
    """Each wheel's torque ``torques[i]`` about its spin joint's world axis in ``xfrc`` (its
    torque columns), and minus their sum on the chassis: the plain loop, compiled (one call a
    physics step; numpy's fancy indexing cost more than the arithmetic)."""
    for k in range(3):
        xfrc[chassis, 3 + k] = 0.0
    for i in range(joints.shape[0]):
        for k in range(3):
            couple = torques[i] * xaxis[joints[i], k]
            xfrc[wheels[i], 3 + k] = couple
            xfrc[chassis, 3 + k] -= couple
