"""`cosim run` recordings: the logged series are the Parquet columns; the scene is the car."""

import subprocess
import sys

import mujoco
import numpy as np
import pyarrow.parquet as pq
import pytest
from rerun.chunk import RrdReader

from cosim import replay as rp
from cosim.cli import main
from cosim.recording import (
    CHASE_ASPECT,
    CHASE_CAMERA,
    CHASE_FOV_Y_DEG,
    read_recording_series,
    read_recording_signals,
    recording_components,
    recording_has_blueprint,
)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    args = [
        "run",
        "multibody-fuzzy-iso-c-50kmh",
        "half-fuzzy-iso-c-50kmh",
        "--out",
        str(out),
        "--quiet",
        "--set",
        "sim.duration=0.5",
    ]
    assert main(args) == 0
    return out


def _check_series_equal_parquet(run_dir, root):
    table = pq.read_table(run_dir / "timeseries.parquet")
    signals = read_recording_signals(run_dir / "recording.rrd")[root]
    time = table.column("time").to_numpy()
    assert set(signals) == set(table.column_names) - {"time"}
    for column, (t, values) in signals.items():
        np.testing.assert_array_equal(np.round(t * 1e9), np.round(time * 1e9))
        np.testing.assert_array_equal(values, table.column(column).to_numpy())


def test_multibody_recording_holds_the_parquet_columns_and_the_linkage(runs):
    run_dir = runs / "multibody-fuzzy-iso-c-50kmh"
    _check_series_equal_parquet(run_dir, "multibody-fuzzy-iso-c-50kmh")
    assert recording_has_blueprint(run_dir / "recording.rrd")
    entities = set(recording_components(run_dir / "recording.rrd"))
    root = "/multibody-fuzzy-iso-c-50kmh/scene/bodies"
    for body in (
        "chassis",
        "lca_fl",
        "uca_fl",
        "upright_fl",
        "strut_rod_fl",
        "knuckle_rl",
        "wheel_rr",
        "pad_fl",
    ):
        assert f"{root}/{body}" in entities, body
    poses = read_recording_series(run_dir / "recording.rrd", "Transform3D:translation")
    # the scene at the default 60 Hz display rate: every 16th 1 ms exchange (16 ms <= 1/60 s)
    time_s, wheel = poses[f"{root}/wheel_fl"]
    np.testing.assert_allclose(time_s, np.arange(0, 501, 16) * 1e-3, atol=1e-12)
    assert wheel.shape == (32, 3)


def _static(path, entity: str, component: str):
    (value,) = [
        chunk.to_record_batch().column(component).to_pylist()[0]
        for chunk in RrdReader(path).stream()
        if chunk.is_static and chunk.entity_path == entity
        and component in chunk.to_record_batch().schema.names
    ]  # fmt: skip
    return value


def _to_frame(points, origin, quat_xyzw):
    """World ``points`` in the frame at ``origin`` turned by the unit quaternion (x, y, z, w)."""
    x, y, z, w = quat_xyzw
    turn = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip
    return (np.asarray(points) - origin) @ turn


def test_the_sprung_body_is_drawn_over_the_wheels_with_its_cg_and_moves(runs):
    run_dir = runs / "multibody-fuzzy-iso-c-50kmh"
    path, root = run_dir / "recording.rrd", "/multibody-fuzzy-iso-c-50kmh/scene/bodies"
    half = np.array(_static(path, f"{root}/chassis/hull", "Boxes3D:half_sizes")[0])
    centre = np.array(_static(path, f"{root}/chassis/hull", "Boxes3D:centers")[0])
    cg = np.array(_static(path, f"{root}/chassis/cg", "Ellipsoids3D:centers")[0])
    model = mujoco.MjModel.from_xml_path(str(run_dir / "model.xml"))
    np.testing.assert_allclose(cg, model.body("chassis").ipos, atol=1e-6)  # float32 stored
    position = read_recording_series(path, "Transform3D:translation")
    turn = read_recording_series(path, "Transform3D:quaternion")
    chassis, quat = position[f"{root}/chassis"][1], turn[f"{root}/chassis"][1]
    wheels = [position[f"{root}/wheel_{c}"][1][0] for c in ("fl", "fr", "rl", "rr")]
    local = _to_frame(wheels, chassis[0], quat[0]) - centre  # wheel centres from the hull's
    # over the wheelbase plus a tire radius (0.316 m) at each end, across the track
    np.testing.assert_allclose(half[0] - np.abs(local[:, 0]), 0.316, atol=0.01)
    np.testing.assert_allclose(np.abs(local[:, 1]), half[1], atol=0.01)
    assert np.ptp(chassis[:, 2]) > 1e-4 and np.ptp(quat[:, 1]) > 1e-5  # heaves and pitches


def test_force_arrows_from_the_contact_patches_at_the_stated_scale(runs):
    """The mean static tire load (the car's weight over four) draws 0.4 m; the arrow follows
    the tire-load column at the scene rows; it starts at the pad's top (within the tire's
    static deflection) beside the wheel."""
    run_dir = runs / "multibody-fuzzy-iso-c-50kmh"
    path, root = run_dir / "recording.rrd", "/multibody-fuzzy-iso-c-50kmh/scene"
    model = mujoco.MjModel.from_xml_path(str(run_dir / "model.xml"))
    car = [i for i in range(1, model.nbody) if not model.body(i).name.startswith("pad_")]
    weight = model.body_mass[car].sum() * -model.opt.gravity[2]
    scale = 0.4 / (weight / 4)
    table = pq.read_table(run_dir / "timeseries.parquet")
    vectors = read_recording_series(path, "Arrows3D:vectors")
    origins = read_recording_series(path, "Arrows3D:origins")
    position = read_recording_series(path, "Transform3D:translation")
    lengths = []
    for c in ("fl", "fr", "rl", "rr"):
        _, vector = vectors[f"{root}/forces/tire_load_{c}"]
        load = table.column(f"tire_load_{c}").to_numpy()[::16]  # the dynamic load
        np.testing.assert_allclose(vector[:, 2] - vector[0, 2], (load - load[0]) * scale, atol=1e-5)
        assert not vector[:, :2].any()
        lengths.append(vector[0, 2])
        origin = origins[f"{root}/forces/tire_load_{c}"][1][0]
        pad, wheel = (
            position[f"{root}/bodies/pad_{c}"][1][0],
            position[f"{root}/bodies/wheel_{c}"][1][0],
        )
        assert 0.0 <= pad[2] + 0.05 - origin[2] < 0.03  # pad top (half height 0.05 m)
        assert abs(origin[1]) > abs(wheel[1]) + 0.1  # beside the tire, outboard
        _, force = vectors[f"{root}/forces/act_force_{c}"]
        act = table.column(f"act_force_{c}").to_numpy()[::16]
        np.testing.assert_allclose(force[:, 2], act * scale, atol=1e-5)
    assert np.mean(lengths) == pytest.approx(0.4, rel=1e-3)
    tire = _static(path, f"{root}/forces/tire_load_fl", "Arrows3D:colors")
    actuator = _static(path, f"{root}/forces/act_force_fl", "Arrows3D:colors")
    assert tire != actuator


def test_linear_engine_recording_and_the_comparison_file(runs):
    _check_series_equal_parquet(runs / "half-fuzzy-iso-c-50kmh", "half-fuzzy-iso-c-50kmh")
    signals = read_recording_signals(runs / "comparison.rrd")
    for root in ("multibody-fuzzy-iso-c-50kmh", "half-fuzzy-iso-c-50kmh"):
        assert "heave_acc" in signals[root]
    assert recording_has_blueprint(runs / "comparison.rrd")


def test_rerun_verifies_a_run_recording(runs):
    cli = [sys.executable, "-m", "rerun_cli", "rrd", "verify"]
    path = runs / "multibody-fuzzy-iso-c-50kmh" / "recording.rrd"
    result = subprocess.run(
        [*cli, str(path)], capture_output=True, text=True, env=rp.viewer_env(), timeout=120
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_no_rrd_writes_no_recording(tmp_path):
    out = tmp_path / "r"
    assert main(["run", "quarter-passive-bump", "--out", str(out), "--quiet", "--no-rrd"]) == 0
    assert not (out / "recording.rrd").exists() and (out / "metrics.json").exists()


def test_road_mode_recording_draws_the_road(tmp_path):
    out = tmp_path / "road"
    args = ["run", "multibody-passive-iso-c-50kmh", "--out", str(out), "--quiet",
            "--set", "vehicle.test_mode=road", "--set", "sim.duration=0.3"]  # fmt: skip
    assert main(args) == 0
    entities = set(recording_components(out / "recording.rrd"))
    road = [e for e in entities if e.startswith("/multibody-passive-iso-c-50kmh/scene/road")]
    assert road, sorted(entities)[:10]
    assert "/multibody-passive-iso-c-50kmh/scene/bodies/chassis" in entities
    vertices, bodies = _road_mesh_and_bodies(out / "recording.rrd", "multibody-passive-iso-c-50kmh")
    assert _spans(vertices, bodies)
    assert np.ptp(vertices[:, 2]) > 0.0  # the ISO C profile, not a plane
    assert _chase_camera_sees_the_car(out / "recording.rrd", "multibody-passive-iso-c-50kmh") > 3.0


def _chase_camera_sees_the_car(path, root: str) -> float:
    """Asserts that the 3D view looks through the root's chase camera and that at every scene
    row every body origin is inside the camera's field of view (``CHASE_FOV_Y_DEG`` high,
    ``CHASE_ASPECT`` times as wide, a 10 % margin), in front of it; returns how far the car
    travelled (m), so that a camera standing still could not pass."""
    camera = f"/{root}/scene/{CHASE_CAMERA}"
    reader = RrdReader(path)
    tracked = [
        chunk.to_record_batch().column("EyeControls3D:tracking_entity").to_pylist()[0][0]
        for chunk in reader.stream(store=reader.blueprints()[0])
        if "EyeControls3D:tracking_entity" in chunk.to_record_batch().schema.names
    ]
    assert tracked == [camera]
    positions = read_recording_series(path, "Transform3D:translation")
    t_cam, eye = positions.pop(camera)
    _, turn = read_recording_series(path, "Transform3D:mat3x3")[camera]
    turn = turn.reshape(-1, 3, 3).transpose(0, 2, 1)  # rerun keeps 3x3 matrices column-major
    bodies = {e: p for e, (t, p) in positions.items() if e.startswith(f"/{root}/scene/bodies/")}
    assert all(len(p) == len(t_cam) for p in bodies.values())
    tan_y = np.tan(np.radians(CHASE_FOV_Y_DEG) / 2) * 0.9
    for points in bodies.values():
        local = np.einsum("kji,kj->ki", turn, points - eye)  # camera frame: right, down, forward
        assert np.all(local[:, 2] > 0.0)
        assert np.all(np.abs(local[:, 1] / local[:, 2]) < tan_y)
        assert np.all(np.abs(local[:, 0] / local[:, 2]) < tan_y * CHASE_ASPECT)
    chassis = bodies[f"/{root}/scene/bodies/chassis"]
    return float(np.linalg.norm(chassis[-1] - chassis[0]))


def _road_mesh_and_bodies(path, root: str) -> tuple[np.ndarray, np.ndarray]:
    """The logged road mesh's vertices (n, 3) and every body position of the car (m, 3)."""
    entity = f"/{root}/scene/road/surface"
    (vertices,) = [
        np.array(chunk.to_record_batch().column("Mesh3D:vertex_positions").to_pylist()[0])
        for chunk in RrdReader(path).stream()
        if chunk.is_static and chunk.entity_path == entity
    ]
    poses = read_recording_series(path, "Transform3D:translation")
    bodies = [p for e, (_, p) in poses.items() if e.startswith(f"/{root}/scene/bodies/")]
    return vertices, np.concatenate(bodies)


def _spans(vertices: np.ndarray, points: np.ndarray) -> bool:
    """Every point's (x, y) lies within the mesh's extent in x and y."""
    lo, hi = vertices[:, :2].min(axis=0), vertices[:, :2].max(axis=0)
    return bool(np.all((points[:, :2] >= lo) & (points[:, :2] <= hi)))


@pytest.mark.slow
def test_the_road_under_a_circle_run_spans_the_car(tmp_path):
    """On the 40 m circle the car leaves world x's strip (10 m to the left within 3 s): the road
    mesh covers every body's position, and is the flat road (z = 0)."""
    out = tmp_path / "circle"
    args = ["run", "multibody-road-circle-40m", "--out", str(out), "--quiet",
            "--set", "sim.duration=3"]  # fmt: skip
    assert main(args) == 0
    vertices, bodies = _road_mesh_and_bodies(out / "recording.rrd", "multibody-road-circle-40m")
    assert bodies[:, 1].max() > 5.0  # well off the strip y = +-track/2 along world x
    assert _spans(vertices, bodies)
    assert not vertices[:, 2].any()
    assert _chase_camera_sees_the_car(out / "recording.rrd", "multibody-road-circle-40m") > 20.0


def test_the_plant_captures_the_scene_rows_only():
    """Poses captured every 5th exchange are every 5th of those captured at every exchange (the
    scene rows 0, 5, 10, ...), and capturing does not change the record."""
    from cosim import run, scenario

    sc, src = scenario.load("ref-d-lqr-air-step-36kmh", ["sim.duration=0.2"])
    captured = {}
    for stride in (1, 5):
        sim = run.build(sc, src)
        rows = round(0.2 / sc.sim.interval) + 1
        sim.plant.capture_poses(-(-rows // stride), stride)
        record = run.execute(sim)
        captured[stride] = (sim.plant.pose_positions.copy(), record.columns())
    (every, plain), (fifth, strided) = captured[1], captured[5]
    np.testing.assert_array_equal(fifth, every[::5])
    for name, values in plain.items():
        np.testing.assert_array_equal(strided[name], values)


def test_display_stride_keeps_the_scene_at_or_above_the_display_rate():
    from cosim import scenario
    from cosim.display_rate import display_stride

    for rate, interval, stride in ((60.0, 1e-3, 16), (100.0, 1e-3, 10), (60.0, 5e-4, 33)):
        sc, _ = scenario.load(
            "quarter-passive-bump",
            [f"output.display_rate_hz={rate}", f"sim.timestep={interval}",
             f"sim.exchange_interval={interval}"],
        )  # fmt: skip
        assert display_stride(sc) == stride  # the largest n with n * interval <= 1 / rate
