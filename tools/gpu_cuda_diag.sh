#!/bin/bash
# Issue 11: the two tests/test_cuda.py failures of run 7 (BENCHMARKS.md), looked at apart: each case of the
# distributed-on-one-GPU test in a fresh process (does "unknown stream" need an earlier case in the same
# process?), and the layer lists' GPU-vs-CPU V error by t, the CPU with its stencil and with the layer cache.
# Run from the repository root with PYTHONPATH holding Warp and the checkout (tools/gpu_wave2.sh STEPS=cudadiag).
cd tests
for case in "False-dubins" "False-point_mass_moving" "False-ring" "True-dubins" "True-point_mass_moving" "True-ring"; do
  timeout 60 python3 -m pytest -o addopts="" -q -p no:cacheprovider test_cuda.py -k "test_a_distributed and $case" 2>&1 | tail -1 | sed "s|^|$case: |"
done
timeout 90 python3 - <<'PY'
import numpy as np, gbe_warp as gbe, gbe_warp.layer_lists as ll
from test_layer_lists import _moving_spheres
p = _moving_spheres()
plan = gbe.plan_step(p, "cuda:0")
g = gbe.solve(p, device="cuda:0", keep="values", plan=plan)
for way in ("stencil", "layers"):
    try:
        cp = gbe.plan_step(p, "cpu", input_blocks=plan.input_blocks, interpolation=way)
    except Exception as e:
        print(way, "no plan:", e); continue
    c = gbe.solve(p, device="cpu", keep="values", plan=cp)
    for t in range(p.horizon + 1):
        a, b = g.value(t), c.value(t)
        inf = np.isinf(a) != np.isinf(b)
        fin = np.isfinite(a) & np.isfinite(b)
        rel = np.abs(a[fin] - b[fin]) / np.maximum(1.0, np.abs(b[fin]))
        print(way, "t", t, "inf differs", int(inf.sum()), "max rel", float(rel.max()) if fin.any() else None,
              "over 2e-5", int((rel > 2e-5).sum()), "max abs", float(np.abs(a[fin]-b[fin]).max()) if fin.any() else None)
PY
