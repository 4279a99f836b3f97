"""The Python API: run scenarios, read runs back, sweep and compare from a script or notebook.

The ``cosim`` command line is a thin layer over these functions (argument parsing, progress,
exit codes); ``import cosim`` makes them available as ``cosim.run_scenario`` etc. without
importing MuJoCo or Dask until one is called. A scenario is a built-in name or a TOML file;
``overrides`` are a mapping of dotted fields to values, ``{"sim.duration": 2.0}``, or a list of
``"key=value"`` strings, exactly as ``cosim run --set`` takes them. Bad input raises
``cosim.errors.InputError`` (file, field, reason). Tables are pandas DataFrames, in SI units.
Guide and worked example: ``docs/api.md``.
"""

from __future__ import annotations

import functools
import io
import json
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

    from cosim.scenario import Scenario

#: ``{"sim.duration": 2.0}``, ``["sim.duration=2"]`` or None
Overrides = Mapping[str, Any] | Sequence[str] | None

_RUN_FILES = ("scenario.toml", "metrics.json", "timeseries.parquet")


def _set_args(overrides: Overrides) -> list[str]:
    """``overrides`` as ``--set`` strings; a mapping's values written as TOML (numpy scalars and
    arrays as the numbers and lists they hold)."""
    if overrides is None:
        return []
    if isinstance(overrides, str):
        raise InputError(
            None, "overrides", "a mapping or a list of 'key=value' strings, not one string"
        )
    if not isinstance(overrides, Mapping):
        texts = list(overrides)
        for text in texts:
            if not isinstance(text, str):
                raise InputError(None, "overrides", f"{text!r} is not a 'key=value' string")
        return texts
    from cosim.sweep import toml_literal

    args = []
    for key, value in overrides.items():
        value = value.tolist() if hasattr(value, "tolist") else value
        try:
            args.append(f"{key}={toml_literal(list(value) if isinstance(value, tuple) else value)}")
        except AttributeError:
            raise InputError(
                None, f"overrides.{key}", f"{value!r} cannot be written as a TOML value"
            ) from None
    return args


def load_scenario(scenario: str | os.PathLike, overrides: Overrides = None) -> Scenario:
    """The validated scenario (``cosim.scenario.Scenario``) that ``run_scenario`` would run."""
    from cosim.scenario import load

    return load(os.fspath(scenario), _set_args(overrides))[0]


def scenarios() -> dict[str, str]:
    """The built-in scenarios: name -> description."""
    from cosim.params import read_toml
    from cosim.scenario import builtin_scenarios, validate

    return {
        name: validate(read_toml(path) | {"name": name}, path).description
        for name, path in builtin_scenarios().items()
    }


@dataclass
class Run:
    """One run directory (``run_scenario``, ``load_run``): the resolved ``scenario``, its
    ``metrics`` (``metrics.json``: ride metrics, ``status``, costs) and, read on first use, its
    ``timeseries``."""

    directory: Path
    scenario: Scenario = field(repr=False)
    metrics: dict[str, Any] = field(repr=False)
    #: the signal number (SIGINT, SIGTERM) that interrupted the run, else None
    signal: int | None = None
    #: the recording's data in memory (``write_comparison_recording``): set on a run made by
    #: ``run_scenario`` with a recording, None on one read back by ``load_run``
    recording_data: Any = field(default=None, repr=False, compare=False)

    @property
    def status(self) -> str:
        """``"ok"``, ``"diverged"`` (outputs up to the divergence) or ``"interrupted"``."""
        return self.metrics["status"]

    @functools.cached_property
    def timeseries(self) -> pd.DataFrame:
        """``timeseries.parquet`` indexed by ``time`` (s): one float64 column per signal, in SI
        units (m, rad, m/s², N; corner suffixes ``_f``/``_r``, ``_fl``... as in the file)."""
        import pandas as pd

        return pd.read_parquet(self.directory / "timeseries.parquet").set_index("time")

    @property
    def recording(self) -> Path | None:
        """``recording.rrd`` (open it with ``cosim replay``), None for a run without one."""
        path = self.directory / "recording.rrd"
        return path if path.is_file() else None


def run_scenario(
    scenario: str | os.PathLike,
    overrides: Overrides = None,
    out: str | os.PathLike | None = None,
    *,
    force: bool = False,
    recording: bool = True,
    progress: Callable[[float], None] | None = None,
    live: bool | str = False,
) -> Run:
    """Run ``scenario`` with ``overrides`` into the run directory ``out`` (default
    ``runs/<name>-<timestamp>``; an existing non-empty one only with ``force``), writing
    ``recording.rrd`` unless ``recording`` is false. ``progress(fraction)`` is called as the run
    advances. ``live`` streams the recording to a rerun viewer as the run goes: True spawns one
    (or reuses one listening on rerun's default port), a URL such as
    ``"rerun+http://127.0.0.1:9876/proxy"`` connects to one already open on this machine
    (``cosim.live``). A run that diverges or is interrupted returns its outputs so far: check
    ``Run.status``."""
    from cosim import run
    from cosim.scenario import load

    scen, source = load(os.fspath(scenario), _set_args(overrides))
    stream = None
    if live:
        from cosim.live import LiveStream, viewer_url

        stream = LiveStream(viewer_url(None if live is True else live))
    result = run.run_scenario(
        scen, source, Path(out) if out else None, force, progress, rrd=recording, live=stream
    )
    signal = result.record.extra.get("signal")
    return Run(result.out_dir, scen, result.metrics, signal, result.recording)


def load_run(directory: str | os.PathLike) -> Run:
    """The run in ``directory`` (one written by ``run_scenario`` or ``cosim run``, or a sweep's
    kept run); a directory that is missing, incomplete or not a run is an ``InputError``."""
    from cosim.outputs import INCOMPLETE
    from cosim.params import read_toml
    from cosim.scenario import validate

    path = Path(directory)
    if not path.is_dir():
        raise InputError(path, None, "no such run directory")
    if (path / INCOMPLETE).exists():
        raise InputError(path, None, "incomplete: its run did not finish writing its outputs")
    for name in _RUN_FILES:
        if not (path / name).is_file():
            raise InputError(path, name, "missing: not a run directory")
    scen = validate(read_toml(path / "scenario.toml"), path / "scenario.toml")
    try:
        metrics = json.loads((path / "metrics.json").read_text())
    except json.JSONDecodeError as exc:
        raise InputError(path / "metrics.json", None, f"malformed JSON: {exc}") from None
    return Run(path, scen, metrics)


def write_comparison_recording(runs: Iterable[Run], path: str | os.PathLike) -> list[str]:
    """One ``.rrd`` at ``path`` holding ``runs`` side by side (runs of this process, made with a
    recording); returns each run's root entity in it (its scenario name as an entity path)."""
    from cosim.recording import write_recording
    from cosim.run import recording_root

    runs = list(runs)
    for r in runs:
        if r.recording_data is None:
            raise InputError(r.directory, None, "no recording in memory (run it with a recording)")
    roots = {recording_root(r.scenario.name): r.recording_data for r in runs}
    write_recording(Path(path), app_id="cosim", roots=roots, blueprint_title="comparison")
    return list(roots)


@dataclass
class Sweep:
    """A sweep's output directory (``run_sweep``, ``load_sweep_results``): ``results`` (one row
    per run, indexed by ``run_id``: the ``varied`` fields, ``status``, ``error``, every metric,
    ``wall_time_s``) and the kept run directories."""

    directory: Path
    results: pd.DataFrame = field(repr=False)
    varied: list[str]

    @property
    def path(self) -> Path:
        """``results.parquet``."""
        from cosim.sweep import RESULTS_FILE

        return self.directory / RESULTS_FILE

    def run(self, run_id: str) -> Run:
        """The kept run ``run_id`` (a sweep run with ``keep=("timeseries",)``)."""
        return load_run(self.directory / "runs" / run_id)


def load_sweep_results(directory: str | os.PathLike) -> Sweep:
    """The sweep whose ``results.parquet`` is in ``directory`` (it may still be running: the
    file is read at once, so a rewrite in between cannot mix two versions)."""
    import pandas as pd
    import pyarrow.parquet as pq

    from cosim.sweep import RESULTS_FILE, VARIED_METADATA

    path = Path(directory) / RESULTS_FILE
    try:
        data = path.read_bytes()
        schema = pq.read_schema(io.BytesIO(data))
    except (OSError, ValueError) as exc:  # pyarrow.ArrowInvalid is a ValueError
        raise InputError(path, None, f"cannot read results: {exc}") from None
    varied = json.loads((schema.metadata or {}).get(VARIED_METADATA, b"[]"))
    results = pd.read_parquet(io.BytesIO(data)).set_index("run_id")
    return Sweep(Path(directory), results, varied)


def run_sweep(
    spec: str | os.PathLike,
    out: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    keep: Iterable[str] = (),
    resume: bool = False,
    progress: bool = True,
    batch: int = 1,
) -> Sweep:
    """Run the sweep file ``spec`` (TOML: ``base``, ``[set]``, ``[vary]``, ``[[cases]]``; see
    ``cosim.sweep``) on Dask into ``out``: a local cluster of ``workers`` processes (default one
    per CPU) or the scheduler at ``scheduler``; ``keep=("timeseries",)`` keeps each run's
    directory; ``resume`` continues an existing ``results.parquet``. SIGINT/SIGTERM raise
    ``cosim.sweep.SweepInterrupted`` with the results so far written."""
    from cosim import sweep

    results = sweep.run_sweep(
        spec, Path(out), scheduler, workers, tuple(keep), resume, progress=progress, batch=batch
    )
    return load_sweep_results(results.parent)


@dataclass
class Comparison:
    """``compare_twin``'s output directory and ``summary`` (what ``compare.json`` holds)."""

    directory: Path
    summary: dict[str, Any] = field(repr=False)

    @property
    def report(self) -> Path:
        """``report.md``."""
        return self.directory / "report.md"

    @property
    def signals(self) -> pd.DataFrame:
        """The time-domain statistics of each compared signal (rows), MuJoCo against the twin
        (``rel_rms_error``, ``correlation``, ...)."""
        import pandas as pd

        return pd.DataFrame.from_dict(self.summary["signals"], orient="index")


def compare_twin(
    scenario: str | os.PathLike,
    overrides: Overrides = None,
    out: str | os.PathLike | None = None,
    *,
    amplitude_sweep: bool = False,
) -> Comparison:
    """The MuJoCo plant of ``scenario`` against its linear twin (``cosim compare``): time
    histories, PSDs, frequency responses, modes and, with ``amplitude_sweep``, the sweep over
    ISO 8608 classes A-E and bumps of 5-100 mm (where each signal departs and why); writes
    ``compare.json``, ``report.md`` and figures into ``out`` (default
    ``runs/compare-<scenario>``)."""
    from cosim.compare import compare

    directory = Path(out) if out else Path(f"runs/compare-{Path(scenario).stem}")
    summary = compare(os.fspath(scenario), directory, _set_args(overrides), amplitude_sweep)
    return Comparison(directory, summary)
