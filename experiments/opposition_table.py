"""How the DexHand's opposition table (model/dexhand.py: OPPOSITION) was found: a MuJoCo C
kinematics search over hand poses.

    python experiments/opposition_table.py --tilt 45          # the planner's tilt (minutes)
    python experiments/opposition_table.py --tilt 0 --tilt 60 --tilt 90
    python experiments/opposition_table.py --hand fourfinger  # model/fourfinger.py's table

For each tilt of the palm about world y (degrees, as planner.strategy_scene applies it) and box
thickness w (30-120 mm), the search runs over grids of the thumb's (the hand's opposing
finger's) last three joints (its curl: pitch, flexor, dip; the others 0) and of one curl pose
of their last three joints shared by the other fingers, and keeps the poses where
  - the thumb tip and the fingertips' mean lie level (within 5 mm) and w + the two pad radii
    apart along x (within 4 mm), the fingertips within 20 mm of each other in x;
  - the thumb's distal phalanx points against +x and the fingers' along it (pads on the faces);
  - no palm point and no proximal or middle phalanx lies inside a box slab between the faces
    reaching --depth above the contacts.
Of those it prints the one farthest from the curling joints' upper limits (room to squeeze),
with the thumb tip relative to the wrist and the fingertips' mean x, from which the table's
x (the box centre: their midpoint), z (the contacts) and IK start poses were rounded. A
thickness without any such pose is one the hand cannot span level at that tilt.
"""

from __future__ import annotations

import argparse
import itertools

import mujoco
import numpy as np

import mjxgrasp as mg


def mount(m: mujoco.MjModel, tilt_deg: float) -> None:
    palm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "palm")
    a = np.radians(tilt_deg)
    q = np.zeros(4)
    mujoco.mju_mulQuat(q, np.array([np.cos(a / 2), 0, np.sin(a / 2), 0]), m.body_quat[palm].copy())
    m.body_quat[palm] = q


def search(tilt_deg: float, depth: float, widths, hand: str = "dexhand") -> dict:
    scene = mg.load_scene(hand=hand)
    h = scene.hand
    m = mujoco.MjModel.from_xml_path(str(scene.path))
    mount(m, tilt_deg)
    d = mujoco.MjData(m)
    d.qpos[:] = scene.home_qpos
    d.qpos[scene.wrist_qpos] = 0.0
    fq = np.asarray(scene.finger_qpos)
    k0, others = h.opposing_index, h.others
    tip_body = set(m.site_bodyid[scene.tip_site].tolist())
    inner = [g for g in range(m.ngeom) if 0 <= scene.geom_finger[g] < h.n_fingers
             and int(m.geom_bodyid[g]) not in tip_body]
    palm = [g for g in range(m.ngeom) if scene.geom_finger[g] == h.palm_index]
    distal = m.site_bodyid[scene.tip_site]
    curl = [np.arange(sl.stop - 3, sl.stop) for sl in h.slices]  # each finger's last 3 joints
    lo, hi = np.maximum(scene.finger_lower, 0.0), scene.finger_upper

    def q_of(thumb=None, finger=None):  # (J,) from the thumb's and the fingers' curl poses
        q = np.zeros(h.n_joints)
        if thumb is not None:
            q[curl[k0]] = thumb
        if finger is not None:
            for k in others:
                q[curl[k]] = finger
        return q

    def kin(q):  # tips (F, 3), distal axes (F, 3)
        d.qpos[fq] = q
        mujoco.mj_kinematics(m, d)
        tips = d.site_xpos[scene.tip_site].copy()
        ax = tips - d.xpos[distal]
        return tips, ax / np.linalg.norm(ax, axis=1, keepdims=True)

    def hand_points():  # (P, 4): points of the inner phalanges and the palm, and their radius
        pts = []
        for g in inner:
            c, ax, hl = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)[:, 2], m.geom_size[g, 1]
            pts += [np.r_[c + a * hl * ax, m.geom_size[g, 0]] for a in np.linspace(-1, 1, 5)]
        for g in palm:
            R, c, s = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g], m.geom_size[g]
            pts += [np.r_[c + R @ (np.array(u) * s), 0.0]
                    for u in itertools.product(*[np.linspace(-1, 1, 5)] * 3)]
        return np.array(pts)

    def grid(cols):
        return itertools.product(*(np.linspace(lo[c], hi[c], 9) for c in cols))

    thumbs = [(np.array(p), *(x[k0] for x in kin(q_of(thumb=p)))) for p in grid(curl[k0])]
    fingers = [(np.array(p), *(x[others] for x in kin(q_of(finger=p))))
               for p in grid(curl[others[0]])]
    ft = np.array([f[1] for f in fingers])  # (P, F - 1, 3)
    fa = np.array([f[2] for f in fingers])
    pad_t, pad_f = scene.pad_radius[k0], scene.pad_radius[others].mean()
    top = np.r_[hi[curl[k0]], hi[curl[others[0]]]]
    out = {}
    for w in widths:
        best = None
        ok_f = (np.ptp(ft[:, :, 0], axis=1) < 0.02) & (fa[:, :, 0].mean(1) > 0.2)
        for qt, t, at in thumbs:
            if at[0] > -0.2:
                continue
            ok = ok_f & (np.abs(ft[:, :, 2].mean(1) - t[2]) < 0.005)
            ok &= np.abs(t[0] - ft[:, :, 0].mean(1) - (w + pad_t + pad_f)) < 0.004
            for j in np.flatnonzero(ok):
                xt, xf = t[0] - pad_t, ft[j, :, 0].mean() + pad_f
                kin(q_of(qt, fingers[j][0]))
                P = hand_points()
                inside = ((P[:, 0] > xf - P[:, 3] + 1e-3) & (P[:, 0] < xt + P[:, 3] - 1e-3)
                          & (P[:, 2] < t[2] + depth + P[:, 3]))
                if inside.any():
                    continue
                room = (top - np.r_[qt, fingers[j][0]]).min()
                score = room + 0.05 * (-at[0] + fa[j, :, 0].mean())
                if best is None or score > best["score"]:
                    qf = q_of(qt, fingers[j][0])
                    best = dict(score=float(score),
                                thumb=np.round(qf[h.slices[k0]], 3).tolist(),
                                finger=np.round(qf[h.slices[others[0]]], 3).tolist(),
                                thumb_tip=np.round(t, 4).tolist(),
                                finger_x=round(float(ft[j, :, 0].mean()), 4),
                                x=round(float((xt + xf) / 2), 4), z=round(float(t[2]), 4))
        out[round(float(w), 3)] = best
        print(f"{hand} tilt {tilt_deg:g} w {w:.3f}:", best, flush=True)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tilt", type=float, action="append", help="degrees (default 45)")
    p.add_argument("--depth", type=float, default=0.03, help="m of box above the contacts")
    p.add_argument("--hand", default="dexhand", help="a hand of mjxgrasp.model.hands.HANDS")
    a = p.parse_args(argv)
    for tilt in a.tilt or [45.0]:
        search(tilt, a.depth, np.arange(0.03, 0.121, 0.01), a.hand)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
