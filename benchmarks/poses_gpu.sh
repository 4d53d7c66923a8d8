#!/usr/bin/env bash
# The engines' table of grasps you bring (benchmarks/poses_table.py) on a bare GPU host, in
# back-to-back device calls (benchmarks/gpu_host.sh's staging; the machine stays warm between):
#   call 1, carry .warp1 .gpu_data:        benchmarks/gpu_host.sh stage .warp1
#   call 2, carry .warp2 .whl .gpu_data:   bash benchmarks/poses_gpu.sh install ROWS...
#   call 3 and on, carry .gpu_data:        bash benchmarks/poses_gpu.sh ROWS...
# .gpu_data: DexGraspBench's example (output/example_shadow/graspdata, assets/example_object,
# assets/hand/shadow) with third_party/mujoco_menagerie/shadow_hand (the mujoco-mjx wheel's copy:
# test_data/shadow_hand). ROWS: poses_table.py's. Rows go to $OUT/poses/<n>_<row>.json as measured.
set -euo pipefail
cd "$(dirname "$0")/.."
B=benchmarks/gpu_host.sh
D=${ROOT:-.gpu_data}
if [ "${1:-}" = install ]; then
  shift
  $B install
fi
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
$B run benchmarks/poses_table.py "$D/output/example_shadow/graspdata" \
  --hand "$D/assets/hand/shadow/right_hand.xml" --object-root "$D" \
  --workers "${WORKERS:-16}" --batch-size "${BATCH:-8192}" --rows "$@" \
  --out "${OUT:-/tmp/out}/poses" 2>&1 | grep -v "^Module \|^Warp \|^$"
