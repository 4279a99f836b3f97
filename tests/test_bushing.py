"""Bushings and top mounts (``cosim.vehicle.bushing``): the two-bushing pivot's equivalent mount
against the two bushings by hand, the link spring, the parameter checks, and the car with them
switched on (it settles, closes its loops and keeps its ride rates)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cosim.errors import InputError
from cosim.vehicle import bushing
from cosim.vehicle.bushing import Bushing

B = Bushing(
    radial_rate=2.0e6, axial_rate=5.0e5, conical_rate=0.0,
    radial_damping=2.0e3, axial_damping=5.0e2, conical_damping=0.0,
)  # fmt: skip
A, END = np.array([0.2, 0.3, 0.0]), np.array([-0.2, 0.35, 0.02])  # the two pivots


def arm_model() -> mujoco.MjModel:
    """An arm on the two bushings at ``A`` and ``END`` (world = chassis), no gravity."""
    u = (END - A) / np.linalg.norm(END - A)
    return mujoco.MjModel.from_xml_string(
        f"""<mujoco><option timestep="0.0005" gravity="0 0 0"/><worldbody>
        <body name="arm" pos="{" ".join(map(str, A))}">
        <inertial pos="0 0 0" mass="3" diaginertia="0.05 0.05 0.05"/>
        {bushing.pivot_xml("lca", "fl", A, END, A, B)}
        <joint name="lca_fl" type="hinge" axis="{" ".join(map(str, u))}" damping="10"/>
        <site name="a" pos="0 0 0"/><site name="b" pos="{" ".join(map(str, END - A))}"/>
        </body></worldbody></mujoco>"""
    )


def deflections(force, at: str) -> tuple[np.ndarray, np.ndarray]:
    """The static displacement (m) of the pivots ``a`` and ``b`` under ``force`` at ``at``."""
    m = arm_model()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    a0, b0 = d.site("a").xpos.copy(), d.site("b").xpos.copy()
    for _ in range(20000):
        d.qfrc_applied[:] = 0.0
        mujoco.mj_applyFT(m, d, force, np.zeros(3), d.site(at).xpos, m.body("arm").id,
                          d.qfrc_applied)  # fmt: skip
        mujoco.mj_step(m, d)
    assert np.abs(d.qvel).max() < 1e-7
    return d.site("a").xpos - a0, d.site("b").xpos - b0


def test_a_force_at_one_bushing_deflects_it_alone_by_force_over_its_radial_rate():
    """The pair's radial springs 2 k_r and conical k_r s^2 / 2 act as the two bushings: a radial
    force F at one deflects that one by F / k_r and leaves the other where it was."""
    e1, _ = bushing.radial_axes(END - A)
    force = 400.0 * e1
    at_a, at_b = deflections(force, "a")
    expected = force / B.radial_rate
    tolerance = 1e-3 * np.linalg.norm(expected)  # the linear statics of a 5e-4 rad rotation
    np.testing.assert_allclose(at_a, expected, atol=tolerance)
    np.testing.assert_allclose(at_b, 0.0, atol=tolerance)


def test_an_axial_force_is_carried_by_both_axial_rates():
    u = (END - A) / np.linalg.norm(END - A)
    at_a, at_b = deflections(300.0 * u, "b")
    expected = 300.0 * u / (2 * B.axial_rate)
    np.testing.assert_allclose(at_a, expected, atol=1e-3 * np.linalg.norm(expected))
    np.testing.assert_allclose(at_b, at_a, atol=1e-3 * np.linalg.norm(expected))


def test_link_spring_is_the_two_radial_rates_in_series():
    assert 'stiffness="1000000"' in bushing.link_attributes(B)
    assert 'damping="1000"' in bushing.link_attributes(B)


def test_bad_tables_name_the_field():
    table = {"bushings": {**B.__dict__, "radial_rate": -1.0}}
    with pytest.raises(InputError, match="multibody.front.bushings.radial_rate"):
        bushing.bushing(table, "front")
    with pytest.raises(InputError, match="multibody.rear.top_mount.stiffness"):
        bushing.top_mount({"top_mount": {"stiffness": 1.0}}, "rear")
    assert bushing.bushing({}, "front") is None and bushing.top_mount({}, "rear") is None


COMPLIANT = """
[multibody.front.bushings]
radial_rate = 2.0e6
axial_rate = 5.0e5
conical_rate = 50.0
radial_damping = 2.0e3
axial_damping = 5.0e2
conical_damping = 1.0

[multibody.rear.bushings]
radial_rate = 4.0e6
axial_rate = 1.0e6
conical_rate = 50.0
radial_damping = 4.0e3
axial_damping = 1.0e3
conical_damping = 1.0

[multibody.front.top_mount]
axial_rate = 2.0e6
axial_damping = 1.0e3

[multibody.rear.top_mount]
axial_rate = 2.0e6
axial_damping = 1.0e3
"""


@pytest.mark.slow
def test_the_car_on_bushings_settles_and_rides_like_the_ideal_one(tmp_path):
    """Switched on, the compliant car settles (a few mm lower), closes its loops and runs the
    ISO C rig run stably; its body bounce, set by the wheel rates, stays within 3 % of the
    ideal-jointed car's (the top mounts are 30x stiffer than the springs)."""
    from cosim import run, scenario
    from cosim.paths import params_dir

    params = tmp_path / "car.toml"
    params.write_text((params_dir() / "multibody_ref_a.toml").read_text() + COMPLIANT)
    runs = {}
    for label, source in (("ideal", "multibody_ref_a"), ("compliant", str(params))):
        sc, src = scenario.load(
            "multibody-passive-iso-c-50kmh", [f"vehicle.params={source}", "sim.duration=3.0"]
        )
        sim = run.build(sc, src)
        record = run.execute(sim)
        assert record.status == "ok"
        runs[label] = (sim, record.columns())
    sim, columns = runs["compliant"]
    assert any(name.endswith("_bush_axial_fl") for name in
               (sim.plant.model.joint(i).name for i in range(sim.plant.model.njnt)))  # fmt: skip
    assert sim.plant.closure_violation_max_m < 1e-3
    ideal = np.sqrt(np.mean(runs["ideal"][1]["heave_acc"] ** 2))
    compliant = np.sqrt(np.mean(columns["heave_acc"] ** 2))
    assert compliant == pytest.approx(ideal, rel=0.03)
