"""The opposition grasp's table (model/hand.py: OppositionTable) computed for any hand: a MuJoCo
C kinematics search over hand poses (no MJX, no physics).

For the palm tilted by `tilt_deg` about world y (as planner.strategy_scene mounts it) and each
object thickness w, the search runs over grids of the opposing finger's curling joints (its
last three, or all if fewer; the others at 0, clipped into their range) and of one curl pose
of the same joints shared by the other fingers, and keeps the poses where
  - the opposing tip and the other tips' mean lie level (within 5 mm) and w + the two pad radii
    apart along x (within 4 mm), the other tips within 20 mm of each other in x;
  - the opposing finger's distal link points against +x and the others' along it (pads on the
    faces);
  - no palm point and no inner link (any finger geom off the tip bodies) lies inside a box slab
    between the faces reaching `depth` above the contacts.
Of those it keeps the one farthest from the curling joints' upper limits (room to squeeze). The
table's x is the object centre (the pads' midpoint) and z the contacts' height relative to the
wrist; the IK starts from the pose. A thickness without any such pose is one the hand cannot
span level at that tilt: it gets no row.
"""

from __future__ import annotations

import itertools
import time

import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.model.hand import OppositionTable
from mjxgrasp.model.scene import Scene

TILT_DEG = 45.0  # planner.OPPOSITION_TILT, deg
DEPTH = 0.03  # m of object above the contacts that the hand must clear (planner.OPPOSITION_DEPTH)
WIDTHS = tuple(np.round(np.arange(0.03, 0.1201, 0.01), 3))  # m, the thicknesses searched
GRID = 9  # grid points per curling joint


def _mount(m: mujoco.MjModel, palm: str, tilt_deg: float) -> None:
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, palm)
    a = np.radians(tilt_deg)
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, np.array([np.cos(a / 2), 0, np.sin(a / 2), 0]), m.body_quat[b].copy())
    m.body_quat[b] = q


def search(scene: Scene, widths=WIDTHS, tilt_deg: float = TILT_DEG, depth: float = DEPTH,
           grid: int = GRID, say=None) -> dict:
    """Per thickness w (m, rounded to 0.1 mm): the best pose found (a dict: score, the opposing
    finger's joints `thumb`, the other fingers' shared joints `finger`, `thumb_tip` (3,) and
    the others' mean tip x `finger_x` relative to the wrist, the table's `x` and `z`, m), or
    None where the hand cannot span w level."""
    h = scene.hand
    m = mujoco.MjModel.from_xml_path(str(scene.path)) if scene.mount == "thumb_over" else None
    if m is None:
        raise SceneError("search: pass the scene of load_scene() (mounted as in its file)")
    _mount(m, h.palm, tilt_deg)
    d = mujoco.MjData(m)
    d.qpos[:] = scene.home_qpos
    d.qpos[scene.wrist_qpos] = 0.0
    fq = np.asarray(scene.finger_qpos)
    k0, others = h.opposing_index, h.others
    curl = [np.arange(max(sl.stop - 3, sl.start), sl.stop) for sl in h.slices]
    if len({len(curl[k]) for k in others}) != 1:
        raise SceneError(f"search: the fingers other than {h.opposing!r} share one curl pose, "
                         "so they need as many joints each (at least their last three)")
    tip_body = set(m.site_bodyid[scene.tip_site].tolist())
    inner = [g for g in range(m.ngeom) if 0 <= scene.geom_finger[g] < h.n_fingers
             and int(m.geom_bodyid[g]) not in tip_body]
    palm = [g for g in range(m.ngeom) if scene.geom_finger[g] == h.palm_index]
    distal = m.site_bodyid[scene.tip_site]
    lo, hi = scene.finger_lower, scene.finger_upper
    rest = np.clip(0.0, lo, hi)  # the joints the search does not move
    lo_c = np.maximum(lo, 0.0)

    def q_of(thumb=None, finger=None):  # (J,) from the opposing and the others' curl poses
        q = rest.copy()
        if thumb is not None:
            q[curl[k0]] = thumb
        if finger is not None:
            for k in others:
                q[curl[k]] = finger
        return q

    def kin(q):  # tips (F, 3), distal directions (F, 3)
        d.qpos[fq] = q
        mujoco.mj_kinematics(m, d)
        tips = d.site_xpos[scene.tip_site].copy()
        ax = tips - d.xpos[distal]
        n = np.linalg.norm(ax, axis=1, keepdims=True)
        return tips, ax / np.where(n > 0, n, 1.0)

    cube = np.array(list(itertools.product(*[np.linspace(-1, 1, 5)] * 3)))  # (125, 3)
    line = np.linspace(-1, 1, 5)[:, None]

    def hand_points():  # (P, 4): points of the inner links and the palm, and their radius
        pts = []
        for g in inner:
            c, R = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
            if m.geom_type[g] in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
                p = c + line * m.geom_size[g, 1] * R[:, 2]
                pts.append(np.c_[p, np.full(len(p), m.geom_size[g, 0])])
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
                pts.append(np.r_[c, m.geom_size[g, 0]][None])
            else:
                pts.append(_box_points(m, g, c, R, cube))
        for g in palm:
            pts.append(_box_points(m, g, d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), cube))
        return np.concatenate(pts) if pts else np.zeros((0, 4))

    def grid_of(cols):
        return itertools.product(*(np.linspace(lo_c[c], hi[c], grid) for c in cols))

    thumbs = [(np.array(p), *(x[k0] for x in kin(q_of(thumb=p)))) for p in grid_of(curl[k0])]
    fingers = [(np.array(p), *(x[others] for x in kin(q_of(finger=p))))
               for p in grid_of(curl[others[0]])]
    ft = np.array([f[1] for f in fingers])  # (P, F - 1, 3)
    fa = np.array([f[2] for f in fingers])
    pad_t, pad_f = scene.pad_radius[k0], scene.pad_radius[others].mean()
    top = np.r_[hi[curl[k0]], hi[curl[others[0]]]]
    ok_f = (np.ptp(ft[:, :, 0], axis=1) < 0.02) & (fa[:, :, 0].mean(1) > 0.2)
    out = {}
    for w in widths:
        best = None
        for qt, t, at in thumbs:
            if at[0] > -0.2:
                continue
            ok = ok_f & (np.abs(ft[:, :, 2].mean(1) - t[2]) < 0.005)
            ok &= np.abs(t[0] - ft[:, :, 0].mean(1) - (w + pad_t + pad_f)) < 0.004
            for j in np.flatnonzero(ok):
                room = (top - np.r_[qt, fingers[j][0]]).min()
                score = room + 0.05 * (-at[0] + fa[j, :, 0].mean())
                if best is not None and score <= best["score"]:
                    continue  # cannot win: skip its collision check
                xt, xf = t[0] - pad_t, ft[j, :, 0].mean() + pad_f
                kin(q_of(qt, fingers[j][0]))
                P = hand_points()
                inside = ((P[:, 0] > xf - P[:, 3] + 1e-3) & (P[:, 0] < xt + P[:, 3] - 1e-3)
                          & (P[:, 2] < t[2] + depth + P[:, 3]))
                if inside.any():
                    continue
                qf = q_of(qt, fingers[j][0])
                best = dict(score=float(score),
                            thumb=np.round(qf[h.slices[k0]], 3).tolist(),
                            finger=np.round(qf[h.slices[others[0]]], 3).tolist(),
                            thumb_tip=np.round(t, 4).tolist(),
                            finger_x=round(float(ft[j, :, 0].mean()), 4),
                            x=round(float((xt + xf) / 2), 4), z=round(float(t[2]), 4))
        out[round(float(w), 4)] = best
        if say is not None:
            say(f"{h.name} tilt {tilt_deg:g} w {w:.3f}: {best}")
    return out


def _box_points(m, g, c, R, cube) -> np.ndarray:
    """(125, 4) a 5 x 5 x 5 grid over geom g's box (a box's half sizes, else its bounding
    box's), radius 0."""
    half = m.geom_size[g] if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX else m.geom_aabb[g, 3:]
    return np.c_[c + (cube * half) @ R.T, np.zeros(len(cube))]


def table_of(scene: Scene, rows: dict) -> OppositionTable:
    """The OppositionTable of search()'s rows: one row per spanned thickness, w increasing; the
    other fingers share one start pose. SceneError if no thickness could be spanned."""
    h = scene.hand
    ws = sorted(w for w, r in rows.items() if r is not None)
    if not ws:
        raise SceneError(f"hand {h.name!r}: no thickness of {sorted(rows)} m can be spanned "
                         "level with the palm tilted (model/opposition_search.py): the "
                         "opposing finger cannot meet the others across an object")
    pose = tuple(tuple(tuple(rows[w]["thumb" if k == h.opposing_index else "finger"])
                       for w in ws) for k in range(h.n_fingers))
    return OppositionTable(w=tuple(ws), x=tuple(rows[w]["x"] for w in ws),
                           z=tuple(rows[w]["z"] for w in ws), pose=pose)


def build_table(scene: Scene, widths=WIDTHS, say=None) -> tuple[OppositionTable, dict]:
    """(the scene's hand's OppositionTable, a record of the search: its settings, seconds and
    every row) from search()."""
    t0 = time.perf_counter()
    rows = search(scene, widths, say=say)
    record = dict(tilt_deg=TILT_DEG, depth_m=DEPTH, grid=GRID,
                  widths_m=[float(w) for w in widths], seconds=round(time.perf_counter() - t0, 2),
                  rows={f"{w:.4f}": r for w, r in rows.items()})
    return table_of(scene, rows), record
