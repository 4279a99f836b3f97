"""Controller protocol, determinism, sky-hook and super-twisting behaviour."""

import math

import numpy as np
import pytest

from controllers.base import Controller, ControllerContext
from controllers.fuzzy import QuarterFuzzy, TwoLoopFuzzy
from controllers.passive import Passive
from controllers.pid import ForceTrackingLoop
from controllers.skyhook import Skyhook
from controllers.supertwisting import SuperTwisting, actuator_matrix

FULL_CAR = ControllerContext(
    model="full",
    corners=("fl", "fr", "rl", "rr"),
    corner_x=(1.4, 1.4, -1.7, -1.7),
    corner_y=(0.557, -0.505, 0.557, -0.505),
    vehicle={"damping_front": 965.0, "damping_rear": 4000.0},
    dt=1e-3,
    has_seat=True,
    seat_x=1.0,
    seat_y=0.25,
)


def all_controllers():
    return [
        Passive(),
        Passive(FULL_CAR.corners, seat=True),
        TwoLoopFuzzy(),
        QuarterFuzzy(),
        Skyhook(variant="ideal"),
        Skyhook(variant="reference", k_extra=616.0),
        Skyhook(variant="clipped"),
        SuperTwisting(),
        ForceTrackingLoop(TwoLoopFuzzy(), ("f", "r")),
    ]


@pytest.mark.parametrize("controller", all_controllers(), ids=lambda c: type(c).__name__)
def test_protocol_and_determinism(controller):
    assert isinstance(controller, Controller)
    assert len(controller.monitor) == len(controller.monitor_names)
    inputs = np.random.default_rng(3).normal(0.0, 0.05, (200, len(controller.measurements)))

    def run():
        controller.reset()
        outputs = [controller.step(k * 1e-3, row.tolist(), 1e-3) for k, row in enumerate(inputs)]
        return np.array(outputs), list(controller.monitor)

    first, first_monitor = run()
    second, second_monitor = run()
    assert first.shape == (200, len(controller.commands))
    assert np.all(np.isfinite(first))
    np.testing.assert_array_equal(first, second)
    assert first_monitor == second_monitor


def test_from_config_factories():
    assert SuperTwisting.from_config({"type": "supertwisting"}, FULL_CAR).commands[-1] == (
        "act_demand_seat"
    )
    assert Passive.from_config({}, FULL_CAR).commands[-1] == "act_demand_seat"
    skyhook = Skyhook.from_config({"variant": "clipped", "c_sky": 2500.0}, FULL_CAR)
    assert skyhook.c_passive == (965.0, 965.0, 4000.0, 4000.0)
    fuzzy = TwoLoopFuzzy.from_config({"ke_z": 3.0}, FULL_CAR)
    assert fuzzy.a == 1.4 and fuzzy.b == 1.7 and fuzzy.ke_z == 3.0
    with pytest.raises(TypeError):
        QuarterFuzzy.from_config({"gain": 1.0}, FULL_CAR)


def test_skyhook_ideal_sign_and_value():
    (force,) = Skyhook(variant="ideal", c_sky=3000.0).step(0.0, [0.2], 1e-3)
    assert force == pytest.approx(-600.0)  # body moving up -> pulled down


def test_skyhook_reference_replaces_passive_damper():
    controller = Skyhook(variant="reference", c_sky=3000.0, c_passive=1860.0)
    v_body, v_rel = 0.2, -0.5
    (force,) = controller.step(0.0, [v_body, v_rel], 1e-3)
    assert force + (-1860.0 * v_rel) == pytest.approx(-3000.0 * v_body)


def test_skyhook_clipped_is_dissipative_and_bounded():
    controller = Skyhook(variant="clipped", c_sky=3000.0, c_passive=1000.0, c_min=300, c_max=4000)
    for v_body, v_rel in ((0.2, 0.5), (0.2, -0.5), (-0.3, -0.01), (0.0, 0.4)):
        (extra,) = controller.step(0.0, [v_body, v_rel], 1e-3)
        damper = extra - 1000.0 * v_rel  # total damper force on the body
        coefficient = -damper / v_rel
        assert 300.0 - 1e-9 <= coefficient <= 4000.0 + 1e-9
        if v_body * v_rel > 0:
            expected = min(max(3000.0 * v_body / v_rel, 300.0), 4000.0)
        else:
            expected = 300.0
        assert coefficient == pytest.approx(expected)
    with pytest.raises(ValueError, match="within"):
        Skyhook(variant="clipped", c_passive=5000.0, c_min=300.0, c_max=4000.0)


def test_supertwisting_surface_sign_integrator_and_allocation():
    controller = SuperTwisting(c_sprung=2.0, u1_bound=1.0)
    y = [0.0] * len(controller.measurements)
    y[2], y[3] = 0.01, 0.02  # heave 1 cm up, moving up: s = 0.02 + 2*0.01
    forces = controller.step(0.0, y, 1e-3)
    assert controller.monitor[1] == pytest.approx(0.04)
    assert controller.u1[1] == pytest.approx(-0.003e-3)  # du1/dt = -alpha*sign(s)
    demand = np.zeros(8)
    demand[1] = -200.0 * math.sqrt(0.04)  # u1 was 0 at this step
    np.testing.assert_allclose(forces, controller.allocation @ demand, atol=1e-12)
    geometry = FULL_CAR.corner_x, FULL_CAR.corner_y, FULL_CAR.seat_x, FULL_CAR.seat_y
    generalised = actuator_matrix(*geometry) @ np.array(forces)
    assert generalised[1] < 0.0  # net heave force pushes the body down


def test_supertwisting_bound_switching():
    controller = SuperTwisting(u1_bound=1.0)
    controller.u1[0] = 2.0  # beyond U_M: du1/dt = -u1 whatever the sign of s
    y = [0.0] * len(controller.measurements)
    y[1] = -1.0  # s < 0 would drive u1 up
    controller.step(0.0, y, 0.01)
    assert controller.u1[0] == pytest.approx(2.0 * (1.0 - 0.01))
    controller.u1[0] = 0.5
    controller.step(0.0, y, 0.01)
    assert controller.u1[0] == pytest.approx(0.5 + 0.01 * 0.003)


def test_actuator_matrix_geometry():
    b = actuator_matrix((1.4, -1.7), (0.5, -0.5), 1.0, 0.25)
    front = b[:, 0]
    assert front[1] == 1.0 and front[2] == 0.5 and front[3] == -1.4 and front[4] == -1.0
    seat = b[:, 2]
    assert seat[0] == 1.0 and seat[1] == -1.0 and seat[2] == -0.25 and seat[3] == 1.0


def ref_e_full_car(dt):
    """ZOH-discretised linear 8-DOF Ref E car: x = (q, dq), inputs (forces, road heights)."""
    import scipy.linalg

    mass = np.diag([90.0, 1161.9, 398.4, 1872.4, 95.0, 95.0, 90.0, 90.0])
    stiffness, damping = np.zeros((8, 8)), np.zeros((8, 8))
    b = actuator_matrix(FULL_CAR.corner_x, FULL_CAR.corner_y, FULL_CAR.seat_x, FULL_CAR.seat_y)
    springs = ((20040.0, 965.0),) * 2 + ((24960.0, 4000.0),) * 2 + ((16000.0, 150.0),)
    for j, (k, c) in enumerate(springs):  # each actuator's column is its spring's travel
        stiffness += k * np.outer(b[:, j], b[:, j])
        damping += c * np.outer(b[:, j], b[:, j])
    tire = np.zeros((8, 4))
    for j in range(4):
        stiffness[4 + j, 4 + j] += 177500.0
        tire[4 + j, j] = 177500.0
    inv = np.linalg.inv(mass)
    n = 16 + 5 + 4
    generator = np.zeros((n, n))
    generator[:8, 8:16] = np.eye(8)
    generator[8:16, :8] = -inv @ stiffness
    generator[8:16, 8:16] = -inv @ damping
    generator[8:16, 16:21] = inv @ b
    generator[8:16, 21:] = inv @ tire
    phi = scipy.linalg.expm(generator * dt)
    return phi[:16, :16], phi[:16, 16:21], phi[:16, 21:]


@pytest.mark.slow
def test_supertwisting_reduces_three_bump_peak_to_peak():
    """Ref E road: 5 mm (1 - cos 8 pi t)/2 bumps at 0.5, 3, 5 s; rear delayed 0.3 s."""
    dt, duration = 1e-3, 10.0
    a_d, b_force, b_road = ref_e_full_car(dt)
    t = np.arange(int(duration / dt)) * dt

    def bumps(times):
        z = np.zeros_like(times)
        for start in (0.5, 3.0, 5.0):
            on = (times >= start) & (times <= start + 0.25)
            z[on] = 0.0025 * (1.0 - np.cos(8.0 * np.pi * (times[on] - start)))
        return z

    road = np.column_stack([bumps(t), bumps(t), bumps(t - 0.3), bumps(t - 0.3)])

    def peak_to_peak(controller):
        x, history = np.zeros(16), np.empty((t.size, 8))
        for k in range(t.size):
            y = np.column_stack([x[:8], x[8:]]).ravel().tolist()
            forces = controller.step(t[k], y, dt) if controller else [0.0] * 5
            x = a_d @ x + b_force @ np.array(forces) + b_road @ road[k]
            history[k] = x[:8]
        return np.ptp(history, axis=0)

    passive = peak_to_peak(None)
    active = peak_to_peak(SuperTwisting.from_config({}, FULL_CAR))
    assert np.all(active[:3] < 0.8 * passive[:3])  # seat, heave, roll: the printed gains act
    assert active[3] <= passive[3] * 1.001  # pitch barely changes at the printed gains
    scaled = peak_to_peak(SuperTwisting.from_config({"gain_scale": 100.0}, FULL_CAR))
    assert np.all(scaled[:4] < 0.2 * passive[:4])


def _closed_loop(name, *sets):
    from cosim.metrics import rms
    from cosim.reproduce import Run

    run = Run(name, list(sets))
    forces = [np.abs(v).max() for k, v in run.cols.items() if k.startswith("act_force")]
    return run, rms(run["heave_acc"]), float(max(forces, default=0.0))


@pytest.mark.parametrize("road", ((), ('road={type="step", height=0.1, start=5.0}',)))
def test_ref_c_fuzzy_beats_passive_within_the_force_bound(road):
    """Ref C quarter car, 1 Hz 0.1 m sine and 0.1 m step: the committed fuzzy controller lowers
    the RMS body acceleration below passive with |F| <= 2000 N; the source read literally
    (deflection z - w fed as is, printed force sets) is a negative spring and damper that
    raises the deflection above passive on both roads and needs more than 2000 N on the sine."""
    passive, acc_p, _ = _closed_loop("quarter-c-passive-sine-1hz", *road)
    _, acc_f, force_f = _closed_loop("quarter-c-fuzzy-sine-1hz", *road)
    assert acc_f < 0.95 * acc_p
    assert force_f <= 2000.0
    literal, _, force_l = _closed_loop(
        "quarter-c-fuzzy-sine-1hz", *road, "controller.ge=10", "controller.gc=1",
        "controller.gu=300", "controller.deflection='extension'",
        "controller.output_sets='printed'",
    )  # fmt: skip
    travel = [float(np.sqrt(np.mean(r["susp_travel"] ** 2))) for r in (literal, passive)]
    assert travel[0] > 1.5 * travel[1]
    if not road:
        assert force_l > 2000.0


def _half_chatter(run):
    """RMS of the heave-acceleration component alternating every exchange (500 Hz)."""
    return float(np.sqrt(np.mean((np.diff(run["heave_acc"], 2) / 4.0) ** 2)))


@pytest.mark.parametrize("road", ((), ('road={type="sine", amplitude=0.02, wavelength=10.0}',)))
def test_ref_a_ideal_fuzzy_beats_passive_without_chatter(road):
    """Ref A half car, ideal actuators: the committed gains lower heave and pitch acceleration RMS
    below passive on ISO C and on the sine road, with no period-two oscillation; the 3-sigma
    default gains (acceleration-loop gain above 1) chatter at half the exchange rate."""
    from cosim.metrics import rms

    passive, acc_p, _ = _closed_loop("half-passive-iso-c-50kmh", *road)
    fuzzy, acc_f, force = _closed_loop("half-fuzzy-iso-c-50kmh", *road)
    assert acc_f < 0.95 * acc_p
    assert rms(fuzzy["pitch_acc"]) < 0.95 * rms(passive["pitch_acc"])
    assert force <= 3465.0
    assert _half_chatter(fuzzy) < 3.0 * _half_chatter(passive) + 1e-3
    default, _, _ = _closed_loop("half-fuzzy-iso-c-50kmh", *road, "controller.ke_z=4.9",
                                 "controller.kec_z=0.22", "controller.ke_phi=5.0",
                                 "controller.kec_phi=0.24")  # fmt: skip
    assert _half_chatter(default) > 50.0 * _half_chatter(passive)
