"""The strut's stops and damper table (``cosim.vehicle.strut_elements``): the curves against hand
calculation, the compiled element against the plain ``StrutElements.force`` on a joint behind a
free joint (qpos and dof addresses differ), and the input checks."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cosim.errors import InputError
from cosim.vehicle.strut_elements import (
    CompiledStrutElements,
    StrutElements,
    anti_roll_bar,
    from_axle_table,
)

TABLE = {
    "bump_stop": {"clearance": 0.02, "travel": [0.0, 0.01, 0.02], "force": [0.0, 1000.0, 4000.0]},
    "rebound_stop": {"clearance": 0.05, "travel": [0.0, 0.01], "force": [0.0, 2000.0]},
    "damper": {"velocity": [-1.0, -0.1, 0.0, 0.1, 1.0], "force": [-2000, -800, 0, 1600, 4000]},
}


def elements() -> StrutElements:
    return from_axle_table(TABLE, "front")


def test_stop_curves_by_hand():
    e = elements()
    assert e.bump.force(0.02) == 0.0  # at the clearance: just touching
    assert e.bump.force(0.035) == pytest.approx(1000 + 0.5 * 3000)  # 15 mm past contact
    assert e.bump.force(0.05) == pytest.approx(4000 + 0.01 * 300000)  # beyond: last slope
    assert e.force(-0.035, 0.0) == pytest.approx(2500)  # compressed: the stop extends
    assert e.force(0.055, 0.0) == pytest.approx(-1000)  # extended 5 mm past: pulled back


def test_damper_table_by_hand():
    e = elements()
    assert e.force(0.0, 0.05) == pytest.approx(-800)  # rebound, half the first segment
    assert e.force(0.0, -0.05) == pytest.approx(400)  # bump is softer: asymmetric
    assert e.force(0.0, 0.55) == pytest.approx(-(1600 + 0.5 * 2400))  # digressive knee
    assert e.damper.slope(0.0) == pytest.approx(16000)  # the linear range's damping
    assert e.implicit_damping == pytest.approx(16000)  # the steepest segment's
    assert e.explicit_force(0.0, 0.05) == pytest.approx(-800 + 16000 * 0.05)


XML = """<mujoco><option timestep="0.001" gravity="0 0 0"/><worldbody>
<body name="car"><freejoint/><geom type="box" size=".2 .2 .2" mass="10"/>
<body name="rod"><joint name="strut" type="slide" axis="0 0 1"/>
<geom type="sphere" size=".05" mass="1"/></body></body></worldbody></mujoco>"""


@pytest.mark.parametrize("extension", [-0.06, -0.03, -0.01, 0.0, 0.04, 0.052, 0.08])
@pytest.mark.parametrize("rate", [-0.7, -0.05, 0.0, 0.02, 0.3, 1.4])
def test_compiled_element_equals_the_plain_one(extension, rate):
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    joint = model.joint("strut").id
    element = CompiledStrutElements(model, data, [joint], [elements()])
    data.qpos[model.jnt_qposadr[joint]] = extension
    data.qvel[model.jnt_dofadr[joint]] = rate
    mujoco.mj_forward(model, data)
    got = data.qfrc_passive[model.jnt_dofadr[joint]]
    assert got == pytest.approx(elements().explicit_force(extension, rate), rel=1e-12, abs=1e-9)
    assert element.active


def test_bad_tables_name_the_field():
    bad = {"bump_stop": {"clearance": 0.02, "travel": [0.0, 0.01], "force": [0.0, -5.0]}}
    with pytest.raises(InputError, match="multibody.rear.bump_stop"):
        from_axle_table(bad, "rear")
    bad = {"damper": {"velocity": [0.1, 0.0], "force": [0.0, 1.0]}}
    with pytest.raises(InputError, match="damper.velocity"):
        from_axle_table(bad, "rear")
    assert from_axle_table({}, "rear") == StrutElements()
    np.testing.assert_equal(StrutElements().force(0.1, 1.0), 0.0)


BAR_XML = """<mujoco><option timestep="0.001" gravity="0 0 0"/><worldbody>
<body name="car"><freejoint/><geom type="box" size=".2 .2 .2" mass="10"/>
<body name="left"><joint name="strut_l" type="slide" axis="0 0 1"/>
<geom type="sphere" size=".05" mass="1"/></body>
<body name="right" pos="0 -1 0"><joint name="strut_r" type="slide" axis="0 0 1"/>
<geom type="sphere" size=".05" mass="1"/></body></body></worldbody></mujoco>"""


def test_anti_roll_bar_by_hand():
    """Roll stiffness k t^2 / 2; in roll each strut sees roll_rate / MR^2, in heave nothing."""
    bar = anti_roll_bar({"anti_roll_bar": {"roll_rate": 20000.0}}, "front")
    assert bar.roll_stiffness(1.5) == pytest.approx(20000 * 1.5**2 / 2)
    model = mujoco.MjModel.from_xml_string(BAR_XML)
    data = mujoco.MjData(model)
    left, right = model.joint("strut_l").id, model.joint("strut_r").id
    ratio = 0.8
    element = CompiledStrutElements(model, data, [], [], bars=[(left, right, bar, ratio)])
    dof = [model.jnt_dofadr[j] for j in (left, right)]
    for e_l, e_r in ((0.01, -0.01), (0.02, 0.02), (0.03, -0.005)):
        data.qpos[model.jnt_qposadr[left]], data.qpos[model.jnt_qposadr[right]] = e_l, e_r
        mujoco.mj_forward(model, data)
        expected = bar.strut_forces(e_l, e_r, ratio)
        np.testing.assert_allclose(data.qfrc_passive[dof], expected, rtol=1e-12, atol=1e-9)
    data.qpos[model.jnt_qposadr[left]], data.qpos[model.jnt_qposadr[right]] = 0.01, -0.01
    mujoco.mj_forward(model, data)  # pure roll: each strut resisted at roll_rate / MR^2
    assert data.qfrc_passive[dof[0]] == pytest.approx(-20000 / ratio**2 * 0.01)
    assert element.active
    with pytest.raises(InputError, match="anti_roll_bar.roll_rate"):
        anti_roll_bar({"anti_roll_bar": {"roll_rate": -1.0}}, "rear")
    assert anti_roll_bar({}, "rear") is None


def car_with(tmp_path, lines: str):
    """A rig simulation of the built-in multibody car with ``lines`` appended to its parameter
    set (TOML tables), passive, on a flat road."""
    from cosim import run, scenario
    from cosim.paths import params_dir

    params = tmp_path / "car.toml"
    params.write_text((params_dir() / "multibody_ref_a.toml").read_text() + "\n" + lines)
    sc, src = scenario.load(
        "multibody-passive-iso-c-50kmh",
        [f"vehicle.params={params}", "road.type=flat", "sim.duration=0.5"],
    )
    return run.build(sc, src), params


def static_roll(sim, moment: float) -> float:
    """The chassis' static roll angle (rad) under ``moment`` (N m about +x) on the rig."""
    from cosim.plants.multibody import pitch_roll

    plant = sim.plant
    plant.reset()
    m, d = plant.model, plant.data
    chassis = m.body("chassis").id
    d.xfrc_applied[chassis, 3] = moment
    for _ in range(round(4.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.abs(d.qvel[3:6]).max() < 1e-4  # at rest in roll (the rig tires creep sideways)
    return pitch_roll(d.sensor("cg_quat").data)[1] - plant._static_angles[1]


@pytest.mark.slow
def test_anti_roll_bar_adds_its_roll_stiffness_on_the_rig(tmp_path):
    """Roll stiffness M / phi of the car on the rig, with and without a front bar, against the
    hand calculation: per axle the wheel rate (plus the bar's roll rate) times track^2 / 2 in
    series with the tires' k_t track^2 / 2, less the sprung weight's overturning m_s g h, h the
    CG's height above the roll axis (through the K&C roll centres)."""
    from cosim import kinematics
    from cosim.params import load_params

    moment, bar_rate = 2000.0, 30000.0
    plain, _ = car_with(tmp_path, "")
    bar, path = car_with(tmp_path, f"[multibody.front.anti_roll_bar]\nroll_rate = {bar_rate}\n")
    params = load_params(str(path))
    p = params.values
    track = p["track_left"] + p["track_right"]
    mid = kinematics.N_POSES // 2
    rc = {a: kinematics.corner_sweep(params, c)["roll_centre_mm"][mid] / 1e3
          for a, c in (("front", "fl"), ("rear", "rl"))}  # fmt: skip
    a, b = p["cg_to_front_axle"], p["cg_to_rear_axle"]
    roll_axis_at_cg = (rc["front"] * b + rc["rear"] * a) / (a + b)
    arm = p["cg_height"] - roll_axis_at_cg
    gravity = p["sprung_mass"] * 9.81 * arm

    def predicted(front_bar: float) -> float:
        total = 0.0
        for axle_name, extra in (("front", front_bar), ("rear", 0.0)):
            k_susp = (p[f"spring_rate_{axle_name}"] + extra) * track**2 / 2
            k_tire = p[f"tire_rate_{axle_name}"] * track**2 / 2
            total += 1.0 / (1.0 / k_susp + 1.0 / k_tire)
        return total - gravity

    for sim, rate in ((plain, 0.0), (bar, bar_rate)):
        measured = moment / static_roll(sim, moment)
        assert measured == pytest.approx(predicted(rate), rel=0.05)
    assert sim.plant.strut_elements is not None and plain.plant.strut_elements is None
