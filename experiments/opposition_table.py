"""How the shipped hands' opposition tables (model/dexhand.py, model/fourfinger.py: OPPOSITION)
are found: the MuJoCo C kinematics search of mjxgrasp.model.opposition_search, which
`python -m mjxgrasp.hand table` runs for a user's own hand (docs/hands.md).

    python experiments/opposition_table.py --tilt 45          # the planner's tilt (seconds)
    python experiments/opposition_table.py --tilt 0 --tilt 60 --tilt 90
    python experiments/opposition_table.py --hand fourfinger  # model/fourfinger.py's table

It prints, per tilt of the palm about world y (degrees) and box thickness w (30-120 mm), the
pose the search keeps (the module's docstring says which), with the thumb tip relative to the
wrist and the fingertips' mean x, from which the table's x (the box centre), z (the contacts)
and IK start poses are taken. A thickness without any pose is one the hand cannot span level
at that tilt.
"""

from __future__ import annotations

import argparse

import mjxgrasp as mg
from mjxgrasp.model.opposition_search import DEPTH, WIDTHS, search


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tilt", type=float, action="append", help="degrees (default 45)")
    p.add_argument("--depth", type=float, default=DEPTH, help="m of box above the contacts")
    p.add_argument("--hand", default="dexhand",
                   help="a hand of mjxgrasp.model.hands.HANDS, or a hand MJCF / table file")
    a = p.parse_args(argv)
    scene = mg.load_scene(hand=a.hand)
    for tilt in a.tilt or [45.0]:
        search(scene, WIDTHS, tilt, a.depth, say=print)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
