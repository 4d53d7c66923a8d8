"""python -m mjxgrasp.search: search the grasp's free numbers for the one that holds most often.

    python -m mjxgrasp.search --impl c --strategy opposition --mass 5 --budget 2048
    python -m mjxgrasp.search --hand fourfinger --friction 0.2 --mujoco-friction --impl c
    python -m mjxgrasp.search --out results/s1 --resume ...   # the same command, after a kill

Each generation simulates population x seeds rollouts in one evaluate_grasp call
(mjxgrasp.study.search.search_grasp); the folder then holds search.json (config, versions,
device, history, the best parameters, the held-out table), convergence.png and
phases_default_vs_best.png (the default and the searched grasp on one held-out seed, replayed
in MuJoCo C), and state.pkl, the search's state after its last finished generation, which
--resume continues from. The object, hand, strategy, physics and friction options are the
sweep's own (python -m mjxgrasp.sweep --help).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mjxgrasp.model.options import (
    add_engine_options,
    add_export_option,
    add_output_options,
    add_physics_options,
    add_scene_options,
    add_seeds_option,
    arg,
    int_at_least,
    positive_float,
    size_arg,
)
from mjxgrasp.study.cli import resolve

STATE, JSON = "state.pkl", "search.json"
STRIPS, CONVERGENCE = "phases_default_vs_best.png", "convergence.png"


class _Stop(Exception):
    """--max-generations reached (tests: a search cut off after a generation, as a kill would)."""


def build_search_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m mjxgrasp.search",
        description="CMA-ES over the grasp's free numbers (mjxgrasp.grasp.params), each "
                    "generation population x seeds rollouts in one batched call, then the best "
                    "and the default grasp judged on held-out seeds.")
    # the sweep's own options (mjxgrasp.model.options), less its sizes, seeds and batches
    add_scene_options(p)
    add_physics_options(p)
    add_engine_options(p)
    p.add_argument("--size", type=arg(size_arg, "size spec"), metavar="SIZE",
                   help="the one object size searched: X,Y,Z m, 'cracker', or a round shape's "
                        "r=R,h=H (default: the cracker box, a shape's shipped size)")
    pos = arg(int_at_least(1), "count")
    p.add_argument("--budget", type=pos, default=2048, metavar="N",
                   help="rollouts the search spends, held-out ones not counted (default 2048)")
    p.add_argument("--population", type=pos, default=8, metavar="N",
                   help="candidate grasps per generation, >= 4 (default 8)")
    add_seeds_option(p, per="candidate", default=8,
                     note="the same seeds for all candidates of a generation; default 8")
    p.add_argument("--holdout", type=pos, default=64, metavar="N",
                   help="held-out seeds judging the best and the default grasp (default 64)")
    p.add_argument("--sigma", type=arg(positive_float, "sigma"), default=0.25,
                   help="CMA-ES's first step, in units of each parameter's range (default 0.25)")
    p.add_argument("--search-seed", type=arg(int_at_least(0), "seed"), default=0,
                   help="the optimizer's random seed (default 0)")
    add_output_options(
        p, out_help="results folder (default results/search-<timestamp>)",
        resume_help="continue the search in --out DIR from its last finished generation",
        render=f"{STRIPS}: the default and the best grasp")
    add_export_option(p, what="the best grasp found (one file)")
    p.add_argument("--max-generations", type=pos, help=argparse.SUPPRESS)
    return p


def resolve_search(args: argparse.Namespace) -> dict:
    """{cfg, size (3,), object, hand, scale} from the parsed options (the sweep's resolve)."""
    ns = argparse.Namespace(**vars(args))
    ns.preset, ns.trajectory, ns.seeds, ns.first_seed, ns.batch_size = "quick", False, 1, 0, 1
    ns.sizes = None if args.size is None else [args.size]
    if ns.sizes is None and args.object == "box":
        ns.sizes = [np.array([[0.06, 0.158, 0.21]])]  # the cracker box, not the quick preset's two
    study = resolve(ns)
    if study["sizes"] is not None and len(study["sizes"]) != 1:
        raise ValueError(f"argument --size: one size, got {len(study['sizes'])}")
    return study


def main(argv: Sequence[str] | None = None, evaluate=None) -> int:
    """Entry point; returns the exit status (130 when cut off). evaluate: search_grasp's
    (a fake in tests)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_search_parser()
    args = parser.parse_args(argv)
    try:
        study = resolve_search(args)
    except ValueError as e:
        parser.error(str(e))
    out = args.out or Path("results") / ("search-" + datetime.datetime.now().strftime(
        "%Y%m%d-%H%M%S"))
    if args.resume and args.out is None:
        parser.error("--resume needs --out DIR (the folder of the search to continue)")
    if (out / STATE).exists() and not args.resume:
        parser.error(f"argument --out: {out} already holds a search; add --resume to continue "
                     "it, or choose another folder")
    from mjxgrasp.errors import InputError  # noqa: PLC0415
    from mjxgrasp.study.search import check_search  # noqa: PLC0415

    try:
        gens = check_search(args.population, args.seeds, args.budget, args.holdout)
    except InputError as e:
        parser.error(str(e))
    from mjxgrasp.compile_cache import enable_compilation_cache  # noqa: PLC0415
    from mjxgrasp.sweep import study_scene  # noqa: PLC0415

    enable_compilation_cache()
    scene = study_scene(study)
    size = np.asarray(study["sizes"], np.float64).reshape(3)
    try:
        result = _search(args, study["cfg"], scene, size, out, gens, evaluate)
    except _Stop:
        print(f"mjxgrasp.search: stopped after --max-generations; to finish it run the same "
              f"command with --out {out} --resume", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"mjxgrasp.search: interrupted; state of the last finished generation in "
              f"{out / STATE}: run the same command with --out {out} --resume", file=sys.stderr)
        return 130
    except InputError as e:
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    _write(args, study, scene, size, out, result, evaluate is None)
    if args.export_grasps is not None:
        from mjxgrasp.study.export import export_grasps  # noqa: PLC0415

        files = export_grasps(args.export_grasps, scene, size[None], study["cfg"],
                              params=result.best.row()[None])
        print(f"mjxgrasp.search: the best grasp exported to {files[0]}", file=sys.stderr)
    return 0


def _search(args, cfg, scene, size, out: Path, gens: int, evaluate):
    from tqdm import tqdm  # noqa: PLC0415

    from mjxgrasp.study.search import search_grasp  # noqa: PLC0415
    from mjxgrasp.sweep import sigterm_as_interrupt  # noqa: PLC0415

    out.mkdir(parents=True, exist_ok=True)
    state = out / STATE
    done = 0
    if state.exists():
        import pickle  # noqa: PLC0415

        done = pickle.loads(state.read_bytes())["generation"]  # noqa: S301 (our own file)
    bar = tqdm(total=gens, initial=done, unit="gen", desc="search", disable=args.no_progress,
               file=sys.stderr)
    ran = [0]

    def step(rec):
        bar.update(1)
        bar.set_postfix(best=f"{rec['best_held']:.2f}", mean=f"{rec['mean_held']:.2f}")
        ran[0] += 1
        if args.max_generations is not None and ran[0] >= args.max_generations and (
                rec["generation"] + 1 < gens):
            raise _Stop

    with sigterm_as_interrupt():
        try:
            return search_grasp(scene, size, cfg, budget=args.budget,
                                population=args.population, seeds=args.seeds,
                                holdout=args.holdout, sigma=args.sigma, seed=args.search_seed,
                                checkpoint=state, evaluate=evaluate, on_generation=step)
        finally:
            bar.close()


def _write(args, study: dict, scene, size, out: Path, result, real: bool) -> None:
    """search.json, convergence.png and (real rollouts, unless --no-render) the phase strips."""
    from mjxgrasp.atomic import write_json  # noqa: PLC0415
    from mjxgrasp.study.search_report import (  # noqa: PLC0415 (matplotlib)
        strip_seed, write_convergence, write_strips)
    from mjxgrasp.study.session import device_info, versions  # noqa: PLC0415

    write_convergence(out / CONVERGENCE, result.history, result.holdout)
    strips = None
    if real and not args.no_render:
        try:
            t = time.perf_counter()
            strips = str(write_strips(out / STRIPS, scene, study["cfg"], size, result.default,
                                      result.best, strip_seed(result.holdout)))
            print(f"mjxgrasp.search: phase strips in {strips} ({time.perf_counter() - t:.1f} s)",
                  file=sys.stderr)
        except Exception as e:  # pictures are an extra (no OpenGL, above all)
            print(f"mjxgrasp.search: no phase strips ({type(e).__name__}: {e})", file=sys.stderr)
    v = versions()
    try:
        import importlib.metadata as md  # noqa: PLC0415

        v["cmaes"] = md.version("cmaes")
    except Exception:  # noqa: BLE001
        v["cmaes"] = None
    search = dict(budget=args.budget, population=args.population, seeds=args.seeds,
                  holdout=args.holdout, sigma=args.sigma, search_seed=args.search_seed)
    write_json(out / JSON, dict(
        object=study["object"], hand=study["hand"], size=size, config=dataclasses.asdict(
            study["cfg"]), search=search, versions=v, device=device_info(),
        **result.to_json(), strips=strips, convergence=str(out / CONVERGENCE)))
    h = result.holdout
    d, b = h["default"], h["best"]
    print(f"held-out ({h['seeds']['n']} seeds): default {d['successes']}/{d['n']} "
          f"[{d['ci_low']:.2f}, {d['ci_high']:.2f}], searched {b['successes']}/{b['n']} "
          f"[{b['ci_low']:.2f}, {b['ci_high']:.2f}], McNemar p = {h['paired']['p_value']:.3g}; "
          f"{result.rollouts} rollouts in {result.wall_time_s:.1f} s; {out / JSON}")
    print("best: " + ", ".join(f"{n} {getattr(result.best, n) * 1000:.1f} mm"
                               for n in result.names))


if __name__ == "__main__":
    sys.exit(main())
