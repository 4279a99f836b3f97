"""Drive and brake torques of the multibody car on the road (cosim/vehicle/driveline.py,
cosim/vehicle/driver.py): where each is reacted, against the rigid-body closed forms, the open
differential's equal split, and the driver's drive and brake shares."""

import mujoco
import numpy as np
import pytest

from cosim import run, scenario
from cosim.twin import GRAVITY
from cosim.vehicle import passive_callbacks, tire_force
from cosim.vehicle.driveline import open_differential
from cosim.vehicle.driver import HOLD_DECEL, LOCK_RATE, SpeedDriver
from cosim.vehicle.geometry import CORNERS
from cosim.vehicle.magic_formula import forces_reference

BRAKING = "multibody-road-braking-80kmh"


@pytest.fixture(scope="module")
def plant():
    sc, src = scenario.load(BRAKING, ["sim.duration=0.1"])
    return run.build(sc, src).plant


def _generalized(plant, set_torques) -> np.ndarray:
    """The generalized force that ``set_torques()`` adds to ``qfrc_smooth`` on the plant's
    static state (the compiled force elements off: their forces would not change)."""
    m, d = plant.model, plant.data
    plant.reset()
    try:
        with passive_callbacks.suspended():
            mujoco.mj_forward(m, d)
            base = d.qfrc_smooth.copy()
            set_torques()
            mujoco.mj_forward(m, d)
            return d.qfrc_smooth - base
    finally:
        d.xfrc_applied[:] = 0.0
        d.ctrl[:] = 0.0


def _couple(m, d, body: str, other: str, axis) -> np.ndarray:
    """Generalized force of a unit couple about world ``axis`` on ``body`` reacted on ``other``:
    (J_body - J_other)^T axis, J the rotational Jacobians."""
    jac_b, jac_o = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, None, jac_b, m.body(body).id)
    mujoco.mj_jacBody(m, d, None, jac_o, m.body(other).id)
    return (jac_b - jac_o).T @ axis


def _spin(m, d, c):
    joint = m.joint(f"spin_{c}")
    return int(m.jnt_dofadr[joint.id]), d.xaxis[joint.id].copy()


def test_drive_is_reacted_at_the_chassis(plant):
    """A rear axle drive torque T: each rear wheel gets T / 2 about its spin axis, the chassis
    the opposite couple. Its generalized force is the couple pair's closed form (J_wheel -
    J_chassis)^T a T/2 per wheel: T/2 on each rear spin joint, nothing on the chassis's free
    joint (an internal couple), and on the rear suspension's joints the torque times the
    carrier's pitch rate per unit joint rate (not zero: the drive is reacted inboard)."""
    m, d = plant.model, plant.data
    torque = 800.0
    got = _generalized(plant, lambda: plant.driveline.apply([0.0, torque]))
    want = np.zeros(m.nv)
    for c in ("rl", "rr"):
        _, axis = _spin(m, d, c)
        want += 0.5 * torque * _couple(m, d, f"wheel_{c}", "chassis", axis)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * torque)
    assert np.abs(got[:6]).max() <= 1e-9 * torque
    for c in CORNERS:
        dof, _ = _spin(m, d, c)
        assert got[dof] == pytest.approx(0.5 * torque if c.startswith("r") else 0.0, abs=1e-9)
    # the part on the chassis alone: minus the wheels' torque about their spin axes
    chassis_alone = np.zeros(m.nv)
    for c in ("rl", "rr"):
        _, axis = _spin(m, d, c)
        jac = np.zeros((3, m.nv))
        mujoco.mj_jacBody(m, d, None, jac, m.body("chassis").id)
        chassis_alone -= 0.5 * torque * jac.T @ axis
    wheels_alone = got - chassis_alone
    np.testing.assert_allclose(chassis_alone[:6], -wheels_alone[:6], atol=1e-9 * torque)
    assert np.abs(chassis_alone[3:6]).max() > 0.9 * torque  # the chassis does take it


def test_brake_is_reacted_at_the_knuckle(plant):
    """A brake (coefficient c: torque -c omega) on one rolling wheel's spin joint: the couple
    pair between the wheel and its carrier (the spin joint's parent body), so only that spin
    joint is loaded, with -c omega."""
    m, d = plant.model, plant.data
    coefficient = 20.0  # N m s/rad
    for c in CORNERS:
        brake = m.actuator(f"brake_{c}").id

        def set_brake(brake=brake):
            d.ctrl[brake] = coefficient

        got = _generalized(plant, set_brake)
        dof, axis = _spin(m, d, c)
        omega = d.qvel[dof]
        assert omega > 50.0  # rolling at 80 km/h
        torque = -coefficient * omega
        carrier = m.body(m.body(f"wheel_{c}").parentid[0]).name
        want = torque * _couple(m, d, f"wheel_{c}", carrier, axis)
        np.testing.assert_allclose(got, want, atol=1e-9 * abs(torque))
        expected = np.zeros(m.nv)
        expected[dof] = torque
        np.testing.assert_allclose(got, expected, atol=1e-9 * abs(torque), err_msg=c)


def test_lifted_car_open_differential_gives_equal_torque(plant):
    """The car in the air, the left rear wheel spinning and the right one not: an open
    differential still gives both T / 2. Euler's equation about an axisymmetric wheel's spin
    axis (its hinge transmits no moment about it) then gives each wheel the absolute angular
    acceleration (T / 2) / I_spin about its spin axis, whatever the suspension does."""
    m, d = plant.model, plant.data
    plant.reset()
    try:
        d.qpos[2] += 0.5  # off the ground
        d.qvel[:] = 0.0
        d.qvel[_spin(m, d, "rl")[0]] = 40.0
        mujoco.mj_forward(m, d)  # the spin axes of this pose
        torque = 300.0
        plant.driveline.apply([0.0, torque])
        mujoco.mj_forward(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        assert d.ncon == 0
        assert plant.driveline.halfshaft_torques == [0.0, 0.0, 0.5 * torque, 0.5 * torque]
        for c in ("rl", "rr"):
            wheel = m.body(f"wheel_{c}").id
            inertia = m.body_inertia[wheel]
            assert inertia[0] == inertia[2]  # axisymmetric about its spin axis (body y)
            acc = np.zeros(6)  # (angular, linear), world frame
            mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_BODY, wheel, acc, 0)
            _, axis = _spin(m, d, c)
            assert acc[:3] @ axis == pytest.approx(0.5 * torque / inertia[1], rel=1e-6)
    finally:
        d.xfrc_applied[:] = 0.0


def test_open_differential_splits_equally():
    assert open_differential(500.0) == (250.0, 250.0)


class _Profile:
    def __init__(self, v, a):
        self.v, self.a = v, a

    def speed(self, t):
        return np.full_like(t, self.v)

    def accel(self, t):
        return np.full_like(t, self.a)


@pytest.mark.parametrize(("accel", "driving"), [(2.0, True), (-3.0, False)])
def test_driver_shares(accel, driving):
    """The PI's torque m (a_ref + kp e) R: driving, to the axles by drive_rear_share; braking,
    to the wheels by brake_front_share, half an axle's share each, as the brake's coefficient
    torque / |omega| (the full torque against the spin), held at LOCK_RATE near a lock."""
    cfg = {"speed_kp": 2.0, "speed_ki": 0.0, "brake_front_share": 0.7, "drive_rear_share": 0.8}
    mass, radius, v_ref, v = 1500.0, 0.3, 20.0, 19.5
    spin = [60.0, 65.0, 0.5 * LOCK_RATE, -70.0]  # rad/s, the third wheel all but locked
    driver = SpeedDriver(
        cfg, _Profile(v_ref, accel), np.zeros(3), total_mass=mass, rolling_radius=radius,
        spin_rates=lambda: spin,
    )  # fmt: skip
    driver.step(0, v, 0.001)
    torque = mass * (accel + 2.0 * (v_ref - v)) * radius
    if driving:
        assert driver.axle_drive == pytest.approx([0.2 * torque, 0.8 * torque])
        assert driver.brake == [0.0] * 4
    else:
        assert driver.axle_drive == [0.0, 0.0]
        wheel = -np.array([0.35, 0.35, 0.15, 0.15]) * torque
        brake_torque = np.array(driver.brake) * np.abs(spin)
        np.testing.assert_allclose(brake_torque[[0, 1, 3]], wheel[[0, 1, 3]], rtol=1e-12)
        assert driver.brake[2] == pytest.approx(wheel[2] / LOCK_RATE)


class _Stop:
    """Braking at ``a`` (m/s^2, < 0) from ``v`` until t = 0.5 s, then stopped."""

    def __init__(self, v, a):
        self.v, self.a = v, a

    def speed(self, t):
        return np.where(t < 0.5, self.v, 0.0)

    def accel(self, t):
        return np.where(t < 0.5, self.a, 0.0)


@pytest.mark.parametrize("accel", [-6.0, -1.0])
def test_stopped_driver_holds_the_pedal(accel):
    """Once the profile has stopped, each brake keeps its last braking torque (at least its
    share of m HOLD_DECEL R), whatever the car does, as Coulomb friction: coefficient T_b /
    max(|omega|, LOCK_RATE)."""
    cfg = {"speed_kp": 2.0, "speed_ki": 0.0, "brake_front_share": 0.7, "drive_rear_share": 0.8}
    mass, radius = 1600.0, 0.3
    spin = [1.0, -2.0, 0.0, 0.5 * LOCK_RATE]
    driver = SpeedDriver(
        cfg, _Stop(5.0, accel), np.array([0.0, 1.0, 2.0]), total_mass=mass,
        rolling_radius=radius, spin_rates=lambda: spin,
    )  # fmt: skip
    shares = np.array([0.35, 0.35, 0.15, 0.15])
    driver.step(0, 5.0, 0.001)  # braking on the profile: the PI's torque
    braking = -shares * mass * accel * radius
    np.testing.assert_allclose(driver.brake_torque, braking, rtol=1e-12)
    for k, speed in [(1, 3.0), (2, 0.0)]:  # stopped: the pedal held, still moving, then standing
        driver.step(k, speed, 0.001)
        held = np.maximum(braking, shares * mass * HOLD_DECEL * radius)
        np.testing.assert_allclose(driver.brake_torque, held, rtol=1e-12)
        np.testing.assert_allclose(
            driver.brake, held / np.maximum(np.abs(spin), LOCK_RATE), rtol=1e-12
        )
    assert driver.axle_drive == [0.0, 0.0]


def _peak(coefficients, fz: float) -> tuple[float, float]:
    """The Magic Formula's braking peak at load ``fz`` (N): the largest |Fx| (N) over the slip
    ratio in [-1, 0] and the |kappa| where it is (a 0.001 grid)."""
    kappas = -np.linspace(0.0, 1.0, 1001)
    fx = [abs(forces_reference(coefficients, k, 0.0, 0.0, fz, 15.0)[0]) for k in kappas]
    i = int(np.argmax(fx))
    return fx[i], -kappas[i]


@pytest.mark.slow
def test_braking_at_1_2_g_locks_the_wheels():
    """Demanding 1.2 g (11.8 m/s^2: 80 km/h to 0 in 1.88 s) of a car without ABS, braking at
    its fixed front share: the brakes' torque exceeds what the tires can take, every wheel
    locks (|kappa| beyond the peak's slip, near 1) and the car decelerates at the locked tires'
    sliding force, m a = sum Fx(kappa = -1, Fz) from the formula at the recorded loads (within
    3 %), below the formula's peak, sum Dx(Fz) / m (the friction limit) and the demand. The
    window ends before the profile's stop."""
    v0, demand = 80 / 3.6, 11.8
    sc, src = scenario.load(BRAKING, [f"drive.decel_duration={v0 / demand}", "sim.duration=1.8"])
    plant = run.build(sc, src).plant
    plant.reset()
    fz_column = tire_force.HELD.index("fz")
    coefficients = plant.tires.coefficients
    t, v, kappa, fz = [], [], [], []
    n = len(plant.inputs.time)
    for k in range(0, n - 2, 20):
        t.append(k * plant.dt)
        v.append(float(plant.data.qvel[0]))
        kappa.append(plant.tires.slips[:, 0].copy())
        fz.append(plant.tires.held[:, fz_column].copy())
        plant.advance(20)
    t, v, kappa, fz = map(np.array, (t, v, kappa, fz))
    window = (t >= 0.5) & (t <= 1.7)
    decel = -np.polyfit(t[window], v[window], 1)[0]
    mass = plant.spec.total_mass
    sliding, peak, peak_slip = [], [], []
    for loads in fz[window]:
        sliding.append(
            sum(abs(forces_reference(coefficients, -1.0, 0, 0, f, 15.0)[0]) for f in loads)
        )
        peaks = [_peak(coefficients, f) for f in loads]
        peak.append(sum(p[0] for p in peaks))
        peak_slip.append([p[1] for p in peaks])
    sliding_decel, peak_decel = np.mean(sliding) / mass, np.mean(peak) / mass
    print(
        f"1.2 g demand: deceleration {decel:.3f} m/s^2; locked tires' sliding force / m "
        f"{sliding_decel:.3f}; the formula's peak sum Dx / m {peak_decel:.3f} "
        f"({peak_decel / GRAVITY:.3f} g); |kappa| min {np.abs(kappa[window]).min():.3f}, "
        f"the peak's at most {np.max(peak_slip):.3f}"
    )
    assert np.all(np.abs(kappa[window]) > np.array(peak_slip))  # every wheel past its peak
    assert np.abs(kappa[window][:, :2]).min() > 0.9  # the front wheels locked
    assert decel == pytest.approx(sliding_decel, rel=0.03)
    assert decel < peak_decel < demand
