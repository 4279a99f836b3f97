"""``report.md`` of ``cosim compare``: what was run, the statistics, figures, FRFs, modes, the
multibody mapping, the LQR designs, the amplitude sweep and findings in plain sentences, all
from the numbers ``compare.json`` holds."""

from __future__ import annotations

import numpy as np

from cosim.analysis.amplitude_sweep import cause_text
from cosim.analysis.frequency_response import pattern_of
from cosim.analysis.lqr_comparison import DRIFT_RATE

#: a signal whose relative RMS error against the twin exceeds this is flagged in the findings
FLAG_REL_RMS_ERROR = 0.10


def _g(x, digits: int = 4) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def _pct(x: float, digits: int = 3) -> str:
    return f"{x * 100:+.{digits}g} %"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


_MODE_METHOD = (
    "FD linearisation of the MuJoCo model about static equilibrium (`cosim.analysis.linearize`: "
    "`mjd_transitionFD` on an explicit-Euler copy, continuous matrix from the velocity rows of "
    "`(A_d - I)/h`), matched to `cosim.analysis.modes` of the twin by the DOF group holding "
    "most of the mode's kinetic energy (an axle's wheels form one class) and frequency order."
)


def multibody_twin_statement(mapping: dict) -> str:
    """The report's sentence on how the multibody car's twin is derived (``multibody_twin``)."""
    f, b = mapping["front"], mapping["rear"]
    return (
        "- The twin of the multibody car is the 7-DOF full car derived from its K&C: per axle "
        "the wheel-centre spring rate is the K&C wheel rate at design height "
        f"({f['twin_wheel_rate_Npm']:.0f} / {b['twin_wheel_rate_Npm']:.0f} N/m front / rear) "
        "and the unsprung mass the effective (inertial) unsprung mass `m^T M m` of the "
        "unit-rise travel mode, chassis fixed "
        f"({f['twin_unsprung_mass_kg']:.2f} / {b['twin_unsprung_mass_kg']:.2f} kg, against the "
        f"`[vehicle]` corner totals {f['vehicle_table_unsprung_mass_kg']:g} / "
        f"{b['vehicle_table_unsprung_mass_kg']:g} kg); sprung mass, pitch and roll inertia, "
        "wheel-centre damper rates, tire rates and geometry are the set's `[vehicle]` table. It "
        "has no kinematics and no tire damping (the multibody tire damper acts on the absolute "
        "wheel velocity, the pads' velocity is seen by no force)."
    )


def report_markdown(r: dict) -> str:
    """``report.md``: what was run, the statistics, figures, FRF, modes, sweep and findings."""
    status = r["status"]
    lines = [
        f"# Nonlinear vs linear: `{r['scenario']}`",
        "",
        f"- MuJoCo plant: `{r['model']}` model of `{r['params']}`, integrator "
        f"`{r['integrator']}`, timestep {r['timestep_s'] * 1e3:g} ms, exchange "
        f"{r['exchange_interval_s'] * 1e3:g} ms, {r['duration_s']:g} s, controller "
        f"`{r['controller']}` (run {status['mujoco']}).",
        f"- Linear twin: `{r['twin_model']}` state space (`cosim.twin`), ZOH-discretised at the "
        f"same timestep; same road, speed and controller (run {status['linear']}).",
    ]
    if r["model"] == "multibody":
        lines.append(multibody_twin_statement(r["multibody_mapping"]))
    lines += ["", "## Time histories", ""]
    lines += _table(
        ["signal", "RMS error", "rel RMS error", "max abs error", "correlation", "peak ratio"],
        [
            [n, _g(st["rms_error"]), _g(st["rel_rms_error"]), _g(st["max_abs_error"])]
            + [_g(st["correlation"], 6), _g(st["peak_ratio"], 5)]
            for n, st in r["signals"].items()
        ],
    )
    lines += [
        "",
        f"Statistics from t = {r['stats_start_s']:g} s on (the run's metrics window: the road "
        "fades in from level, both models start at rest in static equilibrium). Errors are "
        "MuJoCo minus twin; rel RMS error is over the twin's RMS; peak ratio is "
        "max|MuJoCo| / max|twin|.",
        "",
        "![time histories](time_histories.png)",
        "",
        "![PSD](psd.png)",
        "",
    ]
    frf = r["frf"]
    band = f"{frf['band_hz'][0]:g}-{frf['band_hz'][1]:g} Hz"
    lines += [
        "## Frequency responses",
        "",
        f"Input: {frf['input']}. Estimator: {frf['estimator']}. Reference: {frf['reference']}. "
        f"Differences over {band}.",
        "",
    ]
    lines += _table(
        ["input pattern", "road ->", "max abs diff (dB)", "RMS diff (dB)",
         "twin ZOH vs continuous (dB)"],
        [
            [pattern_of(n), n.split("@")[0], _g(st["max_abs_db_difference"], 3)]
            + [_g(st["rms_db_difference"], 3), _g(st["twin_zoh_vs_continuous_max_db"], 3)]
            for n, st in frf["signals"].items()
        ],
    )  # fmt: skip
    lines += ["", "![FRF](frf.png)", "", "## Modes", "", _MODE_METHOD, ""]
    rows = []
    before = r.get("modes_vehicle_table_twin")
    pending = {}  # per class, the [vehicle]-table twin's rows in frequency order
    for b in before or []:
        pending.setdefault(b["class"], []).append(b)
    for m in r["modes"]:
        row = [m["class"], m["twin_dof"], _g(m["twin_hz"]), _g(m["twin_damping_ratio"], 3)]
        if "mujoco_hz" in m:
            row += [_g(m["mujoco_hz"]), _g(m["mujoco_damping_ratio"], 3)]
            row += [f"{m['mujoco_group']} ({m['energy_fraction']:.2f})"]
            row += [_pct(m["rel_error_hz"]), _pct(m["rel_error_damping"])]
        else:
            row += ["not found", "", "", "", ""]
        if before is not None:
            b = pending[m["class"]].pop(0) if pending.get(m["class"]) else {"twin_hz": None}
            row += [_g(b["twin_hz"]), _pct(b["rel_error_hz"]) if "rel_error_hz" in b else ""]
            row += [_pct(b["rel_error_damping"]) if "rel_error_damping" in b else ""]
        rows.append(row)
    header = ["class", "twin DOF", "twin Hz", "twin zeta", "MuJoCo Hz", "MuJoCo zeta"]
    header += ["MuJoCo group (energy)", "error Hz", "error zeta"]
    if before is not None:
        header += ["`[vehicle]`-table twin Hz", "its error Hz", "its error zeta"]
    lines += _table(header, rows)
    if before is not None:
        lines += [
            "",
            "Twin: the K&C-derived full car (above); the last three columns are the twin of the "
            "set's `[vehicle]` table as it is (nominal unsprung masses and rates), for comparison.",
        ]
    if r["model"] == "multibody":
        lines += ["", "## Multibody car against its twin's parameters", ""]
        rows = []
        for axle, m in r["multibody_mapping"].items():
            rows.append(
                [axle, f"{m['wheel_rate_Npm']:.0f}", f"{m['vehicle_table_wheel_rate_Npm']:.0f}"]
                + [_pct(m["wheel_rate_rel_error"]), f"{m['motion_ratio']:.3f}"]
                + [f"{m['unsprung_mass_gravity_kg']:.2f} / {m['unsprung_mass_inertial_kg']:.2f}"]
                + [f"{m['vehicle_table_unsprung_mass_kg']:g}"]
                + [f"{m['twin_wheel_rate_Npm']:.0f} N/m, {m['twin_unsprung_mass_kg']:.2f} kg"]
                + [f"{m['tire_damping_Nspm']:g} / {m['twin_tire_damping_Nspm']:g}"]
            )
        header = ["axle", "K&C wheel rate (N/m)", "`[vehicle]` (N/m)", "error", "motion ratio"]
        header += ["unsprung mass gravity / inertial (kg)", "`[vehicle]` (kg)", "twin uses"]
        lines += _table(header + ["tire damping / twin (N s/m)"], rows)
        lines += ["", "K&C from `cosim.kinematics.run_kinematics` (files under `kinematics/`)."]
    if "lqr" in r:
        lines += lqr_report(r["lqr"], r["model"])
    if "amplitude_sweep" in r:
        lines += [
            "",
            *sweep_markdown(r["amplitude_sweep"]),
            "",
            "![amplitude sweep](amplitude_sweep.png)",
        ]
    lines += ["", "## Findings", "", *[f"- {s}" for s in findings(r)], ""]
    return "\n".join(lines)


def _modes_text(summary: dict, limit_hz: float = 20.0) -> str:
    modes = [m for m in summary["modes"] if m["undamped_hz"] < limit_hz]
    return ", ".join(
        f"{m['undamped_hz']:.3g} Hz / {m['damping_ratio']:.3g} ({m['group']})" for m in modes
    )


_LQR_CLOSED = {
    "twin_gain_on_twin": "twin gain on the twin (its design model)",
    "mujoco_gain_on_reduced": "MuJoCo gain on the reduced 7-mode model",
    "twin_gain_on_linearisation": "twin gain on the full linearisation",
    "mujoco_gain_on_linearisation": "MuJoCo gain on the full linearisation",
    "full_state_gain_on_linearisation": "7-mode full-state LQR (before the output-feedback "
    "refinement) on the full linearisation",
}
_LQR_RUN_KEYS = (
    ("heave_acc_rms", "heave acc RMS (m/s^2)"),
    ("pitch_acc_rms", "pitch acc RMS (rad/s^2)"),
    ("roll_acc_rms", "roll acc RMS (rad/s^2)"),
    ("susp_travel_rms_mean", "travel RMS, corner mean (m)"),
    ("tire_load_ratio_rms_mean", "dyn. tire load / static, RMS, corner mean"),
    ("act_force_rms_mean", "actuator force RMS, corner mean (N)"),
)


def lqr_report(q: dict, model: str) -> list[str]:
    """The report section of ``lqr_comparison``."""
    lines = ["", "## LQR designed on the MuJoCo plant vs LQR designed on the twin", ""]
    if "skipped" in q:
        return lines + [f"Skipped: {q['skipped']}."]
    lines += [
        "Same weights (" + ", ".join(f"`{k}`" for k in q["weights"]) + "). *Twin*: "
        "`design_gain` on the hand-derived twin the controller runs with (the `[vehicle]`-table "
        f"{'full car' if model == 'multibody' else 'model'}). *MuJoCo*: on the "
        f"{q['n_linearisation_states']}-state `cosim linearize` model of the plant"
    ]
    if "reduction" in q:
        red = q["reduction"]
        kept = ", ".join(f"{m['undamped_hz']:.3g} Hz ({m['group']})" for m in red["kept"])
        extra = ", ".join(f"{m['undamped_hz']:.3g} Hz ({m['group']})" for m in red["unmeasured"])
        lines[-1] += (
            f", reduced by modal truncation to its {len(red['kept'])} body and wheel-hop modes "
            f"({kept}) written in the measured twin states (cond T = {red['cond_t']:.3g}); "
            "the full-state LQR of that model is then refined to the LQR-optimal static feedback "
            f"of the measured states on the model that also keeps the unmeasured modes ({extra})"
        )
        if red["output_feedback"]:
            of = red["output_feedback"]
            lines[-1] += (
                f" (cost {of['cost_start']:.4g} -> {of['cost']:.4g}, {of['iterations']} "
                "iterations, started from the first stabilising of the 7-mode and the twin gain)"
            )
    lines[-1] += (
        f". Relative gain difference ||K_mujoco - K_twin|| / ||K_twin|| = "
        f"{q['gain_rel_difference']:.3g}."
    )
    lines += ["", "Gains `u = -K x` (N per unit state), twin / MuJoCo:", ""]
    rows = []
    for j, state in enumerate(q["states"]):
        rows.append(
            [state]
            + [
                f"{q['gain_twin'][i][j]:.4g} / {q['gain_mujoco'][i][j]:.4g}"
                for i in range(len(q["forces"]))
            ]
        )
    lines += _table(["state", *q["forces"]], rows)
    lines += [
        "",
        "Closed-loop eigenvalues (max real part over all eigenvalues but the surge drift, "
        f"|lambda| < {DRIFT_RATE:g} 1/s; underdamped modes below 20 Hz as frequency / damping "
        "ratio (dominant group)):",
        "",
    ]
    rows = []
    for key, label in _LQR_CLOSED.items():
        if key in q["closed_loop"]:
            c = q["closed_loop"][key]
            rows.append(
                [label, f"{c['max_real_part']:.4g}", "yes" if c["stable"] else "**no**"]
                + [_modes_text(c)]
            )
    lines += _table(["closed loop", "max Re (1/s)", "stable", "modes"], rows)
    runs = q["runs"]
    lines += [
        "",
        "The scenario on the MuJoCo plant (same road, actuators, timestep) with each gain:",
        "",
    ]
    rows = []
    passive = runs["passive"]
    for key, label in _LQR_RUN_KEYS:
        row = [label]
        for name in ("passive", "twin", "mujoco"):
            v = runs[name].get(key)
            text = _g(v)
            if name != "passive" and v is not None and passive.get(key):
                text += f" ({_pct(v / passive[key] - 1.0)})"
            row.append(text)
        rows.append(row)
    rows.append(["status"] + [runs[n]["status"] for n in ("passive", "twin", "mujoco")])
    lines += _table(["metric", "passive", "twin-designed LQR", "MuJoCo-designed LQR"], rows)
    return lines


def findings(r: dict) -> list[str]:
    """Plain sentences on what agrees and what does not, from the numbers."""
    heave = r["signals"]["heave_acc"]
    frf = r["frf"]["signals"]
    worst, gap = max(frf.items(), key=lambda kv: kv[1]["max_abs_db_difference"])
    flagged = {
        name: stats["rel_rms_error"]
        for name, stats in r["signals"].items()
        if not stats["rel_rms_error"] <= FLAG_REL_RMS_ERROR  # NaN too
    }
    out = [
        f"Body (heave) acceleration: rel RMS error {heave['rel_rms_error']:.3g}, correlation "
        f"{heave['correlation']:.6f}.",
        (
            f"**Over {FLAG_REL_RMS_ERROR:.0%} relative RMS error against the twin**: "
            + ", ".join(f"{name} {error:.1%}" for name, error in flagged.items())
            + "."
            if flagged
            else f"Every compared signal is within {FLAG_REL_RMS_ERROR:.0%} relative RMS error "
            "of the twin."
        ),
        f"FRFs: road -> heave_acc within {frf['heave_acc']['max_abs_db_difference']:.3g} dB over "
        f"the band; the largest gap is road ({pattern_of(worst)}) -> {worst.split('@')[0]} "
        f"({gap['max_abs_db_difference']:.3g} dB).",
    ]
    matched = [m for m in r["modes"] if "rel_error_hz" in m]
    if matched:
        w = max(matched, key=lambda m: abs(m["rel_error_hz"]))
        out.append(
            f"Modes: largest frequency error {_pct(w['rel_error_hz'])} "
            f"({w['class']}, {w['twin_dof']})."
        )
    if r["model"] == "multibody":
        f, b = r["multibody_mapping"]["front"], r["multibody_mapping"]["rear"]
        hop = [m for m in matched if m["class"] == "wheel_front"]
        old_hop = [m for m in r["modes_vehicle_table_twin"] if m["class"] == "wheel_front"]
        if hop and old_hop and all("rel_error_hz" in m for m in old_hop):
            out.append(
                "Front wheel hop against the `[vehicle]`-table twin "
                f"({f['vehicle_table_unsprung_mass_kg']:g} kg): "
                + ", ".join(_pct(m["rel_error_hz"]) for m in old_hop)
                + f"; against the K&C twin ({f['twin_unsprung_mass_kg']:.2f} kg): "
                + ", ".join(_pct(m["rel_error_hz"]) for m in hop)
                + "."
            )
        out.append(
            "What the K&C twin still lacks: wheel rates that follow the motion ratios away from "
            f"design (K&C at design {_pct(f['wheel_rate_rel_error'])} front, "
            f"{_pct(b['wheel_rate_rel_error'])} rear against the table), "
            f"{f['tire_damping_Nspm']:g} N s/m tire damping, the linkage masses that move with "
            "the body, soft loop closures, tire contacts that only push, roll about the "
            "kinematic roll centres instead of the CG, and chassis surge/sway/yaw held by tire "
            "friction."
        )
    else:
        out.append(
            "The lumped MuJoCo model is the twin's exact mechanical equivalent (linear tendons, "
            "slide/hinge joints at the CG): what remains is the integrator "
            f"(`{r['integrator']}`) against the exact ZOH discretisation."
        )
    q = r.get("lqr")
    if q and "runs" in q:
        runs, closed = q["runs"], q["closed_loop"]
        base = runs["passive"]["heave_acc_rms"]
        full = {k: closed[f"{k}_gain_on_linearisation"] for k in ("twin", "mujoco")}
        out.append(
            "LQR: the gain designed on the MuJoCo linearisation differs from the twin-designed "
            f"one by {q['gain_rel_difference']:.3g} (relative norm); on the full linearisation "
            f"the twin gain's closed loop has max Re {full['twin']['max_real_part']:.3g} 1/s, "
            f"the MuJoCo gain's {full['mujoco']['max_real_part']:.3g} 1/s; heave acceleration "
            f"RMS against passive: twin-designed {_pct(runs['twin']['heave_acc_rms'] / base - 1)}"
            f", MuJoCo-designed {_pct(runs['mujoco']['heave_acc_rms'] / base - 1)}."
        )
    if "amplitude_sweep" in r:
        out.append(sweep_finding(r["amplitude_sweep"]))
    return out


_FAMILY = {"iso8608": "ISO 8608 class", "bump": "bump height"}


def sweep_markdown(sweep: dict) -> list[str]:
    """The amplitude sweep's section (also ``amplitude_sweep.md``): where each signal departs
    from the twin and why, then every case."""
    limit = sweep["threshold"]
    cases = sweep["cases"]
    lines = [
        "## Amplitude sweep",
        "",
        f"Each case {sweep['duration_s']:g} s on the four-post rig at the scenario's speed, MuJoCo "
        "and twin with the same controller; relative RMS error (MuJoCo minus twin, over the "
        "twin's RMS) over the case's metrics window. ISO 8608 classes A-E (same seed, each "
        f"class's mean roughness) and a {sweep['bump_length_m']:g} m one-minus-cosine "
        "bump of each height. Causes from the MuJoCo run, in the order they first fire: stop "
        "engaged (strut beyond a stop's clearance), tire lift-off (a tire load <= 0 N), damper "
        "knee (strut speed beyond the damper table's first segment), valve saturation (a valve "
        "at its limit > 1 % of the time), kinematic nonlinearity (travel where the motion ratio "
        "is > 5 % off its design value).",
        "",
        f"Where each signal first passes {limit:.0%} relative RMS error:",
        "",
    ]
    families = list(sweep["departures"])
    rows = []
    for name in sweep["signals"]:
        row = [name]
        for family in families:
            d = sweep["departures"][family][name]
            row += (
                [f"{d['case']} ({d['rel_rms_error']:.3g})", cause_text(d["causes"])]
                if d
                else ["not within the sweep", ""]
            )
        rows.append(row)
    header = ["signal"]
    for family in families:
        header += [f"{_FAMILY[family]} (error)", "cause"]
    lines += _table(header, rows)
    lines += ["", "Every case:", ""]
    lines += _table(
        ["road", "road RMS / peak (mm)", *sweep["signals"], "causes"],
        [
            [f"{_FAMILY[c['family']]} {c['label']}",
             f"{c['road_rms_m'] * 1e3:.3g} / {c['road_peak_m'] * 1e3:.3g}"]
            + [_g(c["rel_rms_error"].get(s), 3) for s in sweep["signals"]]
            + [cause_text(c["causes"])]
            for c in cases
        ],
    )  # fmt: skip
    return lines


def sweep_finding(sweep: dict) -> str:
    """One sentence on where ``heave_acc`` departs in each family, and why."""
    parts = []
    for family, signals in sweep["departures"].items():
        d = signals.get("heave_acc")
        parts.append(
            f"{_FAMILY[family]} {d['case']} ({d['rel_rms_error']:.3g}; {cause_text(d['causes'])})"
            if d
            else f"no {_FAMILY[family]} of the sweep"
        )
    return (
        f"Amplitude sweep: heave_acc first passes {sweep['threshold']:.0%} relative RMS error at "
        + " and at ".join(parts)
        + "."
    )
