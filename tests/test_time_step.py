"""The multibody car at a 1 ms physics step: its loop closures (MuJoCo's soft equality
constraints, time constant raised to 2 timesteps, damping ratio ``[multibody.solver]
equality_solref``) stay within 1 mm, and the ride it computes stays within the integration
error of the 0.25 ms run."""

from __future__ import annotations

import numpy as np
import pytest

from cosim import run, scenario


def ride(timestep: float) -> tuple[float, float]:
    """(largest closure violation (m), RMS heave acceleration (m/s^2)) of 3 s of the passive
    multibody car on ISO C at 50 km/h, physics at ``timestep``, 1 ms exchange."""
    sc, src = scenario.load(
        "multibody-passive-iso-c-50kmh",
        ["sim.duration=3.0", f"sim.timestep={timestep}", "sim.exchange_interval=0.001"],
    )
    sim = run.build(sc, src)
    record = run.execute(sim)
    assert record.status == "ok"
    heave_acc = record.columns()["heave_acc"]
    return sim.plant.closure_violation_max_m, float(np.sqrt(np.mean(heave_acc**2)))


@pytest.mark.slow
def test_one_millisecond_step_closes_the_loops_within_a_millimetre():
    closure, heave = ride(0.001)
    _, reference = ride(0.00025)
    assert closure < 1e-3
    assert heave == pytest.approx(reference, rel=0.03)  # first-order error of a 4x step
