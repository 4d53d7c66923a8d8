"""Pictures of a grasp search (python -m mjxgrasp.search): the convergence plot and the phase
strips of today's and the searched grasp on one held-out seed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from mjxgrasp.config import GraspConfig
from mjxgrasp.grasp.params import GraspParams

DPI = 110


def write_convergence(path, history: list, holdout: dict | None = None) -> Path:
    """convergence.png: per generation the held rate of its best candidate and its mean against
    the rollouts spent, the best objective so far, and (where given) the held-out rates of the
    default and the best grasp with their 95% Wilson intervals at the right end."""
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.subplots()
    x = np.array([h["evaluations"] for h in history])
    ax.plot(x, [h["best_held"] for h in history], "o-", ms=3, label="best of generation")
    ax.plot(x, [h["mean_held"] for h in history], "s-", ms=3, label="mean of generation")
    ax.plot(x, [h["best_so_far"] for h in history], "--", color="0.4",
            label="best objective so far")
    if holdout:
        for key, color in (("default", "#d62728"), ("best", "#2ca02c")):
            r = holdout[key]
            rate = r["success_rate"]
            ax.errorbar([x[-1] * 1.04], [rate],
                        yerr=[[rate - r["ci_low"]], [r["ci_high"] - rate]],
                        fmt="D", color=color, capsize=3,
                        label=f"held-out {key}: {r['successes']}/{r['n']}")
    ax.set_xlabel("rollouts spent by the search")
    ax.set_ylabel("held rate")
    ax.set_ylim(-0.03, 1.08)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def strip_seed(holdout: dict) -> int:
    """The held-out seed to draw: the first the best grasp holds and the default drops, else
    the first the best holds, else the first."""
    d = np.asarray(holdout["verdicts"]["default"], bool)
    b = np.asarray(holdout["verdicts"]["best"], bool)
    first = holdout["seeds"]["first"]
    for pick in (b & ~d, b):
        if pick.any():
            return first + int(np.argmax(pick))
    return first


def write_strips(path, scene, cfg: GraspConfig, size, default: GraspParams, best: GraspParams,
                 seed: int, width: int = 320, height: int = 240) -> Path:
    """One PNG: the phase strip of the default grasp above that of the best, on `seed` (both
    recorded in one call and replayed in MuJoCo C)."""
    from PIL import Image  # noqa: PLC0415

    from mjxgrasp.batch.evaluate import record_rollouts  # noqa: PLC0415 (imports jax)
    from mjxgrasp.grasp.planner import strategy_scene  # noqa: PLC0415
    from mjxgrasp.viz.offscreen import Offscreen  # noqa: PLC0415
    from mjxgrasp.viz.render import render_phases, replay_recorded, verdict_text  # noqa: PLC0415
    from mjxgrasp.viz.strip import phase_strip  # noqa: PLC0415

    sizes = np.tile(np.asarray(size, np.float64), (2, 1))
    seeds = np.array([seed, seed])
    res, rec = record_rollouts(scene, sizes, seeds, cfg,
                               params=np.stack([default.row(), best.row()]))
    rp = replay_recorded(scene, cfg, sizes, seeds, res.to_numpy(), rec)
    mounted = strategy_scene(scene, cfg.grasp_strategy)
    strips = []
    with Offscreen(rp.models[0], width, height, "grasp") as cam:
        for i, name in enumerate(("default grasp", "searched grasp")):
            frames, labels = render_phases(mounted, rp, i, cam)
            title = f"{name}, held-out seed {seed}: {verdict_text(rp, i)}"
            strips.append(phase_strip(frames, labels, title, bool(rp.mjx["success"][i])))
    out = Image.new("RGB", (max(s.width for s in strips), sum(s.height for s in strips)),
                    (255, 255, 255))
    y = 0
    for s in strips:
        out.paste(s, (0, y))
        y += s.height
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out.save(path, optimize=True)
    return path
