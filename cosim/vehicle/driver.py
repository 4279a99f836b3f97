"""The driver of the multibody car on the road: follows the scenario's speed profile with the
drive and the brakes (``[multibody.road_mode]``).

Longitudinal PI on the car's forward speed v (world x, m/s): ``F = total_mass * (a_ref +
kp*e + ki*int e)``, e = v_ref - v, the wheels' total torque ``F * R`` (R: rolling radius;
positive drives forward). When F > 0 it is the drive torque, split between the axles'
differentials by ``drive_rear_share`` (``axle_drive``, N m per axle: ``driveline``). Otherwise
``|F| R`` is the brakes' torque, split between the wheels by ``brake_front_share`` (half an
axle's share each). A brake is friction: its torque T_b opposes the wheel's spin and cannot turn
it backwards, so it holds a standing wheel with whatever torque the tire puts on it up to T_b.
The brakes are MuJoCo ``damper`` actuators on the spin joints (torque -c omega, integrated
implicitly by ``implicitfast``), and ``brake`` gives each its coefficient c = T_b /
max(|omega|, LOCK_RATE) from the spin rate of the step before: the torque T_b against the spin
down to ``LOCK_RATE``, below it a torque falling to 0 at standstill (Coulomb friction
regularised over that band). A standing wheel loaded by a torque tau < T_b then turns at tau
LOCK_RATE / T_b: a car held at half the brakes' capacity creeps at 0.5 LOCK_RATE R (about 0.15
mm/s); above the capacity the wheel breaks away (c falls as |omega| grows). Once the profile has
stopped (v_ref = 0) the driver keeps the pedal where it was: each brake's torque is its last
braking torque (0 after driving), at least its share of ``total_mass * HOLD_DECEL * R`` (a car
that never braked is held too), until the car stands and while it stands. The plant calls
``step`` once per physics step, before the step, on the previous step's state; ``spin_rates``
gives the wheels' spin rates then (rad/s, positive rolling forward).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

LOCK_RATE = 1e-3  # rad/s: below it a brake's friction torque falls linearly to 0 (0.3 mm/s tread)
HOLD_DECEL = 3.0  # m/s^2: the least deceleration the brakes' torque is worth once stopped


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
        self._hold = [
            share * total_mass * HOLD_DECEL * rolling_radius for share in self._brake_share
        ]
        self._integral = 0.0
        #: over the step of the last ``step``: drive torque (N m) per axle (front, rear), brake
        #: torque T_b (N m) and coefficient c (N m s/rad, torque -c omega) per wheel (fl, fr,
        #: rl, rr)
        self.axle_drive = [0.0, 0.0]
        self.brake_torque = [0.0] * 4
        self.brake = [0.0] * 4

    def reset(self) -> None:
        self._integral = 0.0
        self.axle_drive = [0.0, 0.0]
        self.brake_torque = [0.0] * 4
        self.brake = [0.0] * 4

    def step(self, k: int, speed: float, dt: float) -> None:
        """Set ``axle_drive`` and ``brake`` for physics step ``k`` at forward ``speed`` (m/s),
        advancing the PI's integral by ``dt`` (s)."""
        if self.v_ref[k] > 0.0:
            error = self.v_ref[k] - speed
            self._integral += error * dt
            gain = self._a_ref[k] + self._kp * error + self._ki * self._integral
            torque = self._mass * gain * self._radius
            if torque > 0.0:
                self.axle_drive = [share * torque for share in self._drive_share]
                self.brake_torque, self.brake = [0.0] * 4, [0.0] * 4
                return
            self.brake_torque = [-share * torque for share in self._brake_share]
        else:  # stopped: the pedal held
            self.brake_torque = [
                max(t, h) for t, h in zip(self.brake_torque, self._hold, strict=True)
            ]
        self.axle_drive = [0.0, 0.0]
        self.brake = [
            t / max(abs(omega), LOCK_RATE)
            for t, omega in zip(self.brake_torque, self._spin_rates(), strict=True)
        ]
