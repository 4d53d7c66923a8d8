"""search_grasp: a derivative-free search over the grasp's free numbers, scored by the evaluator.

Each generation, CMA-ES (the `cmaes` package) proposes `population` grasps inside the box of
mjxgrasp.grasp.params.BOUNDS; every one of them is simulated on the same `seeds` seeds (common
random numbers: the candidates of a generation meet the same perturbations, so their difference
is the grasp's, not the draw's), all population x seeds rollouts in ONE batched evaluate_grasp
call. The winner is then judged on seeds the search never saw (the held-out verdict), beside
today's grasp on the same seeds, with Wilson intervals and McNemar's paired test.

Why `cmaes` (docs/search.md has the measurement): pure numpy, one small file tree, an
ask/tell interface with box bounds and a picklable state (the search resumes from its last
generation); `cma` needs the same number of rollouts on the test surface but ships far more
(plotting, logging, a larger API); evosax pulls in flax and ties the optimizer to JAX's release
train, for no gain where the objective is an external batched simulation.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import pickle
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mjxgrasp.atomic import atomic_write
from mjxgrasp.config import GraspConfig
from mjxgrasp.errors import InputError
from mjxgrasp.grasp.params import BOUNDS, NAMES, USED, GraspParams, validate_params

HOLDOUT_FIRST_SEED = 2**30  # held-out seeds start here; the search's stay below
GRAVITY = 9.81  # m/s^2, the scene's (models/*.xml)
STATE_VERSION = 1


@dataclasses.dataclass(frozen=True)
class SearchResult:
    """What search_grasp found.

    best, default: GraspParams of the best grasp found and of today's (GraspParams.default);
    best_score: the best's objective on its generation's seeds; names: the searched columns;
    history: per generation {generation, best_score, best_held, mean_score, mean_held,
    evaluations (rollouts so far), best_so_far (score)}; holdout: {seeds (n), default, best
    (each rate_summary: n, successes, success_rate, ci_low, ci_high, plus score, the
    objective),
    difference (best - default held rate), paired (McNemar: best_only, default_only, p_value),
    verdicts (default, best: per held-out seed)};
    rollouts: search + held-out rollouts spent; wall_time_s: of this call (a resumed search:
    since it resumed)."""

    best: GraspParams
    best_score: float
    default: GraspParams
    names: tuple[str, ...]
    history: list
    holdout: dict
    rollouts: int
    wall_time_s: float

    def to_json(self) -> dict:
        return dict(best=dataclasses.asdict(self.best), best_score=self.best_score,
                    default=dataclasses.asdict(self.default), names=list(self.names),
                    history=self.history, holdout=self.holdout, rollouts=self.rollouts,
                    wall_time_s=self.wall_time_s)


def _evaluate(scene, sizes, seeds, cfg, params) -> dict:
    """The real objective's rollouts: evaluate_grasp with one params row per world."""
    from mjxgrasp.batch.evaluate import evaluate_grasp  # noqa: PLC0415 (imports jax)

    res = evaluate_grasp(scene, sizes, seeds, cfg, params=params)
    fm = None if res.force_margin is None else np.asarray(res.force_margin)
    return dict(success=np.asarray(res.success), force_margin=fm)


def check_search(population: int, seeds: int, budget: int, holdout: int,
                 first_seed: int = 0) -> int:
    """The number of generations; InputError for budgets, populations or seed counts out of
    range (before anything compiles)."""
    for name, v, lo in (("population", population, 4), ("seeds", seeds, 1),
                        ("budget", budget, 1), ("holdout", holdout, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise InputError(f"{name} must be an integer >= {lo}, got {v!r}")
    if population > 4096:
        raise InputError(f"population must be <= 4096, got {population}")
    per = population * seeds
    if budget < per:
        raise InputError(f"budget must be >= population x seeds = {per} rollouts (one "
                         f"generation), got {budget}")
    gens = budget // per
    if first_seed < 0 or first_seed + gens * seeds > HOLDOUT_FIRST_SEED:
        raise InputError(f"first_seed: the search's seeds must stay in [0, {HOLDOUT_FIRST_SEED}) "
                         "(the held-out seeds start there)")
    if holdout > 2**31 - HOLDOUT_FIRST_SEED:
        raise InputError(f"holdout must be <= {2**31 - HOLDOUT_FIRST_SEED}")
    return gens


def _box(names, bounds: dict | None) -> np.ndarray:
    """(d, 2) low/high of the searched columns: BOUNDS, narrowed by `bounds` {name: (lo, hi)}."""
    bounds = dict(bounds or {})
    for name in bounds:
        if name not in names:
            raise InputError(f"bounds: {name!r} is not a searched parameter {tuple(names)}")
    out = []
    for n in names:
        lo, hi = BOUNDS[n]
        blo, bhi = bounds.get(n, (lo, hi))
        if not (np.isfinite(blo) and np.isfinite(bhi) and lo <= blo < bhi <= hi):
            raise InputError(f"bounds: {n} must satisfy {lo} <= low < high <= {hi} m, got "
                             f"({blo!r}, {bhi!r})")
        out.append((float(blo), float(bhi)))
    return np.array(out)


def objective(success, force_margin, n_seeds: int, weight: float, margin_scale: Callable):
    """Per candidate (rows grouped by n_seeds): (score, held rate).

    score = held rate + weight x mean over seeds of (held and the force test's smallest margin
    over the six directions, divided by margin_scale() = force_cap x the object's weight, clipped
    to [0, 1]). The margin term breaks ties between grasps that hold equally often in favour of
    the one that holds harder; with weight <= 0.1 it never outranks one more held seed in ten."""
    held = np.asarray(success, bool).reshape(-1, n_seeds)
    rate = held.mean(axis=1)
    if force_margin is None or weight == 0.0:
        return rate.copy(), rate
    fm = np.asarray(force_margin, np.float64)
    m = np.clip(np.nan_to_num(fm.min(axis=-1)) / margin_scale(), 0.0, 1.0).reshape(-1, n_seeds)
    return rate + weight * (m * held).mean(axis=1), rate


def _margin_scale(scene, cfg: GraspConfig, size: np.ndarray) -> float:
    from mjxgrasp.model.scene import object_mass  # noqa: PLC0415 (imports jax)

    mass = float(object_mass(size.astype(np.float32), cfg.object_mass, cfg.mass_policy,
                             scene.nominal_size, scene.shape))
    return cfg.force_cap * mass * GRAVITY


def search_grasp(scene, object_size, cfg: GraspConfig | None = None, *, budget: int = 2048,
                 population: int = 8, seeds: int = 8, holdout: int = 64, names=None,
                 bounds: dict | None = None, sigma: float = 0.25, seed: int = 0,
                 first_seed: int = 0, margin_weight: float = 0.05,
                 checkpoint=None, evaluate: Callable | None = None,
                 on_generation: Callable | None = None) -> SearchResult:
    """Search the grasp's free numbers (mjxgrasp.grasp.params) for the one that holds most often.

    Args:
      scene: from load_scene(); object_size: (3,) m, the one object size searched.
      cfg: GraspConfig (its grasp_strategy, physics, friction, mass ...); default GraspConfig().
      budget: rollouts the search may spend (held-out ones not counted): budget //
        (population x seeds) generations.
      population: candidates per generation (>= 4); seeds: rollouts per candidate, the same
        seeds for every candidate of a generation, new ones each generation.
      holdout: seeds (from HOLDOUT_FIRST_SEED on, never searched) on which the best and the
        default grasp are judged at the end.
      names: the columns searched (default params.USED[strategy]); the others keep their
        default. bounds: {name: (low, high)} m narrowing params.BOUNDS.
      sigma: CMA-ES's initial step in units of the box's sides; seed: the optimizer's seed.
      first_seed: the search's first simulation seed.
      margin_weight: the objective is held rate + margin_weight x the normalised force
        margin of the held rollouts (objective()).
      checkpoint: a file; the state is written there (atomically) after each generation, and a
        search started with an existing one continues from its last finished generation (the
        same arguments are required).
      evaluate: (scene, sizes (n, 3), seeds (n,), cfg, params (n, P)) -> {"success" (n,),
        "force_margin" (n, 6) or None}; default evaluate_grasp (a fake in tests).
      on_generation: called with each generation's history record.
    Returns:
      SearchResult.
    """
    t0 = time.perf_counter()
    cfg = GraspConfig() if cfg is None else cfg
    gens = check_search(population, seeds, budget, holdout, first_seed)
    names, size, box = _checked(cfg, names, sigma, margin_weight, bounds, object_size)
    default = GraspParams.default(cfg)
    validate_params(default.row(), 1)  # a cfg whose squeeze etc. lie outside BOUNDS
    space = _Space(default.row(), [NAMES.index(n) for n in names], box)
    evaluate = _evaluate if evaluate is None else evaluate
    scale = functools.cache(lambda: _margin_scale(scene, cfg, size))  # read with a margin only

    run = functools.partial(_run_rows, evaluate, scene, size, cfg)
    key = json.dumps(dict(version=STATE_VERSION, size=size.tolist(), cfg=repr(cfg),
                          budget=budget, population=population, seeds=seeds, names=names,
                          box=box.tolist(), sigma=sigma, seed=seed, first_seed=first_seed,
                          margin_weight=margin_weight), sort_keys=True)
    state = _load(checkpoint, key) or _fresh(key, space.u0, sigma, seed, population)
    while state["generation"] < gens:
        g = state["generation"]
        out_of = lambda us: run(space.rows(us), first_seed + g * seeds  # noqa: E731
                                + np.arange(seeds, dtype=np.int64))
        _generation(state, g, space.u0, population, seed, out_of, seeds, margin_weight, scale,
                    checkpoint, on_generation)
    best = GraspParams(**dict(zip(NAMES, map(float, space.rows(state["best_u"][None])[0]))))
    hold = _holdout(run, default, best, holdout, seeds, margin_weight, scale)
    return SearchResult(best=best, best_score=float(state["best_score"]), default=default,
                        names=names, history=list(state["history"]), holdout=hold,
                        rollouts=gens * population * seeds + 2 * holdout,
                        wall_time_s=time.perf_counter() - t0)


def _run_rows(evaluate: Callable, scene, size: np.ndarray, cfg: GraspConfig, rows: np.ndarray,
              seed_list: np.ndarray):
    """evaluate on every params row (k, P) x every seed (s,), one call of k s worlds."""
    k, s = len(rows), len(seed_list)
    return evaluate(scene, np.tile(size, (k * s, 1)), np.tile(seed_list, k), cfg,
                    np.repeat(rows, s, axis=0))


def _checked(cfg: GraspConfig, names, sigma: float, margin_weight: float, bounds,
             object_size) -> tuple:
    """search_grasp's arguments checked: (names searched, size (3,) m, box (d, 2) m);
    InputError naming the bad one."""
    names = tuple(USED[cfg.grasp_strategy] if names is None else names)
    if not names or any(n not in NAMES for n in names) or len(set(names)) < len(names):
        raise InputError(f"names must be distinct parameters of {NAMES}, got {names!r}")
    if not (np.isfinite(sigma) and 0.0 < sigma <= 1.0):
        raise InputError(f"sigma must be in (0, 1] (units of the box's sides), got {sigma!r}")
    if not 0.0 <= margin_weight <= 1.0:
        raise InputError(f"margin_weight must be in [0, 1], got {margin_weight!r}")
    box = _box(names, bounds)
    size = np.asarray(object_size, np.float64)
    if size.shape != (3,) or not np.all(np.isfinite(size)):
        raise InputError(f"object_size must be one size (3,) m, got shape {size.shape}")
    return names, size, box


class _Space:
    """The search's coordinates: u in [0, 1]^d over the box of the searched columns `col`;
    the other columns keep the default row d0 (P,)."""

    def __init__(self, d0: np.ndarray, col: list, box: np.ndarray):
        self.d0, self.col, self.box = d0, col, box
        self.u0 = np.clip((d0[col] - box[:, 0]) / (box[:, 1] - box[:, 0]), 0.0, 1.0)

    def rows(self, u: np.ndarray) -> np.ndarray:
        """(k, d) in [0, 1] -> (k, P) params rows."""
        r = np.tile(self.d0, (len(u), 1))
        r[:, self.col] = self.box[:, 0] + np.clip(u, 0.0, 1.0) * (self.box[:, 1] - self.box[:, 0])
        return r


def _fresh(key: str, u0: np.ndarray, sigma: float, seed: int, population: int) -> dict:
    """A new search's state: CMA-ES at the default grasp."""
    from cmaes import CMA  # noqa: PLC0415 (the optimizer: only when searching)

    opt = CMA(mean=u0.copy(), sigma=sigma, bounds=np.tile([0.0, 1.0], (len(u0), 1)),
              seed=seed, population_size=population)
    return dict(key=key, opt=opt, history=[], best_u=u0.copy(), best_score=-np.inf,
                generation=0)


def _generation(state: dict, g: int, u0: np.ndarray, population: int, seed: int,
                out_of: Callable, seeds: int, margin_weight: float, scale: Callable,
                checkpoint=None, on_generation: Callable | None = None) -> None:
    """Generation g of the search: ask, evaluate (out_of(us)), tell; updates state, saves it
    to checkpoint (if any) and hands its history record to on_generation (if any)."""
    opt = state["opt"]
    # the draws of generation g are a function of (seed, g): cmaes does not pickle its random
    # state, and a resumed search must draw what the uninterrupted one would
    opt.reseed_rng((seed * 1_000_003 + g) % 2**32)
    us = np.stack([opt.ask() for _ in range(population)])
    if g == 0:
        us[0] = u0  # today's grasp competes in the first generation
    out = out_of(us)
    score, held = objective(out["success"], out.get("force_margin"), seeds, margin_weight, scale)
    opt.tell([(u, -float(v)) for u, v in zip(us, score)])  # cmaes minimises
    i = int(np.argmax(score))
    # ties go to the later candidate: drawn from a distribution that has learnt more (with
    # few seeds per candidate, an early perfect score is often luck)
    if score[i] >= state["best_score"]:
        state["best_score"], state["best_u"] = float(score[i]), us[i].copy()
    rec = dict(generation=g, best_score=float(score[i]), best_held=float(held[i]),
               mean_score=float(score.mean()), mean_held=float(held.mean()),
               evaluations=(g + 1) * population * seeds, best_so_far=state["best_score"])
    state["history"].append(rec)
    state["generation"] = g + 1
    if checkpoint is not None:
        atomic_write(checkpoint, pickle.dumps(state))
    if on_generation is not None:
        on_generation(rec)


def _holdout(run, default: GraspParams, best: GraspParams, n: int, n_search: int,
             weight: float, scale: Callable) -> dict:
    """The default and the best grasp on n held-out seeds (one call): rates with Wilson
    intervals, the objective, and McNemar's paired test (best vs default)."""
    from mjxgrasp.report.stats import paired_verdicts, rate_summary  # noqa: PLC0415 (scipy)

    seeds = HOLDOUT_FIRST_SEED + np.arange(n, dtype=np.int64)
    out = run(np.stack([default.row(), best.row()]), seeds)
    ok = np.asarray(out["success"], bool).reshape(2, n)
    score, _ = objective(out["success"], out.get("force_margin"), n, weight, scale)
    d, b = (dict(rate_summary(ok[k]), score=float(score[k])) for k in (0, 1))
    p = paired_verdicts(ok[1], ok[0])
    return dict(seeds=dict(first=int(seeds[0]), n=n), default=d, best=b,
                difference=b["success_rate"] - d["success_rate"],
                paired=dict(best_only=p["a_only"], default_only=p["b_only"],
                            p_value=p["p_value"]),
                verdicts=dict(default=ok[0].tolist(), best=ok[1].tolist()))


def _load(checkpoint, key: str) -> dict | None:
    """The saved state of the same search, or None (no checkpoint, or no file yet)."""
    if checkpoint is None or not Path(checkpoint).exists():
        return None
    state = pickle.loads(Path(checkpoint).read_bytes())  # noqa: S301 (our own file)
    if state.get("key") != key:
        raise InputError(f"checkpoint: {checkpoint} holds a search with other arguments; "
                         "give the same ones, or another folder")
    return state
