"""Command line: ``python -m engine <command>`` (or the ``rubmap`` console script)."""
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


def cmd_sweep(args) -> int:
    from .io.config import ConfigError, load_config, resolve_config_path
    from .sweep.run import SweepConflict, default_workers, estimate, output_dir, run_sweep

    from .sweep.grid import Plan

    try:
        config = load_config(resolve_config_path(args.config))
        plan = Plan(config)
        if args.dry_run:
            plan.digests()  # every case is checked, as a real run does before it writes anything
    except (ConfigError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = output_dir(config, args.out)
    workers = args.workers or default_workers()
    where = f"scheduler {args.scheduler}" if args.scheduler else f"{workers} local worker thread(s)"
    if args.dry_run:
        seconds, n_timed = estimate(config, workers)
        print(f"sweep {config.name!r} from {config.path} (fingerprint {config.fingerprint})")
        for g in config.grids:
            axes = " x ".join(f"{a.key}[{len(a.values)}]" for a in g.axes)
            print(f"  grid {g.name!r} ({g.drive}): {axes} = {g.n_cases} cases, t_end {g.solver['t_end_s']} s")
        print(f"cases: {plan.n_cases} in {len(plan.blocks)} blocks of up to {config.block_size}")
        print(f"estimated run time: {seconds:.0f} s on {where} (from {n_timed} timed cases)")
        print(f"output: {out}")
        return 0
    print(f"sweep {config.name!r}: {plan.n_cases} cases in {len(plan.blocks)} blocks on {where} -> {out}",
          file=sys.stderr)
    t0 = time.perf_counter()
    try:
        result = run_sweep(config, out=args.out, workers=workers, scheduler=args.scheduler, force=args.force,
                           progress=not args.quiet)
    except (SweepConflict, ConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"\ninterrupted after {time.perf_counter() - t0:.0f} s: the parts written to {out} are whole; "
              f"rerun the same command to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(result.summary(config.name))
    print(f"(kernels compiled or loaded in {result.load_s:.1f} s before the clock started)", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m engine", description="Regime maps of a rubbing overhung rotor.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("sweep", help="run a sweep config into a Parquet map",
                       description="Run a TOML sweep config into results/<name>/ (Parquet parts + manifest). "
                                   "An interrupted sweep resumes where it stopped when rerun.")
    p.add_argument("config", help="TOML file; a bare name is looked up in sweeps/")
    p.add_argument("--workers", type=_positive_int, help="local worker threads (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDR", help="dask.distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--out", metavar="DIR", help="output folder (default: results/<name>)")
    p.add_argument("--dry-run", action="store_true", help="print the case count, a runtime estimate and the output path")
    p.add_argument("--force", action="store_true", help="start over in an output folder that holds other results")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=cmd_sweep)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
