"""The benchmark harness: the engine against the peers of tools/peers on the workloads of issue 5.

For each (workload, solver) the harness times the whole backward sweep (warm-up excluded,
device synchronised, median of `--repeats` runs) and reports time per step, state-input pairs
per second (nodes × inputs × T / sweep time), peak device memory, and agreement of V(·, 0) with
the engine (max |ΔV| over entries finite in both, and how many nodes disagree on being at the
infeasible value). Peers that cannot fit say "OOM" and the run goes on.

Not part of the installed package: `python3 tools/bench.py` runs it from a source checkout, and
`gbe-warp bench` loads it from there. One module, one job:

    workloads.py   the problems (the paper's from scenes/*.toml), full and smoke sizes
    records.py     a case's record, its timing rule, agreement with the engine, OOM detection
    engine.py      the engine's case (its own plan: plan_step, then solve)
    peers.py       tools/peers loaded by file path, and a peer's case
    cases.py       one case in this process, failures caught
    isolation.py   one case in a child process
    suite.py       the whole table, speed-ups, the smoke check
    report.py      markdown and JSON output
    cli.py         the command-line options

Only numpy, warp and the engine are imported up front; torch and JAX only by the peers."""

from .cases import ENGINE, SOLVERS, run_case
from .cli import add_arguments, main, run
from .peers import PEERS, load_peer, load_peers
from .records import agreement, is_out_of_memory, new_record
from .report import environment, format_json, format_markdown
from .suite import failures, fill_speedups, parse_list, run_benchmarks
from .workloads import WORKLOAD_GROUPS, WORKLOADS, Workload, size_text

__all__ = [
    "ENGINE",
    "PEERS",
    "SOLVERS",
    "WORKLOADS",
    "WORKLOAD_GROUPS",
    "Workload",
    "add_arguments",
    "agreement",
    "environment",
    "failures",
    "fill_speedups",
    "format_json",
    "format_markdown",
    "is_out_of_memory",
    "load_peer",
    "load_peers",
    "main",
    "new_record",
    "parse_list",
    "run",
    "run_benchmarks",
    "run_case",
    "size_text",
]
