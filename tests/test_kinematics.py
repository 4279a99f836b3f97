"""Parallel wheel travel of the multibody car (cosim.kinematics)."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from cosim.kinematics import (
    N_POSES,
    anti_dive_pct,
    anti_squat_pct,
    corner_sweep,
    run_kinematics,
)
from cosim.params import load_params
from cosim.vehicle.geometry import contact_centre

MID = N_POSES // 2


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("kinematics")
    result = run_kinematics("multibody_ref_a", out)
    for name in ("kinematics_front.csv", "kinematics_rear.csv", "kinematics.png"):
        assert (out / name).stat().st_size > 0
    return result


@pytest.fixture(scope="module")
def sedan(tmp_path_factory):
    out = tmp_path_factory.mktemp("kinematics_sedan")
    result = run_kinematics("multibody_sedan", out)
    for name in ("kinematics_targets.csv", "kinematics_summary.json"):
        assert (out / name).stat().st_size > 0
    return result


def test_double_wishbone_gains_negative_camber_in_bump(summary):
    assert summary["camber_gain_front_deg_per_m"] < -5.0


def test_bump_steer_is_small(summary):
    for axle in ("front", "rear"):
        assert abs(summary[f"bump_steer_{axle}_deg_per_m"]) < 2.0, axle


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_wheel_rate_matches_parameter_set(summary, axle):
    target = summary[f"wheel_rate_{axle}_target_Npm"]
    assert summary[f"wheel_rate_{axle}_Npm"] == pytest.approx(target, rel=0.02)
    assert 0.4 < summary[f"motion_ratio_{axle}"] < 1.2


@pytest.mark.slow
def test_sedan_meets_every_target(sedan):
    """The issue's check: the sedan set's K&C inside every passenger-car target."""
    failed = [t for t in sedan["targets"] if not t["passed"]]
    assert len(sedan["targets"]) == 11
    assert not failed, failed


def _with_axle(name: str, axle: str, **points):
    """``name``'s parameter set with hardpoints of ``[multibody.<axle>]`` replaced."""
    params = load_params(name)
    tables = copy.deepcopy(params.tables)
    tables["multibody"][axle].update(points)
    return dataclasses.replace(params, tables=tables)


def test_steering_axis_is_the_ball_joint_line():
    """Caster, kingpin inclination and scrub radius at design by hand from the ball joints."""
    params = load_params("multibody_sedan")
    sweep = corner_sweep(params, "fl")
    front = params.tables["multibody"]["front"]
    lower, upper = np.array(front["lca_outer"]), np.array(front["uca_outer"])
    axis = upper - lower
    ground = -params["cg_height"]  # the contact centre: below the wheel centre at zero camber
    axis_y_at_ground = lower[1] + (ground - lower[2]) * axis[1] / axis[2]
    caster, kingpin = np.arctan(-axis[0] / axis[2]), np.arctan(-axis[1] / axis[2])
    assert sweep["caster_deg"][MID] == pytest.approx(np.degrees(caster))
    assert sweep["kingpin_deg"][MID] == pytest.approx(np.degrees(kingpin))
    scrub = 1e3 * (front["wheel_centre"][1] - axis_y_at_ground)
    assert sweep["scrub_radius_mm"][MID] == pytest.approx(scrub, abs=1e-6)


def test_contact_centre_of_a_cambered_wheel():
    """Positive camber (top outboard, left wheel): the contact centre lies h tan(camber)
    inboard of the point below the wheel centre."""
    camber, height = np.radians(3.0), 0.30
    spin_axis = np.array([0.0, np.cos(camber), -np.sin(camber)])
    centre = np.array([1.0, 0.75, 0.0])
    expected = centre + [0.0, -height * np.tan(camber), -height]
    assert contact_centre(centre, spin_axis, -height) == pytest.approx(expected, abs=1e-12)


def test_anti_dive_of_trailing_double_arms():
    """Front arms on transverse pivot axes (parallel to y) and a tie rod along y: the carrier
    moves in the side-view plane and its instant centre is where the two arm lines (pivot ->
    ball joint) cross; anti-dive = tan(theta) L p / h from the contact patch to that centre."""
    lower_pivot, upper_pivot = (0.833, -0.357), (0.889, -0.067)
    params = _with_axle(
        "multibody_sedan", "front",
        lca_inner_front=[lower_pivot[0], 0.40, lower_pivot[1]],
        lca_inner_rear=[lower_pivot[0], 0.60, lower_pivot[1]],
        uca_inner_front=[upper_pivot[0], 0.45, upper_pivot[1]],
        uca_inner_rear=[upper_pivot[0], 0.60, upper_pivot[1]],
        tie_rod_inner=[1.093, 0.41, -0.287], tie_rod_outer=[1.093, 0.68, -0.287],
    )  # fmt: skip
    front = params.tables["multibody"]["front"]
    lbj, ubj = np.array(front["lca_outer"])[[0, 2]], np.array(front["uca_outer"])[[0, 2]]
    d_low, d_up = lbj - lower_pivot, ubj - upper_pivot
    s = np.linalg.solve(np.column_stack([d_low, -d_up]), np.subtract(upper_pivot, lower_pivot))
    ic_x, ic_z = lower_pivot + s[0] * d_low
    wc_x, ground = front["wheel_centre"][0], -params["cg_height"]
    tan_theta = (ic_z - ground) / (wc_x - ic_x)
    mb = params.tables["multibody"]
    wheelbase = mb["front"]["wheel_centre"][0] - mb["rear"]["wheel_centre"][0]
    share = mb["road_mode"]["brake_front_share"]
    expected = 100.0 * tan_theta * wheelbase * share / params["cg_height"]
    assert 10.0 < expected < 60.0  # a geometry that actually has anti-dive
    sweep = corner_sweep(params, "fl")
    assert sweep["anti_dive_pct"][MID] == pytest.approx(expected, rel=1e-6)
    assert anti_dive_pct(tan_theta, wheelbase, params["cg_height"], share) == pytest.approx(
        expected
    )


def test_anti_squat_of_links_from_one_transverse_axis():
    """Five rear links whose chassis points all lie on one transverse line: the knuckle turns
    about that line (a trailing arm), the side-view instant centre; anti-squat = tan(theta) L / h
    from the wheel centre to it."""
    axis_x, axis_z = -0.827, -0.207  # 0.5 m ahead of, 0.04 m above the wheel centre
    chassis = [[axis_x, y, axis_z] for y in (0.40, 0.45, 0.50, 0.55, 0.60)]
    params = _with_axle("multibody_sedan", "rear", link_chassis=chassis)
    mb = params.tables["multibody"]
    wc_x, _, wc_z = mb["rear"]["wheel_centre"]
    wheelbase = mb["front"]["wheel_centre"][0] - wc_x
    tan_theta = (axis_z - wc_z) / (axis_x - wc_x)
    expected = 100.0 * tan_theta * wheelbase / params["cg_height"]
    sweep = corner_sweep(params, "rl")
    assert sweep["anti_squat_pct"][MID] == pytest.approx(expected, rel=1e-6)
    assert anti_squat_pct(tan_theta, wheelbase, params["cg_height"]) == pytest.approx(expected)
    assert sweep["camber_deg"] == pytest.approx(0.0, abs=1e-9)  # no front-view rotation
