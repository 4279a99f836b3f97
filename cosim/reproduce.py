"""Reproduce the five reference studies (``cosim reproduce STUDY [--out DIR]``).

``reproduce(study, out_dir)`` runs a study's built-in scenarios in-process (``cosim.run.build``
/ ``execute`` / ``timeseries``, with ``--set``-style overrides for the speeds and roads the
source varies) and writes into ``out_dir`` its tables, ``<study>_<table>.csv`` (full precision)
and ``.md`` (4 significant digits), and its figures ``<study>_<figure>.png``. Every row with a
published value carries it beside ours; where the source reports figures only, a row states the
qualitative claim and whether ours agrees. ``quick=True`` shortens the runs (tests only: the
numbers then differ from the committed ones). ``write_results_page`` assembles ``docs/results.md``
from the tables in a results folder, so the page and the command stay in sync; its notes are
formatted from those tables (``NOTES``, ``study_notes``). Published values are the studies' own
(docs/references.md), restated in each table's ``published`` columns; no controller is tuned
here.
"""

from __future__ import annotations

import csv
import inspect
import math
import os
import sys
import textwrap
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from controllers.base import corner_signal  # noqa: E402
from controllers.fuzzy import REF_C_PRINTED_GAINS, TwoLoopFuzzy  # noqa: E402
from cosim import force_loop, reproduce_road  # noqa: E402
from cosim.analysis.linearize import linearize_scenario  # noqa: E402
from cosim.analysis.modes import (  # noqa: E402
    conservative_modes,
    dof_groups,
    match_modes,
    modes,
    state_modes,
)
from cosim.comfort import aw, comfort_label  # noqa: E402
from cosim.errors import InputError  # noqa: E402
from cosim.metrics import peak_to_peak, psd, rms, settling_time, tire_load_ratio_rms  # noqa: E402
from cosim.run import Simulation, build, execute, in_window, timeseries  # noqa: E402
from cosim.scenario import load  # noqa: E402

#: Ref A's sine road (the built-in ``half-passive-sine-50kmh``): 20 mm, 10 m wavelength
SINE_A = 'road={type="sine", amplitude=0.02, wavelength=10.0}'
#: Ref C's 0.1 m step ("echelon"), 5 m into the run (0.5 s at the scenarios' 36 km/h)
STEP_C = 'road={type="step", height=0.1, start=5.0}'
#: Ref E settling band: |x - x_final| <= 2 % of the peak-to-peak of the samples considered
SETTLING_BAND = 0.02
#: Ref E's last front-wheel bump starts at 5.0 s (settling is also measured from there)
LAST_BUMP_E = 5.0
#: step (m, m/s) of the central differences that give Ref C's fuzzy stiffness and damping at rest
AT_REST_STEP = 1e-4


@dataclass
class Table:
    name: str
    columns: list[str]
    rows: list[list] = field(default_factory=list)


@dataclass(frozen=True)
class Study:
    title: str
    run: Callable[[Path, bool], list[Table]]


class Run:
    """One scenario built and executed, with its public columns over the metrics window
    (``cosim.run.metrics_start``: the same samples as its ``metrics.json``)."""

    def __init__(self, name: str, overrides=(), duration: float | None = None):
        sets = list(overrides) + ([f"sim.duration={duration}"] if duration else [])
        scenario, source = load(name, sets)
        self.sim: Simulation = build(scenario, source)
        record = execute(self.sim)
        if record.status != "ok":
            raise RuntimeError(f"{name} {sets}: {record.status} ({record.cause})")
        self.cols = in_window(timeseries(self.sim, record), self.sim.metrics_start_s)
        self.t = self.cols["time"]
        self.fs = 1.0 / (self.t[1] - self.t[0])

    def __getitem__(self, signal: str) -> np.ndarray:
        return self.cols.get(signal, np.zeros_like(self.t))


def _pct(before: float, after: float) -> float:
    return 100.0 * (1.0 - after / before) if before else math.nan


def _yes(ok: bool) -> str:
    return "yes" if ok else "no"


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def markdown(table: Table) -> str:
    lines = ["| " + " | ".join(table.columns) + " |", "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in table.rows]
    return "\n".join(lines) + "\n"


def write_table(table: Table, out: Path, study: str) -> None:
    stem = out / f"{study}_{table.name}"
    with stem.with_suffix(".csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(table.columns)
        writer.writerows([["" if v is None else v for v in row] for row in table.rows])
    stem.with_suffix(".md").write_text(markdown(table))


def _save(fig, out: Path, name: str) -> None:
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)


# -- Ref A -------------------------------------------------------------------------------------
#: ``TwoLoopFuzzy``'s default input scaling (3 sigma of the passive car on ISO C), which the
#: hydraulic scenarios use; with ideal actuators its acceleration loops chatter (see NOTES)
_A_3SIGMA = tuple(
    f"controller.{k}={inspect.signature(TwoLoopFuzzy).parameters[k].default}"
    for k in ("ke_z", "kec_z", "ke_phi", "kec_phi")
)
#: the ideal-actuator fuzzy cases: the committed gains, and the 3-sigma defaults
_A_IDEAL, _A_IDEAL_3SIGMA = "fuzzy, ideal actuators", "fuzzy, ideal actuators, 3-sigma gains"
_A_CASES = (  # model, controller label, scenario, overrides
    ("half (linear)", "passive", "half-passive-iso-c-50kmh", ()),
    ("half (linear)", _A_IDEAL, "half-fuzzy-iso-c-50kmh", ()),
    ("half (linear)", _A_IDEAL_3SIGMA, "half-fuzzy-iso-c-50kmh", _A_3SIGMA),
    ("half (linear)", "fuzzy + PID, hydraulic", "half-fuzzy-hydraulic-iso-c-50kmh", ()),
    ("multibody (MuJoCo)", "passive", "multibody-passive-iso-c-50kmh", ()),
    ("multibody (MuJoCo)", "fuzzy + PID, hydraulic", "multibody-fuzzy-iso-c-50kmh", ()),
)  # fmt: skip
_A_ROADS = (("random (ISO C)", ()), ("sine 20 mm, 10 m", (SINE_A,)))
_A_BANDS = (("body (0.5-2 Hz)", 0.5, 2.0), ("wheel hop (7-15 Hz)", 7.0, 15.0))
#: content of the heave acceleration above this (Hz): the period-two chatter of an acceleration
#: loop with a gain above 1, at half the scenarios' 1 kHz exchange rate
_A_CHATTER_HZ = 250.0


def _band_peak(run: Run, signal: str, lo: float, hi: float) -> float:
    f, p = psd(run[signal], run.fs)
    return float(np.sqrt(p[(f >= lo) & (f <= hi)].max()))


def _tradeoff(run: Run) -> tuple[float, float, float, float]:
    """The trade-off of a run, each at its worst corner: RMS suspension travel (m), RMS dynamic
    tire load over the static load, peak and RMS actuator force (N)."""
    corners = tuple(run.sim.corners) or ("",)
    static = run.sim.plant.static_tire_load
    travel = max(rms(run[corner_signal("susp_travel", c)]) for c in corners)
    tire = max(tire_load_ratio_rms(run[corner_signal("tire_load", c)], static[c]) for c in corners)
    forces = [run[corner_signal("act_force", c)] for c in corners]
    return travel, tire, max(float(np.abs(f).max()) for f in forces), max(map(rms, forces))


#: the trade-off columns written beside every comfort number (worst corner)
TRADEOFF_COLUMNS = ["passive travel RMS (m)", "active travel RMS (m)",
                    "passive tire-load ratio RMS", "active tire-load ratio RMS",
                    "active peak |force| (N)", "active RMS force (N)"]  # fmt: skip


def _tradeoff_cells(base: Run, run: Run) -> list[float]:
    (p_travel, p_tire, _, _), (a_travel, a_tire, peak, force) = _tradeoff(base), _tradeoff(run)
    return [p_travel, a_travel, p_tire, a_tire, peak, force]


def _tradeoff_table(case: str, pairs: list[tuple]) -> Table:
    """The trade-off of each ``(case value, passive run, active run)``, worst corner."""
    table = Table("tradeoff", [case, *TRADEOFF_COLUMNS])
    for value, base, run in pairs:
        table.rows.append([value, *_tradeoff_cells(base, run)])
    return table


def study_a(out: Path, quick: bool) -> list[Table]:
    duration = 4.0 if quick else None
    runs = {
        (model, ctrl, road): Run(name, [*sets, *case_sets], duration)
        for model, ctrl, name, case_sets in _A_CASES
        for road, sets in _A_ROADS
    }
    rms_t = Table(
        "rms",
        ["model", "road", "signal", "controller", "passive RMS", "active RMS", "reduction %",
         *TRADEOFF_COLUMNS, "published claim", "ours agrees"],
    )  # fmt: skip
    spec_t = Table(
        "spectrum_peaks",
        ["model", "road", "band", "controller", "passive peak", "active peak", "reduction %",
         "published claim", "ours agrees"],
    )  # fmt: skip
    for (model, ctrl, road), run in runs.items():
        if ctrl == "passive":
            continue
        base = runs[(model, "passive", road)]
        tradeoff = _tradeoff_cells(base, run)
        for signal, unit in (("heave_acc", "m/s^2"), ("pitch_acc", "rad/s^2")):
            p, a = rms(base[signal]), rms(run[signal])
            rms_t.rows.append(
                [model, road, f"{signal} ({unit})", ctrl, p, a, _pct(p, a), *tradeoff,
                 "active RMS below passive", _yes(a < p)]
            )  # fmt: skip
        if road.startswith("random"):
            for band, lo, hi in _A_BANDS:
                p, a = _band_peak(base, "heave_acc", lo, hi), _band_peak(run, "heave_acc", lo, hi)
                spec_t.rows.append(
                    [model, road, band, ctrl, p, a, _pct(p, a), "active peak lower",
                     _yes(a < p)]
                )  # fmt: skip
    _plot_a(runs, rms_t, out)
    return [rms_t, spec_t, _force_tracking_a(runs, duration), _acceleration_loop_a(runs),
            _valve_saturation_a(runs)]  # fmt: skip


def _rms_above(x: np.ndarray, fs: float, hz: float) -> float:
    """RMS of the part of ``x`` above ``hz`` (DFT bins at and below zeroed, Parseval)."""
    spectrum = np.fft.rfft(x)
    spectrum[np.fft.rfftfreq(len(x), 1.0 / fs) <= hz] = 0.0
    return rms(np.fft.irfft(spectrum, len(x)))


def _chatter_column(road: str) -> str:
    return f"heave_acc RMS above {_A_CHATTER_HZ:g} Hz, {road} (m/s^2)"


def _acceleration_loop_a(runs: dict) -> Table:
    """Per ideal-actuator gain set, the gains of the two acceleration loops closed through the
    ideal actuator (``TwoLoopFuzzy.acceleration_loop_gains``, above 1: period-two chatter) and
    the heave acceleration's RMS above ``_A_CHATTER_HZ`` on each road."""
    table = Table(
        "acceleration_loop",
        ["controller", "heave loop gain", "pitch loop gain",
         *[_chatter_column(road) for road, _ in _A_ROADS]],
    )  # fmt: skip
    for ctrl in (_A_IDEAL, _A_IDEAL_3SIGMA):
        own = [runs[("half (linear)", ctrl, road)] for road, _ in _A_ROADS]
        vehicle = own[0].sim.params.values
        gains = own[0].sim.controller.acceleration_loop_gains(
            vehicle["sprung_mass"], vehicle["pitch_inertia"]
        )
        chatter = [_rms_above(run["heave_acc"], run.fs, _A_CHATTER_HZ) for run in own]
        table.rows.append([ctrl, *gains, *chatter])
    return table


def _valve_saturation_a(runs: dict) -> Table:
    """Per hydraulic case and corner, the share of the time the PID loop's valve voltage sits
    at the actuator's voltage limit, on each road."""
    table = Table(
        "valve_saturation",
        ["model", "corner", *[f"valve at its voltage limit %, {road}" for road, _ in _A_ROADS]],
    )
    for model, ctrl, _, _ in _A_CASES:
        if "hydraulic" not in ctrl:
            continue
        own = [runs[(model, ctrl, road)] for road, _ in _A_ROADS]
        for c in own[0].sim.corners:
            shares = []
            for run in own:
                limit = run.sim.plant.actuator.params.voltage_limit
                at_limit = np.abs(run[f"valve_{c}"]) >= limit * (1.0 - 1e-9)  # clipped there
                shares.append(100.0 * float(np.mean(at_limit)))
            table.rows.append([model, c, *shares])
    return table


#: the force loop's response reported at these frequencies (Hz)
_A_FRF_HZ = ("2", "5", "10")


def _force_tracking_a(runs: dict, duration: float | None) -> Table:
    """Per hydraulic case and corner, the force loop in the car (``cosim.force_loop``, the
    ``cosim actuator`` measurement): the tracking error RMS as a fraction of the demand RMS over
    0-5 Hz and overall in the study's own runs, and with a broadband demand on ISO C (outer
    controller replaced) its 0-5 Hz error, -3 dB bandwidth and response at ``_A_FRF_HZ``."""
    band_hz = force_loop.TRACKING_BAND_HZ
    band = f"0-{band_hz:g} Hz"
    table = Table(
        "force_tracking",
        ["model", "corner", f"{band} error/demand, {_A_ROADS[0][0]}", f"error/demand, "
         f"{_A_ROADS[0][0]}", f"{band} error/demand, {_A_ROADS[1][0]}",
         f"{band} error/demand, broadband", "-3 dB bandwidth (Hz)",
         *[c for f in _A_FRF_HZ for c in (f"|H| {f} Hz", f"phase {f} Hz (deg)")]],
    )  # fmt: skip
    for model, ctrl, name, case_sets in _A_CASES:
        if "hydraulic" not in ctrl:
            continue
        own = [runs[(model, ctrl, road)] for road, _ in _A_ROADS]
        sets = [*case_sets, *([f"sim.duration={duration}"] if duration else [])]
        broadband = force_loop.measure_run(build(*load(name, sets)), broadband=True)
        for c, measured in broadband.items():
            fractions = []
            for run in own:
                demand, force = (run[corner_signal(s, c)] for s in ("act_demand", "act_force"))
                result = force_loop.tracking(demand, force, run.fs, band_hz)
                fractions.append((result["error_fraction_band"], result["error_fraction"]))
            width = measured["bandwidth_3db_hz"]
            points = [measured["at"][f][k] for f in _A_FRF_HZ for k in ("magnitude", "phase_deg")]
            table.rows.append(
                [model, c, *fractions[0], fractions[1][0],
                 measured["tracking"]["error_fraction_band"],
                 f"> {force_loop.DEMAND_BAND_HZ[1]:g}" if width is None else width, *points]
            )  # fmt: skip
    return table


def _plot_a(runs: dict, rms_t: Table, out: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, signal in zip(axes, ("heave_acc", "pitch_acc"), strict=True):
        rows = [r for r in rms_t.rows if r[2].startswith(signal)]
        groups = list(dict.fromkeys((r[0], r[1]) for r in rows))
        x = np.arange(len(groups))
        ax.bar(x - 0.3, [next(r[4] for r in rows if (r[0], r[1]) == g) for g in groups], 0.2,
               label="passive")  # fmt: skip
        for k, ctrl in enumerate(dict.fromkeys(r[3] for r in rows)):
            vals = [next((r[5] for r in rows if (r[0], r[1], r[3]) == (*g, ctrl)), 0.0)
                    for g in groups]  # fmt: skip
            ax.bar(x - 0.1 + 0.2 * k, vals, 0.2, label=ctrl)
        ax.set_xticks(x, [f"{m}\n{r}" for m, r in groups], fontsize=7)
        ax.set_title(f"RMS {signal}")
    axes[0].legend(fontsize=7)
    _save(fig, out, "A_rms.png")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, model in zip(axes, ("half (linear)", "multibody (MuJoCo)"), strict=True):
        for (m, ctrl, road), run in runs.items():
            if m == model and road.startswith("random"):
                f, p = psd(run["heave_acc"], run.fs)
                ax.loglog(f[1:], np.sqrt(p[1:]), label=ctrl, lw=0.9)
        ax.set(title=f"{model}, random road", xlabel="Hz",
               ylabel="heave acc ASD (m/s^2/sqrt(Hz))", xlim=(0.3, 50))  # fmt: skip
        ax.legend(fontsize=7)
    _save(fig, out, "A_spectra.png")

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, road in zip(axes, [r for r, _ in _A_ROADS], strict=True):
        for ctrl in ("passive", _A_IDEAL):
            run = runs[("half (linear)", ctrl, road)]
            ax.plot(run["heave_vel"], run["heave_acc"], lw=0.5, label=ctrl)
        ax.set(title=f"half car, {road}: phase plot", xlabel="heave velocity (m/s)",
               ylabel="heave acceleration (m/s^2)")  # fmt: skip
        ax.legend(fontsize=7)
    _save(fig, out, "A_phase.png")

    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for signal, ax in zip(("heave", "pitch", "heave_acc"), axes, strict=True):
        for ctrl in ("passive", _A_IDEAL, "fuzzy + PID, hydraulic"):
            run = runs[("half (linear)", ctrl, "random (ISO C)")]
            ax.plot(run.t, run[signal], lw=0.7, label=ctrl)
        ax.set_ylabel(signal)
    axes[0].set_title("half car, random road (ISO C, 50 km/h)")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t (s)")
    _save(fig, out, "A_time.png")


# -- Ref B -------------------------------------------------------------------------------------
_B_SPEEDS = (20.0, 30.0, 40.0, 45.0)
_B_SIGNALS = (
    ("heave", "body displacement (m)"),
    ("wheel_f", "front wheel displacement (m)"),
    ("pitch", "pitch (rad)"),
)


def study_b(out: Path, quick: bool) -> list[Table]:
    duration = 2.5 if quick else None
    runs = {
        (ctrl, v): Run(f"half-b-{ctrl}-bump-20kmh", [f"drive.speed_kmh={v}"], duration)
        for ctrl in ("passive", "lqr")
        for v in _B_SPEEDS
    }
    bump = Table(
        "bump",
        ["speed km/h", "signal", "passive max |x|", "LQR max |x|", "passive p2p", "LQR p2p",
         "p2p reduction %", "published claim", "ours agrees"],
    )  # fmt: skip
    for v in _B_SPEEDS:
        for signal, label in _B_SIGNALS:
            p, a = runs[("passive", v)][signal], runs[("lqr", v)][signal]
            pp, ap = peak_to_peak(p), peak_to_peak(a)
            bump.rows.append(
                [v, label, float(np.abs(p).max()), float(np.abs(a).max()), pp, ap, _pct(pp, ap),
                 "LQR oscillation below passive", _yes(ap < pp)]
            )  # fmt: skip
    speed = Table(
        "speed", ["signal", "controller", "speed of largest max |x| (km/h)", "published claim",
                  "ours agrees"]
    )  # fmt: skip
    lowest = min(_B_SPEEDS)
    for signal, label in _B_SIGNALS:
        for ctrl in ("passive", "lqr"):
            worst = max(_B_SPEEDS, key=lambda v: np.abs(runs[(ctrl, v)][signal]).max())
            speed.rows.append(
                [label, ctrl, worst, f"largest at the lowest speed ({lowest:g} km/h)",
                 _yes(worst == lowest)]
            )  # fmt: skip
    tradeoff = _tradeoff_table(
        "speed km/h", [(v, runs[("passive", v)], runs[("lqr", v)]) for v in _B_SPEEDS]
    )
    lumped = runs[("passive", 20.0)].sim.plant.lumped
    mode_t, shape_t = _modes_b(lumped, quick)
    _plot_b(runs, lumped, out)
    return [bump, tradeoff, speed, mode_t, shape_t]


def _modes_b(lumped, quick: bool) -> tuple[Table, Table]:
    """Damped twin modes, undamped ``K, M`` modes, and the MuJoCo lumped model's FD modes."""
    damped = [m for m in modes(lumped) if m.damped_hz > 0]
    fd = {}
    if not quick:
        scenario, source = load("half-b-passive-bump-20kmh", ["sim.engine=mujoco"])
        lin = linearize_scenario(scenario, source)
        groups = dof_groups(lin.states[: lin.mass.shape[0]], lumped)
        fd = {r["twin_dof"]: r for r in match_modes(lumped, state_modes(lin.a, lin.mass, groups))}
    freq, shapes = conservative_modes(lumped)
    undamped = {lumped.dofs[int(np.argmax(np.diag(lumped.mass) * shapes[:, i] ** 2))]: freq[i]
                for i in range(len(freq))}  # fmt: skip
    table = Table(
        "modes",
        ["dominant DOF", "twin undamped Hz (K, M)", "twin damped-model natural Hz",
         "twin damping ratio", "MuJoCo FD Hz", "MuJoCo FD damping ratio", "FD vs twin %"],
    )  # fmt: skip
    for m in damped:
        r = fd.get(m.dominant_dof, {})
        err = r.get("rel_error_hz")
        table.rows.append(
            [m.dominant_dof, undamped.get(m.dominant_dof), m.undamped_hz, m.damping_ratio,
             r.get("mujoco_hz"), r.get("mujoco_damping_ratio"),
             None if err is None else 100.0 * err]
        )  # fmt: skip
    shape_t = Table("mode_shapes", ["mode Hz (K, M)", *lumped.dofs])
    for i in range(len(freq)):
        col = shapes[:, i] / shapes[np.argmax(np.abs(shapes[:, i])), i]
        shape_t.rows.append([float(freq[i]), *map(float, col)])
    return table, shape_t


def _plot_b(runs: dict, lumped, out: Path) -> None:
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for (signal, label), ax in zip(_B_SIGNALS, axes, strict=True):
        for ctrl in ("passive", "lqr"):
            run = runs[(ctrl, 20.0)]
            ax.plot(run.t, run[signal], label=ctrl)
        ax.set_ylabel(label, fontsize=8)
    axes[0].set_title("Ref B: 50 mm x 2 m bump at 20 km/h")
    axes[0].legend()
    axes[-1].set_xlabel("t (s)")
    _save(fig, out, "B_time.png")
    freq, shapes = conservative_modes(lumped)
    fig, axes = plt.subplots(1, len(freq), figsize=(3 * len(freq), 3), sharey=True)
    for i, ax in enumerate(axes):
        col = shapes[:, i] / shapes[np.argmax(np.abs(shapes[:, i])), i]
        ax.bar(lumped.dofs, col)
        ax.set_title(f"{freq[i]:.3g} Hz")
        ax.tick_params(axis="x", labelsize=7)
    _save(fig, out, "B_mode_shapes.png")


# -- Ref C -------------------------------------------------------------------------------------
#: Ref C's printed gains GE, GC, GU as overrides
_C_PRINTED = tuple(f"controller.{k}={v}" for k, v in REF_C_PRINTED_GAINS.items())
#: the source read literally: deflection z - w fed as is (positive feedback with u up on the
#: body) and the force sets as printed (a standing force at rest); see controllers/fuzzy.py
_C_LITERAL = (*_C_PRINTED, "controller.deflection='extension'", "controller.output_sets='printed'")
_C_CTRLS = (  # label, scenario key, overrides
    ("passive", "passive", ()),
    ("sky-hook reference", "skyhook", ()),
    ("fuzzy", "fuzzy", ()),
    ("fuzzy, printed gains", "fuzzy", _C_PRINTED),
    ("fuzzy, source read literally", "fuzzy", _C_LITERAL),
)
_C_ROADS = (("sine 0.1 m, 1 Hz", ()), ("step 0.1 m", (STEP_C,)))
#: Ref C's force bound: the source's sine-road force stays within about ±2000 N
FORCE_LIMIT_C = 2000.0
#: Ref C's peak control force on the step road (N), about
PEAK_FORCE_STEP_C = 1600.0
_C_PUBLISHED = {
    ("sine 0.1 m, 1 Hz", "fuzzy"): f"force within about ±{FORCE_LIMIT_C:g} N",
    ("step 0.1 m", "fuzzy"): f"peak force about {PEAK_FORCE_STEP_C:g} N",
}
#: how "about" is read: the sine's peak within 10 % above the bound, the step's within 20 %
_C_BOUND_MARGIN, _C_PEAK_TOLERANCE = 0.1, 0.2


def study_c(out: Path, quick: bool) -> list[Table]:
    duration = 2.0 if quick else None
    runs = {
        (road, label): Run(f"quarter-c-{key}-sine-1hz", [*sets, *case_sets], duration)
        for road, sets in _C_ROADS
        for label, key, case_sets in _C_CTRLS
    }
    resp = Table(
        "response",
        ["road", "controller", "RMS acc (m/s^2)", "reduction %", "peak |acc| (m/s^2)",
         "RMS deflection (m)", "peak |deflection| (m)", "RMS road force (N)", "RMS force (N)",
         "peak |force| (N)", "published"],
    )  # fmt: skip
    for (road, label), run in runs.items():
        acc, defl, force = run["heave_acc"], run["susp_travel"], run["act_force"]
        p_acc = rms(runs[(road, "passive")]["heave_acc"])
        resp.rows.append(
            [road, label, rms(acc), _pct(p_acc, rms(acc)), float(np.abs(acc).max()), rms(defl),
             float(np.abs(defl).max()), rms(run["tire_load"]), rms(force),
             float(np.abs(force).max()), _C_PUBLISHED.get((road, label), "")]
        )  # fmt: skip
    claims = Table("claims", ["road", "published claim", "ours", "ours agrees"])
    for road, _ in _C_ROADS:
        r = {label: runs[(road, label)] for label, _, _ in _C_CTRLS}
        acc = {k: rms(v["heave_acc"]) for k, v in r.items()}
        defl = {k: rms(v["susp_travel"]) for k, v in r.items()}
        peak_f = float(np.abs(r["fuzzy"]["act_force"]).max())
        claims.rows.append(
            [road, "fuzzy RMS acceleration below passive",
             f"{acc['fuzzy']:.3g} vs {acc['passive']:.3g}", _yes(acc["fuzzy"] < acc["passive"])]
        )  # fmt: skip
        claims.rows.append(
            [road, "fuzzy RMS acceleration below sky-hook",
             f"{acc['fuzzy']:.3g} vs {acc['sky-hook reference']:.3g}",
             _yes(acc["fuzzy"] < acc["sky-hook reference"])]
        )  # fmt: skip
        if road.startswith("sine"):
            d_below = defl["fuzzy"] < min(defl["passive"], defl["sky-hook reference"])
            claims.rows.append(
                [road, "fuzzy RMS deflection below passive and sky-hook",
                 f"{defl['fuzzy']:.3g} vs {defl['passive']:.3g} / "
                 f"{defl['sky-hook reference']:.3g}", _yes(d_below)]
            )  # fmt: skip
            bound = (1.0 + _C_BOUND_MARGIN) * FORCE_LIMIT_C
            claims.rows.append(
                [road, f"fuzzy force within about ±{FORCE_LIMIT_C:g} N (read: peak <= "
                 f"{bound:g} N)", f"peak {peak_f:.4g} N", _yes(peak_f <= bound)]
            )  # fmt: skip
        else:
            claims.rows.append(
                [road, f"fuzzy peak force about {PEAK_FORCE_STEP_C:g} N (read: within "
                 f"{100 * _C_PEAK_TOLERANCE:g} %)", f"peak {peak_f:.4g} N",
                 _yes(abs(peak_f - PEAK_FORCE_STEP_C) <= _C_PEAK_TOLERANCE * PEAK_FORCE_STEP_C)]
            )  # fmt: skip
    _plot_c(runs, out)
    return [resp, claims, _at_rest_c(runs)]


def _at_rest_c(runs: dict) -> Table:
    """The passive suspension's stiffness and damping, and for each fuzzy reading its gains, its
    force at rest and the stiffness and damping it adds there (``-dF/dx`` and ``-dF/dv`` of the
    controller's force up on the body against the extension and its rate, central differences
    of ``AT_REST_STEP``): positive adds to the passive spring and damper."""
    table = Table(
        "at_rest",
        ["controller", "deflection read", "output sets", "GE", "GC", "GU", "force at rest (N)",
         "stiffness at rest (N/m)", "damping at rest (N s/m)"],
    )  # fmt: skip
    road = _C_ROADS[0][0]
    vehicle = runs[(road, "passive")].sim.params.values
    table.rows.append(["passive suspension", None, None, None, None, None, 0.0,
                       vehicle["spring_rate"], vehicle["damping"]])  # fmt: skip
    h = AT_REST_STEP
    for label, key, _ in _C_CTRLS:
        if key != "fuzzy":
            continue
        sim = runs[(road, label)].sim
        flc = sim.controller
        stiffness = -(_force_up(flc, h, 0.0) - _force_up(flc, -h, 0.0)) / (2 * h)
        damping = -(_force_up(flc, 0.0, h) - _force_up(flc, 0.0, -h)) / (2 * h)
        table.rows.append(
            [label, flc.deflection, sim.scenario.controller.output_sets, flc.ge, flc.gc, flc.gu,
             _force_up(flc, 0.0, 0.0), stiffness, damping]
        )  # fmt: skip
    return table


def _force_up(controller, travel: float, travel_rate: float) -> float:
    """A quarter-car controller's force up on the body (N) at one travel (m) and its rate."""
    return controller.step(0.0, [travel, travel_rate], 0.0)[0]


def _plot_c(runs: dict, out: Path) -> None:
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    signals = (("heave_acc", "acc (m/s^2)"), ("susp_travel", "deflection (m)"),
               ("act_force", "force (N)"))  # fmt: skip
    for j, (road, _) in enumerate(_C_ROADS):
        for i, (signal, label) in enumerate(signals):
            for ctrl, _, _ in _C_CTRLS:
                run = runs[(road, ctrl)]
                axes[i, j].plot(run.t, run[signal], lw=0.9, label=ctrl)
            axes[i, j].set_ylabel(label)
        axes[0, j].set_title(f"Ref C, {road}")
        axes[-1, j].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7)
    _save(fig, out, "C_time.png")


# -- Ref D -------------------------------------------------------------------------------------
_D_INPUTS = (
    ("step 0.1 m", "step-36kmh"),
    ("braking case 1", "braking1"),
    ("braking case 2", "braking2"),
)
#: published a_w (m/s^2; the source weighted the vertical acceleration with Wd) and labels
_D_PUBLISHED = {
    ("step 0.1 m", "passive"): (1.115, "uncomfortable"),
    ("step 0.1 m", "lqr"): (0.668, "fairly uncomfortable"),
    ("braking case 1", "passive"): (0.9647, "uncomfortable"),
    ("braking case 1", "lqr"): (0.672, "fairly uncomfortable"),
}


def study_d(out: Path, quick: bool) -> list[Table]:
    duration = 3.0 if quick else None
    table = Table(
        "comfort",
        ["input", "spring", "controller", "a_w Wk (m/s^2)", "label (Wk)", "a_w Wd (m/s^2)",
         "label (Wd)", "published a_w (Wd)", "published label", "Wd vs published %",
         "travel RMS (m)", "tire-load ratio RMS", "peak |force| (N)", "RMS force (N)"],
    )  # fmt: skip
    runs = {}
    for inp, key in _D_INPUTS:
        for spring, infix in (("linear", ""), ("air", "air-")):
            for ctrl in ("passive", "lqr"):
                run = runs[(inp, spring, ctrl)] = Run(f"ref-d-{ctrl}-{infix}{key}", (), duration)
                wk, wd = aw(run["heave_acc"], run.fs, "Wk"), aw(run["heave_acc"], run.fs, "Wd")
                pub, pub_label = _D_PUBLISHED.get((inp, ctrl), (None, "not published"))
                versus = None if pub is None else 100.0 * (wd / pub - 1.0)
                table.rows.append(
                    [inp, spring, ctrl, wk, comfort_label(wk), wd, comfort_label(wd), pub,
                     pub_label, versus, *_tradeoff(run)]
                )  # fmt: skip
    fig, axes = plt.subplots(2, len(_D_INPUTS), figsize=(15, 6), sharex="col")
    for j, (inp, _) in enumerate(_D_INPUTS):
        for i, spring in enumerate(("linear", "air")):
            for ctrl in ("passive", "lqr"):
                run = runs[(inp, spring, ctrl)]
                axes[i, j].plot(run.t, run["heave_acc"], lw=0.8, label=ctrl)
            axes[i, j].set(title=f"{inp}, {spring} spring", ylabel="heave acc (m/s^2)")
        axes[-1, j].set_xlabel("t (s)")
    axes[0, 0].legend()
    _save(fig, out, "D_time.png")
    return [table]


# -- Ref E -------------------------------------------------------------------------------------
#: state, signal, unit, published passive p2p, active p2p, improvement %
_E_STATES = (
    ("seat heave", "seat", "m", 0.2082, 0.004255, 97.9),
    ("body heave", "heave", "m", 0.08928, 0.006072, 93.2),
    ("body roll", "roll", "rad", 0.01200, 0.00002447, 99.7),
    ("body pitch", "pitch", "rad", 0.06928, 0.002038, 97.1),
    ("front left wheel", "wheel_fl", "m", 0.1328, 0.03193, 75.9),
    ("front right wheel", "wheel_fr", "m", 0.1326, 0.03192, 75.9),
    ("rear right wheel", "wheel_rr", "m", 0.1576, 0.01728, 89.0),
    ("rear left wheel", "wheel_rl", "m", 0.1599, 0.01729, 89.1),
)
#: published settling times (s): passive, active
_E_SETTLING_PUBLISHED = ("8-10.5", "about 2")


def study_e(out: Path, quick: bool) -> list[Table]:
    duration = 6.0 if quick else None
    passive = Run("full-seat-passive-three-bump", (), duration)
    active = Run("full-seat-supertwisting-three-bump", (), duration)
    p2p = Table(
        "peak_to_peak",
        ["state", "unit", "passive p2p", "active p2p", "improvement %", "published passive",
         "published active", "published improvement %"],
    )  # fmt: skip
    settle = Table(
        "settling",
        ["state", "passive from t=0 (s)", "active from t=0 (s)", "shorter %",
         f"passive after last bump at {LAST_BUMP_E} s",
         f"active after last bump at {LAST_BUMP_E} s",
         "published passive s", "published active s"],
    )  # fmt: skip
    for state, signal, unit, pub_p, pub_a, pub_i in _E_STATES:
        p, a = peak_to_peak(passive[signal]), peak_to_peak(active[signal])
        p2p.rows.append([state, unit, p, a, _pct(p, a), pub_p, pub_a, pub_i])
        tp = settling_time(passive.t, passive[signal], SETTLING_BAND)
        ta = settling_time(active.t, active[signal], SETTLING_BAND)
        lp = settling_time(passive.t, passive[signal], SETTLING_BAND, t_start=LAST_BUMP_E)
        la = settling_time(active.t, active[signal], SETTLING_BAND, t_start=LAST_BUMP_E)
        settle.rows.append([state, tp, ta, _pct(tp, ta), lp, la, *_E_SETTLING_PUBLISHED])
    fig, axes = plt.subplots(4, 2, figsize=(11, 9), sharex=True)
    for ax, (state, signal, unit, *_) in zip(axes.T.ravel(), _E_STATES, strict=True):
        ax.plot(passive.t, passive[signal], lw=0.8, label="passive")
        ax.plot(active.t, active[signal], lw=0.8, label="super-twisting")
        ax.set_title(state, fontsize=9)
        ax.set_ylabel(unit)
    axes[0, 0].legend(fontsize=7)
    _save(fig, out, "E_time.png")
    tradeoff = _tradeoff_table("road", [("three bumps", passive, active)])
    tradeoff.columns += ["active seat peak |force| (N)", "active seat RMS force (N)"]
    seat_force = active["act_force_seat"]
    tradeoff.rows[0] += [float(np.abs(seat_force).max()), rms(seat_force)]
    road = passive.sim.road
    bumps = Table("input", ["road", "bump height (m)", "bump duration (s)", "speed (km/h)"])
    bumps.rows.append([road.name, road.amplitude, road.bump_duration, 3.6 * road.speed])
    return [p2p, tradeoff, settle, bumps]


def study_road(out: Path, quick: bool) -> list[Table]:
    """The road-driving study (``cosim.reproduce_road``), its tables as ``Table``."""
    return [Table(*table) for table in reproduce_road.study(out, quick)]


STUDIES: dict[str, Study] = {
    "A": Study("Ref A: half car, two-loop fuzzy control (linear half car and multibody)", study_a),
    "B": Study("Ref B: sedan half car, passive vs LQR, single bump; modes", study_b),
    "C": Study("Ref C: quarter car, passive / sky-hook reference / fuzzy", study_c),
    "D": Study("Ref D: LQR half car with air spring, ISO 2631-1 comfort", study_d),
    "E": Study("Ref E: 8-DOF full car with seat, super-twisting sliding mode", study_e),
    "R": Study(reproduce_road.TITLE, study_road),
}


def reproduce(study: str, out_dir, quick: bool = False) -> dict:
    """Run ``study`` (a key of ``STUDIES``), write its tables and figures into ``out_dir``;
    returns ``{"study", "title", "tables": {name: [row dicts]}, "figures": [file names]}``."""
    if study not in STUDIES:
        raise InputError(None, "study", f"unknown study {study!r} (known: {', '.join(STUDIES)})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables = STUDIES[study].run(out, quick)
    for table in tables:
        write_table(table, out, study)
    return {
        "study": study,
        "title": STUDIES[study].title,
        "tables": {
            t.name: [dict(zip(t.columns, row, strict=True)) for row in t.rows] for t in tables
        },
        "figures": sorted(p.name for p in out.glob(f"{study}_*.png")),
    }


# -- docs/results.md ---------------------------------------------------------------------------
_HEADER = """# Reproduced results of the five reference studies, and the car on the road

Generated by `cosim reproduce all --out docs/results` (`cosim.reproduce.write_results_page`):
every table below is a file in `docs/results/` written by the command, beside the values the
sources publish (restated in the tables and in each study's notes; the studies' equations,
parameters and published results are in [the references](references.md)). Every number in the
notes is formatted from the tables. No controller was tuned toward a published number; the
scenarios' controller settings are those committed in `models/scenarios/`, and where they were
tuned (`cosim/tuning.py`) the scenario file states the objective. Trade-off columns (suspension
travel, tire load, actuator force) stand beside each comfort number.
"""

#: a study's tables read back from its CSVs: table name -> rows ``{column: value}``, numbers as
#: floats, empty cells as None, other cells as text
Tables = dict[str, list[dict]]


def _cell(text: str):
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def read_tables(results_dir, study: str) -> Tables:
    """The ``<study>_<table>.csv`` files in ``results_dir`` as ``Tables``."""
    tables = {}
    for path in sorted(Path(results_dir).glob(f"{study}_*.csv")):
        with path.open(newline="") as f:
            rows = [{k: _cell(v) for k, v in row.items()} for row in csv.DictReader(f)]
        tables[path.stem[len(study) + 1 :]] = rows
    return tables


def _g(x: float, digits: int = 2) -> str:
    """``x`` rounded to ``digits`` significant digits, in plain notation (7400, 0.022)."""
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    places = digits - 1 - math.floor(math.log10(abs(x)))
    return f"{round(x, places):.{max(0, places)}f}"


def _span(values, digits: int = 2) -> str:
    """``lo-hi`` of ``values`` (``lo to hi`` when ``lo`` is negative; one number when both
    round alike)."""
    lo, hi = _g(min(values), digits), _g(max(values), digits)
    return lo if lo == hi else f"{lo} to {hi}" if min(values) < 0 else f"{lo}-{hi}"


def _change(percents, what: str) -> str:
    """``percents`` (changes of ``what``, %) as "raises/lowers/changes what by ... %"."""
    if min(percents) > 0:
        return f"raises {what} by {_span(percents)} %"
    if max(percents) < 0:
        return f"lowers {what} by {_span([-p for p in percents])} %"
    return f"changes {what} by {_span(percents)} %"


def _versus(ratio: float) -> str:
    """``ratio`` (ours over a reference) as "N % above" or "N % below"."""
    return f"{_g(abs(100.0 * (ratio - 1.0)))} % {'above' if ratio >= 1.0 else 'below'}"


def _offset(percents) -> str:
    """``percents`` (ours over a reference - 1, %) as "N % above", "N % below" or "-N to +M %
    off"."""
    if min(percents) >= 0:
        return f"{_span(percents)} % above"
    if max(percents) < 0:
        return f"{_span([-p for p in percents])} % below"
    return f"{_span(percents)} % off"


def _one(rows: list[dict], **match) -> dict:
    """The row whose columns equal ``match`` (keys with spaces: pass a dict with ``**``)."""
    return next(r for r in rows if all(r[k] == v for k, v in match.items()))


def _unit_free(label: str) -> str:
    """A signal label without its unit: ``"pitch (rad)"`` -> ``"pitch"``."""
    return label.split(" (")[0]


def _notes_a(t: Tables) -> str:
    random, sine = (road for road, _ in _A_ROADS)
    rms_rows, loop = t["rms"], {r["controller"]: r for r in t["acceleration_loop"]}
    chatter, tuned = loop[_A_IDEAL_3SIGMA], loop[_A_IDEAL]
    heave = [r for r in rms_rows if r["signal"].startswith("heave_acc")]
    sine_3s = _one(heave, road=sine, controller=_A_IDEAL_3SIGMA)
    iso_3s, iso_tuned = (
        _one(heave, road=random, controller=c) for c in (_A_IDEAL_3SIGMA, _A_IDEAL)
    )
    committed = [r for r in rms_rows if r["controller"] != _A_IDEAL_3SIGMA]
    all_lower = all(r["active RMS"] < r["passive RMS"] for r in committed)
    travel = max(r["active travel RMS (m)"] / r["passive travel RMS (m)"] for r in committed)
    tire = {road: [r["active tire-load ratio RMS"] / r["passive tire-load ratio RMS"]
                   for r in committed if r["road"] == road] for road in (random, sine)}  # fmt: skip
    body_band, wheel_band = (band for band, _, _ in _A_BANDS)
    body = [r for r in t["spectrum_peaks"] if r["band"] == body_band]
    wheel = [r for r in t["spectrum_peaks"] if r["band"] == wheel_band]
    body_falls = all(r["reduction %"] > 0.0 for r in body)
    wheel_rises = all(r["reduction %"] < 0.0 for r in wheel)
    wheel_change = _span([abs(r["reduction %"]) for r in wheel])
    tracking = t["force_tracking"]
    overall = 100.0 * max(r[f"error/demand, {random}"] for r in tracking)
    valve_column = f"valve at its voltage limit %, {random}"
    valves = t["valve_saturation"]
    worst = max(valves, key=lambda r: r[valve_column])
    shares = "; ".join(
        f"{model} {_span([r[valve_column] for r in valves if r['model'] == model])} %"
        for model in dict.fromkeys(r["model"] for r in valves)
    )
    demand_lo, demand_hi = force_loop.DEMAND_BAND_HZ
    frf = ", ".join(_A_FRF_HZ[:-1]) + f" and {_A_FRF_HZ[-1]}"
    return f"""Ref A reports figures only ([Ref A](references.md#ref-a-results)). Read: the fuzzy
scaling gains are the project's (the source gives none); `tire_rate_rear` is read as in
[Ref A's Table 3](references.md#ref-a-tire-rate-rear); the electro-hydraulic actuator values
come from the published model named in [the actuator section](references.md#ref-a-actuator)
(`models/params/hydraulic_actuator.toml`); the multibody car is two Ref A half cars side by
side, with the track and CG height assumed in `multibody_ref_a.toml`. With ideal actuators the
controller's 3-sigma input scaling (the hydraulic scenarios' gains) made the acceleration
inputs a loop with no lag: the heave and pitch accelerations respond at once to the force
demanded one exchange earlier, with a loop gain (`TwoLoopFuzzy.acceleration_loop_gains`,
acceleration_loop table) of {_g(chatter["heave loop gain"], 3)} in heave and
{_g(chatter["pitch loop gain"])} in pitch, so the force flipped sign every exchange (a limit
cycle at half the exchange rate) and the heave acceleration on the sine road was
{_versus(sine_3s["active RMS"] / sine_3s["passive RMS"])} passive ("3-sigma gains" rows). The
committed ideal-actuator gains keep that loop gain below 1 ({_g(tuned["heave loop gain"])} in
heave, {_g(tuned["pitch loop gain"])} in pitch) and were tuned by `cosim.tuning.tune_fuzzy` for
the lowest mean heave and pitch RMS ratio to passive over both roads, within bounds on travel,
tire load and force (objective and bounds in `half-fuzzy-iso-c-50kmh.toml`); the hydraulic
actuator's lag breaks the loop, so those rows keep the 3-sigma gains. (On ISO C the chattering
controller's heave RMS is {_versus(iso_3s["active RMS"] / iso_tuned["active RMS"])} the tuned
one's, with {_g(chatter[_chatter_column(random)])} m/s^2 RMS above {_A_CHATTER_HZ:g} Hz that no
real actuator would deliver.) {"Every" if all_lower else "Not every"} committed active case
lowers heave and pitch RMS on both roads{", as the source claims" if all_lower else ""}, at the
cost shown beside it: up to {_g(travel)} times the passive travel (worst corner) and up to
{_g(max(tire[random]))} times the tire load on ISO C (on the sine it
{"falls" if max(tire[sine]) < 1.0 else "rises up to " + _g(max(tire[sine])) + " times"}). The
body-resonance spectrum peak {"falls as claimed" if body_falls else "does not fall everywhere"};
the {wheel_band} peak {"rises" if wheel_rises else "changes by"} {wheel_change} %: a controller
that feeds back body velocity and acceleration only adds no wheel damping, so the source's lower
wheel-hop peak is not reproduced. The force_tracking table measures each hydraulic car's PID
force loop (`cosim actuator`, `cosim.force_loop`): per corner the RMS of demand minus actuator
force at the wheel centre over the demand's, below {force_loop.TRACKING_BAND_HZ:g} Hz (both
low-passed) and overall, in the runs above and with a broadband demand
({force_loop.DEMAND_RMS_N:g} N RMS, {demand_lo:g}-{demand_hi:g} Hz, outer controller replaced)
whose response gives the -3 dB bandwidth and the gain and phase at {frf} Hz. The large overall
errors (up to {_g(overall)} % of the demand RMS) lie above {force_loop.TRACKING_BAND_HZ:g} Hz, in
the fuzzy demand's wheel-hop content: there the piston's motion leaks past the flow feed-forward
(sampled once per exchange, against the hydraulic stiffness) and the valve saturates where the
strut accelerates faster than the spool can follow, most at corner {worst["corner"]} of the
{worst["model"]} car (valve_saturation table, share of the time at the voltage limit on
{random}: {shares})."""


def _notes_b(t: Tables) -> str:
    front_hop = _one(t["modes"], **{"dominant DOF": "wheel_f"})["twin undamped Hz (K, M)"]
    bump = t["bump"]
    lowest = min(r["speed km/h"] for r in bump)
    lqr_lower = all(r["LQR p2p"] < r["passive p2p"] for r in bump)
    column = "speed of largest max |x| (km/h)"
    worst = {_unit_free(r["signal"]): r[column] for r in t["speed"] if r["controller"] == "passive"}
    at_lowest = [s for s, v in worst.items() if v == lowest]
    elsewhere = [f"{s} peaks at {v:g} km/h" for s, v in worst.items() if v != lowest]
    speeds = f"The largest displacement is at {lowest:g} km/h for {' and '.join(at_lowest)}"
    speeds += ", as the source finds" + (
        f"; {', '.join(elsewhere)} (a disagreement, reported as is)." if elsewhere else "."
    )
    errors = [abs(r["FD vs twin %"]) for r in t["modes"] if r["FD vs twin %"] is not None]
    fd = (
        f"The MuJoCo lumped model's finite-difference modes equal the linear twin's to "
        f"{max(errors):.0e} % (the same equations in two solvers)"
        if errors
        else "The MuJoCo lumped model's finite-difference modes were not computed"
    )
    trade = t["tradeoff"]
    travel = [r["active travel RMS (m)"] / r["passive travel RMS (m)"] for r in trade]
    tire = [100 * r["active tire-load ratio RMS"] / r["passive tire-load ratio RMS"] for r in trade]
    force = max(r["active peak |force| (N)"] for r in trade)
    return f"""Ref B reports figures only ([Ref B](references.md#ref-b-results)).
`spring_rate_front` is used as printed ([Table 1](references.md#ref-b-spring-rate-front)),
which puts the front wheel-hop near {_g(front_hop)} Hz; the LQR is the scenario's Bryson
output-weight design (the power of ten of the source's q was lost). LQR lowers the
peak-to-peak of body displacement, front wheel displacement and pitch
{"at every speed, as claimed" if lqr_lower else "not at every speed (bump table)"}. {speeds}
{fd}; the multibody car is not part of Ref B. The price of the LQR (tradeoff table):
{_span(travel)} times the passive suspension travel RMS and a peak force of {force / 1000:g} kN
(the actuator limit) on the bump, while the dynamic tire load falls to {_span(tire)} % of
passive."""


def _notes_c(t: Tables) -> str:
    sine, step = (road for road, _ in _C_ROADS)
    resp = t["response"]

    def row(road: str, controller: str) -> dict:
        return _one(resp, road=road, controller=controller)

    rest = {r["controller"]: r for r in t["at_rest"]}
    passive, literal = rest["passive suspension"], rest["fuzzy, source read literally"]
    printed = rest["fuzzy, printed gains"]
    lit_sine, lit_step = row(sine, "fuzzy, source read literally"), row(step, literal["controller"])
    defl = lit_sine["RMS deflection (m)"] / row(sine, "passive")["RMS deflection (m)"]
    step_acc = lit_step["RMS acc (m/s^2)"] / row(step, "passive")["RMS acc (m/s^2)"]
    printed_beats = all(
        row(road, "fuzzy, printed gains")["reduction %"] > 0 for road in (sine, step)
    )
    fuzzy, sky = row(sine, "fuzzy"), row(sine, "sky-hook reference")
    peak_above = fuzzy["peak |acc| (m/s^2)"] > row(sine, "passive")["peak |acc| (m/s^2)"]
    rms_below = fuzzy["RMS acc (m/s^2)"] < row(sine, "passive")["RMS acc (m/s^2)"]
    step_force = row(step, "fuzzy")["peak |force| (N)"]
    return f"""Ref C's labels "spring"/"damping" are swapped in the source; they are read by units
([Table III.1](references.md#ref-c-table-iii-1)). The rule table is used as printed (it
disagrees with the prose on NB/NS, [Table II.2](references.md#ref-c-table-ii-2)). The step is
an ideal step (no smoothing), so the passive and sky-hook peak accelerations are the spring's
jump k*h/m ({_g(row(step, "passive")["peak |acc| (m/s^2)"], 3)} m/s^2). Two readings decide
the result (`controllers/fuzzy.py`, `QuarterFuzzy`, [the sign reading](references.md#ref-c-sign)).
Sign: the table's force has the sign of its inputs, so fed the deflection z - w as printed,
with u up on the body, it is a negative spring and damper (at_rest table: about
{_g(literal["stiffness at rest (N/m)"])} N/m and {_g(literal["damping at rest (N s/m)"])} N s/m
at rest, against the passive {_g(passive["stiffness at rest (N/m)"], 5)} N/m and
{_g(passive["damping at rest (N s/m)"], 4)} N s/m): the "source read literally" rows, with
{_g(defl)} times the passive deflection and {_g(lit_sine["peak |force| (N)"])} N on the sine and
an acceleration {_versus(step_acc)} passive on the step. The source's own results (force opposing
the motion, deflection below passive) need the deflection and its rate read positive in
compression, which is used. Output sets: the printed force bells are not mirror images
([the output sets](references.md#ref-c-output-sets)), which holds
{_g(literal["force at rest (N)"])} N on the car at rest; the printed negative half is mirrored.
So read, the printed gains (GE = {printed["GE"]:g}, GC = {printed["GC"]:g}, GU =
{printed["GU"]:g}) {"beat" if printed_beats else "do not beat"} passive on both roads ("fuzzy,
printed gains"); the committed gains ("fuzzy") come from `cosim.tuning.tune_fuzzy` with a stated
objective, the mean RMS acceleration ratio to passive over both roads with peak |F| <=
{FORCE_LIMIT_C:g} N and bounds on deflection and road force (details in
`quarter-c-fuzzy-sine-1hz.toml`), not from the source's plots. Differences with the paper: on
the sine the fuzzy acceleration ({_g(fuzzy["RMS acc (m/s^2)"], 3)} m/s^2 RMS) stays
{"above" if fuzzy["RMS acc (m/s^2)"] > sky["RMS acc (m/s^2)"] else "below"} the sky-hook
reference's ({_g(sky["RMS acc (m/s^2)"], 3)}), because a force computed from the deflection and
its rate only acts as a spring and damper beside the passive ones and, unless it softens the
suspension (as the literal reading does), cannot bring the acceleration below the road's own,
while the sky-hook damper to an inertial point can. The fuzzy peak acceleration on the sine
({_g(fuzzy["peak |acc| (m/s^2)"])} m/s^2) {"exceeds" if peak_above else "stays below"} passive
{"although its RMS is lower" if peak_above and rms_below else ""}, and the step's peak force is
{_g(step_force, 3)} N (source about {PEAK_FORCE_STEP_C:g} N): the source's force history is not
reproduced, and no gain was fitted to it."""


def _notes_d(t: Tables) -> str:
    rows = t["comfort"]
    step = _D_INPUTS[0][0]
    braking = [r for r in rows if r["input"] != step]

    def pair(inp: str, spring: str) -> tuple[dict, dict]:
        return tuple(_one(rows, input=inp, spring=spring, controller=c) for c in ("passive", "lqr"))

    pairs = [pair(inp, spring) for inp in dict.fromkeys(r["input"] for r in rows)
             for spring in dict.fromkeys(r["spring"] for r in rows)]  # fmt: skip
    below = all(a[w] < p[w] for p, a in pairs for w in ("a_w Wk (m/s^2)", "a_w Wd (m/s^2)"))
    versus = [r["Wd vs published %"] for r in rows if r["controller"] == "passive"
              and r["input"] != step and r["Wd vs published %"] is not None]  # fmt: skip
    unpublished = list(dict.fromkeys(r["input"] for r in rows if r["published a_w (Wd)"] is None))
    force = max(r["peak |force| (N)"] for r in rows)
    step_pairs = [(p, a) for p, a in pairs if p["input"] == step]
    travel_step = [100 * (a["travel RMS (m)"] / p["travel RMS (m)"] - 1) for p, a in step_pairs]
    tire_step = [100 * (a["tire-load ratio RMS"] / p["tire-load ratio RMS"] - 1)
                 for p, a in step_pairs]  # fmt: skip
    brake_pairs = [(p, a) for p, a in pairs if p["input"] != step]
    travel_brake = [100 * (a["travel RMS (m)"] / p["travel RMS (m)"] - 1) for p, a in brake_pairs]
    travel_mm = [1000 * r["travel RMS (m)"] for r in braking]
    return f"""Ref D gives no vehicle: Ref A's half car is used with the air spring's linearised
rate and a `cg_height` that makes m*h reproduce the source's pitch moments
([Ref D's vehicle](references.md#ref-d-vehicle)). On the half car that is a physically
implausible CG height, kept so that the braking load cases equal the source's. The source
weighted the vertical acceleration with Wd; ISO 2631-1 prescribes Wk for seated vertical comfort,
so both are given and the published column is compared with ours in Wd. The step's ramp and
speed are not given by the source ([the excitations](references.md#ref-d-excitations)).
Active below passive {"holds in every case and in both weightings" if below else "fails somewhere"};
our passive braking case 1 is {_offset(versus)} the published value: the source's road
frequency during braking and its vehicle are not known, and the LQR weights are the scenarios'
(tuned against passive, not toward these values). {" and ".join(unpublished).capitalize()} has no
published a_w ([the braking cases](references.md#ref-d-braking)); its LQR uses the case 1
weights. The trade-off columns: the LQR uses up to {force / 1000:g} kN, its limit; on the step it
{_change(travel_step, "the travel")} and {_change(tire_step, "the tire load")}, while in braking
it {_change(travel_brake, "the travel")} (the braking travel of
{_span(travel_mm)} mm RMS follows from the implausible CG height)."""


def _notes_e(t: Tables) -> str:
    bumps = t["input"][0]
    height = bumps["bump height (m)"]
    p2p = {r["state"]: r for r in t["peak_to_peak"]}
    seat, body = p2p["seat heave"], p2p["body heave"]
    improvement = {s: r["improvement %"] for s, r in p2p.items()}
    wheels = [abs(v) for s, v in improvement.items() if s.endswith("wheel")]
    trade = t["tradeoff"][0]
    travel = trade["active travel RMS (m)"] / trade["passive travel RMS (m)"]
    tire = trade["active tire-load ratio RMS"] / trade["passive tire-load ratio RMS"]
    return f"""Ref E's rear-wheel bump times are garbled; the rear wheels meet the front bumps
wheelbase/speed later ({bumps["speed (km/h)"]:g} km/h assumed, input table;
[the road](references.md#ref-e-road)). Damping values are used as printed. The source's passive
peak-to-peaks cannot come from a {1000 * height:g} mm bump on these parameters: a linear car with
tire and suspension in series does not move the body {_g(1000 * body["published passive"], 3)}
mm nor the seat {_g(1000 * seat["published passive"], 3)} mm
({_g(seat["published passive"] / height)} times the bump height) from such an input; ours are
{_g(1000 * body["passive p2p"])} mm body heave and {_g(1000 * seat["passive p2p"])} mm seat
({_g(seat["passive p2p"] / height)} times the bump), in line with the input, so the improvement
percentages are not comparable either. Our
super-twisting controller (the source's gains, [the controller](references.md#ref-e-controller);
sliding surfaces `s = de + c*e` as documented in `controllers/supertwisting.py`) barely acts on
the wheels with their small gains: their peak-to-peaks change by at most {_g(max(wheels))} %;
seat heave improves {_g(improvement["seat heave"])} %, roll {_g(improvement["body roll"])} %,
heave {_g(improvement["body heave"])} %, pitch {_g(improvement["body pitch"])} %. Settling times
use a band of {100 * SETTLING_BAND:g} % of each record's peak-to-peak about the final value,
measured from t = 0 and from the last front bump ({LAST_BUMP_E:g} s). The super-twisting
controller needs little (tradeoff table: {_g(trade["active peak |force| (N)"])} N peak at the
wheels, {_g(trade["active seat peak |force| (N)"])} N at the seat) and leaves the travel
{_versus(travel)} passive and the tire load {_versus(tire)} passive."""


def _notes_road(t: Tables) -> str:
    return reproduce_road.notes(t, _g)


#: per study: how the source was read and why our numbers differ, formatted from its tables
NOTES: dict[str, Callable[[Tables], str]] = {
    "A": _notes_a,
    "B": _notes_b,
    "C": _notes_c,
    "D": _notes_d,
    "E": _notes_e,
    "R": _notes_road,
}


def study_notes(results_dir, study: str) -> str:
    """``study``'s notes formatted from its tables in ``results_dir``, one paragraph wrapped at
    100 columns."""
    text = " ".join(NOTES[study](read_tables(results_dir, study)).split())
    return textwrap.fill(text, 100, break_long_words=False, break_on_hyphens=False)


def write_results_page(results_dir, page) -> Path:
    """Write ``page`` (Markdown) from the ``<study>_*.md`` tables and ``.png`` figures in
    ``results_dir``, with each study's ``NOTES`` formatted from its ``<study>_*.csv`` tables
    (every number in the notes comes from a table, a published value or a named constant);
    figure links are relative to the page."""
    results, page = Path(results_dir), Path(page)
    rel = Path(os.path.relpath(results.resolve(), page.resolve().parent))
    parts = [_HEADER]
    for key, study in STUDIES.items():
        parts.append(f"\n## {study.title}\n\n{study_notes(results, key)}\n")
        for md in sorted(results.glob(f"{key}_*.md")):
            parts.append(f"\n### {md.stem[2:].replace('_', ' ')}\n\n{md.read_text()}")
        for png in sorted(results.glob(f"{key}_*.png")):
            parts.append(f"\n![{png.stem}]({(rel / png.name).as_posix()})\n")
    page.write_text("".join(parts))
    return page


def main(study: str, out_dir) -> int:
    """``cosim reproduce STUDY --out DIR``: one study, or ``all`` (then also ``DIR.md``, the
    results page). Exit codes: 0 ok, 2 unknown study."""
    keys = list(STUDIES) if study == "all" else [study]
    try:
        for key in keys:
            result = reproduce(key, out_dir)
            print(f"{result['study']}: {len(result['tables'])} tables, "
                  f"{len(result['figures'])} figures -> {out_dir}")  # fmt: skip
    except InputError as exc:
        print(exc, file=sys.stderr)
        return 2
    if study == "all":
        print(write_results_page(out_dir, Path(out_dir).with_suffix(".md")))
    return 0
