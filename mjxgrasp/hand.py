"""python -m mjxgrasp.hand: a hand table from a hand's own MJCF (docs/hands.md).

    python -m mjxgrasp.hand table examples/threefinger_hand.xml \\
        --tips left_tip right_tip thumb_tip --palm palm --opposing thumb
    python -m mjxgrasp.sweep --hand examples/threefinger_hand.xml

`table` reads the hand (hands/mjcf.py: each finger's joints from its tip site up to the palm,
their limits and actuators), builds its scene (the project's table, object and lights around
it: hands/scene_file.py), runs the opposition grasp's kinematics search with MuJoCo C
(hands/opposition.py; seconds) and writes the table as JSON (hands/table_file.py), by default
HAND.hand.json beside HAND.xml, where load_scene(hand="HAND.xml") and `--hand HAND.xml` find
it.

Library use: `build_hand_table(path, tips=..., palm=..., opposing=...)` returns the HandTable
with its opposition table and writes nothing; `write_hand_table(...)` also writes the file.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys

from mjxgrasp.errors import MjxgraspError
from mjxgrasp.hands.mjcf import hand_from_mjcf
from mjxgrasp.hands.opposition import WIDTHS, build_table
from mjxgrasp.hands.resolve import resolve_hand
from mjxgrasp.hands.table import HandTable
from mjxgrasp.hands.table_file import save_table, table_path
from mjxgrasp.model.options import add_output_options


def build_hand_table(path, tips, palm: str, opposing: str, wrist=None, name: str | None = None,
                     widths=WIDTHS, say=None) -> tuple[HandTable, dict]:
    """(the hand's HandTable with its computed opposition table, the search's record).

    Arguments as hand_from_mjcf's; widths: the object thicknesses searched, m."""
    hand = hand_from_mjcf(path, tips=tips, palm=palm, opposing=opposing, wrist=wrist, name=name)
    table, record = build_table(*resolve_hand(hand), widths, say=say)
    return dataclasses.replace(hand, opposition=table), record


def write_hand_table(path, tips, palm: str, opposing: str, wrist=None, name: str | None = None,
                     out=None, widths=WIDTHS, say=None) -> pathlib.Path:
    """build_hand_table, then its table file at `out` (default HAND.hand.json beside HAND.xml)."""
    hand, record = build_hand_table(path, tips, palm, opposing, wrist, name, widths, say)
    return save_table(hand, out, search=record)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m mjxgrasp.hand", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("table", help="compute a hand's table from its MJCF and write it as JSON")
    t.add_argument("mjcf", type=pathlib.Path, help="the hand's MJCF (no table or object)")
    t.add_argument("--tips", nargs="+", required=True, metavar="SITE",
                   help="the fingertip sites, one per finger (finger names: the site names "
                        "less _tip; or FINGER=SITE)")
    t.add_argument("--palm", required=True, help="the palm body")
    t.add_argument("--opposing", required=True,
                   help="the finger (or its tip site) opposing the others: the thumb")
    t.add_argument("--wrist", nargs=3, metavar=("X", "Y", "Z"),
                   help="the wrist's slide joints (default: the three above the palm)")
    t.add_argument("--name", help="the hand's name (default: the MJCF's model name)")
    add_output_options(t, out_help="the table file (default: HAND.hand.json beside the MJCF)",
                       out_metavar="FILE", progress=False)
    t.add_argument("--quiet", action="store_true", help="print only the table's path")
    return p


def _tips(items: list[str]):
    if any("=" in s for s in items):
        pairs = [s.split("=", 1) if "=" in s else (s.removesuffix("_tip"), s) for s in items]
        return dict(pairs)
    return items


def main(argv=None) -> int:
    a = _parser().parse_args(argv)
    say = None if a.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    try:
        out = write_hand_table(a.mjcf, _tips(a.tips), a.palm, a.opposing, a.wrist, a.name,
                               a.out or table_path(a.mjcf), say=say)
    except MjxgraspError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
