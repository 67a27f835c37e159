#!/bin/bash
# Issue 18 on several GPUs of one host (the device tool's nvidia-h100-x2/x4/x8 kinds), one call:
# strong scaling of the 6-D 32⁶ double integrator and the 128³ Dubins car on 1, 2, 4, 8 ranks (one
# GPU each, halo through host buffers; with R >= 2 each with the exchange overlapped and not, in
# turns), weak scaling of the 6-D grid (6·R layers on axis 0), and on 4 and 8 GPUs the 7-D 25⁷ =
# 6.1e9-state map (beyond 2³¹ nodes: its result stays on the slabs).
# Before the call: the MPI wheels in .devmpi/ (ignored; pip download mpich mpi4py), carried
# with Warp (../shared/device/README.md). On the machine, after unpacking Warp into /tmp/site:
#   SITE=/tmp/site bash tools/gpu_mpi.sh
set -u
OUT=${OUT:-gpu-out}
SITE=${SITE:-/tmp/site}
mkdir -p "$OUT"
python3 -m pip install -q --no-index --target "$SITE" .devmpi/*.whl || { echo "gpu_mpi: no MPI wheels" >&2; exit 2; }
export PATH=$SITE/bin:$PATH PYTHONPATH=$SITE:$PWD GBE_MPI_TIMEOUT_S=300
GPUS=$(nvidia-smi -L | wc -l)
nvidia-smi --query-gpu=name,memory.total --format=csv | tee "$OUT/gpus.txt"
for R in 1 2 4 8; do
  [ "$R" -le "$GPUS" ] || break
  OVERLAP=on; [ "$R" -ge 2 ] && OVERLAP=both
  timeout ${STRONG_S:-150} mpiexec -n $R python3 tools/mpi_scaling.py --device auto --workload double_integrator_6d \
      --horizon 3 --repeats 1 --no-check --overlap $OVERLAP 2>&1 | grep '^{' | tee -a "$OUT/strong.jsonl"
  timeout ${STRONG_S:-150} mpiexec -n $R python3 tools/mpi_scaling.py --device auto --workload dubins_large \
      --horizon 50 --repeats 3 --overlap $OVERLAP 2>&1 | grep '^{' | tee -a "$OUT/strong.jsonl"
  timeout ${WEAK_S:-150} mpiexec -n $R python3 tools/mpi_scaling.py --device auto --workload double_integrator_6d \
      --horizon 3 --repeats 1 --no-check --weak 6 2>&1 | grep '^{' | tee -a "$OUT/weak.jsonl"
  if [ "$R" -ge 4 ]; then
    timeout ${SEVEN_S:-200} mpiexec -n $R python3 tools/mpi_scaling.py --device auto --workload linear_7d --points 25 \
        --horizon 3 --repeats 1 --no-check 2>&1 | grep '^{' | tee -a "$OUT/seven.jsonl"
  fi
done
