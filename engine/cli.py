"""Command line: the ``rubmap`` console script (``python -m engine`` is the same command)."""
from __future__ import annotations

import argparse
import sys
import time

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _refused(exc) -> int:
    """A bad config, folder or scheduler: one line, exit 2, nothing written."""
    print(f"error: {exc}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _refusals():
    """The errors that mean 'bad input' for the commands that run many cases."""
    from .io.config import ConfigError
    from .io.folder import FolderError
    from .sweep.run import SchedulerError

    return ConfigError, FolderError, SchedulerError, FileNotFoundError


def cmd_sweep(args) -> int:
    from .io.config import load_config, resolve_config_path
    from .sweep.grid import Plan
    from .sweep.run import default_workers, estimate, output_dir, refuse_other_tables, run_sweep

    try:
        config = load_config(resolve_config_path(args.config))
        refuse_other_tables(config, "sweep")
        plan = Plan(config)
        out = output_dir(config, args.out)
        workers = args.workers or default_workers()
        where = f"scheduler {args.scheduler}" if args.scheduler else f"{workers} local worker thread(s)"
        if args.dry_run:
            # Every case is made and checked, as a real run does before it writes anything.
            estimated = estimate(config, workers)
    except _refusals() as exc:
        return _refused(exc)
    if args.dry_run:
        print(f"sweep {config.name!r} from {config.path} (fingerprint {config.fingerprint})")
        for g in config.grids:
            axes = " x ".join(f"{a.key}[{len(a.values)}]" for a in g.axes)
            print(f"  grid {g.name!r} ({g.drive}): {axes} = {g.n_cases} cases, t_end {g.solver['t_end_s']} s")
        print(f"cases: {plan.n_cases} in {len(plan.blocks)} blocks of up to {config.block_size}")
        print(estimated.sentence(where))
        print(f"output: {out}")
        return 0
    print(f"sweep {config.name!r}: {plan.n_cases} cases in {len(plan.blocks)} blocks on {where} -> {out}",
          file=sys.stderr)
    t0 = time.perf_counter()
    try:
        result = run_sweep(config, out=out, workers=workers, scheduler=args.scheduler, force=args.force,
                           progress=not args.quiet)
    except _refusals() as exc:
        return _refused(exc)
    except KeyboardInterrupt:
        print(f"\ninterrupted after {time.perf_counter() - t0:.0f} s: the parts written to {out} are whole; "
              f"rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(result.summary(config.name))
    print(f"(start-up, not in the wall time: kernels compiled or loaded and libraries started in "
          f"{result.load_s:.1f} s)", file=sys.stderr)
    return 0


def cmd_status(args) -> int:
    """``status`` / ``verify``: what a results folder holds; exit 0 complete, 1 partial, running or
    damaged, 2 not a folder this engine wrote."""
    from .io.report import FolderError, inspect_folder

    try:
        report = inspect_folder(args.folder, verify=args.command == "verify")
    except FolderError as exc:
        return _refused(exc)
    print("\n".join(report.lines()))
    finished = report.complete or (report.n_expected is None and "finished_utc" in report.manifest
                                   and not report.damaged)
    return 0 if finished and not report.problems else 1


def cmd_repair(args) -> int:
    """``repair``: rebuild a damaged folder's list of parts (and, with --config, its manifest)."""
    from .io.config import load_config, resolve_config_path
    from .io.report import repair_folder
    from .sweep.run import folder_header

    try:
        header = folder_header(load_config(resolve_config_path(args.config))) if args.config else None
        report = repair_folder(args.folder, header)
    except _refusals() as exc:
        return _refused(exc)
    print(report.summary())
    if report.left:
        for name, why in report.left:
            print(f"left alone: {name}: {why}")
        return 1
    print(f"rerun the command that wrote {report.path} to finish or check it (`rubmap status {report.path}`)")
    return 0


def _parse_assignments(items) -> dict:
    """``["mu=0.2", "drive=motor"]`` -> {"mu": 0.2, "drive": "motor"}.  A name given twice and a
    number written with underscores (Python's float reads ``1_0`` as 10) are refused."""
    given, written = {}, {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"parameters are given as name=value, got {item!r}")
        if key in written:
            raise ValueError(f"{key} is given twice ({written[key]} and {item}): give each parameter once")
        written[key] = item
        try:
            number = float(value)
        except ValueError:
            given[key] = value
            continue
        if "_" in value:
            raise ValueError(f"{item}: write the number without underscores ({value.replace('_', '')} "
                             f"if that is what you mean)")
        given[key] = number
    return given


#: What ``rubmap run`` shows by default after the verdict: the label and the numbers it rests on.
BRIEF_COLUMNS = ("regime", "whirl_direction", "contact_regime", "whirl_freq_hz", "whirl_ratio", "slip_ratio",
                 "win_amp_max_m", "win_contact_fraction", "win_impact_rate_hz", "fn_max_n", "pen_ratio",
                 "range_freq_hz", "model_max_hz", "drive_torque_ratio", "shaft_shear_ratio", "status", "t_final_s")
#: Units of the row's columns that are not a map's (a map's come from ``column_info``).
_ROW_UNITS = {"status": "-", "runtime_s": "s"}


def _verdict(row: dict) -> str:
    """One line: whether the case can be trusted as the rig's, and if not, each reason: the answer
    every view gives (``engine.analysis.trust_text``)."""
    from .analysis import trust_text

    return "verdict: " + trust_text(row)


def _metric_table(row: dict, full: bool = False) -> str:
    """The verdict, then the brief columns (``BRIEF_COLUMNS``) or, with ``full``, every column,
    each with its unit."""
    from .io.parquet import column_info

    info = column_info()
    keys = list(row) if full else [k for k in BRIEF_COLUMNS if k in row]
    lines = [_verdict(row)]
    for key in keys:
        value = row[key]
        text = f"{value:.6g}" if isinstance(value, float) else "not judged" if value is None else str(value)
        unit = info[key][0] if key in info else _ROW_UNITS.get(key, "-")
        lines.append(f"  {key:<24} {text:>14}  {unit}")
    if not full:
        lines.append(f"  ({len(row) - len(keys)} more columns: --full shows every one, --json prints the row)")
    return "\n".join(lines)


def _metric_json(row: dict) -> str:
    """One case's row as a JSON object: numbers as numbers, NaN and infinities as null (JSON has
    neither), flags as true / false / null, labels as strings."""
    import json
    import math

    import numpy as np

    def plain(value):
        if value is None:  # a flag not judged (settled without a settle window)
            return None
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        if isinstance(value, (int, float, np.integer, np.floating)):
            value = float(value) if isinstance(value, (float, np.floating)) else int(value)
            return value if not isinstance(value, float) or math.isfinite(value) else None
        return str(value)

    return json.dumps({key: plain(value) for key, value in row.items()})


def _run_title(case_id, overrides) -> str:
    """What ``rubmap run`` prints above the row: the map's case, the case with some values changed
    (then no longer the map's cell), or the parameters given."""
    given = " ".join(overrides)
    if case_id and overrides:
        return f"case {case_id} with {given} (an override: not the map's cell)"
    if case_id:
        return f"case {case_id}"
    return f"case {given}" if given else "default case"


def cmd_run(args) -> int:
    import hashlib
    from pathlib import Path

    from .api import simulate
    from .integrator.settings import SETTING_NAMES
    from .io.folder import FolderError

    try:
        given = _parse_assignments(args.params)
        thresholds = None
        label = None
        if args.case_id and not args.sweep:
            raise ValueError(f"--case-id {args.case_id} needs --sweep, the map folder that holds the case "
                             f"(e.g. --sweep results/friction)")
        if args.sweep and not args.case_id:
            raise ValueError(f"--sweep {args.sweep} is read with --case-id, the case of that map to rerun "
                             f"(`rubmap explore {args.sweep}` shows each cell's id)")
        if args.case_id:
            from .figures import case_from_sweep

            params, settings = case_from_sweep(args.sweep, args.case_id)
            label = settings.pop("_case_id")
            thresholds = settings.pop("_classify") or None
            given = {**params, **settings, **given}
        formats = _formats(args)
        kwargs = dict(given)
        record = None
        if args.plot:
            record = args.record_dt
        result = simulate(record=record, thresholds=thresholds, **kwargs)
    except (ValueError, KeyError, FileNotFoundError, FolderError) as exc:
        # A KeyError's str() is its message quoted: its message as written.
        print(f"error: {exc.args[0] if isinstance(exc, KeyError) and exc.args else exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    row, traj = result if record else (result, None)
    title = _run_title(label, args.params)
    if args.json:
        print(_metric_json(row))
    else:
        print(title)
        print(_metric_table(row, args.full))
    if traj is not None:
        from .cases import resolve_params
        from .figures import write_case_figure

        params = resolve_params({k: v for k, v in kwargs.items() if k not in SETTING_NAMES})
        name = label or hashlib.sha256(repr(sorted(kwargs.items())).encode()).hexdigest()[:12]
        path = Path(args.out) / f"case_{name}"
        written = write_case_figure(row, traj, params["gap_m"], path, formats)
        print("figure: " + ", ".join(str(p) for p in written))
    return 0


def cmd_plot(args) -> int:
    from pathlib import Path

    from .io.report import FolderError, inspect_folder

    sweep = Path(args.sweep)
    try:
        report = inspect_folder(sweep, verify=False)
    except FolderError as exc:
        return _refused(f"{exc} (run `rubmap sweep CONFIG` first)")
    kind = report.manifest.get("kind")
    if kind not in ("sweep", "hysteresis"):
        return _refused(f"{sweep} holds a {kind} run: its figures are drawn by `rubmap {kind}`")
    if report.n_rows == 0:
        return _refused(f"{sweep} holds no cases yet (rerun its `rubmap {kind}` command)")
    if report.problems or not report.complete:
        print("note: " + "; ".join(report.lines()[1:]), file=sys.stderr)
    try:
        written = _draw(args, sweep)
    except (FolderError, ValueError) as exc:  # a figure that cannot be written; a map that cannot be drawn
        return _refused(exc)
    for path in written:
        print(path)
    return 0


def _draw(args, sweep) -> list:
    """The figures ``plot`` asks for, written: the standard set, the one map of --x and --y, or
    where another sweep's regimes differ (--compare)."""
    from pathlib import Path

    from . import figures, plots
    from .io.report import inspect_folder, read_map

    if args.compare:
        other = Path(args.compare)
        inspect_folder(other, verify=False)  # another sweep folder of this engine's, or a FolderError
        return figures.comparison_figures(sweep, other, _formats(args), out=args.out)
    if not args.x:
        return figures.standard_figures(sweep, _formats(args), valid_only=args.valid_only, out=args.out)
    df = read_map(sweep)
    if args.grid:
        df = df[df["grid"] == args.grid]
    for column in (args.x, args.y, args.facet, args.metric):
        if column and column not in df.columns:
            raise ValueError(f"no column {column!r} in {sweep}")
    kind = {"metric": args.metric, "valid_only": args.valid_only} if args.metric else {}
    draw = plots.metric_map if args.metric else plots.regime_map
    fig = plots.faceted(draw, df, args.x, args.y, args.facet, **kind) if args.facet else draw(df, args.x, args.y, **kind)
    name = "_".join(filter(None, ["map", args.grid, args.metric or "regimes", args.x, args.y, args.facet]))
    return figures.save_figure(fig, Path(args.out or sweep / "_figures") / name, _formats(args))


def cmd_boundary(args) -> int:
    from pathlib import Path

    import pandas as pd

    from . import figures, plots
    from .cases import canonical_name
    from .io.config import load_config, resolve_config_path
    from .io.report import read_map
    from .sweep.boundary import BoundarySearch

    try:
        config = load_config(resolve_config_path(args.config))
        search = BoundarySearch(config, out=args.out, workers=args.workers, scheduler=args.scheduler,
                                force=args.force, progress=not args.quiet)
        over = _check_over(args.over)
        formats = _formats(args)
    except (*_refusals(), ValueError) as exc:
        return _refused(exc)
    spec = search.spec
    print(f"boundary {config.name!r}: {search.n_outer} outer points, {spec.key} in [{spec.start:g}, {spec.stop:g}], "
          f"coarse {spec.coarse}, tolerance {spec.tolerance:g}, predicate {spec.predicate!r} -> {search.out}",
          file=sys.stderr)
    try:
        crossings, info = search.run()
    except _refusals() as exc:
        return _refused(exc)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the cases computed so far are kept in {search.out}; rerun to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    with pd.option_context("display.width", 160, "display.max_rows", 200):
        print(crossings.drop(columns=["axis", "predicate"]).to_string(index=False))
    print(f"{len(crossings)} crossings from {info['cases']} cases ({info['computed']} computed now) in "
          f"{info['wall_s']:.1f} s; a grid as fine as the tolerance would take {info['dense_equivalent']} cases "
          f"({info['dense_equivalent'] / max(1, info['cases']):.1f}x more)")
    axes = [a.key for a in search.grid.axes]
    if len(crossings):
        x = next((a for a in axes if a.startswith("speed")), axes[0])
        others = [a for a in axes if a != x]
        by = next((a for a in others if a != "initial"), None)
        fig = plots.boundary_curves(crossings, x, others)
        written = figures.save_figure(fig, Path(search.out) / "_figures" / "boundary", formats)
        if over is not None:
            sweep_df = read_map(over)
            sweep_df = sweep_df[sweep_df["drive"] == search.grid.drive]
            y_col = "speed_hz" if x.startswith("speed") else x
            facet_col = canonical_name(by)[0] if by else None
            outer = search.outer_points()
            if "initial" in crossings:
                crossings, outer = crossings[crossings["initial"] == "rest"], outer[outer["initial"] == "rest"]
            fig = plots.boundary_over_map(sweep_df, crossings, spec.field, y_col, facet_col, facet_key=by,
                                          outer=outer, x_range=(spec.start, spec.stop))
            written += figures.save_figure(fig, Path(search.out) / "_figures" / "boundary_over_map", formats)
        for path in written:
            print(f"figure: {path}")
    return 0


def _check_over(over):
    """``--over``: a finished sweep folder, checked before the search runs."""
    if over is None:
        return None
    from .io.report import FolderError, inspect_folder

    report = inspect_folder(over, verify=False)
    if report.manifest.get("kind") != "sweep":
        raise FolderError(f"--over {over}: holds a {report.manifest.get('kind')} run, not a sweep")
    return report.path


def _formats(args) -> tuple[str, ...]:
    """The figure formats asked for: ``--format`` (repeatable, or comma-separated; default png),
    and svg with ``--svg``."""
    from .figures import FORMATS

    asked = [kind for given in (args.format or ["png"]) for kind in given.split(",") if kind]
    if args.svg:
        asked.append("svg")
    unknown = [kind for kind in asked if kind not in FORMATS]
    if unknown:
        raise ValueError(f"--format {unknown[0]!r}: one of {', '.join(FORMATS)}")
    return tuple(dict.fromkeys(asked))


def _port_problem(port: int) -> str | None:
    """Why the page cannot listen on 127.0.0.1:``port``, or None."""
    import socket

    if not 1 <= port <= 65535:
        return "a port is a number from 1 to 65535 (leave --port out for a free one)"
    with socket.socket() as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as exc:
            return f"cannot listen there ({exc.strerror}): give another, or leave --port out for a free one"
    return None


def cmd_explore(args) -> int:
    """``explore``: the map of a results folder as a page to click, on 127.0.0.1."""
    from .io.report import FolderError, inspect_folder

    try:
        report = inspect_folder(args.folder, verify=False)
    except FolderError as exc:
        return _refused(f"{exc} (run `rubmap sweep CONFIG` first)")
    if report.damaged:  # its manifest or list lost or unreadable: the way back is repair's
        return _refused(f"{args.folder}: {report.damage_text()}")
    # Another engine's map can be looked at (a click reruns its case on this one); a file that is not
    # a whole listed part cannot.
    bad = [p for p in report.problems if p != report.engine_problem]
    if bad:
        more = f" (and {len(bad) - 1} more: `rubmap status {args.folder}` lists them)" if len(bad) > 1 else ""
        return _refused(f"{args.folder}: {bad[0]}{more}. `rubmap repair {args.folder}` keeps the parts that prove "
                        f"themselves and leaves the rest alone; move those away")
    if report.manifest.get("kind") != "sweep" or report.n_rows == 0:
        return _refused(f"{args.folder}: explore shows a sweep's map; this folder holds "
                        f"{'no cases yet' if report.n_rows == 0 else 'a ' + str(report.manifest.get('kind')) + ' run'}")
    if args.port is not None and (why := _port_problem(args.port)):
        return _refused(f"--port {args.port}: {why}")
    try:
        from .explore import serve
    except ImportError as exc:
        return _refused(f"explore needs bokeh ({exc}): pip install \"rubmap[explore]\"")
    serve(report.path, port=args.port)
    return 0


def cmd_hysteresis(args) -> int:
    import pandas as pd

    from .io.config import load_config, resolve_config_path
    from .sweep.hysteresis import run_hysteresis

    try:
        config = load_config(resolve_config_path(args.config))
        out, differ = run_hysteresis(config, out=args.out, workers=args.workers, force=args.force,
                                     progress=not args.quiet, scheduler=args.scheduler)
    except _refusals() as exc:
        return _refused(exc)
    except KeyboardInterrupt:
        print("\ninterrupted: finished chains are kept; rerun to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    if len(differ):
        print(f"the up and down branches differ at {len(differ)} points:")
        with pd.option_context("display.width", 160, "display.max_rows", 500):
            print(differ.to_string(index=False))
    else:
        print("the up and down branches agree everywhere")
    print(f"-> {out}")
    return 0


def _add_figure_options(p) -> None:
    """The options of the commands that write figures: run, plot, boundary (read by ``_formats``)."""
    p.add_argument("--svg", action="store_true", help="also write SVG (as --format png,svg)")
    p.add_argument("--format", action="append", metavar="FMT", help="figure formats: png (default), svg, pdf; "
                                                                    "repeat or separate by commas")


def _add_job_options(p, what: str) -> None:
    """The options shared by the commands that run many cases: sweep, boundary, hysteresis."""
    p.add_argument("config", help=f"TOML file{what}; a bare name is looked up in sweeps/")
    p.add_argument("--workers", type=_positive_int, help="local worker threads (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDR", help="dask.distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--out", metavar="DIR", help="output folder (default: results/<name>)")
    p.add_argument("--force", action="store_true",
                   help="start over in an output folder that holds another config's, command's or engine's results "
                        "(only the files its manifest lists are removed)")
    p.add_argument("--quiet", action="store_true", help="no progress output")


class _Version(argparse.Action):
    """``--version``: the release and the engine's fingerprint, which a results folder's manifest
    must match for its parts to be reused (the fingerprint needs numba: computed only when asked)."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        import platform

        import numba
        import numpy

        from .io.identity import engine_identity

        identity = engine_identity()
        print(f"rubmap {identity['version']} (engine fingerprint {identity['fingerprint']}, output schema "
              f"{identity['schema']}; python {platform.python_version()}, numba {numba.__version__}, "
              f"numpy {numpy.__version__})")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rubmap", description="Regime maps of a rubbing overhung rotor.")
    parser.add_argument("--version", action=_Version,
                        help="print the version and the engine fingerprint results are checked against, and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_map_commands(sub)
    _add_search_commands(sub)
    _add_folder_commands(sub)
    sub.add_parser("paper", help="simulate the paper's cases with both contact models; write results/paper/report.md",
                   add_help=False)
    return parser


def _add_map_commands(sub) -> None:
    """A map, one of its cases, and its figures: sweep, run, plot."""
    p = sub.add_parser("sweep", help="run a sweep config into a Parquet map",
                       description="Run a TOML sweep config into results/<name>/ (Parquet parts + manifest). "
                                   "An interrupted sweep resumes where it stopped when rerun.")
    _add_job_options(p, "")
    p.add_argument("--dry-run", action="store_true", help="print the case count, a runtime estimate and the output path")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("run", help="simulate one case and print its metrics (and plot it)",
                       description="Simulate one case. Parameters and run settings are name=value pairs "
                                   "(mu=0.2 gap_mm=0.9 speed_hz=2.29 drive=motor t_end_s=5); anything not "
                                   "given takes the paper's value. --case-id reruns one case of a sweep.")
    p.add_argument("params", nargs="*", metavar="name=value")
    p.add_argument("--case-id", help="rerun this case (an id or a prefix of >= 6 characters) of --sweep")
    p.add_argument("--sweep", default=None, help="sweep folder holding --case-id (e.g. results/friction)")
    p.add_argument("--plot", action="store_true", help="write the orbit, time series and full spectrum figure")
    p.add_argument("--record-dt", type=float, default=2.5e-4, help="sampling interval of the plotted trajectory (s)")
    p.add_argument("--out", default="results/cases", help="folder for the figure (default results/cases)")
    _add_figure_options(p)
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object (NaN as null) instead "
                                                       "of the table")
    p.add_argument("--full", action="store_true", help="print every column of the row, not only the verdict and the "
                                                       "numbers it rests on")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("plot", help="draw a sweep's maps",
                       description="Without --x/--y: the standard set (regime and metric maps of every grid, "
                                   "run-up curves) in <sweep>/_figures/. With them: one map.")
    p.add_argument("sweep", help="sweep folder, e.g. results/friction")
    p.add_argument("--x", help="column across (e.g. mu)")
    p.add_argument("--y", help="column up (e.g. speed_hz)")
    p.add_argument("--facet", help="one panel per value of this column (e.g. gap_m)")
    p.add_argument("--metric", help="colour by this metric column instead of the regime")
    p.add_argument("--grid", help="only this sub-grid")
    p.add_argument("--compare", metavar="OTHER",
                   help="draw, for every grid, where this sweep's regimes differ from OTHER's (a sweep of the same "
                        "grids, e.g. results/paper_friction), in _figures/compare_<other>_<grid>")
    p.add_argument("--out", metavar="DIR", help="write the figures here (default <sweep>/_figures)")
    p.add_argument("--valid-only", action="store_true",
                   help="leave invalid cells (see the valid and invalid_reason columns) blank on metric maps")
    _add_figure_options(p)
    p.set_defaults(func=cmd_plot)


def _add_search_commands(sub) -> None:
    """The searches that run a config of their own kind: boundary, hysteresis."""
    p = sub.add_parser("boundary", help="find regime boundaries adaptively (coarse scan + bisection)",
                       description="Search the [boundary] axis of a config for where the predicate changes, at "
                                   "every point of its grid's axes. Resumable like a sweep.")
    _add_job_options(p, " with a [boundary] table")
    p.add_argument("--over", metavar="SWEEP", help="also draw the boundary over this sweep's regime maps")
    _add_figure_options(p)
    p.set_defaults(func=cmd_boundary)

    p = sub.add_parser("hysteresis", help="step the speed up then down, carrying each end state on",
                       description="For every point of the grid's axes, run the [hysteresis] speed_hz steps up and "
                                   "then down, each case starting where the previous one ended; report where the "
                                   "branches differ.")
    _add_job_options(p, " with a [hysteresis] table")
    p.set_defaults(func=cmd_hysteresis)


def _add_folder_commands(sub) -> None:
    """The commands that read a results folder: explore, status, verify, repair."""
    p = sub.add_parser("explore", help="serve a sweep's map as a page to click (a cell runs its case again)",
                       description="Serve the regime and metric maps of a sweep folder on http://127.0.0.1:PORT/ "
                                   "(this machine only). Clicking a cell runs that case again from its row's "
                                   "parameters and shows its orbit, radius, force, whirl ratio, spectrum and validity.")
    p.add_argument("folder", help="a sweep's results folder, e.g. results/friction")
    p.add_argument("--port", type=_positive_int, help="the port (default: a free one)")
    p.set_defaults(func=cmd_explore)

    for name, text in (("status", "say whether a results folder is complete or partial (N of M cases), and who holds it"),
                       ("verify", "as status, and check every part against the SHA-256 in its manifest")):
        p = sub.add_parser(name, help=text, description=text[0].upper() + text[1:] + ". Exit 0: complete and "
                           "intact; 1: partial, running or damaged; 2: not a folder this engine wrote.")
        p.add_argument("folder", help="a results folder, e.g. results/friction")
        p.set_defaults(func=cmd_status)

    p = sub.add_parser("repair", help="rebuild a damaged folder's list of parts from the parts that prove themselves",
                       description="Rebuild _parts.jsonl (cut, corrupt or emptied) from the parts whose own metadata "
                                   "names the folder's command, config and engine and whose pages all check; any "
                                   "other file is left alone and named. With --config, a lost or cut manifest is "
                                   "written anew from the config the folder was run with. Holds the folder's lock. "
                                   "Exit 0: repaired; 1: files left that are not provably the engine's; 2: refused.")
    p.add_argument("folder", help="a results folder, e.g. results/friction")
    p.add_argument("--config", help="the config the folder was run with (needed where the manifest is lost)")
    p.set_defaults(func=cmd_repair)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "paper":  # its own options; see engine/paper.py
        from .paper import main as paper_main

        return paper_main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
