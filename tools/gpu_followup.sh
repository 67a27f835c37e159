#!/bin/bash
# A second GPU call after tools/gpu_session.sh: what its deadlines left out, in priority order.
# Run from the repository root after unpacking Warp (see tools/gpu_session.sh). Results in $OUT
# (8 files at most come back from the device tool).
set -u
OUT=${OUT:-gpu-out}
mkdir -p "$OUT"
# 1. the moving point mass against every peer (its own table: one run)
timeout 130 python3 tools/bench.py --device cuda:0 --workloads point_mass_moving --repeats 5 --budget-s 6 \
    --case-timeout 50 --deadline-s 120 -o /tmp/moving.json 2>&1 | tee "$OUT/moving.md"
# 2. the 10^9-state problem: wall time of one solve in a fresh process (compilation included)
timeout 100 python3 - <<'PY' 2>&1 | tee "$OUT/six_wall.log"
import time
started = time.perf_counter()
import numpy as np
import gbe_warp as gbe
from gbe_warp.bench import WORKLOADS
problem = WORKLOADS["double_integrator_6d"].problem()
solution = gbe.solve(problem, device="cuda:0", keep="final")
v0 = solution.value(0)
wall = time.perf_counter() - started
finite = np.isfinite(v0)
print(f"6-D {problem.grid.size:,} states x {problem.input_count} inputs, T={problem.horizon}: wall {wall:.1f} s "
      f"(import + compile + allocate + sweep + copy of V(.,0)); timings {solution.timings}; "
      f"V(.,0) finite on {finite.sum():,} nodes, min {v0[finite].min():.4g}, max {v0[finite].max():.4g}; "
      f"plan {solution.plan}")
PY
# 3. the opt-in one-axis-at-a-time step (and the rest of the ablation) on the point mass
timeout 60 python3 tools/gpu_check.py --device cuda:0 --ablation --repeats 3 --skip-cpu --only point_mass \
    2>&1 | tee "$OUT/ablation2.jsonl"
# 4. the solver tests on CUDA
(cd tests && GBE_TEST_DEVICE=cuda:0 timeout 90 python3 -m pytest -p no:cacheprovider -q -p no:warnings \
    test_solver.py 2>&1 | tail -15) > "$OUT/tests.log"; cat "$OUT/tests.log"
# 5. Nsight Compute on the Dubins and point-mass steps
WORKLOADS="dubins point_mass" CAP_S=60 bash tools/gpu_profile.sh
# 6. the 6-D peers (memory estimates or timeouts; the engine's row is step 2)
timeout 80 python3 tools/bench.py --device cuda:0 --workloads double_integrator_6d \
    --solvers torch_eager,torch_compile,torch_sparse,jax_scan --repeats 1 --case-timeout 18 \
    -o /tmp/six.json 2>&1 | tee "$OUT/six.md"
