"""The opposition grasp's table (hands/table.py: OppositionTable) computed for any hand: a MuJoCo
C kinematics search over hand poses (no MJX, no physics), on the hand's scene MJCF as
resolve_hand gives it.

For the palm tilted by `tilt_deg` about world y (tilt_palm: the grasp's OPPOSITION_TILT, as
planner.strategy_scene mounts it) and each object thickness w, the search runs over grids of
the opposing finger's curling joints (its last three, or all if fewer; the others at 0,
clipped into their range) and of one curl pose of the same joints shared by the other fingers,
and keeps the poses where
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
import math
import time

import mujoco
import numpy as np

from mjxgrasp.errors import SceneError
from mjxgrasp.hands.layout import finger_geoms, joint_ids, name_id, pad_radii, site_ids
from mjxgrasp.hands.table import HandTable, OppositionTable

# The "opposition" grasp's mount and contacts, which the planner (grasp/planner.py) uses too
OPPOSITION_TILT = np.pi / 4  # rad, the palm turned about world y (fingers down and toward -x)
OPPOSITION_DEPTH = 0.03  # m, the contacts below the object's top: the object the hand clears
TILT_DEG = math.degrees(OPPOSITION_TILT)  # 45.0 deg, the search's tilt
WIDTHS = tuple(np.round(np.arange(0.03, 0.1201, 0.01), 3))  # m, the thicknesses searched
GRID = 9  # grid points per curling joint


def tilt_palm(m: mujoco.MjModel, palm: str, angle: float) -> None:
    """Turn body `palm` of `m` (in place) by `angle` rad about world y, on top of its file's
    orientation (its parent, the wrist's slides, moves without turning)."""
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, palm)
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, np.array([np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0]),
                       m.body_quat[b].copy())
    m.body_quat[b] = q


class _Kinematics:
    """The hand of a scene MJCF in MuJoCo C, its palm tilted and its wrist at the origin:
    finger poses -> tips, distal directions and the points the object must not cut."""

    def __init__(self, hand: HandTable, path, tilt_deg: float):
        m = mujoco.MjModel.from_xml_path(str(path))
        tilt_palm(m, hand.palm, np.radians(tilt_deg))
        self.m, self.d, self.hand = m, mujoco.MjData(m), hand
        fj = joint_ids(m, hand.joint_names)
        self.d.qpos[:] = m.key_qpos[name_id(m, mujoco.mjtObj.mjOBJ_KEY, "home")]
        self.d.qpos[m.jnt_qposadr[joint_ids(m, hand.wrist)]] = 0.0
        self.fq = m.jnt_qposadr[fj]
        self.tip = site_ids(m, hand.tips)
        geom_finger = finger_geoms(m, hand)
        self.pad = pad_radii(m, self.tip, geom_finger)  # (F,) m
        # the curling joints: each finger's last three (or all, if fewer), as indices of q
        self.curl = [np.arange(max(sl.stop - 3, sl.start), sl.stop) for sl in hand.slices]
        if len({len(self.curl[k]) for k in hand.others}) != 1:
            raise SceneError(f"search: the fingers other than {hand.opposing!r} share one curl "
                             "pose, so they need as many joints each (at least their last three)")
        tip_body = set(m.site_bodyid[self.tip].tolist())
        self.inner = [g for g in range(m.ngeom) if 0 <= geom_finger[g] < hand.n_fingers
                      and int(m.geom_bodyid[g]) not in tip_body]
        self.palm = [g for g in range(m.ngeom) if geom_finger[g] == hand.palm_index]
        self.distal = m.site_bodyid[self.tip]
        self.lo, self.hi = m.jnt_range[fj, 0], m.jnt_range[fj, 1]  # (J,) rad
        self.rest = np.clip(0.0, self.lo, self.hi)  # the joints the search does not move
        self.cube = np.array(list(itertools.product(*[np.linspace(-1, 1, 5)] * 3)))  # (125, 3)
        self.line = np.linspace(-1, 1, 5)[:, None]

    def q_of(self, thumb=None, finger=None) -> np.ndarray:
        """(J,) from the opposing finger's curl pose and the others' shared one, rad."""
        h = self.hand
        q = self.rest.copy()
        if thumb is not None:
            q[self.curl[h.opposing_index]] = thumb
        if finger is not None:
            for k in h.others:
                q[self.curl[k]] = finger
        return q

    def kin(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(tips (F, 3) m, unit distal directions (F, 3)) at pose q."""
        m, d = self.m, self.d
        d.qpos[self.fq] = q
        mujoco.mj_kinematics(m, d)
        tips = d.site_xpos[self.tip].copy()
        ax = tips - d.xpos[self.distal]
        n = np.linalg.norm(ax, axis=1, keepdims=True)
        return tips, ax / np.where(n > 0, n, 1.0)

    def hand_points(self) -> np.ndarray:
        """(P, 4): points of the inner links and the palm at the last kin(), m, and their
        radius."""
        m, d = self.m, self.d
        pts = []
        for g in self.inner:
            c, R = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
            if m.geom_type[g] in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
                p = c + self.line * m.geom_size[g, 1] * R[:, 2]
                pts.append(np.c_[p, np.full(len(p), m.geom_size[g, 0])])
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
                pts.append(np.r_[c, m.geom_size[g, 0]][None])
            else:
                pts.append(_box_points(m, g, c, R, self.cube))
        for g in self.palm:
            pts.append(_box_points(m, g, d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), self.cube))
        return np.concatenate(pts) if pts else np.zeros((0, 4))

    def grids(self, grid: int) -> tuple[list, list]:
        """The candidates: the opposing finger's curl poses, each (pose, its tip (3,), its
        distal direction (3,)), and the others' shared ones, each (pose, their tips (F-1, 3),
        their directions (F-1, 3)); `grid` points per joint over [max(lower, 0), upper]."""
        k0, others = self.hand.opposing_index, self.hand.others
        lo_c = np.maximum(self.lo, 0.0)

        def grid_of(cols):
            return itertools.product(*(np.linspace(lo_c[c], self.hi[c], grid) for c in cols))

        thumbs = [(np.array(p), *(x[k0] for x in self.kin(self.q_of(thumb=p))))
                  for p in grid_of(self.curl[k0])]
        fingers = [(np.array(p), *(x[others] for x in self.kin(self.q_of(finger=p))))
                   for p in grid_of(self.curl[others[0]])]
        return thumbs, fingers


def search(hand: HandTable, path, widths=WIDTHS, tilt_deg: float = TILT_DEG,
           depth: float = OPPOSITION_DEPTH, grid: int = GRID, say=None) -> dict:
    """Per thickness w (m, rounded to 0.1 mm): the best pose found (a dict: score, the opposing
    finger's joints `thumb`, the other fingers' shared joints `finger`, `thumb_tip` (3,) and
    the others' mean tip x `finger_x` relative to the wrist, the table's `x` and `z`, m), or
    None where the hand cannot span w level.

    hand, path: the hand's table and its scene MJCF, unmounted (resolve_hand gives both)."""
    kin = _Kinematics(hand, path, tilt_deg)
    thumbs, fingers = kin.grids(grid)
    out = {}
    for w in widths:
        best = _best(kin, thumbs, fingers, w, depth)
        out[round(float(w), 4)] = best
        if say is not None:
            say(f"{hand.name} tilt {tilt_deg:g} w {w:.3f}: {best}")
    return out


def _best(kin: _Kinematics, thumbs, fingers, w: float, depth: float) -> dict | None:
    """search()'s row of thickness w: of the candidates that span it level with their pads on
    the faces, the best scored one whose inner links and palm clear the object."""
    h = kin.hand
    k0, others = h.opposing_index, h.others
    ft = np.array([f[1] for f in fingers])  # (P, F - 1, 3)
    fa = np.array([f[2] for f in fingers])
    pad_t, pad_f = kin.pad[k0], kin.pad[others].mean()
    top = np.r_[kin.hi[kin.curl[k0]], kin.hi[kin.curl[others[0]]]]
    ok_f = (np.ptp(ft[:, :, 0], axis=1) < 0.02) & (fa[:, :, 0].mean(1) > 0.2)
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
            kin.kin(kin.q_of(qt, fingers[j][0]))
            P = kin.hand_points()
            inside = ((P[:, 0] > xf - P[:, 3] + 1e-3) & (P[:, 0] < xt + P[:, 3] - 1e-3)
                      & (P[:, 2] < t[2] + depth + P[:, 3]))
            if inside.any():
                continue
            qf = kin.q_of(qt, fingers[j][0])
            best = dict(score=float(score),
                        thumb=np.round(qf[h.slices[k0]], 3).tolist(),
                        finger=np.round(qf[h.slices[others[0]]], 3).tolist(),
                        thumb_tip=np.round(t, 4).tolist(),
                        finger_x=round(float(ft[j, :, 0].mean()), 4),
                        x=round(float((xt + xf) / 2), 4), z=round(float(t[2]), 4))
    return best


def _box_points(m, g, c, R, cube) -> np.ndarray:
    """(125, 4) a 5 x 5 x 5 grid over geom g's box (a box's half sizes, else its bounding
    box's), radius 0."""
    half = m.geom_size[g] if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX else m.geom_aabb[g, 3:]
    return np.c_[c + (cube * half) @ R.T, np.zeros(len(cube))]


def table_of(hand: HandTable, rows: dict) -> OppositionTable:
    """The OppositionTable of search()'s rows: one row per spanned thickness, w increasing; the
    other fingers share one start pose. SceneError if no thickness could be spanned."""
    ws = sorted(w for w, r in rows.items() if r is not None)
    if not ws:
        raise SceneError(f"hand {hand.name!r}: no thickness of {sorted(rows)} m can be spanned "
                         "level with the palm tilted (hands/opposition.py): the opposing "
                         "finger cannot meet the others across an object")
    pose = tuple(tuple(tuple(rows[w]["thumb" if k == hand.opposing_index else "finger"])
                       for w in ws) for k in range(hand.n_fingers))
    return OppositionTable(w=tuple(ws), x=tuple(rows[w]["x"] for w in ws),
                           z=tuple(rows[w]["z"] for w in ws), pose=pose)


def build_table(hand: HandTable, path, widths=WIDTHS, say=None
                ) -> tuple[OppositionTable, dict]:
    """(the hand's OppositionTable, a record of the search: its settings, seconds and every
    row) from search() on its scene MJCF `path` (resolve_hand(hand) gives both)."""
    t0 = time.perf_counter()
    rows = search(hand, path, widths, say=say)
    record = dict(tilt_deg=TILT_DEG, depth_m=OPPOSITION_DEPTH, grid=GRID,
                  widths_m=[float(w) for w in widths], seconds=round(time.perf_counter() - t0, 2),
                  rows={f"{w:.4f}": r for w, r in rows.items()})
    return table_of(hand, rows), record
