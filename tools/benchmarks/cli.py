"""The options of `python3 tools/bench.py` (and `gbe-warp bench`, which loads this harness from
the checkout), and running them: 0 ok, 1 the smoke check failed, 2 bad input."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from .cases import SOLVERS
from .report import environment, format_json, format_markdown
from .suite import failures, run_benchmarks
from .workloads import WORKLOADS

DESCRIPTION = "Time the engine against the peers of tools/peers (JAX, PyTorch) on the bundled workloads."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--device", default="auto",
                        help="auto (default: the first GPU if there is one, else the CPU), cpu, cuda or cuda:N")
    parser.add_argument("--workloads", default=None,
                        help="comma-separated: " + ", ".join(WORKLOADS) + "; or 'paper' (the first three) or "
                             "'all' (default)")
    parser.add_argument("--solvers", default=None, help="comma-separated: " + ", ".join(SOLVERS) + " (default all)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per case; the median is reported (default 5)")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes for a CPU smoke test; exits 1 if a peer disagrees with the engine or "
                             "could not run")
    parser.add_argument("--allow-missing", action="store_true",
                        help="--smoke: a peer that is not installed is skipped, not a failure")
    parser.add_argument("--horizon", type=int, default=None, help="override every workload's horizon T")
    parser.add_argument("--format", choices=("markdown", "json"), default="markdown", help="output format")
    parser.add_argument("--output", "-o", default=None,
                        help="also write the results to this file: JSON if it ends in .json, else markdown")
    iso = parser.add_mutually_exclusive_group()
    iso.add_argument("--isolate", dest="isolate", action="store_true", default=None,
                     help="run each case in its own process (default on CUDA)")
    iso.add_argument("--no-isolate", dest="isolate", action="store_false", help="run every case in this process")
    parser.add_argument("--case-timeout", type=float, default=None,
                        help="with --isolate: kill a case after this many seconds and report 'timeout'")
    parser.add_argument("--budget-s", type=float, default=None,
                        help="stop repeating a case once its timed runs took this long (at least one run)")
    parser.add_argument("--deadline-s", type=float, default=None,
                        help="skip the cases that would start after this many seconds")
    parser.add_argument("--tolerance", type=float, default=1e-4, help="--smoke: largest accepted max |ΔV| (default 1e-4)")
    parser.add_argument("--peers-dir", default=None, help="folder of the peers (default: tools/peers of the checkout)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.add_argument("--show-logs", action="store_true", help="with --isolate: print each case's output")


def run(args: argparse.Namespace) -> int:
    """Run the benchmarks from parsed arguments and print the table."""
    def progress(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr, flush=True)

    from gbe_warp import _warp
    from gbe_warp.errors import ProblemError

    try:
        args.device = _warp.resolve_device(args.device)
    except ProblemError as exc:
        print(f"gbe-warp bench: --device: {exc.reason}", file=sys.stderr)
        return 2
    if args.output and not Path(args.output).resolve().parent.is_dir():  # before the benchmarks' minutes
        print(f"gbe-warp bench: -o {args.output}: the folder {Path(args.output).parent} does not exist",
              file=sys.stderr)
        return 2
    try:
        records = run_benchmarks(args.workloads, args.solvers, args.device, args.repeats, args.smoke, args.horizon,
                                 args.isolate, args.case_timeout, args.budget_s, args.deadline_s, args.peers_dir,
                                 progress, args.show_logs, args.tolerance)
    except ValueError as exc:
        print(f"gbe-warp bench: {exc}", file=sys.stderr)
        return 2
    meta = environment(args.device)
    meta["argv"] = sys.argv
    text = format_json(records, meta) if args.format == "json" else format_markdown(records, meta)
    sys.stdout.write(text)
    if args.output:
        from gbe_warp._files import write_atomic

        as_json = str(args.output).endswith(".json")
        table = (format_json(records, meta) if as_json else format_markdown(records, meta)).encode()
        try:
            write_atomic(args.output, lambda f: f.write(table))
        except OSError as exc:
            print(f"gbe-warp bench: -o {args.output}: cannot be written ({exc.strerror or exc}); the table is "
                  "above", file=sys.stderr)
            return 2
    if args.smoke:
        bad = failures(records, args.tolerance, args.allow_missing)
        for line in bad:
            print(f"gbe-warp bench: {line}", file=sys.stderr)
        return 1 if bad else 0
    return 0


def main(argv: Sequence[str] | None = None, prog: str = "tools/bench.py") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=DESCRIPTION)
    add_arguments(parser)
    return run(parser.parse_args(argv))
