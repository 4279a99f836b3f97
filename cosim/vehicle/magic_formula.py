"""The Magic Formula tire (PAC2002 subset): longitudinal and lateral force and rolling resistance
moment from the slips, with first-order slip relaxation, for several tires at once.

The formulation is Pacejka's ("Tire and Vehicle Dynamics", 2nd ed., 2006, sec. 4.3.2, the
MF-Tyre 5.2 equations that MSC ADAMS PAC2002 and Chrono's ``ChPac02Tire`` implement), with the
coefficient names of a PAC2002 ``.tir`` property file. The coefficient sets live in TOML files
(``models/params/tire_*.toml``) whose tables are the ``.tir`` sections; ``load_tire`` reads
those or a ``.tir`` file itself.

Frames and signs: ISO, the tire's W axes at the contact point: x along the wheel's heading in
the road plane, y to its left, z up along the road normal. Inputs:

- ``kappa``, longitudinal slip: ``kappa = -(Vx - Omega*Re)/|Vx|`` (``Vx`` the contact centre's
  forward speed, ``Omega`` the spin rate, positive rolling forward, ``Re`` the effective rolling
  radius): positive when driving, -1 for a locked wheel moving forward;
- ``alpha``, lateral slip: ``alpha = tan(slip angle) = Vy/|Vx|`` (``Vy`` the contact centre's
  lateral speed), Pacejka's ``alpha*``; it is the slip angle in radians to second order, and
  positive when the contact moves to the left, so that a car tire's cornering stiffness (PKY1)
  is negative;
- ``gamma``, inclination: positive when the wheel's top leans to the right (rotation about +x);
- ``fz`` normal load (N, > 0 in contact), ``vx`` as above.

Outputs, the road's force and moment on the tire at the contact point in the same axes: ``Fx``
(forward), ``Fy`` (left), ``My`` (about +y; the rolling resistance is negative rolling
forward). All SI.

Equations (``dfz = (Fz - Fz0')/Fz0'``, ``Fz0' = FNOMIN*LFZO``, ``gx = gamma*LGAX``,
``gy = gamma*LGAY``; every ``E`` is capped at 1; ``L*`` are the scaling factors, 1 when a file
has none). The shape: ``MF(B, C, D, E, x) = D*sin(C*atan(B*x - E*(B*x - atan(B*x))))``.

Pure longitudinal slip::

    SHx = (PHX1 + PHX2*dfz)*LHX,   kx = kappa + SHx,   Cx = PCX1*LCX
    mux = (PDX1 + PDX2*dfz)*(1 - PDX3*gx^2)*LMUX,   Dx = mux*Fz
    Ex  = (PEX1 + PEX2*dfz + PEX3*dfz^2)*(1 - PEX4*sgn(kx))*LEX
    Kx  = Fz*(PKX1 + PKX2*dfz)*exp(PKX3*dfz)*LKX,   Bx = Kx/(Cx*Dx)
    SVx = Fz*(PVX1 + PVX2*dfz)*LVX*LMUX
    Fx0 = MF(Bx, Cx, Dx, Ex, kx) + SVx

Pure lateral slip::

    SHy = (PHY1 + PHY2*dfz)*LHY + PHY3*gy,   ay = alpha + SHy,   Cy = PCY1*LCY
    muy = (PDY1 + PDY2*dfz)*(1 - PDY3*gy^2)*LMUY,   Dy = muy*Fz
    Ey  = (PEY1 + PEY2*dfz)*(1 - (PEY3 + PEY4*gy)*sgn(ay))*LEY
    Kya = PKY1*Fz0'*sin(2*atan(Fz/(PKY2*Fz0')))*(1 - PKY3*|gy|)*LKY,   By = Kya/(Cy*Dy)
    SVy = Fz*((PVY1 + PVY2*dfz)*LVY + (PVY3 + PVY4*dfz)*gy)*LMUY
    Fy0 = MF(By, Cy, Dy, Ey, ay) + SVy

Combined slip (weighting functions, ``G(B, C, E, x) = cos(C*atan(B*x - E*(B*x - atan(B*x))))``)::

    Fx  = Fx0 * G(Bxa, RCX1, Exa, alpha + RHX1) / G(Bxa, RCX1, Exa, RHX1)
          Bxa = RBX1*cos(atan(RBX2*kappa))*LXAL,   Exa = REX1 + REX2*dfz
    Fy  = Fy0 * G(Byk, RCY1, Eyk, kappa + SHyk) / G(Byk, RCY1, Eyk, SHyk) + SVyk
          Byk = RBY1*cos(atan(RBY2*(alpha - RBY3)))*LYKA,   Eyk = REY1 + REY2*dfz,
          SHyk = RHY1 + RHY2*dfz,
          SVyk = muy*Fz*(RVY1 + RVY2*dfz + RVY3*gamma)*cos(atan(RVY4*alpha))
                 * sin(RVY5*atan(RVY6*kappa))*LVYKA

Rolling resistance moment (``R0 = UNLOADED_RADIUS``, ``V0 = LONGVL``)::

    My = -R0*Fz*(QSY1 + QSY2*Fx/FNOMIN + QSY3*|Vx/V0| + QSY4*(Vx/V0)^4)*LMY * clip(Vx/VXLOW, -1, 1)

the last factor (not PAC2002's) turns it against the direction of travel and takes it linearly
to zero below ``VXLOW`` (a parked wheel has no rolling resistance, and none to chatter about).

Sides: a set is measured on the side its ``TYRESIDE`` names. A tire on the other side is its
mirror image: evaluated at ``(-alpha, -gamma)`` with ``Fy`` negated (exact, where flipping the
odd coefficients, as ADAMS does, is not).

Relaxation (``SlipRelaxation``): the slips the formula sees are first-order lags of the
kinematic ones, the carcass deflection over the relaxation lengths::

    sigma_kappa = Fz*(PTX1 + PTX2*dfz)*exp(-PTX3*dfz)*R0/FNOMIN*LSGKP
    sigma_alpha = PTY1*sin(2*atan(Fz/(PTY2*Fz0')))*(1 - PKY3*|gy|)*R0*LFZO*LSGAL
    d kappa'/dt = (V_sx - |Vx|*kappa')/sigma_kappa,     V_sx = Omega*Re - Vx
    d alpha'/dt = (V_sy - |Vx|*alpha')/sigma_alpha,     V_sy = Vy

stepped exactly over ``dt`` with the inputs held (zero-order hold), ``a = |Vx|*dt/sigma``::

    s[n+1] = exp(-a)*s[n] + phi(a)*dt/sigma*V_slip,     phi(a) = (1 - exp(-a))/a, phi(0) = 1

The factor on the state, ``exp(-a)``, lies in (0, 1] for every ``a >= 0``: the update decays
for any step, speed and length (explicit Euler, ``1 - a``, diverges for ``a > 2``, i.e. at
light load, where ``sigma_kappa -> 0``), reaches the steady slip ``V_slip/|Vx|`` without
overshoot, and divides by nothing that vanishes: at standstill (``a = 0``) it is the
integrator ``s += dt*V_slip/sigma`` (the deflection of a parked tire). The lengths are floored
at ``SIGMA_MIN``; a tire off the ground (``Fz <= 0``) has no deflection (state 0). Without
relaxation, ``kinematic_slips`` gives the steady slips, with ``|Vx|`` floored at ``VXLOW``.

The state is the carcass's deflection over the relaxation length (``u = sigma*kappa'``, on a
carcass spring ``K/sigma``), and a carcass cannot deflect further than the friction lets it:
once its spring's force ``K*kappa'`` reaches the friction limit ``D`` the patch slides instead.
So after each step the relaxed slips are held within ``slip_limits``' ``D_x/K_xkappa`` and
``D_y/|C_Falpha|`` (``D = mu*Fz`` of the pure-slip formulas, ``K``, ``C`` the slip stiffnesses
at zero slip: 0.045-0.065 and 0.055-0.067 rad for this project's set over 2-7 kN), or within
the steady slip ``|V_slip|/max(|Vx|, VXLOW)`` where that is larger: a sliding tire still
reaches its sliding slip (a locked wheel's -1), and below these limits the relaxation law is
untouched. Without the limit a locked wheel's slip state winds up to the sliding slip, a
deflection ``sigma`` (0.8 m at the nominal load) instead of ``D/C`` (4 cm), which at standstill
(where the state no longer decays) pushes the car backwards with the full sliding force.

At ``Fz <= 0`` every output is 0 (lift-off). Left out: the aligning moment Mz and overturning
moment Mx (the plant applies Fx, Fy at the contact point), turn slip, inflation pressure
(PPX*, PPY*), the effective rolling radius law (BREFF, DREFF, FREFF: the plant gives ``Re``),
the set's own low-speed damping (PTX4, PTY3) and vertical stiffness (``cosim.vehicle.tire_force``
has the car's low-speed damping and its vertical force element), and clipping to the set's
validity ranges (FZMIN..FZMAX, KPUMIN.., ALPMIN.., CAMMIN..).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cosim.errors import InputError
from cosim.paths import params_dir

#: a coefficient every set must give
REQUIRED = None

#: the sections and coefficients the model reads: name -> default (``REQUIRED`` if none)
SCHEMA: dict[str, dict[str, float | str | None]] = {
    "MODEL": {
        "PROPERTY_FILE_FORMAT": REQUIRED,
        "LONGVL": REQUIRED,
        "VXLOW": 1.0,
        "TYRESIDE": "LEFT",
    },
    "DIMENSION": {"UNLOADED_RADIUS": REQUIRED},
    "VERTICAL": {"FNOMIN": REQUIRED},
    "SCALING_COEFFICIENTS": dict.fromkeys(
        (
            "LFZO", "LCX", "LMUX", "LEX", "LKX", "LHX", "LVX", "LGAX", "LCY", "LMUY", "LEY",
            "LKY", "LHY", "LVY", "LGAY", "LXAL", "LYKA", "LVYKA", "LMY", "LSGKP", "LSGAL",
        ),
        1.0,
    ),
    "LONGITUDINAL_COEFFICIENTS": {
        **dict.fromkeys(
            (
                "PCX1", "PDX1", "PDX2", "PEX1", "PEX2", "PEX3", "PEX4", "PKX1", "PKX2", "PKX3",
                "PHX1", "PHX2", "PVX1", "PVX2", "RBX1", "RBX2", "RCX1", "REX1", "REX2", "RHX1",
                "PTX1", "PTX2", "PTX3",
            ),
            REQUIRED,
        ),
        "PDX3": 0.0,
    },
    "LATERAL_COEFFICIENTS": dict.fromkeys(
        (
            "PCY1", "PDY1", "PDY2", "PDY3", "PEY1", "PEY2", "PEY3", "PEY4", "PKY1", "PKY2",
            "PKY3", "PHY1", "PHY2", "PHY3", "PVY1", "PVY2", "PVY3", "PVY4", "RBY1", "RBY2",
            "RBY3", "RCY1", "REY1", "REY2", "RHY1", "RHY2", "RVY1", "RVY2", "RVY3", "RVY4",
            "RVY5", "RVY6", "PTY1", "PTY2",
        ),
        REQUIRED,
    ),
    "ROLLING_COEFFICIENTS": {"QSY1": REQUIRED, "QSY2": REQUIRED, "QSY3": 0.0, "QSY4": 0.0},
}  # fmt: skip

_TEXT_KEYS = ("PROPERTY_FILE_FORMAT", "TYRESIDE")
_FORMATS = ("PAC2002",)
_SI_UNITS = {
    "LENGTH": ("METER",),
    "FORCE": ("NEWTON", "N"),
    "ANGLE": ("RADIAN", "RADIANS", "RAD"),
    "MASS": ("KG",),
    "TIME": ("SECOND", "SEC"),
}

#: floor of the relaxation lengths (m): bounds the standstill integrator gain dt/sigma
SIGMA_MIN = 1e-3


@dataclass(frozen=True)
class TireCoefficients:
    """One coefficient set: ``values`` by PAC2002 name (defaults filled in), the side it was
    measured on (``"left"``/``"right"``) and the file it came from."""

    values: dict[str, float]
    side: str
    file: str

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def replace(self, **changes: float) -> TireCoefficients:
        """A copy with some coefficients changed (for studies and tests)."""
        unknown = sorted(set(changes) - set(self.values))
        if unknown:
            raise KeyError(f"not a coefficient of the model: {', '.join(unknown)}")
        return TireCoefficients({**self.values, **changes}, self.side, self.file)


# --- loading ------------------------------------------------------------------------------


def load_tire(name: str | Path) -> TireCoefficients:
    """A coefficient set from a ``.toml`` or ``.tir`` file, or by name from
    ``models/params/`` (``"tire_235_60r16"``)."""
    path = Path(name)
    if path.suffix == "":
        path = params_dir() / f"{path.name}.toml"
    if not path.is_file():
        raise InputError(path, None, "no such tire property file")
    if path.suffix.lower() == ".tir":
        return coefficients(read_tir(path), path, strict=False)
    try:
        tables = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, None, f"not valid TOML: {err}") from None
    tables.pop("source", None)
    return coefficients(tables, path, strict=True)


def read_tir(path: Path) -> dict[str, dict[str, float | str]]:
    """The ``KEY = value`` lines of a TNO/ADAMS ``.tir`` file by ``[SECTION]``: comment lines
    start with ``$`` or ``!``, a ``$`` or ``!`` outside quotes starts a trailing comment,
    quoted values are strings, the others numbers; lines without ``=`` (tables such as
    ``[SHAPE]``) are skipped."""
    sections: dict[str, dict[str, float | str]] = {}
    current = None
    for number, raw in enumerate(Path(path).read_text().splitlines(), start=1):
        line = _strip_comment(raw).strip()
        if not line:
            continue
        if line.startswith("[") and line.endswith("]"):
            current = sections.setdefault(line[1:-1].strip().upper(), {})
            continue
        if "=" not in line or current is None:
            continue
        key, _, value = (part.strip() for part in line.partition("="))
        key = key.upper()
        if value[:1] in ("'", '"'):
            current[key] = value.strip("'\"")
            continue
        try:
            current[key] = float(value)
        except ValueError:
            raise InputError(path, key, f"line {number}: not a number: {value!r}") from None
    return sections


def _strip_comment(line: str) -> str:
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in ("'", '"'):
            quote = ch
        elif ch in ("$", "!"):
            return line[:i]
    return line


def coefficients(tables: dict[str, dict], file: str | Path, *, strict: bool) -> TireCoefficients:
    """The model's coefficients from ``tables`` (section -> key -> value). Missing required
    keys, non-numbers, a format other than PAC2002 and non-SI units are ``InputError``s;
    ``strict`` (the project's TOML) also rejects sections and keys the model does not read,
    while a ``.tir`` file's other PAC2002 coefficients (aligning, overturning, ...) are
    ignored."""
    tables = {str(k).upper(): v for k, v in tables.items()}
    units = tables.pop("UNITS", {})
    for key, value in units.items():
        allowed = _SI_UNITS.get(key.upper())
        if allowed is not None and str(value).upper() not in allowed:
            raise InputError(file, f"UNITS.{key}", f"{value!r}: only SI units are read")
    if strict:
        for section, table in tables.items():
            if section not in SCHEMA:
                raise InputError(file, section, f"unknown section (known: {', '.join(SCHEMA)})")
            if not isinstance(table, dict):
                raise InputError(file, section, "must be a table")
            for key in table:
                if key not in SCHEMA[section]:
                    raise InputError(file, f"{section}.{key}", "unknown coefficient")
    values: dict[str, float | str] = {}
    for section, keys in SCHEMA.items():
        table = tables.get(section, {})
        for key, default in keys.items():
            value = table.get(key, default)
            if value is REQUIRED:
                raise InputError(file, f"{section}.{key}", "missing required coefficient")
            if key in _TEXT_KEYS:
                values[key] = str(value).upper()
            elif isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(file, f"{section}.{key}", f"not a number: {value!r}")
            else:
                values[key] = float(value)
    if values["PROPERTY_FILE_FORMAT"] not in _FORMATS:
        raise InputError(
            file, "MODEL.PROPERTY_FILE_FORMAT", f"{values['PROPERTY_FILE_FORMAT']!r}: not PAC2002"
        )
    side = values.pop("TYRESIDE").lower()
    if side not in ("left", "right"):
        raise InputError(file, "MODEL.TYRESIDE", f"{side!r}: must be LEFT or RIGHT")
    del values["PROPERTY_FILE_FORMAT"]
    for section, key in (("VERTICAL", "FNOMIN"), ("DIMENSION", "UNLOADED_RADIUS")):
        if values[key] <= 0:
            raise InputError(file, f"{section}.{key}", "must be > 0")
    for key in ("LONGVL", "VXLOW"):
        if values[key] <= 0:
            raise InputError(file, f"MODEL.{key}", "must be > 0")
    return TireCoefficients(values, side, str(file))


# --- the scalar reference ------------------------------------------------------------------


def _sgn(x: float) -> float:
    return float((x > 0) - (x < 0))


def _mf_angle(b: float, c: float, e: float, x: float) -> float:
    return c * math.atan(b * x - e * (b * x - math.atan(b * x)))


def forces_reference(
    c: TireCoefficients,
    kappa: float,
    alpha: float,
    gamma: float,
    fz: float,
    vx: float,
    mirrored: bool = False,
) -> tuple[float, float, float]:
    """``(Fx, Fy, My)`` of one tire, written straight from the module docstring's equations
    (plain floats; the vectorised ``MagicFormula`` is held to it). ``mirrored``: the tire is
    on the side opposite to the set's."""
    kappa, alpha, gamma, fz, vx = (float(v) for v in (kappa, alpha, gamma, fz, vx))
    if fz <= 0:
        return 0.0, 0.0, 0.0
    p = c.values
    s = -1.0 if mirrored else 1.0
    alpha, gamma = s * alpha, s * gamma
    fz0 = p["FNOMIN"] * p["LFZO"]
    dfz = (fz - fz0) / fz0

    # pure longitudinal slip
    gx = gamma * p["LGAX"]
    shx = (p["PHX1"] + p["PHX2"] * dfz) * p["LHX"]
    kx = kappa + shx
    cx = p["PCX1"] * p["LCX"]
    mux = (p["PDX1"] + p["PDX2"] * dfz) * (1 - p["PDX3"] * gx**2) * p["LMUX"]
    dx = mux * fz
    ex = (p["PEX1"] + p["PEX2"] * dfz + p["PEX3"] * dfz**2) * (1 - p["PEX4"] * _sgn(kx))
    ex = min(ex * p["LEX"], 1.0)
    kxk = fz * (p["PKX1"] + p["PKX2"] * dfz) * math.exp(p["PKX3"] * dfz) * p["LKX"]
    bx = kxk / (cx * dx)
    svx = fz * (p["PVX1"] + p["PVX2"] * dfz) * p["LVX"] * p["LMUX"]
    fx0 = dx * math.sin(_mf_angle(bx, cx, ex, kx)) + svx

    # pure lateral slip
    gy = gamma * p["LGAY"]
    shy = (p["PHY1"] + p["PHY2"] * dfz) * p["LHY"] + p["PHY3"] * gy
    ay = alpha + shy
    cy = p["PCY1"] * p["LCY"]
    muy = (p["PDY1"] + p["PDY2"] * dfz) * (1 - p["PDY3"] * gy**2) * p["LMUY"]
    dy = muy * fz
    ey = (p["PEY1"] + p["PEY2"] * dfz) * (1 - (p["PEY3"] + p["PEY4"] * gy) * _sgn(ay))
    ey = min(ey * p["LEY"], 1.0)
    kya = (
        p["PKY1"] * fz0 * math.sin(2 * math.atan(fz / (p["PKY2"] * fz0)))
        * (1 - p["PKY3"] * abs(gy)) * p["LKY"]
    )  # fmt: skip
    by = kya / (cy * dy)
    svy = fz * ((p["PVY1"] + p["PVY2"] * dfz) * p["LVY"] + (p["PVY3"] + p["PVY4"] * dfz) * gy)
    svy *= p["LMUY"]
    fy0 = dy * math.sin(_mf_angle(by, cy, ey, ay)) + svy

    # combined slip
    bxa = p["RBX1"] * math.cos(math.atan(p["RBX2"] * kappa)) * p["LXAL"]
    exa = min(p["REX1"] + p["REX2"] * dfz, 1.0)
    gxa = math.cos(_mf_angle(bxa, p["RCX1"], exa, alpha + p["RHX1"]))
    gxa /= math.cos(_mf_angle(bxa, p["RCX1"], exa, p["RHX1"]))
    fx = gxa * fx0

    shyk = p["RHY1"] + p["RHY2"] * dfz
    byk = p["RBY1"] * math.cos(math.atan(p["RBY2"] * (alpha - p["RBY3"]))) * p["LYKA"]
    eyk = min(p["REY1"] + p["REY2"] * dfz, 1.0)
    gyk = math.cos(_mf_angle(byk, p["RCY1"], eyk, kappa + shyk))
    gyk /= math.cos(_mf_angle(byk, p["RCY1"], eyk, shyk))
    dvyk = muy * fz * (p["RVY1"] + p["RVY2"] * dfz + p["RVY3"] * gamma)
    dvyk *= math.cos(math.atan(p["RVY4"] * alpha))
    svyk = dvyk * math.sin(p["RVY5"] * math.atan(p["RVY6"] * kappa)) * p["LVYKA"]
    fy = s * (gyk * fy0 + svyk)

    # rolling resistance
    v = vx / p["LONGVL"]
    q = p["QSY1"] + p["QSY2"] * fx / p["FNOMIN"] + p["QSY3"] * abs(v) + p["QSY4"] * v**4
    direction = min(max(vx / p["VXLOW"], -1.0), 1.0)
    my = -p["UNLOADED_RADIUS"] * fz * q * p["LMY"] * direction
    return fx, fy, my


# --- the vectorised evaluation -------------------------------------------------------------


def _mf_angles(b, c, e, x):
    """``C*atan(B*x - E*(B*x - atan(B*x)))`` elementwise (arrays of any matching shape)."""
    bx = b * x
    return c * np.arctan(bx - e * (bx - np.arctan(bx)))


class MagicFormula:
    """``Fx, Fy, My`` of ``len(sides)`` tires in one numpy evaluation (no loop over tires).

    ``sides``: each tire's side, ``"left"`` or ``"right"``; those on the side the set was not
    measured on are mirrored. ``forces`` writes into the preallocated ``fx``, ``fy``, ``my``
    and returns them (the same arrays every call)."""

    def __init__(self, c: TireCoefficients, sides: Sequence[str]):
        bad = [s for s in sides if s not in ("left", "right")]
        if bad:
            raise ValueError(f"sides must be 'left' or 'right', not {bad}")
        self.coefficients = c
        self.sign = np.array([1.0 if s == c.side else -1.0 for s in sides])
        n = len(sides)
        self.fx, self.fy, self.my = np.zeros(n), np.zeros(n), np.zeros(n)
        self._fz = np.zeros(n)
        self._loaded = np.zeros(n, dtype=bool)
        p = c.values
        self._fz0 = p["FNOMIN"] * p["LFZO"]
        self._cx = p["PCX1"] * p["LCX"]
        self._cy = p["PCY1"] * p["LCY"]
        # the two weighting shapes' C of each combined-slip row [Gxa, Gxa0, Gyk, Gyk0]
        self._cw = np.array([[p["RCX1"]], [p["RCX1"]], [p["RCY1"]], [p["RCY1"]]])
        self._w_b = np.zeros((4, n))
        self._w_e = np.zeros((4, n))
        self._w_x = np.zeros((4, n))

    def forces(self, kappa, alpha, gamma, fz, vx):
        """``(Fx, Fy, My)`` (arrays of the tire count) at the slips ``kappa``, ``alpha``, the
        inclinations ``gamma``, the loads ``fz`` and forward speeds ``vx`` (the docstring's
        signs, each in its own tire's W axes)."""
        p = self.coefficients.values
        s = self.sign
        alpha = s * np.asarray(alpha, dtype=float)
        gamma = s * np.asarray(gamma, dtype=float)
        kappa = np.asarray(kappa, dtype=float)
        np.greater(fz, 0.0, out=self._loaded)
        fz = np.maximum(fz, 1e-9, out=self._fz)  # finite everywhere; zeroed at the end
        fz0 = self._fz0
        dfz = (fz - fz0) / fz0

        gx = gamma * p["LGAX"]
        kx = kappa + (p["PHX1"] + p["PHX2"] * dfz) * p["LHX"]
        mux = (p["PDX1"] + p["PDX2"] * dfz) * (1 - p["PDX3"] * gx * gx) * p["LMUX"]
        ex = (p["PEX1"] + p["PEX2"] * dfz + p["PEX3"] * dfz * dfz) * (1 - p["PEX4"] * np.sign(kx))
        ex = np.minimum(ex * p["LEX"], 1.0)
        kxk_over_fz = (p["PKX1"] + p["PKX2"] * dfz) * np.exp(p["PKX3"] * dfz) * p["LKX"]
        bx = kxk_over_fz / (self._cx * mux)
        svx = fz * (p["PVX1"] + p["PVX2"] * dfz) * p["LVX"] * p["LMUX"]

        gy = gamma * p["LGAY"]
        ay = alpha + (p["PHY1"] + p["PHY2"] * dfz) * p["LHY"] + p["PHY3"] * gy
        muy = (p["PDY1"] + p["PDY2"] * dfz) * (1 - p["PDY3"] * gy * gy) * p["LMUY"]
        dy = muy * fz
        ey = (p["PEY1"] + p["PEY2"] * dfz) * (1 - (p["PEY3"] + p["PEY4"] * gy) * np.sign(ay))
        ey = np.minimum(ey * p["LEY"], 1.0)
        kya = p["PKY1"] * fz0 * np.sin(2 * np.arctan(fz / (p["PKY2"] * fz0)))
        kya *= (1 - p["PKY3"] * np.abs(gy)) * p["LKY"]
        by = kya / (self._cy * dy)
        svy = fz * ((p["PVY1"] + p["PVY2"] * dfz) * p["LVY"] + (p["PVY3"] + p["PVY4"] * dfz) * gy)
        svy *= p["LMUY"]

        # the four combined-slip weighting shapes in one evaluation: rows Gxa, Gxa0, Gyk, Gyk0
        wb, we, wx = self._w_b, self._w_e, self._w_x
        wb[0] = wb[1] = p["RBX1"] * np.cos(np.arctan(p["RBX2"] * kappa)) * p["LXAL"]
        wb[2] = wb[3] = p["RBY1"] * np.cos(np.arctan(p["RBY2"] * (alpha - p["RBY3"]))) * p["LYKA"]
        we[0] = we[1] = np.minimum(p["REX1"] + p["REX2"] * dfz, 1.0)
        we[2] = we[3] = np.minimum(p["REY1"] + p["REY2"] * dfz, 1.0)
        shyk = p["RHY1"] + p["RHY2"] * dfz
        wx[0] = alpha + p["RHX1"]
        wx[1] = p["RHX1"]
        wx[2] = kappa + shyk
        wx[3] = shyk
        w = np.cos(_mf_angles(wb, self._cw, we, wx))

        fx0 = fz * mux * np.sin(_mf_angles(bx, self._cx, ex, kx)) + svx
        fy0 = dy * np.sin(_mf_angles(by, self._cy, ey, ay)) + svy
        dvyk = dy * (p["RVY1"] + p["RVY2"] * dfz + p["RVY3"] * gamma)
        svyk = dvyk * np.cos(np.arctan(p["RVY4"] * alpha))
        svyk *= np.sin(p["RVY5"] * np.arctan(p["RVY6"] * kappa)) * p["LVYKA"]

        np.multiply(fx0, w[0] / w[1], out=self.fx)
        np.multiply(s, fy0 * (w[2] / w[3]) + svyk, out=self.fy)
        v = np.asarray(vx, dtype=float) / p["LONGVL"]
        q = p["QSY1"] + p["QSY2"] / p["FNOMIN"] * self.fx + p["QSY3"] * np.abs(v)
        q += p["QSY4"] * v**4
        direction = np.clip(np.asarray(vx, dtype=float) / p["VXLOW"], -1.0, 1.0)
        np.multiply(-p["UNLOADED_RADIUS"] * p["LMY"] * fz * q, direction, out=self.my)
        for out in (self.fx, self.fy, self.my):
            out *= self._loaded
        return self.fx, self.fy, self.my


# --- relaxation and kinematic slips --------------------------------------------------------


def relaxation_lengths(c: TireCoefficients, fz, gamma):
    """``(sigma_kappa, sigma_alpha)`` (m) at loads ``fz`` and inclinations ``gamma`` (the
    docstring's laws, floored at ``SIGMA_MIN``)."""
    p = c.values
    fz = np.maximum(fz, 0.0)
    fz0 = p["FNOMIN"] * p["LFZO"]
    dfz = (fz - fz0) / fz0
    r0 = p["UNLOADED_RADIUS"]
    sk = fz * (p["PTX1"] + p["PTX2"] * dfz) * np.exp(-p["PTX3"] * dfz) * r0 / p["FNOMIN"]
    sk *= p["LSGKP"]
    sa = p["PTY1"] * np.sin(2 * np.arctan(fz / (p["PTY2"] * fz0)))
    sa *= (1 - p["PKY3"] * np.abs(np.asarray(gamma) * p["LGAY"])) * r0 * p["LFZO"] * p["LSGAL"]
    return np.maximum(sk, SIGMA_MIN), np.maximum(sa, SIGMA_MIN)


def slip_limits(c: TireCoefficients, fz, gamma):
    """``(D_x/K_xkappa, D_y/|C_Falpha|)`` at loads ``fz`` and inclinations ``gamma``: the slips
    at which the linear force ``K*slip`` reaches the friction limit ``D = mu*Fz`` (the pure
    slip formulas' ``Dx``, ``Dy``, ``Kxk``, ``Kya``), the carcass's largest relaxed slips
    (docstring); 0 at ``fz <= 0``."""
    p = c.values
    fz = np.maximum(fz, 0.0)
    fz0 = p["FNOMIN"] * p["LFZO"]
    dfz = (fz - fz0) / fz0
    gx, gy = np.asarray(gamma) * p["LGAX"], np.asarray(gamma) * p["LGAY"]
    mux = (p["PDX1"] + p["PDX2"] * dfz) * (1 - p["PDX3"] * gx**2) * p["LMUX"]
    muy = (p["PDY1"] + p["PDY2"] * dfz) * (1 - p["PDY3"] * gy**2) * p["LMUY"]
    kx = np.abs((p["PKX1"] + p["PKX2"] * dfz) * np.exp(p["PKX3"] * dfz) * p["LKX"])
    ky = p["PKY1"] * fz0 * np.sin(2 * np.arctan(fz / (p["PKY2"] * fz0)))
    ky = np.abs(ky * (1 - p["PKY3"] * np.abs(gy)) * p["LKY"])
    lim_x = np.abs(mux) / kx  # Dx / Kxk, the load cancelling
    lim_y = np.divide(np.abs(muy) * fz, ky, out=np.zeros_like(ky), where=ky > 0)
    return lim_x * np.greater(fz, 0.0), lim_y


def slip_bounds(c: TireCoefficients, fz, gamma, vx, v_slip_x, v_slip_y):
    """The bounds of the relaxed slips' magnitudes after a step: ``slip_limits`` or the steady
    slips ``|V_slip|/max(|Vx|, VXLOW)`` where larger (docstring)."""
    lim_x, lim_y = slip_limits(c, fz, gamma)
    v = np.maximum(np.abs(vx), c.values["VXLOW"])
    return np.maximum(lim_x, np.abs(v_slip_x) / v), np.maximum(lim_y, np.abs(v_slip_y) / v)


def relax(state, v_slip, speed, sigma, dt: float):
    """One exact step of ``d s/dt = (v_slip - speed*s)/sigma`` with the inputs held over
    ``dt`` (docstring): ``exp(-a)*s + phi(a)*dt/sigma*v_slip``, ``a = speed*dt/sigma``."""
    a = np.abs(speed) * dt / sigma
    decay = np.exp(-a)
    # phi(a) = (1 - exp(-a))/a, = 1 - a/2 to 5e-9 below a = 1e-8 (and exactly 1 at a = 0)
    phi = np.divide(-np.expm1(-a), a, out=1.0 - 0.5 * a, where=a > 1e-8)
    return decay * state + phi * (dt / sigma) * v_slip


class SlipRelaxation:
    """The relaxed slips ``kappa``, ``alpha`` (arrays of ``n`` tires, updated in place) that
    ``MagicFormula.forces`` takes while the slips build up over the relaxation lengths."""

    def __init__(self, c: TireCoefficients, n: int):
        self.coefficients = c
        self.kappa = np.zeros(n)
        self.alpha = np.zeros(n)

    def step(self, dt: float, vx, vy, omega, re, fz, gamma):
        """Advance by ``dt`` (s) with the contact's forward and lateral speeds ``vx``, ``vy``,
        the spin rates ``omega``, rolling radii ``re``, loads ``fz`` and inclinations
        ``gamma`` held over the step, the slips then held within ``slip_bounds``; returns
        ``(kappa, alpha)``."""
        c = self.coefficients
        sk, sa = relaxation_lengths(c, fz, gamma)
        loaded = np.greater(fz, 0.0)
        speed = np.abs(vx)
        v_sx = omega * re - vx
        bound_k, bound_a = slip_bounds(c, fz, gamma, vx, v_sx, vy)
        kappa = np.clip(relax(self.kappa, v_sx, speed, sk, dt), -bound_k, bound_k)
        alpha = np.clip(relax(self.alpha, vy, speed, sa, dt), -bound_a, bound_a)
        self.kappa[:] = kappa * loaded
        self.alpha[:] = alpha * loaded
        return self.kappa, self.alpha


def kinematic_slips(c: TireCoefficients, vx, vy, omega, re):
    """The steady slips ``(kappa, alpha)`` without relaxation: ``(Omega*Re - Vx)/V`` and
    ``Vy/V``, ``V = max(|Vx|, VXLOW)`` (finite at standstill)."""
    v = np.maximum(np.abs(vx), c.values["VXLOW"])
    return (omega * re - vx) / v, vy / v
