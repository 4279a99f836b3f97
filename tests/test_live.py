"""``cosim run --live``: what the viewer receives is what ``recording.rrd`` holds, and a run
that cannot reach a viewer says so before it starts (exit code 2), never hangs."""

import socket
import subprocess
import sys
import warnings

import numpy as np
import pytest
from rerun.chunk import RrdReader

from cosim import live
from cosim.cli import main
from cosim.recording import read_recording_series, read_recording_signals
from cosim.replay import LOCALHOST, stop_group, viewer_env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((LOCALHOST, 0))
        return s.getsockname()[1]


def _url(port: int) -> str:
    return f"rerun+http://{LOCALHOST}:{port}/proxy"


@pytest.fixture
def no_viewer_process(monkeypatch):
    """Starting any process fails the test: the checks come before a viewer would start."""

    def refuse(*args, **kwargs):
        raise AssertionError(f"a process was started: {args}")

    monkeypatch.setattr(live.subprocess, "Popen", refuse)


def test_live_without_a_display_says_what_to_do_before_the_run(
    tmp_path, monkeypatch, capsys, no_viewer_process
):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", "")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "run"
    assert main(["run", "quarter-passive-bump", "--live", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no display" in err and "--connect" in err and "--serve-web" in err
    assert "cosim replay" in err and "Traceback" not in err
    assert not out.exists()  # nothing ran


def test_connect_to_a_port_nobody_listens_on_is_an_input_error(tmp_path, capsys, no_viewer_process):
    out = tmp_path / "run"
    args = ["run", "quarter-passive-bump", "--connect", _url(_free_port()), "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "no viewer listens" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("url", "reason"),
    [
        ("rerun+http://192.0.2.7:9876/proxy", "not a loopback address"),
        ("rerun+http://viewer.example.org:9876/proxy", "not a loopback address"),
        ("http://127.0.0.1:9876/proxy", "not a viewer URL"),
        ("rerun+http://127.0.0.1:9876/", "not a viewer URL"),
        ("quarter-passive-bump", "not a viewer URL"),
    ],
)
def test_connect_takes_a_loopback_viewer_url_only(url, reason, tmp_path, capsys):
    assert main(["run", "quarter-passive-bump", "--connect", url, "--out", str(tmp_path)]) == 2
    assert reason in capsys.readouterr().err


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "[::1]"])
def test_loopback_hosts_are_accepted(host):
    assert live._host_port(f"rerun+http://{host}:1234/proxy")[1] == 1234


@pytest.fixture
def grpc_sink(tmp_path):
    """A headless rerun gRPC server on a free loopback port that saves what it receives;
    yields (url, saved file, stop): ``stop()`` ends it, after which the file is complete."""
    port, saved = _free_port(), tmp_path / "received.rrd"
    command = [sys.executable, "-m", "rerun_cli", "--serve-grpc", "--bind", LOCALHOST]
    server = subprocess.Popen(
        [*command, "--port", str(port), "--save", str(saved)],
        env=viewer_env(),
        start_new_session=True,
        stderr=subprocess.DEVNULL,
    )
    try:
        live.wait_listening(server, LOCALHOST, port)
        yield _url(port), saved, lambda: stop_group(server)
    finally:
        stop_group(server)


def _series(path, component: str | None) -> dict:
    """``read_recording_series`` of ``component``; None: every root's signals, keyed
    ``(root, column)``."""
    with warnings.catch_warnings():  # a streamed file has no footer; it is read whole
        warnings.simplefilter("ignore")
        if component is not None:
            return read_recording_series(path, component)
        return {
            (root, column): series
            for root, columns in read_recording_signals(path).items()
            for column, series in columns.items()
        }


def test_spawning_reuses_a_viewer_already_listening(grpc_sink, monkeypatch):
    url, _, _ = grpc_sink
    monkeypatch.setattr(live.subprocess, "Popen", None)  # starting one would fail
    assert live.spawn_viewer(live._host_port(url)[1]) is None


@pytest.mark.parametrize("name", ["multibody-passive-iso-c-50kmh", "half-passive-iso-c-50kmh"])
def test_a_live_run_streams_exactly_what_recording_rrd_holds(
    name, grpc_sink, tmp_path, monkeypatch
):
    """A multibody run (its bodies) and a lumped one (the lumped car), streamed in several
    batches (one per progress call, every 256 exchanges): the signals, body poses and force
    arrows received equal the run directory's recording, sample for sample."""
    url, saved, stop = grpc_sink
    monkeypatch.setattr(live, "BATCH_S", 0.0)
    monkeypatch.setattr(live, "COST_FACTOR", 0.0)
    out = tmp_path / "run"
    args = ["run", name, "--set", "sim.duration=1.2", "--out", str(out), "--quiet"]
    assert main([*args, "--connect", url]) == 0
    stop()
    for component in (None, "Transform3D:translation", "Arrows3D:vectors"):  # None: signals
        written = _series(out / "recording.rrd", component)
        received = _series(saved, component)
        assert written and received.keys() == written.keys(), component
        for entity, (t, values) in written.items():
            np.testing.assert_array_equal(received[entity][0], t)
            np.testing.assert_array_equal(received[entity][1], values)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = [c for c in RrdReader(saved).stream() if "/signals" in c.entity_path]
    assert sum(not c.is_static for c in chunks) > 1  # 1200 exchanges came in several batches


def test_a_viewer_that_goes_away_does_not_stop_the_run(grpc_sink, tmp_path):
    """The viewer (here the sink) stops halfway: the run finishes and writes its outputs (the
    stream warns at the end where the rerun SDK notices the lost connection)."""
    from cosim import api

    url, _, stop = grpc_sink

    def progress(fraction):
        if fraction >= 0.5:
            stop()

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = api.run_scenario(
            "multibody-passive-iso-c-50kmh",
            {"sim.duration": 1.5},
            tmp_path / "run",
            live=url,
            progress=progress,
        )
    assert run.status == "ok" and run.recording is not None
    assert run.timeseries.index[-1] == pytest.approx(1.5)
