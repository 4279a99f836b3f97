"""PID force-tracking loop (Ref A inner loop): per corner, valve voltage from the force error.

:class:`PID` is a discrete parallel PID, ``u = kp*e + I + D`` (Åström & Hägglund form):

- integral by forward Euler with back-calculation anti-windup,
  ``I[k+1] = I[k] + dt*(ki*e[k] + (u_sat[k] - u[k])/tracking_time)``;
- derivative of the error through a first-order filter of bandwidth ``derivative_filter``
  (rad/s, Simulink's ``N``; time constant ``1/N``), backward Euler,
  ``D[k] = (D[k-1]/N + kd*(e[k] - e[k-1]))/(1/N + dt)`` (stable and ringing-free for any ``dt``);
  the error before the first sample is zero (the loop starts at rest);
- output saturation at ``±output_limit``, after an optional feed-forward term is added (the
  back-calculation then sees the output actually applied).

:class:`ForceTrackingLoop` composes any force-demand controller (commands ``act_demand_<c>``) with
one PID per corner: error ``act_demand_<c> - act_force_<c>`` (N), output ``valve_<c>`` (V).

Default gains (:data:`HYDRAULIC_FORCE_LOOP_GAINS`, from :func:`force_loop_gains`) are tuned for
the hydraulic actuator of ``models/params/hydraulic_actuator.toml`` at a 1 ms exchange. With the
piston held, valve voltage to force is ``K/((s + leak)(tau_v*s + 1))``, ``K`` = 4.99e5 N/(s V),
``tau_v`` = 1/30 s. Objective: crossover ``omega_c`` = 200 rad/s with at least 50 deg phase
margin counting 1.5 exchange intervals of delay (sample + hold), and a step overshoot near 10 %.
The derivative zero cancels the valve pole (``kd = kp*tau_v``), so the loop is about ``kp*K/s``
near crossover and ``kp = omega_c/K``; the integral zero at ``0.1*omega_c`` (larger ratios raise
the closed-loop peak: 1.20 at 5 Hz with 0.2) and the derivative filter at 500 rad/s.
:func:`force_loop_margins` gives 52 deg at 196 rad/s and a gain margin of 3.5 (1.5 ms delay).
Discrete loop at 1 ms, piston held (hand-tuned by the sweep over ``omega_c`` 150-250 rad/s and the
integral ratio 0.02-0.2): 1000 N step rises to 90 % in 8 ms, overshoot 10 %; tracking of a
1000 N, 2 Hz sine has an RMS error of 33 N; closed-loop gain 1.02 at 20 Hz, 0.92 at 40 Hz,
-3 dB at 52 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control

from controllers.base import Controller, ControllerContext, corner_signal


@dataclass(frozen=True)
class PIDGains:
    """Parallel PID gains: ``kp`` (V/N), ``ki`` (V/(N s)), ``kd`` (V s/N), ``derivative_filter``
    (rad/s), ``tracking_time`` (s; None: ``sqrt(Ti*Td)``, or ``Ti`` without D)."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    derivative_filter: float = 500.0
    tracking_time: float | None = None


class PID:
    """``channels`` parallel discrete PIDs with the same gains (one per corner), each with a
    filtered derivative, saturation and back-calculation anti-windup; ``update`` takes and
    returns one value per channel."""

    def __init__(
        self,
        gains: PIDGains,
        output_limit: float = math.inf,
        anti_windup: bool = True,
        channels: int = 1,
    ):
        self.gains = gains
        self.output_limit = output_limit
        self.channels = channels
        self.kp, self.ki, self.kd = gains.kp, gains.ki, gains.kd
        self._filter_time = 1.0 / gains.derivative_filter
        tracking = gains.tracking_time
        if tracking is None and gains.ki > 0.0:
            ti = gains.kp / gains.ki
            tracking = math.sqrt(ti * gains.kd / gains.kp) if gains.kd > 0.0 else ti
        self._tracking_gain = 1.0 / tracking if (anti_windup and tracking) else 0.0
        self._dt = -1.0
        self.reset()

    def reset(self) -> None:
        self.integral = [0.0] * self.channels
        self.derivative = [0.0] * self.channels
        self._previous_error = [0.0] * self.channels

    def update(
        self, errors: list[float], dt: float, feedforward: list[float] | None = None
    ) -> list[float]:
        """Outputs for ``errors`` (one per channel) over the next ``dt`` (s); ``feedforward``
        (one per channel) is added before the saturation, so the anti-windup sees the output
        actually applied."""
        if dt != self._dt:  # D[k] = keep*D[k-1] + gain*(e[k] - e[k-1]), as in the docstring
            tf = self._filter_time
            self._dt = dt
            self._keep, self._gain = tf / (tf + dt), self.kd / (tf + dt)
        keep, gain, kp, ki, tracking = self._keep, self._gain, self.kp, self.ki, self._tracking_gain
        limit = self.output_limit
        integral, derivative, previous = self.integral, self.derivative, self._previous_error
        outputs = []
        for i, error in enumerate(errors):
            rate = keep * derivative[i] + gain * (error - previous[i])
            derivative[i] = rate
            previous[i] = error
            raw = kp * error + integral[i] + rate
            if feedforward is not None:
                raw += feedforward[i]
            output = -limit if raw < -limit else limit if raw > limit else raw
            integral[i] += dt * (ki * error + tracking * (output - raw))
            outputs.append(output)
        return outputs


def force_loop_gains(
    force_rate_per_volt: float,
    valve_time_constant: float,
    crossover: float = 200.0,
    integral_ratio: float = 0.1,
    derivative_filter: float = 500.0,
) -> PIDGains:
    """PID gains for the blocked-piston hydraulic force loop ``K/((s + leak)(tau_v*s + 1))``:
    ``kp = crossover/K``, ``kd = kp*tau_v`` (cancels the valve pole), integral zero at
    ``integral_ratio*crossover``."""
    kp = crossover / force_rate_per_volt
    return PIDGains(
        kp=kp,
        ki=kp * integral_ratio * crossover,
        kd=kp * valve_time_constant,
        derivative_filter=derivative_filter,
    )


def force_loop_margins(
    gains: PIDGains,
    force_rate_per_volt: float,
    valve_time_constant: float,
    leakage_rate: float,
    delay: float,
) -> tuple[float, float, float]:
    """(gain margin, phase margin in deg, crossover in rad/s) of the continuous loop with the
    blocked-piston actuator and a 5th-order Padé ``delay`` (s)."""
    s = control.tf("s")
    pid = gains.kp + gains.ki / s + gains.kd * s / (s / gains.derivative_filter + 1)
    plant = force_rate_per_volt / ((s + leakage_rate) * (valve_time_constant * s + 1))
    pade = control.tf(*control.pade(delay, 5))
    gm, pm, _, wc = control.margin(pid * plant * pade)
    return float(gm), float(pm), float(wc)


#: blocked-piston force rate per volt of models/params/hydraulic_actuator.toml:
#: A_p*gamma*sqrt(P_s)*spool_gain = 1.6645e9 N/(m s) * 3e-4 m/V
HYDRAULIC_FORCE_RATE_PER_VOLT = 4.9935e5
HYDRAULIC_VALVE_TIME_CONSTANT = 1.0 / 30.0
HYDRAULIC_VOLTAGE_LIMIT = 10.0
#: valve voltage per m/s of piston velocity that supplies the displaced flow at steady state,
#: A_p/(k_v*g_sv*k_a) = 3.35e-4 m^2 / (0.1101 m^2/s * 3e-4 m/V)
HYDRAULIC_FLOW_FEEDFORWARD = 10.14
HYDRAULIC_FORCE_LOOP_GAINS = force_loop_gains(
    HYDRAULIC_FORCE_RATE_PER_VOLT, HYDRAULIC_VALVE_TIME_CONSTANT
)


class ForceTrackingLoop:
    """``outer`` (force demands ``act_demand_<c>``) followed by one PID per corner writing
    ``valve_<c>`` (V, PID plus flow feed-forward, clipped to ``v_max``).

    Measurements: ``outer.measurements`` then the ``act_force_<c>`` and ``strut_vel_<c>`` it
    lacks; the outer controller receives this whole list and reads its own entries by position
    (they come first). A flow feed-forward opens the valve for the oil the moving piston
    displaces, so the hydraulic stiffness does not lock the suspension:
    ``flow_feedforward * (w + flow_lead * dw/dt)`` with ``w = strut_vel_<c>`` (V per m/s; the
    lead ``flow_lead`` = the valve time constant cancels the valve lag, ``dw/dt`` a backward
    difference over one exchange). Commands:
    ``valve_<c>`` then any outer command that is not a corner force demand (e.g.
    ``act_demand_seat``), passed through. Monitors: the outer's, then ``act_demand_<c>``.
    """

    def __init__(
        self,
        outer: Controller,
        corners: tuple[str, ...],
        gains: PIDGains = HYDRAULIC_FORCE_LOOP_GAINS,
        v_max: float = HYDRAULIC_VOLTAGE_LIMIT,
        flow_feedforward: float = HYDRAULIC_FLOW_FEEDFORWARD,
        flow_lead: float = HYDRAULIC_VALVE_TIME_CONSTANT,
    ):
        self.outer = outer
        self.corners = tuple(corners)
        demand_names = tuple(corner_signal("act_demand", c) for c in corners)
        force_names = tuple(corner_signal("act_force", c) for c in corners)
        vel_names = tuple(corner_signal("strut_vel", c) for c in corners)
        missing = [name for name in demand_names if name not in outer.commands]
        if missing:
            raise ValueError(f"outer controller does not command {missing}")
        self.measurements = tuple(outer.measurements) + tuple(
            name for name in force_names + vel_names if name not in outer.measurements
        )
        self._feedforward = flow_feedforward
        self._lead = flow_lead
        self._previous_vel = [0.0] * len(corners)
        self._passthrough = tuple(
            i for i, name in enumerate(outer.commands) if name not in demand_names
        )
        self.commands = tuple(corner_signal("valve", c) for c in corners) + tuple(
            outer.commands[i] for i in self._passthrough
        )
        self.monitor_names = tuple(outer.monitor_names) + demand_names
        self.monitor = [0.0] * len(self.monitor_names)
        self._n_outer_monitor = len(outer.monitor_names)
        self.pid = PID(gains, output_limit=v_max, channels=len(corners))
        self._channels = tuple(
            (
                outer.commands.index(demand),
                self.measurements.index(force),
                self.measurements.index(vel),
            )
            for demand, force, vel in zip(demand_names, force_names, vel_names, strict=True)
        )

    @classmethod
    def from_config(cls, outer: Controller, cfg: dict, ctx: ControllerContext) -> ForceTrackingLoop:
        """Keys ``kp``, ``ki``, ``kd``, ``derivative_filter``, ``tracking_time`` (default: the
        hydraulic tuning), ``v_max`` (V), ``flow_feedforward`` (V s/m) and ``flow_lead`` (s);
        corners from ``ctx``."""
        options = dict(cfg)
        v_max = options.pop("v_max", HYDRAULIC_VOLTAGE_LIMIT)
        feedforward = options.pop("flow_feedforward", HYDRAULIC_FLOW_FEEDFORWARD)
        lead = options.pop("flow_lead", HYDRAULIC_VALVE_TIME_CONSTANT)
        defaults = HYDRAULIC_FORCE_LOOP_GAINS.__dict__
        gains = PIDGains(**{**defaults, **options})
        return cls(outer, ctx.corners, gains, v_max, feedforward, lead)

    def reset(self) -> None:
        self.outer.reset()
        self.pid.reset()
        self._previous_vel = [0.0] * len(self.corners)
        for i in range(len(self.monitor)):
            self.monitor[i] = 0.0

    def step(self, t: float, y: list[float], dt: float) -> list[float]:
        outer = self.outer
        demands = outer.step(t, y, dt)
        monitor, n = self.monitor, self._n_outer_monitor
        monitor[:n] = outer.monitor
        feedforward, rate, previous = self._feedforward, self._lead / dt, self._previous_vel
        errors, flows = [], []
        for i, (demand_index, force_index, vel_index) in enumerate(self._channels):
            demand = demands[demand_index]
            monitor[n + i] = demand
            errors.append(demand - y[force_index])
            vel = y[vel_index]
            flows.append(feedforward * (vel + rate * (vel - previous[i])))
            previous[i] = vel
        commands = self.pid.update(errors, dt, flows)
        for i in self._passthrough:
            commands.append(demands[i])
        return commands
