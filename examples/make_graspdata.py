"""Write examples/graspdata/: a small grasp set in DexGraspBench's layout, made by mjxgrasp's own
planner, for `python -m mjxgrasp.evaluate examples/graspdata --hand fourfinger` (the README's
first command under "Grasps you bring").

    python examples/make_graspdata.py            # from the repository root; about a minute

The four-finger hand (models/fourfinger_hand.xml, its opposition grasp) as a floating hand, on
three shipped objects written as one convex piece each (examples/graspdata/objects/): a 50 mm
and a 70 mm thick box (158 x 210 mm, the cracker box's other sides) and a cylinder of radius
30 mm, 120 mm tall. Per object, three grasps (files 0, 1, 2 of <object>/scale1/):

    0  held         the planner's grasp as --export-grasps writes it (mjxgrasp.study.export):
                    pregrasp, contact IK pose, squeeze pose
    1  dropped      the same grasp with its squeeze taken out (squeeze_qpos = grasp_qpos): the
                    fingertips only touch, nothing presses, the 10 x mass N push slides the
                    object out ("slip ..." in results.csv's cause)
    2  penetrating  the squeeze pushed deeper: every joint moved 3 x as far past the grasp
                    as the planned squeeze moves it (DEEPER, clipped to the joint ranges), and
                    the pregrasp and the grasp set to that pose too, so the fingers start
                    about 2 cm inside the object: the field's start check (deeper than 1 cm at
                    the pregrasp) refuses it unsimulated (cause "penetration"). A deeper
                    squeeze alone would not do: that check reads the pregrasp, and from an
                    open pregrasp a deeper squeeze only presses harder

Each file's dict also holds "example" (held, dropped or penetrating): what the evaluator should
find. obj_path is relative to the repository root (run the evaluator from there, or pass
--object-root). Object masses are the evaluator's (--mass, default 0.1 kg).
"""

from __future__ import annotations

import pathlib
import shutil
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT = ROOT / "examples" / "graspdata"
OBJECTS = (("box", (0.05, 0.158, 0.21)), ("box", (0.07, 0.158, 0.21)),
           ("cylinder", (0.06, 0.06, 0.12)))
DEEPER = 3.0  # the penetrating grasps' squeeze, in units of the planned squeeze's joint offset
KINDS = ("held", "dropped", "penetrating")


def variants(d: dict, low: np.ndarray, high: np.ndarray) -> list[dict]:
    """The held, dropped and penetrating grasps of one exported grasp dict; low, high (J,): the
    hand's joint ranges (rad)."""
    held = dict(d, example="held")
    dropped = dict(d, example="dropped", squeeze_qpos=d["grasp_qpos"].copy())
    g, sq = d["grasp_qpos"], d["squeeze_qpos"]
    deep = g.copy()
    deep[7:] = np.clip(g[7:] + DEEPER * (sq[7:] - g[7:]), low, high)
    inside = dict(d, example="penetrating", pregrasp_qpos=deep, grasp_qpos=deep.copy(),
                  squeeze_qpos=deep.copy())
    return [held, dropped, inside]


def main() -> int:
    sys.path.insert(0, str(ROOT))
    import mjxgrasp as mg
    from mjxgrasp.model import floating, pieces
    from mjxgrasp.model.options import judged_config
    from mjxgrasp.hands.resolve import hand_mjcf
    from mjxgrasp.study.export import export_grasps

    if OUT.exists():
        shutil.rmtree(OUT)
    for shape, size in OBJECTS:
        scene = mg.load_scene(object=shape, hand="fourfinger")
        cfg = judged_config(mg.GraspConfig(grasp_strategy="opposition"), scene.hand)
        (f,) = export_grasps(OUT, scene, np.array([size]), cfg, object_root=ROOT)
        d = np.load(f, allow_pickle=True).item()
        fs = floating.compile_scene(str(hand_mjcf(scene.hand)), pieces.load_object(
            ROOT / d["obj_path"]), 1.0, drop_joints=tuple(scene.hand.wrist))
        for k, v in enumerate(variants(d, fs.low, fs.high)):
            np.save(f.with_name(f"{k}.npy"), v, allow_pickle=True)
    files = sorted(OUT.rglob("*"))
    total = sum(p.stat().st_size for p in files if p.is_file())
    print(f"{sum(p.suffix == '.npy' for p in files)} grasps, {total / 1024:.0f} kB in {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
