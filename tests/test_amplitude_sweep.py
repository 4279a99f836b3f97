"""The amplitude sweep of ``cosim compare`` (``cosim.analysis.amplitude_sweep``): the strut
extension from the motion-ratio table against its closed-form integral, each cause detector at
its threshold and just below it, the ordering of causes, the departure (threshold crossing)
logic, and on the multibody car: linear at ISO A, a tire lifting off on a 100 mm bump, and Ref
C's 0.1 m smoothed step engaging a bump stop."""

import math

import numpy as np
import pytest

from cosim.analysis.amplitude_sweep import (
    DEPARTURE_REL_RMS_ERROR,
    NO_CAUSE,
    CornerLimits,
    cause_text,
    causes,
    corner_limits,
    damper_knee,
    damper_knees,
    departures,
    kinematic_nonlinearity,
    stop_engaged,
    strut_extension,
    sweep_amplitudes,
    sweep_cases,
    tire_lift_off,
    valve_saturation,
)
from cosim.analysis.twin_mapping import multibody_mapping, multibody_twin
from cosim.compare import scenario_pair
from cosim.params import load_params
from cosim.run import build, execute
from cosim.scenario import load
from cosim.vehicle.strut import motion_ratio_travels
from cosim.vehicle.strut_elements import Curve, Stop, StrutElements

T = np.linspace(0.0, 1.0, 101)
TRAVELS = motion_ratio_travels()  # -0.1 ... 0.1 m


def test_strut_extension_is_the_integral_of_the_motion_ratio():
    """MR(x) = a + b x integrates to a x + b x^2 / 2; beyond the table MR is held at its end."""
    a, b = 0.65, 0.8
    table = tuple(a + b * TRAVELS)
    x = np.array([-0.1, -0.0437, 0.0, 0.0123, 0.05, 0.1])
    np.testing.assert_allclose(strut_extension(table, x), a * x + b * x**2 / 2, atol=1e-15)
    end = a * 0.1 + b * 0.01 / 2
    assert strut_extension(table, np.array([0.13]))[0] == pytest.approx(end + (a + 0.08) * 0.03)
    low = -a * 0.1 + b * 0.01 / 2
    assert strut_extension(table, np.array([-0.12]))[0] == pytest.approx(low - (a - 0.08) * 0.02)


def test_stop_engaged_fires_beyond_its_clearance_only():
    compression = -np.where(T >= 0.4, 0.03, 0.0)  # strut extension: 30 mm into bump from 0.4 s
    assert stop_engaged(T, compression, bump=0.03, rebound=None) is None  # at the clearance
    assert stop_engaged(T, compression * 1.001, bump=0.03, rebound=None) == pytest.approx(0.4)
    assert stop_engaged(T, -compression * 1.001, bump=0.03, rebound=None) is None  # extension
    assert stop_engaged(T, -compression * 1.001, bump=None, rebound=0.03) == pytest.approx(0.4)


def test_tire_lift_off_fires_at_zero_load():
    load = np.where((T >= 0.25) & (T < 0.3), 0.0, 3000.0)
    assert tire_lift_off(T, load) == pytest.approx(0.25)
    assert tire_lift_off(T, load + 1e-6) is None


def test_damper_knees_are_the_ends_of_the_first_segment():
    damper = Curve((-1.0, -0.1, 0.0, 0.2, 1.0), (-900.0, -300.0, 0.0, 800.0, 1600.0))
    assert damper_knees(damper) == (-0.1, 0.2)
    assert damper_knees(Curve((-1.0, 1.0), (-1000.0, 1000.0))) == (None, None)  # linear
    assert damper_knees(Curve((-0.5, 0.0, 0.3, 1.0), (-1.0, 0.0, 1.0, 2.0))) == (None, 0.3)
    v = np.where(T >= 0.6, 0.2, 0.05)
    assert damper_knee(T, v, damper) is None
    assert damper_knee(T, v * 1.001, damper) == pytest.approx(0.6)
    assert damper_knee(T, -v / 2, damper) is None  # -0.1 m/s: at the bump knee
    assert damper_knee(T, -v / 2 * 1.001, damper) == pytest.approx(0.6)


def test_valve_saturation_needs_more_than_one_percent_at_the_limit():
    t = np.linspace(0.0, 1.0, 1000)
    valve = np.full(len(t), 3.0)
    valve[500:510] = -10.0  # 1 % of the samples at the limit
    assert valve_saturation(t, valve, 10.0) is None
    valve[510] = 10.0
    assert valve_saturation(t, valve, 10.0) == pytest.approx(t[500])


def test_kinematic_nonlinearity_fires_past_five_percent_of_the_design_ratio():
    table = tuple(1.0 + TRAVELS)  # MR = 1 + x: 5 % off at 50 mm of travel
    assert kinematic_nonlinearity(T, np.full(len(T), 0.049), table, 1.0) is None
    assert kinematic_nonlinearity(T, np.full(len(T), -0.049), table, 1.0) is None
    travel = np.where(T >= 0.7, 0.051, 0.0)
    assert kinematic_nonlinearity(T, travel, table, 1.0) == pytest.approx(0.7)


def test_causes_are_ordered_by_when_they_first_fire():
    """Corner fl hits its bump stop at 0.2 s, rr lifts off at 0.5 s, fl lifts off at 0.6 s."""
    table = tuple(np.full(len(TRAVELS), 0.5))  # MR 0.5: strut extension = travel / 2
    stop = Stop(0.02, Curve((0.0, 0.01), (0.0, 1000.0)))
    elements = StrutElements(bump=stop)
    limits = {c: CornerLimits(3000.0, True, table, 0.5, elements) for c in ("fl", "rr")}
    columns = {
        "time": T,
        "susp_travel_fl": np.where(T >= 0.2, -0.05, 0.0),  # 25 mm strut compression
        "susp_travel_rr": np.zeros(len(T)),
        "tire_load_fl": np.where(T >= 0.6, -3000.0, 0.0),
        "tire_load_rr": np.where(T >= 0.5, -3000.0, 0.0),
    }
    found = causes(columns, limits, None)
    assert [(r["cause"], r["first_s"], r["corners"]) for r in found] == [
        ("stop engaged", pytest.approx(0.2), ["fl"]),
        ("tire lift-off", pytest.approx(0.5), ["rr", "fl"]),
    ]
    assert cause_text(found).startswith("stop engaged (fl from 0.2 s); tire lift-off (rr, fl")
    columns["susp_travel_fl"] = np.where(T >= 0.2, -0.0399, 0.0)  # 19.95 mm: short of it
    columns["tire_load_fl"] = columns["tire_load_rr"] = np.zeros(len(T))
    assert causes(columns, limits, None) == []
    assert cause_text([]) == NO_CAUSE


def test_the_departure_is_the_first_case_past_ten_percent():
    def case(family, label, error):
        return {"family": family, "label": label, "rel_rms_error": {"heave_acc": error},
                "causes": [{"cause": label}]}  # fmt: skip

    rows = [case("iso8608", "A", 0.05), case("iso8608", "B", DEPARTURE_REL_RMS_ERROR)]
    rows += [case("iso8608", "C", math.nan), case("iso8608", "D", 0.12)]
    rows += [case("iso8608", "E", 0.08), case("bump", "5 mm", 0.02)]
    found = departures(rows, ["heave_acc", "roll_acc"])
    assert found["iso8608"]["heave_acc"]["case"] == "D"  # not B (at 10 %), not C (NaN)
    assert found["iso8608"]["heave_acc"]["causes"] == [{"cause": "D"}]
    assert found["iso8608"]["roll_acc"] is None and found["bump"]["heave_acc"] is None


@pytest.mark.slow
def test_multibody_car_is_linear_at_iso_a_and_lifts_a_tire_on_a_100_mm_bump(tmp_path):
    nonlinear, linear, source = scenario_pair("multibody-passive-iso-c-50kmh")
    params = load_params("multibody_ref_a")
    lumped = multibody_twin(params, multibody_mapping(params, tmp_path))
    cases = [c for c in sweep_cases(nonlinear) if c.label in ("A", "100 mm")]
    sweep = sweep_amplitudes(nonlinear, linear, source, lumped, cases)
    iso_a, bump = sweep["cases"]
    assert iso_a["rel_rms_error"]["heave_acc"] < DEPARTURE_REL_RMS_ERROR
    assert iso_a["causes"] == []
    assert "roll_acc" not in bump["rel_rms_error"]  # same road on both tracks: no roll
    departed = sweep["departures"]["bump"]["heave_acc"]
    assert departed["case"] == "100 mm"
    assert {r["cause"] for r in departed["causes"]} & {"tire lift-off", "stop engaged"}


#: elastomer bump stops, 25 mm of strut compression from design before contact
BUMP_STOPS = """
[multibody.front.bump_stop]
clearance = 0.025
travel = [0.0, 0.01, 0.02]
force = [0.0, 1500.0, 6000.0]

[multibody.rear.bump_stop]
clearance = 0.025
travel = [0.0, 0.01, 0.02]
force = [0.0, 1500.0, 6000.0]
"""


@pytest.mark.slow
def test_ref_c_smoothed_step_engages_the_bump_stops(tmp_path):
    """Ref C's 0.1 m smoothed step at 50 km/h on the multibody car: without stops the rear strut
    compresses about 48 mm; with 25 mm-clearance stops the detector names the stop engaging and
    the stop holds the rear compression lower. The strut extension the detector reads (the
    motion-ratio table integrated over the measured travel) matches the strut joint's own."""
    with_stops = tmp_path / "multibody_with_stops.toml"
    with_stops.write_text(load_params("multibody_ref_a").path.read_text() + BUMP_STOPS)
    compression, found = {}, {}
    for params in ("multibody_ref_a", str(with_stops)):
        scenario, source = load(
            "multibody-passive-iso-c-50kmh",
            ["sim.duration=1.5", "road.type=smoothed_step", f"vehicle.params={params}"],
        )
        sim = build(scenario, source)
        columns = execute(sim).columns()
        limits = corner_limits(sim)
        table = limits["rl"].motion_ratio_table
        compression[params] = -strut_extension(table, columns["susp_travel_rl"]).min()
        found[params] = [r["cause"] for r in causes(columns, limits, None)]
    assert compression["multibody_ref_a"] > 0.025 + 0.01  # the stop's clearance, well past
    assert "stop engaged" not in found["multibody_ref_a"]  # no stop in the set
    assert found[str(with_stops)][0] == "stop engaged"
    assert compression[str(with_stops)] < compression["multibody_ref_a"] - 0.003


@pytest.mark.slow
def test_strut_extension_from_the_travel_matches_the_strut_joint():
    """Mid-compression on Ref C's step (40 mm of front wheel travel), the table integral of the
    measured travel against the strut slide's qpos change from static: within 0.2 mm (the loop
    closures' compliance and one physics step between the two)."""
    scenario, source = load(
        "multibody-passive-iso-c-50kmh", ["sim.duration=0.1", "road.type=smoothed_step"]
    )
    sim = build(scenario, source)
    model, data = sim.plant.model, sim.plant.data
    address = model.jnt_qposadr[model.joint("strut_fl").id]
    static = float(data.qpos[address])
    travel = execute(sim).columns()["susp_travel_fl"][-1]
    assert travel < -0.03
    estimate = strut_extension(corner_limits(sim)["fl"].motion_ratio_table, np.array([travel]))
    assert abs(estimate[0] - (data.qpos[address] - static)) < 2e-4
