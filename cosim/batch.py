"""Batched co-simulation: N independent cars in one process, stepped together.

The cars (``Simulation``s from ``cosim.run.build``: the same car on N roads, N gain sets, ...)
are split into ``threads`` groups; one worker thread per group runs the master loop for its cars,
a block of exchanges per car at a time. Each car keeps the semantics of ``cosim.loop.run``
(exchange interval, ZOH, delay, sensor noise, preallocated record, divergence check) and its
record is bit-identical to running it alone; a diverged car stops, the others go on. All cars
share one exchange grid: the same exchange interval and duration (physics timesteps may differ).

Threads pay off only where the plant holds the GIL little: MuJoCo releases it inside each
``mj_*`` call, and every release hands it over to the other thread, which then sleeps until it
is back. ``MujocoPlant.advance`` therefore makes one ``mj_step`` per physics step (and
``measure`` one ``mj_forward`` per exchange) with a few microseconds of Python around it.
``bench_batch`` measures the throughput.
"""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor, wait

from cosim import run, scenario
from cosim.errors import SimulationDiverged
from cosim.loop import Interrupted, Master, Record, interruptible


def _run_group(
    cars: list[Master], n_exchanges: int, block: int, stop: threading.Event, start: float
) -> None:
    """Step ``cars`` ``block`` exchanges at a time each until done or ``stop`` is set."""
    active = list(cars)
    for k0 in range(0, n_exchanges + 1, block):
        if stop.is_set() or not active:
            return
        for car in active:
            try:
                for k in range(k0, min(k0 + block, n_exchanges + 1)):
                    car.exchange(k)
            except SimulationDiverged as exc:
                rec = car.record
                rec.status, rec.cause, rec.stop_time = "diverged", exc.cause, exc.time
                rec.loop_wall_time_s = time.perf_counter() - start
        active = [car for car in active if car.record.status == "ok"]
    for car in active:
        car.record.loop_wall_time_s = time.perf_counter() - start


def run_batch(sims: list[run.Simulation], threads: int = 2, block: int = 50) -> list[Record]:
    """Co-simulate ``sims`` together in ``threads`` worker threads; one record per sim, in order.

    A worker steps each of its cars ``block`` exchanges before the next car (``block = 1``: all
    cars exchange by exchange); larger blocks keep a car's data in cache (64 multibody cars:
    about 1.3x the throughput of ``block = 1`` at 50). Records do not depend on ``block``.

    Each record's ``loop_wall_time_s`` is the batch's wall time until that car stopped. SIGINT or
    SIGTERM (main thread only) stops every car at its current exchange with status interrupted.
    """
    if not sims:
        return []
    if threads < 1 or block < 1:
        raise ValueError(f"threads and block must be >= 1, got {threads} and {block}")
    if len({id(s.plant) for s in sims}) < len(sims):
        raise ValueError("each simulation needs its own plant (build one per car)")
    first = sims[0].scenario.sim
    for i, sim in enumerate(sims):
        s = sim.scenario.sim
        if s.interval != first.interval or s.duration != first.duration:
            raise ValueError(
                f"a batch needs one exchange grid: car {i} has exchange interval {s.interval} s "
                f"and duration {s.duration} s, car 0 {first.interval} s and {first.duration} s"
            )
    cars = [run.master(sim) for sim in sims]
    for car in cars:
        car.reset()
    n_exchanges = cars[0].n_exchanges
    n_groups = min(threads, len(cars))
    groups = [cars[g::n_groups] for g in range(n_groups)]
    stop = threading.Event()
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=len(groups), thread_name_prefix="cosim-batch") as pool:
        futures = [pool.submit(_run_group, g, n_exchanges, block, stop, start) for g in groups]
        try:
            with interruptible():
                for future in futures:
                    future.result()
        except Interrupted as exc:
            stop.set()
            wait(futures)
            elapsed = time.perf_counter() - start
            for car in cars:
                rec = car.record
                if rec.status == "ok" and rec.n < n_exchanges + 1:
                    rec.status, rec.cause = "interrupted", str(exc)
                    rec.stop_time, rec.loop_wall_time_s = car.k * car.interval, elapsed
                    rec.extra["signal"] = exc.signum
        finally:
            stop.set()  # a worker that raised stops the others
    return [car.record for car in cars]


def _multibody_batch(n: int, seconds: float) -> list[run.Simulation]:
    sims = []
    for seed in range(n):
        scen, source = scenario.load(
            "multibody-passive-iso-c-50kmh", [f"sim.duration={seconds}", f"road.seed={seed}"]
        )
        sims.append(run.build(scen, source))
    return sims


def bench_batch(
    n_cars: tuple[int, ...] = (1, 8, 64),
    threads: tuple[int, ...] = (1, 2),
    seconds: float | None = None,
    block: int = 50,
) -> dict:
    """Throughput of ``run_batch`` on the multibody passive car (one ISO C road seed per car).

    ``seconds``: simulated time per car; by default 32/N s, at least 0.5 s. Throughput is physics
    steps x cars / wall time (car-steps per second); ``speedup`` is each thread count's
    throughput over the first's, per N. The same built cars are reused for every thread count.
    """
    rows = []
    for n in n_cars:
        duration = seconds if seconds is not None else max(32.0 / n, 0.5)
        sims = _multibody_batch(n, duration)
        car_steps = n * (len(sims[0].inputs.time) - 1)
        rates = {}
        for t in threads:
            wall = time.perf_counter()
            records = run_batch(sims, threads=t, block=block)
            wall = time.perf_counter() - wall
            if any(r.status != "ok" for r in records):
                raise RuntimeError(f"a benchmark car did not finish: {records[0].cause}")
            rates[t] = car_steps / wall
        base = rates[threads[0]]
        rows.append(
            {
                "n_cars": n,
                "duration_s": duration,
                "car_steps": car_steps,
                "car_steps_per_s": rates,
                "speedup": {t: rates[t] / base for t in threads},
            }
        )
    return {
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
        "block": block,
        "rows": rows,
    }
