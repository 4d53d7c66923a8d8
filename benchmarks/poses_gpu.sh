#!/usr/bin/env bash
# The engines' table of grasps you bring (benchmarks/poses_table.py) on a bare GPU host, the
# second of two back-to-back calls (benchmarks/gpu_host.sh's staging):
#   call 1, carry .warp1 and the grasp data:  benchmarks/gpu_host.sh stage .warp1; cp -r DATA /tmp/gpu_data
#   call 2, carry .warp2 .whl:                bash benchmarks/poses_gpu.sh
# GRASPS, HAND, ROOT: the grasp files, the hand MJCF, the object root (defaults: DexGraspBench's
# example_shadow layout under /tmp/gpu_data). Rows go to $OUT/poses/<row>.json as measured.
set -euo pipefail
cd "$(dirname "$0")/.."
B=benchmarks/gpu_host.sh
D=${ROOT:-/tmp/gpu_data}
$B install
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader || true
$B run benchmarks/poses_table.py "${GRASPS:-$D/output/example_shadow/graspdata}" \
  --hand "${HAND:-$D/assets/hand/shadow/right_hand.xml}" --object-root "$D" \
  --impls c warp --agree-seeds "${AGREE_SEEDS:-1}" --seeds ${SEEDS:-50} \
  --batch-size "${BATCH:-8192}" --out "${OUT:-/tmp/out}/poses" 2>&1 | grep -v "^Module \|^Warp \|^$"
