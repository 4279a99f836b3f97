"""``[controller] type = "fmu"`` (``controllers.fmu``): co-simulation FMUs built here with
pythonfmu (FMI 2.0) and pythonfmu3 (FMI 3.0) against the built-in controllers they rewrite, the
hydraulic force loop, renamed signals, monitors, reset, the FMU's log, a sweep, bad FMUs."""

import logging
import shutil
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from controllers.fmu import FMUController
from controllers.pid import ForceTrackingLoop
from controllers.skyhook_fmu_source import build
from cosim import run, scenario
from cosim.batch import run_batch
from cosim.cli import main
from cosim.sweep import read_results, run_sweep
from tests.fmu_builders import integrator_fmu, model_exchange_fmu

#: Ref C's quarter car with the built-in sky-hook, variant "reference", c_sky 3000 N s/m
QUARTER = "quarter-c-skyhook-sine-1hz"
#: Ref A's half car with hydraulic actuators behind the PID force loop
HYDRAULIC = "half-fuzzy-hydraulic-iso-c-50kmh"
#: timing entries of a record or metrics table (the machine, not the simulation)
TIMINGS = {"wall_time_s", "loop_wall_time_s"}


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """Every FMU of these tests, built once (about 0.3 s each)."""
    d = tmp_path_factory.mktemp("fmus")
    return {
        "quarter2": build(d / "quarter2.fmu", ("",), 2),
        "quarter3": build(d / "quarter3.fmu", ("",), 3),
        "half2": build(d / "half2.fmu", ("f", "r"), 2),
        "full3": build(d / "full3.fmu", ("fl", "fr", "rl", "rr"), 3),
        "integrator": integrator_fmu(d),
        "model_exchange": model_exchange_fmu(d),
    }


def _record(name_or_path, overrides=()):
    sim = run.build(*scenario.load(str(name_or_path), list(overrides)))
    return sim, run.execute(sim).columns()


def _fmu(path: Path, *sets: str) -> list[str]:
    return ["controller.type=fmu", f"controller.path='{path}'", *sets]


def _assert_same_record(got: dict, want: dict) -> None:
    assert sorted(got) == sorted(want)
    for name, values in want.items():
        np.testing.assert_allclose(got[name], values, rtol=0, atol=1e-9, err_msg=name)


def _quarter_damping() -> float:
    return run.build(*scenario.load(QUARTER, ["sim.duration=0.01"])).params["damping"]


def test_the_test_fmus_pass_fmpy_validation(fmus):
    for name, path in fmus.items():
        assert validate_fmu(str(path)) == [], name


@pytest.mark.parametrize("fmi", [2, 3])
def test_skyhook_fmu_gives_the_builtin_skyhooks_record(fmus, fmi):
    """Ref C's quarter car and sine road: the FMU's sky-hook with c_passive set to the car's
    damping (a parameter's start value) gives the built-in "reference" sky-hook's record, and
    its demand is the law on the same exchange's measurements."""
    c_passive = _quarter_damping()
    sets = _fmu(fmus[f"quarter{fmi}"], f"controller.parameters.c_passive={c_passive!r}")
    sim, got = _record(QUARTER, sets)
    assert isinstance(sim.controller, FMUController)
    assert sim.controller.measurements == ("body_vel", "susp_vel")
    assert sim.controller.commands == ("act_demand",)
    _, want = _record(QUARTER)
    _assert_same_record(got, want)
    law = -3000.0 * got["body_vel"] + c_passive * got["susp_vel"]
    np.testing.assert_allclose(got["act_demand"], law, rtol=0, atol=1e-9)
    assert np.ptp(got["act_demand"]) > 100.0  # the law acts (N)


def test_skyhook_fmu_on_the_multibody_car(fmus):
    """The four-corner FMU (FMI 3.0) on the multibody car, c_passive left at 0: the built-in
    "ideal" sky-hook's record (0.3 s of the ISO C road)."""
    common = ["sim.duration=0.3", "controller.parameters.c_sky=2500.0"]
    _, got = _record("multibody-passive-iso-c-50kmh", _fmu(fmus["full3"], *common))
    builtin = ["controller.type=skyhook", "controller.c_sky=2500.0"]
    _, want = _record("multibody-passive-iso-c-50kmh", [*builtin, "sim.duration=0.3"])
    _assert_same_record(got, want)
    assert np.ptp(got["act_demand_fl"]) > 10.0


def test_force_demand_fmu_on_hydraulic_actuators_gets_the_force_loop(fmus):
    """The two-corner FMU on Ref A's half car with hydraulic actuators: behind the PID force
    loop like the built-in sky-hook, and the built-in's record."""
    sim0 = run.build(*scenario.load(HYDRAULIC, ["sim.duration=0.01"]))
    damping = [f"controller.parameters.c_passive_{c}={sim0.params[f'damping_{a}']!r}"
               for c, a in (("f", "front"), ("r", "rear"))]  # fmt: skip
    sim, got = _record(HYDRAULIC, _fmu(fmus["half2"], "sim.duration=0.5", *damping))
    assert isinstance(sim.controller, ForceTrackingLoop)
    assert isinstance(sim.controller.outer, FMUController)
    assert sim.controller.commands == ("valve_f", "valve_r")
    builtin = ["controller.type=skyhook", "controller.variant=reference", "sim.duration=0.5"]
    _, want = _record(HYDRAULIC, builtin)
    _assert_same_record(got, want)


def test_renamed_signals_monitor_reset_and_the_fmus_log(fmus, caplog):
    """An FMU with state: x = sum of body_vel * dt, force = -k * x, its variables renamed to
    the plant's; its local x recorded as a monitor; a second run from reset repeats the first;
    its log message reaches the logger ``controllers.fmu``."""
    caplog.set_level(logging.DEBUG, logger="controllers.fmu")
    sets = _fmu(
        fmus["integrator"],
        "controller.signals.v='body_vel'",
        "controller.signals.force='act_demand'",
        "controller.parameters.k=2000.0",
        "controller.monitor=['x']",
        "sim.duration=1.0",
    )
    sim = run.build(*scenario.load(QUARTER, sets))
    assert sim.controller.measurements == ("body_vel",)
    assert sim.controller.monitor_names == ("x",)
    first = run.execute(sim).columns()
    dt = sim.scenario.sim.interval
    x = np.cumsum(first["body_vel"] * dt)
    np.testing.assert_allclose(first["x"], x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(first["act_demand"], -2000.0 * x, rtol=0, atol=1e-9)
    assert np.ptp(first["x"]) > 1e-3  # m: the body moves
    second = run.execute(sim).columns()
    for name, values in first.items():
        assert np.array_equal(second[name], values), name
    logged = [r for r in caplog.records if "initialised with k = 2000.0" in r.getMessage()]
    assert len(logged) == 2 and logged[0].name == "controllers.fmu"  # built, then reset


def test_each_controller_has_its_own_directory_removed_on_close(fmus, tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))

    def extracted() -> int:
        return len(list(tmp_path.glob("cosim-fmu-*")))

    a, b = FMUController(fmus["quarter2"]), FMUController(fmus["quarter2"])
    assert extracted() == 2
    a.close()
    assert extracted() == 1
    assert b.step(0.0, [1.0, 0.0], 1e-3) == [-3000.0]  # c_sky 3000, c_passive 0: unaffected
    del b  # collected: closed too
    assert extracted() == 0


SCENARIO = """
[vehicle]
model = "quarter"
params = "ref_c_quarter"
[road]
type = "sine"
amplitude = 0.01
frequency_hz = 1.0
[drive]
speed_kmh = 36.0
[controller]
type = "fmu"
path = "skyhook.fmu"  # relative to this file
{controller}
[sim]
duration = 0.5
"""


def _write_base(fmus, directory: Path) -> Path:
    shutil.copy(fmus["quarter2"], directory / "skyhook.fmu")
    (directory / "base.toml").write_text(SCENARIO.format(controller=""))
    return directory / "base.toml"


def test_a_batch_of_fmu_cars_gives_each_its_own_instance(fmus, tmp_path):
    """Two cars stepped together in one process, each with its own FMU instance: the records of
    the built-in sky-hook at their two c_sky."""
    base = _write_base(fmus, tmp_path)
    c_skys = (2000.0, 3000.0)
    sims = [
        run.build(*scenario.load(str(base), [f"controller.parameters.c_sky={c}"])) for c in c_skys
    ]
    records = run_batch(sims, threads=2, block=7)
    for c_sky, record in zip(c_skys, records, strict=True):
        builtin = ["controller.type=skyhook", f"controller.c_sky={c_sky}"]
        _, want = _record(base, builtin)
        _assert_same_record(record.columns(), want)


@pytest.mark.slow
def test_a_sweep_of_fmu_runs_gives_the_builtin_rows(fmus, tmp_path, monkeypatch):
    """Two runs on one worker process, stepped together (two FMU instances in it at once): the
    metrics of the built-in sky-hook's runs; no extracted FMU is left behind."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))  # the worker's temporary directories
    monkeypatch.setattr(tempfile, "tempdir", None)
    _write_base(fmus, tmp_path)
    (tmp_path / "sweep.toml").write_text(
        textwrap.dedent(
            """
            base = "base.toml"
            [vary]
            controller.parameters.c_sky = [2000.0, 3000.0]
            """
        )
    )
    results = run_sweep(tmp_path / "sweep.toml", tmp_path / "out", workers=1, progress=False,
                        batch=2)  # fmt: skip
    rows = {r["controller.parameters.c_sky"]: r for r in read_results(results)[0]}
    assert sorted(rows) == [2000.0, 3000.0]
    for c_sky, row in rows.items():
        assert row["status"] == "ok", row["error"]
        builtin = scenario.load(
            str(tmp_path / "base.toml"), ["controller.type=skyhook", f"controller.c_sky={c_sky}"]
        )
        sim = run.build(*builtin)
        want = run.metrics(sim, (record := run.execute(sim)), run.timeseries(sim, record))
        for key, value in want.items():
            if key not in TIMINGS and isinstance(value, float):
                assert row[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    assert not list(scratch.glob("cosim-fmu-*"))


@pytest.mark.parametrize(
    ("controller", "fmu", "expected"),
    [
        ('path = "nope.fmu"', "quarter2", ["controller.path", "no such file", "nope.fmu"]),
        ('path = "decay.fmu"', "model_exchange", ["controller.path", "model exchange"]),
        ('[controller.signals]\nv_body = "body_vel"', "quarter2", ["controller.signals.v_body"]),
        ("[controller.parameters]\nc_skyy = 1.0", "quarter2", ["controller.parameters.c_skyy"]),
        ("monitor = ['nope']", "quarter2", ["controller.monitor.nope"]),
        ("gain = 1.0", "quarter2", ["controller.gain", "unknown option"]),
    ],
)
def test_bad_fmu_exits_2_naming_file_and_field(fmus, tmp_path, capsys, controller, fmu, expected):
    shutil.copy(fmus[fmu], tmp_path / ("decay.fmu" if fmu == "model_exchange" else "skyhook.fmu"))
    text = SCENARIO.format(controller="" if controller.startswith("path") else controller)
    if controller.startswith("path"):
        text = text.replace('path = "skyhook.fmu"  # relative to this file', controller)
    path = tmp_path / "mine.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "r"), "--quiet", "--no-rrd"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for text in ["mine.toml", *expected]:
        assert text in err


def test_example_scenario_runs_with_the_fmu_built_beside_it(tmp_path):
    """``docs/examples/skyhook-fmu.toml`` with its FMU built as the docs say: the built-in
    "ideal" sky-hook's record (0.5 s)."""
    example = Path(__file__).parents[1] / "docs" / "examples" / "skyhook-fmu.toml"
    shutil.copy(example, tmp_path / example.name)
    build(tmp_path / "skyhook.fmu")
    _, got = _record(tmp_path / example.name, ["sim.duration=0.5"])
    builtin = ["controller.variant=ideal", "controller.c_sky=3000.0", "sim.duration=0.5"]
    _, want = _record(QUARTER, builtin)
    _assert_same_record(got, want)
