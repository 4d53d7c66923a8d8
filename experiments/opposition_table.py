"""How the shipped hands' opposition tables (hands/dexhand.py, hands/fourfinger.py: OPPOSITION)
are found: the MuJoCo C kinematics search of mjxgrasp.hands.opposition, which
`python -m mjxgrasp.hand table` runs for a user's own hand (docs/hands.md).

    python experiments/opposition_table.py --tilt 45          # the planner's tilt (seconds)
    python experiments/opposition_table.py --tilt 0 --tilt 60 --tilt 90
    python experiments/opposition_table.py --hand fourfinger  # hands/fourfinger.py's table

It prints, per tilt of the palm about world y (degrees) and box thickness w (30-120 mm), the
pose the search keeps (the module's docstring says which), with the thumb tip relative to the
wrist and the fingertips' mean x, from which the table's x (the box centre), z (the contacts)
and IK start poses are taken. A thickness without any pose is one the hand cannot span level
at that tilt.
"""

from __future__ import annotations

import argparse

from mjxgrasp.hands.opposition import OPPOSITION_DEPTH, WIDTHS, search
from mjxgrasp.hands.resolve import resolve_hand


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tilt", type=float, action="append", help="degrees (default 45)")
    p.add_argument("--depth", type=float, default=OPPOSITION_DEPTH, help="m of box above the contacts")
    p.add_argument("--hand", default="dexhand",
                   help="a hand of mjxgrasp.hands.resolve.HANDS, or a hand MJCF / table file")
    a = p.parse_args(argv)
    hand, path = resolve_hand(a.hand)
    for tilt in a.tilt or [45.0]:
        search(hand, path, WIDTHS, tilt, a.depth, say=print)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
