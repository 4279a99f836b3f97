"""Ref D's air spring: the polytropic fit to the source table and the spring in the MuJoCo plant."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from cosim import run, scenario
from cosim.actuators import IdealActuator
from cosim.air_spring import FIT_KEYS, fit_air_spring, from_params
from cosim.errors import InputError
from cosim.params import load_params
from cosim.plants.base import PlantInputs
from cosim.plants.mujoco import build_mujoco_plant

DT = 1e-3


@pytest.fixture(scope="module")
def ref_d():
    return load_params("ref_d_half")


@pytest.fixture(scope="module")
def law(ref_d):
    return from_params(ref_d)


def test_fit_reproduces_the_table_within_half_a_percent_and_matches_the_stored_constants(ref_d):
    table = ref_d.tables["air_spring"]
    fitted = fit_air_spring(table["deflection"], table["stiffness"])
    k_table = np.array(table["stiffness"])
    error = fitted.stiffness(np.array(table["deflection"])) / k_table - 1.0
    assert np.abs(error).max() < 0.005
    for key in FIT_KEYS:
        assert table[key] == pytest.approx(getattr(fitted, key), rel=1e-9), key


def test_rate_at_static_is_the_linear_spring_rate(ref_d, law):
    assert law.stiffness(0.0) == 29250.0
    assert law.stiffness(0.0) == ref_d["spring_rate_front"] == ref_d["spring_rate_rear"]


def test_stiffness_is_minus_the_derivative_of_the_force(law):
    x = np.linspace(-0.15, 0.15, 31)
    h = 1e-6
    finite_difference = -(law.force(x + h) - law.force(x - h)) / (2 * h)
    np.testing.assert_allclose(law.stiffness(x), finite_difference, rtol=1e-7)
    assert law.force(0.0) == 0.0


def test_stiffer_in_compression_than_in_extension(law):
    x = np.linspace(0.001, 0.1, 50)
    assert (law.stiffness(-x) > law.stiffness(0.0)).all()
    assert (law.stiffness(x) < law.stiffness(0.0)).all()
    assert (np.diff(law.stiffness(np.linspace(-0.1, 0.1, 101))) < 0).all()


def _half_car(params, road, rate, spring):
    t = np.arange(len(road)) * DT
    zeros = np.zeros_like(t)
    return build_mujoco_plant(
        params,
        "half",
        PlantInputs(t, road, rate, zeros, zeros, zeros, zeros),
        timestep=DT,
        integrator="implicitfast",
        actuator=IdealActuator(channels=2),
        spring=spring,
    )


def _simulate(plant, commands, name):
    """Run over all input steps with constant ``commands``; the measurement ``name`` per step."""
    out = np.zeros(len(plant.measurement_names))
    column = plant.measurement_names.index(name)
    y = np.zeros(len(plant.inputs.time))
    plant.apply([float(c) for c in commands])
    for k in range(len(y)):
        plant.measure(out)
        y[k] = out[column]
        if k < len(y) - 1:
            plant.advance(1)
    return y


@pytest.mark.parametrize("force", [1500.0, -1500.0])
def test_static_travel_under_an_actuator_force_solves_the_nonlinear_balance(ref_d, law, force):
    """A constant actuator force F at both corners: the body is held by the two struts alone, so
    each air spring balances it, F_air(x) + F = 0, solved here with brentq."""
    road = np.zeros((6001, 2))
    plant = _half_car(ref_d, road, road, "air")
    assert plant.spec.air_actuators == ("air_f", "air_r")
    travel = {c: _simulate(plant, [force, force], f"susp_travel_{c}")[-1] for c in "fr"}
    plant.reset()
    expected = brentq(lambda x: law.force(x) + force, law.min_extension + 1e-6, 0.5)
    for c in "fr":
        assert travel[c] == pytest.approx(expected, rel=1e-6), c
    assert abs(expected - force / law.rate_at_static) > 0.005  # far from the linear spring


def _bump(height):
    """1-cos bump, 2 m long at 10 m/s, front wheel at 0.2 s, rear one wheelbase later."""
    t = np.arange(3001) * DT
    delay = load_params("ref_d_half").wheelbase / 10.0
    z, dz = [], []
    for start in (0.2, 0.2 + delay):
        s = 10.0 * (t - start)
        inside = (s >= 0) & (s <= 2.0)
        z.append(np.where(inside, height / 2 * (1 - np.cos(np.pi * s)), 0.0))
        dz.append(np.where(inside, height / 2 * np.pi * 10.0 * np.sin(np.pi * s), 0.0))
    return np.column_stack(z), np.column_stack(dz)


@pytest.mark.parametrize(("height", "agree"), [(0.001, True), (0.1, False)])
def test_air_and_linear_springs_agree_for_small_bumps_only(ref_d, height, agree):
    road, rate = _bump(height)
    acc = {
        spring: _simulate(_half_car(ref_d, road, rate, spring), [0.0, 0.0], "heave_acc")
        for spring in ("linear", "air")
    }
    difference = np.sqrt(np.mean((acc["air"] - acc["linear"]) ** 2) / np.mean(acc["linear"] ** 2))
    assert (difference < 0.01) if agree else (difference > 0.03), difference


@pytest.mark.parametrize(
    "overrides", [["sim.engine=linear"], ["vehicle.params=ref_a_half"]], ids=["linear", "no-table"]
)
def test_air_spring_needs_mujoco_and_an_air_spring_table(overrides):
    scen, source = scenario.load("ref-d-passive-air-step-36kmh", overrides)
    with pytest.raises(InputError) as err:
        run.build(scen, source)
    assert err.value.field == "vehicle.spring"
