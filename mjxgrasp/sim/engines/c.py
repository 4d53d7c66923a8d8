"""MuJoCo C (float64) on the CPU, the steps of batch/engines' CEngine on the pose schedules:
every world (sim/c_worlds.py: the approach once, then each direction from a copy of its end
state, stopped at its first failed check) on one pool of threads (mj_step releases the GIL)
or of worker processes (sim/c_pose_pool.py, processes=True: each its own GIL; they import
MuJoCo and numpy, no JAX). run_groups puts every world of every (object, scale) group of a
call on that one pool; run is one group."""

from __future__ import annotations

import numpy as np

from mjxgrasp.metrics import fc
from mjxgrasp.sim import c_pose_pool, c_worlds
from mjxgrasp.sim.engines.base import Trace


def run(scene, s, holds, threads: int, all_directions: bool = True) -> Trace:
    """One group's Trace on `threads` threads; holds(ref (7,), pose (7,)) -> bool: the check (a
    callable of the caller's, so threads, never processes). all_directions: False stops a grasp
    at its first failed direction, as the field's evaluator does (the rest are not run)."""
    g = c_worlds.group_constants(scene, s, all_directions)
    xs = [c_worlds.world_inputs(s, w) for w in range(s.n_worlds)]
    res = c_pose_pool.run_worlds([(scene.mj_model, g, xs)], (fc.TRANS, fc.ANGLE), threads,
                                 holds=holds)[0]
    return _trace(scene, s, res)


def run_groups(items, limits, threads: int, all_directions: bool = True,
               processes: bool = False) -> list[Trace]:
    """The Trace of each (scene, schedule) of items, every world of all of them on one pool of
    `threads` threads (processes: worker processes, the same results); limits: the hold
    check's (m, degrees)."""
    groups = [(scene.mj_model, c_worlds.group_constants(scene, s, all_directions),
               [c_worlds.world_inputs(s, w) for w in range(s.n_worlds)])
              for scene, s in items]
    res = c_pose_pool.run_worlds(groups, limits, threads, processes=processes)
    return [_trace(scene, s, r) for (scene, s), r in zip(items, res)]


def _trace(scene, s, res: list[dict]) -> Trace:
    sl = slice(scene.obj_qpos, scene.obj_qpos + 7)
    W, D, C = s.n_worlds, s.force.shape[1], s.n_checks
    stack = (lambda k: np.stack([r[k] for r in res])) if W else (lambda k: None)
    if W:
        checks, diverged, ran = stack("checks"), stack("diverged"), stack("ran")
        aq, av = stack("approach_qpos"), stack("approach_qvel")
    else:
        m = scene.mj_model
        checks, diverged, ran = np.zeros((0, D, C, 7)), np.zeros((0, D), bool), \
            np.ones((0, D), bool)
        aq, av = np.zeros((0, m.nq)), np.zeros((0, m.nv))
    steps = W * s.approach_steps + int(np.sum(_steps_taken(checks, s) * ran))
    return Trace(start=s.qpos[:, sl].copy(), checks=checks, diverged=diverged,
                 approach_qpos=aq, approach_qvel=av, steps=steps, ran=ran)


def _steps_taken(checks: np.ndarray, s) -> np.ndarray:
    """(W, D) hold steps each direction ran: up to its last distinct check."""
    same = np.all(checks[:, :, 1:] == checks[:, :, :-1], axis=-1)
    ran = checks.shape[2] - np.cumprod(same[:, :, ::-1], axis=-1).sum(axis=-1)
    return ran * s.check_every
