#!/usr/bin/env python3
"""Cold compile seconds per state dimension (issue 13): for n = 1 … 8, a fresh process with an
empty Warp kernel cache solves a small n-D linear problem (min_time, one obstacle sphere, two
inputs) and reports the solve's `compile_s` — the step kernels and the terminal kernel of the
automatic plan on that device.

    python3 tools/compile_times.py [--device cpu] [--dims 1,2,3,4,5,6,7,8]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, sys, time
import numpy as np
import gbe_warp as gbe
from gbe_warp import dynamics as dyn, objectives as obj
n, device = int(sys.argv[1]), sys.argv[2]
m = min(n, 2)
A = np.eye(n) + 0.05 * np.ones((n, n))
B = np.zeros((n, m)); B[0, 0] = 0.3; B[n - 1, m - 1] = 0.3
grid = gbe.Grid([-1.0] * n, [1.0] * n, [4] * n, clamped=[True] * n)
problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1] * m, [1] * m, [3] * m), dynamics=dyn.linear(A, B),
                      objective=obj.min_time(), horizon=2, target=gbe.Region(boxes=(gbe.Box([0.5], [1.5]),)),
                      obstacles=gbe.Region(spheres=(gbe.Sphere([0.0, 0.0][:n], 0.3),)))
started = time.perf_counter()
solution = gbe.solve(problem, device=device, keep="final")
print(json.dumps({"n": n, "compile_s": round(solution.timings["compile_s"], 2),
                  "solve_wall_s": round(time.perf_counter() - started, 2), "plan": solution.plan.describe()}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--dims", default="1,2,3,4,5,6,7,8")
    args = ap.parse_args()
    for n in (int(d) for d in args.dims.split(",")):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, WARP_CACHE_PATH=cache)
            out = subprocess.run([sys.executable, "-c", CHILD, str(n), args.device], env=env, capture_output=True,
                                 text=True, check=False)
            line = [s for s in out.stdout.splitlines() if s.startswith("{")]
            print(line[-1] if line else json.dumps({"n": n, "error": out.stderr.strip().splitlines()[-1:]}),
                  flush=True)


if __name__ == "__main__":
    main()
