"""LQR gains against a closed-form case and its effect on the reference half car."""

import json

import numpy as np
import pytest

from controllers.lqr import design_gain
from cosim.cli import main
from cosim.params import load_params
from cosim.twin import build_lumped, state_space


@pytest.mark.parametrize(("q", "r"), [(1e6, 1.0), (1e8, 1e-2), (3e4, 1e-4)])
def test_one_dof_gain_matches_the_closed_form_riccati_solution(q, r):
    """m z'' + c z' + k z = u with Q = diag(q, 0), R = r: solving the 2x2 Riccati equation by hand
    gives K1 = sqrt(k^2 + q/r) - k and K2 = sqrt(c^2 + 2 m K1) - c."""
    p = load_params("ref_c_quarter")
    m, k, c = p["sprung_mass"], p["spring_rate"], p["damping"]
    gain = design_gain(state_space(build_lumped(p, "quarter")), state_weight=q, control_weight=r)
    k1 = np.sqrt(k**2 + q / r) - k
    k2 = np.sqrt(c**2 + 2 * m * k1) - c
    np.testing.assert_allclose(gain, [[k1, k2]], rtol=1e-8)


def _metrics(tmp_path, controller):
    out = tmp_path / controller
    assert (
        main(
            [
                "run",
                "half-passive-iso-c-50kmh",
                "--out",
                str(out),
                "--quiet",
                "--set",
                f"controller.type={controller}",
            ]
        )
        == 0
    )
    return json.loads((out / "metrics.json").read_text())


def test_default_lqr_lowers_body_acceleration_on_the_reference_half_car(tmp_path):
    passive, lqr = _metrics(tmp_path, "passive"), _metrics(tmp_path, "lqr")
    assert lqr["heave_acc_rms"] < 0.9 * passive["heave_acc_rms"]
    assert lqr["pitch_acc_rms"] < 0.9 * passive["pitch_acc_rms"]


def test_lqr_on_the_exported_mujoco_linearisation_equals_the_twin_design(tmp_path):
    """`cosim linearize` of the lumped half car has the twin's states, so the LQR designed on
    it (controller option model_file) must equal the one designed on the hand-derived twin."""
    from controllers.base import ControllerContext
    from controllers.lqr import from_config
    from cosim.analysis.lqr_design import prepare

    path = tmp_path / "half.npz"
    assert main(["linearize", "half-b-lqr-bump-20kmh", "--out", str(path)]) == 0
    lumped = build_lumped(load_params("ref_b_half"), "half")
    ctx = ControllerContext(
        "half",
        lumped.corners,
        lumped.corner_x,
        lumped.corner_y,
        dict(load_params("ref_b_half").values),
        1e-3,
        twin=lumped,
    )
    on_file = from_config(*prepare("lqr", {"type": "lqr", "model_file": str(path)}, ctx))
    on_twin = from_config(*prepare("lqr", {"type": "lqr"}, ctx))
    np.testing.assert_allclose(on_file._gains, on_twin._gains, rtol=1e-5, atol=1e-6)


# -- LQR on the MuJoCo linearisation: the reduction to the measured twin states -----------------
def _bryson(lumped):
    from controllers.lqr import BRYSON_CONTROL_WEIGHT, bryson_weights

    return {
        "control_weight": BRYSON_CONTROL_WEIGHT,
        "output_weights": bryson_weights(lumped),
    }


def test_reduction_of_a_lumped_export_reproduces_the_twin_gain(tmp_path):
    """Forced through the multibody path (modal truncation in measured coordinates), the lumped
    half car's export keeps all 4 modes with C_m = I: the reduced model is A itself and its LQR
    gain equals ``design_gain`` on the hand-derived twin."""
    from cosim.analysis.linearization import load_linearization
    from cosim.analysis.lqr_design import reduce_to_twin_states

    path = tmp_path / "half.npz"
    assert main(["linearize", "half-passive-iso-c-50kmh", "--out", str(path)]) == 0
    lin = load_linearization(path)
    lumped = build_lumped(load_params("ref_a_half"), "half")
    reduced = reduce_to_twin_states(lin, lumped)
    assert [m["class"] for m in reduced.kept] == ["heave", "pitch", "wheel_rear", "wheel_front"]
    assert reduced.augmented is None
    np.testing.assert_allclose(reduced.system.A, lin.a, atol=1e-6 * np.abs(lin.a).max())
    gain = design_gain(reduced.system, **_bryson(lumped))
    twin_gain = design_gain(state_space(lumped), **_bryson(lumped))
    np.testing.assert_allclose(gain, twin_gain, rtol=1e-5, atol=1e-6 * np.abs(twin_gain).max())


@pytest.fixture(scope="module")
def multibody_lin():
    from cosim.analysis.linearize import linearize_scenario
    from cosim.scenario import load

    scenario, source = load("multibody-lqr-iso-c-50kmh", ["sim.engine=mujoco"])
    return scenario, linearize_scenario(scenario, source)


@pytest.fixture(scope="module")
def multibody_twin():
    return build_lumped(load_params("multibody_ref_a"), "full")


def test_multibody_reduction_has_exactly_the_fd_body_and_wheel_hop_modes(
    multibody_lin, multibody_twin
):
    """The 14-state model of the 88-state multibody linearisation: its eigenvalues are the FD
    modes ``cosim compare`` pairs with the twin's 7 modes, and its states are the measured ones
    (``C_r`` maps them to themselves)."""
    from controllers.lqr import state_measurements
    from cosim.analysis.lqr_design import reduce_to_twin_states
    from cosim.analysis.modes import dof_groups, match_modes, state_modes

    _, lin = multibody_lin
    assert len(lin.states) == 88
    reduced = reduce_to_twin_states(lin, multibody_twin)
    sys = reduced.system
    assert tuple(sys.state_labels) == tuple(state_space(multibody_twin).state_labels)
    assert sys.A.shape == (14, 14)
    lam = np.linalg.eigvals(sys.A)
    hz = np.sort(np.abs(lam[lam.imag > 0]) / 2 / np.pi)
    groups = dof_groups(lin.states[: lin.mass.shape[0]], multibody_twin)
    fd = match_modes(multibody_twin, state_modes(lin.a, lin.mass, groups))
    np.testing.assert_allclose(hz, np.sort([m["mujoco_hz"] for m in fd]), rtol=1e-6)
    zeta = {round(abs(x) / 2 / np.pi, 6): -x.real / abs(x) for x in lam[lam.imag > 0]}
    for m in fd:
        assert zeta[round(m["mujoco_hz"], 6)] == pytest.approx(m["mujoco_damping_ratio"], 1e-6)
    rows = [list(sys.output_labels).index(n) for n in state_measurements(multibody_twin)]
    np.testing.assert_allclose(np.asarray(sys.C)[rows], np.eye(14), atol=1e-8)
    assert {m["group"] for m in reduced.extra} == {"horizontal"}  # sway and yaw on the tires


def test_multibody_designed_gain_stabilises_the_full_linearisation(multibody_lin, multibody_twin):
    """The output-feedback refinement keeps the sway and yaw modes the measurements see stable
    on all 88 states (the surge drift, |lambda| < 0.01 1/s, aside), with a lower design cost."""
    from cosim.analysis.lqr_design import closed_loop, design_on_linearisation

    _, lin = multibody_lin
    design = design_on_linearisation(lin, multibody_twin, **_bryson(multibody_twin))
    assert design.gain.shape == (4, 14)
    lam = np.linalg.eigvals(closed_loop(lin, design.gain, multibody_twin))
    assert lam[np.abs(lam) >= 0.01].real.max() < 0.0
    assert design.output_feedback["cost"] < design.output_feedback["cost_start"]


@pytest.mark.slow
def test_multibody_lqr_scenario_beats_passive_on_heave_acceleration(tmp_path):
    runs = {}
    for name in ("multibody-lqr-iso-c-50kmh", "multibody-passive-iso-c-50kmh"):
        out = tmp_path / name
        args = ["run", name, "--out", str(out), "--quiet", "--no-rrd", "--set", "sim.duration=3"]
        assert main(args) == 0
        runs[name] = json.loads((out / "metrics.json").read_text())
    lqr, passive = runs["multibody-lqr-iso-c-50kmh"], runs["multibody-passive-iso-c-50kmh"]
    assert lqr["status"] == "ok"
    assert lqr["heave_acc_rms"] < 0.97 * passive["heave_acc_rms"]


def test_output_feedback_with_every_state_measured_is_the_riccati_gain():
    """Measuring every state, the best static feedback for any initial state is the LQR gain,
    so ``output_feedback_gain`` (L-BFGS, then Newton) must land on ``control.lqr``'s gain from a
    zero start: a quarter car (250 kg body, 40 kg wheel, 16 kN/m, 1 kN s/m, 160 kN/m tire)."""
    import control

    from cosim.analysis.lqr_design import output_feedback_gain

    m_s, m_u, k_s, c_s, k_t = 250.0, 40.0, 16e3, 1e3, 160e3
    mass = np.diag([m_s, m_u])
    stiffness = np.array([[k_s, -k_s], [-k_s, k_s + k_t]])
    damping = np.array([[c_s, -c_s], [-c_s, c_s]])
    acceleration = [-np.linalg.solve(mass, stiffness), -np.linalg.solve(mass, damping)]
    a = np.block([[np.zeros((2, 2)), np.eye(2)], acceleration])
    b = np.array([[0.0], [0.0], [1.0 / m_s], [-1.0 / m_u]])
    sys = control.ss(a, b, np.eye(4), np.zeros((4, 1)), inputs=["act_force"])
    weights = {"state_weight": 1e6, "control_weight": 1e-2}
    want, _, _ = control.lqr(a, b, np.diag([1e6, 1e6, 0.0, 0.0]), 1e-2 * np.eye(1))

    gain, summary = output_feedback_gain(sys, 4, [np.zeros((1, 4))], **weights)
    np.testing.assert_allclose(gain, want, rtol=1e-7, atol=1e-9 * np.abs(want).max())
    assert summary["newton_steps"] >= 1
    assert summary["gradient_max"] < 1e-9 * summary["cost"]
