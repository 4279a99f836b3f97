"""Nonlinear vs linear: a scenario on its MuJoCo plant against its linear twin (``cosim compare``).

The composition of ``cosim.analysis``; what it runs and writes into ``out_dir``:

- **time histories** (``analysis.time_history``): the scenario with ``sim.engine = "mujoco"`` and
  with ``"linear"`` (``scenario_pair``: same road, speed and controller, both through
  ``cosim.run.build``/``execute``); for the multibody car the twin is the 7-DOF full car derived
  from its K&C (``analysis.twin_mapping``); the controller is the one the scenario builds (an
  LQR keeps its gain). Per signal: RMS error, RMS error over the twin's RMS, max abs error,
  correlation, ``max|mujoco| / max|twin|``, over the run's metrics window;
- **frequency responses** (``analysis.frequency_response``) of the passive car on the four-post
  rig under heave, pitch and roll road patterns: H1 against the ZOH-discretised twin;
- **modes** (``analysis.modes``) of the FD linearisation (``analysis.linearize``) about static
  equilibrium, matched per class to the twin's; for the multibody car also to the
  ``[vehicle]``-table twin (``modes_vehicle_table_twin``: the errors before the K&C mapping);
- **LQR designs** (``lqr``, ``analysis.lqr_comparison``, when the scenario's controller is an
  LQR): the gain designed on the twin against the gain designed on the MuJoCo linearisation;
- **amplitude sweep** (``amplitude_sweep=True``, ``analysis.amplitude_sweep``): ISO 8608
  classes A to E and bumps of 5 to 100 mm, both runs per case; per signal the relative RMS
  error, the first case past 10 % and the causes found in that MuJoCo run (stop engaged, tire
  lift-off, damper knee, valve saturation, kinematic nonlinearity), written also as
  ``amplitude_sweep.csv`` and ``amplitude_sweep.md``;
- ``compare.json``, PNG figures (``analysis.plots``), ``report.md`` (``analysis.report``, from
  the numbers alone) and ``linearization.npz`` with an LQR.
"""

from __future__ import annotations

import json
from pathlib import Path

from cosim.analysis.amplitude_sweep import sweep_amplitudes, write_csv
from cosim.analysis.frequency_response import frequency_responses
from cosim.analysis.linearize import linearize_scenario
from cosim.analysis.lqr_comparison import lqr_comparison
from cosim.analysis.modes import dof_groups, match_modes, state_modes
from cosim.analysis.plots import plot_amplitudes, plot_frf, plot_time_and_psd
from cosim.analysis.report import report_markdown, sweep_markdown
from cosim.analysis.time_history import compared_signals, on_twin, run_columns, signal_stats
from cosim.analysis.twin_mapping import multibody_mapping, multibody_twin
from cosim.run import build, in_window
from cosim.scenario import Scenario, load


def scenario_pair(name_or_path: str, overrides=()) -> tuple[Scenario, Scenario, Path]:
    """The scenario on MuJoCo and on its linear twin (multibody: the full car on the rig)."""
    base = list(overrides)
    nonlinear, source = load(name_or_path, [*base, "sim.engine=mujoco"])
    twin_overrides = [*base, "sim.engine=linear", "vehicle.spring=linear"]
    if nonlinear.vehicle.model == "multibody":
        twin_overrides += ["vehicle.model=full", "vehicle.test_mode=rig"]
    linear, _ = load(name_or_path, twin_overrides)
    return nonlinear, linear, source


def compare(name_or_path: str, out_dir, overrides=(), amplitude_sweep=False) -> dict:
    """Run the comparison (module docstring); write ``compare.json``, figures and ``report.md``
    into ``out_dir`` and return what ``compare.json`` holds."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    nonlinear, linear, source = scenario_pair(name_or_path, overrides)
    sim_mj, sim_tw = build(nonlinear, source), build(linear, source)
    mapping = None
    if nonlinear.vehicle.model == "multibody":
        mapping = multibody_mapping(sim_mj.params, out)
        vehicle_table_twin = sim_tw.plant.lumped
        sim_tw = on_twin(sim_tw, multibody_twin(sim_mj.params, mapping))
    cols_mj, status_mj = run_columns(sim_mj)
    cols_tw, status_tw = run_columns(sim_tw)
    n = min(len(cols_mj["time"]), len(cols_tw["time"]))
    lumped = sim_tw.plant.lumped
    names = [
        s
        for s in compared_signals(sim_tw.corners, "roll" in lumped.dofs)
        if s in cols_mj and s in cols_tw
    ]
    cols_mj = {k: v[:n] for k, v in cols_mj.items()}
    cols_tw = {k: v[:n] for k, v in cols_tw.items()}
    s = nonlinear.sim
    start = sim_mj.metrics_start_s  # the run's metrics window (cosim.run.metrics_start)
    stats_mj, stats_tw = in_window(cols_mj, start), in_window(cols_tw, start)
    result: dict = {
        "scenario": nonlinear.name,
        "model": nonlinear.vehicle.model,
        "twin_model": lumped.model,
        "params": sim_mj.params.name,
        "integrator": s.integrator,
        "timestep_s": s.timestep,
        "exchange_interval_s": s.interval,
        "duration_s": s.duration,
        "controller": nonlinear.controller.type,
        "status": {"mujoco": status_mj, "linear": status_tw},
        "stats_start_s": start,
        "signals": {name: signal_stats(stats_mj[name], stats_tw[name]) for name in names},
    }
    figures = plot_time_and_psd(cols_mj, cols_tw, names, out)
    frf, curves = frequency_responses(nonlinear, source, lumped)
    result["frf"] = frf
    figures.append(plot_frf(curves, out))
    lin = linearize_scenario(nonlinear, source)
    found = state_modes(lin.a, lin.mass, dof_groups(lin.states[: lin.mass.shape[0]], lumped))
    result["modes"] = match_modes(lumped, found)
    if mapping is not None:
        result["multibody_mapping"] = mapping
        result["modes_vehicle_table_twin"] = match_modes(vehicle_table_twin, found)
    if nonlinear.controller.type == "lqr":
        result["lqr"] = lqr_comparison(nonlinear, source, sim_mj, lin, out)
    if amplitude_sweep:
        sweep = sweep_amplitudes(nonlinear, linear, source, lumped)
        result["amplitude_sweep"] = sweep
        write_csv(sweep, out / "amplitude_sweep.csv")
        (out / "amplitude_sweep.md").write_text("\n".join(sweep_markdown(sweep)) + "\n")
        figures.append(plot_amplitudes(sweep, out))
    result["figures"] = figures
    (out / "compare.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    (out / "report.md").write_text(report_markdown(result))
    return result
