#!/bin/bash
# The 10^9-state problem's wall time: one solve in a fresh process (cold: Warp's kernel cache
# empty on a fresh machine, so compilation included), then a second solve in the same process
# (modules loaded: what a user's every later solve costs). Output: $OUT/six.log.
set -u
OUT=${OUT:-gpu-out}
mkdir -p "$OUT"
timeout ${CAP_S:-130} python3 - <<'PY' 2>&1 | tee "$OUT/six.log"
import time
started = time.perf_counter()
import numpy as np
import warp as wp
import sys
sys.path.insert(0, "tools")
import gbe_warp as gbe
from benchmarks import WORKLOADS
problem = WORKLOADS["double_integrator_6d"].problem()
for attempt in ("cold", "warm"):
    began = time.perf_counter()
    solution = gbe.solve(problem, device="cuda:0", keep="final")
    v0 = solution.value(0)
    now = time.perf_counter()
    wall = now - (started if attempt == "cold" else began)
    finite = np.isfinite(v0)
    device = wp.get_device("cuda:0")
    print(f"6-D {attempt}: {problem.grid.size:,} states x {problem.input_count} inputs, T={problem.horizon}: "
          f"wall {wall:.1f} s; timings {solution.timings}; V(.,0) finite on {finite.sum():,} nodes, below the "
          f"cap T on {(v0 < problem.horizon).sum():,}; plan: {solution.plan.describe()}; memory {solution.memory}; "
          f"device memory in use "
          f"{device.total_memory - device.free_memory:,} B of {device.total_memory:,}", flush=True)
    del solution, v0
PY
