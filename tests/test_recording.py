"""recording.rrd: column-logged signals and scene read back exactly; blueprint; replay guard."""

import contextlib
import signal
import subprocess
import sys
import time

import mujoco
import numpy as np
import psutil
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from cosim import recording as rec
from cosim import replay as rp
from cosim.errors import InputError

TINY_CAR = """
<mujoco>
  <asset><material name="rubber" rgba="0.1 0.1 0.1 1"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="chassis" pos="0 0 0.5">
      <freejoint/>
      <geom name="shell" type="box" size="0.4 0.2 0.1" rgba="0.3 0.4 0.6 0.3"/>
      <geom name="ghost" type="sphere" size="0.05" rgba="1 0 0 0"/>
      <geom name="hidden" type="sphere" size="0.05" group="3"/>
      <body name="arm" pos="0.3 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom name="link" type="capsule" fromto="0 0 0 0.2 0 -0.2" size="0.02"/>
        <body name="wheel" pos="0.2 0 -0.2">
          <joint name="spin" type="hinge" axis="0 1 0"/>
          <geom name="tire" type="cylinder" size="0.15 0.05" euler="90 0 0" material="rubber"/>
        </body>
      </body>
      <body pos="-0.3 0 0">
        <joint name="slide" type="slide" axis="0 0 1"/>
        <geom name="bob" type="sphere" size="0.07"/>
        <geom type="ellipsoid" size="0.1 0.05 0.03" pos="0 0 0.1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
DT, N = 1e-3, 2001  # 2 s at 1 kHz, both ends


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_string(TINY_CAR)


def _body_poses(model, n):
    """World poses of every body over ``n`` steps of the model falling onto its floor."""
    data = mujoco.MjData(model)
    names = rec.mujoco_body_names(model)
    pos, quat = np.zeros((n, model.nbody, 3)), np.zeros((n, model.nbody, 4))
    for k in range(n):
        mujoco.mj_forward(model, data)
        pos[k], quat[k] = data.xpos, data.xquat
        mujoco.mj_step(model, data)
    return {names[b]: (pos[:, b], quat[:, b]) for b in range(1, model.nbody)}


def _columns(seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    names = ("heave_acc", "susp_travel_fl", "tire_load_fl", "act_force_fl", "act_demand_fl")
    names += ("valve_fl", "fuzzy_force", "closure_fl")
    return {"time": np.arange(N) * DT} | {name: rng.normal(size=N) for name in names}


@pytest.fixture(scope="module")
def written(model, tmp_path_factory):
    scene = rec.scene_from_mujoco(model)
    poses = _body_poses(model, N)
    x = np.linspace(-2.0, 10.0, 121)
    road = (x, np.array([0.2, -0.2]), 0.01 * np.vstack([np.sin(x), np.cos(x)]))
    arrows = {"act_fl": (poses["arm"][0], np.tile([0.0, 0.0, 0.1], (N, 1)))}
    roots = {
        "passive": rec.RunData(_columns(1), scene, poses, road=road),
        "fuzzy": rec.RunData(
            _columns(2), scene, poses, arrows=arrows, controller_columns=("fuzzy_force",)
        ),
    }
    path = tmp_path_factory.mktemp("rrd") / "recording.rrd"
    rec.write_recording(path, app_id="cosim-test", roots=roots, blueprint_title="tiny")
    return path, roots


def test_scene_from_mujoco_keeps_visible_primitives_on_their_bodies(model):
    scene = rec.scene_from_mujoco(model)
    bodies = {b.name: {s.name: s for s in b.shapes} for b in scene.bodies}
    assert set(bodies) == {"chassis", "arm", "wheel", "body4"}  # no world body: floor skipped
    assert set(bodies["chassis"]) == {"shell"}  # alpha 0 and group 3 are invisible
    assert bodies["chassis"]["shell"].size == pytest.approx((0.4, 0.2, 0.1))
    assert bodies["chassis"]["shell"].rgba == pytest.approx((0.3, 0.4, 0.6, 0.3))
    link = bodies["arm"]["link"]
    assert link.kind == "capsule"
    assert link.size == pytest.approx((0.02, np.hypot(0.2, 0.2) / 2))
    assert link.pos == pytest.approx((0.1, 0.0, -0.1))
    assert bodies["wheel"]["tire"].kind == "cylinder"
    assert bodies["wheel"]["tire"].rgba == pytest.approx((0.1, 0.1, 0.1, 1.0))  # its material
    assert {s.kind for s in bodies["body4"].values()} == {"sphere", "ellipsoid"}
    assert set(bodies["body4"]) == {"bob", "geom7"}


def test_every_series_reads_back_exactly_with_ns_times(written):
    path, roots = written
    signals = rec.read_recording_signals(path)
    assert set(signals) == set(roots)
    ns = np.round(np.arange(N) * DT * 1e9)
    for root, run in roots.items():
        assert set(signals[root]) == set(run.columns) - {"time"}
        for column, (time_s, got) in signals[root].items():
            np.testing.assert_array_equal(np.round(time_s * 1e9), ns)
            np.testing.assert_array_equal(got, run.columns[column])


def test_scene_has_every_body_transform_and_its_shapes(written, model):
    path, roots = written
    translations = rec.read_recording_series(path, "Transform3D:translation")
    quaternions = rec.read_recording_series(path, "Transform3D:quaternion")
    components = rec.recording_components(path)
    for root in roots:
        for body in roots[root].scene.bodies:
            entity = f"/{root}/scene/bodies/{body.name}"
            pos, quat = roots[root].body_poses[body.name]
            time_s, got = translations[entity]
            assert len(time_s) == N
            np.testing.assert_array_equal(got, pos.astype(np.float32))  # rerun stores float32
            xyzw = quat[:, [1, 2, 3, 0]].astype(np.float32)
            np.testing.assert_array_equal(quaternions[entity][1], xyzw)
            for shape in body.shapes:
                kind = {"box": "Boxes3D", "capsule": "Capsules3D", "cylinder": "Cylinders3D"}
                archetype = kind.get(shape.kind, "Ellipsoids3D")
                assert f"{archetype}:quaternions" in components[f"{entity}/{shape.name}"]
    assert "LineStrips3D:strips" in components["/passive/scene/road/tracks"]
    assert "Mesh3D:vertex_positions" in components["/passive/scene/road/surface"]
    arrows = rec.read_recording_series(path, "Arrows3D:vectors")
    assert set(arrows) == {"/fuzzy/scene/forces/act_fl"}
    assert arrows["/fuzzy/scene/forces/act_fl"][1].shape == (N, 3)


def test_recording_stores_a_blueprint_overlaying_the_roots(written):
    path = written[0]
    assert rec.recording_has_blueprint(path)
    reader = RrdReader(path)
    stored: dict[str, list] = {}
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.startswith(("TimePanelBlueprint:", "ViewContents:")):
                stored.setdefault(name, []).extend(batch.column(name).to_pylist())
    assert stored["TimePanelBlueprint:timeline"] == [["sim_time"]]
    queries = {q for rules in stored["ViewContents:query"] for q in rules}
    assert {"+ /passive/signals", "+ /fuzzy/signals"} <= queries
    assert {"+ /passive/scene/**", "+ /fuzzy/scene/**"} <= queries
    panels = _panels(path)
    assert panels["tire loads (N)"] == {"passive": ["tire_load_fl"], "fuzzy": ["tire_load_fl"]}
    assert panels["controller internals"] == {"fuzzy": ["fuzzy_force"]}  # that root's monitor
    other = {root: sorted(columns) for root, columns in panels["other"].items()}
    assert other == {"passive": ["closure_fl", "fuzzy_force"], "fuzzy": ["closure_fl"]}


def _blueprint_rows(path) -> dict[str, dict[str, list]]:
    """Blueprint entity path -> component -> its logged values."""
    reader = RrdReader(path)
    rows: dict[str, dict[str, list]] = {}
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                rows.setdefault(chunk.entity_path, {})[name] = batch.column(name).to_pylist()
    return rows


def _panels(path) -> dict[str, dict[str, list[str]]]:
    """Each time-series view's name -> root -> the columns it draws (the signal-struct fields
    its line visualizers select), in the order of the lines."""
    rows = _blueprint_rows(path)
    names = {
        entity: values["ViewBlueprint:display_name"][0][0]
        for entity, values in rows.items()
        if values.get("ViewBlueprint:class_identifier") == [["TimeSeries"]]
    }
    panels: dict[str, dict[str, list[str]]] = {name: {} for name in names.values()}
    for entity in rows:  # the lines of a view in no particular order (their ids are random)
        values = rows[entity]
        if "VisualizerInstruction:component_map" not in values:
            continue
        view, rest = entity.split("/ViewContents/overrides/")
        root = rest.split("/")[0]
        ((mapping,),) = values["VisualizerInstruction:component_map"]
        assert mapping["target"] == "Scalars:scalars" and mapping["source_component"] == rec.SIGNALS
        panels[names[view]].setdefault(root, []).append(mapping["selector"].removeprefix("."))
    return panels


#: the units of the fixture's columns, by hand
UNITS = {"heave_acc": "m/s2", "susp_travel_fl": "m", "tire_load_fl": "N", "act_force_fl": "N"}
UNITS |= {"act_demand_fl": "N", "valve_fl": "V"}


def test_every_panel_holds_one_unit_and_names_it(written):
    path, roots = written
    panels = _panels(path)
    shown = [c for by_root in panels.values() for cs in by_root.values() for c in cs]
    assert len(shown) == sum(len(run.columns) - 1 for run in roots.values())  # each once
    for name, by_root in panels.items():
        units = {UNITS.get(c, "") for cs in by_root.values() for c in cs}
        assert len(units) == 1, (name, by_root)
        (unit,) = units
        assert name.endswith(f"({unit})") if unit else "(" not in name
    assert sorted(panels["actuator demand vs force fl (N)"]["fuzzy"]) == [
        "act_demand_fl",
        "act_force_fl",
    ]


def test_the_eye_frames_every_body_at_the_start(written):
    """Every body origin at t = 0 lies inside the 3D view's field of view (rerun's eye: 55 deg
    vertically; a view 0.55 as wide as tall, as beside the panels, sees 16 deg either side)
    and the car is not a dot (its farthest body at least 4 deg off the line of sight)."""
    path = written[0]
    (eye,) = [v for e, v in _blueprint_rows(path).items() if e.endswith("/EyeControls3D")]
    position = np.array(eye["EyeControls3D:position"][0][0])
    target = np.array(eye["EyeControls3D:look_target"][0][0])
    poses = rec.read_recording_series(path, "Transform3D:translation")
    points = np.array([values[0] for _, values in poses.values()])  # each body at t = 0
    sight = (target - position) / np.linalg.norm(target - position)
    rays = points - position
    angles = np.degrees(np.arccos(rays @ sight / np.linalg.norm(rays, axis=1)))
    assert angles.max() < 16.0
    assert angles.max() > 4.0
    assert position[0] > target[0] and position[1] > target[1] and position[2] > target[2]


def test_log_rows_in_slices_log_what_one_call_logs(model, tmp_path):
    """The live stream's batches: ``log_rows`` over consecutive ranges gives exactly the rows of
    one ``write_recording``; the scene is at the rows 0, 7, 14, ... only."""
    stride = 7
    poses = _body_poses(model, N)
    scene_poses = {name: (p[::stride], q[::stride]) for name, (p, q) in poses.items()}
    arrows = {"act_fl": (scene_poses["arm"][0], np.tile([0.0, 0.0, 0.1], (len(range(0, N, 7)), 1)))}
    run = rec.RunData(
        _columns(3), rec.scene_from_mujoco(model), scene_poses, arrows=arrows, scene_stride=stride
    )
    whole, sliced = tmp_path / "whole.rrd", tmp_path / "sliced.rrd"
    rec.write_recording(whole, app_id="cosim-test", roots={"r": run})
    stream = rr.RecordingStream("cosim-test", send_properties=False)
    stream.save(sliced, default_blueprint=rec.blueprint({"r": run}))
    rec.log_static(stream, "r", run)
    for start, stop in ((0, 500), (500, 500), (500, 1203), (1203, N)):
        rec.log_rows(stream, "r", run, start, stop)
    stream.flush()
    stream.disconnect()
    a, b = rec.read_recording_signals(whole)["r"], rec.read_recording_signals(sliced)["r"]
    assert set(a) == set(b) == set(run.columns) - {"time"}
    for column in a:
        np.testing.assert_array_equal(a[column][0], b[column][0])
        np.testing.assert_array_equal(a[column][1], b[column][1])
    for component in ("Transform3D:translation", "Arrows3D:vectors"):
        a, b = (
            rec.read_recording_series(whole, component),
            rec.read_recording_series(sliced, component),
        )
        assert set(a) == set(b) and a
        for entity in a:
            np.testing.assert_array_equal(a[entity][0], b[entity][0])
            np.testing.assert_array_equal(a[entity][1], b[entity][1])
    time_s, _ = rec.read_recording_series(whole, "Transform3D:translation")["/r/scene/bodies/arm"]
    np.testing.assert_array_equal(
        np.round(time_s * 1e9), np.round(np.arange(0, N, stride) * DT * 1e9)
    )


def test_rerun_cli_verifies_the_file(written):
    cli = [sys.executable, "-m", "rerun_cli", "rrd"]
    env = rp.viewer_env()
    usage = subprocess.run([*cli, "--help"], capture_output=True, text=True, env=env, timeout=60)
    if "verify" not in usage.stdout:
        pytest.skip("the installed rerun CLI has no `rrd verify`")
    result = subprocess.run(
        [*cli, "verify", str(written[0])], capture_output=True, text=True, env=env, timeout=60
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_recordings_written_in_turn_do_not_mix(tmp_path):
    for name in ("a", "b"):
        run = rec.RunData({"time": np.arange(5) * DT, "heave": np.arange(5.0)})
        rec.write_recording(tmp_path / f"{name}.rrd", app_id="cosim-test", roots={name: run})
    assert set(rec.read_recording_signals(tmp_path / "b.rrd")) == {"b"}


def test_pose_rows_must_match_the_run(tmp_path):
    run = rec.RunData(
        {"time": np.arange(5) * DT}, body_poses={"x": (np.zeros((4, 3)), np.zeros((4, 4)))}
    )
    with pytest.raises(
        ValueError, match=r"r: body_poses\['x'\] has 4 rows, the run has 5 scene rows"
    ):
        rec.write_recording(tmp_path / "r.rrd", app_id="cosim-test", roots={"r": run})
    assert not any(tmp_path.iterdir())  # refused before any file was opened


def test_lumped_poses_rotate_pitch_then_roll_like_mujoco():
    corners, xs, ys = ("fl", "fr", "rl", "rr"), (1.2, 1.2, -1.4, -1.4), (0.75, -0.75) * 2
    scene = rec.lumped_scene(corners, xs, ys, has_seat=True)
    cols = {"time": np.zeros(1), "heave": [0.01], "pitch": [0.05], "roll": [-0.03]}
    poses = rec.lumped_body_poses(cols, corners, xs, ys, has_seat=True)
    assert set(poses) == {b.name for b in scene.bodies}
    q_pitch, q_roll, expected = np.zeros(4), np.zeros(4), np.zeros(4)
    mujoco.mju_axisAngle2Quat(q_pitch, [0.0, 1.0, 0.0], 0.05)
    mujoco.mju_axisAngle2Quat(q_roll, [1.0, 0.0, 0.0], -0.03)
    mujoco.mju_mulQuat(expected, q_pitch, q_roll)
    np.testing.assert_allclose(poses["body"][1][0], expected, atol=1e-15)
    np.testing.assert_allclose(poses["wheel_rl"][0][0], [-1.4, 0.75, 0.3])


def test_signal_panels_one_quantity_and_unit_each():
    panels = {
        "heave_acc": ("body accelerations (m/s2)", "m/s2"),
        "seat_acc": ("body accelerations (m/s2)", "m/s2"),
        "pitch_acc": ("body angular accelerations (rad/s2)", "rad/s2"),
        "heave": ("body displacements (m)", "m"),
        "pitch": ("body angles (rad)", "rad"),
        "pitch_rate": ("body rates (rad/s)", "rad/s"),
        "heave_vel": ("body velocities (m/s)", "m/s"),
        "susp_travel_fl": ("suspension travel (m)", "m"),
        "susp_vel_r": ("suspension velocities (m/s)", "m/s"),
        "tire_load": ("tire loads (N)", "N"),
        "road_fl": ("road (m)", "m"),
        "act_demand_seat": ("actuator demand vs force seat (N)", "N"),
        "act_force_rr": ("actuator demand vs force rr (N)", "N"),
        "act_force": ("actuator demand vs force (N)", "N"),
        "valve_rr": ("valve voltages (V)", "V"),
        "fuzzy_pitch_moment": ("controller moments (N.m)", "N.m"),
        "smc_s_roll": ("sliding surfaces, angular (rad/s)", "rad/s"),
        "smc_s_wheel_fl": ("sliding surfaces (m/s)", "m/s"),
        "smc_s_heave": ("sliding surfaces (m/s)", "m/s"),
        "wheel_vel_fl": ("wheel velocities (m/s)", "m/s"),
        "seat_vel": ("body velocities (m/s)", "m/s"),
        "strut_vel_rl": ("suspension velocities (m/s)", "m/s"),
        "steer_angle": ("steering-wheel angle (rad)", "rad"),
        "closure_fl": ("other", ""),
    }
    assert {name: rec.signal_panel(name) for name in panels} == panels
    monitors = ("sky_force", "act_demand_fl")
    assert rec.signal_panel("sky_force", monitors) == ("controller internals", "")
    # an outer loop's demand sits beside the force it asks for
    assert rec.signal_panel("act_demand_fl", monitors) == rec.signal_panel("act_force_fl")


def test_replay_without_a_display_says_so(written, monkeypatch, capsys):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert rp.replay(written[0].parent, web=False) == 1
    message = capsys.readouterr().err
    assert "no display" in message and "--web" in message


def test_replay_web_serves_on_localhost_with_analytics_off(written, monkeypatch):
    calls = []
    popen = subprocess.Popen

    def fake_popen(command, env, start_new_session):
        calls.append((command, env, start_new_session))
        return popen([sys.executable, "-c", "pass"], env=env, start_new_session=True)

    monkeypatch.setattr(rp.subprocess, "Popen", fake_popen)
    monkeypatch.delenv("CI", raising=False)
    assert rp.replay(written[0], web=True) == 0
    ((command, env, own_group),) = calls
    assert command[-4:] == [str(written[0]), "--web-viewer", "--bind", "127.0.0.1"]
    assert env["CI"] == "1"
    assert own_group  # so that stop_group reaches every process it starts


def _gone(pid: int) -> bool:
    """No such process, or only its exit status is left (a zombie runs nothing, holds no port)."""
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def test_stop_group_escalates_until_every_process_of_the_group_is_gone(monkeypatch):
    """A non-interactive shell's background job ignores SIGINT: SIGTERM must follow."""
    monkeypatch.setattr(rp, "STOP_WAIT_S", 0.5)
    viewer = subprocess.Popen(["sh", "-c", "sleep 60 & wait"], start_new_session=True)
    for _ in range(100):
        children = psutil.Process(viewer.pid).children(recursive=True)
        if children:
            break
        time.sleep(0.05)
    assert children
    rp.stop_group(viewer)
    assert viewer.returncode is not None
    for child in children:
        assert _gone(child.pid)


def _port_free(port: int) -> bool:
    import socket

    with socket.socket() as sock:
        try:
            sock.bind((rp.LOCALHOST, port))
        except OSError:
            return False
    return True


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_replay_web_stopped_by_a_signal_leaves_no_viewer_and_no_port_behind(tmp_path, signum, code):
    """``cosim replay RUN --web`` as a user starts it, then stopped: its rerun_cli wrapper and
    the rerun binary (the server on ports 9090 and 9876) must all exit."""
    if not (_port_free(9090) and _port_free(9876)):
        pytest.skip("the web viewer's ports are taken on this machine")
    out = tmp_path / "run"
    cosim = [sys.executable, "-m", "cosim.cli"]
    subprocess.run(
        [*cosim, "run", "quarter-c-passive-sine-1hz", "--out", str(out), "--quiet",
         "--set", "sim.duration=1"],
        check=True, timeout=120,
    )  # fmt: skip
    log = tmp_path / "replay.log"
    with open(log, "wb") as stderr:
        replay = subprocess.Popen([*cosim, "replay", str(out), "--web"], stderr=stderr)
    children = []
    try:
        for _ in range(600):  # until the server listens (the ports are taken)
            if not _port_free(9090) or replay.poll() is not None:
                break
            time.sleep(0.05)
        assert replay.poll() is None, log.read_text()
        assert not _port_free(9090)
        children = psutil.Process(replay.pid).children(recursive=True)
        # the wrapper and the rerun binary (where a browser is installed, rerun also starts
        # xdg-open to show the page: a transient child in the same group)
        viewer = [c for c in children if c.name() == "rerun" or c.name().startswith("python")]
        assert len(viewer) == 2, children
        replay.send_signal(signum)
        returncode = replay.wait(timeout=30)
        for child in children:
            assert _gone(child.pid), child
        assert _port_free(9090) and _port_free(9876)
        assert returncode == code
    finally:  # whatever the outcome, leave nothing running
        if replay.poll() is None:
            children = children or psutil.Process(replay.pid).children(recursive=True)
            replay.kill()
        for child in children:
            with contextlib.suppress(psutil.NoSuchProcess):
                child.kill()
        replay.wait()


def test_replay_of_a_run_without_recording_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no such recording"):
        rp.replay(tmp_path, web=True)


def test_capsule_is_placed_from_its_end_as_rerun_draws_it(written):
    """rerun's capsule runs from its translation along local +z; MuJoCo's is centred on its pos:
    the link (fromto 0 0 0 -> 0.2 0 -0.2 in the arm frame) must start at one fromto end."""
    entity = "/passive/scene/bodies/arm/link"
    (chunk,) = [c for c in RrdReader(written[0]).stream() if c.entity_path == entity]
    batch = chunk.to_record_batch()
    start = np.array(batch.column("Capsules3D:translations")[0][0].as_py())
    (length,) = batch.column("Capsules3D:lengths")[0].as_py()
    assert length == pytest.approx(np.hypot(0.2, 0.2), rel=1e-6)
    ends = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, -0.2]])
    assert np.min(np.linalg.norm(ends - start, axis=1)) < 1e-6
