"""Actuators against closed forms and the linear transfer function."""

import math
from dataclasses import replace

import control
import numpy as np
import pytest

from cosim.actuators import (
    HydraulicActuator,
    HydraulicParams,
    IdealActuator,
    LagActuator,
    actuator_from_config,
    hydraulic_transfer_function,
)


def simulate(actuator, dt, commands, rel_vels):
    return np.array(
        [actuator.step(dt, [u], [w])[0] for u, w in zip(commands, rel_vels, strict=True)]
    )


def test_parameter_file_matches_defaults():
    assert HydraulicParams.from_toml() == HydraulicParams()
    p = HydraulicParams()
    assert p.force_limit == pytest.approx(p.piston_area * p.supply_pressure, rel=1e-5)
    assert p.flow_gain == pytest.approx(0.1100, rel=1e-3)


def test_hydraulic_step_matches_transfer_function():
    dt, t = 1e-3, np.arange(0.0, 0.5, 1e-3)
    volts = np.full_like(t, 0.004)
    force = simulate(HydraulicActuator(), dt, volts, np.zeros_like(t))
    reference = control.forced_response(hydraulic_transfer_function(), t, volts).outputs
    # step k returns the force at t[k] + dt; exact discretisation: agreement to rounding
    assert np.max(np.abs(force[:-1] - reference[1:])) < 1e-6 * np.max(np.abs(reference))


def test_hydraulic_chirp_matches_transfer_function():
    dt, t = 1e-4, np.arange(0.0, 2.0, 1e-4)
    volts = 0.002 * np.sin(2 * np.pi * (0.5 * t + 2.0 * t**2))  # 0.5 -> 8.5 Hz
    rel_vel = 2e-4 * np.sin(2 * np.pi * 3.0 * t)
    force = simulate(HydraulicActuator(), dt, volts, rel_vel)
    reference = (
        control.forced_response(hydraulic_transfer_function(), t, volts).outputs
        + control.forced_response(hydraulic_transfer_function(input="rel_vel"), t, rel_vel).outputs
    )
    # forced_response interpolates inputs linearly, the actuator holds them: ~omega*dt/2 apart
    assert np.max(np.abs(force[:-1] - reference[1:])) < 0.01 * np.max(np.abs(reference))


def test_hydraulic_nonlinear_close_to_linear_for_small_load():
    dt, t = 1e-3, np.arange(0.0, 0.3, 1e-3)
    volts = 0.002 * np.sin(2 * np.pi * 3.0 * t)
    linear = simulate(HydraulicActuator(), dt, volts, np.zeros_like(t))
    nonlinear_actuator = HydraulicActuator(replace(HydraulicParams(), model="nonlinear"))
    nonlinear = simulate(nonlinear_actuator, dt, volts, np.zeros_like(t))
    assert nonlinear_actuator.n_sub == 2
    assert np.max(np.abs(nonlinear - linear)) < 0.02 * np.max(np.abs(linear))


@pytest.mark.parametrize("model", ("linear", "nonlinear"))
def test_hydraulic_limits(model):
    params = replace(HydraulicParams(), model=model)
    actuator = HydraulicActuator(params)
    force = simulate(actuator, 1e-3, np.full(2000, 100.0), np.zeros(2000))
    assert np.all(np.abs(force) <= params.force_limit)
    assert actuator.spools[0] == pytest.approx(params.spool_gain * params.voltage_limit, rel=1e-6)
    assert force[-1] > 0.9 * params.force_limit


def test_hydraulic_piston_velocity_sign():
    actuator = HydraulicActuator()
    actuator.step(1e-3, [0.0], [0.01])  # extension lowers the load pressure
    assert actuator.forces[0] < 0.0


def test_lag_matches_exponential():
    tau, dt = 0.02, 1e-3
    actuator = LagActuator(tau)
    force = simulate(actuator, dt, np.full(100, 500.0), np.zeros(100))
    t = dt * np.arange(1, 101)
    np.testing.assert_allclose(force, 500.0 * (1.0 - np.exp(-t / tau)), rtol=1e-12)


def test_lag_and_ideal_limits():
    lag = LagActuator(0.01, force_limit=1000.0)
    assert max(simulate(lag, 1e-3, np.full(200, 5e3), np.zeros(200))) <= 1000.0
    ideal = IdealActuator(force_limit=1000.0, channels=2)
    assert ideal.step(1e-3, [-5e3, 300.0], [0.0, 0.0]).tolist() == [-1000.0, 300.0]


def test_channels_are_independent_actuators():
    """A four-channel bank gives each channel what a one-channel actuator gives it alone."""
    rng = np.random.default_rng(1)
    volts, rel_vels = rng.normal(0.0, 4.0, (300, 4)).tolist(), rng.normal(0.0, 0.2, (300, 4))
    for model in ("linear", "nonlinear"):
        params = replace(HydraulicParams(), model=model)
        bank = HydraulicActuator(params, channels=4)
        single = [HydraulicActuator(params) for _ in range(4)]
        for v, w in zip(volts, rel_vels.tolist(), strict=True):
            alone = [a.step(1e-3, [v[i]], [w[i]])[0] for i, a in enumerate(single)]
            assert bank.step(1e-3, v, w).tolist() == alone


@pytest.mark.parametrize("model", ("linear", "nonlinear"))
@pytest.mark.parametrize("dt", (5e-4, 1e-3, 7e-3))
def test_hydraulic_fast_path_is_the_reference_bit_for_bit(model, dt):
    """The compiled bank update against the plain Python one, from the same states, over random
    valve voltages (within and beyond the limit) and strut velocities large enough to drive the
    force into its limit; the 7 ms step takes the nonlinear model to more sub-steps."""
    rng = np.random.default_rng(7)
    params = replace(HydraulicParams(), model=model)
    fast, reference = HydraulicActuator(params, 4), HydraulicActuator(params, 4)
    saturated = 0
    for _ in range(2000):
        volts = rng.normal(0.0, 8.0, 4)
        rel_vels = rng.normal(0.0, 0.3, 4)
        forces = fast.step(dt, volts, rel_vels)
        expected = reference.step_reference(dt, volts.tolist(), rel_vels.tolist())
        assert np.array_equal(forces, expected)
        assert np.array_equal(fast.spools, reference.spools)
        saturated += int(np.sum(np.abs(forces) >= 0.999 * params.force_limit))
    assert (
        fast.n_sub == reference.n_sub == (1 if model == "linear" else math.ceil(dt * 721.2 / 0.5))
    )
    assert saturated > 0  # the force (or pressure) limit was reached


def test_actuator_from_config():
    assert isinstance(actuator_from_config({"kind": "ideal"}), IdealActuator)
    assert actuator_from_config({"kind": "hydraulic"}, channels=4).channels == 4
    assert actuator_from_config({"kind": "lag", "time_constant": 0.01}).time_constant == 0.01
    hydraulic = actuator_from_config({"kind": "hydraulic", "model": "nonlinear"})
    assert hydraulic.params.model == "nonlinear"
    with pytest.raises(ValueError, match="unknown actuator kind"):
        actuator_from_config({"kind": "magnetic"})
    assert math.isinf(IdealActuator().force_limit)
