"""The ``cosim`` command line. ``run``, ``sweep``, ``compare`` and ``scenarios`` are thin layers
over the Python API ``cosim.api``: argument parsing, progress, printing and exit codes.

Exit codes: 0 ok; 2 bad input (a message naming the file, the field and the reason, no
traceback); 3 the simulation diverged (outputs up to the divergence are kept); 130/143 the run
was interrupted by SIGINT/SIGTERM (outputs so far are kept).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from cosim.errors import InputError

EXIT_INPUT, EXIT_DIVERGED = 2, 3
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


def _cmd_run(args) -> int:
    import time

    from cosim import api

    # every input checked before the first run
    loaded = [api.load_scenario(name, args.set) for name in args.scenario]
    live: bool | str = False
    if args.live or args.connect is not None:  # the viewer found (or spawned) before the first run
        from cosim.live import viewer_url

        live = viewer_url(args.connect)
    several = len(loaded) > 1
    code, recorded = 0, []
    for name, scen in zip(args.scenario, loaded, strict=True):
        out = Path(args.out) / scen.name if args.out and several else args.out
        progress = None if args.quiet else _progress_bar(scen)
        try:
            res = api.run_scenario(
                name,
                args.set,
                out,
                force=args.force,
                recording=not args.no_rrd,
                progress=progress,
                live=live,
            )
        finally:
            if progress is not None:
                progress.close()
        if not args.quiet or res.status != "ok":
            summary = ", ".join(
                f"{k} {res.metrics[k]:.4g}"
                for k in ("aw_heave", "heave_acc_rms")
                if isinstance(res.metrics.get(k), float)
            )
            print(f"{scen.name}: {res.status} -> {res.directory} ({summary})")
        if res.recording_data is not None:
            recorded.append(res)
        if res.status == "diverged":
            print(
                f"  diverged at t = {res.metrics['stop_time_s']:.6g} s: {res.metrics['cause']}",
                file=sys.stderr,
            )
            code = EXIT_DIVERGED
        elif res.status == "interrupted":
            return EXIT_SIGNAL.get(res.signal, 130)
    if several and recorded:
        stamp = time.strftime("%Y%m%d-%H%M%S")
        path = (
            Path(args.out) / "comparison.rrd" if args.out else Path(f"runs/comparison-{stamp}.rrd")
        )
        roots = api.write_comparison_recording(recorded, path)
        if not args.quiet:
            print(f"comparison recording ({', '.join(roots)}) -> {path}")
    return code


def _cmd_sweep(args) -> int:
    from cosim import api
    from cosim.sweep import SweepInterrupted

    keep = tuple(k for k in (args.keep or "").split(",") if k)
    try:
        sweep = api.run_sweep(
            args.sweep,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            keep=keep,
            resume=args.resume,
            progress=not args.quiet,
            batch=args.batch,
        )
    except SweepInterrupted as exc:
        print(f"sweep interrupted ({exc}); --resume continues it", file=sys.stderr)
        return EXIT_SIGNAL.get(exc.signum, 130)
    failed = int((sweep.results["status"] != "ok").sum())
    print(f"{len(sweep.results)} runs ({failed} not ok) -> {sweep.path}")
    return 0


def _cmd_reproduce(args) -> int:
    from cosim.reproduce import main as reproduce_main

    return reproduce_main(args.study, Path(args.out or f"runs/reproduce-{args.study}"))


def _cmd_replay(args) -> int:
    from cosim.replay import replay

    return replay(args.target, web=args.web)


class _progress_bar:
    """A tqdm bar for runs long enough to want one (more than 2000 exchanges)."""

    def __init__(self, scen):
        from tqdm import tqdm

        n = scen.sim.duration / scen.sim.interval
        self.bar = tqdm(total=100, desc=scen.name, leave=False, disable=n < 2000)

    def __call__(self, fraction: float) -> None:
        self.bar.update(int(fraction * 100) - self.bar.n)

    def close(self) -> None:
        self.bar.close()


def _cmd_scenarios(args) -> int:
    from cosim import api

    for name, description in api.scenarios().items():
        print(f"{name:40s} {description}")
    return 0


def _cmd_modes(args) -> int:
    from cosim.analysis.modes import modes, natural_modes
    from cosim.params import MODEL_ACCEPTS, default_model, load_params
    from cosim.twin import build_lumped

    params = load_params(args.params)
    model = args.model or default_model(params.kind)
    if params.kind not in MODEL_ACCEPTS[model]:
        raise InputError(params.path, "--model", f"a {params.kind} set cannot build {model}")
    lumped = build_lumped(params, model)
    natural, damped = natural_modes(lumped), modes(lumped)
    if args.json:
        result = {
            "params": params.name,
            "model": model,
            "natural_modes": [m.as_dict() for m in natural],
            "damped_modes": [m.as_dict() for m in damped],
        }
        print(json.dumps(result, indent=2))
        return 0
    width = max(len(m.label) for m in [*natural, *damped])
    print(f"{params.name} ({model} model)")
    print("undamped natural modes of K, M; shape per DOF (m or rad), largest component +1")
    print(f"{'natural Hz':>10}  {'label':{width}}" + "".join(f" {d:>8}" for d in lumped.dofs))
    for m in natural:
        shape = "".join(f" {m.shape[d]:8.3f}" for d in lumped.dofs)
        print(f"{m.natural_hz:10.3f}  {m.label:{width}}{shape}")
    print("damped system: eigenvalues lambda of the state matrix (with damping, |lambda| is not")
    print("a natural frequency of K, M)")
    print(f"{'|lambda| Hz':>11} {'damped Hz':>10} {'zeta':>7}  label")
    for m in damped:
        print(f"{m.undamped_hz:11.3f} {m.damped_hz:10.3f} {m.damping_ratio:7.3f}  {m.label}")
    return 0


def _cmd_kinematics(args) -> int:
    from cosim.kinematics import run_kinematics

    summary = run_kinematics(args.params, Path(args.out))
    print(json.dumps(summary, indent=2))
    print("\nK&C targets (mid-size passenger car):")
    for t in summary["targets"]:
        verdict = "pass" if t["passed"] else "FAIL"
        print(f"  {verdict}  {t['quantity']}: {t['value']:.4g} {t['unit']} ({t['requirement']})")
    return 0


def _cmd_compare(args) -> int:
    from cosim import api

    comparison = api.compare_twin(
        args.scenario, args.set, args.out, amplitude_sweep=args.amplitude_sweep
    )
    worst = max(s["rel_rms_error"] for s in comparison.summary["signals"].values())
    print(
        f"{comparison.summary['scenario']}: compare.json, report.md and figures in "
        f"{comparison.directory} (largest relative RMS error {worst:.3g})"
    )
    return 0


def _cmd_linearize(args) -> int:
    from cosim.analysis.linearize import linearize

    summary = linearize(args.scenario, Path(args.out), args.set)
    print(
        f"{summary['n_states']} states, {len(summary['inputs'])} inputs, "
        f"{len(summary['outputs'])} outputs -> {args.out}"
    )
    return 0


def _cmd_actuator(args) -> int:
    from cosim import force_loop, scenario
    from cosim.errors import SimulationDiverged
    from cosim.loop import Interrupted

    scen, source = scenario.load(args.scenario, args.set)
    try:
        result = force_loop.measure(scen, source)
    except SimulationDiverged as exc:
        print(f"{scen.name}: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except Interrupted as exc:
        return EXIT_SIGNAL.get(exc.signum, 130)
    out = Path(args.out or f"runs/actuator-{scen.name}")
    force_loop.write(result, out)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(force_loop.markdown(result), end="")
        print(f"force_loop.json, force_loop.md and force_loop.png in {out}")
    return 0


def _cmd_export_fmu(args) -> int:
    from cosim.fmu_export import export_fmu

    path = export_fmu(args.scenario, Path(args.out), args.set)
    print(f"{args.scenario}: co-simulation FMU (FMI 2.0) -> {path}")
    return 0


def _cmd_bench(args) -> int:
    from cosim.bench import main as bench_main

    bench_main(Path(args.out) if args.out else None, args.seconds)
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cosim", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run one or more scenarios")
    r.add_argument("scenario", nargs="+", help="scenario file or built-in name")
    r.add_argument("--out", help="run directory (default runs/<name>-<timestamp>)")
    r.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario field, e.g. sim.duration=20",
    )
    r.add_argument("--force", action="store_true", help="replace an existing run directory")
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--no-rrd", action="store_true", help="do not write recording.rrd")
    r.add_argument(
        "--live",
        action="store_true",
        help="stream the recording to a rerun viewer as the run goes (spawns one, left open)",
    )
    r.add_argument(
        "--connect",
        nargs="?",
        const="",
        metavar="URL",
        help="stream live to a viewer already open on this machine, at URL or by default at "
        "rerun's rerun+http://127.0.0.1:9876/proxy; implies --live",
    )
    r.set_defaults(func=_cmd_run)

    sw = sub.add_parser("sweep", help="run a sweep of scenario variations on Dask")
    sw.add_argument("sweep", help="sweep file (TOML: base, [vary], [[cases]], [set])")
    sw.add_argument("--out", required=True, help="output directory (results.parquet, figures)")
    sw.add_argument("--scheduler", help="address of an existing Dask scheduler")
    sw.add_argument("--workers", type=int, help="local cluster size (default: one per core)")
    sw.add_argument("--keep", help="per-run artefacts to keep: timeseries")
    sw.add_argument("--resume", action="store_true", help="skip runs already in results.parquet")
    sw.add_argument(
        "--batch",
        type=int,
        default=1,
        help="runs per task, stepped together on the worker's threads (default 1)",
    )
    sw.add_argument("--quiet", action="store_true")
    sw.set_defaults(func=_cmd_sweep)

    rep = sub.add_parser("reproduce", help="run a reference study: tables (CSV, Markdown), figures")
    rep.add_argument("study", help="A-E, R (road driving), or all (all also writes DIR.md)")
    rep.add_argument("--out", help="output directory (default runs/reproduce-<study>)")
    rep.set_defaults(func=_cmd_reproduce)

    rp = sub.add_parser("replay", help="open a run's recording in the rerun viewer")
    rp.add_argument("target", help="a run directory or an .rrd file")
    rp.add_argument("--web", action="store_true", help="serve the web viewer on localhost")
    rp.set_defaults(func=_cmd_replay)

    s = sub.add_parser("scenarios", help="list the built-in scenarios")
    s.set_defaults(func=_cmd_scenarios)

    m = sub.add_parser("modes", help="natural frequencies, shapes and damping of a parameter set")
    m.add_argument("params", help="parameter set name or path")
    m.add_argument(
        "--model",
        choices=["quarter", "half", "full", "full-seat"],
        help="linear model (default: the set's own kind, every DOF it defines)",
    )
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=_cmd_modes)

    k = sub.add_parser("kinematics", help="K&C parallel wheel travel of the multibody car")
    k.add_argument("params", nargs="?", default="multibody_ref_a")
    k.add_argument("--out", required=True)
    k.set_defaults(func=_cmd_kinematics)

    c = sub.add_parser("compare", help="MuJoCo plant vs its linear twin: report and figures")
    c.add_argument("scenario")
    c.add_argument("--out", help="output directory (default runs/compare-<scenario>)")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    c.add_argument(
        "--amplitude-sweep",
        action="store_true",
        help="sweep ISO 8608 classes A-E and bumps of 5-100 mm: where and why the twin departs",
    )
    c.set_defaults(func=_cmd_compare)

    lin = sub.add_parser("linearize", help="export the MuJoCo model's linearisation (.npz)")
    lin.add_argument("scenario")
    lin.add_argument("--out", required=True, help="output .npz file")
    lin.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    lin.set_defaults(func=_cmd_linearize)

    act = sub.add_parser(
        "actuator", help="the actuator force loop measured in the car: FRF and tracking error"
    )
    act.add_argument("scenario", help="scenario file or built-in name (an active car)")
    act.add_argument("--out", help="output directory (default runs/actuator-<scenario>)")
    act.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    act.add_argument("--json", action="store_true", help="print the result as JSON")
    act.set_defaults(func=_cmd_actuator)

    fmu = sub.add_parser(
        "export-fmu", help="the scenario's car as a co-simulation FMU (FMI 2.0, docs/fmi.md)"
    )
    fmu.add_argument("scenario", help="scenario file or built-in name")
    fmu.add_argument("--out", required=True, help="the FMU file to write (e.g. car.fmu)")
    fmu.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    fmu.set_defaults(func=_cmd_export_fmu)

    b = sub.add_parser("bench", help="co-simulation, fuzzy and twin benchmarks as ratios")
    b.add_argument("--out", help="write the results as JSON (e.g. bench.json)")
    b.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per case")
    b.set_defaults(func=_cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT


if __name__ == "__main__":
    sys.exit(main())
