"""The phase bookkeeping of a grasp rollout, each rule written once for every engine: what the
verdicts (rollout.verdicts) read of the steps (rollout.SimState's accumulated fields).

Every engine fills the same record of a step, Readings: its hand-object contacts (HandContacts),
the fingertip sites, the object's frame and centre of mass (all of the state the step started
from: MuJoCo computes them in the step's forward pass) and the wrist's position after the step.
The MJX scan fills one per step (rollout.after_step), MuJoCo C fills T of them from its sensors
over the steps it recorded (sim/c_world.py), the C replay from its recorded configurations
(replay/crosscheck.c_verdicts).

Each rule below is a window (which steps of Timeline a phase reads) and a formula, in the array
module of its inputs (metrics/thresholds._xp: jax in the scan, numpy in MuJoCo C), and then
two forms of its reduction over the steps, side by side: `*_step` for the MJX scan (t a () step
index, the running value in the carry) and `*_over` for a recorded trajectory (readings of steps
0..T-1, T < Timeline.total where the world diverged), reduced at once. The windows and formulas
are shared by both forms, so the engines can only disagree through their physics.

  close    overshoot: each finger's progress; first_valid: the first step Algorithm 1 holds;
           tip_start_at, closing, step_length: the fingertips' start and path length
  judge    judge_at: the step whose contacts, fingertips and object are judged
  lift     rise: the object's rise from the judgement to the perturbation
  perturb  ref_at, object_position (hand-relative under "lift"), displacement: Algorithm 2's
           largest displacement from the perturbation's reference
  hold     holding, hand_count, free_run: the fewest contacts after the judgement and the
           longest contact-free run
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.config import GraspConfig
from mjxgrasp.metrics.checks import validate_grasp
from mjxgrasp.metrics.thresholds import _xp
from mjxgrasp.sim.contacts import HandContacts, finger_touching
from mjxgrasp.sim.phases import Timeline


class Readings(NamedTuple):
    """What the bookkeeping reads of a step, leading axes (T,) over a trajectory: con the
    hand-object contacts (N slots), tips (F, 3) m the fingertip sites, frame (3,) m the object
    body's origin, com (3,) m its centre of mass, hand (3,) m the wrist's qpos after the step."""

    con: HandContacts
    tips: jax.Array
    frame: jax.Array
    com: jax.Array
    hand: jax.Array


# ----------------------------------------------------------------------------- windows
# t: the step just taken (0-based); a reading "at" a step is the one after it.


def tip_start_at(tl: Timeline) -> int:
    """The step after which the fingertips' start of the close is read (the approach's last)."""
    return tl.close0 - 1


def judge_at(tl: Timeline) -> int:
    """The step whose readings are judged (the settle's last)."""
    return tl.judge - 1


def ref_at(tl: Timeline) -> int:
    """The step whose object position is the perturbation's reference (the one before it);
    the lift's rise is read there too."""
    return tl.pert0 - 1


def overshooting(tl: Timeline, t):
    """Steps in which a finger that does not touch the object overshoots."""
    return (t >= tl.overshoot0) & (t < tl.judge)


def closing(tl: Timeline, t):
    """Steps whose fingertip movement counts in the path length (close and settle)."""
    return (t >= tl.close0) & (t < tl.judge)


def validating(tl: Timeline, t):
    """Steps from which Algorithm 1 holding counts as the first valid step."""
    return t >= tl.close0


def perturbing(tl: Timeline, t):
    """Steps of the perturbation (Algorithm 2's displacement)."""
    return t >= tl.pert0


def holding(tl: Timeline, t):
    """Steps after the judgement (the hold's contact counts)."""
    return t >= tl.lift0


# ----------------------------------------------------------------------------- formulas


def overshoot_rate(cfg: GraspConfig, tl: Timeline) -> float:
    """Progress per step of a finger's overshoot (0..1 over the close's last steps)."""
    return 1.0 / max(1, cfg.close_steps - tl.n_close)


def overshoot(cfg: GraspConfig, tl: Timeline, t, alpha, touching):
    """(F,) each finger's overshoot progress after step t, from alpha before it and touching
    (F,) bool (the step's contacts): a finger not touching moves on, up to 1."""
    xp = _xp(alpha, touching)
    return xp.where(overshooting(tl, t) & ~touching,
                    xp.minimum(alpha + overshoot_rate(cfg, tl), 1.0), alpha)


def valid_step(tl: Timeline, t, valid):
    """The first valid step's value (t + 1) where step t's contacts pass Algorithm 1 (valid)
    inside the window, else -1."""
    xp = _xp(t, valid)
    return xp.where(valid & validating(tl, t), t + 1, -1)


def step_length(tips, prev):
    """(..., F) m: each fingertip's movement over a step, from prev (..., F, 3) to tips."""
    return _xp(tips, prev).linalg.norm(tips - prev, axis=-1)


def path_step(tl: Timeline, t, tips, prev):
    """(..., F) m: what step t adds to the path length (0 outside the close and settle)."""
    c = closing(tl, t)
    return _xp(tips, prev).where(c if np.ndim(c) == 0 else c[:, None], step_length(tips, prev),
                                 0.0)


def close_path(tl: Timeline, tips):
    """(judge - close0, F, 3) m: the fingertips after each step of the close and settle (the
    trajectory GraspResult records) from the fingertips of every step (T, F, 3); zeros for
    the steps past T (numpy)."""
    path = tips[tl.close0:tl.judge]
    n = tl.judge - tl.close0
    if len(path) == n:
        return path
    out = np.zeros((n,) + tips.shape[1:])
    out[:len(path)] = path
    return out


def object_position(cfg: GraspConfig, frame, hand):
    """The object position the perturbation's displacement is measured in: relative to the
    wrist under the "lift" protocol (the hand holds it up), the world's under "paper"."""
    return frame - hand if cfg.protocol == "lift" else frame


def rise(z_ref, z_judged):
    """m: the object's rise, its height at ref_at less its height when judged."""
    return z_ref - z_judged


def displacement(tl: Timeline, t, rel, ref):
    """m: the distance of object_position rel from the reference ref in step t, 0 before the
    perturbation."""
    xp = _xp(rel, ref)
    return xp.where(perturbing(tl, t), xp.linalg.norm(rel - ref, axis=-1), 0.0)


def hand_count(con: HandContacts):
    """int32: the hand-object contacts of a step (of each step of a trajectory)."""
    return _xp(con.mask).sum(con.mask, axis=-1, dtype=np.int32)


def contact_free(tl: Timeline, t, n_hand):
    """bool: step t is after the judgement and the hand touches the object nowhere."""
    return holding(tl, t) & (n_hand == 0)


def free_run(run, free):
    """The contact-free run up to a step: one more than the step before's where free, else 0."""
    return _xp(run, free).where(free, run + 1, 0)


# ----------------------------------------------------------------------------- MJX: per step
# Each reads the carry before the step (s: rollout.SimState) and returns its new fields.


def close_step(cfg: GraspConfig, tl: Timeline, n_fingers: int, s, r: Readings, t) -> dict:
    """The close: overshoot progress, first valid step and the fingertips' start and path."""
    alpha = overshoot(cfg, tl, t, s.alpha, finger_touching(r.con, n_fingers))
    valid = validate_grasp(r.con.pos, r.con.normal, r.con.mask, cfg).valid
    first_valid = jnp.where(s.first_valid < 0, valid_step(tl, t, valid), s.first_valid)
    return dict(alpha=alpha, first_valid=first_valid, tip_prev=r.tips,
                tip_start=jnp.where(t == tip_start_at(tl), r.tips, s.tip_start),
                path_len=s.path_len + path_step(tl, t, r.tips, s.tip_prev))


def judge_step(tl: Timeline, s, r: Readings, t) -> dict:
    """The judgement: the contacts, fingertips and object read at judge_at."""
    at = t == judge_at(tl)
    return dict(tip_judge=jnp.where(at, r.tips, s.tip_judge),
                judge_pos=jnp.where(at, r.con.pos, s.judge_pos),
                judge_normal=jnp.where(at, r.con.normal, s.judge_normal),
                judge_mask=jnp.where(at, r.con.mask, s.judge_mask),
                judge_force=jnp.where(at, r.con.force, s.judge_force),
                judge_center=jnp.where(at, r.com, s.judge_center),
                z_lift0=jnp.where(at, r.frame[2], s.z_lift0))


def perturb_step(cfg: GraspConfig, tl: Timeline, s, r: Readings, t) -> dict:
    """The lift's rise and the perturbation's reference and largest displacement."""
    rel = object_position(cfg, r.frame, r.hand)
    at_ref = t == ref_at(tl)
    ref = jnp.where(at_ref, rel, s.ref)
    return dict(rise=jnp.where(at_ref, rise(r.frame[2], s.z_lift0), s.rise), ref=ref,
                max_disp=jnp.maximum(s.max_disp, displacement(tl, t, rel, ref)))


def hold_step(tl: Timeline, s, r: Readings, t) -> dict:
    """After the judgement: the fewest hand-object contacts (0: the object was let go and caught
    again, a grip the engines may not share) and the longest contact-free run (one step is
    contact chatter, more is not)."""
    n_hand = hand_count(r.con)
    lost_run = free_run(s.lost_run, contact_free(tl, t, n_hand))
    return dict(hold_contacts=jnp.where(holding(tl, t), jnp.minimum(s.hold_contacts, n_hand),
                                        s.hold_contacts),
                lost_run=lost_run, lost_steps=jnp.maximum(s.lost_steps, lost_run))


# ----------------------------------------------------------------------------- over a trajectory
# Readings of steps 0..T-1 (numpy); a reading at a step past T (a diverged world) is the
# carry's initial value, as in the scan, whose carry stops changing there.


def _at(a: np.ndarray, step: int, default):
    return a[step].copy() if 0 <= step < len(a) else default


def first_valid_over(cfg: GraspConfig, tl: Timeline, con: HandContacts) -> int:
    """valid_step's first value over the steps (-1 if none). Only steps with min_contacts
    contacts can pass Algorithm 1: those are validated in order, 64 steps first and twice as
    many each time after, up to the first valid one (each step's verdict is its own)."""
    t = np.arange(len(con.mask))
    rows = np.flatnonzero(validating(tl, t) & (hand_count(con) >= cfg.min_contacts))
    start, chunk = 0, 64
    while start < len(rows):
        ix = rows[start:start + chunk]
        v = valid_step(tl, ix, validate_grasp(con.pos[ix], con.normal[ix], con.mask[ix],
                                              cfg).valid)
        hit = v[v >= 0]
        if hit.size:
            return int(hit[0])
        start, chunk = start + chunk, 2 * chunk
    return -1


def close_over(cfg: GraspConfig, tl: Timeline, r: Readings, tips0: np.ndarray) -> dict:
    """close_step's results (but alpha, which the closed loop steps with) over the steps;
    tips0 (F, 3) the fingertips before the first step."""
    t = np.arange(len(r.tips))
    prev = np.concatenate([tips0[None], r.tips[:-1]])
    return dict(first_valid=first_valid_over(cfg, tl, r.con),
                tip_start=_at(r.tips, tip_start_at(tl), tips0),
                path_len=path_step(tl, t, r.tips, prev).sum(axis=0))


def judged_over(tl: Timeline, r: Readings, tips0: np.ndarray) -> dict:
    """judge_step's results: judge (pos, normal, finger, force) of the contacts at judge_at
    (None: none, or not reached), tip_judge, judge_center and z_lift0."""
    j = judge_at(tl)
    judge = None
    if j < len(r.tips) and r.con.mask[j].any():
        keep = r.con.mask[j]
        judge = (r.con.pos[j, keep], r.con.normal[j, keep], r.con.finger[j, keep],
                 r.con.force[j, keep])
    return dict(judge=judge, tip_judge=_at(r.tips, j, tips0),
                judge_center=_at(r.com, j, np.zeros(3)), z_lift0=_at(r.frame[:, 2], j, 0.0))


def rise_over(tl: Timeline, z: np.ndarray) -> float:
    """perturb_step's rise from the object heights z (T,) of the steps: 0 if ref_at was not
    reached; the height at judge_at counts only before ref_at (the scan reads its carry
    before the step, so under "paper", where both are one step, the height itself)."""
    j, p = judge_at(tl), ref_at(tl)
    if p >= len(z):
        return 0.0
    return float(rise(z[p], _at(z, j, 0.0) if j < p else 0.0))


def max_displacement_over(cfg: GraspConfig, tl: Timeline, frame: np.ndarray,
                          hand: np.ndarray) -> float:
    """perturb_step's max_disp from the object frames (T, 3) and wrist positions (T, 3)."""
    rel = object_position(cfg, frame, hand)
    t = np.arange(len(rel))
    ref = _at(rel, ref_at(tl), np.zeros(3))
    return float(displacement(tl, t, rel, ref).max(initial=0.0))


def longest_free_run(free: np.ndarray) -> int:
    """The largest free_run over the steps (free (T,) bool), in closed form: a step's run is
    its distance from the last step that was not free."""
    t = np.arange(len(free))
    last = np.maximum.accumulate(np.where(free, -1, t)) if len(free) else t
    return int(np.where(free, t - last, 0).max(initial=0))


def hold_over(tl: Timeline, n_hand: np.ndarray) -> tuple[int | None, int]:
    """hold_step's (hold_contacts: None where no step is after the judgement, the carry's
    initial slot count; lost_steps) from each step's hand_count n_hand (T,) (steps outside
    `holding` are not read)."""
    t = np.arange(len(n_hand))
    after = holding(tl, t)
    hold = int(n_hand[after].min()) if after.any() else None
    return hold, longest_free_run(contact_free(tl, t, n_hand))


def carry_over(cfg: GraspConfig, tl: Timeline, r: Readings, tips0: np.ndarray) -> dict:
    """The carry's fields rollout.verdicts reads (but diverged) over a trajectory's Readings,
    with the judged contacts as judged_over's `judge`."""
    out = dict(close_over(cfg, tl, r, tips0), **judged_over(tl, r, tips0))
    hold, lost = hold_over(tl, hand_count(r.con))
    return dict(out, rise=rise_over(tl, r.frame[:, 2]),
                max_disp=max_displacement_over(cfg, tl, r.frame, r.hand),
                hold_contacts=hold, lost_steps=lost)
