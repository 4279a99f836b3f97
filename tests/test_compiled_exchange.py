"""The compiled exchanges (``cosim.compiled_exchange``) against ``Master.exchange``, the plain
reference: the same records to the bit, the same divergence reports, the same callbacks."""

import numpy as np
import pytest

from cosim import compiled_exchange, run, scenario
from cosim.loop import drive

FLAGSHIP = "multibody-fuzzy-iso-c-50kmh"


def _sim(name: str = FLAGSHIP, overrides: tuple[str, ...] = (), seconds: float = 0.6):
    scen, source = scenario.load(name, [*overrides, f"sim.duration={seconds}"])
    return run.build(scen, source)


def _both(sim, sabotage=None, progress=False):
    """The record, plant and controller state of a compiled run and of a plain run of
    ``sim``; ``sabotage(sim)`` changes the inputs of each before it runs."""
    results = []
    for compiled in (True, False):
        if sabotage is not None:
            sabotage(sim)
        sim.plant.capture_poses(64, stride=7)
        master = run.master(sim)
        fast = compiled_exchange.for_master(master) if compiled else None
        assert (fast is not None) == compiled
        calls = []
        record = drive(master, calls.append if progress else None, fast)
        plant, pid = sim.plant, sim.controller.pid
        results.append(
            {
                "record": record,
                "columns": {k: v.copy() for k, v in record.columns().items()},
                "poses": (plant.pose_positions.copy(), plant.pose_quaternions.copy()),
                "n_poses": plant._n_poses,
                "step_index": plant.step_index,
                "closure": plant.closure_violation_max_m,
                "warnings": plant.warning_count,
                "pid": (pid.integral, pid.derivative, pid.lagged, pid._previous_error),
                "monitor": list(sim.controller.monitor),
                "progress": calls,
            }
        )
    return results


def _assert_same(fast: dict, plain: dict, state: bool = True) -> None:
    """The same records; with ``state``, the parts end in the same state (not after a
    divergence: the compiled path finishes the exchange its block was in)."""
    a, b = fast["record"], plain["record"]
    assert (a.status, a.stop_time, a.n) == (b.status, b.stop_time, b.n)
    # a non-finite sensor value: the plain map's matrix product spreads it to every
    # measurement (0 * NaN), the compiled map only to those made from it
    assert a.cause.split(":")[0] == b.cause.split(":")[0]
    assert fast["columns"].keys() == plain["columns"].keys()
    for name, values in fast["columns"].items():
        np.testing.assert_array_equal(values, plain["columns"][name], err_msg=name, strict=True)
    if not state:
        return
    for key in ("n_poses", "step_index", "closure", "warnings", "pid", "monitor", "progress"):
        assert fast[key] == plain[key], key
    for x, y in zip(fast["poses"], plain["poses"], strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize(
    "overrides",
    [
        (),
        ("actuator.model=nonlinear",),
        ("road.class=D", "drive.speed_kmh=90"),
        ("vehicle.params=multibody_road",),
    ],
    ids=["flagship", "nonlinear-hydraulic", "class-D-90kmh", "magic-formula-tires"],
)
def test_records_equal_the_plain_exchange_to_the_bit(overrides):
    fast, plain = _both(_sim(overrides=overrides), progress=True)
    assert fast["record"].status == "ok" and fast["progress"]
    assert fast["n_poses"] > 1 and np.any(fast["columns"]["act_demand_fl"] != 0.0)
    _assert_same(fast, plain)


def _nan_pads_at(seconds: float):
    def sabotage(sim):
        rig = sim.plant.rig
        if not hasattr(rig, "_clean_pads"):
            rig._clean_pads = rig.pad_heights.copy()
        rig.pad_heights[:] = rig._clean_pads
        rig.pad_heights[round(seconds / sim.plant.dt) :, 0] = np.nan

    return sabotage


@pytest.mark.parametrize("seconds", [0.1005, 0.2373])
def test_a_divergence_is_reported_as_by_the_plain_exchange(seconds, tmp_path, monkeypatch):
    """A NaN pad height: reported at the same time, with the same rows kept, and the compiled
    report names the measurement the NaN came in by."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to MUJOCO_LOG.TXT there
    fast, plain = _both(_sim(), sabotage=_nan_pads_at(seconds))
    assert fast["record"].status == "diverged" and "road_fl = nan" in fast["record"].cause
    _assert_same(fast, plain, state=False)


@pytest.mark.parametrize(
    "name, overrides",
    [
        (FLAGSHIP, ("sim.delay_intervals=1",)),
        (FLAGSHIP, ("controller.type=lqr",)),
        ("multibody-passive-iso-c-50kmh", ()),
        ("half-fuzzy-hydraulic-iso-c-50kmh", ()),
    ],
    ids=["delay", "lqr", "passive", "lumped-half-car"],
)
def test_parts_without_a_compiled_form_run_the_plain_exchange(name, overrides):
    sim = _sim(name, overrides, seconds=0.05)
    assert compiled_exchange.for_master(run.master(sim)) is None


def test_a_run_uses_the_compiled_exchanges_where_it_can(monkeypatch):
    used = []
    original = compiled_exchange.CompiledExchanges.drive

    def spy(self, progress=None):
        used.append(self)
        return original(self, progress)

    monkeypatch.setattr(compiled_exchange.CompiledExchanges, "drive", spy)
    record = run.execute(_sim(seconds=0.05))
    assert len(used) == 1 and record.status == "ok" and record.n == 51


@pytest.mark.parametrize(
    "views, kinds, arrays",
    [
        ("_plant_views", "PLANT_KINDS", "_plant_arrays"),
        ("_controller_views", "CONTROLLER_KINDS", "_controller_arrays"),
        ("_master_views", "MASTER_KINDS", "_master_arrays"),
    ],
)
def test_the_kernel_sees_the_parts_own_arrays(views, kinds, arrays):
    """Each view the kernel rebuilds from a table is the part's array itself: same memory,
    same shape, same values."""
    sim = _sim(seconds=0.05)
    sim.plant.capture_poses(8, stride=3)
    fast = compiled_exchange.for_master(run.master(sim))
    fast._load()
    given = getattr(fast, arrays)
    table = compiled_exchange._table(given, getattr(compiled_exchange, kinds))
    seen = getattr(compiled_exchange, views)(table)
    assert seen._fields == given._fields
    for name, theirs, ours in zip(given._fields, given, seen, strict=True):
        assert ours.shape == theirs.shape and ours.dtype == theirs.dtype, name
        assert ours.ctypes.data == theirs.ctypes.data, name
        assert ours.strides == theirs.strides or theirs.size == 0, name
        np.testing.assert_array_equal(ours, theirs, err_msg=name)


def test_a_table_refuses_an_array_the_kernel_would_misread():
    arrays = compiled_exchange.MasterArrays(
        np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(2, dtype=np.int32), np.zeros(2)
    )
    with pytest.raises(ValueError, match="seen_index"):
        compiled_exchange._table(arrays, compiled_exchange.MASTER_KINDS)


def test_the_compiled_controller_is_the_python_one_to_the_bit():
    """``_controller_step`` against ``ForceTrackingLoop.step`` (around ``TwoLoopFuzzy``) over
    random measurements that also leave the fuzzy universes (the surfaces' clipped edges) and
    saturate the valves, the state carried across steps."""
    sim = _sim(seconds=0.05)
    master = run.master(sim)
    fast = compiled_exchange.for_master(master)
    master.reset()
    fast._load()
    controller, rng = sim.controller, np.random.default_rng(7)
    scale = np.array([0.3, 6.0, 0.3, 6.0] + [3000.0] * 4 + [0.5] * 4)  # beyond the universes
    n_commands = len(controller.commands)
    out = np.zeros(n_commands + len(controller.monitor_names))
    for _ in range(400):
        y = rng.normal(0.0, 1.0, len(scale)) * scale
        expected = controller.step(0.0, y.tolist(), master.interval)
        expected_monitor = list(controller.monitor)
        compiled_exchange._controller_step(
            y, master.interval, fast._controller_arrays, out[:n_commands], out[n_commands:]
        )
        assert out[:n_commands].tolist() == expected
        assert out[n_commands:].tolist() == expected_monitor
    assert np.any(np.abs(out[:n_commands]) == controller.pid.output_limit)
