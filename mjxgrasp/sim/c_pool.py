"""Where impl="c" steps its worlds: a pool of threads, or (GraspConfig.c_processes) of processes.

MuJoCo releases the GIL while it steps, but each world also runs about 10 ms of Python a rollout
(the closed loop's per-step control, its contact readings and bookkeeping) that holds it: on a
2-core CPU threads keep both cores busy, on 16 cores they step about 4x slower than MuJoCo C's
own pool. Processes have a GIL each. A process pool is started once (spawned, so that JAX's
threads are not forked) and kept for later calls on the same scene and worker count; each
worker builds and keeps its worlds' models. A world's result depends on nothing but its inputs
and its model, built the same way in either pool, so results do not depend on the pool.

Spawned workers import the main module of the process that starts them: a script that calls
evaluate_grasp with c_processes=True keeps its work under `if __name__ == "__main__":`.
"""

from __future__ import annotations

import atexit
import concurrent.futures
import dataclasses
import multiprocessing
import pickle
import threading

import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.model.c_model import c_model
from mjxgrasp.model.scene import Scene
from mjxgrasp.sim.c_world import FIRST_SLOTS, World, add_sensors

_MODELS_KEPT = 1024  # models a cache keeps before it starts anew


def cached_model(models: dict, scene: Scene, cfg: GraspConfig, key: tuple, slots: int):
    """The MjModel of world key (size tuple, mass kg) under cfg with `slots` contacts a sensor,
    built once into `models`."""
    k = (cfg.friction, cfg.physics, cfg.torsional_friction, cfg.rolling_friction, key, slots)
    if k not in models:
        if len(models) >= _MODELS_KEPT:
            models.clear()
        models[k] = c_model(scene, np.array(key[0]), key[1], cfg.friction, cfg.physics,
                            cfg.torsional_friction, cfg.rolling_friction,
                            edit=add_sensors(scene, slots))
    return models[k]


def run_world(scene: Scene, cfg: GraspConfig, model, x: dict, record: bool) -> dict:
    """World.run of one world (model(slots) -> its MjModel), with its object's sliding
    friction as MuJoCo C has it ("friction")."""
    out = World(scene, cfg, model, x, record).run()
    out["friction"] = float(model(FIRST_SLOTS).geom_friction[scene.object_geom, 0])
    return out


class ThreadStepper:
    """Worlds on a thread pool of this process, their models shared under a lock."""

    def __init__(self, scene: Scene, cfg: GraspConfig, workers: int):
        self.scene, self.cfg = scene, cfg
        self._pool = concurrent.futures.ThreadPoolExecutor(workers)
        self._models, self._lock = {}, threading.Lock()

    def _model(self, key, slots=FIRST_SLOTS):
        with self._lock:
            return cached_model(self._models, self.scene, self.cfg, key, slots)

    def submit(self, key: tuple, x: dict, record: bool) -> concurrent.futures.Future:
        model = lambda slots=FIRST_SLOTS: self._model(key, slots)  # noqa: E731
        return self._pool.submit(run_world, self.scene, self.cfg, model, x, record)

    def close(self, failed: bool = False) -> None:
        self._pool.shutdown(wait=True, cancel_futures=failed)


# ----------------------------------------------------------------------------- processes
_WORKER: dict = {}  # in a worker process: its scene and models


def _init_worker(scene_bytes: bytes) -> None:
    # MuJoCo C alone runs here: JAX stays on the CPU (a GPU is the parent's), and the scene
    # comes without its MJX model
    import jax  # noqa: PLC0415

    jax.config.update("jax_platforms", "cpu")
    _WORKER.update(scene=pickle.loads(scene_bytes), models={})


def _world_task(cfg: GraspConfig, key: tuple, x: dict, record: bool) -> dict:
    scene, models = _WORKER["scene"], _WORKER["models"]
    model = lambda slots=FIRST_SLOTS: cached_model(models, scene, cfg, key, slots)  # noqa: E731
    return run_world(scene, cfg, model, x, record)


_POOL: dict = {}  # the one kept process pool: scene, workers, executor


def _process_pool(scene: Scene, workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """The kept pool of `workers` spawned processes holding `scene`, started anew for another."""
    if _POOL and (_POOL["scene"] is not scene or _POOL["workers"] != workers):
        shutdown_pool()
    if not _POOL:
        executor = concurrent.futures.ProcessPoolExecutor(
            workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(pickle.dumps(dataclasses.replace(scene, mjx_model=None)),))
        _POOL.update(scene=scene, workers=workers, executor=executor)
        atexit.register(shutdown_pool)
    return _POOL["executor"]


def shutdown_pool() -> None:
    """Stop the kept process pool, if any (at exit, or to free its processes)."""
    executor = _POOL.pop("executor", None)
    _POOL.clear()
    if executor is not None:
        executor.shutdown(wait=True, cancel_futures=True)


class ProcessStepper:
    """Worlds on the kept pool of worker processes."""

    def __init__(self, scene: Scene, cfg: GraspConfig, workers: int):
        self.cfg = cfg
        self._pool = _process_pool(scene, workers)

    def submit(self, key: tuple, x: dict, record: bool) -> concurrent.futures.Future:
        return self._pool.submit(_world_task, self.cfg, key, x, record)

    def close(self, failed: bool = False) -> None:
        """Keep the pool for the next call, unless the call failed (a worker died, Ctrl-C):
        then stop it, and the next call starts a new one."""
        if failed:
            shutdown_pool()


def stepper(scene: Scene, cfg: GraspConfig, workers: int):
    """The pool that steps a call's worlds: processes under cfg.c_processes (with more than one
    worker), else threads."""
    if cfg.c_processes and workers > 1:
        return ProcessStepper(scene, cfg, workers)
    return ThreadStepper(scene, cfg, workers)
