"""The Magic Formula tire as the multibody car's force element, on the rig and the road: the four
tires' vertical force, and their longitudinal and lateral forces and rolling resistance moments,
computed inside ``mj_step`` by a compiled passive-force callback (numba ``cfunc`` installed with
``mujoco.set_mjcb_passive``).

Selected by ``[multibody.tire] model`` (``TIRE_MODELS``): ``"contact"`` (the default, also when
the key is missing) is the tire-pad contact of ``cosim.vehicle.tire`` with MuJoCo's Coulomb
friction; ``"magic_formula"`` with ``property_file`` (a set in ``models/params/`` by name, or a
``.toml``/``.tir`` path relative to the parameter file) is this element alone: the assembly
generates no tire-pad contact under it (``cosim.vehicle.magic_formula`` states the formula's
equations, axes and signs). On the rig the pads hold still horizontally and the wheels are
chocked, so the tires' relaxed slips are their carcass deflections of a standing car.

The road under each tire is ``road`` (columns ``ROAD``), written by the rig side before each
physics step (``cosim.vehicle.rig``): its height ``h`` (m, world z of the surface), vertical
rate (m/s: a rig pad's prescribed motion) and slope ``dh/dx`` along world x (a road's, so that
``dh/dt = rate + slope * x'`` with ``x'`` the wheel centre's world-x velocity).

Per tire, from the ``MjData`` of the step's velocity stage (ISO W axes at the contact, normal
``n`` = world z: a sloped road's tilt is not taken into the axes):

- ``y_w`` the spin axis (column 1 of the wheel body's ``xmat``), ``x_W = unit(y_w x n)``,
  ``y_W = n x x_W``; inclination ``gamma = asin(y_w . n)``;
- loaded radius ``Rl = (p_z - h) / r_z`` along the wheel plane's downward radius
  ``r = unit(n - (y_w.n) y_w)`` from the wheel centre ``p`` to the road, contact point
  ``q = p - Rl r``; deflection ``delta = R0 - Rl`` (``R0`` the car's free tire radius) and its
  rate relative to the road, ``delta' = (dh/dt - p_z') / r_z`` (``r`` held);
- vertical force ``Fz = max(k delta + k2 delta^2 + c delta', 0)`` for ``delta > 0``, else 0
  (``vertical_force``: lift-off at zero load, the damper never pulls the tire down), with the
  vertical rate ``k`` (``tire_rate_<axle>``), the progressive rate ``k2``
  (``[multibody.tire] progressive_rate``, N/m^2, default 0) and the damping ``c``
  (``[multibody.tire] damping``), along world z at ``q``;
- the wheel-centre velocity (from ``cvel``) along ``x_W``, ``y_W``: ``Vx``, ``Vy``; spin
  ``Omega`` the wheel's absolute angular velocity (``cvel``) along ``y_w``: the spin joint's
  rate plus its carrier's rotation about the axis (the upright pitching with the suspension
  and the body), so that ``V_sx = Omega Re - Vx`` is the contact point's slip velocity also for
  a braked, standing wheel; rolling radius ``Re = Rl``;
- the slips the formula takes are the relaxed ones (``magic_formula.SlipRelaxation``'s law),
  state of this element: ``relax`` steps them once per physics step, between steps, with the
  inputs the callback held at the last forward pass (zero-order hold over the step). The
  callback itself never changes state: ``mj_forward`` and RK4's stages call it too (with RK4
  the held inputs are those of its last stage); after each step they are held within
  ``magic_formula.slip_bounds`` (the carcass's deflection limit; ``HELD``'s ``bound_kappa``,
  ``bound_alpha``, from ``compile_slip_limits``);
- low-speed damping: at standstill the relaxation law is an undamped spring
  (``sigma_alpha d(alpha)/dt = Vy``: ``alpha = y / sigma_alpha``, a lateral rate
  ``|C_Falpha| / sigma_alpha`` per tire, and likewise longitudinally), so below ``VXLOW`` the
  formula takes, as PAC2002-type transient models do, the relaxed slips plus a term in the
  slip velocity: ``kappa' + k_Vlow V_sx / K_xkappa`` and ``alpha' + k_Vlow Vy / |C_Falpha|``
  (``V_sx = Omega Re - Vx``; ``K_xkappa``, ``C_Falpha`` the slip stiffnesses at zero slip,
  ``compile_stiffnesses``), at small slip a viscous force of ``k_Vlow`` (N s/m) against the
  slip velocity, faded out as ``k_Vlow = k_Vlow0 (1 + cos(pi |Vx| / VXLOW)) / 2`` with
  ``k_Vlow0`` = ``[multibody.tire] low_speed_damping`` (default 0). The relaxed slips
  themselves (the element's state) are stepped without it;
- the road's force ``Fx x_W + Fy y_W + Fz n`` at ``q`` and ``My y_W``, added to
  ``qfrc_passive`` through the wheel's Jacobian transpose (from ``cdof`` along its dof chain, as
  ``mj_jac``). ``horizontal`` (0 or 1) switches the formula's part off and on: the plant
  settles the car before t = 0 on the vertical force alone, so that the run starts, relaxed
  slips zero, from a state in which the tires carry no horizontal force.

``vertical_reference`` computes the deflections and vertical forces plainly from MuJoCo's own
functions (the callback is the fast path; the tests and ``measure_reference`` hold it to them).

The callback reaches the ``MjData`` arrays at addresses baked in when it is compiled (the numpy
views of one ``MjData`` never move); it is registered with ``cosim.vehicle.passive_callbacks``,
whose one process-wide MuJoCo callback calls it for that ``MjData`` only, as long as the element
lives: several such cars step at once on several threads, each with its own tires (a lockstep
batch steps MjData of its own, which get no tire forces: the plant refuses it).
"""

from __future__ import annotations

import math
from collections import namedtuple
from pathlib import Path

import mujoco
import numba
import numpy as np

from cosim.errors import InputError
from cosim.vehicle import passive_callbacks
from cosim.vehicle.magic_formula import SIGMA_MIN, TireCoefficients, load_tire
from cosim.vehicle.passive_callbacks import double_pointer

TIRE_MODELS = ("contact", "magic_formula")
#: the optional keys of ``[multibody.tire]`` of the tire model: its choice and the Magic Formula
#: element's own parameters
MODEL_KEYS = ("model", "property_file", "progressive_rate", "low_speed_damping")

#: columns of ``MagicFormulaTires.held``: what the last callback call computed per tire
HELD = (
    *("v_slip_x", "v_slip_y", "speed", "sigma_kappa", "sigma_alpha"),
    *("fz", "fx", "fy", "my", "deflection", "bound_kappa", "bound_alpha"),
)
_VSX, _VSY, _SPEED, _SK, _SA, _FZ, _FX, _FY, _MY, _DELTA, _BK, _BA = range(len(HELD))
#: columns of ``MagicFormulaTires.road``: the road under each tire (module docstring)
ROAD = ("height", "rate", "slope")


def tire_model(params) -> str:
    """``[multibody.tire] model`` of ``params`` (``"contact"`` when missing), validated."""
    table = params.tables["multibody"]["tire"]
    model = table.get("model", "contact")
    if model not in TIRE_MODELS:
        raise InputError(
            params.path,
            "multibody.tire.model",
            f"{model!r}: must be one of {', '.join(map(repr, TIRE_MODELS))}",
        )
    for key in MODEL_KEYS[1:]:
        if model == "contact" and key in table:
            raise InputError(
                params.path, f"multibody.tire.{key}", 'only with model = "magic_formula"'
            )
    return model


def property_file(params) -> TireCoefficients:
    """The Magic Formula coefficients ``[multibody.tire] property_file`` names: a set in
    ``models/params/`` by name, or a path (relative to the parameter file)."""
    name = params.tables["multibody"]["tire"].get("property_file")
    if not isinstance(name, str) or not name:
        raise InputError(
            params.path, "multibody.tire.property_file", 'required with model = "magic_formula"'
        )
    path = Path(name)
    if path.suffix and not path.is_absolute() and params.path is not None:
        path = Path(params.path).parent / path
    return load_tire(path)


def element_parameter(params, key: str) -> float:
    """``[multibody.tire] <key>`` of the Magic Formula element (``progressive_rate`` N/m^2,
    ``low_speed_damping`` N s/m; 0 when missing): a finite number >= 0."""
    value = params.tables["multibody"]["tire"].get(key, 0.0)
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if not number or not 0.0 <= value < math.inf:
        raise InputError(
            params.path, f"multibody.tire.{key}", f"must be a finite number >= 0, got {value!r}"
        )
    return float(value)


@numba.njit
def vertical_force(delta, delta_dot, rate, progressive_rate, damping):
    """The vertical force (N) at deflection ``delta`` (m) and deflection rate relative to the
    road ``delta_dot`` (m/s): ``max(k delta + k2 delta^2 + c delta_dot, 0)`` with the rate
    ``k`` (N/m), progressive rate ``k2`` (N/m^2) and damping ``c`` (N s/m); 0 off the ground
    (``delta <= 0``)."""
    if delta <= 0.0:
        return 0.0
    return max(rate * delta + progressive_rate * delta * delta + damping * delta_dot, 0.0)


# --- the compiled parts --------------------------------------------------------------------


def compile_formula(c: TireCoefficients):
    """``mf(kappa, alpha, gamma, fz, vx, mirrored) -> (Fx, Fy, My)``: the equations of
    ``magic_formula.forces_reference`` line for line (the tests hold it to them), the
    coefficients frozen into the machine code."""
    p = namedtuple("Coefficients", c.values)(**c.values)

    @numba.njit(inline="always")
    def angle(b, cc, e, x):
        return cc * math.atan(b * x - e * (b * x - math.atan(b * x)))

    @numba.njit
    def mf(kappa, alpha, gamma, fz, vx, mirrored):
        if fz <= 0:
            return 0.0, 0.0, 0.0
        s = -1.0 if mirrored else 1.0
        alpha, gamma = s * alpha, s * gamma
        fz0 = p.FNOMIN * p.LFZO
        dfz = (fz - fz0) / fz0

        gx = gamma * p.LGAX
        kx = kappa + (p.PHX1 + p.PHX2 * dfz) * p.LHX
        cx = p.PCX1 * p.LCX
        mux = (p.PDX1 + p.PDX2 * dfz) * (1 - p.PDX3 * gx**2) * p.LMUX
        dx = mux * fz
        sgn_kx = float((kx > 0) - (kx < 0))
        ex = (p.PEX1 + p.PEX2 * dfz + p.PEX3 * dfz**2) * (1 - p.PEX4 * sgn_kx)
        ex = min(ex * p.LEX, 1.0)
        kxk = fz * (p.PKX1 + p.PKX2 * dfz) * math.exp(p.PKX3 * dfz) * p.LKX
        bx = kxk / (cx * dx)
        svx = fz * (p.PVX1 + p.PVX2 * dfz) * p.LVX * p.LMUX
        fx0 = dx * math.sin(angle(bx, cx, ex, kx)) + svx

        gy = gamma * p.LGAY
        ay = alpha + (p.PHY1 + p.PHY2 * dfz) * p.LHY + p.PHY3 * gy
        cy = p.PCY1 * p.LCY
        muy = (p.PDY1 + p.PDY2 * dfz) * (1 - p.PDY3 * gy**2) * p.LMUY
        dy = muy * fz
        sgn_ay = float((ay > 0) - (ay < 0))
        ey = (p.PEY1 + p.PEY2 * dfz) * (1 - (p.PEY3 + p.PEY4 * gy) * sgn_ay)
        ey = min(ey * p.LEY, 1.0)
        kya = p.PKY1 * fz0 * math.sin(2 * math.atan(fz / (p.PKY2 * fz0)))
        kya = kya * (1 - p.PKY3 * abs(gy)) * p.LKY
        by = kya / (cy * dy)
        svy = fz * ((p.PVY1 + p.PVY2 * dfz) * p.LVY + (p.PVY3 + p.PVY4 * dfz) * gy) * p.LMUY
        fy0 = dy * math.sin(angle(by, cy, ey, ay)) + svy

        bxa = p.RBX1 * math.cos(math.atan(p.RBX2 * kappa)) * p.LXAL
        exa = min(p.REX1 + p.REX2 * dfz, 1.0)
        gxa = math.cos(angle(bxa, p.RCX1, exa, alpha + p.RHX1))
        gxa /= math.cos(angle(bxa, p.RCX1, exa, p.RHX1))
        fx = gxa * fx0

        shyk = p.RHY1 + p.RHY2 * dfz
        byk = p.RBY1 * math.cos(math.atan(p.RBY2 * (alpha - p.RBY3))) * p.LYKA
        eyk = min(p.REY1 + p.REY2 * dfz, 1.0)
        gyk = math.cos(angle(byk, p.RCY1, eyk, kappa + shyk))
        gyk /= math.cos(angle(byk, p.RCY1, eyk, shyk))
        dvyk = muy * fz * (p.RVY1 + p.RVY2 * dfz + p.RVY3 * gamma)
        dvyk *= math.cos(math.atan(p.RVY4 * alpha))
        svyk = dvyk * math.sin(p.RVY5 * math.atan(p.RVY6 * kappa)) * p.LVYKA
        fy = s * (gyk * fy0 + svyk)

        v = vx / p.LONGVL
        q = p.QSY1 + p.QSY2 * fx / p.FNOMIN + p.QSY3 * abs(v) + p.QSY4 * v**4
        direction = min(max(vx / p.VXLOW, -1.0), 1.0)
        my = -p.UNLOADED_RADIUS * fz * q * p.LMY * direction
        return fx, fy, my

    return mf


def compile_lengths(c: TireCoefficients):
    """``lengths(fz, gamma) -> (sigma_kappa, sigma_alpha)``: ``magic_formula.relaxation_lengths``
    for one tire."""
    p = namedtuple("Coefficients", c.values)(**c.values)

    @numba.njit
    def lengths(fz, gamma):
        fz = max(fz, 0.0)
        fz0 = p.FNOMIN * p.LFZO
        dfz = (fz - fz0) / fz0
        r0 = p.UNLOADED_RADIUS
        sk = fz * (p.PTX1 + p.PTX2 * dfz) * math.exp(-p.PTX3 * dfz) * r0 / p.FNOMIN * p.LSGKP
        sa = p.PTY1 * math.sin(2 * math.atan(fz / (p.PTY2 * fz0)))
        sa *= (1 - p.PKY3 * abs(gamma * p.LGAY)) * r0 * p.LFZO * p.LSGAL
        return max(sk, SIGMA_MIN), max(sa, SIGMA_MIN)

    return lengths


def compile_stiffnesses(c: TireCoefficients):
    """``stiffnesses(fz, gamma) -> (K_xkappa, |C_Falpha|)``: the formula's slip stiffnesses at
    zero slip (N per unit slip, N/rad; ``kxk`` and ``kya`` of ``compile_formula``), > 0 where
    ``fz > 0``."""
    p = namedtuple("Coefficients", c.values)(**c.values)

    @numba.njit
    def stiffnesses(fz, gamma):
        fz0 = p.FNOMIN * p.LFZO
        dfz = (fz - fz0) / fz0
        kxk = fz * (p.PKX1 + p.PKX2 * dfz) * math.exp(p.PKX3 * dfz) * p.LKX
        kya = p.PKY1 * fz0 * math.sin(2 * math.atan(fz / (p.PKY2 * fz0)))
        kya = kya * (1 - p.PKY3 * abs(gamma * p.LGAY)) * p.LKY
        return abs(kxk), abs(kya)

    return stiffnesses


def compile_slip_limits(c: TireCoefficients):
    """``slip_limits(fz, gamma) -> (D_x/K_xkappa, D_y/|C_Falpha|)``: ``magic_formula.slip_limits``
    for one tire, the stiffnesses ``compile_stiffnesses``'."""
    p = namedtuple("Coefficients", c.values)(**c.values)
    stiffnesses = compile_stiffnesses(c)

    @numba.njit
    def slip_limits(fz, gamma):
        if fz <= 0.0:
            return 0.0, 0.0
        fz0 = p.FNOMIN * p.LFZO
        dfz = (fz - fz0) / fz0
        mux = (p.PDX1 + p.PDX2 * dfz) * (1 - p.PDX3 * (gamma * p.LGAX) ** 2) * p.LMUX
        muy = (p.PDY1 + p.PDY2 * dfz) * (1 - p.PDY3 * (gamma * p.LGAY) ** 2) * p.LMUY
        k_kappa, c_alpha = stiffnesses(fz, gamma)
        return abs(mux) * fz / k_kappa, abs(muy) * fz / c_alpha

    return slip_limits


@numba.njit
def _relax_one(state, v_slip, speed, sigma, dt):
    a = speed * dt / sigma
    phi = -math.expm1(-a) / a if a > 1e-8 else 1.0 - 0.5 * a
    return math.exp(-a) * state + phi * (dt / sigma) * v_slip


@numba.njit
def relax(slips, held, dt):
    """One step ``dt`` of the relaxed slips ``slips`` (tires x (kappa, alpha)) with the inputs
    ``held`` (``HELD`` columns), ``magic_formula.relax`` per tire, held within the bounds
    (``magic_formula.slip_bounds``); 0 off the ground."""
    for i in range(slips.shape[0]):
        if held[i, _FZ] <= 0.0:
            slips[i, 0] = slips[i, 1] = 0.0
            continue
        speed = held[i, _SPEED]
        kappa = _relax_one(slips[i, 0], held[i, _VSX], speed, held[i, _SK], dt)
        alpha = _relax_one(slips[i, 1], held[i, _VSY], speed, held[i, _SA], dt)
        slips[i, 0] = min(max(kappa, -held[i, _BK]), held[i, _BK])
        slips[i, 1] = min(max(alpha, -held[i, _BA]), held[i, _BA])


def dof_chains(model: mujoco.MjModel, wheels: list[int]) -> np.ndarray:
    """Per wheel the dofs that move it (``mj_jac``'s walk up ``dof_parentid``), -1 padded."""
    chains = []
    for body in wheels:
        while body and not model.body_dofnum[body]:
            body = int(model.body_parentid[body])
        chain, j = [], int(model.body_dofadr[body] + model.body_dofnum[body] - 1)
        while j >= 0:
            chain.append(j)
            j = int(model.dof_parentid[j])
        chains.append(chain)
    out = np.full((len(chains), max(map(len, chains))), -1, dtype=np.int64)
    for i, chain in enumerate(chains):
        out[i, : len(chain)] = chain
    return out


class MagicFormulaTires:
    """The four tires' force element on ``data`` (module docstring). ``wheels`` and ``right``
    (right-hand tire) per tire; ``radius`` R0 (m), ``rates`` k (N/m) per tire,
    ``progressive_rate`` k2 (N/m^2) and ``damping`` c (N s/m) of the vertical force;
    ``low_speed_damping`` k_Vlow0 (N s/m) of the horizontal forces below ``VXLOW``."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        c: TireCoefficients,
        *,
        wheels: list[int],
        right: list[bool],
        radius: float,
        rates: list[float],
        progressive_rate: float,
        damping: float,
        low_speed_damping: float,
    ):
        self.coefficients, self.data = c, data
        self.wheels, self.radius = list(wheels), float(radius)
        self.vertical = (tuple(float(k) for k in rates), float(progressive_rate), float(damping))
        self.low_speed_damping = float(low_speed_damping)
        n = len(wheels)
        #: the relaxed slips (kappa, alpha) per tire: the element's state
        self.slips = np.zeros((n, 2))
        #: per tire what the last callback call computed (columns ``HELD``)
        self.held = np.zeros((n, len(HELD)))
        #: per tire the road under it (columns ``ROAD``), written by the rig side
        self.road = np.zeros((n, len(ROAD)))
        #: 1.0: the formula's Fx, Fy, My act; 0.0: the vertical force alone (settling)
        self.horizontal = np.ones(1)
        self._valid = False  # held is of this run's last forward pass
        mirrored = tuple(bool(r) != (c.side == "right") for r in right)  # the set's other side
        self._callback = _compile_callback(
            model, data, compile_formula(c), compile_lengths(c), compile_stiffnesses(c),
            compile_slip_limits(c), self, wheels=tuple(wheels), mirrored=mirrored,
        )  # fmt: skip
        passive_callbacks.register(self, data, self._callback.address)

    def reset(self) -> None:
        """No deflection, the road level at 0: the start of a run."""
        self.slips[:] = 0.0
        self.road[:] = 0.0
        self._valid = False

    def before_step(self, dt: float) -> None:
        """Called once before each physics step: steps the relaxed slips over the previous step
        ``dt`` (s), with the inputs of its forward pass."""
        if self._valid:
            relax(self.slips, self.held, dt)
        self._valid = True

    def vertical_reference(self, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
        """Per tire the deflection (m) and vertical force (N) at the state of ``data`` (its
        kinematics and ``cvel`` computed), plainly: the module docstring's formulas with
        ``mj_objectVelocity`` for the wheel centre's velocity."""
        rates, k2, damping = self.vertical
        deflection, force = np.zeros(len(self.wheels)), np.zeros(len(self.wheels))
        velocity = np.zeros(6)  # (angular, linear) at the wheel centre, world axes
        for i, body in enumerate(self.wheels):
            spin_axis = self.data.xmat[body].reshape(3, 3)[:, 1]
            down = np.array([0.0, 0.0, 1.0]) - spin_axis[2] * spin_axis
            down /= np.linalg.norm(down)
            height, rate, slope = self.road[i]
            loaded_radius = (self.data.xpos[body, 2] - height) / down[2]
            mujoco.mj_objectVelocity(model, self.data, mujoco.mjtObj.mjOBJ_XBODY, body, velocity, 0)
            road_rate = rate + slope * velocity[3]
            deflection[i] = self.radius - loaded_radius
            deflection_rate = (road_rate - velocity[5]) / down[2]
            force[i] = vertical_force(deflection[i], deflection_rate, rates[i], k2, damping)
        return deflection, force


def _compile_callback(
    model, data, mf, lengths, stiffnesses, slip_limits, tires, *, wheels, mirrored
):
    """The cfunc ``passive(m, d)`` on ``data``'s arrays (module docstring; ``passive_callbacks``
    calls it for ``data`` only), with the arrays and parameters of ``tires``."""

    def field(array):  # (address, shape) of a float64 array that does not move
        assert array.dtype == np.float64 and array.flags.c_contiguous
        return array.ctypes.data, array.shape

    XPOS, XMAT, CVEL, COM = (
        field(data.xpos),
        field(data.xmat),
        field(data.cvel),
        field(data.subtree_com),
    )
    CDOF, QFRC = field(data.cdof), field(data.qfrc_passive)
    SLIPS, HELD_, ROAD_ = field(tires.slips), field(tires.held), field(tires.road)
    SWITCH = field(tires.horizontal)
    radius = tires.radius
    rates, k2, damping = tires.vertical
    k_vlow, v_low = tires.low_speed_damping, tires.coefficients.values["VXLOW"]
    chains = dof_chains(model, list(wheels))  # a global array: numba freezes it
    roots = tuple(int(model.body_rootid[b]) for b in wheels)
    n = len(wheels)

    @numba.njit(inline="always")
    def view(f):
        return numba.carray(double_pointer(f[0]), f[1])

    @numba.cfunc("void(voidptr, voidptr)")
    def passive(model_ptr, data_ptr):
        xpos, xmat, cvel, com = view(XPOS), view(XMAT), view(CVEL), view(COM)
        cdof, qfrc = view(CDOF), view(QFRC)
        state, out, road, switch = view(SLIPS), view(HELD_), view(ROAD_), view(SWITCH)
        horizontal = switch[0]
        for i in range(n):
            b = wheels[i]
            px, py, pz = xpos[b, 0], xpos[b, 1], xpos[b, 2]
            yx, yy, yz = xmat[b, 1], xmat[b, 4], xmat[b, 7]  # spin axis: column 1
            hx, hy = yy, -yx  # x_W = unit(y_w x z), y_W = z x x_W
            h = math.sqrt(hx * hx + hy * hy)
            hx, hy = hx / h, hy / h
            lx, ly = -hy, hx
            rx, ry, rz = -yz * yx, -yz * yy, 1.0 - yz * yz  # downward radius, unnormalised
            rn = math.sqrt(rx * rx + ry * ry + rz * rz)
            rx, ry, rz = rx / rn, ry / rn, rz / rn
            rl = (pz - road[i, 0]) / rz
            cx, cy, cz = px - rl * rx, py - rl * ry, pz - rl * rz
            gamma = math.asin(yz)
            root = roots[i]
            ox, oy, oz = px - com[root, 0], py - com[root, 1], pz - com[root, 2]
            wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
            vxw = cvel[b, 3] + wy * oz - wz * oy
            vyw = cvel[b, 4] + wz * ox - wx * oz
            vzw = cvel[b, 5] + wx * oy - wy * ox
            delta = radius - rl
            delta_dot = (road[i, 1] + road[i, 2] * vxw - vzw) / rz
            fz = vertical_force(delta, delta_dot, rates[i], k2, damping)
            vx = vxw * hx + vyw * hy
            vy = vxw * lx + vyw * ly
            sigma_k, sigma_a = lengths(fz, gamma)
            v_sx = (wx * yx + wy * yy + wz * yz) * rl - vx  # Omega: absolute, about y_w
            kappa, alpha = state[i, 0], state[i, 1]
            if abs(vx) < v_low and fz > 0.0:  # the low-speed damping (module docstring)
                fade = k_vlow * 0.5 * (1.0 + math.cos(math.pi * abs(vx) / v_low))
                k_kappa, c_alpha = stiffnesses(fz, gamma)
                kappa += fade * v_sx / k_kappa
                alpha += fade * vy / c_alpha
            fx, fy, my = mf(kappa, alpha, gamma, fz, vx, mirrored[i])
            fx, fy, my = horizontal * fx, horizontal * fy, horizontal * my
            out[i, 0], out[i, 1], out[i, 2] = v_sx, vy, abs(vx)
            out[i, 3], out[i, 4], out[i, 5] = sigma_k, sigma_a, fz
            out[i, 6], out[i, 7], out[i, 8], out[i, 9] = fx, fy, my, delta
            limit_k, limit_a = slip_limits(fz, gamma)
            v_floor = max(abs(vx), v_low)
            out[i, 10] = max(limit_k, abs(v_sx) / v_floor)
            out[i, 11] = max(limit_a, abs(vy) / v_floor)
            # the road's force at c and My about y_W, as a wrench about the root's subtree CoM
            fwx, fwy = fx * hx + fy * lx, fx * hy + fy * ly
            ax, ay, az = cx - com[root, 0], cy - com[root, 1], cz - com[root, 2]
            tx = ay * fz - az * fwy + my * lx
            ty = az * fwx - ax * fz + my * ly
            tz = ax * fwy - ay * fwx
            for j in chains[i]:
                if j < 0:
                    break
                qfrc[j] += (
                    cdof[j, 0] * tx + cdof[j, 1] * ty + cdof[j, 2] * tz
                    + cdof[j, 3] * fwx + cdof[j, 4] * fwy + cdof[j, 5] * fz
                )  # fmt: skip

    return passive
