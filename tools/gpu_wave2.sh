#!/bin/bash
# Session 27's GPU calls, steps chosen by STEPS (default "tests threads"; each capped by its *_S):
#   compare  _baseline/ (a checkout, untracked) against this tree, tools/gpu_compare.py on COMPARE_ONLY
#   tests    issue 11's last item: the whole of tests/test_cuda.py (graphs, the automatic split), in 4
#            processes at once
#   cudadiag issue 11: does a ranks-as-threads solve leave the null stream current (tools/gpu_cuda_diag.sh)
#   threads  issue 16 item 4: CPU step threads on this machine's cores with --trace (where the time
#            goes) on the three paper workloads, and lscpu
#   ceiling  issue 16 item 4: N independent one-thread solves at once against one alone (the host's
#            own ceiling for N threads: all-core clocks, shared caches; tools/cpu_ceiling.py), then
#            the threaded solve on the same counts (tools/cpu_threads.py)
#   pool     issue 16 item 4: the launch pool against the thread pool before it (_pool_base/, a
#            checkout of e1f1ec0's gbe_warp and kernels, untracked), one thread and every core
#   poolcost issue 16 item 4: what the CPU launch pool itself costs a run of 64 pieces on 2 and on every
#            core's threads (tools/cpu_pool_overhead.py; POOL_BASE, a checkout, for the tree before)
#   cpubench issue 16 item 4: the engine against JAX and torch sparse CSR (the fastest CPU peers on 2
#            cores) on this machine's CPU cores, the paper workloads (T = 5; CPUBENCH_HORIZON=" " for
#            the scenes' own horizons; CPUBENCH_SOLVERS to choose)
#   ncu      issue 16 item 1: Nsight Compute on the step kernels (tools/gpu_profile.sh)
#   first    issue 16 item 5: `gbe-warp solve dubins --device cuda`, cold and warm, warm again with
#            the bytecode compiled (an installed Warp has it; the unpacked one does not)
#   ablation each choice of the plan off alone (CUDA graphs among them) on this card
#   options  threads per block and a register cap of the step kernels (tools/gpu_launch_options.py)
#   peers    issue 16 item 3: the paper workloads against every peer on this card
#   passes   issue 16 item 3: the 6-D 32⁶ × 27 sweep, the block passes against the corner blend
#   kerneltimes issue 16 item 3: where a step's time goes, kernel by kernel (Warp's CUDA activity timing),
#            the 6-D at 32⁶ and the point mass and Dubins (tools/gpu_kernel_times.py)
#   ncu6d    issue 16 item 3: Nsight Compute on the 6-D's block-pass kernels (20⁶, one step's launches)
#   ncusrc   issue 16 item 3: Nsight Compute's full set on one second-level pass and one minimising
#            launch of the 6-D (20⁶, the tree), compiled with line info: where their warps stall, by
#            SASS instruction and source line (the report and its source page as CSV)
#   ncustep  issue 16 item 1: Nsight Compute's full set on one Dubins step launch (NCUSTEP_WORKLOAD), with
#            line info: executed instructions and stalls by source line (the report and its source as CSV)
#   mempool  whether memory a solve freed counts as free for the next solve's memory plan (a
#            second 32⁶ solve in one process was refused on an H100: run 10)
#   sixdlab  issue 16 item 3: the 6-D's schedules and launch options side by side (tools/gpu_sixd_lab.py,
#            SIXDLAB_VARIANTS, default "default passes256x4"; SIXDLAB_POINTS, default 32)
#   cold6d   issue 16 item 3: the 6-D's first solve from process start with an empty kernel cache
#            (its cold wall), then its T = 10 sweep (median of 3)
#   lab      issue 16 item 2: the point mass's and Dubins' steps as bare kernels of other
#            structures, against the engine's step on the same V (tools/gpu_pm_lab.py, gpu_dubins_lab.py)
# Run from the repository root after unpacking Warp (../shared/device/README.md), with PYTHONPATH
# holding Warp and the checkout.
set -u
OUT=${OUT:-gpu-out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,clocks.max.sm,memory.total --format=csv | tee "$OUT/gpu.txt"

report_pages() {  # $1: the report's prefix in $OUT, $2: its kernels' names: source pages as CSV, the details' summary
  for src in sass cuda; do
    ncu -i "$OUT/$1_src.ncu-rep" --page source --csv --print-source $src > "$OUT/$1_source_$src.csv" 2>&1
    echo "$src: $(wc -l < "$OUT/$1_source_$src.csv") lines"; done
  ncu -i "$OUT/$1_src.ncu-rep" --page details > "$OUT/$1_details.txt" 2>&1
  grep -E "$2|Duration|Throughput|Registers Per|Achieved Occupancy|Issue Slots Busy|Executed Instructions  |Local" "$OUT/$1_details.txt"
}
for step in ${STEPS:-tests threads}; do
  echo "== $step $(date +%T)"
  case $step in
    compare) for root in _baseline .; do
               PYTHONPATH=${SITE:-/tmp/site}:$PWD/$root timeout ${COMPARE_S:-60} python3 tools/gpu_compare.py \
                   --label "$root" --repeats 5 --only ${COMPARE_ONLY:-point_mass_moving,point_mass} 2>&1 | grep '^{' \
                   | tee -a "$OUT/compare.jsonl"
             done ;;
    tests) # four processes at once (the GPU is shared; each its own kernel cache), one log each
           (cd tests && i=0 && for part in "test_graphs_and_the_automatic_split" "test_every_plan" "test_a_distributed or test_layer_lists" \
                                    "not (test_graphs_and or test_every_plan or test_a_distributed or test_layer_lists)"; do
              i=$((i + 1))
              WARP_CACHE_PATH=$(mktemp -d) timeout ${TESTS_S:-300} python3 -m pytest -o addopts="" -q \
                  -p no:cacheprovider -rA test_cuda.py -k "$part" > "$OUT/tests-$i.log" 2>&1 &
            done; wait)
           tail -n 25 "$OUT"/tests-*.log | tee "$OUT/tests.log" ;;
    cudadiag) timeout ${CUDADIAG_S:-240} bash tools/gpu_cuda_diag.sh 2>&1 | tee "$OUT/cudadiag.log" ;;
    ceiling) (timeout ${CEILING_S:-200} python3 tools/cpu_ceiling.py --horizon 5 --repeats 3 --only dubins,point_mass,point_mass_moving
              timeout ${THREADS_S:-150} python3 tools/cpu_threads.py --horizon 5 --repeats 3 \
                  --only dubins,point_mass,point_mass_moving) 2>&1 | grep '^{' | tee "$OUT/ceiling.jsonl" ;;
    threads) timeout ${THREADS_S:-150} python3 tools/cpu_threads.py --trace --horizon 5 --repeats 3 --pieces 1,2,8,16 \
               --only dubins,point_mass,point_mass_moving 2>&1 | tee "$OUT/threads.jsonl" ;;
    pool) for root in _pool_base .; do
            PYTHONPATH=${SITE:-/tmp/site}:$PWD/$root timeout ${POOL_S:-60} python3 tools/cpu_threads.py --trace \
                --horizon 5 --repeats 3 --counts "$(nproc)" --only dubins,point_mass 2>&1 | grep '^{"w' \
                | sed "s|^{|{\"tree\": \"$root\", |" | tee -a "$OUT/pool.jsonl"
          done ;;
    poolcost) for root in ${POOL_BASE:-} .; do
                PYTHONPATH=${SITE:-/tmp/site}:$PWD/$root timeout ${POOLCOST_S:-60} python3 tools/cpu_pool_overhead.py 2>&1 \
                    | grep '^{' | tee -a "$OUT/poolcost.jsonl"
              done ;;
    cpubench) JAX_PLATFORMS=cpu timeout ${CPUBENCH_S:-120} python3 tools/bench.py --device cpu --no-isolate \
               --workloads paper --solvers ${CPUBENCH_SOLVERS:-engine,jax_scan,torch_sparse} ${CPUBENCH_HORIZON:---horizon 5} --repeats 3 --budget-s 20 --format json \
               -o "$OUT/cpubench.json" 2>&1 | tail -30 | tee "$OUT/cpubench.log" ;;
    ncu) WORKLOADS=${NCU_WORKLOADS:-dubins point_mass} CAP_S=${NCU_S:-100} bash tools/gpu_profile.sh ;;
    first) for root in ${FIRST_ROOTS:-.}; do  # e.g. FIRST_ROOTS="_baseline ." (a checkout, untracked) for old vs new
             (echo "== tree $root"; env | grep ^PYTHON; PYTHONPATH=${SITE:-/tmp/site}:$PWD/$root timeout ${FIRST_S:-60} \
                python3 tools/readme_figures.py --device cuda --bytecode --phases) 2>&1 | tee -a "$OUT/first_solve.log"
           done ;;
    ablation) timeout ${ABLATION_S:-90} python3 tools/gpu_check.py --device cuda:0 --ablation --repeats 3 --skip-cpu \
               --only ${ABLATION_ONLY:-dubins,point_mass,point_mass_moving} 2>&1 | tee "$OUT/ablation.jsonl" ;;
    options) (cd tools && timeout ${OPTIONS_S:-150} python3 gpu_launch_options.py --repeats 5 \
               ${OPTIONS_VARIANTS:+--variants $OPTIONS_VARIANTS} ${OPTIONS_ONLY:+--only $OPTIONS_ONLY} 2>&1 \
               | tee "$OUT/options.jsonl") ;;
    peers) timeout ${PEERS_S:-280} python3 tools/bench.py --device cuda:0 --workloads paper --repeats 5 \
               --solvers ${PEER_SOLVERS:-engine,jax_scan,torch_compile,torch_sparse,torch_eager} \
               --budget-s 20 --case-timeout 60 --format markdown -o "$OUT/peers.md" 2>&1 | tail -30 \
               | tee "$OUT/peers.log" ;;
    lab) # PM_LAB_ONLY / DUBINS_LAB_ONLY: the labs' --only (e.g. "engine_stencil,passes_split" and "split5": the
         # engine's own plans run first in either)
         (cd tools && for lab in gpu_pm_lab gpu_dubins_lab; do
            only=$([ $lab = gpu_pm_lab ] && echo "${PM_LAB_ONLY:-}" || echo "${DUBINS_LAB_ONLY:-}")
            timeout ${LAB_S:-90} python3 $lab.py --device ${LAB_DEVICE:-cuda:0} ${only:+--only $only} 2>&1 \
                | sed "s|^{|{\"lab\": \"$lab\", |" | tee -a "$OUT/lab.jsonl"
          done) ;;
    kerneltimes) timeout ${KERNELTIMES_S:-150} python3 tools/gpu_kernel_times.py --points ${PASSES_POINTS:-32} 2>&1 \
               | tee "$OUT/kerneltimes.jsonl" ;;
    ncu6d) timeout ${NCU_S:-120} ncu --clock-control none --target-processes all --kernel-name regex:gbe_block \
             --launch-skip 0 --launch-count 6 --section SpeedOfLight --section Occupancy --section LaunchStats \
             --section WarpStateStats --section MemoryWorkloadAnalysis --section InstructionStats python3 -c "
import sys
sys.path.insert(0, 'tools')
import gbe_warp as gbe
from bench_passes import problem
p = problem(${NCU6D_POINTS:-20}, 1)
gbe.solve(p, device='cuda:0', keep='final', plan=gbe.plan_step(p, 'cuda:0', graph=False, pass_levels=False))
" > "$OUT/ncu_sixd.txt" 2>&1
           grep -E "gbe_block|Duration|Compute \(SM\) Throughput|Memory Throughput|DRAM Throughput|Registers Per|Achieved Occupancy|Issue Slots Busy|Warp Cycles Per Issued|Executed Instructions  " "$OUT/ncu_sixd.txt" ;;
    ncusrc) timeout ${NCU_S:-240} ncu --clock-control none --kernel-name regex:"gbe_block_(pass|minimise)" \
             --launch-skip 1 --launch-count 2 --set full --import-source yes -f -o "$OUT/sixd_src" python3 -c "
import sys
sys.path.insert(0, 'tools')
import warp as wp
wp.config.lineinfo = True
import gbe_warp as gbe
from bench_passes import problem
p = problem(${NCU6D_POINTS:-20}, 1)
gbe.solve(p, device='cuda:0', keep='final', plan=gbe.plan_step(p, 'cuda:0', graph=False, pass_levels=False))
" > "$OUT/ncusrc.log" 2>&1; tail -3 "$OUT/ncusrc.log"
           report_pages sixd gbe_block | head -60 ;;
    ncustep) # Nsight Compute's full set on one launch of a 3-D workload's step kernel (NCUSTEP_WORKLOAD,
             # default dubins), compiled with line info: executed instructions and stalls by source line
             timeout ${NCU_S:-200} ncu --clock-control none --kernel-name regex:gbe_step --launch-skip 4 --launch-count 1 \
               --set full --import-source yes -f -o "$OUT/step_src" python3 -c "
import sys
sys.path.insert(0, 'tools')
import warp as wp
wp.config.lineinfo = True
import gbe_warp as gbe
from benchmarks import WORKLOADS
problem = WORKLOADS['${NCUSTEP_WORKLOAD:-dubins}'].problem().with_horizon(6)
gbe.solve(problem, device='cuda:0', keep='final', plan=gbe.plan_step(problem, 'cuda:0', graph=False))
" > "$OUT/ncustep.log" 2>&1; tail -3 "$OUT/ncustep.log"
             report_pages step gbe_step | head -40 ;;
    mempool) timeout ${MEMPOOL_S:-120} python3 -c "
import gc, sys, json
sys.path.insert(0, 'tools')
import warp as wp
import gbe_warp as gbe
from gbe_warp.memory import available_bytes
from bench_passes import problem
wp.init()
d = wp.get_device('cuda:0')
row = {'mempool': wp.is_mempool_enabled(d), 'threshold': wp.get_mempool_release_threshold(d), 'free0': d.free_memory}
a = wp.empty((int(d.free_memory * 0.5) >> 30, 1 << 28), dtype=wp.float32, device=d)
row['allocated'] = d.free_memory
del a
row['deleted'] = d.free_memory
wp.synchronize_device(d)
row['synchronized'] = d.free_memory
p = problem(${MEMPOOL_POINTS:-30}, 1)
s = gbe.solve(p, device='cuda:0', keep='final')
row['solve_bytes'] = s.memory.device_bytes
del s
gc.collect()
row['after_solve'] = available_bytes('cuda:0')
wp.synchronize_device(d)
row['after_sync'] = available_bytes('cuda:0')
t = wp.get_mempool_release_threshold(d)
wp.set_mempool_release_threshold(d, 0)
wp.synchronize_device(d)
row['after_release'] = available_bytes('cuda:0')
wp.set_mempool_release_threshold(d, t)
print(json.dumps({k: (round(v / 2**30, 2) if isinstance(v, int) and v > 2**20 else v) for k, v in row.items()}))
" 2>&1 | tail -5 | tee "$OUT/mempool.json" ;;
    sixdlab) for v in ${SIXDLAB_VARIANTS:-default passes256x4}; do
               timeout ${SIXDLAB_S:-100} python3 tools/gpu_sixd_lab.py --variant $v --points ${SIXDLAB_POINTS:-32} 2>&1 \
                   | tail -1 | tee -a "$OUT/sixdlab.jsonl"
             done ;;
    cold6d) WARP_CACHE_PATH=$(mktemp -d) timeout ${COLD6D_S:-120} python3 tools/bench_passes.py --device cuda:0 \
               --points 32 --plans passes --horizon 10 --repeats 3 2>&1 | tail -2 | tee "$OUT/cold6d.jsonl" ;;
    passes) timeout ${PASSES_S:-150} python3 tools/bench_passes.py --device cuda:0 --points ${PASSES_POINTS:-32} \
               --horizon 10 --blend-horizon 1 --repeats 3 2>&1 | tee "$OUT/passes.jsonl" ;;
    *) echo "gpu_wave2: unknown step $step" >&2 ;;
  esac
done
