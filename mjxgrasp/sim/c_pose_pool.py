"""One pool for every world of an impl-c pose call: all (grasp, seed) worlds of all (object,
scale) groups, each world with its directions (they start from its approach's end state), on N
threads of this process or N worker processes (sim/c_worker.py: MuJoCo and numpy, no JAX).

Each thread or worker takes the next world from one queue, in group order; the first time it
meets a group it keeps that group's model (a worker receives the compiled MjModel once, as a
pickle, so its bits are the parent's) and a pair of MjData for it. A world's result depends
only on its inputs and its model, so it does not depend on the pool, the worker count or the
order (sim/c_worlds.py runs it everywhere). Worker processes live for one call.

    results = run_worlds(groups, limits=(0.05, 15.0), workers=2, processes=True)
    # groups: [(MjModel, group constants, [world inputs, ...]), ...] -> [[result, ...], ...]
"""

from __future__ import annotations

import os
import pickle
import queue
import subprocess
import sys
import threading

import mujoco

from mjxgrasp.metrics import fc
from mjxgrasp.sim import c_worlds

WORKER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "c_worker.py")


class WorkerError(RuntimeError):
    """A worker process failed (its traceback in the message) or ended."""


class InProcess:
    """A thread's runner: the groups' models stepped here (mj_step releases the GIL); holds:
    the check (None: fc.holds with limits)."""

    def __init__(self, limits, holds=None):
        self.trans, self.angle = limits
        self.data = {}
        if holds is not None:
            self.holds = holds

    def run(self, gid: int, model, g: dict, x: dict) -> dict:
        if gid not in self.data:
            self.data[gid] = (mujoco.MjData(model), mujoco.MjData(model))
        d, e = self.data[gid]
        return c_worlds.run_world(model, d, e, x, g, self.holds)

    def holds(self, ref, pose) -> bool:
        return bool(fc.holds(ref, pose, self.trans, self.angle))

    def close(self) -> None:
        self.data.clear()


class Worker:
    """A runner driving one worker process (sim/c_worker.py) over pipes."""

    def __init__(self, limits):
        self.limits = tuple(float(v) for v in limits)
        self.proc = subprocess.Popen([sys.executable, WORKER], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE)
        self.groups = set()

    def call(self, msg):
        try:
            pickle.dump(msg, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.proc.stdin.flush()
            status, value = pickle.load(self.proc.stdout)
        except (EOFError, BrokenPipeError, OSError) as e:
            raise WorkerError(f"impl c's worker process {self.proc.pid} ended "
                              f"(exit status {self.proc.poll()}): {e!r}") from e
        if status != "ok":
            raise WorkerError(f"impl c's worker process {self.proc.pid} failed:\n{value}")
        return value

    def run(self, gid: int, model, g: dict, x: dict) -> dict:
        if gid not in self.groups:
            self.call(("model", gid, model, g, self.limits))
            self.groups.add(gid)
        return self.call(("world", gid, x))

    def close(self) -> None:
        """End the worker: a None message, then a kill if it has not ended in 10 s."""
        try:
            pickle.dump(None, self.proc.stdin)
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.proc.stdout.close()


def run_worlds(groups, limits, workers: int, processes: bool = False,
               holds=None) -> list[list[dict]]:
    """c_worlds.run_world of every world of every group (model, constants, [inputs]) on one
    pool of `workers` threads, each driving its own worker process where `processes`; limits:
    (m, degrees) of the hold check, or holds(ref, pose) -> bool a check of the caller's (on
    threads). The results, per group in its worlds' order."""
    processes = processes and holds is None
    tasks = queue.SimpleQueue()
    for gid, (_, _, xs) in enumerate(groups):
        for w in range(len(xs)):
            tasks.put((gid, w))
    out = [[None] * len(xs) for _, _, xs in groups]
    errors = []
    n = max(1, min(int(workers), sum(len(xs) for _, _, xs in groups)))

    def drive() -> None:
        runner = None
        try:
            runner = Worker(limits) if processes else InProcess(limits, holds)
            while not errors:
                try:
                    gid, w = tasks.get_nowait()
                except queue.Empty:
                    return
                model, g, xs = groups[gid]
                out[gid][w] = runner.run(gid, model, g, xs[w])
        except BaseException as e:  # noqa: BLE001  (raised again in the caller's thread)
            errors.append(e)
        finally:
            if runner is not None:
                runner.close()

    threads = [threading.Thread(target=drive, daemon=True) for _ in range(n)]
    for t in threads:
        t.start()
    try:
        for t in threads:
            t.join()
    except BaseException as e:  # Ctrl-C: the drivers stop after their world, workers end
        errors.append(e)
        raise
    if errors:
        raise errors[0]
    return out
