#!/bin/sh
# The search study of docs/search.md: four cases, one after another, each a CMA-ES search of
# --budget rollouts (population 8 x 8 seeds a generation) and 64 held-out seeds, on MuJoCo C
# (--impl c), force test off (half the simulation time; the objective is then the held rate).
#   sh experiments/search_study.sh [OUT] [BUDGET]
OUT=${1:-results/search_study}
BUDGET=${2:-1024}
run() {
  name=$1; shift
  python -m mjxgrasp.search --impl c --no-force-test --budget "$BUDGET" --population 8 \
    --seeds 8 --holdout 64 --out "$OUT/$name" --no-progress "$@" || true  # go on to the next
}
run dexhand_5kg --strategy opposition --mujoco-friction --mass 5
run fourfinger_mu02 --hand fourfinger --mujoco-friction --friction 0.2
run bottle --object bottle --strategy opposition
run cracker --strategy thumb_over
