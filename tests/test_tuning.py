"""Global LQR weight tuning on Ref B's bump (a small budget)."""

import pytest

from cosim.tuning import tune_lqr


@pytest.mark.slow
def test_tuning_beats_untuned_weights_and_passive_within_the_travel_limit():
    result = tune_lqr("half-b-lqr-bump-20kmh", ["sim.duration=3"], iterations=2, population=2)
    assert result.objective <= result.untuned_objective
    assert result.tuned["aw_heave"] < result.passive["aw_heave"]
    assert all(1.0 <= m <= 1000.0 for m in result.multipliers.values())
    for corner in ("f", "r"):
        key = f"susp_travel_rms_{corner}"
        assert result.tuned[key] <= 1.5 * result.passive[key] * 1.05


def test_fuzzy_tuning_on_ref_c_beats_its_start_and_passive_within_the_force_limit():
    """Ref C quarter car, sine and step (2 s each), three scaling gains, a tiny budget: the
    optimum is no worse than the printed gains (the start, in the first population), beats
    passive on both roads and keeps within the 2000 N force bound it was given."""
    from cosim.tuning import tune_fuzzy

    step = 'road={type="step", height=0.1, start=5.0}'
    result = tune_fuzzy(
        "quarter-c-fuzzy-sine-1hz",
        {"ge": (1.0, 100.0), "gc": (0.1, 10.0), "gu": (30.0, 3000.0)},
        roads=[[], [step]],
        overrides=["sim.duration=2"],
        force_limit=2000.0,
        start={"ge": 10.0, "gc": 1.0, "gu": 300.0},
        iterations=2,
        population=2,
    )
    assert result.start_gains == pytest.approx({"ge": 10.0, "gc": 1.0, "gu": 300.0})
    assert result.objective <= result.start_objective
    assert result.evaluations >= 2 * 3 * 3
    for tuned, passive in zip(result.tuned, result.passive, strict=True):
        assert tuned["heave_acc_rms"] < passive["heave_acc_rms"]
        assert tuned["peak_force"] <= 2000.0 * 1.02
        assert passive["peak_force"] == 0.0
