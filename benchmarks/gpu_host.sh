#!/usr/bin/env bash
# Set up a bare GPU host that has Python and JAX (CUDA) but no MuJoCo and no package index,
# from wheels carried beside the checkout, then run one benchmark stage.
#
#   benchmarks/gpu_host.sh stage DIR        copy a carried part of a split wheel into /tmp/stage
#   benchmarks/gpu_host.sh install          assemble the parts, check sha256, pip install all
#   benchmarks/gpu_host.sh run ARGS...      python with the installed packages (PYTHONPATH)
#
# Wheels: .whl/ (pip download --no-deps --only-binary=:all: --python-version 3.12 ...: mujoco,
# mujoco-core, mujoco-mjx, etils, trimesh, absl-py, tqdm, pyopengl, glfw) and warp-lang's wheel
# split with `split -b 60M -d` into .warp1/ .warp2/ .warp3/ (with its SHA256 in .warp1/); each
# part travels in its own call because one call carries at most 64 MiB.
set -euo pipefail
cd "$(dirname "$0")/.."
SITE=/tmp/site
STAGE=/tmp/stage
case "${1:-}" in
  stage)
    mkdir -p "$STAGE"
    cp "$2"/* "$STAGE"/
    ls -la "$STAGE"
    ;;
  install)
    if ls "$STAGE"/warppart.* >/dev/null 2>&1; then
      whl="$STAGE/warp_lang-1.19.0-py3-none-manylinux_2_28_x86_64.whl"
      cat "$STAGE"/warppart.* > "$whl"
      (cd "$STAGE" && echo "$(cut -d' ' -f1 SHA256)  $(basename "$whl")" | sha256sum -c -)
      extra="$whl"
    else
      extra=""
    fi
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
      --target "$SITE" .whl/*.whl $extra
    PYTHONPATH="$SITE:$PWD" python3 -c "import mujoco, jax; from mujoco import mjx; \
print('mujoco', mujoco.__version__, 'jax', jax.__version__, jax.devices())"
    ;;
  run)
    shift
    export PYTHONPATH="$SITE:$PWD" PYTHONUNBUFFERED=1
    exec python3 "$@"
    ;;
  *)
    echo "usage: $0 stage DIR | install | run ARGS..." >&2
    exit 2
    ;;
esac
