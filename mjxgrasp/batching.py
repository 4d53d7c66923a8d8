"""How a batch of worlds is cut and padded into compiled calls: the one batching policy.

  bucket_size  the batch a call compiles for b worlds: per device a power of two >= MIN_BUCKET,
               or a multiple of LARGE_BUCKET; padding to a few sizes keeps recompiles rare
  cpu_chunk    worlds per device and call of the simulation on the CPU backend
  plan_chunk   worlds per device and call of the planning stage
  pad_index    which real rows fill the padding (repeats of real rows, dropped afterwards)
  chunks       a batch cut into calls of a fixed size, the last padded (the pose engines,
               Q1_CHUNK: sim/touch.q1)
  even_chunk   calls of at most a size, as few and as equal as fit (MuJoCo Warp's launches)
  chunk_rows   a study's rows in saved chunks of at most its batch size (chunks, unpadded)

evaluate.py (MJX and impl "c"), c_rollout.py (the verdicts of impl "c"), sharding.py, the
studies (study/run.py, its batches of batch_size; study/poses.py, its chunks), the pose
engines (sim/engines/mjx.py, warp.py) and the pose path's Q1 all read these.
"""

from __future__ import annotations

import os

import numpy as np

MIN_BUCKET = 8  # worlds per device: the smallest compiled batch
LARGE_BUCKET = 4096  # per device: above it batches grow in steps of this, not powers of two
CPU_CHUNK_ENV = "MJXGRASP_CPU_CHUNK"
CPU_CHUNK = 8  # default of cpu_chunk()
CPU_PLAN_CHUNK = 8  # planning stage, CPU backend (LARGE_BUCKET elsewhere)
Q1_CHUNK = 64  # poses per Q1 call of the pose path (sim/touch.q1): one compile per hand


def round_up(n: int, multiple: int) -> int:
    """Smallest multiple of `multiple` (>= 1) that is >= n."""
    return -(-n // multiple) * multiple


def bucket_size(b: int, n_devices: int = 1) -> int:
    """Batch size actually compiled for b worlds split evenly over n_devices: each device gets
    a power of two >= MIN_BUCKET worlds, or a multiple of LARGE_BUCKET.

    Bucketing per device keeps each device's program one that a single device also runs: a
    world's result depends on its (size, seed) and on that per-device batch shape (XLA's float
    rounding), not on how many devices there are.
    """
    per = -(-b // n_devices)
    per = (max(MIN_BUCKET, 1 << (per - 1).bit_length()) if per <= LARGE_BUCKET
           else round_up(per, LARGE_BUCKET))
    return per * n_devices


def pad_index(b: int, n: int) -> np.ndarray:
    """(n,) row indices into a batch of b rows: 0..b-1, then padding that repeats real rows.

    Taking the first b rows of a result computed on `x[pad_index(b, n)]` recovers one result
    per original row, in order; n >= b >= 1.
    """
    if b < 1 or n < b:
        raise ValueError(f"need n >= b >= 1, got b={b}, n={n}")
    return np.arange(n) % b


def chunks(b: int, n: int):
    """(index (n,) into a batch of b rows, how many of them are real) of each call of n rows,
    in order; the last call's padding repeats its real rows (pad_index)."""
    for a in range(0, b, n):
        real = min(n, b - a)
        yield a + pad_index(real, n), real


def even_chunk(b: int, most: int) -> int:
    """Rows per call: b rows in as few calls of at most `most` as can hold them, of equal size
    (so the last is not padded up to `most`)."""
    k = -(-b // most)
    return -(-b // k)


def chunk_rows(rows, size: int) -> list[np.ndarray]:
    """The 1-D index array `rows` in order, cut into consecutive chunks of at most `size`
    (chunks without the padding)."""
    rows = np.asarray(rows)
    return [rows[idx[:real]] for idx, real in chunks(len(rows), size)]


def cpu_chunk() -> int:
    """Worlds per device and call on the CPU backend (MJXGRASP_CPU_CHUNK, default 8; 0: no
    limit).

    jaxlib's CPU runtime hung for good right after the compile when the rollout ran 16 or more
    worlds per call on a 2-core machine, while 8 never did (docs/performance.md); calls of 8
    cost nothing on a CPU, where the worlds run one after another anyway."""
    return int(os.environ.get(CPU_CHUNK_ENV, str(CPU_CHUNK)))


def plan_chunk(backend: str) -> int:
    """Worlds per device in one call of the planning stage on JAX backend `backend`."""
    return CPU_PLAN_CHUNK if backend == "cpu" else LARGE_BUCKET
