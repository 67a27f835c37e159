"""Reproduce the numerical results of Jones & Peet with gbe-warp and write docs/paper/REPORT.md.

    python tools/reproduce_paper.py            # the paper's sizes (minutes on CPU)
    python tools/reproduce_paper.py --quick    # CI-sized
    python tools/reproduce_paper.py --device cuda --out docs/paper

Parts: sqrt (§5), dubins (§6.2), point_mass (§6.3), invariant_set (§7.1), lemma (§4).
Figures need matplotlib (`pip install 'gbe-warp[paper]'`); without it the report is written
with the numbers only and says so."""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import sys
import time
from pathlib import Path

_TOOLS = Path(__file__).resolve().parent
if str(_TOOLS) not in sys.path:
    sys.path.insert(0, str(_TOOLS))

PARTS = ("sqrt", "dubins", "point_mass", "invariant_set", "lemma")
_BULKY = {"invariant_set": ("fields", "reference_value")}


def _clean(obj):
    """JSON-safe copy: tuples to lists, non-finite floats to strings, NumPy scalars to Python."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return "inf" if obj > 0 else ("-inf" if obj < 0 else "nan")
    return obj


def _parser(prog: str = "tools/reproduce_paper.py") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="CI-sized grids, inputs and timing ranges")
    p.add_argument("--out", default="paper-report",
                   help="output folder for REPORT.md, figures, results.json (default ./paper-report; the "
                        "checkout's copy is docs/paper)")
    p.add_argument("--device", default="auto", help="auto (default) | cpu | cuda | cuda:N")
    p.add_argument("--only", nargs="+", choices=PARTS, help="run only these parts")
    p.add_argument("--no-figures", action="store_true", help="skip the matplotlib figures")
    return p


def main(argv: list[str] | None = None, prog: str = "tools/reproduce_paper.py") -> int:
    args = _parser(prog).parse_args(argv)
    os.environ.setdefault("WARP_CACHE_PATH", os.path.join(os.path.expanduser("~"), ".cache", "warp"))
    import warp as wp

    wp.config.quiet = True
    import gbe_warp as gbe
    from gbe_warp.errors import GbeError

    from paper import dubins, figures, invariant_set, lemma, point_mass, report, sqrt_problem

    try:
        device = gbe._warp.resolve_device(args.device)
    except GbeError as exc:
        print(f"reproduce_paper: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:  # before minutes of solving: a folder we can write in
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".reproduce-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        print(f"{prog}: --out {out}: cannot be a folder to write in ({exc.strerror or exc})", file=sys.stderr)
        return 2
    parts = args.only or PARTS
    runners = {"sqrt": sqrt_problem.run, "dubins": dubins.run, "point_mass": point_mass.run,
               "invariant_set": invariant_set.run, "lemma": lemma.run}
    log = lambda msg: print(msg, flush=True)  # noqa: E731
    results, part_s = {}, {}
    started = time.perf_counter()
    for name in PARTS:
        if name not in parts:
            continue
        log(f"[{name}]")
        t0 = time.perf_counter()
        results[name] = runners[name](args.quick, device, log=log)
        part_s[name] = time.perf_counter() - t0

    drawn = {"files": []}
    reason = "--no-figures" if args.no_figures else figures.available()
    if reason:
        drawn["skipped"] = reason
        log(f"figures skipped: {reason}")
    else:
        log("[figures]")
        draw = {"sqrt": [figures.sqrt_timing], "dubins": [figures.dubins],
                "point_mass": [figures.point_mass, figures.point_mass_moving],
                "invariant_set": [figures.invariant_set], "lemma": [figures.lemma]}
        for name, fns in draw.items():
            if name in results:
                for fn in fns:
                    drawn["files"] += fn(results[name], out)
    meta = {
        "quick": args.quick, "device": device, "gbe_version": gbe.__version__, "warp_version": wp.config.version,
        "date": datetime.date.today().isoformat(), "total_s": time.perf_counter() - started, "part_s": part_s,
    }
    slim = {k: {kk: vv for kk, vv in v.items() if kk not in _BULKY.get(k, ())} for k, v in results.items()}
    try:
        (out / "REPORT.md").write_text(report.render(results, drawn, meta), encoding="utf-8")
        (out / "results.json").write_text(json.dumps(_clean({"meta": meta, "results": slim}), indent=1),
                                          encoding="utf-8")
    except OSError as exc:
        print(f"{prog}: --out {out}: the report cannot be written ({exc.strerror or exc})", file=sys.stderr)
        return 2
    log(f"wrote {out / 'REPORT.md'} ({len(drawn['files'])} figures) in {meta['total_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
