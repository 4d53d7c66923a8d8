"""The persistent JAX compilation cache that the command-line tools turn on (sweep, render)."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def enable_compilation_cache() -> None:
    """Keep compiled rollouts on disk so that the next run skips the minutes-long jit compile.

    The folder is $JAX_COMPILATION_CACHE_DIR if set, else ~/.cache/mjxgrasp/jax;
    MJXGRASP_NO_COMPILE_CACHE=1 turns this off.
    """
    if os.environ.get("MJXGRASP_NO_COMPILE_CACHE") == "1":
        return
    import jax

    path = os.environ.get("JAX_COMPILATION_CACHE_DIR") or str(
        Path.home() / ".cache" / "mjxgrasp" / "jax")
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)
    except (OSError, AttributeError) as e:  # a read-only home, an older jax: run uncached
        print(f"mjxgrasp.sweep: compilation cache off ({e})", file=sys.stderr)
