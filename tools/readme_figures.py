#!/usr/bin/env python3
"""The figures the README quotes for a CPU machine, measured here: `gbe-warp solve dubins` end to
end in a fresh process, cold (an empty Warp kernel cache: the first run compiles) and warm, with
its compile and sweep seconds (from the result file's meta), on every core and on one thread.

    python3 tools/readme_figures.py [--scene dubins] [--device cpu] [--repeats 5] [--bytecode] [--phases]

Prints one JSON line per kind of run (the median of `--repeats` runs, each cold one with its own
empty kernel cache, and every run's wall) and a summary to paste into README.md ("The two
commands"). Every process runs in a scratch folder, so the gbe_warp it imports is the one on
PYTHONPATH (or installed), never a checkout's in the current folder: `python -m` puts the current
folder first on sys.path.
`--phases` adds where a warm run's wall goes: fresh processes that only start Python, import
gbe_warp, and import and initialise Warp on the device (median of 3 each), and the warm solve's
hottest calls under cProfile (cumulative, then own time).

A pip-installed Warp comes with its modules' bytecode compiled; a checkout run with
PYTHONDONTWRITEBYTECODE set (this machine and the GPU machine's sandbox, where Warp is unpacked
without bytecode) compiles Warp's 100-odd modules on every start: about 0.3 s more a run here.
Each row says whether bytecode was there (`bytecode`); `--bytecode` compiles it first (`compileall`
of warp, gbe_warp and kernels), so that every row is the figure an installed user sees."""

import argparse
import compileall
import importlib.util
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def solve(scene: str, device: str, cache: str, threads: int | None, out: Path) -> dict:
    env = dict(os.environ, WARP_CACHE_PATH=cache)
    if threads is not None:
        env["GBE_THREADS"] = str(threads)
    started = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "gbe_warp", "solve", scene, "--device", device, "-o", str(out),
                           "-q"], env=env, capture_output=True, text=True, check=False, cwd=out.parent)
    wall = time.perf_counter() - started
    if proc.returncode != 0:
        raise SystemExit(f"readme_figures: solve failed: {proc.stderr.strip()[-300:]}")
    with np.load(out, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
    t = meta["timings"]
    return {"wall_s": round(wall, 2), "compile_s": round(t["compile_s"], 2), "sweep_s": round(t["sweep_s"], 2),
            "threads": t.get("threads", 1)}


PACKAGES = ("warp", "gbe_warp", "gbe_warp.kernels")


def bytecode_state() -> dict:
    """Per package: whether its __init__'s bytecode is cached, and whether Python writes any."""
    state = {"writes_bytecode": not sys.dont_write_bytecode and not os.environ.get("PYTHONDONTWRITEBYTECODE")}
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        cached = spec is not None and spec.cached is not None and Path(spec.cached).exists()
        state[name] = bool(cached)
    return state


def compile_bytecode() -> None:
    """What `pip install` does for a package's modules: their bytecode, compiled once."""
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            for folder in spec.submodule_search_locations:
                compileall.compile_dir(folder, quiet=1, workers=0)


def phases(scene: str, device: str, cache: str, tmp: Path) -> None:
    """The warm run's wall, piece by piece (one JSON line each), then its cProfile top 25."""
    env = dict(os.environ, WARP_CACHE_PATH=cache)
    steps = {"python": "pass", "import gbe_warp": "import gbe_warp",
             "import and init warp": f"import warp; warp.init(); warp.get_device({device!r})",
             "and the device's context": f"import warp; warp.init(); d = warp.get_device({device!r}); d.is_cuda and d.context"}
    for label, code in steps.items():
        walls = []
        for _ in range(3):
            started = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, check=True, cwd=tmp)
            walls.append(time.perf_counter() - started)
        print(json.dumps({"phase": label, "wall_s": round(sorted(walls)[1], 3)}), flush=True)
    stats = tmp / "solve.prof"
    subprocess.run([sys.executable, "-m", "cProfile", "-o", str(stats), "-m", "gbe_warp", "solve", scene,
                    "--device", device, "-o", str(tmp / "out.npz"), "-q"], env=env, capture_output=True, check=True,
                   cwd=tmp)
    import pstats

    pstats.Stats(str(stats)).sort_stats("cumulative").print_stats(60)
    pstats.Stats(str(stats)).sort_stats("tottime").print_stats(25)


def median_row(label: str, args, runs: list[dict]) -> dict:
    """One kind of run: the median run by wall (its compile and sweep seconds) and every run's wall."""
    ordered = sorted(runs, key=lambda r: r["wall_s"])
    mid = ordered[len(ordered) // 2]
    return {"run": label, "scene": args.scene, "device": args.device, "cpus": os.cpu_count(), **mid,
            "wall_s": round(statistics.median(r["wall_s"] for r in runs), 2),
            "walls_s": [r["wall_s"] for r in runs], "bytecode": bytecode_state()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="dubins")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--repeats", type=int, default=5, help="runs of each kind; the row gives their median")
    ap.add_argument("--phases", action="store_true", help="also time the warm run's phases (see the docstring)")
    ap.add_argument("--bytecode", action="store_true",
                    help="first compile the packages' bytecode, as pip install does (see the docstring)")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error("--repeats must be at least 1")
    if args.bytecode:
        compile_bytecode()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        out = tmp / "out.npz"
        cold = [solve(args.scene, args.device, str(tmp / f"cold-cache-{i}"), None, out) for i in range(args.repeats)]
        cache = str(tmp / "cold-cache-0")  # compiled by the first cold run
        for label, runs in (("cold", cold),
                            ("warm", [solve(args.scene, args.device, cache, None, out) for _ in range(args.repeats)]),
                            ("warm, one thread", [solve(args.scene, args.device, cache, 1, out)
                                                  for _ in range(args.repeats)])):
            rows.append(median_row(label, args, runs))
            print(json.dumps(rows[-1]), flush=True)
        if args.phases:
            phases(args.scene, args.device, cache, tmp)
    cold, warm, one = rows
    print(f"\n{args.scene} on {args.device} ({os.cpu_count()} CPUs, median of {args.repeats}): first run "
          f"{cold['wall_s']:.1f} s end to end ({cold['compile_s']:.1f} s compiling, {cold['sweep_s']:.2f} s solving); "
          f"later runs {warm['wall_s']:.2f} s ({warm['sweep_s']:.2f} s solving on {warm['threads']} threads, "
          f"{one['sweep_s']:.2f} s on one)")


if __name__ == "__main__":
    main()
