"""Pictures of grasps: chosen rollouts replayed in MuJoCo C and rendered headless (paper Fig. 2).

    python -m mjxgrasp.viz.render --size 0.06,0.158,0.21 --seed 3 --out figs/ [--gif] [--contacts]

Each (size, seed) rollout is recorded in MJX (evaluate.record_rollouts: the initial state, the
control at every step and the force on the object), replayed open loop in MuJoCo C at that object
size, mass and friction (crosscheck.replay), and the C trajectory is rendered offscreen from the
scene's `grasp` camera (offscreen.py: EGL or OSMesa, no display). The replay's verdict is
recomputed from the C trajectory (crosscheck.c_verdicts) and shown beside MJX's when they differ.

A phase strip is one PNG of the states after these steps (batch/figure_states.phase_steps):
  pre-grasp           close0: fingers at the pre-grasp pose, the wrist in place
  contact             the end of the fingertips' straight paths to their targets
  grasp held          the state the grasp is judged on (end of the settle phase)
  lifted              the start of the perturbation, after lift and hold ("lift" protocol only)
  after perturbation  the last step
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import mujoco
import numpy as np

from mjxgrasp.batch.figure_states import phase_at, phase_steps
from mjxgrasp.config import GraspConfig
from mjxgrasp.constants import CRACKER_BOX_SIZE
from mjxgrasp.grasp.planner import strategy_scene
from mjxgrasp.metrics.failures import cause_names, cause_text
from mjxgrasp.model.options import (
    add_engine_options,
    add_output_options,
    add_physics_options,
    add_scene_options,
    add_sizes_option,
    config_from_args,
    sizes_of,
)
from mjxgrasp.model.scene import Scene, object_mass, validate_sizes
from mjxgrasp.model.c_model import c_model
from mjxgrasp.replay.crosscheck import c_contacts, c_verdicts, replay_states
from mjxgrasp.viz.offscreen import Offscreen
from mjxgrasp.viz.strip import caption, phase_strip, pick_examples, write_gif

MAX_WORLDS = 8  # worlds per MJX recording: every batch <= 8 shares one compiled function
GIF_STRIDE = 8  # simulation steps (1/240 s) per GIF frame
GIF_FPS = 20.0  # 8 steps per frame at 20 fps plays at 2/3 real time


@dataclasses.dataclass(frozen=True)
class Replay:
    """Rollouts recorded in MJX and replayed in MuJoCo C.

    size (B, 3) m; seed (B,); models: B MjModels (c_model); qpos (B, T + 1, nq) the C states;
    mjx: {GraspResult field: (B, ...) array} of the MJX rollout; c: c_verdicts of the replay;
    object_pos (B, T, 3): the object's MJX path (after each step), m.
    """

    cfg: GraspConfig
    size: np.ndarray
    seed: np.ndarray
    models: list
    qpos: np.ndarray
    mjx: dict
    c: dict
    object_pos: np.ndarray | None = None

    def deviation(self, scene: Scene) -> np.ndarray:
        """(B,) largest distance between the object's MJX and C positions over the steps, m
        (inf where the C replay went non-finite)."""
        oq = scene.object_qpos
        d = np.linalg.norm(self.qpos[:, 1:, oq:oq + 3] - self.object_pos, axis=-1)
        return np.where(np.isfinite(d), d, np.inf).max(axis=1)


def replay_rollouts(scene: Scene, sizes, seeds, cfg: GraspConfig | None = None) -> Replay:
    """Record the rollouts (sizes (B, 3) m, seeds (B,)) in MJX in batches of MAX_WORLDS and
    replay them in MuJoCo C; returns a Replay."""
    from mjxgrasp.batch.evaluate import record_rollouts
    from mjxgrasp.batch.worlds import validate_seeds

    cfg = GraspConfig() if cfg is None else cfg
    size = validate_sizes(sizes, "sizes", scene.shape)
    seed = validate_seeds(seeds, size.shape[0])
    mjx, rec = [], []
    for i in range(0, len(size), MAX_WORLDS):
        res, r = record_rollouts(scene, size[i:i + MAX_WORLDS], seed[i:i + MAX_WORLDS], cfg)
        mjx.append(res.to_numpy())
        rec.append(r)
    cat = lambda rows: {f: np.concatenate([r[f] for r in rows]) for f in rows[0]}  # noqa: E731
    return replay_recorded(scene, cfg, size, seed, cat(mjx), cat(rec))


def replay_recorded(scene: Scene, cfg: GraspConfig, size, seed, mjx: dict, rec: dict) -> Replay:
    """Replay recorded rollouts in MuJoCo C: size (B, 3) m, seed (B,), mjx {GraspResult field:
    (B, ...)} and rec record_rollouts' recording (qpos0, ctrl, force[, object_pos] (B, ...));
    returns a Replay."""
    scene = strategy_scene(scene, cfg.grasp_strategy)
    size = np.asarray(size, np.float64)
    mass = [float(object_mass(x, cfg.object_mass, cfg.mass_policy, scene.nominal_size,
                              scene.shape)) for x in size.astype(np.float32)]  # MJX's precision
    models = [c_model(scene, x, w, cfg.friction, cfg.physics, cfg.torsional_friction,
                      cfg.rolling_friction) for x, w in zip(size, mass)]
    qpos, diverged = replay_states(scene, models, rec["qpos0"], rec["ctrl"], rec["force"])
    c = c_verdicts(scene, cfg, models, qpos, mjx, diverged)
    return Replay(cfg, size, np.asarray(seed), models, qpos, mjx, c, rec.get("object_pos"))


def replay_sample(scene: Scene, cfg: GraspConfig, sizes, seeds, recorded: dict | None = None
                  ) -> Replay:
    """The Replay of rollouts (sizes (k, 3) m, seeds (k,)): from `recorded` ({(pick_key(size),
    seed): (mjx row, recording row)}, what a study recorded as it ran) when it holds every one
    of them, else recorded anew (replay_rollouts)."""
    keys = [(pick_key(s), int(k)) for s, k in zip(sizes, seeds)]
    if not recorded or not all(k in recorded for k in keys):
        return replay_rollouts(scene, sizes, seeds, cfg)
    stack = lambda ds: {f: np.stack([d[f] for d in ds]) for f in ds[0]}  # noqa: E731
    return replay_recorded(scene, cfg, sizes, seeds, stack([recorded[k][0] for k in keys]),
                           stack([recorded[k][1] for k in keys]))


def size_tag(size) -> str:
    """A box size (3,) m as text for file names: 0.060x0.158x0.210."""
    return "x".join(f"{v:.3f}" for v in np.asarray(size, np.float64))


def object_text(scene: Scene, size) -> str:
    """The object of a world for a title: '0.060 x 0.158 x 0.210 m box', 'cylinder, radius 30
    mm, height 120 mm', or a mesh's name, scale and extents ('mug x1.2, 96 x 96 x 120 mm').
    size: the world's extents (3,), m."""
    shape = getattr(scene, "shape", None)
    name = getattr(shape, "name", "box")
    if name == "box" or shape is None:
        return f"{size_tag(size).replace('x', ' x ')} m box"
    if "scale" in getattr(shape, "params", ()):  # a mesh: one size per scene
        mm = " x ".join(f"{1000 * v:.0f}" for v in np.asarray(size, np.float64))
        return f"{name} x{shape.scale:g}, {mm} mm"
    values = shape.values(np.asarray(size, np.float64))
    return ", ".join([name, *(f"{k} {1000 * float(v):.0f} mm" for k, v in values.items())])


def verdict_text(rp: Replay, i: int) -> str:
    """World i's verdict: 'success' or 'failure: <cause>', and the C replay's if it differs."""
    names, text = cause_names(rp.cfg), cause_text(rp.cfg)
    ok = bool(rp.mjx["success"][i])
    cause = names[int(rp.mjx["failure"][i])]
    out = "success" if ok else f"failure: {cause} ({text[cause]})"
    if bool(rp.c["success"][i]) != ok:
        c_cause = names[int(rp.c["failure"][i])]
        out += f" (MuJoCo C replay: {'success' if not ok else 'failure: ' + c_cause})"
    return out


def _marks(scene: Scene, m: mujoco.MjModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pos (N, 3), normal (N, 3)): the hand-object contacts drawn at configuration q."""
    c = c_contacts(scene, m, q)
    return c.pos, c.normal


def render_phases(scene: Scene, rp: Replay, i: int, cam: Offscreen,
                  contacts: bool = False) -> tuple[list[np.ndarray], list[str]]:
    """World i's phase frames ((H, W, 3) uint8 each) and their labels (phase names, with the
    hand-object contact count when contacts are drawn)."""
    m, frames, labels = rp.models[i], [], []
    for name, t in phase_steps(rp.cfg).items():
        q = rp.qpos[i, t]
        marks = _marks(scene, m, q) if contacts else None
        frames.append(cam.rgb_at(m, q, marks))
        n = 0 if marks is None else len(marks[0])
        labels.append(f"{name} ({n} contact{'' if n == 1 else 's'})" if contacts else name)
    return frames, labels


def render_video(scene: Scene, rp: Replay, i: int, cam: Offscreen, contacts: bool = False,
                 stride: int = GIF_STRIDE) -> list[np.ndarray]:
    """World i's trajectory every `stride` steps as captioned frames ((H, W, 3) uint8 each)."""
    m, frames = rp.models[i], []
    for t in range(0, rp.qpos.shape[1], stride):
        q = rp.qpos[i, t]
        marks = _marks(scene, m, q) if contacts else None
        frames.append(caption(cam.rgb_at(m, q, marks),
                              f"{t * m.opt.timestep:.2f} s  {phase_at(rp.cfg, t)}"))
    return frames


def render_rollouts(scene: Scene, sizes, seeds, cfg: GraspConfig | None = None, out_dir=".", *,
                    gif: bool = False, contacts: bool = False, width: int = 320,
                    height: int = 240, names=None, camera: str = "grasp") -> list[dict]:
    """Replay the rollouts (sizes (B, 3) m, seeds (B,)) and write their pictures (write_pictures:
    out_dir/<name>.png and, with gif, <name>.gif; names default to phases_<size>_seed<seed>).
    Returns write_pictures' rows."""
    rp = replay_rollouts(scene, sizes, seeds, cfg)
    return write_pictures(scene, rp, out_dir, gif=gif, contacts=contacts, width=width,
                          height=height, names=names, camera=camera)


def write_pictures(scene: Scene, rp: Replay, out_dir, *, gif: bool = False,
                   contacts: bool = False, width: int = 320, height: int = 240, names=None,
                   camera: str = "grasp", which=None) -> list[dict]:
    """A phase strip per replayed rollout (out_dir/<name>.png) and, with gif, an animation
    (<name>.gif). which: indices of the rollouts to draw (default all); names: one file stem per
    drawn rollout (default phases_<size>_seed<seed>). Panels are width x height pixels; contacts
    draws hand-object contact points and normals. Returns per rollout {size, seed, success
    (MJX), c_success (C replay), failure (cause name), png, gif (path or None)}.
    """
    which = range(len(rp.seed)) if which is None else list(which)
    names = names or [f"phases_{size_tag(rp.size[i])}_seed{rp.seed[i]}" for i in which]
    if len(names) != len(which):
        raise ValueError(f"names: need {len(which)}, got {len(names)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    with Offscreen(rp.models[0], width, height, camera) as cam:
        for i, name in zip(which, names):
            frames, labels = render_phases(scene, rp, i, cam, contacts)
            title = (f"{object_text(scene, rp.size[i])}, seed {rp.seed[i]}, "
                     f"protocol {rp.cfg.protocol}: {verdict_text(rp, i)}")
            png = out_dir / f"{name}.png"
            phase_strip(frames, labels, title, bool(rp.mjx["success"][i])).save(png, optimize=True)
            path = None
            if gif:
                path = write_gif(render_video(scene, rp, i, cam, contacts), out_dir / f"{name}.gif",
                                 GIF_FPS)
            rows.append(dict(size=rp.size[i].tolist(), seed=int(rp.seed[i]),
                             success=bool(rp.mjx["success"][i]),
                             c_success=bool(rp.c["success"][i]),
                             failure=cause_names(rp.cfg)[int(rp.mjx["failure"][i])], png=png,
                             gif=path))
    return rows


def study_picks(rows: dict) -> list[tuple[np.ndarray, int, str]]:
    """From results.csv columns (read_results), per object size in order of appearance, the
    lowest seed that succeeded and the lowest that failed, where any: [(size (3,), seed,
    'success' | 'failure')]."""
    size = np.stack([rows["size_x"], rows["size_y"], rows["size_z"]], axis=1)
    return [(size[i], int(rows["seed"][i]), "success" if ok else "failure")
            for i, ok in pick_examples(rows["success"], np.round(size, 9), rows["seed"])]


def study_sample(rows: dict) -> tuple[np.ndarray, np.ndarray, int]:
    """The rollouts of a study that the sweep replays in MuJoCo C (its engine check, and the
    pictures): study_picks(rows) first, then the most fragile of the others (smallest
    |verdict_margin|, fragile ones first) up to the next multiple of MAX_WORLDS, the worlds
    that one padded recording batch simulates anyway. Returns (sizes (k, 3), seeds (k,),
    the number of picks)."""
    picks = study_picks(rows)
    if not picks:
        return np.zeros((0, 3)), np.zeros(0, np.int64), 0
    size = np.stack([rows["size_x"], rows["size_y"], rows["size_z"]], axis=1)
    chosen = {(tuple(np.round(s, 9)), int(k)) for s, k, _ in picks}
    rest = [i for i in range(len(rows["seed"]))
            if (tuple(np.round(size[i], 9)), int(rows["seed"][i])) not in chosen]
    if "verdict_margin" in rows and rest:
        key = np.abs(rows["verdict_margin"][rest]) - 2.0 * rows["fragile"][rest].astype(float)
        rest = [rest[j] for j in np.argsort(key, kind="stable")]
    fill = -len(picks) % MAX_WORLDS
    extra = rest[:fill] if "verdict_margin" in rows else []
    sizes = np.array([s for s, _, _ in picks] + [size[i] for i in extra])
    seeds = np.array([k for _, k, _ in picks] + [int(rows["seed"][i]) for i in extra])
    return sizes, seeds, len(picks)


def render_study(out, rows: dict, cfg: GraspConfig, scene: Scene | None = None,
                 replayed: Replay | None = None, recorded: dict | None = None) -> list[Path]:
    """The sweep's pictures: out/figures/phases_<size>_<success|failure>.png for the rollouts
    study_picks(rows) chooses. replayed: their replay (the first len(picks) rollouts of it),
    e.g. that of study_sample, instead of a new one; else recorded: {(size key, seed): (mjx
    row, recording row)} of rollouts the study recorded as it ran them (study.py), replayed
    without recording them again; the other picks are recorded now. Returns the paths written."""
    from mjxgrasp.model.scene import default_scene

    picks = study_picks(rows)
    if not picks:
        return []
    scene = scene or default_scene()
    if replayed is not None:
        names = [f"phases_{size_tag(s)}_{outcome}" for s, _, outcome in picks]
        done = write_pictures(scene, replayed, Path(out) / "figures", names=names,
                              which=range(len(picks)))
        return [r["png"] for r in done]
    recorded = recorded or {}
    names = {k: f"phases_{size_tag(s)}_{outcome}" for k, (s, _, outcome) in enumerate(picks)}
    have = [k for k, (s, seed, _) in enumerate(picks) if (pick_key(s), seed) in recorded]
    todo = [k for k in names if k not in have]
    done = []
    if have:
        rp = replay_sample(scene, cfg, np.array([picks[k][0] for k in have]),
                           np.array([picks[k][1] for k in have]), recorded)
        done += write_pictures(scene, rp, Path(out) / "figures", names=[names[k] for k in have])
    if todo:
        done += render_rollouts(scene, np.array([picks[k][0] for k in todo]),
                                np.array([picks[k][1] for k in todo]), cfg, Path(out) / "figures",
                                names=[names[k] for k in todo])
    return [r["png"] for r in done]


def pick_key(size) -> tuple:
    """A box size (3,) as the key study_picks and the study's recording agree on."""
    return tuple(np.round(np.asarray(size, np.float64), 9).tolist())


def main(argv=None) -> int:
    """python -m mjxgrasp.viz.render: phase strips (and GIFs) of chosen rollouts."""
    from mjxgrasp.compile_cache import enable_compilation_cache
    from mjxgrasp.model.scene import load_scene

    p = argparse.ArgumentParser(prog="python -m mjxgrasp.viz.render", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_sizes_option(p, default_note="the cracker box; each size gets every seed")
    p.add_argument("--seed", default="0", help="seeds, comma separated (default 0)")
    add_output_options(p, out_help="output folder (default .)", out_default=Path("."),
                       progress=False)
    p.add_argument("--gif", action="store_true", help="also write an animated GIF per rollout")
    p.add_argument("--contacts", action="store_true",
                   help="draw hand-object contact points and normals (into the object)")
    p.add_argument("--width", type=int, default=320, help="panel width, px (default 320)")
    p.add_argument("--height", type=int, default=240, help="panel height, px (default 240)")
    add_scene_options(p, objects=False)
    add_physics_options(p, protocol_default="lift")
    add_engine_options(p, impl_note="the recorded engine: MJX ('jax', 'warp', 'auto') or "
                       "MuJoCo C's closed loop ('c'); the replay is MuJoCo C's open loop either "
                       "way")
    a = p.parse_args(argv)
    try:
        sizes = sizes_of(a.sizes, CRACKER_BOX_SIZE)
        seeds = [int(s) for s in a.seed.split(",")]
        cfg = config_from_args(a)
    except ValueError as e:
        p.error(str(e))
    enable_compilation_cache()  # the sweep's: a second run skips the minutes-long compile
    size = np.repeat(sizes, len(seeds), axis=0)
    seed = np.tile(seeds, len(sizes))
    rows = render_rollouts(load_scene(hand=a.hand), size, seed, cfg, a.out, gif=a.gif,
                           contacts=a.contacts,
                           width=a.width, height=a.height)
    for r in rows:
        files = ", ".join(str(f) for f in (r["png"], r["gif"]) if f)
        print(f"{size_tag(r['size'])} seed {r['seed']}: "
              f"{'success' if r['success'] else 'failure: ' + r['failure']} "
              f"(C replay {'success' if r['c_success'] else 'failure'}) -> {files}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
