"""MJX-JAX and MJX-Warp steps of the pose schedules (batch/engines' JaxEngine, and WarpEngine's
per-group reference): the worlds of engines/c.py in float32, batched and compiled.

Each world resets (Schedule.qpos, zero velocity, ctrl0, mocap0) and runs its U target updates
of `inner` steps; its end state (qpos, qvel, act, warmstart, time, ctrl, mocap) starts each of
its D directions: the approach runs once for the W worlds, the hold for the W x D worlds from
their end states (deterministic: the same as a restart). Both phases are one program: a scan
over K = max(U, C) segments, each setting the hand's mocap pose, the targets and the object's
wrench and taking its steps (a traced count, 0 in a padding segment), then recording the
object's pose and whether the state is trusted (thresholds.state_ok; Warp: no overflow).
Worlds go in chunks of n = min(batch_size, W x D), the last padded with repeats of real worlds:
on MJX-JAX one compile serves both phases and every chunk (on Warp, whose program compiles in
seconds and whose steps cost per world, the approach gets chunks of min(batch_size, W)).

MJX records every check; `holds` (CEngine's stop rule) then ends each direction at its first
failed or untrusted check (cut_at_stop): later checks repeat its pose and the direction is
diverged when that check was untrusted, so judge() and the causes are CEngine's (a slip is no
divergence, however fast the pushed object flies off after it). Trace.steps counts every step.

One compile per model structure: the mjx.Model and a fresh Data are arguments of the program,
not constants. MJX keeps some fields as static numpy (part of the compile key); those that
change with the object's scale and that a step does not read are zeroed (MJX-JAX: mesh_vert,
mesh_pos, geom_rbound_hfield; the hulls it collides are traced arrays. Warp: mesh_pos,
dof_length). MJX-Warp's kernels read mesh_vert, a static field that MJX-Warp's custom_vmap
flattens with the model (no tracer can stand in), so on Warp a new scale recompiles the XLA
program around the kernels (~3 s on the CPU; Warp's kernels are compiled once and cached).

What the fc scene (model/floating.py) needs that MJX does not do as MuJoCo C (mujoco-mjx 3.17,
tried on the scene and read in mujoco/mjx): elliptic cones, condim 4, impratio, the weld to a
mocap body, implicitfast, Newton and box or mesh-mesh convex collisions run on both, but
  * MJX-JAX has no noslip solver (it ignores noslip_iterations): it runs a copy of the model
    with noslip_iterations = 0. On the test's gripper C without noslip lets a held cube creep
    0.5 mm instead of 0.08 mm along the pads in the 2 s hold. MJX-Warp has MuJoCo's noslip
    (after Newton, under implicitfast) and keeps the scene's 2 iterations.
  * MJX-JAX's convex-convex collision (separating axes) falls back, at single steps, to one
    edge-edge point per pad where C keeps the four corners of a flat pad on a flat face (4 of
    500 steps of a hold): the cube slips ~0.6 mm at each. Object poses at the checks so end up
    within ~4 mm and ~2 degrees of C's (float64 MJX-JAX: the same jumps, C-without-noslip's
    creep between them); verdicts agreed (tests/test_pose_engines.py). MJX-Warp: C's poses to
    1e-7 m.
  * float32 (JAX's default): poses agree to a tolerance, not bit for bit.
  * MJX-Warp sizes its contact buffer and constraint rows per world (warp_backend.pair_capacity, or
    run's contacts / njmax); a world that overflows them is diverged.
prepare() raises SceneError for what MJX refuses (condim 1 with elliptic cones and margins on
mesh geoms in MJX-JAX, flexes, sleeping on Warp) and BackendError without warp-lang.
On the 2-core CPU: MJX-JAX compiles in 12-25 s (XLA; it varies between runs) after ~5-8 s of
tracing and steps ~0.6 ms a world; MJX-Warp's program compiles in ~3 s (Warp's kernels ~85 s
once, then cached in ~/.cache/warp) and steps ~2-3 ms a world.
"""

from __future__ import annotations

import collections
import copy
import functools
import threading
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjxgrasp import mjx_compat, xla
from mjxgrasp.batching import chunks
from mjxgrasp.errors import SceneError
from mjxgrasp.metrics.thresholds import state_ok
from mjxgrasp.sim import warp_backend
from mjxgrasp.sim.engines.base import Trace, cut_at_stop

class Backend(NamedTuple):
    """What differs between the two MJX backends here (JAX, WARP)."""

    label: str  # in messages: MJX-<label>
    warp: bool  # the worlds of a call share one contact buffer; sticky overflow bits
    noslip: bool  # runs MuJoCo's noslip solver (MJX-JAX has none)


JAX = Backend("JAX", warp=False, noslip=False)
WARP = Backend("Warp", warp=True, noslip=True)
# the Data fields a direction starts from (the state, the inputs held after the approach)
CARRY = ("qpos", "qvel", "act", "qacc_warmstart", "time", "ctrl", "mocap_pos", "mocap_quat")
# static numpy fields of mjx.Model that change with the object's scale (see the docstring)
JAX_ZEROED = ("mesh_vert", "mesh_pos")
JAX_ZEROED_IMPL = ("geom_rbound_hfield",)
WARP_ZEROED = ("mesh_pos",)  # read by flex collisions and contact sensors only
WARP_ZEROED_IMPL = ("dof_length",)  # read by sleeping only
_CACHE_SIZE = 8


class Prepared(NamedTuple):
    """A scene made ready for one impl: its mjx.Model (static fields that change with the
    object's scale but are not read zeroed), a fresh Data (Warp: one contact slot) and the
    buffers per world."""

    model: mjx.Model
    data: mjx.Data
    cap: warp_backend.Capacity


def _unsupported(backend: Backend, e: Exception) -> SceneError:
    msg = str(e)
    hint = "run it on MuJoCo C (impl='c')"
    if "condim=1" in msg:
        hint = "give every geom condim 3, 4 or 6 (FcPhysics.condim), or " + hint
    elif "margin" in msg:
        hint = "set the geoms' margin and gap to 0, or " + hint
    return SceneError(f"MJX-{backend.label} cannot simulate this "
                      f"scene: {msg or type(e).__name__}; {hint}")


def _zeroed(m: mjx.Model, public: tuple, private: tuple) -> mjx.Model:
    """m with the static fields `public` and `private` (of m's backend part) set to zeros."""
    m = m.replace(**{f: np.zeros_like(getattr(m, f)) for f in public})
    return mjx_compat.replace_model_impl(m, **{
        f: np.zeros_like(mjx_compat.model_impl_field(m, f)) for f in private})


def _prepare_jax(mj: mujoco.MjModel) -> Prepared:
    dev = jax.local_devices()[0]
    with jax.ensure_compile_time_eval():
        m = mjx.put_model(mj, device=dev)
        d = mjx.make_data(m)
    hfield = (mj.geom_type == int(mujoco.mjtGeom.mjGEOM_HFIELD)).any()
    m = _zeroed(m, JAX_ZEROED, () if hfield else JAX_ZEROED_IMPL)
    return Prepared(model=m, data=d, cap=warp_backend.Capacity(1, 0, 0))


def _prepare_warp(mj: mujoco.MjModel, contacts: int, njmax: int) -> Prepared:
    warp_backend.require_warp_model(mj, "MJX-Warp")
    cap = warp_backend.pair_capacity(mj, contacts, njmax)
    dev = jax.local_devices()[0]
    with jax.ensure_compile_time_eval():
        m = mjx_compat.silence_overflow_warnings(mjx.put_model(mj, impl="warp", device=dev))
        d = mjx_compat.warp_make_data(mj, cap.njmax, dev)
    m = _zeroed(m, WARP_ZEROED if mj.nflex == 0 and mj.nsensor == 0 else (), WARP_ZEROED_IMPL)
    return Prepared(model=m, data=d, cap=cap)


def engine_model(mj: mujoco.MjModel, backend: Backend) -> mujoco.MjModel:
    """The MjModel `backend` steps: a copy of `mj`, without noslip on MJX-JAX (it has none)."""
    out = copy.copy(mj)
    if not backend.noslip:
        out.opt.noslip_iterations = 0
    return out


_prepared: collections.OrderedDict = collections.OrderedDict()
_lock = threading.Lock()


def prepare(scene, backend: Backend, contacts: int = 0, njmax: int = 0) -> Prepared:
    """Prepared of scene.mj_model for `backend` (kept for the last few models); Warp's
    buffers: `contacts` slots and `njmax` rows per world (0: warp_backend.pair_capacity's).
    SceneError or BackendError where MJX cannot run it."""
    key = (id(scene.mj_model), backend, int(contacts), int(njmax))
    with _lock:
        if key in _prepared:
            _prepared.move_to_end(key)
            return _prepared[key][1]
    mj = engine_model(scene.mj_model, backend)
    try:
        p = _prepare_warp(mj, contacts, njmax) if backend.warp else _prepare_jax(mj)
    except NotImplementedError as e:
        raise _unsupported(backend, e) from e
    with _lock:
        _prepared[key] = (scene.mj_model, p)  # the model is kept so its id stays unique
        while len(_prepared) > _CACHE_SIZE:
            _prepared.popitem(last=False)
    return p


class Statics(NamedTuple):
    """What a program closes over: the backend, the scene's indices and the buffers per world."""

    warp: bool  # Backend.warp
    hand_mocap: int
    obj_body: int
    obj_qpos: int
    cap: warp_backend.Capacity


def _world(st: Statics, m: mjx.Model, d0: mjx.Data, nsteps, state, hpos, hquat, ctrl, force):
    """One world: from `state` (CARRY fields), K segments of nsteps[k] steps with the hand's
    mocap pose hpos[k], hquat[k], targets ctrl[k] and the object's wrench `force` (6,).
    state["overflow"] () bool: a buffer overflowed before (Warp). Returns (object pose (K, 7),
    untrusted (K,) bool, end state)."""
    state = dict(state)
    over0 = state.pop("overflow")
    d = d0.replace(**state)
    d = d.replace(xfrc_applied=d.xfrc_applied.at[st.obj_body].set(force))
    warp = st.warp

    def segment(carry, x):
        d, over = carry
        n, p, q, c = x
        d = d.replace(mocap_pos=d.mocap_pos.at[st.hand_mocap].set(p),
                      mocap_quat=d.mocap_quat.at[st.hand_mocap].set(q), ctrl=c)

        d = jax.lax.fori_loop(0, n, lambda _, dk: mjx.step(m, dk), d)
        if warp:  # MuJoCo Warp's overflow bits stay set until the Data is made anew
            over = over | warp_backend.buffer_overflow(d)
        bad = ~state_ok(d.qpos, d.qvel) | over
        return (d, over), (d.qpos[st.obj_qpos:st.obj_qpos + 7], bad)

    (d, over), (poses, bad) = jax.lax.scan(segment, (d, over0), (nsteps, hpos, hquat, ctrl))
    return poses, bad, {**{f: getattr(d, f) for f in CARRY}, "overflow": over}


@functools.lru_cache(maxsize=16)
def program(st: Statics):
    """The compiled chunk program of `st`: (model, fresh Data, nsteps (K,), state {CARRY and
    "overflow": (n, ...)}, hand_pos (n, K, 3), hand_quat (n, K, 4), ctrl (n, K, nu), force
    (n, 6)) -> (object poses (n, K, 7), untrusted (n, K), end state)."""

    def run(m, d0, nsteps, state, hpos, hquat, ctrl, force):
        if st.warp:
            d0 = mjx_compat.grow_contacts(d0, st.cap.of_worlds(force.shape[0]).contact_slots)

        def one(s, p, q, c, f):
            return _world(st, m, d0, nsteps, s, p, q, c, f)

        return jax.vmap(one)(state, hpos, hquat, ctrl, force)

    return xla.jit(run, stage=True)


def _pad_k(x: np.ndarray, k: int) -> np.ndarray:
    """(W, U, ...) inputs padded to (W, k, ...) with their last update (steps 0 there)."""
    if x.shape[1] == k:
        return x
    return np.concatenate([x, np.repeat(x[:, -1:], k - x.shape[1], axis=1)], axis=1)


def _run_phase(fn, p: Prepared, nsteps: np.ndarray, state: dict, hpos, hquat, ctrl, force,
               n: int):
    """The program over every world of one phase in chunks of n (numpy in and out)."""
    dt = p.data.qpos.dtype
    out = []
    for idx, real in chunks(force.shape[0], n):
        res = fn(p.model, p.data, jnp.asarray(nsteps, jnp.int32),
                 {k: jnp.asarray(v[idx], dt if v.dtype.kind == "f" else v.dtype)
                  for k, v in state.items()},
                 *(jnp.asarray(a[idx], dt) for a in (hpos, hquat, ctrl, force)))
        out.append(jax.tree_util.tree_map(lambda a, r=real: np.asarray(a)[:r], res))
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *out)


def _reset_state(m: mujoco.MjModel, s) -> dict:
    W = s.n_worlds
    return dict(qpos=s.qpos, qvel=np.zeros((W, m.nv)), act=np.zeros((W, m.na)),
                qacc_warmstart=np.zeros((W, m.nv)), time=np.zeros(W), ctrl=s.ctrl0,
                mocap_pos=s.mocap_pos0, mocap_quat=s.mocap_quat0, overflow=np.zeros(W, bool))


def statics(scene, backend: Backend, contacts: int = 0, njmax: int = 0) -> Statics:
    """The key of the program that runs `scene` (program(statics)); contacts, njmax: prepare's."""
    return Statics(backend.warp, int(scene.hand_mocap), int(scene.obj_body),
                   int(scene.obj_qpos), prepare(scene, backend, contacts, njmax).cap)


def run(scene, s, backend: Backend, batch_size: int, contacts: int = 0, njmax: int = 0,
        holds=None) -> Trace:
    """The Trace of schedule `s` on `scene`: batch_size most worlds per call; contacts, njmax:
    MJX-Warp's contact slots and constraint rows per world (0: warp_backend.pair_capacity's,
    enough for every pair; a world that needs more is diverged); holds: CEngine's stop rule
    (cut_at_stop)."""
    p = prepare(scene, backend, contacts, njmax)
    fn = program(statics(scene, backend, contacts, njmax))
    m = scene.mj_model
    W, D, C, U = s.n_worlds, s.force.shape[1], s.n_checks, s.ctrl.shape[1]
    K, n = max(U, C), min(int(batch_size), W * D)
    # MJX-JAX: one chunk size for both phases, so one (long) compile; MJX-Warp compiles in
    # seconds (Warp caches its kernels) and steps at a cost per world: a size per phase
    na = min(int(batch_size), W) if backend.warp else n
    sl = slice(scene.obj_qpos, scene.obj_qpos + 7)
    ns = np.zeros(K, np.int32)
    ns[:U] = s.inner
    _, _, end = _run_phase(fn, p, ns, _reset_state(m, s), _pad_k(s.hand_pos, K),
                           _pad_k(s.hand_quat, K), _pad_k(s.ctrl, K), np.zeros((W, 6)), na)
    rep = {k: np.repeat(v, D, axis=0) for k, v in end.items()}
    hp = np.repeat(rep["mocap_pos"][:, scene.hand_mocap][:, None], K, axis=1)
    hq = np.repeat(rep["mocap_quat"][:, scene.hand_mocap][:, None], K, axis=1)
    hc = np.repeat(rep["ctrl"][:, None], K, axis=1)
    ns = np.zeros(K, np.int32)
    ns[:C] = s.check_every
    poses, bad, _ = _run_phase(fn, p, ns, rep, hp, hq, hc, s.force.reshape(W * D, 6), n)
    poses = poses[:, :C].reshape(W, D, C, 7).astype(np.float64)
    bad = bad[:, :C].reshape(W, D, C)
    start = s.qpos[:, sl].copy()
    ref = start + np.r_[s.ref_offset, 0, 0, 0, 0]
    checks, diverged = cut_at_stop(ref, poses, bad, holds)
    return Trace(start=start, checks=checks, diverged=diverged,
                 approach_qpos=end["qpos"].astype(np.float64),
                 approach_qvel=end["qvel"].astype(np.float64),
                 steps=W * s.approach_steps + W * D * s.hold_steps)
