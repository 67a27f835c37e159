"""The meshcat viewer of result files: obstacles, target, bounds and keep-in sets, the rollouts
animated (a car for Dubins, a ball otherwise) in time with moving obstacles, and level sets of
V(·, 0). Live (a meshcat server on 127.0.0.1) or as one self-contained HTML file.

It reads result files only (NumPy): it never imports the solver, the kernels or Warp, and
imports meshcat and trimesh only when it draws.

    gbe-warp view result.npz                 # live; prints the URL
    gbe-warp view result.npz --html out.html # static page, opens offline
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import GbeError, ProblemError
from .draw import ViewOptions

__all__ = ["ViewOptions", "add_arguments", "export_html", "run", "view"]

#: What drawing needs beyond the solver: installed with `pip install "gbe-warp[viewer]"`.
VIEWER_PACKAGES = ("meshcat", "trimesh")


def require_viewer_packages() -> None:
    """A one-line GbeError naming the install command when meshcat or trimesh is missing (they
    are an extra: the solver does not need them)."""
    import importlib.util

    missing = [name for name in VIEWER_PACKAGES if importlib.util.find_spec(name) is None]
    if missing:
        raise GbeError(f"the viewer needs {' and '.join(missing)}: python3 -m pip install \"gbe-warp[viewer]\" "
                       "(or -e \".[viewer]\" in a checkout)")


def export_html(result_path, html_path, **options) -> Path:
    """Write the static HTML view of `result_path` to `html_path`; returns the path.
    `options` are `ViewOptions` fields (slices, levels, values, step_seconds)."""
    require_viewer_packages()
    from .export import export_html as _export

    return _export(result_path, html_path, ViewOptions(**options))


def view(result_path, html: str | None = None, block: bool = True, open_browser: bool = False,
         **options) -> str | None:
    """Show a result file: write `html` if given (returns its path), else start the live viewer
    on 127.0.0.1 and print its URL (returns the URL; with `block`, serves until Ctrl-C)."""
    if html is not None:
        path = export_html(result_path, html, **options)
        if open_browser:
            import webbrowser

            webbrowser.open(Path(path).resolve().as_uri(), new=2)
        return str(path)
    require_viewer_packages()
    from .server import view_live

    return view_live(result_path, ViewOptions(**options), block=block, open_browser=open_browser)


def _numbers(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("expected at least one number")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The `view` subcommand's arguments."""
    parser.add_argument("result", help="a result file (.npz) written by `gbe-warp solve`")
    parser.add_argument("--html", metavar="FILE", help="write a self-contained HTML page instead of serving")
    parser.add_argument("--slice", metavar="VALUE[,VALUE...]", type=_numbers, action="append", dest="slices",
                        help="cut the level sets at these coordinates of the slice axes (the Dubins heading "
                             "in radians; axes 4.. of higher-dimensional grids); repeat for several slices "
                             "(default: 8 headings for Dubins, the middle node otherwise)")
    parser.add_argument("--levels", metavar="K[,K...]", type=_numbers,
                        help="levels of the sets drawn: {V <= k} (min_time: reached within k steps), "
                             "{V < k} for max (default: 0, the invariant set)")
    parser.add_argument("--no-values", action="store_true", help="do not draw level sets of V")
    parser.add_argument("--step-seconds", type=float, default=0.2, metavar="S",
                        help="animation time of one time step (default 0.2 s)")
    parser.add_argument("--png", metavar="FILE", help="also save a screenshot of the HTML page (needs Chromium)")
    parser.add_argument("--open", action="store_true", help="open the page in a web browser")


def run(args: argparse.Namespace) -> int:
    """The `view` subcommand: 0 on success; bad input raises `GbeError`."""
    options = dict(slices=tuple(args.slices) if args.slices else None, levels=args.levels,
                   values=not args.no_values, step_seconds=args.step_seconds)
    try:
        ViewOptions(**options)  # its checks, in the words of the options
    except ProblemError as exc:
        option = {"slices": "--slice", "levels": "--levels", "step_seconds": "--step-seconds"}[exc.key]
        raise GbeError(f"{option}: {exc.reason}") from None
    png = getattr(args, "png", None)
    for option, path in (("--html", args.html), ("--png", png)):
        if path is not None and Path(path).is_dir():  # before the drawing's seconds
            raise GbeError(f"{option} {path}: is a folder; expected a file name such as view.{option[2:]}")
    try:
        if png is not None:
            import tempfile

            from .export import screenshot

            with tempfile.TemporaryDirectory(prefix="gbe-view-") as tmp:
                page = export_html(args.result, args.html or Path(tmp, "view.html"), **options)
                screenshot(page, png)
                if args.html is not None:
                    print(f"wrote {page}")
            print(f"wrote {png}")
            return 0
        where = view(args.result, html=args.html, block=True, open_browser=args.open, **options)
    except OSError as exc:  # the page or the screenshot could not be written (a live view's own errors pass)
        if args.html is None and png is None:
            raise
        raise GbeError(f"{exc.filename or args.html or png}: cannot be written ({exc.strerror or exc})") from None
    if args.html is not None:
        print(f"wrote {where}")
    return 0
