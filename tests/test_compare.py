"""Nonlinear vs linear (issue 6): the lumped MuJoCo half car against its twin, the H1 estimator,
the FD linearisation and its export, and a multibody smoke run."""

import json
import math

import control
import numpy as np
import pytest

from controllers.lqr import BRYSON_CONTROL_WEIGHT, bryson_weights, design_gain, force_inputs
from cosim.analysis.amplitude_sweep import departures
from cosim.analysis.frequency_response import (
    BAND_HZ,
    db,
    h1_estimate,
    pattern_weights,
    periodic_random_road,
    twin_frf,
)
from cosim.analysis.linearization import load_linearization
from cosim.analysis.linearize import linearize, linearize_scenario
from cosim.analysis.modes import dof_groups, match_modes, state_modes
from cosim.analysis.report import FLAG_REL_RMS_ERROR, findings, sweep_finding, sweep_markdown
from cosim.analysis.twin_mapping import multibody_mapping, multibody_twin
from cosim.compare import compare
from cosim.params import load_params
from cosim.scenario import load
from cosim.twin import build_lumped, discretize, simulate, state_space

HALF = "half-passive-iso-c-50kmh"


@pytest.fixture(scope="module")
def half_twin():
    return build_lumped(load_params("ref_a_half"), "half")


@pytest.mark.slow
def test_lumped_half_car_agrees_with_its_twin(tmp_path):
    """Issue 6's done-when: RK4 rel RMS error of body acceleration < 1e-4, FRFs within 0.1 dB
    over 0.5-15 Hz, modes within 0.5 %."""
    result = compare(HALF, tmp_path, ["sim.integrator=rk4"], amplitude_sweep=True)
    assert result["signals"]["heave_acc"]["rel_rms_error"] < 1e-4
    assert all(s["correlation"] > 0.999999 for s in result["signals"].values())
    assert all(s["max_abs_db_difference"] < 0.1 for s in result["frf"]["signals"].values())
    assert len(result["modes"]) == 4
    assert all(abs(m["rel_error_hz"]) < 5e-3 for m in result["modes"])
    # the lumped tire is a tendon: no lift-off nonlinearity, the gap stays flat up to ISO E and
    # a 100 mm bump, and no case departs
    sweep = result["amplitude_sweep"]
    assert len(sweep["cases"]) == 10
    assert max(e for c in sweep["cases"] for e in c["rel_rms_error"].values()) < 1e-4
    assert all(c["causes"] == [] for c in sweep["cases"])
    assert all(d is None for f in sweep["departures"].values() for d in f.values())
    assert json.loads((tmp_path / "compare.json").read_text())["scenario"] == HALF
    figures = ("report.md", "time_histories.png", "psd.png", "frf.png", "amplitude_sweep.png")
    for name in (*figures, "amplitude_sweep.csv", "amplitude_sweep.md"):
        assert (tmp_path / name).stat().st_size > 0


def test_fd_linearisation_modes_of_the_lumped_half_car_match_the_twin(half_twin):
    scenario, source = load(HALF, ["sim.engine=mujoco"])
    lin = linearize_scenario(scenario, source)
    groups = dof_groups(lin.states[: lin.mass.shape[0]], half_twin)
    rows = match_modes(half_twin, state_modes(lin.a, lin.mass, groups))
    assert [r["twin_dof"] for r in rows] == ["heave", "pitch", "wheel_r", "wheel_f"]
    for row in rows:
        assert row["mujoco_group"] == row["twin_dof"]
        assert abs(row["rel_error_hz"]) < 5e-3
        assert abs(row["rel_error_damping"]) < 5e-3


@pytest.mark.parametrize(
    ("pattern", "names"),
    [("heave", ["heave_acc", "susp_travel_f", "tire_load_r"]), ("pitch", ["pitch_acc"])],
)
def test_h1_estimate_on_the_twin_matches_its_analytic_response(half_twin, pattern, names):
    """The twin simulated in the time domain under the pattern's road (pitch: the rear in
    antiphase), estimated by H1, against its analytic response to the same pattern."""
    dt = 1e-3
    road = periodic_random_road(dt, 0.005)
    weights = pattern_weights(pattern, half_twin.corners)
    assert weights == ({"f": 1.0, "r": 1.0} if pattern == "heave" else {"f": 1.0, "r": -1.0})
    dtwin = discretize(state_space(half_twin), dt)
    u = np.zeros((len(road), len(dtwin.inputs)))
    for c in half_twin.corners:
        u[:, dtwin.inputs.index(f"road_{c}")] = weights[c] * road
        u[:, dtwin.inputs.index(f"road_rate_{c}")] = (
            weights[c] * np.diff(road, prepend=road[0]) / dt
        )
    y = simulate(dtwin, u)
    freqs, _ = h1_estimate(road, road, dt)
    band = (freqs >= BAND_HZ[0]) & (freqs <= BAND_HZ[1])
    reference = twin_frf(half_twin, dt, freqs, names, weights=weights)
    for name in names:
        _, estimate = h1_estimate(road, y[:, dtwin.outputs.index(name)], dt)
        assert np.max(np.abs(db(estimate[band]) - db(reference[name][band]))) < 0.1


def test_linearize_export_round_trips_and_gives_the_twins_lqr_gain(tmp_path, half_twin):
    """An LQR on the exported lumped half-car linearisation (Bryson output weights through the
    exported C and D) equals ``design_gain`` on the hand-derived twin."""
    out = tmp_path / "half.npz"
    summary = linearize(HALF, out)
    lin = load_linearization(out)
    assert summary["n_states"] == len(lin.states) == 8
    assert lin.states[:4] == half_twin.dofs
    assert lin.inputs[:2] == ("act_force_f", "act_force_r")
    weights = bryson_weights(half_twin)
    rows = [lin.outputs.index(n) for n in weights]
    acts = [lin.inputs.index(n) for n in force_inputs(half_twin)]
    c, d = lin.c[rows], lin.d[rows][:, acts]
    w = np.diag(list(weights.values()))
    r = BRYSON_CONTROL_WEIGHT * np.eye(len(acts)) + d.T @ w @ d
    gain, _, _ = control.lqr(lin.a, lin.b[:, acts], c.T @ w @ c, (r + r.T) / 2, c.T @ w @ d)
    twin_gain = design_gain(
        state_space(half_twin), control_weight=BRYSON_CONTROL_WEIGHT, output_weights=weights
    )
    np.testing.assert_allclose(gain, twin_gain, rtol=1e-5, atol=1e-6 * np.abs(twin_gain).max())


@pytest.mark.slow
def test_multibody_compare_writes_a_finite_report(tmp_path):
    result = compare("multibody-passive-iso-c-50kmh", tmp_path, ["sim.duration=2.0"])
    for name in ("report.md", "compare.json", "time_histories.png", "frf.png"):
        assert (tmp_path / name).stat().st_size > 0
    numbers = [v for s in result["signals"].values() for v in s.values()]
    numbers += [v for s in result["frf"]["signals"].values() for v in s.values()]
    numbers += [m["mujoco_hz"] for m in result["modes"]]
    assert all(math.isfinite(x) for x in numbers)
    assert {m["class"] for m in result["modes"]} >= {"heave", "pitch", "roll", "wheel_front"}
    # issue 6: at +-5 mm the body-acceleration FRFs agree with the K&C twin within about 1 dB
    # over 0.5-15 Hz, each under the input pattern that excites it
    assert result["frf"]["patterns"] == ["heave", "pitch", "roll"]
    for key in ("heave_acc", "pitch_acc@pitch", "roll_acc@roll"):
        assert result["frf"]["signals"][key]["max_abs_db_difference"] < 1.0, key
    # the findings name every signal over 10 % relative RMS error, and only those
    (flags,) = [line for line in findings(result) if "relative RMS error" in line]
    for name, stats in result["signals"].items():
        assert (f"{name} " in flags) == (stats["rel_rms_error"] > FLAG_REL_RMS_ERROR), name


def test_findings_flag_every_signal_over_ten_percent():
    signals = {
        "heave_acc": {"rel_rms_error": 0.02, "correlation": 0.999},
        "tire_load_fl": {"rel_rms_error": 0.36, "correlation": 0.9},
        "susp_travel_fl": {"rel_rms_error": 1.09, "correlation": 0.5},
        "pitch_acc": {"rel_rms_error": 0.0999, "correlation": 0.99},
    }
    result = {
        "signals": signals,
        "frf": {"signals": {"heave_acc": {"max_abs_db_difference": 0.1}}},
        "modes": [],
        "model": "half",
        "integrator": "rk4",
    }
    (flags,) = [line for line in findings(result) if "relative RMS error" in line]
    assert "tire_load_fl 36.0%" in flags and "susp_travel_fl 109.0%" in flags
    assert "pitch_acc" not in flags and "heave_acc" not in flags
    signals["tire_load_fl"]["rel_rms_error"] = signals["susp_travel_fl"]["rel_rms_error"] = 0.05
    (flags,) = [line for line in findings(result) if "relative RMS error" in line]
    assert flags.startswith("Every compared signal is within 10%")


def test_multibody_twin_from_kc_and_effective_unsprung_masses_matches_the_modes(tmp_path):
    """The multibody car's twin takes the K&C wheel rates and the inertial effective unsprung
    masses: every wheel-hop mode within 1 % and the body modes within 6 %. The Ref A car's part
    masses are set so that its effective unsprung masses are Ref A's (53 and 117 kg) within 2 %,
    by inertia and by weight, and its wheel rates Ref A's within 2 %: the [vehicle]-table twin
    then matches the wheel hops within 2 % too."""
    params = load_params("multibody_ref_a")
    mapping = multibody_mapping(params, tmp_path)
    front, rear = mapping["front"], mapping["rear"]
    for axle, m in mapping.items():
        table = params[f"unsprung_mass_{axle}"]
        assert m["unsprung_mass_inertial_kg"] == pytest.approx(table, rel=0.02), axle
        assert m["unsprung_mass_gravity_kg"] == pytest.approx(table, rel=0.02), axle
        assert m["wheel_rate_Npm"] == pytest.approx(params[f"spring_rate_{axle}"], rel=0.02)
    assert front["twin_unsprung_mass_kg"] == front["unsprung_mass_inertial_kg"]
    assert rear["twin_wheel_rate_Npm"] == rear["wheel_rate_Npm"]
    twin = multibody_twin(params, mapping)
    assert twin.mass[3, 3] == front["twin_unsprung_mass_kg"]
    scenario, source = load("multibody-passive-iso-c-50kmh", ["sim.engine=mujoco"])
    lin = linearize_scenario(scenario, source)
    found = state_modes(lin.a, lin.mass, dof_groups(lin.states[: lin.mass.shape[0]], twin))
    after = match_modes(twin, found)
    before = match_modes(build_lumped(params, "full"), found)
    assert len(after) == 7
    for m in after:
        # body modes: the twin keeps the [vehicle] table's sprung inertias, to which the
        # multibody car's arms and struts add a few per cent (most in roll)
        limit = 0.01 if m["class"].startswith("wheel") else 0.06
        assert abs(m["rel_error_hz"]) < limit, m
    for m in before:
        if m["class"].startswith("wheel"):
            assert abs(m["rel_error_hz"]) < 0.02, m


@pytest.mark.slow
def test_multibody_lqr_compare_reports_both_designs(tmp_path):
    result = compare("multibody-lqr-iso-c-50kmh", tmp_path, ["sim.duration=2.0"])
    q = result["lqr"]
    assert np.shape(q["gain_twin"]) == np.shape(q["gain_mujoco"]) == (4, 14)
    assert q["n_linearisation_states"] == 88
    assert [m["class"] for m in q["reduction"]["kept"]].count("wheel_front") == 2
    closed = q["closed_loop"]
    assert closed["mujoco_gain_on_linearisation"]["stable"]
    # the twin's gain, blind to the rig's chassis sway and yaw (held only by tire friction,
    # about 0.5 Hz), destabilises them once its wheel forces reach the wheels through the
    # struts: what the MuJoCo design's refinement is for. Every other mode stays stable.
    twin_gain = closed["twin_gain_on_linearisation"]
    unstable = [m for m in twin_gain["modes"] if m["damping_ratio"] < 0.0]
    assert all(m["group"] == "horizontal" and m["undamped_hz"] < 1.0 for m in unstable)
    assert {r["status"] for r in q["runs"].values()} == {"ok"}
    assert q["runs"]["mujoco"]["heave_acc_rms"] < q["runs"]["passive"]["heave_acc_rms"]
    assert "modes_vehicle_table_twin" in result
    saved = json.loads((tmp_path / "compare.json").read_text())
    assert saved["lqr"]["gain_mujoco"] == q["gain_mujoco"]
    report = (tmp_path / "report.md").read_text()
    assert "LQR designed on the MuJoCo plant" in report
    assert "effective (inertial) unsprung mass" in report


@pytest.mark.slow
def test_lumped_lqr_compare_designs_the_same_gain_on_both(tmp_path):
    """On a lumped model the MuJoCo linearisation has the twin's states: both designs agree."""
    result = compare("half-b-lqr-bump-20kmh", tmp_path, ["sim.duration=2.0"])
    q = result["lqr"]
    assert q["gain_rel_difference"] < 1e-5
    assert "reduction" not in q
    assert q["closed_loop"]["mujoco_gain_on_linearisation"]["stable"]


def test_the_sweep_section_names_where_and_why_each_signal_departs():
    lift = [{"cause": "tire lift-off", "first_s": 0.45, "corners": ["fl", "fr"]}]
    cases = [
        {"family": "bump", "label": "20 mm", "road_rms_m": 0.002, "road_peak_m": 0.02,
         "rel_rms_error": {"heave_acc": 0.03, "pitch_acc": 0.04}, "causes": []},
        {"family": "bump", "label": "50 mm", "road_rms_m": 0.005, "road_peak_m": 0.05,
         "rel_rms_error": {"heave_acc": 0.63, "pitch_acc": 0.04}, "causes": lift},
    ]  # fmt: skip
    sweep = {
        "threshold": 0.1,
        "duration_s": 4.0,
        "bump_length_m": 2.0,
        "signals": ["heave_acc", "pitch_acc"],
        "cases": cases,
        "departures": departures(cases, ["heave_acc", "pitch_acc"]),
    }
    text = "\n".join(sweep_markdown(sweep))
    assert "| heave_acc | 50 mm (0.63) | tire lift-off (fl, fr from 0.45 s) |" in text
    assert "| pitch_acc | not within the sweep |  |" in text
    assert sweep_finding(sweep) == (
        "Amplitude sweep: heave_acc first passes 10% relative RMS error at bump height 50 mm "
        "(0.63; tire lift-off (fl, fr from 0.45 s))."
    )
