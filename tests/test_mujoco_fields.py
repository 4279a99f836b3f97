"""``cosim.mujoco_fields``: the addresses it gives are MuJoCo's fields, read and written there."""

import ctypes

import mujoco
import numpy as np

from cosim import mujoco_fields

#: a box that falls, lands and slides: the number of contacts (and so where ``efc_pos`` lies
#: in the arena) changes as it goes; one equality row keeps a constraint row at every step
BOX = """
<mujoco>
  <worldbody>
    <geom type="plane" size="2 2 .1"/>
    <body name="box" pos="0 0 .3" euler="10 20 0">
      <freejoint/>
      <geom type="box" size=".1 .1 .1"/>
    </body>
    <body name="ball" pos=".5 0 .5"><freejoint/><geom size=".05"/></body>
  </worldbody>
  <equality><weld body1="ball"/></equality>
</mujoco>
"""


def test_disableflags_is_found_where_the_bindings_write_it():
    model = mujoco.MjModel.from_xml_string(BOX)
    address = mujoco_fields.disableflags_address(model)
    flags = ctypes.c_int.from_address(address)
    assert flags.value == model.opt.disableflags == 0
    bit = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    flags.value = bit
    assert model.opt.disableflags == bit
    model.opt.disableflags = 0
    assert flags.value == 0


def test_efc_pos_is_found_at_every_step_as_the_contacts_change():
    model = mujoco.MjModel.from_xml_string(BOX)
    data = mujoco.MjData(model)
    offset = mujoco_fields.efc_pos_field_offset(model)
    counts = set()
    for _ in range(600):
        mujoco.mj_step(model, data)
        counts.add(data.ncon)
        start = ctypes.c_void_p.from_address(data._address + offset).value
        view = np.ctypeslib.as_array((ctypes.c_double * data.nefc).from_address(start))
        np.testing.assert_array_equal(view, data.efc_pos)
    assert len(counts) >= 3  # no contact, then several


def test_a_model_without_constraint_rows_gets_no_efc_pos_offset():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>"
    )
    assert mujoco_fields.efc_pos_field_offset(model) is None
