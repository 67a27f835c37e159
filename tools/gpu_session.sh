#!/bin/bash
# Every GPU measurement issue 5 needs, in priority order, in one call of the `device` tool
# (at most 600 s). Run from the repository root after unpacking Warp (../shared/device/README.md):
#
#     mkdir -p /tmp/site; test -d /tmp/site/warp || (cat /tmp/wparts/part0 .devwarp/part1 | xz -d |
#         tar -x -C /tmp/site) || exit 1; export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1;
#     bash tools/gpu_session.sh
#
# Each step has its own time cap, so a slow peer cannot starve the steps after it; results
# land in $OUT (markdown + JSON): paste each table into BENCHMARKS.md as one run.
set -u
OUT=${OUT:-gpu-out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.max.sm,memory.total --format=csv | tee "$OUT/gpu.txt"
# 1. the paper workloads against every peer (the main table)
timeout 170 python3 tools/bench.py --device cuda:0 --workloads paper --repeats 5 --budget-s 6 \
    --case-timeout 55 --deadline-s 140 -o "$OUT/paper.json" 2>&1 | tee "$OUT/paper.md"
# 2. what each optimisation is worth on this card, and register caps
timeout 80 python3 tools/gpu_check.py --device cuda:0 --ablation --repeats 3 --skip-cpu \
    --only dubins,point_mass,point_mass_moving 2>&1 | tee "$OUT/ablation.jsonl"
# 3. scale: large Dubins against the peers, then the 10^9-state problem (peers: memory estimates)
timeout 90 python3 tools/bench.py --device cuda:0 --workloads dubins_large --repeats 5 --budget-s 5 \
    --case-timeout 35 --deadline-s 60 -o "$OUT/large.json" 2>&1 | tee "$OUT/large.md"
timeout 80 python3 tools/bench.py --device cuda:0 --workloads double_integrator_6d \
    --solvers engine,torch_eager,torch_compile,torch_sparse --repeats 1 --case-timeout 75 \
    -o "$OUT/six.json" 2>&1 | tee "$OUT/six.md"
# 4. correctness on CUDA: the solver tests, and CPU vs GPU agreement (what time is left)
(cd tests && GBE_TEST_DEVICE=cuda:0 timeout 90 python3 -m pytest -p no:cacheprovider -q -x test_solver.py \
    2>&1 | tail -6) | tee "$OUT/tests.log"
timeout 80 python3 tools/gpu_check.py --device cuda:0 --repeats 3 2>&1 | tee "$OUT/agreement.jsonl"
