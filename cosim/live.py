"""Watching a run live: its recording streamed to a rerun viewer on loopback while it runs.

``viewer_url`` finds the viewer before the run starts: ``--connect URL`` names one already
listening (a native ``rerun``, or ``rerun --serve-web --bind 127.0.0.1`` for a browser), checked
by a TCP connect so that a viewer that is not there is an input error within
``PROBE_TIMEOUT_S``, not a stream that buffers and a hang at exit; otherwise a native viewer is
spawned on ``SPAWN_PORT`` (one already listening there is reused, as ``rr.spawn`` does). The
spawned viewer is the installed rerun CLI with analytics off (``cosim.replay.viewer_env``), in a
process group of its own so that Ctrl-C on the run does not reach it, and it is left open after
the run: the user is watching it, and closes it. Only loopback hosts are accepted.

``LiveStream`` sends what ``recording.rrd`` holds, through the same functions
(``cosim.run_recording.run_data`` over the master's record and the plant's pose arrays, which
fill in place as the run goes, then ``cosim.recording``'s ``blueprint``, ``log_static`` and
``log_rows``): the static part before the loop and in road mode again with every batch (the road
is drawn over the area the wheels have covered); the blueprint at the first batch (its 3D view
frames the car at the first row); every batch the rows recorded since the previous one, so that
the batches compose to exactly the file's rows. A batch goes out from the loop's ``progress``
callback (every 256 exchanges) once ``BATCH_S`` of wall time has passed since the previous one
and ``COST_FACTOR`` times that batch's own cost, so that the loop spends at most about
1/``COST_FACTOR`` of its time sending, for a run of any length. Rows newer than the master's
last bounds check (``cosim.loop.BOUNDS_BLOCK``) wait, so a diverged run streams none of the rows
its record drops. Every ``timeseries.parquet`` column is a record column, so no signal is
missing live.
"""

from __future__ import annotations

import dataclasses
import ipaddress
import socket
import subprocess
import sys
import time
import warnings
from urllib.parse import urlsplit

import rerun as rr

from cosim.errors import InputError
from cosim.loop import BOUNDS_BLOCK
from cosim.recording import blueprint, log_rows, log_static
from cosim.replay import LOCALHOST, has_display, viewer_env
from cosim.run import recording_root, timeseries
from cosim.run_recording import run_data

SPAWN_PORT = 9876  # rerun's default gRPC port
DEFAULT_URL = f"rerun+http://{LOCALHOST}:{SPAWN_PORT}/proxy"
SCHEMES = ("rerun", "rerun+http", "rerun+https")
PROBE_TIMEOUT_S = 2.0  # s, for a viewer's port to accept a TCP connection
SPAWN_TIMEOUT_S = 30.0  # s, for a spawned viewer to listen
FLUSH_TIMEOUT_S = 10.0  # s, for the viewer to take the last batch at the end
BATCH_S = 0.2  # s of wall time, the least between two batches
COST_FACTOR = 20.0  # the least time between batches, in units of the last batch's cost


def _host_port(url: str) -> tuple[str, int]:
    """The loopback host and port of a viewer's gRPC proxy URL; anything else is an input
    error (a URL of another scheme or path, a host that is not loopback)."""
    parts = urlsplit(url)
    if parts.scheme not in SCHEMES or parts.path != "/proxy" or not parts.hostname:
        raise InputError(
            None,
            "--connect",
            f"{url!r} is not a viewer URL: expected e.g. {DEFAULT_URL} "
            f"(scheme {', '.join(SCHEMES)}, path /proxy)",
        )
    host = parts.hostname
    try:
        loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise InputError(
            None,
            "--connect",
            f"{host} is not a loopback address: the live stream goes to a viewer on this "
            "machine only (127.0.0.1, ::1 or localhost)",
        )
    return host, parts.port or SPAWN_PORT


def _listening(host: str, port: int, timeout: float) -> bool:
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError:
        return False
    return True


def wait_listening(process: subprocess.Popen, host: str, port: int) -> None:
    """Wait until ``host:port`` accepts a connection, at most ``SPAWN_TIMEOUT_S``; ``process``
    (the viewer or server started to listen there) exiting first, or the time running out,
    is an input error."""
    deadline = time.monotonic() + SPAWN_TIMEOUT_S
    while not _listening(host, port, 0.2):
        if process.poll() is not None or time.monotonic() > deadline:
            raise InputError(
                None,
                "--live",
                f"the rerun viewer did not start listening on {host}:{port} "
                f"(exit code {process.poll()}); run without --live and replay afterwards",
            )
        time.sleep(0.05)


def spawn_viewer(port: int = SPAWN_PORT) -> subprocess.Popen | None:
    """Start a native viewer listening on ``LOCALHOST:port`` and wait until it listens; None
    when one listens there already (it is reused). The viewer is left running (module
    docstring)."""
    if _listening(LOCALHOST, port, PROBE_TIMEOUT_S):
        return None
    command = [sys.executable, "-m", "rerun_cli", "--port", str(port), "--bind", LOCALHOST]
    viewer = subprocess.Popen(
        [*command, "--expect-data-soon"], env=viewer_env(), start_new_session=True
    )
    wait_listening(viewer, LOCALHOST, port)
    return viewer


def viewer_url(connect: str | None = None) -> str:
    """The gRPC proxy URL of the viewer to stream to, checked before the run: ``connect``
    (a loopback URL something listens on; ``""`` is ``DEFAULT_URL``), or without it a spawned
    (or reused) native viewer. Without a display, only ``connect`` works: the message says what
    to do instead."""
    if connect is not None:
        connect = connect or DEFAULT_URL
        host, port = _host_port(connect)
        if not _listening(host, port, PROBE_TIMEOUT_S):
            raise InputError(
                None,
                "--connect",
                f"no viewer listens on {host}:{port}: start one first (`rerun`, or "
                f"`rerun --serve-web --bind {LOCALHOST}` for a browser) or drop --connect",
            )
        return connect
    if not has_display():
        raise InputError(
            None,
            "--live",
            "no display (neither DISPLAY nor WAYLAND_DISPLAY is set), so no viewer window can "
            f"open: start a web viewer on this machine with `rerun --serve-web --bind {LOCALHOST}`"
            f" (open http://{LOCALHOST}:9090) and pass --connect {DEFAULT_URL}, or run "
            "without --live and open the run afterwards with `cosim replay RUN_DIR --web`",
        )
    spawn_viewer()
    return DEFAULT_URL


class LiveStream:
    """One run streamed to the viewer at ``url`` (``viewer_url``). ``begin`` before the loop,
    ``progress`` as the loop's callback, ``finish`` after it (module docstring)."""

    def __init__(self, url: str, app_id: str = "cosim"):
        self.url, self.app_id = url, app_id
        self.rec: rr.RecordingStream | None = None
        self.sent = 0  # rows below this one are in the viewer
        self.batches = 0
        self.send_s = 0.0  # wall time spent sending, s
        self._next = 0.0  # perf_counter time of the earliest next batch

    def begin(self, sim, record) -> None:
        """Open the stream for ``sim``'s run, whose master records into ``record``."""
        self.sim, self.record = sim, record
        self.root = recording_root(sim.scenario.name)
        self.rec = rr.RecordingStream(self.app_id, send_properties=False)
        self.rec.connect_grpc(self.url)
        self.rec.send_recording_name(sim.scenario.name)
        # the static part before the loop, so that its one-time costs (rerun imports pandas
        # for the first series style) do not stall it; it needs no row but the road's
        everything = dataclasses.replace(record, n=len(record.time))
        log_static(self.rec, self.root, run_data(sim, everything, timeseries(sim, everything)))
        self.sent, self.batches, self.send_s = 0, 0, 0.0
        self._next = time.perf_counter() + BATCH_S

    def progress(self, inner=None):
        """The loop's ``progress`` callback: ``inner`` (if any), then a batch when it is due."""

        def callback(fraction: float) -> None:
            if inner is not None:
                inner(fraction)
            if time.perf_counter() >= self._next:
                self._send(self.record.n - BOUNDS_BLOCK)

        return callback

    def finish(self) -> None:
        """Send the rest, flush (at most ``FLUSH_TIMEOUT_S``) and disconnect. A viewer that
        did not take it all (closed during the run) is a warning where the rerun SDK notices
        it; the run and its outputs are unaffected either way."""
        try:
            self._send(self.record.n, final=True)
            self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            warnings.warn(f"the live viewer did not take the whole run: {exc}", stacklevel=2)
        finally:
            self.rec.disconnect()

    def _send(self, stop: int, final: bool = False) -> None:
        """Rows ``[sent, stop)``, after the static part where it is due (module docstring)."""
        start = time.perf_counter()
        if self.record.n and (stop > self.sent or final):
            sim, root = self.sim, self.root
            data = run_data(sim, self.record, timeseries(sim, self.record))
            if self.batches == 0:  # its 3D view frames the car as the first row has it
                layout = blueprint({root: data}, sim.scenario.name)
                self.rec.send_blueprint(layout)
            if data.road is not None:
                log_static(self.rec, root, data)
            stop = max(stop, self.sent)
            log_rows(self.rec, root, data, self.sent, stop)
            self.sent = stop
            self.batches += 1
        cost = time.perf_counter() - start
        self.send_s += cost
        self._next = time.perf_counter() + max(BATCH_S, COST_FACTOR * cost)
