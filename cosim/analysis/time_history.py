"""Time histories of the MuJoCo plant against its twin: the compared signals and their error
statistics (RMS error, RMS error over the twin's RMS, max abs error, correlation,
``max|mujoco| / max|twin|``) and runs of a built scenario on another twin."""

from __future__ import annotations

import dataclasses

import numpy as np

from controllers.base import corner_signal
from cosim.metrics import rms
from cosim.plants.linear import LinearPlant
from cosim.run import Simulation, execute, timeseries
from cosim.twin import LumpedModel


def compared_signals(corners: tuple[str, ...], full: bool) -> list[str]:
    names = ["heave_acc", "pitch_acc"] + ["roll_acc"] * full
    names += [corner_signal("susp_travel", c) for c in corners]
    return names + [corner_signal("tire_load", c) for c in corners]


def signal_stats(mujoco_signal: np.ndarray, twin_signal: np.ndarray) -> dict[str, float]:
    """Error statistics of one signal against the twin's (see the module docstring)."""
    error = mujoco_signal - twin_signal
    twin_rms = rms(twin_signal)
    return {
        "rms_error": rms(error),
        "rel_rms_error": rms(error) / twin_rms if twin_rms > 0 else float("nan"),
        "max_abs_error": float(np.max(np.abs(error))),
        "correlation": float(np.corrcoef(mujoco_signal, twin_signal)[0, 1]),
        "peak_ratio": float(np.max(np.abs(mujoco_signal)) / np.max(np.abs(twin_signal))),
    }


def on_twin(sim: Simulation, lumped: LumpedModel) -> Simulation:
    """``sim`` (a linear-engine build) with its plant replaced by ``lumped``'s twin (same inputs,
    actuators, command names and controller)."""
    plant = sim.plant
    twin_plant = LinearPlant(
        lumped, sim.inputs, plant.dt, plant.actuator, plant.actuated, plant.command_names
    )
    return dataclasses.replace(sim, plant=twin_plant)


def run_columns(sim: Simulation) -> tuple[dict[str, np.ndarray], str]:
    record = execute(sim)
    return timeseries(sim, record), record.status
