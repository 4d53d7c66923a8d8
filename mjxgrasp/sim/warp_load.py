"""Compiling the kernels of a MuJoCo Warp step in parallel before it first runs.

Warp compiles a module when a kernel of it is first launched, one module after another: a
Shadow-hand step launches about 45 modules (about 120 of mujoco_warp's kernels are a module
each), and on a cold kernel cache the first step of the pose engine took most of 325 s on an
H100 host. load_step runs the step once with launches recorded instead of made (branches and
loops of capture_if / capture_while taken once, launches of no threads left out, as Warp
itself loads nothing for them), then compiles the modules it met on `workers` threads
(warp.force_load: NVRTC and the CPU's LLVM release the GIL), then steps for real. A module the
dry run missed (a path that depends on device data) still compiles on its first launch.
Warp's own functions are swapped for the dry run and restored, also on an error; nothing runs
on other threads meanwhile (the engine calls it before its first step)."""

from __future__ import annotations

import math
import os
import time


def _threads(dim) -> int:
    return math.prod(dim) if isinstance(dim, (tuple, list)) else int(dim)


def step_modules(wp, mjw, m, d) -> list:
    """The Warp modules that one mjw.step(m, d) launches kernels of (nothing launched)."""
    seen: dict = {}

    def record(*args, **kwargs):
        kernel = kwargs.get("kernel", args[0] if args else None)
        dim = kwargs.get("dim", args[1] if len(args) > 1 else 1)
        if kernel is not None and _threads(dim) > 0:
            seen.setdefault(id(kernel.module), kernel.module)

    def once_while(condition, while_body, stream=None, **kwargs):
        while_body(**kwargs)

    def both_if(condition, on_true=None, on_false=None, stream=None, **kwargs):
        for body in (on_true, on_false):
            if callable(body):
                body(**kwargs)

    names = ("launch", "launch_tiled", "capture_while", "capture_if")
    saved = {n: getattr(wp, n) for n in names}
    fakes = dict(launch=record, launch_tiled=record, capture_while=once_while,
                 capture_if=both_if)
    try:
        for n in names:
            setattr(wp, n, fakes[n])
        mjw.step(m, d)
    finally:
        for n, f in saved.items():
            setattr(wp, n, f)
    return list(seen.values())


def load_step(wp, mjw, m, d, workers: int | None = None) -> dict:
    """Compile and load the kernels of mjw.step(m, d) on `workers` threads (None: the CPUs,
    at most 16; 0: Warp's own loading, a module at its first launch), then step once.
    Returns {"modules": count (None under 0), "load_s": seconds}."""
    t = time.perf_counter()
    modules = None
    if workers != 0:
        modules = step_modules(wp, mjw, m, d)
        wp.force_load(device=wp.get_device(), modules=modules,
                      max_workers=workers or min(os.cpu_count() or 1, 16))
    mjw.step(m, d)
    wp.synchronize()
    return {"modules": modules and len(modules), "load_s": time.perf_counter() - t}
