"""The co-simulation master: the ADAMS/Controls role.

Every communication interval the master reads the plant's measurements, hands the controller the
ones it declared (optionally delayed by whole intervals and with sensor noise), holds the
returned commands over the interval (zero-order hold) while the plant integrates its physics
steps, and records everything into preallocated arrays. It knows nothing about which plant or
controller it drives.
"""

from __future__ import annotations

import gc
import math
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from controllers.base import Controller
from cosim.errors import InputError, SimulationDiverged
from cosim.plants.base import Plant


@dataclass
class Record:
    """Signals at the exchange instants ``time`` (s); rows beyond ``n`` were never reached."""

    time: np.ndarray
    measurements: np.ndarray
    measurement_names: tuple[str, ...]
    commands: np.ndarray
    command_names: tuple[str, ...]
    monitor: np.ndarray
    monitor_names: tuple[str, ...]
    n: int = 0
    status: str = "ok"
    cause: str = ""
    stop_time: float | None = None
    loop_wall_time_s: float = 0.0
    extra: dict = field(default_factory=dict)

    def diverged(self, exc: SimulationDiverged, interval: float) -> None:
        """Mark the run diverged at ``exc.time``, keeping only the exchanges before it (a check
        over a block of samples finds a divergence after it happened)."""
        self.status, self.cause, self.stop_time = "diverged", exc.cause, exc.time
        self.n = min(self.n, math.ceil(exc.time / interval - 1e-9))

    def columns(self) -> dict[str, np.ndarray]:
        """Every recorded signal by name, trimmed to the samples reached."""
        cols = {"time": self.time[: self.n]}
        for names, values in (
            (self.measurement_names, self.measurements),
            (self.command_names, self.commands),
            (self.monitor_names, self.monitor),
        ):
            for j, name in enumerate(names):
                cols.setdefault(name, values[: self.n, j])
        return cols


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived during a run."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


@contextmanager
def interruptible(raise_as=None, once: bool = False):
    """Turn SIGINT and SIGTERM into ``raise_as(signum)`` (default ``Interrupted``) while inside;
    with ``once``, only the first signal raises and later ones wait for the cleanup. Outside the
    main thread (a Dask worker's task thread) signals cannot be caught: there it does nothing
    and the process that owns the thread handles them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raise_as = raise_as or Interrupted
    caught: list[int] = []

    def handler(signum, _frame):
        if not (once and caught):
            caught.append(signum)
            raise raise_as(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextmanager
def paused_gc():
    """Pause Python's cyclic garbage collector while inside. An exchange makes a dozen short
    lists, so generation-0 passes would run every few dozen exchanges; the loop makes no
    reference cycles, and reference counting frees everything it allocates."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


#: displacements whose deviation from static equilibrium cannot exceed 1 m (1 rad for pitch and
#: roll) in a run that has not diverged; every other signal need only be finite (below 1e150)
_DISPLACEMENTS = ("heave", "pitch", "roll", "seat", "wheel", "susp_travel")
_CORNER_SUFFIXES = ("f", "r", "fl", "fr", "rl", "rr")
_FINITE = 1e150
#: exchanges whose measurements the master checks against their bounds at once
BOUNDS_BLOCK = 16
#: ``drive`` calls its progress callback after every exchange k with k % PROGRESS_EVERY == 0
PROGRESS_EVERY = 256


def physical_bounds(names: tuple[str, ...]) -> np.ndarray:
    """Per measurement, the largest |value| a run that has not diverged can show."""

    def base(name: str) -> str:
        head, _, tail = name.rpartition("_")
        return head if tail in _CORNER_SUFFIXES else name

    return np.array([1.0 if base(n) in _DISPLACEMENTS else _FINITE for n in names])


def out_of_bounds(values: np.ndarray, bounds: np.ndarray, names: tuple[str, ...]) -> str:
    """Why ``values`` (measurements ``names``) are not all within ``bounds``: the first four
    out, named."""
    bad = [
        f"{n} = {v:.4g}" for n, v, b in zip(names, values, bounds, strict=True) if not abs(v) <= b
    ]
    return "measurement out of its physical bounds: " + ", ".join(bad[:4])


def bind(names: tuple[str, ...], available: tuple[str, ...], what: str, owner: str) -> np.ndarray:
    """Indices of ``names`` in ``available``; a missing name is a clear input error."""
    missing = [n for n in names if n not in available]
    if missing:
        raise InputError(
            None,
            "controller",
            f"{owner} needs {what} {', '.join(missing)}; the plant has {', '.join(available)}",
        )
    return np.array([available.index(n) for n in names], dtype=int)


class Master:
    """One co-simulation's master-loop state; ``exchange(k)`` is one communication step.

    Exchange k (time ``k * interval``): the plant's measurements into ``record`` row k, the
    finiteness check, the controller on the declared measurements of row ``k - delay_intervals``
    plus sensor noise, the commands and monitor into row k; then (k < n_exchanges) the commands
    are held while the plant advances one interval. Every ``BOUNDS_BLOCK`` exchanges, and at the
    last, the rows since the previous check are checked against ``physical_bounds`` at once; a
    row out of bounds ends the run at its time. The sum of the values the controller is given is
    checked at every exchange (finite only if every value is: values under the bounds of 1e150
    cannot overflow it), so the controller never sees a non-finite value.
    """

    def __init__(
        self,
        plant: Plant,
        controller: Controller,
        duration: float,
        interval: float,
        delay_intervals: int = 0,
        sensor_noise: dict[str, float] | None = None,
        seed: int = 0,
    ):
        self.plant, self.controller, self.interval = plant, controller, interval
        self.n_sub = round(interval / plant.dt)
        self.n_exchanges = round(duration / interval)
        self.delay = delay_intervals
        owner = type(controller).__name__
        self.meas_idx = bind(
            controller.measurements, plant.measurement_names, "measurements", owner
        )
        self.cmd_idx = bind(controller.commands, plant.command_names, "commands", owner)
        n = self.n_exchanges + 1
        n_commands = len(plant.command_names)
        # commands and monitor side by side, written as one row per exchange
        self._outputs = np.zeros((n, n_commands + len(controller.monitor_names)))
        self.record = Record(
            time=np.arange(n) * interval,
            measurements=np.full((n, len(plant.measurement_names)), np.nan),
            measurement_names=plant.measurement_names,
            commands=self._outputs[:, :n_commands],
            command_names=plant.command_names,
            monitor=self._outputs[:, n_commands:],
            monitor_names=controller.monitor_names,
        )
        self.noise = None
        for j, name in enumerate(controller.measurements):
            std = (sensor_noise or {}).get(name, 0.0)
            if std:
                if self.noise is None:
                    self.noise = np.zeros((n, len(self.meas_idx)))
                self.noise[:, j] = np.random.default_rng([seed, j]).normal(0.0, std, n)
        self._scatter = self.cmd_idx.tolist() != list(range(n_commands))
        self._zero_commands = [0.0] * n_commands
        self.bounds = physical_bounds(plant.measurement_names)
        self._has_monitor = bool(controller.monitor_names)
        if not isinstance(controller.monitor, list):
            raise TypeError(f"{owner}.monitor must be a list of floats")
        self._checked = 0  # rows below this one are within bounds
        self.k = 0

    def reset(self) -> None:
        self.plant.reset()
        self.controller.reset()
        self._checked = 0

    def _check_bounds(self, k: int) -> None:
        """Rows ``_checked`` to ``k`` against ``bounds``; the first row out raises."""
        rows = self.record.measurements[self._checked : k + 1]
        within = np.less_equal(np.abs(rows), self.bounds).all(axis=1)
        if not within.all():  # NaN and Inf fail the comparison too
            j = self._checked + int(np.argmin(within))
            cause = out_of_bounds(
                self.record.measurements[j], self.bounds, self.plant.measurement_names
            )
            raise SimulationDiverged(j * self.interval, cause)
        self._checked = k + 1

    def exchange(self, k: int) -> None:
        self.k = k
        rec, plant = self.record, self.plant
        row = rec.measurements[k]
        plant.measure(row)
        if self.delay:
            row = rec.measurements[k - self.delay if k > self.delay else 0]
        seen = row[self.meas_idx]
        if self.noise is not None:
            seen += self.noise[k]
        seen = seen.tolist()
        if not math.isfinite(sum(seen)) or k - self._checked >= BOUNDS_BLOCK - 1:
            self._check_bounds(k)
        commands = self.controller.step(k * self.interval, seen, self.interval)
        if self._scatter:
            scattered = list(self._zero_commands)
            for i, command in zip(self.cmd_idx.tolist(), commands, strict=True):
                scattered[i] = command
            commands = scattered
        self._outputs[k] = commands + self.controller.monitor if self._has_monitor else commands
        rec.n = k + 1
        if k < self.n_exchanges:
            plant.apply(commands)
            plant.advance(self.n_sub)
        else:
            self._check_bounds(k)


def drive(master: Master, progress=None, compiled=None) -> Record:
    """Run ``master`` from reset to its last exchange, a divergence or an interrupt.

    ``compiled`` (``cosim.compiled_exchange.for_master(master)``, for the parts that have a
    compiled form) runs every exchange but the last; ``Master.exchange`` runs the rest, and is
    the reference the compiled exchanges are held to."""
    rec, n_exchanges = master.record, master.n_exchanges
    master.reset()
    start = time.perf_counter()
    try:
        with interruptible(), paused_gc():
            first = 0
            if compiled is not None:
                compiled.drive(progress)
                first = n_exchanges
            for k in range(first, n_exchanges + 1):
                master.exchange(k)
                if progress is not None and k % PROGRESS_EVERY == 0:
                    progress(k / n_exchanges)
    except SimulationDiverged as exc:
        rec.diverged(exc, master.interval)
    except Interrupted as exc:
        rec.status, rec.cause, rec.stop_time = "interrupted", str(exc), master.k * master.interval
        rec.extra["signal"] = exc.signum
    rec.loop_wall_time_s = time.perf_counter() - start
    return rec
