#!/usr/bin/env bash
# The GPU table of docs/performance.md in one device call, after `gpu_host.sh stage .warp1` in the
# call before it (carry .warp2 and .whl in this one; see gpu_host.sh):
#
#   bash benchmarks/gpu_table.sh [ROWS...]     ROWS: off on pieces (default: all three)
#
# off     16-thread MuJoCo C pool (open-loop replay, and impl="c" closed loop on 1024 worlds);
#         evaluate_grasp's plan and simulation stages under impl="warp"
#         at 4096 and 16384 mixed worlds, physics paper and fast, force test off
# on      the same at 4096 worlds, physics paper, force test on
# pieces  the per-step pieces at 16384 worlds (16 contacts / 112 rows a world)
# Each writes its JSON under $OUT (the device tool's folder; benchmarks/results otherwise) after
# every row, so a call cut short keeps what it measured.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-benchmarks/results}
mkdir -p "$OUT"
B=benchmarks/gpu_host.sh
R="$B run benchmarks/warp_profile.py"
$B install || exit 1
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv | tee "$OUT/gpu.txt"
for row in ${@:-off on pieces}; do
  case $row in
    off) timeout "${T_OFF:-330}" $R --batches 4096 16384 --tables c c_closed stages --force-test off \
           --stage-configs default physics=fast --threads 16 --out "$OUT/table_off.json" ;;
    on) timeout "${T_ON:-150}" $R --batches 4096 --tables stages --force-test on \
          --stage-configs default --out "$OUT/table_on.json" ;;
    pieces) timeout "${T_PIECES:-100}" $R --batches 16384 --tables pieces --sizing 16 112 \
              --out "$OUT/pieces.json" ;;
    *) echo "unknown row $row" >&2 ;;
  esac
done
