#!/usr/bin/env bash
# The GPU table of docs/performance.md in one device call, after `gpu_host.sh stage .warp1` in the
# call before it (carry .warp2 and .whl in this one; see gpu_host.sh):
#
#   bash benchmarks/gpu_table.sh [ROWS...]     ROWS: off point on fast pieces (default: all)
#
# off     16-thread MuJoCo C pool (open-loop replay, and impl="c" closed loop on 512 worlds);
#         evaluate_grasp's plan and simulation stages under impl="warp" at 4096 and 16384
#         mixed worlds, physics paper, force test off
# point   the opposition grasp (MuJoCo's default spin/roll friction) at 4096, physics paper
#         and point (the verdict agreement from the same worlds' verdict strings)
# on      4096 worlds, physics paper, force test on
# fast    4096 worlds, physics fast, force test off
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
OPP=grasp_strategy=opposition,torsional_friction=0.005,rolling_friction=0.0001
for row in ${@:-off point on fast pieces}; do
  case $row in
    off) timeout "${T_OFF:-220}" $R --batches ${OFF_BATCHES:-4096 16384} --tables c c_closed stages \
           --force-test off --c-batch ${C_BATCH:-512} --threads 16 --out "$OUT/table_off.json" ;;
    point) timeout "${T_POINT:-140}" $R --batches 4096 --tables stages --force-test off \
             --stage-configs $OPP $OPP,physics=point --out "$OUT/table_point.json" ;;
    on) timeout "${T_ON:-100}" $R --batches 4096 --tables stages --force-test on \
          --out "$OUT/table_on.json" ;;
    fast) timeout "${T_FAST:-60}" $R --batches 4096 --tables stages --force-test off \
            --stage-configs physics=fast --out "$OUT/table_fast.json" ;;
    pieces) timeout "${T_PIECES:-30}" $R --batches 16384 --tables pieces --sizing 16 112 \
              --out "$OUT/pieces.json" ;;
    *) echo "unknown row $row" >&2 ;;
  esac
done
