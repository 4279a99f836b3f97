"""The multibody car steered along a path on the road (``[driver]``: cosim.vehicle.path_following):
steady cornering on the 40 m circle both ways against the closed form, its roll gradient
against the K&C prediction, and straight running."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from cosim import run, scenario
from cosim.analysis import roll_gradient
from cosim.errors import InputError
from cosim.params import load_params
from cosim.plants.multibody import pitch_roll
from cosim.twin import GRAVITY

CIRCLE = "multibody-road-circle-40m"
STEADY_S = 2.0  # s: the last seconds of a run, taken as steady


def _drive(name: str, overrides: list[str]):
    sc, src = scenario.load(name, overrides)
    sim = run.build(sc, src)
    return sc, sim, run.execute(sim).columns()


def _steady_cornering(overrides: list[str]) -> dict[str, float]:
    """On the circle: the CG's centripetal acceleration (from its recorded track, by finite
    differences; positive to the left), v^2 / R (v its speed, R the path's radius), the largest
    lateral error from the path, the mean steering-wheel angle and the roll gradient over the
    last ``STEADY_S`` seconds."""
    sc, sim, c = _drive(CIRCLE, overrides)
    t, x, y = c["time"], c["x"], c["y"]
    vx, vy = np.gradient(x, t), np.gradient(y, t)
    ax, ay = np.gradient(vx, t), np.gradient(vy, t)
    speed = np.hypot(vx, vy)
    centripetal = (vx * ay - vy * ax) / speed
    steady = t >= t[-1] - STEADY_S
    radius = sc.driver.radius
    side = 1.0 if sc.driver.direction == "left" else -1.0
    rho = np.hypot(x, y - side * radius)  # from the circle's centre (0, +-R) in the path frame
    return {
        "a_y": float(np.mean(centripetal[steady])),
        "v2_over_r": float(np.mean(speed[steady] ** 2) / radius),
        "lateral_error": float(np.max(np.abs(radius - rho[steady]))),
        "steer": float(np.mean(c["steer_angle"][steady])),
        "radius": side * float(np.mean(rho[steady])),  # signed: negative turning right
        "ratio": sc.driver.steering_ratio,
        "wheelbase": sim.params.wheelbase,
        "roll_gradient": roll_gradient.measured(centripetal[steady], c["roll"][steady]),
    }


@pytest.fixture(scope="module")
def cornering():
    """The circle both ways at 45 km/h (about 0.4 g) and at 35 km/h."""
    return {
        (kmh, way): _steady_cornering([f"drive.speed_kmh={kmh}", f"driver.direction={way}"])
        for way in ("left", "right")
        for kmh in (45.0, 35.0)
    }


def _understeer_gradient(fast: dict, slow: dict) -> float:
    """rad per m/s^2: the road-wheel angle's change over the lateral acceleration's."""
    return (fast["steer"] - slow["steer"]) / fast["ratio"] / (fast["a_y"] - slow["a_y"])


@pytest.mark.slow
@pytest.mark.parametrize("way", ["left", "right"])
def test_steady_cornering_on_the_40m_circle(cornering, way):
    fast, slow = cornering[45.0, way], cornering[35.0, way]
    assert abs(fast["a_y"]) == pytest.approx(fast["v2_over_r"], rel=0.03)
    assert 0.35 * GRAVITY < abs(fast["a_y"]) < 0.45 * GRAVITY
    assert np.sign(fast["a_y"]) == (1 if way == "left" else -1)
    assert fast["lateral_error"] < 0.2
    # steady steering: the road-wheel angle L / R + K a_y, K the understeer gradient from the
    # two speeds; both speeds give K within its own rounding
    k = _understeer_gradient(fast, slow)
    for run_ in (fast, slow):
        single = (run_["steer"] / run_["ratio"] - run_["wheelbase"] / run_["radius"]) / run_["a_y"]
        assert single == pytest.approx(k, abs=math.radians(0.5) / GRAVITY)


@pytest.mark.slow
def test_the_circle_both_ways_has_one_understeer_gradient(cornering):
    """The car is symmetric: turning right it has the understeer gradient it has turning left,
    to the resolution of the steady steering angle (0.5 deg of road wheel per g, as above)."""
    left = _understeer_gradient(cornering[45.0, "left"], cornering[35.0, "left"])
    right = _understeer_gradient(cornering[45.0, "right"], cornering[35.0, "right"])
    print(f"understeer gradient: left {math.degrees(left) * GRAVITY:.3f} deg/g, right "
          f"{math.degrees(right) * GRAVITY:.3f} deg/g")  # fmt: skip
    assert right == pytest.approx(left, abs=math.radians(0.5) / GRAVITY)


@pytest.mark.slow
def test_roll_stiffness_under_a_pure_roll_moment_is_the_kc_prediction():
    """The car standing on the flat road, a roll moment M on the chassis: it rolls by
    M / (K_phi_f + K_phi_r - m_s g h), the K&C roll stiffnesses (wheel and tire rates in
    series) less the rolled sprung mass's weight (``roll_gradient.predicted``); within 2 % (the
    rates are slopes at design height, the roll here is about 2 degrees)."""
    sc, src = scenario.load(CIRCLE, ["sim.duration=0.1"])
    plant = run.build(sc, src).plant
    m, d = plant.model, plant.data
    chassis = m.body("chassis").id
    moment, rolls = 4000.0, []
    for applied in (0.0, moment):
        plant.reset()
        d.qvel[:] = 0.0
        for _ in range(round(3.0 / plant.dt)):
            d.xfrc_applied[chassis, 3] = applied
            plant.tires.before_step(plant.dt)
            mujoco.mj_step(m, d)
        rolls.append(pitch_roll(d.qpos[3:7].tolist())[1])
    d.xfrc_applied[:] = 0.0
    p = roll_gradient.predicted(load_params("multibody_road"))
    weight_term = p.sprung_mass * GRAVITY * p.roll_arm
    stiffness = moment / (rolls[1] - rolls[0])
    print(f"roll stiffness {stiffness:.0f} N m/rad; K&C {sum(p.roll_stiffness.values()):.0f} "
          f"less m_s g h {weight_term:.0f}")  # fmt: skip
    assert stiffness == pytest.approx(sum(p.roll_stiffness.values()) - weight_term, rel=0.02)


@pytest.mark.slow
def test_roll_gradient_on_the_circle_is_the_kc_prediction(cornering):
    """The body's roll per g on the 45 km/h circle, both ways, against the one predicted from
    the K&C roll stiffness and roll axis (``roll_gradient.predicted``). The stiffness part holds
    to 2 % (the test above); the prediction's roll moment is the sprung mass's alone on its arm
    above the design-height roll axis. The measured gradient is 20 % above it, most of it the
    unsprung parts' lateral load, which the prediction leaves out (taken apart in the test
    below), so the bound is 25 %; left and right agree to 5 % (a symmetric car)."""
    predicted = roll_gradient.predicted(load_params("multibody_road")).gradient_deg_per_g
    left, right = (cornering[45.0, way]["roll_gradient"] for way in ("left", "right"))
    print(f"roll gradient: measured left {left:.3f}, right {right:.3f} deg/g; K&C {predicted:.3f}")
    assert left == pytest.approx(right, rel=0.05)
    assert left == pytest.approx(predicted, rel=0.25)
    assert right == pytest.approx(predicted, rel=0.25)


def _standing_roll(plant, force: float = 0.0, height: float | None = None) -> float:
    """The roll (rad) of the car standing on the flat road after 3 s with a lateral ``force``
    (N, +y) on the chassis at world ``height`` (m; default its CG), under the model's gravity."""
    m, d = plant.model, plant.data
    chassis = m.body("chassis").id
    plant.reset()
    d.qvel[:] = 0.0
    arm = 0.0 if height is None else height - d.xipos[chassis, 2]
    for _ in range(round(3.0 / plant.dt)):
        d.xfrc_applied[chassis, 1] = force
        d.xfrc_applied[chassis, 3] = -arm * force  # the force moved to ``height``
        plant.tires.before_step(plant.dt)
        mujoco.mj_step(m, d)
    d.xfrc_applied[:] = 0.0
    return pitch_roll(d.qpos[3:7].tolist())[1]


@pytest.mark.slow
def test_roll_gradient_gap_taken_apart(cornering):
    """The circle's gradient over the K&C prediction (``roll_gradient``'s docstring), on the
    standing car at 0.3 g: (1) the sprung mass's lateral load m_s a_y alone, at its CG, gives
    the prediction within 5 %, its force-based roll axis (where a lateral force on the
    chassis rolls it not at all; the roll is linear in the force's height) within 2 cm of the
    K&C roll axis at the CG; (2) every body's lateral load (gravity tilted by a_y, the d'Alembert
    load of a steady turn but for the wheels' gyroscopic moments) gives the circle's gradient
    within 3 %: the gap is the unsprung parts' lateral load, which the prediction leaves out."""
    sc, src = scenario.load(CIRCLE, ["sim.duration=0.1"])
    plant = run.build(sc, src).plant
    p = roll_gradient.predicted(load_params("multibody_road"))
    share = 0.3  # g
    force = p.sprung_mass * GRAVITY * share
    level = _standing_roll(plant)
    cg = float(plant.data.xipos[plant.model.body("chassis").id, 2])
    low, high = 0.25, cg  # m: two heights of the force
    rolls = [_standing_roll(plant, force, h) - level for h in (low, high)]
    sprung_only = -math.degrees(rolls[1]) / share  # a force to +y rolls the car right side up
    axis = high - rolls[1] * (high - low) / (rolls[1] - rolls[0])  # where the roll is 0
    kc_axis = load_params("multibody_road")["cg_height"] - p.roll_arm
    gravity = plant.model.opt.gravity.copy()
    try:
        plant.model.opt.gravity[:] = [0.0, share * GRAVITY, -GRAVITY]
        whole_car = -math.degrees(_standing_roll(plant) - level) / share
    finally:
        plant.model.opt.gravity[:] = gravity
    circle = cornering[45.0, "left"]["roll_gradient"]
    print(f"roll gradient: K&C {p.gradient_deg_per_g:.3f}, sprung load alone "
          f"{sprung_only:.3f}, every body's {whole_car:.3f}, circle {circle:.3f} deg/g; "
          f"force-based roll axis {axis:.4f} m, K&C {kc_axis:.4f} m")  # fmt: skip
    assert sprung_only == pytest.approx(p.gradient_deg_per_g, rel=0.05)
    assert axis == pytest.approx(kc_axis, abs=0.02)
    assert whole_car == pytest.approx(circle, rel=0.03)
    assert whole_car - sprung_only > 0.1 * p.gradient_deg_per_g  # the unsprung part: large


def test_a_circle_needs_a_flat_road():
    with pytest.raises(InputError, match="road.type = 'flat'"):
        scenario.load(CIRCLE, ["road.type=iso8608", "road.class=C"])


def test_the_driver_needs_the_road_and_a_circle_its_radius():
    with pytest.raises(InputError, match="test_mode"):
        scenario.load(CIRCLE, ["vehicle.test_mode=rig"])
    with pytest.raises(InputError, match="radius"):
        scenario.load(CIRCLE, ["driver.path=straight"])


def test_the_driver_needs_the_steering_rack():
    sc, src = scenario.load(CIRCLE, ["vehicle.params=multibody_ref_a", "sim.duration=0.01"])
    with pytest.raises(InputError, match="steering"):
        run.build(sc, src)


def test_feedback_roll_stiffness_of_an_active_roll_moment_law():
    """A gain that demands a roll moment -k_axle * phi from each axle as forces -/+ k/t * phi at
    its left/right wheel centres (track t, nothing from the other states) adds k_axle of roll
    stiffness per axle, positive restoring; the opposite signs soften by as much."""
    params = load_params("multibody_road")
    mb = params.tables["multibody"]
    states = ["heave", "roll", "pitch"]
    k = {"front": 30e3, "rear": 12e3}  # N m/rad
    corners = ("rr", "fl", "rl", "fr")  # any order: the rows follow the commands
    commands = [f"act_demand_{c}" for c in corners]
    gain = np.zeros((4, len(states)))
    for row, corner in enumerate(corners):
        a = "front" if corner[0] == "f" else "rear"
        track = 2.0 * abs(mb[a]["wheel_centre"][1])
        gain[row, 1] = (1.0 if corner[1] == "l" else -1.0) * k[a] / track
    added = roll_gradient.feedback_roll_stiffness(gain, states, commands, params)
    assert added == pytest.approx(k)
    softening = roll_gradient.feedback_roll_stiffness(-gain, states, commands, params)
    assert softening == pytest.approx({a: -v for a, v in k.items()})
    with pytest.raises(ValueError, match="act_demand_seat"):
        roll_gradient.feedback_roll_stiffness(
            np.zeros((1, len(states))), states, ["act_demand_seat"], params
        )
