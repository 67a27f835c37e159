"""The `gbe-warp` command line (also `python -m gbe_warp`).

Exit codes: 0 success; 2 bad input (one line on stderr, no traceback, no result file);
1 internal error (a traceback to report) or a missing optional component; 130 interrupted."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import os
import sys
import time
import traceback
from pathlib import Path

from ._version import __version__
from .errors import GbeError, ProblemError
from .warp_start import WarpStart

PROG = "gbe-warp"
REPO_ROOT = Path(__file__).resolve().parent.parent
PLUGINS = {
    "view": ("gbe_warp.viewer", "open a result in the meshcat viewer, or export it as HTML"),
}

EPILOG = """\
examples:
  gbe-warp scenes                         list the bundled scenes
  gbe-warp solve dubins                   solve a bundled scene; writes dubins.npz here
  gbe-warp solve dubins --horizon 10      a quick look: only 10 time steps
  gbe-warp solve my_scene.toml -o out.npz --device cuda
  gbe-warp solve dubins --view            solve, then open the result in the viewer
  gbe-warp view dubins.npz --html dubins.html

Scene files are TOML; docs/scenes.md lists every key, and `gbe-warp scenes` shows ready ones
to copy. Results are .npz files readable with numpy.load alone.
exit codes: 0 ok, 2 bad input (one line on stderr), 1 internal error."""

SOLVE_EPILOG = """\
examples:
  gbe-warp solve dubins                          bundled scene by name
  gbe-warp solve scenes/point_mass.toml -o pm.npz
  gbe-warp solve dubins --device cuda:0 --horizon 20 --quiet
  mpiexec -n 4 gbe-warp solve dubins -o d.npz    over 4 MPI ranks, a slab of the grid each

Prints a progress bar over the time steps (on a terminal) and a summary: the grid, the inputs,
the device, timings, the range of V(., 0) and each rollout's steps. The result is written
atomically: an interrupted or failed run leaves no partial file. Under mpiexec (mpi4py needed)
the result is the one-process result, written by rank 0 — or, with --split-result or when rank 0
cannot hold it, one part file per rank beside an index at OUT.npz (docs/distributed.md; the
exchange deadline is $GBE_MPI_TIMEOUT_S seconds)."""


class UsageError(GbeError):
    """A command-line mistake (reported in one line, exit code 2)."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line on stderr (not usage + error)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


def _horizon(text: str) -> int | str:
    """--horizon: a whole number of steps, or "converge" (V's fixed point)."""
    if text.strip().lower() == "converge":
        return "converge"
    try:
        return _positive_int(text)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{exc} or 'converge'") from None


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of steps, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 0 <= value < 2**31:
        raise argparse.ArgumentTypeError(f"must be in 0..2^31-1, got {value}")
    return value


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The full parser. Optional subcommands (view) import their module only when `command`
    names them, so `gbe-warp solve` never pays for the viewer's imports."""
    parser = _Parser(
        prog=PROG,
        description="GPU dynamic programming for the Generalized Bellman Equation (Jones & Peet): "
                    "solve a scene file, roll out its start states, save the value function.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    solve = sub.add_parser(
        "solve", help="solve a scene file and write the result (.npz)",
        description="Solve the GBE for a scene, roll out its start states and write a result file.",
        epilog=SOLVE_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    solve.add_argument("scene", metavar="SCENE", help="a scene file (.toml) or the name of a bundled scene "
                                                      "(see `gbe-warp scenes`)")
    solve.add_argument("-o", "--output", metavar="OUT.npz",
                       help="where to write the result (default: <scene name>.npz in the current folder)")
    solve.add_argument("--device", default="auto", metavar="DEVICE",
                       help="auto (default: the first GPU if there is one, else the CPU), cpu, cuda or cuda:N")
    solve.add_argument("--horizon", type=_horizon, metavar="T",
                       help="number of time steps, or 'converge' (iterate to V's fixed point), overriding the "
                            "scene's horizon")
    solve.add_argument("--threads", type=_positive_int, metavar="N",
                       help="threads a CPU step is split over (default: $GBE_THREADS, else every core; at most 64, or 4 a core)")
    solve.add_argument("--checkpoint", metavar="DIR",
                       help="write V(.,t) to DIR atomically every --every steps (removed when the solve ends)")
    solve.add_argument("--every", type=_positive_int, default=10, metavar="N",
                       help="steps between checkpoints (default 10)")
    solve.add_argument("--resume", action="store_true", help="continue the stopped solve checkpointed in --checkpoint")
    solve.add_argument("--disturbance", choices=("auto", "worst", "random"), default="auto",
                       help="a game's rollouts meet the worst disturbance or random ones (default: worst in a "
                            "worst-case game, random in an expected one)")
    solve.add_argument("--seed", type=_non_negative_int, default=0, metavar="N",
                       help="the seed of --disturbance random (default 0)")
    solve.add_argument("--split-result", action="store_true",
                       help="under mpiexec: each rank writes its slab of V(.,0) to a part file beside OUT.npz, "
                            "rank 0 the index (automatic when rank 0 cannot hold the result)")
    solve.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary")
    solve.add_argument("--view", action="store_true", help="open the result in the viewer afterwards")
    solve.set_defaults(func=_cmd_solve)

    scenes = sub.add_parser("scenes", help="list the bundled scenes",
                            description="List the bundled scenes with one-line descriptions.")
    scenes.add_argument("--paths", action="store_true", help="also print each scene's file path")
    scenes.set_defaults(func=_cmd_scenes)

    parser.unavailable = {}
    for name, (module_name, help_text) in PLUGINS.items():
        if command == name:
            reason = _add_plugin(sub, name, module_name, help_text)
            if reason:
                parser.unavailable[name] = reason
        else:
            sub.add_parser(name, help=help_text, add_help=False)

    sub.add_parser("bench", help="run the benchmarks (source checkout: tools/bench.py)", add_help=False)
    sub.add_parser("reproduce", help="reproduce the paper's figures (source checkout: tools/reproduce_paper.py)",
                   add_help=False)
    return parser


def _add_plugin(sub, name: str, module_name: str, help_text: str) -> str | None:
    """Register `name` from its module; returns why it is unavailable, or None."""
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        missing = exc.name or str(exc)
        reason = ("is not part of this install" if missing == module_name
                  else f"needs the package {missing.split('.')[0]!r}, which is not installed")
        sub.add_parser(name, help=help_text, add_help=False)
        return f"{module_name} {reason}"
    if not (callable(getattr(module, "add_arguments", None)) and callable(getattr(module, "run", None))):
        sub.add_parser(name, help=help_text, add_help=False)
        return f"{module_name} has no add_arguments(parser) and run(args)"
    p = sub.add_parser(name, help=help_text, description=(module.__doc__ or help_text).strip().splitlines()[0])
    module.add_arguments(p)
    p.set_defaults(func=module.run)
    return None


def _unavailable(name: str, reason: str) -> int:
    _error(f"`{PROG} {name}` is not available: {reason}")
    return 1


def _error(message: str) -> None:
    line = " ".join(str(message).split())
    print(f"{PROG}: error: {line}", file=sys.stderr, flush=True)


def _mpi_error(exc: GbeError) -> None:
    """An error of a job mpiexec started: said once, by rank 0, when every rank met it; said by
    the rank that met it alone (a peer that went silent), which then ends the job."""
    from .ranks import DistributedError, launched_rank

    alone = isinstance(exc, DistributedError) and not exc.agreed
    if launched_rank() == 0 or alone:
        _error(exc)
    if alone:
        from mpi4py import MPI

        MPI.COMM_WORLD.Abort(2)


def _command_of(argv: list[str]) -> str | None:
    for arg in argv:
        if not arg.startswith("-"):
            return arg
        if arg in ("-h", "--help", "--version"):
            return None
    return None


class Stopped(BaseException):
    """SIGTERM or SIGHUP, raised where the process is, so that every `finally` and every
    temporary-file cleanup runs (a BaseException, like KeyboardInterrupt for SIGINT)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_stopped(signum, frame):
    raise Stopped(signum)


@contextlib.contextmanager
def _signals_raise():
    """SIGTERM and SIGHUP raise `Stopped` while the command runs (main thread only)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    names = [s for s in ("SIGTERM", "SIGHUP") if hasattr(signal, s)]
    saved = {name: signal.signal(getattr(signal, name), _raise_stopped) for name in names}
    try:
        yield
    finally:
        for name, handler in saved.items():
            signal.signal(getattr(signal, name), handler)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (the console script exits with it)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    with _signals_raise():
        return _main(argv)


def _main(argv: list[str]) -> int:
    try:
        command = _command_of(argv)
        if command == "reproduce":
            return _cmd_reproduce(argv[argv.index("reproduce") + 1:])
        if command == "bench":
            return _cmd_bench(argv[argv.index("bench") + 1:])
        parser = build_parser(command)
        if command in parser.unavailable:
            return _unavailable(command, parser.unavailable[command])
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version
            return int(exc.code or 0) if not isinstance(exc.code, str) else 2
        if args.command is None:  # no verb: the short usage on stderr, as for any other misuse
            parser.print_usage(sys.stderr)
            print(f"{PROG}: choose a command (solve, scenes, view, bench, reproduce); {PROG} -h explains them",
                  file=sys.stderr)
            return 2
        return int(args.func(args) or 0)
    except GbeError as exc:
        from .ranks import launched_ranks

        if launched_ranks() > 1:
            _mpi_error(exc)
        else:
            _error(exc)
        return 2
    except KeyboardInterrupt:
        _error("interrupted; no result written")
        return 130
    except Stopped as exc:
        import signal

        _error(f"stopped by {signal.Signals(exc.signum).name}; nothing half-written is left")
        return 128 + exc.signum
    except BrokenPipeError:
        return 0
    except Exception as exc:  # noqa: BLE001 - the one place that turns bugs into exit code 1
        traceback.print_exc()
        _error(f"internal error ({type(exc).__name__}: {exc}); please report it with the traceback above")
        return 1


# ---- solve ------------------------------------------------------------------------------------


def _cmd_solve(args) -> int:
    start = WarpStart(args.device)
    try:
        from ._scene_catalog import resolve_scene
        from .scene import load_scene

        scene_path = resolve_scene(args.scene)
        problem = load_scene(scene_path, horizon=args.horizon)
        out = _output_path(args.output, scene_path, args.view)
        from .solver import solve
    except BaseException:
        start.join(report=False)  # this error is the one to tell
        raise
    start.join()
    from .ranks import world

    comm = world()
    root = comm is None or comm.Get_rank() == 0
    show = not args.quiet and root
    # A converging solve has no known number of steps: no bar, the summary says how many it took.
    bar = _progress_bar(problem.horizon, problem.name or scene_path.stem) if show and not problem.convergence else None
    started = time.perf_counter()
    try:
        if args.resume and not args.checkpoint:
            raise UsageError("--resume needs --checkpoint DIR (the folder of the stopped solve's checkpoint)")
        if args.split_result and comm is None:
            raise UsageError("--split-result: only under mpiexec with several ranks (one process writes one file)")
        solution = solve(problem, device=args.device, progress=bar.update if bar is not None else None,
                         checkpoint=args.checkpoint, every=args.every, resume=args.resume, threads=args.threads,
                         comm=comm, gather="slabs" if args.split_result else "auto")
    except ProblemError as exc:
        raise _located(exc, scene_path) from None
    finally:
        if bar is not None:
            bar.close()
    solved = time.perf_counter()
    return _finish(solution, args, scene_path, out, started, solved, show, root)


def _finish(solution, args, scene_path: Path, out: Path, started: float, solved: float, show: bool,
            root: bool) -> int:
    """Roll out the scene's starts, write the result and report: on the one process or rank 0 of a
    gathered solve, or on every rank of a result left on the slabs (then each step collective:
    rollouts handed between the slabs, one part file per rank, V(.,0)'s figures merged)."""
    from .slab_solution import SlabSolution
    from .solve_summary import merged_stats, summary, value_stats

    slabs = isinstance(solution, SlabSolution)
    if not root and not slabs:  # rank 0 holds the gathered result: it alone rolls out, writes, reports
        return 0
    problem = solution.problem
    trajectories = []
    if problem.starts:
        try:
            trajectories = solution.rollout(problem.starts, disturbance=args.disturbance, seed=args.seed)
        except ProblemError as exc:  # on slabs the same on every rank, before anything was exchanged
            if root:
                print(f"{PROG}: warning: rollouts skipped: {exc.reason}", file=sys.stderr)
    rolled = time.perf_counter()
    timings = {"solve_s": solved - started, "rollout_s": rolled - solved}
    try:
        solution.save(out, trajectories, meta={"scene": str(scene_path), "wall": timings})
    except OSError as exc:
        raise UsageError(f"-o {out}: cannot be written ({exc.strerror or exc}); any previous file there is "
                         f"untouched") from None
    stats = None
    if slabs:
        stats = merged_stats(solution.ranks.allgather(value_stats(problem, solution.value(0), solution.converged),
                                                      "value figures"))
    if show:
        print(summary(problem, solution, trajectories, scene_path, out, timings, stats))
        if slabs:
            print(f"           V(.,0) in {solution.ranks.size} part files beside it (read_result and the viewer "
                  "read them through it)")
    if args.view and root:
        return _view(out)
    return 0


def _located(exc: ProblemError, scene_path: Path) -> GbeError:
    if exc.key in ("device", "checkpoint", "resume", "every", "threads"):
        return UsageError(f"--{exc.key}: {exc.reason}")
    if exc.key == "GBE_THREADS":
        return UsageError(f"$GBE_THREADS: {exc.reason}")
    return UsageError(f"{scene_path}: {exc.key}: {exc.reason}")


def _output_path(option: str | None, scene_path: Path, view: bool = False) -> Path:
    out = Path(option) if option else Path.cwd() / f"{scene_path.stem}.npz"
    if out.is_dir():
        raise UsageError(f"-o {option}: is a folder; expected a file name such as result.npz")
    if out.exists() and not out.is_file():  # /dev/null, a pipe: written in place (_files.write_atomic)
        if view:
            raise UsageError(f"-o {out}: is a device or a pipe; --view reads the result back from a file")
        if not os.access(out, os.W_OK):
            raise UsageError(f"-o {out}: is not writable")
        return out
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"-o {out}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UsageError(f"-o {out}: the folder {parent} is not writable")
    return out


def _progress_bar(total: int, name: str):
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc=f"solving {name}", file=sys.stderr, leave=False,
                dynamic_ncols=True)


def _view(out: Path) -> int:
    try:
        from . import viewer
    except ImportError as exc:
        return _unavailable("solve --view", f"the viewer cannot be imported ({exc}); the result is in {out}")
    try:
        viewer.view(str(out))
    except KeyboardInterrupt:  # Ctrl-C ends the live viewer; the result is already written
        pass
    return 0


# ---- scenes, reproduce, bench -----------------------------------------------------------------


def _cmd_scenes(args) -> int:
    from ._scene_catalog import bundled_scene_dirs, describe_bundled

    entries = describe_bundled()
    if not entries:
        _error("no bundled scenes found (looked for gbe_warp/scenes and <checkout>/scenes)")
        return 1
    width = max(len(e.name) for e in entries)
    for e in entries:
        print(f"  {e.name:<{width}}  {e.description}")
        if args.paths:
            print(f"  {'':<{width}}  {e.path}")
    folder = bundled_scene_dirs()[0]
    example = "dubins" if any(e.name == "dubins" for e in entries) else entries[0].name
    print(f"\n{len(entries)} scenes in {folder}\nsolve one with: {PROG} solve {example}   "
          f"(copy a file to start your own; keys in docs/scenes.md)")
    return 0


def _load_tool(name: str, script: Path):
    """A script of the source checkout's tools/ folder, loaded as the module `name`."""
    spec = importlib.util.spec_from_file_location(name, script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _cmd_reproduce(argv: list[str]) -> int:
    script = REPO_ROOT / "tools" / "reproduce_paper.py"
    if not script.is_file():
        return _unavailable("reproduce", f"it needs a source checkout of gbe-warp ({script} not found)")
    module = _load_tool("_gbe_reproduce_paper", script)
    if not hasattr(module, "main"):
        return _unavailable("reproduce", f"{script} has no main(argv)")
    import inspect

    named = "prog" in inspect.signature(module.main).parameters
    try:
        return int((module.main(argv, prog=f"{PROG} reproduce") if named else module.main(argv)) or 0)
    except SystemExit as exc:  # --help
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2


def _cmd_bench(argv: list[str]) -> int:
    """`gbe-warp bench`: the benchmark harness of the source checkout (tools/bench.py)."""
    script = REPO_ROOT / "tools" / "bench.py"
    if not script.is_file():
        raise UsageError(f"`{PROG} bench` runs the benchmarks of a source checkout of gbe-warp, and there is "
                         f"none here ({script} not found)")
    module = _load_tool("_gbe_bench", script)
    if not (callable(getattr(module, "add_arguments", None)) and callable(getattr(module, "run", None))):
        return _unavailable("bench", f"{script} has no add_arguments(parser) and run(args)")
    parser = _Parser(prog=f"{PROG} bench", description=getattr(module, "DESCRIPTION", "run the benchmarks"))
    module.add_arguments(parser)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    return int(module.run(args) or 0)
