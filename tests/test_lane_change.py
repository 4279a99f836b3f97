"""The multibody car through the ISO 3888-2 double lane change at 60 km/h (the built-in
``multibody-road-lane-change-60kmh*`` scenarios): passive, with the fuzzy + PID controller on
hydraulic actuators and with the LQR. The car's footprint (its CG track, yaw and size) must stay
inside the lanes (``path.DoubleLaneChange.clearance``), the record must hold roll, the tire loads
and the actuator forces, the active controllers must act, and every tire must keep its load.

The reference line (``DoubleLaneChange.reference_line``: least peak curvature with the
footprint 0.03 m inside every lane, 0.0222 1/m, v^2 kappa = 0.63 g at 60 km/h) is what makes
it possible: the quintic line between lane centres asked 1.03 g, more than this car's tires
give (the Magic Formula set's lateral peak mu_y falls from 1.15 at 1 kN to 0.95 at 6.5 kN),
and the car spun in the first swerve. The scenarios' drivers model the car's understeer
near the limit (0.006 rad per m/s^2), steer with gain 5 and at up to 20 rad/s; the margins
are thin (a few cm at the lane 3 exit), so the checks are near the edge of what this car does.
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim import run, scenario
from cosim.reproduce_road import footprint_size
from cosim.vehicle.path import DoubleLaneChange, footprint

SCENARIOS = {
    "passive": "multibody-road-lane-change-60kmh",
    "fuzzy": "multibody-road-lane-change-60kmh-fuzzy",
    "lqr": "multibody-road-lane-change-60kmh-lqr",
}


@pytest.fixture(scope="module", params=list(SCENARIOS))
def lane_change(request):
    sc, src = scenario.load(SCENARIOS[request.param])
    sim = run.build(sc, src)
    columns = run.execute(sim).columns()
    return request.param, sc, sim, columns


def _report(name, clearance, c, loads, forces) -> None:
    print(
        f"{name}: clearance {clearance * 1e3:.0f} mm, max |roll| "
        f"{np.degrees(np.abs(c['roll']).max()):.2f} deg, least tire load "
        f"{min(v.min() for v in loads.values()):.0f} N, max |act_force| "
        f"{np.abs(forces).max():.0f} N"
    )


def _outcome(lane_change):
    name, sc, sim, c = lane_change
    half_length, width = footprint_size(sim)
    track = DoubleLaneChange(sc.driver.vehicle_width_m)
    corners = footprint(c["x"], c["y"], c["yaw"], front=half_length, rear=half_length, width=width)
    static = sim.plant.static_tire_load
    loads = {k: c[f"tire_load_{k}"] + static[k] for k in static}
    forces = np.array([c[f"act_force_{k}"] for k in static])
    clearance = track.clearance(corners)
    _report(name, clearance, c, loads, forces)
    return name, track, clearance, c, loads, forces


@pytest.mark.slow
def test_lane_change_records_roll_loads_and_forces(lane_change):
    """The record holds the roll, the tire loads and the actuator forces; the active
    controllers act, the passive car has none."""
    name, _, _, c, _, forces = _outcome(lane_change)
    assert np.abs(c["roll"]).max() > np.radians(1.0)
    if name == "passive":
        assert not forces.any()
    else:
        assert np.abs(forces).max() > 100.0


@pytest.mark.slow
def test_lane_change_stays_inside_the_cones(lane_change):
    name, track, clearance, c, loads, _ = _outcome(lane_change)
    assert c["x"][-1] > track.lanes[-1].x_end  # through the whole track
    assert clearance > 0.0
    assert all(v.min() > 0.0 for v in loads.values())  # on all four tires throughout
