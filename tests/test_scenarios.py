"""Built-in scenarios: every one runs; multibody physics checked against statics."""

import mujoco
import numpy as np
import pytest

from cosim import run, scenario

BUILTIN = sorted(scenario.builtin_scenarios())


@pytest.mark.slow
@pytest.mark.parametrize("name", BUILTIN)
def test_every_builtin_scenario_runs_cleanly(name):
    scen, source = scenario.load(name)
    sim = run.build(scen, source)
    rec = run.execute(sim)
    assert rec.status == "ok", rec.cause
    meas = rec.measurements[: rec.n]
    assert np.isfinite(meas).all()
    if hasattr(sim.plant, "closure_violation_max_m"):
        assert sim.plant.closure_violation_max_m < 1e-3
        assert sim.plant.warning_count == 0


@pytest.mark.slow
def test_braking_on_the_road_transfers_load_by_m_a_h_over_l():
    """Road mode (the road car, Magic Formula tires), 80 -> 0 km/h in 5 s on a flat road: in the
    steady part of the stop the front tires gain and the rear lose m*a*h/L in total (m, h: mass
    and CG height of the whole car from the compiled model), and the body pitches nose-down; no
    pitch moment is imposed. (The contact tire is the rig's: locked by friction brakes, its soft
    friction rows carry about a fifth of the load, so it cannot brake the car on the road.)"""
    scen, source = scenario.load(
        "multibody-road-braking-80kmh", ["drive.decel_start=1", "sim.duration=5"]
    )
    sim = run.build(scen, source)
    plant = sim.plant
    plant.reset()
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    chassis = m.body("chassis").id
    mass = float(m.body_subtreemass[chassis])
    cg_height = float(d.subtree_com[chassis][2])  # flat road at z = 0
    rec = run.execute(sim)
    cols = rec.columns()
    steady = (cols["time"] > 3.0) & (cols["time"] < 4.5)
    decel = (80 / 3.6) / 5.0
    wheelbase = sim.params.wheelbase
    front = cols["tire_load_fl"][steady].mean() + cols["tire_load_fr"][steady].mean()
    rear = cols["tire_load_rl"][steady].mean() + cols["tire_load_rr"][steady].mean()
    expected = mass * decel * cg_height / wheelbase
    assert front == pytest.approx(expected, rel=0.05)
    assert rear == pytest.approx(-expected, rel=0.05)
    assert cols["pitch"][steady].mean() > 0.005


def test_an_override_that_changes_a_tables_type_replaces_the_table():
    """ISO -> flat drops the ISO keys; keys set on the same command line (before or after the
    type) are kept; the same type merges as any override does."""
    flat, _ = scenario.load("half-passive-iso-c-50kmh", ["road.type=flat"])
    assert flat.road == scenario.FlatRoadCfg(type="flat")
    sine, _ = scenario.load(
        "half-passive-iso-c-50kmh", ["road.amplitude=0.01", "road.type=sine", "road.wavelength=5"]
    )
    assert (sine.road.type, sine.road.amplitude, sine.road.wavelength) == ("sine", 0.01, 5.0)
    tuned, _ = scenario.load("half-fuzzy-iso-c-50kmh")
    assert "ke_z" in tuned.controller.options()
    skyhook, _ = scenario.load("half-fuzzy-iso-c-50kmh", ["controller.type=skyhook"])
    assert skyhook.controller.options() == {}
    same, _ = scenario.load(
        "half-fuzzy-iso-c-50kmh", ["controller.type=fuzzy", "controller.ke_z=2"]
    )
    assert same.controller.options() == {**tuned.controller.options(), "ke_z": 2}
    lag, _ = scenario.load(
        "half-fuzzy-hydraulic-iso-c-50kmh", ["actuator.type=lag", "actuator.time_constant=0.02"]
    )
    assert (lag.actuator.type, lag.actuator.time_constant) == ("lag", 0.02)


def test_the_resolved_scenario_says_what_was_overridden(tmp_path):
    import tomllib

    from cosim.cli import main

    original, _ = scenario.load("half-passive-iso-c-50kmh")
    out = tmp_path / "run"
    overrides = ["road.type=sine", "road.amplitude=0.01", "road.wavelength=5", "sim.duration=2"]
    args = ["run", "half-passive-iso-c-50kmh", "--out", str(out), "--quiet", "--no-rrd"]
    assert main([*args, *(a for o in overrides for a in ("--set", o))]) == 0
    written = tomllib.loads((out / "scenario.toml").read_text())
    note = f"(overridden: {', '.join(overrides)})"
    assert written["description"] == f"{original.description} {note}"
    assert written["road"] == {"type": "sine", "amplitude": 0.01, "wavelength": 5.0}
    assert tomllib.loads(scenario.to_toml(original))["description"] == original.description
    given, _ = scenario.load("half-passive-iso-c-50kmh", ["description='mine'", "sim.duration=1"])
    assert given.description == "mine"
