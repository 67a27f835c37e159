#!/bin/bash
# Issue 11: run 7's "unknown stream" after ranks ran as threads on one GPU (run 8: each case passes in
# a fresh process). Does a ranks-as-threads solve leave the null stream current (Warp's array.numpy()
# swaps it in, unguarded across threads)? The harness' restore is switched off to see.
# Run from the repository root with PYTHONPATH holding Warp and the checkout (tools/gpu_wave2.sh STEPS=cudadiag).
cd tests
timeout 90 python3 - <<'PY'
import warp as wp, gbe_warp as gbe, _thread_comm as tc
from _distributed_cases import CASES
tc._device_streams = lambda: []  # the harness' restore off: what do the ranks leave?
device = wp.get_device("cuda:0")
problem = CASES["dubins"]()
plan = gbe.plan_step(problem, "cuda:0", input_blocks=1)
gbe.solve(problem, device="cuda:0", plan=plan)
print("before ranks: current stream", device.stream.cuda_stream, "null:", device.stream is device.null_stream)
for i in range(4):
    tc.run_ranks(2, lambda comm: gbe.solve(problem, device="cuda:0", comm=comm, plan=plan, keep="values"))
    print("after ranks", i, ": current stream", device.stream.cuda_stream, "null:", device.stream is device.null_stream)
PY
