"""One grasp attempt in MJX, written for a single world; evaluate.py vmaps it over worlds.

Phases (steps at 240 Hz, lengths from GraspConfig):
  approach  fingers open to the pre-grasp pose, then the wrist descends onto its pre-grasp pose
  close     fingertips follow straight lines to their squeeze targets (IK waypoints); a finger
            that got there without touching the object keeps going inward, up to max_overshoot
  settle    the squeeze is held; at its end the grasp is judged (Algorithm 1, metrics)
  lift      ("lift" protocol) the wrist rises lift_height, then holds
  perturb   Algorithm 2: a force U(-F, F)^3 on the object each step
Everything runs in one loop; the phase is a function of the step index (phases.py). A step is
step_inputs, mjx.step, then after_step: the divergence check, the step's readings and one piece
per phase (close, judge, lift and perturbation, hold: sim/bookkeeping.py's per-step rules, which
MuJoCo C and its replay apply over their recorded steps), each reading the carry before the step. The six-axis force
test (wrench.py) then starts from the final state: under force_layout="sequential" as steps of
the same loop (force_sequential.py), else compiled apart (force_test.py's `force_test_stage`).
Under impl="warp" the IK and plan use the MJX-JAX model and the steps an MJX-Warp one
(warp_backend.py: contacts of all worlds in one buffer, overflow reporting).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from mjxgrasp.config import GraspConfig
from mjxgrasp.grasp import planner
from mjxgrasp.grasp.plan import plan_and_solve
from mjxgrasp.metrics.checks import validate_grasp
from mjxgrasp.metrics.failures import judge
from mjxgrasp.metrics.quality import ferrari_canny
from mjxgrasp.metrics.thresholds import lift_passed, perturbation_passed, state_ok
from mjxgrasp.model.scene import Scene, resting_object_qpos
from mjxgrasp.sim import bookkeeping as bk
from mjxgrasp.sim.contacts import hand_contacts
from mjxgrasp.sim import force_sequential as fst
from mjxgrasp.sim.phases import Timeline, controls, perturbation
from mjxgrasp.sim.stepper import JaxStepper, WarpStepper
from mjxgrasp.sim.state import START_FIELDS
from mjxgrasp.sim.warp_backend import WarpSim


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SimState:
    """The scan's carry for one world: MJX Data and what the verdicts accumulate.

    F fingers, N contact slots of the world (the model's, or MJX-Warp's per-world hand slots).
    The last three fields exist under impl="warp" only (None under "jax")."""

    d: mjx.Data
    alpha: jax.Array  # (F,) overshoot progress of each finger, 0..1
    diverged: jax.Array  # () bool: a non-finite or too fast state (or an overflow) so far
    first_valid: jax.Array  # () int32: steps until Algorithm 1 first held in the close, -1 never
    tip_prev: jax.Array  # (F, 3) m: fingertip sites after the previous step
    tip_start: jax.Array  # (F, 3) m: fingertips when the close began
    path_len: jax.Array  # (F,) m: fingertip path length through close and settle
    tip_judge: jax.Array  # (F, 3) m: fingertips when the grasp is judged
    judge_pos: jax.Array  # (N, 3) m: hand-object contacts when judged
    judge_normal: jax.Array  # (N, 3): their normals, into the object
    judge_mask: jax.Array  # (N,) bool: which slots are contacts
    judge_force: jax.Array  # (N,) N: their normal forces
    judge_center: jax.Array  # (3,) m: the object's centre of mass when judged
    z_lift0: jax.Array  # () m: object height when judged
    rise: jax.Array  # () m: object rise from the judgement to the perturbation
    ref: jax.Array  # (3,) m: object position (relative to the hand under "lift") before it
    max_disp: jax.Array  # () m: largest displacement from ref during the perturbation
    hold_contacts: jax.Array  # () int32: fewest hand-object contacts after the judgement
    lost_run: jax.Array  # () int32: consecutive steps up to now with no hand-object contact
    lost_steps: jax.Array  # () int32: longest such run after the judgement
    overflow: jax.Array | None = None  # () bool: a MJX-Warp buffer overflowed
    peak_contacts: jax.Array | None = None  # () int32: most contacts of the world in a step
    peak_rows: jax.Array | None = None  # () int32: most constraint rows in a step

    replace = dataclasses.replace


@dataclasses.dataclass(frozen=True)
class Loop:
    """What one world's steps read besides the carry: its scene, config and plan (traced arrays
    of this world), the backend's stepper and the static facts of the model."""

    scene: Scene
    cfg: GraspConfig
    backend: object  # JaxStepper or WarpStepper
    plan: dict
    path: jax.Array  # (K+2, J) rad
    ik: dict
    key: jax.Array  # the world's PRNG key (perturbation forces)
    dtype: object
    pyramidal: bool  # the model's friction cone (static: the physics profile)

    @property
    def tl(self) -> Timeline:
        return Timeline.of(self.cfg)


def initial_state(lp: Loop, m: mjx.Model, size: jax.Array) -> tuple[SimState, jax.Array]:
    """(the carry before the first step, its qpos (nq,)): hand open at the plan's start, the
    object resting on the table."""
    scene, plan, dt = lp.scene, lp.plan, lp.dtype
    wrist_start, obj_q = plan["wrist_start"], scene.object_qpos
    qpos0 = jnp.asarray(scene.home_qpos, dt)
    qpos0 = qpos0.at[scene.wrist_qpos].set(wrist_start)
    qpos0 = qpos0.at[scene.finger_qpos].set(plan["q_open"])
    qpos0 = qpos0.at[obj_q:obj_q + 7].set(resting_object_qpos(size))
    d0 = lp.backend.empty(scene, m)
    d0 = d0.replace(qpos=qpos0, ctrl=d0.ctrl.at[scene.wrist_act].set(wrist_start)
                    .at[scene.finger_act].set(plan["q_open"]))
    d0 = lp.backend.start(m, d0)  # the fingertip sites of the initial state
    tips0 = d0.site_xpos[scene.tip_site]
    zeros_f = jnp.zeros(scene.hand.n_fingers, dt)
    n_con = lp.backend.slots(d0)
    return SimState(
        **lp.backend.initial(),
        d=d0, alpha=zeros_f, diverged=jnp.array(False), first_valid=jnp.array(-1, jnp.int32),
        tip_prev=tips0, tip_start=tips0, path_len=zeros_f, tip_judge=tips0,
        judge_pos=jnp.zeros((n_con, 3), dt), judge_normal=jnp.zeros((n_con, 3), dt),
        judge_mask=jnp.zeros(n_con, bool), judge_force=jnp.zeros(n_con, dt),
        judge_center=jnp.zeros(3, dt),
        z_lift0=jnp.zeros((), dt), rise=jnp.zeros((), dt), ref=jnp.zeros(3, dt),
        max_disp=jnp.zeros((), dt), hold_contacts=jnp.array(n_con, jnp.int32),
        lost_run=jnp.zeros((), jnp.int32), lost_steps=jnp.zeros((), jnp.int32),
    ), qpos0


def step_inputs(lp: Loop, s: SimState, t):
    """(Data to step, ctrl, force on the object) at rollout step t."""
    scene = lp.scene
    q_cmd, w_cmd = controls(lp.cfg, scene.hand, lp.plan, lp.path, lp.ik, t, s.alpha)
    ctrl = s.d.ctrl.at[scene.finger_act].set(q_cmd).at[scene.wrist_act].set(w_cmd)
    force = perturbation(lp.cfg, lp.key, t, lp.dtype)
    return s.d.replace(ctrl=ctrl, xfrc_applied=s.d.xfrc_applied.at[scene.object_body, :3].set(
        force)), ctrl, force


class Stepped(NamedTuple):
    """A step's outcome that every phase reads: the Data after it and its readings
    (bookkeeping.Readings: hand-object contacts, fingertips, object, wrist)."""

    d: mjx.Data
    r: bk.Readings


def _trust(lp: Loop, s: SimState, d_new: mjx.Data) -> tuple[dict, Stepped]:
    """The divergence check: (carry fields diverged and the backend's, the step with a diverged
    world frozen at its last finite state, so that nothing non-finite spreads)."""
    ok = state_ok(d_new.qpos, d_new.qvel)
    extra, trusted, slots = lp.backend.after_step(lp.scene, s, d_new)
    if trusted is not None:
        ok = ok & trusted
    diverged = s.diverged | ~ok
    d_new = lp.backend.freeze(d_new, s.d, diverged)
    scene, obj_b = lp.scene, lp.scene.object_body
    r = bk.Readings(con=hand_contacts(scene, d_new, slots, lp.pyramidal),
                    tips=d_new.site_xpos[scene.tip_site], frame=d_new.xpos[obj_b],
                    com=d_new.xipos[obj_b], hand=d_new.qpos[scene.wrist_qpos])
    return dict(extra, diverged=diverged), Stepped(d_new, r)


def after_step(lp: Loop, s: SimState, t, d_new: mjx.Data) -> SimState:
    """The carry after rollout step t stepped s.d to d_new: every phase's piece (bookkeeping.py's
    *_step rules) reads the carry before the step (s), so their order does not matter."""
    trust, x = _trust(lp, s, d_new)
    tl, cfg, r = lp.tl, lp.cfg, x.r
    return SimState(d=x.d, **trust, **bk.close_step(cfg, tl, lp.scene.hand.n_fingers, s, r, t),
                    **bk.judge_step(tl, s, r, t), **bk.perturb_step(cfg, tl, s, r, t),
                    **bk.hold_step(tl, s, r, t))


def rollout(scene: Scene, m: mjx.Model, size: jax.Array, seed: jax.Array, cfg: GraspConfig,
            record_controls: bool = False, planned=None, sim: WarpSim | None = None,
            force_on: jax.Array | None = None):
    """Run one grasp attempt; returns a dict of per-world results (see batch.result.GraspResult).

    `planned` is plan_and_solve's output for this world when it was computed beforehand
    (evaluate.py does, in a separately compiled stage); None computes it here.
    With `sim` (impl="warp") `m` is this world's MJX-Warp model and `planned` is required (the
    planning stage computes it); the dict then also holds `overflow` () bool:
    a contact or constraint buffer overflowed (see warp_backend); such a world is diverged.
    `final_state` (a dict of the Data fields qpos, qvel, act, qacc_warmstart, time, ctrl) is
    where the force test (sim/force_test.py) starts; cfg.force_test is not read here.
    With `force_on` (a traced () bool; impl="jax") the loop goes on with the six-axis force test
    of a world that holds its object, when force_on, as steps of the same loop
    (force_sequential.py), and the dict also holds `force_margin` (6,) N and `wrench_test_passed` () bool (0 / False
    where the test did not run): one compile serves configs with and without the test.

    With record_controls (static) the dict also holds what a replay in MuJoCo C needs:
    `qpos0` (nq,), `ctrl` (T, nu) and `force` (T, 3), the force on the object at each step, and
    `object_pos` (T, 3), the object's position after each step (for comparing trajectories).
    """
    if sim is not None and planned is None:
        raise ValueError("rollout: sim (impl='warp') needs `planned` (plan_and_solve on the "
                         "MJX-JAX model)")
    if sim is not None and force_on is not None:
        raise ValueError("rollout: force_on (the force test as steps of the rollout) is "
                         "impl='jax' only")
    scene = planner.strategy_scene(scene, cfg.grasp_strategy)
    plan, path, ik = plan_and_solve(scene, m, size, cfg) if planned is None else planned
    lp = Loop(scene=scene, cfg=cfg, backend=JaxStepper() if sim is None else WarpStepper(sim),
              plan=plan, path=path, ik=ik, key=jax.random.PRNGKey(seed), dtype=size.dtype,
              pyramidal=int(m.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL))
    state0, qpos0 = initial_state(lp, m, size)
    s, ys, final, forced = _loop(lp, m, state0, record_controls, force_on)
    tips = ys[0] if record_controls else ys
    out = verdicts(scene, cfg, plan, ik, s, bk.close_path(lp.tl, tips),
                   m.geom_friction[scene.object_geom, 0], size)
    if sim is not None:
        out.update(overflow=s.overflow, peak_contacts=s.peak_contacts, peak_rows=s.peak_rows)
    if forced is not None:
        out.update(forced)
    out["final_state"] = final
    if record_controls:
        out.update(qpos0=qpos0, ctrl=ys[1], force=ys[2], object_pos=ys[3])
    return out


def _held(cfg: GraspConfig, s: SimState) -> jax.Array:
    """The force test applies to the world of carry s (force_sequential.holds_object)."""
    return fst.holds_object(cfg, lift_passed(cfg, s.rise, s.diverged), s.diverged)


def _loop(lp: Loop, m: mjx.Model, state0: SimState, record_controls: bool,
          force_on: jax.Array | None) -> tuple:
    """The rollout's steps from state0: (the final carry, the per-step outputs (fingertips
    (T, F, 3), with record_controls a tuple (fingertips, ctrl, force, object position)), the
    state the force test starts from, and with force_on the force test's outputs
    {force_margin, wrench_test_passed}, else None). Without force_on a lax.scan of the
    protocol's steps, with it force_sequential's loop, which goes on with the force test."""
    cfg, total, obj_q = lp.cfg, lp.tl.total, lp.scene.object_qpos

    def after(s: SimState, t, d_new, ctrl, force):
        """(carry, per-step outputs) after rollout step t stepped s.d to d_new."""
        new = after_step(lp, s, t, d_new)
        obj_now = new.d.qpos[obj_q:obj_q + 3]
        return new, (new.tip_prev, ctrl, force, obj_now) if record_controls else new.tip_prev

    def step(s: SimState, t):
        d_in, ctrl, force = step_inputs(lp, s, t)
        return after(s, t, mjx.step(m, d_in), ctrl, force)

    if force_on is None:
        s, ys = jax.lax.scan(step, state0, jnp.arange(total, dtype=jnp.int32))
        # what the force test (compiled apart) starts from; ctrl stays as last applied
        return s, ys, {f: getattr(s.d, f) for f in START_FIELDS}, None
    s, fs, ys = fst.with_force_test(lp.scene, cfg, m, total, state0,
                                     functools.partial(step_inputs, lp), after,
                                     functools.partial(_held, cfg), force_on)
    ran = force_on & _held(cfg, s)
    return s, ys, fs.start, dict(force_margin=jnp.where(ran, fs.margin, 0.0),
                                 wrench_test_passed=ran & jnp.all(fs.passed))


def verdicts(scene: Scene, cfg: GraspConfig, plan: dict, ik: dict, c: SimState,
             traj: jax.Array, friction: jax.Array, size: jax.Array) -> dict:
    """The per-world results (GraspResult's fields) from the final carry (the fields of c that
    the bookkeeping accumulates; d, alpha and the running ones are not read), the fingertip
    path over close and settle traj (judge - close0, F, 3) m and the object's sliding friction
    (): what every engine's rollout ends with (MJX here, MuJoCo C in c_rollout.py)."""
    unit = validate_grasp(c.judge_pos, c.judge_normal, c.judge_mask, cfg)
    weighted = validate_grasp(c.judge_pos, c.judge_normal, c.judge_mask, cfg,
                              weights=c.judge_force)
    grasp_valid = weighted.valid if cfg.normal_weighting == "force" else unit.valid
    diverged = c.diverged
    perturbed_ok = perturbation_passed(cfg, c.max_disp, diverged)
    err_xyz = c.tip_judge - plan["contact"]
    err = jnp.linalg.norm(err_xyz, axis=-1)
    moved = jnp.linalg.norm(c.tip_judge - c.tip_start, axis=-1)
    lifted = lift_passed(cfg, c.rise, diverged)
    # Ferrari-Canny Q1 of the judged contacts at the configured friction; torques are scaled
    # by the object's circumscribed radius so Q1 is comparable across object sizes.
    radius = jnp.linalg.norm(size) / 2 if scene.object_shape == "box" else scene.shape.rbound(size)
    q1 = ferrari_canny(c.judge_pos, c.judge_normal, c.judge_mask,
                       friction=friction, center=c.judge_center,
                       radius=radius)
    out = dict(
        reach_success=err < cfg.reach_threshold,
        ik_converged=ik["converged"],
        ik_residual=ik["residual"],
        plan_usable=ik["usable"],
        contact_count=unit.count,
        contact_spread=unit.spread,
        normal_sum_norm=unit.normal_sum_norm,
        normal_sum_norm_force=weighted.normal_sum_norm,
        grasp_valid=grasp_valid,
        perturbation_passed=perturbed_ok,
        max_displacement=c.max_disp,
        lift_passed=lifted,
        object_rise=c.rise,
        diverged=diverged,
        first_valid_step=c.first_valid,
        q1=jnp.where(diverged, 0.0, q1),
        hold_contacts=c.hold_contacts,
        contact_lost_steps=c.lost_steps,
        fingertip_error=err,
        fingertip_error_xyz=err_xyz,
        total_movement=c.path_len,
        movement_efficiency=moved / (c.path_len + 1e-6),
        judge_contacts=(c.judge_pos, c.judge_normal, c.judge_mask),
    )
    out["success"], out["failure"] = judge(out, cfg)  # failures.py: the checks of cfg
    # Recorded always (evaluate_grasp drops it unless asked) so that one compiled function
    # serves both settings of record_trajectory.
    out["trajectory"] = traj
    return out
