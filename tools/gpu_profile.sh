#!/bin/bash
# Nsight Compute on the engine's step kernels (two consecutive launches: the split kernel's partial and combine passes), for a second
# `device` call after tools/gpu_session.sh. Run from the repository root after unpacking Warp:
#
#     export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1; bash tools/gpu_profile.sh
#
# NCU_KERNELS (a regex, default gbe_step), NCU_SKIP and NCU_COUNT choose the launches (the point
# masses' block passes: NCU_KERNELS="gbe_block_(pass|pack|partial|combine|minimise)" NCU_COUNT=4).
# Writes $OUT/ncu_<workload>.txt: speed of light, occupancy, launch statistics, warp stalls and
# instruction mix — what the roofline analysis in BENCHMARKS.md needs from the card itself.
set -u
OUT=${OUT:-gpu-out}
mkdir -p "$OUT"
SECTIONS="--section SpeedOfLight --section Occupancy --section LaunchStats --section WarpStateStats \
 --section SchedulerStats --section ComputeWorkloadAnalysis --section MemoryWorkloadAnalysis --section InstructionStats"
for workload in ${WORKLOADS:-dubins point_mass}; do
    timeout ${CAP_S:-120} ncu --clock-control none --target-processes all --kernel-name regex:${NCU_KERNELS:-gbe_step} \
        --launch-skip ${NCU_SKIP:-4} --launch-count ${NCU_COUNT:-2} \
        $SECTIONS python3 -c "
import sys
sys.path.insert(0, 'tools')
import gbe_warp as gbe
from benchmarks import WORKLOADS
problem = WORKLOADS['$workload'].problem().with_horizon(6)
gbe.solve(problem, device='cuda:0', keep='final', plan=gbe.plan_step(problem, 'cuda:0', graph=False))
" > "$OUT/ncu_$workload.txt" 2>&1
    grep -E "  gbe_|  [a-z_]*__locals__gbe_|Duration|Compute \(SM\) Throughput|Memory Throughput|Registers Per|Achieved Occupancy|Theoretical Occupancy|Executed Ipc|Issue Slots Busy|Warp Cycles Per Issued|Executed Instructions  " "$OUT/ncu_$workload.txt"
done
