#!/bin/bash
# Every GPU measurement issue 5 needs, in priority order, in one call of the `device` tool
# (at most 600 s). Run from the repository root after unpacking Warp (../shared/device/README.md):
#
#     mkdir -p /tmp/site; test -d /tmp/site/warp || (cat /tmp/wparts/part0 .devwarp/part1 | xz -d |
#         tar -x -C /tmp/site) || exit 1; export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1;
#     bash tools/gpu_session.sh
#
# Each step has its own time cap, so a slow peer cannot starve the steps after it; results
# land in $OUT (at most 8 files come back from the device tool): paste each table into
# BENCHMARKS.md as one run. tools/gpu_profile.sh (ncu) is a separate call.
set -u
OUT=${OUT:-gpu-out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.max.sm,memory.total --format=csv | tee "$OUT/gpu.txt"
# 1. the paper workloads against every peer (the issue's main table)
timeout 215 python3 tools/bench.py --device cuda:0 --workloads paper --repeats 5 --budget-s 5 \
    --case-timeout 35 --deadline-s 200 -o /tmp/paper.json 2>&1 | tee "$OUT/paper.md"
# 2. what each optimisation of the step plan is worth on this card
timeout 50 python3 tools/gpu_check.py --device cuda:0 --ablation --repeats 3 --skip-cpu \
    --only dubins,point_mass 2>&1 | tee "$OUT/ablation.jsonl"
# 3. scale: large Dubins against the peers
timeout 65 python3 tools/bench.py --device cuda:0 --workloads dubins_large --repeats 5 --budget-s 4 \
    --case-timeout 20 --deadline-s 55 -o /tmp/large.json 2>&1 | tee "$OUT/large.md"
# 4. the 10^9-state problem: wall time of one solve in a fresh process (compilation included)
timeout 80 python3 - <<'PY' 2>&1 | tee "$OUT/six.log"
import time
started = time.perf_counter()
import numpy as np
import warp as wp
import sys
sys.path.insert(0, "tools")
import gbe_warp as gbe
from benchmarks import WORKLOADS
problem = WORKLOADS["double_integrator_6d"].problem()
solution = gbe.solve(problem, device="cuda:0", keep="final")
v0 = solution.value(0)
wall = time.perf_counter() - started
finite = np.isfinite(v0)
print(f"6-D {problem.grid.size:,} states x {problem.input_count} inputs, T={problem.horizon}: wall {wall:.1f} s "
      f"(import + compile + allocate + sweep + copy of V(.,0)); timings {solution.timings}; "
      f"V(.,0) finite on {finite.sum():,} nodes, below the cap T on {(v0 < problem.horizon).sum():,}; "
      f"plan: {solution.plan.describe()}; memory {solution.memory}; device memory in use {wp.get_device('cuda:0').total_memory - wp.get_device('cuda:0').free_memory:,} B")
PY
# 5. the solver tests on CUDA (what time is left)
(cd tests && GBE_TEST_DEVICE=cuda:0 timeout 60 python3 -m pytest -o addopts="" -p no:cacheprovider -q -p no:warnings \
    test_solver.py 2>&1 | tail -15) > "$OUT/tests.log"; cat "$OUT/tests.log"
