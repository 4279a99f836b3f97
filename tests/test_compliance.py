"""Compliance steer and camber (``cosim.compliance``) of the car on bushings, chassis clamped:
the front wheel centre's give under a braking force against the arms' bushings by hand, the
mirror symmetry of the two sides, and the ideal-jointed car's zero front compliance in braking
(its front arms pivot on longitudinal axes: no anti-dive, and nothing to give)."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.compliance import TEST_FORCE_N, compliance
from cosim.params import load_params
from cosim.paths import params_dir
from cosim.vehicle.bushing import bushing
from tests.test_bushing import COMPLIANT


@pytest.fixture(scope="module")
def compliant(tmp_path_factory):
    path = tmp_path_factory.mktemp("compliance") / "car.toml"
    path.write_text((params_dir() / "multibody_ref_a.toml").read_text() + COMPLIANT)
    params = load_params(str(path))
    return params, compliance(params)


def hand_braking_give_mm_per_kn(params) -> float:
    """The front wheel centre's longitudinal give (mm/kN) under a braking force at the contact
    centre: the carrier (rigid, side view) on its two ball joints, which share the force by the
    moment about the other joint; each ball joint gives along x as its arm's bushing pair does
    (arm pivot axes along x here): axially F / (2 k_a), and by the pair's conical rate
    k_c = 2 k_conical + k_r s^2 / 2 turning the arm about z and y through the pivots' midpoint,
    F (r_y^2 + r_z^2) / k_c for the ball joint's offset r from it."""
    front = params.tables["multibody"]["front"]
    b = bushing(front, "front")
    wc = np.array(front["wheel_centre"])
    z_contact = wc[2] - (params["cg_height"] + wc[2])  # the ground, below the wheel centre

    def give(arm: str, force: float) -> float:
        a, e = np.array(front[f"{arm}_inner_front"]), np.array(front[f"{arm}_inner_rear"])
        assert abs((e - a)[1]) < 1e-12 and abs((e - a)[2]) < 1e-12  # the axis along x
        span = np.linalg.norm(e - a)
        conical = 2 * b.conical_rate + b.radial_rate * span**2 / 2
        r = np.array(front[f"{arm}_outer"]) - (a + e) / 2
        return force * (1 / (2 * b.axial_rate) + (r[1] ** 2 + r[2] ** 2) / conical)

    z_lower, z_upper = front["lca_outer"][2], front["uca_outer"][2]
    lower = TEST_FORCE_N * (z_upper - z_contact) / (z_upper - z_lower)
    upper = TEST_FORCE_N - lower
    x_lower, x_upper = give("lca", lower), give("uca", upper)
    x_wc = x_lower + (x_upper - x_lower) * (wc[2] - z_lower) / (z_upper - z_lower)
    return 1e3 * x_wc * (1e3 / TEST_FORCE_N)


@pytest.mark.slow
def test_front_braking_give_matches_the_bushings_by_hand(compliant):
    params, result = compliant
    measured = -result["fl"]["braking_longitudinal_mm_per_kN"]  # a braking force points -x
    assert measured == pytest.approx(hand_braking_give_mm_per_kn(params), rel=0.05)


@pytest.mark.slow
def test_the_two_sides_are_mirror_images(compliant):
    _, result = compliant
    for left, right in (("fl", "fr"), ("rl", "rr")):
        for key in ("braking_steer_deg_per_kN", "braking_camber_deg_per_kN"):
            assert result[left][key] == pytest.approx(result[right][key], abs=1e-3)
        assert result[left]["braking_lateral_mm_per_kN"] == pytest.approx(
            -result[right]["braking_lateral_mm_per_kN"], abs=1e-3
        )


@pytest.mark.slow
def test_ideal_front_does_not_give_in_braking():
    result = compliance(load_params("multibody_ref_a"))
    for key in ("braking_steer_deg_per_kN", "braking_longitudinal_mm_per_kN"):
        assert abs(result["fl"][key]) < 1e-3
