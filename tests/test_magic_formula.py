"""The Magic Formula tire (cosim/vehicle/magic_formula.py) against closed forms written here from
Pacejka's equations, its physical properties, the slip relaxation and the coefficient loaders."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from cosim.errors import InputError
from cosim.paths import params_dir
from cosim.vehicle.magic_formula import (
    SIGMA_MIN,
    MagicFormula,
    SlipRelaxation,
    forces_reference,
    kinematic_slips,
    load_tire,
    relaxation_lengths,
    slip_limits,
)

TIRE = load_tire("tire_235_60r16")
P = TIRE.values
FNOM = P["FNOMIN"]
R0 = P["UNLOADED_RADIUS"]


def one(c=TIRE, side="left"):
    return MagicFormula(c, [side])


def fx_fy(kappa, alpha, gamma, fz, vx=20.0, c=TIRE):
    """Fx, Fy of a single left tire (plain floats)."""
    fx, fy, _ = one(c).forces([kappa], [alpha], [gamma], [fz], [vx])
    return float(fx[0]), float(fy[0])


def mf_x(b, c, e, x):
    """The shape's argument C*atan(B*x - E*(B*x - atan(B*x)))."""
    return c * math.atan(b * x - e * (b * x - math.atan(b * x)))


# --- closed forms, written from the equations (the test's own) ---------------------------


def pure_x(fz, gamma=0.0, kappa_sign=1.0):
    """(C, D, K, B, E, SH, SV) of the pure longitudinal characteristic (all scalings are 1)."""
    dfz = (fz - FNOM) / FNOM
    c = P["PCX1"]
    d = (P["PDX1"] + P["PDX2"] * dfz) * (1 - P["PDX3"] * gamma**2) * fz
    k = fz * (P["PKX1"] + P["PKX2"] * dfz) * math.exp(P["PKX3"] * dfz)
    e = min((P["PEX1"] + P["PEX2"] * dfz + P["PEX3"] * dfz**2) * (1 - P["PEX4"] * kappa_sign), 1)
    sh = P["PHX1"] + P["PHX2"] * dfz
    sv = fz * (P["PVX1"] + P["PVX2"] * dfz)
    return c, d, k, k / (c * d), e, sh, sv


def pure_y(fz, gamma=0.0, alpha_sign=1.0):
    dfz = (fz - FNOM) / FNOM
    c = P["PCY1"]
    d = (P["PDY1"] + P["PDY2"] * dfz) * (1 - P["PDY3"] * gamma**2) * fz
    k = P["PKY1"] * FNOM * math.sin(2 * math.atan(fz / (P["PKY2"] * FNOM)))
    k *= 1 - P["PKY3"] * abs(gamma)
    e = min((P["PEY1"] + P["PEY2"] * dfz) * (1 - (P["PEY3"] + P["PEY4"] * gamma) * alpha_sign), 1)
    sh = P["PHY1"] + P["PHY2"] * dfz + P["PHY3"] * gamma
    sv = fz * (P["PVY1"] + P["PVY2"] * dfz + (P["PVY3"] + P["PVY4"] * dfz) * gamma)
    return c, d, k, k / (c * d), e, sh, sv


def combined(kappa, alpha, gamma, fz):
    """Fx, Fy from the test's closed forms of the pure and combined characteristics."""
    dfz = (fz - FNOM) / FNOM
    cx, dx, _, bx, ex, shx, svx = pure_x(fz, gamma, np.sign(kappa + pure_x(fz)[5]))
    fx0 = dx * math.sin(mf_x(bx, cx, ex, kappa + shx)) + svx
    shy = pure_y(fz, gamma)[5]
    cy, dy, _, by, ey, shy, svy = pure_y(fz, gamma, np.sign(alpha + shy))
    fy0 = dy * math.sin(mf_x(by, cy, ey, alpha + shy)) + svy
    bxa = P["RBX1"] * math.cos(math.atan(P["RBX2"] * kappa))
    exa = min(P["REX1"] + P["REX2"] * dfz, 1)
    gxa = math.cos(mf_x(bxa, P["RCX1"], exa, alpha + P["RHX1"]))
    gxa /= math.cos(mf_x(bxa, P["RCX1"], exa, P["RHX1"]))
    shyk = P["RHY1"] + P["RHY2"] * dfz
    byk = P["RBY1"] * math.cos(math.atan(P["RBY2"] * (alpha - P["RBY3"])))
    eyk = min(P["REY1"] + P["REY2"] * dfz, 1)
    gyk = math.cos(mf_x(byk, P["RCY1"], eyk, kappa + shyk))
    gyk /= math.cos(mf_x(byk, P["RCY1"], eyk, shyk))
    return gxa * fx0, gyk * fy0 + svyk(kappa, alpha, gamma, fz)


def svyk(kappa, alpha, gamma, fz):
    """The kappa-induced side force SVyk."""
    dfz = (fz - FNOM) / FNOM
    muy_fz = pure_y(fz, gamma)[1]
    dvyk = muy_fz * (P["RVY1"] + P["RVY2"] * dfz + P["RVY3"] * gamma)
    dvyk *= math.cos(math.atan(P["RVY4"] * alpha))
    return dvyk * math.sin(P["RVY5"] * math.atan(P["RVY6"] * kappa))


# --- the formula ------------------------------------------------------------------------


def test_at_the_nominal_load_the_factors_are_the_nominal_coefficients():
    """Fz = FNOMIN, gamma = 0 (dfz = 0): C, D, K, E, SH, SV are PCX1, PDX1*Fz, PKX1*Fz,
    PEX1*(1 - PEX4*sgn), PHX1, PVX1*Fz (and the lateral ones alike), by hand."""
    fz = FNOM
    c, d, k, sh, sv = P["PCX1"], P["PDX1"] * fz, P["PKX1"] * fz, P["PHX1"], P["PVX1"] * fz
    e = P["PEX1"] * (1 - P["PEX4"])  # kappa + SHx > 0
    assert fx_fy(-sh, 0.0, 0.0, fz)[0] == pytest.approx(sv, rel=1e-9)  # the shape's zero
    for kappa in (0.01, 0.04, 0.15, 0.5):
        x = kappa + sh
        expected = d * math.sin(mf_x(k / (c * d), c, e, x)) + sv
        assert fx_fy(kappa, 0.0, 0.0, fz)[0] == pytest.approx(expected, rel=1e-12)
    c, d, sh, sv = P["PCY1"], P["PDY1"] * fz, P["PHY1"], P["PVY1"] * fz
    k = P["PKY1"] * FNOM * math.sin(2 * math.atan(1 / P["PKY2"]))
    assert fx_fy(0.0, -sh, 0.0, fz)[1] == pytest.approx(sv, rel=1e-9)
    for alpha in (-0.2, -0.03, 0.01, 0.1):
        x = alpha + sh
        e = P["PEY1"] * (1 - P["PEY3"] * math.copysign(1.0, x))
        expected = d * math.sin(mf_x(k / (c * d), c, e, x)) + sv
        assert fx_fy(0.0, alpha, 0.0, fz)[1] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    "kappa, alpha, gamma, fz",
    [(0.08, 0.05, 0.02, 3000.0), (-0.3, -0.12, -0.04, 7200.0), (0.0, 0.2, 0.0, 4850.0),
     (0.6, 0.0, 0.05, 1500.0), (-0.02, 0.01, -0.01, 9000.0)],
)  # fmt: skip
def test_forces_match_the_closed_form(kappa, alpha, gamma, fz):
    fx, fy = combined(kappa, alpha, gamma, fz)
    got = fx_fy(kappa, alpha, gamma, fz)
    assert got == pytest.approx((fx, fy), rel=1e-12, abs=1e-9)
    assert forces_reference(TIRE, kappa, alpha, gamma, fz, 20.0)[:2] == pytest.approx(
        (fx, fy), rel=1e-12, abs=1e-9
    )


def test_vectorised_forces_match_the_scalar_reference():
    rng = np.random.default_rng(7)
    sides = ["left", "right", "left", "right"]
    mf = MagicFormula(TIRE, sides)
    for _ in range(500):
        kappa = rng.uniform(-1, 1, 4)
        alpha = rng.uniform(-0.6, 0.6, 4)
        gamma = rng.uniform(-0.1, 0.1, 4)
        fz = rng.uniform(-500, 10000, 4)
        vx = rng.uniform(-30, 30, 4)
        vx[rng.integers(4)] = 0.0
        fast = np.array(mf.forces(kappa, alpha, gamma, fz, vx))
        ref = np.array(
            [
                forces_reference(TIRE, kappa[i], alpha[i], gamma[i], fz[i], vx[i], s == "right")
                for i, s in enumerate(sides)
            ]
        ).T
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12 * FNOM)


def test_scaling_factors():
    """LMUX, LMUY scale the peaks D (and SV with them), LKX, LKY the slopes K, LFZO the
    nominal load; with every factor off 1, the vectorised forces still match the reference."""
    scaled = TIRE.replace(LMUX=0.8, LMUY=0.7, LKX=1.2, LKY=0.9)
    fz, h = 3500.0, 1e-6
    _, d, k, *_, sh, sv = pure_x(fz)
    x, peak = curve_peak(lambda q: fx_fy(q, 0.0, 0.0, fz, c=scaled)[0], 0.0, 0.6)
    assert peak == pytest.approx(0.8 * (d + sv), rel=1e-9)
    slope = (fx_fy(-sh + h, 0, 0, fz, c=scaled)[0] - fx_fy(-sh - h, 0, 0, fz, c=scaled)[0]) / 2 / h
    assert slope == pytest.approx(1.2 * k, rel=1e-6)
    _, dy, ky, *_, shy, svy = pure_y(fz, alpha_sign=-1.0)
    x, peak = curve_peak(lambda a: fx_fy(0.0, a, 0.0, fz, c=scaled)[1], -0.6, 0.0)
    assert peak == pytest.approx(0.7 * (dy + svy), rel=1e-9)
    fy = [fx_fy(0.0, -shy + s * h, 0.0, fz, c=scaled)[1] for s in (1, -1)]
    assert (fy[0] - fy[1]) / 2 / h == pytest.approx(0.9 * ky, rel=1e-6)
    lighter = TIRE.replace(LFZO=0.8)  # the nominal coefficients now hold at 0.8*FNOMIN
    _, peak = curve_peak(lambda q: fx_fy(q, 0.0, 0.0, 0.8 * FNOM, c=lighter)[0], 0.0, 0.6)
    assert peak == pytest.approx((P["PDX1"] + P["PVX1"]) * 0.8 * FNOM, rel=1e-9)
    rng = np.random.default_rng(3)
    names = [k for k in P if k.startswith("L") and k != "LONGVL"]
    odd = TIRE.replace(**{k: float(rng.uniform(0.5, 1.5)) for k in names})
    mf = MagicFormula(odd, ["left", "right"] * 2)
    for _ in range(100):
        args = [rng.uniform(-0.5, 0.5, 4), rng.uniform(-0.3, 0.3, 4), rng.uniform(-0.1, 0.1, 4),
                rng.uniform(100, 9000, 4), rng.uniform(-30, 30, 4)]  # fmt: skip
        fast = np.array(mf.forces(*args))
        ref = [forces_reference(odd, *(a[i] for a in args), i % 2 == 1) for i in range(4)]
        np.testing.assert_allclose(fast, np.array(ref).T, rtol=1e-12, atol=1e-12 * FNOM)


def test_zero_slip_gives_only_the_shifts():
    """Fx(kappa = -SHx) is SVx (a hundredth of a newton here); at kappa = 0 it is the shape at
    SHx, about Kx*SHx (the set's PHX1 puts the curve's zero at kappa = -0.0012)."""
    c, d, k, b, e, sh, sv = pure_x(FNOM)
    assert fx_fy(-sh, 0.0, 0.0, FNOM)[0] == pytest.approx(sv, rel=1e-9)
    assert abs(sv) < 1e-5 * FNOM
    fx = fx_fy(0.0, 0.0, 0.0, FNOM)[0]
    assert fx == pytest.approx(d * math.sin(mf_x(b, c, e, sh)) + sv, rel=1e-12)
    assert fx == pytest.approx(k * sh, rel=1e-3)


def peak_slip(b, c, e):
    """The slip x of the shape's peak, C*atan(phi) = pi/2 with phi = u - E*(u - atan(u)),
    u = B*x: the root of (1 - E)*u + E*atan(u) = tan(pi/(2C)) (C > 1, E < 1), x = u/B."""
    u = brentq(lambda u: (1 - e) * u + e * math.atan(u) - math.tan(math.pi / (2 * c)), 1e-12, 1e3)
    return u / b


def curve_peak(f, lo, hi):
    found = minimize_scalar(
        lambda x: -f(x), bounds=(lo, hi), method="bounded", options={"xatol": 1e-10}
    )
    return found.x, -found.fun


@pytest.mark.parametrize("fz", [2000.0, 4850.0, 8000.0])
def test_peak_force_and_its_slip(fz):
    """The peak of each curve, found numerically, is D + SV, at the slip the shape gives."""
    c, d, _, b, e, sh, sv = pure_x(fz)
    x, peak = curve_peak(lambda k: fx_fy(k, 0.0, 0.0, fz)[0], 0.0, 0.6)
    assert x == pytest.approx(peak_slip(b, c, e) - sh, rel=1e-4)
    assert peak == pytest.approx(d + sv, rel=1e-9)
    # Kya < 0: the positive peak of Fy lies at negative alpha, on the curvature of sgn = -1
    c, d, _, b, e, sh, sv = pure_y(fz, alpha_sign=-1.0)
    x, peak = curve_peak(lambda a: fx_fy(0.0, a, 0.0, fz)[1], -0.6, 0.0)
    assert x == pytest.approx(peak_slip(b, c, e) - sh, rel=1e-4)
    assert peak == pytest.approx(d + sv, rel=1e-9)


@pytest.mark.parametrize("fz, gamma", [(2000.0, 0.0), (4850.0, 0.0), (8000.0, 0.0), (4850.0, 0.05)])
def test_cornering_stiffness(fz, gamma):
    """dFy/dalpha where the shape's argument is 0 (alpha = -SHy) is
    Kya = PKY1*FNOMIN*sin(2 atan(Fz/(PKY2*FNOMIN)))*(1 - PKY3|gamma|); negative (ISO)."""
    kya = P["PKY1"] * FNOM * math.sin(2 * math.atan(fz / (P["PKY2"] * FNOM)))
    kya *= 1 - P["PKY3"] * abs(gamma)
    a0 = -pure_y(fz, gamma)[5]
    h = 1e-6
    slope = (fx_fy(0.0, a0 + h, gamma, fz)[1] - fx_fy(0.0, a0 - h, gamma, fz)[1]) / (2 * h)
    assert slope == pytest.approx(kya, rel=1e-6)
    assert kya < 0
    # and the slip stiffness: dFx/dkappa at kappa = -SHx is Kx = Fz*(PKX1 + PKX2 dfz) e^(PKX3 dfz)
    dfz = (fz - FNOM) / FNOM
    kx = fz * (P["PKX1"] + P["PKX2"] * dfz) * math.exp(P["PKX3"] * dfz)
    k0 = -pure_x(fz)[5]
    slope = (fx_fy(k0 + h, 0.0, gamma, fz)[0] - fx_fy(k0 - h, 0.0, gamma, fz)[0]) / (2 * h)
    assert slope == pytest.approx(kx, rel=1e-6)


def test_friction_falls_with_load_as_pdx2_says():
    loads = np.linspace(1500.0, 9000.0, 6)
    mu = []
    for fz in loads:
        _, peak = curve_peak(lambda k, fz=fz: fx_fy(k, 0.0, 0.0, fz)[0], 0.0, 0.6)
        mu.append((peak - pure_x(fz)[6]) / fz)
    expected = P["PDX1"] + P["PDX2"] * (loads - FNOM) / FNOM
    np.testing.assert_allclose(mu, expected, rtol=1e-9)
    assert P["PDX2"] < 0 and np.all(np.diff(mu) < 0)


def test_lateral_force_is_odd_in_alpha_without_the_shifts_and_asymmetry():
    """At zero camber and kappa, with the shifts (PHY1, PHY2, PVY1, PVY2) and the sign-dependent
    curvature (PEY3) zeroed, Fy(-alpha) = -Fy(alpha) and Fx(alpha) = 0 (PHX and PVX zeroed)."""
    sym = TIRE.replace(PHY1=0.0, PHY2=0.0, PVY1=0.0, PVY2=0.0, PEY3=0.0)
    for alpha in (0.005, 0.05, 0.2, 0.5):
        for fz in (2000.0, 6000.0):
            left = fx_fy(0.0, alpha, 0.0, fz, c=sym)[1]
            right = fx_fy(0.0, -alpha, 0.0, fz, c=sym)[1]
            assert right == pytest.approx(-left, rel=1e-13)
            assert left < 0  # moving left, pushed right
    # the published set is not: its residual side force at zero slip is SVy + the shape at SHy
    c, d, _, b, e, sh, sv = pure_y(FNOM)
    assert fx_fy(0.0, 0.0, 0.0, FNOM)[1] == pytest.approx(d * math.sin(mf_x(b, c, e, sh)) + sv)


def test_a_mirrored_tire_is_the_mirror_image():
    mf = MagicFormula(TIRE, ["left", "right"])
    alpha, gamma = 0.03, 0.02
    fx, fy, _ = mf.forces(
        [0.05, 0.05], [alpha, -alpha], [gamma, -gamma], [4000.0, 4000.0], [20, 20]
    )
    assert fx[1] == pytest.approx(fx[0], rel=1e-15)
    assert fy[1] == pytest.approx(-fy[0], rel=1e-15)
    # straight running on an axle: each tire's residual side force, the two cancelling
    fx, fy, _ = mf.forces([0, 0], [0, 0], [0, 0], [4000.0, 4000.0], [20, 20])
    assert abs(fy[0]) > 10 and fy[0] + fy[1] == pytest.approx(0, abs=1e-9)


def test_combined_slip_reduces_each_force():
    """|Fx| falls as |alpha| grows at a fixed kappa, and |Fy - SVyk| as |kappa| grows at a fixed
    alpha (friction-ellipse-like); at alpha = 0 (kappa = 0) the weighting is exactly 1."""
    fz = FNOM
    for kappa in (-0.2, -0.05, 0.03, 0.1, 0.3):
        fx = [abs(fx_fy(kappa, a, 0.0, fz)[0]) for a in np.linspace(0.02, 0.3, 15)]
        assert np.all(np.diff(fx) < 0)
        assert fx[-1] < 0.7 * abs(fx_fy(kappa, 0.0, 0.0, fz)[0])
        assert fx_fy(kappa, 0.0, 0.0, fz)[0] == pytest.approx(combined(kappa, 0.0, 0.0, fz)[0])
    for alpha in (-0.15, -0.03, 0.02, 0.1):
        fy_pure = fx_fy(0.0, alpha, 0.0, fz)[1]
        weighted = [
            abs(fx_fy(k, alpha, 0.0, fz)[1] - svyk(k, alpha, 0.0, fz))
            for k in np.linspace(0.02, 0.8, 40)
        ]
        assert np.all(np.diff(weighted) < 0) and weighted[0] < abs(fy_pure)


def test_zero_load_gives_zero_forces_and_standstill_no_nan():
    mf = MagicFormula(TIRE, ["left", "right", "left", "right"])
    fx, fy, my = mf.forces(
        [0.1, -0.2, 1.0, 0.0],
        [0.1, 0.0, -0.3, 0.0],
        [0.0] * 4,
        [0.0, -50.0, 0.0, -1.0],
        [10.0, 0.0, -5.0, 0.0],
    )
    assert np.all(fx == 0) and np.all(fy == 0) and np.all(my == 0)
    # standstill: the steady slips stay finite (|Vx| floored at VXLOW), and so do the forces
    kappa, alpha = kinematic_slips(
        TIRE,
        np.zeros(4),
        np.array([0.0, 0.1, -0.1, 0.0]),
        np.array([0.0, 0.5, -0.5, 3.0]),
        np.full(4, 0.33),
    )
    fx, fy, my = mf.forces(kappa, alpha, np.zeros(4), np.full(4, 4000.0), np.zeros(4))
    assert np.all(np.isfinite(kappa)) and np.all(np.isfinite(alpha))
    assert np.all(np.isfinite(fx)) and np.all(np.isfinite(fy)) and np.all(my == 0)
    assert kappa[3] == pytest.approx(3.0 * 0.33 / P["VXLOW"])


def test_rolling_resistance_moment():
    """My = -R0*Fz*QSY1 (QSY2..4 are 0 in the set) against the rolling, fading below VXLOW."""
    assert (P["QSY2"], P["QSY3"], P["QSY4"]) == (0.0, 0.0, 0.0)
    mf = MagicFormula(TIRE, ["left"] * 4)
    vx = np.array([20.0, -20.0, 0.5 * P["VXLOW"], 0.0])
    _, _, my = mf.forces(np.zeros(4), np.zeros(4), np.zeros(4), np.full(4, 4000.0), vx)
    full = R0 * 4000.0 * P["QSY1"]
    np.testing.assert_allclose(my, [-full, full, -0.5 * full, 0.0], rtol=1e-14)


# --- relaxation -------------------------------------------------------------------------

DT = 5e-4


def sigma_kappa(fz):
    dfz = (fz - FNOM) / FNOM
    return fz * (P["PTX1"] + P["PTX2"] * dfz) * math.exp(-P["PTX3"] * dfz) * R0 / FNOM


def sigma_alpha(fz, gamma=0.0):
    s = P["PTY1"] * math.sin(2 * math.atan(fz / (P["PTY2"] * FNOM))) * R0
    return s * (1 - P["PKY3"] * abs(gamma))


def run(relax, steps, vx, vy, omega_re, fz, gamma=0.0):
    n = len(relax.kappa)
    out = []
    for _ in range(steps):
        k, a = relax.step(
            DT,
            np.full(n, vx),
            np.full(n, vy),
            np.full(n, omega_re),
            np.ones(n),
            np.full(n, fz),
            np.full(n, gamma),
        )
        out.append((k[0], a[0]))
    return np.array(out)


def test_relaxation_lengths():
    for fz, gamma in ((1000.0, 0.0), (FNOM, 0.0), (8000.0, 0.04)):
        sk, sa = relaxation_lengths(TIRE, fz, gamma)
        assert (sk, sa) == pytest.approx((sigma_kappa(fz), sigma_alpha(fz, gamma)), rel=1e-14)
    assert sigma_kappa(FNOM) == pytest.approx(P["PTX1"] * R0)


@pytest.mark.parametrize("vx", [5.0, 20.0, 40.0])
def test_a_slip_step_relaxes_over_the_relaxation_length(vx):
    """kappa' = kappa_ss*(1 - exp(-s/sigma)) over the distance rolled s = Vx*t, whatever the
    speed (the lag is a length, not a time); the exact step has it to round-off."""
    fz, kappa_ss, alpha_ss = FNOM, 0.05, 0.03
    relax = SlipRelaxation(TIRE, 1)
    steps = int(3 * sigma_kappa(fz) / (vx * DT)) + 1
    out = run(relax, steps, vx, alpha_ss * vx, (1 + kappa_ss) * vx, fz)
    s = vx * DT * np.arange(1, steps + 1)
    np.testing.assert_allclose(out[:, 0], kappa_ss * -np.expm1(-s / sigma_kappa(fz)), rtol=1e-11)
    np.testing.assert_allclose(out[:, 1], alpha_ss * -np.expm1(-s / sigma_alpha(fz)), rtol=1e-11)
    i = np.searchsorted(s, sigma_kappa(fz))  # one relaxation length: 1 - 1/e of the step
    assert out[i, 0] == pytest.approx(kappa_ss * (1 - math.exp(-1)), rel=vx * DT / sigma_kappa(fz))


def test_relaxation_at_standstill_is_stable_and_integrates_the_slip_speed():
    relax = SlipRelaxation(TIRE, 1)
    relax.kappa[:], relax.alpha[:] = 0.02, -0.01
    out = run(relax, 20000, 0.0, 0.0, 0.0, FNOM)  # 10 s parked: nothing moves, nothing drifts
    assert np.all(out[:, 0] == 0.02) and np.all(out[:, 1] == -0.01)
    relax.kappa[:], relax.alpha[:] = 0.0, 0.0
    out = run(relax, 2000, 0.0, 1e-3, 1e-3, FNOM)  # creeping 1 mm/s: the deflection grows
    t = DT * 2000
    assert out[-1] == pytest.approx((1e-3 * t / sigma_kappa(FNOM), 1e-3 * t / sigma_alpha(FNOM)))
    out = run(relax, 2000, 1e-12, 0.0, 0.0, FNOM)  # and a hair of speed changes nothing
    assert np.all(np.isfinite(out))


def test_relaxation_is_stable_where_explicit_euler_is_not():
    """At a light load the length is a millimetre: |Vx|*dt/sigma > 2, where explicit Euler
    diverges; the exact step goes to the steady slip without overshoot."""
    fz, vx, kappa_ss = 10.0, 30.0, -0.1
    a = vx * DT / max(sigma_kappa(fz), SIGMA_MIN)
    assert a > 2
    relax = SlipRelaxation(TIRE, 1)
    out = run(relax, 200, vx, 0.0, (1 + kappa_ss) * vx, fz)
    assert np.all(np.abs(out[:, 0]) <= abs(kappa_ss) * (1 + 1e-12))
    assert out[-1, 0] == pytest.approx(kappa_ss, rel=1e-12)


@pytest.mark.parametrize(("fz", "gamma"), [(2000.0, 0.0), (FNOM, 0.0), (8000.0, 0.04)])
def test_slip_limits_are_where_the_linear_force_reaches_the_friction_limit(fz, gamma):
    """D_x / K_x and D_y / |C_alpha| from the pure-slip formulas written here: mu_x = PDX1 +
    PDX2 dfz, K_x = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz); mu_y = (PDY1 + PDY2 dfz)(1 - PDY3
    gamma^2), C_alpha = PKY1 Fz0 sin(2 atan(Fz / (PKY2 Fz0)))(1 - PKY3 |gamma|); the carcass
    spring K / sigma deflected by sigma * limit carries the friction limit D."""
    dfz = (fz - FNOM) / FNOM
    dx = (P["PDX1"] + P["PDX2"] * dfz) * fz
    kx = fz * (P["PKX1"] + P["PKX2"] * dfz) * math.exp(P["PKX3"] * dfz)
    dy = (P["PDY1"] + P["PDY2"] * dfz) * (1 - P["PDY3"] * gamma**2) * fz
    cy = P["PKY1"] * FNOM * math.sin(2 * math.atan(fz / (P["PKY2"] * FNOM)))
    cy *= 1 - P["PKY3"] * abs(gamma)
    lim_x, lim_y = slip_limits(TIRE, fz, gamma)
    assert (lim_x, lim_y) == pytest.approx((dx / kx, abs(dy / cy)), rel=1e-13)  # PKY1 < 0
    sk, sa = relaxation_lengths(TIRE, fz, gamma)
    assert (kx / sk) * (sk * lim_x) == pytest.approx(dx, rel=1e-13)
    assert 0.03 < lim_x < 0.08 and 0.05 < lim_y < 0.2  # rad: a passenger tire's few degrees


def test_a_locked_wheel_coming_to_rest_keeps_only_the_carcass_deflection():
    """A locked wheel sliding (steady slip -1) keeps its relaxed slip at -1 while the car moves
    faster than VXLOW; below it the slip is held within |V_sx| / VXLOW, and standing, within
    the deflection limit D_x / K_x: the carcass springs back over D_x / C_x (a few cm), not
    over sigma (the linear law's wound-up deflection, 0.8 m, which would push the standing car
    with the sliding force until it had moved that far)."""
    relax = SlipRelaxation(TIRE, 1)
    relax.kappa[:] = -1.0
    out = run(relax, 200, 5.0, 0.0, 0.0, FNOM)  # sliding at 5 m/s
    np.testing.assert_allclose(out[:, 0], -1.0, rtol=1e-12)
    out = run(relax, 1, 0.3, 0.0, 0.0, FNOM)  # 0.3 m/s: at most 0.3 / VXLOW
    assert out[-1, 0] == pytest.approx(-0.3 / P["VXLOW"], rel=1e-12)
    out = run(relax, 1, 0.0, 0.0, 0.0, FNOM)  # standing
    lim_x, _ = slip_limits(TIRE, FNOM, 0.0)
    assert out[-1, 0] == pytest.approx(-lim_x, rel=1e-12)
    fx, _ = fx_fy(out[-1, 0], 0.0, 0.0, FNOM)
    assert abs(fx) < P["PDX1"] * FNOM  # below the friction limit: the patch sticks
    relax.kappa[:] = 0.5 * lim_x  # and within the limit the state is the linear law's
    out = run(relax, 100, 0.0, 0.0, 0.0, FNOM)
    assert np.all(out[:, 0] == 0.5 * lim_x)


def test_lift_off_clears_the_relaxed_slips():
    relax = SlipRelaxation(TIRE, 2)
    relax.kappa[:], relax.alpha[:] = 0.1, 0.05
    kappa, alpha = relax.step(
        DT,
        np.full(2, 20.0),
        np.zeros(2),
        np.full(2, 20.0),
        np.ones(2),
        np.array([0.0, FNOM]),
        np.zeros(2),
    )
    assert kappa[0] == 0 and alpha[0] == 0 and kappa[1] > 0 and alpha[1] > 0


# --- loading ----------------------------------------------------------------------------


def tir_text(values: dict) -> str:
    """A .tir file in ADAMS layout carrying ``values``, with what a real one has around them:
    comment lines, trailing comments, quoted strings, a table, sections the model ignores."""
    lines = [
        "[MDI_HEADER]", "FILE_TYPE                ='tir'", "! : TIRE_VERSION :      PAC2002",
        "$---------------------------------------------------------units", "[UNITS]",
        "LENGTH ='meter'", "FORCE = 'newton'", "ANGLE = 'radians'", "MASS = 'kg'",
        "TIME = 'second'", "[SHAPE]", "{radial width}", " 1.0    0.0", " 0.9    1.0",
    ]  # fmt: skip
    sections = {
        "MODEL": ("LONGVL", "VXLOW"),
        "DIMENSION": ("UNLOADED_RADIUS",),
        "VERTICAL": ("FNOMIN",),
    }
    rest = [k for k in values if k not in sum(sections.values(), ())]
    sections["SCALING_COEFFICIENTS"] = tuple(k for k in rest if k.startswith("L"))
    rest = [k for k in rest if not k.startswith("L")]
    sections["LONGITUDINAL_COEFFICIENTS"] = tuple(
        k for k in rest if k[1:3] in ("CX", "DX", "EX", "KX", "HX", "VX", "BX", "TX")
    )
    sections["LATERAL_COEFFICIENTS"] = tuple(
        k for k in rest if k[1:3] in ("CY", "DY", "EY", "KY", "HY", "VY", "BY", "TY")
    )
    sections["ROLLING_COEFFICIENTS"] = tuple(k for k in rest if k.startswith("QSY"))
    assert sorted(sum(sections.values(), ())) == sorted(values)  # every value, once
    for section, keys in sections.items():
        lines.append(f"$-------------------------------------{section.lower()}")
        lines.append(f"[{section}]")
        if section == "MODEL":
            lines.append("PROPERTY_FILE_FORMAT     ='PAC2002'")
            lines.append("USE_MODE                 = 14                   $Tyre use switch (IUSED)")
            lines.append("TYRESIDE = 'LEFT'  $Mounted side of tyre at vehicle/test bench")
        for key in keys:
            lines.append(f"{key:<24} = {values[key]!r:<20} $ the file's comment on {key}")
    lines += ["[ALIGNING_COEFFICIENTS]", "QBZ1 = 10.904  $Trail slope factor", "QDZ1 = 0.093"]
    return "\n".join(lines) + "\n"


def test_a_tir_file_and_the_toml_set_give_the_same_coefficients(tmp_path):
    path = tmp_path / "tire.tir"
    path.write_text(tir_text(P))
    from_tir = load_tire(path)
    assert from_tir.values == P and from_tir.side == "left"
    assert set(P) == {k for k in from_tir.values}


def test_the_published_numbers_are_stored_unchanged():
    """Spot checks against the published file's values."""
    expected = {
        "FNOMIN": 4850.0,
        "UNLOADED_RADIUS": 0.344,
        "PCX1": 1.6411,
        "PDX1": 1.1739,
        "PKX1": 22.303,
        "PKY1": -21.92,
        "PKY2": 2.0012,
        "PEY4": -760.14,
        "RBX1": 13.276,
        "RVY4": 12.12,
        "QSY1": 0.01,
        "PTX1": 2.3657,
        "PTY2": 1.9829,
        "LONGVL": 16.6,
    }
    assert {k: P[k] for k in expected} == expected


def bad_toml(tmp_path, old: str, new: str):
    text = (params_dir() / "tire_235_60r16.toml").read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(InputError) as err:
        load_tire(path)
    assert err.value.file == str(path)
    return err.value


def test_bad_coefficient_files_are_input_errors(tmp_path):
    err = bad_toml(tmp_path, "\nPKY1 ", "\nPKY9 ")  # misspelt: unknown, and PKY1 missing
    assert err.field == "LATERAL_COEFFICIENTS.PKY9" and "unknown" in err.reason
    err = bad_toml(tmp_path, "\nPKY1 ", "\n# PKY1 ")
    assert err.field == "LATERAL_COEFFICIENTS.PKY1" and "missing" in err.reason
    err = bad_toml(tmp_path, "[ROLLING_COEFFICIENTS]", "[ROLLING]")
    assert err.field == "ROLLING"
    err = bad_toml(tmp_path, "QSY1                   = 0.01", 'QSY1 = "0.01"')
    assert err.field == "ROLLING_COEFFICIENTS.QSY1"
    err = bad_toml(tmp_path, '"PAC2002"', '"MF_6.2"')
    assert err.field == "MODEL.PROPERTY_FILE_FORMAT"
    err = bad_toml(tmp_path, "FNOMIN                 = 4850.0", "FNOMIN = 0.0")
    assert err.field == "VERTICAL.FNOMIN"
    path = tmp_path / "tire.tir"
    text = tir_text(P)
    path.write_text(text.replace("PCY1 ", "PCY1X "))
    with pytest.raises(InputError) as err:
        load_tire(path)
    assert err.value.field == "LATERAL_COEFFICIENTS.PCY1" and err.value.file == str(path)
    path.write_text(text.replace("'meter'", "'mm'"))
    with pytest.raises(InputError) as err:
        load_tire(path)
    assert err.value.field == "UNITS.LENGTH"
    path.write_text(text.replace("= 1.3507", "= 1.35o7"))
    with pytest.raises(InputError) as err:
        load_tire(path)
    assert err.value.field == "PCY1"
    with pytest.raises(InputError):
        load_tire(tmp_path / "absent.tir")
