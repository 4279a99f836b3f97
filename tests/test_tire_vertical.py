"""The Magic Formula tire's vertical force element (cosim/vehicle/tire_force.py) and the Magic
Formula tire on the four-post rig: the force law against its closed form (lift-off, no pull,
progressive term), the static rate of the settled car, damping on the deflection rate relative to
the road (pads rising at constant speed), and a lateral push on the chocked car against the
standing tire's relaxation spring."""

import gc
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cosim import run, scenario
from cosim.errors import InputError, SimulationDiverged
from cosim.params import load_params
from cosim.paths import params_dir
from cosim.twin import GRAVITY
from cosim.vehicle import assembly, rig, tire_force
from cosim.vehicle.geometry import CORNERS, axle
from cosim.vehicle.magic_formula import forces_reference, relaxation_lengths

DAMPING = 2000.0  # N s/m: the test car's tire damping, 20 x the set's, to make its share plain
PUSH = 1000.0  # N, lateral (+y) on the chassis
FZ, FY, DEFLECTION = (tire_force.HELD.index(k) for k in ("fz", "fy", "deflection"))


def car_file(tmp: Path, lines: str = "") -> Path:
    """``multibody_road`` (the Magic Formula tires) with the tire damping ``DAMPING`` and
    ``lines`` in its ``[multibody.tire]`` table."""
    text = (params_dir() / "multibody_road.toml").read_text()
    head = "[multibody.tire]\n"
    start = text.index(head) + len(head)
    damping = text.index("damping = 100.0", start)
    text = text[:damping] + "# " + text[damping:]  # the set's own line, commented out
    path = tmp / "car.toml"
    path.write_text(text[:start] + f"damping = {DAMPING}\n" + lines + text[start:])
    return path


@pytest.fixture(scope="module")
def rig_sim(tmp_path_factory):
    """The car on the four-post rig, flat road, passive, 6 s."""
    tmp = tmp_path_factory.mktemp("rig")
    car_file(tmp)
    path = tmp / "rig.toml"
    path.write_text(
        '[vehicle]\nmodel = "multibody"\nparams = "car.toml"\ntest_mode = "rig"\n'
        '[road]\ntype = "flat"\n[drive]\nspeed_kmh = 50.0\n'
        '[controller]\ntype = "passive"\n[actuator]\ntype = "ideal"\n'
        '[sim]\nengine = "mujoco"\nduration = 6.0\ntimestep = 0.0005\n'
        'exchange_interval = 0.001\nintegrator = "implicitfast"\n'
    )
    return run.build(*scenario.load(str(path), []))


def wheel_geometry(plant):
    """Per tire, written here from the module docstring with numpy: the wheel centre, the
    downward radius's z component, and the wheel centre's world velocity."""
    m, d = plant.model, plant.data
    rows = []
    for b in plant._wheel_bodies:
        y_w = d.xmat[b].reshape(3, 3)[:, 1]
        r = np.array([0.0, 0.0, 1.0]) - y_w[2] * y_w
        v = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, v, 0)
        rows.append((d.xpos[b].copy(), r[2] / np.linalg.norm(r), v[3:].copy()))
    return rows


def rates(sim) -> np.ndarray:
    return np.array([sim.params[f"tire_rate_{axle(c)}"] for c in CORNERS])


def test_vertical_force_closed_form():
    """k delta + k2 delta^2 + c delta_dot while the tire is deflected and pushes; 0 off the
    ground whatever the rate, and 0 where the damper would pull."""
    k, k2, c = 310000.0, 2.0e6, 500.0
    cases = [
        ((0.01, 0.0, k, 0.0, c), 3100.0),
        ((0.01, 0.0, k, k2, c), 3100.0 + 200.0),
        ((0.01, -0.4, k, k2, c), 3300.0 - 200.0),
        ((0.01, 0.3, k, 0.0, c), 3100.0 + 150.0),
        ((0.01, -8.0, k, 0.0, c), 0.0),  # rebounding faster than the tire unloads: no pull
        ((-0.001, 5.0, k, k2, c), 0.0),  # off the ground, closing: still no force
        ((0.0, 1.0, k, 0.0, c), 0.0),
    ]
    for args, want in cases:
        assert tire_force.vertical_force(*args) == pytest.approx(want, rel=1e-12, abs=1e-9)


DELTA = np.array([0.012, 0.008, 0.004, -0.002])  # m, per tire
DELTA_DOT = np.array([0.05, -0.3, -0.9, 0.5])  # m/s


def set_deflections(sim) -> list[float]:
    """The static car moving down at 0.1 m/s, and in its tires' ``road`` the road heights and
    rates that give each tire the deflection ``DELTA`` and rate ``DELTA_DOT``: returns the
    closed-form loads (no pull on the third tire, the fourth off the ground)."""
    plant = sim.plant
    plant.reset()
    plant.data.qvel[2] = -0.1
    mujoco.mj_forward(plant.model, plant.data)
    radius = plant.spec.tire_radius
    for i, (p, rz, v) in enumerate(wheel_geometry(plant)):
        plant.tires.road[i] = (p[2] - (radius - DELTA[i]) * rz, DELTA_DOT[i] * rz + v[2], 0.0)
    k = rates(sim)
    want = [k[i] * DELTA[i] + DAMPING * DELTA_DOT[i] if DELTA[i] > 0 else 0.0 for i in range(4)]
    want = [max(w, 0.0) for w in want]
    assert want[0] > 0 and want[1] > 0 and want[2] == 0.0 and want[3] == 0.0
    return want


def test_callback_vertical_force_at_given_deflection(rig_sim):
    """The compiled callback's Fz at chosen deflections and rates relative to the road (the
    road moving, the wheels moving) is the closed form; the plain ``vertical_reference``
    agrees."""
    plant, want = rig_sim.plant, set_deflections(rig_sim)
    m, tires = plant.model, plant.tires
    mujoco.mj_forward(m, plant.data)
    np.testing.assert_allclose(tires.held[:, FZ], want, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(tires.held[:, DEFLECTION], DELTA, atol=1e-12)
    ref_delta, ref_fz = tires.vertical_reference(m)
    np.testing.assert_allclose(ref_delta, DELTA, atol=1e-12)
    np.testing.assert_allclose(ref_fz, want, rtol=1e-9, atol=1e-6)


@pytest.mark.slow
def test_callback_progressive_rate(rig_sim):
    """A second element of the same car with a progressive rate (compiled anew: slow) adds
    k2 delta^2 to the same state's loads."""
    plant, want = rig_sim.plant, set_deflections(rig_sim)
    m, d, tires = plant.model, plant.data, plant.tires
    k2 = 4.0e6
    progressive = tire_force.MagicFormulaTires(
        m, d, tires.coefficients, wheels=plant._wheel_bodies,
        right=[c.endswith("r") for c in CORNERS], radius=plant.spec.tire_radius,
        rates=list(rates(rig_sim)), progressive_rate=k2, damping=DAMPING,
        low_speed_damping=tires.low_speed_damping,
    )  # fmt: skip
    progressive.road[:] = tires.road
    mujoco.mj_forward(m, d)  # both elements act: each holds its own forces
    held = progressive.held.copy()
    del progressive  # its callback leaves the car with it
    gc.collect()
    want_k2 = [w + k2 * dl**2 if w > 0 else 0.0 for w, dl in zip(want, DELTA, strict=True)]
    np.testing.assert_allclose(held[:, FZ], want_k2, rtol=1e-9, atol=1e-6)


def test_static_rate_is_the_tire_rate(rig_sim):
    """The settled car stands on the element alone (no contact): its static loads carry the
    car's weight, and each tire's static deflection, from the wheel geometry, is its static
    load / k within 1 %; the plant reports the deflection for its divergence check."""
    plant = rig_sim.plant
    m, d = plant.model, plant.data
    assert m.npair == 0
    plant.reset()
    mujoco.mj_forward(m, d)
    assert d.ncon == 0
    loads = np.array([plant.static_tire_load[c] for c in CORNERS])
    assert loads.sum() == pytest.approx(plant.spec.total_mass * GRAVITY, rel=1e-6)
    deflection = np.array(
        [plant.spec.tire_radius - p[2] / rz for p, rz, _ in wheel_geometry(plant)]
    )  # the road at 0
    print(f"static loads {loads.round(1)} N, deflections {(deflection * 1e3).round(3)} mm")
    np.testing.assert_allclose(loads / deflection, rates(rig_sim), rtol=0.01)
    assert plant._penetration() == pytest.approx(deflection.max(), abs=1e-9)


def ramp(t: np.ndarray, speed: float, blend: float) -> tuple[np.ndarray, np.ndarray]:
    """Height and rate of a road that reaches ``speed`` (m/s) with constant acceleration over
    ``blend`` (s), then rises at that speed."""
    a = speed / blend
    height = np.where(t < blend, 0.5 * a * t**2, speed * (t - 0.5 * blend))
    rate = np.where(t < blend, a * t, speed)
    return height, rate


def test_damping_acts_on_the_deflection_rate_relative_to_the_road(rig_sim):
    """All four pads rising at 0.2 m/s: once the car rises with them, nothing accelerates, the
    tires carry the static loads (their sum the weight) at their static deflections, and the
    damper adds nothing: a damper on the wheel's own velocity would deflect each tire a further
    c v / k (1.3 mm) to carry the same load. Each step's Fz is k delta + c (road rate - wheel
    rate) (the wheel's velocity from ``mj_objectVelocity``)."""
    plant = rig_sim.plant
    m, d = plant.model, plant.data
    speed, k = 0.2, rates(rig_sim)
    t = np.asarray(plant.inputs.time)
    height, rate = ramp(t, speed, 0.5)
    inputs = replace(
        plant.inputs, road=np.tile(height[:, None], 4), road_rate=np.tile(rate[:, None], 4)
    )
    chassis = m.body("chassis").id
    flat = plant.rig
    plant.rig = rig.PostRig(d, inputs, plant._half_z, chassis, plant.dt, plant.tires.road)
    names = plant.measurement_names
    load_index = [names.index(f"tire_load_{c}") for c in CORNERS]
    out = np.zeros(len(names))
    static = np.array([plant.static_tire_load[c] for c in CORNERS])
    static_deflection = static / k
    try:
        plant.reset()
        worst_law, rows = 0.0, []
        for step in range(0, 6000, 2):
            plant.measure(out)
            geometry = wheel_geometry(plant)
            delta = np.array(
                [plant.spec.tire_radius - (p[2] - height[step]) / rz for p, rz, _ in geometry]
            )
            wheel_rate = np.array([v[2] for _, _, v in geometry])
            delta_dot = (rate[step] - wheel_rate) / np.array([rz for _, rz, _ in geometry])
            law = k * delta + DAMPING * delta_dot
            worst_law = max(worst_law, np.abs(plant.tires.held[:, FZ] - law).max())
            rows.append([step * plant.dt, *delta, *(out[load_index] + static), *wheel_rate])
            plant.advance(2)
    finally:
        plant.rig = flat
    rows = np.array(rows)
    steady = rows[:, 0] >= 2.0
    delta, load, wheel_rate = rows[steady, 1:5], rows[steady, 5:9], rows[steady, 9:13]
    offset = np.abs(delta - static_deflection).max()
    print(
        f"steady: deflection - static up to {offset * 1e6:.2f} um (absolute damping would add "
        f"{DAMPING * speed / k[0] * 1e3:.2f} mm), load - static up to "
        f"{np.abs(load - static).max():.2f} N, wheel rate {wheel_rate.mean():.6f} m/s; "
        f"largest Fz - closed form {worst_law:.2e} N"
    )
    assert worst_law < 1e-6 * static.max()
    assert np.abs(wheel_rate - speed).max() < 1e-3 * speed
    assert offset < 0.02 * DAMPING * speed / k.min()
    assert np.abs(load - static).max() < 0.02 * DAMPING * speed
    assert load.sum(axis=1) == pytest.approx(plant.spec.total_mass * GRAVITY, rel=1e-4)


def cornering_stiffness(c, fz, gamma):
    """|C_Falpha| (N/rad) of the Magic Formula at zero slip: PKY1 Fz0 sin(2 atan(Fz / (PKY2
    Fz0))) (1 - PKY3 |gamma|) LKY, written here from the formula."""
    p = c.values
    fz0 = p["FNOMIN"] * p["LFZO"]
    kya = p["PKY1"] * fz0 * np.sin(2 * np.arctan(fz / (p["PKY2"] * fz0)))
    return np.abs(kya * (1 - p["PKY3"] * np.abs(gamma * p["LGAY"])) * p["LKY"])


def test_lateral_push_on_the_chocked_rig(rig_sim):
    """1000 N pushing the chassis sideways on the chocked rig: the standing tires' relaxation
    springs (``sigma_alpha alpha' = Vy``: lateral rate |C_Falpha| / sigma_alpha per tire at its
    load) hold the car. Settled, their k-weighted mean wheel-centre displacement is (F + sum of
    the formula's forces at zero lateral slip) / (sum of the rates) within 2 % (the zero-slip
    forces: the rolled body's camber thrust and the set's offsets; the rates change a little
    with the load on the way, and the relaxed slip integrates Vy / sigma_alpha along it), and
    the car does not drift (the contact tire slides about 1.4 m in 2 s)."""
    plant = rig_sim.plant
    m, d, tires = plant.model, plant.data, plant.tires
    chassis = m.body("chassis").id
    plant.reset()
    mujoco.mj_forward(m, d)
    start = np.array([d.xpos[b][1] for b in plant._wheel_bodies])
    chassis_start = float(d.qpos[1])
    out = np.zeros(len(plant.measurement_names))
    y = []
    try:
        d.xfrc_applied[chassis, 1] = PUSH
        for _ in range(0, 8000, 2):
            plant.measure(out)
            y.append([d.xpos[b][1] for b in plant._wheel_bodies])
            plant.advance(2)
        plant.measure(out)
    finally:
        d.xfrc_applied[chassis, 1] = 0.0
    y = np.array(y) - start
    c = tires.coefficients
    fz = tires.held[:, FZ]
    gamma = np.array([np.arcsin(d.xmat[b].reshape(3, 3)[2, 1]) for b in plant._wheel_bodies])
    rate = cornering_stiffness(c, fz, gamma) / relaxation_lengths(c, fz, gamma)[1]
    zero_slip = [
        forces_reference(c, tires.slips[i, 0], 0.0, gamma[i], fz[i], 0.0,
                         CORNERS[i].endswith("r") != (c.side == "right"))[1]
        for i in range(4)
    ]  # fmt: skip
    want = (PUSH + sum(zero_slip)) / rate.sum()
    got = float(rate @ y[-1] / rate.sum())
    drift = np.abs(y[-1] - y[-500]).max()  # over the last second
    print(
        f"tire lateral rates {(rate / 1e3).round(1)} kN/m, zero-slip forces "
        f"{np.round(zero_slip, 1)} N; wheel-centre displacement {got * 1e3:.4f} mm (closed form "
        f"{want * 1e3:.4f}, F / sum of rates {PUSH / rate.sum() * 1e3:.4f}); chassis "
        f"{(d.qpos[1] - chassis_start) * 1e3:.3f} mm; drift over the last second "
        f"{drift * 1e6:.3f} um; sum Fy {tires.held[:, FY].sum():.2f} N"
    )
    assert got == pytest.approx(want, rel=0.02)
    assert drift < 1e-5
    assert tires.held[:, FY].sum() == pytest.approx(-PUSH, rel=1e-3)


def test_measure_reference_agrees_on_the_tire_load(rig_sim):
    """The fast path's ``tire_load_<c>`` (the callback's Fz) and ``measure_reference``'s (the
    plain ``vertical_reference``) agree, the car moving."""
    plant = rig_sim.plant
    plant.reset()
    plant.data.qvel[2] = -0.3
    out = np.zeros(len(plant.measurement_names))
    plant.advance(40)
    plant.measure(out)
    reference = plant.measure_reference()
    for c in CORNERS:
        i = plant.measurement_names.index(f"tire_load_{c}")
        assert abs(out[i]) > 10.0
        assert out[i] == pytest.approx(reference[f"tire_load_{c}"], rel=1e-9, abs=1e-6)


def test_divergence_reports_the_tire_deflection(rig_sim):
    """No contact rows: the divergence check takes the element's deflection, against the same
    limit as the contact's penetration."""
    plant = rig_sim.plant
    plant.reset()
    plant.tires.road[:, 0] = 0.15  # the road 15 cm up into the static tires
    mujoco.mj_forward(plant.model, plant.data)
    with pytest.raises(SimulationDiverged, match=r"tire deflection 16\d\.\d mm"):
        plant.check_divergence()


def test_no_lockstep_with_the_magic_formula_tire(rig_sim):
    assert "Magic Formula" in rig_sim.plant.lockstep_refusal([rig_sim.plant, rig_sim.plant])


def test_element_keys(tmp_path):
    """``progressive_rate`` and ``low_speed_damping``: numbers >= 0, Magic Formula only."""
    params = load_params(car_file(tmp_path, "progressive_rate = 1.5e6\n"))
    assembly.check_tables(params)
    assert tire_force.element_parameter(params, "progressive_rate") == 1.5e6
    assert tire_force.element_parameter(params, "low_speed_damping") == 5000.0
    for lines, field in [
        ("progressive_rate = -1.0\n", "multibody.tire.progressive_rate"),
        ('progressive_rate = "stiff"\n', "multibody.tire.progressive_rate"),
        ("progressive_rate = inf\n", "multibody.tire.progressive_rate"),
    ]:
        params = load_params(car_file(tmp_path, lines))
        with pytest.raises(InputError) as err:
            tire_force.element_parameter(params, "progressive_rate")
        assert err.value.field == field
    contact = (params_dir() / "multibody_ref_a.toml").read_text()
    path = tmp_path / "contact.toml"
    path.write_text(
        contact.replace("[multibody.tire]\n", "[multibody.tire]\nprogressive_rate = 1.0\n")
    )
    with pytest.raises(InputError) as err:
        tire_force.tire_model(load_params(path))
    assert err.value.field == "multibody.tire.progressive_rate"
