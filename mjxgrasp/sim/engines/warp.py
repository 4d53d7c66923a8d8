"""MuJoCo Warp (mujoco_warp as mujoco-mjx ships it) on the pose schedules, driven directly (no
JAX): every world of every (object, scale) group of a call in one batch on one union model
(sim/warp_union.py), so a dataset's objects and scales share one set of kernels and a chunk of
worlds mixes objects. Warp compiles its kernels once per model structure and caches them in
~/.cache/warp; a new object or scale changes array contents, never a kernel.

The worlds are CEngine's (engines/c.py) in float32: the approach (U target updates of `inner`
steps) once per (grasp, seed) world, then each of its D directions from the approach's end
state (qpos, qvel, act, warmstart, time, ctrl, mocap: the same state a restart reaches), the
object's wrench applied, checked every `check_every` steps. Checks are recorded for every
direction; each direction then ends at its first failed or untrusted check (cut_first), so
judge() and the causes are CEngine's. A check is untrusted when the state fails
thresholds.states_ok or a buffer overflowed (MuJoCo Warp's sticky overflow bits).

Buffers from the work: contact slots (naconmax, shared by a chunk's worlds: the broadphase's
candidate pairs and then the contacts use them) and constraint rows per world (njmax) start at
`contacts` per world and `njmax` (0: START_CONTACTS and the rows they can need) for the
approach; the approach's peak use (slots per world of a chunk, rows of its busiest world, read
at every target update), times MARGIN, sizes the hold. A chunk in which a world overflows is run again with twice the buffers
(at most MAX_GROWTH times; then its overflowing worlds are diverged), so no contact or row is
ever silently cut. usage (after run_groups) says what was used and the bytes per world.
On a CUDA device each run of steps is a CUDA graph, captured once per buffer size.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from mjxgrasp import mjx_compat
from mjxgrasp.batching import chunks, even_chunk
from mjxgrasp.errors import SceneError
from mjxgrasp.metrics import fc
from mjxgrasp.metrics.thresholds import states_ok
from mjxgrasp.sim import warp_union
from mjxgrasp.sim.engines.base import Trace, cut_at_stop, cut_first
from mjxgrasp.sim.warp_backend import OVERFLOW_BITS, require_warp_model, rows_needed

START_CONTACTS = 64  # contact slots per world of the approach (a grasp makes far fewer)
MIN_CONTACTS = 8  # and at least this many per world in the hold
MARGIN = 1.5  # the hold's buffers: the approach's peak use times this
MAX_GROWTH = 4  # a chunk is rerun with doubled buffers at most this many times
CARRY = ("qpos", "qvel", "act", "qacc_warmstart", "time", "ctrl", "mocap_pos", "mocap_quat")


def _libs():
    return mjx_compat.mujoco_warp()


def _nbytes(x, seen=None) -> int:
    """Bytes of the Warp arrays held by x (a mujoco_warp Data, recursively)."""
    wp, _ = _libs()
    seen = set() if seen is None else seen
    if isinstance(x, wp.array):
        if id(x) in seen:
            return 0
        seen.add(id(x))
        return int(x.capacity or 0)
    if dataclasses.is_dataclass(x):
        return sum(_nbytes(getattr(x, f.name), seen) for f in dataclasses.fields(x))
    return 0


class _Batch:
    """A union's model with `n` world rows and Data of n worlds with given buffers; steps."""

    def __init__(self, u: warp_union.Union, n: int, contacts: int, njmax: int):
        wp, mjw = _libs()
        self.wp, self.mjw, self.u, self.n = wp, mjw, u, n
        self.contacts, self.njmax = contacts, njmax
        try:
            self.m = mjw.put_model(u.mj_model, batch_sizes={f: n for f in warp_union.FIELDS})
        except NotImplementedError as e:
            raise SceneError(f"MuJoCo Warp cannot simulate this scene: {e}; run it on MuJoCo "
                             "C (impl='c')") from e
        self.m.opt.warn_overflow = 0  # overflows are read from the bits, not printed
        self.d = mjx_compat.warp_world_data(u.mj_model, n, contacts, njmax)
        self.graphs = {}
        self.cuda = bool(wp.get_device().is_cuda)
        t = time.perf_counter()
        mjw.step(self.m, self.d)  # loads every kernel (a graph capture cannot)
        wp.synchronize()
        self.load_s = time.perf_counter() - t  # a new model's kernels: compiled or cached

    @property
    def bytes_per_world(self) -> float:
        return _nbytes(self.d) / self.n

    def set_groups(self, gidx: np.ndarray) -> None:
        """Each world's model rows: those of group gidx[w] (n,)."""
        for f in warp_union.FIELDS:
            getattr(self.m, f).assign(self.u.rows[f][gidx])

    def reset(self, state: dict, force: np.ndarray | None) -> None:
        """Every world at `state` (CARRY fields, (n, ...)), `force` (n, 6) on the object."""
        self.mjw.reset_data(self.m, self.d)
        for k, v in state.items():
            getattr(self.d, k).assign(v.astype(np.float32) if v.dtype.kind == "f" else v)
        xf = np.zeros((self.n, self.u.mj_model.nbody, 6), np.float32)
        if force is not None:
            xf[:, self.u.scene.obj_body] = force
        self.d.xfrc_applied.assign(xf)
        self.d.overflow.zero_()

    def steps(self, k: int) -> None:
        if k <= 0:
            return
        if not self.cuda:
            for _ in range(k):
                self.mjw.step(self.m, self.d)
            return
        g = self.graphs.get(k)
        if g is None:
            with self.wp.ScopedCapture() as cap:
                for _ in range(k):
                    self.mjw.step(self.m, self.d)
            g = self.graphs[k] = cap.graph
        self.wp.capture_launch(g)

    def read(self, *fields) -> dict:
        return {f: getattr(self.d, f).numpy() for f in fields}

    def usage(self) -> tuple[float, np.ndarray]:
        """(contact slots used per world, rows (n,) each world uses) at the last step: the
        slots are shared, and the broadphase's candidate pairs take them before the contacts
        (the larger of the two counts, over n)."""
        used = max(int(self.d.nacon.numpy()[0]), int(self.d.ncollision.numpy()[0]))
        return used / self.n, self.d.nefc.numpy()

    def overflowed(self) -> np.ndarray:
        return (self.d.overflow.numpy() & OVERFLOW_BITS) != 0


def check(scene) -> None:
    """BackendError without warp-lang, SceneError for what MuJoCo Warp does not run here."""
    require_warp_model(scene.mj_model, "MuJoCo Warp")


def device() -> str:
    """What ran, for summary.json: the Warp device."""
    wp, _ = _libs()
    dev = wp.get_device()
    return f"{dev.name} (MuJoCo Warp, {dev.alias})"


def _batch(cache: dict, usage: dict, u, n: int, contacts: int, njmax: int) -> _Batch:
    """The batch of n worlds of union u with these buffers, kept in `cache` ({n: _Batch}): one
    per (u, n), a regrown one replacing the smaller (its GPU memory freed), another union's
    dropped; usage["load_s"] sums the first steps (kernel loads) of the batches it makes."""
    b = cache.get(n)
    if b is None or b.u is not u or (b.contacts, b.njmax) != (contacts, njmax):
        for k in [k for k, v in cache.items() if v.u is not u or k == n]:
            del cache[k]
        b = cache[n] = _Batch(u, n, contacts, njmax)
        usage["load_s"] = usage.get("load_s", 0.0) + b.load_s
    return b


def _chunked(cache, usage, u, n, buffers, gidx, starts, forces, phase):
    """phase(batch, pad) -> dict of (n, ...) arrays over the worlds (gidx (N,): their groups;
    starts: CARRY fields (N, ...); forces (N, 6) or None) in chunks of n (batching.chunks: the
    last padded with repeats of its worlds), each chunk run again with doubled buffers while
    one of its worlds overflows. Returns (results (N, ...), overflowed (N,), buffers)."""
    contacts, njmax = buffers
    N = len(gidx)
    out, over = [], np.zeros(N, bool)
    for pad, real in chunks(N, n):
        idx = pad[:real]
        for grow in range(MAX_GROWTH + 1):
            b = _batch(cache, usage, u, n, contacts, njmax)
            b.set_groups(gidx[pad])
            b.reset({k: v[pad] for k, v in starts.items()},
                    None if forces is None else forces[pad])
            res = phase(b, pad)
            bad = b.overflowed()[:len(idx)]
            if not bad.any() or grow == MAX_GROWTH:
                break
            contacts, njmax = 2 * contacts, 2 * njmax
            usage["reruns"] += 1
        over[idx] = bad
        out.append({k: v[:len(idx)] for k, v in res.items()})
        usage["bytes_per_world"] = max(usage.get("bytes_per_world", 0.0), b.bytes_per_world)
    merged = {k: np.concatenate([o[k] for o in out]) for k in out[0]}
    return merged, over, (contacts, njmax)


def run_groups(items, limits=(fc.TRANS, fc.ANGLE), holds=None, *, batch_size: int = 4096,
               contacts: int = 0, njmax: int = 0, cache: dict | None = None):
    """(the Trace of each (scene, schedule) of items, usage): every world of all of them on one
    union model; limits: the hold check's (m, degrees); holds(ref, pose) -> bool replaces it
    where given. batch_size: worlds per launch; contacts, njmax: the approach's contact slots
    and constraint rows per world (0: START_CONTACTS and rows_needed; the hold's follow the
    approach's use, module doc); cache: the batches kept between calls (engine-owned).
    usage: reruns, worlds, directions, groups, the buffers used, bytes_per_world."""
    cache = {} if cache is None else cache
    if not items:
        return [], {}
    for scene, _ in items:
        check(scene)
    u = warp_union.build([scene for scene, _ in items])
    x = _inputs(u, [s for _, s in items])
    usage = dict(reruns=0, worlds=x["W"], directions=x["D"], groups=len(items))
    if x["W"] == 0:
        return [_empty(scene, s) for scene, s in items], usage
    m = u.mj_model
    start = contacts or START_CONTACTS
    buffers = (start, njmax or rows_needed(m, start))
    na = even_chunk(x["W"], int(batch_size))
    end, over_a, used = _chunked(cache, usage, u, na, buffers, x["gidx"], x["start"], None,
                                 lambda b, pad: _approach(b, pad, x))
    pc, pr = float(end.pop("peak_c").max()), int(end.pop("peak_r").max())
    hold_buffers = (max(MIN_CONTACTS, math.ceil(MARGIN * pc), used[0] if contacts else 0),
                    max(math.ceil(MARGIN * pr), rows_needed(m, 0) + 1))
    W, D = x["W"], x["D"]
    ww, kk = np.repeat(np.arange(W), D), np.tile(np.arange(D), W)
    rec, over_h, hold_used = _chunked(
        cache, usage, u, even_chunk(W * D, int(batch_size)), hold_buffers, x["gidx"][ww],
        {k: v[ww] for k, v in end.items()}, x["force"][ww, kk], lambda b, pad: _hold(b, x))
    usage.update(approach_peak_contacts=pc, approach_peak_rows=pr,
                 approach_buffers=list(used), hold_buffers=list(hold_used),
                 overflowed=int(over_a.sum() + over_h.sum()))
    C = x["C"]
    poses = rec["poses"].reshape(W, D, C, 7)
    bad = rec["bad"].reshape(W, D, C) | over_a[:, None, None] | \
        over_h.reshape(W, D)[:, :, None]
    ref = x["ref"]
    if holds is None:
        checks, diverged = cut_first(poses, bad, fc.holds(ref[:, None, None], poses, *limits))
    else:
        checks, diverged = cut_at_stop(ref, poses, bad, holds)
    return _split([s for _, s in items], x, checks, diverged, end), usage


def _inputs(u: warp_union.Union, ss: list) -> dict:
    """Every world of the schedules ss, concatenated: gidx (W,) each world's group, start
    (CARRY fields at the reset), hand_pos, hand_quat, ctrl (W, U, ...), force (W, D, 6), ref
    (W, 7) the check's reference; W, U, D, C, inner, check_every."""
    shape = lambda s: (s.inner, s.check_every, s.n_checks, s.ctrl.shape[1],  # noqa: E731
                       s.force.shape[1], tuple(s.ref_offset))
    if len({shape(s) for s in ss}) != 1:
        raise SceneError("WarpEngine.run_groups: the schedules' phases differ")
    m, s0, ob = u.mj_model, ss[0], u.scene.obj_qpos
    cat = lambda k: np.concatenate([getattr(s, k) for s in ss])  # noqa: E731
    qpos = cat("qpos")
    W = len(qpos)
    start = dict(qpos=qpos, qvel=np.zeros((W, m.nv)), act=np.zeros((W, m.na)),
                 qacc_warmstart=np.zeros((W, m.nv)), time=np.zeros(W), ctrl=cat("ctrl0"),
                 mocap_pos=cat("mocap_pos0"), mocap_quat=cat("mocap_quat0"))
    return dict(gidx=np.repeat(np.arange(len(ss)), [s.n_worlds for s in ss]), start=start,
                hand_pos=cat("hand_pos"), hand_quat=cat("hand_quat"), ctrl=cat("ctrl"),
                force=cat("force"), ref=qpos[:, ob:ob + 7] + np.r_[s0.ref_offset, 0, 0, 0, 0],
                W=W, U=s0.ctrl.shape[1], D=s0.force.shape[1], C=s0.n_checks, inner=s0.inner,
                check_every=s0.check_every, hand_mocap=u.scene.hand_mocap, obj_qpos=ob)


def _approach(b: _Batch, pad: np.ndarray, x: dict) -> dict:
    """The approach of the worlds pad: the U target updates of `inner` steps each; the end
    state (CARRY), the peak contact slots per world of the batch and each world's peak rows
    (read at every update)."""
    hm = x["hand_mocap"]
    mp, mq = x["start"]["mocap_pos"][pad].copy(), x["start"]["mocap_quat"][pad].copy()
    peak_c, peak_r = 0.0, np.zeros(b.n, int)
    for k in range(x["U"]):
        mp[:, hm], mq[:, hm] = x["hand_pos"][pad, k], x["hand_quat"][pad, k]
        b.d.mocap_pos.assign(mp.astype(np.float32))
        b.d.mocap_quat.assign(mq.astype(np.float32))
        b.d.ctrl.assign(x["ctrl"][pad, k].astype(np.float32))
        b.steps(x["inner"])
        c, r = b.usage()
        peak_c, peak_r = max(peak_c, c), np.maximum(peak_r, r)
    return dict(b.read(*CARRY), peak_c=np.full(b.n, peak_c), peak_r=peak_r)


def _hold(b: _Batch, x: dict) -> dict:
    """A direction of each world of the batch (its state and wrench set): the object's pose
    (n, C, 7) at each of the C checks and whether it is untrusted (n, C)."""
    ob, C = x["obj_qpos"], x["C"]
    poses, bad = np.zeros((b.n, C, 7)), np.zeros((b.n, C), bool)
    for c in range(C):
        b.steps(x["check_every"])
        r = b.read("qpos", "qvel")
        poses[:, c] = r["qpos"][:, ob:ob + 7]
        bad[:, c] = ~states_ok(r["qpos"], r["qvel"]) | b.overflowed()
    return dict(poses=poses, bad=bad)


def _split(ss: list, x: dict, checks, diverged, end: dict) -> list[Trace]:
    """The Trace of each schedule of ss from the concatenated records."""
    out, a, ob, D = [], 0, x["obj_qpos"], x["D"]
    for s in ss:
        sl = slice(a, a + s.n_worlds)
        a += s.n_worlds
        out.append(Trace(start=x["start"]["qpos"][sl, ob:ob + 7].copy(), checks=checks[sl],
                         diverged=diverged[sl],
                         approach_qpos=end["qpos"][sl].astype(np.float64),
                         approach_qvel=end["qvel"][sl].astype(np.float64),
                         steps=s.n_worlds * (s.approach_steps + D * s.hold_steps)))
    return out


def _empty(scene, s) -> Trace:
    m = scene.mj_model
    D, C = s.force.shape[1], s.n_checks
    return Trace(start=np.zeros((0, 7)), checks=np.zeros((0, D, C, 7)),
                 diverged=np.zeros((0, D), bool), approach_qpos=np.zeros((0, m.nq)),
                 approach_qvel=np.zeros((0, m.nv)), steps=0)
