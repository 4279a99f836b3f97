"""Suspension actuators: physical devices the plant integrates at the physics rate.

Each class is a bank of ``channels`` identical actuators, one per actuated corner, stepped
together (one call per physics step for the whole car). Common API, one value per channel in
each sequence: ``reset()``, ``output(commands) -> forces`` (N), ``step(dt, commands, rel_vels) ->
forces``, the attribute ``forces`` (N) and the class declarations ``feedthrough``, ``inert`` (no
force, no state: a plant may skip it), ``force_commands`` (the commands are force demands; if
not, a force-demand controller drives the bank through the PID force loop,
``cosim.controller_registry.with_force_loop``) and ``command`` (the commands' signal name,
``<command>_<corner>``: ``act_demand`` or ``valve``). A plant
applies ``output(commands)`` over the physics step after a new command and each ``step``'s
result over the step after it; ``step`` gets the strut velocities at the start of the step just
taken. For the lag and hydraulic actuators the force is a state, so ``output`` is the force now
and a command acts only through ``step`` (no feedthrough); the ideal actuator's force is the
command. The force acts along the actuator's own axis (the strut on the multibody car, which
converts force demands given at the wheel: ``cosim.plants.multibody.MultibodyPlant``), positive
pushes the body up and the wheel down; ``rel_vels`` (m/s) are the actuators' extension rates.
``commands`` are force demands (N) for :class:`IdealActuator` and :class:`LagActuator` and valve
voltages (V) for :class:`HydraulicActuator`, held constant over ``dt``. ``commands`` and
``rel_vels`` are sequences of floats (float64 arrays are used as they are, without a copy);
``forces`` and what ``output`` and ``step`` return are float64 arrays, which a bank may overwrite
at its next ``step`` (the plant copies them into ``data.ctrl``).

Fast path: :meth:`HydraulicActuator.step` runs the bank's update in a compiled kernel
(``_linear_bank_step``, ``_nonlinear_bank_step``, numba) beside
:meth:`HydraulicActuator.step_reference`, the same update in plain Python; the tests hold them
to each other, bit for bit.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path

import control
import numba
import numpy as np

from cosim.paths import params_dir


def _clip(value: float, limit: float) -> float:
    return -limit if value < -limit else limit if value > limit else value


class NoActuator:
    """Struts without actuators (a passive car): zero force whatever the command."""

    feedthrough = False
    inert = True
    force_commands = True
    command = "act_demand"

    def __init__(self, channels: int = 1):
        self.channels = channels
        self.forces = np.zeros(channels)

    def reset(self) -> None:
        """Stateless."""

    def output(self, commands) -> np.ndarray:
        return self.forces

    def step(self, dt: float, commands, rel_vels) -> np.ndarray:
        return self.forces


class IdealActuator:
    """Force equals the demand, clipped to ``force_limit`` (N)."""

    feedthrough = True
    inert = False
    force_commands = True
    command = "act_demand"

    def __init__(self, force_limit: float = math.inf, channels: int = 1):
        self.force_limit = force_limit
        self.channels = channels
        self.forces = np.zeros(channels)

    def reset(self) -> None:
        self.forces = np.zeros(self.channels)

    def output(self, commands) -> np.ndarray:
        """The clipped commands (a new array; NaN passes as NaN)."""
        forces = np.empty(self.channels)
        _clip_bank(np.asarray(commands), self.force_limit, forces)
        return forces

    def step(self, dt: float, commands, rel_vels) -> np.ndarray:
        _clip_bank(np.asarray(commands), self.force_limit, self.forces)
        return self.forces


class LagActuator:
    """First-order lag ``tau*df/dt = clip(demand) - f``, exact for a demand held over ``dt``."""

    feedthrough = False
    inert = False
    force_commands = True
    command = "act_demand"

    def __init__(self, time_constant: float, force_limit: float = math.inf, channels: int = 1):
        if time_constant <= 0.0:
            raise ValueError("time_constant must be positive")
        self.time_constant = time_constant
        self.force_limit = force_limit
        self.channels = channels
        self.forces = np.zeros(channels)
        self._dt = -1.0
        self._decay = 0.0

    def reset(self) -> None:
        self.forces[:] = 0.0

    def output(self, commands) -> np.ndarray:
        return self.forces

    def step(self, dt: float, commands, rel_vels) -> np.ndarray:
        if dt != self._dt:
            self._dt = dt
            self._decay = math.exp(-dt / self.time_constant)
        limit = self.force_limit
        target = np.minimum(np.maximum(commands, -limit), limit)
        forces = self.forces
        forces -= target
        forces *= self._decay
        forces += target
        return forces


@dataclass(frozen=True)
class HydraulicParams:
    """Electro-hydraulic actuator parameters (SI); see ``models/params/hydraulic_actuator.toml``
    for the source (Fialho & Balas 2002) and the mapping onto Ref A's symbols
    (docs/references.md#ref-a-actuator)."""

    piston_area: float = 3.35e-4
    supply_pressure: float = 10342500.0
    alpha: float = 4.515e13
    leakage_rate: float = 1.0
    gamma: float = 1.545e9
    valve_time_constant: float = 1.0 / 30.0
    spool_gain: float = 3.0e-4
    voltage_limit: float = 10.0
    force_limit: float = 3464.74
    model: str = "linear"

    @classmethod
    def from_toml(cls, path: str | Path | None = None, **overrides) -> HydraulicParams:
        """Read a parameter file (default ``models/params/hydraulic_actuator.toml``)."""
        path = Path(path) if path else params_dir() / "hydraulic_actuator.toml"
        with open(path, "rb") as f:
            data = tomllib.load(f)
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown hydraulic actuator parameters in {path}: {sorted(unknown)}")
        return replace(cls(**data), **overrides)

    @property
    def flow_gain(self) -> float:
        """Ref A's k_v (m^2/s): zero-load flow per spool displacement, gamma*sqrt(P_s)/alpha."""
        return self.gamma * math.sqrt(self.supply_pressure) / self.alpha

    @property
    def spool_force_rate(self) -> float:
        """Force rate per spool displacement at zero load, A_p*gamma*sqrt(P_s) (N/(m s))."""
        return self.piston_area * self.gamma * math.sqrt(self.supply_pressure)

    @property
    def hydraulic_stiffness(self) -> float:
        """Force rate per piston velocity, alpha*A_p^2 (N/m)."""
        return self.alpha * self.piston_area**2


class HydraulicActuator:
    """Ref A's electro-hydraulic actuator per channel (docs/references.md#ref-a-actuator), driven
    by a valve voltage ``v`` (V), clipped to ``voltage_limit``::

        df_a/dt = c_v*x_v - k_h*rel_vel - leakage_rate*f_a
        dx_v/dt = (spool_gain*v - x_v)/tau_v

    with ``c_v = A_p*gamma*sqrt(P_s)`` (= 4*beta*A_p*k_v/V0) and ``k_h = alpha*A_p^2``
    (= 4*beta*A_p^2/V0). ``model = "linear"`` integrates this exactly (matrix exponential of the
    triangular 2x2 system with the inputs held over ``dt``: no sub-steps at any ``dt``) and clips
    the force to ``force_limit``. ``model = "nonlinear"`` uses the Fialho & Balas flow law
    ``dP_L/dt = -leakage_rate*P_L - alpha*A_p*rel_vel + gamma*x_v*sqrt(P_s - sign(x_v)*P_L)``,
    ``f_a = A_p*P_L``, by RK4 with ``n_sub = ceil(dt*lambda_max/0.5)`` sub-steps, ``lambda_max``
    the larger of ``1/tau_v`` and the pressure-equation eigenvalue at zero load and full spool,
    ``leakage_rate + gamma*x_max/(2*sqrt(P_s))`` (721 1/s: 2 sub-steps at 1 ms); ``|P_L|`` is kept
    within ``P_s``.
    """

    feedthrough = False
    inert = False
    force_commands = False
    command = "valve"

    def __init__(self, params: HydraulicParams | None = None, channels: int = 1):
        self.params = params or HydraulicParams()
        if self.params.model not in ("linear", "nonlinear"):
            raise ValueError(f"unknown hydraulic model {self.params.model!r}")
        p = self.params
        self.channels = channels
        self._nonlinear = p.model == "nonlinear"
        self._c_v = p.spool_force_rate
        self._k_h = p.hydraulic_stiffness
        self._leak = p.leakage_rate
        self._valve_rate = 1.0 / p.valve_time_constant
        self._voltage_limit, self._force_limit = p.voltage_limit, p.force_limit
        x_max = p.spool_gain * p.voltage_limit
        self.fastest_eigenvalue = max(
            self._valve_rate,
            p.leakage_rate + p.gamma * x_max / (2.0 * math.sqrt(p.supply_pressure)),
        )
        self._dt = -1.0
        self.n_sub = 1
        #: the bank's state, the kernels' one array: row 0 the forces (N), row 1 the spool
        #: displacements (m); ``forces`` and ``spools`` are views of its rows
        self._state = np.zeros((2, channels))
        self.forces, self.spools = self._state

    def reset(self) -> None:
        self._state[:] = 0.0

    def output(self, commands) -> np.ndarray:
        return self.forces

    def _prepare(self, dt: float) -> None:
        """Per-``dt`` coefficients (recomputed only when ``dt`` changes). Linear model over a
        step with the spool target ``x_t = spool_gain*v`` and ``rel_vel`` held, from
        ``f0``, ``x0``: ``f = e2*f0 + c_v*(phi2*x_t + psi*(x0 - x_t)) - k_h*phi2*rel_vel``,
        ``x = x_t + e1*(x0 - x_t)``, with ``e_i = exp(-a_i*dt)`` (``a1 = 1/tau_v``,
        ``a2 = leakage_rate``), ``phi2 = (1 - e2)/a2``, ``psi = (e1 - e2)/(a2 - a1)``. The
        kernels take them as one array each, in the order their first lines unpack."""
        self._dt = dt
        p = self.params
        a1, a2 = self._valve_rate, self._leak
        e1, e2 = math.exp(-a1 * dt), math.exp(-a2 * dt)
        phi2 = (1.0 - e2) / a2 if a2 > 0.0 else dt
        psi = (e1 - e2) / (a2 - a1) if a1 != a2 else dt * e1
        self._force_decay = e2
        self._force_per_volt = self._c_v * (phi2 - psi) * p.spool_gain
        self._force_per_spool = self._c_v * psi
        self._force_per_rel_vel = self._k_h * phi2
        self._spool_per_volt = (1.0 - e1) * p.spool_gain
        self._spool_decay = e1
        self.n_sub = max(1, math.ceil(dt * self.fastest_eigenvalue / 0.5)) if self._nonlinear else 1
        self._linear_coefficients = np.array(
            [
                self._force_decay,
                self._force_per_volt,
                self._force_per_spool,
                self._force_per_rel_vel,
                self._spool_per_volt,
                self._spool_decay,
                self._voltage_limit,
                self._force_limit,
            ]
        )
        self._nonlinear_coefficients = np.array(
            [
                dt / self.n_sub,
                self._valve_rate,
                p.supply_pressure,
                p.gamma,
                self._leak,
                p.alpha * p.piston_area,
                p.spool_gain,
                p.voltage_limit,
                p.piston_area,
                p.force_limit,
            ]
        )

    def step(self, dt: float, commands, rel_vels) -> np.ndarray:
        """The fast path: :meth:`step_reference`'s update by a compiled kernel, the same bits."""
        if dt != self._dt:
            self._prepare(dt)
        commands, rel_vels = np.asarray(commands), np.asarray(rel_vels)
        if self._nonlinear:
            _nonlinear_bank_step(
                self._nonlinear_coefficients, self.n_sub, commands, rel_vels, self._state
            )
        else:
            _linear_bank_step(self._linear_coefficients, commands, rel_vels, self._state)
        return self.forces

    def step_reference(self, dt: float, commands, rel_vels) -> np.ndarray:
        """The bank's update over ``dt`` in plain Python, channel by channel (``step`` is the
        same arithmetic compiled)."""
        if dt != self._dt:
            self._prepare(dt)
        if self._nonlinear:
            return self._step_nonlinear_reference(dt, commands, rel_vels)
        v_max, f_max = self._voltage_limit, self._force_limit
        forces, spools = self.forces, self.spools
        for i, command in enumerate(commands):
            volts = _clip(float(command), v_max)
            spool = float(spools[i])
            force = (
                self._force_decay * float(forces[i])
                + self._force_per_volt * volts
                + self._force_per_spool * spool
                - self._force_per_rel_vel * float(rel_vels[i])
            )
            spools[i] = self._spool_per_volt * volts + self._spool_decay * spool
            forces[i] = _clip(force, f_max)
        return forces

    def _pressure_rate(self, pressure: float, spool: float, rel_vel: float) -> float:
        p = self.params
        drop = p.supply_pressure - pressure if spool >= 0.0 else p.supply_pressure + pressure
        flow = p.gamma * spool * math.sqrt(drop) if drop > 0.0 else 0.0
        return -self._leak * pressure - p.alpha * p.piston_area * rel_vel + flow

    def _step_nonlinear_reference(self, dt: float, commands, rel_vels) -> np.ndarray:
        p = self.params
        h = dt / self.n_sub
        rate = self._valve_rate
        ps = p.supply_pressure
        for i, command in enumerate(commands):
            spool_target = p.spool_gain * _clip(float(command), p.voltage_limit)
            rel_vel = float(rel_vels[i])
            pressure = float(self.forces[i]) / p.piston_area
            spool = float(self.spools[i])
            for _ in range(self.n_sub):
                k1p = self._pressure_rate(pressure, spool, rel_vel)
                k1x = rate * (spool_target - spool)
                x2 = spool + 0.5 * h * k1x
                k2p = self._pressure_rate(pressure + 0.5 * h * k1p, x2, rel_vel)
                k2x = rate * (spool_target - x2)
                x3 = spool + 0.5 * h * k2x
                k3p = self._pressure_rate(pressure + 0.5 * h * k2p, x3, rel_vel)
                k3x = rate * (spool_target - x3)
                x4 = spool + h * k3x
                k4p = self._pressure_rate(pressure + h * k3p, x4, rel_vel)
                k4x = rate * (spool_target - x4)
                pressure = _clip(pressure + h * (k1p + 2.0 * k2p + 2.0 * k3p + k4p) / 6.0, ps)
                spool += h * (k1x + 2.0 * k2x + 2.0 * k3x + k4x) / 6.0
            self.spools[i] = spool
            self.forces[i] = _clip(p.piston_area * pressure, p.force_limit)
        return self.forces


_clip_compiled = numba.njit(_clip)


@numba.njit
def _clip_bank(commands, limit, forces) -> None:
    """``forces[i] = _clip(commands[i], limit)`` (the ideal actuator's output)."""
    for i in range(forces.shape[0]):
        forces[i] = _clip_compiled(commands[i], limit)


@numba.njit
def _linear_bank_step(coefficients, commands, rel_vels, state) -> None:
    """``HydraulicActuator.step_reference``'s linear update of ``state`` (forces, spools) in
    place (coefficients: ``HydraulicActuator._prepare``)."""
    decay, per_volt, per_spool, per_rel_vel = coefficients[0:4]
    spool_per_volt, spool_decay, v_max, f_max = coefficients[4:8]
    forces, spools = state[0], state[1]
    for i in range(forces.shape[0]):
        volts = _clip_compiled(commands[i], v_max)
        spool = spools[i]
        force = decay * forces[i] + per_volt * volts + per_spool * spool - per_rel_vel * rel_vels[i]
        spools[i] = spool_per_volt * volts + spool_decay * spool
        forces[i] = _clip_compiled(force, f_max)


@numba.njit
def _pressure_rate(pressure, spool, rel_vel, ps, gamma, leak, alpha_area) -> float:
    drop = ps - pressure if spool >= 0.0 else ps + pressure
    flow = gamma * spool * math.sqrt(drop) if drop > 0.0 else 0.0
    return -leak * pressure - alpha_area * rel_vel + flow


@numba.njit
def _nonlinear_bank_step(coefficients, n_sub, commands, rel_vels, state) -> None:
    """``HydraulicActuator.step_reference``'s RK4 update of ``state`` (forces, spools) in
    place, ``n_sub`` sub-steps of ``h`` (coefficients: ``HydraulicActuator._prepare``)."""
    h, rate, ps, gamma, leak, alpha_area = coefficients[0:6]
    spool_gain, v_max, area, f_max = coefficients[6:10]
    forces, spools = state[0], state[1]
    for i in range(forces.shape[0]):
        spool_target = spool_gain * _clip_compiled(commands[i], v_max)
        rel_vel = rel_vels[i]
        pressure = forces[i] / area
        spool = spools[i]
        for _ in range(n_sub):
            k1p = _pressure_rate(pressure, spool, rel_vel, ps, gamma, leak, alpha_area)
            k1x = rate * (spool_target - spool)
            x2 = spool + 0.5 * h * k1x
            k2p = _pressure_rate(pressure + 0.5 * h * k1p, x2, rel_vel, ps, gamma, leak, alpha_area)
            k2x = rate * (spool_target - x2)
            x3 = spool + 0.5 * h * k2x
            k3p = _pressure_rate(pressure + 0.5 * h * k2p, x3, rel_vel, ps, gamma, leak, alpha_area)
            k3x = rate * (spool_target - x3)
            x4 = spool + h * k3x
            k4p = _pressure_rate(pressure + h * k3p, x4, rel_vel, ps, gamma, leak, alpha_area)
            k4x = rate * (spool_target - x4)
            pressure = _clip_compiled(pressure + h * (k1p + 2.0 * k2p + 2.0 * k3p + k4p) / 6.0, ps)
            spool += h * (k1x + 2.0 * k2x + 2.0 * k3x + k4x) / 6.0
        spools[i] = spool
        forces[i] = _clip_compiled(area * pressure, f_max)


def hydraulic_transfer_function(
    params: HydraulicParams | None = None, input: str = "valve"
) -> control.TransferFunction:
    """Linear model's force response (N) to ``input`` ``"valve"`` (V) or ``"rel_vel"`` (m/s)::

        F = c_v*g/tau / ((s + 1/tau)(s + leak)) * V  -  k_h/(s + leak) * rel_vel

    (SISO: python-control converts MIMO transfer functions to state space only with slycot.)
    """
    p = params or HydraulicParams()
    if input == "valve":
        gain = p.spool_force_rate * p.spool_gain / p.valve_time_constant
        valve_rate = 1.0 / p.valve_time_constant
        den = [1.0, valve_rate + p.leakage_rate, p.leakage_rate * valve_rate]
        return control.tf([gain], den, inputs="valve", outputs="force")
    if input == "rel_vel":
        return control.tf(
            [-p.hydraulic_stiffness], [1.0, p.leakage_rate], inputs="rel_vel", outputs="force"
        )
    raise ValueError(f"unknown input {input!r} (valve, rel_vel)")


def actuator_from_config(
    cfg: dict, channels: int = 1
) -> NoActuator | IdealActuator | LagActuator | HydraulicActuator:
    """A bank of ``channels`` actuators from ``{"kind": ..., ...}``.

    ``"none"``: no options; ``"ideal"``: ``force_limit``; ``"lag"``: ``time_constant``,
    ``force_limit``; ``"hydraulic"``: ``params`` (a TOML path, default
    ``models/params/hydraulic_actuator.toml``) and any :class:`HydraulicParams` field as an
    override (e.g. ``model = "nonlinear"``).
    """
    options = dict(cfg)
    kind = options.pop("kind", "ideal")
    if kind == "none":
        return NoActuator(channels, **options)
    if kind == "ideal":
        return IdealActuator(**options, channels=channels)
    if kind == "lag":
        return LagActuator(**options, channels=channels)
    if kind == "hydraulic":
        path = options.pop("params", None)
        return HydraulicActuator(HydraulicParams.from_toml(path, **options), channels)
    raise ValueError(f"unknown actuator kind {kind!r} (none, ideal, lag, hydraulic)")
