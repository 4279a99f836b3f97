"""The amplitude sweep of ``cosim compare``: where and why the linear twin departs.

Cases (``sweep_cases``), each on the four-post rig at the scenario's speed for
``CASE_DURATION_S``: the ISO 8608 classes A to E (the scenario's seed, 0 when its road is not an
ISO road; each class's mean roughness) and a one-minus-cosine bump ``BUMP_LENGTH_M`` long of each
height in ``BUMP_HEIGHTS_M``. Per case both runs, the MuJoCo plant and the twin (same controller
and actuators), and per compared signal (``time_history.compared_signals``) the relative RMS
error (RMS of MuJoCo minus twin over the twin's RMS) over the case's metrics window
(``cosim.run.metrics_start``). ``roll_acc`` is not excited, and not compared, where the road is
the same on both tracks (the bumps). Per family and signal, the *departure*: the first case, in
increasing amplitude, whose error exceeds ``DEPARTURE_REL_RMS_ERROR``, with the causes found in
that case's MuJoCo run.

Cause detectors, on the MuJoCo run over the same window; each gives the time it first fires
(s) or None, and the causes are listed in that order:

- ``stop engaged``: a strut compressed beyond its bump stop's ``clearance`` or extended beyond
  its rebound stop's (``[multibody.<axle>].bump_stop`` / ``.rebound_stop``). The strut extension
  is the wheel travel ``susp_travel_c`` carried through the corner's motion-ratio table:
  ``e(x) = integral from 0 to x of MR(x') dx'`` (``strut_extension``; MR = -d(strut
  extension)/d(wheel rise), travel extension positive, the chassis-fixed kinematics);
- ``tire lift-off``: a tire's load (static + dynamic) at or below 0 N (the multibody tires only
  push; the lumped model's tire is a linear tendon that pulls too, so it has no such cause);
- ``damper knee``: a strut's extension rate ``strut_vel_c`` beyond the first segment of its
  ``[multibody.<axle>].damper`` table on either side (``damper_knees``);
- ``valve saturation``: a hydraulic actuator's valve command at its voltage limit in more than
  ``VALVE_SATURATION_FRACTION`` of the window's samples;
- ``kinematic nonlinearity``: a wheel travel at which the motion ratio differs from its design
  value by more than ``MOTION_RATIO_CHANGE`` (the strut's table);
- none of these: ``none detected``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.base import corner_signal
from cosim.actuators import HydraulicActuator
from cosim.analysis.time_history import compared_signals, on_twin, signal_stats
from cosim.plants.multibody import MultibodyPlant
from cosim.run import Simulation, build, execute, in_window
from cosim.scenario import BumpRoadCfg, ISORoadCfg, Scenario
from cosim.twin import LumpedModel
from cosim.vehicle import strut, strut_elements
from cosim.vehicle.geometry import axle
from cosim.vehicle.strut_elements import Curve

#: a signal departs from the twin when its relative RMS error exceeds this
DEPARTURE_REL_RMS_ERROR = 0.10
ISO_CLASSES = ("A", "B", "C", "D", "E")
BUMP_HEIGHTS_M = (0.005, 0.010, 0.020, 0.050, 0.100)
BUMP_LENGTH_M = 2.0
BUMP_START_M = 5.0  # m of travel before the front wheels reach the bump
CASE_DURATION_S = 4.0
#: the valve counts as saturated when at its limit in more than this fraction of the samples
VALVE_SATURATION_FRACTION = 0.01
#: the kinematics count as nonlinear where |MR / MR_design - 1| exceeds this
MOTION_RATIO_CHANGE = 0.05
NO_CAUSE = "none detected"


@dataclass(frozen=True)
class Case:
    """One road of the sweep: its ``family`` (``"iso8608"`` or ``"bump"``), ``label`` (the class,
    or the height in mm) and ``[road]`` table."""

    family: str
    label: str
    road: dict


def sweep_cases(scenario: Scenario) -> list[Case]:
    """ISO classes A..E (the scenario's seed and method when its road is ISO 8608) and the bumps,
    each family in increasing amplitude."""
    road = scenario.road
    iso = {"seed": road.seed, "method": road.method} if isinstance(road, ISORoadCfg) else {}
    cases = [Case("iso8608", k, {"type": "iso8608", "class": k, **iso}) for k in ISO_CLASSES]
    return cases + [
        Case("bump", f"{h * 1e3:g} mm", {"type": "bump", "height": h, "length": BUMP_LENGTH_M,
                                        "start": BUMP_START_M})
        for h in BUMP_HEIGHTS_M
    ]  # fmt: skip


def on_road(scenario: Scenario, case: Case) -> Scenario:
    """``scenario`` on the rig with ``case``'s road for ``CASE_DURATION_S`` (its metrics window
    the default one of that road)."""
    cfg = {"iso8608": ISORoadCfg, "bump": BumpRoadCfg}[case.family].model_validate(case.road)
    return scenario.model_copy(
        update={
            "road": cfg,
            "vehicle": scenario.vehicle.model_copy(update={"test_mode": "rig"}),
            "sim": scenario.sim.model_copy(update={"duration": CASE_DURATION_S}),
            "metrics": scenario.metrics.model_copy(update={"start_s": None}),
        }
    )


# -- what the detectors read from the car ----------------------------------------------------


@dataclass(frozen=True)
class CornerLimits:
    """What a corner's detectors compare with (None: the car has no such element)."""

    static_load: float  # N
    lifts_off: bool  # the tire only pushes
    motion_ratio_table: tuple[float, ...] | None = None  # at strut.motion_ratio_travels()
    design_motion_ratio: float | None = None
    elements: strut_elements.StrutElements | None = None


def corner_limits(sim: Simulation) -> dict[str, CornerLimits]:
    """Per corner of ``sim`` (the MuJoCo build), its limits: the multibody car's strut tables
    and stops, damper table from its parameter set; a lumped model its static load alone."""
    plant = sim.plant
    if not isinstance(plant, MultibodyPlant):
        return {c: CornerLimits(plant.static_tire_load[c], False) for c in sim.corners}
    tables = sim.params.tables["multibody"]
    out = {}
    for c in sim.corners:
        setting = plant.spec.struts[c]
        elements = strut_elements.from_axle_table(tables[axle(c)], axle(c), sim.params.path)
        out[c] = CornerLimits(
            plant.static_tire_load[c],
            True,
            setting.motion_ratio_table,
            setting.motion_ratio,
            elements,
        )
    return out


def valve_limit(sim: Simulation) -> float | None:
    """The hydraulic actuators' valve voltage limit (V), None without them."""
    actuator = sim.plant.actuator
    return actuator.params.voltage_limit if isinstance(actuator, HydraulicActuator) else None


# -- detectors ---------------------------------------------------------------------------------


def first_time(t: np.ndarray, fired: np.ndarray) -> float | None:
    """The first time at which ``fired`` holds, None if never."""
    hits = np.flatnonzero(fired)
    return float(t[hits[0]]) if len(hits) else None


def strut_extension(table: tuple[float, ...], travel: np.ndarray) -> np.ndarray:
    """Strut extension (m, from design) at wheel travel ``travel`` (m, extension positive): the
    integral of the motion-ratio ``table`` (linear between its travels, held beyond them, as
    ``strut.motion_ratio_at`` reads it) from 0 to ``travel``."""
    xs, mr = strut.motion_ratio_travels(), np.asarray(table)
    # the integral at each grid travel, from the first: exact trapezoids of a linear MR
    grid = np.concatenate([[0.0], np.cumsum(0.5 * (mr[1:] + mr[:-1]) * np.diff(xs))])
    grid -= np.interp(0.0, xs, grid)  # the grid holds 0; from design
    x = np.asarray(travel, dtype=float)
    inside = np.clip(x, xs[0], xs[-1])
    i = np.clip(np.searchsorted(xs, inside, side="right") - 1, 0, len(xs) - 2)
    dx = inside - xs[i]
    slope = (mr[i + 1] - mr[i]) / (xs[i + 1] - xs[i])
    return (
        grid[i] + mr[i] * dx + 0.5 * slope * dx**2 + mr[np.where(x > xs[-1], -1, 0)] * (x - inside)
    )


def stop_engaged(t, extension, bump: float | None, rebound: float | None) -> float | None:
    """First time the strut ``extension`` (m) is beyond the ``bump`` stop's clearance in
    compression or the ``rebound`` stop's in extension (None: no such stop)."""
    fired = np.zeros(len(t), dtype=bool)
    if bump is not None:
        fired |= -np.asarray(extension) > bump
    if rebound is not None:
        fired |= np.asarray(extension) > rebound
    return first_time(t, fired)


def tire_lift_off(t, load) -> float | None:
    """First time the tire ``load`` (N, static + dynamic) is at or below 0."""
    return first_time(t, np.asarray(load) <= 0.0)


def damper_knees(damper: Curve) -> tuple[float | None, float | None]:
    """The ends of the damper table's first segment on each side, in bump (the last velocity
    < 0 that is not the table's first) and in rebound (the first > 0 that is not its last):
    beyond them the curve changes slope. None where the table has no knee on that side."""
    v = damper.x
    bump = [x for x in v[1:] if x < 0.0]
    rebound = [x for x in v[:-1] if x > 0.0]
    return (bump[-1] if bump else None), (rebound[0] if rebound else None)


def damper_knee(t, strut_vel, damper: Curve) -> float | None:
    """First time the strut extension rate ``strut_vel`` (m/s) is beyond a knee of
    ``damper`` (``damper_knees``)."""
    bump, rebound = damper_knees(damper)
    fired = np.zeros(len(t), dtype=bool)
    if bump is not None:
        fired |= np.asarray(strut_vel) < bump
    if rebound is not None:
        fired |= np.asarray(strut_vel) > rebound
    return first_time(t, fired)


def valve_saturation(t, valve, limit: float) -> float | None:
    """First time the ``valve`` command (V) is at its ``limit``, when it is there in more than
    ``VALVE_SATURATION_FRACTION`` of the samples."""
    at_limit = np.abs(np.asarray(valve)) >= limit
    return first_time(t, at_limit) if at_limit.mean() > VALVE_SATURATION_FRACTION else None


def kinematic_nonlinearity(t, travel, table, design: float) -> float | None:
    """First time the motion ratio at wheel ``travel`` (m) differs from ``design`` by more than
    ``MOTION_RATIO_CHANGE`` (relative)."""
    ratio = np.interp(travel, strut.motion_ratio_travels(), table)
    return first_time(t, np.abs(ratio / design - 1.0) > MOTION_RATIO_CHANGE)


def causes(
    columns: dict[str, np.ndarray], limits: dict[str, CornerLimits], valve: float | None
) -> list[dict]:
    """The causes that fire in the MuJoCo run ``columns`` (the window): per cause its first time
    (s) and the corners where it fires, ordered by that time; ``[]`` when none fires."""
    t = columns["time"]
    found: dict[str, dict[str, float]] = {}  # cause -> {corner: first time}

    def note(cause: str, corner: str, when: float | None) -> None:
        if when is not None:
            found.setdefault(cause, {})[corner] = when

    for c, lim in limits.items():
        travel = columns[corner_signal("susp_travel", c)]
        if lim.lifts_off:
            load = lim.static_load + columns[corner_signal("tire_load", c)]
            note("tire lift-off", c, tire_lift_off(t, load))
        if lim.motion_ratio_table is not None:
            note("kinematic nonlinearity", c, kinematic_nonlinearity(
                t, travel, lim.motion_ratio_table, lim.design_motion_ratio))  # fmt: skip
        e = lim.elements
        if e is not None and (e.bump is not None or e.rebound is not None):
            clearances = [s.clearance if s else None for s in (e.bump, e.rebound)]
            extension = strut_extension(lim.motion_ratio_table, travel)
            note("stop engaged", c, stop_engaged(t, extension, *clearances))
        if e is not None and e.damper is not None:
            strut_vel = columns[corner_signal("strut_vel", c)]
            note("damper knee", c, damper_knee(t, strut_vel, e.damper))
        if valve is not None and corner_signal("valve", c) in columns:
            note("valve saturation", c, valve_saturation(t, columns[corner_signal("valve", c)],
                                                         valve))  # fmt: skip
    rows = [
        {"cause": cause, "first_s": min(at.values()), "corners": sorted(at, key=at.get)}
        for cause, at in found.items()
    ]
    return sorted(rows, key=lambda r: r["first_s"])


def cause_text(found: list[dict]) -> str:
    """``causes`` in words: ``tire lift-off (fl, fr from 0.41 s); ...`` or ``none detected``."""
    if not found:
        return NO_CAUSE
    return "; ".join(
        f"{r['cause']} ({', '.join(r['corners'])} from {r['first_s']:.3g} s)" for r in found
    )


# -- the sweep ---------------------------------------------------------------------------------


def departures(cases: list[dict], names: list[str]) -> dict[str, dict[str, dict | None]]:
    """Per family and signal, the first case (in the order given) whose relative RMS error
    exceeds ``DEPARTURE_REL_RMS_ERROR`` (NaN, a signal not compared, never does): its label,
    error and causes; None when no case does."""
    out: dict[str, dict[str, dict | None]] = {}
    for case in cases:
        family = out.setdefault(case["family"], dict.fromkeys(names))
        for name in names:
            error = case["rel_rms_error"].get(name, math.nan)
            if family[name] is None and error > DEPARTURE_REL_RMS_ERROR:
                family[name] = {"case": case["label"], "rel_rms_error": error,
                                "causes": case["causes"]}  # fmt: skip
    return out


def _same_on_both_tracks(columns: dict[str, np.ndarray]) -> bool:
    """Whether each axle's left and right road inputs are the same (a road that excites no roll)."""
    pairs = [(f"road_{a}l", f"road_{a}r") for a in ("f", "r")]
    return all(np.array_equal(columns[left], columns[right]) for left, right in pairs)


def run_case(
    nonlinear: Scenario, linear: Scenario, source: Path | None, lumped: LumpedModel, case: Case
) -> dict:
    """One case: both runs, per compared signal the relative RMS error and the causes (module
    docstring)."""
    sim_mj = build(on_road(nonlinear, case), source)
    sim_tw = on_twin(build(on_road(linear, case), source), lumped)
    record_mj, record_tw = execute(sim_mj), execute(sim_tw)
    cols_mj, cols_tw = record_mj.columns(), record_tw.columns()
    n = min(len(cols_mj["time"]), len(cols_tw["time"]))
    start = sim_mj.metrics_start_s
    win_mj, win_tw = (in_window({k: v[:n] for k, v in cols.items()}, start)
                      for cols in (cols_mj, cols_tw))  # fmt: skip
    full = "roll" in lumped.dofs and not _same_on_both_tracks(win_mj)
    names = [s for s in compared_signals(sim_tw.corners, full) if s in win_mj and s in win_tw]
    found = causes(win_mj, corner_limits(sim_mj), valve_limit(sim_mj))
    road = np.concatenate([win_mj[corner_signal("road", c)] for c in sim_mj.corners])
    return {
        "family": case.family,
        "label": case.label,
        "road": case.road,
        "road_rms_m": float(np.sqrt(np.mean(road**2))),
        "road_peak_m": float(np.max(np.abs(road))),
        "status": {"mujoco": record_mj.status, "linear": record_tw.status},
        "window_start_s": start,
        "rel_rms_error": {s: signal_stats(win_mj[s], win_tw[s])["rel_rms_error"] for s in names},
        "causes": found,
    }


def sweep_amplitudes(
    nonlinear: Scenario,
    linear: Scenario,
    source: Path | None,
    lumped: LumpedModel,
    cases: list[Case] | None = None,
) -> dict:
    """The sweep (module docstring) of the MuJoCo scenario ``nonlinear`` against ``linear`` run
    on the twin ``lumped``: every case of ``cases`` (default ``sweep_cases``) and the
    departures."""
    cases = sweep_cases(nonlinear) if cases is None else cases
    rows = [run_case(nonlinear, linear, source, lumped, case) for case in cases]
    names = list(dict.fromkeys(s for r in rows for s in r["rel_rms_error"]))
    return {
        "threshold": DEPARTURE_REL_RMS_ERROR,
        "duration_s": CASE_DURATION_S,
        "bump_length_m": BUMP_LENGTH_M,
        "signals": names,
        "cases": rows,
        "departures": departures(rows, names),
    }


def write_csv(sweep: dict, path: Path) -> None:
    """``amplitude_sweep.csv``: one row per case, the road, each signal's relative RMS error
    and the causes in words."""
    names = sweep["signals"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["family", "case", "road_rms_m", "road_peak_m", *names, "causes"])
        for r in sweep["cases"]:
            errors = [f"{r['rel_rms_error'].get(s, math.nan):.6g}" for s in names]
            w.writerow([r["family"], r["label"], f"{r['road_rms_m']:.6g}",
                        f"{r['road_peak_m']:.6g}", *errors, cause_text(r["causes"])])  # fmt: skip
