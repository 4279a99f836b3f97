"""A 20 mm x 50 mm cleat at 30 km/h under the multibody car in road mode: with the tandem-cam
enveloping tire (``[multibody.tire.enveloping]``) the front-left pad follows the effective road
of ``enveloping.effective_profile`` at the wheel centre, lower and longer than the cleat; with the
point contact (the table absent, or ``model = "point"``) it jumps onto the cleat itself."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cosim import run, scenario
from cosim.errors import InputError
from cosim.params import load_params
from cosim.paths import params_dir
from cosim.roads import CleatRoad, FadedRoad, SineRoad
from cosim.vehicle import assembly, rig
from cosim.vehicle.enveloping import TYPICAL_TANDEM as ENVELOPING
from cosim.vehicle.enveloping import Enveloping, effective_profile

HEIGHT, LENGTH, START = 0.02, 0.05, 3.0  # m: the cleat, START m ahead of the front axle
SPEED = 30 / 3.6  # m/s


def car_file(tmp: Path, model: str | None) -> Path:
    """The built-in multibody car with ``[multibody.tire.enveloping]`` of ``model`` (None:
    without the table)."""
    text = (params_dir() / "multibody_ref_a.toml").read_text()
    if model is not None:
        lines = [f"{k} = {v!r}" for k, v in {**ENVELOPING, "model": model}.items()]
        text += "\n[multibody.tire.enveloping]\n" + "\n".join(lines).replace("'", '"') + "\n"
    path = tmp / f"car_{model}.toml"
    path.write_text(text)
    return path


def cleat_plant(tmp: Path, model: str | None, height: float = HEIGHT):
    """The multibody plant of the car at 30 km/h over a cleat of ``height``, passive."""
    source = tmp / f"cleat_{model}.toml"
    source.write_text(
        f'[vehicle]\nmodel = "multibody"\nparams = "{car_file(tmp, model).name}"\n'
        f'test_mode = "road"\n'
        f'[road]\ntype = "cleat"\nheight = {height}\nlength = {LENGTH}\nstart = {START}\n'
        f"[drive]\nspeed_kmh = {SPEED * 3.6!r}\n"
        '[controller]\ntype = "passive"\n[actuator]\ntype = "ideal"\n'
        '[sim]\nengine = "mujoco"\nduration = 0.6\ntimestep = 0.0005\n'
        "exchange_interval = 0.001\n"
    )
    return run.build(*scenario.load(str(source), [])).plant


def cleat_run(tmp: Path, model: str | None) -> dict[str, np.ndarray]:
    """The car over the cleat: per physics step the time, the front-left wheel centre's
    distance along the road, wheel-centre rise, tire load and road (pad top)."""
    plant = cleat_plant(tmp, model)
    plant.reset()
    names = plant.measurement_names
    idx = [names.index(n) for n in ("wheel_fl", "tire_load_fl", "road_fl")]
    wheel = plant._wheel_bodies[0]
    out = np.zeros(len(names))
    rows = []
    for k in range(len(plant.inputs.time) - 1):
        plant.advance(1)
        plant.measure(out)
        s = float(plant.data.xpos[wheel][0]) - plant.front_axle_x0
        rows.append([(k + 1) * plant.dt, s, *out[idx]])
    t, s, rise, load, road = np.array(rows).T
    static = plant.static_tire_load["fl"]
    return {"t": t, "s": s, "rise": rise, "load": static + load, "road": road, "plant": plant}


def test_cleat_enveloped_and_point_contact(tmp_path):
    """Enveloped, the road under the front-left tire is the effective profile at the wheel
    centre (within 0.4 mm of ``effective_profile`` of the cleat on a 0.25 mm grid: the plant
    envelopes it on a 1 mm grid), peaks below the cleat's 20 mm and lasts more than twice its
    50 mm; the tire load peaks lower than on the point contact, which jumps onto
    the cleat (its full 20 mm for 50 mm of travel), and the wheel centre rises more (the point
    contact's 6 ms cleat is an impulse the wheel's mass filters)."""
    env_run = cleat_run(tmp_path, "tandem")
    point = cleat_run(tmp_path, None)
    plant = env_run["plant"]
    radius, rate = plant.spec.tire_radius, load_params(car_file(tmp_path, None))["tire_rate_front"]
    a = rig.contact_half_length(radius, plant.static_tire_load["fl"], rate)
    env = Enveloping.from_table(ENVELOPING, radius, a)
    grid = np.arange(START - 1.0, START + 1.0, 0.00025)
    w, _ = effective_profile(grid, CleatRoad(HEIGHT, LENGTH, START).height(grid), env)
    expected = np.interp(env_run["s"], grid, w)
    error = np.abs(env_run["road"] - expected).max()
    above = env_run["road"] > 0.05 * HEIGHT
    extent = env_run["s"][above].max() - env_run["s"][above].min()
    print(
        f"a = {a * 1e3:.1f} mm; enveloped road peak {env_run['road'].max() * 1e3:.2f} mm "
        f"(closed form {w.max() * 1e3:.2f} mm, largest difference {error * 1e3:.3f} mm), above "
        f"1 mm over {extent * 1e3:.0f} mm of travel; point road peak "
        f"{point['road'].max() * 1e3:.2f} mm; tire load peak {env_run['load'].max():.0f} N "
        f"enveloped, {point['load'].max():.0f} N point (static {plant.static_tire_load['fl']:.0f}"
        f" N); wheel-centre rise peak {env_run['rise'].max() * 1e3:.2f} mm enveloped, "
        f"{point['rise'].max() * 1e3:.2f} mm point"
    )
    assert error < 4e-4
    assert env_run["road"].max() < HEIGHT
    assert extent > 2 * LENGTH
    assert point["road"].max() == pytest.approx(HEIGHT)
    assert env_run["load"].max() < point["load"].max()
    assert env_run["rise"].max() > point["rise"].max()


def test_point_model_is_the_road_itself(tmp_path):
    """``model = "point"`` and no table both read the road at the contact point (no envelopes);
    the table's keys are checked with the parameter set's."""
    for model in (None, "point"):
        params = load_params(car_file(tmp_path, model))
        assembly.check_tables(params)
        assert rig.tire_envelopes(params, dict.fromkeys(("fl", "fr", "rl", "rr"), 3000.0)) is None
    params = load_params(car_file(tmp_path, "tandem"))
    envelopes = rig.tire_envelopes(params, dict.fromkeys(("fl", "fr", "rl", "rr"), 3000.0))
    assert [e.model for e in envelopes] == ["tandem"] * 4
    bad = car_file(tmp_path, "tandem")
    bad.write_text(bad.read_text().replace("pairs = 1", "pairs = 0"))
    with pytest.raises(InputError, match="pairs"):
        assembly.check_tables(load_params(bad))


def test_contact_half_length_is_the_chord_at_static_deflection():
    """The half-chord a circle of radius r cuts at depth delta: a^2 + (r - delta)^2 = r^2."""
    r, load, rate = 0.316, 3500.0, 310000.0
    delta = load / rate
    a = rig.contact_half_length(r, load, rate)
    assert a**2 + (r - delta) ** 2 == pytest.approx(r**2, rel=1e-12)


def test_tall_cleat_needs_enveloping(tmp_path):
    """A 30 mm cleat jumps the point-contact pad more than half its 50 mm half-thickness in one
    step (an input error that names the remedy); the enveloping tire rolls over it."""
    with pytest.raises(InputError, match=r"rises 30\.0 mm.*multibody\.tire\.enveloping"):
        cleat_plant(tmp_path, None, height=0.03)
    assert cleat_plant(tmp_path, "tandem", height=0.03).road_pads is not None


def test_cleat_road_shape():
    """``type = "cleat"``: its height on (start, start + length], level elsewhere, slope 0."""
    road = CleatRoad(HEIGHT, LENGTH, START)
    s = np.array([START - 0.01, START, START + 1e-6, START + LENGTH, START + LENGTH + 1e-6])
    assert road.height(s).tolist() == [0.0, 0.0, HEIGHT, HEIGHT, 0.0]
    assert not road.slope(s).any()
    with pytest.raises(ValueError, match="length"):
        CleatRoad(HEIGHT, 0.0, START)


@pytest.mark.parametrize("model", [None, "tandem"])
def test_pad_placement_fast_path_is_the_reference(model):
    """``RoadPads.place`` (compiled) puts the pads, their tilt and the tires' road where
    ``place_reference`` (plain Python, the same arithmetic) puts them, on a sloped road with a
    cleat, for wheel centres anywhere along it (beyond both ends of its grid too)."""
    road = FadedRoad(SineRoad(0.01, 0.7), 1.0)
    cleat = CleatRoad(HEIGHT, LENGTH, START)

    class Both:  # a sloped road with the cleat on it
        def height(self, s, track="left"):
            return road.height(s, track) + cleat.height(s, track)

        def slope(self, s, track="left"):
            return road.slope(s, track)

    envelopes = None
    if model is not None:
        envelopes = [Enveloping.from_table({**ENVELOPING, "model": model}, 0.3, 0.05)] * 4
    centres = np.random.default_rng(7).uniform([-2.0, -1.0], [7.0, 1.0], size=(200, 2))
    sides = {}
    for place in ("place", "place_reference"):
        data = SimpleNamespace(
            xpos=np.zeros((6, 3)), mocap_pos=np.zeros((4, 3)), mocap_quat=np.zeros((4, 4))
        )
        tire_road = np.zeros((4, 3))
        pads = rig.RoadPads(
            data, Both(), [2, 3, 4, 5], ["left", "right", "left", "right"], half_z=0.05,
            x0=-0.4, s_min=-1.0, s_max=6.0, max_step_m=0.01, dt=5e-4, envelopes=envelopes,
            tire_road=tire_road,
        )  # fmt: skip
        got = []
        for x, y in centres:
            data.xpos[2:, 0] = x + np.array([0.0, 0.01, -2.6, -2.59])
            data.xpos[2:, 1] = y
            getattr(pads, place)(0.007, 0.3)
            got.append(np.hstack([data.mocap_pos, data.mocap_quat, tire_road]).copy())
        sides[place] = np.array(got)
    assert np.ptp(sides["place"][:, :, 2]) > HEIGHT  # the pads rose onto the cleat
    np.testing.assert_allclose(sides["place"], sides["place_reference"], rtol=1e-14, atol=1e-15)
