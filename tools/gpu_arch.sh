#!/bin/bash
# Issue 11 on the GPU, one call of the `device` tool: the step-plan refactor against the kernel
# before it (a checkout of the previous commit in _baseline/, untracked), on identical problems,
# then the CUDA-only tests (graphs, the automatic split) and the ablation of the new plan; then
# issue 13's 7-D ≥ 10⁹-state solve, issue 16's CPU threads and the engine against JAX on the same
# CPU cores, issue 14's Air3D game at 101³ and 201³ and issue 15's mesh scene (steps 4–8, each
# capped by its *_S), and issue 16's first solve on the GPU, cold and warm (step 9, FIRST_S).
# Before the call, here: mkdir _baseline && git archive 3996ba8 | tar -x -C _baseline (untracked,
# not ignored, so it travels with the working tree; never commit it). AFTER_ROOT=_issue11 times
# another checkout as "after" (e.g. git archive bcd2627, issue 11's last commit, before issue 13). Then, on the GPU machine,
# from the repository root after unpacking Warp (../shared/device/README.md): bash tools/gpu_arch.sh
set -u
test -d _baseline/gbe_warp || { echo "gpu_arch: no _baseline/ checkout (see the header)" >&2; exit 2; }
OUT=${OUT:-gpu-out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.max.sm,memory.total --format=csv | tee "$OUT/gpu.txt"
SITE=${SITE:-/tmp/site}
# 1. before / after (LABELS="before after before2" adds a drift check), same problems and processes
for label in ${LABELS:-before after}; do
  root=${AFTER_ROOT:-$PWD}; [[ $label == before* ]] && root=$PWD/_baseline
  PYTHONPATH=$SITE:$root timeout ${COMPARE_S:-120} python3 tools/gpu_compare.py --label "$label" --repeats 5 \
      --variants axis_passes 2>&1 | grep '^{' | tee -a "$OUT/compare.jsonl"
done
# 2. the CUDA-only tests
(cd tests && PYTHONPATH=$SITE:$PWD/.. timeout ${TESTS_S:-100} python3 -m pytest -o addopts="" -q -p no:cacheprovider test_cuda.py 2>&1 | tail -15) \
    | tee "$OUT/tests.log"
# 3. each optimisation of the new plan off alone
PYTHONPATH=$SITE:$PWD timeout ${ABLATION_S:-90} python3 tools/gpu_check.py --device cuda:0 --ablation --repeats 3 --skip-cpu \
    --only dubins,point_mass,point_mass_moving 2>&1 | tee "$OUT/ablation.jsonl"
# 4. issue 13: a 7-D problem with 1.28e9 states, wall (fresh process) and sweep
PYTHONPATH=$SITE:$PWD timeout ${HIGHDIM_S:-150} python3 tools/gpu_highdim.py --device cuda:0 2>&1 | tee "$OUT/highdim.log"
# 5. issue 16, item 4: CPU step threads on this machine's cores (Dubins, point mass; T = 5)
PYTHONPATH=$SITE:$PWD timeout ${THREADS_S:-120} python3 tools/cpu_threads.py --horizon 5 --repeats 3 2>&1 | tee "$OUT/threads.jsonl"
# 6. issue 16, item 4: the engine against JAX on the same CPU cores (Warp CPU backend, XLA CPU)
PYTHONPATH=$SITE:$PWD JAX_PLATFORMS=cpu timeout ${CPUBENCH_S:-120} python3 tools/bench.py --device cpu --no-isolate \
    --workloads dubins,point_mass --solvers engine,jax_scan --horizon 5 --repeats 3 --budget-s 20 --format json \
    -o "$OUT/cpubench.json" 2>&1 | tail -30 | tee "$OUT/cpubench.log"
# 7. issue 14: Air3D with its worst-case pursuer at 101³ and 201³ (T = 40)
PYTHONPATH=$SITE:$PWD timeout ${AIR3D_S:-120} python3 tools/bench_air3d.py --device cuda:0 --points 101,201 2>&1 \
    | tee "$OUT/air3d.jsonl"
# 8. issue 15: the warehouse mesh scene's sweep next to the same scene as boxes and discs
PYTHONPATH=$SITE:$PWD timeout ${MESHES_S:-60} python3 tools/bench_meshes.py --device cuda:0 --points 81,65,25 2>&1 \
    | tee "$OUT/meshes.jsonl"
# 9. issue 16, item 5: `gbe-warp solve dubins --device cuda` end to end, cold (empty kernel cache) and warm
PYTHONPATH=$SITE:$PWD timeout ${FIRST_S:-60} python3 tools/readme_figures.py --device cuda 2>&1 | tee "$OUT/first_solve.log"
