"""A braked car standing still (cosim/vehicle/driver.py, cosim/vehicle/tire_force.py,
cosim/vehicle/magic_formula.py): after a stop from 80 km/h at 4.44 m/s^2 and at a demanded
1.2 g (every wheel locked, the tires sliding), the car stays at rest while the driver holds the
brakes; a standing car resists a push below the brakes' holding force and, above it, rolls
away at the excess force over its mass."""

import numpy as np
import pytest

from cosim import run, scenario
from cosim.vehicle import tire_force
from cosim.vehicle.driver import LOCK_RATE

BRAKING = "multibody-road-braking-80kmh"
V0 = 80 / 3.6  # m/s
SAMPLE = 0.01  # s between samples
#: the first second after the car first stands is its rocking back (the tires' carcass
#: deflection and the body's pitch unwinding); the test's window is the two seconds after it
SETTLE, WINDOW = 1.0, 2.0
_DEFLECTION = tire_force.HELD.index("deflection")


def _plant(demand: float, duration: float):
    overrides = [f"drive.decel_duration={V0 / demand}", f"sim.duration={duration}"]
    plant = run.build(*scenario.load(BRAKING, overrides)).plant
    plant.reset()
    return plant


def _history(plant, seconds: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times (s, from now), chassis x (m) and forward speed (m/s) every ``SAMPLE`` over
    ``seconds``."""
    every = round(SAMPLE / plant.dt)
    t, x, v = [], [], []
    for k in range(round(seconds / SAMPLE)):
        t.append(k * SAMPLE)
        x.append(float(plant.data.qpos[0]))
        v.append(float(plant.data.qvel[0]))
        plant.advance(every)
    return np.array(t), np.array(x), np.array(v)


@pytest.mark.slow
@pytest.mark.parametrize("demand", [V0 / 5.0, 11.8], ids=["4.44 m/s^2", "1.2 g"])
def test_the_car_stands_still_after_the_stop(demand):
    """Once the car first stands (forward speed through 0) and has rocked back for a second,
    it stays at rest for two seconds: |v| < 0.01 m/s and less than 5 mm travelled. The
    brakes' Coulomb band (``driver.LOCK_RATE``) lets a wheel held at a torque below the
    brake's turn at most LOCK_RATE (0.3 mm/s of tread); a car pushed by its tires' relaxed
    slips after a locked-wheel stop (the creep of a slip state wound up to the sliding slip)
    would move at about 1 m/s."""
    stop = V0 / min(demand, 8.0)  # s: at most at the sliding tires' deceleration (about 8.4)
    duration = stop + 2.5 + SETTLE + WINDOW
    plant = _plant(demand, duration)
    t, x, v = _history(plant, duration - 0.1)
    first = int(np.argmax(v <= 0.0))
    assert v[first] <= 0.0 and t[first] > 0.5 * stop  # it did stop
    window = (t >= t[first] + SETTLE) & (t <= t[first] + SETTLE + WINDOW)
    assert t[window][-1] - t[window][0] == pytest.approx(WINDOW, abs=2 * SAMPLE)
    speed, travel = np.abs(v[window]).max(), np.ptp(x[window])
    print(f"{demand:.2f} m/s^2: stood at {t[first]:.2f} s; then |v| <= {speed:.2e} m/s, "
          f"travel {1e3 * travel:.3f} mm over {WINDOW} s")  # fmt: skip
    assert speed < 0.01
    assert travel < 0.005


def _held_car():
    """The car stopped from 80 km/h at 4.44 m/s^2 and standing for 1.5 s, its brakes held;
    returns the plant and the brakes' holding force (N): sum T_b / R_l over the wheels, T_b
    the brake torques, R_l the loaded radii."""
    plant = _plant(V0 / 5.0, 12.0)
    plant.advance(round(6.5 / plant.dt))
    assert abs(plant.data.qvel[0]) < 0.01
    radii = plant.spec.tire_radius - plant.tires.held[:, _DEFLECTION]
    return plant, float(np.sum(np.array(plant.driver.brake_torque) / radii))


def _push(plant, force: float, seconds: float):
    """``_history`` with a constant ``force`` (N) along +x on the chassis."""
    chassis = plant.model.body("chassis").id
    plant.data.xfrc_applied[chassis, 0] = force
    return _history(plant, seconds)


@pytest.mark.slow
def test_brakes_hold_a_push_below_their_holding_force():
    """Pushed forward with half the brakes' holding force, the standing car takes up the push
    on its tires' carcass springs (about 1 cm, settled within a second) and then stays: over
    the next two seconds it creeps at the brakes' Coulomb band, each wheel turning at
    (tau / T_b) LOCK_RATE = 0.5 LOCK_RATE, i.e. 0.5 LOCK_RATE R_l along the road (within
    10 %), less than 1 mm in all."""
    plant, holding = _held_car()
    t, x, v = _push(plant, 0.5 * holding, 3.5)
    later = t >= 1.5
    creep = np.polyfit(t[later], x[later], 1)[0]
    radius = plant.spec.tire_radius - np.mean(plant.tires.held[:, _DEFLECTION])
    print(f"holding force {holding:.0f} N; push {0.5 * holding:.0f} N: take-up "
          f"{1e3 * (x[later][0] - x[0]):.2f} mm, then {1e3 * np.ptp(x[later]):.3f} mm in 2 s, "
          f"creep {1e3 * creep:.4f} mm/s")  # fmt: skip
    assert np.ptp(x[later]) < 0.001
    assert creep == pytest.approx(0.5 * LOCK_RATE * radius, rel=0.1)


@pytest.mark.slow
def test_a_push_above_the_holding_force_rolls_the_car_away():
    """Pushed with 1.5 times the brakes' holding force H, the wheels break away and turn
    against their brakes' torque: once faster than VXLOW (where the rolling resistance moment
    has faded in) the car accelerates at (F - H - F_r) / (m + sum I_spin / R_l^2), the wheels'
    spin inertia rolling with it and F_r = sum QSY1 R0 Fz / R_l the rolling resistance (the
    tire set's moment R0 Fz QSY1 at the loaded radius), within 2 %."""
    plant, holding = _held_car()
    force = 1.5 * holding
    t, x, v = _push(plant, force, 1.0)
    m, tires = plant.model, plant.tires
    spin = sum(m.body_inertia[m.body(f"wheel_{c}").id][1] for c in ("fl", "fr", "rl", "rr"))
    radii = plant.spec.tire_radius - tires.held[:, _DEFLECTION]
    fz = tires.held[:, tire_force.HELD.index("fz")]
    c = tires.coefficients
    rolling = float(np.sum(c["QSY1"] * c["UNLOADED_RADIUS"] * fz / radii))
    mass = plant.spec.total_mass + spin / np.mean(radii) ** 2
    want = (force - holding - rolling) / mass
    late = v > c["VXLOW"]
    assert late.sum() > 20
    got = np.polyfit(t[late], v[late], 1)[0]
    print(f"push {force:.0f} N against {holding:.0f} N and {rolling:.0f} N rolling resistance: "
          f"acceleration {got:.4f} m/s^2, closed form {want:.4f}")  # fmt: skip
    assert got == pytest.approx(want, rel=0.02)
