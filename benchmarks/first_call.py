"""The first evaluate_grasp call in a fresh process: what a user waits for before any result.

Times import, scene load, then one default call of B worlds (the cracker box, seeds 0..B-1)
to its last result field (`to_numpy()`), and a second (warm) call; sums jax.monitoring's
tracing, lowering and XLA compile durations, each with the time it ended (the stages, in
order: plan, simulation, force test). No persistent compile cache is used
(set JAX_COMPILATION_CACHE_DIR to measure a warm cache). Writes --out JSON.

    python benchmarks/first_call.py --batch 8 --out /tmp/first_call.json
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

T0 = time.perf_counter()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=8, help="worlds in the call")
    p.add_argument("--no-force-test", action="store_true", help="cfg.force_test=False")
    p.add_argument("--out", type=pathlib.Path, default=None)
    a = p.parse_args()

    import jax
    import jax.monitoring
    import numpy as np

    events = []
    names = {"/jax/core/compile/jaxpr_trace_duration": "trace",
             "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
             "/jax/core/compile/backend_compile_duration": "compile"}

    def listen(event, duration, **kw):
        if event in names and duration >= 0.5:
            events.append(dict(what=names[event], fun=kw.get("fun_name", "?"),
                               seconds=round(duration, 2),
                               ended_s=round(time.perf_counter() - T0, 2)))

    jax.monitoring.register_event_duration_secs_listener(listen)
    import mjxgrasp as mg

    t_import = time.perf_counter() - T0
    t = time.perf_counter()
    scene = mg.load_scene()
    t_scene = time.perf_counter() - t
    cfg = mg.GraspConfig(force_test=not a.no_force_test)
    size = np.tile(np.asarray(mg.CRACKER_BOX_SIZE, float), (a.batch, 1))
    seeds = np.arange(a.batch)

    def call():
        t = time.perf_counter()
        res = mg.evaluate_grasp(scene, size, seeds, cfg)
        res.to_numpy()
        return time.perf_counter() - t, res

    first, res = call()
    warm, _ = call()
    out = dict(backend=jax.default_backend(), device=str(jax.devices()[0]), batch=a.batch,
               force_test=cfg.force_test, import_s=t_import, scene_s=t_scene,
               first_call_s=first, warm_call_s=warm, total_s=time.perf_counter() - T0,
               held=int(np.count_nonzero(np.asarray(res.success))), events=events)
    print(json.dumps(out, indent=1))
    if a.out:
        a.out.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
