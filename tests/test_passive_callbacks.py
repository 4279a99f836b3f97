"""The process-wide passive-force callback (``cosim.vehicle.passive_callbacks``): each ``MjData``
gets its own registered element's force, also when several step at once on threads, and none
once the element is gone."""

from __future__ import annotations

import gc
import threading

import mujoco
import numba
import numpy as np
import pytest

from cosim.vehicle import passive_callbacks
from cosim.vehicle.passive_callbacks import double_pointer

MASS = 2.0
XML = f"""<mujoco><option timestep="0.001" gravity="0 0 0"/><worldbody><body>
<joint name="x" type="slide" axis="1 0 0"/><geom type="sphere" size="0.1" mass="{MASS}"/>
</body></worldbody></mujoco>"""


class ConstantForce:
    """An element that pushes ``data``'s one dof with ``force`` (N), compiled for that data."""

    def __init__(self, data: mujoco.MjData, force: float):
        self.data = data
        qfrc = data.qfrc_passive.ctypes.data

        @numba.cfunc("void(voidptr, voidptr)")
        def push(model_ptr, data_ptr):
            numba.carray(double_pointer(qfrc), (1,))[0] += force

        self.callback = push
        passive_callbacks.register(self, data, push.address)


def test_each_data_gets_its_own_force_on_two_threads():
    model = mujoco.MjModel.from_xml_string(XML)
    forces = (3.0, -5.0)
    datas = [mujoco.MjData(model) for _ in forces]
    elements = [ConstantForce(d, f) for d, f in zip(datas, forces, strict=True)]
    bare = mujoco.MjData(model)  # no element: no force
    n = 4000
    start = threading.Barrier(3)

    def run(d):
        start.wait()
        for _ in range(n):
            mujoco.mj_step(model, d)

    threads = [threading.Thread(target=run, args=(d,)) for d in (*datas, bare)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    t_end = n * model.opt.timestep
    for d, f in zip(datas, forces, strict=True):  # v = F t / m, exactly for a constant force
        np.testing.assert_allclose(d.qvel[0], f * t_end / MASS, rtol=1e-12)
    assert bare.qvel[0] == 0.0
    assert all(passive_callbacks.registered(d) for d in datas)
    del elements
    gc.collect()
    assert not any(passive_callbacks.registered(d) for d in datas)
    v = datas[0].qvel[0]
    mujoco.mj_step(model, datas[0])
    assert datas[0].qvel[0] == v  # the element is gone, and so is its force


def test_two_elements_on_one_data_both_act():
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    elements = [ConstantForce(data, 1.5), ConstantForce(data, 2.5)]  # noqa: F841 (kept alive)
    mujoco.mj_step(model, data)
    np.testing.assert_allclose(data.qvel[0], 4.0 * model.opt.timestep / MASS, rtol=1e-12)


def test_suspended_removes_every_element_for_the_block():
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    element = ConstantForce(data, 7.0)  # noqa: F841 (kept alive)
    with passive_callbacks.suspended():
        mujoco.mj_forward(model, data)
        assert data.qfrc_passive[0] == 0.0
    mujoco.mj_forward(model, data)
    assert data.qfrc_passive[0] == 7.0


@pytest.mark.slow
def test_two_magic_formula_cars_on_two_threads_match_their_solo_runs():
    """Two road cars with the compiled tire element, braking at different rates, stepped at the
    same time on two threads: each record equals its solo run's to the bit."""
    from cosim import run, scenario
    from cosim.batch import run_batch

    def sims():
        out = []
        for decel_s in (5.0, 4.0):
            sc, src = scenario.load(
                "multibody-road-braking-80kmh",
                ["sim.duration=0.4", f"drive.decel_duration={decel_s}"],
            )
            out.append(run.build(sc, src))
        return out

    solo = [run.execute(sim).columns() for sim in sims()]
    together = [r.columns() for r in run_batch(sims(), threads=2, block=5, lockstep=False)]
    for a, b in zip(solo, together, strict=True):
        assert a.keys() == b.keys()
        for name in a:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
