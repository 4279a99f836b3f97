"""The Magic Formula tires as the multibody car's force element (cosim/vehicle/tire_force.py):
the compiled callback's generalised forces against the scalar reference formula mapped through
``mj_applyFT``, its slip relaxation against ``SlipRelaxation``, the parameter keys, and a braking
run on a flat road against the closed forms of a braking car."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cosim import run, scenario
from cosim.errors import InputError
from cosim.params import load_params
from cosim.paths import params_dir
from cosim.vehicle import assembly, passive_callbacks, tire_force
from cosim.vehicle.geometry import CORNERS, axle
from cosim.vehicle.magic_formula import SlipRelaxation, forces_reference

DECEL = 80 / 3.6 / 5.0  # m/s^2: 80 -> 0 km/h in 5 s


def params_file(tmp: Path, tire_lines: str) -> Path:
    """The built-in multibody car's parameter set with ``tire_lines`` at the top of its
    ``[multibody.tire]`` table."""
    text = (params_dir() / "multibody_ref_a.toml").read_text()
    head = "[multibody.tire]\n"
    assert text.count(head) == 1
    path = tmp / "car.toml"
    path.write_text(text.replace(head, head + tire_lines, 1))
    return path


MF_LINES = 'model = "magic_formula"\nproperty_file = "tire_235_60r16"\n'


BRAKING = "multibody-road-braking-80kmh"  # 80 -> 0 km/h at 4.44 m/s^2 on a flat road


def braking_sim(tmp: Path, tire_lines: str = MF_LINES, duration: float = 7.0):
    """The built-in braking scenario on the car of ``params_file(tmp, tire_lines)``."""
    overrides = [f"vehicle.params={params_file(tmp, tire_lines)}", f"sim.duration={duration}"]
    return run.build(*scenario.load(BRAKING, overrides))


@pytest.fixture(scope="module")
def mf_sim(tmp_path_factory):
    return braking_sim(tmp_path_factory.mktemp("mf"), duration=0.5)


def tire_inputs(sim):
    """Per tire, written here from the module docstring with numpy: (x_W, y_W, contact, gamma,
    Fz, Vx, Vy, Omega, Rl); the road under the tire is the element's ``road`` row (height,
    rate, slope)."""
    plant = sim.plant
    m, d = plant.model, plant.data
    wheels = plant._wheel_bodies
    n = np.array([0.0, 0.0, 1.0])
    rows = []
    for i, (c, b) in enumerate(zip(CORNERS, wheels, strict=True)):
        p = d.xpos[b]
        y_w = d.xmat[b].reshape(3, 3)[:, 1]
        x_dir = np.cross(y_w, n)
        x_dir /= np.linalg.norm(x_dir)
        y_dir = np.cross(n, x_dir)
        r = n - y_w[2] * y_w
        r /= np.linalg.norm(r)
        height, rate, slope = plant.tires.road[i]
        rl = (p[2] - height) / r[2]
        contact = p - rl * r
        v = np.zeros(6)  # (angular, linear) at the wheel centre (the body's origin), world axes
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, b, v, 0)
        delta, delta_dot = plant.spec.tire_radius - rl, (rate + slope * v[3] - v[5]) / r[2]
        k, damping = (
            sim.params[f"tire_rate_{axle(c)}"],
            sim.params.tables["multibody"]["tire"]["damping"],
        )
        fz = max(k * delta + damping * delta_dot, 0.0) if delta > 0 else 0.0
        vx, vy = v[3:] @ x_dir, v[3:] @ y_dir
        omega = v[:3] @ y_w  # the wheel's absolute spin: its joint's rate and its carrier's
        rows.append((x_dir, y_dir, contact, math.asin(y_w[2]), fz, vx, vy, omega, rl))
    return rows


def test_callback_forces_are_the_reference_formula_through_mj_applyft(mf_sim):
    """On a state with side slip, yaw, heave and given relaxed slips, the callback's addition to
    ``qfrc_passive`` equals ``forces_reference`` per tire and the vertical force applied at its
    contact point with ``mj_applyFT`` (force at the contact, ``My`` about y_W), to 1e-9 of the
    largest force."""
    plant = mf_sim.plant
    m, d, tires = plant.model, plant.data, plant.tires
    plant.reset()
    d.qvel[1] += 0.8  # side slip
    d.qvel[5] += 0.3  # yaw rate
    d.qvel[2] -= 0.2  # heave: the tires' damping acts
    tires.slips[:] = [[0.04, 0.02], [-0.03, -0.015], [0.08, 0.01], [-0.12, 0.03]]
    bare = mujoco.MjData(m)  # the same state, without the element
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    mujoco.mj_setState(m, bare, state, spec)
    mujoco.mj_forward(m, bare)
    mujoco.mj_forward(m, d)
    got = d.qfrc_passive - bare.qfrc_passive

    want = np.zeros(m.nv)
    c = tires.coefficients
    for i, (x_dir, y_dir, contact, gamma, fz, vx, _, _, _) in enumerate(tire_inputs(mf_sim)):
        kappa, alpha = tires.slips[i]
        mirrored = CORNERS[i].endswith("r") != (c.side == "right")
        fx, fy, my = forces_reference(c, kappa, alpha, gamma, fz, vx, mirrored)
        force, torque = fx * x_dir + fy * y_dir + [0.0, 0.0, fz], my * y_dir
        mujoco.mj_applyFT(m, d, force, torque, contact, plant._wheel_bodies[i], want)
    scale = np.max(np.abs(want))
    assert scale > 500.0  # the state has real tire forces
    assert np.max(np.abs(got - want)) <= 1e-9 * scale


def test_callback_leaves_any_other_mjdata_alone(mf_sim):
    """MuJoCo's passive callback is global: for another ``MjData`` (here of the same model, in
    the same state) the element adds nothing, to the bit."""
    plant = mf_sim.plant
    m = plant.model
    plant.reset()
    other = mujoco.MjData(m)
    other.qpos[:], other.qvel[:], other.mocap_pos[:] = plant.data.qpos, plant.data.qvel, 0.0
    mujoco.mj_forward(m, other)
    with_callback = other.qfrc_passive.copy()
    with passive_callbacks.suspended():
        mujoco.mj_forward(m, other)
    assert np.array_equal(other.qfrc_passive, with_callback)
    mujoco.mj_forward(m, plant.data)  # and acts on its own
    assert np.abs(plant.data.qfrc_passive - other.qfrc_passive).max() > 1.0


def test_relaxation_is_slip_relaxation(mf_sim):
    """The element's slip update over one step from the inputs its callback held equals
    ``SlipRelaxation.step`` on the same tire inputs computed here, also where it holds a slip
    state beyond its bound (the right rear's) at the bound."""
    plant = mf_sim.plant
    m, d, tires = plant.model, plant.data, plant.tires
    plant.reset()
    d.qvel[1] += 0.8
    d.qvel[plant._spin_dofs[0]] *= 0.9  # a braked front left wheel
    d.qvel[plant._spin_dofs[3]] *= 1.05  # a driven rear right one
    tires.slips[:] = [[0.01, 0.0], [0.0, -0.02], [0.03, 0.01], [-0.3, 0.2]]
    reference = SlipRelaxation(tires.coefficients, 4)
    reference.kappa[:], reference.alpha[:] = tires.slips[:, 0], tires.slips[:, 1]
    mujoco.mj_forward(m, d)
    rows = tire_inputs(mf_sim)
    gamma, fz, vx, vy, omega, rl = (np.array([r[k] for r in rows]) for k in range(3, 9))
    dt = 0.0005
    kappa, alpha = reference.step(dt, vx, vy, omega, rl, fz, gamma)
    before = tires.slips.copy()
    tire_force.relax(tires.slips, tires.held, dt)
    assert np.abs(tires.slips - before).max() > 1e-4  # the step moved the slips
    np.testing.assert_allclose(tires.slips[:, 0], kappa, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(tires.slips[:, 1], alpha, rtol=1e-9, atol=1e-12)
    bounds = [tire_force.HELD.index(f"bound_{s}") for s in ("kappa", "alpha")]
    np.testing.assert_array_equal(tires.slips[3], [-1.0, 1.0] * tires.held[3, bounds])
    assert np.all(np.abs(tires.slips[:3]) < tires.held[:3, bounds])


def test_tire_model_keys(tmp_path):
    default = load_params("multibody_ref_a")
    assert tire_force.tire_model(default) == "contact"
    mf = load_params(params_file(tmp_path, MF_LINES))
    assembly.check_tables(mf)
    assert tire_force.tire_model(mf) == "magic_formula"
    assert tire_force.property_file(mf).values["FNOMIN"] == 4850.0
    for lines, field in [
        ('model = "pacejka"\n', "multibody.tire.model"),
        ('model = "magic_formula"\n', "multibody.tire.property_file"),
        ('property_file = "tire_235_60r16"\n', "multibody.tire.property_file"),
    ]:
        params = load_params(params_file(tmp_path, lines))
        with pytest.raises(InputError) as err:
            tire_force.tire_model(params)
            tire_force.property_file(params)
        assert err.value.field == field and str(params.path) in str(err.value)


def test_the_magic_formula_tire_has_no_contact(mf_sim):
    assert mf_sim.plant.model.npair == 0


@pytest.mark.slow
def test_braking_from_80_kmh():
    """The built-in braking scenario, 80 -> 0 km/h at 4.44 m/s^2 on a flat road: the tires stay
    far below their friction limit (slip ratio < 0.1), the car follows the demand (mean
    deceleration within 3 %, stopping distance within 3 % of v0^2/(2a)) and the front axle
    gains m*a*h/L (within 10 %, h the whole car's CoM height, from the tire loads)."""
    sim = run.build(*scenario.load(BRAKING, []))
    plant = sim.plant
    plant.reset()
    m, d = plant.model, plant.data
    mujoco.mj_comPos(m, d)
    h = float(d.subtree_com[1, 2])  # the whole car's CoM above the road (pads at 0)
    mass, wheelbase = plant.spec.total_mass, sim.params.wheelbase
    names = plant.measurement_names
    front = [names.index(f"tire_load_{c}") for c in ("fl", "fr")]
    out = np.zeros(len(names))
    n = len(plant.inputs.time)
    t, x, v, kappa, transfer = [], [], [], [], []
    x0 = float(d.qpos[0])
    for k in range(0, n - 2, 2):
        plant.measure(out)
        t.append(k * plant.dt)
        x.append(float(d.qpos[0]) - x0)
        v.append(float(d.qvel[0]))
        kappa.append(np.abs(plant.tires.slips[:, 0]).max())
        transfer.append(out[front].sum())
        plant.advance(2)
    t, x, v, kappa, transfer = map(np.array, (t, x, v, kappa, transfer))
    v0 = 80 / 3.6
    window = (t >= 1.0) & (t <= 4.0)
    mean_decel = -np.polyfit(t[window], v[window], 1)[0]
    stop = x[np.searchsorted(t, 6.0)]
    expected_transfer = mass * DECEL * h / wheelbase
    print(
        f"max slip ratio {kappa.max():.4f}; mean deceleration {mean_decel:.4f} m/s^2 "
        f"(demand {DECEL:.4f}); stopping distance {stop:.3f} m (v0^2/2a "
        f"{v0**2 / (2 * DECEL):.3f}); front load transfer {transfer[window].mean():.1f} N "
        f"(m a h / L {expected_transfer:.1f}, h {h:.4f} m, m {mass:.1f} kg)"
    )
    assert kappa.max() < 0.1
    assert abs(mean_decel - DECEL) <= 0.03 * DECEL
    assert abs(stop - v0**2 / (2 * DECEL)) <= 0.03 * v0**2 / (2 * DECEL)
    assert abs(transfer[window].mean() - expected_transfer) <= 0.1 * expected_transfer
