#!/usr/bin/env python3
"""Run the gbe-warp benchmark harness (tools/benchmarks) from a source checkout; `gbe-warp bench`
runs the same.

    python3 tools/bench.py --smoke                       # CPU smoke: every peer against the engine
    python3 tools/bench.py --device cuda:0 --workloads paper --format json -o bench.json

Works without installing the package (the checkout's root goes on sys.path) and needs only
numpy and warp besides the peers' own frameworks (torch, jax)."""

import sys
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
for folder in (TOOLS.parent, TOOLS):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

from benchmarks.cli import DESCRIPTION, add_arguments, main, run  # noqa: E402,F401 - what `gbe-warp bench` calls

if __name__ == "__main__":
    sys.exit(main())
