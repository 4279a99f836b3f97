"""`cosim run` recordings: the logged series are the Parquet columns; the scene is the car."""

import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
from rerun.chunk import RrdReader

from cosim import replay as rp
from cosim.cli import main
from cosim.recording import (
    read_recording_series,
    recording_components,
    recording_has_blueprint,
    signal_entity,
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
    series = read_recording_series(run_dir / "recording.rrd")
    time = table.column("time").to_numpy()
    for column in table.column_names:
        if column == "time":
            continue
        (entity,) = [
            e for e in series if e.startswith(f"/{root}/signals/") and e.endswith(f"/{column}")
        ]
        t, values = series[entity]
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
    assert poses[f"{root}/wheel_fl"][1].shape == (501, 3)


def test_linear_engine_recording_and_the_comparison_file(runs):
    _check_series_equal_parquet(runs / "half-fuzzy-iso-c-50kmh", "half-fuzzy-iso-c-50kmh")
    series = read_recording_series(runs / "comparison.rrd")
    for root in ("multibody-fuzzy-iso-c-50kmh", "half-fuzzy-iso-c-50kmh"):
        assert signal_entity(root, "heave_acc") in series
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
