"""Sweeps: the sweep file, validation before submission, rows equal to direct runs, failures as
rows, resume, lost workers, an external scheduler and interrupts."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import distributed
import psutil
import pyarrow.parquet as pq
import pytest
from dask.distributed import Client, LocalCluster

from cosim import run, scenario
from cosim.errors import InputError
from cosim.paths import models_dir
from cosim.sweep import (
    SweepInterrupted,
    _Results,
    figure_x,
    load_sweep,
    plot_sweep,
    read_results,
    run_sweep,
    sweep_figure,
)

BASE = "half-passive-iso-c-50kmh"
#: metrics that measure the machine, not the simulation
TIMINGS = {"wall_time_s", "loop_wall_time_s"}
FOUR_RUNS = f"""
base = "{BASE}"
[set]
sim.duration = 1
[vary]
controller.type = ["passive", "skyhook"]
drive.speed_kmh = [40, 60]
"""


def _write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def _by_id(rows: list[dict]) -> dict[str, dict]:
    return {r["run_id"]: {k: v for k, v in r.items() if k not in TIMINGS} for r in rows}


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as local:
        yield local


@pytest.fixture
def count_submits(monkeypatch):
    """The number of tasks submitted through ``Client.submit`` in this process."""
    calls = []
    submit = distributed.Client.submit

    def counting(self, *args, **kwargs):
        calls.append(args[0])
        return submit(self, *args, **kwargs)

    monkeypatch.setattr(distributed.Client, "submit", counting)
    return calls


# -- the sweep file --------------------------------------------------------------------------------


def test_product_times_cases_with_set_everywhere(tmp_path):
    path = _write(
        tmp_path,
        f"""
        base = "{BASE}"
        [set]
        sim.duration = 2
        [vary]
        drive.speed_kmh = [30, 60]
        controller.type = ["passive", "skyhook", "lqr"]
        [[cases]]
        road.class = "B"
        [[cases]]
        road.class = "D"
        road.seed = 7
        """,
    )
    spec = load_sweep(path)
    assert len(spec.runs) == 2 * 2 * 3
    assert spec.varied == ["drive.speed_kmh", "controller.type", "road.class", "road.seed"]
    assert all(
        "sim.duration=2" in r.overrides and r.scenario.sim.duration == 2.0 for r in spec.runs
    )
    first, last = spec.runs[0], spec.runs[-1]
    assert first.fields == {
        "drive.speed_kmh": 30.0,
        "controller.type": "passive",
        "road.class": "B",
        "road.seed": 1,
    }
    assert last.fields == {
        "drive.speed_kmh": 60.0,
        "controller.type": "lqr",
        "road.class": "D",
        "road.seed": 7,
    }
    assert 'road.class="D"' in last.overrides and "road.seed=7" in last.overrides
    assert len({r.run_id for r in spec.runs}) == len(spec.runs)
    assert [r.run_id for r in load_sweep(path).runs] == [r.run_id for r in spec.runs]


def test_cases_alone_are_one_run_each_and_ids_follow_the_resolved_values(tmp_path):
    spec = load_sweep(
        _write(
            tmp_path,
            f"""
        base = "{BASE}"
        [[cases]]
        drive.speed_kmh = 30
        [[cases]]
        drive.speed_kmh = 40.0
        controller.type = "skyhook"
        """,
        )
    )
    assert [r.fields for r in spec.runs] == [
        {"drive.speed_kmh": 30.0, "controller.type": "passive"},
        {"drive.speed_kmh": 40.0, "controller.type": "skyhook"},
    ]
    same_as_first = load_sweep(
        _write(
            tmp_path,
            f"""
        base = "{BASE}"
        [vary]
        drive.speed_kmh = [30.0]
        """,
            "other.toml",
        )
    )
    assert same_as_first.runs[0].run_id == spec.runs[0].run_id


def test_base_relative_to_the_sweep_file(tmp_path):
    (tmp_path / "scen").mkdir()
    source = scenario.builtin_scenarios()[BASE]
    (tmp_path / "scen" / "mine.toml").write_text(source.read_text())
    spec = load_sweep(_write(tmp_path, 'base = "scen/mine.toml"\n[vary]\nsim.seed = [1, 2]\n'))
    assert spec.runs[0].source == (tmp_path / "scen" / "mine.toml").resolve()


def test_builtin_example_is_32_runs_of_20_s():
    spec = load_sweep(models_dir() / "sweeps" / "speeds-roads-controllers.toml")
    assert len(spec.runs) == 32
    assert spec.varied[:3] == ["drive.speed_kmh", "road.class", "controller.type"]
    assert {r.fields["controller.type"] for r in spec.runs} == {
        "passive",
        "skyhook",
        "fuzzy",
        "lqr",
    }
    assert {r.scenario.sim.duration for r in spec.runs} == {20.0}


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ("[vary]\ndrive.speed_kmh = [30, -5]", "vary.drive.speed_kmh"),
        ("[set]\nsim.durashun = 3", "set.sim.durashun"),
        ('[[cases]]\nroad.class = "B"\n[[cases]]\nroad.class = "Z"', "cases[1].road.class"),
        ('[vary]\ncontroller.type = ["passive", "skyhok"]', "vary.controller.type"),
        ("[vary]\ndrive.speed_kmh = 30", "vary.drive.speed_kmh"),
        ("[set]\nsim.seed = 1\n[vary]\nsim.seed = [1, 2]", "vary.sim.seed"),
        ("[vary]\nsim.seed = [1, 2]\n[[cases]]\nsim.seed = 3", "cases[0].sim.seed"),
        ("[vary]\nsim.seed = [1, 1]", "vary"),
        ("colour = 1", "colour"),
    ],
)
def test_bad_input_names_the_sweep_file_and_field(tmp_path, body, field):
    path = _write(tmp_path, f'base = "{BASE}"\n{body}\n')
    with pytest.raises(InputError) as err:
        load_sweep(path)
    assert err.value.file == str(path)
    assert err.value.field == field


def test_missing_or_unknown_base(tmp_path):
    for text in ("[vary]\nsim.seed = [1]\n", 'base = "no-such-scenario"\n'):
        with pytest.raises(InputError) as err:
            load_sweep(_write(tmp_path, text))
        assert err.value.field == "base"


def test_bad_input_stops_the_sweep_before_anything_is_submitted(tmp_path, count_submits):
    bad = _write(tmp_path, f'base = "{BASE}"\n[vary]\nsim.timestep = [0.001, 1.0]\n')
    with pytest.raises(InputError) as err:
        run_sweep(bad, tmp_path / "out", workers=1, progress=False)
    assert err.value.field == "vary.sim.timestep"
    good = _write(tmp_path, FOUR_RUNS, "good.toml")
    for kwargs, field in (
        ({"keep": ["everything"]}, "--keep"),
        ({"scheduler": "tcp://127.0.0.1:1", "workers": 2}, "--workers"),
    ):
        with pytest.raises(InputError) as err:
            run_sweep(good, tmp_path / "out", progress=False, **kwargs)
        assert err.value.field == field
    assert count_submits == [] and not (tmp_path / "out").exists()


# -- sweeping --------------------------------------------------------------------------------------


@pytest.mark.slow
def test_rows_equal_direct_runs_and_kept_run_directories(tmp_path, cluster):
    spec_path = _write(tmp_path, FOUR_RUNS)
    out = tmp_path / "out"
    results = run_sweep(
        spec_path, out, scheduler=cluster.scheduler_address, keep=["timeseries"], progress=False
    )
    rows, varied = read_results(results)
    assert varied == ["controller.type", "drive.speed_kmh"]
    assert pq.read_table(results).column_names[:3] == ["run_id", *varied]
    spec = load_sweep(spec_path)
    assert sorted((r["controller.type"], r["drive.speed_kmh"]) for r in rows) == sorted(
        (j.fields["controller.type"], j.fields["drive.speed_kmh"]) for j in spec.runs
    )
    by_id = _by_id(rows)
    for job in spec.runs:
        scen, source = scenario.load(BASE, list(job.overrides))
        direct = run.run_scenario(scen, source, tmp_path / "direct" / job.run_id, rrd=False).metrics
        row = by_id[job.run_id]
        assert row["status"] == "ok" and row["error"] is None
        assert {k: row[k] for k in direct if k not in TIMINGS} == {
            k: v for k, v in direct.items() if k not in TIMINGS
        }
        kept = out / "runs" / job.run_id
        assert (kept / "timeseries.parquet").is_file() and not (kept / "INCOMPLETE").exists()
        assert json.loads((kept / "metrics.json").read_text())["aw_heave"] == row["aw_heave"]
    assert (out / "metrics_vs_drive.speed_kmh.png").stat().st_size > 0


def test_batched_tasks_give_the_rows_of_single_runs(tmp_path, cluster, count_submits):
    """Two tasks of two runs each, stepped together on a worker: the same metrics as the runs
    alone (batched records are bit-identical), plus a run that cannot build as an error row."""
    addr = cluster.scheduler_address
    spec_path = _write(tmp_path, FOUR_RUNS)
    one = run_sweep(spec_path, tmp_path / "one", scheduler=addr, progress=False)
    single = _by_id(read_results(one)[0])
    count_submits.clear()
    two = run_sweep(spec_path, tmp_path / "two", scheduler=addr, progress=False, batch=2)
    batched = read_results(two)[0]
    assert len(count_submits) == 2
    assert _by_id(batched) == single
    bad = _write(tmp_path, f'base = "{BASE}"\n[vary]\nvehicle.params = ["ref_a_half", "nope"]\n')
    rows = read_results(run_sweep(bad, tmp_path / "bad", scheduler=addr, progress=False, batch=2))[
        0
    ]
    assert sorted(r["status"] for r in rows) == ["error", "ok"]


def test_failed_runs_are_rows_beside_the_good_ones(tmp_path, cluster):
    spec_path = _write(
        tmp_path,
        f"""
        base = "{BASE}"
        [set]
        sim.duration = 1
        controller.type = "skyhook"
        [[cases]]
        controller.c_sky = 2000.0
        [[cases]]
        controller.variant = "bogus"
        [[cases]]
        controller.c_sky = -1e8
        actuator.force_limit = inf
        """,
    )
    addr = cluster.scheduler_address
    rows, _ = read_results(run_sweep(spec_path, tmp_path / "out", scheduler=addr, progress=False))
    by_case = {(r["controller.variant"], r["controller.c_sky"]): r for r in rows}
    ok, bad, unstable = by_case[None, 2000.0], by_case["bogus", None], by_case[None, -1e8]
    assert ok["status"] == "ok" and ok["error"] is None and ok["heave_acc_rms"] > 0
    assert bad["status"] == "error" and "unknown skyhook variant 'bogus'" in bad["error"]
    assert unstable["status"] == "diverged" and unstable["error"].startswith("diverged at t =")
    assert unstable["stop_time_s"] < 1.0


@pytest.mark.slow
def test_resume_submits_only_the_missing_runs(tmp_path, cluster, count_submits):
    two_runs = FOUR_RUNS.replace("[40, 60]", "[40]")
    out = tmp_path / "out"
    addr = cluster.scheduler_address
    run_sweep(_write(tmp_path, two_runs), out, scheduler=addr, progress=False)
    assert len(count_submits) == 2
    with pytest.raises(InputError, match="exists"):
        run_sweep(_write(tmp_path, FOUR_RUNS), out, scheduler=addr, progress=False)
    first, _ = read_results(out / "results.parquet")
    results = run_sweep(tmp_path / "sweep.toml", out, scheduler=addr, resume=True, progress=False)
    assert len(count_submits) == 4
    rows, _ = read_results(results)
    assert len(rows) == 4 and {r["run_id"] for r in rows} == {
        j.run_id for j in load_sweep(tmp_path / "sweep.toml").runs
    }
    assert all(_by_id(rows)[k] == v for k, v in _by_id(first).items())
    run_sweep(tmp_path / "sweep.toml", out, scheduler=addr, resume=True, progress=False)
    assert len(count_submits) == 4
    assert len(read_results(results)[0]) == 4


def _results_rows(controllers, roads=("C",)) -> list[dict]:
    """Synthetic results: every metric is a distinct number per run, so each line is its own."""
    rows = []
    for i, (ctrl, options) in enumerate(controllers):
        for speed in (30.0, 60.0, 90.0):
            for j, road in enumerate(roads):
                value = (1 + i + 10 * j) * speed
                rows.append({
                    "run_id": f"{i}-{speed}-{road}", "drive.speed_kmh": speed, "road.class": road,
                    "controller.type": ctrl, "controller.ke_z": options.get("ke_z"),
                    "controller.kec_z": options.get("kec_z"), "status": "ok", "error": None,
                    "heave_acc_rms": value, "pitch_acc_rms": value / 2, "aw_heave": value / 3,
                })  # fmt: skip
    rows.append(rows[0] | {"run_id": "failed", "status": "error", "heave_acc_rms": None})
    return rows


VARIED = ["drive.speed_kmh", "road.class", "controller.type", "controller.ke_z", "controller.kec_z"]
TUNED = {"ke_z": 11.65, "kec_z": 0.01742}


def _lines(ax) -> list[tuple[tuple, tuple]]:
    return [(tuple(line.get_xdata()), tuple(line.get_ydata())) for line in ax.get_lines()]


def test_sweep_figure_has_one_panel_per_metric_and_one_line_per_controller():
    """The fuzzy rows differ from the others in gains only: still one line, labelled fuzzy."""
    controllers = [("passive", {}), ("skyhook", {}), ("fuzzy", TUNED), ("lqr", {})]
    rows = _results_rows(controllers)
    metrics = ("heave_acc_rms", "pitch_acc_rms", "aw_heave", "roll_acc_rms")
    fig = sweep_figure(rows, VARIED, "drive.speed_kmh", metrics)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == [
        "heave_acc_rms (m/s²)",
        "pitch_acc_rms (rad/s²)",
        "aw_heave (m/s²)",
    ]  # no roll in the rows: no panel
    for ax, metric in zip(axes, ("heave_acc_rms", "pitch_acc_rms", "aw_heave"), strict=True):
        ok = [r for r in rows if r["status"] == "ok"]
        expected = {
            ((30.0, 60.0, 90.0), tuple(r[metric] for r in ok if r["controller.type"] == ctrl))
            for ctrl, _ in controllers
        }
        assert len(ax.get_lines()) == 4 and set(_lines(ax)) == expected
    (legend,) = fig.legends
    assert sorted(t.get_text() for t in legend.get_texts()) == [
        "fuzzy",
        "lqr",
        "passive",
        "skyhook",
    ]


def test_sweep_figure_names_variants_of_one_controller_and_styles_the_other_fields():
    controllers = [("passive", {}), ("fuzzy", TUNED), ("fuzzy", {"ke_z": 5.0, "kec_z": 0.01742})]
    rows = _results_rows(controllers, roads="BC")
    fig = sweep_figure(rows, VARIED, "drive.speed_kmh", ("heave_acc_rms",))
    (ax,) = [ax for ax in fig.axes if ax.get_visible()]
    assert len(ax.get_lines()) == 3 * 2
    assert len({line.get_color() for line in ax.get_lines()}) == 3
    assert len({line.get_linestyle() for line in ax.get_lines()}) == 2
    controller, roads = fig.legends
    assert [t.get_text() for t in controller.get_texts()] == [
        "fuzzy (ke_z=5)",
        "fuzzy (ke_z=11.65)",
        "passive",
    ]
    assert roads.get_title().get_text() == "road.class"
    assert [t.get_text() for t in roads.get_texts()] == ["B", "C"]


def test_plot_sweep_writes_the_figure_beside_the_results(tmp_path):
    path = tmp_path / "results.parquet"
    _Results(path, VARIED, _results_rows([("passive", {}), ("lqr", {})])).write()
    rows, varied = read_results(path)
    assert figure_x(rows, varied) == "drive.speed_kmh"
    png = plot_sweep(path, "drive.speed_kmh")
    assert png == tmp_path / "metrics_vs_drive.speed_kmh.png" and png.stat().st_size > 0
    with pytest.raises(InputError) as err:
        plot_sweep(path, "drive.speed_kmh", metrics=("no_such_metric",))
    assert err.value.field == "metrics"
    with pytest.raises(InputError) as err:
        plot_sweep(path, "no_such_field")
    assert err.value.field == "x"


# -- lost workers, external schedulers, interrupts (slow) ------------------------------------------


def _long_runs(tmp_path: Path, n: int, duration: float) -> Path:
    speeds = ", ".join(str(30 + 5 * i) for i in range(n))
    return _write(
        tmp_path,
        f"""
        base = "{BASE}"
        [set]
        sim.duration = {duration}
        [vary]
        drive.speed_kmh = [{speeds}]
        """,
    )


def test_a_signal_cancels_the_rest_keeps_the_results_and_resume_finishes(
    tmp_path, cluster, monkeypatch
):
    monkeypatch.setattr("cosim.sweep._FLUSH_SECONDS", 0.0)  # a file after the first row
    spec_path = _long_runs(tmp_path, 10, 10.0)
    out, addr = tmp_path / "out", cluster.scheduler_address
    results = out / "results.parquet"
    for signum in (signal.SIGINT, signal.SIGTERM):
        before = len(read_results(results)[0]) if results.exists() else 0
        handler = signal.getsignal(signum)

        def signal_after_a_new_row(signum=signum, before=before):
            # waits as long as a loaded machine needs for the first row: if it gave up first,
            # the sweep would run to the end and the test fail for the wrong reason
            deadline = time.monotonic() + 600
            while time.monotonic() < deadline:
                if results.exists() and len(read_results(results)[0]) > before:
                    os.kill(os.getpid(), signum)
                    return
                time.sleep(0.01)

        threading.Thread(target=signal_after_a_new_row, daemon=True).start()
        with pytest.raises(SweepInterrupted) as stop:
            run_sweep(spec_path, out, scheduler=addr, resume=True, progress=False)
        assert stop.value.signum == signum
        assert before < len(read_results(results)[0]) < 10
        assert signal.getsignal(signum) is handler  # put back
    run_sweep(spec_path, out, scheduler=addr, resume=True, progress=False)
    rows, _ = read_results(results)
    assert sorted(r["run_id"] for r in rows) == sorted(j.run_id for j in load_sweep(spec_path).runs)


@pytest.mark.slow
def test_a_killed_worker_still_gives_every_row_once(tmp_path, cluster):
    spec_path = _long_runs(tmp_path, 6, 10.0)
    killed = []
    with Client(cluster) as spy:

        async def exit_worker():
            os._exit(1)

        def kill_a_busy_worker():
            deadline = time.monotonic() + 60
            while not killed and time.monotonic() < deadline:
                busy = [w for w, keys in spy.processing().items() if keys]
                if busy:
                    time.sleep(0.1)  # inside the task, not at its start
                    spy.run(exit_worker, workers=busy[:1], wait=False)
                    killed.append(busy[0])
                time.sleep(0.02)

        killer = threading.Thread(target=kill_a_busy_worker, daemon=True)
        killer.start()
        results = run_sweep(
            spec_path, tmp_path / "out", scheduler=cluster.scheduler_address, progress=False
        )
        killer.join()
    rows, _ = read_results(results)
    assert killed
    assert sorted(r["run_id"] for r in rows) == sorted(j.run_id for j in load_sweep(spec_path).runs)
    assert all(r["status"] == "ok" for r in rows)


def _start(args: list[str], log: Path) -> subprocess.Popen:
    """A process in its own process group (so that ``_stop`` also ends the workers it starts)."""
    with open(log, "w") as f:
        return subprocess.Popen(args, stdout=f, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
        p.wait()


@pytest.mark.slow
def test_an_external_scheduler_gives_the_local_cluster_results(tmp_path, cluster):
    """``dask scheduler`` + ``dask worker`` (two threads: two runs at once in one process)."""
    spec_path = _write(tmp_path, FOUR_RUNS)
    dask_cli = str(Path(sys.executable).with_name("dask"))
    sched_file = tmp_path / "scheduler.json"
    procs = []
    try:
        procs.append(
            _start(
                [
                    dask_cli,
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(sched_file),
                ],
                tmp_path / "scheduler.log",
            )
        )
        procs.append(
            _start(
                [
                    dask_cli,
                    "worker",
                    "--scheduler-file",
                    str(sched_file),
                    "--host",
                    "127.0.0.1",
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "2",
                    "--no-dashboard",
                ],
                tmp_path / "worker.log",
            )
        )
        deadline = time.monotonic() + 30
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(1, timeout=60)
        external = run_sweep(spec_path, tmp_path / "ext", scheduler=address, progress=False)
        local = run_sweep(
            spec_path, tmp_path / "local", scheduler=cluster.scheduler_address, progress=False
        )
        assert _by_id(read_results(external)[0]) == _by_id(read_results(local)[0])
    finally:
        _stop(procs)


@pytest.mark.slow
def test_ctrl_c_on_the_default_local_cluster_leaves_no_worker_behind(tmp_path):
    """SIGINT to the whole process group, as a terminal's Ctrl-C sends it, once the first row
    is written (the file after every row: with the default flush interval, the first file can
    already hold every run)."""
    spec_path = _long_runs(tmp_path, 8, 20.0)
    out = tmp_path / "out"
    code = textwrap.dedent(f"""
        import sys
        import cosim.sweep
        from cosim.sweep import SweepInterrupted, run_sweep
        cosim.sweep._FLUSH_SECONDS = 0.0
        try:
            run_sweep({str(spec_path)!r}, {str(out)!r}, workers=1, progress=False)
        except SweepInterrupted as exc:
            sys.exit(128 + exc.signum)
        """)
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 60
        while not (out / "results.parquet").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        children = psutil.Process(proc.pid).children(recursive=True)
        os.killpg(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr[-2000:]
    assert "KeyboardInterrupt" not in stderr  # the workers ignored it
    assert children
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive
    assert 1 <= len(read_results(out / "results.parquet")[0]) < 8
