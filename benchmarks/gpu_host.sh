#!/usr/bin/env bash
# Set up a bare GPU host that has Python and JAX (CUDA) but no MuJoCo and no package index,
# from wheels carried beside the checkout, then run one benchmark stage.
#
#   benchmarks/gpu_host.sh stage DIR        copy a carried part of a split wheel into /tmp/stage
#   benchmarks/gpu_host.sh install          assemble the parts, check sha256, pip install all
#   benchmarks/gpu_host.sh run ARGS...      python with the installed packages (PYTHONPATH;
#                                           MJXGRASP_SRC=DIR imports mjxgrasp from DIR)
#
# Wheels: .whl/ (pip download --no-deps --only-binary=:all: --python-version 3.12 ...: mujoco,
# mujoco-core, mujoco-mjx, etils, trimesh, absl-py, tqdm, pyopengl, glfw) and warp-lang as an
# installed tree (its package and dist-info from site-packages, without warp-clang.so, the CPU
# compiler, nor its tests and examples) in a tar.xz split with `split -b 44M -d` into
# .warp1/warppart.00 (with the archive's SHA256) and .warp2/warppart.01: 83 MB in two parts
# instead of the 149 MB wheel in three, because one call carries at most 64 MiB. Stage .warp1 in
# one call, then carry .warp2 and .whl in the call that installs and runs.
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
    mkdir -p "$STAGE"
    for d in .warp*/; do [ -d "$d" ] && cp "$d"/* "$STAGE"/; done
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
      --target "$SITE" .whl/*.whl
    if ls "$STAGE"/warppart.* >/dev/null 2>&1; then
      cat "$STAGE"/warppart.* > "$STAGE/warp.tar.xz"
      (cd "$STAGE" && echo "$(cut -d' ' -f1 SHA256)  warp.tar.xz" | sha256sum -c -)
      tar -xJf "$STAGE/warp.tar.xz" -C "$SITE"
    fi
    PYTHONPATH="$SITE:$PWD" python3 -c "import mujoco, jax; from mujoco import mjx; \
print('mujoco', mujoco.__version__, 'jax', jax.__version__, jax.devices())"
    ;;
  run)
    shift
    # MJXGRASP_SRC: another source tree to import mjxgrasp from (a baseline copy)
    export PYTHONPATH="$SITE:${MJXGRASP_SRC:-$PWD}" PYTHONUNBUFFERED=1
    exec python3 "$@"
    ;;
  *)
    echo "usage: $0 stage DIR | install | run ARGS..." >&2
    exit 2
    ;;
esac
