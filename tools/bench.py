#!/usr/bin/env python3
"""Run the gbe-warp benchmark harness from a source checkout — the same as `gbe-warp bench`.

    python3 tools/bench.py --smoke                       # CPU smoke: every peer against the engine
    python3 tools/bench.py --device cuda:0 --workloads paper --format json -o bench.json

Works without installing the package (the checkout's root goes on sys.path) and needs only
numpy and warp besides the peers' own frameworks (torch, jax)."""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gbe_warp import bench  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tools/bench.py", description=bench.__doc__.splitlines()[0])
    bench.add_arguments(parser)
    return bench.run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
