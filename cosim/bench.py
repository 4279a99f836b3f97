"""Benchmarks, each reported as a ratio measured in one run on this machine.

- co-simulation vs bare ``mj_step``: the master loop with its controller and actuators against a
  plain ``mj_step`` loop over the same compiled model and data (per physics step); the flagship
  also with the master's plain Python exchange instead of the compiled one;
- road driving vs the four-post rig (multibody car, per physics step): the rig's car with its
  contact tires on the road, and the road car of ``multibody_road`` (Magic Formula tires, the
  steering rack held at centre), each against the rig;
- the fuzzy fast path vs ``ControlSystemSimulation.compute()`` (per call);
- recording overhead: pose capture and ``recording.rrd`` for a 20 s multibody run, as a
  fraction of its loop time, and the file's size per simulated second;
- watching live: the flagship's loop time streaming to a loopback rerun gRPC server
  (``cosim run --live``) against the loop without a stream;
- batched co-simulation throughput (car-steps per second) for N = 1, 8, 64 multibody cars on one
  and two threads; sweep parallel efficiency on the local cluster;
- the linear twin: 10 s at 1 kHz of the 8-state half car (open-loop modal recursion);
- the Magic Formula tire in road mode (``cosim/vehicle/tire_force.py``): the road car's step
  with the MF tires against the contact tire, as a fraction of the bare multibody ``mj_step``
  (``scripts/force_element_options.py`` measures the ways to run it that were not chosen).
- a controller FMU: one exchange with the sky-hook as an FMI 2.0 and an FMI 3.0 co-simulation
  FMU (``controllers.fmu``) against the built-in sky-hook (quarter car, per exchange).

Per-step timings are the best of ``COSIM_REPEATS`` runs of ``COSIM_SECONDS`` (co-simulation vs
bare) or of ``REPEATS`` runs,
the two sides of a ratio alternated, so that a burst of background load inflates neither side
alone. ``cosim bench [--out FILE]`` prints a
table and writes ``bench.json``. Nothing here asserts a time.
"""

from __future__ import annotations

import json
import math
import platform
import tempfile
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np

from cosim import display_rate, run, scenario
from cosim.batch import bench_batch
from cosim.loop import drive

REPEATS = 3
#: the co-simulation vs bare ratios: each side the best of this many alternated runs of
#: ``COSIM_SECONDS`` (the speed of a shared machine drifts over seconds; many short runs let
#: both sides meet its fastest phase)
COSIM_REPEATS = 15
COSIM_SECONDS = 0.5

#: (label, built-in scenario, overrides, plain) of the co-simulation cases; ``plain``: the
#: master's Python exchange throughout, not the compiled one (``cosim.compiled_exchange``)
COSIM_CASES = (
    ("lumped half car, passive", "half-passive-iso-c-50kmh", ["sim.engine=mujoco"], False),
    ("multibody, passive", "multibody-passive-iso-c-50kmh", [], False),
    ("multibody, fuzzy + PID + hydraulic", "multibody-fuzzy-iso-c-50kmh", [], False),
    ("multibody, fuzzy + PID + hydraulic, plain exchange", "multibody-fuzzy-iso-c-50kmh", [], True),
    (
        "multibody, fuzzy + PID + hydraulic, Magic Formula tires",
        "multibody-fuzzy-iso-c-50kmh",
        ["vehicle.params=multibody_road"],
        False,
    ),
    ("multibody, LQR", "multibody-passive-iso-c-50kmh", ["controller.type=lqr"], False),
)


def _build(name: str, overrides: list[str], seconds: float) -> run.Simulation:
    scen, source = scenario.load(name, [*overrides, f"sim.duration={seconds}"])
    return run.build(scen, source)


def _bare_step_us(sim: run.Simulation, n_steps: int, sensors_every: int = 1) -> float:
    """Per step, ``n_steps`` plain ``mj_step`` from the plant's reset state; with
    ``sensors_every`` n, MuJoCo computes the sensors on every n-th step only, as the
    co-simulation does (its plants measure once per exchange of n physics steps)."""
    plant = sim.plant
    plant.reset()
    m, d = plant.model, plant.data
    flags = m.opt.disableflags
    without = flags | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    start = time.perf_counter()
    for k in range(n_steps):
        if sensors_every > 1:
            m.opt.disableflags = flags if k % sensors_every == 0 else without
        mujoco.mj_step(m, d)
    elapsed = time.perf_counter() - start
    m.opt.disableflags = flags
    return elapsed / n_steps * 1e6


def _cosim_step_us(sim: run.Simulation, plain: bool = False) -> float:
    """Per physics step, a run of ``sim``: as ``cosim run`` runs it (the compiled exchanges
    where its parts have them, ``cosim.compiled_exchange``), or with ``plain`` the master's
    Python exchange throughout."""
    record = drive(run.master(sim)) if plain else run.execute(sim)
    return record.loop_wall_time_s / (len(sim.inputs.time) - 1) * 1e6


def cosim_vs_bare(seconds: float) -> list[dict]:
    """Per case, the co-simulation's physics step against the bare ``mj_step`` (sensors on
    every step: ``rate_ratio``) and against the bare ``mj_step`` that computes the sensors
    only where the co-simulation measures (``rate_ratio_same_sensors``: the same MuJoCo work,
    so what is left is the co-simulation's own cost)."""
    rows = []
    for label, name, overrides, plain in COSIM_CASES:
        sim = _build(name, overrides, seconds)
        n_steps = len(sim.inputs.time) - 1
        n_sub = round(sim.scenario.sim.interval / sim.plant.dt)
        bare = bare_measuring = cosim = math.inf
        for _ in range(COSIM_REPEATS):
            bare = min(bare, _bare_step_us(sim, n_steps))
            bare_measuring = min(bare_measuring, _bare_step_us(sim, n_steps, n_sub))
            cosim = min(cosim, _cosim_step_us(sim, plain))
        rows.append(
            {
                "case": label,
                "scenario": name,
                "overrides": overrides,
                "plain_exchange": plain,
                "timestep_s": sim.plant.dt,
                "exchange_interval_s": sim.scenario.sim.interval,
                "bare_mj_step_us": bare,
                "bare_mj_step_same_sensors_us": bare_measuring,
                "cosim_step_us": cosim,
                "rate_ratio": bare / cosim,
                "rate_ratio_same_sensors": bare_measuring / cosim,
            }
        )
    return rows


def road_vs_rig(seconds: float) -> dict:
    """The passive ISO C scenario per physics step on the four-post rig, driving the road with
    the same car (contact tires), and driving it with the road car of ``multibody_road``
    (Magic Formula tires). Best of ``REPEATS``, alternated."""
    road = ["vehicle.test_mode=road"]
    sims = {
        "rig": _build("multibody-passive-iso-c-50kmh", [], seconds),
        "road": _build("multibody-passive-iso-c-50kmh", road, seconds),
        "road_mf": _build(
            "multibody-passive-iso-c-50kmh", [*road, "vehicle.params=multibody_road"], seconds
        ),
    }
    best = dict.fromkeys(sims, math.inf)
    for _ in range(REPEATS):
        for key, sim in sims.items():
            best[key] = min(best[key], _cosim_step_us(sim))
    return {
        "rig_step_us": best["rig"],
        "road_step_us": best["road"],
        "road_over_rig": best["road"] / best["rig"],
        "road_mf_step_us": best["road_mf"],
        "road_mf_over_rig": best["road_mf"] / best["rig"],
    }


def recording_overhead(seconds: float = 20.0) -> dict:
    """Pose capture + writing ``recording.rrd`` against the loop time of a multibody run, and
    the file's size per simulated second (MB/s, static part included). The capture (two array
    copies at each scene row, every ``display_stride`` exchanges) is timed on its own, repeated
    as often as the run captures, since it is far below the run-to-run spread of the loop
    time. rerun's first series style imports pandas, a cost of the process (seconds), not of
    the recording: it is paid before the timing."""
    import rerun as rr

    from cosim.recording import write_recording
    from cosim.run_recording import run_data

    rr.SeriesLines(names="warm-up")
    sim = _build("multibody-fuzzy-iso-c-50kmh", [], seconds)
    plant = sim.plant
    stride = display_rate.display_stride(sim.scenario)
    display_rate.capture_scene(sim)
    record = run.execute(sim)
    start = time.perf_counter()
    for k in range(-(-record.n // stride)):
        plant.pose_positions[k] = plant.data.xpos
        plant.pose_quaternions[k] = plant.data.xquat
    capture = time.perf_counter() - start
    start = time.perf_counter()
    data = run_data(sim, record, run.timeseries(sim, record))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "recording.rrd"
        write_recording(path, app_id="cosim-bench", roots={"run": data})
        size = path.stat().st_size
    writing = time.perf_counter() - start
    loop = record.loop_wall_time_s - capture
    return {
        "seconds": seconds,
        "loop_s": loop,
        "pose_capture_s": capture,
        "write_s": writing,
        "overhead_fraction": (capture + writing) / loop,
        "display_rate_hz": sim.scenario.output.display_rate_hz,
        "rrd_mb_per_sim_s": size / 1e6 / seconds,
    }


def live_overhead(seconds: float = 10.0) -> dict:
    """The flagship's loop time streaming live (``cosim.live``) to a rerun gRPC server on
    loopback (``rerun --serve-grpc``, started here, headless) against the same loop without a
    stream; best of ``REPEATS``, alternated. ``sending_fraction``: the share of the live loop's
    time spent in the batches themselves (what the stream takes from the loop's thread; the
    rest of the slowdown is the rerun SDK's sender thread competing for a core, and noise);
    ``finish_s``: the last batch and the flush after the loop."""
    import socket
    import subprocess
    import sys

    from cosim.live import LiveStream, wait_listening
    from cosim.replay import LOCALHOST, stop_group, viewer_env

    with socket.socket() as s:  # a free loopback port
        s.bind((LOCALHOST, 0))
        port = s.getsockname()[1]
    command = [sys.executable, "-m", "rerun_cli", "--serve-grpc", "--bind", LOCALHOST]
    server = subprocess.Popen(
        [*command, "--port", str(port)],
        env=viewer_env(),
        start_new_session=True,
        stderr=subprocess.DEVNULL,
    )
    sim = _build("multibody-fuzzy-iso-c-50kmh", [], seconds)
    display_rate.capture_scene(sim)  # as a run with a recording does
    best = dict.fromkeys(("without", "live", "finish", "sending"), math.inf)
    try:
        wait_listening(server, LOCALHOST, port)
        for _ in range(REPEATS):
            best["without"] = min(best["without"], run.execute(sim).loop_wall_time_s)
            stream = LiveStream(f"rerun+http://{LOCALHOST}:{port}/proxy", app_id="cosim-bench")
            start = time.perf_counter()
            loop = run.execute(sim, live=stream).loop_wall_time_s
            best["finish"] = min(best["finish"], time.perf_counter() - start - loop)
            best["live"] = min(best["live"], loop)
            best["sending"] = min(best["sending"], stream.send_s / loop)
    finally:
        stop_group(server)
    return {
        "seconds": seconds,
        "loop_s": best["without"],
        "live_loop_s": best["live"],
        "batches": stream.batches,
        "finish_s": best["finish"],
        "slowdown": best["live"] / best["without"] - 1.0,
        "sending_fraction": best["sending"],
    }


def sweep_efficiency(sweep: str = "speeds-roads-controllers", workers: int = 2) -> dict:
    """Parallel efficiency ``T_1 / (workers * T_workers)`` of a built-in sweep: the same sweep on
    a local cluster (as ``cosim sweep`` starts it) of one worker and of ``workers`` workers,
    both warm (each cluster has run the sweep once), each time the best of ``REPEATS``,
    alternated."""
    from cosim.paths import models_dir
    from cosim.sweep import _connect, load_sweep, run_sweep

    spec_path = models_dir() / "sweeps" / f"{sweep}.toml"
    spec = load_sweep(spec_path)
    with warnings.catch_warnings():  # the second scheduler's loopback HTTP port moves on
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        clusters = [_connect(None, 1), _connect(None, workers)]
    best = [math.inf, math.inf]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for i in range(REPEATS + 1):
                for j, (_, cluster) in enumerate(clusters):
                    start = time.perf_counter()
                    out = Path(tmp) / f"{j}-{i}"
                    run_sweep(spec_path, out, scheduler=cluster.scheduler_address, progress=False)
                    if i > 0:  # the first pass warms the workers up
                        best[j] = min(best[j], time.perf_counter() - start)
    finally:  # in reverse: each cluster restores the log level it found (see silence_logs)
        for client, cluster in reversed(clusters):
            client.close()
            cluster.close()
    return {
        "sweep": sweep,
        "runs": len(spec.runs),
        "workers": workers,
        "one_worker_s": best[0],
        "parallel_s": best[1],
        "efficiency": best[0] / (workers * best[1]),
    }


def fuzzy_fast_vs_skfuzzy(n_fast: int = 20000, n_skfuzzy: int = 20) -> dict:
    from controllers.fuzzy import BounceFLC

    flc = BounceFLC()
    rng = np.random.default_rng(0)
    points = rng.uniform(-1, 1, (max(n_fast, n_skfuzzy), 2)).tolist()
    start = time.perf_counter()
    for e, ec in points[:n_fast]:
        flc.evaluate(e, ec)
    fast = (time.perf_counter() - start) / n_fast * 1e6
    start = time.perf_counter()
    for e, ec in points[:n_skfuzzy]:
        flc.evaluate_skfuzzy(e, ec)
    slow = (time.perf_counter() - start) / n_skfuzzy * 1e6
    return {"fast_us": fast, "skfuzzy_us": slow, "speedup": slow / fast}


def tire_force_cost(seconds: float) -> dict:
    """The Magic Formula tire installed in road mode (``cosim.vehicle.tire_force``), per physics
    step: the road car of ``multibody_road`` (MF tires and the steering rack held at centre)
    against the road car with the contact tire (``multibody_ref_a``), both passive on the ISO C
    road, their difference as a fraction of the contact car's bare ``mj_step``. Best of
    ``REPEATS``, alternated."""
    road = ["vehicle.test_mode=road"]
    contact = _build("multibody-passive-iso-c-50kmh", road, seconds)
    mf = _build("multibody-passive-iso-c-50kmh", [*road, "vehicle.params=multibody_road"], seconds)
    n_steps = len(contact.inputs.time) - 1
    bare = contact_us = mf_us = math.inf
    for _ in range(REPEATS):
        bare = min(bare, _bare_step_us(contact, n_steps))
        contact_us = min(contact_us, _cosim_step_us(contact))
        mf_us = min(mf_us, _cosim_step_us(mf))
    return {
        "bare_mj_step_us": bare,
        "contact_tire_step_us": contact_us,
        "magic_formula_step_us": mf_us,
        "tire_share_of_bare": (mf_us - contact_us) / bare,
    }


def linear_twin_cost(repeats: int = 20) -> dict:
    from cosim.params import load_params
    from cosim.twin import discretize, simulate, twin

    dtwin = discretize(twin(load_params("ref_a_half"), "half"), 1e-3)
    u = np.random.default_rng(0).normal(size=(10001, len(dtwin.inputs)))
    simulate(dtwin, u)
    start = time.perf_counter()
    for _ in range(repeats):
        simulate(dtwin, u)
    elapsed_ms = (time.perf_counter() - start) / repeats * 1e3
    return {"states": dtwin.ad.shape[0], "ms_for_10s_at_1khz": elapsed_ms}


def fmu_controller_cost(seconds: float) -> dict:
    """One exchange with the sky-hook as a co-simulation FMU (``controllers.fmu``; FMI 2.0 and
    3.0, built by ``controllers.skyhook_fmu_source``) against the built-in sky-hook, the same law
    and record, on Ref C's quarter car (linear plant, one exchange per 1 ms step): the master
    loop's wall time per exchange, best of ``REPEATS``, alternated."""
    from controllers.skyhook_fmu_source import build as build_fmu

    name = "quarter-c-skyhook-sine-1hz"
    sims = {"builtin": _build(name, [], seconds)}
    damping = sims["builtin"].params["damping"]
    with tempfile.TemporaryDirectory(prefix="cosim-bench-fmu-") as scratch:
        for fmi in (2, 3):
            fmu = build_fmu(Path(scratch) / f"skyhook_fmi{fmi}.fmu", fmi=fmi)
            fmu_sets = [f"controller.path='{fmu}'", f"controller.parameters.c_passive={damping!r}"]
            sims[f"fmi{fmi}"] = _build(name, ["controller.type=fmu", *fmu_sets], seconds)
        best = dict.fromkeys(sims, math.inf)
        for _ in range(REPEATS):
            for key, sim in sims.items():
                record = run.execute(sim)
                best[key] = min(best[key], record.loop_wall_time_s / record.n * 1e6)
        for key in ("fmi2", "fmi3"):
            sims[key].controller.close()
    return {
        "scenario": name,
        "builtin_exchange_us": best["builtin"],
        "fmi2_exchange_us": best["fmi2"],
        "fmi3_exchange_us": best["fmi3"],
    }


def bench(seconds: float = 2.0) -> dict:
    return {
        "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, "
        f"python {platform.python_version()}, mujoco {mujoco.__version__}",
        "seconds_per_case": seconds,
        "cosim_vs_bare_seconds_per_run": COSIM_SECONDS,
        "cosim_vs_bare_mj_step": cosim_vs_bare(COSIM_SECONDS),
        "road_vs_rig": road_vs_rig(seconds),
        "recording": recording_overhead(),
        "live": live_overhead(),
        "batched": bench_batch(),
        "sweep": sweep_efficiency(),
        "fuzzy_fast_vs_skfuzzy": fuzzy_fast_vs_skfuzzy(),
        "linear_twin": linear_twin_cost(),
        "tire_force": tire_force_cost(seconds),
        "fmu_controller": fmu_controller_cost(seconds),
    }


def table(result: dict) -> str:
    lines = [f"machine: {result['machine']}", ""]
    lines.append(
        f"{'co-simulation case':52s} {'bare µs':>9} {'cosim µs':>9} {'ratio':>6}"
        f"   (bare measuring as the co-simulation: µs, ratio)"
    )
    for row in result["cosim_vs_bare_mj_step"]:
        lines.append(
            f"{row['case']:52s} {row['bare_mj_step_us']:9.1f} {row['cosim_step_us']:9.1f} "
            f"{row['rate_ratio']:6.2f}   {row['bare_mj_step_same_sensors_us']:9.1f} "
            f"{row['rate_ratio_same_sensors']:6.2f}"
        )
    rr = result["road_vs_rig"]
    lines.append(
        f"\nroad vs rig (multibody, per step): {rr['road_step_us']:.1f} / {rr['rig_step_us']:.1f}"
        f" µs = {rr['road_over_rig']:.2f}x; road driving, MF tires vs four-post rig: "
        f"{rr['road_mf_step_us']:.1f} / {rr['rig_step_us']:.1f} µs = {rr['road_mf_over_rig']:.2f}x"
    )
    lines.append("\nbatched multibody cars (car-steps/s): N, 1 thread, 2 threads, ratio")
    for row in result["batched"]["rows"]:
        rates = row["car_steps_per_s"]
        lines.append(
            f"  {row['n_cars']:3d}  {rates[1]:9.0f}  {rates[2]:9.0f}  {row['speedup'][2]:.2f}"
        )
    sw = result["sweep"]
    lines.append(
        f"sweep {sw['sweep']} ({sw['runs']} runs): 1 worker {sw['one_worker_s']:.1f} s, "
        f"{sw['workers']} workers {sw['parallel_s']:.1f} s, efficiency {sw['efficiency']:.2f}"
    )
    rc = result["recording"]
    lines.append(
        f"recording a {rc['seconds']:g} s multibody run: {rc['write_s']:.2f} s writing + "
        f"{rc['pose_capture_s']:.2f} s pose capture = {100 * rc['overhead_fraction']:.1f} % of "
        f"its {rc['loop_s']:.1f} s loop; {rc['rrd_mb_per_sim_s']:.2f} MB per simulated second "
        f"(3D scene at {rc['display_rate_hz']:g} Hz)"
    )
    lv = result["live"]
    lines.append(
        f"watching live (a {lv['seconds']:g} s multibody run streamed to a loopback gRPC server): "
        f"loop {lv['live_loop_s']:.2f} s vs {lv['loop_s']:.2f} s, "
        f"{100 * lv['slowdown']:+.1f} %; its {lv['batches']} batches take "
        f"{100 * lv['sending_fraction']:.1f} % of the loop, the flush after it "
        f"{lv['finish_s']:.2f} s"
    )
    fz = result["fuzzy_fast_vs_skfuzzy"]
    lines.append(
        f"fuzzy fast path {fz['fast_us']:.2f} µs vs scikit-fuzzy {fz['skfuzzy_us'] / 1e3:.1f} ms "
        f"per call: {fz['speedup']:.0f}x"
    )
    lt = result["linear_twin"]
    lines.append(
        f"linear twin ({lt['states']} states), 10 s at 1 kHz: {lt['ms_for_10s_at_1khz']:.2f} ms"
    )
    tf = result["tire_force"]
    lines.append(
        f"Magic Formula tires in road mode, per step: {tf['magic_formula_step_us']:.1f} µs vs "
        f"{tf['contact_tire_step_us']:.1f} µs with the contact tire; the difference is "
        f"{100 * tf['tire_share_of_bare']:.1f} % of the bare mj_step "
        f"({tf['bare_mj_step_us']:.1f} µs)"
    )
    fc = result["fmu_controller"]
    lines.append(
        f"sky-hook controller FMU, per exchange (quarter car): FMI 2.0 "
        f"{fc['fmi2_exchange_us']:.1f} µs, FMI 3.0 {fc['fmi3_exchange_us']:.1f} µs vs "
        f"{fc['builtin_exchange_us']:.1f} µs with the built-in sky-hook"
    )
    return "\n".join(lines)


def main(out: Path | None, seconds: float) -> dict:
    result = bench(seconds)
    print(table(result))
    if out is not None:
        out.write_text(json.dumps(result, indent=2) + "\n")
    return result
