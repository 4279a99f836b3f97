"""The co-simulation master on the linear plant: ZOH, delay, noise, determinism."""

import hashlib

import numpy as np
import pytest

from cosim import run, scenario
from cosim.twin import simulate


def _sim(name, *overrides):
    scen, source = scenario.load(name, list(overrides))
    return run.build(scen, source)


def test_passive_closed_loop_equals_open_loop_twin_response():
    """The master stepping the plant with a zero-force controller reproduces the twin's open-loop
    response computed in one shot (modal recursion)."""
    sim = _sim("half-passive-iso-c-50kmh", "sim.duration=3")
    rec = run.execute(sim)
    plant = sim.plant
    twin = plant.twin
    u = np.zeros((len(sim.inputs.time), len(twin.inputs)))
    nc = len(sim.corners)
    u[:, :nc], u[:, nc : 2 * nc] = sim.inputs.road, sim.inputs.road_rate
    u[:, twin.inputs.index("pitch_moment")] = sim.inputs.pitch_moment
    expected = simulate(twin, u)
    got = rec.columns()
    for name in ("heave_acc", "pitch", "susp_travel_f", "tire_load_r"):
        ref = expected[:, twin.outputs.index(name)]
        np.testing.assert_allclose(got[name], ref, atol=1e-9 * np.abs(ref).max())


def test_exchange_interval_holds_commands_between_exchanges():
    sim = _sim(
        "half-passive-iso-c-50kmh",
        "sim.duration=1",
        "controller.type=skyhook",
        "sim.exchange_interval=0.005",
    )
    rec = run.execute(sim)
    assert rec.n == 201  # 1 s at 5 ms, both ends
    np.testing.assert_allclose(np.diff(rec.columns()["time"]), 0.005)


def test_measurement_delay_shifts_what_the_controller_sees():
    """A skyhook force is -c_sky times the body velocity it is shown: with a delay of d intervals
    the command at exchange k is -c_sky times the measurement recorded at k - d."""
    d = 3
    args = ("half-passive-iso-c-50kmh", "sim.duration=0.5", "controller.type=skyhook")
    rec = run.execute(_sim(*args, f"sim.delay_intervals={d}"))
    vel = rec.measurements[: rec.n, rec.measurement_names.index("body_vel_f")]
    cmd = rec.commands[: rec.n, rec.command_names.index("act_demand_f")]
    c_sky = -cmd[100] / vel[100 - d]
    assert c_sky > 0
    np.testing.assert_allclose(cmd[d:], -c_sky * vel[:-d], rtol=1e-9, atol=1e-9)
    assert np.all(cmd[:d] == -c_sky * vel[0])


def _hash(rec) -> str:
    h = hashlib.sha256()
    for name, values in rec.columns().items():
        h.update(name.encode())
        h.update(np.ascontiguousarray(values).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("controller", ["passive", "skyhook", "fuzzy", "lqr"])
def test_same_scenario_and_seed_give_bit_identical_records(controller):
    args = (
        "half-passive-iso-c-50kmh",
        "sim.duration=1",
        f"controller.type={controller}",
        "sim.sensor_noise.heave_vel=0.01",
    )
    assert _hash(run.execute(_sim(*args))) == _hash(run.execute(_sim(*args)))


def test_lumped_strut_velocity_is_the_suspension_travel_rate():
    """On the lumped models the actuator sits on the wheel-centre travel (motion ratio 1)."""
    for engine in ("linear", "mujoco"):
        sim = _sim("half-fuzzy-iso-c-50kmh", "sim.duration=0.5", f"sim.engine={engine}")
        cols = run.execute(sim).columns()
        for c in ("f", "r"):
            np.testing.assert_allclose(
                cols[f"strut_vel_{c}"], cols[f"susp_vel_{c}"], atol=1e-9, rtol=1e-6
            )


class _RampPlant:
    """One displacement measurement that rises by 0.1 m per exchange; NaN from ``nan_at``."""

    measurement_names = ("heave",)
    command_names = ("act_demand",)
    dt = 1e-3
    static_tire_load: dict = {}

    def __init__(self, nan_at=None):
        self.nan_at, self.step_index = nan_at, 0

    def reset(self):
        self.step_index = 0

    def measure(self, out):
        k = self.step_index
        out[0] = float("nan") if self.nan_at is not None and k >= self.nan_at else 0.1 * k

    def apply(self, commands):
        pass

    def advance(self, n_steps):
        self.step_index += n_steps


class _Recorder:
    measurements = ("heave",)
    commands = ("act_demand",)
    monitor_names = ()

    def __init__(self):
        self.monitor, self.seen = [], []

    def reset(self):
        self.seen = []

    def step(self, t, y, dt):
        self.seen.append(y[0])
        return [0.0]


@pytest.mark.parametrize("nan_at", [None, 13])
def test_bounds_are_checked_in_blocks_and_the_run_ends_before_the_first_bad_row(nan_at):
    """heave passes its 1 m bound at exchange 11 (1.1 m); the block check finds it later but
    reports t = 11 ms and keeps rows 0-10 only; a NaN is caught at once, never handed on."""
    from cosim.loop import BOUNDS_BLOCK, Master, drive

    controller = _Recorder()
    rec = drive(Master(_RampPlant(nan_at), controller, duration=0.1, interval=1e-3))
    assert rec.status == "diverged" and "heave = 1.1" in rec.cause
    assert rec.stop_time == pytest.approx(11e-3) and rec.n == 11
    assert all(np.isfinite(controller.seen))
    # the block of rows 0-15 is checked at exchange 15, before its controller step
    assert len(controller.seen) == (nan_at if nan_at is not None else BOUNDS_BLOCK - 1)
