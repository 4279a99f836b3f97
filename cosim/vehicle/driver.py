"""The driver of the multibody car on the road: follows the scenario's speed profile with the
drive and the brakes (``[multibody.road_mode]``).

Longitudinal PI on the car's forward speed v (world x, m/s): ``F = total_mass * (a_ref +
kp*e + ki*int e)``, e = v_ref - v, the wheels' total torque ``F * R`` (R: rolling radius;
positive drives forward). When F > 0 it is the drive torque, split between the axles'
differentials by ``drive_rear_share`` (``axle_drive``, N m per axle: ``driveline``). Otherwise
``|F| R`` is the brakes' torque, split between the wheels by ``brake_front_share`` (half an
axle's share each). A brake is friction: its torque T_b opposes the wheel's spin and cannot turn
it backwards, so it holds a locked wheel with whatever torque the tire puts on it up to T_b.
The brakes are MuJoCo ``damper`` actuators on the spin joints (torque -c omega, integrated
implicitly by ``implicitfast``), and ``brake`` gives each its coefficient c = T_b /
max(|omega|, LOCK_RATE): the demanded torque against the spin down to ``LOCK_RATE``, below it a
torque falling to 0 at standstill (Coulomb friction regularised over that band). Once the
profile has stopped (v_ref = 0) each brake resists its wheel's spin with c = ``STOP_BRAKE_GAIN
* total_mass / 4 * R^2``. The plant calls ``step`` once per physics step, before the step, on
the previous step's state; ``spin_rates`` gives the wheels' spin rates then (rad/s, positive
rolling forward).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

STOP_BRAKE_GAIN = 20.0  # 1/s: brake force per unit wheel speed (x total mass / 4) once stopped
LOCK_RATE = 1.0  # rad/s: below it a brake's friction torque falls linearly to 0 (0.3 m/s tread)


class SpeedDriver:
    """Speed-following driver for the wheels fl, fr, rl, rr."""

    def __init__(
        self,
        cfg: dict,
        speed_profile,
        time,
        *,
        total_mass: float,
        rolling_radius: float,
        spin_rates: Callable[[], list[float]],
    ):
        t = np.asarray(time, dtype=float)
        #: reference speed (m/s) and acceleration (m/s^2) per physics step
        self.v_ref = np.asarray(speed_profile.speed(t), dtype=float).tolist()
        self._a_ref = np.asarray(speed_profile.accel(t), dtype=float).tolist()
        self._kp, self._ki = cfg["speed_kp"], cfg["speed_ki"]
        brake_f = cfg["brake_front_share"]
        drive_r = cfg["drive_rear_share"]
        self._drive_share = [1 - drive_r, drive_r]  # per axle (AXLES order)
        self._brake_share = [brake_f / 2] * 2 + [(1 - brake_f) / 2] * 2  # per wheel
        self._mass, self._radius = total_mass, rolling_radius
        self._spin_rates = spin_rates
        self._integral = 0.0
        #: over the step of the last ``step``: drive torque (N m) per axle (front, rear), brake
        #: coefficient c (N m s/rad, torque -c omega) per wheel (fl, fr, rl, rr)
        self.axle_drive = [0.0, 0.0]
        self.brake = [0.0] * 4

    def reset(self) -> None:
        self._integral = 0.0
        self.axle_drive = [0.0, 0.0]
        self.brake = [0.0] * 4

    def step(self, k: int, speed: float, dt: float) -> None:
        """Set ``axle_drive`` and ``brake`` for physics step ``k`` at forward ``speed`` (m/s),
        advancing the PI's integral by ``dt`` (s)."""
        radius = self._radius
        if self.v_ref[k] > 0.0:
            error = self.v_ref[k] - speed
            self._integral += error * dt
            gain = self._a_ref[k] + self._kp * error + self._ki * self._integral
            torque = self._mass * gain * radius
            if torque > 0.0:
                self.axle_drive = [share * torque for share in self._drive_share]
                self.brake = [0.0] * 4
                return
            self.axle_drive = [0.0, 0.0]
            self.brake = [
                -share * torque / max(abs(omega), LOCK_RATE)
                for share, omega in zip(self._brake_share, self._spin_rates(), strict=True)
            ]
            return
        self.axle_drive = [0.0, 0.0]
        self.brake = [0.25 * self._mass * STOP_BRAKE_GAIN * radius * radius] * 4
