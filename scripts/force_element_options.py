"""How to run a per-physics-step force element (the Magic Formula tire; likewise the hydraulic
actuator's ODE) on the multibody car: the options measured against the bare ``mj_step``.

Run: ``uv run python scripts/force_element_options.py`` (prints a table; nothing is written).

The car is ``multibody-passive-iso-c-50kmh`` in road mode (``vehicle.test_mode = "road"``),
settled and rolling at 50 km/h as the plant starts it, with the drive torques at zero. Each
tire's pad follows its wheel in x and y every step in every loop (the plant's road pads do
that), so all rows carry the same few Python operations beside the physics. The Magic Formula
options give the tire contact ``condim = 1`` (frictionless: it carries only the normal force,
the formula the horizontal ones); their tire cost is taken against the bare ``mj_step`` of that
frictionless car (row 1b) and stated as a fraction of the car as built (row 1a, the issue's
reference).

Per tire, from the ``MjData`` of the current positions and velocities (after ``mj_step1``, or
inside ``mj_step``), ISO W axes at the contact on a flat pad (normal ``n`` = world z):

- ``y_w`` the spin axis (column 1 of the wheel body's ``xmat``), ``x_W = unit(y_w x n)``
  (heading), ``y_W = n x x_W``; inclination ``gamma = asin(y_w . n)`` (top leaning right > 0);
- the loaded radius ``Rl`` along the wheel plane's downward radius ``r = unit(n - (y_w.n) y_w)``
  to the pad top ``z_road``: ``Rl = (z_wheel - z_road)/(r . n)``, contact point
  ``c = p - Rl r``; load from a radial spring of the car's tire rate ``k``:
  ``Fz = k (R0 - Rl)`` (0 off the ground; it is only the formula's input: the contact carries
  the vertical force);
- the wheel-centre velocity from ``cvel`` (spatial velocity at the root's subtree CoM) in
  ``x_W``, ``y_W``: ``Vx``, ``Vy``; spin ``Omega`` from ``qvel`` of ``spin_c``; the rolling
  radius ``Re = Rl`` (the plant's: it starts the wheels at ``v/Rl``); the steady slips
  ``magic_formula.kinematic_slips`` (no relaxation: a state of its own, left out of every
  option alike);
- the road's force ``F = Fx x_W + Fy y_W`` at ``c`` and the moment ``My y_W`` on the wheel.

Options (one section each below):

1. bare ``mj_step``: 1a the car as built, 1b with the frictionless tire contact, 1c 1b split
   into ``mj_step1`` + ``mj_step2`` (what options 2-4 add their forces between);
2. ``mj_step1``, the four tires vectorised in numpy (``MagicFormula``), the wrench written to
   ``xfrc_applied`` (force at the body's CoM, moment ``(c - xipos) x F + My y_W``),
   ``mj_step2``;
3. the same with the scalar ``forces_reference`` called once per tire;
4. the same with the inputs, formula and wrench in one numba ``@njit`` function (scalar loops,
   the equations of ``forces_reference``, checked against it to 1e-12) called from Python;
5. the same function inside ``mj_step``: a numba ``@cfunc("void(voidptr, voidptr)")``
   installed with ``mujoco.set_mjcb_passive``, adding the generalised force to
   ``qfrc_passive``.

The trick of option 5: a cfunc cannot call MuJoCo's Python API, and ``mjData`` is a C struct
whose field offsets the bindings do not give. The numpy views ``data.qvel``, ``data.xpos``, ...
point into the ``MjData``'s own buffer, which does not move for its life; their addresses
(``array.ctypes.data``) are baked into the cfunc as integer constants (a closure over ints: numba
freezes closure values at compile time), and the intrinsic ``double_pointer`` of
``cosim.vehicle.tire_force`` (LLVM ``inttoptr``) turns each into a ``double*`` that
``numba.carray`` views with the field's shape.
The callback compares its ``mjData*`` argument with the baked ``data._address`` and does nothing
for any other ``MjData`` (MuJoCo's callbacks are global, not per model). The Jacobian
transposes are those of ``mj_jac``, from ``cdof`` (each dof's motion, [angular, linear] at the
root's subtree CoM) along each wheel's dof chain (``dof_parentid``, fixed by the model, baked):
``qfrc[j] += cdof_lin_j . F + cdof_ang_j . ((c - com) x F + My y_W)``.

6. MuJoCo's own elements: the vertical part of the tire is native today (the tire-pad contact,
   a linear spring-damper through a direct ``solref``); contact friction (``condim`` 3/6,
   pyramidal or elliptic cones, one friction coefficient) is Coulomb, not a slip curve, so the
   formula's Fx, Fy, My cannot be native; no MuJoCo element evaluates an arbitrary force law
   (``mjcb_passive`` / ``mjcb_control`` / user actuator dynamics ``mjcb_act_dyn`` are the hooks).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numba
import numpy as np

from cosim import run, scenario
from cosim.vehicle.geometry import CORNERS
from cosim.vehicle.magic_formula import (
    MagicFormula,
    forces_reference,
    kinematic_slips,
    load_tire,
)
from cosim.vehicle.passive_callbacks import address_of, double_pointer
from cosim.vehicle.tire_force import compile_formula, dof_chains

SCENARIO = "multibody-passive-iso-c-50kmh"
TIRE = "tire_235_60r16"
STEPS = 1000  # physics steps per timed run (0.5 s at 0.5 ms)
REPEATS = 7  # best of, the options alternated within each repeat
TOLERANCE = 1e-12  # relative, of the numba port to the reference and of option 5 to option 4


# --- shared: the car, its start state, the tire geometry ------------------------------------


@dataclass
class Car:
    model: mujoco.MjModel
    data: mujoco.MjData
    wheels: np.ndarray  # wheel body ids, CORNERS order
    spin_dofs: np.ndarray  # qvel index of each spin_c
    mirrored: np.ndarray  # bool: right-hand tires (the set is a left tire's)
    radius: float  # m, the car's free tire radius R0
    rate: float  # N/m, the car's vertical tire rate
    pad_half_z: float
    start: np.ndarray  # mj_getState of the settled, rolling car

    def restore(self) -> None:
        mujoco.mj_setState(self.model, self.data, self.start, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.data.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def follow_pads(self) -> None:
        """Each pad under its wheel (x, y), as the plant's road pads do every step."""
        self.data.mocap_pos[:, :2] = self.data.xpos[self.wheels, :2]

    def frictionless(self, on: bool) -> None:
        self.model.pair_dim[:] = 1 if on else 3


def build_car() -> Car:
    scen, source = scenario.load(SCENARIO, ['vehicle.test_mode="road"', "sim.duration=1.0"])
    sim = run.build(scen, source)
    plant = sim.plant
    plant.reset()
    m, d = plant.model, plant.data
    tire = sim.params.tables["multibody"]["tire"]
    rates = {sim.params.values["tire_rate_front"], sim.params.values["tire_rate_rear"]}
    assert len(rates) == 1, "one tire rate front and rear assumed"
    state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    return Car(
        model=m,
        data=d,
        wheels=np.array([m.body(f"wheel_{c}").id for c in CORNERS]),
        spin_dofs=np.array([m.jnt_dofadr[m.joint(f"spin_{c}").id] for c in CORNERS]),
        mirrored=np.array([c.endswith("r") for c in CORNERS]),
        radius=float(tire["radius"]),
        rate=rates.pop(),
        pad_half_z=float(sim.params.tables["multibody"]["solver"]["rig_pad_half_size"][2]),
        start=state,
    )


def tire_inputs(car: Car):
    """Vectorised over the four tires (module docstring): ``(x_W, y_W, c, gamma, fz, vx, vy,
    omega, Re)``, each an array of the tires (vectors as rows)."""
    m, d, w = car.model, car.data, car.wheels
    p = d.xpos[w]
    y_w = d.xmat[w].reshape(-1, 3, 3)[:, :, 1]
    n = np.array([0.0, 0.0, 1.0])
    x_dir = np.cross(y_w, n)
    x_dir /= np.linalg.norm(x_dir, axis=1)[:, None]
    y_dir = np.cross(n, x_dir)
    sin_g = y_w[:, 2]
    r = n - sin_g[:, None] * y_w
    r /= np.linalg.norm(r, axis=1)[:, None]
    road_z = d.mocap_pos[:, 2] + car.pad_half_z
    rl = (p[:, 2] - road_z) / r[:, 2]
    contact = p - rl[:, None] * r
    fz = np.maximum(car.rate * (car.radius - rl), 0.0)
    offset = p - d.subtree_com[m.body_rootid[w]]
    v = d.cvel[w, 3:] + np.cross(d.cvel[w, :3], offset)
    vx = np.einsum("ij,ij->i", v, x_dir)
    vy = np.einsum("ij,ij->i", v, y_dir)
    omega = d.qvel[car.spin_dofs]
    return x_dir, y_dir, contact, np.arcsin(sin_g), fz, vx, vy, omega, rl


def apply_xfrc(car: Car, x_dir, y_dir, contact, fx, fy, my) -> None:
    """The road's force at ``contact`` and ``My`` about ``y_W`` as the wheels' ``xfrc_applied``."""
    d, w = car.data, car.wheels
    force = fx[:, None] * x_dir + fy[:, None] * y_dir
    d.xfrc_applied[w, :3] = force
    d.xfrc_applied[w, 3:] = np.cross(contact - d.xipos[w], force) + my[:, None] * y_dir


def timed(car: Car, step) -> float:
    """µs per physics step of ``step()`` over ``STEPS`` steps from the start state."""
    car.restore()
    start = time.perf_counter()
    for _ in range(STEPS):
        step()
    return (time.perf_counter() - start) / STEPS * 1e6


# --- 1. bare mj_step -------------------------------------------------------------------------


def option_bare(car: Car):
    m, d = car.model, car.data

    def step():
        car.follow_pads()
        mujoco.mj_step(m, d)

    return step


def option_split(car: Car):
    """``mj_step1`` + ``mj_step2`` with nothing between: the base of options 2-4."""
    m, d = car.model, car.data

    def step():
        car.follow_pads()
        mujoco.mj_step1(m, d)
        mujoco.mj_step2(m, d)

    return step


# --- 2. numpy, vectorised over the tires, between mj_step1 and mj_step2 ---------------------


def option_numpy(car: Car, c):
    m, d = car.model, car.data
    mf = MagicFormula(c, ["right" if r else "left" for r in car.mirrored])

    def step():
        car.follow_pads()
        mujoco.mj_step1(m, d)
        x_dir, y_dir, contact, gamma, fz, vx, vy, omega, re = tire_inputs(car)
        kappa, alpha = kinematic_slips(c, vx, vy, omega, re)
        fx, fy, my = mf.forces(kappa, alpha, gamma, fz, vx)
        apply_xfrc(car, x_dir, y_dir, contact, fx, fy, my)
        mujoco.mj_step2(m, d)

    return step


# --- 3. the scalar reference per tire -------------------------------------------------------


def option_scalar(car: Car, c):
    m, d = car.model, car.data
    mirrored = car.mirrored.tolist()

    def step():
        car.follow_pads()
        mujoco.mj_step1(m, d)
        x_dir, y_dir, contact, gamma, fz, vx, vy, omega, re = tire_inputs(car)
        kappa, alpha = kinematic_slips(c, vx, vy, omega, re)
        rows = zip(kappa, alpha, gamma, fz, vx, mirrored, strict=True)
        fx, fy, my = np.array([forces_reference(c, *row) for row in rows]).T
        apply_xfrc(car, x_dir, y_dir, contact, fx, fy, my)
        mujoco.mj_step2(m, d)

    return step


# --- 4. numba @njit: the formula and the tire kinematics, called between steps ---------------


def check_formula(c, mf) -> float:
    """The largest relative difference of the numba port to ``forces_reference`` over a grid
    of slips, loads, inclinations and speeds, both sides (asserted below ``TOLERANCE``)."""
    worst = 0.0
    for kappa in (-1.0, -0.2, -0.03, 0.0, 0.01, 0.1, 0.5):
        for alpha in (-0.3, -0.05, 0.0, 0.02, 0.2):
            for gamma in (-0.05, 0.0, 0.03):
                for fz in (-10.0, 0.0, 300.0, 4850.0, 9000.0):
                    for vx in (-5.0, 0.0, 0.4, 20.0):
                        for mirrored in (False, True):
                            args = (kappa, alpha, gamma, fz, vx, mirrored)
                            ref = forces_reference(c, *args)
                            got = mf(*args)
                            for a, b in zip(got, ref, strict=True):
                                worst = max(worst, abs(a - b) / max(abs(b), 1.0))
    assert worst <= TOLERANCE, f"numba port differs from forces_reference by {worst:.3g}"
    return worst


def compile_wrenches(car: Car, c, mf):
    """``wrenches(xpos, xmat, cvel, subtree_com, qvel, mocap_pos, out)``: the module
    docstring's inputs, formula and wrench per tire, ``out[i] = (c, F, torque about c)``; the
    model's indices and the tire's geometry frozen in."""
    wheels = tuple(int(b) for b in car.wheels)
    roots = tuple(int(car.model.body_rootid[b]) for b in car.wheels)
    spin = tuple(int(j) for j in car.spin_dofs)
    mirrored = tuple(bool(r) for r in car.mirrored)
    r0, rate, half_z = car.radius, car.rate, car.pad_half_z
    vxlow = c["VXLOW"]

    @numba.njit
    def wrenches(xpos, xmat, cvel, subtree_com, qvel, mocap_pos, out):
        for i in range(4):
            b = wheels[i]
            px, py, pz = xpos[b, 0], xpos[b, 1], xpos[b, 2]
            yx, yy, yz = xmat[b, 1], xmat[b, 4], xmat[b, 7]  # spin axis: column 1
            # x_W = unit(y_w x z), y_W = z x x_W
            hx, hy = yy, -yx
            h = math.sqrt(hx * hx + hy * hy)
            hx, hy = hx / h, hy / h
            lx, ly = -hy, hx
            # downward radius in the wheel plane r = unit(z - yz*y_w), contact c = p - Rl*r
            rx, ry, rz = -yz * yx, -yz * yy, 1.0 - yz * yz
            rn = math.sqrt(rx * rx + ry * ry + rz * rz)
            rx, ry, rz = rx / rn, ry / rn, rz / rn
            rl = (pz - (mocap_pos[i, 2] + half_z)) / rz
            cx, cy, cz = px - rl * rx, py - rl * ry, pz - rl * rz
            fz = max(rate * (r0 - rl), 0.0)
            # wheel-centre velocity: cvel (angular, linear) at the root's subtree CoM
            root = roots[i]
            ox, oy, oz = px - subtree_com[root, 0], py - subtree_com[root, 1], pz
            oz -= subtree_com[root, 2]
            wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
            vxw = cvel[b, 3] + wy * oz - wz * oy
            vyw = cvel[b, 4] + wz * ox - wx * oz
            vx = vxw * hx + vyw * hy
            vy = vxw * lx + vyw * ly
            speed = max(abs(vx), vxlow)
            kappa = (qvel[spin[i]] * rl - vx) / speed
            alpha = vy / speed
            fx, fy, my = mf(kappa, alpha, math.asin(yz), fz, vx, mirrored[i])
            out[i, 0], out[i, 1], out[i, 2] = cx, cy, cz
            out[i, 3], out[i, 4], out[i, 5] = fx * hx + fy * lx, fx * hy + fy * ly, 0.0
            out[i, 6], out[i, 7], out[i, 8] = my * lx, my * ly, 0.0

    return wrenches


def compile_xfrc(car: Car, wrenches):
    """``tires(xpos, xmat, cvel, subtree_com, qvel, mocap_pos, xipos, xfrc_applied)``: the
    wrenches written as the wheels' ``xfrc_applied`` (force at the CoM)."""
    wheels = tuple(int(b) for b in car.wheels)

    @numba.njit
    def tires(xpos, xmat, cvel, subtree_com, qvel, mocap_pos, xipos, xfrc):
        w = np.empty((4, 9))
        wrenches(xpos, xmat, cvel, subtree_com, qvel, mocap_pos, w)
        for i in range(4):
            b = wheels[i]
            ax, ay, az = w[i, 0] - xipos[b, 0], w[i, 1] - xipos[b, 1], w[i, 2] - xipos[b, 2]
            fx, fy, fz = w[i, 3], w[i, 4], w[i, 5]
            xfrc[b, 0], xfrc[b, 1], xfrc[b, 2] = fx, fy, fz
            xfrc[b, 3] = ay * fz - az * fy + w[i, 6]
            xfrc[b, 4] = az * fx - ax * fz + w[i, 7]
            xfrc[b, 5] = ax * fy - ay * fx + w[i, 8]

    return tires


def relative_difference(got, want, what: str, of: str) -> float:
    """The largest difference of ``got`` from ``want`` relative to ``want``'s largest entry,
    asserted below ``TOLERANCE`` (and ``want`` asserted to hold real tire forces)."""
    scale = np.max(np.abs(want))
    assert scale > 100.0, "the check state has no tire forces"
    worst = float(np.max(np.abs(got - want)) / scale)
    assert worst <= TOLERANCE, f"{what} differ from {of} by {worst:.3g}"
    return worst


def check_njit(car: Car, c, tires) -> float:
    """Option 4's ``xfrc_applied`` against option 2's (numpy inputs, ``MagicFormula``) on the
    start state: the largest difference relative to the largest entry (asserted below
    ``TOLERANCE``; the two compute the tire kinematics independently)."""
    d, w = car.data, car.wheels
    car.restore()
    x_dir, y_dir, contact, gamma, fz, vx, vy, omega, re = tire_inputs(car)
    kappa, alpha = kinematic_slips(c, vx, vy, omega, re)
    mf = MagicFormula(c, ["right" if r else "left" for r in car.mirrored])
    apply_xfrc(car, x_dir, y_dir, contact, *mf.forces(kappa, alpha, gamma, fz, vx))
    from_numpy = d.xfrc_applied[w].copy()
    d.xfrc_applied[:] = 0.0
    tires(d.xpos, d.xmat, d.cvel, d.subtree_com, d.qvel, d.mocap_pos, d.xipos, d.xfrc_applied)
    from_njit = d.xfrc_applied[w].copy()
    car.restore()
    return relative_difference(from_njit, from_numpy, "option 4's wrenches", "option 2's")


def option_njit(car: Car, tires):
    m, d = car.model, car.data

    def step():
        car.follow_pads()
        mujoco.mj_step1(m, d)
        tires(d.xpos, d.xmat, d.cvel, d.subtree_com, d.qvel, d.mocap_pos, d.xipos, d.xfrc_applied)
        mujoco.mj_step2(m, d)

    return step


# --- 5. numba @cfunc as MuJoCo's passive-force callback -------------------------------------


def compile_passive(car: Car, wrenches):
    """The cfunc ``passive(m, d)`` for ``car.data`` only: the tire wrenches projected through
    the wheels' Jacobians (from ``cdof``) and added to ``qfrc_passive``."""
    m, d = car.model, car.data
    nv, nbody = m.nv, m.nbody

    def field(array):  # (address, shape) of a numpy view into the MjData's buffer
        assert array.dtype == np.float64 and array.flags.c_contiguous
        return array.ctypes.data, array.shape

    XPOS, XMAT, CVEL, COM = field(d.xpos), field(d.xmat), field(d.cvel), field(d.subtree_com)
    QVEL, MOCAP, CDOF = field(d.qvel), field(d.mocap_pos), field(d.cdof)
    QFRC = field(d.qfrc_passive)
    assert CDOF[1] == (nv, 6) and XPOS[1] == (nbody, 3)
    DATA = d._address
    chains = dof_chains(
        car.model, [int(b) for b in car.wheels]
    )  # a global array: numba freezes it as a constant
    roots = tuple(int(m.body_rootid[b]) for b in car.wheels)

    @numba.njit(inline="always")
    def view(f):  # the numpy view of field f = (address, shape), from the baked address
        return numba.carray(double_pointer(f[0]), f[1])

    @numba.cfunc("void(voidptr, voidptr)")
    def passive(model_ptr, data_ptr):
        if address_of(data_ptr) != DATA:
            return
        cdof, qfrc, com = view(CDOF), view(QFRC), view(COM)
        w = np.empty((4, 9))
        wrenches(view(XPOS), view(XMAT), view(CVEL), com, view(QVEL), view(MOCAP), w)
        for i in range(4):
            root = roots[i]
            ax, ay, az = w[i, 0] - com[root, 0], w[i, 1] - com[root, 1], w[i, 2] - com[root, 2]
            fx, fy, fz = w[i, 3], w[i, 4], w[i, 5]
            tx = ay * fz - az * fy + w[i, 6]
            ty = az * fx - ax * fz + w[i, 7]
            tz = ax * fy - ay * fx + w[i, 8]
            for j in chains[i]:
                if j < 0:
                    break
                qfrc[j] += (
                    cdof[j, 0] * tx + cdof[j, 1] * ty + cdof[j, 2] * tz
                    + cdof[j, 3] * fx + cdof[j, 4] * fy + cdof[j, 5] * fz
                )  # fmt: skip

    return passive


def check_passive(car: Car, tires, passive) -> float:
    """Option 5's generalised tire force against option 4's ``xfrc_applied`` (through
    ``mj_applyFT`` at each wheel's CoM) on the start state: the largest
    difference relative to the largest force (asserted below ``TOLERANCE``)."""
    m, d = car.model, car.data
    car.restore()
    base = d.qfrc_passive.copy()
    mujoco.set_mjcb_passive(passive.ctypes)
    try:
        mujoco.mj_forward(m, d)
    finally:
        mujoco.set_mjcb_passive(None)
    from_callback = d.qfrc_passive - base
    car.restore()
    tires(d.xpos, d.xmat, d.cvel, d.subtree_com, d.qvel, d.mocap_pos, d.xipos, d.xfrc_applied)
    from_xfrc = np.zeros(m.nv)
    for b in car.wheels:
        wrench = d.xfrc_applied[b]
        mujoco.mj_applyFT(m, d, wrench[:3], wrench[3:], d.xipos[b], b, from_xfrc)
    car.restore()
    return relative_difference(from_callback, from_xfrc, "the callback's forces", "option 4's")


def option_callback(car: Car):
    """The bare step: the callback, installed around the timing, does the tires."""
    return option_bare(car)


def kernel_alone(car: Car, wrenches):
    """The callback's arithmetic without MuJoCo: µs per evaluation of the four tires'
    wrenches, ``STEPS`` of them in one njit loop on the start state (resolves what the
    difference of two noisy step timings cannot)."""
    d = car.data

    @numba.njit
    def repeat(n, xpos, xmat, cvel, subtree_com, qvel, mocap_pos):
        w = np.empty((4, 9))
        total = 0.0
        for _ in range(n):
            wrenches(xpos, xmat, cvel, subtree_com, qvel, mocap_pos, w)
            total += w[0, 3]
        return total

    def measure():
        car.restore()
        args = (d.xpos, d.xmat, d.cvel, d.subtree_com, d.qvel, d.mocap_pos)
        start = time.perf_counter()
        repeat(STEPS, *args)
        return (time.perf_counter() - start) / STEPS * 1e6

    return measure


# --- the run ---------------------------------------------------------------------------------


def main() -> None:
    car = build_car()
    c = load_tire(TIRE)
    mf = compile_formula(c)
    formula_error = check_formula(c, mf)
    wrenches = compile_wrenches(car, c, mf)
    tires = compile_xfrc(car, wrenches)
    passive = compile_passive(car, wrenches)
    car.frictionless(True)
    njit_error = check_njit(car, c, tires)
    callback_error = check_passive(car, tires, passive)

    def on(frictionless: bool, step, callback=None):
        def measure():
            car.frictionless(frictionless)
            mujoco.set_mjcb_passive(callback)
            try:
                return timed(car, step)
            finally:
                mujoco.set_mjcb_passive(None)

        return measure

    cases = {
        "1a bare mj_step, car as built (reference)": on(False, option_bare(car)),
        "1b bare mj_step, frictionless tire contact": on(True, option_bare(car)),
        "1c mj_step1 + mj_step2, frictionless": on(True, option_split(car)),
        "2  numpy MagicFormula, 4 tires vectorised": on(True, option_numpy(car, c)),
        "3  forces_reference per tire (Python)": on(True, option_scalar(car, c)),
        "4  numba @njit called between steps": on(True, option_njit(car, tires)),
        "5  numba @cfunc as mjcb_passive": on(True, option_callback(car), passive.ctypes),
        "5k its four-tire wrench kernel alone": kernel_alone(car, wrenches),
    }
    for measure in cases.values():  # warm up (and compile) outside the timing
        measure()
    best = dict.fromkeys(cases, math.inf)
    for _ in range(REPEATS):
        for label, measure in cases.items():
            best[label] = min(best[label], measure())
    car.frictionless(False)

    reference = best["1a bare mj_step, car as built (reference)"]
    base = best["1b bare mj_step, frictionless tire contact"]
    print(f"{SCENARIO}, road mode, {STEPS} steps, best of {REPEATS}; tire cost = row - 1b")
    print("(1a: the issue's reference; every row also moves the four pads under the wheels)")
    print(f"{'option':46s} {'µs/step':>9s} {'/1a':>6s} {'tire µs':>8s} {'tire/1a':>8s}")
    for label, us in best.items():
        row = f"{label:46s} {us:9.1f} {us / reference:6.2f}"
        if label.startswith("5k"):
            row += f" {us:8.1f} {us / reference:8.1%}"
        elif label[0] in "2345":
            row += f" {us - base:8.1f} {(us - base) / reference:8.1%}"
        print(row)
    print(f"numba port vs forces_reference: max relative difference {formula_error:.1e}")
    print(f"option 4 vs option 2 (xfrc_applied): max relative difference {njit_error:.1e}")
    print(
        f"option 5 vs option 4 (generalised forces): max relative difference {callback_error:.1e}"
    )


if __name__ == "__main__":
    main()
